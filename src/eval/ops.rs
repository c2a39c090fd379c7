//! The vocabulary of lowered ops, shared by the closure maker (`closures.rs`), the tape
//! (`tape/`) and the compiler that lowers a flat model onto both (`compile.rs`): what an op
//! computes ([`Kind`], with its element functions [`MapFn`] and [`BinFn`]), where it reads
//! and writes ([`Wiring`]), and how a compiled step stops ([`Stop`], [`Closure`]).
//!
//! Types and their small predicates only: no closure is made and no slot is touched here.

use super::kernels::FaultKind;
use crate::elab::flat::NativeFn;

/// Why a closure did not simply return: a fault (its value is in the last slot), or a
/// guard asking to skip the next `n` steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Stop {
    Fault(FaultKind),
    /// A fault in the micro-op of this index of a [`tape`].
    TapeFault(FaultKind, u32),
    Skip(u32),
}

/// A compiled step.
pub(super) type Closure = Box<dyn Fn(&mut [f64]) -> Result<(), Stop> + Send + Sync>;

/// An element-wise function of one number.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum MapFn {
    Neg,
    Not,
    Abs,
    Sign,
    Floor,
    Ceil,
    Round,
    Cbrt,
    Exp,
    Sin,
    Cos,
    Tan,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Sqrt,
    Log,
    Log10,
    Asin,
    Acos,
}

impl MapFn {
    fn fallible(self) -> bool {
        matches!(
            self,
            MapFn::Sqrt | MapFn::Log | MapFn::Log10 | MapFn::Asin | MapFn::Acos
        )
    }
}

/// A function of two scalars.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum BinFn {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Atan2,
    Hypot,
    Rem,
    Mod,
    Min,
    Max,
    And,
    Or,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl BinFn {
    /// True for `+ - * /`, which [`Kind::Arith2`] fuses.
    pub(super) fn is_arith(self) -> bool {
        matches!(self, BinFn::Add | BinFn::Sub | BinFn::Mul | BinFn::Div)
    }

    fn fallible(self) -> bool {
        matches!(self, BinFn::Div | BinFn::Pow | BinFn::Rem | BinFn::Mod)
    }

    /// True when `f(a, b)` and `f(b, a)` give the same bits.
    pub(super) fn commutes(self) -> bool {
        matches!(
            self,
            BinFn::Add | BinFn::Mul | BinFn::And | BinFn::Or | BinFn::Eq | BinFn::Ne
        )
    }
}

/// A lowered operation, with the sizes it works on. The arguments (slot starts) are listed
/// in the order shown in each comment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum Kind {
    /// `[x]`, n elements.
    Map(MapFn, u32),
    /// `[a, b]`, scalars.
    Bin(BinFn),
    /// `[a, b, c]`: two scalar arithmetic ops (`+ - * /`) in one closure, `g(f(a, b), c)`
    /// when the flag is set, else `g(c, f(a, b))`; the same roundings as two ops.
    Arith2(BinFn, BinFn, bool),
    /// `[base]`: `base ^ n`.
    PowInt(i32),
    /// `[base]`: `base ^ 0.5`.
    PowHalf,
    /// `[k, x, y]`, 3-vectors: `t ± y` (or `y ± t`, flag `left` clear) with `t = k x`, or
    /// `t = x / k` when `div` is set: `r + dt * v`, `g + f / m` in one closure.
    Axpy3 {
        /// Subtract rather than add.
        sub: bool,
        /// `x / k` rather than `k x`.
        div: bool,
        /// `t` is the left operand.
        left: bool,
    },
    /// `[a, b]`, n elements.
    AddN(u32),
    /// `[a, b]`, n elements.
    SubN(u32),
    /// `[k, x]`: `k * x`, n elements.
    Scale(u32),
    /// `[x, k]`: `x / k`, n elements.
    DivN(u32),
    /// `[a, b, …]`: the smallest (`false`) or largest (`true`) of `count` scalars.
    MinMax(bool, u32),
    /// `[x, lo, hi]`
    Clamp,
    /// `[c, a, b]`, n elements: `a` if `c != 0` else `b`.
    Select(u32),
    /// parts laid side by side, n elements in all (the wiring lists the copies).
    Concat(u32),
    /// `[x]`, n elements.
    Copy(u32),
    /// `[m, v]`: (r × k) · k.
    MatVec(u32, u32),
    /// `[a, b]`: (r × k) · (k × c).
    MatMat(u32, u32, u32),
    /// `[m, v]`: transpose of an (r × k) matrix times an r-vector (`transpose(m) * v`).
    MatTVec(u32, u32),
    /// `[v]`
    Norm(u32),
    /// `[a, b]`
    Dot(u32),
    /// `[a, b]`
    Cross,
    /// `[v]`
    Normalize(u32),
    /// `[m]`: r × c.
    Transpose(u32, u32),
    /// `[m]`: n × n.
    Inv(u32),
    /// `[m]`: n × n.
    Det(u32),
    /// `[m]`: n × n.
    Trace(u32),
    /// `[v]`: n.
    Diag(u32),
    /// `[a, b]`: r, c.
    Outer(u32, u32),
    /// `[v]`
    Skew,
    /// `[a, b]`
    Qmul,
    /// `[q]`
    Qconj,
    /// `[q, v]`
    Qrot,
    /// `[q]`
    Dcm,
    /// `[c]`
    QuatOf,
    /// `[xs, ys, x]`, n breakpoints; the wiring's aux slot keeps the last interval.
    Interp(u32),
    /// A native primitive: arguments as `super::native::arg_lens` says.
    Native(NativeFn),
}

impl Kind {
    /// True when the op can fault.
    pub(super) fn fallible(self) -> bool {
        match self {
            Kind::Map(f, _) => f.fallible(),
            Kind::Bin(f) => f.fallible(),
            Kind::Arith2(f, g, _) => f.fallible() || g.fallible(),
            Kind::Axpy3 { div, .. } => div,
            Kind::PowInt(n) => n < 0,
            Kind::PowHalf | Kind::DivN(_) | Kind::Inv(_) => true,
            _ => false,
        }
    }

    /// Working slots the op needs right after its output (so its output is always a
    /// temporary of its own).
    pub(super) fn scratch_len(self) -> usize {
        match self {
            Kind::Inv(n) | Kind::Det(n) if n > 3 => (n as usize) * (n as usize),
            Kind::Native(f) => super::native::scratch_len(f),
            _ => 0,
        }
    }

    /// Working slots the op keeps between calls, anywhere.
    pub(super) fn aux_len(self) -> usize {
        match self {
            Kind::Interp(_) => 1,
            _ => 0,
        }
    }
}

/// Where an op reads and writes.
pub(super) struct Wiring<'a> {
    /// First slot of each argument.
    pub args: &'a [usize],
    /// First slot of the output (followed by `scratch_len` working slots).
    pub out: usize,
    /// First aux slot.
    pub aux: usize,
    /// For `Concat`: the copies `(from, to, len)` that remain (parts that were computed in
    /// place are not listed).
    pub copies: &'a [(usize, usize, usize)],
}
