//! Lowering, phase 1: scopes and imports.
//!
//! In: the loaded files. Out: the arenas allocated (an id for every block, constant and
//! study of every file), each file's scope (its own items, its `use`s, the stdlib), the
//! names a failed import would have brought (poisoned, so they are not reported twice) and,
//! at the end, the unused imports. It binds no expression.

use std::collections::HashMap;

use crate::base::suggest::closest;
use crate::base::{Code, Diagnostic, FileId};
use crate::resolve::hir;
use crate::syntax::ast::{self, Ident};

use super::Lowering;
use super::error_expr;

impl Lowering<'_> {
    pub(super) fn allocate(&mut self) {
        for (file_id, file) in self.files() {
            for (index, item) in file.items.iter().enumerate() {
                let item_ref = match item {
                    ast::Item::Block(block) => {
                        self.program.blocks.push(hir::Block {
                            name: block.name.clone(),
                            file: file_id,
                            doc: block.doc.clone(),
                            native: block.native,
                            unit_params: block.unit_params.clone(),
                            locals: Vec::new(),
                            instances: Vec::new(),
                            equations: Vec::new(),
                            dropped: Vec::new(),
                            has_syntax_errors: false,
                            poisoned: Vec::new(),
                            local_index: HashMap::new(),
                            instance_index: HashMap::new(),
                            span: block.span,
                        });
                        hir::ItemRef::Block(hir::BlockId(self.program.blocks.len() as u32 - 1))
                    }
                    ast::Item::Const(constant) => {
                        self.program.consts.push(hir::Const {
                            name: constant.name.clone(),
                            doc: constant.doc.clone(),
                            ty: constant.ty.clone(),
                            value: error_expr(constant.value.span),
                            span: constant.span,
                        });
                        hir::ItemRef::Const(hir::ConstId(self.program.consts.len() as u32 - 1))
                    }
                    ast::Item::Study(study) => {
                        self.program.studies.push(hir::Study {
                            kind: study.kind,
                            name: study.name.clone(),
                            file: file_id,
                            doc: study.doc.clone(),
                            stmts: Vec::new(),
                            span: study.span,
                        });
                        hir::ItemRef::Study(hir::StudyId(self.program.studies.len() as u32 - 1))
                    }
                    ast::Item::Use(_) | ast::Item::Error(_) => continue,
                };
                self.item_ids.insert((file_id, index), item_ref);
            }
        }
    }

    /// `use` items that loaded nothing: the names they would have brought are poisoned.
    pub(super) fn note_failed_imports(&mut self) {
        for (file_id, file) in self.files() {
            for (index, item) in file.items.iter().enumerate() {
                let ast::Item::Use(use_item) = item else {
                    continue;
                };
                let loaded = self.loaded.imports[file_id.0 as usize]
                    .iter()
                    .any(|(item_index, _)| *item_index == index);
                if loaded {
                    continue;
                }
                let entry = self.failed_imports.entry(file_id).or_default();
                match &use_item.names {
                    ast::UseNames::All => entry.1 = true,
                    ast::UseNames::Some(names) => {
                        entry.0.extend(names.iter().map(|name| name.name.clone()))
                    }
                }
            }
        }
    }

    /// True when `name` may have come from an import that failed (already reported).
    pub(super) fn lost_to_import(&self, file: FileId, name: &str) -> bool {
        self.failed_imports.get(&file).is_some_and(|(names, glob)| {
            names.iter().any(|lost| lost == name)
                || (*glob && name.chars().next().is_some_and(char::is_uppercase))
        })
    }

    pub(super) fn item_name(&self, item: hir::ItemRef) -> &Ident {
        match item {
            hir::ItemRef::Block(id) => &self.program.blocks[id.index()].name,
            hir::ItemRef::Const(id) => &self.program.consts[id.index()].name,
            hir::ItemRef::Study(id) => &self.program.studies[id.index()].name,
        }
    }

    /// Items a file defines itself, in order.
    pub(super) fn own_items(&self, file: FileId) -> Vec<hir::ItemRef> {
        let count = self.loaded.files[file.0 as usize].items.len();
        (0..count)
            .filter_map(|index| self.item_ids.get(&(file, index)).copied())
            .collect()
    }

    pub(super) fn build_scopes(&mut self) {
        let file_count = self.loaded.files.len();
        self.program.scopes = vec![hir::FileScope::default(); file_count];
        for index in 0..file_count {
            let file = FileId(index as u32);
            let mut scope: Vec<(String, hir::ItemRef)> = Vec::new();
            // Name → position in `scope`; the scans would be quadratic in big files.
            let mut positions: HashMap<String, usize> = HashMap::new();
            for item in self.own_items(file) {
                let name = self.item_name(item).clone();
                if let Some(position) = positions.get(&name.name) {
                    let previous = scope[*position].1;
                    let previous_span = self.item_name(previous).span;
                    self.diagnostics.push(
                        Diagnostic::new(
                            Code::DuplicateDefinition,
                            format!("`{}` is defined twice", name.name),
                            name.span,
                            "defined again here",
                        )
                        .with_label(previous_span, "first defined here")
                        .with_help("rename one of them"),
                    );
                    continue;
                }
                positions.insert(name.name.clone(), scope.len());
                scope.push((name.name.clone(), item));
            }
            let own_count = scope.len();
            let mut globbed: Vec<(String, hir::ItemRef)> = Vec::new();
            let mut globbed_names: std::collections::HashSet<String> =
                std::collections::HashSet::new();
            for &(item_index, target) in &self.loaded.imports[index] {
                let ast::Item::Use(use_item) = &self.loaded.files[index].items[item_index] else {
                    continue;
                };
                let target_items = self.own_items(target);
                let target_index: HashMap<String, hir::ItemRef> = target_items
                    .iter()
                    .map(|item| (self.item_name(*item).name.clone(), *item))
                    .collect();
                match &use_item.names {
                    ast::UseNames::All => {
                        for item in target_items {
                            let name = self.item_name(item).name.clone();
                            if !positions.contains_key(&name) && globbed_names.insert(name.clone())
                            {
                                globbed.push((name, item));
                            }
                        }
                    }
                    ast::UseNames::Some(names) => {
                        for wanted in names {
                            let Some(item) = target_index.get(wanted.name.as_str()).copied() else {
                                let candidates: Vec<String> = target_items
                                    .iter()
                                    .map(|item| self.item_name(*item).name.clone())
                                    .collect();
                                let source_name = match self.loaded.sources.get(target) {
                                    Some(source) => match &source.origin {
                                        crate::base::SourceOrigin::Stdlib(module) => module.clone(),
                                        _ => source.name.clone(),
                                    },
                                    None => String::new(),
                                };
                                self.failed_imports
                                    .entry(file)
                                    .or_default()
                                    .0
                                    .push(wanted.name.clone());
                                let mut diagnostic = Diagnostic::new(
                                    Code::UnknownItem,
                                    format!("`{source_name}` has no item `{}`", wanted.name),
                                    wanted.span,
                                    "not defined there",
                                );
                                if let Some(close) =
                                    closest(&wanted.name, candidates.iter().map(String::as_str))
                                {
                                    diagnostic =
                                        diagnostic.with_help(format!("did you mean `{close}`?"));
                                }
                                self.diagnostics.push(diagnostic);
                                continue;
                            };
                            if let Some(position) = positions.get(&wanted.name).copied() {
                                let (_, previous) = scope[position];
                                if previous == item {
                                    continue;
                                }
                                let previous_span = if position < own_count {
                                    self.item_name(previous).span
                                } else {
                                    wanted.span
                                };
                                self.diagnostics.push(
                                    Diagnostic::new(
                                        Code::DuplicateDefinition,
                                        format!("`{}` is defined twice", wanted.name),
                                        wanted.span,
                                        "imported here",
                                    )
                                    .with_label(previous_span, "already defined here")
                                    .with_help("rename one of them, or import only one"),
                                );
                                continue;
                            }
                            self.program.references.push(hir::Reference {
                                span: wanted.span,
                                def: hir::Def::Item(item),
                            });
                            self.used_imports
                                .push((file, wanted.name.clone(), wanted.span, false));
                            positions.insert(wanted.name.clone(), scope.len());
                            scope.push((wanted.name.clone(), item));
                        }
                    }
                }
            }
            // Names defined or imported explicitly win over glob imports.
            scope.extend(
                globbed
                    .into_iter()
                    .filter(|(name, _)| !positions.contains_key(name)),
            );
            self.program.scopes[index] = hir::FileScope::new(scope);
        }
    }

    pub(super) fn lookup_item(&mut self, file: FileId, name: &str) -> Option<hir::ItemRef> {
        let item = self.program.scopes.get(file.0 as usize)?.get(name)?;
        for import in self.used_imports.iter_mut() {
            if import.0 == file && import.1 == name {
                import.3 = true;
            }
        }
        Some(item)
    }

    pub(super) fn report_unused_imports(&mut self) {
        for (file, name, span, used) in std::mem::take(&mut self.used_imports) {
            let is_root = self.loaded.roots.contains(&file);
            if !used && is_root {
                self.diagnostics.push(
                    Diagnostic::new(
                        Code::UnusedImport,
                        format!("unused import `{name}`"),
                        span,
                        "never used",
                    )
                    .with_help("remove it from the `use`"),
                );
            }
        }
    }
}
