//! Tapes: runs of common ops in one closure. A [`Micro`] is one op of a tape, with the same
//! arithmetic on the same slots as the closure `closures::build` makes for it; [`make`] cuts
//! a run of them into single ops and batches (the instances of an array, run op by op
//! across the instances), fuses neighbours where that saves dispatches ([`fuse`]), and
//! makes one closure of the result.
//!
//! In: micro-ops over slot indices the compiler has checked. Out: a [`Closure`] and its
//! dispatch count. It must give the bits of the closures it replaces, in their order, and
//! report a fault at the micro-op that faulted.

mod fuse;
pub(super) mod slots;

use super::kernels::{self, FaultCode, FaultKind};
use super::ops::{BinFn, Closure, Kind, MapFn, Stop};
use slots::{Mem, WIDE, dot_at, lds, mat_vec_at, sts};

/// One op of a tape: the same arithmetic as the closure `closures::build` makes for it, on the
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
    /// Made by [`fuse`], never by [`Micro::of`]: `x^2, …, x^(n+1)` of one `x`
    /// (n from 2 to 4) into the outputs in order, with the formulas of `PowInt` (so the
    /// same bits), the square computed once.
    Powers(u8, u32, [u32; 4]),
    /// Made by [`fuse`]: `MatVec(r, k)(m, v) -> t` then `Dot(r)(w, t) -> o`, the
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
    /// `closures::build`; `constant` gives the value of a constant scalar argument).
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
    /// for all of them: this is what makes a tape's batches cheap.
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

    /// Whether the micro-op is left out of batches: those [`fuse`] made (it runs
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
    /// op stands for several, see [`fuse`]).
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
pub(super) fn make(micros: Vec<Micro>) -> (Closure, usize) {
    let pieces: Box<[Piece]> = fuse::fuse(batches(&micros)).into();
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

/// Cut a tape into single micro-ops and batches (see [`make`]).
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
