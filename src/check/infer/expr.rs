//! Typing expressions: literals, names, operators, indexing, `if`, vectors and matrices,
//! powers. In: an expression of the block (or study) being checked. Out: its type, `None`
//! after an error already reported. Calls of built-ins go to `call.rs`, signal paths to
//! `paths.rs`, comparisons of types to `unify.rs`. It folds only constants (exponents,
//! indices), never signals.

use super::{BlockChecker, Situation};
use crate::base::{Code, Diagnostic, Span};
use crate::check::consteval::{self, ConstEnv, Value, rational_of};
use crate::check::types::{MAX_ELEMENTS, Shape, Ty, read_type, show_ty, show_unit};
use crate::resolve::Builtin;
use crate::resolve::hir;
use crate::syntax::ast;
use crate::units::{Dimension, Rational, UnitTerm};

impl<'c> BlockChecker<'c> {
    /// Infer the type of an expression; `None` after an error (already reported).
    pub fn infer(&mut self, expr: &hir::Expr) -> Option<Ty> {
        match &expr.kind {
            hir::ExprKind::Number { .. } => Some(Ty::number()),
            hir::ExprKind::Bool(_) => Some(Ty::bool()),
            hir::ExprKind::Str(_) => Some(Ty {
                shape: Shape::Str,
                unit: UnitTerm::ONE,
            }),
            hir::ExprKind::Local(id) => self.local_type(*id),
            hir::ExprKind::Const(id) => self.const_type(*id),
            hir::ExprKind::BuiltinConst(Builtin::Time) => {
                Some(Ty::scalar(UnitTerm::known(Dimension::TIME)))
            }
            hir::ExprKind::BuiltinConst(_) => Some(Ty::number()),
            hir::ExprKind::InstancePort {
                instance,
                index,
                port,
            } => {
                self.check_instance_index(*instance, index.as_deref(), expr.span);
                self.instance_port_type(*instance, *port)
            }
            hir::ExprKind::Field { base, field } => {
                let base_ty = self.infer(base)?;
                self.field_of(base_ty, field)
            }
            hir::ExprKind::Index { base, indices } => self.index(base, indices),
            hir::ExprKind::Call {
                func,
                args,
                name_span,
            } => {
                let mut typed = Vec::with_capacity(args.len());
                for arg in args {
                    typed.push((self.infer(arg), arg.span));
                }
                self.call(*func, args, &typed, *name_span, expr.span)
            }
            hir::ExprKind::Unary { op, operand } => {
                let ty = self.infer(operand)?;
                match op {
                    ast::UnaryOp::Not => {
                        self.expect_bool(&ty, operand.span, Situation::Operator("not"));
                        Some(Ty::bool())
                    }
                    ast::UnaryOp::Neg | ast::UnaryOp::Plus => {
                        if !ty.shape.is_numeric() {
                            self.diagnostics.push(Diagnostic::new(
                                Code::TypeMismatch,
                                format!("cannot negate a {}", ty.shape),
                                operand.span,
                                "not a number",
                            ));
                            return None;
                        }
                        Some(ty)
                    }
                }
            }
            hir::ExprKind::Compare { op, lhs, rhs } => {
                let (left, right) = (self.infer(lhs), self.infer(rhs));
                let (left, right) = (left?, right?);
                let equality = matches!(op, ast::BinOp::Eq | ast::BinOp::Ne);
                let allowed =
                    left.shape == Shape::Scalar || (equality && left.shape == Shape::Bool);
                if !allowed || left.shape != right.shape {
                    let names = self.namer();
                    self.diagnostics.push(
                        Diagnostic::new(Code::TypeMismatch, format!("cannot compare {} with {}", show_ty(&left, &names), show_ty(&right, &names)), expr.span, "comparison")
                            .with_help("comparisons take two scalars of one unit (or two booleans for == and !=); compare components or norms of vectors"),
                    );
                    return Some(Ty::bool());
                }
                self.expect_unit(
                    &right.unit,
                    rhs.span,
                    &left.unit,
                    Some(lhs.span),
                    Situation::Operator(op.symbol()),
                );
                Some(Ty::bool())
            }
            hir::ExprKind::Chain { first, rest } => self.chain(first, rest),
            hir::ExprKind::If {
                cond,
                then,
                otherwise,
            } => {
                if let Some(cond_ty) = self.infer(cond) {
                    self.expect_bool(&cond_ty, cond.span, Situation::IfCondition);
                }
                let (then_ty, else_ty) = (self.infer(then), self.infer(otherwise));
                let (then_ty, else_ty) = (then_ty?, else_ty?);
                self.expect_ty(
                    &else_ty,
                    otherwise.span,
                    &then_ty,
                    Some(then.span),
                    Situation::ElseBranch,
                );
                Some(then_ty)
            }
            hir::ExprKind::Vector(elements) => self.vector(elements, expr.span),
            hir::ExprKind::Matrix(rows) => self.matrix(rows, expr.span),
            hir::ExprKind::WithUnit { value, unit } => {
                let ty = self.infer(value)?;
                let params = self
                    .block()
                    .map(|block| block.unit_params.as_slice())
                    .unwrap_or(&[]);
                let block = self.block();
                let program = self.cx.program;
                let is_name = |name: &str| {
                    block.is_some_and(|block| {
                        block.find_local(name).is_some()
                            || block
                                .instances
                                .iter()
                                .any(|instance| instance.name.name == name)
                    }) || program
                        .scopes
                        .iter()
                        .any(|scope| matches!(scope.get(name), Some(hir::ItemRef::Const(_))))
                };
                let read = crate::check::types::read_unit_in_scope(
                    unit,
                    params,
                    &is_name,
                    self.diagnostics,
                )?;
                if !ty.shape.is_numeric()
                    || !self
                        .solver
                        .resolve(&ty.unit)
                        .is_known()
                        .is_some_and(|d| d.is_none())
                {
                    let names = self.namer();
                    self.diagnostics.push(
                        Diagnostic::new(Code::UnitMismatch, format!("a unit can only be attached to a plain number, not to {}", show_ty(&self.resolve_ty(&ty), &names)), value.span, "already has a unit")
                            .with_help("to convert, divide by the unit: `x / (1 ft)` is x in feet; to scale, multiply: `2 * x`"),
                    );
                    return None;
                }
                Some(ty.with_unit(read.unit))
            }
            hir::ExprKind::Range { .. } => {
                self.diagnostics.push(
                    Diagnostic::new(
                        Code::TypeMismatch,
                        "a range is only allowed as the iterator of an instance array",
                        expr.span,
                        "not a value",
                    )
                    .with_help("write `sats = [Sat(k = i) for i in 1..n]`"),
                );
                None
            }
            hir::ExprKind::Path(_)
            | hir::ExprKind::Study(_)
            | hir::ExprKind::Apply { .. }
            | hir::ExprKind::Model(_) => self.infer_study_expr(expr),
            hir::ExprKind::Error => None,
        }
    }

    /// The component `.x`… of a value of type `base_ty`.
    pub(in crate::check) fn field_of(
        &mut self,
        base_ty: Ty,
        field: &crate::syntax::ast::Ident,
    ) -> Option<Ty> {
        let index = match (base_ty.shape, field.name.as_str()) {
            (Shape::Vector(n), "x") if n >= 1 => Some(0),
            (Shape::Vector(n), "y") if n >= 2 => Some(1),
            (Shape::Vector(n), "z") if n >= 3 => Some(2),
            (Shape::Vector(4), "w") => Some(3),
            (Shape::Quat, "x" | "y" | "z" | "w") => Some(0),
            _ => None,
        };
        if index.is_none() {
            let names = self.namer();
            let ty_text = show_ty(&self.resolve_ty(&base_ty), &names);
            self.diagnostics.push(
                Diagnostic::new(Code::InvalidField, format!("{ty_text} has no field `{}`", field.name), field.span, "no such field")
                    .with_help("vectors have `.x .y .z` (and `.w` for vec4 and quaternions); index others with `v[i]`"),
            );
            return None;
        }
        Some(Ty::scalar(base_ty.unit))
    }

    fn const_type(&mut self, id: hir::ConstId) -> Option<Ty> {
        let constant = self.cx.program.consts.get(id.index())?;
        let mut sink = Vec::new();
        if let Some(ty) = &constant.ty {
            return read_type(ty, &[], &mut sink);
        }
        self.cx.const_types.get(id.index()).cloned().flatten()
    }

    fn index(&mut self, base: &hir::Expr, indices: &[hir::Expr]) -> Option<Ty> {
        let base_ty = self.infer(base)?;
        self.index_shapes.insert(base.span, base_ty.shape);
        self.index_of(base_ty, base.span, indices)
    }

    /// Index a value of type `base_ty`.
    pub(in crate::check) fn index_of(
        &mut self,
        base_ty: Ty,
        base_span: Span,
        indices: &[hir::Expr],
    ) -> Option<Ty> {
        let mut values = Vec::new();
        for index in indices {
            let ty = self.infer(index);
            if let Some(ty) = ty {
                self.expect_ty(&ty, index.span, &Ty::number(), None, Situation::Index);
            }
            values.push(self.const_value(index).and_then(|value| value.scalar()));
            if let Some(block) = self.block()
                && !crate::check::constant::is_constant(self.cx.program, block, index)
            {
                self.not_constant(index.span, "an index");
            }
        }
        let dims: Vec<u32> = match (base_ty.shape, indices.len()) {
            (Shape::Vector(n), 1) => vec![n],
            (Shape::Quat, 1) => vec![4],
            (Shape::Matrix(r, c), 2) => vec![r, c],
            (Shape::Matrix(r, _), 1) => vec![r],
            (shape, count) => {
                self.diagnostics.push(
                    Diagnostic::new(Code::TypeMismatch, format!("a {shape} cannot take {count} index(es)"), base_span, "indexed here")
                        .with_help("vectors take one index `v[i]`, matrices two `m[i, j]` (or one for a row); indices start at 1"),
                );
                return None;
            }
        };
        for ((value, dim), index) in values.iter().zip(&dims).zip(indices) {
            if let Some(value) = value
                && (value.fract() != 0.0 || *value < 1.0 || *value > f64::from(*dim))
            {
                self.diagnostics.push(
                    Diagnostic::new(
                        Code::IndexOutOfRange,
                        format!("index {value} out of range 1..{dim}"),
                        index.span,
                        "out of range",
                    )
                    .with_help("indices start at 1 and must be whole numbers"),
                );
            }
        }
        match (base_ty.shape, indices.len()) {
            (Shape::Matrix(_, c), 1) => Some(Ty {
                shape: Shape::Vector(c),
                unit: base_ty.unit,
            }),
            _ => Some(Ty::scalar(base_ty.unit)),
        }
    }

    /// An index into an array of `length` elements (if known) must be a constant whole
    /// number in 1..=length.
    pub(in crate::check) fn check_element_index(
        &mut self,
        index: &hir::Expr,
        length: Option<u64>,
        what: &str,
    ) {
        let constant = self
            .block()
            .is_none_or(|block| crate::check::constant::is_constant(self.cx.program, block, index));
        if !constant {
            self.not_constant(index.span, "an index");
            return;
        }
        let Some(value) = consteval::whole_index(self.cx.program, self.block_id, index) else {
            return;
        };
        let upper = length.map(|n| n as f64).unwrap_or(f64::INFINITY);
        if value.fract() != 0.0 || value < 1.0 || value > upper {
            let range = match length {
                Some(n) => format!("1..{n}"),
                None => "1..".to_string(),
            };
            self.diagnostics.push(
                Diagnostic::new(
                    Code::IndexOutOfRange,
                    format!("index {value} out of range {range} of `{what}`"),
                    index.span,
                    "out of range",
                )
                .with_help("indices start at 1 and must be whole numbers"),
            );
        }
    }

    /// Report (T010) a value that folds, before the run, to something that is not a finite
    /// number, at the expression where that began; values that depend on params or signals
    /// are not folded here.
    pub(in crate::check) fn check_finite(&mut self, expr: &hir::Expr) {
        let (_, fault) = consteval::eval_traced(
            expr,
            ConstEnv {
                program: self.cx.program,
                block: self.block_id,
                locals: None,
            },
        );
        if let Some(fault) = fault {
            self.diagnostics.push(fault.diagnostic(expr.span));
        }
    }

    /// Fold a constant expression in this block's scope (params unknown).
    pub fn const_value(&self, expr: &hir::Expr) -> Option<Value> {
        consteval::eval(
            expr,
            ConstEnv {
                program: self.cx.program,
                block: self.block_id,
                locals: None,
            },
        )
    }

    fn vector(&mut self, elements: &[hir::Expr], span: Span) -> Option<Ty> {
        if elements.is_empty() {
            self.diagnostics.push(Diagnostic::new(
                Code::TypeMismatch,
                "empty vector",
                span,
                "no elements",
            ));
            return None;
        }
        if elements.len() as u64 > MAX_ELEMENTS {
            self.diagnostics.push(
                Diagnostic::new(
                    Code::ShapeTooLarge,
                    format!("vector of {} elements", elements.len()),
                    span,
                    "too large",
                )
                .with_help(format!(
                    "vectors hold at most {MAX_ELEMENTS} elements; load large tables from a file"
                )),
            );
            return None;
        }
        let mut first: Option<(Ty, Span)> = None;
        let mut ok = true;
        for element in elements {
            let Some(ty) = self.infer(element) else {
                ok = false;
                continue;
            };
            match &first {
                None => {
                    if !matches!(ty.shape, Shape::Scalar | Shape::Vector(_)) {
                        self.diagnostics.push(Diagnostic::new(
                            Code::TypeMismatch,
                            format!("vector elements must be numbers, found {}", ty.shape),
                            element.span,
                            "not a number",
                        ));
                        return None;
                    }
                    first = Some((ty, element.span));
                }
                Some((first_ty, first_span)) => {
                    let (first_ty, first_span) = (first_ty.clone(), *first_span);
                    ok &= if ty.shape == first_ty.shape {
                        self.expect_unit(
                            &ty.unit,
                            element.span,
                            &first_ty.unit,
                            Some(first_span),
                            Situation::VectorElement,
                        )
                    } else {
                        self.expect_ty(
                            &ty,
                            element.span,
                            &first_ty,
                            Some(first_span),
                            Situation::VectorElement,
                        )
                    };
                }
            }
        }
        let (ty, _) = first?;
        if !ok {
            return None;
        }
        let count = elements.len() as u32;
        match ty.shape {
            Shape::Vector(n) => {
                if u64::from(n) * u64::from(count) > MAX_ELEMENTS {
                    self.diagnostics.push(Diagnostic::new(
                        Code::ShapeTooLarge,
                        "matrix too large",
                        span,
                        "too large",
                    ));
                    return None;
                }
                Some(Ty {
                    shape: Shape::Matrix(count, n),
                    unit: ty.unit,
                })
            }
            _ => Some(Ty {
                shape: Shape::Vector(count),
                unit: ty.unit,
            }),
        }
    }

    fn matrix(&mut self, rows: &[Vec<hir::Expr>], span: Span) -> Option<Ty> {
        let columns = rows.first().map(Vec::len).unwrap_or(0);
        let elements = rows.len() as u64 * columns as u64;
        if elements > MAX_ELEMENTS {
            self.diagnostics.push(Diagnostic::new(
                Code::ShapeTooLarge,
                format!("matrix of {elements} elements"),
                span,
                "too large",
            ));
            return None;
        }
        let mut unit: Option<(UnitTerm, Span)> = None;
        let mut ok = true;
        for row in rows {
            if row.len() != columns {
                self.diagnostics.push(Diagnostic::new(
                    Code::TypeMismatch,
                    format!("matrix rows differ in length: {} and {columns}", row.len()),
                    span,
                    "ragged matrix",
                ));
                return None;
            }
            for element in row {
                let Some(ty) = self.infer(element) else {
                    ok = false;
                    continue;
                };
                if ty.shape != Shape::Scalar {
                    self.diagnostics.push(Diagnostic::new(
                        Code::TypeMismatch,
                        format!("matrix elements must be scalars, found {}", ty.shape),
                        element.span,
                        "not a scalar",
                    ));
                    ok = false;
                    continue;
                }
                match &unit {
                    None => unit = Some((ty.unit, element.span)),
                    Some((first, first_span)) => {
                        let (first, first_span) = (first.clone(), *first_span);
                        ok &= self.expect_unit(
                            &ty.unit,
                            element.span,
                            &first,
                            Some(first_span),
                            Situation::MatrixElement,
                        );
                    }
                }
            }
        }
        let (unit, _) = unit?;
        ok.then_some(Ty {
            shape: Shape::Matrix(rows.len() as u32, columns as u32),
            unit,
        })
    }

    fn chain(&mut self, first: &hir::Expr, rest: &[(ast::BinOp, Span, hir::Expr)]) -> Option<Ty> {
        if rest
            .first()
            .is_some_and(|(op, _, _)| *op == ast::BinOp::Pow)
        {
            return self.power_chain(first, rest);
        }
        let mut acc = self.infer(first);
        let mut acc_span = first.span;
        for (op, op_span, operand) in rest {
            let right = self.infer(operand);
            acc = match (acc, right) {
                (Some(left), Some(right)) => {
                    self.binary(*op, *op_span, left, acc_span, right, operand.span)
                }
                _ => None,
            };
            acc_span = acc_span.to(operand.span);
        }
        acc
    }

    fn binary(
        &mut self,
        op: ast::BinOp,
        op_span: Span,
        left: Ty,
        left_span: Span,
        right: Ty,
        right_span: Span,
    ) -> Option<Ty> {
        let names_text =
            |checker: &Self, ty: &Ty| show_ty(&checker.resolve_ty(ty), &checker.namer());
        match op {
            ast::BinOp::And | ast::BinOp::Or => {
                self.expect_bool(&left, left_span, Situation::Operator(op.symbol()));
                self.expect_bool(&right, right_span, Situation::Operator(op.symbol()));
                Some(Ty::bool())
            }
            ast::BinOp::Add | ast::BinOp::Sub => {
                if !left.shape.is_numeric() || left.shape != right.shape {
                    let (l, r) = (names_text(self, &left), names_text(self, &right));
                    self.diagnostics.push(
                        Diagnostic::new(
                            Code::TypeMismatch,
                            format!(
                                "cannot {} {r} {} {l}",
                                if op == ast::BinOp::Add {
                                    "add"
                                } else {
                                    "subtract"
                                },
                                if op == ast::BinOp::Add { "to" } else { "from" }
                            ),
                            op_span,
                            "here",
                        )
                        .with_label(left_span, format!("this is {l}"))
                        .with_label(right_span, format!("this is {r}")),
                    );
                    return None;
                }
                let ok = self.expect_unit(
                    &right.unit,
                    right_span,
                    &left.unit,
                    Some(left_span),
                    Situation::Operator(op.symbol()),
                );
                ok.then_some(left)
            }
            ast::BinOp::Mul | ast::BinOp::Div => {
                let unit = if op == ast::BinOp::Mul {
                    left.unit.checked_mul(&right.unit)
                } else {
                    left.unit.checked_div(&right.unit)
                };
                let Some(unit) = unit else {
                    self.diagnostics.push(Diagnostic::new(
                        Code::UnitOverflow,
                        "unit exponent out of range",
                        op_span,
                        "here",
                    ));
                    return None;
                };
                let shape = match (op, left.shape, right.shape) {
                    (_, Shape::Scalar, Shape::Scalar) => Some(Shape::Scalar),
                    (ast::BinOp::Mul, Shape::Scalar, shape) if shape.is_numeric() => Some(shape),
                    (_, shape, Shape::Scalar) if shape.is_numeric() => Some(shape),
                    (ast::BinOp::Mul, Shape::Matrix(r, k), Shape::Vector(n)) if k == n => {
                        Some(Shape::Vector(r))
                    }
                    (ast::BinOp::Mul, Shape::Matrix(r, k), Shape::Matrix(n, c)) if k == n => {
                        Some(Shape::Matrix(r, c))
                    }
                    _ => None,
                };
                match shape {
                    Some(shape) => Some(Ty { shape, unit }),
                    None => {
                        let (l, r) = (names_text(self, &left), names_text(self, &right));
                        let help = match (left.shape, right.shape) {
                            (Shape::Vector(_), Shape::Vector(_)) => {
                                "use `dot(a, b)` or `cross(a, b)`; element-wise products are not defined"
                            }
                            (Shape::Quat, Shape::Quat) => "compose rotations with `qmul(a, b)`",
                            _ => {
                                "matrix products need matching inner sizes; division is only by a scalar"
                            }
                        };
                        self.diagnostics.push(
                            Diagnostic::new(
                                Code::TypeMismatch,
                                format!(
                                    "cannot {} {l} by {r}",
                                    if op == ast::BinOp::Mul {
                                        "multiply"
                                    } else {
                                        "divide"
                                    }
                                ),
                                op_span,
                                "here",
                            )
                            .with_label(left_span, format!("this is {l}"))
                            .with_label(right_span, format!("this is {r}"))
                            .with_help(help),
                        );
                        None
                    }
                }
            }
            _ => None,
        }
    }

    /// `a ^ b ^ c`, grouped from the right.
    fn power_chain(
        &mut self,
        first: &hir::Expr,
        rest: &[(ast::BinOp, Span, hir::Expr)],
    ) -> Option<Ty> {
        let mut operands: Vec<&hir::Expr> = vec![first];
        operands.extend(rest.iter().map(|(_, _, operand)| operand));
        let types: Vec<Option<Ty>> = operands.iter().map(|operand| self.infer(operand)).collect();
        // The exponent of operand i is the whole chain after it; it is constant when every
        // operand after i is.
        let values: Vec<Option<f64>> = operands
            .iter()
            .map(|operand| self.const_value(operand).and_then(|value| value.scalar()))
            .collect();
        let mut result = types.last().cloned().flatten();
        let mut exponent_value = values.last().copied().flatten();
        let mut exponent_span = operands
            .last()
            .map(|operand| operand.span)
            .unwrap_or(first.span);
        for index in (0..operands.len() - 1).rev() {
            let base_ty = types[index].clone();
            let (Some(base), Some(exponent)) = (base_ty, result.clone()) else {
                result = None;
                exponent_value = None;
                continue;
            };
            result = self.power(
                &base,
                operands[index].span,
                &exponent,
                exponent_span,
                exponent_value,
            );
            exponent_value = match (values[index], exponent_value) {
                (Some(base), Some(exponent)) => Some(base.powf(exponent)),
                _ => None,
            };
            exponent_span = operands[index].span.to(exponent_span);
        }
        result
    }

    fn power(
        &mut self,
        base: &Ty,
        base_span: Span,
        exponent: &Ty,
        exponent_span: Span,
        exponent_value: Option<f64>,
    ) -> Option<Ty> {
        if base.shape != Shape::Scalar || exponent.shape != Shape::Scalar {
            self.diagnostics.push(
                Diagnostic::new(
                    Code::TypeMismatch,
                    "`^` takes scalars",
                    base_span.to(exponent_span),
                    "not scalars",
                )
                .with_help("for the squared norm of a vector write `dot(v, v)`"),
            );
            return None;
        }
        self.expect_unit(
            &exponent.unit,
            exponent_span,
            &UnitTerm::ONE,
            None,
            Situation::Exponent,
        );
        let base_unit = self.solver.resolve(&base.unit);
        if base_unit.is_known().is_some_and(|d| d.is_none()) {
            return Some(Ty::number());
        }
        let Some((num, den)) = exponent_value.and_then(rational_of) else {
            let names = self.namer();
            self.diagnostics.push(
                Diagnostic::new(
                    Code::ExponentNotConstant,
                    format!(
                        "the exponent of a value in {} must be a constant number",
                        show_unit(&base_unit, &names)
                    ),
                    exponent_span,
                    "not constant",
                )
                .with_label(
                    base_span,
                    format!("this is in {}", show_unit(&base_unit, &names)),
                )
                .with_help("make the base dimensionless first, e.g. `(x / 1 m)^k`"),
            );
            return None;
        };
        let unit = Rational::new(num, den).and_then(|exponent| base.unit.checked_pow(exponent));
        match unit {
            Some(unit) => Some(Ty::scalar(unit)),
            None => {
                self.diagnostics.push(Diagnostic::new(
                    Code::UnitOverflow,
                    "unit exponent out of range",
                    exponent_span,
                    "here",
                ));
                None
            }
        }
    }
}
