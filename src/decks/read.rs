//! The readers of each deck file kind and the checks across files.
//!
//! In: a loader and the path of `BOOM.ifiles`. Out: [`DeckRead`]. Each file is read in full
//! whatever the others hold, so one pass reports every error; the deck is built only when
//! none was found.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::deck::{
    Analysis, Atmosphere, AtmosphereModel, BodyAero, BodyCoefficient, BoomDeck, Canard,
    CanardCoefficient, Config, ControlInput, ControlOutput, ControlParameter, ControlSystem,
    DeckFiles, Dispersion, DispersionTarget, DispersionVariable, ImpactPlane, MassProperties,
    ProjectileModel, ProjectileSignal, RocketMotor, Switches, Table, TimeSettings,
};
use super::lines::{Cursor, RawTable, Token};
use super::units::{FOOT, POUND_FORCE, SLUG_FOOT2, SLUG_PER_FOOT3, mass_of_weight};
use super::{DeckLoader, DeckRead, MAX_DECK_FILE_BYTES};
use crate::base::{Code, Diagnostic, FileId, SourceFile, SourceMap, SourceOrigin, Span};

/// The entries of `BOOM.ifiles` (appendix H), in order: what the line names, the extension
/// it must have, and whether `empty.xxx` is allowed there.
const IFILES: [(&str, &str, bool); 14] = [
    ("the configuration file", ".CONFIG", false),
    ("the atmosphere file", ".ATM", false),
    ("the mass properties file", ".MI", false),
    ("the body aerodynamics file", ".BODY", false),
    ("the canard file", ".CAN", true),
    ("the rocket motor file", ".rap", true),
    ("the control system file", ".CS", true),
    ("the time and initial conditions file", ".TIME", false),
    ("the dispersion file", ".dis", true),
    ("the state history output", ".out", true),
    ("the flight control output", ".out", true),
    ("the miscellaneous output", ".out", true),
    ("the dispersion output", ".out", true),
    ("the log file", ".log", true),
];

/// The largest count a deck may give for canards, motors or FCS connections.
const MAX_PARTS: i64 = 1000;
/// The largest table a deck may give, in rows.
const MAX_ROWS: i64 = 1_000_000;
/// The largest number of `_MISC.out` columns (the list in `docs/boom.md`).
pub const MISC_COLUMNS: i64 = 24;

/// One line of `BOOM.ifiles`: the path (joined to the folder) or `None` for `empty.xxx`,
/// and where the line is.
#[derive(Clone, Debug)]
struct Named {
    path: Option<PathBuf>,
    span: Span,
}

struct Reader<'a> {
    loader: &'a dyn DeckLoader,
    sources: SourceMap,
    diagnostics: Vec<Diagnostic>,
}

pub fn read_deck(loader: &dyn DeckLoader, ifiles: &Path) -> DeckRead {
    let mut reader = Reader {
        loader,
        sources: SourceMap::new(),
        diagnostics: Vec::new(),
    };
    let deck = reader.deck(ifiles);
    let failed = reader.diagnostics.iter().any(Diagnostic::is_error);
    DeckRead {
        sources: reader.sources,
        deck: if failed { None } else { deck },
        diagnostics: reader.diagnostics,
    }
}

impl Reader<'_> {
    /// Read a file; `named_at` is where its name was written (None for `BOOM.ifiles`).
    fn load(&mut self, path: &Path, named_at: Option<Span>) -> Option<(FileId, Arc<str>)> {
        let shown = path.display().to_string();
        let bytes = match self.loader.read(path) {
            Ok(bytes) => bytes,
            Err(error) => {
                let span = match named_at {
                    Some(span) => span,
                    None => {
                        let id = self.sources.add(SourceFile::new(
                            shown.clone(),
                            SourceOrigin::Path(path.to_path_buf()),
                            Arc::from(""),
                        ));
                        Span::new(id, 0, 0)
                    }
                };
                self.diagnostics.push(
                    Diagnostic::new(
                        Code::DeckFileUnreadable,
                        format!("cannot read `{shown}`: {error}"),
                        span,
                        "this file cannot be read",
                    )
                    .with_help(
                        "names in BOOM.ifiles are relative to its folder; write empty.xxx for a file the deck does not use",
                    ),
                );
                return None;
            }
        };
        if bytes.len() > MAX_DECK_FILE_BYTES {
            let span = named_at.unwrap_or_default();
            self.diagnostics.push(Diagnostic::new(
                Code::FileTooLarge,
                format!("`{shown}` is larger than {MAX_DECK_FILE_BYTES} bytes"),
                span,
                "this file is too large",
            ));
            return None;
        }
        let (text, valid) = match String::from_utf8(bytes) {
            Ok(text) => (text, true),
            Err(error) => (
                String::from_utf8_lossy(error.as_bytes()).into_owned(),
                false,
            ),
        };
        let text: Arc<str> = Arc::from(text);
        let id = self.sources.add(SourceFile::new(
            shown.clone(),
            SourceOrigin::Path(path.to_path_buf()),
            text.clone(),
        ));
        if !valid {
            self.diagnostics.push(Diagnostic::new(
                Code::InvalidUtf8,
                format!("`{shown}` is not valid UTF-8"),
                Span::new(id, 0, 0),
                "invalid bytes were replaced by U+FFFD",
            ));
        }
        Some((id, text))
    }

    /// Read a named file with `parse`, collecting its diagnostics.
    fn parse_file<T>(
        &mut self,
        named: &Named,
        kind: &str,
        parse: impl FnOnce(&mut Cursor) -> Option<T>,
    ) -> Option<T> {
        let path = named.path.as_ref()?;
        let (id, text) = self.load(path, Some(named.span))?;
        let name = path.display().to_string();
        let mut cursor = Cursor::new(id, &name, &text);
        let value = parse(&mut cursor);
        self.diagnostics.extend(cursor.finish(kind));
        value
    }

    fn deck(&mut self, ifiles: &Path) -> Option<BoomDeck> {
        let (id, text) = self.load(ifiles, None)?;
        let folder = ifiles.parent().unwrap_or(Path::new(""));
        let name = ifiles.display().to_string();
        let mut cursor = Cursor::new(id, &name, &text);
        let mut named: Vec<Named> = Vec::with_capacity(IFILES.len());
        for (position, (what, extension, may_be_empty)) in IFILES.iter().enumerate() {
            let entry = format!("line {} naming {what} ({extension})", position + 1);
            let Some(line) = cursor.line(&entry) else {
                named.push(Named {
                    path: None,
                    span: cursor.end_span(),
                });
                continue;
            };
            let Some(token) = cursor.single(&line, &entry) else {
                named.push(Named {
                    path: None,
                    span: line.span,
                });
                continue;
            };
            let file_name = token.text;
            let is_empty = Path::new(file_name)
                .file_stem()
                .and_then(|stem| stem.to_str())
                .is_some_and(|stem| stem.eq_ignore_ascii_case("empty"));
            if is_empty {
                if !may_be_empty {
                    cursor.diagnostics.push(
                        Diagnostic::new(
                            Code::DeckFileRequired,
                            format!(
                                "BOOM needs {what}, but line {} is `{file_name}`",
                                position + 1
                            ),
                            token.span,
                            format!("expected a {extension} file here"),
                        )
                        .with_help(
                            "the .CONFIG, .ATM, .MI, .BODY and .TIME files are always required",
                        ),
                    );
                }
                named.push(Named {
                    path: None,
                    span: token.span,
                });
                continue;
            }
            if !file_name
                .to_ascii_lowercase()
                .ends_with(&extension.to_ascii_lowercase())
            {
                cursor.diagnostics.push(
                    Diagnostic::new(
                        Code::DeckWrongFile,
                        format!(
                            "line {} of BOOM.ifiles names {what}, a {extension} file, not `{file_name}`",
                            position + 1
                        ),
                        token.span,
                        format!("expected a {extension} file here"),
                    )
                    .with_help(
                        "the 14 lines name, in order: .CONFIG, .ATM, .MI, .BODY, .CAN, .rap, .CS, .TIME, .dis, then _BODY.out, _FCS.out, _MISC.out, DIS.OUT and .log; write empty.xxx for a file the deck does not use",
                    ),
                );
                named.push(Named {
                    path: None,
                    span: token.span,
                });
                continue;
            }
            named.push(Named {
                path: Some(folder.join(file_name)),
                span: token.span,
            });
        }
        self.diagnostics
            .extend(cursor.finish("BOOM.ifiles names 14 files"));

        let config = self.parse_file(&named[0], "the .CONFIG file has 3 lines", parse_config);
        let atmosphere = self.parse_file(
            &named[1],
            "the .ATM file ends after its density option",
            parse_atmosphere,
        );
        let mass = self.parse_file(&named[2], "the .MI file has 15 lines", parse_mass);
        let body = self.parse_file(
            &named[3],
            "the .BODY file ends after its last table",
            parse_body,
        );
        let canards = self.parse_file(
            &named[4],
            "the .CAN file ends after its last canard",
            parse_canards,
        );
        let rockets = self.parse_file(
            &named[5],
            "the .rap file ends after its last motor",
            parse_rockets,
        );
        // Indices of a .CS file are checked against the .CAN and .rap files when those were
        // read (none named: no canard or motor); a file that failed says nothing.
        let canard_count = match (&named[4].path, &canards) {
            (None, _) => Some(0),
            (Some(_), parsed) => parsed.as_ref().map(Vec::len),
        };
        let motor_count = match (&named[5].path, &rockets) {
            (None, _) => Some(0),
            (Some(_), parsed) => parsed.as_ref().map(Vec::len),
        };
        let loader = self.loader;
        let control = match &named[6].path {
            Some(path) => {
                let folder = path.parent().unwrap_or(Path::new("")).to_path_buf();
                let parsed =
                    self.parse_file(&named[6], "the .CS file ends after its outputs", |cursor| {
                        parse_control(cursor, canard_count, motor_count)
                    });
                parsed.and_then(|parsed| self.control_diagram(parsed, &folder, loader))
            }
            None => None,
        };
        let time = self.parse_file(&named[7], "the .TIME file has 17 lines", parse_time);
        let dispersion = self.parse_file(
            &named[8],
            "the .dis file ends after its last variable",
            parse_dispersion,
        );

        self.check_required(&named, config.as_ref(), mass.as_ref());
        if let (Some(mass), Some(rockets)) = (&mass, &rockets) {
            let propellant: f64 = rockets.iter().map(|motor| motor.0.propellant_mass).sum();
            if propellant >= mass.value.mass
                && let Some(motor) = rockets.first()
            {
                self.diagnostics.push(
                    Diagnostic::new(
                        Code::DeckValueOutOfRange,
                        "the propellant weighs as much as the whole projectile",
                        motor.1,
                        "propellant weight of the first motor",
                    )
                    .with_label(mass.weight_span, "total weight at launch")
                    .with_help("the .MI weight is the projectile at launch, motors full; the .rap gives each motor's propellant"),
                );
            }
        }

        let files = DeckFiles {
            config: named[0].path.clone()?,
            atmosphere: named[1].path.clone()?,
            mass: named[2].path.clone()?,
            body: named[3].path.clone()?,
            canards: named[4].path.clone(),
            rockets: named[5].path.clone(),
            control: named[6].path.clone(),
            time: named[7].path.clone()?,
            dispersion: named[8].path.clone(),
            body_out: named[9].path.clone(),
            fcs_out: named[10].path.clone(),
            misc_out: named[11].path.clone(),
            dis_out: named[12].path.clone(),
            log: named[13].path.clone(),
        };
        Some(BoomDeck {
            files,
            config: config?.value,
            atmosphere: atmosphere?,
            mass: mass?.value,
            body: body?,
            canards: canards.unwrap_or_default(),
            rockets: rockets
                .unwrap_or_default()
                .into_iter()
                .map(|motor| motor.0)
                .collect(),
            control,
            time: time?,
            dispersion,
        })
    }

    /// Read the `.blk` file a `.CS` file names (relative to the `.CS` folder).
    fn control_diagram(
        &mut self,
        parsed: ParsedControl,
        folder: &Path,
        loader: &dyn DeckLoader,
    ) -> Option<ControlSystem> {
        let path = folder.join(&parsed.diagram);
        let shown = path.display().to_string();
        match loader.read(&path) {
            Ok(bytes) => match String::from_utf8(bytes) {
                Ok(text) => Some(ControlSystem {
                    diagram: path,
                    diagram_text: text,
                    block: parsed.block,
                    inputs: parsed.inputs,
                    outputs: parsed.outputs,
                }),
                Err(_) => {
                    self.diagnostics.push(Diagnostic::new(
                        Code::InvalidUtf8,
                        format!("`{shown}` is not valid UTF-8"),
                        parsed.diagram_span,
                        "this file is not text",
                    ));
                    None
                }
            },
            Err(error) => {
                self.diagnostics.push(
                    Diagnostic::new(
                        Code::DeckFileUnreadable,
                        format!("cannot read `{shown}`: {error}"),
                        parsed.diagram_span,
                        "the controller's .blk file",
                    )
                    .with_help("the .blk file is named relative to the .CS file's folder"),
                );
                None
            }
        }
    }

    /// Files that a switch needs.
    fn check_required(
        &mut self,
        named: &[Named],
        config: Option<&Parsed<Config>>,
        mass: Option<&ParsedMass>,
    ) {
        let mut need = |needed: bool, index: usize, switch: Option<Span>, what: &str| {
            if needed && named[index].path.is_none() {
                let (_, extension, _) = IFILES[index];
                let mut diagnostic = Diagnostic::new(
                    Code::DeckFileRequired,
                    format!("{what} needs a {extension} file, but BOOM.ifiles names none"),
                    named[index].span,
                    format!("expected a {extension} file here"),
                )
                .with_help(format!(
                    "name the {extension} file on this line, or turn the switch off"
                ));
                if let Some(switch) = switch {
                    diagnostic = diagnostic.with_label(switch, "switched on here");
                }
                self.diagnostics.push(diagnostic);
            }
        };
        if let Some(mass) = mass {
            need(
                mass.value.switches.canards,
                4,
                Some(mass.canard_span),
                "the canard switch",
            );
            need(
                mass.value.switches.rocket,
                5,
                Some(mass.rocket_span),
                "the rocket assist switch",
            );
        }
        if let Some(config) = config {
            need(
                config.value.fcs,
                6,
                Some(config.spans[0]),
                "the flight control switch",
            );
            need(
                config.value.analysis == Analysis::Dispersion,
                8,
                Some(config.spans[1]),
                "a dispersion analysis",
            );
        }
    }
}

/// A value with the spans of some of its lines (for checks across files).
struct Parsed<T> {
    value: T,
    spans: Vec<Span>,
}

/// A number line with its span.
fn spanned_number(cursor: &mut Cursor, what: &str) -> Option<(f64, Span)> {
    let line = cursor.line(what)?;
    let token = cursor.single(&line, what)?;
    let value = cursor.parse_number(token, what)?;
    Some((value, token.span))
}

/// A number that must be positive.
fn positive(cursor: &mut Cursor, what: &str) -> Option<f64> {
    let (value, span) = spanned_number(cursor, what)?;
    if value <= 0.0 {
        cursor.out_of_range(span, what, "a positive number", None);
        return None;
    }
    Some(value)
}

/// A whole number with its span.
fn spanned_integer(cursor: &mut Cursor, what: &str, low: i64, high: i64) -> Option<(i64, Span)> {
    let (value, span) = spanned_number(cursor, what)?;
    let value = cursor.whole(value, span, what, low, high)?;
    Some((value, span))
}

/// Three stations in ft, returned in m.
fn stations(cursor: &mut Cursor, what: &str) -> Option<[f64; 3]> {
    let sl = cursor.number(&format!("the stationline of {what} (ft)"));
    let bl = cursor.number(&format!("the buttline of {what} (ft)"));
    let wl = cursor.number(&format!("the waterline of {what} (ft)"));
    Some([sl? * FOOT, bl? * FOOT, wl? * FOOT])
}

/// Six inertia entries (ixx, iyy, izz, ixy, ixz, iyz) in slug·ft², returned as the
/// symmetric matrix in kg·m²; `require_definite` checks that it is positive definite.
fn inertia(cursor: &mut Cursor, what: &str, require_definite: bool) -> Option<[[f64; 3]; 3]> {
    let names = ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"];
    let mut values = [0.0; 6];
    let mut first_span = None;
    let mut ok = true;
    for (value, name) in values.iter_mut().zip(names) {
        match spanned_number(cursor, &format!("the {name} of {what} (slug*ft^2)")) {
            Some((number, span)) => {
                *value = number * SLUG_FOOT2;
                first_span.get_or_insert(span);
            }
            None => ok = false,
        }
    }
    if !ok {
        return None;
    }
    let [ixx, iyy, izz, ixy, ixz, iyz] = values;
    let matrix = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]];
    let minor2 = ixx * iyy - ixy * ixy;
    let det = ixx * (iyy * izz - iyz * iyz) - ixy * (ixy * izz - iyz * ixz)
        + ixz * (ixy * iyz - iyy * ixz);
    let definite = ixx > 0.0 && minor2 > 0.0 && det > 0.0;
    let non_negative = ixx >= 0.0 && iyy >= 0.0 && izz >= 0.0 && minor2 >= 0.0 && det >= 0.0;
    if (require_definite && !definite) || !non_negative {
        let expected = if require_definite {
            "a positive definite inertia matrix"
        } else {
            "a positive semi-definite inertia matrix"
        };
        cursor.out_of_range(
            first_span.unwrap_or_default(),
            &format!("the inertia of {what}"),
            expected,
            Some("the six entries ixx, iyy, izz, ixy, ixz, iyz make the symmetric matrix of equation 5".to_string()),
        );
        return None;
    }
    Some(matrix)
}

/// `.CONFIG` (appendix E): IBMODEL, IFCS, IANALTYPE.
fn parse_config(cursor: &mut Cursor) -> Option<Parsed<Config>> {
    let model = spanned_number(cursor, "the physical projectile model type, IBMODEL");
    let fcs = spanned_integer(cursor, "the fcs configuration, IFCS", 0, 1);
    let analysis = spanned_integer(cursor, "the analysis type, IANALTYPE", 0, 1);
    let (model, model_span) = model?;
    if model != 1.0 {
        cursor.diagnostics.push(
            Diagnostic::new(
                Code::DeckValueOutOfRange,
                "the physical projectile model type, IBMODEL, must be 1",
                model_span,
                "expected 1, the rigid projectile",
            )
            .with_help("the rigid 6-DOF projectile of §2.1 is the only model BOOM describes"),
        );
        return None;
    }
    let (fcs, fcs_span) = fcs?;
    let (analysis, analysis_span) = analysis?;
    Some(Parsed {
        value: Config {
            model: ProjectileModel::Rigid,
            fcs: fcs == 1,
            analysis: if analysis == 1 {
                Analysis::Dispersion
            } else {
                Analysis::Time
            },
        },
        spans: vec![fcs_span, analysis_span],
    })
}

/// `.ATM` (appendix D), and our lines for the constant and table options.
fn parse_atmosphere(cursor: &mut Cursor) -> Option<Atmosphere> {
    let sigma = cursor.number("the atmospheric wind intensity (m/s), SIGMA");
    let psi = cursor.number("the atmospheric wind azimuthal angle (rad), PSIWIND");
    let flag = cursor.integer(
        "the atmospheric density flag (0=constant,1=eqn,2=table)",
        0,
        2,
    );
    let model = match flag? {
        0 => {
            let density = positive(cursor, "the constant air density (slug/ft^3)");
            let sound = positive(cursor, "the constant speed of sound (ft/s)");
            AtmosphereModel::Constant {
                density: density? * SLUG_PER_FOOT3,
                sound_speed: sound? * FOOT,
            }
        }
        1 => AtmosphereModel::Standard,
        _ => {
            let count = cursor.integer("the number of atmosphere table rows", 1, MAX_ROWS)?;
            let raw = cursor.table_rows("the atmosphere table", count as usize, "altitude", 2)?;
            let RawTable { x, columns } = raw;
            let mut columns = columns.into_iter();
            let density = columns.next()?;
            let sound = columns.next()?;
            AtmosphereModel::Table {
                altitude: x.iter().map(|h| h * FOOT).collect(),
                density: density.iter().map(|rho| rho * SLUG_PER_FOOT3).collect(),
                sound_speed: sound.iter().map(|a| a * FOOT).collect(),
            }
        }
    };
    Some(Atmosphere {
        wind_intensity: sigma?,
        wind_azimuth: psi?,
        model,
    })
}

struct ParsedMass {
    value: MassProperties,
    weight_span: Span,
    canard_span: Span,
    rocket_span: Span,
}

/// `.MI` (appendix C).
fn parse_mass(cursor: &mut Cursor) -> Option<ParsedMass> {
    let weight = spanned_number(cursor, "the total weight of the projectile (lbf)");
    let weight = match weight {
        Some((value, span)) if value <= 0.0 => {
            cursor.out_of_range(
                span,
                "the total weight of the projectile",
                "a positive number",
                None,
            );
            None
        }
        other => other,
    };
    let cg = stations(cursor, "the c.g.");
    let inertia = inertia(cursor, "the projectile", true);
    let aero = cursor.switch("the body aerodynamic flag (0=off,1=on)");
    let gravity = cursor.switch("the gravity flag (0=off,1=on)");
    let canards = spanned_integer(cursor, "the canards flag (0=off,1=on)", 0, 1);
    let injection = cursor.switch("the force injection flag (0=off,1=on)");
    let rocket = spanned_integer(cursor, "the rocket assist flag (0=off,1=on)", 0, 1);
    let (weight, weight_span) = weight?;
    let (canards, canard_span) = canards?;
    let (rocket, rocket_span) = rocket?;
    Some(ParsedMass {
        value: MassProperties {
            mass: mass_of_weight(weight),
            cg: cg?,
            inertia: inertia?,
            switches: Switches {
                body_aero: aero?,
                gravity: gravity?,
                canards: canards == 1,
                injection: injection?,
                rocket: rocket == 1,
            },
        },
        weight_span,
        canard_span,
        rocket_span,
    })
}

/// A table header `'NAME' n`: the name token and the row count.
fn table_header<'a>(cursor: &mut Cursor<'a>, what: &str) -> Option<(Token<'a>, usize)> {
    let line = cursor.line(what)?;
    let [name, count] = line.tokens.as_slice() else {
        cursor.diagnostics.push(
            Diagnostic::new(
                Code::DeckMalformedLine,
                format!("expected {what}: a quoted name and a row count"),
                line.span,
                "expected `'NAME' n` here",
            )
            .with_help(
                "a table starts with its name in quotes and its number of rows, e.g. 'CX0' 12",
            ),
        );
        return None;
    };
    let name = cursor.quoted(*name, what)?;
    let rows = cursor.parse_number(*count, &format!("the row count of table {}", name.text))?;
    let rows = cursor.whole(
        rows,
        count.span,
        &format!("the row count of table {}", name.text),
        1,
        MAX_ROWS,
    )?;
    Some((name, rows as usize))
}

/// Tables read by name, each with the span of its header.
type NamedTables<C> = BTreeMap<C, (Table, Span)>;

/// `count` named tables of one column each, by the coefficient `lookup` finds for a name;
/// unknown and repeated names are reported (their rows are still read, to stay in step).
/// Gives the tables read and whether all were; `None` when the file could not be followed
/// (a header that is not one).
fn named_tables<C: Ord + Copy>(
    cursor: &mut Cursor,
    count: usize,
    owner: &str,
    lookup: impl Fn(&str) -> Option<C>,
    known: &str,
) -> Option<(NamedTables<C>, bool)> {
    let mut tables: NamedTables<C> = BTreeMap::new();
    let mut ok = true;
    for index in 0..count {
        let what = format!("the header of table {} of {owner}", index + 1);
        let (name, rows) = table_header(cursor, &what)?;
        let label = format!("table '{}'", name.text);
        let raw = cursor.table_rows(&label, rows, "Mach", 1);
        let Some(coefficient) = lookup(name.text) else {
            cursor.diagnostics.push(
                Diagnostic::new(
                    Code::DeckUnknownName,
                    format!("unknown table '{}' in {owner}", name.text),
                    name.span,
                    "not a table this file knows",
                )
                .with_help(format!("the tables are {known}")),
            );
            ok = false;
            continue;
        };
        if let Some((_, first)) = tables.get(&coefficient) {
            let first = *first;
            cursor.diagnostics.push(
                Diagnostic::new(
                    Code::DeckUnknownName,
                    format!("table '{}' is given twice in {owner}", name.text),
                    name.span,
                    "given again here",
                )
                .with_label(first, "first given here"),
            );
            ok = false;
            continue;
        }
        match raw {
            Some(RawTable { x, mut columns }) => {
                let y = columns.pop().unwrap_or_default();
                tables.insert(coefficient, (Table { x, y }, name.span));
            }
            None => ok = false,
        }
    }
    Some((tables, ok))
}

/// `.BODY` (our format, `docs/boom.md`).
fn parse_body(cursor: &mut Cursor) -> Option<BodyAero> {
    let diameter = positive(cursor, "the reference diameter (ft), D");
    let fins = cursor.integer("the number of body fins (nd), NF", 0, 64);
    let count = spanned_integer(
        cursor,
        "the number of coefficient tables (nd)",
        1,
        BodyCoefficient::ALL.len() as i64,
    );
    let list_span = count.map(|(_, span)| span).unwrap_or(cursor.end_span());
    let known: Vec<&str> = BodyCoefficient::ALL.iter().map(|c| c.deck_name()).collect();
    let (tables, mut ok) = named_tables(
        cursor,
        count?.0 as usize,
        "the .BODY file",
        BodyCoefficient::from_deck_name,
        &known.join(", "),
    )?;
    let mut require =
        |cursor: &mut Cursor, needed: bool, coefficient: BodyCoefficient, why: &str| {
            if needed && !tables.contains_key(&coefficient) {
                cursor.diagnostics.push(
                    Diagnostic::new(
                        Code::DeckUnknownName,
                        format!("the .BODY file has no table '{}'", coefficient.deck_name()),
                        list_span,
                        format!("'{}' is not among these tables", coefficient.deck_name()),
                    )
                    .with_help(why.to_string()),
                );
                ok = false;
            }
        };
    require(
        cursor,
        true,
        BodyCoefficient::Cx0,
        "the axial force table 'CX0' is always required",
    );
    let normal = [
        BodyCoefficient::Cy0,
        BodyCoefficient::Cz0,
        BodyCoefficient::Cna1,
        BodyCoefficient::Cna3,
        BodyCoefficient::Cng3,
    ]
    .iter()
    .any(|c| tables.contains_key(c));
    require(
        cursor,
        normal,
        BodyCoefficient::SlCop,
        "a normal or side force table needs 'SLCOP', the station of the centre of pressure, where it acts",
    );
    require(
        cursor,
        tables.contains_key(&BodyCoefficient::Cypa),
        BodyCoefficient::SlMag0,
        "the Magnus force table 'CYPA' needs 'SLMAG0', the station of the Magnus centre",
    );
    if !ok {
        return None;
    }
    let tables = tables
        .into_iter()
        .map(|(coefficient, (table, _))| {
            let table = if coefficient.is_station() {
                Table {
                    x: table.x,
                    y: table.y.iter().map(|v| v * FOOT).collect(),
                }
            } else {
                table
            };
            (coefficient, table)
        })
        .collect();
    Some(BodyAero {
        diameter: diameter? * FOOT,
        fin_count: fins? as u32,
        tables,
    })
}

/// `.CAN` (our format).
fn parse_canards(cursor: &mut Cursor) -> Option<Vec<Canard>> {
    let count = cursor.integer("the number of canards (nd), NCAN", 0, MAX_PARTS)?;
    let known: Vec<&str> = CanardCoefficient::ALL
        .iter()
        .map(|c| c.deck_name())
        .collect();
    let mut canards = Vec::new();
    let mut ok = true;
    for index in 1..=count {
        let owner = format!("canard {index}");
        let point = stations(cursor, &format!("the computation point of {owner}"));
        let azimuth = cursor.number(&format!("the azimuth angle of {owner} (rad)"));
        let sweep = cursor.number(&format!("the sweep angle of {owner} (rad)"));
        let area = positive(cursor, &format!("the reference area of {owner} (ft^2)"));
        let delta = cursor.number(&format!(
            "the pitch angle of {owner} when not controlled (rad)"
        ));
        let tables = cursor
            .integer(
                &format!("the number of coefficient tables of {owner}"),
                0,
                6,
            )
            .and_then(|tables| {
                named_tables(
                    cursor,
                    tables as usize,
                    &owner,
                    CanardCoefficient::from_deck_name,
                    &known.join(", "),
                )
            })
            .and_then(|(tables, ok)| ok.then_some(tables));
        match (point, azimuth, sweep, area, delta, tables) {
            (Some(point), Some(azimuth), Some(sweep), Some(area), Some(delta), Some(tables)) => {
                canards.push(Canard {
                    point,
                    azimuth,
                    sweep,
                    area: area * FOOT * FOOT,
                    delta,
                    tables: tables
                        .into_iter()
                        .map(|(c, (table, _))| (c, table))
                        .collect(),
                });
            }
            _ => {
                ok = false;
                if cursor.at_end() {
                    break;
                }
            }
        }
    }
    ok.then_some(canards)
}

/// `.rap` (our format): each motor with the span of its propellant weight.
fn parse_rockets(cursor: &mut Cursor) -> Option<Vec<(RocketMotor, Span)>> {
    let count = cursor.integer("the number of rocket motors (nd), NRAP", 0, MAX_PARTS)?;
    let mut motors = Vec::new();
    let mut ok = true;
    for index in 1..=count {
        let owner = format!("motor {index}");
        let point = stations(cursor, &format!("the thrust point of {owner}"));
        let mut direction = [0.0; 3];
        let mut direction_ok = true;
        let mut direction_span = None;
        for (axis, name) in ["NRX", "NRY", "NRZ"].iter().enumerate() {
            match spanned_number(cursor, &format!("the direction cosine {name} of {owner}")) {
                Some((value, span)) => {
                    direction[axis] = value;
                    direction_span.get_or_insert(span);
                }
                None => direction_ok = false,
            }
        }
        if direction_ok {
            let length = direction.iter().map(|c| c * c).sum::<f64>().sqrt();
            if (length - 1.0).abs() > 1e-3 {
                cursor.out_of_range(
                    direction_span.unwrap_or_default(),
                    &format!("the direction cosines of {owner}"),
                    "of unit length",
                    Some(format!("the vector (NRX, NRY, NRZ) has length {length:.6}")),
                );
                direction_ok = false;
            }
        }
        let amplification = cursor.number(&format!(
            "the thrust amplification factor of {owner} (nd), AT"
        ));
        let propellant = spanned_number(cursor, &format!("the propellant weight of {owner} (lbf)"));
        let propellant = match propellant {
            Some((value, span)) if value < 0.0 => {
                cursor.out_of_range(
                    span,
                    &format!("the propellant weight of {owner}"),
                    "zero or positive",
                    None,
                );
                None
            }
            other => other,
        };
        let propellant_cg = stations(cursor, &format!("the propellant c.g. of {owner}"));
        let propellant_inertia = inertia(cursor, &format!("the propellant of {owner}"), false);
        let thrust = cursor
            .integer(
                &format!("the number of thrust table rows of {owner}"),
                1,
                MAX_ROWS,
            )
            .and_then(|rows| {
                cursor.table_rows(
                    &format!("the thrust table of {owner}"),
                    rows as usize,
                    "time",
                    1,
                )
            });
        match (
            point,
            direction_ok,
            amplification,
            propellant,
            propellant_cg,
            propellant_inertia,
            thrust,
        ) {
            (
                Some(point),
                true,
                Some(amplification),
                Some((weight, span)),
                Some(cg),
                Some(inertia),
                Some(thrust),
            ) => {
                let RawTable { x, mut columns } = thrust;
                let y = columns.pop().unwrap_or_default();
                motors.push((
                    RocketMotor {
                        point,
                        direction,
                        amplification,
                        propellant_mass: mass_of_weight(weight),
                        propellant_cg: cg,
                        propellant_inertia: inertia,
                        thrust: Table {
                            x,
                            y: y.iter().map(|t| t * POUND_FORCE).collect(),
                        },
                    },
                    span,
                ));
            }
            _ => {
                ok = false;
                if cursor.at_end() {
                    break;
                }
            }
        }
    }
    ok.then_some(motors)
}

/// `.CS` as read, before its `.blk` file is.
struct ParsedControl {
    diagram: String,
    diagram_span: Span,
    block: String,
    inputs: Vec<ControlInput>,
    outputs: Vec<ControlOutput>,
}

/// True for a name the language accepts as a block or port name (ASCII subset).
fn is_identifier(text: &str) -> bool {
    let mut chars = text.chars();
    chars
        .next()
        .is_some_and(|first| first.is_ascii_alphabetic() || first == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A `'NAME' port` connection line; `kind` names the list in messages.
fn connection<'a>(cursor: &mut Cursor<'a>, what: &str) -> Option<(Token<'a>, Token<'a>)> {
    let line = cursor.line(what)?;
    let [name, port] = line.tokens.as_slice() else {
        cursor.diagnostics.push(
            Diagnostic::new(
                Code::DeckMalformedLine,
                format!("expected {what}: a quoted name and a port"),
                line.span,
                "expected `'NAME' port` here",
            )
            .with_help("e.g. 'PHI' phi"),
        );
        return None;
    };
    let name = cursor.quoted(*name, what)?;
    if port.quoted || !is_identifier(port.text) {
        cursor.diagnostics.push(Diagnostic::new(
            Code::DeckMalformedLine,
            format!(
                "expected a port name of the controller block, found `{}`",
                port.text
            ),
            port.span,
            "not a port name",
        ));
        return None;
    }
    Some((name, *port))
}

/// `.CS` (our format).
fn parse_control(
    cursor: &mut Cursor,
    canards: Option<usize>,
    motors: Option<usize>,
) -> Option<ParsedControl> {
    let diagram = cursor
        .line("the .blk file holding the controller")
        .and_then(|line| cursor.single(&line, "the .blk file holding the controller"));
    let block = cursor
        .line("the name of the controller block")
        .and_then(|line| cursor.single(&line, "the name of the controller block"));
    if let Some(block) = block
        && (block.quoted || !is_identifier(block.text))
    {
        cursor.diagnostics.push(Diagnostic::new(
            Code::DeckMalformedLine,
            format!("expected the name of a block, found `{}`", block.text),
            block.span,
            "not a block name",
        ));
    }
    let mut ok = true;
    let mut inputs = Vec::new();
    let input_count = cursor.integer("the number of controller inputs", 0, MAX_PARTS)?;
    for index in 1..=input_count {
        let what = format!("controller input {index}");
        let Some((name, port)) = connection(cursor, &what) else {
            ok = false;
            continue;
        };
        match ProjectileSignal::from_deck_name(name.text) {
            Some(signal) => inputs.push(ControlInput {
                signal,
                port: port.text.to_string(),
            }),
            None => {
                cursor.diagnostics.push(
                    Diagnostic::new(
                        Code::DeckUnknownName,
                        format!("unknown projectile signal '{}'", name.text),
                        name.span,
                        "not a signal of the projectile",
                    )
                    .with_help("signals are 'TIME', the states 'X' … 'R', their rates 'XDOT' … 'RDOT', 'MACH', 'VA', 'ALPHA', 'BETA', 'ALPHAT', 'QBAR', 'RHO', 'SOUND', 'MASS', 'SLCG', 'BLCG', 'WLCG'"),
                );
                ok = false;
            }
        }
    }
    let mut outputs: Vec<ControlOutput> = Vec::new();
    let mut output_spans: Vec<Span> = Vec::new();
    let output_count = cursor.integer("the number of controller outputs", 0, MAX_PARTS)?;
    for index in 1..=output_count {
        let what = format!("controller output {index}");
        let Some((name, port)) = connection(cursor, &what) else {
            ok = false;
            continue;
        };
        let parameter = ControlParameter::from_deck_name(name.text);
        let problem = match parameter {
            None => Some(("not a parameter a controller may drive".to_string(),
                "parameters are 'DELTA(i)', 'THRUSTAMP(i)', 'XINJECTFORCE', 'YINJECTFORCE', 'ZINJECTFORCE', 'LINJECTMOMENT', 'MINJECTMOMENT', 'NINJECTMOMENT', 'AEROFLAG', 'GRAVITYFLAG', 'CANARDFLAG', 'INJECTFLAG', 'ROCKETFLAG'".to_string())),
            Some(ControlParameter::CanardDelta(i)) if canards.is_some_and(|n| i >= n) => Some((
                format!("the deck has {} canard(s)", canards.unwrap_or(0)),
                "DELTA(i) drives canard i of the .CAN file, counted from 1".to_string(),
            )),
            Some(ControlParameter::ThrustAmplification(i)) if motors.is_some_and(|n| i >= n) => Some((
                format!("the deck has {} motor(s)", motors.unwrap_or(0)),
                "THRUSTAMP(i) drives motor i of the .rap file, counted from 1".to_string(),
            )),
            _ => None,
        };
        if let Some((label, help)) = problem {
            cursor.diagnostics.push(
                Diagnostic::new(
                    Code::DeckUnknownName,
                    format!("unknown controlled parameter '{}'", name.text),
                    name.span,
                    label,
                )
                .with_help(help),
            );
            ok = false;
            continue;
        }
        let Some(parameter) = parameter else { continue };
        if let Some(first) = outputs.iter().position(|o| o.parameter == parameter) {
            cursor.diagnostics.push(
                Diagnostic::new(
                    Code::DeckUnknownName,
                    format!("'{}' is driven twice", name.text),
                    name.span,
                    "driven again here",
                )
                .with_label(output_spans[first], "first driven here"),
            );
            ok = false;
            continue;
        }
        outputs.push(ControlOutput {
            parameter,
            port: port.text.to_string(),
        });
        output_spans.push(name.span);
    }
    let diagram = diagram?;
    let block = block?;
    (ok && is_identifier(block.text) && !block.quoted).then(|| ParsedControl {
        diagram: diagram.text.to_string(),
        diagram_span: diagram.span,
        block: block.text.to_string(),
        inputs,
        outputs,
    })
}

/// `.TIME` (appendix B).
fn parse_time(cursor: &mut Cursor) -> Option<TimeSettings> {
    let t0 = cursor.number("the initial time (sec), TINITIAL");
    let tf = spanned_number(cursor, "the final integration time (sec), TFINAL");
    let dt = positive(cursor, "the integration time step (sec), DT");
    let skip = cursor.integer(
        "the time history output skip parameter (nd), ITOUTSKIP",
        1,
        i64::from(u32::MAX),
    );
    let misc = cursor.integer(
        "the number of misc. simulation outputs (nd), NOTHER",
        0,
        MISC_COLUMNS,
    );
    // The scale of each state from the file's units to SI: ft, rad, ft/s, rad/s.
    let scales = [
        FOOT, FOOT, FOOT, 1.0, 1.0, 1.0, FOOT, FOOT, FOOT, 1.0, 1.0, 1.0,
    ];
    let descriptions = [
        "the initial x inertial position (ft), x",
        "the initial y inertial position (ft), y",
        "the initial z inertial position (ft), z",
        "the initial roll angle (rad), phi",
        "the initial pitch angle (rad), theta",
        "the initial yaw angle (rad), psi",
        "the initial x body velocity (ft/s), u",
        "the initial y body velocity (ft/s), v",
        "the initial z body velocity (ft/s), w",
        "the initial roll rate (r/s), p",
        "the initial pitch rate (r/s), q",
        "the initial yaw rate (r/s), r",
    ];
    let mut state = [0.0; 12];
    let mut ok = true;
    for ((value, scale), what) in state.iter_mut().zip(scales).zip(descriptions) {
        match cursor.number(what) {
            Some(number) => *value = number * scale,
            None => ok = false,
        }
    }
    let (t0, (tf, tf_span)) = (t0?, tf?);
    if tf <= t0 {
        cursor.out_of_range(
            tf_span,
            "the final integration time, TFINAL",
            "later than TINITIAL",
            None,
        );
        return None;
    }
    ok.then_some(TimeSettings {
        t_initial: t0,
        t_final: tf,
        dt: dt?,
        output_skip: skip? as u32,
        misc_outputs: misc? as u32,
        initial_state: state,
    })
}

/// `.dis` (appendix I).
fn parse_dispersion(cursor: &mut Cursor) -> Option<Dispersion> {
    let plane = cursor.integer(
        "the dispersion type (nd, 0=vertical plane, 1=horizontal plane)",
        0,
        1,
    );
    let value = cursor.number("the dispersion impact value (ft)");
    let runs = cursor.integer("the number of dispersion points (nd)", 1, MAX_ROWS);
    let count = cursor.integer("the number of dispersion parameters (nd)", 0, MAX_PARTS);
    let (Some(runs), Some(count)) = (runs, count) else {
        return None;
    };
    let mut ok = true;
    let mut variables: Vec<DispersionVariable> = Vec::new();
    let mut spans: Vec<Span> = Vec::new();
    for index in 1..=count {
        let what = format!("the name of dispersion variable {index}");
        let name = cursor.name(&what);
        let target = name.and_then(|name| {
            let target = dispersion_target(name.text);
            if target.is_none() {
                let help = if name.text.to_ascii_uppercase().starts_with("XBODYIC") {
                    "XBODYIC(n) is the initial value of state n, from 1 to 12: x, y, z, phi, theta, psi, u, v, w, p, q, r"
                } else {
                    "the variables are 'XBODYIC(1)' … 'XBODYIC(12)' (initial states), 'SIGMA' and 'PSIWIND' (wind)"
                };
                cursor.diagnostics.push(
                    Diagnostic::new(
                        Code::DeckUnknownVariable,
                        format!("unknown dispersion variable '{}'", name.text),
                        name.span,
                        "no such variable",
                    )
                    .with_help(help),
                );
            }
            target.map(|target| (target, name.span))
        });
        let scale = target
            .map(|(target, _)| perturbation_scale(target))
            .unwrap_or(1.0);
        let mut perturbations = Vec::new();
        for run in 1..=runs {
            if cursor.at_end() {
                // Reported once as a missing line; the rest cannot be read either.
                cursor.line(&format!(
                    "perturbation {run} of dispersion variable {index}"
                ));
                return None;
            }
            match cursor.number(&format!(
                "perturbation {run} of dispersion variable {index}"
            )) {
                Some(value) => perturbations.push(value * scale),
                None => ok = false,
            }
        }
        let Some((target, span)) = target else {
            ok = false;
            continue;
        };
        if let Some(first) = variables.iter().position(|v| v.target == target) {
            cursor.diagnostics.push(
                Diagnostic::new(
                    Code::DeckUnknownName,
                    "a dispersion variable is given twice",
                    span,
                    "given again here",
                )
                .with_label(spans[first], "first given here"),
            );
            ok = false;
            continue;
        }
        variables.push(DispersionVariable {
            target,
            perturbations,
        });
        spans.push(span);
    }
    let plane = match plane? {
        0 => ImpactPlane::Vertical {
            downrange: value? * FOOT,
        },
        _ => ImpactPlane::Horizontal {
            height: value? * FOOT,
        },
    };
    ok.then_some(Dispersion {
        plane,
        runs: runs as usize,
        variables,
    })
}

/// The variable a `.dis` name perturbs.
fn dispersion_target(name: &str) -> Option<DispersionTarget> {
    let upper = name.trim().to_ascii_uppercase();
    match upper.as_str() {
        "SIGMA" => return Some(DispersionTarget::WindIntensity),
        "PSIWIND" => return Some(DispersionTarget::WindAzimuth),
        _ => {}
    }
    let index: usize = upper
        .strip_prefix("XBODYIC(")?
        .strip_suffix(')')?
        .trim()
        .parse()
        .ok()?;
    (1..=12)
        .contains(&index)
        .then(|| DispersionTarget::InitialState(index - 1))
}

/// From the `.dis` file's units (those of the `.TIME` line the variable perturbs, m/s for
/// SIGMA) to SI.
fn perturbation_scale(target: DispersionTarget) -> f64 {
    match target {
        DispersionTarget::InitialState(index) if index < 3 || (6..9).contains(&index) => FOOT,
        _ => 1.0,
    }
}
