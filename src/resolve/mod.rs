//! Resolve: syntax trees in, a [`hir::Program`] out, with every name bound.
//!
//! In: the root files (through a [`SourceLoader`], the only way this stage sees the
//! outside world) and the embedded standard library. Out: the parsed files, the resolved
//! program and diagnostics (unknown names with "did you mean", duplicates, missing files,
//! import cycles). It does not know types or units: a wrong unit is `check`'s business.

pub mod breakpoints;
mod builtins;
pub mod hir;
mod load;
mod lower;
pub mod query;
pub mod stdlib;

pub use builtins::Builtin;
pub use load::{
    InputFile, Loaded, MAX_FILE_BYTES, NoFiles, RootSource, SourceLoader, load, normalize,
};
pub use lower::resolve;
