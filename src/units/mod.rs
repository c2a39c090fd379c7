//! Physical units: dimensions, the unit catalog, and unit inference.
//!
//! What comes in: unit names as the user wrote them (`km`, `lbf`, `µs`),
//! and unit terms built by the checker from declarations and expressions,
//! possibly mentioning unit variables (the `U` of `block Lag<U>`). What goes
//! out: exact [`Dimension`]s (rational exponents over the seven SI base
//! dimensions), SI scale factors ([`UnitInfo`], `value_SI = value * scale`),
//! readable renderings for messages (`kg*m/s^2 (N)`), precise lookup errors
//! with "did you mean" suggestions ([`UnitLookupError`]), and solutions of
//! unit equations ([`UnitSolver`]). What it must not do: no IO, no knowledge
//! of the syntax tree, spans or diagnostics types (callers turn these values
//! into diagnostics), and no panics on any input: every operation that could
//! overflow is checked and returns `None` or an error.
//!
//! Submodules: `rational` (exact exponents), `dimension` (dimensions and
//! their display), `catalog` (unit names, prefixes and scales, with the
//! table of naming decisions), `solve` (unit terms and unification).

mod catalog;
mod dimension;
mod rational;
mod solve;

pub use catalog::{
    CatalogEntry, SI_PREFIXES, UnitInfo, UnitLookupError, UnitLookupReason, catalog, lookup,
};
pub use dimension::{BASE_COUNT, BASE_NAMES, BASE_SYMBOLS, Dimension, named_unit_for};
pub use rational::Rational;
pub use solve::{UnifyError, UnitSolver, UnitTerm, UnitVar};
