//! The stable diagnostic codes. A code, once shipped, is never renumbered or reused: add new
//! ones at the end of their stage's range. The letter names the stage (docs/style.md §3): `P` parse,
//! `R` resolve, `T` types and shapes, `U` units, `E` structure of the instance tree, `L`
//! algebraic loops, `S` simulation and study items, `W` warnings, `D` BOOM input decks.

use super::Severity;

macro_rules! codes {
    ($( $variant:ident = $text:literal, $severity:ident, $title:literal, $explanation:literal; )*) => {
        /// A stable diagnostic code (`U001`). `blk explain CODE` prints its explanation.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Code { $( #[doc = $title] $variant, )* }

        impl Code {
            /// Every code, in order.
            pub const ALL: &'static [Code] = &[$(Code::$variant,)*];

            /// The printed code (`U001`).
            pub fn as_str(self) -> &'static str {
                match self { $(Code::$variant => $text,)* }
            }

            /// Severity unless the reporter decides otherwise.
            pub fn default_severity(self) -> Severity {
                match self { $(Code::$variant => Severity::$severity,)* }
            }

            /// One-line title.
            pub fn title(self) -> &'static str {
                match self { $(Code::$variant => $title,)* }
            }

            /// The long explanation `blk explain` prints.
            pub fn explanation(self) -> &'static str {
                match self { $(Code::$variant => $explanation,)* }
            }

            /// Parse a printed code, case-insensitively.
            pub fn parse(text: &str) -> Option<Code> {
                let wanted = text.trim().to_ascii_uppercase();
                Code::ALL.iter().copied().find(|code| code.as_str() == wanted)
            }
        }
    };
}

codes! {
    UnexpectedToken = "P001", Error, "unexpected token",
        "The parser met a token that cannot continue the construct it was reading. The label shows the token and the list of what could come next. The parser recovers at the next statement or item, so every independent syntax error of a file is reported in one run.";
    UnexpectedEof = "P002", Error, "unexpected end of file",
        "The file ended inside a construct, usually a block body missing its closing `}` or an expression cut short.";
    InvalidToken = "P003", Error, "invalid character",
        "A character that starts no token of the language, for instance `@` or `$`. Identifiers may use any Unicode letters (XID), digits and `_`.";
    UnterminatedString = "P004", Error, "unterminated string",
        "A string literal opened with `\"` was not closed before the end of the line. Strings are single-line; escape a quote as `\\\"`.";
    UnterminatedComment = "P005", Error, "unterminated block comment",
        "A `/*` comment has no matching `*/`. Block comments nest, so each `/*` needs its own `*/`.";
    NestingTooDeep = "P006", Error, "nesting too deep",
        "Brackets, `if` expressions, prefix operators or postfix chains are nested deeper than the language allows (see `docs/language.md`, limits). Split the expression with `let` bindings.";
    InvalidNumber = "P007", Error, "invalid number",
        "A number literal that does not denote a finite f64, such as `1e999`.";
    InvalidUtf8 = "P008", Error, "file is not valid UTF-8",
        "blk reads source files as UTF-8. Each invalid byte was read as `?`, one byte for one byte, so that the rest of the file could still be checked and every offset (in `--format json` too) is the offset of the same byte in the file.";
    InvalidUnitSyntax = "P009", Error, "invalid unit expression",
        "A unit is a product of unit names with optional integer or rational exponents: `m/s^2`, `kg*m^2`, `m^(1/2)`, `s^-1`. A division sign must be followed by a unit name, an exponent by an integer or a parenthesized fraction.";
    FileTooLarge = "P010", Error, "file too large",
        "Source files are limited in size (see `docs/language.md`, limits) so that a mistaken input cannot exhaust memory.";
    ExpressionTooDeep = "P011", Error, "expression too deep",
        "An expression stands for more than 1000 operations in a row: a chain of operators such as a sum of a thousand terms, counted together with the nesting around it. Every later stage may then walk it on an ordinary stack (in the editor, in each Monte Carlo worker). Add the elements of a vector with `sum(...)`, or split the expression into `let` bindings.";
    UnknownName = "R001", Error, "unknown name",
        "A name that is not declared in the block, not a constant or block in scope, and not a built-in. The help line suggests the closest name in scope.";
    DuplicateDefinition = "R002", Error, "duplicate definition",
        "Two declarations with the same name in one scope: two items in a file (or imported into it), or two params, ports, lets, states or instances in one block.";
    UnknownModule = "R003", Error, "unknown library module",
        "`use NAME::…` names a standard-library module that does not exist. `blk lib` lists the modules.";
    FileNotFound = "R004", Error, "imported file not found",
        "`use \"path\"` names a file, relative to the importing file, that could not be read.";
    ImportCycle = "R005", Error, "import cycle",
        "Files import each other in a cycle. Move the shared blocks into a file that both import.";
    UnknownPort = "R006", Error, "unknown port",
        "`instance.port` names a port that the instance's block does not declare.";
    UnknownItem = "R007", Error, "unknown item in module",
        "`use module::Name` names an item that the module does not define.";
    UnknownArgument = "R008", Error, "unknown parameter in instantiation",
        "An instantiation `Block(name = value)` passes a parameter or input that the block does not declare.";
    NotABlock = "R009", Error, "not a block",
        "An instance must be created from a block; this name is something else (a function, a constant or a signal).";
    NotAssignable = "R010", Error, "cannot be assigned",
        "Only outputs of the block being defined, inputs of its child instances and (with `der`) its states can be assigned. Params are constant; inputs of the block itself are driven from outside; lets are defined by their `let`.";
    InvalidPath = "R011", Error, "invalid signal path",
        "A path in a `sim` or `dispersion` names signals from the model root: `model.child.port`, `model.sats[2].pos.x`. Each step must name an instance, a port, a let, a state or a param.";
    UnknownFunction = "R012", Error, "unknown function",
        "A call to a name that is neither a built-in function nor a block in scope.";
    TableUnreadable = "R013", Error, "table file cannot be read",
        "`table(\"file.csv\", \"column\")` reads a CSV file named relative to the model file: a header line naming the columns, then one row per line; lines starting with `#` are comments. The file must exist, be valid CSV and be no larger than the file size limit.";
    TableColumn = "R014", Error, "bad table column",
        "The column named in `table(\"file.csv\", \"column\")` must be one of the header's names, and every one of its cells a finite number (give the unit by multiplying: `table(\"atm.csv\", \"rho\") * 1 kg/m^3`).";
    UnknownStatement = "R015", Error, "unknown statement",
        "A block statement `KEY when cond, \"message\"` is only known as `warn when …`, a run-time warning; its message is a string literal.";
    NotSource = "R016", Error, "not blk source",
        "A `use \"…\"` names a file that is not blk source: its name, or the name of the file it leads to through links, does not end in `.blk`, or its bytes are not UTF-8 text (a NUL or another control character, an invalid byte). blk does not read such a file as source and shows none of its contents, only its path and the offset of the first byte that is not text. Import `.blk` files; read numbers from a CSV file with `table(\"file.csv\", \"column\")`.";
    TypeMismatch = "T001", Error, "type mismatch",
        "Two sides that must have the same type (scalar, vecN, matRxC, quat or bool) do not. Both types are shown.";
    ArgumentCount = "T002", Error, "wrong number of arguments",
        "A built-in function was called with the wrong number of arguments; the help line shows its signature.";
    InvalidField = "T003", Error, "no such field",
        "Fields `.x .y .z` select components of vectors (`.w` as well for quaternions, whose scalar part is last). Other values have no fields.";
    IndexOutOfRange = "T004", Error, "index out of range",
        "Indices are 1-based and must be constant integers within the shape: `v[1]` … `v[n]`, `m[i, j]`.";
    ShapeTooLarge = "T005", Error, "vector or matrix too large",
        "Vector and matrix sizes are limited (see `docs/language.md`, limits) so that a typo cannot allocate gigabytes.";
    NotBool = "T006", Error, "condition is not boolean",
        "Conditions of `if`, `and`, `or`, `not` and `stop when` must be boolean; comparisons give booleans.";
    UnknownType = "T007", Error, "unknown type",
        "A type is a unit (`m/s`), `vecN<unit>`, `matRxC<unit>` (or `matN<unit>`), `quat` or `bool`.";
    NotConstant = "T008", Error, "not a constant expression",
        "Params, constants, defaults, ranges and indices must be computable before the run: from numbers, constants and params only.";
    InvalidArgument = "T009", Error, "invalid argument",
        "A built-in function or a setting received an argument of the wrong kind.";
    NonFiniteConstant = "T010", Error, "constant is not a finite number",
        "A value known before the run (a constant, a param's default or argument, a `let`, an initial value or an equation of constants, a setting, a `--set` value) is computed when the model is checked and must be a finite number. This one is ±inf or NaN: a division by zero, an overflow past about 1.8e308 (in SI), or a function outside its domain (`log` of zero or of a negative number, `sqrt(-1)`, `asin(2)`, a negative number to a fractional power). The label points at the expression where the value first stopped being a finite number; left alone, the run would fail later, far from its cause.";
    UnitMismatch = "U001", Error, "unit mismatch",
        "Two quantities that are added, compared, assigned or connected have different physical dimensions. Values are stored in SI, so units with the same dimension (km and m) mix freely; different dimensions never do.";
    UnknownUnit = "U002", Error, "unknown unit",
        "A unit name that the catalogue does not know. `docs/language.md` lists the units and prefixes.";
    DerivativeUnit = "U003", Error, "derivative has the wrong unit",
        "`der x = e` requires e to have the unit of x per second.";
    InconsistentGeneric = "U004", Error, "inconsistent unit for a generic block",
        "An instance of a unit-generic block (`block Lag<U>`) is used with two different units for the same unit parameter. Both uses are shown.";
    DimensionlessRequired = "U005", Error, "dimensionless argument required",
        "Transcendental functions (sin, exp, log …) take dimensionless arguments; angles are dimensionless (rad = 1), so `sin(30 deg)` works.";
    ExponentNotConstant = "U006", Error, "exponent of a dimensioned value must be constant",
        "`x^e` with x carrying a unit needs e to be a constant rational number, so that the unit of the result is known.";
    UnitOverflow = "U007", Error, "unit exponent out of range",
        "A unit exponent grew beyond what exact rational arithmetic can hold.";
    UndrivenInput = "E001", Error, "input not driven",
        "Every input of every instance must be driven exactly once, by a connection `inst.port = …` or an argument `Block(port = …)`, unless it has a default.";
    MultipleDrivers = "E002", Error, "signal driven more than once",
        "An input, output or state derivative has two defining equations. Both are shown; remove one.";
    UndefinedOutput = "E003", Error, "output not defined",
        "Every output port of a (non-native) block needs exactly one equation.";
    RecursiveBlock = "E004", Error, "block instantiates itself",
        "A block that contains itself, directly or through other blocks, would be infinitely large. The chain of instances is shown.";
    LimitExceeded = "E005", Error, "model too large",
        "The instance tree exceeds a limit of depth or number of instances (see `docs/language.md`, limits), or an expression, once its params are put in, is nested deeper than elaboration allows (4096 operations; the evaluators walk it on an ordinary stack). Split it with `let` bindings.";
    StateWithoutDerivative = "E006", Error, "state without derivative",
        "Every `state` needs exactly one `der` equation.";
    DerivativeOfNonState = "E007", Error, "der of something that is not a state",
        "`der x = …` is only allowed for a `state x` of the same block.";
    NativeBody = "E008", Error, "native block with equations",
        "A `native block` declares the interface of a primitive implemented in Rust; it may only contain params and ports. It can be run only when blk has a primitive of that name and that interface (the message lists the primitives).";
    Unelaborated = "E009", Error, "cannot elaborate",
        "blk could not turn a checked expression into the flat form it runs. This is a limitation of blk, not an error in the model; rewriting the expression (for example through a `let`) may avoid it. Please report the model.";
    NativeParam = "E010", Error, "native param without a usable value",
        "A param of a native primitive (a filter's coefficients, a hold's period, a noise's bounds) must reduce to numbers before the run: a number, or a vector or matrix literal of numbers, constants and params. A value that blk cannot fold (a product of a number and a matrix literal, a call that makes a vector) is reported rather than replaced by a default.";
    AlgebraicLoop = "L001", Error, "algebraic loop",
        "A cycle of signals in which each depends on the previous one with no state or discrete hold in between: the values on it cannot be computed in any order. Insert a state (a lag or integrator) or a delay on one of the hops, or solve the equation by hand.";
    MissingSetting = "S001", Error, "missing setting",
        "A `sim` needs `model`, `solver` and `stop`; a `dispersion` needs `sim` and `runs`.";
    UnknownSetting = "S002", Error, "unknown setting",
        "A `sim` or `dispersion` statement that the language does not know; the help line lists the known ones.";
    UnknownSolver = "S003", Error, "unknown solver",
        "Solvers are `euler(dt)`, `heun(dt)`, `rk4(dt)`, `dopri5(rtol, atol)` and `radau(rtol, atol)`.";
    UnknownSim = "S004", Error, "unknown sim",
        "A `dispersion` names a `sim` that is not defined in its file or imported.";
    UnknownDistribution = "S005", Error, "unknown distribution",
        "Perturbations are `normal(mean, sd)`, `uniform(low, high)` or `list([v1, v2, …])`; the values carry the unit of the perturbed param.";
    SettingTwice = "S006", Error, "setting given twice",
        "A `sim` or `dispersion` gives the same setting twice, or a dispersion varies the same param twice. Keep one.";
    RunFault = "S101", Error, "run-time fault",
        "The run stopped: a signal became NaN or infinite, a square root or arc sine left its domain, a matrix was singular, … The message names the time, the block instance and the equation; the rows logged so far are kept, marked partial.";
    RunWarning = "W101", Warning, "run-time warning",
        "A block's `warn when cond, \"message\"` held at an accepted step of the run: reported once per run and instance, at the first such step, with the time and the instance. The run goes on (a model that clamps its input out of range says so this way).";
    NonFiniteOutput = "W102", Warning, "logged signal not finite",
        "A logged column of `blk run` held infinity or NaN (a signal overflowed, or divided by zero) although the states stayed finite, so the run went on and is marked complete. Reported once per column, at the end of the run, with the first time the value was not finite. Look at the signal's equation near that time.";
    LargeOutput = "W103", Warning, "very large output",
        "Before the run, blk estimates how many rows the `log` will write (from start, stop and `every`, or the fixed step when every step is logged) and warns above 10 million rows or 1 GB. A tiny `every` or `dt` fills a disk fast; log less often (`every`), log fewer signals, or stop sooner. The run goes on.";
    UnusedLet = "W001", Warning, "unused let",
        "A `let` binding that nothing reads: the block computes it for nobody. Remove it, or name it with a leading `_` to keep it for logging.";
    UnusedOutput = "W002", Warning, "unused instance output",
        "An output of a child instance that nothing reads. Harmless, but often a missed connection. Name the instance with a leading `_` when its outputs are not needed.";
    DanglingDoc = "W003", Warning, "doc comment documents nothing",
        "A `///` comment must directly precede the item or statement it documents; `//!` documents the file and must come before its first item.";
    UnusedImport = "W004", Warning, "unused import",
        "A name imported explicitly (`use module::Name`) that nothing in the file uses. Remove it from the `use`.";
    UnusedInput = "W005", Warning, "unused input",
        "An input port of a block that the block's equations never read, so whatever drives it has no effect. Remove it, or name it with a leading `_`.";
    UnitShadowsName = "W006", Warning, "unit name is also a signal name",
        "No longer given. It warned that a name read as a unit after a number was also a signal of the block, when units were read greedily across spaces. Now a unit is written without spaces and a space ends it (`2 m / t` divides by the signal `t`, `2 m/t` is metres per tonne), so the reading is always the one on the page. The code is kept so that its number is never reused.";
    ReadOutsideFolder = "W007", Warning, "file read outside the model's folder",
        "A `use \"…\"` or `table(\"…\")` reads a file that lies outside the folder of the model file (and the folders below it), once links and `..` are resolved: `../common/lib.blk`, `/etc/…`. blk reads it (a shared library beside the model's folder is common); the note names the file so that a model that reads elsewhere on the machine does not do so unseen. Its hash is in the provenance of every output, like every file a run reads.";
    DeckFileUnreadable = "D001", Error, "deck file cannot be read",
        "`blk boom` reads `BOOM.ifiles` and every file it names (relative to the folder of `BOOM.ifiles`), and the `.blk` file a `.CS` file names (relative to the `.CS` file). The file could not be read: it does not exist, is not a regular file, or is not readable. A name `empty.xxx` means \"no such file\" and is never read. `docs/boom.md` lists the files and their order.";
    DeckMissingLine = "D002", Error, "deck file ends early",
        "A BOOM deck file holds one entry per line, in a fixed order (`docs/boom.md` lists each file's lines); blank lines and lines holding only a `!` comment are skipped. The file ended before the entry named in the message. Add the missing lines, or check that no line was merged into another.";
    DeckNotANumber = "D003", Error, "value is not a number",
        "A deck entry that must be a number holds something else. Numbers are read as Fortran reads them: an optional sign, digits with an optional decimal point, an optional exponent with `E` or `D` (`12`, `-0.5`, `.5`, `1.2E-3`, `1.2D-3`). A letter O for a zero, a unit written after the number or a missing `!` before a comment are the usual causes.";
    DeckValueOutOfRange = "D004", Error, "deck value out of range",
        "The entry is a number, but not one the deck allows there: a switch must be 0 or 1, a count a whole number in its range, a time step positive, a weight or diameter positive, direction cosines of unit length. The message says what is allowed.";
    DeckUnknownVariable = "D005", Error, "unknown dispersion variable",
        "A `.DIS` file perturbs variables by their BOOM global names: `'XBODYIC(n)'` is the initial value of state n of the `.TIME` file, n from 1 to 12 in the order x, y, z, phi, theta, psi, u, v, w, p, q, r; `'SIGMA'` and `'PSIWIND'` are the wind intensity and azimuth of the `.ATM` file. Any other name, or an index outside 1..12, is refused.";
    DeckTableNotIncreasing = "D006", Error, "table abscissae do not increase",
        "The rows of a deck table (Mach for aerodynamic coefficients, time for a thrust curve, altitude for an atmosphere) must be listed in strictly increasing order of their first value: the table is interpolated linearly between rows and held at its end values outside them.";
    DeckWrongFile = "D007", Error, "wrong file kind in BOOM.ifiles",
        "`BOOM.ifiles` names its files by position, 14 lines in the order of the report's appendix H: .CONFIG, .ATM, .MI, .BODY, .CAN, .rap, .CS, .TIME, .dis (inputs), then the _BODY.out, _FCS.out, _MISC.out and DIS.OUT outputs and the .log file. The file named on this line has the extension of another kind, usually because a line is missing or two are swapped. Write `empty.xxx` for a file that the deck does not use.";
    DeckFileRequired = "D008", Error, "deck file required",
        "A switch of the deck needs a file that `BOOM.ifiles` leaves out (`empty.xxx`): the canard switch of the `.MI` file needs a `.CAN` file, the rocket switch a `.rap` file, the flight control switch of the `.CONFIG` file a `.CS` file, a dispersion analysis a `.dis` file; the .CONFIG, .ATM, .MI, .BODY and .TIME files are always required.";
    DeckUnknownName = "D009", Error, "unknown, repeated or missing name in a deck",
        "A quoted name in a deck file must be one the file kind knows: a coefficient table of the `.BODY` or `.CAN` file (`'CX0'`, `'CNA1'`, …), `'THRUST'` in a `.rap` file, a projectile signal or a controlled parameter of a `.CS` file (`'PHI'`, `'DELTA(1)'`, `'YINJECTFORCE'`, …), each given once and, for indexed names, with an index that exists (a canard or motor of the deck). Some tables are required: `'CX0'` always, `'SLCOP'` when a normal force table is given, `'SLMAG0'` with `'CYPA'`. `docs/boom.md` lists the names.";
    DeckExtraLine = "D010", Warning, "deck line not read",
        "A deck file has value lines after its last entry. They change nothing; BOOM's Fortran reads would skip them too. Remove them, or make them comments with `!`.";
    DeckMalformedLine = "D011", Error, "malformed deck line",
        "A deck line does not have the shape its entry needs: one value where several were written (put remarks after `!`), a table row with the wrong number of values, a name without its quotes, or a quote that is not closed.";
}
