//! Elaboration: a checked program and a sim in, a [`flat::FlatModel`] out — one vector of
//! scalar slots and equations over slot indices in evaluation order, every signal keeping
//! its instance path and span.
//!
//! Today this module holds the flat model's types, which the evaluator (`eval`) compiles;
//! the lowering from the instance tree is the next step of the back end (issue 3). It must
//! not know about closures or integrators.

pub mod flat;
