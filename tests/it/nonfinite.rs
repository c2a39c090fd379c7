//! Values that fold to ±inf or NaN before the run (issue 19 item 6) and stop times not after
//! the start (item 7), through the real binary: `blk check` and `blk run` refuse them with
//! their diagnostic at the expression, before anything runs, instead of a run-time fault
//! at 1:1 or a "complete" run of no steps.

use crate::support::blk;

/// `blk check` and `blk run` on `file` both exit 1 with `code` in their report, and the
/// run writes nothing.
fn refused(file: &str, sim: Option<&str>, code: &str, phrase: &str) {
    let (check_code, _, check_stderr) = blk(&["check", file]);
    assert_eq!(check_code, 1, "check {file}: {check_stderr}");
    assert!(
        check_stderr.contains(code) && check_stderr.contains(phrase),
        "check {file}: no {code} `{phrase}`: {check_stderr}"
    );
    let mut args = vec!["run", file, "-o", "/dev/null"];
    if let Some(sim) = sim {
        args.extend(["--sim", sim]);
    }
    let (run_code, stdout, run_stderr) = blk(&args);
    assert_eq!(run_code, 1, "run {file}: {run_stderr}");
    assert!(
        run_stderr.contains(code) && run_stderr.contains(phrase),
        "run {file}: no {code} `{phrase}`: {run_stderr}"
    );
    assert!(
        !stdout.contains("complete") && !run_stderr.contains("complete"),
        "run {file} ran: {stdout} {run_stderr}"
    );
}

#[test]
fn a_model_argument_that_divides_by_zero_is_refused_before_the_run() {
    refused(
        "tests/fixtures/types/non_finite_argument_err.blk",
        None,
        "T010",
        "division by zero in a constant",
    );
}

#[test]
fn a_param_that_is_not_finite_with_its_instances_params_is_refused() {
    refused(
        "tests/fixtures/types/non_finite_instance_param_err.blk",
        None,
        "T010",
        "division by zero in a constant",
    );
}

#[test]
fn a_set_value_that_divides_by_zero_is_the_checkers_diagnostic() {
    let (code, _, stderr) = blk(&[
        "run",
        "examples/drop.blk",
        "-o",
        "/dev/null",
        "--set",
        "model.h=(1 m)/0",
    ]);
    assert_eq!(code, 1, "{stderr}");
    insta::assert_snapshot!("set_divides_by_zero", stderr);
}

#[test]
fn a_stop_before_the_default_start_is_refused_before_the_run() {
    refused(
        "tests/fixtures/sim/stop_before_default_start_err.blk",
        Some("backwards"),
        "T009",
        "the sim stops at -1 s, not after its start at 0 s",
    );
}
