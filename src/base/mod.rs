//! Shared vocabulary of every stage: source files, spans and the project's own `Diagnostic`.
//!
//! In: nothing (this is the bottom of the crate). Out: `FileId`, `Span`, `SourceFile`,
//! `Diagnostic` and its stable `Code`s. It must not render anything for a terminal or an
//! editor (that happens in `cli` and `lsp`) and must not read files.

mod codes;
mod diagnostic;
mod source;
pub mod suggest;

pub use codes::Code;
pub use diagnostic::{Diagnostic, Label, Severity};
pub use source::{FileId, LineCol, SourceFile, SourceMap, SourceOrigin, Span};
