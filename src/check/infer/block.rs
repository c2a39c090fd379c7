//! Checking a block's own items: declarations (types, defaults, initial values), lets in
//! dependency order, instances and their arguments, instance arrays, and equations. In: the
//! block of the checker. Out: its [`BlockTypes`] (every local's type, the units given to each
//! instance, the shapes elaboration needs) and diagnostics. Expressions are typed by
//! `expr.rs`; this file decides what each must be.

use super::{BlockChecker, BlockTypes, LetState, Situation, substitute};
use crate::base::{Code, Diagnostic, Span};
use crate::check::consteval;
use crate::check::types::{Shape, Ty, show_ty, show_unit};
use crate::resolve::hir;
use crate::units::{Dimension, UnitTerm};

impl<'c> BlockChecker<'c> {
    /// Check every equation, declaration and instance of the block.
    pub fn check_block(mut self) -> BlockTypes {
        let Some(block) = self.block() else {
            return BlockTypes::default();
        };
        // Lets first, each after the lets it reads, so that typing one never recurses into
        // another (a chain of 100 000 lets must not exhaust the stack).
        let lets: Vec<usize> = (0..block.locals.len())
            .filter(|index| block.locals[*index].kind == hir::LocalKind::Let)
            .collect();
        let successors: Vec<Vec<usize>> = block
            .locals
            .iter()
            .map(|local| {
                let mut next = Vec::new();
                if let (hir::LocalKind::Let, Some(value)) = (local.kind, &local.value) {
                    crate::check::constant::reads(value, |read| {
                        if let hir::ExprKind::Local(id) = read.kind
                            && block
                                .locals
                                .get(id.index())
                                .is_some_and(|other| other.kind == hir::LocalKind::Let)
                        {
                            next.push(id.index());
                        }
                    });
                }
                next
            })
            .collect();
        self.lets_typed = true;
        for index in crate::check::graph::dependency_order(&successors) {
            if lets.binary_search(&index).is_ok() {
                let _ = self.type_let(hir::LocalId(index as u32));
            }
        }
        for (index, local) in block.locals.iter().enumerate() {
            match local.kind {
                hir::LocalKind::Let => {}
                hir::LocalKind::Param | hir::LocalKind::Input | hir::LocalKind::State => {
                    if local.ty.is_none() {
                        self.diagnostics.push(
                            Diagnostic::new(
                                Code::UnknownType,
                                format!(
                                    "{} `{}` needs a type",
                                    local.kind.describe(),
                                    local.name.name
                                ),
                                local.name.span,
                                "no type written",
                            )
                            .with_help(format!(
                                "write `{} {}: <unit> …`, e.g. `: m/s` or `: vec3<m>`",
                                keyword(local.kind),
                                local.name.name
                            )),
                        );
                        continue;
                    }
                    if let (Some(value), Some(declared)) =
                        (&local.value, self.locals[index].clone())
                    {
                        if let Some(found) = self.infer(value) {
                            let situation = match local.kind {
                                hir::LocalKind::State => Situation::InitialValue,
                                _ => Situation::Default,
                            };
                            self.expect_ty(
                                &found,
                                value.span,
                                &declared,
                                Some(local.name.span),
                                situation,
                            );
                        }
                        if local.kind == hir::LocalKind::Param
                            && !crate::check::constant::is_constant(self.cx.program, block, value)
                        {
                            self.not_constant(value.span, "a param's default");
                        }
                        self.check_finite(value);
                    } else if local.kind == hir::LocalKind::State && local.value.is_none() {
                        self.diagnostics.push(
                            Diagnostic::new(
                                Code::UnknownType,
                                format!("state `{}` needs an initial value", local.name.name),
                                local.span,
                                "no initial value",
                            )
                            .with_help(format!(
                                "write `state {}: <type> = <initial value>`",
                                local.name.name
                            )),
                        );
                    }
                }
                hir::LocalKind::Output => {
                    if local.ty.is_none() {
                        self.diagnostics.push(
                            Diagnostic::new(
                                Code::UnknownType,
                                format!("output `{}` needs a type", local.name.name),
                                local.name.span,
                                "no type written",
                            )
                            .with_help(format!("write `out {}: <unit>`", local.name.name)),
                        );
                    }
                }
                hir::LocalKind::LoopVar => {}
            }
        }
        for (index, instance) in block.instances.iter().enumerate() {
            self.check_instance(hir::InstanceId(index as u32), instance);
        }
        for equation in &block.equations {
            self.check_equation(equation);
        }
        let instance_units = self
            .instance_vars
            .iter()
            .map(|vars| {
                vars.iter()
                    .map(|var| self.solver.resolve(&UnitTerm::var(*var)))
                    .collect()
            })
            .collect();
        let locals = (0..block.locals.len())
            .map(|index| {
                self.locals
                    .get(index)
                    .cloned()
                    .flatten()
                    .map(|ty| self.resolve_ty(&ty))
            })
            .collect();
        BlockTypes {
            locals,
            instance_units,
            index_shapes: std::mem::take(&mut self.index_shapes),
            port_shapes: std::mem::take(&mut self.port_shapes)
                .into_iter()
                .filter_map(|(key, shape)| Some((key, shape?)))
                .collect(),
        }
    }

    fn check_instance(&mut self, id: hir::InstanceId, instance: &hir::Instance) {
        if let Some(array) = &instance.array {
            self.check_iterator(array);
        }
        for arg in &instance.args {
            let Some(target) = arg.target else {
                let _ = self.infer(&arg.value);
                continue;
            };
            let Some(expected) = self.instance_port_type(id, target) else {
                continue;
            };
            let Some(child) = instance.block else {
                continue;
            };
            let declared_span = self.cx.program.block(child).local(target).name.span;
            if let Some(found) = self.infer(&arg.value) {
                self.expect_ty(
                    &found,
                    arg.value.span,
                    &expected,
                    Some(declared_span),
                    Situation::Argument(&arg.name.name),
                );
            }
            let is_param = self.cx.program.block(child).local(target).kind == hir::LocalKind::Param;
            if let (true, Some(block)) = (is_param, self.block())
                && !crate::check::constant::is_constant(self.cx.program, block, &arg.value)
            {
                self.not_constant(arg.value.span, "a param's value");
            }
            self.check_finite(&arg.value);
        }
    }

    /// The iterator of an instance array: a range of dimensionless numbers or a vector.
    fn check_iterator(&mut self, array: &hir::ArraySpec) {
        let var = array.var.index();
        let element = match &array.iter.kind {
            hir::ExprKind::Range { lo, hi } => {
                for end in [lo, hi] {
                    if let Some(ty) = self.infer(end) {
                        self.expect_ty(&ty, end.span, &Ty::number(), None, Situation::RangeBound);
                    }
                }
                Some(Ty::number())
            }
            _ => match self.infer(&array.iter) {
                Some(Ty {
                    shape: Shape::Vector(_),
                    unit,
                }) => Some(Ty::scalar(unit)),
                Some(ty) => {
                    self.diagnostics.push(
                        Diagnostic::new(
                            Code::TypeMismatch,
                            format!(
                                "an instance array iterates over a range or a vector, not {}",
                                show_ty(&ty, &self.namer())
                            ),
                            array.iter.span,
                            "not iterable",
                        )
                        .with_help("write `for k in 1..n` or `for a in [0, 120, 240] deg`"),
                    );
                    None
                }
                None => None,
            },
        };
        if let Some(block) = self.block()
            && !crate::check::constant::is_constant(self.cx.program, block, &array.iter)
        {
            self.not_constant(array.iter.span, "the iterator of an instance array");
        }
        if var < self.locals.len() {
            self.locals[var] = element;
        }
    }

    pub(in crate::check) fn not_constant(&mut self, span: Span, what: &str) {
        self.diagnostics.push(
            Diagnostic::new(
                Code::NotConstant,
                format!("{what} must be constant"),
                span,
                "depends on a signal",
            )
            .with_help("use numbers, constants and params only; signals change during the run"),
        );
    }

    fn check_equation(&mut self, equation: &hir::Equation) {
        let Some(block) = self.block() else { return };
        let found = self.infer(&equation.value);
        let Some(found) = found else { return };
        self.check_finite(&equation.value);
        match &equation.target {
            hir::Target::Warn(_) => {
                self.expect_bool(&found, equation.value.span, Situation::WarnCondition)
            }
            hir::Target::Output(local) => {
                let Some(expected) = self.locals.get(local.index()).cloned().flatten() else {
                    return;
                };
                let declared = block.local(*local).name.span;
                self.expect_ty(
                    &found,
                    equation.value.span,
                    &expected,
                    Some(declared),
                    Situation::Output(&block.local(*local).name.name),
                );
            }
            hir::Target::Der(local) => {
                let Some(state) = self.locals.get(local.index()).cloned().flatten() else {
                    return;
                };
                let per_second = UnitTerm::known(Dimension::TIME);
                let Some(unit) = state.unit.checked_div(&per_second) else {
                    return;
                };
                let expected = state.with_unit(unit);
                let declared = block.local(*local).name.span;
                if found.shape != expected.shape {
                    self.shape_mismatch(
                        &found,
                        equation.value.span,
                        &expected,
                        Some(declared),
                        Situation::Derivative(&block.local(*local).name.name),
                    );
                    return;
                }
                if let Err(error) = self.unify(&found.unit, &expected.unit, equation.value.span) {
                    let names = self.namer();
                    let (found_text, expected_text) = (
                        show_unit(&self.solver.resolve(&found.unit), &names),
                        show_unit(&self.solver.resolve(&expected.unit), &names),
                    );
                    let state_unit = show_unit(&self.solver.resolve(&state.unit), &names);
                    let _ = error;
                    self.diagnostics.push(
                        Diagnostic::new(Code::DerivativeUnit, format!("`der {}` must be in {expected_text}, found {found_text}", block.local(*local).name.name), equation.value.span, format!("this is {found_text}"))
                            .with_label(declared, format!("the state is in {state_unit}"))
                            .with_help(format!("the derivative of a state in {state_unit} is in {expected_text} (the state's unit per second)")),
                    );
                }
            }
            hir::Target::InstanceInput {
                instance,
                index,
                port,
                span,
            } => {
                self.check_instance_index(*instance, index.as_deref(), *span);
                let Some(expected) = self.instance_port_type(*instance, *port) else {
                    return;
                };
                let child = block.instances[instance.index()].block;
                let declared =
                    child.map(|child| self.cx.program.block(child).local(*port).name.span);
                let port_name = child
                    .map(|child| self.cx.program.block(child).local(*port).name.name.clone())
                    .unwrap_or_default();
                self.expect_ty(
                    &found,
                    equation.value.span,
                    &expected,
                    declared,
                    Situation::Input {
                        instance: &block.instances[instance.index()].name.name,
                        port: &port_name,
                    },
                );
            }
        }
    }

    pub(in crate::check) fn check_instance_index(
        &mut self,
        instance: hir::InstanceId,
        index: Option<&hir::Expr>,
        span: Span,
    ) {
        let Some(block) = self.block() else { return };
        let inst = &block.instances[instance.index()];
        match (inst.array.is_some(), index) {
            (true, None) => self.diagnostics.push(
                Diagnostic::new(Code::TypeMismatch, format!("`{}` is an array of instances", inst.name.name), span, "needs an element index")
                    .with_help(format!("name one element, `{}[1]`, or give the value as an argument in the instantiation", inst.name.name)),
            ),
            (false, Some(index)) => self.diagnostics.push(
                Diagnostic::new(Code::TypeMismatch, format!("`{}` is a single instance, not an array", inst.name.name), index.span, "cannot be indexed"),
            ),
            (true, Some(index)) => {
                if let Some(ty) = self.infer(index) {
                    self.expect_ty(&ty, index.span, &Ty::number(), None, Situation::InstanceIndex);
                }
                let length = inst.array.as_ref().and_then(|array| consteval::array_length(self.cx.program, self.block_id?, array));
                self.check_element_index(index, length, &inst.name.name);
            }
            (false, None) => {}
        }
    }

    /// The type of a child's port, with this instance's unit variables.
    pub(in crate::check) fn instance_port_type(
        &mut self,
        instance: hir::InstanceId,
        port: hir::LocalId,
    ) -> Option<Ty> {
        let block = self.block()?;
        let child = block.instances.get(instance.index())?.block?;
        let declared = self
            .cx
            .signatures
            .get(child.index())?
            .declared
            .get(port.index())?
            .clone()?;
        let vars = self.instance_vars.get(instance.index())?.clone();
        let unit = substitute(&declared.unit, &vars)?;
        let declared = if declared.shape == Shape::Vector(0) {
            Ty {
                shape: self.sized_port_shape(instance, child, port)?,
                unit: declared.unit,
            }
        } else {
            declared
        };
        Some(declared.with_unit(unit))
    }

    /// The shape of a port that a native primitive sizes from a param
    /// (`crate::check::sized_ports`): from the static shape of the instance's argument for that
    /// param, else of the param's default. `None` (and no report: the argument's own
    /// errors are reported where it is checked) when there is none.
    fn sized_port_shape(
        &mut self,
        instance: hir::InstanceId,
        child: hir::BlockId,
        port: hir::LocalId,
    ) -> Option<Shape> {
        if let Some(known) = self.port_shapes.get(&(instance, port)) {
            return *known;
        }
        let child_block = self.cx.program.block(child);
        let shape = crate::check::sized_ports::sizing_param(
            &child_block.name.name,
            &child_block.local(port).name.name,
        )
        .and_then(|(param, extent)| {
            let param_id = child_block.locals.iter().position(|local| {
                local.kind == hir::LocalKind::Param && local.name.name == param
            })?;
            let argument = self
                .block()?
                .instances
                .get(instance.index())?
                .args
                .iter()
                .find(|arg| arg.target.is_some_and(|target| target.index() == param_id));
            let found = match argument {
                // Inferred again where the argument is checked; the reports are that
                // check's, so this look at its shape reports nothing.
                Some(argument) => {
                    let reported = self.diagnostics.len();
                    let found = self.infer(&argument.value);
                    self.diagnostics.truncate(reported);
                    found?.shape
                }
                None => default_shape(child_block.locals.get(param_id)?.value.as_ref()?)?,
            };
            crate::check::sized_ports::port_shape(found, extent)
        });
        self.port_shapes.insert((instance, port), shape);
        shape
    }

    /// The type of a local (lets inferred on first use).
    pub fn local_type(&mut self, id: hir::LocalId) -> Option<Ty> {
        let index = id.index();
        match self.let_states.get(index).copied() {
            // Lets are typed in dependency order; one still pending here is on a cycle (an
            // algebraic loop, reported by the loop check).
            Some(LetState::Pending) if self.lets_typed => None,
            Some(LetState::Pending) => self.type_let(id),
            // A let that depends on itself: an algebraic loop, reported by the loop check.
            Some(LetState::InProgress) => None,
            _ => self.locals.get(index).cloned().flatten(),
        }
    }

    /// Type a pending let from its value (and its written type, if any).
    pub(in crate::check) fn type_let(&mut self, id: hir::LocalId) -> Option<Ty> {
        let index = id.index();
        match self.let_states.get(index).copied() {
            Some(LetState::Pending) => {
                self.let_states[index] = LetState::InProgress;
                let local = self.block()?.locals.get(index)?;
                let value = local.value.as_ref()?;
                let found = self.infer(value);
                if found.is_some() {
                    self.check_finite(value);
                }
                let ty = match (self.locals[index].clone(), found) {
                    (Some(declared), Some(found)) => {
                        self.expect_ty(
                            &found,
                            value.span,
                            &declared,
                            Some(local.name.span),
                            Situation::Let(&local.name.name),
                        );
                        Some(declared)
                    }
                    (Some(declared), None) => Some(declared),
                    (None, found) => found,
                };
                self.locals[index] = ty.clone();
                self.let_states[index] = LetState::Done;
                ty
            }
            // A let that depends on itself: an algebraic loop, reported by the loop check.
            Some(LetState::InProgress) => None,
            _ => self.locals.get(index).cloned().flatten(),
        }
    }
}

fn keyword(kind: hir::LocalKind) -> &'static str {
    match kind {
        hir::LocalKind::Param => "param",
        hir::LocalKind::Input => "in",
        hir::LocalKind::Output => "out",
        hir::LocalKind::State => "state",
        hir::LocalKind::Let => "let",
        hir::LocalKind::LoopVar => "for",
    }
}

/// The shape of a literal default (a number, a vector or a matrix of numbers), without
/// checking it: what a sized port of a native instance takes when the param is not set.
fn default_shape(value: &hir::Expr) -> Option<Shape> {
    match &value.kind {
        hir::ExprKind::Number { .. } => Some(Shape::Scalar),
        hir::ExprKind::WithUnit { value, .. } => default_shape(value),
        hir::ExprKind::Vector(elements) => Some(Shape::Vector(elements.len() as u32)),
        hir::ExprKind::Matrix(rows) => Some(Shape::Matrix(
            rows.len() as u32,
            rows.first().map(Vec::len).unwrap_or(0) as u32,
        )),
        _ => None,
    }
}
