//! Fusion of neighbouring micro-ops of a tape into one, where that saves dispatches and
//! slot traffic and gives the same bits.
//!
//! In: the pieces of a tape (`batches`). Out: the same pieces, with runs of
//! single micro-ops rewritten: the powers `x^2 … x^5` of one `x` become one
//! [`Micro::Powers`] (the square computed once: the same products as `PowInt`'s); a
//! matrix-vector product read by the dot product that follows becomes one
//! [`Micro::DotMatVec`] (the product kept in registers, and still written); copies of
//! adjacent ranges to adjacent ranges become one copy. Each piece keeps the index of the
//! first micro-op it stands for, so a fault is reported at that op: the fused ops cannot
//! fault, and the ops after them keep their own indices. Batches are left alone (their
//! bodies are what makes them cheap already), and a fused op is never batched.
//!
//! It must not reorder anything or change an arithmetic operation: the oracle
//! (`tree.rs`) computes the unfused form, and the two must agree bit for bit.

use super::{Micro, Piece};

/// Fuse the runs of single micro-ops among `pieces` (see the module docs).
pub(super) fn fuse(pieces: Vec<Piece>) -> Vec<Piece> {
    let mut out = Vec::with_capacity(pieces.len());
    let mut run: Vec<(Micro, u32)> = Vec::new();
    for piece in pieces {
        match piece {
            Piece::One(micro, first) => run.push((micro, first)),
            batch @ Piece::Batch { .. } => {
                out.extend(fuse_run(&run).into_iter().map(|(m, f)| Piece::One(m, f)));
                run.clear();
                out.push(batch);
            }
        }
    }
    out.extend(fuse_run(&run).into_iter().map(|(m, f)| Piece::One(m, f)));
    out
}

/// One pass over a run of micro-ops, each with its first index, trying the patterns at
/// each position.
fn fuse_run(run: &[(Micro, u32)]) -> Vec<(Micro, u32)> {
    let mut out: Vec<(Micro, u32)> = Vec::with_capacity(run.len());
    let mut p = 0;
    while p < run.len() {
        let (micro, first) = run[p];
        if let Some((powers, used)) = powers(&run[p..]) {
            out.push((powers, first));
            p += used;
            continue;
        }
        if let Some(next) = run.get(p + 1).map(|(m, _)| *m)
            && let Some(fused) = dot_mat_vec(micro, next)
        {
            out.push((fused, first));
            p += 2;
            continue;
        }
        // A copy that continues the previous one (both already in `out`).
        if let Some((last, _)) = out.last_mut()
            && let Some(merged) = merged_copy(*last, micro)
        {
            *last = merged;
            p += 1;
            continue;
        }
        out.push((micro, first));
        p += 1;
    }
    out
}

/// `PowInt(2)(x)`, `PowInt(3)(x)`, … in a row: the fused op and how many it replaces.
fn powers(run: &[(Micro, u32)]) -> Option<(Micro, usize)> {
    let Micro::PowInt(2, x, o2) = run.first()?.0 else {
        return None;
    };
    let mut outs = [o2, 0, 0, 0];
    let mut count = 1;
    for (micro, _) in run.iter().skip(1).take(3) {
        match *micro {
            Micro::PowInt(n, a, o) if a == x && n == count as i32 + 2 => {
                outs[count] = o;
                count += 1;
            }
            _ => break,
        }
    }
    // Each output differs from x (the compiler checks an op's output against its input),
    // and x is read once, before any is written.
    (count >= 2).then_some((Micro::Powers(count as u8, x, outs), count))
}

/// `MatVec(r, k)(m, v) -> t` then `Dot(r)` of `t` with a vector `w` apart from `t`.
fn dot_mat_vec(first: Micro, second: Micro) -> Option<Micro> {
    let Micro::MatVec(r, k, m, v, t) = first else {
        return None;
    };
    // `Dot3`'s sum, (a0 b0 + a1 b1) + a2 b2, is the running sum the fused op makes.
    let (n, a, b, o) = match second {
        Micro::Dot(n, a, b, o) => (n, a, b, o),
        Micro::Dot3(a, b, o) => (3, a, b, o),
        _ => return None,
    };
    if n != u32::from(r) {
        return None;
    }
    // `kernels::dot(a, b)` multiplies a's elements by b's: w is the other operand. The
    // fused op reads w while it writes t, so they must not overlap.
    let w = if b == t {
        a
    } else if a == t {
        b
    } else {
        return None;
    };
    let apart = w.checked_add(n)? <= t || t.checked_add(n)? <= w;
    apart.then_some(Micro::DotMatVec(r, k, [w, m, v, t], o))
}

/// `Copy(n1)(a) -> o` then `Copy(n2)(a + n1) -> o + n1`, as one copy of at most four,
/// when what is read does not overlap what is written.
fn merged_copy(first: Micro, second: Micro) -> Option<Micro> {
    let (Micro::Copy(n1, a1, o1), Micro::Copy(n2, a2, o2)) = (first, second) else {
        return None;
    };
    let n = n1.checked_add(n2).filter(|n| *n <= 4)?;
    let (n1, len) = (u32::from(n1), u32::from(n));
    if a2 != a1.checked_add(n1)? || o2 != o1.checked_add(n1)? {
        return None;
    }
    let apart = a1.checked_add(len)? <= o1 || o1.checked_add(len)? <= a1;
    apart.then_some(Micro::Copy(n, a1, o1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ones(micros: &[Micro]) -> Vec<Piece> {
        micros
            .iter()
            .enumerate()
            .map(|(i, m)| Piece::One(*m, i as u32))
            .collect()
    }

    #[test]
    fn powers_of_one_base_become_one_op_with_the_first_index() {
        let fused = fuse(ones(&[
            Micro::Neg(0, 1),
            Micro::PowInt(2, 1, 10),
            Micro::PowInt(3, 1, 11),
            Micro::PowInt(4, 1, 12),
            Micro::PowInt(5, 1, 13),
            Micro::PowInt(2, 2, 14),
        ]));
        assert_eq!(
            fused,
            vec![
                Piece::One(Micro::Neg(0, 1), 0),
                Piece::One(Micro::Powers(4, 1, [10, 11, 12, 13]), 1),
                Piece::One(Micro::PowInt(2, 2, 14), 5),
            ]
        );
    }

    #[test]
    fn a_dot_of_a_product_fuses_only_when_it_reads_the_product_and_not_over_it() {
        let product = Micro::MatVec(2, 3, 0, 6, 20);
        assert_eq!(
            fuse(ones(&[product, Micro::Dot(2, 30, 20, 40)])),
            vec![Piece::One(Micro::DotMatVec(2, 3, [30, 0, 6, 20], 40), 0)]
        );
        // w overlapping t, or a dot of something else, stays as it is.
        for dot in [Micro::Dot(2, 21, 20, 40), Micro::Dot(2, 30, 31, 40)] {
            assert_eq!(fuse(ones(&[product, dot])).len(), 2);
        }
    }

    #[test]
    fn adjacent_copies_merge_up_to_four_and_never_over_themselves() {
        let fused = fuse(ones(&[
            Micro::Copy(1, 10, 20),
            Micro::Copy(1, 11, 21),
            Micro::Copy(1, 12, 22),
            Micro::Copy(3, 13, 23),
        ]));
        assert_eq!(
            fused,
            vec![
                Piece::One(Micro::Copy(3, 10, 20), 0),
                Piece::One(Micro::Copy(3, 13, 23), 3),
            ]
        );
        // Source and destination overlapping once merged: kept apart.
        assert_eq!(
            fuse(ones(&[Micro::Copy(1, 10, 11), Micro::Copy(1, 11, 12)])).len(),
            2
        );
    }
}
