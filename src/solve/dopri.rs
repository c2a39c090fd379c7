//! Dormand–Prince 5(4): the explicit embedded Runge–Kutta pair of J. R. Dormand and
//! P. J. Prince, "A family of embedded Runge–Kutta formulae", J. Comp. Appl. Math. 6 (1980),
//! with the continuous extension and step-size control described by Hairer, Nørsett & Wanner,
//! *Solving Ordinary Differential Equations I* (2nd ed., 1993), §II.4–II.6.
//!
//! Seven stages, the last evaluated at the new solution so that it is the next step's
//! first (FSAL); the fifth-order solution is propagated (local extrapolation); the error is
//! the difference from the embedded fourth-order solution.

use super::adaptive::{self, Scratch, Settings, StartPoint};
use super::{OdeSystem, Stats, StepInfo, check_finite, evaluate};
use crate::solve::Fault;

// The Butcher tableau (Dormand & Prince 1980; HNW I §II.5).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// The fifth-order weights, which are also the seventh stage's row (FSAL); b2 = b7 = 0.
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// The fifth- minus the fourth-order weights (b̂ = 5179/57600, 0, 7571/16695, 393/640,
// -92097/339200, 187/2100, 1/40).
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// The continuous extension of order 4, in the form given in HNW I §II.6: with
// θ ∈ [0, 1], x(t₀ + θh) = x₀ + θ(Δ + (1-θ)(r₃ + θ(r₄ + (1-θ) r₅))), where Δ = x₁ - x₀,
// r₃ = h k₁ - Δ, r₄ = Δ - h k₇ - r₃ and r₅ = h Σ dᵢ kᵢ.
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Step-size control (HNW I §II.4) in its stabilized, proportional-integral form with
/// β = 0.04 as in Hairer's DOPRI5: safety factor 0.9, the new step within [0.2, 10] times
/// the old, h_new = h / clamp(err^α / err_old^β / 0.9), α = 1/5 - 0.75 β.
const SAFETY: f64 = 0.9;
const SHRINK_LIMIT: f64 = 0.2;
const GROW_LIMIT: f64 = 10.0;
const BETA: f64 = 0.04;
const ALPHA: f64 = 0.2 - 0.75 * BETA;

/// The state of a Dormand–Prince integrator.
#[derive(Debug)]
pub(super) struct DopriStepper {
    settings: Settings,
    x_start: Vec<f64>,
    x_end: Vec<f64>,
    /// The stage derivatives k1..k7 of the last step.
    k: [Vec<f64>; 7],
    stage: Vec<f64>,
    /// Whether `k[6]` is f(t_end, x_end) of the last accepted step.
    fsal_valid: bool,
    /// The controller's proposal for the next step.
    h_next: Option<f64>,
    /// The previous accepted error norm (for the PI controller).
    error_old: f64,
    /// The last accepted step `(t_start, t_end, h)`, if any.
    last: Option<(f64, f64, f64)>,
}

impl DopriStepper {
    pub(super) fn new(settings: Settings, dimension: usize) -> Self {
        let buffer = || vec![0.0; dimension];
        DopriStepper {
            settings,
            x_start: buffer(),
            x_end: buffer(),
            k: std::array::from_fn(|_| buffer()),
            stage: buffer(),
            fsal_valid: false,
            h_next: None,
            error_old: 1e-4,
            last: None,
        }
    }

    pub(super) fn reset(&mut self) {
        self.fsal_valid = false;
        self.h_next = None;
        self.error_old = 1e-4;
    }

    pub(super) fn step(
        &mut self,
        system: &mut dyn OdeSystem,
        t: &mut f64,
        x: &mut [f64],
        t_limit: f64,
        stats: &mut Stats,
    ) -> Result<StepInfo, Fault> {
        let t_start = *t;
        let continuing = self.fsal_valid
            && self.last.map(|(_, t_end, _)| t_end) == Some(t_start)
            && *x == self.x_end[..];
        self.fsal_valid = false;
        self.last = None;
        self.x_start.copy_from_slice(x);
        if continuing {
            self.k.swap(0, 6);
        } else {
            evaluate(system, t_start, &self.x_start, &mut self.k[0], stats)?;
        }
        let mut h = match (self.h_next, self.settings.dt0) {
            (Some(h), _) | (None, Some(h)) => h,
            (None, None) => {
                let [k1, k2, ..] = &mut self.k;
                adaptive::initial_step(
                    system,
                    &StartPoint {
                        t: t_start,
                        x: &self.x_start,
                        f: k1,
                    },
                    &self.settings,
                    4,
                    (t_limit - t_start).min(self.settings.dt_max),
                    Scratch {
                        state: &mut self.stage,
                        derivative: k2,
                    },
                    stats,
                )?
            }
        };
        h = h.min(self.settings.dt_max);
        let mut rejected = 0u32;
        let mut non_finite = false;
        loop {
            if adaptive::step_too_small(h, t_start) {
                return Err(adaptive::step_size_fault("dopri5", h, t_start, non_finite));
            }
            let (h_try, t_end, reached_limit) = adaptive::fit_to_limit(h, t_start, t_limit);
            self.stages(system, t_start, h_try, t_end, stats)?;
            let error = self.error_norm(h_try);
            let finite = error.is_finite() && check_finite(&self.x_end).is_ok();
            if finite && error <= 1.0 {
                let fac = error.powf(ALPHA) / self.error_old.powf(BETA);
                let quotient = (fac / SAFETY).clamp(1.0 / GROW_LIMIT, 1.0 / SHRINK_LIMIT);
                let mut h_new = h_try / quotient;
                self.error_old = error.max(1e-4);
                if rejected > 0 {
                    h_new = h_new.min(h_try);
                } else if reached_limit {
                    // A step shortened to meet the limit says nothing against the longer
                    // step the controller had proposed.
                    h_new = h_new.max(h);
                }
                self.h_next = Some(h_new.min(self.settings.dt_max));
                x.copy_from_slice(&self.x_end);
                *t = t_end;
                self.fsal_valid = true;
                self.last = Some((t_start, t_end, h_try));
                stats.accepted_steps += 1;
                return Ok(StepInfo {
                    t_prev: t_start,
                    t: t_end,
                    h: h_try,
                    rejected,
                    error_norm: error,
                    reached_limit,
                });
            }
            rejected += 1;
            stats.rejected_steps += 1;
            if finite {
                let fac = error.powf(ALPHA);
                h = h_try / (fac / SAFETY).min(1.0 / SHRINK_LIMIT);
            } else {
                non_finite = true;
                h = SHRINK_LIMIT * h_try;
            }
        }
    }

    /// Stages 2..7 from `k[0]` = f(t_start, x_start); the fifth-order solution goes to
    /// `x_end`, and `k[6]` = f(t_end, x_end).
    fn stages(
        &mut self,
        system: &mut dyn OdeSystem,
        t_start: f64,
        h: f64,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<(), Fault> {
        let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
        let x0 = &self.x_start;
        combine(&mut self.stage, x0, h, &[(A21, &*k1)]);
        evaluate(system, t_start + C2 * h, &self.stage, k2, stats)?;
        combine(&mut self.stage, x0, h, &[(A31, &*k1), (A32, &*k2)]);
        evaluate(system, t_start + C3 * h, &self.stage, k3, stats)?;
        combine(
            &mut self.stage,
            x0,
            h,
            &[(A41, &*k1), (A42, &*k2), (A43, &*k3)],
        );
        evaluate(system, t_start + C4 * h, &self.stage, k4, stats)?;
        let row5 = [(A51, &*k1), (A52, &*k2), (A53, &*k3), (A54, &*k4)];
        combine(&mut self.stage, x0, h, &row5);
        evaluate(system, t_start + C5 * h, &self.stage, k5, stats)?;
        let row6 = [
            (A61, &*k1),
            (A62, &*k2),
            (A63, &*k3),
            (A64, &*k4),
            (A65, &*k5),
        ];
        combine(&mut self.stage, x0, h, &row6);
        evaluate(system, t_end, &self.stage, k6, stats)?;
        let row7 = [(B1, &*k1), (B3, &*k3), (B4, &*k4), (B5, &*k5), (B6, &*k6)];
        combine(&mut self.x_end, x0, h, &row7);
        evaluate(system, t_end, &self.x_end, k7, stats)?;
        Ok(())
    }

    /// The scaled RMS norm of h·Σ eᵢ kᵢ (the local error estimate), using `stage` as scratch.
    fn error_norm(&mut self, h: f64) -> f64 {
        let [k1, _, k3, k4, k5, k6, k7] = &self.k;
        let row = [(E1, k1), (E3, k3), (E4, k4), (E5, k5), (E6, k6), (E7, k7)];
        for (index, value) in self.stage.iter_mut().enumerate() {
            let mut sum = 0.0;
            for (coefficient, k) in &row {
                sum += coefficient * k[index];
            }
            *value = h * sum;
        }
        adaptive::error_norm(
            &self.stage,
            &self.x_start,
            &self.x_end,
            self.settings.rtol,
            self.settings.atol,
        )
    }

    pub(super) fn interpolate(&self, t: f64, out: &mut [f64]) {
        let Some((t_start, h)) =
            super::dense_endpoints(self.last, t, &self.x_start, &self.x_end, out)
        else {
            return;
        };
        let theta = (t - t_start) / h;
        let theta1 = 1.0 - theta;
        let [k1, _, k3, k4, k5, k6, k7] = &self.k;
        for (index, value) in out.iter_mut().enumerate() {
            let start = self.x_start[index];
            let difference = self.x_end[index] - start;
            let r3 = h * k1[index] - difference;
            let r4 = difference - h * k7[index] - r3;
            let r5 = h
                * (D1 * k1[index]
                    + D3 * k3[index]
                    + D4 * k4[index]
                    + D5 * k5[index]
                    + D6 * k6[index]
                    + D7 * k7[index]);
            *value = start + theta * (difference + theta1 * (r3 + theta * (r4 + theta1 * r5)));
        }
    }

    pub(super) fn dense_interval(&self) -> Option<(f64, f64)> {
        self.last.map(|(t_start, t_end, _)| (t_start, t_end))
    }
}

/// `out = base + h·Σ coefficient·k` over the terms, in one pass.
fn combine(out: &mut [f64], base: &[f64], h: f64, terms: &[(f64, &Vec<f64>)]) {
    for (index, (value, start)) in out.iter_mut().zip(base).enumerate() {
        let mut sum = 0.0;
        for (coefficient, k) in terms {
            sum += coefficient * k[index];
        }
        *value = start + h * sum;
    }
}

/// The tableau as arrays, for the consistency test.
#[cfg(test)]
pub(super) mod tests_support {
    use super::*;

    /// The nodes c₁..c₇.
    pub(in crate::solve) const C: [f64; 7] = [0.0, C2, C3, C4, C5, 1.0, 1.0];
    /// The rows of A (row 7 is b).
    pub(in crate::solve) const ROWS: [&[f64]; 7] = [
        &[],
        &[A21],
        &[A31, A32],
        &[A41, A42, A43],
        &[A51, A52, A53, A54],
        &[A61, A62, A63, A64, A65],
        &[B1, 0.0, B3, B4, B5, B6],
    ];
    /// The fifth-order weights.
    pub(in crate::solve) const B: [f64; 7] = [B1, 0.0, B3, B4, B5, B6, 0.0];
    /// The error weights.
    pub(in crate::solve) const E: [f64; 7] = [E1, 0.0, E3, E4, E5, E6, E7];
    /// The dense-output weights.
    pub(in crate::solve) const D: [f64; 7] = [D1, 0.0, D3, D4, D5, D6, D7];
}
