//! Which expressions are constant for a run: made of numbers, constants, params and loop
//! variables only.

use crate::resolve::hir::{Block, Expr, ExprKind, LocalKind, Program};

/// True when `expr` (in `block`) does not depend on any signal.
pub fn is_constant(program: &Program, block: &Block, expr: &Expr) -> bool {
    let _ = program;
    let mut stack = vec![expr];
    while let Some(expr) = stack.pop() {
        match &expr.kind {
            ExprKind::Local(id) => {
                let Some(local) = block.locals.get(id.index()) else {
                    continue;
                };
                if !matches!(local.kind, LocalKind::Param | LocalKind::LoopVar) {
                    return false;
                }
            }
            ExprKind::InstancePort { .. } | ExprKind::Path(_) | ExprKind::BuiltinConst(crate::resolve::Builtin::Time) => return false,
            ExprKind::Field { base, .. } => stack.push(base),
            ExprKind::Index { base, indices } => {
                stack.push(base);
                stack.extend(indices);
            }
            ExprKind::Call { args, .. } => stack.extend(args),
            ExprKind::Unary { operand, .. } => stack.push(operand),
            ExprKind::Compare { lhs, rhs, .. } => {
                stack.push(lhs);
                stack.push(rhs);
            }
            ExprKind::Chain { first, rest } => {
                stack.push(first);
                stack.extend(rest.iter().map(|(_, _, operand)| operand));
            }
            ExprKind::If {
                cond,
                then,
                otherwise,
            } => {
                stack.push(cond);
                stack.push(then);
                stack.push(otherwise);
            }
            ExprKind::Vector(elements) => stack.extend(elements),
            ExprKind::Matrix(rows) => stack.extend(rows.iter().flatten()),
            ExprKind::WithUnit { value, .. } => stack.push(value),
            ExprKind::Range { lo, hi } => {
                stack.push(lo);
                stack.push(hi);
            }
            ExprKind::Apply { args, .. } => stack.extend(args.iter().map(|(_, value)| value)),
            ExprKind::Number { .. }
            | ExprKind::Bool(_)
            | ExprKind::Str(_)
            | ExprKind::Const(_)
            | ExprKind::BuiltinConst(_)
            | ExprKind::Study(_)
            | ExprKind::Model(_)
            | ExprKind::Error => {}
        }
    }
    true
}

/// Every local, instance port and path an expression reads, with the span of the read.
pub fn reads(expr: &Expr, mut visit: impl FnMut(&Expr)) {
    let mut stack = vec![expr];
    while let Some(expr) = stack.pop() {
        match &expr.kind {
            ExprKind::Local(_) | ExprKind::InstancePort { .. } | ExprKind::Path(_) => {
                visit(expr);
                if let ExprKind::InstancePort {
                    index: Some(index), ..
                } = &expr.kind
                {
                    stack.push(index);
                }
            }
            ExprKind::Field { base, .. } => stack.push(base),
            ExprKind::Index { base, indices } => {
                stack.push(base);
                stack.extend(indices);
            }
            ExprKind::Call { args, .. } => stack.extend(args),
            ExprKind::Unary { operand, .. } => stack.push(operand),
            ExprKind::Compare { lhs, rhs, .. } => {
                stack.push(lhs);
                stack.push(rhs);
            }
            ExprKind::Chain { first, rest } => {
                stack.push(first);
                stack.extend(rest.iter().map(|(_, _, operand)| operand));
            }
            ExprKind::If {
                cond,
                then,
                otherwise,
            } => {
                stack.push(cond);
                stack.push(then);
                stack.push(otherwise);
            }
            ExprKind::Vector(elements) => stack.extend(elements),
            ExprKind::Matrix(rows) => stack.extend(rows.iter().flatten()),
            ExprKind::WithUnit { value, .. } => stack.push(value),
            ExprKind::Range { lo, hi } => {
                stack.push(lo);
                stack.push(hi);
            }
            ExprKind::Apply { args, .. } => stack.extend(args.iter().map(|(_, value)| value)),
            _ => {}
        }
    }
}
