//! Held values through `blk run` and `blk mc`: a zero-order hold switches exactly at its
//! sample instants, noise has the statistics it declares, and draws are reproducible and
//! independent per run.

use crate::support::blk;
use std::path::PathBuf;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("blk-held-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

/// Data rows of a CSV as numbers (comments and the header dropped).
fn rows(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .filter(|line| !line.starts_with('#'))
        .skip(1)
        .map(|line| {
            line.split(',')
                .map(|cell| cell.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect()
}

#[test]
fn a_zero_order_hold_switches_exactly_at_whole_seconds() {
    let out = temp("sampled.csv");
    let (code, _, stderr) = blk(&[
        "run",
        "tests/models/held.blk",
        "--sim",
        "sampled",
        "-o",
        out.to_str().unwrap_or_default(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&out).expect("written");
    let table = rows(&text);
    assert_eq!(table.len(), 9, "rows at 0, 0.7, …, 4.9 s and the stop time");
    for row in &table {
        let (t, held) = (row[0], row[1]);
        assert_eq!(held, (t + 1e-9).floor(), "at t = {t}");
    }
    // ∫ floor(t) dt over [0, 5] s = 0 + 1 + 2 + 3 + 4 = 10 s²: exact only if every major
    // step ends on the whole seconds (dt = 0.3 s does not divide 1 s) and no integrator
    // stage sees the next sample early.
    let last = table.last().expect("a last row");
    assert_eq!(last[0], 5.0);
    assert!((last[2] - 10.0).abs() <= 1e-12 * 10.0, "area {}", last[2]);
}

#[test]
fn noise_has_the_declared_statistics_and_is_reproducible() {
    let out = temp("noisy.csv");
    let path = out.to_str().unwrap_or_default().to_string();
    let (code, _, stderr) = blk(&[
        "run",
        "tests/models/held.blk",
        "--sim",
        "noisy",
        "-o",
        &path,
    ]);
    assert_eq!(code, 0, "{stderr}");
    let first = std::fs::read(&out).expect("written");
    let (code, _, stderr) = blk(&[
        "run",
        "tests/models/held.blk",
        "--sim",
        "noisy",
        "-o",
        &path,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        first,
        std::fs::read(&out).expect("written"),
        "the same seed gives the same file"
    );
    let table = rows(&String::from_utf8_lossy(&first));
    assert_eq!(table.len(), 100_001);
    let n = table.len() as f64;
    let stats = |column: usize| {
        let mean = table.iter().map(|row| row[column]).sum::<f64>() / n;
        let var = table
            .iter()
            .map(|row| (row[column] - mean).powi(2))
            .sum::<f64>()
            / (n - 1.0);
        (mean, var.sqrt())
    };
    // Within 4 standard errors: of the mean sd/√n, of the standard deviation sd/√(2n).
    let (mean, sd) = stats(1);
    assert!(
        (mean - 1.0).abs() < 4.0 * 2.0 / n.sqrt(),
        "gauss mean {mean}"
    );
    assert!(
        (sd - 2.0).abs() < 4.0 * 2.0 / (2.0 * n).sqrt(),
        "gauss sd {sd}"
    );
    let (mean, sd) = stats(2);
    let uniform_sd = 8.0 / 12f64.sqrt();
    assert!(
        (mean - 1.0).abs() < 4.0 * uniform_sd / n.sqrt(),
        "uniform mean {mean}"
    );
    assert!(
        (sd - uniform_sd).abs() < 4.0 * 0.75 * uniform_sd / n.sqrt(),
        "uniform sd {sd}"
    );
    assert!(table.iter().all(|row| (-3.0..5.0).contains(&row[2])));
    // Consecutive draws are not correlated (lag-1 correlation within 4/√n of 0).
    let (mean, sd) = stats(1);
    let lag: f64 = table
        .windows(2)
        .map(|pair| (pair[0][1] - mean) * (pair[1][1] - mean))
        .sum::<f64>()
        / ((n - 1.0) * sd * sd);
    assert!(lag.abs() < 4.0 / n.sqrt(), "lag-1 correlation {lag}");
}

#[test]
fn each_dispersion_run_draws_its_own_noise_whatever_the_jobs() {
    let one = temp("noises1.csv");
    let two = temp("noises2.csv");
    for (file, jobs) in [(&one, "1"), (&two, "2")] {
        let (code, _, stderr) = blk(&[
            "mc",
            "tests/models/held.blk",
            "--jobs",
            jobs,
            "-o",
            file.to_str().unwrap_or_default(),
        ]);
        assert_eq!(code, 0, "{stderr}");
    }
    let text = std::fs::read_to_string(&one).expect("written");
    assert_eq!(text, std::fs::read_to_string(&two).expect("written"));
    let table: Vec<Vec<String>> = text
        .lines()
        .filter(|line| !line.starts_with('#'))
        .skip(1)
        .map(|line| line.split(',').map(String::from).collect())
        .collect();
    assert_eq!(table.len(), 20);
    let mut draws: Vec<&String> = table.iter().map(|row| &row[4]).collect();
    draws.sort();
    draws.dedup();
    assert_eq!(draws.len(), 20, "every run has its own draw");
}

#[test]
fn latches_switch_at_located_instants_inside_a_step() {
    let out = temp("switching.csv");
    let (code, _, stderr) = blk(&[
        "run",
        "tests/models/switching.blk",
        "-o",
        out.to_str().unwrap_or_default(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let table = rows(&std::fs::read_to_string(&out).expect("written"));
    let last = table.last().expect("a last row");
    assert_eq!(last[0], 3.0);
    // The ramp reaches 0.55 at t = 0.55 s, inside the RK4 step from 0.5 to 0.6 s: each
    // trigger's output integrates to 3 - 0.55 s (2.4 if it switched at the step's end),
    // and the hold keeps 10 cos(0.55) (10 cos(0.6) at the step's end). Located to 1e-12 s,
    // and a constant integrates exactly: 1e-12 relative.
    let close = |got: f64, want: f64| (got - want).abs() <= 1e-12 * want.abs();
    assert!(close(last[1], 2.45), "trigger area {}", last[1]);
    assert!(close(last[2], 2.45), "positive trigger area {}", last[2]);
    assert!(close(last[3], 10.0 * 0.55f64.cos()), "held {}", last[3]);
    // sin(2π t) crosses 0.5 upwards at t = 1/12 + k s: the count integrates to
    // (3 - 1/12) + (2 - 1/12) + (1 - 1/12) = 5.75 s; each instant is located to 1e-12 s,
    // and regula falsi stops on the far side of the zero, so 3 × 1e-12 s in all.
    assert!((last[4] - 5.75).abs() <= 3e-12, "count area {}", last[4]);
}
