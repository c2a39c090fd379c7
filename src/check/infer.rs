//! Type, shape and unit inference for one block body. A unit-generic block is checked
//! once with its unit parameters rigid; each child instance gets fresh unit variables for
//! the child's parameters, solved by unification with what it is connected to.

use std::collections::HashMap;

use super::builtins;
use super::consteval::{self, ConstEnv, Value, rational_of};
use super::types::{MAX_ELEMENTS, Shape, Ty, read_type, show_ty, show_unit};
use crate::base::{Code, Diagnostic, Span};
use crate::resolve::Builtin;
use crate::resolve::hir::*;
use crate::syntax::ast::{BinOp, UnaryOp};
use crate::units::{Rational, UnifyError, UnitSolver, UnitTerm, UnitVar};

/// The declared types of a block's locals, in terms of its unit parameters
/// (`UnitVar(i)` is parameter `i`).
#[derive(Clone, Debug, Default)]
pub struct Signature {
    /// Per local; `None` for lets without a written type, loop variables and bad types.
    pub declared: Vec<Option<Ty>>,
}

/// Build the signature of every block, reporting bad written types once.
pub fn signatures(program: &Program, diagnostics: &mut Vec<Diagnostic>) -> Vec<Signature> {
    program
        .blocks
        .iter()
        .map(|block| Signature {
            declared: block
                .locals
                .iter()
                .map(|local| {
                    let written = local.ty.as_ref()?;
                    let ty = read_type(written, &block.unit_params, diagnostics)?;
                    // `vec<U>` (any length, set by the argument) describes the coefficient
                    // lists of native primitives; a block with equations needs sizes.
                    // An unsized input or output is only the ports that a primitive sizes
                    // from its params (`super::sized_ports`).
                    let sized_port = block.native
                        && matches!(local.kind, LocalKind::Input | LocalKind::Output)
                        && super::sized_ports::sizing_param(&block.name.name, &local.name.name)
                            .is_some();
                    if ty.shape == Shape::Vector(0)
                        && !(block.native && local.kind == LocalKind::Param)
                        && !sized_port
                    {
                        diagnostics.push(
                            Diagnostic::new(
                                Code::UnknownType,
                                "`vec<…>` without a size is only for params of native blocks",
                                written.span(),
                                "needs a size",
                            )
                            .with_help("write the size: `vec3<m>`"),
                        );
                        return None;
                    }
                    Some(ty)
                })
                .collect(),
        })
        .collect()
}

/// What checking a block found out.
#[derive(Clone, Debug, Default)]
pub struct BlockTypes {
    /// Every local's type (inferred for lets), in terms of the block's unit parameters.
    pub locals: Vec<Option<Ty>>,
    /// Per instance, the unit each of the child's unit parameters was given.
    pub instance_units: Vec<Vec<UnitTerm>>,
    /// The shape of every indexed expression (`base` of `base[i]`) by its span, so that
    /// elaboration can index any value, not only a named one.
    pub index_shapes: HashMap<Span, Shape>,
    /// The shapes of the instances' ports that a native primitive sizes from its params
    /// (`super::sized_ports`), by instance and port index.
    pub port_shapes: HashMap<(InstanceId, LocalId), Shape>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum LetState {
    Pending,
    InProgress,
    Done,
}

/// The checker of one block.
pub struct BlockChecker<'c> {
    pub(super) program: &'c Program,
    pub(super) signatures: &'c [Signature],
    /// Inferred types of constants without a written type (computed once, in order).
    pub(super) const_types: &'c [Option<Ty>],
    pub(super) block_id: Option<BlockId>,
    pub(super) solver: UnitSolver,
    pub(super) diagnostics: &'c mut Vec<Diagnostic>,
    locals: Vec<Option<Ty>>,
    let_states: Vec<LetState>,
    /// Per instance: the fresh variables standing for the child's unit parameters.
    instance_vars: Vec<Vec<UnitVar>>,
    /// Names of variables for messages.
    var_names: HashMap<UnitVar, String>,
    /// Where a variable of an instance first got its unit.
    var_origins: HashMap<UnitVar, Span>,
    /// In a study: what paths need.
    pub(super) study: Option<super::study::StudyScope<'c>>,
    /// While comparing operands, the other side is labelled "this is …".
    operand_labels: bool,
    /// Lets are being typed in dependency order: never recurse into a pending one.
    lets_typed: bool,
    /// The shape of every indexed value (`base` of `base[i]`), by the base's span.
    index_shapes: HashMap<Span, Shape>,
    /// Sized ports of native instances (`super::sized_ports`), once worked out; `None`
    /// when the sizing argument has no usable shape.
    port_shapes: HashMap<(InstanceId, LocalId), Option<Shape>>,
}

impl<'c> BlockChecker<'c> {
    /// A checker for a block, or for a study (no block) when `block_id` is `None`.
    pub fn new(
        program: &'c Program,
        signatures: &'c [Signature],
        const_types: &'c [Option<Ty>],
        block_id: Option<BlockId>,
        diagnostics: &'c mut Vec<Diagnostic>,
    ) -> BlockChecker<'c> {
        let mut solver = UnitSolver::new();
        let mut var_names = HashMap::new();
        let (locals, let_states, instance_count) = match block_id {
            Some(id) => {
                let block = program.block(id);
                for param in &block.unit_params {
                    let var = solver.rigid();
                    var_names.insert(var, param.name.clone());
                }
                let locals = signatures[id.index()].declared.clone();
                let states = block
                    .locals
                    .iter()
                    .map(|local| {
                        if local.kind == LocalKind::Let {
                            LetState::Pending
                        } else {
                            LetState::Done
                        }
                    })
                    .collect();
                (locals, states, block.instances.len())
            }
            None => (Vec::new(), Vec::new(), 0),
        };
        let mut checker = BlockChecker {
            program,
            signatures,
            const_types,
            block_id,
            solver,
            diagnostics,
            locals,
            let_states,
            instance_vars: Vec::new(),
            var_names,
            var_origins: HashMap::new(),
            study: None,
            operand_labels: false,
            lets_typed: false,
            index_shapes: HashMap::new(),
            port_shapes: HashMap::new(),
        };
        if let Some(id) = block_id {
            for index in 0..instance_count {
                let instance = &program.block(id).instances[index];
                let vars = checker.fresh_instance_vars(instance);
                checker.instance_vars.push(vars);
            }
        }
        checker
    }

    /// Fresh unit variables for an instance's block's unit parameters.
    pub fn fresh_instance_vars(&mut self, instance: &Instance) -> Vec<UnitVar> {
        let Some(child) = instance.block else {
            return Vec::new();
        };
        let child_block = self.program.block(child);
        child_block
            .unit_params
            .iter()
            .map(|param| {
                let var = self.solver.fresh();
                self.var_names
                    .insert(var, format!("{} of `{}`", param.name, instance.name.name));
                var
            })
            .collect()
    }

    fn block(&self) -> Option<&'c Block> {
        self.block_id.map(|id| self.program.block(id))
    }

    /// Check every equation, declaration and instance of the block.
    pub fn check_block(mut self) -> BlockTypes {
        let Some(block) = self.block() else {
            return BlockTypes::default();
        };
        // Lets first, each after the lets it reads, so that typing one never recurses into
        // another (a chain of 100 000 lets must not exhaust the stack).
        let lets: Vec<usize> = (0..block.locals.len())
            .filter(|index| block.locals[*index].kind == LocalKind::Let)
            .collect();
        let successors: Vec<Vec<usize>> = block
            .locals
            .iter()
            .map(|local| {
                let mut next = Vec::new();
                if let (LocalKind::Let, Some(value)) = (local.kind, &local.value) {
                    super::constant::reads(value, |read| {
                        if let ExprKind::Local(id) = read.kind
                            && block
                                .locals
                                .get(id.index())
                                .is_some_and(|other| other.kind == LocalKind::Let)
                        {
                            next.push(id.index());
                        }
                    });
                }
                next
            })
            .collect();
        self.lets_typed = true;
        for index in super::dependency_order(&successors) {
            if lets.binary_search(&index).is_ok() {
                let _ = self.type_let(LocalId(index as u32));
            }
        }
        for (index, local) in block.locals.iter().enumerate() {
            match local.kind {
                LocalKind::Let => {}
                LocalKind::Param | LocalKind::Input | LocalKind::State => {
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
                            let what = match local.kind {
                                LocalKind::State => "initial value",
                                _ => "default",
                            };
                            self.expect_ty(
                                &found,
                                value.span,
                                &declared,
                                Some(local.name.span),
                                what,
                            );
                        }
                        if local.kind == LocalKind::Param
                            && !super::constant::is_constant(self.program, block, value)
                        {
                            self.not_constant(value.span, "a param's default");
                        }
                    } else if local.kind == LocalKind::State && local.value.is_none() {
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
                LocalKind::Output => {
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
                LocalKind::LoopVar => {}
            }
        }
        for (index, instance) in block.instances.iter().enumerate() {
            self.check_instance(InstanceId(index as u32), instance);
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

    fn resolve_ty(&self, ty: &Ty) -> Ty {
        ty.with_unit(self.solver.resolve(&ty.unit))
    }

    fn check_instance(&mut self, id: InstanceId, instance: &Instance) {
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
            let declared_span = self.program.block(child).local(target).name.span;
            if let Some(found) = self.infer(&arg.value) {
                self.expect_ty(
                    &found,
                    arg.value.span,
                    &expected,
                    Some(declared_span),
                    &format!("argument `{}`", arg.name.name),
                );
            }
            let is_param = self.program.block(child).local(target).kind == LocalKind::Param;
            if let (true, Some(block)) = (is_param, self.block())
                && !super::constant::is_constant(self.program, block, &arg.value)
            {
                self.not_constant(arg.value.span, "a param's value");
            }
        }
    }

    /// The iterator of an instance array: a range of dimensionless numbers or a vector.
    fn check_iterator(&mut self, array: &ArraySpec) {
        let var = array.var.index();
        let element = match &array.iter.kind {
            ExprKind::Range { lo, hi } => {
                for end in [lo, hi] {
                    if let Some(ty) = self.infer(end) {
                        self.expect_ty(&ty, end.span, &Ty::number(), None, "range bound");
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
            && !super::constant::is_constant(self.program, block, &array.iter)
        {
            self.not_constant(array.iter.span, "the iterator of an instance array");
        }
        if var < self.locals.len() {
            self.locals[var] = element;
        }
    }

    fn not_constant(&mut self, span: Span, what: &str) {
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

    fn check_equation(&mut self, equation: &Equation) {
        let Some(block) = self.block() else { return };
        let found = self.infer(&equation.value);
        let Some(found) = found else { return };
        match &equation.target {
            Target::Warn(_) => self.expect_bool(&found, equation.value.span, "`warn when`"),
            Target::Output(local) => {
                let Some(expected) = self.locals.get(local.index()).cloned().flatten() else {
                    return;
                };
                let declared = block.local(*local).name.span;
                self.expect_ty(
                    &found,
                    equation.value.span,
                    &expected,
                    Some(declared),
                    &format!("output `{}`", block.local(*local).name.name),
                );
            }
            Target::Der(local) => {
                let Some(state) = self.locals.get(local.index()).cloned().flatten() else {
                    return;
                };
                let per_second = UnitTerm::known(crate::units::Dimension::TIME);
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
                        &format!("der {}", block.local(*local).name.name),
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
            Target::InstanceInput {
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
                let declared = child.map(|child| self.program.block(child).local(*port).name.span);
                let port_name = child
                    .map(|child| self.program.block(child).local(*port).name.name.clone())
                    .unwrap_or_default();
                self.expect_ty(
                    &found,
                    equation.value.span,
                    &expected,
                    declared,
                    &format!(
                        "input `{}.{port_name}`",
                        block.instances[instance.index()].name.name
                    ),
                );
            }
        }
    }

    fn check_instance_index(&mut self, instance: InstanceId, index: Option<&Expr>, span: Span) {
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
                    self.expect_ty(&ty, index.span, &Ty::number(), None, "instance index");
                }
                let length = inst.array.as_ref().and_then(|array| consteval::array_length(self.program, self.block_id?, array));
                self.check_element_index(index, length, &inst.name.name);
            }
            (false, None) => {}
        }
    }

    /// An index into an array of `length` elements (if known) must be a constant whole
    /// number in 1..=length.
    pub(super) fn check_element_index(&mut self, index: &Expr, length: Option<u64>, what: &str) {
        let constant = self
            .block()
            .is_none_or(|block| super::constant::is_constant(self.program, block, index));
        if !constant {
            self.not_constant(index.span, "an index");
            return;
        }
        let Some(value) = consteval::whole_index(self.program, self.block_id, index) else {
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

    /// The type of a child's port, with this instance's unit variables.
    fn instance_port_type(&mut self, instance: InstanceId, port: LocalId) -> Option<Ty> {
        let block = self.block()?;
        let child = block.instances.get(instance.index())?.block?;
        let declared = self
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
    /// (`super::sized_ports`): from the static shape of the instance's argument for that
    /// param, else of the param's default. `None` (and no report: the argument's own
    /// errors are reported where it is checked) when there is none.
    fn sized_port_shape(
        &mut self,
        instance: InstanceId,
        child: BlockId,
        port: LocalId,
    ) -> Option<Shape> {
        if let Some(known) = self.port_shapes.get(&(instance, port)) {
            return *known;
        }
        let child_block = self.program.block(child);
        let shape = super::sized_ports::sizing_param(
            &child_block.name.name,
            &child_block.local(port).name.name,
        )
        .and_then(|(param, extent)| {
            let param_id = child_block
                .locals
                .iter()
                .position(|local| local.kind == LocalKind::Param && local.name.name == param)?;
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
            super::sized_ports::port_shape(found, extent)
        });
        self.port_shapes.insert((instance, port), shape);
        shape
    }

    /// The type of a local (lets inferred on first use).
    pub fn local_type(&mut self, id: LocalId) -> Option<Ty> {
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
    fn type_let(&mut self, id: LocalId) -> Option<Ty> {
        let index = id.index();
        match self.let_states.get(index).copied() {
            Some(LetState::Pending) => {
                self.let_states[index] = LetState::InProgress;
                let local = self.block()?.locals.get(index)?;
                let value = local.value.as_ref()?;
                let found = self.infer(value);
                let ty = match (self.locals[index].clone(), found) {
                    (Some(declared), Some(found)) => {
                        self.expect_ty(
                            &found,
                            value.span,
                            &declared,
                            Some(local.name.span),
                            &format!("let `{}`", local.name.name),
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

    /// Names of unit variables for messages.
    pub fn namer(&self) -> impl Fn(UnitVar) -> String + 'static {
        let names = self.var_names.clone();
        move |var| names.get(&var).cloned().unwrap_or_else(|| "?".to_string())
    }

    /// Unify two units, remembering where instance variables got their units.
    fn unify(&mut self, a: &UnitTerm, b: &UnitTerm, at: Span) -> Result<(), UnifyError> {
        let unsolved: Vec<UnitVar> = a
            .vars
            .iter()
            .chain(b.vars.iter())
            .map(|(var, _)| *var)
            .filter(|var| !self.solver.is_rigid(*var) && self.solver.solution(*var).is_none())
            .collect();
        self.solver.unify(a, b)?;
        for var in unsolved {
            if self.solver.solution(var).is_some() {
                self.var_origins.entry(var).or_insert(at);
            }
        }
        Ok(())
    }

    /// Require `found` (at `span`) to have the type `expected` (declared at `declared`).
    pub fn expect_ty(
        &mut self,
        found: &Ty,
        span: Span,
        expected: &Ty,
        declared: Option<Span>,
        what: &str,
    ) -> bool {
        // An unsized `vec<U>` param (native blocks) takes a vector of any length, or a
        // matrix as its elements row after row.
        let any_length = expected.shape == Shape::Vector(0)
            && matches!(found.shape, Shape::Vector(_) | Shape::Matrix(..));
        if found.shape != expected.shape && !any_length {
            self.shape_mismatch(found, span, expected, declared, what);
            return false;
        }
        self.expect_unit(&found.unit, span, &expected.unit, declared, what)
    }

    fn shape_mismatch(
        &mut self,
        found: &Ty,
        span: Span,
        expected: &Ty,
        declared: Option<Span>,
        what: &str,
    ) {
        let names = self.namer();
        let (found_text, expected_text) = (
            show_ty(&self.resolve_ty(found), &names),
            show_ty(&self.resolve_ty(expected), &names),
        );
        let mut diagnostic = Diagnostic::new(
            Code::TypeMismatch,
            format!("{what} expects {expected_text}, found {found_text}"),
            span,
            format!("this is {found_text}"),
        );
        if let Some(declared) = declared {
            diagnostic =
                diagnostic.with_label(declared, format!("declared as {expected_text} here"));
        }
        self.diagnostics.push(diagnostic);
    }

    /// Require two units to agree; reports U001 or, for instance variables, U004.
    pub fn expect_unit(
        &mut self,
        found: &UnitTerm,
        span: Span,
        expected: &UnitTerm,
        declared: Option<Span>,
        what: &str,
    ) -> bool {
        let origins: Vec<(UnitVar, Span)> = found
            .vars
            .iter()
            .chain(expected.vars.iter())
            .filter_map(|(var, _)| self.var_origins.get(var).map(|origin| (*var, *origin)))
            .collect();
        match self.unify(found, expected, span) {
            Ok(()) => true,
            Err(UnifyError::Overflow) => {
                self.diagnostics.push(Diagnostic::new(
                    Code::UnitOverflow,
                    "unit exponent out of range",
                    span,
                    "here",
                ));
                false
            }
            Err(UnifyError::Mismatch { .. }) => {
                let names = self.namer();
                let found_resolved = self.solver.resolve(found);
                let expected_resolved = self.solver.resolve(expected);
                let (found_text, expected_text) = (
                    show_unit(&found_resolved, &names),
                    show_unit(&expected_resolved, &names),
                );
                let hint = unit_hint(&found_resolved, &expected_resolved, &names);
                let diagnostic = if let Some((var, origin)) = origins.first() {
                    let name = names(*var);
                    // The side that does not mention the variable is the new demand; the
                    // variable's current unit comes from its first use.
                    let earlier = show_unit(&self.solver.resolve(&UnitTerm::var(*var)), &names);
                    let here = if found.mentions(*var) {
                        expected_text.clone()
                    } else {
                        found_text.clone()
                    };
                    Diagnostic::new(Code::InconsistentGeneric, format!("inconsistent unit for {name}: {here} here, {earlier} elsewhere"), span, format!("needs {name} to be {here}"))
                        .with_label(*origin, format!("{name} became {earlier} here"))
                        .with_help("an instance of a unit-generic block has one unit per parameter; use a second instance for the other unit")
                } else {
                    let mut diagnostic = Diagnostic::new(
                        Code::UnitMismatch,
                        format!("{what} expects {expected_text}, found {found_text}"),
                        span,
                        format!("this is {found_text}"),
                    );
                    if let Some(declared) = declared {
                        let label = if self.operand_labels {
                            format!("this is {expected_text}")
                        } else {
                            format!("declared as {expected_text} here")
                        };
                        diagnostic = diagnostic.with_label(declared, label);
                    }
                    match hint {
                        Some(hint) => diagnostic.with_help(hint),
                        None => diagnostic,
                    }
                };
                self.diagnostics.push(diagnostic);
                false
            }
        }
    }

    /// Like [`Self::expect_unit`] where the other side is an operand, not a declaration.
    pub fn expect_operand_unit(
        &mut self,
        found: &UnitTerm,
        span: Span,
        expected: &UnitTerm,
        other: Span,
        what: &str,
    ) -> bool {
        self.operand_labels = true;
        let ok = self.expect_unit(found, span, expected, Some(other), what);
        self.operand_labels = false;
        ok
    }

    /// Unify without reporting; true when consistent.
    pub fn expect_unit_quiet(&mut self, a: &UnitTerm, b: &UnitTerm) -> bool {
        self.solver.unify(a, b).is_ok()
    }

    /// Infer the type of an expression; `None` after an error (already reported).
    pub fn infer(&mut self, expr: &Expr) -> Option<Ty> {
        match &expr.kind {
            ExprKind::Number { .. } => Some(Ty::number()),
            ExprKind::Bool(_) => Some(Ty::bool()),
            ExprKind::Str(_) => Some(Ty {
                shape: Shape::Str,
                unit: UnitTerm::ONE,
            }),
            ExprKind::Local(id) => self.local_type(*id),
            ExprKind::Const(id) => self.const_type(*id),
            ExprKind::BuiltinConst(Builtin::Time) => {
                Some(Ty::scalar(UnitTerm::known(crate::units::Dimension::TIME)))
            }
            ExprKind::BuiltinConst(_) => Some(Ty::number()),
            ExprKind::InstancePort {
                instance,
                index,
                port,
            } => {
                self.check_instance_index(*instance, index.as_deref(), expr.span);
                self.instance_port_type(*instance, *port)
            }
            ExprKind::Field { base, field } => {
                let base_ty = self.infer(base)?;
                self.field_of(base_ty, field)
            }
            ExprKind::Index { base, indices } => self.index(base, indices),
            ExprKind::Call {
                func,
                args,
                name_span,
            } => {
                let mut typed = Vec::with_capacity(args.len());
                for arg in args {
                    typed.push((self.infer(arg), arg.span));
                }
                builtins::call(self, *func, args, &typed, *name_span, expr.span)
            }
            ExprKind::Unary { op, operand } => {
                let ty = self.infer(operand)?;
                match op {
                    UnaryOp::Not => {
                        self.expect_bool(&ty, operand.span, "`not`");
                        Some(Ty::bool())
                    }
                    UnaryOp::Neg | UnaryOp::Plus => {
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
            ExprKind::Compare { op, lhs, rhs } => {
                let (left, right) = (self.infer(lhs), self.infer(rhs));
                let (left, right) = (left?, right?);
                let equality = matches!(op, BinOp::Eq | BinOp::Ne);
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
                self.expect_operand_unit(
                    &right.unit,
                    rhs.span,
                    &left.unit,
                    lhs.span,
                    &format!("`{}`", op.symbol()),
                );
                Some(Ty::bool())
            }
            ExprKind::Chain { first, rest } => self.chain(first, rest),
            ExprKind::If {
                cond,
                then,
                otherwise,
            } => {
                if let Some(cond_ty) = self.infer(cond) {
                    self.expect_bool(&cond_ty, cond.span, "`if`");
                }
                let (then_ty, else_ty) = (self.infer(then), self.infer(otherwise));
                let (then_ty, else_ty) = (then_ty?, else_ty?);
                self.expect_ty(
                    &else_ty,
                    otherwise.span,
                    &then_ty,
                    Some(then.span),
                    "the `else` branch",
                );
                Some(then_ty)
            }
            ExprKind::Vector(elements) => self.vector(elements, expr.span),
            ExprKind::Matrix(rows) => self.matrix(rows, expr.span),
            ExprKind::WithUnit { value, unit } => {
                let ty = self.infer(value)?;
                let params = self
                    .block()
                    .map(|block| block.unit_params.as_slice())
                    .unwrap_or(&[]);
                let block = self.block();
                let program = self.program;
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
                        .any(|scope| matches!(scope.get(name), Some(ItemRef::Const(_))))
                };
                let read =
                    super::types::read_unit_in_scope(unit, params, &is_name, self.diagnostics)?;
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
            ExprKind::Range { .. } => {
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
            ExprKind::Path(_)
            | ExprKind::Study(_)
            | ExprKind::Apply { .. }
            | ExprKind::Model(_) => super::study::infer_study_expr(self, expr),
            ExprKind::Error => None,
        }
    }

    /// The component `.x`… of a value of type `base_ty`.
    pub(super) fn field_of(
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

    fn const_type(&mut self, id: ConstId) -> Option<Ty> {
        let constant = self.program.consts.get(id.index())?;
        let mut sink = Vec::new();
        if let Some(ty) = &constant.ty {
            return read_type(ty, &[], &mut sink);
        }
        self.const_types.get(id.index()).cloned().flatten()
    }

    fn expect_bool(&mut self, ty: &Ty, span: Span, what: &str) {
        if ty.shape != Shape::Bool {
            let names = self.namer();
            self.diagnostics.push(
                Diagnostic::new(
                    Code::NotBool,
                    format!(
                        "{what} needs a boolean, found {}",
                        show_ty(&self.resolve_ty(ty), &names)
                    ),
                    span,
                    "not a boolean",
                )
                .with_help("compare it: `x > 0 m`"),
            );
        }
    }

    fn index(&mut self, base: &Expr, indices: &[Expr]) -> Option<Ty> {
        let base_ty = self.infer(base)?;
        self.index_shapes.insert(base.span, base_ty.shape);
        self.index_of(base_ty, base.span, indices)
    }

    /// Index a value of type `base_ty`.
    pub(super) fn index_of(
        &mut self,
        base_ty: Ty,
        base_span: Span,
        indices: &[Expr],
    ) -> Option<Ty> {
        let mut values = Vec::new();
        for index in indices {
            let ty = self.infer(index);
            if let Some(ty) = ty {
                self.expect_ty(&ty, index.span, &Ty::number(), None, "an index");
            }
            values.push(self.const_value(index).and_then(|value| value.scalar()));
            if let Some(block) = self.block()
                && !super::constant::is_constant(self.program, block, index)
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

    /// Fold a constant expression in this block's scope (params unknown).
    pub fn const_value(&self, expr: &Expr) -> Option<Value> {
        consteval::eval(
            expr,
            ConstEnv {
                program: self.program,
                block: self.block_id,
                locals: None,
            },
        )
    }

    fn vector(&mut self, elements: &[Expr], span: Span) -> Option<Ty> {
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
                        self.expect_operand_unit(
                            &ty.unit,
                            element.span,
                            &first_ty.unit,
                            first_span,
                            "a vector element",
                        )
                    } else {
                        self.expect_ty(
                            &ty,
                            element.span,
                            &first_ty,
                            Some(first_span),
                            "a vector element",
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

    fn matrix(&mut self, rows: &[Vec<Expr>], span: Span) -> Option<Ty> {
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
                        ok &= self.expect_operand_unit(
                            &ty.unit,
                            element.span,
                            &first,
                            first_span,
                            "a matrix element",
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

    fn chain(&mut self, first: &Expr, rest: &[(BinOp, Span, Expr)]) -> Option<Ty> {
        if rest.first().is_some_and(|(op, _, _)| *op == BinOp::Pow) {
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
        op: BinOp,
        op_span: Span,
        left: Ty,
        left_span: Span,
        right: Ty,
        right_span: Span,
    ) -> Option<Ty> {
        let names_text =
            |checker: &Self, ty: &Ty| show_ty(&checker.resolve_ty(ty), &checker.namer());
        match op {
            BinOp::And | BinOp::Or => {
                self.expect_bool(&left, left_span, &format!("`{}`", op.symbol()));
                self.expect_bool(&right, right_span, &format!("`{}`", op.symbol()));
                Some(Ty::bool())
            }
            BinOp::Add | BinOp::Sub => {
                if !left.shape.is_numeric() || left.shape != right.shape {
                    let (l, r) = (names_text(self, &left), names_text(self, &right));
                    self.diagnostics.push(
                        Diagnostic::new(
                            Code::TypeMismatch,
                            format!(
                                "cannot {} {r} {} {l}",
                                if op == BinOp::Add { "add" } else { "subtract" },
                                if op == BinOp::Add { "to" } else { "from" }
                            ),
                            op_span,
                            "here",
                        )
                        .with_label(left_span, format!("this is {l}"))
                        .with_label(right_span, format!("this is {r}")),
                    );
                    return None;
                }
                let ok = self.expect_operand_unit(
                    &right.unit,
                    right_span,
                    &left.unit,
                    left_span,
                    &format!("`{}`", op.symbol()),
                );
                ok.then_some(left)
            }
            BinOp::Mul | BinOp::Div => {
                let unit = if op == BinOp::Mul {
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
                    (BinOp::Mul, Shape::Scalar, shape) if shape.is_numeric() => Some(shape),
                    (_, shape, Shape::Scalar) if shape.is_numeric() => Some(shape),
                    (BinOp::Mul, Shape::Matrix(r, k), Shape::Vector(n)) if k == n => {
                        Some(Shape::Vector(r))
                    }
                    (BinOp::Mul, Shape::Matrix(r, k), Shape::Matrix(n, c)) if k == n => {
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
                                    if op == BinOp::Mul {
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
    fn power_chain(&mut self, first: &Expr, rest: &[(BinOp, Span, Expr)]) -> Option<Ty> {
        let mut operands: Vec<&Expr> = vec![first];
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
            "an exponent",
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

/// Replace `UnitVar(i)` by `vars[i]`.
pub fn substitute(unit: &UnitTerm, vars: &[UnitVar]) -> Option<UnitTerm> {
    let mut result = UnitTerm::known(unit.dim);
    for (var, exponent) in &unit.vars {
        let replacement = match vars.get(var.0 as usize) {
            Some(replacement) => UnitTerm::var(*replacement),
            None => UnitTerm::var(*var),
        };
        result = result.checked_mul(&replacement.checked_pow(*exponent)?)?;
    }
    Some(result)
}

/// Replace `UnitVar(i)` by the term `terms[i]`.
pub fn substitute_terms(unit: &UnitTerm, terms: &[UnitTerm]) -> Option<UnitTerm> {
    let mut result = UnitTerm::known(unit.dim);
    for (var, exponent) in &unit.vars {
        let replacement = terms
            .get(var.0 as usize)
            .cloned()
            .unwrap_or_else(|| UnitTerm::var(*var));
        result = result.checked_mul(&replacement.checked_pow(*exponent)?)?;
    }
    Some(result)
}

fn keyword(kind: LocalKind) -> &'static str {
    match kind {
        LocalKind::Param => "param",
        LocalKind::Input => "in",
        LocalKind::Output => "out",
        LocalKind::State => "state",
        LocalKind::Let => "let",
        LocalKind::LoopVar => "for",
    }
}

/// A help line for a unit mismatch, where the difference is telling.
fn unit_hint(
    found: &UnitTerm,
    expected: &UnitTerm,
    names: &dyn Fn(UnitVar) -> String,
) -> Option<String> {
    let (Some(found_dim), Some(expected_dim)) = (found.is_known(), expected.is_known()) else {
        return None;
    };
    if found_dim.is_none() {
        return Some(format!(
            "write the unit after the number, e.g. `2 {}`",
            expected_dim.describe().split(' ').next().unwrap_or("m")
        ));
    }
    let ratio = expected_dim.checked_div(&found_dim)?;
    let time = crate::units::Dimension::TIME;
    let ratio_text = show_unit(&UnitTerm::known(ratio), names);
    if ratio == time {
        return Some(
            "multiply by a time (e.g. the step or a time constant) to get there".to_string(),
        );
    }
    if ratio.checked_mul(&time).is_some_and(|d| d.is_none()) {
        return Some("divide by a time (e.g. a time constant) to get there".to_string());
    }
    Some(format!("the two differ by a factor in {ratio_text}"))
}

/// The shape of a literal default (a number, a vector or a matrix of numbers), without
/// checking it: what a sized port of a native instance takes when the param is not set.
fn default_shape(value: &Expr) -> Option<Shape> {
    match &value.kind {
        ExprKind::Number { .. } => Some(Shape::Scalar),
        ExprKind::WithUnit { value, .. } => default_shape(value),
        ExprKind::Vector(elements) => Some(Shape::Vector(elements.len() as u32)),
        ExprKind::Matrix(rows) => Some(Shape::Matrix(
            rows.len() as u32,
            rows.first().map(Vec::len).unwrap_or(0) as u32,
        )),
        _ => None,
    }
}
