//! The simulation loop: a compiled model and a run plan in, rows of logged values out.
//! Major steps end exactly on log instants and on the stop time; a `stop when` crossing is
//! located on the integrator's dense output.
//!
//! A latch or a mode (an `if` condition of the derivative cone, `elab::modes`) that
//! switched inside a step ends the step at its located switching instant (the earliest of
//! them wins) and switches there. Chattering (a sliding mode, `der x = if x < 1 then 1
//! else -1`) cannot shrink the steps to nothing: a switch located within a negligible part
//! of the step ([`NEGLIGIBLE`]) after the same update's previous located switch, or after
//! [`MAX_TINY_CUTS`] steps in a row cut that close to their start, does not cut the step;
//! the update switches at the step's end instead.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::elab::RunPlan;
use crate::eval::{self, Evaluator};

use super::discrete::Held;
use super::{Fault, Integrator, Method, OdeSystem, locate_crossing};

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum RunEnd {
    /// Reached the stop time.
    StopTime,
    /// The `stop when` condition became true, at this time.
    Event(f64),
    /// A run-time fault (time, block path, signal in the message); rows so far are kept.
    Fault(eval::Fault),
    /// Stopped from outside (Ctrl-C) after the step that ended at this time.
    Cancelled(f64),
}

/// Outside control of a run.
#[derive(Clone, Copy, Default)]
pub struct Control<'a> {
    /// When set (e.g. by Ctrl-C), the run stops after the current step, keeping its rows.
    pub cancel: Option<&'a AtomicBool>,
    /// Called with the simulated time every [`PROGRESS_EVERY`] accepted steps.
    pub progress: Option<&'a (dyn Fn(f64) + Sync)>,
}

/// Accepted steps between two calls of [`Control::progress`].
pub const PROGRESS_EVERY: u64 = 1024;

/// A switch located within this fraction of its step after the step's start is "at once":
/// where that would repeat, the step is not cut (see the module docs).
pub const NEGLIGIBLE: f64 = 1e-9;

/// How closely switching and stopping instants are located, in seconds.
const LOCATE_TOLERANCE: f64 = 1e-12;

/// Steps in a row cut within [`NEGLIGIBLE`] of their start before the next is not cut.
pub const MAX_TINY_CUTS: u32 = 4;

/// Figures of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunReport {
    /// How it ended.
    pub end: RunEnd,
    /// Accepted steps.
    pub steps: u64,
    /// Rows logged.
    pub rows: u64,
    /// The `warn when` conditions that held, each once: at the first instant it held (the
    /// start or an accepted step), in the order they first held.
    pub warnings: Vec<RunWarning>,
}

/// A `warn when` of an instance that held during a run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunWarning {
    /// The first instant it held, s.
    pub time: f64,
    /// The block's message.
    pub message: String,
    /// The instance path and the statement.
    pub origin: crate::elab::flat::Origin,
}

/// Which `warn when` conditions have been reported in a run.
struct Warnings<'p> {
    plan: &'p RunPlan,
    reported: Vec<bool>,
}

impl<'p> Warnings<'p> {
    fn new(plan: &'p RunPlan) -> Warnings<'p> {
        Warnings {
            plan,
            reported: vec![false; plan.warnings.len()],
        }
    }

    /// Report, at `t`, each condition that holds in `slots` and was not reported yet.
    fn check(&mut self, t: f64, slots: &[f64], report: &mut RunReport) {
        for (warning, reported) in self.plan.warnings.iter().zip(&mut self.reported) {
            if !*reported && slots.get(warning.slot as usize).is_some_and(|v| *v != 0.0) {
                *reported = true;
                report.warnings.push(RunWarning {
                    time: t,
                    message: warning.message.clone(),
                    origin: warning.origin.clone(),
                });
            }
        }
    }
}

/// The evaluator seen as an ODE system; keeps the evaluator's fault (with its origin).
struct System<'e> {
    evaluator: &'e mut dyn Evaluator,
    fault: Option<eval::Fault>,
}

impl OdeSystem for System<'_> {
    fn dimension(&self) -> usize {
        self.evaluator.state_count()
    }

    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        self.evaluator.derivatives(t, x, dx).map_err(|fault| {
            let message = fault.to_string();
            self.fault = Some(fault);
            Fault::new(message).or_time(t)
        })
    }
}

/// The integration method a plan names.
pub fn method(plan: &RunPlan) -> Result<Method, String> {
    let (name, settings) = &plan.solver;
    let get = |key: &str| {
        settings
            .iter()
            .find(|(setting, _)| setting == key)
            .map(|(_, value)| *value)
    };
    let dt = get("dt");
    let method = match (name.as_str(), dt) {
        ("euler", Some(dt)) => Method::Euler { dt },
        ("heun", Some(dt)) => Method::Heun { dt },
        ("rk4", Some(dt)) => Method::Rk4 { dt },
        ("dopri5", _) => Method::DormandPrince {
            rtol: get("rtol").unwrap_or(1e-6),
            atol: get("atol").unwrap_or(1e-9),
            dt_max: get("dt_max"),
            dt0: get("dt0"),
        },
        ("radau", _) => Method::Radau {
            rtol: get("rtol").unwrap_or(1e-6),
            atol: get("atol").unwrap_or(1e-9),
            dt_max: get("dt_max"),
            dt0: get("dt0"),
        },
        (other, _) => return Err(format!("solver `{other}` needs its settings")),
    };
    method.validate().map_err(|fault| fault.message)?;
    Ok(method)
}

/// Run a model. `row` receives the time and the evaluator's slots at each logged instant.
pub fn run(
    evaluator: &mut dyn Evaluator,
    plan: &RunPlan,
    row: &mut dyn FnMut(f64, &[f64]) -> std::io::Result<()>,
) -> Result<RunReport, String> {
    run_with(evaluator, plan, row, Control::default())
}

/// [`run`] under outside control (cancellation, progress). After a run that ends at its
/// stop time or event, the evaluator's slots hold every signal at the final instant.
pub fn run_with(
    evaluator: &mut dyn Evaluator,
    plan: &RunPlan,
    row: &mut dyn FnMut(f64, &[f64]) -> std::io::Result<()>,
    control: Control,
) -> Result<RunReport, String> {
    let method = method(plan)?;
    let n = evaluator.state_count();
    let mut integrator = Integrator::new(method, n);
    let io = |error: std::io::Error| format!("cannot write the output: {error}");
    let mut report = RunReport {
        end: RunEnd::StopTime,
        steps: 0,
        rows: 0,
        warnings: Vec::new(),
    };
    let mut warnings = Warnings::new(plan);
    if let Err(fault) = evaluator.initialize(plan.start) {
        report.end = RunEnd::Fault(fault);
        return Ok(report);
    }
    let mut x: Vec<f64> = evaluator.slots()[..n].to_vec();
    let mut t = plan.start;
    if let Err(fault) = evaluator.evaluate_all(t, &x) {
        report.end = RunEnd::Fault(fault);
        return Ok(report);
    }
    let mut held = Held::new(plan);
    if held.apply(t, evaluator)
        && let Err(fault) = settle(&mut held, t, &x, evaluator)
    {
        report.end = RunEnd::Fault(fault);
        return Ok(report);
    }
    warnings.check(t, evaluator.slots(), &mut report);
    row(t, evaluator.slots()).map_err(io)?;
    report.rows += 1;
    let mut log_index: u64 = 1;
    let every = plan.every.filter(|every| *every > 0.0);
    let mut crossing_value = plan.stop_when.map(|(slot, _)| evaluator.slots()[slot]);
    let mut last_logged = t;
    // Steps in a row cut within `NEGLIGIBLE` of their start.
    let mut tiny_cuts = 0u32;
    while t < plan.stop {
        let next_log = every
            .map(|every| plan.start + log_index as f64 * every)
            .unwrap_or(plan.stop);
        let limit = next_log
            .min(plan.stop)
            .min(held.next_time().unwrap_or(f64::INFINITY));
        let t_before = t;
        let mut system = System {
            evaluator: &mut *evaluator,
            fault: None,
        };
        let step = integrator.step(&mut system, &mut t, &mut x, limit);
        let fault = system.fault.take();
        if let Err(error) = step {
            report.end = RunEnd::Fault(fault.unwrap_or(eval::Fault {
                time: t,
                message: error.message,
                origin: None,
            }));
            return Ok(report);
        }
        report.steps += 1;
        normalize_quaternions(plan, &mut x);
        // Every signal only where it is logged or a crossing is watched; else only what
        // could fault (the evaluator's `watch`).
        let mut on_log = every.is_none() || (t - next_log).abs() <= 1e-9 * next_log.abs().max(1.0);
        // (Held values sample the signals at their instants: those steps see every signal.)
        let evaluated = if on_log || plan.stop_when.is_some() || t >= plan.stop || held.is_due(t) {
            evaluator.evaluate_all(t, &x)
        } else {
            evaluator.watch(t, &x)
        };
        if let Err(fault) = evaluated {
            report.end = RunEnd::Fault(fault);
            return Ok(report);
        }
        // A latch that switched inside the step (docs/design.md §4): end the step at the first
        // switching instant, located on the dense output, so the latch changes there.
        let switches = held.switching(evaluator.slots());
        if !switches.is_empty() {
            let mut state = vec![0.0; n];
            let mut first = t;
            let mut instants = Vec::with_capacity(switches.len());
            for (index, before, after) in switches {
                let integrator = &integrator;
                let evaluator = &mut *evaluator;
                let held = &held;
                let mut g = |time: f64| -> Result<f64, Fault> {
                    integrator.interpolate(time, &mut state);
                    evaluator
                        .evaluate_all(time, &state)
                        .map_err(|fault| Fault::new(fault.message))?;
                    Ok(held
                        .switch_function(index, evaluator.slots())
                        .unwrap_or(after))
                };
                let at = locate_crossing(&mut g, t_before, before, t, after, LOCATE_TOLERANCE)
                    .map_err(|fault| fault.message)?;
                first = first.min(at);
                instants.push((index, at));
            }
            // Chattering: the same update switching again at once, or too many steps in a
            // row cut at their start; then the updates switch at the step's end.
            // (Within twice the location's tolerance a switch is at the start whatever the
            // step size: with steps below 1e-3 s the relative bound alone never held, and
            // dopri5 on Coulomb friction cut every step 5e-13 s after its start.)
            let at_start = (NEGLIGIBLE * (t - t_before)).max(2.0 * LOCATE_TOLERANCE);
            let tiny = first - t_before <= at_start;
            let again = instants
                .iter()
                .any(|&(index, at)| at == first && held.located_at(index) == t_before);
            let cut = !(tiny && (again || tiny_cuts >= MAX_TINY_CUTS));
            tiny_cuts = if cut && tiny { tiny_cuts + 1 } else { 0 };
            if cut {
                for &(index, at) in &instants {
                    if at == first {
                        held.locate(index);
                    }
                }
            }
            if cut && first < t {
                integrator.interpolate(first, &mut x);
                normalize_quaternions(plan, &mut x);
                t = first;
                // The cut step is an accepted step: logged when every step is, not on a
                // logging grid it now misses.
                on_log = every.is_none();
            }
            // The signals at the step's (new) end, for what follows.
            if let Err(fault) = evaluator.evaluate_all(t, &x) {
                report.end = RunEnd::Fault(fault);
                return Ok(report);
            }
        }
        if let (Some((slot, rising)), Some(before)) = (plan.stop_when, crossing_value) {
            let after = evaluator.slots()[slot];
            let crossed = if rising {
                before < 0.0 && after >= 0.0
            } else {
                before > 0.0 && after <= 0.0
            };
            if crossed {
                let mut state = vec![0.0; n];
                let event = {
                    let integrator = &integrator;
                    let evaluator = &mut *evaluator;
                    let mut g = |time: f64| -> Result<f64, Fault> {
                        integrator.interpolate(time, &mut state);
                        evaluator
                            .evaluate_all(time, &state)
                            .map_err(|fault| Fault::new(fault.message))?;
                        Ok(evaluator.slots()[slot])
                    };
                    locate_crossing(&mut g, t_before, before, t, after, LOCATE_TOLERANCE)
                        .map_err(|fault| fault.message)?
                };
                integrator.interpolate(event, &mut x);
                if let Err(fault) = evaluator.evaluate_all(event, &x) {
                    report.end = RunEnd::Fault(fault);
                    return Ok(report);
                }
                warnings.check(event, evaluator.slots(), &mut report);
                row(event, evaluator.slots()).map_err(io)?;
                report.rows += 1;
                report.end = RunEnd::Event(event);
                return Ok(report);
            }
            crossing_value = Some(after);
        }
        warnings.check(t, evaluator.slots(), &mut report);
        if held.apply(t, evaluator) {
            // A held value changed: the signals that read it, and the integrator's memory
            // of the derivative, are out of date.
            if let Err(fault) = settle(&mut held, t, &x, evaluator) {
                report.end = RunEnd::Fault(fault);
                return Ok(report);
            }
            integrator.reset();
            if let Some((slot, _)) = plan.stop_when {
                crossing_value = evaluator.slots().get(slot).copied();
            }
        }
        if on_log {
            row(t, evaluator.slots()).map_err(io)?;
            report.rows += 1;
            last_logged = t;
            log_index += 1;
        }
        if report.steps.is_multiple_of(PROGRESS_EVERY)
            && let Some(progress) = control.progress
        {
            progress(t);
        }
        if control
            .cancel
            .is_some_and(|cancel| cancel.load(Ordering::Relaxed))
        {
            if last_logged < t {
                if let Err(fault) = evaluator.evaluate_all(t, &x) {
                    report.end = RunEnd::Fault(fault);
                    return Ok(report);
                }
                row(t, evaluator.slots()).map_err(io)?;
                report.rows += 1;
            }
            report.end = RunEnd::Cancelled(t);
            return Ok(report);
        }
    }
    if last_logged < t {
        row(t, evaluator.slots()).map_err(io)?;
        report.rows += 1;
    }
    Ok(report)
}

/// After held values changed at `t`: re-evaluate the signals, renew the modes that read
/// them (and again, until none changes), and remember where every latch and mode stands.
fn settle(
    held: &mut Held,
    t: f64,
    x: &[f64],
    evaluator: &mut dyn Evaluator,
) -> Result<(), eval::Fault> {
    evaluator.evaluate_all(t, x)?;
    // Each round settles at least one more mode of the (acyclic) chain.
    for _ in 0..held.len() {
        if !held.settle(t, evaluator) {
            break;
        }
        evaluator.evaluate_all(t, x)?;
    }
    held.remember(evaluator.slots());
    Ok(())
}

/// Renormalize the `quat` states to unit length (after an accepted step, or a step cut at a
/// switching instant).
fn normalize_quaternions(plan: &RunPlan, x: &mut [f64]) {
    for &start in &plan.unit_quaternions {
        if let Some(q) = x.get_mut(start..start + 4) {
            let norm = q
                .iter()
                .map(|component| component * component)
                .sum::<f64>()
                .sqrt();
            if norm > 0.0 {
                let scale = 1.0 / norm;
                q.iter_mut().for_each(|component| *component *= scale);
            }
        }
    }
}
