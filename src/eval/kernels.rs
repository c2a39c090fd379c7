//! The math both evaluators share: domain-checked scalar functions, vector, matrix and
//! quaternion algebra on plain slices and fixed-size arrays, and table lookup. In that
//! order: scalars, vectors, matrices (row-major), quaternions (`[x, y, z, w]`, scalar
//! last, passive inertial → body, docs/design.md §7), tables.
//!
//! Every kernel is written so that its fixed-size form (`dot3`, `inv3`, …) gives exactly
//! the bits of its general form on the same size: the general forms call the fixed-size
//! ones for size 3, and sums always start from the first product (never from `0.0`, which
//! would turn a `-0.0` into `+0.0`). The tree-walking oracle and the closure compiler then
//! agree bit for bit.
//!
//! Domain rules (a fault is a [`FaultCode`]): a NaN argument never faults here, it
//! propagates (the evaluators catch it as a non-finite derivative). Tests are exact, with
//! no slack: `sqrt(-1e-300)` faults, `asin(1.0 + 1e-16)` (which is `1.0`) does not.

/// What went wrong in a kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FaultKind {
    /// `sqrt` (or `cbrt`-free even root) of a negative number.
    SqrtOfNegative,
    /// `log` or `log10` of zero or a negative number.
    LogOfNonPositive,
    /// `asin` of a number outside [-1, 1].
    AsinOutOfRange,
    /// `acos` of a number outside [-1, 1].
    AcosOutOfRange,
    /// Division (`/`, `rem`, `mod`) by exactly zero.
    DivisionByZero,
    /// `0 ^ e` with `e < 0`.
    ZeroToNegativePower,
    /// `b ^ e` with `b < 0` and a finite, non-integer `e`.
    NegativeToFractionalPower,
    /// `inv` of a matrix that is singular to working precision (see [`is_singular`]).
    SingularMatrix,
}

/// A fault and the value that caused it (the argument, or the determinant).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultCode {
    /// What went wrong.
    pub kind: FaultKind,
    /// The offending value.
    pub value: f64,
}

impl FaultCode {
    /// A fault of `kind` caused by `value`.
    pub fn new(kind: FaultKind, value: f64) -> FaultCode {
        FaultCode { kind, value }
    }

    /// The message shown to the user.
    pub fn message(&self) -> String {
        let value = self.value;
        match self.kind {
            FaultKind::SqrtOfNegative => format!("square root of a negative number ({value:e})"),
            FaultKind::LogOfNonPositive => {
                format!("logarithm of a number that is not positive ({value:e})")
            }
            FaultKind::AsinOutOfRange => format!("asin of {value:e}, outside [-1, 1]"),
            FaultKind::AcosOutOfRange => format!("acos of {value:e}, outside [-1, 1]"),
            FaultKind::DivisionByZero => format!("division by zero ({value:e} / 0)"),
            FaultKind::ZeroToNegativePower => {
                format!("zero raised to a negative power ({value:e})")
            }
            FaultKind::NegativeToFractionalPower => {
                format!("negative number ({value:e}) raised to a fractional power")
            }
            FaultKind::SingularMatrix => {
                format!("inverse of a singular matrix (determinant {value:e})")
            }
        }
    }
}

/// A kernel's result.
pub type KernelResult<T> = Result<T, FaultCode>;

/// Square root; faults on a negative argument (`-0.0` is not negative).
#[inline]
pub fn sqrt(x: f64) -> KernelResult<f64> {
    if x < 0.0 {
        Err(FaultCode::new(FaultKind::SqrtOfNegative, x))
    } else {
        Ok(x.sqrt())
    }
}

/// Natural logarithm; faults on `x <= 0`.
#[inline]
pub fn log(x: f64) -> KernelResult<f64> {
    if x <= 0.0 {
        Err(FaultCode::new(FaultKind::LogOfNonPositive, x))
    } else {
        Ok(x.ln())
    }
}

/// Base-10 logarithm; faults on `x <= 0`.
#[inline]
pub fn log10(x: f64) -> KernelResult<f64> {
    if x <= 0.0 {
        Err(FaultCode::new(FaultKind::LogOfNonPositive, x))
    } else {
        Ok(x.log10())
    }
}

/// Arc sine; faults outside [-1, 1] (exact bounds).
#[inline]
pub fn asin(x: f64) -> KernelResult<f64> {
    if x.abs() > 1.0 {
        Err(FaultCode::new(FaultKind::AsinOutOfRange, x))
    } else {
        Ok(x.asin())
    }
}

/// Arc cosine; faults outside [-1, 1] (exact bounds).
#[inline]
pub fn acos(x: f64) -> KernelResult<f64> {
    if x.abs() > 1.0 {
        Err(FaultCode::new(FaultKind::AcosOutOfRange, x))
    } else {
        Ok(x.acos())
    }
}

/// `a / b`; faults when `b` is exactly zero.
#[inline]
pub fn div(a: f64, b: f64) -> KernelResult<f64> {
    if b == 0.0 {
        Err(FaultCode::new(FaultKind::DivisionByZero, a))
    } else {
        Ok(a / b)
    }
}

/// Remainder with the sign of `a` (truncated division); faults when `b` is zero.
#[inline]
pub fn rem(a: f64, b: f64) -> KernelResult<f64> {
    if b == 0.0 {
        Err(FaultCode::new(FaultKind::DivisionByZero, a))
    } else {
        Ok(a % b)
    }
}

/// Remainder with the sign of `b` (floored division); faults when `b` is zero.
#[inline]
pub fn modulo(a: f64, b: f64) -> KernelResult<f64> {
    if b == 0.0 {
        return Err(FaultCode::new(FaultKind::DivisionByZero, a));
    }
    let r = a % b;
    if r != 0.0 && ((r < 0.0) != (b < 0.0)) {
        Ok(r + b)
    } else {
        Ok(r)
    }
}

/// How a power is computed, from the exponent's value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PowPlan {
    /// A whole exponent of modest size: `powi`.
    Int(i32),
    /// The exponent 0.5: `sqrt`.
    Sqrt,
    /// Anything else: `powf`.
    General,
}

/// The plan for an exponent. The compiler applies it once for a constant exponent; [`pow`]
/// applies it per call, so both give the same bits.
#[inline]
pub fn pow_plan(exponent: f64) -> PowPlan {
    if exponent == 0.5 {
        PowPlan::Sqrt
    } else if exponent.fract() == 0.0 && exponent.abs() <= 64.0 {
        PowPlan::Int(exponent as i32)
    } else {
        PowPlan::General
    }
}

/// `base ^ n` for a whole `n`; faults for `0 ^ n` with `n < 0`.
#[inline]
pub fn pow_int(base: f64, n: i32) -> KernelResult<f64> {
    if n < 0 && base == 0.0 {
        Err(FaultCode::new(FaultKind::ZeroToNegativePower, f64::from(n)))
    } else {
        Ok(base.powi(n))
    }
}

/// `base ^ 0.5` as a square root; faults for a negative base.
#[inline]
pub fn pow_half(base: f64) -> KernelResult<f64> {
    if base < 0.0 {
        Err(FaultCode::new(FaultKind::NegativeToFractionalPower, base))
    } else {
        Ok(base.sqrt())
    }
}

/// `base ^ exponent` by `powf`, with the domain checks.
#[inline]
pub fn pow_general(base: f64, exponent: f64) -> KernelResult<f64> {
    if base == 0.0 && exponent < 0.0 {
        Err(FaultCode::new(FaultKind::ZeroToNegativePower, exponent))
    } else if base < 0.0 && exponent.is_finite() && exponent.fract() != 0.0 {
        Err(FaultCode::new(FaultKind::NegativeToFractionalPower, base))
    } else {
        Ok(base.powf(exponent))
    }
}

/// `base ^ exponent`, choosing the method from the exponent's value ([`pow_plan`]).
#[inline]
pub fn pow(base: f64, exponent: f64) -> KernelResult<f64> {
    match pow_plan(exponent) {
        PowPlan::Int(n) => pow_int(base, n),
        PowPlan::Sqrt => pow_half(base),
        PowPlan::General => pow_general(base, exponent),
    }
}

/// -1, 0 or 1 (NaN stays NaN).
#[inline]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x == 0.0 {
        0.0
    } else {
        x
    }
}

/// The smaller of two numbers; a NaN in either gives NaN (a fault must not be hidden).
#[inline]
pub fn min(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else if b < a {
        b
    } else {
        a
    }
}

/// The larger of two numbers; a NaN in either gives NaN.
#[inline]
pub fn max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else if b > a {
        b
    } else {
        a
    }
}

/// `x` limited to `[lo, hi]`: `lo` if `x < lo`, else `hi` if `x > hi`, else `x` (with
/// `lo > hi` the lower bound wins below `lo`; never panics). NaN in `x` stays NaN.
#[inline]
pub fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// Boolean as a number.
#[inline]
pub fn truth(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// Dot product of two 3-vectors: `(a0 b0 + a1 b1) + a2 b2`.
#[inline]
pub fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Dot product of two vectors of one length (sums from the first product on).
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut pairs = a.iter().zip(b);
    let Some((a0, b0)) = pairs.next() else {
        return 0.0;
    };
    let mut sum = a0 * b0;
    for (x, y) in pairs {
        sum += x * y;
    }
    sum
}

/// Euclidean norm of a 3-vector.
#[inline]
pub fn norm3(a: &[f64; 3]) -> f64 {
    dot3(a, a).sqrt()
}

/// Euclidean norm.
#[inline]
pub fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Cross product.
#[inline]
pub fn cross3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Unit vector along a 3-vector; the zero vector gives zero.
#[inline]
pub fn normalize3(a: &[f64; 3]) -> [f64; 3] {
    let n = norm3(a);
    if n == 0.0 {
        [0.0; 3]
    } else {
        [a[0] / n, a[1] / n, a[2] / n]
    }
}

/// Unit vector along `a` into `out`; the zero vector gives zero.
#[inline]
pub fn normalize(a: &[f64], out: &mut [f64]) {
    let n = norm(a);
    for (o, x) in out.iter_mut().zip(a) {
        *o = if n == 0.0 { 0.0 } else { x / n };
    }
}

/// 3×3 matrix times 3-vector.
#[inline]
pub fn mat3_vec3(m: &[f64; 9], v: &[f64; 3]) -> [f64; 3] {
    [
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
        m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
    ]
}

/// Transposed 3×3 matrix times 3-vector: `mᵀ v`.
#[inline]
pub fn mat3t_vec3(m: &[f64; 9], v: &[f64; 3]) -> [f64; 3] {
    [
        m[0] * v[0] + m[3] * v[1] + m[6] * v[2],
        m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
        m[2] * v[0] + m[5] * v[1] + m[8] * v[2],
    ]
}

/// Matrix (`rows` × `v.len()`) times vector into `out` (length `rows`).
#[inline]
pub fn mat_vec(m: &[f64], v: &[f64], out: &mut [f64]) {
    let k = v.len();
    if k == 0 {
        out.fill(0.0);
        return;
    }
    for (o, row) in out.iter_mut().zip(m.chunks_exact(k)) {
        *o = dot(row, v);
    }
}

/// 3×3 matrix product.
#[inline]
pub fn mat3_mat3(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
        }
    }
    out
}

/// Matrix product: `a` is r×k, `b` k×c, `out` r×c.
#[inline]
pub fn mat_mat(a: &[f64], b: &[f64], r: usize, k: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        for j in 0..c {
            let mut sum = if k == 0 { 0.0 } else { a[i * k] * b[j] };
            for l in 1..k {
                sum += a[i * k + l] * b[l * c + j];
            }
            out[i * c + j] = sum;
        }
    }
}

/// Transpose of an r×c matrix into `out` (c×r).
#[inline]
pub fn transpose(m: &[f64], r: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        for j in 0..c {
            out[j * r + i] = m[i * c + j];
        }
    }
}

/// Outer product `a bᵀ` into `out` (`a.len()` × `b.len()`).
#[inline]
pub fn outer(a: &[f64], b: &[f64], out: &mut [f64]) {
    let c = b.len();
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i * c + j] = x * y;
        }
    }
}

/// The cross-product matrix `[v×]`, so that `skew(v) · w = cross(v, w)`.
#[inline]
pub fn skew3(v: &[f64; 3]) -> [f64; 9] {
    [0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0]
}

/// Sum of the diagonal of an n×n matrix (from the first element on).
#[inline]
pub fn trace(m: &[f64], n: usize) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let mut sum = m[0];
    for i in 1..n {
        sum += m[i * n + i];
    }
    sum
}

/// The n×n matrix with `v` on its diagonal, into `out`.
#[inline]
pub fn diag(v: &[f64], out: &mut [f64]) {
    let n = v.len();
    out.fill(0.0);
    for (i, x) in v.iter().enumerate() {
        out[i * n + i] = *x;
    }
}

/// Cofactors of the first row of a 3×3 matrix and the determinant.
#[inline]
fn cofactors3(m: &[f64; 9]) -> ([f64; 3], f64) {
    let c0 = m[4] * m[8] - m[5] * m[7];
    let c1 = m[5] * m[6] - m[3] * m[8];
    let c2 = m[3] * m[7] - m[4] * m[6];
    ([c0, c1, c2], m[0] * c0 + m[1] * c1 + m[2] * c2)
}

/// Determinant of a 3×3 matrix (cofactor expansion along the first row).
#[inline]
pub fn det3(m: &[f64; 9]) -> f64 {
    cofactors3(m).1
}

/// Determinant of an n×n matrix. Sizes up to 3 use closed forms; larger ones use LU
/// decomposition with partial pivoting in `scratch` (at least n² long).
pub fn det(m: &[f64], n: usize, scratch: &mut [f64]) -> f64 {
    match n {
        0 => 1.0,
        1 => m[0],
        2 => m[0] * m[3] - m[1] * m[2],
        3 => {
            let mut a = [0.0; 9];
            a.copy_from_slice(&m[..9]);
            det3(&a)
        }
        _ => {
            let a = &mut scratch[..n * n];
            a.copy_from_slice(&m[..n * n]);
            let mut det = 1.0;
            for col in 0..n {
                let pivot = pivot_row(a, n, col);
                if a[pivot * n + col] == 0.0 {
                    return 0.0;
                }
                if pivot != col {
                    swap_rows(a, n, pivot, col);
                    det = -det;
                }
                let p = a[col * n + col];
                det *= p;
                for row in col + 1..n {
                    let factor = a[row * n + col] / p;
                    for k in col..n {
                        a[row * n + k] -= factor * a[col * n + k];
                    }
                }
            }
            det
        }
    }
}

/// The row at or below `col` with the largest magnitude in column `col`.
fn pivot_row(a: &[f64], n: usize, col: usize) -> usize {
    let mut best = col;
    for row in col + 1..n {
        if a[row * n + col].abs() > a[best * n + col].abs() {
            best = row;
        }
    }
    best
}

fn swap_rows(a: &mut [f64], n: usize, i: usize, j: usize) {
    for k in 0..n {
        a.swap(i * n + k, j * n + k);
    }
}

/// Hadamard's bound: the product of the Euclidean norms of the rows, `|det| <= bound`.
fn hadamard(m: &[f64], n: usize) -> f64 {
    m.chunks_exact(n.max(1)).take(n).map(norm).product()
}

/// The singularity test of `inv`: `|det| <= n · ε · Π‖row_i‖` (Hadamard's bound makes the
/// ratio scale-free: it is 1 for an orthogonal matrix, whatever the units, and 0 for a
/// singular one). A NaN determinant is not singular: the NaN propagates.
#[inline]
pub fn is_singular(det: f64, m: &[f64], n: usize) -> bool {
    det.abs() <= n as f64 * f64::EPSILON * hadamard(m, n)
}

/// Inverse of a 3×3 matrix by the adjugate; faults when singular ([`is_singular`]).
#[inline]
pub fn inv3(m: &[f64; 9]) -> KernelResult<[f64; 9]> {
    let ([c0, c1, c2], det) = cofactors3(m);
    if is_singular(det, m, 3) {
        return Err(FaultCode::new(FaultKind::SingularMatrix, det));
    }
    let d = 1.0 / det;
    Ok([
        c0 * d,
        (m[2] * m[7] - m[1] * m[8]) * d,
        (m[1] * m[5] - m[2] * m[4]) * d,
        c1 * d,
        (m[0] * m[8] - m[2] * m[6]) * d,
        (m[2] * m[3] - m[0] * m[5]) * d,
        c2 * d,
        (m[1] * m[6] - m[0] * m[7]) * d,
        (m[0] * m[4] - m[1] * m[3]) * d,
    ])
}

/// Inverse of an n×n matrix into `out`. Sizes up to 3 use closed forms; larger ones
/// Gauss–Jordan elimination with partial pivoting in `scratch` (at least n² long).
/// Faults when singular ([`is_singular`]).
pub fn inv(m: &[f64], n: usize, out: &mut [f64], scratch: &mut [f64]) -> KernelResult<()> {
    match n {
        0 => Ok(()),
        1 => {
            if is_singular(m[0], m, 1) {
                return Err(FaultCode::new(FaultKind::SingularMatrix, m[0]));
            }
            out[0] = 1.0 / m[0];
            Ok(())
        }
        2 => {
            let det = m[0] * m[3] - m[1] * m[2];
            if is_singular(det, m, 2) {
                return Err(FaultCode::new(FaultKind::SingularMatrix, det));
            }
            let d = 1.0 / det;
            out[0] = m[3] * d;
            out[1] = -m[1] * d;
            out[2] = -m[2] * d;
            out[3] = m[0] * d;
            Ok(())
        }
        3 => {
            let mut a = [0.0; 9];
            a.copy_from_slice(&m[..9]);
            out[..9].copy_from_slice(&inv3(&a)?);
            Ok(())
        }
        _ => inv_gauss_jordan(m, n, out, scratch),
    }
}

fn inv_gauss_jordan(m: &[f64], n: usize, out: &mut [f64], scratch: &mut [f64]) -> KernelResult<()> {
    let a = &mut scratch[..n * n];
    a.copy_from_slice(&m[..n * n]);
    let out = &mut out[..n * n];
    diag_identity(out, n);
    let mut det = 1.0;
    for col in 0..n {
        let pivot = pivot_row(a, n, col);
        if pivot != col {
            swap_rows(a, n, pivot, col);
            swap_rows(out, n, pivot, col);
            det = -det;
        }
        let p = a[col * n + col];
        det *= p;
        if p == 0.0 {
            break;
        }
        for k in 0..n {
            a[col * n + k] /= p;
            out[col * n + k] /= p;
        }
        for row in 0..n {
            if row == col {
                continue;
            }
            let factor = a[row * n + col];
            if factor == 0.0 {
                continue;
            }
            for k in 0..n {
                a[row * n + k] -= factor * a[col * n + k];
                out[row * n + k] -= factor * out[col * n + k];
            }
        }
    }
    if is_singular(det, m, n) {
        return Err(FaultCode::new(FaultKind::SingularMatrix, det));
    }
    Ok(())
}

/// The n×n identity into `out`.
pub fn diag_identity(out: &mut [f64], n: usize) {
    out.fill(0.0);
    for i in 0..n {
        out[i * n + i] = 1.0;
    }
}

/// `qmul(a, b)`: rotation `a` followed by rotation `b`, so that
/// `dcm(qmul(a, b)) = dcm(b) · dcm(a)`. In Shuster's scalar-last product `⊗` (for which
/// `A(p ⊗ q) = A(p) A(q)`) this is `b ⊗ a`:
/// vector part `a4 b_v + b4 a_v - b_v × a_v`, scalar part `a4 b4 - b_v · a_v`.
#[inline]
pub fn qmul(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    let (ax, ay, az, aw) = (a[0], a[1], a[2], a[3]);
    let (bx, by, bz, bw) = (b[0], b[1], b[2], b[3]);
    [
        aw * bx + bw * ax - (by * az - bz * ay),
        aw * by + bw * ay - (bz * ax - bx * az),
        aw * bz + bw * az - (bx * ay - by * ax),
        aw * bw - (bx * ax + by * ay + bz * az),
    ]
}

/// Conjugate: `[-x, -y, -z, w]`.
#[inline]
pub fn qconj(q: &[f64; 4]) -> [f64; 4] {
    [-q[0], -q[1], -q[2], q[3]]
}

/// The direction cosine matrix `C_BA` of `q_BA`, row-major, in exactly the unit-quaternion
/// form of benches/WORKLOAD.md item 4 (within integrator stages q is not exactly unit, so the form
/// matters):
/// `[[1-2(y²+z²), 2(xy+zw), 2(xz-yw)], [2(xy-zw), 1-2(x²+z²), 2(yz+xw)],
///   [2(xz+yw), 2(yz-xw), 1-2(x²+y²)]]`.
#[inline]
pub fn dcm(q: &[f64; 4]) -> [f64; 9] {
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    [
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y + z * w),
        2.0 * (x * z - y * w),
        2.0 * (x * y - z * w),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z + x * w),
        2.0 * (x * z + y * w),
        2.0 * (y * z - x * w),
        1.0 - 2.0 * (x * x + y * y),
    ]
}

/// `qrot(q, v) = dcm(q) · v`: `v` expressed in the rotated frame.
#[inline]
pub fn qrot(q: &[f64; 4], v: &[f64; 3]) -> [f64; 3] {
    mat3_vec3(&dcm(q), v)
}

/// The quaternion of a direction cosine matrix by Shepperd's method: the largest of
/// `4w², 4x², 4y², 4z²` (read off the trace and the diagonal) is taken by a square root,
/// the others from sums and differences of off-diagonal pairs; the result is flipped so
/// that `w >= 0`. The four candidates add up to 4, so the root's argument is at least 1
/// for any matrix: this never faults.
#[inline]
pub fn quat_of_dcm(c: &[f64; 9]) -> [f64; 4] {
    let t = c[0] + c[4] + c[8];
    let q = if t >= c[0] && t >= c[4] && t >= c[8] {
        let w = 0.5 * (1.0 + t).sqrt();
        let f = 0.25 / w;
        [(c[5] - c[7]) * f, (c[6] - c[2]) * f, (c[1] - c[3]) * f, w]
    } else if c[0] >= c[4] && c[0] >= c[8] {
        let x = 0.5 * (1.0 + 2.0 * c[0] - t).sqrt();
        let f = 0.25 / x;
        [x, (c[1] + c[3]) * f, (c[2] + c[6]) * f, (c[5] - c[7]) * f]
    } else if c[4] >= c[8] {
        let y = 0.5 * (1.0 + 2.0 * c[4] - t).sqrt();
        let f = 0.25 / y;
        [(c[1] + c[3]) * f, y, (c[5] + c[7]) * f, (c[6] - c[2]) * f]
    } else {
        let z = 0.5 * (1.0 + 2.0 * c[8] - t).sqrt();
        let f = 0.25 / z;
        [(c[2] + c[6]) * f, (c[5] + c[7]) * f, z, (c[1] - c[3]) * f]
    };
    if q[3] < 0.0 {
        [-q[0], -q[1], -q[2], -q[3]]
    } else {
        q
    }
}

/// Linear interpolation in a table, clamped at both ends: `ys[0]` for `x <= xs[0]`,
/// `ys[n-1]` for `x >= xs[n-1]`, else along the interval `xs[i] <= x < xs[i+1]`. The
/// search starts from `*hint` (the last interval used) and leaves the interval found there,
/// so a slowly moving `x` costs a compare or two. `xs` must increase strictly (the checker
/// verifies constant tables); for any `xs` the search terminates and stays in bounds.
/// A NaN `x` gives NaN.
#[inline]
pub fn interp(xs: &[f64], ys: &[f64], x: f64, hint: &mut usize) -> f64 {
    let n = xs.len().min(ys.len());
    interp_by(n, |i| xs[i], |i| ys[i], x, hint)
}

/// [`interp`] on `n` breakpoints read through `xs` and `ys` (for the compiled evaluator,
/// which reads them from its slots one at a time): the same steps and the same bits.
#[inline(always)]
pub(crate) fn interp_by(
    n: usize,
    xs: impl Fn(usize) -> f64,
    ys: impl Fn(usize) -> f64,
    x: f64,
    hint: &mut usize,
) -> f64 {
    if n == 0 {
        return f64::NAN;
    }
    if x.is_nan() {
        return f64::NAN;
    }
    if n == 1 || x <= xs(0) {
        *hint = 0;
        return ys(0);
    }
    if x >= xs(n - 1) {
        *hint = n - 2;
        return ys(n - 1);
    }
    let mut i = (*hint).min(n - 2);
    // x > xs[0], so this stops at i = 0 at the latest.
    while i > 0 && x < xs(i) {
        i -= 1;
    }
    // x < xs[n-1], so this stops at i = n-2 at the latest.
    while i + 2 < n && x >= xs(i + 1) {
        i += 1;
    }
    *hint = i;
    let (x0, x1, y0, y1) = (xs(i), xs(i + 1), ys(i), ys(i + 1));
    y0 + (x - x0) / (x1 - x0) * (y1 - y0)
}
