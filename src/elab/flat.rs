//! The flat model: one vector of scalar slots and equations over slot indices, in the
//! order they must be evaluated. Every signal and equation keeps the instance path and the
//! span of the user construct it came from.

use std::ops::Range;

use crate::base::Span;
use crate::check::types::Shape;
use crate::resolve::Builtin;
use crate::syntax::ast;

/// Index of a scalar slot. Printed `s12`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SlotId(pub u32);

impl std::fmt::Display for SlotId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "s{}", self.0)
    }
}

/// A run of adjacent slots holding one value (a scalar takes one, a vec3 three, a 3×3
/// matrix nine, row-major; a quaternion four, scalar last; a boolean one, 0.0 or 1.0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SlotRange {
    /// First slot.
    pub start: u32,
    /// The shape of the value.
    pub shape: Shape,
}

impl SlotRange {
    /// The slot indices.
    pub fn range(self) -> Range<usize> {
        self.start as usize..self.start as usize + self.shape.slot_count()
    }

    /// Number of slots.
    pub fn len(self) -> usize {
        self.shape.slot_count()
    }

    /// Never empty; here for clippy's sake of symmetry with `len`.
    pub fn is_empty(self) -> bool {
        false
    }
}

/// Where a flat thing came from, for messages.
#[derive(Clone, Debug, PartialEq)]
pub struct Origin {
    /// Instance path of the block (`model.body`).
    pub instance: String,
    /// What in it (`pos`, `der v`, `drag.v`).
    pub what: String,
    /// The user's text.
    pub span: Span,
}

/// An expression over slots. Shapes of inner nodes follow from the leaves.
#[derive(Clone, Debug, PartialEq)]
pub enum FlatExpr {
    /// A constant value (params and constants are folded to these), with its shape.
    Const(Vec<f64>, Shape),
    /// The value in some slots.
    Slots(SlotRange),
    /// The simulation time.
    Time,
    /// A prefix operator.
    Unary(ast::UnaryOp, Box<FlatExpr>),
    /// `+ - * / ^ and or`, with the semantics of the checked language (`*` is scalar
    /// scaling, matrix·vector or matrix·matrix).
    Binary(ast::BinOp, Box<FlatExpr>, Box<FlatExpr>),
    /// A comparison (scalars or booleans), giving a boolean.
    Compare(ast::BinOp, Box<FlatExpr>, Box<FlatExpr>),
    /// `if c then a else b`
    If(Box<FlatExpr>, Box<FlatExpr>, Box<FlatExpr>),
    /// A built-in function.
    Call(Builtin, Vec<FlatExpr>),
    /// One element of a value: zero-based offset into its slots (`v.y` → 1, `m[2, 3]` → 5).
    Element(Box<FlatExpr>, u32),
    /// Row `row` (zero-based) of a matrix with `columns` columns.
    Row(Box<FlatExpr>, u32, u32),
    /// Scalars or vectors laid side by side: a vector literal (all scalars) or a matrix
    /// literal (rows, each a vector); `shape` is the result.
    Concat(Vec<FlatExpr>, Shape),
    /// The primitive behind a `native block` output, with its arguments in the order the
    /// primitive documents (`crate::eval::native`).
    Native(NativeFn, Vec<FlatExpr>),
}

/// A primitive implemented in Rust, with the sizes it works on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NativeFn {
    /// `GrvSphericalHarmonics`: args `[r (3), mu, re, c, s]` with `coefficients`
    /// unnormalized coefficients each (triangular, `n(n+1)/2 + m`); a vec3 out.
    GravityHarmonics {
        /// Highest degree summed.
        degree: u32,
        /// Highest order summed.
        order: u32,
        /// Length of each coefficient table.
        coefficients: u32,
    },
}

/// `target = expr`.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatEquation {
    /// Where the value goes.
    pub target: SlotRange,
    /// The value.
    pub expr: FlatExpr,
    /// The user's construct.
    pub origin: Origin,
}

/// A named signal of the flat model.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatSignal {
    /// Instance path and name: `model.body.pos`.
    pub path: String,
    /// Its slots.
    pub slots: SlotRange,
    /// Its unit for column headers (`m/s`), empty when dimensionless.
    pub unit: String,
    /// Where it is declared.
    pub span: Span,
}

/// A checked, elaborated model, ready to be compiled.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatModel {
    /// Number of slots.
    pub slot_count: usize,
    /// States occupy slots `0..state_count`; their derivatives `state_count..2*state_count`.
    pub state_count: usize,
    /// The state variables (in slot order) with their origins.
    pub states: Vec<FlatSignal>,
    /// Algebraic equations (lets, outputs, inputs, derivatives), in evaluation order.
    pub equations: Vec<FlatEquation>,
    /// Initial values of the states, in evaluation order, to be evaluated at the start time
    /// interleaved with `equations` as `initial_order` says.
    pub initial: Vec<FlatEquation>,
    /// Evaluation order at t0: `Ok(i)` is `equations[i]`, `Err(i)` is `initial[i]`.
    pub initial_order: Vec<Result<usize, usize>>,
    /// Every named signal (for logging and messages).
    pub signals: Vec<FlatSignal>,
    /// The `warn when` conditions: each an equation (in `equations`) that writes 1 to its
    /// slot while the condition holds, 0 otherwise.
    pub warnings: Vec<FlatWarning>,
    /// The modes: the comparisons in the `if` conditions of the derivative cone, each read
    /// by the `if` from a held slot that changes only between major steps (`elab::modes`).
    pub modes: Vec<FlatMode>,
}

/// A mode of the derivative cone: a comparison of an `if` condition, frozen between
/// major steps (the runner renews it as [`DiscreteKind::Mode`]).
#[derive(Clone, Debug, PartialEq)]
pub struct FlatMode {
    /// The held slot the `if` reads (a boolean, 0 or 1); no equation writes it, an initial
    /// equation sets it at t0.
    pub slot: u32,
    /// The slot of the comparison (a boolean), evaluated on the signals.
    pub cond: u32,
    /// The slot of its switching function: positive where the comparison holds, negative
    /// where it does not (`a - b` for `a > b` and `a >= b`, `b - a` for `<` and `<=`).
    pub switching: u32,
    /// The equation whose `if` it freezes.
    pub origin: Origin,
}

/// A run-time warning of a block instance (`warn when cond, "message"`).
#[derive(Clone, Debug, PartialEq)]
pub struct FlatWarning {
    /// The slot of the condition.
    pub slot: u32,
    /// What to tell the user.
    pub message: String,
    /// The instance and the statement.
    pub origin: Origin,
}

/// A held value and when and how it changes (docs/design.md §4): at `start + k * period` for
/// k = 0, 1, … (`period` 0: after every accepted major step), after the step that ends
/// there is accepted. Minor (integrator stage) evaluations never change it.
#[derive(Clone, Debug, PartialEq)]
pub struct DiscreteUpdate {
    /// The held slots.
    pub target: SlotRange,
    /// What the new value is.
    pub kind: DiscreteKind,
    /// Sample period, s (0: every major step).
    pub period: f64,
    /// The native instance it implements.
    pub origin: Origin,
}

/// How a held value is renewed.
#[derive(Clone, Debug, PartialEq)]
pub enum DiscreteKind {
    /// Take the value of these slots (all updates of one instant read the values from
    /// before any of them).
    Sample(SlotRange),
    /// A uniform draw on [low, high) per slot.
    Uniform {
        /// Lower bounds.
        low: Vec<f64>,
        /// Upper bounds.
        high: Vec<f64>,
    },
    /// A Gaussian draw per slot.
    Gaussian {
        /// Means.
        mean: Vec<f64>,
        /// Standard deviations.
        sd: Vec<f64>,
    },
    /// A latch (BOOM trigger): 0, then 1 from the first update where |input| > level.
    Trigger {
        /// The watched scalar.
        input: SlotRange,
        /// The trip level.
        level: f64,
    },
    /// A latch on a rising signal (BOOM positive trigger): 0, then 1 from the first update
    /// where input >= level and input is greater than at the previous update.
    PositiveTrigger {
        /// The watched scalar.
        input: SlotRange,
        /// The trip level.
        level: f64,
    },
    /// BOOM hold: take `input` at every update until |trip| > level, then keep the value
    /// taken at that update.
    Hold {
        /// The scalar that trips the hold.
        trip: SlotRange,
        /// The held scalar.
        input: SlotRange,
        /// The trip level.
        level: f64,
    },
    /// A crossing of `level` by `input` between two updates (from below to at or above it
    /// when `rising`, from above to at or below it otherwise): count it, or take the value.
    Crossing {
        /// The watched scalar.
        input: SlotRange,
        /// The threshold.
        level: f64,
        /// Positive (true) or negative crossings.
        rising: bool,
        /// Count the crossings (true) or hold the input's value at the latest one.
        count: bool,
    },
    /// A mode ([`FlatMode`]): the value of the comparison in `cond`, renewed after every
    /// accepted major step; where `switching` changes sign inside a step, the runner ends
    /// the step at the located zero and the mode flips there.
    Mode {
        /// The comparison (a boolean slot).
        cond: SlotRange,
        /// Its switching function (positive where the comparison holds).
        switching: SlotRange,
    },
}

/// The slots an expression reads.
pub fn reads(expr: &FlatExpr, out: &mut Vec<SlotRange>) {
    find(expr, |node| {
        if let FlatExpr::Slots(range) = node {
            out.push(*range);
        }
        false
    });
}

/// Visit the nodes of `expr` (each before its operands) until `stop` holds for one;
/// whether it did.
pub fn find(expr: &FlatExpr, mut stop: impl FnMut(&FlatExpr) -> bool) -> bool {
    let mut stack = vec![expr];
    while let Some(expr) = stack.pop() {
        if stop(expr) {
            return true;
        }
        match expr {
            FlatExpr::Slots(_) | FlatExpr::Const(..) | FlatExpr::Time => {}
            FlatExpr::Unary(_, inner)
            | FlatExpr::Element(inner, _)
            | FlatExpr::Row(inner, _, _) => stack.push(inner),
            FlatExpr::Binary(_, a, b) | FlatExpr::Compare(_, a, b) => {
                stack.push(a);
                stack.push(b);
            }
            FlatExpr::If(a, b, c) => {
                stack.push(a);
                stack.push(b);
                stack.push(c);
            }
            FlatExpr::Call(_, args) | FlatExpr::Concat(args, _) | FlatExpr::Native(_, args) => {
                stack.extend(args)
            }
        }
    }
    false
}

/// Which of `equations` the derivative slots (`n..2n` for `n` states) depend on,
/// transitively through the slots they read (both branches of an `if` count).
pub fn derivative_cone(equations: &[FlatEquation], state_count: usize) -> Vec<bool> {
    let n = state_count;
    let seeds = equations
        .iter()
        .map(|equation| {
            let target = equation.target.range();
            target.start < 2 * n && target.end > n
        })
        .collect();
    dependency_closure(equations, seeds)
}

/// The equations marked in `seeds` and, transitively, every equation they read.
pub fn dependency_closure(equations: &[FlatEquation], seeds: Vec<bool>) -> Vec<bool> {
    let len = equations
        .iter()
        .map(|equation| equation.target.range().end)
        .max()
        .unwrap_or(0);
    // The (last) equation that writes each slot.
    let mut writer = vec![None; len];
    for (index, equation) in equations.iter().enumerate() {
        for slot in equation.target.range() {
            writer[slot] = Some(index);
        }
    }
    let mut marked = seeds;
    let mut work: Vec<usize> = (0..marked.len()).filter(|i| marked[*i]).collect();
    let mut ranges = Vec::new();
    while let Some(index) = work.pop() {
        ranges.clear();
        reads(&equations[index].expr, &mut ranges);
        for slot in ranges.iter().flat_map(|range| range.range()) {
            if let Some(Some(w)) = writer.get(slot)
                && !marked[*w]
            {
                marked[*w] = true;
                work.push(*w);
            }
        }
    }
    marked
}

/// How deep an expression is (a leaf is 1), measured without recursion, so that it can be
/// asked of an expression too deep to walk recursively.
pub fn depth(expr: &FlatExpr) -> usize {
    let mut deepest = 0;
    let mut stack = vec![(expr, 1usize)];
    while let Some((expr, level)) = stack.pop() {
        deepest = deepest.max(level);
        let next = level + 1;
        match expr {
            FlatExpr::Slots(_) | FlatExpr::Const(..) | FlatExpr::Time => {}
            FlatExpr::Unary(_, inner)
            | FlatExpr::Element(inner, _)
            | FlatExpr::Row(inner, _, _) => stack.push((inner, next)),
            FlatExpr::Binary(_, a, b) | FlatExpr::Compare(_, a, b) => {
                stack.push((a, next));
                stack.push((b, next));
            }
            FlatExpr::If(a, b, c) => {
                stack.push((a, next));
                stack.push((b, next));
                stack.push((c, next));
            }
            FlatExpr::Call(_, args) | FlatExpr::Concat(args, _) | FlatExpr::Native(_, args) => {
                stack.extend(args.iter().map(|arg| (arg, next)))
            }
        }
    }
    deepest
}

/// Drop an expression without recursion: the derived drop recurses once per level, which
/// overflows the stack on an expression too deep to keep.
pub fn dismantle(expr: FlatExpr) {
    let mut stack = vec![expr];
    while let Some(expr) = stack.pop() {
        match expr {
            FlatExpr::Slots(_) | FlatExpr::Const(..) | FlatExpr::Time => {}
            FlatExpr::Unary(_, inner)
            | FlatExpr::Element(inner, _)
            | FlatExpr::Row(inner, _, _) => stack.push(*inner),
            FlatExpr::Binary(_, a, b) | FlatExpr::Compare(_, a, b) => {
                stack.push(*a);
                stack.push(*b);
            }
            FlatExpr::If(a, b, c) => {
                stack.push(*a);
                stack.push(*b);
                stack.push(*c);
            }
            FlatExpr::Call(_, args) | FlatExpr::Concat(args, _) | FlatExpr::Native(_, args) => {
                stack.extend(args)
            }
        }
    }
}
