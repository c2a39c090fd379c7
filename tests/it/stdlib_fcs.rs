//! `stdlib/fcs.blk`, the BOOM flight-control elements (ARL-CR-670 §3.1), through the real
//! pipeline: each element against its equation computed here (nalgebra for the frame
//! transformations, PNG and acceleration), the latched elements against their rules applied
//! to the logged signals, the quantizers against hand-computed values, the noise against
//! its distribution's mean and standard deviation, and the domain faults.
//!
//! Tolerances: the elements are evaluated in f64 with the same operations as the
//! references, so most comparisons allow a few ulps (1e-14 relative or 1e-13 absolute
//! for values of order 1-1000); integrated filters are compared with their analytic step
//! responses to 1e-9 (RK4, 1 ms steps); noise statistics to 4 standard errors.

use nalgebra::{Matrix3, Rotation3, Vector3};

use blk::solve::run::RunEnd;

use super::stdlib_harness::{History, format_exact, run_text};

/// A model `T` with `body`, run by `solver` to `stop` seconds, logging `log` every `every`.
fn model(body: &str, solver: &str, stop: &str, log: &str, every: &str) -> String {
    format!(
        "use fcs::*\n\nblock T {{\n{body}\n}}\n\nsim s {{\n    model = T()\n    solver = {solver}\n    stop = {stop}\n    log {log} every {every}\n}}\n"
    )
}

/// A model stepping with Euler at 0.1 s to 2 s, logging every step.
fn stepped(body: &str, log: &str) -> History {
    run_text(&model(body, "euler(dt = 100 ms)", "2 s", log, "100 ms"))
}

fn close(found: f64, expected: f64, tolerance: f64, what: &str) {
    assert!(
        (found - expected).abs() <= tolerance * expected.abs().max(1.0),
        "{what}: found {found:e}, expected {expected:e} (tolerance {tolerance:e})"
    );
}

fn fmt(value: f64) -> String {
    format_exact(value)
}

/// A logged column and the function of the input it must equal.
type Reference = (&'static str, fn(f64) -> f64);

#[test]
fn elementary_functions_follow_their_equations() {
    let body = "
    out y: 1
    let u = 0.3 + 0.25 * time / 1 s
    gain = FcsGain(k = 2.5 m, u = u)
    sum = FcsSum(k1 = 2, k2 = -3, k3 = 0.5, u1 = u, u2 = u * u, u3 = 4)
    mul = FcsMultiply(u1 = u * 1 m, u2 = 2 s, u3 = u, u4 = 3)
    root = FcsSquareRoot(u = u * 1 m^2)
    cube = FcsCube(u = -u * 1 m)
    absolute = FcsAbsoluteValue(u = -u * 1 m)
    sine = FcsSine(u = u)
    cosine = FcsCosine(u = u)
    tangent = FcsTangent(u = u)
    arcsine = FcsArcSine(u = u)
    arccosine = FcsArcCosine(u = u)
    arctangent = FcsArcTangent(u = 4 * u)
    polar = FcsMagnitudeAndPhase(k1 = 2, k2 = -1, u1 = u * 1 m, u2 = 0.7 m)
    rms = FcsRms(u1 = u * 1 m, u2 = -2 m, u3 = 0.5 m)
    inverse = FcsInversion(u = u * 1 s)
    exponential = FcsExponential(u = u)
    constant = FcsConstant(c = 42 N)
    y = u";
    let log = "model.y as u, model.gain.y as gain, model.sum.y as sum, model.mul.y as mul, \
               model.root.y as root, model.cube.y as cube, model.absolute.y as absolute, \
               model.sine.y as sine, model.cosine.y as cosine, model.tangent.y as tangent, \
               model.arcsine.y as arcsine, model.arccosine.y as arccosine, \
               model.arctangent.y as arctangent, model.polar.phase as phase, \
               model.polar.magnitude as magnitude, model.rms.y as rms, \
               model.inverse.y as inverse, model.exponential.y as exponential, \
               model.constant.y as constant";
    let history = stepped(body, log);
    let u = history.column("u");
    assert_eq!(u.len(), 21);
    let references: [Reference; 18] = [
        ("gain", |u| 2.5 * u),
        ("sum", |u| 2.0 * u - 3.0 * u * u + 0.5 * 4.0),
        ("mul", |u| u * 2.0 * u * 3.0),
        ("root", f64::sqrt),
        ("cube", |u| -u * u * u),
        ("absolute", |u| u),
        ("sine", f64::sin),
        ("cosine", f64::cos),
        ("tangent", f64::tan),
        ("arcsine", f64::asin),
        ("arccosine", f64::acos),
        ("arctangent", |u| (4.0 * u).atan()),
        ("phase", |u| (2.0 * u).atan2(-0.7)),
        ("magnitude", |u| (2.0 * u).hypot(0.7)),
        ("rms", |u| (u * u + 4.0 + 0.25_f64).sqrt()),
        ("inverse", |u| 1.0 / u),
        ("exponential", f64::exp),
        ("constant", |_| 42.0),
    ];
    for (name, reference) in references {
        for (found, u) in history.column(name).iter().zip(&u) {
            close(*found, reference(*u), 1e-14, &format!("{name}({u})"));
        }
    }
}

#[test]
fn modulo_keeps_the_sign_of_the_input() {
    // Fortran MOD, truncated division: the remainder has the sign of u.
    let cases = [
        (7.0, 3.0, 1.0),
        (-7.0, 3.0, -1.0),
        (7.0, -3.0, 1.0),
        (-7.0, -3.0, -1.0),
        (7.5, 2.0, 1.5),
        (-0.5, 2.0, -0.5),
        (6.0, 3.0, 0.0),
    ];
    let mut body = String::from("    out y: 1\n    y = 0\n");
    let mut log = Vec::new();
    for (i, (u, m, _)) in cases.iter().enumerate() {
        body.push_str(&format!(
            "    m{i} = FcsModulo(m = {} m, u = {} m)\n",
            fmt(*m),
            fmt(*u)
        ));
        log.push(format!("model.m{i}.y as m{i}"));
    }
    let history = stepped(&body, &log.join(", "));
    for (i, (u, m, expected)) in cases.iter().enumerate() {
        for found in history.column(&format!("m{i}")) {
            assert_eq!(found, *expected, "{u} mod {m}");
        }
    }
}

#[test]
fn domain_faults_stop_the_run_naming_the_element() {
    let cases = [
        (
            "FcsSquareRoot(u = (1 - time / 1 s) * 1 m^2)",
            "square root of a negative",
        ),
        ("FcsArcSine(u = 0.2 + time / 1 s)", "asin of"),
        ("FcsArcCosine(u = -time / 1 s)", "acos of"),
        ("FcsInversion(u = 1 - time / 500 ms)", "division by zero"),
        ("FcsModulo(m = 0 m, u = 1 m)", "division by zero"),
    ];
    for (instance, expected) in cases {
        let body = format!("    out y: 1\n    y = 0\n    e = {instance}");
        let text = model(
            &body,
            "euler(dt = 100 ms)",
            "2 s",
            "model.e.y as e",
            "100 ms",
        );
        let RunEnd::Fault(fault) = run_text(&text).end else {
            panic!("{instance} should fault");
        };
        let message = fault.to_string();
        assert!(
            message.contains(expected) && message.contains("in `model.e`"),
            "{instance}: {message}"
        );
    }
}

#[test]
fn fixed_point_quantization_matches_hand_computed_values() {
    // 2 digits before the point, 3 after: steps of 1/8, largest 4 - 1/8 = 3.875.
    let cases = [
        (2.7, 2.625),
        (-2.7, -2.625),
        (0.124, 0.0),
        (0.125, 0.125),
        (1.0 / 3.0, 0.25),
        (3.9, 3.875),
        (5.0, 3.875),
        (-100.0, -3.875),
        (0.0, 0.0),
    ];
    quantization(
        "FcsQuantizationFixedPoint(bits_before = 2, bits_after = 3",
        &cases,
    );
}

#[test]
fn floating_point_quantization_matches_hand_computed_values() {
    // Three mantissa digits: A in steps of 1/8.
    let wide = [
        (10.0, 10.0),           // 1.25 · 2^3
        (11.5, 11.0),           // 1.4375 → 1.375, · 8
        (-11.5, -11.0),         // sign kept
        (8.0, 8.0),             // an exact power of two: A = 1, B = 3
        (1.5, 1.5),             // B = 0: no exponent digits
        (1.99, 1.875),          // B = 0, A chopped
        (0.75, 0.75),           // 1/2 < |u| < 1: B = int(-0.415) = 0, A = 0.75
        (0.3, 0.25),            // B = int(-1.74) = -1, A = 0.6 → 0.5, · 1/2
        (-0.3, -0.25),          // sign kept
        (0.5, 0.5),             // B = -1 exactly, A = 1
        (0.25, 0.25),           // B = -2, A = 1
        (0.0, 0.0),             // defined as 0
        (1.0e-3, 0.0009765625), // B = int(-9.97) = -9, A = 0.512 → 0.5: 2^-10
    ];
    quantization(
        "FcsQuantizationFloatingPoint(mantissa_bits = 3, exponent_bits = 8",
        &wide,
    );
    // Two exponent digits: B = 5 (101₂, three digits) keeps 10₀: E = 4; B = -5 → -4.
    let narrow = [
        (48.0, 24.0),          // 1.5 · 2^5 → 1.5 · 2^4
        (0.0234375, 0.046875), // 0.75 · 2^-5 → 0.75 · 2^-4
        (6.0, 6.0),            // 1.5 · 2^2: B = 10₂ fits
        (-48.0, -24.0),
    ];
    quantization(
        "FcsQuantizationFloatingPoint(mantissa_bits = 3, exponent_bits = 2",
        &narrow,
    );
}

fn quantization(instance: &str, cases: &[(f64, f64)]) {
    let mut body = String::from("    out y: 1\n    y = 0\n");
    let mut log = Vec::new();
    for (i, (u, _)) in cases.iter().enumerate() {
        body.push_str(&format!("    q{i} = {instance}, u = {} V)\n", fmt(*u)));
        log.push(format!("model.q{i}.y as q{i}"));
    }
    let history = stepped(&body, &log.join(", "));
    for (i, (u, expected)) in cases.iter().enumerate() {
        let found = history.column(&format!("q{i}"))[0];
        assert_eq!(found, *expected, "{instance}: quantize({u})");
    }
}

/// A triangle 0 → 1 at t = 1 s → 0 at t = 2 s, sampled every 0.1 s.
const TRIANGLE: &str = "(1 - abs(time / 1 s - 1))";

#[test]
fn trigger_latches_on_the_absolute_value() {
    let body = format!(
        "    out y: 1\n    y = {TRIANGLE}\n    up = FcsTrigger(level = 0.85, u = y)\n    down = FcsTrigger(level = 0.85 m, u = -y * 1 m)\n    never = FcsTrigger(level = 1.5, u = y)"
    );
    let history = stepped(
        &body,
        "model.y as u, model.up.y as up, model.down.y as down, model.never.y as never",
    );
    let t = history.column("t");
    for name in ["up", "down"] {
        for (t, y) in t.iter().zip(history.column(name)) {
            // First sample above 0.85 is t = 0.9 s; latched after the peak.
            let expected = if *t > 0.85 { 1.0 } else { 0.0 };
            assert_eq!(y, expected, "{name} at {t}");
        }
    }
    assert!(history.column("never").iter().all(|y| *y == 0.0));
}

#[test]
fn switch_falls_back_below_the_level() {
    let body = format!("    out y: 1\n    y = {TRIANGLE}\n    s = FcsSwitch(level = 0.85, u = y)");
    let history = stepped(&body, "model.y as u, model.s.y as s");
    let u = history.column("u");
    let s = history.column("s");
    for (u, s) in u.iter().zip(&s) {
        assert_eq!(*s, if *u >= 0.85 { 1.0 } else { 0.0 }, "switch at u = {u}");
    }
    // On, then off again: 0.9, 1.0, 1.1 s.
    assert_eq!(s.iter().sum::<f64>(), 3.0);
    assert_eq!(*s.last().expect("rows"), 0.0);
}

#[test]
fn positive_trigger_needs_a_rising_signal() {
    let body = format!(
        "    out y: 1\n    y = {TRIANGLE}\n    rising = FcsPositiveTrigger(level = 0.45, u = y)\n    constant = FcsPositiveTrigger(level = 1, u = 5)\n    falling = FcsPositiveTrigger(level = 1, u = 5 - time / 1 s)\n    late = FcsPositiveTrigger(level = 0.45, u = 1 - y)"
    );
    let history = stepped(
        &body,
        "model.rising.y as rising, model.constant.y as constant, model.falling.y as falling, model.late.y as late",
    );
    let t = history.column("t");
    for (t, y) in t.iter().zip(history.column("rising")) {
        // Reaches 0.45 rising at t = 0.5 s; stays on while the triangle falls.
        assert_eq!(y, if *t > 0.45 { 1.0 } else { 0.0 }, "rising at {t}");
    }
    assert!(history.column("constant").iter().all(|y| *y == 0.0));
    assert!(history.column("falling").iter().all(|y| *y == 0.0));
    // 1 - triangle starts at 1 (above the level, but not rising), falls, and rises
    // through 0.45 at t = 1.5 s.
    for (t, y) in t.iter().zip(history.column("late")) {
        assert_eq!(y, if *t > 1.45 { 1.0 } else { 0.0 }, "late at {t}");
    }
}

#[test]
fn hold_freezes_input_two_at_the_trip() {
    let body = format!(
        "    out y: 1\n    y = {TRIANGLE}\n    let u2 = (10 + (time / 1 s)^2) * 1 m\n    h = FcsHold(level = 0.55, u1 = y, u2 = u2)\n    out follow: m\n    follow = u2"
    );
    let history = stepped(&body, "model.follow as u2, model.h.y as held");
    let t = history.column("t");
    let u2 = history.column("u2");
    let held = history.column("held");
    // The triangle reaches 0.55 at t = 0.55 s, inside the step from 0.5 to 0.6 s: the trip
    // is located there (to 1e-12 s), so the hold keeps u2(0.55 s) = 10.3025 m, not the
    // 10.36 m of the step's end. Before, it follows u2 at every major step.
    let trip = t.iter().position(|t| *t > 0.55).expect("a trip");
    for i in 0..t.len() {
        if i < trip {
            assert_eq!(held[i], u2[i], "hold at {}", t[i]);
        } else {
            close(held[i], 10.3025, 1e-12, &format!("hold at {}", t[i]));
        }
    }
    // The triangle falls below the level again after 1.45 s: the hold stays frozen.
    close(held[t.len() - 1], 10.3025, 1e-12, "hold at the end");
}

#[test]
fn zero_order_hold_switches_exactly_at_multiples_of_the_hold_time() {
    // The solver's 0.1 s steps do not divide 0.25 s: the runner cuts them there.
    let body =
        "    out y: s\n    y = time\n    zoh = FcsZeroOrderHold(hold_time = 250 ms, u = time)";
    let text = model(
        body,
        "rk4(dt = 100 ms)",
        "2 s",
        "model.zoh.y as held",
        "50 ms",
    );
    let history = run_text(&text);
    let t = history.column("t");
    let held = history.column("held");
    assert_eq!(t.len(), 41);
    for (t, held) in t.iter().zip(&held) {
        let sample = (t / 0.25 + 1e-9).floor() * 0.25;
        close(*held, sample, 1e-12, &format!("held at {t}"));
    }
    // At t = 0.5 s exactly, the new sample: 0.5, not 0.25.
    close(held[10], 0.5, 1e-12, "held at 0.5 s");
}

#[test]
fn crossing_counters_count_each_signal() {
    let crossing = |name: &str| {
        format!(
            "    {name} = {}(level = 0.1 m, u1 = a, u2 = b, u3 = 0.3 m)\n",
            if name == "pos" {
                "FcsPositiveCrossing"
            } else {
                "FcsNegativeCrossing"
            }
        )
    };
    let body = format!(
        "    out a: m\n    out b: m\n    a = sin(2 * pi * time / 1 s) * 1 m\n    b = cos(2 * pi * time / 1 s) * 0.5 m\n{}{}",
        crossing("pos"),
        crossing("neg")
    );
    let log = "model.a as a, model.b as b, model.pos.y1 as p1, model.pos.y2 as p2, \
               model.pos.y3 as p3, model.pos.count as pc, model.neg.y1 as n1, \
               model.neg.y2 as n2, model.neg.count as nc";
    let text = model(&body, "rk4(dt = 10 ms)", "2.5 s", log, "10 ms");
    let history = run_text(&text);
    let signals = [history.column("a"), history.column("b")];
    for (rising, prefix, count) in [(true, "p", "pc"), (false, "n", "nc")] {
        let mut total = 0.0;
        let counts = history.column(count);
        let mut values = [0.0, 0.0];
        for k in 0..counts.len() {
            for (s, signal) in signals.iter().enumerate() {
                if k > 0 {
                    let (before, now) = (signal[k - 1], signal[k]);
                    let crossed = if rising {
                        before < 0.1 && now >= 0.1
                    } else {
                        before > 0.1 && now <= 0.1
                    };
                    if crossed {
                        total += 1.0;
                        // Taken at the located crossing instant, where the signal is at
                        // the level (to its slope times 1e-12 s).
                        values[s] = 0.1;
                    }
                }
                let logged = history.column(&format!("{prefix}{}", s + 1))[k];
                assert!(
                    (logged - values[s]).abs() <= 1e-10,
                    "{prefix}{} at step {k}: {logged} vs {}",
                    s + 1,
                    values[s]
                );
            }
            assert_eq!(counts[k], total, "{count} at step {k}");
        }
        // sin crosses 0.1 upward at about 0.016, 1.016, 2.016 s and downward at 0.484,
        // 1.484, 2.484 s; 0.5 cos upward at 0.782, 1.782 s and downward at 0.218, 1.218,
        // 2.218 s.
        assert_eq!(total, 5.0 + if rising { 0.0 } else { 1.0 }, "{count}");
    }
    // A constant never crosses.
    assert!(history.column("p3").iter().all(|v| *v == 0.0));
}

#[test]
fn logic_elements_take_thirty_inputs() {
    let inputs = |values: &[f64]| -> String {
        values
            .iter()
            .enumerate()
            .map(|(i, v)| format!("u{} = {}", i + 1, fmt(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let ones = [1.0; 30];
    let zeros = [0.0; 30];
    let mut one_off = ones;
    one_off[29] = 0.0;
    let mut one_on = zeros;
    one_on[29] = 1.0;
    let mut fuzzy = ones;
    fuzzy[14] = 0.6;
    let cases: Vec<(String, f64)> = vec![
        (format!("FcsAnd({})", inputs(&ones)), 1.0),
        (format!("FcsAnd({})", inputs(&one_off)), 0.0),
        (format!("FcsAnd({})", inputs(&fuzzy)), 1.0),
        ("FcsAnd(u1 = 1, u2 = 1)".to_string(), 1.0),
        (format!("FcsOr({})", inputs(&zeros)), 0.0),
        (format!("FcsOr({})", inputs(&one_on)), 1.0),
        ("FcsOr(u2 = 0.4)".to_string(), 0.0),
        (format!("FcsXor(n = 30, {})", inputs(&ones)), 0.0),
        (format!("FcsXor(n = 30, {})", inputs(&zeros)), 0.0),
        (format!("FcsXor(n = 30, {})", inputs(&one_off)), 1.0),
        (format!("FcsXor(n = 30, {})", inputs(&one_on)), 1.0),
        // Only the first n take part.
        (format!("FcsXor(n = 29, {})", inputs(&one_off)), 0.0),
        ("FcsXor(u1 = 1, u2 = 0)".to_string(), 1.0),
        ("FcsNot(u = 0.5)".to_string(), 1.0),
        ("FcsNot(u = 0.51)".to_string(), 0.0),
        ("FcsNot(u = -3)".to_string(), 1.0),
    ];
    let mut body = String::from("    out y: 1\n    y = 0\n");
    let mut log = Vec::new();
    for (i, (instance, _)) in cases.iter().enumerate() {
        body.push_str(&format!("    g{i} = {instance}\n"));
        log.push(format!("model.g{i}.y as g{i}"));
    }
    let history = stepped(&body, &log.join(", "));
    for (i, (instance, expected)) in cases.iter().enumerate() {
        assert_eq!(history.column(&format!("g{i}"))[0], *expected, "{instance}");
    }
}

#[test]
fn table_lookups_interpolate_or_step_and_clamp() {
    let body = "    out y: m\n    y = (time / 1 s - 1.5) * 1 m\n    with = FcsOneDTableLookupWithInterpolation(xs = [0, 1, 2, 4] m, ys = [0, 10, 15, 5] N, u = y)\n    without = FcsOneDTableLookupWithoutInterpolation(xs = [0, 1, 2, 4] m, ys = [0, 10, 15, 5] N, u = y)";
    let text = model(
        body,
        "euler(dt = 250 ms)",
        "7 s",
        "model.y as u, model.with.y as with, model.without.y as without",
        "250 ms",
    );
    let history = run_text(&text);
    let (xs, ys) = ([0.0, 1.0, 2.0, 4.0], [0.0, 10.0, 15.0, 5.0]);
    let u = history.column("u");
    for (k, u) in u.iter().enumerate() {
        let interpolated = if *u <= xs[0] {
            ys[0]
        } else if *u >= xs[3] {
            ys[3]
        } else {
            let i = (0..3).find(|i| *u <= xs[i + 1]).expect("an interval");
            ys[i] + (ys[i + 1] - ys[i]) * (u - xs[i]) / (xs[i + 1] - xs[i])
        };
        let stepped = (0..4).rev().find(|i| *u >= xs[*i]).map_or(ys[0], |i| ys[i]);
        close(
            history.column("with")[k],
            interpolated,
            1e-13,
            &format!("with at {u}"),
        );
        assert_eq!(history.column("without")[k], stepped, "without at {u}");
    }
    assert!(u.first().is_some_and(|u| *u < 0.0) && u.last().is_some_and(|u| *u > 4.0));
}

#[test]
fn table_lookup_rejects_a_bad_table() {
    let body = "    out y: N\n    t = FcsOneDTableLookupWithoutInterpolation(xs = [0, 2, 1] m, ys = [0, 1, 2] N, u = 1 m)\n    y = t.y";
    let text = model(body, "euler(dt = 1 s)", "1 s", "model.y", "1 s");
    let message = elaboration_error(&text);
    assert!(message.contains("strictly increasing"), "{message}");
}

/// The rendered elaboration diagnostics of a model that checks but must not elaborate.
fn elaboration_error(text: &str) -> String {
    let analysis = blk::front::analyze_text("test.blk", text);
    assert!(!analysis.has_errors(), "the model should check");
    let id = blk::resolve::hir::StudyId(0);
    match blk::elab::elaborate(&analysis.program, &analysis.checked, id) {
        Ok(_) => panic!("the model should not elaborate"),
        Err(diagnostics) => blk::cli::render_human(analysis.sources(), &diagnostics, 100),
    }
}

/// `C_BI` of the 3-2-1 Euler angles: `v_B = C_BI v_I` (eq. 72), from nalgebra.
fn euler_321(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    let active = Rotation3::from_axis_angle(&Vector3::z_axis(), psi)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), theta)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), phi);
    active.into_inner().transpose()
}

#[test]
fn euler_transformation_goes_both_ways() {
    let (phi, theta, psi) = (0.3, -0.7, 2.1);
    let c = Vector3::new(1.5, -2.0, 0.25);
    let args = format!(
        "cx = {} m, cy = {} m, cz = {} m, phi = {}, theta = {}, psi = {}",
        fmt(c.x),
        fmt(c.y),
        fmt(c.z),
        fmt(phi),
        fmt(theta),
        fmt(psi)
    );
    let body = format!(
        "    out y: 1\n    y = 0\n    to_body = FcsInertialBodyEulerAngleTransformation({args})\n    to_inertial = FcsInertialBodyEulerAngleTransformation(body_to_inertial = true, {args})\n    back = FcsInertialBodyEulerAngleTransformation(body_to_inertial = true, cx = to_body.x, cy = to_body.y, cz = to_body.z, phi = {}, theta = {}, psi = {})",
        fmt(phi),
        fmt(theta),
        fmt(psi)
    );
    let log = "model.to_body.x as bx, model.to_body.y as by, model.to_body.z as bz, \
               model.to_inertial.x as ix, model.to_inertial.y as iy, model.to_inertial.z as iz, \
               model.back.x as rx, model.back.y as ry, model.back.z as rz";
    let history = stepped(&body, log);
    let matrix = euler_321(phi, theta, psi);
    let body_ref = matrix * c;
    let inertial_ref = matrix.transpose() * c;
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        close(
            history.column(&format!("b{axis}"))[0],
            body_ref[i],
            1e-14,
            "inertial to body",
        );
        close(
            history.column(&format!("i{axis}"))[0],
            inertial_ref[i],
            1e-14,
            "body to inertial",
        );
        close(
            history.column(&format!("r{axis}"))[0],
            c[i],
            1e-14,
            "round trip",
        );
    }
}

#[test]
fn single_axis_transformation_has_six_kinds() {
    let eta: f64 = 0.4;
    let (c, s) = (eta.cos(), eta.sin());
    let matrices = [
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c), // eq. 74
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c), // eq. 75
        Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c), // eq. 76
        Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c), // eq. 77
        Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0), // eq. 78
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0), // eq. 79
    ];
    let v = Vector3::new(0.5, -1.25, 2.0);
    let mut body = String::from("    out y: 1\n    y = 0\n");
    let mut log = Vec::new();
    for kind in 1..=6 {
        body.push_str(&format!(
            "    k{kind} = FcsSingleAxisTransformation(kind = {kind}, cx = {} m/s, cy = {} m/s, cz = {} m/s, eta = {})\n",
            fmt(v.x),
            fmt(v.y),
            fmt(v.z),
            fmt(eta)
        ));
        for axis in ["x", "y", "z"] {
            log.push(format!("model.k{kind}.{axis} as k{kind}{axis}"));
        }
    }
    let history = stepped(&body, &log.join(", "));
    for (index, matrix) in matrices.iter().enumerate() {
        let expected = matrix * v;
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let found = history.column(&format!("k{}{axis}", index + 1))[0];
            close(
                found,
                expected[i],
                1e-14,
                &format!("kind {} {axis}", index + 1),
            );
        }
    }
    let bad = model(
        "    out y: 1\n    t = FcsSingleAxisTransformation(kind = 7, cx = 1, cy = 0, cz = 0, eta = 0.1)\n    y = t.x",
        "euler(dt = 1 s)",
        "1 s",
        "model.y",
        "1 s",
    );
    let message = elaboration_error(&bad);
    assert!(message.contains("must be 1, 2, 3, 4, 5 or 6"), "{message}");
}

#[test]
fn filters_follow_their_step_responses() {
    let body = "    out y: 1\n    y = 1\n    lag = FcsPolynomialFilter(num = [1], den = [1, 0.5, 0], u = y)\n    lead = FcsPolynomialFilter(num = [1, 2], den = [1, 1], u = y)\n    ss = FcsStateSpaceFilter(a = [-2], b = [1], c = [3], d = 0.5, u = y)";
    let text = model(
        body,
        "rk4(dt = 1 ms)",
        "3 s",
        "model.lag.y as lag, model.lead.y as lead, model.ss.y as ss",
        "100 ms",
    );
    let history = run_text(&text);
    for (k, t) in history.column("t").iter().enumerate() {
        // 1/(1 + 0.5 s); (1 + 2 s)/(1 + s) = 2 - 1/(1 + s); 3/(s + 2) + 0.5.
        close(
            history.column("lag")[k],
            1.0 - (-t / 0.5).exp(),
            1e-9,
            "lag",
        );
        close(history.column("lead")[k], 1.0 + (-t).exp(), 1e-9, "lead");
        close(
            history.column("ss")[k],
            1.5 * (1.0 - (-2.0 * t).exp()) + 0.5,
            1e-9,
            "ss",
        );
    }
}

#[test]
fn sigmoid_is_the_logistic_function() {
    let body = "    out y: m\n    y = (time / 1 s - 1) * 1 m\n    s = FcsSigmoid(g = 2 N, tau = 3 / 1 m, u = y)";
    let history = stepped(body, "model.y as u, model.s.y as s");
    for (u, s) in history.column("u").iter().zip(history.column("s")) {
        close(
            s,
            2.0 / (1.0 + (-3.0 * u).exp()),
            1e-14,
            &format!("sigmoid({u})"),
        );
    }
    // Through G/2 at u = 0 (row 10, t = 1 s), finite everywhere.
    close(history.column("s")[10], 1.0, 1e-12, "sigmoid(0)");
}

#[test]
fn acceleration_is_the_rigid_body_formula() {
    let values = [
        120.0, -3.0, 4.5, // u, v, w
        20.0, -1.5, 0.75, // p, q, r
        -9.0, 2.0, 3.5, // u', v', w'
        4.0, -0.6, 1.1, // p', q', r'
        0.3, 0.02, -0.05, // A
        0.1, 0.01, 0.0, // CG
    ];
    let names = [
        "u", "v", "w", "p", "q", "r", "u_dot", "v_dot", "w_dot", "p_dot", "q_dot", "r_dot", "sl_a",
        "bl_a", "wl_a", "sl_cg", "bl_cg", "wl_cg",
    ];
    let units = ["m/s", "rad/s", "m/s^2", "rad/s^2", "m", "m"];
    let args: Vec<String> = names
        .iter()
        .zip(values)
        .enumerate()
        .map(|(i, (name, value))| format!("{name} = {} {}", fmt(value), units[i / 3]))
        .collect();
    let body = format!(
        "    out y: 1\n    y = 0\n    a = FcsAcceleration({})",
        args.join(", ")
    );
    let history = stepped(
        &body,
        "model.a.ax as ax, model.a.ay as ay, model.a.az as az",
    );
    let v = Vector3::new(values[0], values[1], values[2]);
    let omega = Vector3::new(values[3], values[4], values[5]);
    let v_dot = Vector3::new(values[6], values[7], values[8]);
    let alpha = Vector3::new(values[9], values[10], values[11]);
    let arm = Vector3::new(
        values[12] - values[15],
        values[13] - values[16],
        values[14] - values[17],
    );
    let expected = v_dot + omega.cross(&v) + alpha.cross(&arm) + omega.cross(&omega.cross(&arm));
    for (i, axis) in ["ax", "ay", "az"].iter().enumerate() {
        close(history.column(axis)[0], expected[i], 1e-13, axis);
    }
    // The printed eq. 67 differs from eq. 66 only in its first row's last term,
    // (pr - q')·ΔWL instead of (pr + q')·ΔWL: this model is eq. 66.
    let (p, q, r) = (omega.x, omega.y, omega.z);
    let printed_x = v_dot.x - r * v.y + q * v.z - (q * q + r * r) * arm.x
        + (p * q - alpha.z) * arm.y
        + (p * r - alpha.y) * arm.z;
    close(
        printed_x + 2.0 * alpha.y * arm.z,
        expected.x,
        1e-13,
        "eq. 67 row 1, corrected",
    );
}

/// The PNG block at one instant: target and projectile position and velocity.
fn png(target: [f64; 6], projectile: [f64; 6], nc: f64) -> History {
    let names = [
        "xt", "yt", "zt", "vxt", "vyt", "vzt", "x", "y", "z", "vx", "vy", "vz",
    ];
    let args: Vec<String> = names
        .iter()
        .zip(target.iter().chain(&projectile))
        .enumerate()
        .map(|(i, (name, value))| {
            let unit = if i % 6 < 3 { "m" } else { "m/s" };
            format!("{name} = {} {unit}", fmt(*value))
        })
        .collect();
    let body = format!(
        "    out y: 1\n    y = 0\n    g = FcsProportionalNavigationGuidance(nc = {}, {})",
        fmt(nc),
        args.join(", ")
    );
    stepped(
        &body,
        "model.g.acx as ax, model.g.acy as ay, model.g.acz as az, model.g.miss as miss, \
         model.g.closing as closing, model.g.pitch as pitch, model.g.yaw as yaw",
    )
}

#[test]
fn png_commands_nothing_on_a_collision_course() {
    // Constant bearing: the relative velocity (-200, 0, 0) m/s lies along the line of
    // sight, so the line of sight does not turn and the command is zero.
    let history = png(
        [1000.0, 50.0, -100.0, 0.0, 50.0, 0.0],
        [0.0, 50.0, -100.0, 200.0, 50.0, 0.0],
        4.0,
    );
    for axis in ["ax", "ay", "az"] {
        assert_eq!(history.column(axis)[0], 0.0, "{axis}");
    }
    assert_eq!(history.column("miss")[0], 1000.0);
    assert_eq!(history.column("closing")[0], 200.0);
    assert_eq!(history.column("pitch")[0], 0.0);
    assert_eq!(history.column("yaw")[0], 0.0);
}

#[test]
fn png_matches_the_analytic_command() {
    // A fixed target abeam: r = (0, R, 0), v = (V, 0, 0): the line of sight turns at
    // V/R, and eq. 87 gives N V²/R towards the target.
    let (range, speed, nc) = (2000.0, 300.0, 3.0);
    let history = png(
        [0.0, range, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, speed, 0.0, 0.0],
        nc,
    );
    close(history.column("ax")[0], 0.0, 1e-13, "ax");
    close(
        history.column("ay")[0],
        nc * speed * speed / range,
        1e-14,
        "ay",
    );
    close(history.column("az")[0], 0.0, 1e-13, "az");
    close(history.column("closing")[0], 0.0, 1e-13, "closing");
    close(
        history.column("yaw")[0],
        std::f64::consts::FRAC_PI_2,
        1e-15,
        "yaw",
    );
    // A general geometry with a moving target: the relative-velocity form (erratum 8).
    let target = [1500.0, -300.0, -800.0, -20.0, 35.0, 5.0];
    let projectile = [100.0, 40.0, -50.0, 250.0, 10.0, -30.0];
    let history = png(target, projectile, nc);
    let r = Vector3::new(
        target[0] - projectile[0],
        target[1] - projectile[1],
        target[2] - projectile[2],
    );
    let v = Vector3::new(projectile[3], projectile[4], projectile[5]);
    let relative = Vector3::new(target[3], target[4], target[5]) - v;
    let omega = r.cross(&relative) / r.norm_squared();
    let command = -nc * v.cross(&omega);
    for (i, axis) in ["ax", "ay", "az"].iter().enumerate() {
        close(history.column(axis)[0], command[i], 1e-13, axis);
    }
    close(history.column("miss")[0], r.norm(), 1e-14, "miss");
    close(
        history.column("closing")[0],
        -r.dot(&relative) / r.norm(),
        1e-13,
        "closing",
    );
    close(
        history.column("pitch")[0],
        (-r.z).atan2(r.x.hypot(r.y)),
        1e-14,
        "pitch",
    );
    close(history.column("yaw")[0], r.y.atan2(r.x), 1e-14, "yaw");
}

/// The seeker at one instant: target position, projectile position and attitude.
fn seeker(params: &str, target: [f64; 3], projectile: [f64; 3], attitude: [f64; 3]) -> History {
    let body = format!(
        "    out y: 1\n    y = 0\n    s = FcsSeeker({params}xt = {} m, yt = {} m, zt = {} m, x = {} m, y = {} m, z = {} m, phi = {}, theta = {}, psi = {})",
        fmt(target[0]),
        fmt(target[1]),
        fmt(target[2]),
        fmt(projectile[0]),
        fmt(projectile[1]),
        fmt(projectile[2]),
        fmt(attitude[0]),
        fmt(attitude[1]),
        fmt(attitude[2])
    );
    stepped(
        &body,
        "model.s.gamma_y as gy, model.s.gamma_z as gz, model.s.in_view as in_view",
    )
}

#[test]
fn seeker_sees_inside_its_field_of_view_only() {
    let fov: f64 = 0.2;
    let range = 1000.0;
    for (angle, expected) in [(fov - 1e-9, 1.0), (fov + 1e-9, 0.0), (fov, 0.0)] {
        // Off the axis in the x-z plane by `angle`.
        let target = [range * angle.cos(), 0.0, range * angle.sin()];
        let history = seeker("fov = 0.2, ", target, [0.0; 3], [0.0; 3]);
        let seen = history.column("in_view")[0];
        if angle == fov {
            // Exactly on the boundary, the strict test of eq. 91 may go either way by an
            // ulp of the arc tangent; it must still be a flag.
            assert!(seen == 0.0 || seen == 1.0);
            continue;
        }
        assert_eq!(seen, expected, "at {angle}");
        let gz = history.column("gz")[0];
        if expected == 1.0 {
            close(gz, angle, 1e-14, "gamma_z");
        } else {
            assert_eq!(gz, 0.0);
        }
    }
    // Behind the seeker: out of view, whatever the field of view.
    let history = seeker("fov = 3, ", [-1000.0, 0.0, 0.0], [0.0; 3], [0.0; 3]);
    assert_eq!(history.column("in_view")[0], 0.0);
}

#[test]
fn seeker_applies_attitude_mounting_and_bias() {
    let attitude = [0.2, 0.1, -0.3];
    let mount = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.05)
        .into_inner()
        .transpose();
    let target = [5000.0, -1200.0, -900.0];
    let projectile = [200.0, -100.0, -500.0];
    let cells: Vec<String> = mount.transpose().iter().map(|v| fmt(*v)).collect();
    let params = format!(
        "fov = 1, bias_y = 0.01, bias_z = -0.02, r = [{}, {}, {}; {}, {}, {}; {}, {}, {}], ",
        cells[0], cells[1], cells[2], cells[3], cells[4], cells[5], cells[6], cells[7], cells[8]
    );
    let history = seeker(&params, target, projectile, attitude);
    let relative = Vector3::new(
        target[0] - projectile[0],
        target[1] - projectile[1],
        target[2] - projectile[2],
    );
    let e = mount * euler_321(attitude[0], attitude[1], attitude[2]) * relative;
    assert_eq!(history.column("in_view")[0], 1.0);
    close(
        history.column("gy")[0],
        e.y.atan2(e.x) + 0.01,
        1e-13,
        "gamma_y",
    );
    close(
        history.column("gz")[0],
        e.z.atan2(e.x) - 0.02,
        1e-13,
        "gamma_z",
    );
}

#[test]
fn noise_has_its_distribution() {
    // 10^5 samples each: euler steps of 1 ms from 0 to 99.999 s, a draw per step.
    let body = "    out y: 1\n    y = 0\n    jitter = FcsJitter()\n    uniform = FcsUniformNoise(bias = 2 m, range = 0.5 m)\n    gauss = FcsGaussianNoise(mean = -1 V, sd = 0.25 V)\n    seeker = FcsSeeker(fov = 1, sd_y = 0.01, xt = 1000 m, yt = 0 m, zt = 0 m, x = 0 m, y = 0 m, z = 0 m, phi = 0, theta = 0, psi = 0)";
    let text = format!(
        "{}    seed = 7\n}}\n",
        model(
            body,
            "euler(dt = 1 ms)",
            "99.999 s",
            "model.jitter.y as jitter, model.uniform.y as uniform, model.gauss.y as gauss, model.seeker.gamma_y as gy",
            "1 ms",
        )
        .trim_end()
        .trim_end_matches('}')
    );
    let history = run_text(&text);
    // (column, mean, sd, fourth central moment / sd⁴: 9/5 uniform, 3 Gaussian)
    let cases = [
        ("jitter", 0.5, (1.0_f64 / 12.0).sqrt(), 1.8),
        ("uniform", 2.0, 0.5 / 3.0_f64.sqrt(), 1.8),
        ("gauss", -1.0, 0.25, 3.0),
        ("gy", 0.0, 0.01, 3.0),
    ];
    for (name, mean, sd, kurtosis) in cases {
        let samples = history.column(name);
        let n = samples.len() as f64;
        assert_eq!(samples.len(), 100_000);
        let sample_mean = samples.iter().sum::<f64>() / n;
        let sample_sd = (samples
            .iter()
            .map(|x| (x - sample_mean).powi(2))
            .sum::<f64>()
            / (n - 1.0))
            .sqrt();
        let mean_error = sd / n.sqrt();
        // Standard error of s: sd·√((κ − 1)/(4n)).
        let sd_error = sd * ((kurtosis - 1.0) / (4.0 * n)).sqrt();
        assert!(
            (sample_mean - mean).abs() < 4.0 * mean_error,
            "{name}: mean {sample_mean}, expected {mean} ± {}",
            4.0 * mean_error
        );
        assert!(
            (sample_sd - sd).abs() < 4.0 * sd_error,
            "{name}: sd {sample_sd}, expected {sd} ± {}",
            4.0 * sd_error
        );
        let (low, high) = samples
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(*x), h.max(*x))
            });
        if kurtosis < 2.0 {
            let half = sd * 3.0_f64.sqrt();
            assert!(low >= mean - half && high < mean + half, "{name} in range");
        }
    }
    // The same seed gives the same draws.
    let again = run_text(&text);
    assert_eq!(again.column("gauss")[..100], history.column("gauss")[..100]);
}

#[test]
fn roll_controller_drives_the_roll_angle_to_zero() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/boom_roll_control.blk"
    );
    let text = std::fs::read_to_string(path).expect("the example");
    let history = run_text(&text);
    let phi = history.column("phi");
    let fy = history.column("fy");
    assert_eq!(phi[0], 0.5);
    // Saturated at first (the demand 0.58 sin 0.5 = 0.28 N·m exceeds 5 N × 0.05 m).
    assert_eq!(fy[0], 5.0);
    let last = *phi.last().expect("rows");
    assert!(last.abs() < 1e-3, "phi at the end: {last}");
    // Well damped (ζ ≈ 0.7 when not saturated): overshoot under 10 % of the start.
    let lowest = phi.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(lowest > -0.05, "overshoot to {lowest}");
}
