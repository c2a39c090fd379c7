//! The Monte Carlo figure of merit (issue 3, benches/WORKLOAD.md `montecarlo`): 1000 runs of the
//! 10 s ballistic6dof variant with `blk mc --jobs 1` and `--jobs 2`, whole process each,
//! measured alternately; prints the speed-up (target ≥ 1.8 on 2 cores) and, for scale, the
//! hand-written native program doing the same runs on 1 and 2 threads.
//!
//! `cargo bench --bench montecarlo` (builds both in release first). `BLK_MC_RUNS=200`
//! shortens it.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

const ROUNDS: usize = 2;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let status = Command::new(env!("CARGO"))
        .args(["build", "--release", "--bin", "blk", "--example", "native"])
        .current_dir(root)
        .status();
    if !status.is_ok_and(|status| status.success()) {
        eprintln!("montecarlo: cannot build blk and the native reference");
        std::process::exit(2);
    }
    let runs = std::env::var("BLK_MC_RUNS").unwrap_or_else(|_| "1000".to_string());
    let blk = root.join("target/release/blk");
    let native = root.join("target/release/examples/native");
    let model = root.join("examples/bench/montecarlo.blk");
    let table = std::env::temp_dir().join(format!("blk-mc-bench-{}.csv", std::process::id()));
    let mut times: [Vec<Duration>; 4] = Default::default();
    for _ in 0..ROUNDS {
        for (slot, jobs) in [(0, "1"), (1, "2")] {
            times[slot].push(common::time(
                "montecarlo",
                Command::new(&blk)
                    .arg("mc")
                    .arg(&model)
                    .args(["--runs", &runs, "--jobs", jobs, "-o"])
                    .arg(&table),
            ));
            times[slot + 2].push(common::time(
                "montecarlo",
                Command::new(&native).args([
                    "montecarlo",
                    "--runs",
                    &runs,
                    "--jobs",
                    jobs,
                    "--t-final",
                    "10",
                ]),
            ));
        }
    }
    let _ = std::fs::remove_file(&table);
    let _ = std::fs::remove_file(table.with_extension("csv.json"));
    let best: Vec<f64> = times
        .iter()
        .map(|t| t.iter().min().map_or(f64::NAN, Duration::as_secs_f64))
        .collect();
    println!(
        "blk mc, {runs} runs of 10 s: --jobs 1 {:.2} s, --jobs 2 {:.2} s",
        best[0], best[1]
    );
    println!(
        "speed-up --jobs 2 over --jobs 1: {:.2}   [target 1.8]",
        best[0] / best[1]
    );
    println!(
        "native, same runs: 1 thread {:.2} s, 2 threads {:.2} s (speed-up {:.2}); blk / native at 2 jobs: {:.2}",
        best[2],
        best[3],
        best[2] / best[3],
        best[1] / best[3]
    );
}
