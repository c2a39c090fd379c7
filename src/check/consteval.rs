//! Folding constant expressions: numbers with units, constants, params with known values,
//! and arithmetic over them. Used for exponents, indices, array sizes and study settings.
//! [`eval_traced`] also says where a fold first left the finite numbers (a division by
//! zero, an overflow, a function outside its domain), for the T010 diagnostic
//! ([`Fault::diagnostic`]). It never reads signals.

use crate::base::{Code, Diagnostic, Span};
use crate::resolve::Builtin;
use crate::resolve::hir;
use crate::syntax::ast;

use super::types::read_unit;

/// A constant value, in SI.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A number.
    Scalar(f64),
    /// A vector or a matrix row-major (shape comes from the type).
    Vector(Vec<f64>),
    /// `true` / `false`
    Bool(bool),
}

impl Value {
    /// The number, if scalar.
    pub fn scalar(&self) -> Option<f64> {
        match self {
            Value::Scalar(value) => Some(*value),
            _ => None,
        }
    }
}

/// What constant folding may read.
#[derive(Clone, Copy)]
pub struct ConstEnv<'e> {
    /// The program (constants).
    pub program: &'e hir::Program,
    /// The block whose params and loop variables are in scope.
    pub block: Option<hir::BlockId>,
    /// Known values of the block's locals (params, loop variables), by local index.
    pub locals: Option<&'e [Option<Value>]>,
}

const MAX_DEPTH: usize = 64;

/// Where and why a fold first gave a value that is not a finite number.
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    /// The expression whose operands were finite and whose value is not.
    pub span: Span,
    /// What went wrong there.
    pub kind: FaultKind,
    /// Its value: ±inf or NaN.
    pub value: f64,
}

/// What made a fold leave the finite numbers.
#[derive(Clone, Debug, PartialEq)]
pub enum FaultKind {
    /// `a / 0`, `rem(a, 0)`, `mod(a, 0)`, `0 ^ -1`.
    DivisionByZero,
    /// A finite result too large for an f64.
    Overflow,
    /// A built-in outside its domain, with its arguments: `log(-1)`, `sqrt(-1)`, `asin(2)`.
    Domain {
        /// The built-in's name.
        func: &'static str,
        /// Its arguments, in SI.
        args: Vec<f64>,
    },
    /// A negative base to a fractional power.
    NegativeBase {
        /// The base.
        base: f64,
        /// The exponent.
        exponent: f64,
    },
    /// Any other way to NaN.
    NotANumber,
}

/// What a traced fold has seen so far.
enum Trace {
    /// Every value finite.
    Clean,
    /// The first fault.
    Fault(Fault),
    /// A constant or a param that is not finite itself: reported where it is defined.
    Inherited,
}

impl Trace {
    fn record(&mut self, span: Span, value: &Value, kind: impl FnOnce(f64) -> FaultKind) {
        if let (Trace::Clean, Some(bad)) = (&*self, first_non_finite(value)) {
            *self = Trace::Fault(Fault {
                span,
                kind: kind(bad),
                value: bad,
            });
        }
    }

    fn inherit(&mut self, value: &Value) {
        if matches!(self, Trace::Clean) && first_non_finite(value).is_some() {
            *self = Trace::Inherited;
        }
    }
}

fn first_non_finite(value: &Value) -> Option<f64> {
    match value {
        Value::Scalar(number) => (!number.is_finite()).then_some(*number),
        Value::Vector(numbers) => numbers.iter().copied().find(|number| !number.is_finite()),
        Value::Bool(_) => None,
    }
}

/// Overflow to ±inf, or NaN from finite operands.
fn overflow_or_nan(value: f64) -> FaultKind {
    if value.is_nan() {
        FaultKind::NotANumber
    } else {
        FaultKind::Overflow
    }
}

/// Fold an expression; `None` when it is not constant in this environment (or is invalid,
/// which the type checker reports).
pub fn eval(expr: &hir::Expr, env: ConstEnv) -> Option<Value> {
    eval_traced(expr, env).0
}

/// Fold an expression and, when its value is not a finite number, say where that began:
/// the innermost expression whose operands were finite. No fault is given when the value
/// is finite, or when it is not finite because a constant or a known param it reads is
/// not (that one is reported where it is defined).
pub fn eval_traced(expr: &hir::Expr, env: ConstEnv) -> (Option<Value>, Option<Fault>) {
    // Fuel bounds the work: constants that use each other twice per level would
    // otherwise cost exponential time.
    let mut fuel: u64 = 1_000_000;
    let mut trace = Trace::Clean;
    let value = eval_at(expr, env, 0, &mut fuel, &mut trace);
    let fault = match (&value, trace) {
        (Some(value), Trace::Fault(fault)) if first_non_finite(value).is_some() => Some(fault),
        _ => None,
    };
    (value, fault)
}

fn eval_at(
    expr: &hir::Expr,
    env: ConstEnv,
    depth: usize,
    fuel: &mut u64,
    trace: &mut Trace,
) -> Option<Value> {
    *fuel = fuel.checked_sub(1)?;
    if depth > MAX_DEPTH {
        return None;
    }
    let mut recurse =
        |expr: &hir::Expr, trace: &mut Trace| eval_at(expr, env, depth + 1, &mut *fuel, trace);
    match &expr.kind {
        hir::ExprKind::Number { value, .. } => {
            let value = Value::Scalar(*value);
            trace.record(expr.span, &value, overflow_or_nan);
            Some(value)
        }
        hir::ExprKind::Bool(value) => Some(Value::Bool(*value)),
        hir::ExprKind::BuiltinConst(Builtin::Pi) => Some(Value::Scalar(std::f64::consts::PI)),
        hir::ExprKind::Const(id) => {
            let constant = env.program.consts.get(id.index())?;
            // A constant is reported where it is defined, not at every use.
            let value = eval_at(
                &constant.value,
                ConstEnv {
                    block: None,
                    locals: None,
                    ..env
                },
                depth + 1,
                fuel,
                &mut Trace::Clean,
            )?;
            trace.inherit(&value);
            Some(value)
        }
        hir::ExprKind::Local(id) => {
            let value = local_value(*id, env)?;
            trace.inherit(&value);
            Some(value)
        }
        hir::ExprKind::WithUnit { value, unit } => {
            let mut sink = Vec::new();
            let params = env
                .block
                .map(|block| env.program.block(block).unit_params.as_slice())
                .unwrap_or(&[]);
            let scale = read_unit(unit, params, &mut sink)?.scale;
            let value = match recurse(value, trace)? {
                Value::Scalar(number) => Value::Scalar(number * scale),
                Value::Vector(numbers) => {
                    Value::Vector(numbers.into_iter().map(|n| n * scale).collect())
                }
                Value::Bool(_) => return None,
            };
            trace.record(expr.span, &value, overflow_or_nan);
            Some(value)
        }
        hir::ExprKind::Unary { op, operand } => match (op, recurse(operand, trace)?) {
            (ast::UnaryOp::Neg, Value::Scalar(value)) => Some(Value::Scalar(-value)),
            (ast::UnaryOp::Neg, Value::Vector(values)) => {
                Some(Value::Vector(values.into_iter().map(|v| -v).collect()))
            }
            (ast::UnaryOp::Plus, value) => Some(value),
            (ast::UnaryOp::Not, Value::Bool(value)) => Some(Value::Bool(!value)),
            _ => None,
        },
        hir::ExprKind::Chain { first, rest } => {
            if rest
                .first()
                .is_some_and(|(op, _, _)| *op == ast::BinOp::Pow)
            {
                // Right-associative: fold from the end.
                let mut operands = vec![(recurse(first, trace)?.scalar()?, first.span)];
                for (_, _, operand) in rest {
                    operands.push((recurse(operand, trace)?.scalar()?, operand.span));
                }
                let (mut value, mut span) = operands.pop()?;
                while let Some((base, base_span)) = operands.pop() {
                    let exponent = value;
                    value = base.powf(exponent);
                    span = base_span.to(span);
                    trace.record(span, &Value::Scalar(value), |bad| {
                        if base == 0.0 && exponent < 0.0 {
                            FaultKind::DivisionByZero
                        } else if base < 0.0 && bad.is_nan() {
                            FaultKind::NegativeBase { base, exponent }
                        } else {
                            overflow_or_nan(bad)
                        }
                    });
                }
                return Some(Value::Scalar(value));
            }
            let mut value = recurse(first, trace)?;
            let mut span = first.span;
            for (op, _, operand) in rest {
                let operand_value = recurse(operand, trace)?;
                let divides_by_zero = *op == ast::BinOp::Div && has_zero(&operand_value);
                value = binary(*op, value, operand_value)?;
                span = span.to(operand.span);
                trace.record(span, &value, |bad| {
                    if divides_by_zero {
                        FaultKind::DivisionByZero
                    } else {
                        overflow_or_nan(bad)
                    }
                });
            }
            Some(value)
        }
        hir::ExprKind::Compare { op, lhs, rhs } => {
            let (lhs, rhs) = (
                recurse(lhs, trace)?.scalar()?,
                recurse(rhs, trace)?.scalar()?,
            );
            Some(Value::Bool(match op {
                ast::BinOp::Eq => lhs == rhs,
                ast::BinOp::Ne => lhs != rhs,
                ast::BinOp::Lt => lhs < rhs,
                ast::BinOp::Le => lhs <= rhs,
                ast::BinOp::Gt => lhs > rhs,
                ast::BinOp::Ge => lhs >= rhs,
                _ => return None,
            }))
        }
        hir::ExprKind::If {
            cond,
            then,
            otherwise,
        } => match recurse(cond, trace)? {
            Value::Bool(true) => recurse(then, trace),
            Value::Bool(false) => recurse(otherwise, trace),
            _ => None,
        },
        hir::ExprKind::Vector(elements) => {
            let mut values = Vec::with_capacity(elements.len());
            for element in elements {
                values.push(recurse(element, trace)?.scalar()?);
            }
            Some(Value::Vector(values))
        }
        hir::ExprKind::Call { func, args, .. } => {
            let mut values = Vec::with_capacity(args.len());
            for arg in args {
                values.push(recurse(arg, trace)?.scalar()?);
            }
            let value = Value::Scalar(call(*func, &values)?);
            trace.record(expr.span, &value, |bad| match func {
                Builtin::Rem | Builtin::Modulo if values.get(1) == Some(&0.0) => {
                    FaultKind::DivisionByZero
                }
                Builtin::Log
                | Builtin::Log10
                | Builtin::Sqrt
                | Builtin::Cbrt
                | Builtin::Asin
                | Builtin::Acos => FaultKind::Domain {
                    func: func.name(),
                    args: values.clone(),
                },
                _ if bad.is_nan() => FaultKind::Domain {
                    func: func.name(),
                    args: values.clone(),
                },
                _ => FaultKind::Overflow,
            });
            Some(value)
        }
        _ => None,
    }
}

fn has_zero(value: &Value) -> bool {
    match value {
        Value::Scalar(number) => *number == 0.0,
        Value::Vector(numbers) => numbers.contains(&0.0),
        Value::Bool(_) => false,
    }
}

fn local_value(id: hir::LocalId, env: ConstEnv) -> Option<Value> {
    let block = env.program.block(env.block?);
    let local = block.locals.get(id.index())?;
    if !matches!(local.kind, hir::LocalKind::Param | hir::LocalKind::LoopVar) {
        return None;
    }
    env.locals?.get(id.index())?.clone()
}

fn binary(op: ast::BinOp, lhs: Value, rhs: Value) -> Option<Value> {
    let apply = |a: f64, b: f64| -> Option<f64> {
        Some(match op {
            ast::BinOp::Add => a + b,
            ast::BinOp::Sub => a - b,
            ast::BinOp::Mul => a * b,
            ast::BinOp::Div => a / b,
            _ => return None,
        })
    };
    match (lhs, rhs) {
        (Value::Scalar(a), Value::Scalar(b)) => apply(a, b).map(Value::Scalar),
        (Value::Bool(a), Value::Bool(b)) => match op {
            ast::BinOp::And => Some(Value::Bool(a && b)),
            ast::BinOp::Or => Some(Value::Bool(a || b)),
            _ => None,
        },
        (Value::Vector(a), Value::Scalar(b)) if matches!(op, ast::BinOp::Mul | ast::BinOp::Div) => {
            a.into_iter()
                .map(|a| apply(a, b))
                .collect::<Option<Vec<_>>>()
                .map(Value::Vector)
        }
        (Value::Scalar(a), Value::Vector(b)) if op == ast::BinOp::Mul => b
            .into_iter()
            .map(|b| apply(a, b))
            .collect::<Option<Vec<_>>>()
            .map(Value::Vector),
        (Value::Vector(a), Value::Vector(b))
            if a.len() == b.len() && matches!(op, ast::BinOp::Add | ast::BinOp::Sub) =>
        {
            a.into_iter()
                .zip(b)
                .map(|(a, b)| apply(a, b))
                .collect::<Option<Vec<_>>>()
                .map(Value::Vector)
        }
        _ => None,
    }
}

fn call(func: Builtin, args: &[f64]) -> Option<f64> {
    let one = || args.first().copied();
    Some(match (func, args.len()) {
        (Builtin::Sqrt, 1) => one()?.sqrt(),
        (Builtin::Cbrt, 1) => one()?.cbrt(),
        (Builtin::Exp, 1) => one()?.exp(),
        (Builtin::Log, 1) => one()?.ln(),
        (Builtin::Log10, 1) => one()?.log10(),
        (Builtin::Sin, 1) => one()?.sin(),
        (Builtin::Cos, 1) => one()?.cos(),
        (Builtin::Tan, 1) => one()?.tan(),
        (Builtin::Asin, 1) => one()?.asin(),
        (Builtin::Acos, 1) => one()?.acos(),
        (Builtin::Atan, 1) => one()?.atan(),
        (Builtin::Atan2, 2) => args[0].atan2(args[1]),
        (Builtin::Abs, 1) => one()?.abs(),
        (Builtin::Floor, 1) => one()?.floor(),
        (Builtin::Ceil, 1) => one()?.ceil(),
        (Builtin::Round, 1) => one()?.round(),
        (Builtin::Min, n) if n >= 2 => args.iter().copied().fold(f64::INFINITY, f64::min),
        (Builtin::Max, n) if n >= 2 => args.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        (Builtin::Hypot, 2) => args[0].hypot(args[1]),
        (Builtin::Rem, 2) => args[0] % args[1],
        (Builtin::Modulo, 2) => args[0] - args[1] * (args[0] / args[1]).floor(),
        _ => return None,
    })
}

/// The best small rational for a float (denominator up to 1000), for exponents.
pub fn rational_of(value: f64) -> Option<(i64, i64)> {
    if !value.is_finite() || value.abs() > 1.0e6 {
        return None;
    }
    for den in 1..=1000i64 {
        let num = (value * den as f64).round();
        if (num / den as f64 - value).abs() <= 1e-12 * value.abs().max(1.0) {
            return Some((num as i64, den));
        }
    }
    None
}

/// The number of elements of an instance array, when its iterator is constant without
/// knowing params (a literal range or vector); `None` when it depends on params.
pub fn array_length(
    program: &hir::Program,
    block: hir::BlockId,
    array: &crate::resolve::hir::ArraySpec,
) -> Option<u64> {
    let env = ConstEnv {
        program,
        block: Some(block),
        locals: None,
    };
    match &array.iter.kind {
        hir::ExprKind::Range { lo, hi } => {
            let (lo, hi) = (eval(lo, env)?.scalar()?, eval(hi, env)?.scalar()?);
            if lo.fract() != 0.0 || hi.fract() != 0.0 || !lo.is_finite() || !hi.is_finite() {
                return None;
            }
            Some(if hi < lo {
                0
            } else {
                (hi - lo + 1.0).min(u64::MAX as f64) as u64
            })
        }
        _ => match eval(&array.iter, env)? {
            Value::Vector(values) => Some(values.len() as u64),
            _ => None,
        },
    }
}

/// A constant whole index (1-based as written), if the expression folds to one.
pub fn whole_index(
    program: &hir::Program,
    block: Option<hir::BlockId>,
    expr: &hir::Expr,
) -> Option<f64> {
    eval(
        expr,
        ConstEnv {
            program,
            block,
            locals: None,
        },
    )?
    .scalar()
}

impl Fault {
    /// The T010 diagnostic: at the expression that left the finite numbers, with the whole
    /// value (`whole`, when it is wider) labelled too.
    pub fn diagnostic(&self, whole: Span) -> Diagnostic {
        let shown = show_number(self.value);
        let (message, label, help) = match &self.kind {
            FaultKind::DivisionByZero => (
                "division by zero in a constant".to_string(),
                "divides by zero".to_string(),
                "give the divisor a value that is not zero",
            ),
            FaultKind::Overflow => (
                format!("a constant overflows to {shown}"),
                "too large for a number".to_string(),
                "check the magnitude and its unit (values are in SI)",
            ),
            FaultKind::Domain { func, args } => {
                let args: Vec<String> = args.iter().map(|arg| show_number(*arg)).collect();
                (
                    format!("`{func}({})` is {}", args.join(", "), describe(self.value)),
                    format!("outside the domain of `{func}`"),
                    "check the argument (values are in SI)",
                )
            }
            FaultKind::NegativeBase { base, exponent } => (
                format!(
                    "`{} ^ {}` is not a number",
                    show_number(*base),
                    show_number(*exponent)
                ),
                "a negative base to a fractional power".to_string(),
                "make the base positive, or the exponent a whole number",
            ),
            FaultKind::NotANumber => (
                "a constant is not a number (NaN)".to_string(),
                "this is NaN".to_string(),
                "check the operands",
            ),
        };
        let mut diagnostic = Diagnostic::new(Code::NonFiniteConstant, message, self.span, label)
            .with_help(format!(
                "{help}: values known before the run (constants, params, arguments, defaults) \
                 are computed then and must be finite numbers"
            ));
        if whole != self.span {
            diagnostic = diagnostic.with_label(whole, format!("so this is {shown}"));
        }
        diagnostic
    }
}

/// `inf`, `-inf`, `NaN` or a number, short.
fn show_number(value: f64) -> String {
    if value.is_nan() {
        "NaN".to_string()
    } else if value.is_infinite() || value == 0.0 || (1e-4..1e6).contains(&value.abs()) {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

/// "-inf", "inf" or "not a number".
fn describe(value: f64) -> String {
    if value.is_nan() {
        "not a number".to_string()
    } else {
        show_number(value)
    }
}
