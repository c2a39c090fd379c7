//! The math of the native primitives: the Rust implementations behind `native block`s of
//! the standard library, shared by the closure compiler and the tree-walking oracle (so the
//! two agree bit for bit).
//!
//! In: a [`NativeFn`] (which primitive, with its sizes), its arguments as slices in the
//! order the primitive documents, and a scratch buffer of [`scratch_len`] values. Out: the
//! output values. No allocation, no IO, no names or units.

use crate::elab::flat::NativeFn;

/// Index of degree `n`, order `m` in a triangular coefficient table (`n(n+1)/2 + m`).
#[inline]
pub fn tri(n: usize, m: usize) -> usize {
    n * (n + 1) / 2 + m
}

/// Length of each argument of a primitive.
pub fn arg_lens(f: NativeFn) -> Vec<usize> {
    match f {
        NativeFn::GravityHarmonics { coefficients, .. } => {
            vec![3, 1, 1, coefficients as usize, coefficients as usize]
        }
    }
}

/// Length of the output.
pub fn out_len(f: NativeFn) -> usize {
    match f {
        NativeFn::GravityHarmonics { .. } => 3,
    }
}

/// Working values the primitive needs.
pub fn scratch_len(f: NativeFn) -> usize {
    match f {
        NativeFn::GravityHarmonics { degree, .. } => 2 * tri(degree as usize + 2, 0),
    }
}

/// Constant tables of a primitive, computed once when the model is built (the compiled
/// evaluator keeps them; the oracle recomputes them, with the same bits).
pub fn tables(f: NativeFn) -> Vec<f64> {
    match f {
        NativeFn::GravityHarmonics { degree, .. } => {
            // The recursion's factors (2n-1)/(n-m) and (n+m-1)/(n-m), so that no division
            // is left in the loop.
            let top = degree as usize + 1;
            let size = tri(top + 1, 0);
            let mut t = vec![0.0; 2 * size];
            for n in 0..=top {
                for m in 0..n {
                    t[tri(n, m)] = (2 * n - 1) as f64 / (n - m) as f64;
                    t[size + tri(n, m)] = (n + m - 1) as f64 / (n - m) as f64;
                }
            }
            t
        }
    }
}

/// Run a primitive: `args` as [`arg_lens`] says, `out` of [`out_len`], `scratch` of at
/// least [`scratch_len`], `tables` from [`tables`].
pub fn eval(f: NativeFn, args: &[&[f64]], out: &mut [f64], scratch: &mut [f64], tables: &[f64]) {
    match f {
        NativeFn::GravityHarmonics { degree, order, .. } => {
            let r = [args[0][0], args[0][1], args[0][2]];
            let g = gravity_harmonics(
                r,
                [args[1][0], args[2][0]],
                [degree as usize, order as usize],
                [args[3], args[4]],
                scratch,
                tables,
            );
            out[..3].copy_from_slice(&g);
        }
    }
}

/// Gravitation of a spherical-harmonic field `U = GM/r Σ (R/r)^n P_nm(sin φ)(C_nm cos mλ +
/// S_nm sin mλ)`, `a = +∇U`, from **unnormalized** coefficients `c`, `s` (triangular,
/// [`tri`]) up to `degree` and `order`, in the Earth-fixed frame of the coefficients.
///
/// Cunningham's recursion of the solid harmonics `V_nm + i W_nm = (R/r)^(n+1) P_nm
/// (cos mλ + i sin mλ)` in Cartesian coordinates (Montenbruck & Gill, *Satellite Orbits*,
/// 2000, §3.2.4): no angle, no division by cos φ, so it is finite and smooth at the poles.
/// The accelerations follow from `V, W` of degree n + 1 (M&G eq. 3.33).
/// `[gm, re]`, `[degree, order]`, `[c, s]`; `tables` from [`tables`] for this degree.
pub fn gravity_harmonics(
    r: [f64; 3],
    [gm, re]: [f64; 2],
    [degree, order]: [usize; 2],
    [c, s]: [&[f64]; 2],
    scratch: &mut [f64],
    tables: &[f64],
) -> [f64; 3] {
    let top = degree + 1;
    let size = tri(top + 1, 0);
    let (v, rest) = scratch.split_at_mut(size);
    let w = &mut rest[..size];
    let (fa, fb) = tables.split_at(size);
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let rho = re * re / r2;
    let (x0, y0, z0) = (re * r[0] / r2, re * r[1] / r2, re * r[2] / r2);
    // Zonal column and sectorals first, then each column m by the two-term recursion.
    v[tri(0, 0)] = re / r2.sqrt();
    w[tri(0, 0)] = 0.0;
    let mmax = (order + 1).min(top);
    for m in 0..=mmax {
        if m > 0 {
            let (vp, wp) = (v[tri(m - 1, m - 1)], w[tri(m - 1, m - 1)]);
            let k = (2 * m - 1) as f64;
            v[tri(m, m)] = k * (x0 * vp - y0 * wp);
            w[tri(m, m)] = k * (x0 * wp + y0 * vp);
        }
        if m < top {
            let k = (2 * m + 1) as f64;
            v[tri(m + 1, m)] = k * z0 * v[tri(m, m)];
            w[tri(m + 1, m)] = k * z0 * w[tri(m, m)];
        }
        for n in m + 2..=top {
            let (a, b) = (fa[tri(n, m)], fb[tri(n, m)]);
            v[tri(n, m)] = a * z0 * v[tri(n - 1, m)] - b * rho * v[tri(n - 2, m)];
            w[tri(n, m)] = a * z0 * w[tri(n - 1, m)] - b * rho * w[tri(n - 2, m)];
        }
    }
    // Sum from the highest degree down (small terms first).
    let (mut ax, mut ay, mut az) = (0.0, 0.0, 0.0);
    for n in (0..=degree).rev() {
        for m in (0..=order.min(n)).rev() {
            let (cnm, snm) = (c[tri(n, m)], s[tri(n, m)]);
            if m == 0 {
                ax -= cnm * v[tri(n + 1, 1)];
                ay -= cnm * w[tri(n + 1, 1)];
                az -= (n + 1) as f64 * cnm * v[tri(n + 1, 0)];
            } else {
                let f = ((n - m + 1) * (n - m + 2)) as f64;
                let (vu, wu) = (v[tri(n + 1, m + 1)], w[tri(n + 1, m + 1)]);
                let (vd, wd) = (v[tri(n + 1, m - 1)], w[tri(n + 1, m - 1)]);
                ax += 0.5 * ((-cnm * vu - snm * wu) + f * (cnm * vd + snm * wd));
                ay += 0.5 * ((-cnm * wu + snm * vu) + f * (-cnm * wd + snm * vd));
                az += (n - m + 1) as f64 * (-cnm * v[tri(n + 1, m)] - snm * w[tri(n + 1, m)]);
            }
        }
    }
    let k = gm / (re * re);
    [k * ax, k * ay, k * az]
}
