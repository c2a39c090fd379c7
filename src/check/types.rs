//! Types with shapes and units, and the reading of written types and units.

use crate::base::suggest::closest;
use crate::base::{Code, Diagnostic, Span};
use crate::syntax::ast;
use crate::units::{self, Dimension, Rational, UnitTerm, UnitVar};

/// Largest number of elements of a vector or matrix.
pub const MAX_ELEMENTS: u64 = 65_536;

/// The shape of a value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shape {
    /// One number.
    Scalar,
    /// `vecN`
    Vector(u32),
    /// `matRxC`
    Matrix(u32, u32),
    /// A quaternion, scalar last.
    Quat,
    /// `bool`
    Bool,
    /// A string (file names).
    Str,
}

impl Shape {
    /// Number of scalar slots.
    pub fn slot_count(self) -> usize {
        match self {
            Shape::Scalar | Shape::Bool | Shape::Str => 1,
            Shape::Vector(n) => n as usize,
            Shape::Matrix(r, c) => r as usize * c as usize,
            Shape::Quat => 4,
        }
    }

    /// True for shapes that hold numbers with a unit.
    pub fn is_numeric(self) -> bool {
        !matches!(self, Shape::Bool | Shape::Str)
    }
}

impl std::fmt::Display for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Shape::Scalar => write!(f, "scalar"),
            Shape::Vector(n) => write!(f, "vec{n}"),
            Shape::Matrix(r, c) => write!(f, "mat{r}x{c}"),
            Shape::Quat => write!(f, "quat"),
            Shape::Bool => write!(f, "bool"),
            Shape::Str => write!(f, "string"),
        }
    }
}

/// A type: a shape and the unit of its elements.
#[derive(Clone, Debug, PartialEq)]
pub struct Ty {
    /// The shape.
    pub shape: Shape,
    /// The unit of every element (dimensionless for bool and strings).
    pub unit: UnitTerm,
}

impl Ty {
    /// A scalar of a unit.
    pub fn scalar(unit: UnitTerm) -> Ty {
        Ty {
            shape: Shape::Scalar,
            unit,
        }
    }

    /// A dimensionless scalar.
    pub fn number() -> Ty {
        Ty::scalar(UnitTerm::ONE)
    }

    /// `bool`
    pub fn bool() -> Ty {
        Ty {
            shape: Shape::Bool,
            unit: UnitTerm::ONE,
        }
    }

    /// The same shape with another unit.
    pub fn with_unit(&self, unit: UnitTerm) -> Ty {
        Ty {
            shape: self.shape,
            unit,
        }
    }
}

/// Names of unit variables for messages.
pub type VarNames<'n> = &'n dyn Fn(UnitVar) -> String;

/// A unit term for messages: `m/s^2`, `kg*m/s^2 (N)`, `U/s`.
pub fn show_unit(unit: &UnitTerm, names: VarNames) -> String {
    match unit.is_known() {
        Some(dimension) => dimension.describe(),
        None => unit.display(names).to_string(),
    }
}

/// A type for messages: `vec3<m/s>`, `m`, `bool`.
pub fn show_ty(ty: &Ty, names: VarNames) -> String {
    match ty.shape {
        Shape::Scalar => show_unit(&ty.unit, names),
        Shape::Bool | Shape::Str => ty.shape.to_string(),
        Shape::Quat if ty.unit.is_known().is_some_and(|d| d.is_none()) => "quat".to_string(),
        shape => format!("{shape}<{}>", show_unit(&ty.unit, names)),
    }
}

/// Read a unit written after a number, where names of the enclosing block are in scope:
/// a name joined to the unit that is no unit but a signal of the block (`1 Hz*time`) gets
/// a message that shows the other reading, with spaces (`1 Hz * time`).
pub fn read_unit_in_scope(
    unit: &ast::UnitExpr,
    unit_params: &[ast::Ident],
    is_name: &dyn Fn(&str) -> bool,
    diagnostics: &mut Vec<Diagnostic>,
) -> Option<ReadUnit> {
    let mut own = Vec::new();
    let read = read_unit(unit, unit_params, &mut own);
    for diagnostic in own {
        let position = unit
            .factors
            .iter()
            .position(|factor| factor.name.span == diagnostic.span());
        match position {
            Some(index)
                if diagnostic.code == Code::UnknownUnit
                    && is_name(&unit.factors[index].name.name) =>
            {
                let name = &unit.factors[index].name.name;
                diagnostics.push(
                    Diagnostic::new(
                        Code::UnknownUnit,
                        format!("`{name}` is read as a unit here, and there is no such unit"),
                        diagnostic.span(),
                        "a name of this block, joined to a unit",
                    )
                    .with_help(other_reading(unit, index)),
                )
            }
            _ => diagnostics.push(diagnostic),
        }
    }
    read
}

/// The help for a name read as a unit: how to write it so that it is the signal.
fn other_reading(unit: &ast::UnitExpr, index: usize) -> String {
    let factor = &unit.factors[index];
    let name = &factor.name.name;
    match index
        .checked_sub(1)
        .map(|before| &unit.factors[before].name.name)
    {
        Some(before) => {
            let (op, verb) = if factor.exp_num < 0 {
                ("/", "divide by")
            } else {
                ("*", "multiply by")
            };
            format!(
                "a unit is written without spaces, so `{before}{op}{name}` is one unit; to {verb} the signal `{name}`, put spaces around `{op}`: `{before} {op} {name}`"
            )
        }
        None => format!(
            "a name right after a number is its unit; to multiply by the signal `{name}`, write `* {name}`"
        ),
    }
}

/// A written unit, read: the unit term (unit params are variables) and the SI scale.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadUnit {
    /// The dimension, with unit variables where unit params appear.
    pub unit: UnitTerm,
    /// Factor to SI (`km` → 1000).
    pub scale: f64,
}

/// Read a unit expression. `unit_params` are the names of the enclosing block's unit
/// parameters; parameter `i` is `UnitVar(i)`. Errors are pushed; `None` means unusable.
pub fn read_unit(
    unit: &ast::UnitExpr,
    unit_params: &[ast::Ident],
    diagnostics: &mut Vec<Diagnostic>,
) -> Option<ReadUnit> {
    let mut term = UnitTerm::ONE;
    let mut scale = 1.0f64;
    let mut ok = true;
    for factor in &unit.factors {
        let Some(exponent) = Rational::new(factor.exp_num, factor.exp_den) else {
            diagnostics.push(Diagnostic::new(
                Code::UnitOverflow,
                "unit exponent out of range",
                factor.name.span,
                "here",
            ));
            ok = false;
            continue;
        };
        let base = if let Some(index) = unit_params
            .iter()
            .position(|param| param.name == factor.name.name)
        {
            ReadUnit {
                unit: UnitTerm::var(UnitVar(index as u32)),
                scale: 1.0,
            }
        } else {
            match units::lookup(&factor.name.name) {
                Ok(info) => ReadUnit {
                    unit: UnitTerm::known(info.dimension),
                    scale: info.scale,
                },
                Err(error) => {
                    diagnostics.push(unknown_unit(&factor.name, &error, unit_params));
                    ok = false;
                    continue;
                }
            }
        };
        let powered = base
            .unit
            .checked_pow(exponent)
            .and_then(|powered| term.checked_mul(&powered));
        match powered {
            Some(product) => term = product,
            None => {
                diagnostics.push(Diagnostic::new(
                    Code::UnitOverflow,
                    "unit exponent out of range",
                    factor.name.span,
                    "here",
                ));
                ok = false;
            }
        }
        scale *= base.scale.powf(exponent.to_f64());
    }
    if !scale.is_finite() || scale == 0.0 {
        diagnostics.push(Diagnostic::new(
            Code::UnitOverflow,
            "unit scale out of range",
            unit.span,
            "this unit's factor to SI is not a finite number",
        ));
        ok = false;
    }
    ok.then_some(ReadUnit { unit: term, scale })
}

fn unknown_unit(
    name: &ast::Ident,
    error: &units::UnitLookupError,
    unit_params: &[ast::Ident],
) -> Diagnostic {
    let mut diagnostic = Diagnostic::new(
        Code::UnknownUnit,
        format!("unknown unit `{}`", name.name),
        name.span,
        "not a unit",
    );
    let params: Vec<&str> = unit_params
        .iter()
        .map(|param| param.name.as_str())
        .collect();
    let suggestion = error
        .suggestion
        .clone()
        .or_else(|| closest(&name.name, params.iter().copied()).map(str::to_string));
    let note = match &error.reason {
        units::UnitLookupReason::Empty | units::UnitLookupReason::Unknown => None,
        units::UnitLookupReason::PrefixNotAllowed { prefix, unit } => {
            Some(format!("the prefix `{prefix}` does not apply to `{unit}`"))
        }
        units::UnitLookupReason::OtherSpelling { note }
        | units::UnitLookupReason::Unsupported { note } => Some(note.to_string()),
    };
    if let Some(note) = note {
        diagnostic = diagnostic.with_note(note);
    }
    let looks_like_parameter =
        name.name.len() <= 2 && name.name.chars().next().is_some_and(char::is_uppercase);
    diagnostic = match suggestion {
        Some(suggestion) => diagnostic.with_help(format!("did you mean `{suggestion}`?")),
        None if looks_like_parameter => diagnostic.with_help(format!(
            "to make the block generic in a unit, declare it: `block Name<{}>`",
            name.name
        )),
        None => diagnostic.with_help("`docs/language.md` lists the units"),
    };
    diagnostic
}

/// Read a written type.
pub fn read_type(
    ty: &ast::TypeExpr,
    unit_params: &[ast::Ident],
    diagnostics: &mut Vec<Diagnostic>,
) -> Option<Ty> {
    match ty {
        ast::TypeExpr::Unit(unit) => {
            if let [factor] = unit.factors.as_slice()
                && factor.exp_num == 1
                && factor.exp_den == 1
                && !unit_params.iter().any(|p| p.name == factor.name.name)
            {
                match factor.name.name.as_str() {
                    "bool" => return Some(Ty::bool()),
                    "quat" => {
                        return Some(Ty {
                            shape: Shape::Quat,
                            unit: UnitTerm::ONE,
                        });
                    }
                    name if shape_of_name(name).is_some() => {
                        diagnostics.push(
                            Diagnostic::new(
                                Code::UnknownType,
                                format!("`{name}` needs an element unit"),
                                factor.name.span,
                                "no unit given",
                            )
                            .with_help(format!(
                                "write `{name}<m>` (or `{name}<1>` for dimensionless elements)"
                            )),
                        );
                        return None;
                    }
                    _ => {}
                }
            }
            read_unit(unit, unit_params, diagnostics).map(|read| Ty::scalar(read.unit))
        }
        ast::TypeExpr::Shaped { name, unit, .. } => {
            let shape = match shape_of_name(&name.name) {
                Some(Ok(shape)) => shape,
                Some(Err(elements)) => {
                    diagnostics.push(
                        Diagnostic::new(
                            Code::ShapeTooLarge,
                            format!("`{}` has {elements} elements", name.name),
                            name.span,
                            "too large",
                        )
                        .with_help(format!(
                            "vectors and matrices hold at most {MAX_ELEMENTS} elements"
                        )),
                    );
                    return None;
                }
                None => {
                    let mut diagnostic = Diagnostic::new(Code::UnknownType, format!("unknown type `{}`", name.name), name.span, "not a type")
                        .with_help("types are units (`m/s`), `vecN<unit>`, `matRxC<unit>`, `matN<unit>`, `quat` and `bool`");
                    if let Some(close) =
                        closest(&name.name, ["vec3", "mat3", "mat3x3", "quat", "bool"])
                    {
                        diagnostic = diagnostic.with_help(format!("did you mean `{close}<…>`?"));
                    }
                    diagnostics.push(diagnostic);
                    return None;
                }
            };
            let read = read_unit(unit, unit_params, diagnostics)?;
            Some(Ty {
                shape,
                unit: read.unit,
            })
        }
    }
}

/// `vec3` → Vector(3), `mat2x3` → Matrix(2, 3), `mat3` → Matrix(3, 3). `Err(count)` when
/// the shape is too large (or empty), with its element count in decimal, exact however long
/// the digits are; `None` when the name is not a shape.
fn shape_of_name(name: &str) -> Option<Result<Shape, String>> {
    // The digits without leading zeros, and their value when it fits in a u64.
    let parse = |digits: &str| -> Option<(String, Option<u64>)> {
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let trimmed = digits.trim_start_matches('0');
        let trimmed = if trimmed.is_empty() { "0" } else { trimmed };
        Some((trimmed.to_string(), trimmed.parse::<u64>().ok()))
    };
    let checked = |elements: Option<u64>, count: String, shape: Shape| match elements {
        Some(elements) if elements != 0 && elements <= MAX_ELEMENTS => Ok(shape),
        _ => Err(count),
    };
    if name == "vec" {
        // Any length: only native blocks' params may say so (checked with the signature).
        return Some(Ok(Shape::Vector(0)));
    }
    if let Some(rest) = name.strip_prefix("vec") {
        let (digits, n) = parse(rest)?;
        let length = n.unwrap_or(u64::MAX).min(u64::from(u32::MAX)) as u32;
        return Some(checked(n, digits, Shape::Vector(length)));
    }
    if let Some(rest) = name.strip_prefix("mat") {
        let ((row_digits, rows), (col_digits, cols)) = match rest.split_once('x') {
            Some((rows, cols)) => (parse(rows)?, parse(cols)?),
            None => {
                let n = parse(rest)?;
                (n.clone(), n)
            }
        };
        let small = |n: Option<u64>| n.unwrap_or(u64::MAX).min(u64::from(u32::MAX)) as u32;
        let shape = Shape::Matrix(small(rows), small(cols));
        let (elements, count) = match (rows, cols) {
            (Some(rows), Some(cols)) => {
                let product = u128::from(rows) * u128::from(cols);
                (u64::try_from(product).ok(), product.to_string())
            }
            _ => (None, decimal_product(&row_digits, &col_digits)),
        };
        return Some(checked(elements, count, shape));
    }
    None
}

/// The product of two decimal numbers (digits only, no leading zeros), in decimal: exact
/// up to thousands of digits, written as `a×b` beyond (a name that long says it anyway).
fn decimal_product(a: &str, b: &str) -> String {
    const LIMB: u64 = 1_000_000_000;
    if a.len() + b.len() > 20_000 {
        return format!("{a}×{b}");
    }
    // Little-endian limbs of nine digits.
    let limbs = |digits: &str| -> Vec<u64> {
        let bytes = digits.as_bytes();
        let mut limbs = Vec::with_capacity(bytes.len() / 9 + 1);
        let mut end = bytes.len();
        while end > 0 {
            let start = end.saturating_sub(9);
            let value = bytes[start..end]
                .iter()
                .fold(0u64, |acc, digit| acc * 10 + u64::from(digit - b'0'));
            limbs.push(value);
            end = start;
        }
        limbs
    };
    let (x, y) = (limbs(a), limbs(b));
    let mut product = vec![0u64; x.len() + y.len()];
    for (i, &xi) in x.iter().enumerate() {
        let mut carry = 0u64;
        for (j, &yj) in y.iter().enumerate() {
            let current = product[i + j] + xi * yj + carry;
            product[i + j] = current % LIMB;
            carry = current / LIMB;
        }
        let mut k = i + y.len();
        while carry > 0 {
            let current = product[k] + carry;
            product[k] = current % LIMB;
            carry = current / LIMB;
            k += 1;
        }
    }
    while product.len() > 1 && product.last() == Some(&0) {
        product.pop();
    }
    let mut text = String::new();
    for (index, limb) in product.iter().rev().enumerate() {
        if index == 0 {
            text.push_str(&limb.to_string());
        } else {
            text.push_str(&format!("{limb:09}"));
        }
    }
    text
}

/// The dimension of a known unit term, for hints.
pub fn known(unit: &UnitTerm) -> Option<Dimension> {
    unit.is_known()
}

/// A span-less helper: the span of a unit expression.
pub fn unit_span(unit: &ast::UnitExpr) -> Span {
    unit.span
}
