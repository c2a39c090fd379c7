//! The simulation loop: a compiled model and a run plan in, rows of logged values out.
//! Major steps end exactly on log instants and on the stop time; a `stop when` crossing is
//! located on the integrator's dense output; a condition that already holds at the start
//! stops the run there, after its first row.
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
    /// The `stop when` condition became true, at this time (the start time when it held
    /// there already).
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
    let mut runner = Runner {
        integrator: Integrator::new(method, n),
        evaluator,
        plan,
        row,
        control,
        held: Held::new(plan),
        warnings: Warnings::new(plan),
        report: RunReport {
            end: RunEnd::StopTime,
            steps: 0,
            rows: 0,
            warnings: Vec::new(),
        },
        x: Vec::new(),
        t: plan.start,
        every: plan.every.filter(|every| *every > 0.0),
        log_index: 1,
        last_logged: plan.start,
        crossing_value: None,
        tiny_cuts: 0,
    };
    match runner.run() {
        Ok(end) => runner.report.end = end,
        Err(Halt::Fault(fault)) => runner.report.end = RunEnd::Fault(fault),
        Err(Halt::Error(message)) => return Err(message),
    }
    Ok(runner.report)
}

/// Why a run leaves its loop before its end.
enum Halt {
    /// A run-time fault (time, block path, signal): the run ends with it, keeping the rows
    /// written so far.
    Fault(eval::Fault),
    /// The run cannot go on (the output cannot be written, an instant cannot be located):
    /// the error of the run itself.
    Error(String),
}

impl From<eval::Fault> for Halt {
    fn from(fault: eval::Fault) -> Halt {
        Halt::Fault(fault)
    }
}

/// One run's state between its steps: the integrator at `(t, x)`, the held values, the
/// logging grid, the `stop when` signal at the last accepted instant, and the report so far.
struct Runner<'r> {
    evaluator: &'r mut dyn Evaluator,
    plan: &'r RunPlan,
    row: &'r mut dyn FnMut(f64, &[f64]) -> std::io::Result<()>,
    control: Control<'r>,
    integrator: Integrator,
    held: Held<'r>,
    warnings: Warnings<'r>,
    report: RunReport,
    /// The state at `t`.
    x: Vec<f64>,
    t: f64,
    /// The logging interval, when rows are not logged at every step.
    every: Option<f64>,
    /// The index on the logging grid of the next row.
    log_index: u64,
    /// The instant of the last row written.
    last_logged: f64,
    /// The `stop when` crossing signal at the last accepted instant.
    crossing_value: Option<f64>,
    /// Steps in a row cut within [`NEGLIGIBLE`] of their start.
    tiny_cuts: u32,
}

impl Runner<'_> {
    /// The whole run: the start, then steps to the stop time unless the start or a step ends
    /// it first.
    fn run(&mut self) -> Result<RunEnd, Halt> {
        self.start()?;
        if self.stopped_at_start() {
            return Ok(RunEnd::Event(self.t));
        }
        while self.t < self.plan.stop {
            if let Some(end) = self.step()? {
                return Ok(end);
            }
        }
        if self.last_logged < self.t {
            self.write_row(self.t)?;
        }
        Ok(RunEnd::StopTime)
    }

    /// Initialize at the start time, apply the held values due there, and log the first row.
    fn start(&mut self) -> Result<(), Halt> {
        let (plan, n) = (self.plan, self.evaluator.state_count());
        self.evaluator.initialize(plan.start)?;
        self.x = self.evaluator.slots()[..n].to_vec();
        self.evaluator.evaluate_all(self.t, &self.x)?;
        if self.held.apply(self.t, self.evaluator) {
            settle(&mut self.held, self.t, &self.x, self.evaluator)?;
        }
        self.warnings
            .check(self.t, self.evaluator.slots(), &mut self.report);
        self.write_row(self.t)?;
        self.crossing_value = plan.stop_when.map(|(slot, _)| self.evaluator.slots()[slot]);
        Ok(())
    }

    /// The `stop when` condition already holds at the start, strictly: the crossing signal
    /// `a - b` is below zero for `<`, `<=` (above for `>`, `>=`). As a Simulink Stop block
    /// would, the run then stops at once, its t0 row written. A signal exactly on zero has
    /// not crossed yet (a ball launched from the ground with `stop when h < 0 m` flies).
    fn stopped_at_start(&self) -> bool {
        match (self.plan.stop_when, self.crossing_value) {
            (Some((_, rising)), Some(value)) => {
                if rising {
                    value > 0.0
                } else {
                    value < 0.0
                }
            }
            _ => false,
        }
    }

    /// One accepted step, to the next log instant, held-value instant or the stop time at
    /// most: cut at a switching instant, logged, checked for the `stop when` crossing and
    /// for cancellation. `Some` when the run ends with it.
    fn step(&mut self) -> Result<Option<RunEnd>, Halt> {
        let plan = self.plan;
        let next_log = self
            .every
            .map(|every| plan.start + self.log_index as f64 * every)
            .unwrap_or(plan.stop);
        let limit = next_log
            .min(plan.stop)
            .min(self.held.next_time().unwrap_or(f64::INFINITY));
        let t_before = self.t;
        let mut system = System {
            evaluator: &mut *self.evaluator,
            fault: None,
        };
        let step = self
            .integrator
            .step(&mut system, &mut self.t, &mut self.x, limit);
        let fault = system.fault.take();
        if let Err(error) = step {
            return Err(Halt::Fault(fault.unwrap_or(eval::Fault {
                time: self.t,
                message: error.message,
                origin: None,
            })));
        }
        self.report.steps += 1;
        normalize_quaternions(plan, &mut self.x);
        let t = self.t;
        // Every signal only where it is logged or a crossing is watched; else only what
        // could fault (the evaluator's `watch`).
        let mut on_log =
            self.every.is_none() || (t - next_log).abs() <= 1e-9 * next_log.abs().max(1.0);
        // (Held values sample the signals at their instants: those steps see every signal.)
        if on_log || plan.stop_when.is_some() || t >= plan.stop || self.held.is_due(t) {
            self.evaluator.evaluate_all(t, &self.x)?;
        } else {
            self.evaluator.watch(t, &self.x)?;
        }
        if self.locate_switches(t_before)? {
            // The cut step is an accepted step: logged when every step is, not on a
            // logging grid it now misses.
            on_log = self.every.is_none();
        }
        if let Some(event) = self.stop_when(t_before)? {
            return Ok(Some(RunEnd::Event(event)));
        }
        let t = self.t;
        self.warnings
            .check(t, self.evaluator.slots(), &mut self.report);
        if self.held.apply(t, self.evaluator) {
            // A held value changed: the signals that read it, and the integrator's memory
            // of the derivative, are out of date.
            settle(&mut self.held, t, &self.x, self.evaluator)?;
            self.integrator.reset();
            if let Some((slot, _)) = plan.stop_when {
                self.crossing_value = self.evaluator.slots().get(slot).copied();
            }
        }
        if on_log {
            self.write_row(t)?;
            self.last_logged = t;
            self.log_index += 1;
        }
        if self.report.steps.is_multiple_of(PROGRESS_EVERY)
            && let Some(progress) = self.control.progress
        {
            progress(t);
        }
        if self
            .control
            .cancel
            .is_some_and(|cancel| cancel.load(Ordering::Relaxed))
        {
            if self.last_logged < t {
                self.evaluator.evaluate_all(t, &self.x)?;
                self.write_row(t)?;
            }
            return Ok(Some(RunEnd::Cancelled(t)));
        }
        Ok(None)
    }

    /// A latch or a mode that switched inside the step from `t_before` (docs/design.md
    /// §4): end the step at the first switching instant, located on the dense output, so
    /// that it switches there; unless that would chatter (see the module docs). Afterwards
    /// the signals are those at the step's (new) end. True when the step was cut.
    fn locate_switches(&mut self, t_before: f64) -> Result<bool, Halt> {
        let switches = self.held.switching(self.evaluator.slots());
        if switches.is_empty() {
            return Ok(false);
        }
        let t = self.t;
        let mut state = vec![0.0; self.x.len()];
        let mut first = t;
        let mut instants = Vec::with_capacity(switches.len());
        for (index, before, after) in switches {
            let integrator = &self.integrator;
            let evaluator = &mut *self.evaluator;
            let held = &self.held;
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
                .map_err(|fault| Halt::Error(fault.message))?;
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
            .any(|&(index, at)| at == first && self.held.located_at(index) == t_before);
        let cut = !(tiny && (again || self.tiny_cuts >= MAX_TINY_CUTS));
        self.tiny_cuts = if cut && tiny { self.tiny_cuts + 1 } else { 0 };
        if cut {
            for &(index, at) in &instants {
                if at == first {
                    self.held.locate(index);
                }
            }
        }
        let shortened = cut && first < t;
        if shortened {
            self.integrator.interpolate(first, &mut self.x);
            normalize_quaternions(self.plan, &mut self.x);
            self.t = first;
        }
        // The signals at the step's (new) end, for what follows.
        self.evaluator.evaluate_all(self.t, &self.x)?;
        Ok(shortened)
    }

    /// The `stop when` signal crossed zero in its direction during the step from
    /// `t_before`: locate the instant on the dense output, log the row there and give the
    /// instant. Otherwise remember the signal at the step's end.
    fn stop_when(&mut self, t_before: f64) -> Result<Option<f64>, Halt> {
        let (Some((slot, rising)), Some(before)) = (self.plan.stop_when, self.crossing_value)
        else {
            return Ok(None);
        };
        let after = self.evaluator.slots()[slot];
        // A signal that was exactly on its threshold (a ball dropped from the ground) has
        // crossed once it is strictly past it: the condition became true inside the step.
        let crossed = if rising {
            (before < 0.0 && after >= 0.0) || (before == 0.0 && after > 0.0)
        } else {
            (before > 0.0 && after <= 0.0) || (before == 0.0 && after < 0.0)
        };
        // Located from just on the side it left, so the bracket has a sign change.
        let before = match (before == 0.0, rising) {
            (true, true) => -f64::MIN_POSITIVE,
            (true, false) => f64::MIN_POSITIVE,
            (false, _) => before,
        };
        if !crossed {
            self.crossing_value = Some(after);
            return Ok(None);
        }
        let mut state = vec![0.0; self.x.len()];
        let event = {
            let integrator = &self.integrator;
            let evaluator = &mut *self.evaluator;
            let mut g = |time: f64| -> Result<f64, Fault> {
                integrator.interpolate(time, &mut state);
                evaluator
                    .evaluate_all(time, &state)
                    .map_err(|fault| Fault::new(fault.message))?;
                Ok(evaluator.slots()[slot])
            };
            locate_crossing(&mut g, t_before, before, self.t, after, LOCATE_TOLERANCE)
                .map_err(|fault| Halt::Error(fault.message))?
        };
        self.integrator.interpolate(event, &mut self.x);
        self.evaluator.evaluate_all(event, &self.x)?;
        self.warnings
            .check(event, self.evaluator.slots(), &mut self.report);
        self.write_row(event)?;
        Ok(Some(event))
    }

    /// Write the evaluator's slots as the row at `t`.
    fn write_row(&mut self, t: f64) -> Result<(), Halt> {
        (self.row)(t, self.evaluator.slots())
            .map_err(|error| Halt::Error(format!("cannot write the output: {error}")))?;
        self.report.rows += 1;
        Ok(())
    }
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
