//! Is the front end and elaboration linear in the number of instances (issue 19 item 13)?
//!
//! `cargo bench --bench elaborate` generates models of N instances in three forms —
//! `array` (one array statement of N cells), `flat` (N instance statements in one block,
//! each driving the next through a `let`) and `nested` (arrays of arrays four levels deep, N cells at the
//! bottom) — and times each stage in-process, one after the other: load (read and parse),
//! resolve, check and elaborate (`blk::elab::elaborate`). It prints one row per model and
//! N with the milliseconds of each stage, and for each N that follows N/4 the ratio of
//! their times (≈ 4 when a stage is linear, ≈ 16 when it is quadratic). Nothing is
//! compiled or run.
//!
//! Options (after `--`): `--sizes 25000,100000` the N to measure (default 6250, 25000,
//! 100000), `--forms array,flat` the forms (default all three), `--runs K` the timed
//! repetitions of each (the minimum is printed; default 1).

use std::time::{Duration, Instant};

use blk::resolve::{NoFiles, RootSource};

/// The generated models' shared leaf: one state, one input with a default, one output.
const CELL: &str = "block Cell {
    param k: 1 = 1
    in u: 1 = 0
    out y: 1
    state x: 1 = k
    der x = (u - x) / (1 s)
    y = x
}
";

/// The sim of a model named `Top`.
fn sim(model: &str) -> String {
    format!(
        "sim bench {{\n    model = {model}\n    solver = rk4(dt = 10 ms)\n    stop = 1 s\n    log model.y\n}}\n"
    )
}

/// The model of one form with `n` cells (`nested` rounds `n` to a multiple of 1000).
fn model(form: &str, n: usize) -> String {
    let mut text = CELL.to_string();
    match form {
        "array" => {
            text.push_str(
                "block Top {\n    param n: 1 = 1\n    out y: 1\n    cells = [Cell(k = i) for i in 1..n]\n    y = cells[1].y\n}\n",
            );
            text.push_str(&sim(&format!("Top(n = {n})")));
        }
        "flat" => {
            text.push_str("block Top {\n    out y: 1\n    c1 = Cell(k = 1)\n");
            for i in 2..=n {
                text.push_str(&format!(
                    "    let s{j} = 2 * c{j}.y\n    c{i} = Cell(k = {i}, u = s{j})\n",
                    j = i - 1
                ));
            }
            text.push_str(&format!("    y = c{n}.y\n}}\n"));
            text.push_str(&sim("Top()"));
        }
        _ => {
            // Three levels of ten above the cells, and `n / 1000` of those at the top.
            let mut below = "Cell".to_string();
            for level in 1..=3 {
                text.push_str(&format!(
                    "block L{level} {{\n    out y: 1\n    parts = [{below}() for i in 1..10]\n    y = parts[1].y\n}}\n"
                ));
                below = format!("L{level}");
            }
            text.push_str(
                "block Top {\n    param n: 1 = 1\n    out y: 1\n    parts = [L3() for i in 1..n]\n    y = parts[1].y\n}\n",
            );
            text.push_str(&sim(&format!("Top(n = {})", (n / 1000).max(1))));
        }
    }
    text
}

/// The times of one model's stages (load, resolve, check, elaborate) and the instance
/// count elaboration saw (its states, one per cell).
fn measure(text: &str) -> Result<([Duration; 4], usize), String> {
    let roots = [RootSource::Text {
        name: "bench.blk".to_string(),
        text: text.to_string(),
    }];
    let start = Instant::now();
    let loaded = blk::resolve::load(&NoFiles, &roots);
    let load = start.elapsed();
    let start = Instant::now();
    let (program, resolve_diagnostics) = blk::resolve::resolve(&loaded);
    let resolve = start.elapsed();
    let start = Instant::now();
    let checked = blk::check::check(&program);
    let check = start.elapsed();
    let errors = loaded
        .diagnostics
        .iter()
        .chain(&resolve_diagnostics)
        .chain(&checked.diagnostics)
        .filter(|diagnostic| diagnostic.is_error())
        .count();
    if errors > 0 {
        return Err(format!("the generated model has {errors} errors"));
    }
    let sim = program
        .studies
        .iter()
        .position(|study| study.name.name == "bench")
        .ok_or("the generated model has no sim")?;
    let start = Instant::now();
    let elaborated =
        blk::elab::elaborate(&program, &checked, blk::resolve::hir::StudyId(sim as u32)).map_err(
            |diagnostics| format!("elaboration failed: {} diagnostics", diagnostics.len()),
        )?;
    let elaborate = start.elapsed();
    Ok((
        [load, resolve, check, elaborate],
        elaborated.model.states.len(),
    ))
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("elaborate: {message}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let option = |name: &str| {
        args.iter()
            .position(|arg| arg == name)
            .and_then(|position| args.get(position + 1))
    };
    let sizes: Vec<usize> = match option("--sizes") {
        Some(list) => list
            .split(',')
            .map(|n| n.trim().parse().map_err(|_| format!("not a size: {n}")))
            .collect::<Result<_, _>>()?,
        None => vec![6_250, 25_000, 100_000],
    };
    let forms: Vec<String> = match option("--forms") {
        Some(list) => list
            .split(',')
            .map(|form| form.trim().to_string())
            .collect(),
        None => ["array", "flat", "nested"].map(String::from).to_vec(),
    };
    let runs: usize = match option("--runs") {
        Some(runs) => runs.parse().map_err(|_| format!("not a count: {runs}"))?,
        None => 1,
    };
    let stages = ["load", "resolve", "check", "elaborate"];
    println!(
        "{:<7} {:>8} {:>8} {}  (ms; ratio = time / time at N/4)",
        "form",
        "N",
        "cells",
        stages.map(|stage| format!("{stage:>16}")).join("")
    );
    for form in &forms {
        let mut previous: Vec<(usize, [Duration; 4])> = Vec::new();
        for &n in &sizes {
            let text = model(form, n);
            let mut best: Option<([Duration; 4], usize)> = None;
            for _ in 0..runs.max(1) {
                let (times, cells) = measure(&text)?;
                best = Some(match best {
                    Some((old, _)) => (std::array::from_fn(|k| old[k].min(times[k])), cells),
                    None => (times, cells),
                });
            }
            let Some((times, cells)) = best else {
                continue;
            };
            let quarter = previous
                .iter()
                .find(|(size, _)| size * 4 == n)
                .map(|(_, times)| *times);
            let columns: String = (0..4)
                .map(|k| {
                    let ms = times[k].as_secs_f64() * 1e3;
                    match quarter {
                        Some(old) if old[k].as_secs_f64() > 0.0 => {
                            let ratio = times[k].as_secs_f64() / old[k].as_secs_f64();
                            format!("{:>16}", format!("{ms:.1} ({ratio:.1}x)"))
                        }
                        _ => format!("{ms:>16.1}"),
                    }
                })
                .collect();
            println!("{form:<7} {n:>8} {cells:>8} {columns}");
            previous.push((n, times));
        }
    }
    Ok(())
}
