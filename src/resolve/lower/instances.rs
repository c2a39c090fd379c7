//! Lowering, phase 3: instances — child blocks, their arguments and ports.
//!
//! In: a block's skeleton. Out: `hir::Instance`s with their block bound, arguments bound
//! to the child's params and inputs, instance arrays with their comprehension variable,
//! and the unknown-block, unknown-instance and unknown-port diagnostics with suggestions.

use std::collections::HashMap;

use crate::base::suggest::closest;
use crate::base::{Code, Diagnostic, FileId, Span};
use crate::resolve::Builtin;
use crate::resolve::hir;
use crate::syntax::ast::{self, Ident};

use super::studies::instantiation;
use super::{Context, Lowering};

impl Lowering<'_> {
    /// The names of the blocks in a file's scope (for suggestions).
    pub(super) fn block_names(&self, file: FileId) -> Vec<String> {
        self.program.scopes[file.0 as usize]
            .items
            .iter()
            .filter(|(_, item)| matches!(item, hir::ItemRef::Block(_)))
            .map(|(name, _)| name.clone())
            .collect()
    }

    pub(super) fn unknown_block(&mut self, callee: &Ident, target: &Ident, context: Context) {
        let file = context.file;
        if self.lost_to_import(file, &callee.name) {
            return;
        }
        if let Some(item) = self.program.scopes[file.0 as usize].get(&callee.name) {
            let what = match item {
                hir::ItemRef::Const(_) => "a constant",
                hir::ItemRef::Study(_) => "a sim or dispersion",
                hir::ItemRef::Block(_) => "a block",
            };
            self.diagnostics.push(
                Diagnostic::new(
                    Code::NotABlock,
                    format!("`{}` is {what}, not a block", callee.name),
                    callee.span,
                    "cannot be instantiated",
                )
                .with_help("instances are made from blocks: `name = Block(…)`"),
            );
            return;
        }
        if Builtin::from_name(&callee.name).is_some() {
            self.diagnostics.push(
                Diagnostic::new(Code::UnknownName, format!("`{}` is not declared", target.name), target.span, "not an output of this block")
                    .with_help(format!("to name a value, write `let {} = {}(…)`; to define an output, declare `out {}: <unit>`", target.name, callee.name, target.name)),
            );
            return;
        }
        let candidates = self.block_names(file);
        let mut diagnostic = Diagnostic::new(
            Code::UnknownName,
            format!("unknown block `{}`", callee.name),
            callee.span,
            "no block of this name in scope",
        );
        diagnostic = match closest(&callee.name, candidates.iter().map(String::as_str)) {
            Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
            None => diagnostic.with_help("define the block in this file or import it with `use`"),
        };
        self.diagnostics.push(diagnostic);
    }

    pub(super) fn unknown_instance(&mut self, block: hir::BlockId, name: &Ident) {
        if self.program.blocks[block.index()]
            .poisoned
            .contains(&name.name)
        {
            return;
        }
        let candidates: Vec<String> = self.program.blocks[block.index()]
            .instances
            .iter()
            .map(|instance| instance.name.name.clone())
            .collect();
        let is_local = self.program.blocks[block.index()]
            .find_local(&name.name)
            .is_some();
        let mut diagnostic = if is_local {
            Diagnostic::new(
                Code::NotAssignable,
                format!("`{}` is not an instance", name.name),
                name.span,
                "not an instance",
            )
            .with_help("only the inputs of child instances can be connected with `child.port = …`")
        } else {
            Diagnostic::new(
                Code::UnknownName,
                format!("no instance `{}` in this block", name.name),
                name.span,
                "unknown instance",
            )
        };
        if let Some(close) = closest(&name.name, candidates.iter().map(String::as_str)) {
            diagnostic = diagnostic.with_help(format!("did you mean `{close}`?"));
        }
        self.diagnostics.push(diagnostic);
    }

    /// A port of a child block, by name, among the given kinds.
    pub(super) fn child_port(
        &mut self,
        child: hir::BlockId,
        field: &Ident,
        kinds: &[hir::LocalKind],
    ) -> Option<hir::LocalId> {
        let child_block = &self.program.blocks[child.index()];
        if let Some(local) = child_block.find_local(&field.name) {
            if kinds.contains(&child_block.local(local).kind) {
                self.program.references.push(hir::Reference {
                    span: field.span,
                    def: hir::Def::Local(child, local),
                });
                return Some(local);
            }
            let kind = child_block.local(local).kind.with_article();
            let declared = child_block.local(local).name.span;
            let wanted = kinds
                .iter()
                .map(|kind| kind.with_article())
                .collect::<Vec<_>>()
                .join(" or ");
            self.diagnostics.push(
                Diagnostic::new(
                    Code::UnknownPort,
                    format!(
                        "`{}` of `{}` is {kind}, not {wanted}",
                        field.name, child_block.name.name
                    ),
                    field.span,
                    format!("not {wanted}"),
                )
                .with_label(declared, format!("declared as {kind} here")),
            );
            return None;
        }
        let candidates: Vec<&str> = child_block
            .locals
            .iter()
            .filter(|local| kinds.contains(&local.kind))
            .map(|local| local.name.name.as_str())
            .collect();
        let mut diagnostic = Diagnostic::new(
            Code::UnknownPort,
            format!("`{}` has no port `{}`", child_block.name.name, field.name),
            field.span,
            "unknown port",
        )
        .with_label(child_block.name.span, "block defined here");
        diagnostic = match closest(&field.name, candidates.iter().copied()) {
            Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
            None if !candidates.is_empty() => {
                diagnostic.with_help(format!("its ports are: {}", candidates.join(", ")))
            }
            None => diagnostic,
        };
        self.diagnostics.push(diagnostic);
        None
    }

    pub(super) fn lower_instance(
        &mut self,
        block: hir::BlockId,
        instance: hir::InstanceId,
        context: Context,
        value: &ast::Expr,
    ) {
        let Some((callee, args, comprehension)) = instantiation(value) else {
            return;
        };
        let Some(child) = self.program.blocks[block.index()].instances[instance.index()].block
        else {
            for arg in args {
                let lowered = self.expr(&arg.value, context);
                self.dropped.push(lowered);
            }
            return;
        };
        self.program.references.push(hir::Reference {
            span: callee.span,
            def: hir::Def::Item(hir::ItemRef::Block(child)),
        });
        self.lookup_item(context.file, &callee.name);
        let mut inner = context;
        if let Some((var, iter)) = comprehension {
            let iter = self.expr(iter, context);
            if let Some(spec) = self.program.blocks[block.index()].instances[instance.index()]
                .array
                .as_mut()
            {
                spec.iter = iter;
                inner.loop_var = Some((var.name.as_str(), spec.var));
            }
        }
        let args = self.instance_args(child, args, inner);
        self.program.blocks[block.index()].instances[instance.index()].args = args;
    }

    pub(super) fn instance_args(
        &mut self,
        child: hir::BlockId,
        args: &[ast::Arg],
        context: Context,
    ) -> Vec<hir::InstanceArg> {
        let mut lowered = Vec::new();
        let mut seen: HashMap<String, Span> = HashMap::new();
        for arg in args {
            let value = self.expr(&arg.value, context);
            let Some(name) = &arg.name else {
                self.diagnostics.push(
                    Diagnostic::new(
                        Code::UnknownArgument,
                        "arguments of a block must be named",
                        arg.value.span,
                        "unnamed argument",
                    )
                    .with_help("write `param = value` or `input = signal`"),
                );
                continue;
            };
            if let Some(previous) = seen.insert(name.name.clone(), name.span) {
                self.diagnostics.push(
                    Diagnostic::new(
                        Code::MultipleDrivers,
                        format!("`{}` is given twice", name.name),
                        name.span,
                        "given again here",
                    )
                    .with_label(previous, "first given here"),
                );
                continue;
            }
            let target = self.child_arg(child, name);
            lowered.push(hir::InstanceArg {
                name: name.clone(),
                target,
                value,
            });
        }
        lowered
    }

    pub(super) fn child_arg(&mut self, child: hir::BlockId, name: &Ident) -> Option<hir::LocalId> {
        let child_block = &self.program.blocks[child.index()];
        match child_block.find_local(&name.name) {
            Some(local)
                if matches!(
                    child_block.local(local).kind,
                    hir::LocalKind::Param | hir::LocalKind::Input
                ) =>
            {
                self.program.references.push(hir::Reference {
                    span: name.span,
                    def: hir::Def::Local(child, local),
                });
                Some(local)
            }
            found => {
                let candidates: Vec<&str> = child_block
                    .locals
                    .iter()
                    .filter(|local| {
                        matches!(local.kind, hir::LocalKind::Param | hir::LocalKind::Input)
                    })
                    .map(|local| local.name.name.as_str())
                    .collect();
                let message = match found {
                    Some(local) => format!(
                        "`{}` of `{}` is {}; only params and inputs can be given",
                        name.name,
                        child_block.name.name,
                        child_block.local(local).kind.with_article()
                    ),
                    None => format!(
                        "`{}` has no param or input `{}`",
                        child_block.name.name, name.name
                    ),
                };
                let mut diagnostic = Diagnostic::new(
                    Code::UnknownArgument,
                    message,
                    name.span,
                    "unknown argument",
                )
                .with_label(child_block.name.span, "block defined here");
                diagnostic = match closest(&name.name, candidates.iter().copied()) {
                    Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
                    None if !candidates.is_empty() => {
                        diagnostic.with_help(format!("it takes: {}", candidates.join(", ")))
                    }
                    None => diagnostic,
                };
                self.diagnostics.push(diagnostic);
                None
            }
        }
    }
}
