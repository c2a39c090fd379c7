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
//! oracle may). `tests/alloc.rs` counts it.
//!
//! The files, lowest first: [`kernels`] (the shared math), [`native`] (the native
//! primitives on top of it), `analysis.rs` (the derivative cone, who defines each
//! derivative, the faults both evaluators report), `ops.rs` (the vocabulary of lowered
//! ops), `tape/` (runs of small ops as one closure: `tape/mod.rs` the micro-ops and
//! batches, `tape/fuse.rs` their fusion, `tape/slots.rs` every read and write of a slot),
//! `closures.rs` (one closure per op), [`compile`] (the compiler over all of them) and
//! [`tree`] (the oracle, which shares only `kernels`, `native` and `analysis`). Each file
//! names only files before it.
//!
//! Seams for the JIT issue, which will reshape `compile.rs` and `closures.rs`: the
//! compiler is four phases in one file, and a code generator should cut along them.
//! - **validate** (`compile::validate`): the flat model's slots and order, before anything
//!   is lowered; it needs nothing of the rest and can be its own file as it is.
//! - **lower** (`compile::Lowerer`, with `Val`, `Loc`, `Op`): expressions into
//!   `ops::Kind` ops over values with shapes resolved, constants folded, common
//!   subexpressions shared. Its output (the ops, their operands and the values the
//!   equations and watches need) is the interface a machine-code back end should take.
//! - **layout/emit** (`compile::Layout`, `compile::Emitter`): slots given to temporaries,
//!   constants and working space, then the programs made, each op as a closure
//!   (`closures::build`) or a run of them as a tape (`tape::make`). A JIT replaces this
//!   phase, or adds a third target beside closures and tapes; layout stays shared, so that
//!   the slot vector, and with it `slots()`, logging and faults, stay as they are.
//! - **run** (`compile::Program` and its loop, `CompiledModel`'s `Evaluator` impl): the
//!   fault protocol (`ops::Stop`, the last slot holding a fault's value) that a generated
//!   function must keep, so that faults name the same equation as the oracle's.

mod analysis;
mod closures;
pub mod compile;
pub mod kernels;
pub mod native;
mod ops;
mod tape;
pub mod tree;

#[cfg(test)]
mod tests;

use crate::elab::flat::{FlatModel, Origin};

use analysis::{
    check_derivatives, dependency_closure, derivative_cone, derivative_owners, wrong_length,
};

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
