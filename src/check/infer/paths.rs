//! Typing signal paths of studies (`model.body.vel.x`, `model.sats[2].pos`) and the other
//! study-only expression forms. In: a path resolved to instances and a local, and the
//! study's [`StudyScope`](super::StudyScope) (every block's types, the model's unit arguments). Out: the path's
//! type, with the units its instances were given. Checking the study's settings is
//! `check::study`'s, which sets the scope.

use super::{BlockChecker, substitute_terms};
use crate::base::{Code, Diagnostic, Span};
use crate::check::consteval;
use crate::check::types::{Shape, Ty};
use crate::resolve::hir;

impl BlockChecker<'_> {
    /// Types of study-only expression forms.
    pub(in crate::check) fn infer_study_expr(&mut self, expr: &hir::Expr) -> Option<Ty> {
        let checker = self;
        match &expr.kind {
            hir::ExprKind::Path(path) => checker.path_type(path, expr.span),
            hir::ExprKind::Study(_) | hir::ExprKind::Model(_) | hir::ExprKind::Apply { .. } => {
                checker.diagnostics.push(Diagnostic::new(
                    Code::TypeMismatch,
                    "not a value",
                    expr.span,
                    "not allowed here",
                ));
                None
            }
            _ => None,
        }
    }

    /// The type of a signal path from the study's model, through the instance hierarchy.
    fn path_type(&mut self, path: &hir::SignalPath, span: Span) -> Option<Ty> {
        let checker = self;
        let scope = checker.study.clone()?;
        let mut units = scope.root_units.clone();
        for step in &path.instances {
            let parent_types = scope.block_types.get(step.parent.index())?;
            let child_units = parent_types.instance_units.get(step.instance.index())?;
            units = child_units
                .iter()
                .map(|unit| substitute_terms(unit, &units))
                .collect::<Option<Vec<_>>>()?;
            if let Some(index) = &step.index {
                let instance =
                    &checker.cx.program.block(step.parent).instances[step.instance.index()];
                let length = instance.array.as_ref().and_then(|array| {
                    consteval::array_length(checker.cx.program, step.parent, array)
                });
                let name = instance.name.name.clone();
                checker.check_element_index(index, length, &name);
            }
        }
        let Some((block, local)) = path.signal else {
            checker.diagnostics.push(
                Diagnostic::new(
                    Code::InvalidPath,
                    format!("`{}` is an instance, not a signal", path.text),
                    span,
                    "not a signal",
                )
                .with_help("name one of its ports"),
            );
            return None;
        };
        let ty = scope
            .block_types
            .get(block.index())?
            .locals
            .get(local.index())?
            .clone()?;
        let unit = substitute_terms(&ty.unit, &units)?;
        let mut ty = ty.with_unit(unit);
        // A port a native primitive sizes from its params has its instance's shape.
        if ty.shape == Shape::Vector(0)
            && let Some(step) = path.instances.last()
        {
            ty.shape = *scope
                .block_types
                .get(step.parent.index())?
                .port_shapes
                .get(&(step.instance, local))?;
        }
        for component in &path.components {
            ty = match &component.kind {
                hir::ExprKind::Field { field, .. } => checker.field_of(ty, field)?,
                hir::ExprKind::Index { indices, .. } => {
                    checker.index_of(ty, component.span, indices)?
                }
                _ => return None,
            };
        }
        Some(ty)
    }
}
