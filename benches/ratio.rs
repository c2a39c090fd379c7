//! The evaluator's figure of merit (issue 3, WORKLOAD.md): wall time of
//! `blk run examples/bench/ballistic6dof.blk` over the hand-written native program for the
//! same equations, whole process each, measured alternately in the same run.
//!
//! `cargo bench --bench ratio` (builds both in release first).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const ROUNDS: usize = 15;
const STEPS: f64 = 60_000.0;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let status = Command::new(env!("CARGO"))
        .args(["build", "--release", "--bin", "blk", "--example", "native"])
        .current_dir(root)
        .status();
    if !status.is_ok_and(|status| status.success()) {
        eprintln!("ratio: cannot build blk and the native reference");
        std::process::exit(2);
    }
    let blk = root.join("target/release/blk");
    let native = root.join("target/release/examples/native");
    let csv: PathBuf = std::env::temp_dir().join(format!("blk-ratio-{}.csv", std::process::id()));
    let model = root.join("examples/bench/ballistic6dof.blk");
    let mut blk_times = Vec::new();
    let mut native_times = Vec::new();
    for _ in 0..ROUNDS {
        blk_times.push(time(
            Command::new(&blk)
                .arg("run")
                .arg(&model)
                .arg("-o")
                .arg(&csv),
        ));
        native_times.push(time(Command::new(&native).args([
            "ballistic",
            "--t-final",
            "60",
        ])));
    }
    let _ = std::fs::remove_file(&csv);
    let _ = std::fs::remove_file(csv.with_extension("csv.json"));
    blk_times.sort();
    native_times.sort();
    let (blk_min, native_min) = (blk_times[0], native_times[0]);
    let (blk_median, native_median) = (blk_times[ROUNDS / 2], native_times[ROUNDS / 2]);
    println!(
        "blk run ballistic6dof (60 000 RK4 steps, whole process): min {:.1} ms, median {:.1} ms",
        ms(blk_min),
        ms(blk_median)
    );
    println!(
        "native reference (same equations, whole process):       min {:.1} ms, median {:.1} ms",
        ms(native_min),
        ms(native_median)
    );
    println!(
        "ratio blk / native: {:.2} (min), {:.2} (median)   [target 2.0, stretch 1.5]",
        ms(blk_min) / ms(native_min),
        ms(blk_median) / ms(native_median)
    );
    println!(
        "per step, whole process: blk {:.0} ns, native {:.0} ns",
        ms(blk_min) * 1e6 / STEPS,
        ms(native_min) * 1e6 / STEPS
    );
}

fn time(command: &mut Command) -> Duration {
    let start = Instant::now();
    let output = command.output();
    let elapsed = start.elapsed();
    match output {
        Ok(output) if output.status.success() => elapsed,
        Ok(output) => {
            eprintln!(
                "ratio: {command:?} failed: {}",
                String::from_utf8_lossy(&output.stderr)
            );
            std::process::exit(1);
        }
        Err(error) => {
            eprintln!("ratio: cannot run {command:?}: {error}");
            std::process::exit(1);
        }
    }
}

fn ms(duration: Duration) -> f64 {
    duration.as_secs_f64() * 1e3
}
