//! The project's own `Diagnostic`: severity, stable `Code`, message, labelled spans, notes
//! and help. In: what a stage found. Out: a value collected per stage and rendered only at
//! the edges (miette in the CLI, LSP diagnostics in the editor). It must not render or
//! format for any particular output.

use super::{Code, Span};

/// How bad a diagnostic is. Errors make `blk check` exit 1; warnings do not.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// Worth knowing, not wrong.
    Warning,
    /// The model cannot be run.
    Error,
}

/// A span with a message: the primary label says where the fault is, secondary labels
/// point at the other side ("declared as m here").
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Label {
    /// Where.
    pub span: Span,
    /// What is there (may be empty).
    pub message: String,
    /// The one label a fault is reported at; every diagnostic has exactly one.
    pub primary: bool,
}

/// One finding of a stage: errors are values, rendered at the edge.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// Error or warning (the code's default, changeable per diagnostic).
    pub severity: Severity,
    /// Stable code; see [`Code`].
    pub code: Code,
    /// One-line summary, lower case, no final period.
    pub message: String,
    /// Primary label first, then secondary labels.
    pub labels: Vec<Label>,
    /// Extra facts ("the loop is: a → b → a").
    pub notes: Vec<String>,
    /// How to fix it, where one knows.
    pub help: Option<String>,
}

impl Diagnostic {
    /// A diagnostic of `code` (with the code's default severity) at `span`.
    pub fn new(
        code: Code,
        message: impl Into<String>,
        span: Span,
        label: impl Into<String>,
    ) -> Diagnostic {
        Diagnostic {
            severity: code.default_severity(),
            code,
            message: message.into(),
            labels: vec![Label {
                span,
                message: label.into(),
                primary: true,
            }],
            notes: Vec::new(),
            help: None,
        }
    }

    /// Add a secondary label.
    pub fn with_label(mut self, span: Span, message: impl Into<String>) -> Diagnostic {
        self.labels.push(Label {
            span,
            message: message.into(),
            primary: false,
        });
        self
    }

    /// Add a note.
    pub fn with_note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }

    /// Set the help line.
    pub fn with_help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help = Some(help.into());
        self
    }

    /// The primary span.
    pub fn span(&self) -> Span {
        self.labels
            .iter()
            .find(|label| label.primary)
            .map(|label| label.span)
            .unwrap_or_default()
    }

    /// True for errors.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}
