//! Tests of the integrators and of event location against analytic solutions, hand-computed
//! steps and published reference values. All deterministic; none measures time. In order:
//! the test systems and helpers, orders of accuracy, analytic solutions, RK4 exactness and
//! the fixed-step grid, the stiff Robertson problem, events, faults, step history, tableaux.

use super::events::{Direction, locate_crossing};
use super::{Fault, Integrator, Method, OdeSystem, StepInfo, check_finite};

/// y' = -y + sin t; with y(0) = 1, y = 1.5 e^-t + (sin t - cos t)/2.
struct ForcedDecay;

impl OdeSystem for ForcedDecay {
    fn dimension(&self) -> usize {
        1
    }
    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        dx[0] = -x[0] + t.sin();
        Ok(())
    }
}

fn forced_decay_exact(t: f64) -> f64 {
    1.5 * (-t).exp() + 0.5 * (t.sin() - t.cos())
}

/// y'' = -y as (y, y'); with (1, 0) at t = 0, (cos t, -sin t).
struct Oscillator;

impl OdeSystem for Oscillator {
    fn dimension(&self) -> usize {
        2
    }
    fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        dx[0] = x[1];
        dx[1] = -x[0];
        Ok(())
    }
}

/// y' = -rate·y.
struct Decay {
    rate: f64,
}

impl OdeSystem for Decay {
    fn dimension(&self) -> usize {
        1
    }
    fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        dx[0] = -self.rate * x[0];
        Ok(())
    }
}

/// x' = A x, 2 × 2.
struct Linear2 {
    a: [[f64; 2]; 2],
}

impl Linear2 {
    fn apply(&self, x: [f64; 2]) -> [f64; 2] {
        [
            self.a[0][0] * x[0] + self.a[0][1] * x[1],
            self.a[1][0] * x[0] + self.a[1][1] * x[1],
        ]
    }
}

impl OdeSystem for Linear2 {
    fn dimension(&self) -> usize {
        2
    }
    fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        let y = self.apply([x[0], x[1]]);
        dx.copy_from_slice(&y);
        Ok(())
    }
}

/// Robertson's chemical kinetics (HW II §IV.1): the classic stiff test.
struct Robertson;

impl OdeSystem for Robertson {
    fn dimension(&self) -> usize {
        3
    }
    fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        let (k1, k2, k3) = (0.04, 3e7, 1e4);
        dx[0] = -k1 * x[0] + k3 * x[1] * x[2];
        dx[1] = k1 * x[0] - k3 * x[1] * x[2] - k2 * x[1] * x[1];
        dx[2] = k2 * x[1] * x[1];
        Ok(())
    }
}

const G0: f64 = 9.80665;

/// A ball in free fall: (height, velocity).
struct FallingBall;

impl OdeSystem for FallingBall {
    fn dimension(&self) -> usize {
        2
    }
    fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        dx[0] = x[1];
        dx[1] = -G0;
        Ok(())
    }
}

/// y' = t³ (a quadrature): y = t⁴/4 from 0.
struct Cubic;

impl OdeSystem for Cubic {
    fn dimension(&self) -> usize {
        1
    }
    fn derivatives(&mut self, t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        dx[0] = t * t * t;
        Ok(())
    }
}

/// The oscillator, but faulting once t passes `fail_after`.
struct FaultyAfter {
    fail_after: f64,
    calls: u32,
}

impl OdeSystem for FaultyAfter {
    fn dimension(&self) -> usize {
        2
    }
    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        self.calls += 1;
        if t > self.fail_after {
            return Err(Fault::new("sqrt of a negative number"));
        }
        dx[0] = x[1];
        dx[1] = -x[0];
        Ok(())
    }
}

/// Derivatives that turn NaN for t > 0.25 (without reporting a fault themselves).
struct TurnsNan;

impl OdeSystem for TurnsNan {
    fn dimension(&self) -> usize {
        2
    }
    fn derivatives(&mut self, t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        dx[0] = 1.0;
        dx[1] = if t > 0.25 { f64::NAN } else { 1.0 };
        Ok(())
    }
}

/// Integrate from (t0, x0) to `t_final`, passing `t_final` as the only limit.
fn integrate(
    method: Method,
    system: &mut dyn OdeSystem,
    t0: f64,
    x0: &[f64],
    t_final: f64,
) -> (Vec<f64>, Integrator) {
    let mut integrator = Integrator::new(method, x0.len());
    let mut t = t0;
    let mut x = x0.to_vec();
    while t < t_final {
        if let Err(fault) = integrator.step(system, &mut t, &mut x, t_final) {
            panic!("integration failed: {fault}");
        }
    }
    assert_eq!(t, t_final, "the last step must land on t_final exactly");
    (x, integrator)
}

fn forced_decay_error(method: Method) -> f64 {
    let (x, _) = integrate(method, &mut ForcedDecay, 0.0, &[1.0], 10.0);
    (x[0] - forced_decay_exact(10.0)).abs()
}

fn oscillator_error(method: Method, t_final: f64) -> f64 {
    let (x, _) = integrate(method, &mut Oscillator, 0.0, &[1.0, 0.0], t_final);
    (x[0] - t_final.cos()).hypot(x[1] + t_final.sin())
}

fn observed_order(error_h: f64, error_half: f64) -> f64 {
    (error_h / error_half).log2()
}

fn dopri(rtol: f64, atol: f64) -> Method {
    Method::DormandPrince {
        rtol,
        atol,
        dt_max: None,
        dt0: None,
    }
}

fn radau(rtol: f64, atol: f64) -> Method {
    Method::Radau {
        rtol,
        atol,
        dt_max: None,
        dt0: None,
    }
}

#[test]
fn fixed_step_orders_on_forced_decay() {
    let cases = [
        (Method::Euler { dt: 0.01 }, Method::Euler { dt: 0.005 }, 1.0),
        (Method::Heun { dt: 0.01 }, Method::Heun { dt: 0.005 }, 2.0),
        (Method::Rk4 { dt: 0.1 }, Method::Rk4 { dt: 0.05 }, 4.0),
    ];
    for (coarse, fine, nominal) in cases {
        let order = observed_order(forced_decay_error(coarse), forced_decay_error(fine));
        eprintln!(
            "{}: observed order {order:.4} on y' = -y + sin t",
            coarse.name()
        );
        assert!(
            (order - nominal).abs() <= 0.15,
            "{}: observed order {order}, nominal {nominal}",
            coarse.name()
        );
    }
}

#[test]
fn fixed_step_orders_on_oscillator() {
    let cases = [
        (
            Method::Euler { dt: 0.001 },
            Method::Euler { dt: 0.0005 },
            1.0,
        ),
        (Method::Heun { dt: 0.01 }, Method::Heun { dt: 0.005 }, 2.0),
        (Method::Rk4 { dt: 0.1 }, Method::Rk4 { dt: 0.05 }, 4.0),
    ];
    for (coarse, fine, nominal) in cases {
        let order = observed_order(oscillator_error(coarse, 10.0), oscillator_error(fine, 10.0));
        eprintln!("{}: observed order {order:.4} on y'' = -y", coarse.name());
        assert!(
            (order - nominal).abs() <= 0.15,
            "{}: observed order {order}, nominal {nominal}",
            coarse.name()
        );
    }
}

#[test]
fn dormand_prince_error_follows_tolerance() {
    let mut previous = f64::INFINITY;
    for exponent in 6..=10 {
        let rtol = 10f64.powi(-exponent);
        let method = dopri(rtol, rtol);
        let mut integrator = Integrator::new(method, 1);
        let (mut t, mut x) = (0.0, vec![1.0]);
        let mut worst_midpoint = 0.0f64;
        let mut out = [0.0];
        while t < 10.0 {
            let info = integrator
                .step(&mut ForcedDecay, &mut t, &mut x, 10.0)
                .unwrap_or_else(|fault| panic!("{fault}"));
            let middle = 0.5 * (info.t_prev + info.t);
            integrator.interpolate(middle, &mut out);
            worst_midpoint = worst_midpoint.max((out[0] - forced_decay_exact(middle)).abs());
        }
        let error = (x[0] - forced_decay_exact(10.0)).abs();
        let stats = integrator.stats();
        eprintln!(
            "dopri5 rtol {rtol:e}: error at t=10 {error:.3e}, worst midpoint {worst_midpoint:.3e}, \
             {} steps, {} rejected",
            stats.accepted_steps, stats.rejected_steps
        );
        assert!(error < 10.0 * rtol, "rtol {rtol}: error {error}");
        assert!(
            worst_midpoint < 10.0 * rtol,
            "rtol {rtol}: dense error {worst_midpoint}"
        );
        assert!(error < previous, "error must fall with the tolerance");
        previous = error;
    }
}

#[test]
fn dormand_prince_dense_output_is_order_four() {
    // One step of fixed size from the same start (dt0, and a limit equal to it), so the
    // midpoint error of the interpolant is a local error: O(h^5).
    let midpoint_error = |h: f64| {
        let method = Method::DormandPrince {
            rtol: 1.0,
            atol: 1.0,
            dt_max: None,
            dt0: Some(h),
        };
        let mut integrator = Integrator::new(method, 1);
        let (mut t, mut x) = (0.0, vec![1.0]);
        let info = integrator
            .step(&mut ForcedDecay, &mut t, &mut x, h)
            .unwrap_or_else(|fault| panic!("{fault}"));
        assert_eq!(info.h, h);
        let mut out = [0.0];
        let probe = 0.4 * h;
        integrator.interpolate(probe, &mut out);
        (out[0] - forced_decay_exact(probe)).abs()
    };
    let order = observed_order(midpoint_error(0.2), midpoint_error(0.1)) - 1.0;
    eprintln!("dopri5 dense output: observed order {order:.3}");
    assert!((order - 4.0).abs() <= 0.3, "dense output order {order}");
}

#[test]
fn dense_outputs_are_exact_for_low_degree_polynomials() {
    // y' = t³ has y = t⁴/4: exact for Dormand–Prince's quartic; RK4's cubic reproduces
    // y' = t², Heun's quadratic y' = t, in the same way. Checked on the falling ball below.
    let method = Method::DormandPrince {
        rtol: 1.0,
        atol: 1.0,
        dt_max: None,
        dt0: Some(0.5),
    };
    let mut integrator = Integrator::new(method, 1);
    let (mut t, mut x) = (0.0, vec![0.0]);
    let info = integrator
        .step(&mut Cubic, &mut t, &mut x, 0.5)
        .unwrap_or_else(|fault| panic!("{fault}"));
    assert_eq!(info.t, 0.5);
    for probe in [0.05, 0.17, 0.25, 0.41] {
        let mut out = [0.0];
        integrator.interpolate(probe, &mut out);
        let exact = probe.powi(4) / 4.0;
        assert!(
            (out[0] - exact).abs() < 1e-16,
            "at {probe}: {} vs {exact}",
            out[0]
        );
    }
}

#[test]
fn exponential_decay_to_tight_tolerances() {
    let exact = (-1.0f64).exp();
    let (x, _) = integrate(
        Method::Rk4 { dt: 0.01 },
        &mut Decay { rate: 1.0 },
        0.0,
        &[1.0],
        1.0,
    );
    let error = (x[0] - exact).abs();
    assert!(error < 1e-10, "rk4: {error}");
    let (x, _) = integrate(
        dopri(1e-10, 1e-12),
        &mut Decay { rate: 1.0 },
        0.0,
        &[1.0],
        1.0,
    );
    let error = (x[0] - exact).abs();
    assert!(error < 1e-10, "dopri5: {error}");
    let (x, _) = integrate(
        radau(1e-10, 1e-12),
        &mut Decay { rate: 1.0 },
        0.0,
        &[1.0],
        1.0,
    );
    let error = (x[0] - exact).abs();
    assert!(error < 1e-9, "radau5: {error}");
}

#[test]
fn harmonic_oscillator_energy_and_phase() {
    // RK4 on y'' = -y: |R(ih)|² = 1 - h⁶/72 + O(h⁸), so 1000 steps of 0.01 lose ~1.4e-11 of
    // the energy 1/2, and the phase error is ~ t h⁴/120.
    let (x, _) = integrate(
        Method::Rk4 { dt: 0.01 },
        &mut Oscillator,
        0.0,
        &[1.0, 0.0],
        10.0,
    );
    let energy = 0.5 * (x[0] * x[0] + x[1] * x[1]);
    assert!((energy - 0.5).abs() < 1e-10, "energy {energy}");
    assert!(oscillator_error(Method::Rk4 { dt: 0.01 }, 10.0) < 1e-8);
    let (x, _) = integrate(dopri(1e-10, 1e-12), &mut Oscillator, 0.0, &[1.0, 0.0], 10.0);
    let energy = 0.5 * (x[0] * x[0] + x[1] * x[1]);
    assert!((energy - 0.5).abs() < 1e-9, "dopri5 energy {energy}");
    assert!(oscillator_error(dopri(1e-10, 1e-12), 10.0) < 1e-8);
    assert!(oscillator_error(radau(1e-10, 1e-12), 10.0) < 1e-8);
}

#[test]
fn radau_dense_output_follows_the_solution() {
    let mut integrator = Integrator::new(radau(1e-8, 1e-10), 1);
    let (mut t, mut x) = (0.0, vec![1.0]);
    let mut worst = 0.0f64;
    let mut out = [0.0];
    while t < 10.0 {
        let info = integrator
            .step(&mut ForcedDecay, &mut t, &mut x, 10.0)
            .unwrap_or_else(|fault| panic!("{fault}"));
        for fraction in [0.25, 0.5, 0.75] {
            let probe = info.t_prev + fraction * (info.t - info.t_prev);
            integrator.interpolate(probe, &mut out);
            worst = worst.max((out[0] - forced_decay_exact(probe)).abs());
        }
    }
    let error = (x[0] - forced_decay_exact(10.0)).abs();
    eprintln!("radau5 rtol 1e-8: error {error:.3e}, worst dense {worst:.3e}");
    assert!(error < 1e-7 && worst < 1e-7, "error {error}, dense {worst}");
}

#[test]
fn rk4_step_is_bit_for_bit_the_classic_formula() {
    let system = Linear2 {
        a: [[0.3, -1.2], [0.7, -0.1]],
    };
    let x0 = [1.1, -0.4];
    let dt = 0.05;
    // By hand, in exactly the formula's order of operations.
    let k1 = system.apply(x0);
    let k2 = system.apply([x0[0] + dt / 2.0 * k1[0], x0[1] + dt / 2.0 * k1[1]]);
    let k3 = system.apply([x0[0] + dt / 2.0 * k2[0], x0[1] + dt / 2.0 * k2[1]]);
    let k4 = system.apply([x0[0] + dt * k3[0], x0[1] + dt * k3[1]]);
    let expected: Vec<f64> = (0..2)
        .map(|i| x0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
        .collect();
    let mut system = system;
    let mut integrator = Integrator::new(Method::Rk4 { dt }, 2);
    let (mut t, mut x) = (0.0, x0.to_vec());
    let info = integrator
        .step(&mut system, &mut t, &mut x, 1.0)
        .unwrap_or_else(|fault| panic!("{fault}"));
    assert_eq!(x, expected);
    assert_eq!((t, info.h, info.rejected), (dt, dt, 0));
    assert_eq!(integrator.stats().rhs_evaluations, 4);
}

#[test]
fn fixed_step_time_comes_from_the_step_count() {
    // The workload's pattern: 60 000 steps of 1 ms to 60 s with log limits every 0.1 s
    // computed as j·0.1. Every step has h = dt exactly, every grid time is k·dt (not a
    // running sum), and the limits are hit exactly.
    let dt = 1e-3;
    let mut integrator = Integrator::new(Method::Rk4 { dt }, 2);
    let (mut t, mut x) = (0.0, vec![1.0, 0.0]);
    let mut steps = 0u32;
    for j in 1..=600 {
        let limit = f64::from(j) * 0.1;
        loop {
            let info = integrator
                .step(&mut Oscillator, &mut t, &mut x, limit)
                .unwrap_or_else(|fault| panic!("{fault}"));
            steps += 1;
            assert_eq!(info.h, dt);
            if info.reached_limit {
                assert_eq!(t, limit);
                break;
            }
            assert_eq!(
                t,
                f64::from(steps) * dt,
                "t must be k·dt, not a running sum"
            );
        }
    }
    assert_eq!(steps, 60_000);
    assert_eq!(t, 60.0);
    assert_eq!(integrator.stats().accepted_steps, 60_000);
}

#[test]
fn an_empty_system_steps_without_panicking() {
    struct Empty;
    impl OdeSystem for Empty {
        fn dimension(&self) -> usize {
            0
        }
        fn derivatives(&mut self, _t: f64, _x: &[f64], _dx: &mut [f64]) -> Result<(), Fault> {
            Ok(())
        }
    }
    for method in [
        Method::Euler { dt: 0.1 },
        dopri(1e-6, 1e-9),
        radau(1e-6, 1e-9),
    ] {
        let (x, _) = integrate(method, &mut Empty, 0.0, &[], 1.0);
        assert!(x.is_empty());
    }
}

#[test]
fn fixed_step_stops_at_an_off_grid_limit_and_returns_to_the_grid() {
    let dt = 0.1;
    let mut integrator = Integrator::new(Method::Rk4 { dt }, 2);
    let (mut t, mut x) = (0.0, vec![1.0, 0.0]);
    let mut ends = Vec::new();
    for limit in [0.25, 0.5] {
        while t < limit {
            let info: StepInfo = integrator
                .step(&mut Oscillator, &mut t, &mut x, limit)
                .unwrap_or_else(|fault| panic!("{fault}"));
            ends.push((info.t, info.h));
        }
    }
    let expected = [
        (dt, dt),
        (2.0 * dt, dt),
        (0.25, 0.25 - 2.0 * dt),
        (3.0 * dt, 3.0 * dt - 0.25),
        (4.0 * dt, dt),
        (0.5, dt),
    ];
    assert_eq!(ends, expected);
    // Still accurate: RK4 on the oscillator at t = 0.5.
    assert!((x[0] - 0.5f64.cos()).abs() < 1e-6);
}

/// Robertson's problem at t = 40, as quoted for Hairer & Wanner's reference solution
/// (*Solving ODEs II*); `robertson_reference_values` reproduces every quoted digit with
/// both methods at rtol = 1e-12 (they agree with each other to about 1e-12).
const ROBERTSON_40: [f64; 3] = [0.7158270687, 9.185534765e-6, 0.2841637457];

fn robertson(method: Method) -> (Vec<f64>, super::Stats) {
    let (x, integrator) = integrate(method, &mut Robertson, 0.0, &[1.0, 0.0, 0.0], 40.0);
    (x, integrator.stats())
}

#[test]
fn robertson_radau_beats_dormand_prince_by_a_hundredfold() {
    let (x_radau, radau_stats) = robertson(radau(1e-6, 1e-10));
    let (x_dopri, dopri_stats) = robertson(dopri(1e-6, 1e-10));
    eprintln!("radau5 on Robertson to 40: {radau_stats:?}, x = {x_radau:?}");
    eprintln!("dopri5 on Robertson to 40: {dopri_stats:?}, x = {x_dopri:?}");
    assert!(
        dopri_stats.accepted_steps >= 100 * radau_stats.accepted_steps,
        "radau {} steps, dopri {} steps",
        radau_stats.accepted_steps,
        dopri_stats.accepted_steps
    );
    for (index, reference) in ROBERTSON_40.iter().enumerate() {
        let relative = (x_radau[index] - reference).abs() / reference;
        assert!(
            relative < 1e-6,
            "radau y{}: {} vs {reference}",
            index + 1,
            x_radau[index]
        );
    }
    let total: f64 = x_radau.iter().sum();
    assert!((total - 1.0).abs() < 1e-12, "y1 + y2 + y3 = {total}");
}

#[test]
fn robertson_reference_values() {
    // The quoted digits from a tight-tolerance Radau run (and Dormand–Prince agreeing).
    for method in [radau(1e-12, 1e-16), dopri(1e-12, 1e-16)] {
        let (x, stats) = robertson(method);
        eprintln!("{} rtol 1e-12 at t = 40: {x:?}, {stats:?}", method.name());
        for (index, reference) in ROBERTSON_40.iter().enumerate() {
            let relative = (x[index] - reference).abs() / reference;
            assert!(
                relative < 1e-9,
                "{} y{}: {} vs {reference}",
                method.name(),
                index + 1,
                x[index]
            );
        }
    }
}

/// Drop from `height`, step with `method` until the height changes sign, locate the
/// crossing on the dense output; returns the located time.
fn drop_time(method: Method, height: f64) -> f64 {
    let mut integrator = Integrator::new(method, 2);
    let (mut t, mut x) = (0.0, vec![height, 0.0]);
    loop {
        let before = x[0];
        let info = integrator
            .step(&mut FallingBall, &mut t, &mut x, 10.0)
            .unwrap_or_else(|fault| panic!("{fault}"));
        if Direction::Falling.crosses(before, x[0]) {
            let mut state = [0.0; 2];
            let mut height_at = |time: f64| -> Result<f64, Fault> {
                integrator.interpolate(time, &mut state);
                Ok(state[0])
            };
            return locate_crossing(&mut height_at, info.t_prev, before, info.t, x[0], 1e-13)
                .unwrap_or_else(|fault| panic!("{fault}"));
        }
    }
}

#[test]
fn dropped_ball_hits_the_ground_at_the_analytic_time() {
    let height = 10.0;
    let exact = (2.0 * height / G0).sqrt();
    for method in [
        Method::Rk4 { dt: 0.01 },
        Method::Heun { dt: 0.01 },
        dopri(1e-6, 1e-9),
        radau(1e-6, 1e-9),
    ] {
        let located = drop_time(method, height);
        let error = (located - exact).abs();
        eprintln!(
            "{}: impact at {located:.15} s, error {error:.2e} s",
            method.name()
        );
        // The solution is quadratic; RK4 and Heun integrate it exactly and their dense
        // outputs reproduce it, as does Dormand–Prince's quartic. Radau's collocation cubic
        // is exact too, up to the Newton iteration's tolerance.
        let allowed = if matches!(method, Method::Radau { .. }) {
            1e-9 * exact
        } else {
            1e-12
        };
        assert!(error <= allowed, "{}: error {error} s", method.name());
    }
}

#[test]
fn locate_crossing_finds_known_roots() {
    let mut calls = 0;
    let mut cosine = |t: f64| -> Result<f64, Fault> {
        calls += 1;
        Ok(t.cos())
    };
    let root = locate_crossing(&mut cosine, 1.0, 1f64.cos(), 2.0, 2f64.cos(), 1e-12)
        .unwrap_or_else(|fault| panic!("{fault}"));
    assert!((root - std::f64::consts::FRAC_PI_2).abs() <= 1e-12);
    assert!(
        root.cos() <= 0.0,
        "the returned time is on the far side of the zero"
    );
    assert!(calls < 20, "{calls} evaluations");

    // A flat, one-sided function that makes plain regula falsi crawl.
    let mut calls = 0;
    let mut flat = |t: f64| -> Result<f64, Fault> {
        calls += 1;
        Ok((t - 0.3).powi(3) + 1e-3 * (t - 0.3))
    };
    let g0 = (-0.3f64).powi(3) - 3e-4;
    let g1 = 0.7f64.powi(3) + 7e-4;
    let root = locate_crossing(&mut flat, 0.0, g0, 1.0, g1, 1e-12)
        .unwrap_or_else(|fault| panic!("{fault}"));
    assert!((root - 0.3).abs() <= 1e-12, "root {root}");
    assert!(calls < 70, "{calls} evaluations");

    // Rising through zero in a linear function: one secant step.
    let mut line = |t: f64| -> Result<f64, Fault> { Ok(4.0 * t - 1.0) };
    let root = locate_crossing(&mut line, 0.0, -1.0, 1.0, 3.0, 1e-12)
        .unwrap_or_else(|fault| panic!("{fault}"));
    assert!((root - 0.25).abs() <= 1e-12);
}

#[test]
fn locate_crossing_edge_cases() {
    let mut never = |_: f64| -> Result<f64, Fault> { Err(Fault::new("must not be called")) };
    assert_eq!(
        locate_crossing(&mut never, 0.0, 1.0, 1.0, 0.0, 1e-12),
        Ok(1.0)
    );
    assert!(locate_crossing(&mut never, 0.0, 1.0, 1.0, 2.0, 1e-12).is_err());
    assert!(locate_crossing(&mut never, 1.0, 1.0, 0.0, -2.0, 1e-12).is_err());
    let fault = locate_crossing(&mut never, 0.0, 1.0, 1.0, -1.0, 1e-12);
    assert_eq!(
        fault.map_err(|fault| fault.message),
        Err("must not be called".to_string())
    );
    let mut nan = |_: f64| -> Result<f64, Fault> { Ok(f64::NAN) };
    assert!(locate_crossing(&mut nan, 0.0, 1.0, 1.0, -1.0, 1e-12).is_err());
}

#[test]
fn directions() {
    assert!(Direction::Rising.crosses(-1.0, 1.0));
    assert!(Direction::Rising.crosses(-1.0, 0.0));
    assert!(!Direction::Rising.crosses(1.0, -1.0));
    assert!(!Direction::Rising.crosses(0.0, 1.0));
    assert!(Direction::Falling.crosses(1.0, -1.0));
    assert!(!Direction::Falling.crosses(-1.0, 1.0));
    assert!(Direction::Either.crosses(1.0, -1.0) && Direction::Either.crosses(-1.0, 1.0));
    assert!(!Direction::Either.crosses(1.0, 2.0));
}

#[test]
fn a_fault_mid_step_propagates_and_leaves_the_state() {
    for method in [
        Method::Rk4 { dt: 0.1 },
        dopri(1e-6, 1e-9),
        radau(1e-6, 1e-9),
    ] {
        let mut system = FaultyAfter {
            fail_after: 0.55,
            calls: 0,
        };
        let mut integrator = Integrator::new(method, 2);
        let (mut t, mut x) = (0.0, vec![1.0, 0.0]);
        let fault = loop {
            let (t_before, x_before) = (t, x.clone());
            match integrator.step(&mut system, &mut t, &mut x, 1.0) {
                Ok(_) => continue,
                Err(fault) => {
                    assert_eq!((t, &x), (t_before, &x_before), "{}", method.name());
                    break fault;
                }
            }
        };
        assert_eq!(fault.message, "sqrt of a negative number");
        let time = fault.time.unwrap_or(f64::NAN);
        assert!(
            time > 0.55 && time <= 1.0,
            "{}: fault time {time}",
            method.name()
        );
        assert!(t <= 0.55);
    }
}

#[test]
fn non_finite_states_are_reported() {
    assert_eq!(check_finite(&[0.0, 1.0, -2.5]), Ok(()));
    assert_eq!(check_finite(&[0.0, f64::NAN, f64::INFINITY]), Err(1));
    assert_eq!(check_finite(&[f64::NEG_INFINITY]), Err(0));
    assert_eq!(check_finite(&[]), Ok(()));

    let mut integrator = Integrator::new(Method::Rk4 { dt: 0.1 }, 2);
    let (mut t, mut x) = (0.0, vec![0.0, 0.0]);
    let fault = loop {
        if let Err(fault) = integrator.step(&mut TurnsNan, &mut t, &mut x, 1.0) {
            break fault;
        }
    };
    assert_eq!(fault.state_index, Some(1));
    assert!(t <= 0.25 + 1e-12 && x.iter().all(|v| v.is_finite()));

    let mut integrator = Integrator::new(dopri(1e-6, 1e-9), 2);
    let (mut t, mut x) = (0.0, vec![0.0, 0.0]);
    let fault = loop {
        if let Err(fault) = integrator.step(&mut TurnsNan, &mut t, &mut x, 1.0) {
            break fault;
        }
    };
    assert!(fault.message.contains("NaN"), "{fault}");
    assert!(t <= 0.25 + 1e-12 && x.iter().all(|v| v.is_finite()));
}

#[test]
fn bad_settings_and_calls_are_faults_not_panics() {
    let mut integrator = Integrator::new(Method::Rk4 { dt: 0.0 }, 2);
    let (mut t, mut x) = (0.0, vec![1.0, 0.0]);
    assert!(
        integrator
            .step(&mut Oscillator, &mut t, &mut x, 1.0)
            .is_err()
    );
    assert!(
        Method::DormandPrince {
            rtol: 1e-16,
            atol: 1e-9,
            dt_max: None,
            dt0: None
        }
        .validate()
        .is_err()
    );
    assert!(
        Method::Radau {
            rtol: 1e-6,
            atol: f64::NAN,
            dt_max: None,
            dt0: None
        }
        .validate()
        .is_err()
    );
    let mut integrator = Integrator::new(Method::Rk4 { dt: 0.1 }, 3);
    assert!(
        integrator
            .step(&mut Oscillator, &mut t, &mut x, 1.0)
            .is_err()
    );
    let mut integrator = Integrator::new(Method::Rk4 { dt: 0.1 }, 2);
    assert!(
        integrator
            .step(&mut Oscillator, &mut t, &mut x, 0.0)
            .is_err()
    );
    assert!(
        integrator
            .step(&mut Oscillator, &mut t, &mut x, f64::NAN)
            .is_err()
    );
    let fault = Fault::new("boom")
        .with_state_index(3)
        .or_time(2.0)
        .or_time(5.0);
    assert_eq!(fault.to_string(), "boom (state x[3]) at t = 2 s");
}

#[test]
fn dormand_prince_reuses_the_last_stage_and_resets() {
    let mut integrator = Integrator::new(dopri(1e-8, 1e-10), 2);
    let (mut t, mut x) = (0.0, vec![1.0, 0.0]);
    integrator
        .step(&mut Oscillator, &mut t, &mut x, 10.0)
        .unwrap_or_else(|fault| panic!("{fault}"));
    let after_first = integrator.stats().rhs_evaluations;
    // Initial-step heuristic (2) + 6 new stages + the FSAL stage counted in the 7th.
    assert_eq!(after_first, 2 + 6);
    let info = integrator
        .step(&mut Oscillator, &mut t, &mut x, 10.0)
        .unwrap_or_else(|fault| panic!("{fault}"));
    assert_eq!(info.rejected, 0);
    assert_eq!(integrator.stats().rhs_evaluations, after_first + 6, "FSAL");
    // The caller changes the state (an event): the first stage is evaluated afresh.
    x[1] += 0.1;
    integrator
        .step(&mut Oscillator, &mut t, &mut x, 10.0)
        .unwrap_or_else(|fault| panic!("{fault}"));
    assert_eq!(integrator.stats().rhs_evaluations, after_first + 6 + 7);
    // And reset() also forgets the step size: the heuristic runs again.
    integrator.reset();
    integrator
        .step(&mut Oscillator, &mut t, &mut x, 10.0)
        .unwrap_or_else(|fault| panic!("{fault}"));
    assert_eq!(integrator.stats().rhs_evaluations, after_first + 6 + 7 + 8);
}

#[test]
fn adaptive_steps_never_pass_the_limit() {
    for method in [dopri(1e-6, 1e-9), radau(1e-6, 1e-9)] {
        let mut integrator = Integrator::new(method, 2);
        let (mut t, mut x) = (0.0, vec![1.0, 0.0]);
        for j in 1..=20 {
            let limit = f64::from(j) * 0.37;
            while t < limit {
                let info = integrator
                    .step(&mut Oscillator, &mut t, &mut x, limit)
                    .unwrap_or_else(|fault| panic!("{fault}"));
                assert!(info.t <= limit);
                assert_eq!(info.reached_limit, info.t == limit);
            }
            assert_eq!(t, limit);
        }
        assert!(
            (x[0] - (20.0f64 * 0.37).cos()).abs() < 1e-4,
            "{}",
            method.name()
        );
    }
}

#[test]
fn tableau_consistency() {
    // Dormand–Prince: the weights sum to 1, the error weights to 0.
    use super::dopri::tests_support::{B, C, D, E, ROWS};
    let b_sum: f64 = B.iter().sum();
    let e_sum: f64 = E.iter().sum();
    let d_sum: f64 = D.iter().sum();
    assert!((b_sum - 1.0).abs() < 1e-15 && e_sum.abs() < 1e-15 && d_sum.abs() < 1e-12);
    for (row, c) in ROWS.iter().zip(C) {
        let sum: f64 = row.iter().sum();
        assert!((sum - c).abs() < 1e-14, "row sum {sum} vs c {c}");
    }
    // Radau IIA: rows sum to c, the weights (last row) integrate t² exactly, γ is an
    // eigenvalue of A⁻¹, and the error weights annihilate polynomials of degree ≤ 3.
    let (c, a, d, gamma) = super::radau::tests_support::coefficients();
    for i in 0..3 {
        assert!((a[i].iter().sum::<f64>() - c[i]).abs() < 1e-15);
    }
    let integral_t2: f64 = (0..3).map(|j| a[2][j] * c[j] * c[j]).sum();
    assert!((integral_t2 - 1.0 / 3.0).abs() < 1e-15);
    let matrix = nalgebra::Matrix3::from_fn(|i, j| a[i][j]);
    let shifted = matrix - nalgebra::Matrix3::identity() / gamma;
    assert!(shifted.determinant().abs() < 1e-14);
    for power in 1..=3 {
        let mut sum: f64 = (0..3).map(|i| d[i] * c[i].powi(power)).sum();
        if power == 1 {
            sum += 1.0;
        }
        assert!(sum.abs() < 1e-13, "degree {power}: {sum}");
    }
}
