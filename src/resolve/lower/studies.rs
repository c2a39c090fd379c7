//! Lowering, phase 5: studies — sims and dispersions.
//!
//! In: the `sim` and `dispersion` items. Out: `hir::Study`s with `model = Block(args)`
//! instantiated, `sim = name` bound, and signal paths (`model.a.b[2].x`) walked through
//! the instance hierarchy of the model's block as `hir::SignalPath`s.

use std::collections::HashMap;

use crate::base::suggest::closest;
use crate::base::{Code, Diagnostic, FileId};
use crate::resolve::hir;
use crate::syntax::ast::{self, Ident, StudyKind};

use super::error_expr;
use super::{Context, Lowering};

impl<'l> Lowering<'l> {
    /// `model.a.b[2].c.x`: walk instances from the model's block, then the signal, then
    /// components.
    pub(super) fn study_path(&mut self, expr: &ast::Expr, context: Context) -> hir::Expr {
        let span = expr.span;
        let Some(Some(root)) = context.study_model else {
            return error_expr(span); // no model: reported once by the study itself
        };
        let mut steps: Vec<&ast::Expr> = Vec::new();
        let mut cursor = expr;
        loop {
            match &cursor.kind {
                ast::ExprKind::Field { base, .. } | ast::ExprKind::Index { base, .. } => {
                    steps.push(cursor);
                    cursor = base;
                }
                ast::ExprKind::Paren(inner) => cursor = inner,
                _ => break,
            }
        }
        steps.reverse();
        let mut current = root;
        let mut path = hir::SignalPath {
            root,
            instances: Vec::new(),
            signal: None,
            components: Vec::new(),
            text: String::new(),
        };
        let mut iter = steps.into_iter().peekable();
        while let Some(step) = iter.next() {
            if path.signal.is_some() {
                // Components after the signal.
                let component = match &step.kind {
                    ast::ExprKind::Field { field, .. } => hir::Expr {
                        kind: hir::ExprKind::Field {
                            base: Box::new(error_expr(span)),
                            field: field.clone(),
                        },
                        span: step.span,
                    },
                    ast::ExprKind::Index { indices, .. } => {
                        let indices = indices
                            .iter()
                            .map(|index| {
                                self.expr(
                                    index,
                                    Context {
                                        block: None,
                                        loop_var: None,
                                        ..context
                                    },
                                )
                            })
                            .collect();
                        hir::Expr {
                            kind: hir::ExprKind::Index {
                                base: Box::new(error_expr(span)),
                                indices,
                            },
                            span: step.span,
                        }
                    }
                    _ => continue,
                };
                path.text.push_str(&component_text(step));
                path.components.push(component);
                continue;
            }
            let ast::ExprKind::Field { field, .. } = &step.kind else {
                self.diagnostics.push(Diagnostic::new(
                    Code::InvalidPath,
                    "an index must follow an instance array or a signal",
                    step.span,
                    "unexpected index",
                ));
                return error_expr(span);
            };
            let block = &self.program.blocks[current.index()];
            if let Some(instance) = block.find_instance(&field.name).map(hir::InstanceId::index) {
                let instance_id = hir::InstanceId(instance as u32);
                self.program.references.push(hir::Reference {
                    span: field.span,
                    def: hir::Def::Instance(current, instance_id),
                });
                let is_array = block.instances[instance].array.is_some();
                let child = block.instances[instance].block;
                let mut index = None;
                if !path.text.is_empty() {
                    path.text.push('.');
                }
                path.text.push_str(&field.name);
                if is_array {
                    if let Some(next) = iter.peek()
                        && let ast::ExprKind::Index { indices, .. } = &next.kind
                    {
                        if let Some(first) = indices.first() {
                            index = Some(self.expr(
                                first,
                                Context {
                                    block: None,
                                    loop_var: None,
                                    ..context
                                },
                            ));
                            path.text.push_str(&component_text(next));
                        }
                        iter.next();
                    }
                    if index.is_none() {
                        self.diagnostics.push(
                            Diagnostic::new(
                                Code::InvalidPath,
                                format!("`{}` is an array of instances", field.name),
                                field.span,
                                "needs an index",
                            )
                            .with_help(format!("name one element: `{}[1]`", field.name)),
                        );
                        return error_expr(span);
                    }
                }
                path.instances.push(hir::PathInstance {
                    parent: current,
                    instance: instance_id,
                    index,
                });
                let Some(child) = child else {
                    return error_expr(span);
                };
                current = child;
                continue;
            }
            if let Some(local) = block.find_local(&field.name) {
                self.program.references.push(hir::Reference {
                    span: field.span,
                    def: hir::Def::Local(current, local),
                });
                if !path.text.is_empty() {
                    path.text.push('.');
                }
                path.text.push_str(&field.name);
                path.signal = Some((current, local));
                continue;
            }
            let mut candidates: Vec<&str> = block
                .instances
                .iter()
                .map(|instance| instance.name.name.as_str())
                .collect();
            candidates.extend(
                block
                    .locals
                    .iter()
                    .filter(|local| local.kind != hir::LocalKind::LoopVar)
                    .map(|local| local.name.name.as_str()),
            );
            let mut diagnostic = Diagnostic::new(
                Code::InvalidPath,
                format!(
                    "`{}` has no signal or instance `{}`",
                    block.name.name, field.name
                ),
                field.span,
                "not found",
            )
            .with_label(block.name.span, "block defined here");
            if let Some(close) = closest(&field.name, candidates.iter().copied()) {
                diagnostic = diagnostic.with_help(format!("did you mean `{close}`?"));
            }
            self.diagnostics.push(diagnostic);
            return error_expr(span);
        }
        hir::Expr {
            kind: hir::ExprKind::Path(path),
            span,
        }
    }

    pub(super) fn lower_studies(&mut self) {
        // First the model block of every sim, so that dispersions can use their sim's.
        let mut models: HashMap<hir::StudyId, Option<hir::BlockId>> = HashMap::new();
        let mut study_asts: Vec<(hir::StudyId, FileId, &'l ast::Study)> = Vec::new();
        for (file_id, file) in self.files() {
            for (index, item) in file.items.iter().enumerate() {
                let ast::Item::Study(study) = item else {
                    continue;
                };
                let Some(hir::ItemRef::Study(id)) = self.item_ids.get(&(file_id, index)).copied()
                else {
                    continue;
                };
                study_asts.push((id, file_id, study));
            }
        }
        for &(id, file, study) in &study_asts {
            if study.kind != StudyKind::Sim {
                continue;
            }
            let model = study.body.iter().find_map(|stmt| match stmt {
                ast::StudyStmt::Setting { key, value, .. } if key.name == "model" => Some(value),
                _ => None,
            });
            let block = model.and_then(instantiation).and_then(|(callee, _, _)| {
                match self.program.scopes[file.0 as usize].get(&callee.name) {
                    Some(hir::ItemRef::Block(block)) => Some(block),
                    _ => None,
                }
            });
            models.insert(id, block);
        }
        for &(id, file, study) in &study_asts {
            let model = match study.kind {
                StudyKind::Sim => models.get(&id).copied().flatten(),
                StudyKind::Dispersion => study
                    .body
                    .iter()
                    .find_map(|stmt| match stmt {
                        ast::StudyStmt::Setting { key, value, .. } if key.name == "sim" => {
                            match &value.kind {
                                ast::ExprKind::Name(name) => {
                                    match self.program.scopes[file.0 as usize].get(&name.name) {
                                        Some(hir::ItemRef::Study(sim)) => Some(sim),
                                        _ => None,
                                    }
                                }
                                _ => None,
                            }
                        }
                        _ => None,
                    })
                    .and_then(|sim| models.get(&sim).copied().flatten()),
            };
            let context = Context {
                file,
                block: None,
                loop_var: None,
                study_model: Some(model),
            };
            let mut stmts = Vec::new();
            for stmt in &study.body {
                let lowered = match stmt {
                    ast::StudyStmt::Setting { key, value, span }
                        if key.name == "model" && study.kind == StudyKind::Sim =>
                    {
                        let value = self.model(value, context);
                        hir::StudyStmt::Setting {
                            key: key.clone(),
                            value,
                            span: *span,
                        }
                    }
                    ast::StudyStmt::Setting { key, value, span }
                        if key.name == "sim" && study.kind == StudyKind::Dispersion =>
                    {
                        hir::StudyStmt::Setting {
                            key: key.clone(),
                            value: self.sim_reference(value, file),
                            span: *span,
                        }
                    }
                    ast::StudyStmt::Setting { key, value, span } => hir::StudyStmt::Setting {
                        key: key.clone(),
                        value: self.expr(value, context),
                        span: *span,
                    },
                    ast::StudyStmt::When { key, cond, span } => hir::StudyStmt::When {
                        key: key.clone(),
                        cond: self.expr(cond, context),
                        span: *span,
                    },
                    ast::StudyStmt::Directive {
                        key,
                        entries,
                        every,
                        span,
                    } => hir::StudyStmt::Directive {
                        key: key.clone(),
                        entries: entries
                            .iter()
                            .map(|entry| hir::LogEntry {
                                path: self.expr(&entry.path, context),
                                alias: entry.alias.clone(),
                                unit: entry.unit.clone(),
                                span: entry.span,
                            })
                            .collect(),
                        every: every.as_ref().map(|every| self.expr(every, context)),
                        span: *span,
                    },
                    ast::StudyStmt::Vary {
                        key,
                        target,
                        dist,
                        span,
                    } => hir::StudyStmt::Vary {
                        key: key.clone(),
                        target: self.expr(target, context),
                        dist: self.expr(dist, context),
                        span: *span,
                    },
                    ast::StudyStmt::Error(_) => continue,
                };
                stmts.push(lowered);
            }
            self.program.studies[id.index()].stmts = stmts;
        }
    }

    /// `sim = name` of a dispersion: a sim in scope, else S004.
    pub(super) fn sim_reference(&mut self, value: &ast::Expr, file: FileId) -> hir::Expr {
        let span = value.span;
        let ast::ExprKind::Name(name) = &value.kind else {
            self.diagnostics.push(
                Diagnostic::new(
                    Code::UnknownSim,
                    "`sim` must name a sim",
                    span,
                    "not a sim name",
                )
                .with_help("write `sim = name` with a `sim name { … }` in scope"),
            );
            return error_expr(span);
        };
        if let Some(hir::ItemRef::Study(id)) = self.lookup_item(file, &name.name)
            && self.program.studies[id.index()].kind == StudyKind::Sim
        {
            self.program.references.push(hir::Reference {
                span: name.span,
                def: hir::Def::Item(hir::ItemRef::Study(id)),
            });
            return hir::Expr {
                kind: hir::ExprKind::Study(id),
                span,
            };
        }
        let sims: Vec<String> = self.program.scopes[file.0 as usize]
            .items
            .iter()
            .filter(|(_, item)| matches!(item, hir::ItemRef::Study(id) if self.program.studies[id.index()].kind == StudyKind::Sim))
            .map(|(name, _)| name.clone())
            .collect();
        let mut diagnostic = Diagnostic::new(
            Code::UnknownSim,
            format!("no sim `{}` in scope", name.name),
            name.span,
            "not a sim",
        );
        diagnostic = match closest(&name.name, sims.iter().map(String::as_str)) {
            Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
            None if sims.is_empty() => {
                diagnostic.with_help("define a `sim name { … }` in this file or import it")
            }
            None => diagnostic.with_help(format!("the sims in scope: {}", sims.join(", "))),
        };
        self.diagnostics.push(diagnostic);
        error_expr(span)
    }

    /// `model = Block(args)` of a sim.
    pub(super) fn model(&mut self, value: &ast::Expr, context: Context) -> hir::Expr {
        let span = value.span;
        let Some((callee, args, None)) = instantiation(value) else {
            self.diagnostics.push(
                Diagnostic::new(
                    Code::NotABlock,
                    "the model must instantiate a block",
                    span,
                    "not an instantiation",
                )
                .with_help("write `model = Block(param = value, …)`"),
            );
            return error_expr(span);
        };
        let Some(hir::ItemRef::Block(block)) = self.lookup_item(context.file, &callee.name) else {
            let candidates = self.block_names(context.file);
            let mut diagnostic = Diagnostic::new(
                Code::NotABlock,
                format!("no block `{}` in scope", callee.name),
                callee.span,
                "not a block",
            );
            if let Some(close) = closest(&callee.name, candidates.iter().map(String::as_str)) {
                diagnostic = diagnostic.with_help(format!("did you mean `{close}`?"));
            }
            self.diagnostics.push(diagnostic);
            return error_expr(span);
        };
        self.program.references.push(hir::Reference {
            span: callee.span,
            def: hir::Def::Item(hir::ItemRef::Block(block)),
        });
        let arg_context = Context {
            study_model: Some(None),
            ..context
        };
        let args = self.instance_args(block, args, arg_context);
        let instance = hir::Instance {
            name: Ident {
                name: "model".to_string(),
                span,
            },
            doc: ast::Doc::default(),
            block: Some(block),
            block_name: callee.clone(),
            args,
            array: None,
            span,
        };
        hir::Expr {
            kind: hir::ExprKind::Model(Box::new(instance)),
            span,
        }
    }
}

/// `Block(args)` or `[Block(args) for var in iter]`.
/// The parts of an instantiation: block name, arguments, comprehension (variable, iterator).
pub(super) type Instantiation<'a> = (
    &'a Ident,
    &'a [ast::Arg],
    Option<(&'a Ident, &'a ast::Expr)>,
);

pub(super) fn instantiation(value: &ast::Expr) -> Option<Instantiation<'_>> {
    match &value.kind {
        ast::ExprKind::Call { callee, args } => Some((callee, args, None)),
        ast::ExprKind::Comprehension { body, var, iter } => match &body.kind {
            ast::ExprKind::Call { callee, args } => Some((callee, args, Some((var, iter)))),
            _ => None,
        },
        ast::ExprKind::Paren(inner) => instantiation(inner),
        _ => None,
    }
}

pub(super) fn path_root_is_model(expr: &ast::Expr) -> bool {
    match &expr.kind {
        ast::ExprKind::Name(name) => name.name == "model",
        ast::ExprKind::Field { base, .. } | ast::ExprKind::Index { base, .. } => {
            path_root_is_model(base)
        }
        ast::ExprKind::Paren(inner) => path_root_is_model(inner),
        _ => false,
    }
}

pub(super) fn component_text(step: &ast::Expr) -> String {
    match &step.kind {
        ast::ExprKind::Field { field, .. } => format!(".{}", field.name),
        ast::ExprKind::Index { indices, .. } => {
            let parts: Vec<String> = indices
                .iter()
                .map(|index| match index.kind {
                    ast::ExprKind::Number { value, .. } => format!("{value}"),
                    _ => "?".to_string(),
                })
                .collect();
            format!("[{}]", parts.join(","))
        }
        _ => String::new(),
    }
}
