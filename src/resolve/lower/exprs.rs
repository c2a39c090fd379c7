//! Lowering, phase 4: expressions — every name use bound.
//!
//! In: an `ast::Expr` and the [`Context`] it stands in. Out: a `hir::Expr` with every name
//! bound (local, loop variable, constant, child port, builtin call, `table()` column read
//! by the loader), or `hir::ExprKind::Error` after one diagnostic (never a cascade).

use crate::base::suggest::closest;
use crate::base::{Code, Diagnostic, FileId, Span};
use crate::resolve::Builtin;
use crate::resolve::hir;
use crate::resolve::load::{excerpt, plain_name};
use crate::syntax::ast::{self, Ident};

use super::studies::path_root_is_model;
use super::{Context, Lowering};

impl Lowering<'_> {
    pub(super) fn unknown_name(&mut self, name: &str, span: Span, context: Context) {
        let poisoned = context.block.is_some_and(|block| {
            self.program.blocks[block.index()]
                .poisoned
                .iter()
                .any(|lost| lost == name)
        });
        if poisoned || self.lost_to_import(context.file, name) {
            return;
        }
        // Suggestions cost a scan of the scope; a file full of unknown names gets them for
        // the first few hundred only.
        self.suggestions_made += 1;
        if self.suggestions_made > 200 {
            self.diagnostics.push(Diagnostic::new(
                Code::UnknownName,
                format!("unknown name `{name}`"),
                span,
                "not found in this scope",
            ));
            return;
        }
        let mut candidates: Vec<String> = Vec::new();
        if let Some(block) = context.block {
            let block = &self.program.blocks[block.index()];
            candidates.extend(
                block
                    .locals
                    .iter()
                    .filter(|local| local.kind != hir::LocalKind::LoopVar)
                    .map(|local| local.name.name.clone()),
            );
            candidates.extend(
                block
                    .instances
                    .iter()
                    .map(|instance| instance.name.name.clone()),
            );
        }
        if let Some((var, _)) = context.loop_var {
            candidates.push(var.to_string());
        }
        if let Some(scope) = self.program.scopes.get(context.file.0 as usize) {
            candidates.extend(scope.items.iter().map(|(name, _)| name.clone()));
        }
        if context.study_model.is_some() {
            candidates.push("model".to_string());
        }
        candidates.push("pi".to_string());
        candidates.push("time".to_string());
        let mut diagnostic = Diagnostic::new(
            Code::UnknownName,
            format!("unknown name `{name}`"),
            span,
            "not found in this scope",
        );
        if let Some(close) = closest(name, candidates.iter().map(String::as_str)) {
            diagnostic = diagnostic.with_help(format!("did you mean `{close}`?"));
        }
        self.diagnostics.push(diagnostic);
    }

    /// Lower an expression.
    pub(super) fn expr(&mut self, expr: &ast::Expr, context: Context) -> hir::Expr {
        let span = expr.span;
        let kind = match &expr.kind {
            ast::ExprKind::Number { value, integer } => hir::ExprKind::Number {
                value: *value,
                integer: *integer,
            },
            ast::ExprKind::Bool(value) => hir::ExprKind::Bool(*value),
            ast::ExprKind::Str(text) => hir::ExprKind::Str(text.clone()),
            ast::ExprKind::Name(name) => self.name(name, context),
            ast::ExprKind::Field { base, field } => self.field(expr, base, field, context),
            ast::ExprKind::Index { base, indices } => {
                if context.study_model.is_some() && path_root_is_model(base) {
                    return self.study_path(expr, context);
                }
                let base = self.expr(base, context);
                let indices = indices
                    .iter()
                    .map(|index| self.expr(index, context))
                    .collect();
                hir::ExprKind::Index {
                    base: Box::new(base),
                    indices,
                }
            }
            ast::ExprKind::Call { callee, args } => self.call(callee, args, span, context),
            ast::ExprKind::Unary { op, operand } => hir::ExprKind::Unary {
                op: *op,
                operand: Box::new(self.expr(operand, context)),
            },
            ast::ExprKind::Compare { op, lhs, rhs } => hir::ExprKind::Compare {
                op: *op,
                lhs: Box::new(self.expr(lhs, context)),
                rhs: Box::new(self.expr(rhs, context)),
            },
            ast::ExprKind::Chain { first, rest } => hir::ExprKind::Chain {
                first: Box::new(self.expr(first, context)),
                rest: rest
                    .iter()
                    .map(|(op, op_span, operand)| (*op, *op_span, self.expr(operand, context)))
                    .collect(),
            },
            ast::ExprKind::If {
                cond,
                then,
                otherwise,
            } => hir::ExprKind::If {
                cond: Box::new(self.expr(cond, context)),
                then: Box::new(self.expr(then, context)),
                otherwise: Box::new(self.expr(otherwise, context)),
            },
            ast::ExprKind::Vector(elements) => hir::ExprKind::Vector(
                elements
                    .iter()
                    .map(|element| self.expr(element, context))
                    .collect(),
            ),
            ast::ExprKind::Matrix(rows) => hir::ExprKind::Matrix(
                rows.iter()
                    .map(|row| {
                        row.iter()
                            .map(|element| self.expr(element, context))
                            .collect()
                    })
                    .collect(),
            ),
            ast::ExprKind::WithUnit { value, unit } => hir::ExprKind::WithUnit {
                value: Box::new(self.expr(value, context)),
                unit: unit.clone(),
            },
            ast::ExprKind::Paren(inner) => return self.expr(inner, context),
            ast::ExprKind::Comprehension { .. } => {
                self.diagnostics.push(
                    Diagnostic::new(Code::NotABlock, "an array comprehension must instantiate a block", span, "not an instance array")
                        .with_help("write `name = [Block(param = k) for k in 1..n]` as a statement of its own, with a block in scope"),
                );
                hir::ExprKind::Error
            }
            ast::ExprKind::Range { lo, hi } => hir::ExprKind::Range {
                lo: Box::new(self.expr(lo, context)),
                hi: Box::new(self.expr(hi, context)),
            },
            ast::ExprKind::Error => hir::ExprKind::Error,
        };
        hir::Expr { kind, span }
    }

    pub(super) fn name(&mut self, name: &Ident, context: Context) -> hir::ExprKind {
        if let Some((var, id)) = context.loop_var
            && var == name.name
        {
            if let Some(block) = context.block {
                self.program.references.push(hir::Reference {
                    span: name.span,
                    def: hir::Def::Local(block, id),
                });
            }
            return hir::ExprKind::Local(id);
        }
        if let Some(block) = context.block {
            if let Some(local) = self.program.blocks[block.index()].find_local(&name.name) {
                self.program.references.push(hir::Reference {
                    span: name.span,
                    def: hir::Def::Local(block, local),
                });
                return hir::ExprKind::Local(local);
            }
            if let Some(instance) = self.program.blocks[block.index()]
                .find_instance(&name.name)
                .map(hir::InstanceId::index)
            {
                self.program.references.push(hir::Reference {
                    span: name.span,
                    def: hir::Def::Instance(block, hir::InstanceId(instance as u32)),
                });
                self.diagnostics.push(
                    Diagnostic::new(
                        Code::TypeMismatch,
                        format!("`{}` is an instance, not a signal", name.name),
                        name.span,
                        "an instance",
                    )
                    .with_help(format!("use one of its outputs: `{}.port`", name.name)),
                );
                return hir::ExprKind::Error;
            }
        }
        if context.study_model.is_some() && name.name == "model" {
            self.diagnostics.push(
                Diagnostic::new(
                    Code::InvalidPath,
                    "`model` alone is not a signal",
                    name.span,
                    "name a signal of the model",
                )
                .with_help("write a path such as `model.pos` or `model.child.port`"),
            );
            return hir::ExprKind::Error;
        }
        match self.lookup_item(context.file, &name.name) {
            Some(hir::ItemRef::Const(id)) => {
                self.program.references.push(hir::Reference {
                    span: name.span,
                    def: hir::Def::Item(hir::ItemRef::Const(id)),
                });
                return hir::ExprKind::Const(id);
            }
            Some(hir::ItemRef::Study(id)) if context.study_model.is_some() => {
                self.program.references.push(hir::Reference {
                    span: name.span,
                    def: hir::Def::Item(hir::ItemRef::Study(id)),
                });
                return hir::ExprKind::Study(id);
            }
            Some(item) => {
                let what = match item {
                    hir::ItemRef::Block(_) => "a block",
                    hir::ItemRef::Study(_) => "a sim or dispersion",
                    hir::ItemRef::Const(_) => "a constant",
                };
                self.program.references.push(hir::Reference {
                    span: name.span,
                    def: hir::Def::Item(item),
                });
                self.diagnostics.push(Diagnostic::new(
                    Code::TypeMismatch,
                    format!("`{}` is {what}, not a value", name.name),
                    name.span,
                    "not a value",
                ));
                return hir::ExprKind::Error;
            }
            None => {}
        }
        if let Some(builtin) = Builtin::from_name(&name.name) {
            if builtin.is_value() {
                self.program.references.push(hir::Reference {
                    span: name.span,
                    def: hir::Def::Builtin(builtin),
                });
                return hir::ExprKind::BuiltinConst(builtin);
            }
            self.diagnostics.push(
                Diagnostic::new(
                    Code::TypeMismatch,
                    format!("`{}` is a function", name.name),
                    name.span,
                    "not a value",
                )
                .with_help(format!("call it: `{}(…)`", name.name)),
            );
            return hir::ExprKind::Error;
        }
        self.unknown_name(&name.name, name.span, context);
        hir::ExprKind::Error
    }

    pub(super) fn field(
        &mut self,
        whole: &ast::Expr,
        base: &ast::Expr,
        field: &Ident,
        context: Context,
    ) -> hir::ExprKind {
        if context.study_model.is_some() && path_root_is_model(base) {
            return self.study_path(whole, context).kind;
        }
        // `child.port` and `sats[k].port`
        if let Some(block) = context.block {
            let (base_name, index) = match &base.kind {
                ast::ExprKind::Name(name) => (Some(name), None),
                ast::ExprKind::Index {
                    base: inner,
                    indices,
                } if indices.len() == 1 => match &inner.kind {
                    ast::ExprKind::Name(name) => (Some(name), indices.first()),
                    _ => (None, None),
                },
                _ => (None, None),
            };
            if let Some(base_name) = base_name {
                let is_local = self.program.blocks[block.index()]
                    .find_local(&base_name.name)
                    .is_some()
                    || context
                        .loop_var
                        .is_some_and(|(var, _)| var == base_name.name);
                let instance = self.program.blocks[block.index()]
                    .find_instance(&base_name.name)
                    .map(hir::InstanceId::index);
                if let (false, Some(instance)) = (is_local, instance) {
                    let instance = hir::InstanceId(instance as u32);
                    self.program.references.push(hir::Reference {
                        span: base_name.span,
                        def: hir::Def::Instance(block, instance),
                    });
                    let index = index.map(|index| Box::new(self.expr(index, context)));
                    let Some(child) =
                        self.program.blocks[block.index()].instances[instance.index()].block
                    else {
                        return hir::ExprKind::Error;
                    };
                    return match self.child_port(child, field, &[hir::LocalKind::Output]) {
                        Some(port) => hir::ExprKind::InstancePort {
                            instance,
                            index,
                            port,
                        },
                        None => hir::ExprKind::Error,
                    };
                }
            }
        }
        let base = self.expr(base, context);
        hir::ExprKind::Field {
            base: Box::new(base),
            field: field.clone(),
        }
    }

    pub(super) fn call(
        &mut self,
        callee: &Ident,
        args: &[ast::Arg],
        span: Span,
        context: Context,
    ) -> hir::ExprKind {
        if callee.name == "table" && self.lookup_item(context.file, "table").is_none() {
            return self.table(args, span, context.file);
        }
        if let Some(builtin) =
            Builtin::from_name(&callee.name).filter(|builtin| !builtin.is_value())
            && self.lookup_item(context.file, &callee.name).is_none()
        {
            self.program.references.push(hir::Reference {
                span: callee.span,
                def: hir::Def::Builtin(builtin),
            });
            let mut lowered = Vec::new();
            for arg in args {
                if let Some(name) = &arg.name {
                    self.diagnostics.push(
                        Diagnostic::new(
                            Code::InvalidArgument,
                            format!("`{}` takes positional arguments", callee.name),
                            name.span,
                            "named argument",
                        )
                        .with_help(format!("remove `{} =`", name.name)),
                    );
                }
                lowered.push(self.expr(&arg.value, context));
            }
            return hir::ExprKind::Call {
                func: builtin,
                args: lowered,
                name_span: callee.span,
            };
        }
        if context.study_model.is_some() {
            // Study-level constructors (solvers, distributions) are checked by name later.
            let args = args
                .iter()
                .map(|arg| (arg.name.clone(), self.expr(&arg.value, context)))
                .collect();
            return hir::ExprKind::Apply {
                name: callee.clone(),
                args,
            };
        }
        match self.lookup_item(context.file, &callee.name) {
            Some(hir::ItemRef::Block(block)) => {
                self.program.references.push(hir::Reference {
                    span: callee.span,
                    def: hir::Def::Item(hir::ItemRef::Block(block)),
                });
                self.diagnostics.push(
                    Diagnostic::new(Code::NotABlock, format!("`{}` is a block, instantiated inside an expression", callee.name), span, "instantiation inside an expression")
                        .with_help(format!("instantiate it as a statement, `name = {}(…)`, and use its outputs as `name.port`", callee.name)),
                );
            }
            Some(item) => {
                self.program.references.push(hir::Reference {
                    span: callee.span,
                    def: hir::Def::Item(item),
                });
                self.diagnostics.push(Diagnostic::new(
                    Code::UnknownFunction,
                    format!("`{}` is not a function", callee.name),
                    callee.span,
                    "not callable",
                ));
            }
            None if self.lost_to_import(context.file, &callee.name) => {}
            None => {
                let candidates = Builtin::ALL
                    .iter()
                    .filter(|builtin| !builtin.is_value())
                    .map(|builtin| builtin.name());
                let mut diagnostic = Diagnostic::new(
                    Code::UnknownFunction,
                    format!("unknown function `{}`", callee.name),
                    callee.span,
                    "no such function or block",
                );
                if let Some(close) = closest(&callee.name, candidates) {
                    diagnostic = diagnostic.with_help(format!("did you mean `{close}`?"));
                }
                self.diagnostics.push(diagnostic);
            }
        }
        for arg in args {
            let lowered = self.expr(&arg.value, context);
            self.dropped.push(lowered);
        }
        hir::ExprKind::Error
    }

    /// `table("file.csv", "column")`: the column's numbers as a vector literal, read by the
    /// loader (R013 when the file cannot be read, R014 for a bad column).
    pub(super) fn table(&mut self, args: &[ast::Arg], span: Span, file: FileId) -> hir::ExprKind {
        let text = |arg: Option<&ast::Arg>| match arg.map(|arg| &arg.value.kind) {
            Some(ast::ExprKind::Str(text)) => Some(text.clone()),
            _ => None,
        };
        let (Some(path), Some(column), 2) = (text(args.first()), text(args.get(1)), args.len())
        else {
            self.diagnostics.push(
                Diagnostic::new(
                    Code::InvalidArgument,
                    "`table` takes a file name and a column name",
                    span,
                    "not `table(\"file.csv\", \"column\")`",
                )
                .with_help("e.g. `table(\"density.csv\", \"rho\") * 1 kg/m^3`"),
            );
            return hir::ExprKind::Error;
        };
        let path_span = args.first().map_or(span, |arg| arg.value.span);
        let column_span = args.get(1).map_or(span, |arg| arg.value.span);
        let table = match self.loaded.tables.get(&(file, path.clone())) {
            Some(Ok(table)) => table,
            Some(Err(message)) => {
                self.diagnostics.push(Diagnostic::new(
                    Code::TableUnreadable,
                    message.clone(),
                    path_span,
                    "this table",
                ));
                return hir::ExprKind::Error;
            }
            None => {
                self.diagnostics.push(Diagnostic::new(
                    Code::TableUnreadable,
                    format!("`{path}` was not loaded"),
                    path_span,
                    "this table",
                ));
                return hir::ExprKind::Error;
            }
        };
        let Some(index) = table.columns.iter().position(|name| *name == column) else {
            // The header is the file's text: its names are shown only when they are all
            // plain names, so that a file that is no table (a `/etc/…`) does not show its
            // first line.
            let plain = table.columns.iter().all(|name| plain_name(name));
            let mut diagnostic = Diagnostic::new(
                Code::TableColumn,
                format!("`{path}` has no column `{column}`"),
                column_span,
                "not a column",
            );
            let close = closest(&column, table.columns.iter().map(String::as_str));
            diagnostic = match close {
                Some(close) if plain => diagnostic.with_help(format!("did you mean `{close}`?")),
                _ if plain => {
                    diagnostic.with_help(format!("its columns: {}", table.columns.join(", ")))
                }
                _ => diagnostic.with_help(format!(
                    "its first line has {} cell(s), not all plain column names (not shown: is it a table?)",
                    table.columns.len()
                )),
            };
            self.diagnostics.push(diagnostic);
            return hir::ExprKind::Error;
        };
        let mut elements = Vec::with_capacity(table.rows.len());
        let mut numbers = Vec::with_capacity(table.rows.len());
        let mut lines = Vec::with_capacity(table.rows.len());
        for (line, cells) in &table.rows {
            let cell = cells.get(index).map_or("", String::as_str);
            match cell.parse::<f64>() {
                Ok(value) if value.is_finite() => {
                    elements.push(hir::Expr {
                        kind: hir::ExprKind::Number {
                            value,
                            integer: false,
                        },
                        span,
                    });
                    numbers.push(value);
                    lines.push(*line);
                }
                _ => {
                    self.diagnostics.push(Diagnostic::new(
                        Code::TableColumn,
                        format!(
                            "`{path}` line {line}: `{}` in column `{column}` is not a number",
                            excerpt(cell)
                        ),
                        column_span,
                        "this column",
                    ));
                    return hir::ExprKind::Error;
                }
            }
        }
        if elements.is_empty() {
            self.diagnostics.push(Diagnostic::new(
                Code::TableColumn,
                format!("`{path}` has no data rows"),
                path_span,
                "this table",
            ));
            return hir::ExprKind::Error;
        }
        self.program.tables.push(hir::TableColumn {
            span,
            path,
            column,
            numbers,
            lines,
        });
        hir::ExprKind::Vector(elements)
    }
}
