//! The `blk` binary as a user sees it: exit codes, rendered reports, JSON, explanations.

use std::process::Command;

fn blk(args: &[&str]) -> (i32, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_blk"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the blk binary runs");
    let code = output
        .status
        .code()
        .expect("blk exits normally, not by a signal");
    (
        code,
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn clean_file_exits_zero_silently() {
    let (code, stdout, stderr) = blk(&["check", "examples/ballistic.blk"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.is_empty() && stderr.is_empty());
}

#[test]
fn errors_exit_one_with_a_report() {
    let (code, stdout, stderr) = blk(&["check", "tests/fixtures/loops/direct_feedback_err.blk"]);
    assert_eq!(code, 1);
    assert!(stdout.is_empty());
    insta::assert_snapshot!("check_loop_report", stderr);
}

#[test]
fn usage_errors_exit_two() {
    assert_eq!(blk(&["check"]).0, 2);
    assert_eq!(blk(&["check", "no/such/file.blk"]).0, 2);
    assert_eq!(blk(&["frobnicate"]).0, 2);
    assert_eq!(blk(&["explain", "X999"]).0, 2);
}

#[test]
fn json_lists_every_diagnostic_with_positions() {
    let (code, stdout, _) = blk(&[
        "check",
        "--format",
        "json",
        "tests/fixtures/loops/direct_feedback_err.blk",
    ]);
    assert_eq!(code, 1);
    let json: serde_json::Value = serde_json::from_str(&stdout).expect("valid JSON");
    let list = json["diagnostics"].as_array().expect("a list");
    assert_eq!(list.len(), 1);
    let first = &list[0];
    assert_eq!(first["code"], "L001");
    assert_eq!(first["severity"], "error");
    assert_eq!(
        first["file"],
        "tests/fixtures/loops/direct_feedback_err.blk"
    );
    assert!(first["byte_start"].as_u64().is_some() && first["byte_end"].as_u64().is_some());
    assert!(first["range"]["start"]["line"].as_u64().is_some());
    assert!(
        first["labels"]
            .as_array()
            .is_some_and(|labels| labels.len() == 2)
    );
    assert!(first["help"].as_str().is_some());
    insta::assert_snapshot!("check_loop_json", stdout);
}

#[test]
fn explain_prints_the_long_text() {
    let (code, stdout, _) = blk(&["explain", "u001"]);
    assert_eq!(code, 0);
    insta::assert_snapshot!("explain_u001", stdout);
}

#[test]
fn every_code_has_an_explanation() {
    for code in blk::base::Code::ALL {
        assert!(
            code.explanation().len() > 40,
            "{} needs a real explanation",
            code.as_str()
        );
        assert_eq!(blk::base::Code::parse(code.as_str()), Some(*code));
    }
}
