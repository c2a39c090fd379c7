//! Evaluation: turns an elaborated [`FlatModel`] into evaluators that compute the state
//! derivatives `dx = f(t, x)` for the integrator and every signal for logging and events.
//!
//! In: a [`FlatModel`] (slots, equations over slot indices in evaluation order, initial
//! values, origins for messages). Out: an [`Evaluator`], either the closure-compiled
//! [`CompiledModel`] ([`compile()`], the one the solver uses) or the tree-walking
//! [`TreeModel`] ([`tree()`], the oracle the compiled one is tested against, bit for bit).
//! Both share only the math of [`kernels`]; run-time faults (a square root of a negative,
//! a singular matrix, a non-finite derivative, …) come out as a [`Fault`] naming the
//! equation's origin, the same from both.
//!
//! This module knows nothing of the syntax tree, names (beyond the paths already in the
//! flat model, used in messages) or units, and does no IO.
//!
//! **Invariant:** `derivatives` and `evaluate_all` do not allocate (the compiled one; the
//! oracle may).

mod closures;
pub mod compile;
mod fuse;
pub mod kernels;
pub mod native;
pub mod tree;

#[cfg(test)]
mod tests;

use crate::elab::flat::{FlatModel, Origin};

pub use compile::{CompileStats, CompiledModel};
pub use tree::TreeModel;

/// A run-time fault: what went wrong and where.
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    /// The simulation time of the evaluation that faulted.
    pub time: f64,
    /// What went wrong, in a sentence.
    pub message: String,
    /// The equation that faulted (instance path, what, span), when known.
    pub origin: Option<Origin>,
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "at t = {} s: {}", self.time, self.message)?;
        if let Some(origin) = &self.origin {
            write!(f, " (in `{}`, {})", origin.instance, origin.what)?;
        }
        Ok(())
    }
}

impl std::error::Error for Fault {}

/// A flat model that cannot be compiled: inconsistent shapes, slots out of range, an
/// equation that reads a slot before it is computed, … The checker and the elaborator
/// should make these impossible; they are reported rather than panicked on.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildError {
    /// What is wrong.
    pub message: String,
    /// The equation concerned, when there is one.
    pub origin: Option<Origin>,
}

impl BuildError {
    pub(crate) fn new(message: impl Into<String>, origin: Option<&Origin>) -> BuildError {
        BuildError {
            message: message.into(),
            origin: origin.cloned(),
        }
    }
}

impl std::fmt::Display for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot compile the model: {}", self.message)?;
        if let Some(origin) = &self.origin {
            write!(f, " (in `{}`, {})", origin.instance, origin.what)?;
        }
        Ok(())
    }
}

impl std::error::Error for BuildError {}

/// Something that evaluates a flat model. States live in slots `0..state_count()`, their
/// derivatives in `state_count()..2 * state_count()`, as in [`FlatModel`].
pub trait Evaluator {
    /// Evaluate `initial_order` at t0: states get their initial values (they may depend on
    /// inputs at t0). Afterwards `slots()[..state_count()]` holds the initial state.
    fn initialize(&mut self, t0: f64) -> Result<(), Fault>;
    /// dx = f(t, x): copy x into the state slots, evaluate only the equations the derivative
    /// slots depend on (the cone), copy the derivative slots to dx. A non-finite derivative
    /// is a fault naming the equation that defines it.
    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault>;
    /// Evaluate every equation at (t, x) (for logging and events); afterwards `slots()`
    /// holds all signals. Non-finite derivatives are faults here too.
    fn evaluate_all(&mut self, t: f64, x: &[f64]) -> Result<(), Fault>;
    /// After an accepted step that is not logged: evaluate at (t, x) whatever could fault
    /// outside the derivative cone (and what it needs), so that such a fault is reported at
    /// the step where it happens, as [`Evaluator::evaluate_all`] would; faults inside the
    /// cone (and non-finite derivatives) show at the next step's first derivative
    /// evaluation, at the same (t, x). Afterwards `slots()` need not hold every signal.
    /// The default evaluates everything.
    fn watch(&mut self, t: f64, x: &[f64]) -> Result<(), Fault> {
        self.evaluate_all(t, x)
    }
    /// The model's slots (`FlatModel::slot_count` of them; working space is not shown).
    fn slots(&self) -> &[f64];
    /// Write a held value (a slot no equation writes, see `FlatModel::discrete`); it keeps
    /// that value in every later evaluation until written again. Out-of-range is ignored.
    fn hold(&mut self, slot: usize, value: f64);
    /// Number of states.
    fn state_count(&self) -> usize;
}

/// Compile a flat model into closures over slot indices (see [`compile::compile`]).
pub fn compile(model: &FlatModel) -> Result<CompiledModel, BuildError> {
    compile::compile(model)
}

/// The plain tree-walking evaluator, the oracle of the compiled one.
pub fn tree(model: &FlatModel) -> TreeModel {
    tree::TreeModel::new(model)
}

// ---------------------------------------------------------------------------------------
// Analysis shared by both evaluators: which slots an equation reads, the derivative cone,
// who defines each derivative, and the fault messages.
// ---------------------------------------------------------------------------------------

/// For each slot, the (last) equation of `model.equations` that writes it.
fn writers(model: &FlatModel) -> Vec<Option<usize>> {
    let mut writer = vec![None; model.slot_count];
    for (index, equation) in model.equations.iter().enumerate() {
        for slot in equation.target.range() {
            if let Some(cell) = writer.get_mut(slot) {
                *cell = Some(index);
            }
        }
    }
    writer
}

/// Which equations the derivative slots depend on, transitively (through the slots they
/// read; both branches of an `if` count).
pub(crate) fn derivative_cone(model: &FlatModel) -> Vec<bool> {
    crate::elab::flat::derivative_cone(&model.equations, model.state_count)
}

/// The equations marked in `seeds` and, transitively, every equation they read.
pub(crate) fn dependency_closure(model: &FlatModel, seeds: Vec<bool>) -> Vec<bool> {
    crate::elab::flat::dependency_closure(&model.equations, seeds)
}

/// For each state, the equation that defines its derivative.
pub(crate) fn derivative_owners(model: &FlatModel) -> Vec<Option<usize>> {
    let n = model.state_count;
    let writer = writers(model);
    (0..n)
        .map(|j| writer.get(n + j).copied().flatten())
        .collect()
}

/// The fault for the first non-finite entry of `dx`, if any.
pub(crate) fn check_derivatives(
    model: &FlatModel,
    owners: &[Option<usize>],
    time: f64,
    dx: &[f64],
) -> Result<(), Fault> {
    if dx.iter().all(|d| d.is_finite()) {
        return Ok(());
    }
    let Some((j, value)) = dx.iter().enumerate().find(|(_, d)| !d.is_finite()) else {
        return Ok(());
    };
    let state = model
        .states
        .iter()
        .find(|s| s.slots.range().contains(&j))
        .map(|s| {
            let offset = j - s.slots.start as usize;
            if s.slots.len() > 1 {
                format!("`{}` (element {})", s.path, offset + 1)
            } else {
                format!("`{}`", s.path)
            }
        })
        .unwrap_or_else(|| format!("state slot s{j}"));
    let origin = owners
        .get(j)
        .copied()
        .flatten()
        .and_then(|index| model.equations.get(index))
        .map(|equation| equation.origin.clone());
    Err(Fault {
        time,
        message: format!("the derivative of {state} is not finite ({value})"),
        origin,
    })
}

/// The fault for a state vector of the wrong length.
pub(crate) fn wrong_length(time: f64, what: &str, found: usize, expected: usize) -> Fault {
    Fault {
        time,
        message: format!("internal: {what} has {found} elements, the model has {expected} states"),
        origin: None,
    }
}
