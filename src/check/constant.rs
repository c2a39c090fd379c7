//! Walking expressions: which are constant for a run (made of numbers, constants, params
//! and loop variables only), and which signals they read.

use crate::resolve::Builtin;
use crate::resolve::hir::{Block, Expr, ExprKind, LocalKind, Program};

/// Push the direct sub-expressions of `expr` (the index of an instance port included).
pub fn children<'e>(expr: &'e Expr, out: &mut Vec<&'e Expr>) {
    match &expr.kind {
        ExprKind::InstancePort { index, .. } => out.extend(index.as_deref()),
        ExprKind::Field { base, .. } => out.push(base),
        ExprKind::Index { base, indices } => {
            out.push(base);
            out.extend(indices);
        }
        ExprKind::Call { args, .. } => out.extend(args),
        ExprKind::Unary { operand, .. } => out.push(operand),
        ExprKind::Compare { lhs, rhs, .. } | ExprKind::Range { lo: lhs, hi: rhs } => {
            out.push(lhs);
            out.push(rhs);
        }
        ExprKind::Chain { first, rest } => {
            out.push(first);
            out.extend(rest.iter().map(|(_, _, operand)| operand));
        }
        ExprKind::If {
            cond,
            then,
            otherwise,
        } => {
            out.push(cond);
            out.push(then);
            out.push(otherwise);
        }
        ExprKind::Vector(elements) => out.extend(elements),
        ExprKind::Matrix(rows) => out.extend(rows.iter().flatten()),
        ExprKind::WithUnit { value, .. } => out.push(value),
        ExprKind::Apply { args, .. } => out.extend(args.iter().map(|(_, value)| value)),
        ExprKind::Number { .. }
        | ExprKind::Bool(_)
        | ExprKind::Str(_)
        | ExprKind::Local(_)
        | ExprKind::Const(_)
        | ExprKind::BuiltinConst(_)
        | ExprKind::Study(_)
        | ExprKind::Path(_)
        | ExprKind::Model(_)
        | ExprKind::Error => {}
    }
}

/// True when `expr` (in `block`) does not depend on any signal.
pub fn is_constant(program: &Program, block: &Block, expr: &Expr) -> bool {
    let _ = program;
    let mut stack = vec![expr];
    while let Some(expr) = stack.pop() {
        match &expr.kind {
            ExprKind::Local(id) => {
                let constant = block.locals.get(id.index()).is_none_or(|local| {
                    matches!(local.kind, LocalKind::Param | LocalKind::LoopVar)
                });
                if !constant {
                    return false;
                }
            }
            ExprKind::InstancePort { .. }
            | ExprKind::Path(_)
            | ExprKind::BuiltinConst(Builtin::Time) => return false,
            _ => children(expr, &mut stack),
        }
    }
    true
}

/// Every local, instance port and path an expression reads, with the span of the read.
pub fn reads(expr: &Expr, mut visit: impl FnMut(&Expr)) {
    let mut stack = vec![expr];
    while let Some(expr) = stack.pop() {
        if matches!(
            expr.kind,
            ExprKind::Local(_) | ExprKind::InstancePort { .. } | ExprKind::Path(_)
        ) {
            visit(expr);
        }
        children(expr, &mut stack);
    }
}
