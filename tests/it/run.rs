//! Running sims: the closure compiler against the tree-walking oracle on every example,
//! event location, and `blk run` as a user sees it.

use std::path::{Path, PathBuf};

use blk::elab::{Elaborated, elaborate};
use blk::eval::Evaluator;
use blk::front;
use blk::front::DiskLoader;
use blk::resolve::RootSource;
use blk::resolve::hir::StudyId;
use blk::solve::run::{RunEnd, RunReport};
use blk::syntax::ast::StudyKind;

fn sims(path: &Path) -> (front::Analysis, Vec<StudyId>) {
    let analysis = front::analyze(&DiskLoader, &[RootSource::Path(path.to_path_buf())]);
    assert!(!analysis.has_errors(), "{} has errors", path.display());
    let root = analysis.loaded.roots[0];
    let ids = analysis
        .program
        .studies
        .iter()
        .enumerate()
        .filter(|(_, study)| study.kind == StudyKind::Sim && study.file == root)
        .map(|(index, _)| StudyId(index as u32))
        .collect();
    (analysis, ids)
}

fn rows(evaluator: &mut dyn Evaluator, elaborated: &Elaborated) -> (RunReport, Vec<Vec<f64>>) {
    crate::support::logged_rows(evaluator, &elaborated.plan)
}

/// The `.blk` files in `dir`, sorted.
fn blk_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("a folder of examples")
        .flatten()
        .map(|entry| entry.path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "blk"))
        .collect();
    files.sort();
    files
}

fn examples() -> Vec<PathBuf> {
    blk_files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples"))
}

/// The examples in the folders of `examples/` (the benchmarks, the NESC cases).
fn examples_in_folders() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root)
        .expect("examples/")
        .flatten()
        .map(|entry| entry.path())
        .filter(|path| path.is_dir())
        .collect();
    dirs.sort();
    dirs.iter().flat_map(|dir| blk_files(dir)).collect()
}

#[test]
fn compiled_and_tree_evaluators_agree_on_every_example() {
    let mut runs = 0;
    let top = examples();
    let folders = examples_in_folders();
    assert!(folders.len() >= 10, "the benchmarks and the NESC cases");
    for file in top.iter().chain(&folders) {
        let (analysis, ids) = sims(file);
        for id in ids {
            let mut elaborated =
                elaborate(&analysis.program, &analysis.checked, id).expect("the sim elaborates");
            if folders.contains(file) {
                // The benchmarks and NESC cases are long: their first 200 steps (at least
                // 2 s) are enough to compare every op, and keep the oracle's run short.
                let plan = &mut elaborated.plan;
                let dt = plan.solver.1.iter().find(|(name, _)| name == "dt");
                let span = dt.map_or(2.0, |(_, dt)| (200.0 * dt).max(2.0));
                plan.stop = plan.stop.min(plan.start + span);
            }
            let mut compiled = blk::eval::compile(&elaborated.model).expect("the model compiles");
            let mut tree = blk::eval::tree(&elaborated.model);
            let (compiled_report, compiled_rows) = rows(&mut compiled, &elaborated);
            let (tree_report, tree_rows) = rows(&mut tree, &elaborated);
            assert_eq!(compiled_report, tree_report, "{}", file.display());
            // Identical, bit for bit: the two evaluators share only the math kernels.
            assert_eq!(compiled_rows.len(), tree_rows.len());
            for (a, b) in compiled_rows.iter().zip(&tree_rows) {
                let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{}: rows differ: {a:?} vs {b:?}", file.display());
            }
            runs += 1;
        }
    }
    assert!(runs >= 12, "only {runs} sims ran");
}

#[test]
fn a_dropped_ball_lands_at_the_analytic_time() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/drop.blk");
    let (analysis, ids) = sims(&file);
    let elaborated = elaborate(&analysis.program, &analysis.checked, ids[0]).expect("elaborates");
    let mut compiled = blk::eval::compile(&elaborated.model).expect("compiles");
    let (report, rows) = rows(&mut compiled, &elaborated);
    let expected = (2.0 * 10.0 / 9.80665f64).sqrt();
    let RunEnd::Event(t) = report.end else {
        panic!("the run should stop on landing, not {:?}", report.end)
    };
    // RK4 is exact on this quadratic trajectory; the crossing is located to 1e-12 s.
    assert!(
        ((t - expected) / expected).abs() < 1e-9,
        "landed at {t}, expected {expected}"
    );
    let last = rows.last().expect("rows");
    assert!(last[1].abs() < 1e-9, "height at landing {}", last[1]);
    // Logged every 100 ms from 0 up to the event: 15 rows, then the event row.
    assert_eq!(rows.len(), 16);
    assert!((rows[1][0] - 0.1).abs() < 1e-15);
}

#[test]
fn a_step_cut_at_a_switch_is_logged_when_every_step_is() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/models/cut_logging.blk");
    let (analysis, ids) = sims(&file);
    let elaborated = elaborate(&analysis.program, &analysis.checked, ids[0]).expect("elaborates");
    let mut compiled = blk::eval::compile(&elaborated.model).expect("compiles");
    let (report, rows) = rows(&mut compiled, &elaborated);
    assert_eq!(report.end, RunEnd::StopTime);
    // Steps end at 0.3, 0.6, 0.9, then at the switch t = 1 (located to 1e-12 s; RK4 is
    // exact on x = t), then on the grid again: 1.2, …, 1.8, and 2. One row per step.
    let times: Vec<f64> = rows.iter().map(|row| row[0]).collect();
    assert_eq!(rows.len() as u64, report.steps + 1, "{times:?}");
    let switch = rows
        .iter()
        .find(|row| (row[0] - 1.0).abs() < 1e-10)
        .unwrap_or_else(|| panic!("no row at the switch: {times:?}"));
    assert!(
        (switch[1] - 1.0).abs() < 1e-10,
        "x at the switch: {}",
        switch[1]
    );
    let last = rows.last().expect("rows");
    assert_eq!(last[0], 2.0);
    assert!((last[1] - 1.0).abs() < 1e-10, "x at the end: {}", last[1]);
}

#[test]
fn blk_run_writes_a_csv_with_units_and_provenance() {
    let dir = std::env::temp_dir().join(format!("blk-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let csv = dir.join("drop.csv");
    let svg = dir.join("drop.svg");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_blk"))
        .args(["run", "examples/drop.blk", "-o"])
        .arg(&csv)
        .arg("--plot")
        .arg(&svg)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("blk runs");
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(&csv).expect("the CSV exists");
    let mut lines = text.lines();
    let provenance = lines.next().expect("a provenance line");
    assert!(
        provenance.starts_with("# {")
            && provenance.contains("\"solver\":\"rk4\"")
            && provenance.contains("\"status\":\"complete\""),
        "{provenance}"
    );
    assert_eq!(lines.next(), Some("t [s],z [m],vz [m/s]"));
    let first: Vec<f64> = lines
        .next()
        .expect("a row")
        .split(',')
        .map(|cell| cell.parse().expect("a number"))
        .collect();
    assert_eq!(first, vec![0.0, 10.0, 0.0]);
    let svg_text = std::fs::read_to_string(&svg).expect("the plot exists");
    assert!(svg_text.starts_with("<svg") || svg_text.starts_with("<?xml"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_run_time_fault_names_time_instance_and_equation_and_keeps_the_rows() {
    let dir = std::env::temp_dir().join(format!("blk-fault-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let model = dir.join("sink.blk");
    std::fs::write(
        &model,
        "block Sink {\n    out y: m\n    state h: m = 1 m\n    der h = -1 m/s\n    y = sqrt(h * 1 m)\n}\n\nsim fall {\n    model = Sink()\n    solver = rk4(dt = 10 ms)\n    stop = 3 s\n    log model.y every 100 ms\n}\n",
    )
    .expect("write the model");
    let csv = dir.join("fall.csv");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_blk"))
        .arg("run")
        .arg(&model)
        .arg("-o")
        .arg(&csv)
        .output()
        .expect("blk runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("S101") && stderr.contains("run-time fault at t = "),
        "{stderr}"
    );
    assert!(
        stderr.contains("model") && stderr.contains("sqrt"),
        "the fault names the instance and the operation: {stderr}"
    );
    let text = std::fs::read_to_string(&csv).expect("the partial CSV is kept");
    assert!(
        text.lines()
            .next()
            .is_some_and(|line| line.contains("\"status\":\"partial\"")),
        "{text}"
    );
    // h reaches 0 at t = 1 s: the rows up to there are kept.
    let rows = text.lines().filter(|line| !line.starts_with('#')).count() - 1;
    assert!((10..=11).contains(&rows), "{rows} rows");
    let _ = std::fs::remove_dir_all(dir);
}

/// benches/WORKLOAD.md's reference final state at 60 s (hand-written native Rust, 17 digits).
// The digits are benches/WORKLOAD.md's, as published: more than an f64 holds is the point of 17.
#[allow(clippy::excessive_precision)]
const REFERENCE_60S: [f64; 14] = [
    6.3756043636919986e6,
    2.2506023429461495e-9,
    1.7912922634935097e4,
    -3.0051206524920531e2,
    2.7325048060944369e-11,
    2.1420077709632730e2,
    2.0908769092422544e-1,
    2.4759636764629087e-1,
    3.3257792519872165e-1,
    -8.8564682571714337e-1,
    6.7946862297382345e-5,
    5.0887887420517572e-2,
    1.1545731193148247e-2,
    6.8032293606468756e-5,
];

#[test]
fn the_benchmark_model_ends_on_the_reference_state() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/bench/ballistic6dof.blk");
    let (analysis, ids) = sims(&file);
    let elaborated = elaborate(&analysis.program, &analysis.checked, ids[0]).expect("elaborates");
    let names: Vec<&str> = elaborated
        .plan
        .columns
        .iter()
        .map(|column| column.name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "r.x", "r.y", "r.z", "v.x", "v.y", "v.z", "q.x", "q.y", "q.z", "q.w", "w.x", "w.y",
            "w.z", "xf"
        ]
    );
    let mut compiled = blk::eval::compile(&elaborated.model).expect("compiles");
    // The closure budget (docs/design.md §6; the figures are in benches/README.md): the derivative
    // cone is one tape, the table lookup included, of 46 micro-ops that fuse into 36.
    let stats = compiled.stats();
    println!("{stats:?}\n{}", compiled.listing());
    assert_eq!(stats.derivative_steps, 1, "{stats:?}");
    assert!(stats.derivative_ops <= 46, "{stats:?}");
    assert!(stats.derivative_dispatches <= 36, "{stats:?}");
    assert_eq!(stats.watch_steps, 0, "{stats:?}");
    let (report, rows) = rows(&mut compiled, &elaborated);
    assert_eq!(report.steps, 60_000);
    assert_eq!(rows.len(), 601, "every 100 steps from t = 0 to 60 s");
    let last = rows.last().expect("rows");
    assert_eq!(last[0], 60.0);
    for (index, (value, reference)) in last[1..].iter().zip(REFERENCE_60S).enumerate() {
        if index == 1 || index == 4 {
            // ry and vy are round-off driven (benches/WORKLOAD.md items 4, 5): same magnitude only.
            assert!(
                value.abs() < 1e-8 && value.abs() > 1e-12,
                "component {index}: {value}"
            );
            continue;
        }
        let relative = ((value - reference) / reference).abs();
        assert!(
            relative < 1e-9,
            "component {index}: {value} vs {reference} ({relative:e} relative)"
        );
    }
}

/// benches/WORKLOAD.md's reference for satellite 0 of the constellation with N = 1 after one day,
/// as printed there (12 significant digits).
const CONSTELLATION_REFERENCE: [f64; 6] = [
    3.75001478827e5,
    4.12181062855e6,
    5.48447250997e6,
    -7.58701544131e3,
    6.37682567620e2,
    3.18351165614e1,
];

/// The constellation example with `n` satellites, written to a file of its own.
fn constellation_with(n: usize, tag: &str) -> PathBuf {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/bench/constellation.blk");
    let text = std::fs::read_to_string(&file).expect("the example");
    let sim = "model = Constellation(n = 100)";
    assert!(text.contains(sim), "the example's sim sets n = 100");
    let dir = std::env::temp_dir().join(format!("blk-constellation-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("constellation.blk");
    let text = text.replace(sim, &format!("model = Constellation(n = {n})"));
    std::fs::write(&path, text).expect("write the model");
    path
}

#[test]
fn the_constellation_satellite_0_ends_on_the_reference_state() {
    let path = constellation_with(1, "one");
    let (analysis, ids) = sims(&path);
    let elaborated = elaborate(&analysis.program, &analysis.checked, ids[0]).expect("elaborates");
    assert_eq!(elaborated.model.state_count, 6);
    let mut compiled = blk::eval::compile(&elaborated.model).expect("compiles");
    let (report, rows) = rows(&mut compiled, &elaborated);
    assert_eq!(report.steps, 8640, "one day at 10 s");
    let last = rows.last().expect("rows");
    assert_eq!(last[0], 86_400.0);
    // As in the native reference's test: the printed digits (half a unit in the 12th,
    // 5e-12 relative) plus 1e-12 of the vector's magnitude, the round-off that equivalent
    // orders of the J2 formula accumulate over 8640 steps in the small components.
    for (lo, hi) in [(0, 3), (3, 6)] {
        let reference = &CONSTELLATION_REFERENCE[lo..hi];
        let magnitude = reference.iter().map(|c| c * c).sum::<f64>().sqrt();
        for (i, want) in reference.iter().enumerate() {
            let got = last[1 + lo + i];
            let tolerance = 5e-12 * want.abs() + 1e-12 * magnitude;
            assert!(
                (got - want).abs() <= tolerance,
                "component {}: {got:.11e} vs {want:.11e}",
                lo + i
            );
        }
    }
    let _ = std::fs::remove_dir_all(path.parent().expect("temp dir"));
}

#[test]
fn constellation_satellites_follow_their_own_orbits_independently() {
    // Satellite 1 of 3 starts at u = 0 like the single satellite and follows it bit for
    // bit; the compiled evaluator and the oracle agree on the whole system.
    let one = constellation_with(1, "ind1");
    let three = constellation_with(3, "ind3");
    let mut finals = Vec::new();
    for path in [&one, &three] {
        let text = std::fs::read_to_string(path).expect("model");
        std::fs::write(path, text.replace("stop = 1 day", "stop = 1000 s")).expect("write");
        let (analysis, ids) = sims(path);
        let elaborated =
            elaborate(&analysis.program, &analysis.checked, ids[0]).expect("elaborates");
        let mut compiled = blk::eval::compile(&elaborated.model).expect("compiles");
        let mut tree = blk::eval::tree(&elaborated.model);
        let (_, compiled_rows) = rows(&mut compiled, &elaborated);
        let (_, tree_rows) = rows(&mut tree, &elaborated);
        let bits = |rows: &[Vec<f64>]| -> Vec<u64> {
            rows.iter().flatten().map(|v| v.to_bits()).collect()
        };
        assert_eq!(bits(&compiled_rows), bits(&tree_rows));
        println!("{}", compiled.listing());
        finals.push(compiled_rows.last().expect("rows").clone());
    }
    assert_eq!(finals[0], finals[1]);
    for path in [one, three] {
        let _ = std::fs::remove_dir_all(path.parent().expect("temp dir"));
    }
}

#[test]
fn computed_values_can_be_indexed() {
    // Indexing a call's result, a sum or a scaled matrix once left the slot at zero.
    let out = std::env::temp_dir().join(format!("blk-indexing-{}.csv", std::process::id()));
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_blk"))
        .args(["run", "tests/models/indexing.blk", "-o"])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("blk runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(&out).expect("written");
    let last = text.lines().last().expect("rows");
    assert_eq!(last, "1,1,9,6,6,8");
    let _ = std::fs::remove_file(&out);
}

#[test]
fn a_warning_is_reported_once_per_instance_at_its_first_step_and_the_run_goes_on() {
    let dir = std::env::temp_dir().join(format!("blk-warned-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let csv = dir.join("climb.csv");
    let csv_text = csv.to_string_lossy().into_owned();
    let (code, _, stderr) = super::support::blk(&[
        "run",
        "tests/models/warned.blk",
        "--sim",
        "climb",
        "-o",
        &csv_text,
    ]);
    assert_eq!(code, 0, "{stderr}");
    // With RK4 at 0.3 s and steps cut at whole seconds, the fast climber (10 m/s) first
    // exceeds 50 m after the step that ends at 5.1 s, the slow one (5 m/s) at 10.2 s; the
    // other condition never holds. The run reaches its stop time with every row.
    let stderr = stderr.replace(&csv_text, "climb.csv");
    insta::assert_snapshot!("run_warned", stderr);
    let text = std::fs::read_to_string(&csv).expect("the CSV");
    let last: Vec<f64> = text
        .lines()
        .last()
        .expect("rows")
        .split(',')
        .map(|cell| cell.parse().expect("a number"))
        .collect();
    for (got, want) in last.iter().zip([12.0, 120.0, 60.0]) {
        assert!((got - want).abs() <= 1e-12 * want, "{last:?}");
    }
    // A run that stops on its condition first reports only what held before the event.
    let (code, _, stderr) = super::support::blk(&[
        "run",
        "tests/models/warned.blk",
        "--sim",
        "landing",
        "-o",
        &csv_text,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(stderr.matches("W101").count(), 1, "{stderr}");
    assert!(stderr.contains("at t = 5.1 s"), "{stderr}");
    let _ = std::fs::remove_dir_all(dir);
}
