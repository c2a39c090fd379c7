//! Native instances: the folded params and ports of an instance of a native block, and
//! what each primitive lowers to — a linear filter's states and equations (x' = A x + B u,
//! y = C x + D u), a held value's `DiscreteUpdate`, a lookup's plain flat expressions
//! (`crate::elab::native_fn`) — and the check of breakpoints that depend on params.
//!
//! In: nodes with their params and slots. Out: filters, equations and updates; E010 for a
//! param that does not fold to numbers (never a default), T009 for breakpoints that do not
//! increase. It must not evaluate signals: only folded params are read.

use std::collections::HashMap;

use super::Lowering;
use super::expr::{constant_shape, constant_values};
use crate::base::{Code, Diagnostic, Span};
use crate::check::types::Shape;
use crate::elab::flat::{
    DiscreteKind, DiscreteUpdate, FlatEquation, FlatExpr, FlatSignal, Origin, SlotRange,
};
use crate::elab::native::LinearFilter;
use crate::resolve::hir;
use crate::syntax::ast;

impl<'p> Lowering<'p> {
    /// A native instance's param by name, as its folded expression.
    pub(super) fn native_param_expr(&self, node: usize, name: &str) -> Option<&FlatExpr> {
        let node = &self.nodes[node];
        let index = self
            .program
            .block(node.block)
            .locals
            .iter()
            .position(|local| local.kind == hir::LocalKind::Param && local.name.name == name)?;
        node.params.get(index)?.as_ref()
    }

    /// A native instance's param by name, as numbers (a folded constant, or literal rows).
    pub(super) fn native_param(&self, node: usize, name: &str) -> Option<Vec<f64>> {
        constant_values(self.native_param_expr(node, name)?)
    }

    /// A native instance's param by name, as numbers; a param without a value that folds
    /// to numbers is reported (E010) at its argument, or at the instance, and is `None`
    /// (never silently a default).
    pub(super) fn native_numbers(&mut self, node: usize, name: &str) -> Option<Vec<f64>> {
        let values = self.native_param(node, name);
        if values.is_none() {
            self.report_native_param(node, name);
        }
        values
    }

    pub(super) fn report_native_param(&mut self, node: usize, name: &str) {
        let block = self.program.block(self.nodes[node].block);
        let index = block
            .locals
            .iter()
            .position(|local| local.kind == hir::LocalKind::Param && local.name.name == name);
        let instance = self.instance_of(node);
        let argument = instance.and_then(|instance| {
            instance
                .args
                .iter()
                .find(|arg| arg.target.map(hir::LocalId::index) == index && index.is_some())
        });
        let (span, label) = match (argument, instance) {
            (Some(argument), _) => (argument.value.span, "not a constant of numbers"),
            (None, Some(instance)) => (instance.name.span, "this instance"),
            (None, None) => (block.name.span, "this primitive"),
        };
        let what = if index.is_none() {
            "is not declared"
        } else if argument.is_some() {
            "has a value that blk cannot fold to numbers before the run"
        } else {
            "has no value"
        };
        self.diagnostics.push(
            Diagnostic::new(
                Code::NativeParam,
                format!(
                    "param `{name}` of `{}` ({}) {what}",
                    self.nodes[node].path, block.name.name
                ),
                span,
                label,
            )
            .with_help(format!(
                "give `{name}` as numbers: a number, or a vector or matrix literal of constants and params (`[0, 2; -8, -2.4]`, not `2 * [0, 1; -4, -1.2]` or a call that makes a vector)"
            )),
        );
    }

    /// The shape of a native param's value as written (a vector, a matrix literal).
    pub(super) fn native_shape(&self, node: usize, name: &str) -> Option<Shape> {
        constant_shape(self.native_param_expr(node, name)?)
    }

    /// A native instance's port slots by name.
    pub(super) fn native_port(&self, node: usize, name: &str) -> Option<SlotRange> {
        let node = &self.nodes[node];
        let index = self
            .program
            .block(node.block)
            .locals
            .iter()
            .position(|local| {
                matches!(local.kind, hir::LocalKind::Input | hir::LocalKind::Output)
                    && local.name.name == name
            })?;
        *node.slots.get(index)?
    }

    /// The linear filter of a transfer-function or state-space primitive node (a
    /// diagnostic when its coefficients do not describe one).
    pub(super) fn linear_filter(&mut self, node: usize) -> Option<LinearFilter> {
        use crate::elab::native::{MatrixParam, Primitive, primitive};
        let block = self.program.block(self.nodes[node].block);
        let kind = match primitive(block) {
            Ok(kind) if block.native => kind,
            _ => return None,
        };
        let names: &[&str] = match kind {
            Primitive::TransferFunction
            | Primitive::ProperTransferFunction
            | Primitive::PolynomialFilter => &["num", "den"],
            Primitive::StateSpace | Primitive::StateSpaceMimo => &["a", "b", "c", "d", "x0"],
            _ => return None,
        };
        // Every coefficient param, each missing or malformed one reported.
        let values: Vec<Option<Vec<f64>>> = names
            .iter()
            .map(|name| self.native_numbers(node, name))
            .collect();
        let values: Vec<Vec<f64>> = values.into_iter().collect::<Option<_>>()?;
        let coefficients = |name: &str| -> &[f64] {
            names
                .iter()
                .position(|known| *known == name)
                .and_then(|index| values.get(index))
                .map_or(&[], Vec::as_slice)
        };
        let (filter, help) = match kind {
            Primitive::TransferFunction | Primitive::ProperTransferFunction => (
                LinearFilter::from_transfer_function(
                    coefficients("num"),
                    coefficients("den"),
                    kind == Primitive::TransferFunction,
                ),
                "num and den list coefficients in descending powers of s: 1/(0.5 s + 1) is num = [1], den = [0.5, 1]",
            ),
            Primitive::PolynomialFilter => {
                // BOOM eq. 80 lists N0 … NN and D0 … DN in ascending powers of s; zero
                // coefficients of the highest powers do not count towards the order.
                let descending = |name: &str| -> Vec<f64> {
                    let mut list = coefficients(name).to_vec();
                    while list.len() > 1 && list.last() == Some(&0.0) {
                        list.pop();
                    }
                    list.reverse();
                    list
                };
                (
                    LinearFilter::from_transfer_function(
                        &descending("num"),
                        &descending("den"),
                        false,
                    ),
                    "num and den list N0 … NN and D0 … DN in ascending powers of s (BOOM eq. 80): 1/(1 + 0.5 s) is num = [1], den = [1, 0.5]",
                )
            }
            Primitive::StateSpace => (
                LinearFilter::from_state_space(
                    coefficients("a"),
                    coefficients("b"),
                    coefficients("c"),
                    coefficients("d").first().copied().unwrap_or(0.0),
                    coefficients("x0"),
                ),
                "for n states: a is n×n (a matrix literal or n² numbers, row-major), b and c have n elements, x0 n or none",
            ),
            _ => {
                let matrix = |name: &'static str| {
                    let values = coefficients(name);
                    let (rows, columns) = self
                        .native_shape(node, name)
                        .and_then(crate::check::sized_ports::matrix_extents)
                        .map_or((1, values.len()), |(r, c)| (r as usize, c as usize));
                    MatrixParam {
                        values,
                        rows,
                        columns,
                    }
                };
                let filter = LinearFilter::from_state_space_mimo(
                    matrix("a"),
                    matrix("b"),
                    matrix("c"),
                    matrix("d"),
                    coefficients("x0"),
                )
                .and_then(|filter| self.check_mimo_ports(node, filter));
                (
                    filter,
                    "for n states, m inputs and p outputs: a is n×n, b n×m, c p×n, d p×m (or `[0]`), written as matrix literals row after row (a column is `[0; 1]`, a row `[1, 0]`); x0 has n values or one",
                )
            }
        };
        match filter {
            Ok(filter) => Some(filter),
            Err(message) => {
                let (span, label) = match self.instance_of(node) {
                    Some(instance) => (instance.name.span, "this instance"),
                    None => (block.name.span, "this primitive"),
                };
                let diagnostic = Diagnostic::new(
                    Code::InvalidArgument,
                    format!(
                        "`{}` ({}) {message}",
                        self.nodes[node].path, block.name.name
                    ),
                    span,
                    label,
                )
                .with_help(help);
                self.diagnostics.push(diagnostic);
                None
            }
        }
    }

    /// A multiple-input, multiple-output filter whose sizes agree with its ports as the
    /// checker sized them (they come from the same params; a difference would be a bug of
    /// blk, reported rather than run).
    pub(super) fn check_mimo_ports(
        &self,
        node: usize,
        filter: LinearFilter,
    ) -> Result<LinearFilter, String> {
        let block = self.program.block(self.nodes[node].block);
        let port = |name: &str| {
            let index = block.locals.iter().position(|local| {
                matches!(local.kind, hir::LocalKind::Input | hir::LocalKind::Output)
                    && local.name.name == name
            })?;
            self.sized_port_shape(node, index)
        };
        let (u, y) = (port("u"), port("y"));
        if u == Some(Shape::Vector(filter.inputs as u32))
            && y == Some(Shape::Vector(filter.outputs as u32))
        {
            Ok(filter)
        } else {
            Err(format!(
                "has {} inputs and {} outputs, but its ports were checked as u: {} and y: {}",
                filter.inputs,
                filter.outputs,
                u.map_or("unknown".to_string(), |shape| shape.to_string()),
                y.map_or("unknown".to_string(), |shape| shape.to_string()),
            ))
        }
    }

    /// The equations of the linear filters (x' = A x + B u, y = C x + D u), their states
    /// (x0 at the start) and those states' signals.
    pub(super) fn filter_equations(
        &self,
        state_total: u32,
        equations: &mut Vec<FlatEquation>,
        initial: &mut Vec<FlatEquation>,
        states: &mut Vec<FlatSignal>,
    ) {
        for (index, node) in self.nodes.iter().enumerate() {
            let Some((filter, slots)) = &node.filter else {
                continue;
            };
            let block = self.program.block(node.block);
            let (Some(u), Some(y)) = (self.native_port(index, "u"), self.native_port(index, "y"))
            else {
                continue;
            };
            let origin = |what: &str| Origin {
                instance: node.path.clone(),
                what: what.to_string(),
                span: block.name.span,
            };
            let n = filter.order();
            let state = |k: usize| {
                FlatExpr::Slots(SlotRange {
                    start: slots.start + k as u32,
                    shape: Shape::Scalar,
                })
            };
            // Σ coefficient · term over the non-zero coefficients (a coefficient of 1 is
            // not multiplied: the expressions stay as a hand-written filter would be).
            let combination = |terms: Vec<(f64, FlatExpr)>| {
                terms
                    .into_iter()
                    .filter(|(k, _)| *k != 0.0)
                    .map(|(k, x)| {
                        if k == 1.0 {
                            x
                        } else {
                            FlatExpr::Binary(
                                ast::BinOp::Mul,
                                Box::new(FlatExpr::Const(vec![k], Shape::Scalar)),
                                Box::new(x),
                            )
                        }
                    })
                    .reduce(|a, b| FlatExpr::Binary(ast::BinOp::Add, Box::new(a), Box::new(b)))
                    .unwrap_or_else(|| FlatExpr::Const(vec![0.0], Shape::Scalar))
            };
            let (m, p) = (filter.inputs, filter.outputs);
            // Input j and output i: the port itself when it is a scalar (the
            // single-input, single-output primitives), else its element.
            let input = |j: usize| match u.shape {
                Shape::Scalar => FlatExpr::Slots(u),
                _ => FlatExpr::Slots(SlotRange {
                    start: u.start + j as u32,
                    shape: Shape::Scalar,
                }),
            };
            let outputs: Vec<FlatExpr> = (0..p)
                .map(|i| {
                    let mut terms: Vec<(f64, FlatExpr)> =
                        (0..n).map(|k| (filter.c[i * n + k], state(k))).collect();
                    terms.extend((0..m).map(|j| (filter.d[i * m + j], input(j))));
                    combination(terms)
                })
                .collect();
            let expr = match (y.shape, outputs.len()) {
                (Shape::Scalar, 1) => outputs.into_iter().next(),
                _ => Some(FlatExpr::Concat(outputs, y.shape)),
            };
            if let Some(expr) = expr {
                equations.push(FlatEquation {
                    target: y,
                    expr,
                    origin: origin("y"),
                });
            }
            if n == 0 {
                continue;
            }
            states.push(FlatSignal {
                path: format!("{}.x", node.path),
                slots: *slots,
                unit: String::new(),
                span: block.name.span,
            });
            initial.push(FlatEquation {
                target: *slots,
                expr: FlatExpr::Const(filter.x0.clone(), Shape::Vector(n as u32)),
                origin: origin("initial x"),
            });
            for i in 0..n {
                let mut terms: Vec<(f64, FlatExpr)> =
                    (0..n).map(|j| (filter.a[i * n + j], state(j))).collect();
                terms.extend((0..m).map(|j| (filter.b[i * m + j], input(j))));
                equations.push(FlatEquation {
                    target: SlotRange {
                        start: slots.start + state_total + i as u32,
                        shape: Shape::Scalar,
                    },
                    expr: combination(terms),
                    origin: origin(&format!("der x[{}]", i + 1)),
                });
            }
        }
    }

    /// The held values of the native primitives, in instance order.
    pub(super) fn discrete_updates(&mut self) -> Vec<DiscreteUpdate> {
        let mut updates = Vec::new();
        for index in 0..self.nodes.len() {
            let block = self.program.block(self.nodes[index].block);
            if !block.native {
                continue;
            }
            let Ok(primitive) = crate::elab::native::primitive(block) else {
                continue;
            };
            use crate::elab::native::Primitive;
            // Continuous: elaborated into states and equations instead (`linear_filter`).
            if matches!(
                primitive,
                Primitive::TransferFunction
                    | Primitive::ProperTransferFunction
                    | Primitive::PolynomialFilter
                    | Primitive::StateSpace
                    | Primitive::StateSpaceMimo
            ) {
                continue;
            }
            // Every param the primitive declares (each missing or malformed one reported);
            // one is read as a scalar by its first value (the checker made it a scalar).
            let mut known = HashMap::new();
            let mut missing = false;
            for local in block
                .locals
                .iter()
                .filter(|local| local.kind == hir::LocalKind::Param)
            {
                match self.native_numbers(index, &local.name.name) {
                    Some(values) => {
                        known.insert(local.name.name.as_str(), values);
                    }
                    None => missing = true,
                }
            }
            if missing {
                continue;
            }
            let node = &self.nodes[index];
            let param = |name: &str| known.get(name).cloned().unwrap_or_default();
            let slots = |name: &str| self.native_port(index, name);
            // The latches' trip level or threshold.
            let level = || param("level").first().copied().unwrap_or(0.0);
            let Some(target) = slots("y") else { continue };
            let kind = match primitive {
                crate::elab::native::Primitive::ZeroOrderHold => match slots("u") {
                    Some(input) => DiscreteKind::Sample(input),
                    None => continue,
                },
                crate::elab::native::Primitive::UniformNoise => DiscreteKind::Uniform {
                    low: param("low"),
                    high: param("high"),
                },
                crate::elab::native::Primitive::GaussianNoise => DiscreteKind::Gaussian {
                    mean: param("mean"),
                    sd: param("sd"),
                },
                crate::elab::native::Primitive::Trigger => {
                    let Some(input) = slots("u") else { continue };
                    DiscreteKind::Trigger {
                        input,
                        level: level(),
                    }
                }
                crate::elab::native::Primitive::PositiveTrigger => {
                    let Some(input) = slots("u") else { continue };
                    DiscreteKind::PositiveTrigger {
                        input,
                        level: level(),
                    }
                }
                crate::elab::native::Primitive::CrossingCounter
                | crate::elab::native::Primitive::CrossingValue => {
                    let Some(input) = slots("u") else { continue };
                    DiscreteKind::Crossing {
                        input,
                        level: level(),
                        rising: param("direction").first().copied().unwrap_or(1.0) >= 0.0,
                        count: primitive == crate::elab::native::Primitive::CrossingCounter,
                    }
                }
                crate::elab::native::Primitive::Hold => match (slots("u1"), slots("u2")) {
                    (Some(trip), Some(input)) => DiscreteKind::Hold {
                        trip,
                        input,
                        level: level(),
                    },
                    _ => continue,
                },
                // Continuous: skipped above.
                crate::elab::native::Primitive::TransferFunction
                | crate::elab::native::Primitive::ProperTransferFunction
                | crate::elab::native::Primitive::PolynomialFilter
                | crate::elab::native::Primitive::StateSpace
                | crate::elab::native::Primitive::StateSpaceMimo => continue,
            };
            updates.push(DiscreteUpdate {
                target,
                kind,
                period: param("period").first().copied().unwrap_or(0.0),
                origin: Origin {
                    instance: node.path.clone(),
                    what: format!("{} y", block.name.name),
                    span: block.name.span,
                },
            });
        }
        updates
    }

    /// Breakpoints of `interp` or a table lookup that depend on params, folded for this
    /// instance: T009 (`resolve::breakpoints`, the checker's check for constant ones) at
    /// `call` when they do not increase, naming the `table()` they came from.
    /// `written` is an expression of `node`'s block; `instance` the instance whose call or
    /// lookup it is.
    pub(super) fn check_breakpoints(
        &mut self,
        (node, instance): (usize, usize),
        values: &[f64],
        written: &hir::Expr,
        call: Span,
    ) {
        let Some(fault) = crate::resolve::breakpoints::unordered(values) else {
            return;
        };
        // Where the value was written, from here up: a param's argument in the parent
        // (or its default), and on while that is a param too.
        let mut sources = vec![written.span];
        let (mut node, mut expr) = (node, written.clone());
        for _ in 0..self.nodes.len() {
            let hir::ExprKind::Local(local) = expr.kind else {
                break;
            };
            let declared = self.program.block(self.nodes[node].block).local(local);
            if declared.kind != hir::LocalKind::Param {
                break;
            }
            let argument = self
                .instance_of(node)
                .and_then(|instance| instance.args.iter().find(|arg| arg.target == Some(local)));
            let (next, value) = match (argument, self.nodes[node].parent, &declared.value) {
                (Some(argument), Some(parent), _) => (parent, &argument.value),
                (None, _, Some(default)) => (node, default),
                _ => break,
            };
            sources.push(value.span);
            (node, expr) = (next, value.clone());
        }
        let label = format!("in `{}`", self.nodes[instance].path);
        let diagnostic = crate::resolve::breakpoints::diagnostic(
            self.program,
            &fault,
            values.len(),
            written.span,
            (call, &label),
            &sources,
        );
        self.diagnostics.push(diagnostic);
    }

    /// The equations of a native instance's outputs (`super::native`); a param or size the
    /// primitive cannot take is reported at the block's name.
    pub(super) fn native_equations(&mut self, node: usize, equations: &mut Vec<FlatEquation>) {
        let block = self.program.block(self.nodes[node].block);
        // A table lookup's breakpoints, checked as `interp`'s are, at the argument.
        if let Some(name) = crate::elab::native_fn::breakpoints_param(&block.name.name)
            && let Some(values) = self.native_param(node, name)
            && crate::resolve::breakpoints::unordered(&values).is_some()
            && let (Some(instance), Some(parent)) =
                (self.instance_of(node), self.nodes[node].parent)
            && let Some(argument) = instance.args.iter().find(|arg| arg.name.name == name)
        {
            let call = instance.name.span;
            self.check_breakpoints((parent, node), &values, &argument.value, call);
            return;
        }
        let local_named = |name: &str, kind: hir::LocalKind| {
            block
                .locals
                .iter()
                .position(|local| local.kind == kind && local.name.name == name)
        };
        let param = |name: &str| self.native_param(node, name);
        let input = |name: &str| self.native_port(node, name).map(FlatExpr::Slots);
        let lowered = crate::elab::native_fn::lower(&block.name.name, &param, &input);
        let slots = &self.nodes[node].slots;
        match lowered {
            Ok(outputs) => {
                for (name, expr) in outputs {
                    let Some(index) = local_named(name, hir::LocalKind::Output) else {
                        continue;
                    };
                    if let Some(target) = slots[index] {
                        equations.push(FlatEquation {
                            target,
                            expr,
                            origin: Origin {
                                instance: self.nodes[node].path.clone(),
                                what: name.to_string(),
                                span: block.locals[index].span,
                            },
                        });
                    }
                }
            }
            Err(message) => self.diagnostics.push(Diagnostic::new(
                Code::NativeBody,
                format!("native block `{}`: {message}", block.name.name),
                block.name.span,
                "this primitive",
            )),
        }
    }
}
