//! Modes: the `if` conditions of the derivative cone, frozen between major steps
//! (docs/design.md §4; the Simulink and SystemBuild semantics of a switch).
//!
//! In: the ordered equations of a flat model and its initial equations. Out: the same
//! equations, where each `if` (and each `sign`, below) of an equation the state derivatives
//! depend on reads, instead of each ordering comparison `a < b`, `a <= b`, `a > b`, `a >= b` in its condition, a held
//! boolean slot — its *mode* — plus, per mode, two new equations after all others: the
//! comparison itself (`cond`) and its switching function (`switching`, `a - b` for `>` and
//! `>=`, `b - a` for `<` and `<=`, positive where the comparison holds). The runner
//! (`solve/discrete.rs`, `solve/run.rs`) sets each mode from `cond` after every accepted
//! major step, and, where `switching` changes sign inside a step, ends the step at the
//! located zero and flips the mode there. Integrator stages see a fixed mode, so the
//! right-hand side is smooth inside every step and RK4 keeps its order across a switch.
//! At t0 an initial equation sets each mode from its condition, before anything reads it.
//!
//! Conditions combine: `and`, `or`, `not`, `==` and `!=` of booleans are kept and their
//! comparisons become modes each; a boolean signal (a `let` of a comparison) is read
//! through its definition. Left live (evaluated at every stage, as before): conditions
//! that are constant; `==` and `!=` of numbers (an equality holds only at an instant, so
//! there is nothing to locate, and such tests usually guard a singular value); every
//! condition of an `if` whose branches hold an operation with a restricted domain
//! (`sqrt`, `log`, `log10`, `asin`, `acos`, `^` with a non-integer exponent), which the
//! `if` may be guarding: frozen, a stage past the switch would evaluate it outside its
//! domain and fault; and a comparison that itself holds such an operation where it is only
//! evaluated lazily (in a branch, or right of `and` / `or`). Identical comparisons share one
//! mode. Equations outside the derivative cone (logged signals, warnings) are unchanged.
//!
//! `sign(x)` in the derivative cone is a switch too (Simulink's Sign block detects its zero
//! crossings): it becomes `if x > 0 then 1 else if x < 0 then -1 else sign(x) · 0`, with
//! both comparisons frozen into modes (shared with the same comparisons of `if`s), element
//! by element on a vector or matrix; the last branch is 0, or NaN for a NaN. Where `x`
//! slides along 0 (Coulomb friction, a bang-bang loop at its set point) the runner's
//! chattering guard keeps the steps. Left live: a `sign` that may guard a domain or a
//! singular value — in a live `if` condition (one kept live by the rule above), in an
//! equality of numbers, in the arguments of a restricted operation (`sqrt(x · sign(x))`),
//! or of an argument that holds one where it is evaluated lazily — and one of an
//! expression whose shape this module cannot read off (a call other than the element-wise
//! and scalar built-ins). `floor`, `ceil`, `round`, `rem` and `mod` stay live everywhere:
//! like Simulink's Rounding Function and Quantizer blocks, they have no zero-crossing
//! detection.

use std::collections::HashMap;

use super::flat::{FlatEquation, FlatExpr, FlatMode, Origin, SlotRange};
use crate::check::types::Shape;
use crate::resolve::Builtin;
use crate::syntax::ast;

/// How deep boolean signals are read through their definitions.
const MAX_INLINE: u32 = 16;

/// Freeze the conditions of the derivative cone's `if`s (see the module docs). New slots
/// are taken from `slot_count`; the comparisons and switching functions are appended to
/// `equations`, the modes' values at t0 to `initial`.
pub(super) fn freeze(
    equations: &mut Vec<FlatEquation>,
    initial: &mut Vec<FlatEquation>,
    state_count: usize,
    slot_count: &mut usize,
) -> Vec<FlatMode> {
    let cone = super::flat::derivative_cone(equations, state_count);
    let mut writer: HashMap<u32, usize> = HashMap::new();
    for (index, equation) in equations.iter().enumerate() {
        if equation.target.shape == Shape::Bool {
            writer.insert(equation.target.start, index);
        }
    }
    let base = *slot_count as u32;
    let mut freezer = Freezer {
        equations,
        writer: &writer,
        base,
        found: Vec::new(),
        keys: HashMap::new(),
        guarded: 0,
    };
    let mut rewritten = Vec::new();
    for (index, in_cone) in cone.iter().enumerate() {
        let equation = &freezer.equations[index];
        if !*in_cone || !contains_switch(&equation.expr) {
            continue;
        }
        let expr = freezer.expr(&equation.expr, false, index);
        if expr != equation.expr {
            rewritten.push((index, expr));
        }
    }
    let found = std::mem::take(&mut freezer.found);
    for (index, expr) in rewritten {
        equations[index].expr = expr;
    }
    let mut modes = Vec::with_capacity(found.len());
    for (number, (op, a, b, owner, what)) in found.into_iter().enumerate() {
        let mode = base + 3 * number as u32;
        let (cond, switching) = (mode + 1, mode + 2);
        let (high, low) = match op {
            ast::BinOp::Lt | ast::BinOp::Le => (b.clone(), a.clone()),
            _ => (a.clone(), b.clone()),
        };
        let origin = equations[owner].origin.clone();
        let origin = Origin {
            what: format!("{} ({what})", origin.what),
            ..origin
        };
        let boolean = |start: u32| SlotRange {
            start,
            shape: Shape::Bool,
        };
        equations.push(FlatEquation {
            target: boolean(cond),
            expr: FlatExpr::Compare(op, Box::new(a), Box::new(b)),
            origin: origin.clone(),
        });
        equations.push(FlatEquation {
            target: SlotRange {
                start: switching,
                shape: Shape::Scalar,
            },
            expr: FlatExpr::Binary(ast::BinOp::Sub, Box::new(high), Box::new(low)),
            origin: origin.clone(),
        });
        initial.push(FlatEquation {
            target: boolean(mode),
            expr: FlatExpr::Slots(boolean(cond)),
            origin: origin.clone(),
        });
        modes.push(FlatMode {
            slot: mode,
            cond,
            switching,
            origin,
        });
    }
    *slot_count += 3 * modes.len();
    modes
}

/// The comparisons found, in order: operator, operands, the equation that had it first and
/// what it came from there (`if condition`, `sign`).
type Found = (ast::BinOp, FlatExpr, FlatExpr, usize, &'static str);

struct Freezer<'a> {
    equations: &'a [FlatEquation],
    /// The equation writing each boolean slot.
    writer: &'a HashMap<u32, usize>,
    /// The first free slot: mode k takes slots base + 3k (the mode), + 1 (`cond`) and
    /// + 2 (`switching`).
    base: u32,
    found: Vec<Found>,
    /// Index in `found` by the comparison's text (identical comparisons share a mode).
    keys: HashMap<String, usize>,
    /// Above 0 while rewriting what may guard a restricted domain or a singular value
    /// (a live `if` condition, an equality of numbers, a restricted operation's
    /// arguments): `sign` stays live there.
    guarded: u32,
}

impl Freezer<'_> {
    /// `expr` with the conditions of its `if`s frozen; `lazy`: evaluated only on a branch.
    fn expr(&mut self, expr: &FlatExpr, lazy: bool, owner: usize) -> FlatExpr {
        let boxed = |e: FlatExpr| Box::new(e);
        match expr {
            FlatExpr::If(c, a, b) => {
                let then = self.expr(a, true, owner);
                let other = self.expr(b, true, owner);
                let cond = if restricted(a) || restricted(b) {
                    // The branches may be what the condition guards: keep it live.
                    self.guarded(|this| this.expr(c, lazy, owner))
                } else {
                    self.cond(c, lazy, 0, owner)
                };
                FlatExpr::If(boxed(cond), boxed(then), boxed(other))
            }
            FlatExpr::Binary(..) | FlatExpr::Call(..) if restricted_here(expr) => {
                // A restricted operation: a sign in its arguments may keep them in its
                // domain (`sqrt(x * sign(x))`), and frozen would not.
                self.guarded(|this| this.children(expr, lazy, owner))
            }
            FlatExpr::Compare(ast::BinOp::Eq | ast::BinOp::Ne, a, _) if !boolean(a) => {
                // An equality of numbers, live, usually guards a singular value.
                self.guarded(|this| this.children(expr, lazy, owner))
            }
            FlatExpr::Call(Builtin::Sign, args) if self.guarded == 0 => match args.as_slice() {
                [x] if live(x) && !(lazy && restricted(x)) => match shape(x) {
                    Some(shape) => self.sign(x, shape, lazy, owner),
                    None => self.children(expr, lazy, owner),
                },
                _ => self.children(expr, lazy, owner),
            },
            _ => self.children(expr, lazy, owner),
        }
    }

    /// `expr` with its operands rewritten by [`Freezer::expr`], its own node unchanged.
    fn children(&mut self, expr: &FlatExpr, lazy: bool, owner: usize) -> FlatExpr {
        let boxed = |e: FlatExpr| Box::new(e);
        match expr {
            FlatExpr::If(..) => self.expr(expr, lazy, owner),
            FlatExpr::Const(..) | FlatExpr::Slots(_) | FlatExpr::Time => expr.clone(),
            FlatExpr::Unary(op, a) => FlatExpr::Unary(*op, boxed(self.expr(a, lazy, owner))),
            FlatExpr::Binary(op, a, b) => {
                let right_lazy = lazy || matches!(op, ast::BinOp::And | ast::BinOp::Or);
                FlatExpr::Binary(
                    *op,
                    boxed(self.expr(a, lazy, owner)),
                    boxed(self.expr(b, right_lazy, owner)),
                )
            }
            FlatExpr::Compare(op, a, b) => FlatExpr::Compare(
                *op,
                boxed(self.expr(a, lazy, owner)),
                boxed(self.expr(b, lazy, owner)),
            ),
            FlatExpr::Call(builtin, args) => FlatExpr::Call(
                *builtin,
                args.iter().map(|arg| self.expr(arg, lazy, owner)).collect(),
            ),
            FlatExpr::Element(a, offset) => {
                FlatExpr::Element(boxed(self.expr(a, lazy, owner)), *offset)
            }
            FlatExpr::Row(a, row, columns) => {
                FlatExpr::Row(boxed(self.expr(a, lazy, owner)), *row, *columns)
            }
            FlatExpr::Concat(parts, shape) => FlatExpr::Concat(
                parts
                    .iter()
                    .map(|part| self.expr(part, lazy, owner))
                    .collect(),
                *shape,
            ),
            FlatExpr::Native(primitive, args) => FlatExpr::Native(
                *primitive,
                args.iter().map(|arg| self.expr(arg, lazy, owner)).collect(),
            ),
        }
    }

    /// `f` with signs kept live (see [`Freezer::guarded`]'s field).
    fn guarded(&mut self, f: impl FnOnce(&mut Self) -> FlatExpr) -> FlatExpr {
        self.guarded += 1;
        let expr = f(self);
        self.guarded -= 1;
        expr
    }

    /// `sign(x)` (x of `shape`, live) read from the modes of `x > 0` and `x < 0`, element
    /// by element: `if x > 0 then 1 else if x < 0 then -1 else sign(x) · 0`. The last
    /// branch is 0 for every number and keeps a NaN a NaN.
    fn sign(&mut self, x: &FlatExpr, shape: Shape, lazy: bool, owner: usize) -> FlatExpr {
        let element = |offset: u32| match shape {
            Shape::Scalar => x.clone(),
            _ => FlatExpr::Element(Box::new(x.clone()), offset),
        };
        let scalar = |this: &mut Self, offset: u32| {
            let x = element(offset);
            let zero = FlatExpr::Const(vec![0.0], Shape::Scalar);
            let one = |value: f64| Box::new(FlatExpr::Const(vec![value], Shape::Scalar));
            let positive = this.mode(ast::BinOp::Gt, &x, &zero, owner, "sign");
            let negative = this.mode(ast::BinOp::Lt, &x, &zero, owner, "sign");
            let live = FlatExpr::Call(Builtin::Sign, vec![this.expr(&x, lazy, owner)]);
            let rest = FlatExpr::Binary(ast::BinOp::Mul, Box::new(live), Box::new(zero));
            FlatExpr::If(
                Box::new(positive),
                one(1.0),
                Box::new(FlatExpr::If(Box::new(negative), one(-1.0), Box::new(rest))),
            )
        };
        match shape {
            Shape::Vector(n) => FlatExpr::Concat((0..n).map(|i| scalar(self, i)).collect(), shape),
            Shape::Matrix(rows, columns) => FlatExpr::Concat(
                (0..rows)
                    .map(|row| {
                        FlatExpr::Concat(
                            (0..columns)
                                .map(|column| scalar(self, row * columns + column))
                                .collect(),
                            Shape::Vector(columns),
                        )
                    })
                    .collect(),
                shape,
            ),
            _ => scalar(self, 0),
        }
    }

    /// A condition with its ordering comparisons replaced by modes (`depth`: boolean
    /// signals read through so far).
    fn cond(&mut self, cond: &FlatExpr, lazy: bool, depth: u32, owner: usize) -> FlatExpr {
        let boxed = |e: FlatExpr| Box::new(e);
        match cond {
            FlatExpr::Compare(
                op @ (ast::BinOp::Lt | ast::BinOp::Le | ast::BinOp::Gt | ast::BinOp::Ge),
                a,
                b,
            ) if live(a) || live(b) => {
                if lazy && (restricted(a) || restricted(b)) {
                    return self.expr(cond, lazy, owner);
                }
                self.mode(*op, a, b, owner, "if condition")
            }
            FlatExpr::Compare(op @ (ast::BinOp::Eq | ast::BinOp::Ne), a, b) if boolean(a) => {
                let a = self.cond(a, lazy, depth, owner);
                let b = self.cond(b, lazy, depth, owner);
                FlatExpr::Compare(*op, boxed(a), boxed(b))
            }
            FlatExpr::Binary(op @ (ast::BinOp::And | ast::BinOp::Or), a, b) => {
                let a = self.cond(a, lazy, depth, owner);
                let b = self.cond(b, true, depth, owner);
                FlatExpr::Binary(*op, boxed(a), boxed(b))
            }
            FlatExpr::Unary(ast::UnaryOp::Not, a) => {
                FlatExpr::Unary(ast::UnaryOp::Not, boxed(self.cond(a, lazy, depth, owner)))
            }
            FlatExpr::If(c, a, b) => {
                let c = self.cond(c, lazy, depth, owner);
                let a = self.cond(a, true, depth, owner);
                let b = self.cond(b, true, depth, owner);
                FlatExpr::If(boxed(c), boxed(a), boxed(b))
            }
            FlatExpr::Slots(range) if range.shape == Shape::Bool && depth < MAX_INLINE => {
                // A boolean signal: its definition, with its comparisons frozen; the
                // signal itself (logged, say) stays as it is.
                match self.writer.get(&range.start).copied() {
                    Some(writer) => {
                        let definition = self.equations[writer].expr.clone();
                        let frozen = self.cond(&definition, lazy, depth + 1, owner);
                        if frozen == definition {
                            cond.clone()
                        } else {
                            frozen
                        }
                    }
                    None => cond.clone(),
                }
            }
            _ => self.expr(cond, lazy, owner),
        }
    }

    /// The held slot of the mode of `a op b`: a new one, unless the same comparison has one.
    fn mode(
        &mut self,
        op: ast::BinOp,
        a: &FlatExpr,
        b: &FlatExpr,
        owner: usize,
        what: &'static str,
    ) -> FlatExpr {
        let key = format!("{op:?}|{a:?}|{b:?}");
        let index = match self.keys.get(&key) {
            Some(index) => *index,
            None => {
                let index = self.found.len();
                self.found.push((op, a.clone(), b.clone(), owner, what));
                self.keys.insert(key, index);
                index
            }
        };
        FlatExpr::Slots(SlotRange {
            start: self.base + 3 * index as u32,
            shape: Shape::Bool,
        })
    }
}

/// Whether an expression holds an `if` or a `sign`.
fn contains_switch(expr: &FlatExpr) -> bool {
    any(expr, &|e| {
        matches!(e, FlatExpr::If(..) | FlatExpr::Call(Builtin::Sign, _))
    })
}

/// The shape of a number-valued expression, where it is plain from the expression (else
/// None: a `sign` of it stays live).
fn shape(expr: &FlatExpr) -> Option<Shape> {
    let known =
        |shape: Shape| matches!(shape, Shape::Scalar | Shape::Vector(_) | Shape::Matrix(..));
    let shape = match expr {
        FlatExpr::Const(_, shape) | FlatExpr::Concat(_, shape) => *shape,
        FlatExpr::Slots(range) => range.shape,
        FlatExpr::Time | FlatExpr::Element(..) => Shape::Scalar,
        FlatExpr::Row(_, _, columns) => Shape::Vector(*columns),
        FlatExpr::Unary(ast::UnaryOp::Neg, a) | FlatExpr::Binary(ast::BinOp::Div, a, _) => {
            shape(a)?
        }
        FlatExpr::Binary(ast::BinOp::Add | ast::BinOp::Sub, a, b) | FlatExpr::If(_, a, b) => {
            shape(a).or_else(|| shape(b))?
        }
        FlatExpr::Binary(ast::BinOp::Mul, a, b) => match (shape(a)?, shape(b)?) {
            (Shape::Scalar, other) | (other, Shape::Scalar) => other,
            _ => return None,
        },
        FlatExpr::Binary(ast::BinOp::Pow, a, _) => match shape(a)? {
            Shape::Scalar => Shape::Scalar,
            _ => return None,
        },
        FlatExpr::Call(
            Builtin::Abs | Builtin::Sign | Builtin::Floor | Builtin::Ceil | Builtin::Round,
            args,
        ) => shape(args.first()?)?,
        FlatExpr::Call(
            Builtin::Min
            | Builtin::Max
            | Builtin::Clamp
            | Builtin::Hypot
            | Builtin::Rem
            | Builtin::Modulo
            | Builtin::Atan2
            | Builtin::Norm
            | Builtin::Dot,
            _,
        ) => Shape::Scalar,
        _ => return None,
    };
    known(shape).then_some(shape)
}

/// Whether an expression reads anything that changes in a run (slots, time).
fn live(expr: &FlatExpr) -> bool {
    any(expr, &|e| {
        matches!(
            e,
            FlatExpr::Slots(_) | FlatExpr::Time | FlatExpr::Native(..)
        )
    })
}

/// Whether an expression holds an operation with a restricted domain, which faults
/// outside it (see the module docs).
fn restricted(expr: &FlatExpr) -> bool {
    any(expr, &restricted_here)
}

/// Whether the node itself (not its operands) is an operation with a restricted domain.
fn restricted_here(expr: &FlatExpr) -> bool {
    match expr {
        FlatExpr::Call(builtin, _) => matches!(
            builtin,
            Builtin::Sqrt | Builtin::Log | Builtin::Log10 | Builtin::Asin | Builtin::Acos
        ),
        FlatExpr::Binary(ast::BinOp::Pow, _, exponent) => !matches!(
            exponent.as_ref(),
            FlatExpr::Const(values, _) if values.iter().all(|v| v.fract() == 0.0)
        ),
        _ => false,
    }
}

/// Whether an expression is a boolean.
fn boolean(expr: &FlatExpr) -> bool {
    match expr {
        FlatExpr::Compare(..)
        | FlatExpr::Binary(ast::BinOp::And | ast::BinOp::Or, ..)
        | FlatExpr::Unary(ast::UnaryOp::Not, _) => true,
        FlatExpr::Slots(range) => range.shape == Shape::Bool,
        FlatExpr::Const(_, shape) => *shape == Shape::Bool,
        FlatExpr::If(_, a, _) => boolean(a),
        _ => false,
    }
}

/// Whether `test` holds for some node of `expr`.
fn any(expr: &FlatExpr, test: &dyn Fn(&FlatExpr) -> bool) -> bool {
    super::flat::find(expr, test)
}
