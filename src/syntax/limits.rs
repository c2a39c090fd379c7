//! The bound on operator depth. In: a parsed file (or one expression). Out: the same tree
//! with every expression deeper than [`MAX_OPERATOR_DEPTH`] replaced by an `Error` node,
//! and one P-diagnostic per such expression. It must not change any expression within the
//! bound.
//!
//! The parser keeps a run of one precedence level flat (`Chain`), so the syntax tree of a
//! 30 000-term sum is shallow; but elaboration turns a chain into the binary operations
//! the evaluator runs, and those are as deep as the chain is long. Every stage after the
//! parse may then walk an expression recursively, on whatever stack it runs on (an editor
//! thread, a Monte Carlo worker), as long as it stays within this bound: this is what lets
//! them do so without each needing its own limit.

use super::ast::{Expr, ExprKind, File, Item, Stmt, StudyStmt};
use crate::base::{Code, Diagnostic};

/// The deepest binary-operation tree an expression may stand for: the length of its
/// longest chain of operators, plus one per level of other nesting. A thousand-term sum is
/// within it; a longer one is better written as `sum` of a vector or split into `let`s.
pub const MAX_OPERATOR_DEPTH: usize = 1000;

/// Replace every root expression of `file` that is too deep by an error node, with its
/// diagnostic.
pub(super) fn bound_file(file: &mut File, diagnostics: &mut Vec<Diagnostic>) {
    for item in &mut file.items {
        match item {
            Item::Const(constant) => bound_expr(&mut constant.value, diagnostics),
            Item::Block(block) => {
                for stmt in &mut block.body {
                    match stmt {
                        Stmt::Decl(decl) => {
                            if let Some(value) = &mut decl.value {
                                bound_expr(value, diagnostics);
                            }
                        }
                        Stmt::Der { value, .. } => bound_expr(value, diagnostics),
                        Stmt::Assign { target, value, .. } => {
                            bound_expr(target, diagnostics);
                            bound_expr(value, diagnostics);
                        }
                        Stmt::Warn { cond, message, .. } => {
                            bound_expr(cond, diagnostics);
                            if let Some(message) = message {
                                bound_expr(message, diagnostics);
                            }
                        }
                        Stmt::Error(_) => {}
                    }
                }
            }
            Item::Study(study) => {
                for stmt in &mut study.body {
                    match stmt {
                        StudyStmt::Setting { value, .. } => bound_expr(value, diagnostics),
                        StudyStmt::When { cond, .. } => bound_expr(cond, diagnostics),
                        StudyStmt::Directive { entries, every, .. } => {
                            for entry in entries {
                                bound_expr(&mut entry.path, diagnostics);
                            }
                            if let Some(every) = every {
                                bound_expr(every, diagnostics);
                            }
                        }
                        StudyStmt::Vary { target, dist, .. } => {
                            bound_expr(target, diagnostics);
                            bound_expr(dist, diagnostics);
                        }
                        StudyStmt::Error(_) => {}
                    }
                }
            }
            Item::Use(_) | Item::Error(_) => {}
        }
    }
}

/// Replace `expr` by an error node if it is too deep, with its diagnostic.
pub(super) fn bound_expr(expr: &mut Expr, diagnostics: &mut Vec<Diagnostic>) {
    let depth = operator_depth(expr);
    if depth <= MAX_OPERATOR_DEPTH {
        return;
    }
    diagnostics.push(
        Diagnostic::new(
            Code::ExpressionTooDeep,
            format!(
                "expression too deep: {depth} operations in a row (the limit is {MAX_OPERATOR_DEPTH})"
            ),
            expr.span,
            "this expression",
        )
        .with_help(
            "split it into `let` bindings, or add the elements of a vector with `sum(...)`",
        ),
    );
    expr.kind = ExprKind::Error;
}

/// The depth of the binary-operation tree `expr` stands for (an upper bound: a chain of
/// `n` operators adds `n` to the deepest of its operands). Recursion here follows the
/// syntax tree, whose depth the lexer bounds (`MAX_NESTING`), never a chain's length.
fn operator_depth(expr: &Expr) -> usize {
    let mut deepest_child = 0;
    expr.for_each_child(&mut |child| deepest_child = deepest_child.max(operator_depth(child)));
    let own = match &expr.kind {
        ExprKind::Chain { rest, .. } => rest.len(),
        _ => 1,
    };
    deepest_child.saturating_add(own)
}

#[cfg(test)]
mod tests {
    use crate::base::{Code, FileId};
    use crate::syntax::{parse, parse_expr};

    fn sum(terms: usize) -> String {
        vec!["a"; terms].join(" + ")
    }

    #[test]
    fn a_chain_at_the_limit_is_kept_and_one_past_it_is_refused() {
        let at = super::MAX_OPERATOR_DEPTH;
        let parsed = parse_expr(FileId(0), &sum(at));
        assert!(parsed.diagnostics.is_empty(), "{:?}", parsed.diagnostics);
        assert!(parsed.expr.is_some());
        let parsed = parse_expr(FileId(0), &sum(at + 2));
        assert_eq!(parsed.diagnostics.len(), 1);
        assert_eq!(parsed.diagnostics[0].code, Code::ExpressionTooDeep);
        assert!(parsed.expr.is_none());
    }

    #[test]
    fn nesting_adds_to_the_depth_of_its_chains() {
        // Ten nested levels of 120-term sums: 1 200 deep although each chain is short.
        let mut text = "a".to_string();
        for _ in 0..10 {
            text = format!("({} + {text})", sum(119));
        }
        let file = format!("block B {{\n    out y: 1\n    y = {text}\n}}\n");
        let parsed = parse(FileId(0), &file);
        let codes: Vec<Code> = parsed.diagnostics.iter().map(|d| d.code).collect();
        assert_eq!(codes, vec![Code::ExpressionTooDeep]);
    }

    #[test]
    fn every_kind_of_root_is_bounded() {
        let deep = sum(1500);
        let file = format!(
            "const C: 1 = {deep}\nblock B {{\n    param p: 1 = {deep}\n    out y: 1\n    y = {deep}\n    warn when {deep} > 0, \"w\"\n}}\nsim S {{\n    model = B()\n    stop = ({deep}) * 1 s\n    stop when {deep} > 0\n}}\n"
        );
        let parsed = parse(FileId(0), &file);
        let refused = parsed
            .diagnostics
            .iter()
            .filter(|d| d.code == Code::ExpressionTooDeep)
            .count();
        assert_eq!(refused, 6, "{:?}", parsed.diagnostics);
    }
}
