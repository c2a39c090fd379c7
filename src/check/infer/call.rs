//! Typing calls of the built-in functions. In: the function, its argument expressions and
//! their types. Out: the call's type, or `None` after a report (T002 for the arity, T001 for
//! a shape, U005 for a unit). The arity and the signature shown in help lines are data in
//! `check::builtins`; the rules for shapes and units are here.

use super::{BlockChecker, Situation};
use crate::base::{Code, Diagnostic, Span};
use crate::check::builtins;
use crate::check::consteval::Value;
use crate::check::types::{MAX_ELEMENTS, Shape, Ty, show_ty, show_unit};
use crate::resolve::Builtin;
use crate::resolve::hir;
use crate::units::{Dimension, Rational, UnitTerm};

impl BlockChecker<'_> {
    /// Type a call of a built-in: its arity from the table, then its shapes and units.
    pub(in crate::check) fn call(
        &mut self,
        func: Builtin,
        exprs: &[hir::Expr],
        args: &[(Option<Ty>, Span)],
        name_span: Span,
        span: Span,
    ) -> Option<Ty> {
        use Builtin::*;
        let checker = self;
        let entry = builtins::entry(func);
        let (min_args, max_args) = (entry.min_args, entry.max_args.unwrap_or(usize::MAX));
        if args.len() < min_args || args.len() > max_args {
            let expected = if min_args == max_args {
                min_args.to_string()
            } else {
                format!("at least {min_args}")
            };
            checker.diagnostics.push(
                Diagnostic::new(
                    Code::ArgumentCount,
                    format!(
                        "`{}` takes {expected} argument(s), found {}",
                        func.name(),
                        args.len()
                    ),
                    span,
                    "wrong number of arguments",
                )
                .with_help(entry.shown.to_string()),
            );
            return None;
        }
        let mut types = Vec::with_capacity(args.len());
        for (ty, _) in args {
            types.push(ty.clone()?);
        }
        let spans: Vec<Span> = args.iter().map(|(_, span)| *span).collect();
        let one = UnitTerm::ONE;
        let bad = |checker: &mut BlockChecker, index: usize, want: &str| -> Option<Ty> {
            let names = checker.namer();
            let found = show_ty(&types[index], &names);
            checker.diagnostics.push(
                Diagnostic::new(
                    Code::TypeMismatch,
                    format!("`{}` expects {want}, found {found}", func.name()),
                    spans[index],
                    format!("this is {found}"),
                )
                .with_label(name_span, "in this call")
                .with_help(entry.shown.to_string()),
            );
            None
        };
        let dimensionless = |checker: &mut BlockChecker, index: usize| -> bool {
            let ty = &types[index];
            let unit = checker.solver.resolve(&ty.unit);
            if unit.is_known().is_some_and(|d| d.is_none()) {
                return true;
            }
            if checker.expect_unit_quiet(&ty.unit, &one) {
                return true;
            }
            let names = checker.namer();
            let unit_text = show_unit(&unit, &names);
            checker.diagnostics.push(
                Diagnostic::new(Code::DimensionlessRequired, format!("`{}` needs a dimensionless argument, found {unit_text}", func.name()), spans[index], format!("this is in {unit_text}"))
                    .with_label(name_span, "in this call")
                    .with_help("divide by a reference value to make it dimensionless, e.g. `x / (1 m)`; angles in rad or deg are dimensionless already"),
            );
            false
        };
        let same_unit = |checker: &mut BlockChecker, a: usize, b: usize| -> bool {
            let (ua, ub) = (types[a].unit.clone(), types[b].unit.clone());
            checker.expect_unit(
                &ub,
                spans[b],
                &ua,
                Some(spans[a]),
                Situation::Call(func.name()),
            )
        };
        let pow = |unit: &UnitTerm, num: i64, den: i64| {
            Rational::new(num, den).and_then(|r| unit.checked_pow(r))
        };
        match func {
            Pi => Some(Ty::number()),
            Time => Some(Ty::scalar(UnitTerm::known(Dimension::TIME))),
            Sqrt | Cbrt => {
                if !types[0].shape.is_numeric() || types[0].shape == Shape::Quat {
                    return bad(checker, 0, "a number, vector or matrix");
                }
                let unit = pow(&types[0].unit, 1, if func == Sqrt { 2 } else { 3 })?;
                Some(types[0].with_unit(unit))
            }
            Exp | Log | Log10 | Sin | Cos | Tan | Sinh | Cosh | Tanh | Asin | Acos | Atan => {
                if !matches!(
                    types[0].shape,
                    Shape::Scalar | Shape::Vector(_) | Shape::Matrix(..)
                ) {
                    return bad(checker, 0, "a number");
                }
                dimensionless(checker, 0);
                Some(types[0].with_unit(UnitTerm::ONE))
            }
            Atan2 => {
                if types[0].shape != Shape::Scalar {
                    return bad(checker, 0, "a scalar");
                }
                if types[1].shape != Shape::Scalar {
                    return bad(checker, 1, "a scalar");
                }
                same_unit(checker, 0, 1);
                Some(Ty::number())
            }
            Abs | Floor | Ceil | Round => {
                if !matches!(
                    types[0].shape,
                    Shape::Scalar | Shape::Vector(_) | Shape::Matrix(..)
                ) {
                    return bad(checker, 0, "a number, vector or matrix");
                }
                Some(types[0].clone())
            }
            Sign => {
                if !matches!(
                    types[0].shape,
                    Shape::Scalar | Shape::Vector(_) | Shape::Matrix(..)
                ) {
                    return bad(checker, 0, "a number, vector or matrix");
                }
                Some(types[0].with_unit(UnitTerm::ONE))
            }
            Min | Max | Clamp | Hypot | Rem | Modulo => {
                if let Some(index) = types.iter().position(|ty| ty.shape != Shape::Scalar) {
                    return bad(checker, index, "scalars");
                }
                for index in 1..types.len() {
                    same_unit(checker, 0, index);
                }
                Some(types[0].clone())
            }
            Norm | Normalize => match types[0].shape {
                Shape::Vector(_) | Shape::Quat => {
                    if func == Norm {
                        Some(Ty::scalar(types[0].unit.clone()))
                    } else {
                        Some(types[0].with_unit(UnitTerm::ONE))
                    }
                }
                _ => bad(checker, 0, "a vector"),
            },
            Dot => match (types[0].shape, types[1].shape) {
                (Shape::Vector(a), Shape::Vector(b)) if a == b => {
                    Some(Ty::scalar(types[0].unit.checked_mul(&types[1].unit)?))
                }
                (Shape::Vector(_), _) => bad(checker, 1, "a vector of the same length"),
                _ => bad(checker, 0, "a vector"),
            },
            Cross => match (types[0].shape, types[1].shape) {
                (Shape::Vector(3), Shape::Vector(3)) => Some(Ty {
                    shape: Shape::Vector(3),
                    unit: types[0].unit.checked_mul(&types[1].unit)?,
                }),
                (Shape::Vector(3), _) => bad(checker, 1, "a vec3"),
                _ => bad(checker, 0, "a vec3"),
            },
            Outer => match (types[0].shape, types[1].shape) {
                (Shape::Vector(r), Shape::Vector(c))
                    if u64::from(r) * u64::from(c) <= MAX_ELEMENTS =>
                {
                    Some(Ty {
                        shape: Shape::Matrix(r, c),
                        unit: types[0].unit.checked_mul(&types[1].unit)?,
                    })
                }
                (Shape::Vector(_), _) => bad(checker, 1, "a vector"),
                _ => bad(checker, 0, "a vector"),
            },
            Transpose => match types[0].shape {
                Shape::Matrix(r, c) => {
                    Some(types[0].with_unit(types[0].unit.clone())).map(|ty| Ty {
                        shape: Shape::Matrix(c, r),
                        ..ty
                    })
                }
                _ => bad(checker, 0, "a matrix"),
            },
            Inv => match types[0].shape {
                Shape::Matrix(r, c) if r == c => {
                    Some(types[0].with_unit(pow(&types[0].unit, -1, 1)?))
                }
                _ => bad(checker, 0, "a square matrix"),
            },
            Det => match types[0].shape {
                Shape::Matrix(r, c) if r == c => {
                    Some(Ty::scalar(pow(&types[0].unit, i64::from(r), 1)?))
                }
                _ => bad(checker, 0, "a square matrix"),
            },
            Trace => match types[0].shape {
                Shape::Matrix(r, c) if r == c => Some(Ty::scalar(types[0].unit.clone())),
                _ => bad(checker, 0, "a square matrix"),
            },
            Diag => match types[0].shape {
                Shape::Vector(n) if u64::from(n) * u64::from(n) <= MAX_ELEMENTS => Some(Ty {
                    shape: Shape::Matrix(n, n),
                    unit: types[0].unit.clone(),
                }),
                _ => bad(checker, 0, "a vector"),
            },
            Eye => {
                if types[0].shape != Shape::Scalar {
                    return bad(checker, 0, "a constant integer");
                }
                let value = exprs
                    .first()
                    .and_then(|expr| checker.const_value(expr))
                    .and_then(|value| value.scalar());
                match value {
                    Some(n) if n.fract() == 0.0 && n >= 1.0 && n * n <= MAX_ELEMENTS as f64 => {
                        Some(Ty {
                            shape: Shape::Matrix(n as u32, n as u32),
                            unit: UnitTerm::ONE,
                        })
                    }
                    _ => {
                        checker.diagnostics.push(
                            Diagnostic::new(
                                if value.is_some() {
                                    Code::InvalidArgument
                                } else {
                                    Code::NotConstant
                                },
                                "`eye` needs a constant whole size",
                                spans[0],
                                if value.is_some() {
                                    "not a whole size"
                                } else {
                                    "not a constant size"
                                },
                            )
                            .with_help(format!(
                                "write `eye(3)`; sizes go up to {}",
                                (MAX_ELEMENTS as f64).sqrt()
                            )),
                        );
                        None
                    }
                }
            }
            Skew => match types[0].shape {
                Shape::Vector(3) => Some(Ty {
                    shape: Shape::Matrix(3, 3),
                    unit: types[0].unit.clone(),
                }),
                _ => bad(checker, 0, "a vec3"),
            },
            Qmul => {
                if let Some(index) = types.iter().position(|ty| ty.shape != Shape::Quat) {
                    return bad(checker, index, "a quaternion");
                }
                for index in [0, 1] {
                    dimensionless(checker, index);
                }
                Some(Ty {
                    shape: Shape::Quat,
                    unit: UnitTerm::ONE,
                })
            }
            Qconj => match types[0].shape {
                Shape::Quat => Some(types[0].clone()),
                _ => bad(checker, 0, "a quaternion"),
            },
            Qrot => {
                if types[0].shape != Shape::Quat {
                    return bad(checker, 0, "a quaternion");
                }
                dimensionless(checker, 0);
                if types[1].shape != Shape::Vector(3) {
                    return bad(checker, 1, "a vec3");
                }
                Some(types[1].clone())
            }
            Dcm => {
                if types[0].shape != Shape::Quat {
                    return bad(checker, 0, "a quaternion");
                }
                dimensionless(checker, 0);
                Some(Ty {
                    shape: Shape::Matrix(3, 3),
                    unit: UnitTerm::ONE,
                })
            }
            QuatOf => {
                if types[0].shape != Shape::Matrix(3, 3) {
                    return bad(checker, 0, "a mat3");
                }
                dimensionless(checker, 0);
                Some(Ty {
                    shape: Shape::Quat,
                    unit: UnitTerm::ONE,
                })
            }
            QuatLit => {
                if let Some(index) = types.iter().position(|ty| ty.shape != Shape::Scalar) {
                    return bad(checker, index, "scalars");
                }
                for index in 1..4 {
                    same_unit(checker, 0, index);
                }
                Some(Ty {
                    shape: Shape::Quat,
                    unit: types[0].unit.clone(),
                })
            }
            Interp => {
                let (xs, ys) = (types[0].shape, types[1].shape);
                match (xs, ys) {
                    (Shape::Vector(a), Shape::Vector(b)) if a == b && a >= 2 => {}
                    (Shape::Vector(a), _) if a >= 2 => {
                        return bad(checker, 1, &format!("a vec{a} of table values"));
                    }
                    _ => return bad(checker, 0, "a vector of at least two breakpoints"),
                }
                if types[2].shape != Shape::Scalar {
                    return bad(checker, 2, "a scalar");
                }
                same_unit(checker, 0, 2);
                // The one breakpoint check (`resolve::breakpoints`); breakpoints that depend on
                // params are checked per instance at elaboration.
                if let Some(Some(Value::Vector(breakpoints))) =
                    exprs.first().map(|expr| checker.const_value(expr))
                    && let Some(fault) = crate::resolve::breakpoints::unordered(&breakpoints)
                {
                    let diagnostic = crate::resolve::breakpoints::diagnostic(
                        checker.cx.program,
                        &fault,
                        breakpoints.len(),
                        spans[0],
                        (name_span, "in this call"),
                        &[],
                    );
                    checker.diagnostics.push(diagnostic);
                }
                Some(Ty::scalar(types[1].unit.clone()))
            }
        }
    }
}
