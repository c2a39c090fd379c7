//! The syntax tree: what the text says, with a span on every node. Names are plain strings
//! here; `resolve` binds them. Recovery leaves `Error` nodes that later stages skip silently.

use crate::base::Span;

/// A name with its span.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    /// The name as written.
    pub name: String,
    /// Where it was written.
    pub span: Span,
}

/// `///` lines attached to the next item or statement, leading `///` and one space removed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Doc {
    /// The lines, without their newline.
    pub lines: Vec<String>,
}

impl Doc {
    /// The documentation as one Markdown text.
    pub fn text(&self) -> String {
        self.lines.join("\n")
    }
}

/// One parsed file.
#[derive(Clone, Debug, PartialEq)]
pub struct File {
    /// The `//!` lines at the top.
    pub doc: Doc,
    /// Items in source order (including `Item::Error` where recovery skipped text).
    pub items: Vec<Item>,
    /// The whole file.
    pub span: Span,
}

impl File {
    /// Visit every expression of the file (constants, block statements, studies), children
    /// after parents, without recursion (nesting depth is bounded by the lexer anyway).
    pub fn for_each_expr(&self, f: &mut dyn FnMut(&Expr)) {
        let mut stack: Vec<&Expr> = Vec::new();
        for item in &self.items {
            match item {
                Item::Const(constant) => stack.push(&constant.value),
                Item::Block(block) => {
                    for stmt in &block.body {
                        match stmt {
                            Stmt::Decl(decl) => stack.extend(decl.value.iter()),
                            Stmt::Der { value, .. } => stack.push(value),
                            Stmt::Assign { target, value, .. } => {
                                stack.push(target);
                                stack.push(value);
                            }
                            Stmt::Warn { cond, message, .. } => {
                                stack.push(cond);
                                stack.extend(message.iter());
                            }
                            Stmt::Error(_) => {}
                        }
                    }
                }
                Item::Use(_) | Item::Study(_) | Item::Error(_) => {}
            }
            while let Some(expr) = stack.pop() {
                f(expr);
                expr.for_each_child(&mut |child| stack.push(child));
            }
        }
    }
}

impl Expr {
    /// Visit the direct sub-expressions.
    pub fn for_each_child<'a>(&'a self, f: &mut dyn FnMut(&'a Expr)) {
        match &self.kind {
            ExprKind::Field { base, .. } => f(base),
            ExprKind::Index { base, indices } => {
                f(base);
                indices.iter().for_each(f);
            }
            ExprKind::Call { args, .. } => args.iter().for_each(|arg| f(&arg.value)),
            ExprKind::Unary { operand, .. } | ExprKind::Paren(operand) => f(operand),
            ExprKind::Compare { lhs, rhs, .. } | ExprKind::Range { lo: lhs, hi: rhs } => {
                f(lhs);
                f(rhs);
            }
            ExprKind::Chain { first, rest } => {
                f(first);
                rest.iter().for_each(|(_, _, operand)| f(operand));
            }
            ExprKind::If {
                cond,
                then,
                otherwise,
            } => {
                f(cond);
                f(then);
                f(otherwise);
            }
            ExprKind::Vector(elements) => elements.iter().for_each(f),
            ExprKind::Matrix(rows) => rows.iter().flatten().for_each(f),
            ExprKind::WithUnit { value, .. } => f(value),
            ExprKind::Comprehension { body, iter, .. } => {
                f(body);
                f(iter);
            }
            ExprKind::Number { .. }
            | ExprKind::Bool(_)
            | ExprKind::Str(_)
            | ExprKind::Name(_)
            | ExprKind::Error => {}
        }
    }
}

/// A top-level item.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// `use …`
    Use(Use),
    /// `const NAME: unit = value`
    Const(Const),
    /// `block …` or `native block …`
    Block(Block),
    /// `sim NAME { … }` or `dispersion NAME { … }`
    Study(Study),
    /// Text the parser skipped after a syntax error.
    Error(Span),
}

/// `use grv::GrvJ2`, `use grv::{A, B}`, `use grv::*`, `use grv`, `use "./other.blk"`.
#[derive(Clone, Debug, PartialEq)]
pub struct Use {
    /// Library module or file.
    pub source: UseSource,
    /// Which names.
    pub names: UseNames,
    /// The whole statement.
    pub span: Span,
}

/// What a `use` imports from.
#[derive(Clone, Debug, PartialEq)]
pub enum UseSource {
    /// A standard-library module by name (`grv`).
    Module(Ident),
    /// A file, relative to the importing file; the span covers the string literal.
    File {
        /// The path as written (escapes processed).
        path: String,
        /// The string literal.
        span: Span,
    },
}

/// Which names a `use` brings into scope.
#[derive(Clone, Debug, PartialEq)]
pub enum UseNames {
    /// `::*` or nothing: every item of the module or file.
    All,
    /// `::{A, B}` or `::A`.
    Some(Vec<Ident>),
}

/// `const NAME [: type] = value`.
#[derive(Clone, Debug, PartialEq)]
pub struct Const {
    /// `///` documentation.
    pub doc: Doc,
    /// The constant's name.
    pub name: Ident,
    /// Declared type, if any.
    pub ty: Option<TypeExpr>,
    /// Its value (a constant expression).
    pub value: Expr,
    /// The whole item.
    pub span: Span,
}

/// A block definition (a SuperBlock).
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// `///` documentation.
    pub doc: Doc,
    /// `native block`: interface of a primitive implemented in Rust.
    pub native: bool,
    /// The block's name.
    pub name: Ident,
    /// Unit parameters: `block Lag<U>`.
    pub unit_params: Vec<Ident>,
    /// Statements, in source order (their order has no meaning).
    pub body: Vec<Stmt>,
    /// The whole item.
    pub span: Span,
}

/// A statement of a block body.
#[derive(Clone, Debug, PartialEq)]
pub enum Stmt {
    /// `param`, `in`, `out`, `state`, `let`: a declared name.
    Decl(Decl),
    /// `der x = e`
    Der {
        /// The state.
        state: Ident,
        /// Its derivative.
        value: Expr,
        /// The statement.
        span: Span,
    },
    /// `target = value`: an output equation, a connection to a child input, or an instance
    /// (when the value instantiates a block); `resolve` tells which.
    Assign {
        /// Left side (a name or `instance.port`, possibly indexed).
        target: Expr,
        /// Right side.
        value: Expr,
        /// `///` documentation (meaningful for instances).
        doc: Doc,
        /// The statement.
        span: Span,
    },
    /// `warn when cond, "message"`: a run-time warning, reported once per run at the first
    /// accepted step where `cond` holds.
    Warn {
        /// The keyword before `when` (`warn`; `resolve` rejects any other).
        key: Ident,
        /// The condition.
        cond: Expr,
        /// The message (a string literal; `resolve` checks).
        message: Option<Expr>,
        /// The statement.
        span: Span,
    },
    /// Text the parser skipped after a syntax error.
    Error(Span),
}

/// What kind of name a declaration introduces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeclKind {
    /// `param`: constant for a run.
    Param,
    /// `in`: input port.
    Input,
    /// `out`: output port.
    Output,
    /// `state`: integrated state.
    State,
    /// `let`: a named intermediate signal.
    Let,
}

impl DeclKind {
    /// The keyword.
    pub fn keyword(self) -> &'static str {
        match self {
            DeclKind::Param => "param",
            DeclKind::Input => "in",
            DeclKind::Output => "out",
            DeclKind::State => "state",
            DeclKind::Let => "let",
        }
    }
}

/// `param g: m/s^2 = 9.81 m/s^2`, `in u: U = 0 U`, `out y: U from [u]`, `state x: m = 0 m`,
/// `let a = b * c`.
#[derive(Clone, Debug, PartialEq)]
pub struct Decl {
    /// `///` documentation.
    pub doc: Doc,
    /// Which keyword.
    pub kind: DeclKind,
    /// The declared name.
    pub name: Ident,
    /// Declared type (required for all but `let`).
    pub ty: Option<TypeExpr>,
    /// Default (param, in), initial value (state) or value (let).
    pub value: Option<Expr>,
    /// `from [a, b]` on an output of a native block: the inputs it depends on directly.
    pub feedthrough: Option<Vec<Ident>>,
    /// The statement.
    pub span: Span,
}

/// A type as written.
#[derive(Clone, Debug, PartialEq)]
pub enum TypeExpr {
    /// A unit alone (`m/s`, `1`, `U`) — or `quat`, `bool` written the same way.
    Unit(UnitExpr),
    /// `vec3<m>`, `mat3x3<kg*m^2>`, `mat3<1>`: the name carries the shape.
    Shaped {
        /// `vec3`, `mat3x3`, …
        name: Ident,
        /// Element unit.
        unit: UnitExpr,
        /// The whole type.
        span: Span,
    },
}

impl TypeExpr {
    /// The whole type's span.
    pub fn span(&self) -> Span {
        match self {
            TypeExpr::Unit(unit) => unit.span,
            TypeExpr::Shaped { span, .. } => *span,
        }
    }
}

/// A unit as written, flattened to a product of named factors with rational exponents:
/// `kg/(m*s^2)` is kg^1 m^-1 s^-2. An empty product is `1`.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitExpr {
    /// The factors in source order.
    pub factors: Vec<UnitFactor>,
    /// The whole unit.
    pub span: Span,
}

/// One named factor of a unit.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitFactor {
    /// The unit or unit-parameter name.
    pub name: Ident,
    /// Exponent numerator.
    pub exp_num: i64,
    /// Exponent denominator (positive).
    pub exp_den: i64,
}

/// An expression with its span.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    /// What it is.
    pub kind: ExprKind,
    /// Where.
    pub span: Span,
}

/// Binary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `^` (right-associative)
    Pow,
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `and`
    And,
    /// `or`
    Or,
}

impl BinOp {
    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::And => "and",
            BinOp::Or => "or",
        }
    }
}

/// Prefix operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UnaryOp {
    /// `-x`
    Neg,
    /// `+x`
    Plus,
    /// `not b`
    Not,
}

/// A call argument, positional or named.
#[derive(Clone, Debug, PartialEq)]
pub struct Arg {
    /// `name =` for named arguments.
    pub name: Option<Ident>,
    /// The value.
    pub value: Expr,
}

/// Expression forms.
#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// A number; `integer` when written without `.` or exponent.
    Number {
        /// The value.
        value: f64,
        /// Written as an integer literal.
        integer: bool,
    },
    /// `true` / `false`
    Bool(bool),
    /// A string literal (file names of tables).
    Str(String),
    /// A name.
    Name(Ident),
    /// `base.field`
    Field {
        /// The value or instance.
        base: Box<Expr>,
        /// The field, port or component name.
        field: Ident,
    },
    /// `base[i]`, `base[i, j]`
    Index {
        /// The vector, matrix or instance array.
        base: Box<Expr>,
        /// One or two indices.
        indices: Vec<Expr>,
    },
    /// `f(args)` or `Block(args)`
    Call {
        /// The function or block name.
        callee: Ident,
        /// Arguments.
        args: Vec<Arg>,
    },
    /// A prefix operator.
    Unary {
        /// Which.
        op: UnaryOp,
        /// Operand.
        operand: Box<Expr>,
    },
    /// A comparison (non-associative).
    Compare {
        /// Which comparison.
        op: BinOp,
        /// Left side.
        lhs: Box<Expr>,
        /// Right side.
        rhs: Box<Expr>,
    },
    /// A run of operators of one precedence level, kept flat so that a million-term sum
    /// does not become a million-deep tree: `first op1 e1 op2 e2 …`. Left-associative
    /// except for `^`, which groups from the right.
    Chain {
        /// First operand.
        first: Box<Expr>,
        /// Operators (with their spans) and the operands after them.
        rest: Vec<(BinOp, Span, Expr)>,
    },
    /// `if c then a else b`
    If {
        /// Condition.
        cond: Box<Expr>,
        /// Value when true.
        then: Box<Expr>,
        /// Value when false.
        otherwise: Box<Expr>,
    },
    /// `[a, b, c]`
    Vector(Vec<Expr>),
    /// `[a, b; c, d]`: rows.
    Matrix(Vec<Vec<Expr>>),
    /// `value unit`: a number (or literal, call, parenthesized value) with a unit.
    WithUnit {
        /// The value.
        value: Box<Expr>,
        /// The unit it is written in.
        unit: UnitExpr,
    },
    /// `[body for var in iter]`: an array of instances.
    Comprehension {
        /// The instantiation, evaluated per element.
        body: Box<Expr>,
        /// The loop variable.
        var: Ident,
        /// A range or a vector.
        iter: Box<Expr>,
    },
    /// `lo..hi` (inclusive), only as the iterator of a comprehension.
    Range {
        /// First value.
        lo: Box<Expr>,
        /// Last value.
        hi: Box<Expr>,
    },
    /// `( e )`, kept so that spans and formatting stay faithful.
    Paren(Box<Expr>),
    /// Where recovery dropped an expression.
    Error,
}

/// `sim NAME { … }` or `dispersion NAME { … }`: a run or a Monte Carlo study.
#[derive(Clone, Debug, PartialEq)]
pub struct Study {
    /// `///` documentation.
    pub doc: Doc,
    /// Which kind.
    pub kind: StudyKind,
    /// Its name.
    pub name: Ident,
    /// Statements.
    pub body: Vec<StudyStmt>,
    /// The whole item.
    pub span: Span,
}

/// The two kinds of study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StudyKind {
    /// `sim`
    Sim,
    /// `dispersion`
    Dispersion,
}

/// A statement of a `sim` or `dispersion`.
#[derive(Clone, Debug, PartialEq)]
pub enum StudyStmt {
    /// `key = value` (`model = Ballistic()`, `solver = rk4(dt = 1 ms)`, `stop = 60 s`).
    Setting {
        /// The setting's name.
        key: Ident,
        /// Its value.
        value: Expr,
        /// The statement.
        span: Span,
    },
    /// `stop when cond`
    When {
        /// The keyword before `when` (`stop`).
        key: Ident,
        /// The condition.
        cond: Expr,
        /// The statement.
        span: Span,
    },
    /// `log a, b as name: ft every 10 ms`, `record a, b`.
    Directive {
        /// `log` or `record`.
        key: Ident,
        /// What to log.
        entries: Vec<LogEntry>,
        /// `every T`
        every: Option<Expr>,
        /// The statement.
        span: Span,
    },
    /// `vary model.mass ~ normal(50 kg, 1 kg)`
    Vary {
        /// `vary`
        key: Ident,
        /// The param path.
        target: Expr,
        /// The distribution.
        dist: Expr,
        /// The statement.
        span: Span,
    },
    /// Text the parser skipped after a syntax error.
    Error(Span),
}

/// One logged signal: `model.h as altitude: ft`.
#[derive(Clone, Debug, PartialEq)]
pub struct LogEntry {
    /// The signal path.
    pub path: Expr,
    /// Column name instead of the path.
    pub alias: Option<Ident>,
    /// Unit to write the column in instead of SI.
    pub unit: Option<UnitExpr>,
    /// The entry.
    pub span: Span,
}
