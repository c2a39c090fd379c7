//! Solve: numerical integration of dx/dt = f(t, x), one accepted major step at a time.
//!
//! In: an [`OdeSystem`] (the compiled model's state derivatives behind a trait), a [`Method`]
//! (fixed-step Euler, Heun, classic RK4; adaptive Dormand–Prince 5(4); implicit Radau IIA
//! order 5 for stiff systems), the state and time, and a limit the step must not pass (the
//! next stop, sample or log instant). Out: the state advanced by one accepted step
//! ([`Integrator::step`]), a dense output over that step ([`Integrator::interpolate`]),
//! counters ([`Stats`]) and, on a run-time fault, a [`Fault`] that leaves the caller's time and
//! state at the start of the failed step. [`events`] locates zero crossings inside a step with
//! the dense output.
//!
//! Constraints: this module knows nothing of the model language, of blocks or of units; it
//! does no IO and keeps no global state. An integrator allocates its work buffers once, in
//! [`Integrator::new`]; a step of the fixed-step methods and of Dormand–Prince allocates
//! nothing. (Radau allocates only when it factorizes its Newton matrices, because
//! `nalgebra::LU::new` takes its matrix by value; an LU costs O(n³), the allocation is noise.)
//! It never runs past the caller's limit, so the simulation loop can do its discrete updates
//! between steps.

mod adaptive;
mod discrete;
mod dopri;
pub mod events;
mod fixed;
mod radau;
pub mod run;
#[cfg(test)]
mod tests;

use std::fmt;

pub use events::{Direction, locate_crossing};

/// What an integrator integrates: dx/dt = f(t, x). The compiled model implements it.
pub trait OdeSystem {
    /// The number of continuous states (the length of `x` and `dx`).
    fn dimension(&self) -> usize;

    /// Write f(t, x) into `dx`.
    ///
    /// Called at every integrator stage (a minor step): it must not change discrete state
    /// and must not allocate. A run-time fault (NaN, a domain error such as `sqrt` of a
    /// negative number, a singular matrix) is returned as `Err` so the run stops cleanly.
    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault>;
}

/// A run-time fault that stops integration.
///
/// The integrator fills in `time` (the stage time at which the fault arose) when the system
/// left it empty; the caller adds the block path and the signal from its own tables.
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    /// What went wrong, as a sentence fragment ("state is not finite").
    pub message: String,
    /// The simulation time of the evaluation or step that failed, when known.
    pub time: Option<f64>,
    /// The index of the offending state, when the fault is about one state.
    pub state_index: Option<usize>,
}

impl Fault {
    /// A fault with a message and no context yet.
    pub fn new(message: impl Into<String>) -> Self {
        Fault {
            message: message.into(),
            time: None,
            state_index: None,
        }
    }

    /// The same fault with `time` set, unless it already carries one.
    #[must_use]
    pub fn or_time(mut self, time: f64) -> Self {
        if self.time.is_none() {
            self.time = Some(time);
        }
        self
    }

    /// The same fault with the offending state's index.
    #[must_use]
    pub fn with_state_index(mut self, index: usize) -> Self {
        self.state_index = Some(index);
        self
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, formatter: &mut fmt::Formatter<'_>) -> fmt::Result {
        formatter.write_str(&self.message)?;
        if let Some(index) = self.state_index {
            write!(formatter, " (state x[{index}])")?;
        }
        if let Some(time) = self.time {
            write!(formatter, " at t = {time} s")?;
        }
        Ok(())
    }
}

impl std::error::Error for Fault {}

/// An integration method and its settings. Times are in seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Forward Euler, order 1, one evaluation per step.
    Euler {
        /// The step size.
        dt: f64,
    },
    /// Heun's method (explicit trapezoidal rule), order 2, two evaluations per step.
    Heun {
        /// The step size.
        dt: f64,
    },
    /// The classic Runge–Kutta method, order 4, four evaluations per step.
    Rk4 {
        /// The step size.
        dt: f64,
    },
    /// Dormand–Prince 5(4) with FSAL, error control and dense output (adaptive, explicit).
    DormandPrince {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance (same for every state).
        atol: f64,
        /// Largest step allowed; `None` for no limit but the caller's `t_limit`.
        dt_max: Option<f64>,
        /// First step; `None` to choose it by the Hairer–Wanner heuristic.
        dt0: Option<f64>,
    },
    /// Radau IIA, order 5 (three stages), implicit, for stiff systems: simplified Newton
    /// iteration, finite-difference Jacobian, error control and collocation dense output.
    /// It factorizes a dense 3n × 3n matrix, so it is meant for small systems.
    Radau {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance (same for every state).
        atol: f64,
        /// Largest step allowed; `None` for no limit but the caller's `t_limit`.
        dt_max: Option<f64>,
        /// First step; `None` to choose it by the Hairer–Wanner heuristic.
        dt0: Option<f64>,
    },
}

impl Method {
    /// The method's name as a user writes it in a `solver = ...` setting.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Euler { .. } => "euler",
            Method::Heun { .. } => "heun",
            Method::Rk4 { .. } => "rk4",
            Method::DormandPrince { .. } => "dopri5",
            Method::Radau { .. } => "radau5",
        }
    }

    /// Whether the method chooses its own step size.
    pub fn is_adaptive(&self) -> bool {
        matches!(self, Method::DormandPrince { .. } | Method::Radau { .. })
    }

    /// Check the settings: step sizes positive and finite, tolerances positive (rtol at
    /// least 1e-14, below which round-off defeats any controller).
    pub fn validate(&self) -> Result<(), Fault> {
        let positive = |name: &str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(Fault::new(format!(
                    "{} setting `{name}` must be positive and finite, not {value}",
                    self.name()
                )))
            }
        };
        match *self {
            Method::Euler { dt } | Method::Heun { dt } | Method::Rk4 { dt } => positive("dt", dt),
            Method::DormandPrince {
                rtol,
                atol,
                dt_max,
                dt0,
            }
            | Method::Radau {
                rtol,
                atol,
                dt_max,
                dt0,
            } => {
                positive("rtol", rtol)?;
                positive("atol", atol)?;
                if rtol < 1e-14 {
                    return Err(Fault::new(format!(
                        "{} setting `rtol` = {rtol} is below 1e-14, which round-off cannot meet",
                        self.name()
                    )));
                }
                if let Some(value) = dt_max {
                    positive("dt_max", value)?;
                }
                if let Some(value) = dt0 {
                    positive("dt0", value)?;
                }
                Ok(())
            }
        }
    }
}

/// What one call of [`Integrator::step`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo {
    /// The time at the start of the step.
    pub t_prev: f64,
    /// The time at the end of the step (also written to the caller's `t`).
    pub t: f64,
    /// The step size used by the method (for fixed-step methods exactly `dt` on a full
    /// step, even where `t - t_prev` differs from it by round-off).
    pub h: f64,
    /// Attempts rejected before this one was accepted (error test or Newton failure).
    pub rejected: u32,
    /// The scaled error norm of the accepted step (at most 1); 0 for fixed-step methods.
    pub error_norm: f64,
    /// Whether the step ended exactly at the caller's `t_limit`.
    pub reached_limit: bool,
}

/// Counters over the life of an integrator (not cleared by [`Integrator::reset`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Steps accepted.
    pub accepted_steps: u64,
    /// Step attempts rejected (error test failures, and Newton failures for Radau).
    pub rejected_steps: u64,
    /// Calls of [`OdeSystem::derivatives`], including those for Jacobians and initial steps.
    pub rhs_evaluations: u64,
    /// Finite-difference Jacobians computed (Radau).
    pub jacobian_evaluations: u64,
    /// LU factorizations (Radau: the 3n × 3n Newton matrix and the n × n error-estimate
    /// matrix count one each).
    pub lu_decompositions: u64,
    /// Simplified-Newton iterations (Radau).
    pub newton_iterations: u64,
}

/// An integrator: a [`Method`] with its work buffers and the history it carries from step to
/// step (FSAL derivative, step-size controller, Jacobian, dense output).
///
/// The caller owns `t` and `x` and passes them to every [`step`](Integrator::step). The
/// integrator notices when they are not what it left at the end of its last step (an event
/// reset the state) and then starts afresh; when the derivatives changed without `t` or `x`
/// changing (a discrete update changed an input), the caller must call
/// [`reset`](Integrator::reset).
#[derive(Debug)]
pub struct Integrator {
    method: Method,
    dimension: usize,
    invalid: Option<Fault>,
    stepper: Stepper,
    stats: Stats,
}

#[derive(Debug)]
enum Stepper {
    Fixed(fixed::FixedStepper),
    Dopri(dopri::DopriStepper),
    Radau(Box<radau::RadauStepper>),
}

impl Integrator {
    /// An integrator for `method` on a system of `dimension` states. All buffers are
    /// allocated here. Invalid settings (see [`Method::validate`]) are reported by the
    /// first [`step`](Integrator::step).
    pub fn new(method: Method, dimension: usize) -> Self {
        let invalid = method.validate().err();
        let stepper = match method {
            Method::Euler { dt } => Stepper::Fixed(fixed::FixedStepper::new(
                fixed::Scheme::Euler,
                dt,
                dimension,
            )),
            Method::Heun { dt } => {
                Stepper::Fixed(fixed::FixedStepper::new(fixed::Scheme::Heun, dt, dimension))
            }
            Method::Rk4 { dt } => {
                Stepper::Fixed(fixed::FixedStepper::new(fixed::Scheme::Rk4, dt, dimension))
            }
            Method::DormandPrince {
                rtol,
                atol,
                dt_max,
                dt0,
            } => Stepper::Dopri(dopri::DopriStepper::new(
                adaptive::Settings::new(rtol, atol, dt_max, dt0),
                dimension,
            )),
            Method::Radau {
                rtol,
                atol,
                dt_max,
                dt0,
            } => Stepper::Radau(Box::new(radau::RadauStepper::new(
                adaptive::Settings::new(rtol, atol, dt_max, dt0),
                dimension,
            ))),
        };
        Integrator {
            method,
            dimension,
            invalid,
            stepper,
            stats: Stats::default(),
        }
    }

    /// The method this integrator was made for.
    pub fn method(&self) -> &Method {
        &self.method
    }

    /// The number of states it integrates.
    pub fn dimension(&self) -> usize {
        self.dimension
    }

    /// Advance `(t, x)` by one accepted step that does not go past `t_limit`.
    ///
    /// `t_limit` is the next instant the caller must stop at (stop time, sample or log
    /// instant, or simply the end of the run); it must be greater than `t`. On success `t`
    /// and `x` hold the end of the step and the dense output covers `[t_prev, t]`. On `Err`
    /// they are left at the start of the step.
    ///
    /// Fixed-step methods step on the grid `t_origin + k·dt`, where `t_origin` is the `t` of
    /// the first call (time is computed from the step count, never accumulated); a step
    /// ends early at `t_limit` when the limit comes before the next grid point, and ends at
    /// `t_limit` itself (bit for bit) when the limit is within 1e-6·dt of a grid point. So a
    /// caller who computes its limits as `t0 + j·period` hits them exactly, and one whose
    /// limits are multiples of `dt` takes exactly `round((t_final - t0)/dt)` steps of size
    /// `dt`. After an off-grid limit the next step only goes to the next grid point.
    pub fn step(
        &mut self,
        system: &mut dyn OdeSystem,
        t: &mut f64,
        x: &mut [f64],
        t_limit: f64,
    ) -> Result<StepInfo, Fault> {
        if let Some(fault) = &self.invalid {
            return Err(fault.clone());
        }
        if x.len() != self.dimension || system.dimension() != self.dimension {
            return Err(Fault::new(format!(
                "integrator made for {} states was given a state of {} and a system of {}",
                self.dimension,
                x.len(),
                system.dimension()
            ))
            .or_time(*t));
        }
        if t_limit.is_nan() || t_limit <= *t || !t.is_finite() {
            return Err(Fault::new(format!(
                "step limit t = {t_limit} s is not after the current time"
            ))
            .or_time(*t));
        }
        let stats = &mut self.stats;
        match &mut self.stepper {
            Stepper::Fixed(stepper) => stepper.step(system, t, x, t_limit, stats),
            Stepper::Dopri(stepper) => stepper.step(system, t, x, t_limit, stats),
            Stepper::Radau(stepper) => stepper.step(system, t, x, t_limit, stats),
        }
    }

    /// The state at time `t` by the dense output of the last accepted step, written to `out`
    /// (length: the dimension).
    ///
    /// Meant for `t` in `[t_prev, t]` of that step; outside it the polynomial extrapolates.
    /// At the step's ends it returns the stored states exactly. The interpolants: Euler
    /// linear, Heun its quadratic continuous extension, RK4 the cubic Hermite interpolant
    /// whose end slope is the stage k4 (Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.6;
    /// exact for polynomial solutions of degree ≤ 3, no extra evaluation), Dormand–Prince its
    /// quartic continuous extension of order 4, Radau its collocation polynomial. Before the
    /// first step it writes zeros, after a failed step the state at that step's start.
    pub fn interpolate(&self, t: f64, out: &mut [f64]) {
        debug_assert_eq!(
            out.len(),
            self.dimension,
            "interpolate: wrong output length"
        );
        match &self.stepper {
            Stepper::Fixed(stepper) => stepper.interpolate(t, out),
            Stepper::Dopri(stepper) => stepper.interpolate(t, out),
            Stepper::Radau(stepper) => stepper.interpolate(t, out),
        }
    }

    /// The interval `(t_prev, t)` the dense output covers, if a step has been accepted.
    pub fn dense_interval(&self) -> Option<(f64, f64)> {
        match &self.stepper {
            Stepper::Fixed(stepper) => stepper.dense_interval(),
            Stepper::Dopri(stepper) => stepper.dense_interval(),
            Stepper::Radau(stepper) => stepper.dense_interval(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Forget the step history after a discontinuity: the FSAL derivative and the starting
    /// step size (Dormand–Prince), the Jacobian, LU and Newton starting values (Radau). The
    /// next step starts as the first one did (the fixed-step grid origin is kept). The
    /// counters and the dense output of the last step stay.
    pub fn reset(&mut self) {
        match &mut self.stepper {
            Stepper::Fixed(_) => {}
            Stepper::Dopri(stepper) => stepper.reset(),
            Stepper::Radau(stepper) => stepper.reset(),
        }
    }
}

/// Dense output where no interpolation is needed: before any step (or after a failed one)
/// the last known state, and the exact ends of the last step. Returns the step's start and
/// length when `t` lies inside it and the method must interpolate.
pub(super) fn dense_endpoints(
    last: Option<(f64, f64, f64)>,
    t: f64,
    x_start: &[f64],
    x_end: &[f64],
    out: &mut [f64],
) -> Option<(f64, f64)> {
    let Some((t_start, t_end, h)) = last else {
        for (value, start) in out.iter_mut().zip(x_start) {
            *value = *start;
        }
        return None;
    };
    if t == t_end {
        out.copy_from_slice(x_end);
        return None;
    }
    if t == t_start {
        out.copy_from_slice(x_start);
        return None;
    }
    Some((t_start, h))
}

/// The first non-finite (NaN or infinite) entry of `x`, if any.
pub fn check_finite(x: &[f64]) -> Result<(), usize> {
    // A test without early exit first (it vectorizes: this runs after every step), then the
    // search for the index only when something is wrong.
    if x.iter().fold(true, |all, value| all & value.is_finite()) {
        return Ok(());
    }
    match x.iter().position(|value| !value.is_finite()) {
        Some(index) => Err(index),
        None => Ok(()),
    }
}

/// One evaluation of the system, counted, with the stage time put on a fault.
fn evaluate(
    system: &mut dyn OdeSystem,
    t: f64,
    x: &[f64],
    dx: &mut [f64],
    stats: &mut Stats,
) -> Result<(), Fault> {
    stats.rhs_evaluations += 1;
    system
        .derivatives(t, x, dx)
        .map_err(|fault| fault.or_time(t))
}

/// The fault for a state that became NaN or infinite.
fn non_finite_state(index: usize, t: f64) -> Fault {
    Fault::new("state is not finite (NaN or infinite)")
        .with_state_index(index)
        .or_time(t)
}
