//! The front half of the pipeline, shared by the CLI and the language server:
//! load → parse → resolve → check. Nothing here does IO except through the
//! [`SourceLoader`] the caller passes in; [`DiskLoader`] (`disk.rs`) is the one both
//! edges use for the disk.

mod disk;

pub use disk::DiskLoader;

use crate::base::{Diagnostic, SourceMap};
use crate::check::{self, Checked};
use crate::resolve::{self, Loaded, RootSource, SourceLoader, hir};

/// Everything the front end knows about a set of files.
#[derive(Debug)]
pub struct Analysis {
    /// Every loaded file, parsed.
    pub loaded: Loaded,
    /// Names bound.
    pub program: hir::Program,
    /// Types, units and structure.
    pub checked: Checked,
    /// Every diagnostic of every stage, sorted by file and position.
    pub diagnostics: Vec<Diagnostic>,
}

impl Analysis {
    /// The source texts.
    pub fn sources(&self) -> &SourceMap {
        &self.loaded.sources
    }

    /// True when some diagnostic is an error.
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(Diagnostic::is_error)
    }
}

/// Run the front end on the roots and everything they import.
pub fn analyze(loader: &dyn SourceLoader, roots: &[RootSource]) -> Analysis {
    analyze_loaded(resolve::load(loader, roots))
}

/// Run the front end past loading: on files already loaded (and perhaps edited, as the CLI
/// puts `--set` values, parsed on their own, into the study it checks them with).
pub fn analyze_loaded(mut loaded: Loaded) -> Analysis {
    let mut diagnostics = std::mem::take(&mut loaded.diagnostics);
    let (program, resolve_diagnostics) = resolve::resolve(&loaded);
    diagnostics.extend(resolve_diagnostics);
    let checked = check::check(&program);
    diagnostics.extend(checked.diagnostics.iter().cloned());
    diagnostics.sort_by_key(|diagnostic| {
        let span = diagnostic.span();
        (span.file, span.start, span.end)
    });
    diagnostics.dedup();
    Analysis {
        loaded,
        program,
        checked,
        diagnostics,
    }
}

/// Analyze one text with no files behind it (tests, fuzzing). Imports of files fail.
pub fn analyze_text(name: &str, text: &str) -> Analysis {
    analyze(
        &crate::resolve::NoFiles,
        &[RootSource::Text {
            name: name.to_string(),
            text: text.to_string(),
        }],
    )
}
