//! Expressions: a hir expression of a node's block lowered to a [`FlatExpr`] over slots,
//! with params and loop variables replaced by their folded values, units converted to SI
//! at literals, instance ports and study paths turned into the slots they name.
//!
//! In: an expression and the node it belongs to (slots allocated, for signals). Out: its
//! flat form, or `None` when it has none (E009 through `required`). Its recursion must
//! follow the source's nesting (bounded by the lexer), never a run's length: a `Chain` is
//! lowered by a loop. What it builds is deeper than the source — a run becomes nested
//! binary operations, and a param's flat form is copied into each use — so every
//! equation passes through `bounded`, which refuses (E005) what is deeper than
//! `MAX_FLAT_DEPTH`.

use super::{Lowering, MAX_FLAT_DEPTH};
use crate::base::{Code, Diagnostic, Span};
use crate::check::consteval::{self, ConstEnv, Value};
use crate::check::types::{Shape, read_unit};
use crate::elab::flat::{FlatExpr, SlotRange};
use crate::resolve::{Builtin, hir};
use crate::syntax::ast;

impl<'p> Lowering<'p> {
    /// A constant flat expression from a constant hir expression (folded where possible).
    pub(super) fn constant_expr(
        &mut self,
        expr: &hir::Expr,
        node: Option<usize>,
    ) -> Option<FlatExpr> {
        let (block, values): (_, &[Option<Value>]) = match node {
            Some(node) => (Some(self.nodes[node].block), self.param_values(node)),
            None => (None, &[]),
        };
        let env = ConstEnv {
            program: self.program,
            block,
            locals: node.map(|_| values),
        };
        if let Some(value) = consteval::eval(expr, env) {
            return Some(match value {
                Value::Scalar(x) => FlatExpr::Const(vec![x], Shape::Scalar),
                Value::Bool(b) => FlatExpr::Const(vec![f64::from(u8::from(b))], Shape::Bool),
                Value::Vector(values) => {
                    let n = values.len() as u32;
                    FlatExpr::Const(values, Shape::Vector(n))
                }
            });
        }
        match node {
            Some(node) => self.expr(expr, node),
            None => None,
        }
    }

    /// Lower an expression that must have a flat form; when it has none (a case the
    /// elaborator does not cover), report E009 rather than leave its slots at zero.
    pub(super) fn required(&mut self, expr: &hir::Expr, node: usize) -> Option<FlatExpr> {
        let lowered = self
            .expr(expr, node)
            .map(|lowered| self.bounded(lowered, expr.span));
        let Some(lowered) = lowered else {
            self.unelaborated(expr, node);
            return None;
        };
        lowered
    }

    /// A lowered expression no deeper than [`MAX_FLAT_DEPTH`]; a deeper one is reported
    /// at `span` (and dropped without recursion).
    pub(super) fn bounded(&mut self, lowered: FlatExpr, span: Span) -> Option<FlatExpr> {
        let depth = crate::elab::flat::depth(&lowered);
        if depth <= MAX_FLAT_DEPTH {
            return Some(lowered);
        }
        crate::elab::flat::dismantle(lowered);
        self.diagnostics.push(
            Diagnostic::new(
                Code::LimitExceeded,
                format!(
                    "this expression is too deep to elaborate: {depth} nested operations, more than {MAX_FLAT_DEPTH}"
                ),
                span,
                "too deep",
            )
            .with_help("split it with `let`s (`let s1 = a + b + …`, then `s1 + …`)"),
        );
        None
    }

    /// E009 at an expression that has no flat form.
    fn unelaborated(&mut self, expr: &hir::Expr, node: usize) {
        self.diagnostics.push(
            Diagnostic::new(
                Code::Unelaborated,
                format!(
                    "blk cannot elaborate this expression in `{}`",
                    self.nodes[node].path
                ),
                expr.span,
                "no flat form",
            )
            .with_help("this is a limitation of blk, not an error in the model: please report it; rewriting the expression with a `let` may avoid it"),
        );
    }

    /// Lower an expression of a node's block.
    pub(super) fn expr(&mut self, expr: &hir::Expr, node: usize) -> Option<FlatExpr> {
        let block_id = self.nodes[node].block;
        Some(match &expr.kind {
            hir::ExprKind::Number { value, .. } => FlatExpr::Const(vec![*value], Shape::Scalar),
            hir::ExprKind::Bool(value) => {
                FlatExpr::Const(vec![f64::from(u8::from(*value))], Shape::Bool)
            }
            hir::ExprKind::BuiltinConst(Builtin::Time) => FlatExpr::Time,
            hir::ExprKind::BuiltinConst(_) => {
                FlatExpr::Const(vec![std::f64::consts::PI], Shape::Scalar)
            }
            hir::ExprKind::Const(_) => return self.constant_expr(expr, None),
            hir::ExprKind::Local(local) => {
                if let Some(value) = self.nodes[node].loop_values.get(local) {
                    return Some(FlatExpr::Const(vec![*value], Shape::Scalar));
                }
                match self.program.block(block_id).local(*local).kind {
                    hir::LocalKind::Param => {
                        return self.nodes[node]
                            .params
                            .get(local.index())
                            .cloned()
                            .flatten();
                    }
                    _ => FlatExpr::Slots(
                        self.nodes[node]
                            .slots
                            .get(local.index())
                            .copied()
                            .flatten()?,
                    ),
                }
            }
            hir::ExprKind::InstancePort {
                instance,
                index,
                port,
            } => {
                let element = index
                    .as_deref()
                    .and_then(|index| self.index_value(index, node))
                    .map(|k| k - 1)
                    .unwrap_or(0);
                let child = *self.nodes[node]
                    .children
                    .get(instance.index())?
                    .get(element)?;
                FlatExpr::Slots(
                    self.nodes[child]
                        .slots
                        .get(port.index())
                        .copied()
                        .flatten()?,
                )
            }
            hir::ExprKind::Path(path) => {
                return self.path_slots(path).map(|(slots, offset)| match offset {
                    Some(offset) => FlatExpr::Element(Box::new(FlatExpr::Slots(slots)), offset),
                    None => FlatExpr::Slots(slots),
                });
            }
            hir::ExprKind::Field { base, field } => {
                let offset = match field.name.as_str() {
                    "x" => 0,
                    "y" => 1,
                    "z" => 2,
                    _ => 3,
                };
                FlatExpr::Element(Box::new(self.expr(base, node)?), offset)
            }
            hir::ExprKind::Index { base, indices } => {
                let shape = self.shape_of(base, node).or_else(|| {
                    self.checked
                        .block_types
                        .get(block_id.index())?
                        .index_shapes
                        .get(&base.span)
                        .copied()
                })?;
                let values: Vec<usize> = indices
                    .iter()
                    .map(|index| self.index_value(index, node))
                    .collect::<Option<_>>()?;
                let inner = Box::new(self.expr(base, node)?);
                match (shape, values.as_slice()) {
                    (Shape::Matrix(_, columns), [row, column]) => {
                        FlatExpr::Element(inner, ((row - 1) * columns as usize + column - 1) as u32)
                    }
                    (Shape::Matrix(_, columns), [row]) => {
                        FlatExpr::Row(inner, (*row - 1) as u32, columns)
                    }
                    (_, [element]) => FlatExpr::Element(inner, (*element - 1) as u32),
                    _ => return None,
                }
            }
            hir::ExprKind::Call {
                func,
                args,
                name_span,
            } => {
                let lowered: Vec<FlatExpr> = args
                    .iter()
                    .map(|arg| self.expr(arg, node))
                    .collect::<Option<_>>()?;
                if *func == Builtin::Interp
                    && let (Some(written), Some(values)) =
                        (args.first(), lowered.first().and_then(constant_values))
                {
                    self.check_breakpoints((node, node), &values, written, *name_span);
                }
                FlatExpr::Call(*func, lowered)
            }
            hir::ExprKind::Unary { op, operand } => match op {
                ast::UnaryOp::Plus => return self.expr(operand, node),
                _ => FlatExpr::Unary(*op, Box::new(self.expr(operand, node)?)),
            },
            hir::ExprKind::Compare { op, lhs, rhs } => FlatExpr::Compare(
                *op,
                Box::new(self.expr(lhs, node)?),
                Box::new(self.expr(rhs, node)?),
            ),
            hir::ExprKind::Chain { first, rest } => {
                if rest
                    .first()
                    .is_some_and(|(op, _, _)| *op == ast::BinOp::Pow)
                {
                    let mut operands = vec![self.expr(first, node)?];
                    for (_, _, operand) in rest {
                        operands.push(self.expr(operand, node)?);
                    }
                    let mut value = operands.pop()?;
                    while let Some(base) = operands.pop() {
                        value = FlatExpr::Binary(ast::BinOp::Pow, Box::new(base), Box::new(value));
                    }
                    value
                } else {
                    let mut value = self.expr(first, node)?;
                    for (op, _, operand) in rest {
                        value = FlatExpr::Binary(
                            *op,
                            Box::new(value),
                            Box::new(self.expr(operand, node)?),
                        );
                    }
                    value
                }
            }
            hir::ExprKind::If {
                cond,
                then,
                otherwise,
            } => FlatExpr::If(
                Box::new(self.expr(cond, node)?),
                Box::new(self.expr(then, node)?),
                Box::new(self.expr(otherwise, node)?),
            ),
            hir::ExprKind::Vector(elements) => {
                let parts: Vec<FlatExpr> = elements
                    .iter()
                    .map(|element| self.expr(element, node))
                    .collect::<Option<_>>()?;
                let rows = elements.iter().map(|element| match &element.kind {
                    hir::ExprKind::Vector(inner) => Some(inner.len() as u32),
                    _ => None,
                });
                let inner: Vec<Option<u32>> = rows.collect();
                let shape = match inner.first().copied().flatten() {
                    Some(columns) if inner.iter().all(|c| *c == Some(columns)) => {
                        Shape::Matrix(elements.len() as u32, columns)
                    }
                    _ => Shape::Vector(elements.len() as u32),
                };
                FlatExpr::Concat(parts, shape)
            }
            hir::ExprKind::Matrix(rows) => {
                let columns = rows.first().map(Vec::len).unwrap_or(0) as u32;
                let parts: Vec<FlatExpr> = rows
                    .iter()
                    .flatten()
                    .map(|element| self.expr(element, node))
                    .collect::<Option<_>>()?;
                FlatExpr::Concat(parts, Shape::Matrix(rows.len() as u32, columns))
            }
            hir::ExprKind::WithUnit { value, unit } => {
                let scale = self.unit_scale(unit, node);
                match self.expr(value, node)? {
                    FlatExpr::Const(values, shape) => {
                        FlatExpr::Const(values.into_iter().map(|v| v * scale).collect(), shape)
                    }
                    inner => FlatExpr::Binary(
                        ast::BinOp::Mul,
                        Box::new(inner),
                        Box::new(FlatExpr::Const(vec![scale], Shape::Scalar)),
                    ),
                }
            }
            _ => return None,
        })
    }

    /// The shape of a value expression (for index offsets): locals and ports by their types.
    pub(super) fn shape_of(&self, expr: &hir::Expr, node: usize) -> Option<Shape> {
        match &expr.kind {
            hir::ExprKind::Local(local) => self.shape_of_local(node, *local),
            hir::ExprKind::InstancePort { instance, port, .. } => {
                let block = self.program.block(self.nodes[node].block);
                let child = block.instances.get(instance.index())?.block?;
                self.ty(child, *port).map(|ty| ty.shape)
            }
            hir::ExprKind::Matrix(rows) => Some(Shape::Matrix(
                rows.len() as u32,
                rows.first().map(Vec::len).unwrap_or(0) as u32,
            )),
            hir::ExprKind::Vector(elements) => Some(Shape::Vector(elements.len() as u32)),
            // A constant vector (`TABLE[2]`): its length, from its value.
            hir::ExprKind::Const(_) => match consteval::eval(
                expr,
                ConstEnv {
                    program: self.program,
                    block: None,
                    locals: None,
                },
            )? {
                Value::Vector(values) => Some(Shape::Vector(values.len() as u32)),
                Value::Scalar(_) | Value::Bool(_) => Some(Shape::Scalar),
            },
            _ => None,
        }
    }

    pub(super) fn shape_of_local(&self, node: usize, local: hir::LocalId) -> Option<Shape> {
        self.ty(self.nodes[node].block, local).map(|ty| ty.shape)
    }

    pub(super) fn index_value(&self, index: &hir::Expr, node: usize) -> Option<usize> {
        let values = self.param_values(node);
        let env = ConstEnv {
            program: self.program,
            block: Some(self.nodes[node].block),
            locals: Some(values),
        };
        let value = consteval::eval(index, env)?.scalar()?;
        (value >= 1.0 && value.fract() == 0.0).then_some(value as usize)
    }

    pub(super) fn unit_scale(&self, unit: &ast::UnitExpr, node: usize) -> f64 {
        let params = &self.program.block(self.nodes[node].block).unit_params;
        read_unit(unit, params, &mut Vec::new())
            .map(|read| read.scale)
            .unwrap_or(1.0)
    }

    /// The slots of a study path, and the element offset of a component.
    pub(super) fn path_slots(&self, path: &hir::SignalPath) -> Option<(SlotRange, Option<u32>)> {
        let node = self.node_of(path)?;
        let (_, local) = path.signal?;
        let slots = self.nodes[node]
            .slots
            .get(local.index())
            .copied()
            .flatten()?;
        let mut offset = None;
        for component in &path.components {
            offset = Some(match &component.kind {
                hir::ExprKind::Field { field, .. } => match field.name.as_str() {
                    "x" => 0,
                    "y" => 1,
                    "z" => 2,
                    _ => 3,
                },
                hir::ExprKind::Index { indices, .. } => {
                    let values: Vec<usize> = indices
                        .iter()
                        .map(|index| {
                            consteval::eval(
                                index,
                                ConstEnv {
                                    program: self.program,
                                    block: None,
                                    locals: None,
                                },
                            )
                            .and_then(|v| v.scalar())
                            .map(|v| v as usize)
                        })
                        .collect::<Option<_>>()?;
                    match (slots.shape, values.as_slice()) {
                        (Shape::Matrix(_, columns), [row, column]) => {
                            ((row - 1) * columns as usize + column - 1) as u32
                        }
                        (_, [element]) => (*element - 1) as u32,
                        _ => return None,
                    }
                }
                _ => return None,
            });
        }
        Some((slots, offset))
    }
}

/// The shape of a constant flat expression as written (what [`constant_values`] reads).
pub(super) fn constant_shape(expr: &FlatExpr) -> Option<Shape> {
    match expr {
        FlatExpr::Const(_, shape) | FlatExpr::Concat(_, shape) => Some(*shape),
        FlatExpr::Unary(ast::UnaryOp::Neg, inner) => constant_shape(inner),
        FlatExpr::Element(..) | FlatExpr::Binary(..) => Some(Shape::Scalar),
        FlatExpr::Row(_, _, columns) => Some(Shape::Vector(*columns)),
        _ => None,
    }
}

/// The values of a constant flat expression (a folded constant, or literal rows of them).
pub(super) fn constant_values(expr: &FlatExpr) -> Option<Vec<f64>> {
    match expr {
        FlatExpr::Const(values, _) => Some(values.clone()),
        FlatExpr::Concat(parts, _) => {
            let mut values = Vec::new();
            for part in parts {
                values.extend(constant_values(part)?);
            }
            Some(values)
        }
        FlatExpr::Unary(ast::UnaryOp::Neg, inner) => {
            Some(constant_values(inner)?.into_iter().map(|v| -v).collect())
        }
        // A component of a constant vector or matrix (`sd = bias.x` for a native param
        // inside a library block that takes a vector param).
        FlatExpr::Element(inner, offset) => {
            Some(vec![*constant_values(inner)?.get(*offset as usize)?])
        }
        FlatExpr::Row(inner, row, columns) => {
            let values = constant_values(inner)?;
            let start = *row as usize * *columns as usize;
            Some(values.get(start..start + *columns as usize)?.to_vec())
        }
        FlatExpr::Binary(op, a, b) => {
            let (a, b) = (constant_values(a)?, constant_values(b)?);
            let (&[x], &[y]) = (a.as_slice(), b.as_slice()) else {
                return None;
            };
            Some(vec![match op {
                ast::BinOp::Add => x + y,
                ast::BinOp::Sub => x - y,
                ast::BinOp::Mul => x * y,
                ast::BinOp::Div => x / y,
                _ => return None,
            }])
        }
        _ => None,
    }
}
