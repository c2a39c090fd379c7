//! blk: a text-based block-diagram simulator for aerospace engineers.
//!
//! The crate is a pipeline of stages, one module each (see ARCHITECTURE.md):
//! `syntax` → `resolve` → `check`, with `cli` at the edge. Every stage takes the previous
//! stage's data and returns its own plus diagnostics; no stage reaches back.

pub mod base;
pub mod check;
pub mod cli;
pub mod front;
pub mod resolve;
pub mod syntax;
pub mod units;
