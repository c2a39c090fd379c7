//! The evaluator's figure of merit (issue 3, benches/WORKLOAD.md): wall time of
//! `blk run examples/bench/ballistic6dof.blk` over the hand-written native program for the
//! same equations, whole process each, measured alternately in the same run; and the cost
//! of one RK4 step for each, net of start-up (the 60 s run less a one-step run, over the
//! 59 999 steps between).
//!
//! `cargo bench --bench ratio` (builds both in release first).
//! `cargo bench --bench ratio -- --callgrind` also counts instructions with
//! `valgrind --tool=callgrind` (stable on a noisy machine): the 2 s variant (2 000 steps)
//! and the 1 s variant of each, whose difference over 1 000 is the instructions per step
//! without start-up.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const ROUNDS: usize = 15;
const STEPS: f64 = 60_000.0;

fn main() {
    let callgrind = std::env::args().any(|arg| arg == "--callgrind");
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
    let dir = std::env::temp_dir().join(format!("blk-ratio-{}", std::process::id()));
    if let Err(error) = std::fs::create_dir_all(&dir) {
        eprintln!("ratio: cannot make {}: {error}", dir.display());
        std::process::exit(2);
    }
    let csv = dir.join("out.csv");
    let model = root.join("examples/bench/ballistic6dof.blk");
    let short = |seconds: &str| variant(&model, &dir, seconds);
    let one_step = short("1 ms");

    let blk_run = |model: &Path| {
        let mut command = Command::new(&blk);
        command.arg("run").arg(model).arg("-o").arg(&csv);
        command
    };
    let native_run = |t_final: &str| {
        let mut command = Command::new(&native);
        command.args(["ballistic", "--t-final", t_final]);
        command
    };
    let (mut blk_times, mut native_times) = (Vec::new(), Vec::new());
    let (mut blk_start, mut native_start) = (Vec::new(), Vec::new());
    for _ in 0..ROUNDS {
        blk_times.push(common::time("ratio", &mut blk_run(&model)));
        native_times.push(common::time("ratio", &mut native_run("60")));
        blk_start.push(common::time("ratio", &mut blk_run(&one_step)));
        native_start.push(common::time("ratio", &mut native_run("0.001")));
    }
    for times in [
        &mut blk_times,
        &mut native_times,
        &mut blk_start,
        &mut native_start,
    ] {
        times.sort();
    }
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
        "start-up (one-step run, min): blk {:.1} ms, native {:.1} ms",
        ms(blk_start[0]),
        ms(native_start[0])
    );
    let per_step =
        |run: Duration, start: Duration| (ms(run) - ms(start)).max(0.0) * 1e6 / (STEPS - 1.0);
    let (blk_step, native_step) = (
        per_step(blk_min, blk_start[0]),
        per_step(native_min, native_start[0]),
    );
    println!(
        "per RK4 step, net of start-up (min): blk {blk_step:.0} ns, native {native_step:.0} ns, ratio {:.2}",
        blk_step / native_step
    );
    println!(
        "per step, whole process (min): blk {:.0} ns, native {:.0} ns",
        ms(blk_min) * 1e6 / STEPS,
        ms(native_min) * 1e6 / STEPS
    );

    if callgrind {
        let (two, one) = (short("2 s"), short("1 s"));
        let blk_two = instructions(&mut blk_run(&two));
        let blk_one = instructions(&mut blk_run(&one));
        let native_two = instructions(&mut native_run("2"));
        let native_one = instructions(&mut native_run("1"));
        match (blk_two, blk_one, native_two, native_one) {
            (Some(b2), Some(b1), Some(n2), Some(n1)) => {
                let (b, n) = (
                    b2.saturating_sub(b1) as f64 / 1000.0,
                    n2.saturating_sub(n1) as f64 / 1000.0,
                );
                println!(
                    "callgrind, 2 s run (2 000 steps, whole process): blk {b2} instructions, native {n2} ({:.2}×)",
                    b2 as f64 / n2 as f64
                );
                println!(
                    "callgrind, instructions per RK4 step (2 s run less 1 s run, / 1 000): blk {b:.0}, native {n:.0} ({:.2}×)",
                    b / n
                );
            }
            _ => println!("callgrind: valgrind is not available or failed"),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The benchmark model with another stop time, in `dir`.
fn variant(model: &Path, dir: &Path, stop: &str) -> PathBuf {
    let text = match std::fs::read_to_string(model) {
        Ok(text) if text.contains("stop = 60 s") => text,
        _ => {
            eprintln!("ratio: {} has no `stop = 60 s`", model.display());
            std::process::exit(2);
        }
    };
    let path = dir.join(format!("ballistic6dof-{}.blk", stop.replace(' ', "")));
    let text = text.replace("stop = 60 s", &format!("stop = {stop}"));
    if let Err(error) = std::fs::write(&path, text) {
        eprintln!("ratio: cannot write {}: {error}", path.display());
        std::process::exit(2);
    }
    path
}

/// Instructions of a whole process under callgrind, or `None` without valgrind.
fn instructions(command: &mut Command) -> Option<u64> {
    let mut valgrind = Command::new("valgrind");
    valgrind
        .arg("--tool=callgrind")
        .arg("--callgrind-out-file=/dev/null")
        .arg(command.get_program())
        .args(command.get_args());
    let output = valgrind.output().ok()?;
    if !output.status.success() {
        return None;
    }
    let stderr = String::from_utf8_lossy(&output.stderr);
    let line = stderr.lines().find(|line| line.contains("Collected :"))?;
    let count = line.rsplit(':').next()?.trim().replace(',', "");
    count.parse().ok()
}

fn ms(duration: Duration) -> f64 {
    duration.as_secs_f64() * 1e3
}
