//! Transfer-function primitives through `blk run`, against analytic step responses (RK4
//! at 1 ms: the global error is O(dt⁴), far below the 1e-10 tolerance), a state space's
//! initial state, and their coefficient errors.

use crate::support::blk;

#[test]
fn step_responses_match_the_analytic_ones() {
    let out = std::env::temp_dir().join(format!("blk-filters-{}.csv", std::process::id()));
    let path = out.to_str().unwrap_or_default().to_string();
    let (code, _, stderr) = blk(&["run", "tests/models/filters.blk", "-o", &path]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&out).expect("written");
    let (omega, zeta) = (2.0_f64, 0.3_f64);
    let damped = omega * (1.0 - zeta * zeta).sqrt();
    let mut rows = 0;
    for line in text.lines().filter(|line| !line.starts_with('#')).skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|c| c.parse().expect("number"))
            .collect();
        let t = v[0];
        let expected = [
            1.0 - (-t / 0.5).exp(),
            1.0 - (-zeta * omega * t).exp()
                * ((damped * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (damped * t).sin()),
            2.0 - (-t).exp(),
            0.5 * (1.0 - (-2.0 * t).exp()),
            1.5 - (-zeta * omega * t).exp()
                * ((damped * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (damped * t).sin()),
            (2.0 * t).cos(),
        ];
        for (column, want) in expected.iter().enumerate() {
            let got = v[column + 1];
            assert!(
                (got - want).abs() <= 1e-10,
                "t = {t}, column {column}: {got} vs {want}"
            );
        }
        rows += 1;
    }
    assert_eq!(rows, 51);
    let _ = std::fs::remove_file(&out);
}

#[test]
fn bad_coefficients_are_reported_before_the_run() {
    let dir = std::env::temp_dir().join(format!("blk-filters-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let model = dir.join("bad.blk");
    std::fs::write(
        &model,
        "use core::{TransferFunction, StateSpace}\n\nblock Bad {\n    out y: 1\n    out z: 1\n    f = TransferFunction(num = [1, 0], den = [2, 1], u = 1)\n    g = StateSpace(a = [1, 2, 3], b = [1, 1], c = [1, 1], u = 1)\n    h = StateSpace(a = [-1], b = [1], c = [1], x0 = [1, 2, 3], u = 1)\n    y = f.y + h.y\n    z = g.y\n}\n\nsim bad {\n    model = Bad()\n    solver = rk4(dt = 1 ms)\n    stop = 1 s\n}\n",
    )
    .expect("write");
    let (code, _, stderr) = blk(&["run", model.to_str().unwrap_or_default(), "-o", "/dev/null"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("`model.f` (TransferFunction) must be strictly proper")
            && stderr.contains("ProperTransferFunction")
            && stderr.contains("`model.g` (StateSpace) needs A of n×n = 4 elements")
            && stderr.contains(
                "`model.h` (StateSpace) needs an initial state x0 of n = 1 elements, or one for all: found 3"
            ),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(dir);
}
