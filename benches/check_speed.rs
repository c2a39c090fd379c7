//! How fast is `blk check` on a large model?
//!
//! `cargo bench --bench check_speed` writes the generated model (see [`gen_model`], at the end of this file) to
//! `target/bench/big_model.blk`, then runs the release binary `blk check` on it `RUNS`
//! times, alternating with runs on an empty file (the process start-up cost), one process
//! at a time, and prints the line count, min/median wall times, the exit code and the
//! diagnostics found.
//!
//! `cargo bench --bench check_speed -- --write-only PATH` only writes the model to PATH.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// Timed runs of each file.
const RUNS: usize = 20;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("check_speed: {message}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let model = gen_model::model();
    let lines = model.lines().count();

    // `cargo bench` passes `--bench`; anything else but `--write-only PATH` is ignored.
    if let Some(position) = args.iter().position(|arg| arg == "--write-only") {
        let path = args.get(position + 1).ok_or("--write-only needs a PATH")?;
        write(Path::new(path), &model)?;
        println!("wrote {lines} lines ({} bytes) to {path}", model.len());
        return Ok(());
    }

    let target = target_dir();
    let bench_dir = target.join("bench");
    let model_path = bench_dir.join("big_model.blk");
    let empty_path = bench_dir.join("empty.blk");
    write(&model_path, &model)?;
    write(&empty_path, "")?;
    let blk = blk_binary(&target)?;
    println!(
        "model: {} ({lines} lines, {} bytes)",
        model_path.display(),
        model.len()
    );
    println!("binary: {}", blk.display());

    // Warm the page cache and report what the front end thinks of the model.
    let report = diagnostics(&blk, &model_path)?;
    println!("{report}");

    let mut model_times = Vec::with_capacity(RUNS);
    let mut empty_times = Vec::with_capacity(RUNS);
    let mut exit = None;
    for _ in 0..RUNS {
        let (elapsed, code) = time_check(&blk, &model_path)?;
        model_times.push(elapsed);
        exit = Some(code);
        let (elapsed, _) = time_check(&blk, &empty_path)?;
        empty_times.push(elapsed);
    }
    let (model_min, model_median) = min_median(&mut model_times);
    let (empty_min, empty_median) = min_median(&mut empty_times);
    println!(
        "blk check big_model.blk: {lines} lines, min {:.1} ms, median {:.1} ms over {RUNS} runs, exit code {}",
        ms(model_min),
        ms(model_median),
        exit.map_or_else(|| "?".to_string(), |code| code.to_string()),
    );
    println!(
        "blk check empty.blk (start-up): min {:.1} ms, median {:.1} ms",
        ms(empty_min),
        ms(empty_median)
    );
    // Wall times mean little on a busy machine; say how busy it was.
    if let Ok(load) = std::fs::read_to_string("/proc/loadavg") {
        let load: Vec<&str> = load.split_whitespace().take(3).collect();
        println!("load average after the runs: {}", load.join(" "));
    }
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    if let Some(parent) = path
        .parent()
        .filter(|parent| !parent.as_os_str().is_empty())
    {
        std::fs::create_dir_all(parent)
            .map_err(|error| format!("cannot create {}: {error}", parent.display()))?;
    }
    std::fs::write(path, text).map_err(|error| format!("cannot write {}: {error}", path.display()))
}

fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("target"),
    }
}

/// The `blk` that cargo built for this bench (release profile), else `target/release/blk`,
/// built if missing.
fn blk_binary(target: &Path) -> Result<PathBuf, String> {
    if let Some(path) = option_env!("CARGO_BIN_EXE_blk")
        .map(PathBuf::from)
        .filter(|path| path.is_file())
    {
        return Ok(path);
    }
    let path = target
        .join("release")
        .join(format!("blk{}", std::env::consts::EXE_SUFFIX));
    if !path.is_file() {
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "--release", "--bin", "blk", "--manifest-path"])
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml"))
            .status()
            .map_err(|error| format!("cannot run cargo build: {error}"))?;
        if !status.success() || !path.is_file() {
            return Err(format!(
                "cargo build --release did not produce {}",
                path.display()
            ));
        }
    }
    Ok(path)
}

/// One timed `blk check FILE` with its output discarded.
fn time_check(blk: &Path, file: &Path) -> Result<(Duration, String), String> {
    let start = Instant::now();
    let status = Command::new(blk)
        .arg("check")
        .arg(file)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map_err(|error| format!("cannot run {}: {error}", blk.display()))?;
    let elapsed = start.elapsed();
    let code = match status.code() {
        Some(code) => code.to_string(),
        None => format!("killed ({status})"),
    };
    Ok((elapsed, code))
}

/// `blk check --format json FILE`, summarized: counts by severity and the first few.
fn diagnostics(blk: &Path, file: &Path) -> Result<String, String> {
    let output = Command::new(blk)
        .args(["check", "--format", "json"])
        .arg(file)
        .stdin(Stdio::null())
        .output()
        .map_err(|error| format!("cannot run {}: {error}", blk.display()))?;
    let code = output.status.code().map_or_else(
        || format!("killed ({})", output.status),
        |code| code.to_string(),
    );
    let json: serde_json::Value = match serde_json::from_slice(&output.stdout) {
        Ok(json) => json,
        Err(error) => {
            return Ok(format!(
                "diagnostics: exit code {code}; stdout is not JSON ({error}); stderr: {}",
                String::from_utf8_lossy(&output.stderr)
                    .chars()
                    .take(2000)
                    .collect::<String>()
            ));
        }
    };
    let list = json
        .get("diagnostics")
        .and_then(serde_json::Value::as_array)
        .cloned()
        .unwrap_or_default();
    let count = |severity: &str| {
        list.iter()
            .filter(|d| d.get("severity").and_then(|s| s.as_str()) == Some(severity))
            .count()
    };
    let mut report = format!(
        "diagnostics: {} ({} errors, {} warnings), exit code {code}",
        list.len(),
        count("error"),
        count("warning")
    );
    for diagnostic in list.iter().take(10) {
        let field = |name: &str| {
            diagnostic
                .get(name)
                .and_then(serde_json::Value::as_str)
                .unwrap_or("?")
                .to_string()
        };
        let line = diagnostic
            .pointer("/range/start/line")
            .and_then(serde_json::Value::as_u64)
            .map_or_else(|| "?".to_string(), |line| (line + 1).to_string());
        report.push_str(&format!(
            "\n  {} {} line {line}: {}",
            field("code"),
            field("severity"),
            field("message")
        ));
    }
    if list.len() > 10 {
        report.push_str(&format!("\n  … and {} more", list.len() - 10));
    }
    Ok(report)
}

fn min_median(times: &mut [Duration]) -> (Duration, Duration) {
    times.sort();
    let min = times.first().copied().unwrap_or_default();
    let median = times.get(times.len() / 2).copied().unwrap_or_default();
    (min, median)
}

fn ms(duration: Duration) -> f64 {
    duration.as_secs_f64() * 1000.0
}

/// A deterministic, valid model of about 10 000 lines for timing `blk check`.
///
/// The model has `CHAINS` chains of `LEVELS` blocks: stage `l` of a chain instantiates
/// stage `l - 1` (a hierarchy `LEVELS` deep), and every stage fans out into an instance
/// array of a unit-generic leaf, a `Lag`, an `Integrator` and a native hold. Each stage uses
/// every kind of statement: params with defaults and doc comments, ports with vector types
/// and units, states with `der`, lets (one with a type), child instances with named
/// arguments, instance arrays, connections, `if`/`then`/`else`, built-in calls, vector and
/// matrix literals, quaternions. A root block wires every chain; a `sim` and a `dispersion`
/// close the file.
mod gen_model {
    use std::fmt::Write;

    /// Independent chains under the root.
    pub const CHAINS: usize = 6;
    /// Stages per chain (the depth of the hierarchy, below the 64-level limit).
    pub const LEVELS: usize = 40;
    /// Unit-generic leaf blocks, shared round-robin by the stages.
    pub const LEAVES: usize = 80;

    /// The model text.
    pub fn model() -> String {
        let mut out = String::with_capacity(512 * 1024);
        header(&mut out);
        for index in 0..LEAVES {
            leaf(&mut out, index);
        }
        for chain in 0..CHAINS {
            for level in 0..LEVELS {
                stage(&mut out, chain, level);
            }
        }
        root(&mut out);
        studies(&mut out);
        out
    }

    fn header(out: &mut String) {
        out.push_str(
            "//! A generated model for timing `blk check`: chains of stages, each stage instantiating\n\
             //! the one below it and fanning out into generic leaves.\n\
             \n\
             use core::{Lag, Integrator}\n\
             \n\
             /// Standard gravity.\n\
             const G0: m/s^2 = 9.80665 m/s^2\n\
             /// A small angle.\n\
             const TILT: rad = 2 deg\n\
             \n\
             /// A zero-order hold: no direct feedthrough.\n\
             native block Hold<U> {\n\
             \x20   /// Sample period.\n\
             \x20   param period: s = 10 ms\n\
             \x20   in u: U\n\
             \x20   out y: U from []\n\
             }\n\n",
        );
    }

    /// A unit-generic gain with an offset.
    fn leaf(out: &mut String, index: usize) {
        let gain = 1 + index % 3;
        let _ = write!(
            out,
            "/// Gain stage {index}, generic in the unit of its signal.\n\
             block Gain{index}<U> {{\n\
             \x20   /// Gain.\n\
             \x20   param g: 1 = {gain}\n\
             \x20   /// Offset, in the signal's unit.\n\
             \x20   param bias: U = 0 U\n\
             \x20   in u: U\n\
             \x20   out y: U\n\
             \x20   y = g * u + bias\n\
             }}\n\n"
        );
    }

    /// Stage `level` of `chain`.
    fn stage(out: &mut String, chain: usize, level: usize) {
        // Deterministic variety without a random number generator.
        let seed = chain * LEVELS + level;
        let gain = 1 + seed % 7;
        let tau_ms = 50 + (seed * 37) % 400;
        let weight = (seed % 5) + 1;
        let leaf = seed % LEAVES;
        let _ = write!(
            out,
            "/// Stage {level} of chain {chain}: a lagged, gained speed and a 3-D position.\n\
             block S{chain}_{level} {{\n\
             \x20   /// Gain.\n\
             \x20   param k: 1 = {gain}\n\
             \x20   /// Time constant.\n\
             \x20   param tau: s = {tau_ms} ms\n\
             \x20   param w: vec3<1> = [1, 0.5, 0.{weight}]\n\
             \x20   param rot: mat3<1> = [1, 0, 0; 0, 1, 0; 0, 0, 1]\n\
             \x20   /// Commanded speed.\n\
             \x20   in u: m/s\n\
             \x20   in dir: vec3<m/s> = [0, 0, 1] m/s\n\
             \x20   out y: m/s\n\
             \x20   out pos: vec3<m>\n\
             \x20   out e: 1\n\
             \x20   state p: vec3<m> = [0, 0, 0] m\n\
             \x20   state z: m/s = 0 m/s\n\
             \x20   let q = quat_xyzw(0, 0, sin(TILT / 2), cos(TILT / 2))\n\
             \x20   der p = rot * qrot(q, dir) * k\n\
             \x20   der z = (u - z) / tau\n\
             \x20   let speed: m/s = norm(dir)\n\
             \x20   let lim = G0 * (1 s)\n\
             \x20   let mag = if speed > 1 m/s and not (z < 0 m/s) then sqrt(speed * speed) else abs(u)\n\
             \x20   let ang = atan2(dot(w, dir), mag) + sin(0.1 * k)\n\
             \x20   bank = [Gain{leaf}(g = i * 0.5) for i in 1..3]\n\
             \x20   bank[1].u = u\n\
             \x20   bank[3].u = z\n\
             \x20   lag = Lag(tau = 2 * tau, u = bank[1].y + bank[2].y + bank[3].y)\n\
             \x20   int = Integrator(u = (u - z) / tau)\n\
             \x20   hold = Hold(u = z)\n\
             \x20   y = lag.y + 0.001 * max(0 m/s, min(mag, lim)) + 0.5 * hold.y\n"
        );
        if level == 0 {
            out.push_str(
                "    bank[2].u = u\n\
                 \x20   pos = p + int.y * (1 s) * w\n\
                 \x20   e = ang\n",
            );
        } else {
            let below = level - 1;
            let _ = write!(
                out,
                "    prev = S{chain}_{below}(k = k * 0.9, tau = tau + 10 ms)\n\
                 \x20   prev.u = z\n\
                 \x20   prev.dir = rot * dir\n\
                 \x20   bank[2].u = prev.y\n\
                 \x20   pos = p + prev.pos + int.y * (1 s) * w\n\
                 \x20   e = ang + prev.e\n"
            );
        }
        out.push_str("}\n\n");
    }

    /// The root: every chain, fanned out.
    fn root(out: &mut String) {
        let top = LEVELS - 1;
        out.push_str(
            "/// The root: every chain, side by side.\n\
             block Top {\n\
             \x20   /// Gain of every chain.\n\
             \x20   param gain: 1 = 1\n\
             \x20   in u: m/s = 1 m/s\n\
             \x20   out y: m/s\n\
             \x20   out pos: vec3<m>\n\
             \x20   out e: 1\n",
        );
        for chain in 0..CHAINS {
            let _ = writeln!(
                out,
                "    c{chain} = S{chain}_{top}(k = gain * {})",
                chain + 1
            );
            let _ = writeln!(out, "    c{chain}.u = u");
        }
        let sum = |field: &str| {
            (0..CHAINS)
                .map(|chain| format!("c{chain}.{field}"))
                .collect::<Vec<_>>()
                .join(" + ")
        };
        let _ = writeln!(out, "    y = {}", sum("y"));
        let _ = writeln!(out, "    pos = {}", sum("pos"));
        let _ = writeln!(out, "    e = {}", sum("e"));
        out.push_str("}\n\n");
    }

    fn studies(out: &mut String) {
        out.push_str(
            "sim big {\n\
             \x20   model = Top(gain = 2)\n\
             \x20   solver = rk4(dt = 1 ms)\n\
             \x20   stop = 10 s\n\
             \x20   stop when model.y > 100 m/s\n\
             \x20   log model.y, model.c0.y as first: km/h every 10 ms\n\
             \x20   log model.pos, model.e every 100 ms\n\
             }\n\
             \n\
             dispersion spread {\n\
             \x20   sim = big\n\
             \x20   runs = 50\n\
             \x20   seed = 7\n\
             \x20   vary model.gain ~ normal(2, 0.1)\n\
             \x20   record model.y\n\
             }\n",
        );
    }
}
