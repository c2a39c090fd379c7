//! Elaboration: a checked program and a sim in, a [`flat::FlatModel`] and a
//! [`RunPlan`] out — one vector of scalar slots and equations over slot indices in
//! evaluation order, every signal keeping its instance path and span.
//!
//! It walks the instance tree from the sim's model, folds params to constants, expands
//! instance arrays, allocates slots (states first, then their derivatives, then the rest)
//! and orders the equations once. It must not know about closures or integrators.

pub mod dispersion;
pub mod flat;
mod lower;
mod modes;
pub mod native;
mod native_fn;
mod plan;

pub use dispersion::{DispersionPlan, dispersion};
pub use lower::{Elaborated, elaborate, elaborate_with, param_units};
pub use plan::{LogColumn, Overrides, RunPlan, param_key};
