//! The `constellation` variant of benches/WORKLOAD.md: N satellites under point-mass + J2 gravity,
//! RK4 at 10 s for one day (8 640 steps), as `examples/bench/constellation.blk` (an array of
//! N instances) run by `blk run`, against the hand-written native program
//! (`benches/native/constellation.rs`), for N = 1, 10, 100, 1 000 and 10 000. Both are
//! timed as whole processes, alternately; the figure of merit is ns per satellite-step
//! (wall / (N × steps)), which must stay flat in N.
//!
//! `cargo bench --bench constellation` (builds both in release first; the N = 10 000 run
//! of blk takes a while). `cargo bench --bench constellation -- --t-final 8640` runs a
//! tenth of a day instead; `--max-n 1000` stops earlier.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

const DT: f64 = 10.0;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let option = |name: &str| {
        args.iter()
            .position(|arg| arg == name)
            .and_then(|at| args.get(at + 1))
            .and_then(|value| value.parse::<f64>().ok())
    };
    let t_final = option("--t-final").unwrap_or(86_400.0);
    let max_n = option("--max-n").unwrap_or(10_000.0);
    let steps = (t_final / DT).round();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let status = Command::new(env!("CARGO"))
        .args(["build", "--release", "--bin", "blk", "--example", "native"])
        .current_dir(root)
        .status();
    if !status.is_ok_and(|status| status.success()) {
        eprintln!("constellation: cannot build blk and the native reference");
        std::process::exit(2);
    }
    let blk = root.join("target/release/blk");
    let native = root.join("target/release/examples/native");
    let model = root.join("examples/bench/constellation.blk");
    let text = match std::fs::read_to_string(&model) {
        Ok(text) if text.contains("Constellation(n = 100)") && text.contains("stop = 1 day") => {
            text
        }
        _ => {
            eprintln!("constellation: {} lacks its sim settings", model.display());
            std::process::exit(2);
        }
    };
    let dir = std::env::temp_dir().join(format!("blk-constellation-{}", std::process::id()));
    if let Err(error) = std::fs::create_dir_all(&dir) {
        eprintln!("constellation: cannot make {}: {error}", dir.display());
        std::process::exit(2);
    }
    let csv = dir.join("out.csv");
    println!(
        "constellation, {steps} RK4 steps of {DT} s, whole process, min of the rounds (ns per satellite-step)"
    );
    println!(
        "{:>6} {:>12} {:>12} {:>8} {:>10} {:>10}",
        "N", "blk", "native", "ratio", "blk ms", "native ms"
    );
    for n in [1usize, 10, 100, 1_000, 10_000] {
        if n as f64 > max_n {
            break;
        }
        let path = dir.join(format!("constellation-{n}.blk"));
        let variant = text
            .replace("Constellation(n = 100)", &format!("Constellation(n = {n})"))
            .replace("stop = 1 day", &format!("stop = {t_final} s"))
            .replace("every 1 day", &format!("every {t_final} s"));
        if let Err(error) = std::fs::write(&path, variant) {
            eprintln!("constellation: cannot write {}: {error}", path.display());
            std::process::exit(2);
        }
        let rounds = if n >= 10_000 {
            1
        } else if n >= 1_000 {
            2
        } else {
            5
        };
        let (mut blk_best, mut native_best) = (Duration::MAX, Duration::MAX);
        for _ in 0..rounds {
            let blk_time = common::time(
                "constellation",
                Command::new(&blk).arg("run").arg(&path).arg("-o").arg(&csv),
            );
            let native_time = common::time(
                "constellation",
                Command::new(&native).args([
                    "constellation",
                    "--n",
                    &n.to_string(),
                    "--t-final",
                    &t_final.to_string(),
                ]),
            );
            blk_best = blk_best.min(blk_time);
            native_best = native_best.min(native_time);
        }
        let per = |d: Duration| d.as_secs_f64() * 1e9 / (n as f64 * steps);
        println!(
            "{n:>6} {:>12.1} {:>12.1} {:>8.2} {:>10.1} {:>10.1}",
            per(blk_best),
            per(native_best),
            per(blk_best) / per(native_best),
            blk_best.as_secs_f64() * 1e3,
            native_best.as_secs_f64() * 1e3
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
