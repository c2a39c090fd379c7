//! Slot access, in one place: how a compiled closure or a tape micro-op reads its operands
//! from the slot vector and writes its result. Closures go through slices (`get`, `put`,
//! and the split around an output, `split_out` with `In` and `view`); tapes through
//! [`Mem`], which on a vector of exactly [`WIDE`] slots masks the index instead of checking
//! it, and the loaded kernels built on it (`dot_at`, `mat_vec_at`).
//!
//! In: a slot vector and slot indices the compiler has checked. Out: values and writes at
//! those indices, nothing else; the arithmetic is that of `kernels`, in the same order, so
//! that every path gives the same bits.

#[inline(always)]
pub(in crate::eval) fn get<const N: usize>(s: &[f64], at: usize) -> [f64; N] {
    let mut a = [0.0; N];
    a.copy_from_slice(&s[at..at + N]);
    a
}

#[inline(always)]
pub(in crate::eval) fn put<const N: usize>(s: &mut [f64], at: usize, v: [f64; N]) {
    s[at..at + N].copy_from_slice(&v);
}

/// The slot count of a wide slot vector (see [`Mem`]): a power of two.
pub(in crate::eval) const WIDE: usize = 1 << 16;

/// Slot memory as the micro-ops of a [`tape`] read and write it, one value at a time (so a
/// value is read at the width it was written: no store-forwarding stalls, docs/design.md §6).
///
/// A slice checks every index. A vector of exactly [`WIDE`] slots (what the compiler
/// allocates for every model that fits) masks the index instead, which the optimizer
/// proves in bounds: no check and no branch, in safe code. The mask changes nothing for a
/// valid index, and every index of a tape is valid (checked when the model is compiled),
/// so both give the same bits.
pub(in crate::eval) trait Mem {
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
pub(in crate::eval) fn lds<const N: usize, M: Mem + ?Sized>(s: &M, at: usize) -> [f64; N] {
    std::array::from_fn(|k| s.ld(at + k))
}

/// Write `N` slots from `at`.
#[inline(always)]
pub(in crate::eval) fn sts<const N: usize, M: Mem + ?Sized>(s: &mut M, at: usize, v: [f64; N]) {
    for (k, x) in v.into_iter().enumerate() {
        s.st(at + k, x);
    }
}

/// The dot product of the `n` slots from `a` and from `b`, summed in the order of
/// [`kernels::dot`] (same bits).
#[inline(always)]
pub(in crate::eval) fn dot_at<M: Mem + ?Sized>(s: &M, a: usize, b: usize, n: usize) -> f64 {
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
pub(in crate::eval) fn mat_vec_at<M: Mem + ?Sized>(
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

/// An input of a general op, relative to the split around the output.
#[derive(Clone, Copy)]
pub(in crate::eval) struct In {
    after: bool,
    start: usize,
    len: usize,
}

pub(in crate::eval) fn input(arg: usize, len: usize, out: usize, out_len: usize) -> In {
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
pub(in crate::eval) fn view<'a>(before: &'a [f64], after: &'a [f64], i: In) -> &'a [f64] {
    if i.after {
        &after[i.start..i.start + i.len]
    } else {
        &before[i.start..i.start + i.len]
    }
}

#[inline(always)]
pub(in crate::eval) fn split_out(
    s: &mut [f64],
    out: usize,
    len: usize,
) -> (&[f64], &mut [f64], &[f64]) {
    let (before, rest) = s.split_at_mut(out);
    let (o, after) = rest.split_at_mut(len);
    (before, o, after)
}
