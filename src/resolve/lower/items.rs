//! Lowering, phase 2: items — block skeletons, constants and block bodies.
//!
//! In: the scopes of phase 1. Out: every block's declared names and instances (its
//! skeleton, made for every block before any body, so a body can name a port of a block
//! declared later), then constants and each block's statements lowered: equations with
//! their targets, `der`, `warn`, feedthrough declarations. Names inside expressions are
//! bound by `exprs.rs`, instances by `instances.rs`.

use std::collections::HashMap;

use crate::base::suggest::closest;
use crate::base::{Code, Diagnostic, FileId, Span};
use crate::resolve::hir;
use crate::syntax::ast::{self, Ident};

use super::error_expr;
use super::studies::instantiation;
use super::{Context, Lowering};

impl Lowering<'_> {
    /// Pass 1 for every block: declared names and instances, without expressions.
    pub(super) fn build_skeletons(&mut self) {
        for (file_id, file) in self.files() {
            for (index, item) in file.items.iter().enumerate() {
                let ast::Item::Block(block) = item else {
                    continue;
                };
                let Some(hir::ItemRef::Block(id)) = self.item_ids.get(&(file_id, index)).copied()
                else {
                    continue;
                };
                self.skeleton(id, file_id, block);
            }
        }
    }

    pub(super) fn skeleton(&mut self, id: hir::BlockId, file: FileId, block: &ast::Block) {
        let mut locals: Vec<hir::Local> = Vec::new();
        let mut instances: Vec<hir::Instance> = Vec::new();
        let mut seen: HashMap<String, Span> = HashMap::new();
        for unit_param in &block.unit_params {
            if let Some(previous) = seen.insert(unit_param.name.clone(), unit_param.span) {
                self.duplicate(&unit_param.name, unit_param.span, previous);
            }
        }
        seen.clear();
        let mut has_syntax_errors = false;
        let mut poisoned: Vec<String> = Vec::new();
        for stmt in &block.body {
            match stmt {
                ast::Stmt::Decl(decl) => {
                    if let Some(previous) = seen.insert(decl.name.name.clone(), decl.name.span) {
                        self.duplicate(&decl.name.name, decl.name.span, previous);
                        continue;
                    }
                    let kind = match decl.kind {
                        ast::DeclKind::Param => hir::LocalKind::Param,
                        ast::DeclKind::Input => hir::LocalKind::Input,
                        ast::DeclKind::Output => hir::LocalKind::Output,
                        ast::DeclKind::State => hir::LocalKind::State,
                        ast::DeclKind::Let => hir::LocalKind::Let,
                    };
                    if block.native
                        && !matches!(
                            kind,
                            hir::LocalKind::Param | hir::LocalKind::Input | hir::LocalKind::Output
                        )
                    {
                        self.diagnostics.push(
                            Diagnostic::new(Code::NativeBody, format!("`{}` in a native block", decl.kind.keyword()), decl.span, "not allowed in a native block")
                                .with_help("a native block declares only params and ports; its behaviour is implemented in Rust"),
                        );
                    }
                    locals.push(hir::Local {
                        name: decl.name.clone(),
                        kind,
                        doc: decl.doc.clone(),
                        ty: decl.ty.clone(),
                        value: None,
                        feedthrough: None,
                        span: decl.span,
                    });
                }
                ast::Stmt::Assign {
                    target,
                    value,
                    doc,
                    span,
                } => {
                    let ast::ExprKind::Name(name) = &target.kind else {
                        continue;
                    };
                    let Some((block_name, _, comprehension)) = instantiation(value) else {
                        continue;
                    };
                    let child = match self
                        .program
                        .scopes
                        .get(file.0 as usize)
                        .and_then(|scope| scope.get(&block_name.name))
                    {
                        Some(hir::ItemRef::Block(child)) => Some(child),
                        // A block a failed import would have brought: an instance of an
                        // unknown block, so that its uses stay silent.
                        None if self.lost_to_import(file, &block_name.name) => None,
                        _ => continue,
                    };
                    if let Some(previous) = seen.insert(name.name.clone(), name.span) {
                        self.duplicate(&name.name, name.span, previous);
                        continue;
                    }
                    let array = comprehension.map(|(var, _)| {
                        locals.push(hir::Local {
                            name: var.clone(),
                            kind: hir::LocalKind::LoopVar,
                            doc: ast::Doc::default(),
                            ty: None,
                            value: None,
                            feedthrough: None,
                            span: var.span,
                        });
                        hir::ArraySpec {
                            var: hir::LocalId(locals.len() as u32 - 1),
                            iter: error_expr(var.span),
                        }
                    });
                    instances.push(hir::Instance {
                        name: name.clone(),
                        doc: doc.clone(),
                        block: child,
                        block_name: block_name.clone(),
                        args: Vec::new(),
                        array,
                        span: *span,
                    });
                }
                ast::Stmt::Error(span) => {
                    has_syntax_errors = true;
                    let text = self
                        .loaded
                        .sources
                        .get(file)
                        .map(|source| source.slice(*span).to_string())
                        .unwrap_or_default();
                    poisoned.extend(lost_declaration(&text));
                }
                ast::Stmt::Der { .. } | ast::Stmt::Warn { .. } => {}
            }
            has_syntax_errors |= stmt_has_error_expr(stmt);
        }
        let target = &mut self.program.blocks[id.index()];
        target.locals = locals;
        target.instances = instances;
        target.has_syntax_errors = has_syntax_errors;
        target.poisoned = poisoned;
        target.index_names();
    }

    pub(super) fn lower_consts(&mut self) {
        for (file_id, file) in self.files() {
            for (index, item) in file.items.iter().enumerate() {
                let ast::Item::Const(constant) = item else {
                    continue;
                };
                let Some(hir::ItemRef::Const(id)) = self.item_ids.get(&(file_id, index)).copied()
                else {
                    continue;
                };
                let context = Context {
                    file: file_id,
                    block: None,
                    loop_var: None,
                    study_model: None,
                };
                let value = self.expr(&constant.value, context);
                self.program.consts[id.index()].value = value;
            }
        }
    }

    pub(super) fn lower_blocks(&mut self) {
        for (file_id, file) in self.files() {
            for (index, item) in file.items.iter().enumerate() {
                let ast::Item::Block(block) = item else {
                    continue;
                };
                let Some(hir::ItemRef::Block(id)) = self.item_ids.get(&(file_id, index)).copied()
                else {
                    continue;
                };
                self.lower_block(id, file_id, block);
            }
        }
    }

    pub(super) fn lower_block(&mut self, id: hir::BlockId, file: FileId, block: &ast::Block) {
        let context = Context {
            file,
            block: Some(id),
            loop_var: None,
            study_model: None,
        };
        let mut equations = Vec::new();
        for stmt in &block.body {
            match stmt {
                ast::Stmt::Decl(decl) => {
                    let Some(local_id) =
                        self.program.blocks[id.index()].find_local(&decl.name.name)
                    else {
                        continue;
                    };
                    if self.program.blocks[id.index()].locals[local_id.index()].span != decl.span {
                        continue; // a duplicate, already reported
                    }
                    let value = decl.value.as_ref().map(|value| self.expr(value, context));
                    let feedthrough = decl
                        .feedthrough
                        .as_ref()
                        .map(|names| self.feedthrough(id, block.native, decl, names));
                    let local = &mut self.program.blocks[id.index()].locals[local_id.index()];
                    local.value = value;
                    local.feedthrough = feedthrough;
                }
                ast::Stmt::Der { state, value, span } => {
                    let value = self.expr(value, context);
                    match self.program.blocks[id.index()].find_local(&state.name) {
                        Some(local_id)
                            if self.program.blocks[id.index()].local(local_id).kind
                                == hir::LocalKind::State =>
                        {
                            self.program.references.push(hir::Reference {
                                span: state.span,
                                def: hir::Def::Local(id, local_id),
                            });
                            equations.push(hir::Equation {
                                target: hir::Target::Der(local_id),
                                value,
                                span: *span,
                            });
                        }
                        Some(local_id) => {
                            let local = self.program.blocks[id.index()].local(local_id);
                            let (kind, declared) = (local.kind.with_article(), local.name.span);
                            self.diagnostics.push(
                                Diagnostic::new(
                                    Code::DerivativeOfNonState,
                                    format!("`{}` is {kind}, not a state", state.name),
                                    state.span,
                                    "not a state",
                                )
                                .with_label(declared, format!("declared as {kind} here"))
                                .with_help(format!(
                                    "declare it as `state {}: <unit> = <initial value>`",
                                    state.name
                                )),
                            );
                        }
                        None => self.unknown_name(&state.name, state.span, context),
                    }
                }
                ast::Stmt::Assign {
                    target,
                    value,
                    span,
                    ..
                } => {
                    if block.native {
                        self.diagnostics.push(
                            Diagnostic::new(Code::NativeBody, "equation in a native block", *span, "not allowed in a native block")
                                .with_help("a native block declares only params and ports; its behaviour is implemented in Rust"),
                        );
                        continue;
                    }
                    if let Some(equation) = self.assignment(id, context, target, value, *span) {
                        equations.push(equation);
                    }
                }
                ast::Stmt::Warn {
                    key,
                    cond,
                    message,
                    span,
                } => {
                    let text = match message.as_ref().map(|message| &message.kind) {
                        Some(ast::ExprKind::Str(text)) => Some(text.clone()),
                        _ => None,
                    };
                    if key.name == "warn" && text.is_none() {
                        let at = message.as_ref().map_or(*span, |message| message.span);
                        self.diagnostics.push(
                            Diagnostic::new(
                                Code::UnknownStatement,
                                "`warn when` needs a message",
                                at,
                                if message.is_some() {
                                    "not a string literal"
                                } else {
                                    "no message after the condition"
                                },
                            )
                            .with_help("say what is wrong and what the block does about it: `warn when alt > 86 km, \"above the table: clamped\"`"),
                        );
                        continue;
                    }
                    let (true, Some(text)) = (key.name == "warn", text) else {
                        self.diagnostics.push(
                            Diagnostic::new(
                                Code::UnknownStatement,
                                format!("`{} when …` is not a block statement", key.name),
                                *span,
                                "not `warn when cond, \"message\"`",
                            )
                            .with_help("a block may say `warn when alt > 86 km, \"above the table: clamped\"`; a sim says `stop when …`"),
                        );
                        continue;
                    };
                    if block.native {
                        self.diagnostics.push(
                            Diagnostic::new(Code::NativeBody, "warning in a native block", *span, "not allowed in a native block")
                                .with_help("a native block declares only params and ports; its behaviour is implemented in Rust"),
                        );
                        continue;
                    }
                    let value = self.expr(cond, context);
                    equations.push(hir::Equation {
                        target: hir::Target::Warn(text),
                        value,
                        span: *span,
                    });
                }
                ast::Stmt::Error(_) => {}
            }
        }
        self.program.blocks[id.index()].equations = equations;
        self.program.blocks[id.index()].dropped = std::mem::take(&mut self.dropped);
    }

    pub(super) fn feedthrough(
        &mut self,
        block: hir::BlockId,
        native: bool,
        decl: &ast::Decl,
        names: &[Ident],
    ) -> Vec<hir::LocalId> {
        if !native || decl.kind != ast::DeclKind::Output {
            self.diagnostics.push(
                Diagnostic::new(
                    Code::NativeBody,
                    "`from [...]` outside a native block's output",
                    decl.span,
                    "only for outputs of native blocks",
                )
                .with_help("the feedthrough of ordinary blocks is computed from their equations"),
            );
            return Vec::new();
        }
        let mut inputs = Vec::new();
        for name in names {
            let found = self.program.blocks[block.index()].find_local(&name.name);
            match found {
                Some(local)
                    if self.program.blocks[block.index()].local(local).kind
                        == hir::LocalKind::Input =>
                {
                    self.program.references.push(hir::Reference {
                        span: name.span,
                        def: hir::Def::Local(block, local),
                    });
                    inputs.push(local);
                }
                _ => {
                    let candidates: Vec<String> = self.program.blocks[block.index()]
                        .locals_of(hir::LocalKind::Input)
                        .map(|(_, l)| l.name.name.clone())
                        .collect();
                    let mut diagnostic = Diagnostic::new(
                        Code::UnknownName,
                        format!("no input `{}`", name.name),
                        name.span,
                        "not an input of this block",
                    );
                    if let Some(close) = closest(&name.name, candidates.iter().map(String::as_str))
                    {
                        diagnostic = diagnostic.with_help(format!("did you mean `{close}`?"));
                    }
                    self.diagnostics.push(diagnostic);
                }
            }
        }
        inputs
    }

    pub(super) fn assignment(
        &mut self,
        id: hir::BlockId,
        context: Context,
        target: &ast::Expr,
        value: &ast::Expr,
        span: Span,
    ) -> Option<hir::Equation> {
        // An instance statement: `name = Block(...)` or `name = [Block(...) for k in ...]`.
        if let ast::ExprKind::Name(name) = &target.kind {
            let block = &self.program.blocks[id.index()];
            let instance_index = block
                .find_instance(&name.name)
                .map(hir::InstanceId::index)
                .filter(|index| block.instances[*index].span == span);
            if let Some(instance_index) = instance_index {
                self.lower_instance(id, hir::InstanceId(instance_index as u32), context, value);
                return None;
            }
            if instantiation(value).is_some_and(|(callee, _, _)| {
                matches!(
                    self.program.scopes[context.file.0 as usize].get(&callee.name),
                    Some(hir::ItemRef::Block(_))
                )
            }) {
                return None; // a duplicate instance name, already reported
            }
            let is_local = self.program.blocks[id.index()]
                .find_local(&name.name)
                .is_some();
            if let (false, Some((callee, args, _))) = (is_local, instantiation(value)) {
                self.unknown_block(callee, name, context);
                for arg in args {
                    let lowered = self.expr(&arg.value, context);
                    self.dropped.push(lowered);
                }
                return None;
            }
            let value = self.expr(value, context);
            return match self.program.blocks[id.index()].find_local(&name.name) {
                Some(local_id) => {
                    let local = self.program.blocks[id.index()].local(local_id);
                    self.program.references.push(hir::Reference {
                        span: name.span,
                        def: hir::Def::Local(id, local_id),
                    });
                    if local.kind == hir::LocalKind::Output {
                        Some(hir::Equation {
                            target: hir::Target::Output(local_id),
                            value,
                            span,
                        })
                    } else {
                        let (kind, declared) = (local.kind, local.name.span);
                        let help = match kind {
                            hir::LocalKind::State => format!(
                                "states are defined by their derivative: `der {} = …`",
                                name.name
                            ),
                            hir::LocalKind::Let => {
                                format!("a let is defined once: `let {} = …`", name.name)
                            }
                            hir::LocalKind::Input => {
                                "inputs are driven from outside the block".to_string()
                            }
                            hir::LocalKind::Param => {
                                "params are constant; set them where the block is instantiated"
                                    .to_string()
                            }
                            _ => "only outputs and child inputs can be assigned".to_string(),
                        };
                        self.diagnostics.push(
                            Diagnostic::new(
                                Code::NotAssignable,
                                format!("cannot assign to {} `{}`", kind.describe(), name.name),
                                name.span,
                                "assigned here",
                            )
                            .with_label(
                                declared,
                                format!("declared as {} here", kind.with_article()),
                            )
                            .with_help(help),
                        );
                        None
                    }
                }
                None => {
                    self.unknown_name(&name.name, name.span, context);
                    None
                }
            };
        }
        // A connection: `child.u = …` or `sats[k].u = …`.
        if let ast::ExprKind::Field { base, field } = &target.kind {
            let (base_name, index) = match &base.kind {
                ast::ExprKind::Name(name) => (Some(name), None),
                ast::ExprKind::Index {
                    base: inner,
                    indices,
                } => match &inner.kind {
                    ast::ExprKind::Name(name) if indices.len() == 1 => {
                        (Some(name), indices.first())
                    }
                    _ => (None, None),
                },
                _ => (None, None),
            };
            if let Some(base_name) = base_name {
                let value = self.expr(value, context);
                let instance = self.program.blocks[id.index()]
                    .find_instance(&base_name.name)
                    .map(hir::InstanceId::index);
                let Some(instance) = instance.map(|index| hir::InstanceId(index as u32)) else {
                    self.unknown_instance(id, base_name);
                    self.dropped.push(value);
                    return None;
                };
                self.program.references.push(hir::Reference {
                    span: base_name.span,
                    def: hir::Def::Instance(id, instance),
                });
                let index = index.map(|index| Box::new(self.expr(index, context)));
                let child = self.program.blocks[id.index()].instances[instance.index()].block;
                let Some(port) =
                    child.and_then(|child| self.child_port(child, field, &[hir::LocalKind::Input]))
                else {
                    self.dropped.push(value);
                    return None;
                };
                return Some(hir::Equation {
                    target: hir::Target::InstanceInput {
                        instance,
                        index,
                        port,
                        span: target.span,
                    },
                    value,
                    span,
                });
            }
        }
        self.diagnostics.push(
            Diagnostic::new(Code::NotAssignable, "this cannot be assigned", target.span, "not an output or a child input")
                .with_help("the left side of an equation is an output (`y = …`), a child input (`child.u = …`) or an instance (`child = Block(…)`)"),
        );
        let lowered = self.expr(value, context);
        self.dropped.push(lowered);
        None
    }
}

/// The name a statement lost to a syntax error would have declared: `let a = 3 +` → `a`.
pub(super) fn lost_declaration(text: &str) -> Option<String> {
    let code: String = text
        .lines()
        .filter(|line| !line.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    let mut words = code
        .split(|c: char| !(c.is_alphanumeric() || c == '_'))
        .filter(|word| !word.is_empty());
    let first = words.next()?;
    if matches!(first, "param" | "in" | "out" | "let" | "state") {
        return words.next().map(str::to_string);
    }
    let rest = code.trim_start().strip_prefix(first)?.trim_start();
    (rest.starts_with('=') && !rest.starts_with("==")).then(|| first.to_string())
}

/// True when a statement holds an expression the parser gave up on.
pub(super) fn stmt_has_error_expr(stmt: &ast::Stmt) -> bool {
    let mut stack: Vec<&ast::Expr> = match stmt {
        ast::Stmt::Decl(decl) => decl.value.iter().collect(),
        ast::Stmt::Der { value, .. } => vec![value],
        ast::Stmt::Assign { target, value, .. } => vec![target, value],
        ast::Stmt::Warn { cond, message, .. } => std::iter::once(cond).chain(message).collect(),
        ast::Stmt::Error(_) => return true,
    };
    while let Some(expr) = stack.pop() {
        if matches!(expr.kind, ast::ExprKind::Error) {
            return true;
        }
        expr.for_each_child(&mut |child| stack.push(child));
    }
    false
}
