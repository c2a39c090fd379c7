//! `blk mc` and `blk run --set`, through the real binary: realized values are the ones
//! the runs used, runs are independent of jobs and shards, failures are recorded, and
//! `--set` errors are the checker's.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::blk;

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("blk-mc-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The header and the data rows of a run table (comment lines dropped).
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("the table is written");
    let mut lines = text.lines().filter(|line| !line.starts_with('#'));
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|line| line.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn number(cell: &str) -> f64 {
    cell.parse()
        .unwrap_or_else(|_| panic!("not a number: {cell:?}"))
}

#[test]
fn each_run_uses_its_realized_values() {
    let dir = temp_dir("drops");
    let out = dir.join("drops.csv");
    let out_text = out.display().to_string();
    let (code, stdout, stderr) = blk(&["mc", "examples/drop.blk", "-o", &out_text]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("200 runs (200 ok, 0 failed)"), "{stdout}");
    let (header, rows) = table(&out);
    assert_eq!(
        header,
        [
            "run",
            "seed_stream",
            "status",
            "reason",
            "h [m]",
            "g [m/s^2]",
            "vz [m/s]",
            "z [m]"
        ]
    );
    assert_eq!(rows.len(), 200);
    let (mut sum_h, mut sum_g, mut sum_g2) = (0.0, 0.0, 0.0);
    for (index, row) in rows.iter().enumerate() {
        assert_eq!(row[0], index.to_string());
        assert_eq!(row[2], "ok");
        let (h, g, vz, z) = (
            number(&row[4]),
            number(&row[5]),
            number(&row[6]),
            number(&row[7]),
        );
        assert!((5.0..20.0).contains(&h), "h = {h}");
        // Constant acceleration: RK4 is exact and the impact is located to 1e-12 s, so
        // the impact speed is sqrt(2 g h) of this run's own draws.
        let analytic = -(2.0 * g * h).sqrt();
        assert!(
            (vz - analytic).abs() <= 1e-9 * analytic.abs(),
            "run {index}: {vz} vs {analytic}"
        );
        assert!(z.abs() <= 1e-9, "run {index}: z = {z}");
        sum_h += h;
        sum_g += g;
        sum_g2 += g * g;
    }
    // The draws follow their distributions: means within 4 standard errors.
    let n = rows.len() as f64;
    let mean_h = sum_h / n;
    let se_h = (15.0_f64 * 15.0 / 12.0).sqrt() / n.sqrt();
    assert!((mean_h - 12.5).abs() < 4.0 * se_h, "mean h {mean_h}");
    let mean_g = sum_g / n;
    assert!(
        (mean_g - 9.80665).abs() < 4.0 * 0.05 / n.sqrt(),
        "mean g {mean_g}"
    );
    let sd_g = ((sum_g2 - n * mean_g * mean_g) / (n - 1.0)).sqrt();
    assert!(
        (sd_g - 0.05).abs() < 4.0 * 0.05 / (2.0 * (n - 1.0)).sqrt(),
        "sd g {sd_g}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn jobs_do_not_change_the_table_and_shards_concatenate_to_it() {
    let dir = temp_dir("shards");
    let path = |name: &str| dir.join(name).display().to_string();
    let run = |extra: &[&str], name: &str| {
        let out = path(name);
        let mut args = vec!["mc", "examples/drop.blk", "--runs", "50", "-o", &out];
        args.extend_from_slice(extra);
        let (code, _, stderr) = blk(&args);
        assert_eq!(code, 0, "{stderr}");
        std::fs::read_to_string(&out).expect("written")
    };
    let one = run(&["--jobs", "1"], "one.csv");
    let two = run(&["--jobs", "2"], "two.csv");
    assert_eq!(one, two, "--jobs 1 and --jobs 2 give byte-identical tables");
    let data = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|line| !line.starts_with('#'))
            .skip(1)
            .map(String::from)
            .collect()
    };
    let mut concatenated = Vec::new();
    for shard in 0..3 {
        let name = format!("shard{shard}.csv");
        let text = run(&["--shard", &format!("{shard}/3"), "--jobs", "2"], &name);
        concatenated.extend(data(&text));
    }
    assert_eq!(
        concatenated,
        data(&one),
        "the shards' rows are the whole table's"
    );
    let (code, _, stderr) = blk(&["mc", "examples/drop.blk", "--shard", "3/3"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("0 <= i < N"), "{stderr}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_failed_run_is_recorded_with_its_reason_and_the_others_go_on() {
    let dir = temp_dir("fragile");
    let out = dir.join("fragile.csv").display().to_string();
    let (code, stdout, stderr) = blk(&["mc", "tests/models/fragile.blk", "-o", &out]);
    assert_eq!(code, 0, "{stderr}");
    let (_, rows) = table(Path::new(&out));
    assert_eq!(rows.len(), 40);
    let mut failed = 0;
    for row in &rows {
        // The reason is quoted and may hold commas: the status and k are before it, and
        // k is the second-to-last cell, y the last.
        let k = number(&row[row.len() - 2]);
        let status = &row[2];
        if k < 0.0 {
            failed += 1;
            assert_eq!(status, "failed", "{row:?}");
            assert!(
                row[3].contains("square root of a negative") && row[4].contains("der x"),
                "the reason names the fault and the equation: {row:?}"
            );
            assert_eq!(row[row.len() - 1], "", "no output for a failed run");
        } else {
            assert_eq!(status, "ok", "{row:?}");
            let y = number(&row[row.len() - 1]);
            assert!(
                (y - k.sqrt()).abs() <= 1e-12 * k.sqrt().max(1.0),
                "{y} vs sqrt({k})"
            );
        }
    }
    assert!(failed > 0 && failed < 40, "{failed} failed runs");
    assert!(stdout.contains(&format!("{failed} failed")), "{stdout}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn set_overrides_a_param_with_its_unit() {
    let dir = temp_dir("set");
    let out = dir.join("drop.csv").display().to_string();
    let (code, _, stderr) = blk(&[
        "run",
        "examples/drop.blk",
        "--set",
        "model.h=200 ft",
        "-o",
        &out,
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&out).expect("written");
    assert!(
        text.lines()
            .next()
            .is_some_and(|line| line.contains(r#""set":["model.h=200 ft"]"#))
    );
    let last = text.lines().last().expect("rows");
    let cells: Vec<f64> = last.split(',').map(number).collect();
    // 200 ft = 60.96 m: lands at sqrt(2 h / g).
    let landing = (2.0 * 60.96 / 9.80665_f64).sqrt();
    assert!(
        (cells[0] - landing).abs() <= 1e-9 * landing,
        "{} vs {landing}",
        cells[0]
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn set_errors_are_the_checkers() {
    let cases: [(&str, &[&str]); 6] = [
        ("set_wrong_unit", &["--set", "model.h=3 s"]),
        ("set_unknown_param", &["--set", "model.hieght=3 m"]),
        ("set_a_state", &["--set", "model.height=3 m"]),
        ("set_not_a_param", &["--set", "model.z=3 m"]),
        ("set_malformed_value", &["--set", "h=3 m +"]),
        ("set_without_value", &["--set", "h"]),
    ];
    for (name, args) in cases {
        let mut all = vec!["run", "examples/drop.blk", "-o", "/dev/null"];
        all.extend_from_slice(args);
        let (code, _, stderr) = blk(&all);
        assert_ne!(code, 0, "{name}: {stderr}");
        insta::assert_snapshot!(name, stderr);
    }
}

#[test]
fn ctrl_c_stops_a_run_and_keeps_its_rows_marked_partial() {
    let dir = temp_dir("interrupt");
    let out = dir.join("endless.csv");
    let child = Command::new(env!("CARGO_BIN_EXE_blk"))
        .args(["run", "tests/models/endless.blk", "-o"])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("blk starts");
    std::thread::sleep(std::time::Duration::from_millis(700));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(killed.success());
    let output = child.wait_with_output().expect("blk ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted at t = "), "{stderr}");
    let text = std::fs::read_to_string(&out).expect("the partial file is kept");
    let first = text.lines().next().unwrap_or_default();
    assert!(
        first.contains(r#""status":"partial""#) && first.contains("interrupted at t = "),
        "{first}"
    );
    let rows = text.lines().filter(|line| !line.starts_with('#')).count() - 1;
    assert!(rows >= 2, "{rows} rows kept");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn cli_reports_of_run_and_mc() {
    // The reports name the output files, so they go to a fixed relative folder, which does
    // not exist when the build's target folder is elsewhere (`CARGO_TARGET_DIR`).
    std::fs::create_dir_all(Path::new(env!("CARGO_MANIFEST_DIR")).join("target"))
        .expect("the target folder");
    let (code, _, stderr) = blk(&["run", "examples/drop.blk", "-o", "target/snapshot-drop.csv"]);
    assert_eq!(code, 0, "{stderr}");
    insta::assert_snapshot!("run_report", stderr);
    let (code, stdout, stderr) = blk(&[
        "mc",
        "examples/drop.blk",
        "--runs",
        "20",
        "-o",
        "target/snapshot-drops.csv",
    ]);
    assert_eq!(code, 0, "{stderr}");
    insta::assert_snapshot!("mc_report", stdout);
    let (code, _, stderr) = blk(&["run", "tests/models/unknown_native.blk", "-o", "/dev/null"]);
    assert_eq!(code, 1, "{stderr}");
    insta::assert_snapshot!("run_unknown_native", stderr);
    let (code, _, stderr) = blk(&["mc", "examples/drop.blk", "--dispersion", "drop"]);
    assert_eq!(code, 2, "{stderr}");
    insta::assert_snapshot!("mc_unknown_dispersion", stderr);
}
