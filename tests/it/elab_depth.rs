//! Long expressions through elaboration and both evaluators on a 2 MB thread stack (issue
//! 19 item 8): a sum of many terms (`x = a + a + …`, one flat `Chain` in the source) and a
//! chain of powers (`a ^ a ^ …`). Elaboration turns such a chain into nested binary flat
//! expressions as deep as the chain is long, and the walks after it (slot reads, modes,
//! the evaluators) recurse on that depth; these tests pin a length that must survive.
//!
//! The parser bounds a source expression (`MAX_OPERATOR_DEPTH`, P011), so the longest
//! chain a source can hold is what these tests run; beyond `MAX_FLAT_DEPTH` (4 096)
//! elaboration would refuse a flat expression too (E005), a second guard for depth that
//! elaboration itself adds.
//!
//! `BLK_DEPTH_PROBE=sum:20000` (or `pow:…`) runs the probe test at that length instead, to
//! measure where the stack gives out (a stack overflow aborts the test process).

use blk::base::Code;
use blk::elab::elaborate;
use blk::front;
use blk::resolve::hir::StudyId;

use crate::support::logged_rows;

/// The stack of the probing thread.
const STACK: usize = 2 << 20;

/// The model: `x` is `n` terms of `a` joined by `op`, logged once.
fn model(op: &str, n: usize) -> String {
    let terms = vec!["a"; n].join(&format!(" {op} "));
    format!(
        "block Long {{\n    in a: 1 = 1\n    out x: 1\n    x = {terms}\n}}\n\
         sim long {{\n    model = Long()\n    solver = euler(dt = 0.5 s)\n    stop = 1 s\n    log model.x\n}}\n"
    )
}

/// Check, elaborate, compile and run the model on a thread of [`STACK`] bytes, with the
/// tree evaluator too; the last logged `x` of each.
fn run_on_small_stack(op: &'static str, n: usize) -> (f64, f64) {
    let worker = std::thread::Builder::new()
        .stack_size(STACK)
        .spawn(move || {
            let analysis = front::analyze_text("long.blk", &model(op, n));
            assert!(!analysis.has_errors(), "{:?}", analysis.diagnostics);
            let elaborated = elaborate(&analysis.program, &analysis.checked, StudyId(0))
                .expect("the sim elaborates");
            let mut compiled = blk::eval::compile(&elaborated.model).expect("the model compiles");
            let (_, rows) = logged_rows(&mut compiled, &elaborated.plan);
            let mut tree = blk::eval::tree(&elaborated.model);
            let (_, tree_rows) = logged_rows(&mut tree, &elaborated.plan);
            let last = |rows: &[Vec<f64>]| rows.last().and_then(|row| row.get(1)).copied();
            (
                last(&rows).unwrap_or(f64::NAN),
                last(&tree_rows).unwrap_or(f64::NAN),
            )
        })
        .expect("the thread starts");
    worker.join().expect("the worker finishes")
}

/// The lengths tried: `BLK_DEPTH_PROBE`, else the longest chain the parser lets through
/// (measured on a release build with 2 MB: 3 000 survives, 4 000 overflows).
fn lengths() -> Vec<(&'static str, usize)> {
    match std::env::var("BLK_DEPTH_PROBE") {
        Ok(probe) => {
            let (kind, n) = probe.split_once(':').unwrap_or((probe.as_str(), "0"));
            let op = if kind == "pow" { "^" } else { "+" };
            vec![(op, n.parse().unwrap_or(0))]
        }
        Err(_) => vec![
            ("+", blk::syntax::MAX_OPERATOR_DEPTH),
            ("^", blk::syntax::MAX_OPERATOR_DEPTH),
        ],
    }
}

#[test]
fn a_long_sum_and_a_long_power_chain_run_on_a_small_stack() {
    for (op, n) in lengths() {
        let expected = if op == "+" { n as f64 } else { 1.0 };
        assert_eq!(
            run_on_small_stack(op, n),
            (expected, expected),
            "{op} × {n}"
        );
    }
}

#[test]
fn an_expression_too_deep_is_refused_before_any_stage_walks_it() {
    for op in ["+", "^"] {
        let worker = std::thread::Builder::new()
            .stack_size(STACK)
            .spawn(move || {
                let analysis = front::analyze_text("long.blk", &model(op, 30_000));
                // Errors only: the input the refused expression read is then unread (W005).
                analysis
                    .diagnostics
                    .iter()
                    .filter(|diagnostic| diagnostic.is_error())
                    .map(|diagnostic| (diagnostic.code, diagnostic.message.clone()))
                    .collect::<Vec<_>>()
            })
            .expect("the thread starts");
        let diagnostics = worker.join().expect("the worker finishes");
        assert_eq!(
            diagnostics,
            vec![(
                Code::ExpressionTooDeep,
                "expression too deep: 30000 operations in a row (the limit is 1000)".to_string()
            )],
            "{op}"
        );
    }
}
