//! The operator-depth bound holds its promise: an expression at the limit
//! (`blk::syntax::MAX_OPERATOR_DEPTH`) goes through check, elaboration, both evaluators and
//! a run on a 2 MiB thread stack (the default of a spawned thread, as a Monte Carlo worker
//! or an editor thread has), and one past the limit is refused with P011 by `blk run`
//! instead of overflowing the stack.

use blk::syntax::MAX_OPERATOR_DEPTH;

use crate::support::{blk, logged_rows};

/// A model whose outputs are a left-deep sum and a right-deep power chain, each `terms`
/// operands long, and a state integrating the sum.
fn model(terms: usize) -> String {
    let sum = vec!["a"; terms].join(" + ");
    let power = vec!["b"; terms].join(" ^ ");
    format!(
        "block Deep {{\n    param a: Hz = 1 Hz\n    param b: 1 = 1\n    out total: Hz\n    out power: 1\n    state x: 1 = 0\n    der x = {sum}\n    total = {sum}\n    power = {power}\n}}\n\nsim deep {{\n    model = Deep()\n    solver = rk4(dt = 0.5 s)\n    stop = 1 s\n    log model.total, model.power, model.x\n}}\n"
    )
}

#[test]
fn an_expression_at_the_limit_runs_on_a_small_stack() {
    // A chain of n operands has n - 1 operators and one more level for its leaves.
    let text = model(MAX_OPERATOR_DEPTH);
    let worker = std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(move || {
            let analysis = blk::front::analyze_text("deep.blk", &text);
            assert!(
                analysis.diagnostics.is_empty(),
                "{:?}",
                analysis.diagnostics
            );
            let elaborated = blk::elab::elaborate(
                &analysis.program,
                &analysis.checked,
                blk::resolve::hir::StudyId(0),
            )
            .expect("elaborates");
            let mut compiled = blk::eval::compile(&elaborated.model).expect("compiles");
            let (_, compiled_rows) = logged_rows(&mut compiled, &elaborated.plan);
            let mut tree = blk::eval::tree(&elaborated.model);
            let (_, tree_rows) = logged_rows(&mut tree, &elaborated.plan);
            (compiled_rows, tree_rows)
        })
        .expect("a thread starts");
    let (compiled, tree) = worker.join().expect("no stack overflow, no panic");
    assert_eq!(compiled, tree, "the two evaluators agree");
    let terms = MAX_OPERATOR_DEPTH as f64;
    let last = compiled.last().expect("rows");
    // t, total (terms · 1 Hz), power (1^1^… = 1), x (terms · t, exact in binary).
    assert_eq!(last[1], terms);
    assert_eq!(last[2], 1.0);
    assert!(
        (last[3] - terms * last[0]).abs() <= 1e-12 * terms,
        "{last:?}"
    );
}

#[test]
fn blk_run_refuses_an_expression_past_the_limit() {
    let dir = std::env::temp_dir().join(format!("blk-depth-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let path = dir.join("deep.blk");
    std::fs::write(&path, model(30_000)).expect("the model is written");
    let output = dir.join("deep.csv");
    let (code, _, stderr) = blk(&[
        "run",
        path.to_str().expect("a UTF-8 path"),
        "-o",
        output.to_str().expect("a UTF-8 path"),
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(stderr.matches("P011").count(), 3, "{stderr}");
    assert!(
        stderr.contains("expression too deep: 30000 operations in a row"),
        "{stderr}"
    );
    assert!(!output.exists(), "nothing is written for a refused model");
    let _ = std::fs::remove_dir_all(&dir);
}
