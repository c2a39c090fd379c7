//! Radau IIA of order 5 (three stages), the implicit collocation method for stiff systems,
//! after Hairer & Wanner, *Solving Ordinary Differential Equations II* (2nd ed., 1996),
//! §IV.8: simplified Newton iteration with a finite-difference Jacobian, their convergence
//! and step-size control (with Gustafsson's predictive controller), the embedded error
//! estimate of order 3 filtered through (I - h γ₀ J)⁻¹, and the collocation polynomial as
//! dense output and as the Newton starting guess of the next step.
//!
//! One difference from their code: the stage system (I - h A ⊗ J) ΔZ = R is solved as one
//! real 3n × 3n system instead of being transformed into one real and one complex n × n
//! system. That costs more per factorization (fine for the small systems this method is
//! for) and keeps the code free of the transformation matrices.

use nalgebra::{DMatrix, DVector, Dyn, LU};

use super::adaptive::{self, Scratch, Settings, StartPoint};
use super::{OdeSystem, Stats, StepInfo, check_finite, evaluate};
use crate::solve::Fault;

/// The most Newton iterations per attempt.
const MAX_NEWTON: u32 = 7;
/// Safety factor of the step-size controller.
const SAFETY: f64 = 0.9;
/// The new step is within [1/5, 8] times the old one.
const QUOTIENT_MIN: f64 = 1.0 / 8.0;
const QUOTIENT_MAX: f64 = 5.0;
/// Keep the Jacobian for the next step when Newton contracted at least this well.
const JACOBIAN_REUSE_RATE: f64 = 0.001;
/// Keep the step size (and so the LU) when the controller's proposal is within this band.
const KEEP_STEP_BAND: (f64, f64) = (1.0, 1.2);
/// Attempts in a row with a singular Newton matrix before giving up.
const MAX_SINGULAR: u32 = 5;

/// The Radau IIA (s = 3) coefficients, computed once from √6.
#[derive(Clone, Debug)]
struct Tableau {
    c: [f64; 3],
    a: [[f64; 3]; 3],
    /// Error-estimate weights: err = (γ/h I - J)⁻¹ (f(x₀) + Σ dᵢ zᵢ / h).
    d: [f64; 3],
    /// The real eigenvalue of A⁻¹.
    gamma: f64,
    /// 1 / (cᵢ Πⱼ≠ᵢ (cᵢ - cⱼ)), for the Lagrange basis of the collocation polynomial.
    lagrange_weight: [f64; 3],
}

impl Tableau {
    fn new() -> Self {
        let s6 = 6.0f64.sqrt();
        let c = [(4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0];
        let a = [
            [
                (88.0 - 7.0 * s6) / 360.0,
                (296.0 - 169.0 * s6) / 1800.0,
                (-2.0 + 3.0 * s6) / 225.0,
            ],
            [
                (296.0 + 169.0 * s6) / 1800.0,
                (88.0 + 7.0 * s6) / 360.0,
                (-2.0 - 3.0 * s6) / 225.0,
            ],
            [(16.0 - s6) / 36.0, (16.0 + s6) / 36.0, 1.0 / 9.0],
        ];
        let d = [
            -(13.0 + 7.0 * s6) / 3.0,
            (-13.0 + 7.0 * s6) / 3.0,
            -1.0 / 3.0,
        ];
        // The real eigenvalue of A is (6 + 81^(1/3) - 9^(1/3)) / 30.
        let gamma = 30.0 / (6.0 + 81.0f64.cbrt() - 9.0f64.cbrt());
        let lagrange_weight = std::array::from_fn(|i| {
            let mut product = c[i];
            for j in 0..3 {
                if j != i {
                    product *= c[i] - c[j];
                }
            }
            1.0 / product
        });
        Tableau {
            c,
            a,
            d,
            gamma,
            lagrange_weight,
        }
    }

    /// ℓᵢ(θ) for the nodes c₁, c₂, c₃ = 1 (with the node 0, where the increment is 0).
    fn lagrange(&self, theta: f64) -> [f64; 3] {
        std::array::from_fn(|i| {
            let mut product = theta * self.lagrange_weight[i];
            for j in 0..3 {
                if j != i {
                    product *= theta - self.c[j];
                }
            }
            product
        })
    }
}

/// How a Newton iteration ended.
enum Newton {
    Converged {
        iterations: u32,
    },
    /// Diverged, too slow, or singular: retry with the step multiplied by `factor`.
    Failed {
        factor: f64,
        singular: bool,
    },
}

/// The state of a Radau IIA integrator.
#[derive(Debug)]
pub(super) struct RadauStepper {
    /// The user's settings with the tolerances converted for the order-3 error estimate
    /// (rtol' = 0.1·rtol^(2/3), atol' = atol·rtol'/rtol, as Hairer & Wanner's code does).
    settings: Settings,
    tableau: Tableau,
    dimension: usize,
    x_start: Vec<f64>,
    x_end: Vec<f64>,
    f_start: Vec<f64>,
    /// Stage increments zᵢ = Yᵢ - x₀, stage-major (3n).
    z: Vec<f64>,
    /// The increments of the last accepted step (dense output, next starting guess).
    z_accepted: Vec<f64>,
    /// f at the stages (3n).
    f_stage: Vec<f64>,
    stage: Vec<f64>,
    work: Vec<f64>,
    /// atol' + rtol'·|x₀|, for the Newton increment norm.
    scale: Vec<f64>,
    newton_rhs: DVector<f64>,
    error_rhs: DVector<f64>,
    jacobian: DMatrix<f64>,
    /// Whether `jacobian` was evaluated at the current step's start.
    jacobian_current: bool,
    /// Whether `jacobian` holds a Jacobian at all (since the last reset).
    jacobian_valid: bool,
    newton_lu: Option<LU<f64, Dyn, Dyn>>,
    error_lu: Option<LU<f64, Dyn, Dyn>>,
    /// The step size the LUs were factorized for (NaN: none usable).
    lu_h: f64,
    /// The last Newton contraction rate and the convergence factor θ/(1 - θ).
    theta: f64,
    convergence: f64,
    /// Whether the next step may keep the Jacobian (Newton converged fast).
    reuse_jacobian: bool,
    h_next: Option<f64>,
    /// The last accepted step size and error (Gustafsson's controller).
    h_accepted: f64,
    error_accepted: f64,
    /// No step accepted since the start or the last reset/discontinuity.
    first: bool,
    /// The last accepted step `(t_start, t_end, h)`, if any.
    last: Option<(f64, f64, f64)>,
}

impl RadauStepper {
    pub(super) fn new(user: Settings, dimension: usize) -> Self {
        let rtol = 0.1 * user.rtol.powf(2.0 / 3.0);
        let settings = Settings {
            rtol,
            atol: user.atol * rtol / user.rtol,
            ..user
        };
        let buffer = |length: usize| vec![0.0; length];
        RadauStepper {
            settings,
            tableau: Tableau::new(),
            dimension,
            x_start: buffer(dimension),
            x_end: buffer(dimension),
            f_start: buffer(dimension),
            z: buffer(3 * dimension),
            z_accepted: buffer(3 * dimension),
            f_stage: buffer(3 * dimension),
            stage: buffer(dimension),
            work: buffer(dimension),
            scale: buffer(dimension),
            newton_rhs: DVector::zeros(3 * dimension),
            error_rhs: DVector::zeros(dimension),
            jacobian: DMatrix::zeros(dimension, dimension),
            jacobian_current: false,
            jacobian_valid: false,
            newton_lu: None,
            error_lu: None,
            lu_h: f64::NAN,
            theta: JACOBIAN_REUSE_RATE,
            convergence: 1.0,
            reuse_jacobian: false,
            h_next: None,
            h_accepted: 0.0,
            error_accepted: 1.0,
            first: true,
            last: None,
        }
    }

    pub(super) fn reset(&mut self) {
        self.jacobian_valid = false;
        self.jacobian_current = false;
        self.lu_h = f64::NAN;
        self.reuse_jacobian = false;
        self.h_next = None;
        self.first = true;
        self.convergence = 1.0;
        self.theta = JACOBIAN_REUSE_RATE;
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
        if self.dimension == 0 {
            // Nothing to integrate (and nalgebra's solvers do not take 0 × 0 systems).
            *t = t_limit;
            self.last = Some((t_start, t_limit, t_limit - t_start));
            stats.accepted_steps += 1;
            return Ok(StepInfo {
                t_prev: t_start,
                t: t_limit,
                h: t_limit - t_start,
                rejected: 0,
                error_norm: 0.0,
                reached_limit: true,
            });
        }
        let continuing = !self.first
            && self.last.map(|(_, t_end, _)| t_end) == Some(t_start)
            && *x == self.x_end[..];
        // The previous step's polynomial, for the starting guess: (h_previous) if usable.
        let previous_h = match self.last {
            Some((_, _, h)) if continuing => Some(h),
            _ => None,
        };
        if !continuing {
            // A discontinuity: start afresh but keep the step size the controller had.
            self.first = true;
            self.reuse_jacobian = false;
        }
        self.last = None;
        self.x_start.copy_from_slice(x);
        evaluate(system, t_start, &self.x_start, &mut self.f_start, stats)?;
        let Settings { rtol, atol, .. } = self.settings;
        for (scale, x) in self.scale.iter_mut().zip(&self.x_start) {
            *scale = atol + rtol * x.abs();
        }
        self.jacobian_current = false;
        if !(self.reuse_jacobian && self.jacobian_valid) {
            self.compute_jacobian(system, t_start, stats)?;
        }
        let mut h = match (self.h_next, self.settings.dt0) {
            (Some(h), _) | (None, Some(h)) => h,
            (None, None) => adaptive::initial_step(
                system,
                &StartPoint {
                    t: t_start,
                    x: &self.x_start,
                    f: &self.f_start,
                },
                &self.settings,
                3,
                (t_limit - t_start).min(self.settings.dt_max),
                Scratch {
                    state: &mut self.stage,
                    derivative: &mut self.work,
                },
                stats,
            )?,
        };
        h = h.min(self.settings.dt_max);
        let mut rejected = 0u32;
        let mut singular = 0u32;
        let mut non_finite = false;
        loop {
            if adaptive::step_too_small(h, t_start) {
                return Err(adaptive::step_size_fault("radau5", h, t_start, non_finite));
            }
            let (h_try, t_end, reached_limit) = adaptive::fit_to_limit(h, t_start, t_limit);
            if self.lu_h != h_try && !self.factorize(h_try, stats) {
                singular += 1;
                if singular > MAX_SINGULAR {
                    return Err(Fault::new(
                        "radau5: the Newton matrix I - hA⊗J stays singular as the step shrinks",
                    )
                    .or_time(t_start));
                }
                rejected += 1;
                stats.rejected_steps += 1;
                h = 0.5 * h_try;
                continue;
            }
            self.starting_guess(h_try, previous_h);
            let iterations = match self.newton(system, t_start, h_try, t_end, stats)? {
                Newton::Converged { iterations } => iterations,
                Newton::Failed {
                    factor,
                    singular: was_singular,
                } => {
                    if was_singular {
                        singular += 1;
                    }
                    if !self.convergence.is_finite() {
                        non_finite = true;
                        self.convergence = 1.0;
                    }
                    rejected += 1;
                    stats.rejected_steps += 1;
                    h = h_try * factor;
                    if !self.jacobian_current {
                        self.compute_jacobian(system, t_start, stats)?;
                    }
                    continue;
                }
            };
            let n = self.dimension;
            for ((end, start), z3) in self
                .x_end
                .iter_mut()
                .zip(&self.x_start)
                .zip(&self.z[2 * n..])
            {
                *end = start + z3;
            }
            let error = self.error_estimate(system, t_start, h_try, rejected > 0, stats)?;
            let finite = error.is_finite() && check_finite(&self.x_end).is_ok();
            if !finite {
                non_finite = true;
                rejected += 1;
                stats.rejected_steps += 1;
                h = 0.5 * h_try;
                if !self.jacobian_current {
                    self.compute_jacobian(system, t_start, stats)?;
                }
                continue;
            }
            let fac = SAFETY.min(
                SAFETY * f64::from(1 + 2 * MAX_NEWTON) / f64::from(iterations + 2 * MAX_NEWTON),
            );
            let mut quotient = (error.powf(0.25) / fac).clamp(QUOTIENT_MIN, QUOTIENT_MAX);
            if error < 1.0 {
                if !self.first {
                    // Gustafsson's predictive controller (HW II §IV.8).
                    let predictive = (self.h_accepted / h_try)
                        * (error * error / self.error_accepted).powf(0.25)
                        / SAFETY;
                    quotient = quotient.max(predictive.clamp(QUOTIENT_MIN, QUOTIENT_MAX));
                }
                self.h_accepted = h_try;
                self.error_accepted = error.max(1e-2);
                let mut h_new = h_try / quotient;
                if rejected > 0 {
                    h_new = h_new.min(h_try);
                } else if reached_limit {
                    h_new = h_new.max(h);
                }
                h_new = h_new.min(self.settings.dt_max);
                self.reuse_jacobian = self.theta <= JACOBIAN_REUSE_RATE;
                let ratio = h_new / h_try;
                if self.reuse_jacobian && ratio >= KEEP_STEP_BAND.0 && ratio <= KEEP_STEP_BAND.1 {
                    // Keeping h keeps the factorization too.
                    h_new = h_try;
                }
                self.h_next = Some(h_new);
                self.first = false;
                self.z_accepted.copy_from_slice(&self.z);
                x.copy_from_slice(&self.x_end);
                *t = t_end;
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
            h = if self.first {
                0.1 * h_try
            } else {
                h_try / quotient
            };
            if !self.jacobian_current {
                self.compute_jacobian(system, t_start, stats)?;
            }
        }
    }

    /// J ≈ ∂f/∂x at (t, x_start) by forward differences, δⱼ = √(ε·max(1e-5, |xⱼ|)).
    fn compute_jacobian(
        &mut self,
        system: &mut dyn OdeSystem,
        t: f64,
        stats: &mut Stats,
    ) -> Result<(), Fault> {
        self.stage.copy_from_slice(&self.x_start);
        for column in 0..self.dimension {
            let x_j = self.x_start[column];
            // The difference actually represented, so that the quotient is exact in δ.
            let delta = (x_j + (f64::EPSILON * x_j.abs().max(1e-5)).sqrt()) - x_j;
            self.stage[column] = x_j + delta;
            evaluate(system, t, &self.stage, &mut self.work, stats)?;
            self.stage[column] = x_j;
            for (row, (perturbed, base)) in self.work.iter().zip(&self.f_start).enumerate() {
                self.jacobian[(row, column)] = (perturbed - base) / delta;
            }
        }
        stats.jacobian_evaluations += 1;
        self.jacobian_current = true;
        self.jacobian_valid = true;
        self.lu_h = f64::NAN;
        Ok(())
    }

    /// Factorize I - h A⊗J (the Newton matrix) and γ/h I - J (the error filter). False if
    /// either is singular.
    fn factorize(&mut self, h: f64, stats: &mut Stats) -> bool {
        let n = self.dimension;
        let a = self.tableau.a;
        let jacobian = &self.jacobian;
        let newton = DMatrix::from_fn(3 * n, 3 * n, |row, column| {
            let identity = if row == column { 1.0 } else { 0.0 };
            identity - h * a[row / n][column / n] * jacobian[(row % n, column % n)]
        });
        let shift = self.tableau.gamma / h;
        let filter = DMatrix::from_fn(n, n, |row, column| {
            let diagonal = if row == column { shift } else { 0.0 };
            diagonal - jacobian[(row, column)]
        });
        let newton_lu = LU::new(newton);
        let error_lu = LU::new(filter);
        stats.lu_decompositions += 2;
        let usable = newton_lu.is_invertible() && error_lu.is_invertible();
        self.newton_lu = Some(newton_lu);
        self.error_lu = Some(error_lu);
        self.lu_h = if usable { h } else { f64::NAN };
        usable
    }

    /// Newton's starting values: the previous step's collocation polynomial extrapolated to
    /// the new stage times, or zero after a start or a discontinuity.
    fn starting_guess(&mut self, h: f64, previous_h: Option<f64>) {
        let n = self.dimension;
        let Some(h_old) = previous_h else {
            self.z.fill(0.0);
            return;
        };
        for stage in 0..3 {
            let weights = self
                .tableau
                .lagrange(1.0 + self.tableau.c[stage] * h / h_old);
            for index in 0..n {
                let mut value = -self.z_accepted[2 * n + index];
                for (node, weight) in weights.iter().enumerate() {
                    value += weight * self.z_accepted[node * n + index];
                }
                self.z[stage * n + index] = value;
            }
        }
    }

    /// Simplified Newton on Z - h (A⊗I) F(Z) = 0, with the convergence tests of Hairer &
    /// Wanner (HW II §IV.8): stop when θ/(1-θ)·‖ΔZ‖ ≤ κ, give up when θ ≥ 0.99 or when the
    /// predicted error after the remaining iterations is too large.
    fn newton(
        &mut self,
        system: &mut dyn OdeSystem,
        t_start: f64,
        h: f64,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<Newton, Fault> {
        let n = self.dimension;
        let rtol = self.settings.rtol;
        let tolerance = (10.0 * f64::EPSILON / rtol).max(0.03f64.min(rtol.sqrt()));
        let Some(lu) = &self.newton_lu else {
            return Ok(Newton::Failed {
                factor: 0.5,
                singular: true,
            });
        };
        self.convergence = self.convergence.max(f64::EPSILON).powf(0.8);
        self.theta = JACOBIAN_REUSE_RATE;
        let mut norm_old = 0.0;
        let mut rate_old = 0.0;
        let mut iterations = 0;
        loop {
            if iterations >= MAX_NEWTON {
                return Ok(Newton::Failed {
                    factor: 0.5,
                    singular: false,
                });
            }
            for stage in 0..3 {
                let range = stage * n..(stage + 1) * n;
                for ((value, start), z) in self
                    .stage
                    .iter_mut()
                    .zip(&self.x_start)
                    .zip(&self.z[range.clone()])
                {
                    *value = start + z;
                }
                let time = if stage == 2 {
                    t_end
                } else {
                    t_start + self.tableau.c[stage] * h
                };
                evaluate(system, time, &self.stage, &mut self.f_stage[range], stats)?;
            }
            for (stage, row) in self.tableau.a.iter().enumerate() {
                for index in 0..n {
                    let combination = row[0] * self.f_stage[index]
                        + row[1] * self.f_stage[n + index]
                        + row[2] * self.f_stage[2 * n + index];
                    self.newton_rhs[stage * n + index] =
                        h * combination - self.z[stage * n + index];
                }
            }
            if !lu.solve_mut(&mut self.newton_rhs) {
                return Ok(Newton::Failed {
                    factor: 0.5,
                    singular: true,
                });
            }
            stats.newton_iterations += 1;
            iterations += 1;
            let mut sum = 0.0;
            for (position, delta) in self.newton_rhs.iter().enumerate() {
                let scaled = delta / self.scale[position % n];
                sum += scaled * scaled;
            }
            let norm = (sum / (3 * n).max(1) as f64).sqrt();
            if !norm.is_finite() {
                self.convergence = f64::NAN;
                return Ok(Newton::Failed {
                    factor: 0.5,
                    singular: false,
                });
            }
            if iterations > 1 && iterations < MAX_NEWTON {
                let rate = norm / norm_old;
                self.theta = if iterations == 2 {
                    rate
                } else {
                    (rate * rate_old).sqrt()
                };
                rate_old = rate;
                if self.theta < 0.99 {
                    self.convergence = self.theta / (1.0 - self.theta);
                    let remaining = (MAX_NEWTON - 1 - iterations) as i32;
                    let predicted =
                        self.convergence * norm * self.theta.powi(remaining) / tolerance;
                    if predicted >= 1.0 {
                        let q = predicted.clamp(1e-4, 20.0);
                        let factor =
                            0.8 * q.powf(-1.0 / f64::from(4 + MAX_NEWTON - 1 - iterations));
                        return Ok(Newton::Failed {
                            factor,
                            singular: false,
                        });
                    }
                } else {
                    return Ok(Newton::Failed {
                        factor: 0.5,
                        singular: false,
                    });
                }
            }
            norm_old = norm.max(f64::EPSILON);
            for (z, delta) in self.z.iter_mut().zip(self.newton_rhs.iter()) {
                *z += delta;
            }
            if self.convergence * norm <= tolerance {
                return Ok(Newton::Converged { iterations });
            }
        }
    }

    /// The scaled norm of the embedded error estimate (HW II §IV.8): with
    /// e = (γ/h I - J)⁻¹ (f(x₀) + Σ dᵢ zᵢ / h); when that is ≥ 1 on a first or retried
    /// step, once more with f(x₀ + e) in place of f(x₀), which damps the stiff components.
    fn error_estimate(
        &mut self,
        system: &mut dyn OdeSystem,
        t_start: f64,
        h: f64,
        retried: bool,
        stats: &mut Stats,
    ) -> Result<f64, Fault> {
        let n = self.dimension;
        let Some(lu) = &self.error_lu else {
            return Ok(f64::INFINITY);
        };
        let [d1, d2, d3] = self.tableau.d;
        for index in 0..n {
            self.work[index] =
                (d1 * self.z[index] + d2 * self.z[n + index] + d3 * self.z[2 * n + index]) / h;
            self.error_rhs[index] = self.work[index] + self.f_start[index];
        }
        if !lu.solve_mut(&mut self.error_rhs) {
            return Ok(f64::INFINITY);
        }
        let Settings { rtol, atol, .. } = self.settings;
        let mut error = adaptive::error_norm(
            self.error_rhs.as_slice(),
            &self.x_start,
            &self.x_end,
            rtol,
            atol,
        );
        if error >= 1.0 && (self.first || retried) {
            for ((value, start), e) in self
                .stage
                .iter_mut()
                .zip(&self.x_start)
                .zip(self.error_rhs.iter())
            {
                *value = start + e;
            }
            evaluate(
                system,
                t_start,
                &self.stage,
                self.error_rhs.as_mut_slice(),
                stats,
            )?;
            for (value, f2) in self.error_rhs.iter_mut().zip(&self.work) {
                *value += f2;
            }
            if !lu.solve_mut(&mut self.error_rhs) {
                return Ok(f64::INFINITY);
            }
            error = adaptive::error_norm(
                self.error_rhs.as_slice(),
                &self.x_start,
                &self.x_end,
                rtol,
                atol,
            );
        }
        Ok(error.max(1e-10))
    }

    pub(super) fn interpolate(&self, t: f64, out: &mut [f64]) {
        let Some((t_start, t_end, h)) = self.last else {
            for (value, start) in out.iter_mut().zip(&self.x_start) {
                *value = *start;
            }
            return;
        };
        if t == t_end {
            out.copy_from_slice(&self.x_end);
            return;
        }
        let n = self.dimension;
        let weights = self.tableau.lagrange((t - t_start) / h);
        for (index, value) in out.iter_mut().enumerate() {
            *value = self.x_start[index]
                + weights[0] * self.z_accepted[index]
                + weights[1] * self.z_accepted[n + index]
                + weights[2] * self.z_accepted[2 * n + index];
        }
    }

    pub(super) fn dense_interval(&self) -> Option<(f64, f64)> {
        self.last.map(|(t_start, t_end, _)| (t_start, t_end))
    }
}

/// The coefficients, for the consistency test.
#[cfg(test)]
pub(super) mod tests_support {
    /// `(c, A, d, γ)`.
    pub(in crate::solve) fn coefficients() -> ([f64; 3], [[f64; 3]; 3], [f64; 3], f64) {
        let tableau = super::Tableau::new();
        (tableau.c, tableau.a, tableau.d, tableau.gamma)
    }
}
