//! Walking expressions: which are constant for a run (made of numbers, constants, params
//! and loop variables only), and which signals they read.

use crate::resolve::Builtin;
use crate::resolve::hir;

/// Push the direct sub-expressions of `expr` (the index of an instance port included).
pub fn children<'e>(expr: &'e hir::Expr, out: &mut Vec<&'e hir::Expr>) {
    match &expr.kind {
        hir::ExprKind::InstancePort { index, .. } => out.extend(index.as_deref()),
        hir::ExprKind::Field { base, .. } => out.push(base),
        hir::ExprKind::Index { base, indices } => {
            out.push(base);
            out.extend(indices);
        }
        hir::ExprKind::Call { args, .. } => out.extend(args),
        hir::ExprKind::Unary { operand, .. } => out.push(operand),
        hir::ExprKind::Compare { lhs, rhs, .. } | hir::ExprKind::Range { lo: lhs, hi: rhs } => {
            out.push(lhs);
            out.push(rhs);
        }
        hir::ExprKind::Chain { first, rest } => {
            out.push(first);
            out.extend(rest.iter().map(|(_, _, operand)| operand));
        }
        hir::ExprKind::If {
            cond,
            then,
            otherwise,
        } => {
            out.push(cond);
            out.push(then);
            out.push(otherwise);
        }
        hir::ExprKind::Vector(elements) => out.extend(elements),
        hir::ExprKind::Matrix(rows) => out.extend(rows.iter().flatten()),
        hir::ExprKind::WithUnit { value, .. } => out.push(value),
        hir::ExprKind::Apply { args, .. } => out.extend(args.iter().map(|(_, value)| value)),
        hir::ExprKind::Number { .. }
        | hir::ExprKind::Bool(_)
        | hir::ExprKind::Str(_)
        | hir::ExprKind::Local(_)
        | hir::ExprKind::Const(_)
        | hir::ExprKind::BuiltinConst(_)
        | hir::ExprKind::Study(_)
        | hir::ExprKind::Path(_)
        | hir::ExprKind::Model(_)
        | hir::ExprKind::Error => {}
    }
}

/// True when `expr` (in `block`) does not depend on any signal.
pub fn is_constant(program: &hir::Program, block: &hir::Block, expr: &hir::Expr) -> bool {
    let _ = program;
    let mut stack = vec![expr];
    while let Some(expr) = stack.pop() {
        match &expr.kind {
            hir::ExprKind::Local(id) => {
                let constant = block.locals.get(id.index()).is_none_or(|local| {
                    matches!(local.kind, hir::LocalKind::Param | hir::LocalKind::LoopVar)
                });
                if !constant {
                    return false;
                }
            }
            hir::ExprKind::InstancePort { .. }
            | hir::ExprKind::Path(_)
            | hir::ExprKind::BuiltinConst(Builtin::Time) => return false,
            _ => children(expr, &mut stack),
        }
    }
    true
}

/// Every local, instance port and path an expression reads, with the span of the read.
pub fn reads(expr: &hir::Expr, mut visit: impl FnMut(&hir::Expr)) {
    let mut stack = vec![expr];
    while let Some(expr) = stack.pop() {
        if matches!(
            expr.kind,
            hir::ExprKind::Local(_) | hir::ExprKind::InstancePort { .. } | hir::ExprKind::Path(_)
        ) {
            visit(expr);
        }
        children(expr, &mut stack);
    }
}
