//! Check: the resolved program in, types, shapes, units, structure and algebraic loops out.
//!
//! In: a [`hir::Program`]. Out: [`Checked`] (the type of every local of every block, with
//! units; per block the direct-feedthrough summary of its ports) and diagnostics. It never
//! reads files and never evaluates signals; it folds only constant expressions.

pub mod builtins;
mod constant;
pub mod consteval;
mod graph;
pub mod infer;
pub mod loops;
pub mod sized_ports;
mod structure;
mod study;
pub mod summary;
pub mod types;

pub use builtins::signature as builtin_signature;
pub use graph::dependency_order;
pub use structure::{MAX_DEPTH, MAX_INSTANCES};

use crate::base::Diagnostic;
use crate::resolve::hir;

/// What checking found.
#[derive(Debug, Default)]
pub struct Checked {
    /// Per block: the types of its locals (lets inferred), in terms of its unit params.
    pub block_types: Vec<infer::BlockTypes>,
    /// Per block, per output: the inputs it depends on directly.
    pub feedthrough: loops::Feedthrough,
    /// Types of constants without a written type.
    pub const_types: Vec<Option<types::Ty>>,
    /// Diagnostics of this stage.
    pub diagnostics: Vec<Diagnostic>,
}

/// Check a program.
pub fn check(program: &hir::Program) -> Checked {
    let mut diagnostics = Vec::new();
    let signatures = infer::signatures(program, &mut diagnostics);
    let (consts_on_cycles, const_order) = check_constant_cycles(program, &mut diagnostics);
    // Constants in dependency order, so each one's type is known before it is used.
    let mut const_types: Vec<Option<types::Ty>> = vec![None; program.consts.len()];
    for index in const_order {
        if !consts_on_cycles[index] {
            const_types[index] = check_const(
                infer::Context {
                    program,
                    signatures: &signatures,
                    const_types: &const_types,
                },
                &program.consts[index],
                &mut diagnostics,
            );
        }
    }
    let mut block_types = Vec::with_capacity(program.blocks.len());
    for index in 0..program.blocks.len() {
        let checker = infer::BlockChecker::new(
            infer::Context {
                program,
                signatures: &signatures,
                const_types: &const_types,
            },
            Some(hir::BlockId(index as u32)),
            &mut diagnostics,
        );
        block_types.push(checker.check_block());
    }
    for index in 0..program.blocks.len() {
        structure::check_block(program, hir::BlockId(index as u32), &mut diagnostics);
    }
    let in_cycle = structure::check_recursion(program, &mut diagnostics);
    let feedthrough = loops::check_loops(program, &in_cycle, &mut diagnostics);
    structure::check_instance_trees(program, &in_cycle, &mut diagnostics);
    for study in &program.studies {
        study::check_study(
            infer::Context {
                program,
                signatures: &signatures,
                const_types: &const_types,
            },
            &block_types,
            study,
            &mut diagnostics,
        );
    }
    Checked {
        block_types,
        feedthrough,
        const_types,
        diagnostics,
    }
}

/// Check one constant; returns its type (declared, else inferred).
fn check_const(
    cx: infer::Context,
    constant: &hir::Const,
    diagnostics: &mut Vec<Diagnostic>,
) -> Option<types::Ty> {
    let mut checker = infer::BlockChecker::new(cx, None, diagnostics);
    let found = checker.infer(&constant.value);
    let found_ok = found.is_some();
    let result = found.clone();
    if let (Some(found), Some(ty)) = (found, &constant.ty) {
        let mut sink = Vec::new();
        if let Some(declared) = types::read_type(ty, &[], &mut sink) {
            checker.expect_ty(
                &found,
                constant.value.span,
                &declared,
                Some(constant.name.span),
                infer::Situation::Constant(&constant.name.name),
            );
        }
        checker.diagnostics.extend(sink);
    }
    if checker.const_value(&constant.value).is_none()
        && !matches!(constant.value.kind, hir::ExprKind::Error)
    {
        checker.diagnostics.push(
            crate::base::Diagnostic::new(
                crate::base::Code::NotConstant,
                format!("constant `{}` is not constant", constant.name.name),
                constant.value.span,
                "cannot be computed before the run",
            )
            .with_help("constants are made of numbers, units and other constants"),
        );
    }
    if found_ok {
        checker.check_finite(&constant.value);
    }
    match &constant.ty {
        Some(ty) => types::read_type(ty, &[], &mut Vec::new()),
        None => result,
    }
}

/// Params of one block whose defaults depend on each other in a cycle, and constants that
/// do: each cycle reported once. Returns which constants are on cycles (not to be reported
/// again) and an order of the constants with every constant after those it uses.
fn check_constant_cycles(
    program: &hir::Program,
    diagnostics: &mut Vec<Diagnostic>,
) -> (Vec<bool>, Vec<usize>) {
    use crate::base::Code;
    let name_list = |names: Vec<String>| {
        names
            .iter()
            .map(|name| format!("`{name}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for block in &program.blocks {
        let params: Vec<(usize, &hir::Local)> = block
            .locals
            .iter()
            .enumerate()
            .filter(|(_, local)| local.kind == hir::LocalKind::Param)
            .collect();
        let position = |local: usize| params.iter().position(|(index, _)| *index == local);
        let successors: Vec<Vec<usize>> = params
            .iter()
            .map(|(_, local)| {
                let mut next = Vec::new();
                if let Some(value) = &local.value {
                    constant::reads(value, |read| {
                        if let hir::ExprKind::Local(id) = read.kind
                            && let Some(target) = position(id.index())
                        {
                            next.push(target);
                        }
                    });
                }
                next
            })
            .collect();
        for mut component in loops::cyclic_components(&successors) {
            component.sort();
            let names: Vec<String> = component
                .iter()
                .map(|member| params[*member].1.name.name.clone())
                .collect();
            let first = params[component[0]].1;
            let mut diagnostic = Diagnostic::new(
                Code::NotConstant,
                format!(
                    "the defaults of params {} depend on each other",
                    name_list(names)
                ),
                first.name.span,
                "in a cycle of defaults",
            )
            .with_help("give one of them a value that does not depend on the others");
            for member in &component[1..] {
                diagnostic =
                    diagnostic.with_label(params[*member].1.name.span, "part of the cycle");
            }
            diagnostics.push(diagnostic);
        }
    }
    let successors: Vec<Vec<usize>> = program
        .consts
        .iter()
        .map(|constant| {
            let mut next = Vec::new();
            let mut stack = vec![&constant.value];
            while let Some(expr) = stack.pop() {
                if let hir::ExprKind::Const(id) = expr.kind {
                    next.push(id.index());
                }
                constant::children(expr, &mut stack);
            }
            next
        })
        .collect();
    let mut on_cycle = vec![false; program.consts.len()];
    for mut component in loops::cyclic_components(&successors) {
        component.sort();
        let names: Vec<String> = component
            .iter()
            .map(|member| program.consts[*member].name.name.clone())
            .collect();
        let first = &program.consts[component[0]];
        let mut diagnostic = Diagnostic::new(
            Code::NotConstant,
            format!("constants {} depend on each other", name_list(names)),
            first.name.span,
            "in a cycle of constants",
        )
        .with_help("give one of them a value that does not depend on the others");
        for member in &component {
            on_cycle[*member] = true;
            if *member != component[0] {
                diagnostic =
                    diagnostic.with_label(program.consts[*member].name.span, "part of the cycle");
            }
        }
        diagnostics.push(diagnostic);
    }
    (on_cycle, dependency_order(&successors))
}
