//! Comparing types and units: the one place that turns a disagreement into a T001, U001
//! or U004 diagnostic. In: the two sides, their spans and the [`Situation`], which decides
//! the message and the labels. Out: whether they agree (units unified). It must not infer
//! types; callers hand it types they have inferred.

use super::{BlockChecker, Situation};
use crate::base::{Code, Diagnostic, Span};
use crate::check::types::{Shape, Ty, show_ty, show_unit};
use crate::units::{Dimension, UnifyError, UnitTerm, UnitVar};

impl<'c> BlockChecker<'c> {
    /// Unify two units, remembering where instance variables got their units.
    pub(in crate::check) fn unify(
        &mut self,
        a: &UnitTerm,
        b: &UnitTerm,
        at: Span,
    ) -> Result<(), UnifyError> {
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
        situation: Situation,
    ) -> bool {
        // An unsized `vec<U>` param (native blocks) takes a vector of any length, or a
        // matrix as its elements row after row.
        let any_length = expected.shape == Shape::Vector(0)
            && matches!(found.shape, Shape::Vector(_) | Shape::Matrix(..));
        if found.shape != expected.shape && !any_length {
            self.shape_mismatch(found, span, expected, declared, situation);
            return false;
        }
        self.expect_unit(&found.unit, span, &expected.unit, declared, situation)
    }

    pub(in crate::check) fn shape_mismatch(
        &mut self,
        found: &Ty,
        span: Span,
        expected: &Ty,
        declared: Option<Span>,
        situation: Situation,
    ) {
        let names = self.namer();
        let (found_text, expected_text) = (
            show_ty(&self.resolve_ty(found), &names),
            show_ty(&self.resolve_ty(expected), &names),
        );
        let mut diagnostic = Diagnostic::new(
            Code::TypeMismatch,
            format!(
                "{} expects {expected_text}, found {found_text}",
                situation.subject()
            ),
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
        situation: Situation,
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
                        format!(
                            "{} expects {expected_text}, found {found_text}",
                            situation.subject()
                        ),
                        span,
                        format!("this is {found_text}"),
                    );
                    if let Some(declared) = declared {
                        let label = if situation.between_operands() {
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

    /// Unify without reporting; true when consistent.
    pub fn expect_unit_quiet(&mut self, a: &UnitTerm, b: &UnitTerm) -> bool {
        self.solver.unify(a, b).is_ok()
    }

    /// Require a boolean (a condition, an operand of `and`, `or`, `not`).
    pub(in crate::check) fn expect_bool(&mut self, ty: &Ty, span: Span, situation: Situation) {
        if ty.shape != Shape::Bool {
            let names = self.namer();
            self.diagnostics.push(
                Diagnostic::new(
                    Code::NotBool,
                    format!(
                        "{} needs a boolean, found {}",
                        situation.subject(),
                        show_ty(&self.resolve_ty(ty), &names)
                    ),
                    span,
                    "not a boolean",
                )
                .with_help("compare it: `x > 0 m`"),
            );
        }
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
    let time = Dimension::TIME;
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
