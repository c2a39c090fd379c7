//! Folding constant expressions: numbers with units, constants, params with known values,
//! and arithmetic over them. Used for exponents, indices, array sizes and study settings.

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

/// Fold an expression; `None` when it is not constant in this environment (or is invalid,
/// which the type checker reports).
pub fn eval(expr: &hir::Expr, env: ConstEnv) -> Option<Value> {
    // Fuel bounds the work: constants that use each other twice per level would
    // otherwise cost exponential time.
    let mut fuel: u64 = 1_000_000;
    eval_at(expr, env, 0, &mut fuel)
}

fn eval_at(expr: &hir::Expr, env: ConstEnv, depth: usize, fuel: &mut u64) -> Option<Value> {
    *fuel = fuel.checked_sub(1)?;
    if depth > MAX_DEPTH {
        return None;
    }
    let mut recurse = |expr: &hir::Expr| eval_at(expr, env, depth + 1, &mut *fuel);
    match &expr.kind {
        hir::ExprKind::Number { value, .. } => Some(Value::Scalar(*value)),
        hir::ExprKind::Bool(value) => Some(Value::Bool(*value)),
        hir::ExprKind::BuiltinConst(Builtin::Pi) => Some(Value::Scalar(std::f64::consts::PI)),
        hir::ExprKind::Const(id) => {
            let constant = env.program.consts.get(id.index())?;
            eval_at(
                &constant.value,
                ConstEnv {
                    block: None,
                    locals: None,
                    ..env
                },
                depth + 1,
                fuel,
            )
        }
        hir::ExprKind::Local(id) => local_value(*id, env),
        hir::ExprKind::WithUnit { value, unit } => {
            let mut sink = Vec::new();
            let params = env
                .block
                .map(|block| env.program.block(block).unit_params.as_slice())
                .unwrap_or(&[]);
            let scale = read_unit(unit, params, &mut sink)?.scale;
            match recurse(value)? {
                Value::Scalar(number) => Some(Value::Scalar(number * scale)),
                Value::Vector(numbers) => Some(Value::Vector(
                    numbers.into_iter().map(|n| n * scale).collect(),
                )),
                Value::Bool(_) => None,
            }
        }
        hir::ExprKind::Unary { op, operand } => match (op, recurse(operand)?) {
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
                let mut operands = vec![recurse(first)?.scalar()?];
                for (_, _, operand) in rest {
                    operands.push(recurse(operand)?.scalar()?);
                }
                let mut value = operands.pop()?;
                while let Some(base) = operands.pop() {
                    value = base.powf(value);
                }
                return Some(Value::Scalar(value));
            }
            let mut value = recurse(first)?;
            for (op, _, operand) in rest {
                let operand = recurse(operand)?;
                value = binary(*op, value, operand)?;
            }
            Some(value)
        }
        hir::ExprKind::Compare { op, lhs, rhs } => {
            let (lhs, rhs) = (recurse(lhs)?.scalar()?, recurse(rhs)?.scalar()?);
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
        } => match recurse(cond)? {
            Value::Bool(true) => recurse(then),
            Value::Bool(false) => recurse(otherwise),
            _ => None,
        },
        hir::ExprKind::Vector(elements) => {
            let mut values = Vec::with_capacity(elements.len());
            for element in elements {
                values.push(recurse(element)?.scalar()?);
            }
            Some(Value::Vector(values))
        }
        hir::ExprKind::Call { func, args, .. } => {
            let mut values = Vec::with_capacity(args.len());
            for arg in args {
                values.push(recurse(arg)?.scalar()?);
            }
            call(*func, &values).map(Value::Scalar)
        }
        _ => None,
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
