//! `stop when` through the real binary: a condition that already holds at the start stops
//! the run at t0, with the t0 row written and the status saying so (issue 19 item 7); one
//! that starts exactly on its boundary does not. Model: `tests/models/started_past.blk`.

use crate::support::blk;

const MODEL: &str = "tests/models/started_past.blk";

/// `blk run` of one sim of the model: (exit code, stderr, the CSV's data rows).
fn run_sim(sim: &str) -> (i32, String, Vec<Vec<f64>>) {
    let dir = std::env::temp_dir().join(format!("blk-stop-when-{}-{sim}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let csv = dir.join("out.csv");
    let csv_arg = csv.to_string_lossy().into_owned();
    let (code, _, stderr) = blk(&["run", MODEL, "--sim", sim, "-o", &csv_arg]);
    let text = std::fs::read_to_string(&csv).unwrap_or_default();
    let rows = text
        .lines()
        .filter(|line| !line.starts_with('#'))
        .skip(1)
        .map(|line| {
            line.split(',')
                .map(|cell| cell.trim().parse::<f64>().expect("a number"))
                .collect()
        })
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    (code, stderr, rows)
}

#[test]
fn a_condition_true_at_the_start_stops_the_run_there_with_its_row() {
    // Falling (`<`) and rising (`>`), fixed-step and adaptive.
    for sim in ["below", "above"] {
        let (code, stderr, rows) = run_sim(sim);
        assert_eq!(code, 0, "{sim}: {stderr}");
        assert!(
            stderr.contains("0 steps, 1 rows")
                && stderr.contains("stopped by its condition at t = 0 s"),
            "{sim}: {stderr}"
        );
        assert_eq!(rows, vec![vec![0.0, -1.0]], "{sim}: the t0 row only");
    }
}

#[test]
fn a_condition_on_its_boundary_at_the_start_waits_for_its_crossing() {
    // Up at 10 m/s from 0 m: back on the ground at 2 v0 / g = 2.0394 s.
    let (code, stderr, rows) = run_sim("launched");
    assert_eq!(code, 0, "{stderr}");
    let landing = 2.0 * 10.0 / 9.80665;
    let last = rows.last().expect("rows");
    assert!(
        (last[0] - landing).abs() < 1e-9,
        "landed at {} s: {stderr}",
        last[0]
    );
    assert!(last[1].abs() < 1e-9, "{last:?}");
    assert!(
        stderr.contains("stopped by its condition at t = 2.03"),
        "{stderr}"
    );
}

#[test]
fn a_condition_that_leaves_its_boundary_at_the_start_stops_at_once() {
    // Down at 1 m/s from 0 m: below the ground from the first instant after t0.
    let (code, stderr, rows) = run_sim("dropped");
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("stopped by its condition"), "{stderr}");
    let last = rows.last().expect("rows");
    assert!(
        last[0] > 0.0 && last[0] < 1e-9,
        "stopped at {} s: {stderr}",
        last[0]
    );
    assert!(last[1] <= 0.0 && last[1] > -1e-9, "{last:?}");
}
