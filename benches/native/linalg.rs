//! Minimal fixed-size vector and matrix helpers on plain `f64` arrays.
//!
//! The reference program deliberately avoids a linear-algebra crate: it is the
//! "hand-written native program" of benches/WORKLOAD.md, so every operation here is an
//! explicit, inlinable loop-free expression.

/// A 3-vector.
pub type Vec3 = [f64; 3];

/// A 3×3 matrix, row-major (`m[row][col]`).
pub type Mat3 = [[f64; 3]; 3];

/// Dot product `a · b`.
#[inline(always)]
pub fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Euclidean norm `|a|`.
#[inline(always)]
pub fn norm(a: &Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// Cross product `a × b`.
#[inline(always)]
pub fn cross(a: &Vec3, b: &Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Matrix-vector product `m v`.
#[inline(always)]
pub fn mat_vec(m: &Mat3, v: &Vec3) -> Vec3 {
    [dot(&m[0], v), dot(&m[1], v), dot(&m[2], v)]
}

/// Transposed matrix-vector product `mᵀ v`.
#[inline(always)]
pub fn mat_t_vec(m: &Mat3, v: &Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// Inverse of a general 3×3 matrix by the adjugate, or `None` if it is
/// singular (determinant exactly zero or not finite).
///
/// Used once to precompute I⁻¹, which benches/WORKLOAD.md item 8 explicitly allows in
/// place of solving the 3×3 system at every evaluation.
pub fn inverse(m: &Mat3) -> Option<Mat3> {
    let cof =
        |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    // Adjugate = transpose of the cofactor matrix.
    let adj = [
        [cof(1, 2, 1, 2), -cof(0, 2, 1, 2), cof(0, 1, 1, 2)],
        [-cof(1, 2, 0, 2), cof(0, 2, 0, 2), -cof(0, 1, 0, 2)],
        [cof(1, 2, 0, 1), -cof(0, 2, 0, 1), cof(0, 1, 0, 1)],
    ];
    let det = m[0][0] * adj[0][0] + m[0][1] * adj[1][0] + m[0][2] * adj[2][0];
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    Some(adj.map(|row| row.map(|x| x / det)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_times_matrix_is_identity() {
        let m = [[0.5, 0.01, 0.0], [0.01, 2.0, 0.0], [0.3, -0.2, 2.0]];
        let inv = inverse(&m).expect("matrix is regular");
        for (i, row) in m.iter().enumerate() {
            for j in 0..3 {
                let prod: f64 = row
                    .iter()
                    .zip(&inv)
                    .map(|(a, inv_row)| a * inv_row[j])
                    .sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((prod - want).abs() < 1e-15, "({i},{j}) = {prod}");
            }
        }
    }

    #[test]
    fn singular_matrix_has_no_inverse() {
        let m = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]];
        assert!(inverse(&m).is_none());
    }

    #[test]
    fn cross_follows_right_hand_rule() {
        assert_eq!(cross(&[1.0, 0.0, 0.0], &[0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
        let m = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]];
        assert_eq!(mat_vec(&m, &[1.0, 0.0, 0.0]), [1.0, 4.0, 7.0]);
        assert_eq!(mat_t_vec(&m, &[1.0, 0.0, 0.0]), [1.0, 2.0, 3.0]);
    }
}
