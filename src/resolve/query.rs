//! Queries on a resolved program for editors: which name is at a byte offset, where a
//! definition is written, every place a definition is named.
//!
//! In: a [`Program`] and byte offsets. Out: spans and [`Def`]s. Pure: no IO, no editor
//! types (positions in lines and UTF-16 columns are the language server's business).

use crate::base::{FileId, Span};

use super::hir::{Def, ItemRef, Program};

/// A name written at some place, and what it denotes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NameAt {
    /// Where the name is written.
    pub span: Span,
    /// What it denotes.
    pub def: Def,
    /// True when this is the declaration itself, not a use.
    pub is_declaration: bool,
}

/// The name (use or declaration) covering `offset` in `file`; an offset just after the
/// last character of a name still counts, as editors place the cursor there.
pub fn name_at(program: &Program, file: FileId, offset: u32) -> Option<NameAt> {
    let covers = |span: Span| span.file == file && span.start <= offset && offset <= span.end;
    let use_site = program
        .references
        .iter()
        .filter(|reference| covers(reference.span))
        .min_by_key(|reference| reference.span.len())
        .map(|reference| NameAt {
            span: reference.span,
            def: reference.def,
            is_declaration: false,
        });
    use_site.or_else(|| {
        declarations(program)
            .filter(|(span, _)| covers(*span))
            .min_by_key(|(span, _)| span.len())
            .map(|(span, def)| NameAt {
                span,
                def,
                is_declaration: true,
            })
    })
}

/// Where `def` is declared: the span of its name (`None` for built-ins).
pub fn declaration_span(program: &Program, def: Def) -> Option<Span> {
    match def {
        Def::Item(ItemRef::Block(block)) => program.blocks.get(block.index()).map(|b| b.name.span),
        Def::Item(ItemRef::Const(id)) => program.consts.get(id.index()).map(|c| c.name.span),
        Def::Item(ItemRef::Study(id)) => program.studies.get(id.index()).map(|s| s.name.span),
        Def::Local(block, local) => program
            .blocks
            .get(block.index())
            .and_then(|b| b.locals.get(local.index()))
            .map(|local| local.name.span),
        Def::Instance(block, instance) => program
            .blocks
            .get(block.index())
            .and_then(|b| b.instances.get(instance.index()))
            .map(|instance| instance.name.span),
        Def::Builtin(_) => None,
    }
}

/// Every use of `def`, in the order resolve recorded them (declaration not included).
pub fn uses_of(program: &Program, def: Def) -> impl Iterator<Item = Span> + '_ {
    program
        .references
        .iter()
        .filter(move |reference| reference.def == def)
        .map(|reference| reference.span)
}

/// Every declaration in the program with what it declares.
pub fn declarations(program: &Program) -> impl Iterator<Item = (Span, Def)> + '_ {
    let blocks = program
        .blocks
        .iter()
        .enumerate()
        .flat_map(|(index, block)| {
            let id = super::hir::BlockId(index as u32);
            let locals = block
                .locals
                .iter()
                .enumerate()
                .map(move |(local, declared)| {
                    (
                        declared.name.span,
                        Def::Local(id, super::hir::LocalId(local as u32)),
                    )
                });
            let instances = block
                .instances
                .iter()
                .enumerate()
                .map(move |(instance, declared)| {
                    (
                        declared.name.span,
                        Def::Instance(id, super::hir::InstanceId(instance as u32)),
                    )
                });
            std::iter::once((block.name.span, Def::Item(ItemRef::Block(id))))
                .chain(locals)
                .chain(instances)
        });
    let consts = program.consts.iter().enumerate().map(|(index, constant)| {
        (
            constant.name.span,
            Def::Item(ItemRef::Const(super::hir::ConstId(index as u32))),
        )
    });
    let studies = program.studies.iter().enumerate().map(|(index, study)| {
        (
            study.name.span,
            Def::Item(ItemRef::Study(super::hir::StudyId(index as u32))),
        )
    });
    blocks.chain(consts).chain(studies)
}
