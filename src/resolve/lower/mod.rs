//! Lowering: bind every name of the syntax trees and build the [`hir::Program`].
//!
//! In: the [`Loaded`] files. Out: the program and the diagnostics of resolution. It runs in
//! phases, one file each, every one adding an `impl` to [`Lowering`]: scopes and imports
//! (`scopes.rs`), items — block skeletons, constants, block bodies (`items.rs`), instances
//! (`instances.rs`), expressions (`exprs.rs`) and studies (`studies.rs`). It knows no
//! types or units, reads no files (the loader did) and never names a later stage.

mod exprs;
mod instances;
mod items;
mod scopes;
mod studies;

use std::collections::HashMap;

use crate::base::{Code, Diagnostic, FileId, Span};
use crate::resolve::hir;
use crate::resolve::load::Loaded;
use crate::syntax::ast;

/// Resolve every loaded file.
pub fn resolve(loaded: &Loaded) -> (hir::Program, Vec<Diagnostic>) {
    let mut lowering = Lowering {
        loaded,
        program: hir::Program::default(),
        diagnostics: Vec::new(),
        item_ids: HashMap::new(),
        used_imports: Vec::new(),
        failed_imports: HashMap::new(),
        dropped: Vec::new(),
        suggestions_made: 0,
    };
    lowering.allocate();
    lowering.note_failed_imports();
    lowering.build_scopes();
    lowering.build_skeletons();
    lowering.lower_consts();
    lowering.lower_blocks();
    lowering.lower_studies();
    lowering.report_unused_imports();
    (lowering.program, lowering.diagnostics)
}

struct Lowering<'l> {
    loaded: &'l Loaded,
    program: hir::Program,
    diagnostics: Vec<Diagnostic>,
    /// (file, item index) → item.
    item_ids: HashMap<(FileId, usize), hir::ItemRef>,
    /// Explicit imports: (file, name, span, used?).
    used_imports: Vec<(FileId, String, Span, bool)>,
    /// Per file: names a failed import would have brought, and whether a glob import failed.
    failed_imports: HashMap<FileId, (Vec<String>, bool)>,
    /// Values lowered for a block whose equation was dropped (see `Block::dropped`).
    dropped: Vec<hir::Expr>,
    /// How many "did you mean" searches were made.
    suggestions_made: usize,
}

/// Where an expression is being lowered.
#[derive(Clone, Copy)]
struct Context<'c> {
    file: FileId,
    /// The block whose locals are in scope.
    block: Option<hir::BlockId>,
    /// The loop variable of an instance-array comprehension.
    loop_var: Option<(&'c str, hir::LocalId)>,
    /// In a study: the block of `model`.
    study_model: Option<Option<hir::BlockId>>,
}

impl<'l> Lowering<'l> {
    fn files(&self) -> impl Iterator<Item = (FileId, &'l ast::File)> + 'l {
        self.loaded
            .files
            .iter()
            .enumerate()
            .map(|(index, file)| (FileId(index as u32), file))
    }

    fn duplicate(&mut self, name: &str, span: Span, previous: Span) {
        self.diagnostics.push(
            Diagnostic::new(
                Code::DuplicateDefinition,
                format!("`{name}` is declared twice"),
                span,
                "declared again here",
            )
            .with_label(previous, "first declared here")
            .with_help("rename one of them"),
        );
    }
}

/// An expression that stands for one that could not be resolved (already reported), so
/// that later stages skip it silently.
pub(super) fn error_expr(span: Span) -> hir::Expr {
    hir::Expr {
        kind: hir::ExprKind::Error,
        span,
    }
}
