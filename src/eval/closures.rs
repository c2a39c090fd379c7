//! One boxed closure per lowered op. The operator and the shapes are matched here, once,
//! when the closure is made; inside, a closure only reads and writes slots at the indices
//! it captured (checked against the slot vector by the compiler before any closure is
//! made). 3-vectors, quaternions and 3×3 matrices have unrolled closures that load their
//! operands into fixed-size arrays (one bounds check per operand); other sizes go through
//! the general kernels on sub-slices.

use super::kernels::{self, FaultCode, FaultKind};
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

// ---------------------------------------------------------------------------------------
// Slot access helpers
// ---------------------------------------------------------------------------------------

#[inline(always)]
fn get<const N: usize>(s: &[f64], at: usize) -> [f64; N] {
    let mut a = [0.0; N];
    a.copy_from_slice(&s[at..at + N]);
    a
}

#[inline(always)]
fn put<const N: usize>(s: &mut [f64], at: usize, v: [f64; N]) {
    s[at..at + N].copy_from_slice(&v);
}

/// The slot count of a wide slot vector (see [`Mem`]): a power of two.
pub(super) const WIDE: usize = 1 << 16;

/// Slot memory as the micro-ops of a [`tape`] read and write it, one value at a time (so a
/// value is read at the width it was written: no store-forwarding stalls, docs/design.md §6).
///
/// A slice checks every index. A vector of exactly [`WIDE`] slots (what the compiler
/// allocates for every model that fits) masks the index instead, which the optimizer
/// proves in bounds: no check and no branch, in safe code. The mask changes nothing for a
/// valid index, and every index of a tape is valid (checked when the model is compiled),
/// so both give the same bits.
pub(super) trait Mem {
    fn ld(&self, i: usize) -> f64;
    fn st(&mut self, i: usize, v: f64);
}

impl Mem for [f64] {
    #[inline(always)]
    fn ld(&self, i: usize) -> f64 {
        self[i]
    }
    #[inline(always)]
    fn st(&mut self, i: usize, v: f64) {
        self[i] = v;
    }
}

impl Mem for [f64; WIDE] {
    #[inline(always)]
    fn ld(&self, i: usize) -> f64 {
        self[i & (WIDE - 1)]
    }
    #[inline(always)]
    fn st(&mut self, i: usize, v: f64) {
        self[i & (WIDE - 1)] = v;
    }
}

/// `N` slots from `at`.
#[inline(always)]
fn lds<const N: usize, M: Mem + ?Sized>(s: &M, at: usize) -> [f64; N] {
    std::array::from_fn(|k| s.ld(at + k))
}

/// Write `N` slots from `at`.
#[inline(always)]
fn sts<const N: usize, M: Mem + ?Sized>(s: &mut M, at: usize, v: [f64; N]) {
    for (k, x) in v.into_iter().enumerate() {
        s.st(at + k, x);
    }
}

/// The dot product of the `n` slots from `a` and from `b`, summed in the order of
/// [`kernels::dot`] (same bits).
#[inline(always)]
fn dot_at<M: Mem + ?Sized>(s: &M, a: usize, b: usize, n: usize) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let mut sum = s.ld(a) * s.ld(b);
    for k in 1..n {
        sum += s.ld(a + k) * s.ld(b + k);
    }
    sum
}

/// `t = m v` for an r × k matrix at `m` (row-major) and a k-vector at `v`, row by row as
/// `kernels::mat_vec` (each row a `kernels::dot`, the matrix element first), each element
/// written as it is made (`t` overlaps neither input: checked). With `w`, also the dot of
/// the r-vector at `w` with `t`, in `kernels::dot`'s order, `w` first (`w` does not overlap
/// `t`: checked by the fusion). Sizes up to 8 columns are unrolled, the vector loaded once.
#[inline(always)]
fn mat_vec_at<M: Mem + ?Sized>(
    s: &mut M,
    r: usize,
    k: usize,
    [m, v, t]: [usize; 3],
    w: Option<usize>,
) -> f64 {
    #[inline(always)]
    fn fixed<M: Mem + ?Sized, const K: usize>(
        s: &mut M,
        r: usize,
        [m, v, t]: [usize; 3],
        w: Option<usize>,
    ) -> f64 {
        let x = lds::<K, _>(s, v);
        let mut sum = 0.0;
        for i in 0..r {
            let row = m + i * K;
            let mut y = s.ld(row) * x[0];
            for (j, xj) in x.iter().enumerate().skip(1) {
                y += s.ld(row + j) * xj;
            }
            s.st(t + i, y);
            if let Some(w) = w {
                let term = s.ld(w + i) * y;
                sum = if i == 0 { term } else { sum + term };
            }
        }
        sum
    }
    match k {
        1 => fixed::<M, 1>(s, r, [m, v, t], w),
        2 => fixed::<M, 2>(s, r, [m, v, t], w),
        3 => fixed::<M, 3>(s, r, [m, v, t], w),
        4 => fixed::<M, 4>(s, r, [m, v, t], w),
        5 => fixed::<M, 5>(s, r, [m, v, t], w),
        6 => fixed::<M, 6>(s, r, [m, v, t], w),
        7 => fixed::<M, 7>(s, r, [m, v, t], w),
        8 => fixed::<M, 8>(s, r, [m, v, t], w),
        _ => {
            let mut sum = 0.0;
            for i in 0..r {
                let y = dot_at(s, m + i * k, v, k);
                s.st(t + i, y);
                if let Some(w) = w {
                    let term = s.ld(w + i) * y;
                    sum = if i == 0 { term } else { sum + term };
                }
            }
            sum
        }
    }
}

/// Record a fault's value in the last slot and make the stop.
#[cold]
#[inline(never)]
fn raise(s: &mut [f64], code: FaultCode) -> Stop {
    if let Some(last) = s.last_mut() {
        *last = code.value;
    }
    Stop::Fault(code.kind)
}

/// An input of a general op, relative to the split around the output.
#[derive(Clone, Copy)]
struct In {
    after: bool,
    start: usize,
    len: usize,
}

fn input(arg: usize, len: usize, out: usize, out_len: usize) -> In {
    if arg + len <= out {
        In {
            after: false,
            start: arg,
            len,
        }
    } else {
        In {
            after: true,
            start: arg - (out + out_len),
            len,
        }
    }
}

#[inline(always)]
fn view<'a>(before: &'a [f64], after: &'a [f64], i: In) -> &'a [f64] {
    if i.after {
        &after[i.start..i.start + i.len]
    } else {
        &before[i.start..i.start + i.len]
    }
}

#[inline(always)]
fn split_out(s: &mut [f64], out: usize, len: usize) -> (&[f64], &mut [f64], &[f64]) {
    let (before, rest) = s.split_at_mut(out);
    let (o, after) = rest.split_at_mut(len);
    (before, o, after)
}

// ---------------------------------------------------------------------------------------
// Generic makers
// ---------------------------------------------------------------------------------------

fn map_op<F>(f: F, n: usize, a: usize, o: usize) -> Closure
where
    F: Fn(f64) -> f64 + Copy + Send + Sync + 'static,
{
    match n {
        1 => Box::new(move |s| {
            s[o] = f(s[a]);
            Ok(())
        }),
        3 => Box::new(move |s| {
            let x = get::<3>(s, a);
            put(s, o, [f(x[0]), f(x[1]), f(x[2])]);
            Ok(())
        }),
        _ => Box::new(move |s| {
            for i in 0..n {
                s[o + i] = f(s[a + i]);
            }
            Ok(())
        }),
    }
}

fn try_map_op<F>(f: F, n: usize, a: usize, o: usize) -> Closure
where
    F: Fn(f64) -> Result<f64, FaultCode> + Copy + Send + Sync + 'static,
{
    match n {
        1 => Box::new(move |s| match f(s[a]) {
            Ok(y) => {
                s[o] = y;
                Ok(())
            }
            Err(code) => Err(raise(s, code)),
        }),
        _ => Box::new(move |s| {
            for i in 0..n {
                match f(s[a + i]) {
                    Ok(y) => s[o + i] = y,
                    Err(code) => return Err(raise(s, code)),
                }
            }
            Ok(())
        }),
    }
}

fn bin_op<F>(f: F, a: usize, b: usize, o: usize) -> Closure
where
    F: Fn(f64, f64) -> f64 + Copy + Send + Sync + 'static,
{
    Box::new(move |s| {
        s[o] = f(s[a], s[b]);
        Ok(())
    })
}

fn try_bin_op<F>(f: F, a: usize, b: usize, o: usize) -> Closure
where
    F: Fn(f64, f64) -> Result<f64, FaultCode> + Copy + Send + Sync + 'static,
{
    Box::new(move |s| match f(s[a], s[b]) {
        Ok(y) => {
            s[o] = y;
            Ok(())
        }
        Err(code) => Err(raise(s, code)),
    })
}

fn map_closure(f: MapFn, n: usize, a: usize, o: usize) -> Closure {
    use MapFn::*;
    match f {
        Neg => map_op(|x: f64| -x, n, a, o),
        Not => map_op(|x: f64| kernels::truth(x == 0.0), n, a, o),
        Abs => map_op(f64::abs, n, a, o),
        Sign => map_op(kernels::sign, n, a, o),
        Floor => map_op(f64::floor, n, a, o),
        Ceil => map_op(f64::ceil, n, a, o),
        Round => map_op(f64::round, n, a, o),
        Cbrt => map_op(f64::cbrt, n, a, o),
        Exp => map_op(f64::exp, n, a, o),
        Sin => map_op(f64::sin, n, a, o),
        Cos => map_op(f64::cos, n, a, o),
        Tan => map_op(f64::tan, n, a, o),
        Atan => map_op(f64::atan, n, a, o),
        Sinh => map_op(f64::sinh, n, a, o),
        Cosh => map_op(f64::cosh, n, a, o),
        Tanh => map_op(f64::tanh, n, a, o),
        Sqrt => try_map_op(kernels::sqrt, n, a, o),
        Log => try_map_op(kernels::log, n, a, o),
        Log10 => try_map_op(kernels::log10, n, a, o),
        Asin => try_map_op(kernels::asin, n, a, o),
        Acos => try_map_op(kernels::acos, n, a, o),
    }
}

fn bin_closure(f: BinFn, a: usize, b: usize, o: usize) -> Closure {
    use BinFn::*;
    match f {
        Add => bin_op(|x, y| x + y, a, b, o),
        Sub => bin_op(|x, y| x - y, a, b, o),
        Mul => bin_op(|x, y| x * y, a, b, o),
        Div => try_bin_op(kernels::div, a, b, o),
        Pow => try_bin_op(kernels::pow, a, b, o),
        Atan2 => bin_op(f64::atan2, a, b, o),
        Hypot => bin_op(f64::hypot, a, b, o),
        Rem => try_bin_op(kernels::rem, a, b, o),
        Mod => try_bin_op(kernels::modulo, a, b, o),
        Min => bin_op(kernels::min, a, b, o),
        Max => bin_op(kernels::max, a, b, o),
        And => bin_op(|x, y| kernels::truth(x != 0.0 && y != 0.0), a, b, o),
        Or => bin_op(|x, y| kernels::truth(x != 0.0 || y != 0.0), a, b, o),
        Eq => bin_op(|x, y| kernels::truth(x == y), a, b, o),
        Ne => bin_op(|x, y| kernels::truth(x != y), a, b, o),
        Lt => bin_op(|x, y| kernels::truth(x < y), a, b, o),
        Le => bin_op(|x, y| kernels::truth(x <= y), a, b, o),
        Gt => bin_op(|x, y| kernels::truth(x > y), a, b, o),
        Ge => bin_op(|x, y| kernels::truth(x >= y), a, b, o),
    }
}

fn arith2_closure(f: BinFn, g: BinFn, left: bool, args: [usize; 3], o: usize) -> Closure {
    fn make<F, G>(f: F, g: G, left: bool, [a, b, c]: [usize; 3], o: usize) -> Closure
    where
        F: Fn(f64, f64) -> Result<f64, FaultCode> + Copy + Send + Sync + 'static,
        G: Fn(f64, f64) -> Result<f64, FaultCode> + Copy + Send + Sync + 'static,
    {
        if left {
            Box::new(move |s| {
                let t = match f(s[a], s[b]) {
                    Ok(t) => t,
                    Err(code) => return Err(raise(s, code)),
                };
                match g(t, s[c]) {
                    Ok(y) => {
                        s[o] = y;
                        Ok(())
                    }
                    Err(code) => Err(raise(s, code)),
                }
            })
        } else {
            Box::new(move |s| {
                let t = match f(s[a], s[b]) {
                    Ok(t) => t,
                    Err(code) => return Err(raise(s, code)),
                };
                match g(s[c], t) {
                    Ok(y) => {
                        s[o] = y;
                        Ok(())
                    }
                    Err(code) => Err(raise(s, code)),
                }
            })
        }
    }
    fn plus(x: f64, y: f64) -> Result<f64, FaultCode> {
        Ok(x + y)
    }
    fn minus(x: f64, y: f64) -> Result<f64, FaultCode> {
        Ok(x - y)
    }
    fn times(x: f64, y: f64) -> Result<f64, FaultCode> {
        Ok(x * y)
    }
    macro_rules! outer {
        ($f:expr) => {
            match g {
                BinFn::Add => make($f, plus, left, args, o),
                BinFn::Sub => make($f, minus, left, args, o),
                BinFn::Mul => make($f, times, left, args, o),
                _ => make($f, kernels::div, left, args, o),
            }
        };
    }
    match f {
        BinFn::Add => outer!(plus),
        BinFn::Sub => outer!(minus),
        BinFn::Mul => outer!(times),
        _ => outer!(kernels::div),
    }
}

fn copy_closure(n: usize, a: usize, o: usize) -> Closure {
    match n {
        1 => Box::new(move |s| {
            s[o] = s[a];
            Ok(())
        }),
        3 => Box::new(move |s| {
            let x = get::<3>(s, a);
            put(s, o, x);
            Ok(())
        }),
        _ => Box::new(move |s| {
            s.copy_within(a..a + n, o);
            Ok(())
        }),
    }
}

fn concat_closure(copies: &[(usize, usize, usize)]) -> Closure {
    if copies.iter().all(|c| c.2 == 1) {
        match *copies {
            [(a, x, _), (b, y, _)] => {
                return Box::new(move |s| {
                    let (va, vb) = (s[a], s[b]);
                    s[x] = va;
                    s[y] = vb;
                    Ok(())
                });
            }
            [(a, x, _), (b, y, _), (c, z, _)] => {
                return Box::new(move |s| {
                    let (va, vb, vc) = (s[a], s[b], s[c]);
                    s[x] = va;
                    s[y] = vb;
                    s[z] = vc;
                    Ok(())
                });
            }
            [(a, x, _), (b, y, _), (c, z, _), (d, w, _)] => {
                return Box::new(move |s| {
                    let (va, vb, vc, vd) = (s[a], s[b], s[c], s[d]);
                    s[x] = va;
                    s[y] = vb;
                    s[z] = vc;
                    s[w] = vd;
                    Ok(())
                });
            }
            _ => {}
        }
    }
    let copies: Box<[(usize, usize, usize)]> = copies.into();
    Box::new(move |s| {
        for &(from, to, len) in copies.iter() {
            if len == 1 {
                s[to] = s[from];
            } else {
                s.copy_within(from..from + len, to);
            }
        }
        Ok(())
    })
}

/// The closure of one op. The compiler has checked that every index the closure will touch
/// lies in the slot vector and that the output does not overlap an input.
pub(super) fn build(kind: Kind, w: &Wiring) -> Closure {
    let arg = |i: usize| w.args.get(i).copied().unwrap_or(0);
    let (a, b, c) = (arg(0), arg(1), arg(2));
    let o = w.out;
    match kind {
        Kind::Map(f, n) => map_closure(f, n as usize, a, o),
        Kind::Bin(f) => bin_closure(f, a, b, o),
        Kind::Arith2(f, g, left) => arith2_closure(f, g, left, [a, b, c], o),
        Kind::Axpy3 { sub, div, left } => Box::new(move |s| {
            let f = s[a];
            let v = get::<3>(s, b);
            let y = get::<3>(s, c);
            let t = if div {
                if f == 0.0 {
                    return Err(raise(s, FaultCode::new(FaultKind::DivisionByZero, v[0])));
                }
                [v[0] / f, v[1] / f, v[2] / f]
            } else {
                [f * v[0], f * v[1], f * v[2]]
            };
            let out = match (sub, left) {
                (false, _) => [t[0] + y[0], t[1] + y[1], t[2] + y[2]],
                (true, true) => [t[0] - y[0], t[1] - y[1], t[2] - y[2]],
                (true, false) => [y[0] - t[0], y[1] - t[1], y[2] - t[2]],
            };
            put(s, o, out);
            Ok(())
        }),
        Kind::PowInt(n) => pow_int_closure(n, a, o),
        Kind::PowHalf => try_map_op(kernels::pow_half, 1, a, o),
        Kind::AddN(n) => elementwise(n as usize, a, b, o, |x: f64, y: f64| x + y),
        Kind::SubN(n) => elementwise(n as usize, a, b, o, |x: f64, y: f64| x - y),
        Kind::Scale(n) => scale_closure(n as usize, a, b, o),
        Kind::DivN(n) => div_closure(n as usize, a, b, o),
        Kind::MinMax(is_max, _) => {
            let args: Box<[usize]> = w.args.into();
            let f = if is_max { kernels::max } else { kernels::min };
            Box::new(move |s| {
                let mut acc = s[args[0]];
                for &i in args.iter().skip(1) {
                    acc = f(acc, s[i]);
                }
                s[o] = acc;
                Ok(())
            })
        }
        Kind::Clamp => Box::new(move |s| {
            s[o] = kernels::clamp(s[a], s[b], s[c]);
            Ok(())
        }),
        Kind::Select(n) => select_closure(n as usize, a, b, c, o),
        Kind::Concat(_) => concat_closure(w.copies),
        Kind::Copy(n) => copy_closure(n as usize, a, o),
        Kind::MatVec(r, k) => mat_vec_closure(r as usize, k as usize, a, b, o),
        Kind::MatTVec(r, k) => mat_t_vec_closure(r as usize, k as usize, a, b, o),
        Kind::MatMat(r, k, cols) => mat_mat_closure(r as usize, k as usize, cols as usize, a, b, o),
        Kind::Norm(n) => match n {
            3 => Box::new(move |s| {
                s[o] = kernels::norm3(&get::<3>(s, a));
                Ok(())
            }),
            _ => {
                let n = n as usize;
                Box::new(move |s| {
                    s[o] = kernels::norm(&s[a..a + n]);
                    Ok(())
                })
            }
        },
        Kind::Dot(n) => match n {
            3 => Box::new(move |s| {
                s[o] = kernels::dot3(&get::<3>(s, a), &get::<3>(s, b));
                Ok(())
            }),
            _ => {
                let n = n as usize;
                Box::new(move |s| {
                    s[o] = kernels::dot(&s[a..a + n], &s[b..b + n]);
                    Ok(())
                })
            }
        },
        Kind::Cross => Box::new(move |s| {
            let v = kernels::cross3(&get::<3>(s, a), &get::<3>(s, b));
            put(s, o, v);
            Ok(())
        }),
        Kind::Normalize(n) => match n {
            3 => Box::new(move |s| {
                let v = kernels::normalize3(&get::<3>(s, a));
                put(s, o, v);
                Ok(())
            }),
            _ => {
                let n = n as usize;
                let ia = input(a, n, o, n);
                Box::new(move |s| {
                    let (before, out, after) = split_out(s, o, n);
                    kernels::normalize(view(before, after, ia), out);
                    Ok(())
                })
            }
        },
        Kind::Transpose(r, cols) => {
            let (r, cols) = (r as usize, cols as usize);
            if r == 3 && cols == 3 {
                Box::new(move |s| {
                    let m = get::<9>(s, a);
                    put(s, o, [m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]]);
                    Ok(())
                })
            } else {
                let len = r * cols;
                let ia = input(a, len, o, len);
                Box::new(move |s| {
                    let (before, out, after) = split_out(s, o, len);
                    kernels::transpose(view(before, after, ia), r, cols, out);
                    Ok(())
                })
            }
        }
        Kind::Inv(n) => inv_closure(n as usize, a, o),
        Kind::Native(f) => native_closure(f, w.args, o),
        Kind::Det(n) => det_closure(n as usize, a, o),
        Kind::Trace(n) => {
            let n = n as usize;
            Box::new(move |s| {
                s[o] = kernels::trace(&s[a..a + n * n], n);
                Ok(())
            })
        }
        Kind::Diag(n) => {
            let n = n as usize;
            let len = n * n;
            let ia = input(a, n, o, len);
            Box::new(move |s| {
                let (before, out, after) = split_out(s, o, len);
                kernels::diag(view(before, after, ia), out);
                Ok(())
            })
        }
        Kind::Outer(r, cols) => {
            let (r, cols) = (r as usize, cols as usize);
            let len = r * cols;
            let (ia, ib) = (input(a, r, o, len), input(b, cols, o, len));
            Box::new(move |s| {
                let (before, out, after) = split_out(s, o, len);
                kernels::outer(view(before, after, ia), view(before, after, ib), out);
                Ok(())
            })
        }
        Kind::Skew => Box::new(move |s| {
            let m = kernels::skew3(&get::<3>(s, a));
            put(s, o, m);
            Ok(())
        }),
        Kind::Qmul => Box::new(move |s| {
            let q = kernels::qmul(&get::<4>(s, a), &get::<4>(s, b));
            put(s, o, q);
            Ok(())
        }),
        Kind::Qconj => Box::new(move |s| {
            let q = kernels::qconj(&get::<4>(s, a));
            put(s, o, q);
            Ok(())
        }),
        Kind::Qrot => Box::new(move |s| {
            let v = kernels::qrot(&get::<4>(s, a), &get::<3>(s, b));
            put(s, o, v);
            Ok(())
        }),
        Kind::Dcm => Box::new(move |s| {
            let m = kernels::dcm(&get::<4>(s, a));
            put(s, o, m);
            Ok(())
        }),
        Kind::QuatOf => Box::new(move |s| {
            let q = kernels::quat_of_dcm(&get::<9>(s, a));
            put(s, o, q);
            Ok(())
        }),
        Kind::Interp(n) => {
            let n = n as usize;
            let hint = w.aux;
            Box::new(move |s| {
                let mut last = s[hint] as usize;
                let y = kernels::interp(&s[a..a + n], &s[b..b + n], s[c], &mut last);
                s[hint] = last as f64;
                s[o] = y;
                Ok(())
            })
        }
    }
}

/// The compiled guard: go on when `(s[cond] != 0) == when`, else skip `len` steps.
pub(super) fn guard(cond: usize, when: bool, len: u32) -> Closure {
    Box::new(move |s| {
        if (s[cond] != 0.0) == when {
            Ok(())
        } else {
            Err(Stop::Skip(len))
        }
    })
}

fn pow_int_closure(n: i32, a: usize, o: usize) -> Closure {
    // powi's repeated squaring (`r = 1; a = x; while n { if n odd: r *= a; a *= a }`)
    // gives x·x for 2, x·(x·x) for 3, (x·x)·(x·x) for 4 and x·((x·x)·(x·x)) for 5: the
    // same bits as `kernels::pow_int`, without the call.
    match n {
        2 => Box::new(move |s| {
            let x = s[a];
            s[o] = x * x;
            Ok(())
        }),
        3 => Box::new(move |s| {
            let x = s[a];
            s[o] = x * (x * x);
            Ok(())
        }),
        4 => Box::new(move |s| {
            let x = s[a];
            s[o] = (x * x) * (x * x);
            Ok(())
        }),
        5 => Box::new(move |s| {
            let x = s[a];
            s[o] = x * ((x * x) * (x * x));
            Ok(())
        }),
        _ if n >= 0 => Box::new(move |s| {
            s[o] = s[a].powi(n);
            Ok(())
        }),
        _ => Box::new(move |s| match kernels::pow_int(s[a], n) {
            Ok(y) => {
                s[o] = y;
                Ok(())
            }
            Err(code) => Err(raise(s, code)),
        }),
    }
}

fn elementwise<F>(n: usize, a: usize, b: usize, o: usize, f: F) -> Closure
where
    F: Fn(f64, f64) -> f64 + Copy + Send + Sync + 'static,
{
    match n {
        1 => bin_op(f, a, b, o),
        3 => Box::new(move |s| {
            let x = get::<3>(s, a);
            let y = get::<3>(s, b);
            put(s, o, [f(x[0], y[0]), f(x[1], y[1]), f(x[2], y[2])]);
            Ok(())
        }),
        4 => Box::new(move |s| {
            let x = get::<4>(s, a);
            let y = get::<4>(s, b);
            put(
                s,
                o,
                [f(x[0], y[0]), f(x[1], y[1]), f(x[2], y[2]), f(x[3], y[3])],
            );
            Ok(())
        }),
        _ => Box::new(move |s| {
            for i in 0..n {
                s[o + i] = f(s[a + i], s[b + i]);
            }
            Ok(())
        }),
    }
}

fn scale_closure(n: usize, k: usize, x: usize, o: usize) -> Closure {
    match n {
        1 => bin_op(|k, x| k * x, k, x, o),
        3 => Box::new(move |s| {
            let f = s[k];
            let v = get::<3>(s, x);
            put(s, o, [f * v[0], f * v[1], f * v[2]]);
            Ok(())
        }),
        4 => Box::new(move |s| {
            let f = s[k];
            let v = get::<4>(s, x);
            put(s, o, [f * v[0], f * v[1], f * v[2], f * v[3]]);
            Ok(())
        }),
        _ => Box::new(move |s| {
            let f = s[k];
            for i in 0..n {
                s[o + i] = f * s[x + i];
            }
            Ok(())
        }),
    }
}

fn div_closure(n: usize, x: usize, k: usize, o: usize) -> Closure {
    match n {
        3 => Box::new(move |s| {
            let d = s[k];
            let v = get::<3>(s, x);
            if d == 0.0 {
                return Err(raise(s, FaultCode::new(FaultKind::DivisionByZero, v[0])));
            }
            put(s, o, [v[0] / d, v[1] / d, v[2] / d]);
            Ok(())
        }),
        _ => Box::new(move |s| {
            let d = s[k];
            if d == 0.0 {
                let first = s[x];
                return Err(raise(s, FaultCode::new(FaultKind::DivisionByZero, first)));
            }
            for i in 0..n {
                s[o + i] = s[x + i] / d;
            }
            Ok(())
        }),
    }
}

fn select_closure(n: usize, c: usize, a: usize, b: usize, o: usize) -> Closure {
    match n {
        1 => Box::new(move |s| {
            s[o] = if s[c] != 0.0 { s[a] } else { s[b] };
            Ok(())
        }),
        3 => Box::new(move |s| {
            let from = if s[c] != 0.0 { a } else { b };
            let v = get::<3>(s, from);
            put(s, o, v);
            Ok(())
        }),
        _ => Box::new(move |s| {
            let from = if s[c] != 0.0 { a } else { b };
            s.copy_within(from..from + n, o);
            Ok(())
        }),
    }
}

fn mat_vec_closure(r: usize, k: usize, m: usize, v: usize, o: usize) -> Closure {
    if r == 3 && k == 3 {
        return Box::new(move |s| {
            let y = kernels::mat3_vec3(&get::<9>(s, m), &get::<3>(s, v));
            put(s, o, y);
            Ok(())
        });
    }
    let (im, iv) = (input(m, r * k, o, r), input(v, k, o, r));
    Box::new(move |s| {
        let (before, out, after) = split_out(s, o, r);
        kernels::mat_vec(view(before, after, im), view(before, after, iv), out);
        Ok(())
    })
}

fn mat_t_vec_closure(r: usize, k: usize, m: usize, v: usize, o: usize) -> Closure {
    if r == 3 && k == 3 {
        return Box::new(move |s| {
            let y = kernels::mat3t_vec3(&get::<9>(s, m), &get::<3>(s, v));
            put(s, o, y);
            Ok(())
        });
    }
    // General sizes: transpose on the fly, in the order of `mat_vec` of the transpose.
    Box::new(move |s| {
        for j in 0..k {
            let mut sum = s[m + j] * s[v];
            for i in 1..r {
                sum += s[m + i * k + j] * s[v + i];
            }
            s[o + j] = sum;
        }
        Ok(())
    })
}

fn mat_mat_closure(r: usize, k: usize, c: usize, a: usize, b: usize, o: usize) -> Closure {
    if r == 3 && k == 3 && c == 3 {
        return Box::new(move |s| {
            let m = kernels::mat3_mat3(&get::<9>(s, a), &get::<9>(s, b));
            put(s, o, m);
            Ok(())
        });
    }
    let len = r * c;
    let (ia, ib) = (input(a, r * k, o, len), input(b, k * c, o, len));
    Box::new(move |s| {
        let (before, out, after) = split_out(s, o, len);
        kernels::mat_mat(
            view(before, after, ia),
            view(before, after, ib),
            r,
            k,
            c,
            out,
        );
        Ok(())
    })
}

/// A native primitive: its output and scratch in one split, its arguments around it.
fn native_closure(f: NativeFn, args: &[usize], o: usize) -> Closure {
    let n = super::native::out_len(f);
    let total = n + super::native::scratch_len(f);
    let inputs: Vec<In> = super::native::arg_lens(f)
        .iter()
        .zip(args)
        .map(|(len, arg)| input(*arg, *len, o, total))
        .collect();
    let tables = super::native::tables(f);
    Box::new(move |s| {
        let (before, out, after) = split_out(s, o, total);
        let (out, scratch) = out.split_at_mut(n);
        // At most five arguments (the primitives' documented lists): no allocation.
        let mut views: [&[f64]; 5] = [&[]; 5];
        for (view_slot, i) in views.iter_mut().zip(&inputs) {
            *view_slot = view(before, after, *i);
        }
        super::native::eval(f, &views[..inputs.len()], out, scratch, &tables);
        Ok(())
    })
}

fn inv_closure(n: usize, a: usize, o: usize) -> Closure {
    if n == 3 {
        return Box::new(move |s| match kernels::inv3(&get::<9>(s, a)) {
            Ok(m) => {
                put(s, o, m);
                Ok(())
            }
            Err(code) => Err(raise(s, code)),
        });
    }
    let len = n * n;
    let scratch = if n > 3 { len } else { 0 };
    let ia = input(a, len, o, len + scratch);
    Box::new(move |s| {
        let (before, out, after) = split_out(s, o, len + scratch);
        let (out, work) = out.split_at_mut(len);
        match kernels::inv(view(before, after, ia), n, out, work) {
            Ok(()) => Ok(()),
            Err(code) => Err(raise(s, code)),
        }
    })
}

fn det_closure(n: usize, a: usize, o: usize) -> Closure {
    match n {
        3 => Box::new(move |s| {
            s[o] = kernels::det3(&get::<9>(s, a));
            Ok(())
        }),
        0..=2 => Box::new(move |s| {
            s[o] = kernels::det(&s[a..a + n * n], n, &mut []);
            Ok(())
        }),
        _ => {
            let len = n * n;
            let ia = input(a, len, o, 1 + len);
            Box::new(move |s| {
                let (before, out, after) = split_out(s, o, 1 + len);
                let (value, work) = out.split_at_mut(1);
                value[0] = kernels::det(view(before, after, ia), n, work);
                Ok(())
            })
        }
    }
}

// ---------------------------------------------------------------------------------------
// Tapes: runs of common ops in one closure
// ---------------------------------------------------------------------------------------

/// One op of a [`tape`]: the same arithmetic as the closure [`build`] makes for it, on the
/// same slots, so a tape gives the bits of the closures it replaces. A closure call costs
/// more than the `match` that picks a micro-op, and most ops of a model (scalar arithmetic,
/// 3-vector and 3×3 operations) are a few instructions each: a run of them is one call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Micro {
    /// `[a, b]`: `a + b`.
    Add(u32, u32, u32),
    /// `[a, b]`: `a - b`.
    Sub(u32, u32, u32),
    /// `[a, b]`: `a * b`.
    Mul(u32, u32, u32),
    /// `[a, b]`: `a / b`, checked for a zero divisor.
    Div(u32, u32, u32),
    /// `[a, b]`: `a / k` with a constant, non-zero `k` held by value.
    DivK(u32, f64, u32),
    /// `[a, b, c]`: see [`Kind::Arith2`].
    Arith2(BinFn, BinFn, bool, [u32; 3], u32),
    /// `[a]`: `a ^ n` (`x·x`, `x·(x·x)`, `powi`, or the checked negative power).
    PowInt(i32, u32, u32),
    /// `[a]`: `-a`.
    Neg(u32, u32),
    /// `[v]`
    Norm3(u32, u32),
    /// `[a, b]`
    Dot3(u32, u32, u32),
    /// `[k, x]`: n is 3 or 4.
    Scale(u8, u32, u32, u32),
    /// `[a, b]`, 3-vectors: `a + b` or (`true`) `a - b`.
    AddSub3(bool, u32, u32, u32),
    /// See [`Kind::Axpy3`].
    Axpy3(bool, bool, bool, [u32; 3], u32),
    /// `[x, k]`: `x / k`, 3-vectors.
    Div3(u32, u32, u32),
    /// `[m, v]`: `m v` or (`true`) `mᵀ v`, 3×3.
    MatVec3(bool, u32, u32, u32),
    /// `[a, b]`
    Cross(u32, u32, u32),
    /// `[q]`
    Dcm(u32, u32),
    /// `[x]`: n is 1 to 4.
    Copy(u8, u32, u32),
    /// `[a, b]`: quaternion product.
    Qmul(u32, u32, u32),
    /// `[m, v]`: (r × k) · k, other sizes than 3 × 3.
    MatVec(u16, u16, u32, u32, u32),
    /// `[a, b]`: n elements, other sizes than 3.
    Dot(u32, u32, u32, u32),
    /// Made by [`super::fuse`], never by [`Micro::of`]: `x^2, …, x^(n+1)` of one `x`
    /// (n from 2 to 4) into the outputs in order, with the formulas of `PowInt` (so the
    /// same bits), the square computed once.
    Powers(u8, u32, [u32; 4]),
    /// Made by [`super::fuse`]: `MatVec(r, k)(m, v) -> t` then `Dot(r)(w, t) -> o`, the
    /// product kept in registers for the dot (and still written to `t`, which others may
    /// read): `[w, m, v, t]`, then `o`.
    DotMatVec(u16, u16, [u32; 4], u32),
    /// `[xs, ys, x, hint]`: a table lookup on n breakpoints, as [`kernels::interp`],
    /// starting from the interval kept in the `hint` slot (made by the compiler, which
    /// knows that slot; never batched, since the hint is written).
    Interp(u32, [u32; 4], u32),
}

#[inline(always)]
fn arith(f: BinFn, x: f64, y: f64) -> Result<f64, FaultCode> {
    match f {
        BinFn::Add => Ok(x + y),
        BinFn::Sub => Ok(x - y),
        BinFn::Mul => Ok(x * y),
        _ => kernels::div(x, y),
    }
}

impl Micro {
    /// The micro-op for an op, when there is one (`args` are slot starts, as for
    /// [`build`]; `constant` gives the value of a constant scalar argument).
    pub(super) fn of(
        kind: Kind,
        args: &[usize],
        out: usize,
        constant: &dyn Fn(usize) -> Option<f64>,
    ) -> Option<Micro> {
        let index = |i: usize| args.get(i).and_then(|a| u32::try_from(*a).ok());
        let (a, b, c) = (index(0), index(1), index(2));
        let o = u32::try_from(out).ok()?;
        Some(match kind {
            Kind::Bin(BinFn::Div) => match constant(1) {
                Some(k) if k != 0.0 => Micro::DivK(a?, k, o),
                _ => Micro::Div(a?, b?, o),
            },
            Kind::Bin(BinFn::Add) => Micro::Add(a?, b?, o),
            Kind::Bin(BinFn::Sub) => Micro::Sub(a?, b?, o),
            Kind::Bin(BinFn::Mul) => Micro::Mul(a?, b?, o),
            Kind::Arith2(f, g, left) => Micro::Arith2(f, g, left, [a?, b?, c?], o),
            Kind::PowInt(n) => Micro::PowInt(n, a?, o),
            Kind::Map(MapFn::Neg, 1) => Micro::Neg(a?, o),
            Kind::Norm(3) => Micro::Norm3(a?, o),
            Kind::Dot(3) => Micro::Dot3(a?, b?, o),
            Kind::Scale(n @ (3 | 4)) => Micro::Scale(n as u8, a?, b?, o),
            Kind::AddN(3) => Micro::AddSub3(false, a?, b?, o),
            Kind::SubN(3) => Micro::AddSub3(true, a?, b?, o),
            Kind::Axpy3 { sub, div, left } => Micro::Axpy3(sub, div, left, [a?, b?, c?], o),
            Kind::DivN(3) => Micro::Div3(a?, b?, o),
            Kind::MatVec(3, 3) => Micro::MatVec3(false, a?, b?, o),
            Kind::MatTVec(3, 3) => Micro::MatVec3(true, a?, b?, o),
            Kind::Cross => Micro::Cross(a?, b?, o),
            Kind::Dcm => Micro::Dcm(a?, o),
            Kind::Copy(n @ 1..=4) => Micro::Copy(n as u8, a?, o),
            Kind::Qmul => Micro::Qmul(a?, b?, o),
            Kind::MatVec(r, k) if r > 0 && k > 0 && r <= 64 && k <= 64 => {
                Micro::MatVec(r as u16, k as u16, a?, b?, o)
            }
            Kind::Dot(n) => Micro::Dot(n, a?, b?, o),
            _ => return None,
        })
    }

    /// The table lookup on `n` breakpoints (`args`: xs, ys, x) with its interval hint in
    /// slot `hint`, when every index fits.
    pub(super) fn interp(n: u32, args: &[usize], hint: usize, out: usize) -> Option<Micro> {
        let index = |i: usize| args.get(i).and_then(|a| u32::try_from(*a).ok());
        let (hint, o) = (u32::try_from(hint).ok()?, u32::try_from(out).ok()?);
        Some(Micro::Interp(n, [index(0)?, index(1)?, index(2)?, hint], o))
    }

    /// Run the micro-op.
    #[inline(always)]
    fn run<M: Mem + ?Sized>(&self, s: &mut M) -> Result<(), FaultCode> {
        self.run_lanes(s, 1, [0; 4])
    }

    /// Run the micro-op `count` times, the i-th time (from 0) with operand k moved by
    /// `i · stride[k]` slots (wrapping: a stride may be negative), in order. One `match`
    /// for all of them: this is what makes a [`tape`]'s batches cheap.
    #[inline(always)]
    fn run_lanes<M: Mem + ?Sized>(
        &self,
        s: &mut M,
        count: usize,
        stride: [usize; 4],
    ) -> Result<(), FaultCode> {
        // `$body` sees the operand starts `a b c o` of lane i (usize).
        macro_rules! lanes {
            (($a:expr, $b:expr, $c:expr, $o:expr), |$x:ident, $y:ident, $z:ident, $w:ident| $body:block) => {{
                let (mut $x, mut $y, mut $z, mut $w) =
                    ($a as usize, $b as usize, $c as usize, $o as usize);
                for _ in 0..count {
                    $body
                    $x = $x.wrapping_add(stride[0]);
                    $y = $y.wrapping_add(stride[1]);
                    $z = $z.wrapping_add(stride[2]);
                    $w = $w.wrapping_add(stride[3]);
                }
            }};
        }
        match *self {
            Micro::Add(a, b, o) => lanes!((a, b, 0, o), |a, b, _c, o| {
                s.st(o, s.ld(a) + s.ld(b));
            }),
            Micro::Sub(a, b, o) => lanes!((a, b, 0, o), |a, b, _c, o| {
                s.st(o, s.ld(a) - s.ld(b));
            }),
            Micro::Mul(a, b, o) => lanes!((a, b, 0, o), |a, b, _c, o| {
                s.st(o, s.ld(a) * s.ld(b));
            }),
            Micro::Div(a, b, o) => lanes!((a, b, 0, o), |a, b, _c, o| {
                s.st(o, kernels::div(s.ld(a), s.ld(b))?);
            }),
            Micro::DivK(a, k, o) => lanes!((a, 0, 0, o), |a, _b, _c, o| {
                s.st(o, s.ld(a) / k);
            }),
            Micro::Arith2(f, g, left, [a, b, c], o) => lanes!((a, b, c, o), |a, b, c, o| {
                let t = arith(f, s.ld(a), s.ld(b))?;
                let z = s.ld(c);
                let y = if left {
                    arith(g, t, z)?
                } else {
                    arith(g, z, t)?
                };
                s.st(o, y);
            }),
            Micro::PowInt(n, a, o) => lanes!((a, 0, 0, o), |a, _b, _c, o| {
                let x = s.ld(a);
                let y = match n {
                    2 => x * x,
                    3 => x * (x * x),
                    4 => (x * x) * (x * x),
                    5 => x * ((x * x) * (x * x)),
                    _ if n >= 0 => x.powi(n),
                    _ => kernels::pow_int(x, n)?,
                };
                s.st(o, y);
            }),
            Micro::Neg(a, o) => lanes!((a, 0, 0, o), |a, _b, _c, o| {
                s.st(o, -s.ld(a));
            }),
            Micro::Norm3(a, o) => lanes!((a, 0, 0, o), |a, _b, _c, o| {
                s.st(o, kernels::norm3(&lds::<3, _>(s, a)));
            }),
            Micro::Dot3(a, b, o) => lanes!((a, b, 0, o), |a, b, _c, o| {
                s.st(o, kernels::dot3(&lds::<3, _>(s, a), &lds::<3, _>(s, b)));
            }),
            Micro::Scale(n, k, x, o) => lanes!((k, x, 0, o), |k, x, _c, o| {
                let f = s.ld(k);
                if n == 3 {
                    let v = lds::<3, _>(s, x);
                    sts(s, o, [f * v[0], f * v[1], f * v[2]]);
                } else {
                    let v = lds::<4, _>(s, x);
                    sts(s, o, [f * v[0], f * v[1], f * v[2], f * v[3]]);
                }
            }),
            Micro::AddSub3(sub, a, b, o) => lanes!((a, b, 0, o), |a, b, _c, o| {
                let x = lds::<3, _>(s, a);
                let y = lds::<3, _>(s, b);
                let z = if sub {
                    [x[0] - y[0], x[1] - y[1], x[2] - y[2]]
                } else {
                    [x[0] + y[0], x[1] + y[1], x[2] + y[2]]
                };
                sts(s, o, z);
            }),
            Micro::Axpy3(sub, div, left, [a, b, c], o) => lanes!((a, b, c, o), |a, b, c, o| {
                let f = s.ld(a);
                let v = lds::<3, _>(s, b);
                let y = lds::<3, _>(s, c);
                let t = if div {
                    if f == 0.0 {
                        return Err(FaultCode::new(FaultKind::DivisionByZero, v[0]));
                    }
                    [v[0] / f, v[1] / f, v[2] / f]
                } else {
                    [f * v[0], f * v[1], f * v[2]]
                };
                let z = match (sub, left) {
                    (false, _) => [t[0] + y[0], t[1] + y[1], t[2] + y[2]],
                    (true, true) => [t[0] - y[0], t[1] - y[1], t[2] - y[2]],
                    (true, false) => [y[0] - t[0], y[1] - t[1], y[2] - t[2]],
                };
                sts(s, o, z);
            }),
            Micro::Div3(x, k, o) => lanes!((x, k, 0, o), |x, k, _c, o| {
                let d = s.ld(k);
                let v = lds::<3, _>(s, x);
                if d == 0.0 {
                    return Err(FaultCode::new(FaultKind::DivisionByZero, v[0]));
                }
                sts(s, o, [v[0] / d, v[1] / d, v[2] / d]);
            }),
            Micro::MatVec3(transposed, m, v, o) => lanes!((m, v, 0, o), |m, v, _c, o| {
                let (m, v) = (lds::<9, _>(s, m), lds::<3, _>(s, v));
                let y = if transposed {
                    kernels::mat3t_vec3(&m, &v)
                } else {
                    kernels::mat3_vec3(&m, &v)
                };
                sts(s, o, y);
            }),
            Micro::Cross(a, b, o) => lanes!((a, b, 0, o), |a, b, _c, o| {
                let v = kernels::cross3(&lds::<3, _>(s, a), &lds::<3, _>(s, b));
                sts(s, o, v);
            }),
            Micro::Dcm(q, o) => lanes!((q, 0, 0, o), |q, _b, _c, o| {
                let m = kernels::dcm(&lds::<4, _>(s, q));
                sts(s, o, m);
            }),
            Micro::Copy(n, a, o) => lanes!((a, 0, 0, o), |a, _b, _c, o| {
                match n {
                    1 => s.st(o, s.ld(a)),
                    2 => {
                        let x = lds::<2, _>(s, a);
                        sts(s, o, x);
                    }
                    3 => {
                        let x = lds::<3, _>(s, a);
                        sts(s, o, x);
                    }
                    _ => {
                        let x = lds::<4, _>(s, a);
                        sts(s, o, x);
                    }
                }
            }),
            Micro::Qmul(a, b, o) => lanes!((a, b, 0, o), |a, b, _c, o| {
                let q = kernels::qmul(&lds::<4, _>(s, a), &lds::<4, _>(s, b));
                sts(s, o, q);
            }),
            Micro::MatVec(r, k, m, v, o) => lanes!((m, v, 0, o), |m, v, _c, o| {
                // Row by row as `kernels::mat_vec` (each row a `kernels::dot`); the output
                // overlaps no input (checked), so each element is written as it is made.
                mat_vec_at(s, r as usize, k as usize, [m, v, o], None);
            }),
            Micro::Dot(n, a, b, o) => lanes!((a, b, 0, o), |a, b, _c, o| {
                let n = n as usize;
                s.st(o, dot_at(s, a, b, n));
            }),
            Micro::Powers(n, a, outs) => lanes!((a, 0, 0, 0), |a, _b, _c, _o| {
                let x = s.ld(a);
                let x2 = x * x;
                s.st(outs[0] as usize, x2);
                s.st(outs[1] as usize, x * x2);
                if n >= 3 {
                    s.st(outs[2] as usize, x2 * x2);
                }
                if n >= 4 {
                    s.st(outs[3] as usize, x * (x2 * x2));
                }
            }),
            Micro::Interp(n, [xs, ys, x, hint], o) => lanes!((xs, ys, x, o), |xs, ys, x, o| {
                let hint = hint as usize;
                let mut last = s.ld(hint) as usize;
                let y = kernels::interp_by(
                    n as usize,
                    |i| s.ld(xs + i),
                    |i| s.ld(ys + i),
                    s.ld(x),
                    &mut last,
                );
                s.st(hint, last as f64);
                s.st(o, y);
            }),
            Micro::DotMatVec(r, k, [w, m, v, t], o) => lanes!((w, m, v, o), |w, m, v, o| {
                let t = t as usize;
                let sum = mat_vec_at(s, r as usize, k as usize, [m, v, t], Some(w));
                s.st(o, sum);
            }),
        }
        Ok(())
    }

    /// The operand starts in the positions `run_lanes` moves them by, with their lengths
    /// (0: no operand there); position 3 is the output.
    fn operands(&self) -> ([u32; 4], [u32; 4]) {
        match *self {
            Micro::Add(a, b, o)
            | Micro::Sub(a, b, o)
            | Micro::Mul(a, b, o)
            | Micro::Div(a, b, o) => ([a, b, 0, o], [1, 1, 0, 1]),
            Micro::DivK(a, _, o) | Micro::PowInt(_, a, o) | Micro::Neg(a, o) => {
                ([a, 0, 0, o], [1, 0, 0, 1])
            }
            Micro::Arith2(_, _, _, [a, b, c], o) => ([a, b, c, o], [1, 1, 1, 1]),
            Micro::Norm3(a, o) => ([a, 0, 0, o], [3, 0, 0, 1]),
            Micro::Dot3(a, b, o) => ([a, b, 0, o], [3, 3, 0, 1]),
            Micro::Scale(n, k, x, o) => ([k, x, 0, o], [1, n as u32, 0, n as u32]),
            Micro::AddSub3(_, a, b, o) | Micro::Cross(a, b, o) => ([a, b, 0, o], [3, 3, 0, 3]),
            Micro::Axpy3(_, _, _, [a, b, c], o) => ([a, b, c, o], [1, 3, 3, 3]),
            Micro::Div3(x, k, o) => ([x, k, 0, o], [3, 1, 0, 3]),
            Micro::MatVec3(_, m, v, o) => ([m, v, 0, o], [9, 3, 0, 3]),
            Micro::Dcm(q, o) => ([q, 0, 0, o], [4, 0, 0, 9]),
            Micro::Copy(n, a, o) => ([a, 0, 0, o], [n as u32, 0, 0, n as u32]),
            Micro::Qmul(a, b, o) => ([a, b, 0, o], [4, 4, 0, 4]),
            Micro::MatVec(r, k, m, v, o) => {
                let (r, k) = (u32::from(r), u32::from(k));
                ([m, v, 0, o], [r * k, k, 0, r])
            }
            Micro::Dot(n, a, b, o) => ([a, b, 0, o], [n, n, 0, 1]),
            // Fused ops are made after batching and are never batched (`repeats`), so
            // these leave out the outputs that do not fit the four positions.
            Micro::Powers(_, a, outs) => ([a, 0, 0, outs[0]], [1, 0, 0, 1]),
            Micro::Interp(n, [xs, ys, x, _], o) => ([xs, ys, x, o], [n, n, 1, 1]),
            Micro::DotMatVec(r, k, [w, m, v, _], o) => {
                let (r, k) = (u32::from(r), u32::from(k));
                ([w, m, v, o], [r, r * k, k, 1])
            }
        }
    }

    /// Whether the micro-op is left out of batches: those [`super::fuse`] made (it runs
    /// after batching) and those that write more than their output (a lookup's hint).
    pub(super) fn unbatchable(&self) -> bool {
        matches!(
            self,
            Micro::Powers(..) | Micro::DotMatVec(..) | Micro::Interp(..)
        )
    }

    /// The same micro-op on operands at other starts (in the positions of `operands`).
    fn with_operands(&self, [a, b, c, o]: [u32; 4]) -> Micro {
        match *self {
            Micro::Add(..) => Micro::Add(a, b, o),
            Micro::Sub(..) => Micro::Sub(a, b, o),
            Micro::Mul(..) => Micro::Mul(a, b, o),
            Micro::Div(..) => Micro::Div(a, b, o),
            Micro::DivK(_, k, _) => Micro::DivK(a, k, o),
            Micro::PowInt(n, ..) => Micro::PowInt(n, a, o),
            Micro::Neg(..) => Micro::Neg(a, o),
            Micro::Arith2(f, g, left, ..) => Micro::Arith2(f, g, left, [a, b, c], o),
            Micro::Norm3(..) => Micro::Norm3(a, o),
            Micro::Dot3(..) => Micro::Dot3(a, b, o),
            Micro::Scale(n, ..) => Micro::Scale(n, a, b, o),
            Micro::AddSub3(sub, ..) => Micro::AddSub3(sub, a, b, o),
            Micro::Cross(..) => Micro::Cross(a, b, o),
            Micro::Axpy3(sub, div, left, ..) => Micro::Axpy3(sub, div, left, [a, b, c], o),
            Micro::Div3(..) => Micro::Div3(a, b, o),
            Micro::MatVec3(t, ..) => Micro::MatVec3(t, a, b, o),
            Micro::Dcm(..) => Micro::Dcm(a, o),
            Micro::Copy(n, ..) => Micro::Copy(n, a, o),
            Micro::Qmul(..) => Micro::Qmul(a, b, o),
            Micro::MatVec(r, k, ..) => Micro::MatVec(r, k, a, b, o),
            Micro::Dot(n, ..) => Micro::Dot(n, a, b, o),
            Micro::Powers(n, _, outs) => Micro::Powers(n, a, outs),
            Micro::DotMatVec(r, k, [_, _, _, t], _) => Micro::DotMatVec(r, k, [a, b, c, t], o),
            Micro::Interp(n, [_, _, _, hint], _) => Micro::Interp(n, [a, b, c, hint], o),
        }
    }
}

/// A piece of a tape: one micro-op, or the same `body` for `count` instances laid out at
/// constant strides (an array of instances), run op by op across the instances.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Piece {
    /// A micro-op, with the index in the tape of the first micro-op it stands for (a fused
    /// op stands for several, see [`super::fuse`]).
    One(Micro, u32),
    Batch {
        body: Box<[(Micro, [usize; 4])]>,
        count: usize,
        /// Index in the tape of the first micro-op of the batch.
        first: usize,
    },
}

/// One closure that runs `micros` in order; a fault stops it with the index of the
/// micro-op that faulted ([`Stop::TapeFault`]). Runs of `count` copies of one sequence of
/// micro-ops on operands at constant strides (the instances of an array) become batches:
/// each op runs for every instance before the next op, which gives the same bits (each
/// instance reads only its own values and what precedes the run; checked) for one dispatch
/// per op and batch. A fault in a batch re-runs the batch in the original order, so that
/// the fault reported is the first one in that order.
pub(super) fn tape(micros: Vec<Micro>) -> (Closure, usize) {
    let pieces: Box<[Piece]> = super::fuse::fuse(batches(&micros)).into();
    let dispatches = pieces
        .iter()
        .map(|piece| match piece {
            Piece::One(..) => 1,
            Piece::Batch { body, .. } => body.len(),
        })
        .sum();
    let micros: Box<[Micro]> = micros.into();
    if pieces.iter().all(|piece| matches!(piece, Piece::One(..))) {
        let (straight, first): (Vec<Micro>, Vec<u32>) = pieces
            .iter()
            .filter_map(|piece| match piece {
                Piece::One(micro, first) => Some((*micro, *first)),
                Piece::Batch { .. } => None,
            })
            .unzip();
        let (straight, first): (Box<[Micro]>, Box<[u32]>) = (straight.into(), first.into());
        let closure: Closure = Box::new(move |s| {
            let done = match <&mut [f64; WIDE]>::try_from(&mut *s) {
                Ok(wide) => run_straight(&straight, wide),
                Err(_) => run_straight(&straight, s),
            };
            done.map_err(|(code, index)| {
                let index = first.get(index).map_or(index, |f| *f as usize);
                tape_fault(s, code, index)
            })
        });
        return (closure, dispatches);
    }
    let closure: Closure = Box::new(move |s| {
        let done = match <&mut [f64; WIDE]>::try_from(&mut *s) {
            Ok(wide) => run_pieces(&pieces, &micros, wide),
            Err(_) => run_pieces(&pieces, &micros, s),
        };
        done.map_err(|(code, index)| tape_fault(s, code, index))
    });
    (closure, dispatches)
}

/// Run `micros` in order; a fault stops at the micro-op of that index.
#[inline(always)]
fn run_straight<M: Mem + ?Sized>(micros: &[Micro], s: &mut M) -> Result<(), (FaultCode, usize)> {
    for (index, micro) in micros.iter().enumerate() {
        micro.run(s).map_err(|code| (code, index))?;
    }
    Ok(())
}

/// Run the pieces of a tape (`micros`, the same ops in their original order, for a fault).
#[inline(always)]
fn run_pieces<M: Mem + ?Sized>(
    pieces: &[Piece],
    micros: &[Micro],
    s: &mut M,
) -> Result<(), (FaultCode, usize)> {
    for piece in pieces {
        match piece {
            Piece::One(micro, first) => {
                micro.run(s).map_err(|code| (code, *first as usize))?;
            }
            Piece::Batch { body, count, first } => {
                for (micro, stride) in body.iter() {
                    if micro.run_lanes(s, *count, *stride).is_err() {
                        return Err(replay(
                            s,
                            &micros[*first..*first + body.len() * count],
                            *first,
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

/// Re-run `micros` (a batch, in the original order) to find the first fault.
#[cold]
#[inline(never)]
fn replay<M: Mem + ?Sized>(s: &mut M, micros: &[Micro], first: usize) -> (FaultCode, usize) {
    for (index, micro) in micros.iter().enumerate() {
        if let Err(code) = micro.run(s) {
            return (code, first + index);
        }
    }
    (FaultCode::new(FaultKind::DivisionByZero, f64::NAN), first)
}

/// Cut a tape into single micro-ops and batches (see [`tape`]).
fn batches(micros: &[Micro]) -> Vec<Piece> {
    const MAX_PERIOD: usize = 64;
    let mut pieces = Vec::new();
    let mut p = 0;
    while p < micros.len() {
        // Candidates by coverage, largest first (the shorter period on a tie); short runs
        // do not pay for the lane loop.
        let mut candidates: Vec<(usize, usize)> = (1..=MAX_PERIOD.min((micros.len() - p) / 2))
            .map(|period| (period, repeats(&micros[p..], period)))
            .filter(|(_, count)| *count >= 4)
            .collect();
        candidates.sort_by_key(|(period, count)| (std::cmp::Reverse(period * count), *period));
        let best = candidates
            .into_iter()
            .find(|(period, count)| independent(&micros[p..p + period * count], *period, *count));
        match best {
            Some((period, count)) => {
                let body = (0..period)
                    .map(|k| {
                        let (first, _) = micros[p + k].operands();
                        let (next, _) = micros[p + period + k].operands();
                        let stride = std::array::from_fn(|j| {
                            (next[j] as usize).wrapping_sub(first[j] as usize)
                        });
                        (micros[p + k], stride)
                    })
                    .collect();
                pieces.push(Piece::Batch {
                    body,
                    count,
                    first: p,
                });
                p += period * count;
            }
            None => {
                pieces.push(Piece::One(micros[p], p as u32));
                p += 1;
            }
        }
    }
    pieces
}

/// How many times the first `period` micro-ops repeat from the start of `micros`, each time
/// the same ops on operands moved by the same strides.
fn repeats(micros: &[Micro], period: usize) -> usize {
    let shape = |m: &Micro| m.with_operands([0; 4]);
    // Cheap refusals first (this runs for every position and period when a tape is made):
    // a batch needs four instances, and the next instance starts with the same op.
    if micros.len() < 4 * period
        || shape(&micros[period]) != shape(&micros[0])
        || micros[..period].iter().any(Micro::unbatchable)
    {
        return 1;
    }
    let stride = |k: usize| -> [i64; 4] {
        let (a, _) = micros[k].operands();
        let (b, _) = micros[period + k].operands();
        std::array::from_fn(|j| i64::from(b[j]) - i64::from(a[j]))
    };
    let strides: Vec<[i64; 4]> = (0..period).map(stride).collect();
    let mut count = 1;
    'instances: while (count + 1) * period <= micros.len() {
        for k in 0..period {
            let (base, _) = micros[k].operands();
            let here = &micros[count * period + k];
            if shape(here) != shape(&micros[k]) {
                break 'instances;
            }
            let (ops, _) = here.operands();
            let moved = (0..4)
                .all(|j| i64::from(ops[j]) == i64::from(base[j]) + count as i64 * strides[k][j]);
            if !moved {
                break 'instances;
            }
        }
        count += 1;
    }
    count
}

/// True when no instance of a run reads or writes what another instance writes.
fn independent(micros: &[Micro], period: usize, count: usize) -> bool {
    // Slot numbers are not input an attacker picks: the fast fixed hash will do.
    let mut writer: std::collections::HashMap<u32, usize, foldhash::fast::FixedState> =
        std::collections::HashMap::default();
    for instance in 0..count {
        for micro in &micros[instance * period..(instance + 1) * period] {
            let (ops, lens) = micro.operands();
            for slot in ops[3]..ops[3] + lens[3] {
                if writer.insert(slot, instance).is_some_and(|w| w != instance) {
                    return false;
                }
            }
        }
    }
    for instance in 0..count {
        for micro in &micros[instance * period..(instance + 1) * period] {
            let (ops, lens) = micro.operands();
            for j in 0..3 {
                for slot in ops[j]..ops[j] + lens[j] {
                    if writer.get(&slot).is_some_and(|w| *w != instance) {
                        return false;
                    }
                }
            }
        }
    }
    true
}

#[cold]
#[inline(never)]
fn tape_fault(s: &mut [f64], code: FaultCode, index: usize) -> Stop {
    if let Some(last) = s.last_mut() {
        *last = code.value;
    }
    Stop::TapeFault(code.kind, index as u32)
}
