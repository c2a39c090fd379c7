//! Type, shape and unit inference for one block body (or one study). A unit-generic block
//! is checked once with its unit parameters rigid; each child instance gets fresh unit
//! variables for the child's parameters, solved by unification with what it is connected to.
//!
//! In: a [`Context`] (the program, the blocks' signatures, the constants' types) and one
//! block. Out: its [`BlockTypes`] and diagnostics. This file holds the checker's types; each
//! phase adds an `impl BlockChecker` of its own: `block.rs` (declarations, instances,
//! equations, lets), `expr.rs` (expressions), `unify.rs` (comparing types and units, in a
//! [`Situation`] that decides the message), `call.rs` (built-in calls, read from the
//! `check::builtins` table) and `paths.rs` (signal paths of studies). The checker never
//! reads files and never evaluates signals; it knows nothing of `check::study`, which
//! drives it.

mod block;
mod call;
mod expr;
mod paths;
mod unify;

use std::collections::HashMap;

use crate::base::{Code, Diagnostic, Span};
use crate::check::types::{Shape, Ty, read_type};
use crate::resolve::hir;
use crate::units::{UnitSolver, UnitTerm, UnitVar};

/// What every checker reads: the program and what was found about it before any block is
/// checked.
#[derive(Clone, Copy)]
pub struct Context<'c> {
    /// The resolved program.
    pub program: &'c hir::Program,
    /// Every block's declared types.
    pub signatures: &'c [Signature],
    /// Inferred types of constants without a written type (computed once, in order).
    pub const_types: &'c [Option<Ty>],
}

/// What paths in a study need to be typed.
#[derive(Clone)]
pub struct StudyScope<'s> {
    /// Types found in every block.
    pub block_types: &'s [BlockTypes],
    /// The units given to the model block's unit parameters.
    pub root_units: Vec<UnitTerm>,
}

/// Where a type or a unit is demanded (gleam's `UnifyErrorSituation`): it names the subject
/// of a mismatch message ("argument `h` expects m, found s") and decides how the other side
/// is labelled: "declared as … here" for a declaration, "this is …" for another operand.
#[derive(Clone, Copy, Debug)]
pub enum Situation<'a> {
    /// A param's default.
    Default,
    /// A state's initial value.
    InitialValue,
    /// The value of a constant with a written type.
    Constant(&'a str),
    /// An argument of an instantiation, by param or input name.
    Argument(&'a str),
    /// The value of a `let` with a written type.
    Let(&'a str),
    /// The equation of an output.
    Output(&'a str),
    /// `der state = …`.
    Derivative(&'a str),
    /// The equation of a child's input `instance.port`.
    Input {
        /// The child instance.
        instance: &'a str,
        /// Its input.
        port: &'a str,
    },
    /// The `else` branch of an `if`, against the `then` branch.
    ElseBranch,
    /// A bound of an instance array's range.
    RangeBound,
    /// The index of an instance array.
    InstanceIndex,
    /// An index of a vector or a matrix.
    Index,
    /// The exponent of `^`.
    Exponent,
    /// A study setting or a solver argument, by name.
    Setting(&'a str),
    /// The unit written for a logged column, against the signal's.
    ColumnUnit,
    /// A perturbation's distribution, by name, against the varied param.
    Distribution(&'a str),
    /// An operand of an operator (`+`, `<`, `and`, `not`…), against the other operand.
    Operator(&'a str),
    /// An argument of a built-in, against its first argument.
    Call(&'a str),
    /// An element of a vector literal, against the first element.
    VectorElement,
    /// An element of a matrix literal, against the first element.
    MatrixElement,
    /// The condition of `warn when`.
    WarnCondition,
    /// The condition of an `if`.
    IfCondition,
}

impl Situation<'_> {
    /// The subject of the message: "`+`", "argument `h`", "a vector element".
    pub fn subject(self) -> String {
        match self {
            Situation::Default => "default".to_string(),
            Situation::InitialValue => "initial value".to_string(),
            Situation::Constant(name) => format!("constant `{name}`"),
            Situation::Argument(name) => format!("argument `{name}`"),
            Situation::Let(name) => format!("let `{name}`"),
            Situation::Output(name) => format!("output `{name}`"),
            Situation::Derivative(name) => format!("der {name}"),
            Situation::Input { instance, port } => format!("input `{instance}.{port}`"),
            Situation::ElseBranch => "the `else` branch".to_string(),
            Situation::RangeBound => "range bound".to_string(),
            Situation::InstanceIndex => "instance index".to_string(),
            Situation::Index => "an index".to_string(),
            Situation::Exponent => "an exponent".to_string(),
            Situation::ColumnUnit => "the column unit".to_string(),
            Situation::Setting(name)
            | Situation::Distribution(name)
            | Situation::Operator(name)
            | Situation::Call(name) => format!("`{name}`"),
            Situation::VectorElement => "a vector element".to_string(),
            Situation::MatrixElement => "a matrix element".to_string(),
            Situation::WarnCondition => "`warn when`".to_string(),
            Situation::IfCondition => "`if`".to_string(),
        }
    }

    /// Whether the other side is an operand of the same expression rather than a
    /// declaration: its label then says what it is, not where it was declared.
    pub fn between_operands(self) -> bool {
        matches!(
            self,
            Situation::Operator(_)
                | Situation::Call(_)
                | Situation::VectorElement
                | Situation::MatrixElement
        )
    }
}

/// The declared types of a block's locals, in terms of its unit parameters
/// (`UnitVar(i)` is parameter `i`).
#[derive(Clone, Debug, Default)]
pub struct Signature {
    /// Per local; `None` for lets without a written type, loop variables and bad types.
    pub declared: Vec<Option<Ty>>,
}

/// Build the signature of every block, reporting bad written types once.
pub fn signatures(program: &hir::Program, diagnostics: &mut Vec<Diagnostic>) -> Vec<Signature> {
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
                    // from its params (`check::sized_ports`).
                    let sized_port = block.native
                        && matches!(local.kind, hir::LocalKind::Input | hir::LocalKind::Output)
                        && crate::check::sized_ports::sizing_param(
                            &block.name.name,
                            &local.name.name,
                        )
                        .is_some();
                    if ty.shape == Shape::Vector(0)
                        && !(block.native && local.kind == hir::LocalKind::Param)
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
    /// (`check::sized_ports`), by instance and port index.
    pub port_shapes: HashMap<(hir::InstanceId, hir::LocalId), Shape>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum LetState {
    Pending,
    InProgress,
    Done,
}

/// The checker of one block.
pub struct BlockChecker<'c> {
    /// The program and what was found about it before.
    pub(in crate::check) cx: Context<'c>,
    pub(in crate::check) block_id: Option<hir::BlockId>,
    pub(in crate::check) solver: UnitSolver,
    pub(in crate::check) diagnostics: &'c mut Vec<Diagnostic>,
    locals: Vec<Option<Ty>>,
    let_states: Vec<LetState>,
    /// Per instance: the fresh variables standing for the child's unit parameters.
    instance_vars: Vec<Vec<UnitVar>>,
    /// Names of variables for messages.
    var_names: HashMap<UnitVar, String>,
    /// Where a variable of an instance first got its unit.
    var_origins: HashMap<UnitVar, Span>,
    /// In a study: what paths need.
    pub(in crate::check) study: Option<StudyScope<'c>>,
    /// Lets are being typed in dependency order: never recurse into a pending one.
    lets_typed: bool,
    /// The shape of every indexed value (`base` of `base[i]`), by the base's span.
    index_shapes: HashMap<Span, Shape>,
    /// Sized ports of native instances (`check::sized_ports`), once worked out; `None`
    /// when the sizing argument has no usable shape.
    port_shapes: HashMap<(hir::InstanceId, hir::LocalId), Option<Shape>>,
}

impl<'c> BlockChecker<'c> {
    /// A checker for a block, or for a study (no block) when `block_id` is `None`.
    pub fn new(
        cx: Context<'c>,
        block_id: Option<hir::BlockId>,
        diagnostics: &'c mut Vec<Diagnostic>,
    ) -> BlockChecker<'c> {
        let mut solver = UnitSolver::new();
        let mut var_names = HashMap::new();
        let (locals, let_states, instance_count) = match block_id {
            Some(id) => {
                let block = cx.program.block(id);
                for param in &block.unit_params {
                    let var = solver.rigid();
                    var_names.insert(var, param.name.clone());
                }
                let locals = cx.signatures[id.index()].declared.clone();
                let states = block
                    .locals
                    .iter()
                    .map(|local| {
                        if local.kind == hir::LocalKind::Let {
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
            cx,
            block_id,
            solver,
            diagnostics,
            locals,
            let_states,
            instance_vars: Vec::new(),
            var_names,
            var_origins: HashMap::new(),
            study: None,
            lets_typed: false,
            index_shapes: HashMap::new(),
            port_shapes: HashMap::new(),
        };
        if let Some(id) = block_id {
            for index in 0..instance_count {
                let instance = &cx.program.block(id).instances[index];
                let vars = checker.fresh_instance_vars(instance);
                checker.instance_vars.push(vars);
            }
        }
        checker
    }

    /// Fresh unit variables for an instance's block's unit parameters.
    pub fn fresh_instance_vars(&mut self, instance: &hir::Instance) -> Vec<UnitVar> {
        let Some(child) = instance.block else {
            return Vec::new();
        };
        let child_block = self.cx.program.block(child);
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

    pub(in crate::check) fn block(&self) -> Option<&'c hir::Block> {
        self.block_id.map(|id| self.cx.program.block(id))
    }

    pub(in crate::check) fn resolve_ty(&self, ty: &Ty) -> Ty {
        ty.with_unit(self.solver.resolve(&ty.unit))
    }

    /// Names of unit variables for messages.
    pub fn namer(&self) -> impl Fn(UnitVar) -> String + 'static {
        let names = self.var_names.clone();
        move |var| names.get(&var).cloned().unwrap_or_else(|| "?".to_string())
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
