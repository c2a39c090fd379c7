//! `blk run` refuses an expression past the operator-depth bound
//! (`blk::syntax::MAX_OPERATOR_DEPTH`) with P011 instead of overflowing its stack, and
//! writes nothing (`elab_depth.rs` runs one at the bound on a 2 MiB stack).

use crate::support::blk;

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
