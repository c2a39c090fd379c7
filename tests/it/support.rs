//! What the tests that drive the real binary share.

use std::process::Command;

use blk::elab::RunPlan;
use blk::eval::Evaluator;
use blk::solve::run::{RunReport, run};

/// Run `blk` in the project folder: (exit code, stdout, stderr).
pub fn blk(args: &[&str]) -> (i32, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_blk"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("blk runs");
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// Run `plan` on `evaluator` in process: the report and the logged rows (time first, then
/// the plan's columns).
pub fn logged_rows(evaluator: &mut dyn Evaluator, plan: &RunPlan) -> (RunReport, Vec<Vec<f64>>) {
    let mut rows = Vec::new();
    let report = run(evaluator, plan, &mut |t, slots| {
        let mut row = vec![t];
        row.extend(plan.columns.iter().map(|column| slots[column.slot]));
        rows.push(row);
        Ok(())
    })
    .expect("the run completes");
    (report, rows)
}
