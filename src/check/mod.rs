//! Check: the resolved program in, types, shapes, units, structure and algebraic loops out.
//!
//! In: a [`hir::Program`]. Out: [`Checked`] (the type of every local of every block, with
//! units; per block the direct-feedthrough summary of its ports) and diagnostics. It never
//! reads files and never evaluates signals; it folds only constant expressions.

mod builtins;
mod constant;
pub mod consteval;
pub mod infer;
pub mod loops;
mod structure;
mod study;
pub mod types;

pub use builtins::signature as builtin_signature;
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
    /// Diagnostics of this stage.
    pub diagnostics: Vec<Diagnostic>,
}

/// Check a program.
pub fn check(program: &hir::Program) -> Checked {
    let mut diagnostics = Vec::new();
    let signatures = infer::signatures(program, &mut diagnostics);
    let mut block_types = Vec::with_capacity(program.blocks.len());
    for index in 0..program.blocks.len() {
        let checker = infer::BlockChecker::new(
            program,
            &signatures,
            Some(hir::BlockId(index as u32)),
            &mut diagnostics,
        );
        block_types.push(checker.check_block());
    }
    for constant in &program.consts {
        check_const(program, &signatures, constant, &mut diagnostics);
    }
    for index in 0..program.blocks.len() {
        structure::check_block(program, hir::BlockId(index as u32), &mut diagnostics);
    }
    let in_cycle = structure::check_recursion(program, &mut diagnostics);
    let feedthrough = loops::check_loops(program, &in_cycle, &mut diagnostics);
    structure::check_instance_trees(program, &in_cycle, &mut diagnostics);
    for study in &program.studies {
        study::check_study(program, &signatures, &block_types, study, &mut diagnostics);
    }
    Checked {
        block_types,
        feedthrough,
        diagnostics,
    }
}

fn check_const(
    program: &hir::Program,
    signatures: &[infer::Signature],
    constant: &hir::Const,
    diagnostics: &mut Vec<Diagnostic>,
) {
    let mut checker = infer::BlockChecker::new(program, signatures, None, diagnostics);
    let found = checker.infer(&constant.value);
    if let (Some(found), Some(ty)) = (found, &constant.ty) {
        let mut sink = Vec::new();
        if let Some(declared) = types::read_type(ty, &[], &mut sink) {
            checker.expect_ty(
                &found,
                constant.value.span,
                &declared,
                Some(constant.name.span),
                &format!("constant `{}`", constant.name.name),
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
}
