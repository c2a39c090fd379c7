//! What a run needs besides the flat model: the [`RunPlan`] (solver, times, stop
//! condition, logged and recorded columns, held updates, seed) and the [`Overrides`] of
//! params for one run (`--set`, a dispersion's draws), keyed by [`param_key`].
//!
//! In: nothing but the types' own inputs (a `hir::Program` and a path for
//! [`param_key`]). Out: plain data the lowering fills and the runner reads. It must not
//! lower expressions or know about closures or integrators.

use std::collections::HashMap;

use super::flat::{DiscreteUpdate, FlatWarning};
use crate::check::consteval::{self, ConstEnv};
use crate::resolve::hir;

/// One logged column.
#[derive(Clone, Debug, PartialEq)]
pub struct LogColumn {
    /// Column name (`body.pos.x`).
    pub name: String,
    /// Unit shown in the header.
    pub unit: String,
    /// The value written is `slots[slot] / scale` (scale of the column unit to SI).
    pub scale: f64,
    /// The slot.
    pub slot: usize,
}

/// How to run the model.
#[derive(Clone, Debug, PartialEq)]
pub struct RunPlan {
    /// Solver name (`rk4`) and its settings in SI.
    pub solver: (String, Vec<(String, f64)>),
    /// Start time, s.
    pub start: f64,
    /// Stop time, s.
    pub stop: f64,
    /// `stop when a < b` (or `>`, …): the slot holding the crossing signal `a - b`, and
    /// whether the run stops when it rises through zero (`>`, `>=`) or falls (`<`, `<=`).
    pub stop_when: Option<(usize, bool)>,
    /// Logging interval, s (`None`: every step).
    pub every: Option<f64>,
    /// Logged columns (time first is implicit).
    pub columns: Vec<LogColumn>,
    /// Seed.
    pub seed: u64,
    /// First slots of the `quat` states, renormalized to unit length after every
    /// accepted step (a rotation stays a rotation).
    pub unit_quaternions: Vec<usize>,
    /// Values recorded at the end of a run (a dispersion's `record`), one per column.
    pub records: Vec<LogColumn>,
    /// Held values (zero-order holds, sampled noise): slots no equation writes, renewed
    /// by these updates between major steps, in this order.
    pub discrete: Vec<DiscreteUpdate>,
    /// The run's index in its dispersion (0 for a single run): the random stream of its
    /// noise.
    pub stream: u64,
    /// The `warn when` conditions of the model's instances (their slots and messages).
    pub warnings: Vec<FlatWarning>,
}

/// Param values that replace arguments and defaults for one run, keyed by the param's
/// instance path (`model.body.mass`, `model.sats[3].a`), in SI.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    values: HashMap<String, Vec<f64>>,
}

impl Overrides {
    /// No overrides.
    pub fn new() -> Overrides {
        Overrides::default()
    }

    /// Set the param at `key` to `values` (its slots, in SI).
    pub fn insert(&mut self, key: String, values: Vec<f64>) {
        self.values.insert(key, values);
    }

    /// Add every value of `other`, replacing values set for the same keys.
    pub fn extend(&mut self, other: Overrides) {
        self.values.extend(other.values);
    }

    /// The value set for `key`.
    pub fn get(&self, key: &str) -> Option<&[f64]> {
        self.values.get(key).map(Vec::as_slice)
    }
}

/// The key of a param path for [`Overrides`]: the instance path as elaboration names it
/// (`model`, then `.child` or `.array[k]`, 1-based) and the param's name. `None` when the
/// path does not name a param or an element index is not constant.
pub fn param_key(program: &hir::Program, path: &hir::SignalPath) -> Option<String> {
    let mut key = "model".to_string();
    for step in &path.instances {
        let instance = program
            .block(step.parent)
            .instances
            .get(step.instance.index())?;
        key.push('.');
        key.push_str(&instance.name.name);
        if let Some(index) = &step.index {
            let env = ConstEnv {
                program,
                block: None,
                locals: None,
            };
            let value = consteval::eval(index, env)?.scalar()?;
            key.push_str(&format!("[{}]", value as i64));
        }
    }
    let (block, local) = path.signal?;
    let local = program.block(block).locals.get(local.index())?;
    if local.kind != hir::LocalKind::Param || !path.components.is_empty() {
        return None;
    }
    key.push('.');
    key.push_str(&local.name.name);
    Some(key)
}
