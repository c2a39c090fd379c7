//! Attitude: blk's quaternion and DCM (docs/design.md §7), the conversion from the document's
//! scalar-first quaternion, the gravity-gradient torque of a spherical central body, and
//! the checks that an inertia tensor belongs to a rigid body.
//!
//! In: quaternions `[q1, q2, q3, q4]` (scalar last, `q4 = cos(θ/2)`, transforming inertial
//! into body coordinates), DCMs `C_BA` (`v_B = C_BA v_A`), inertia *tensors* (off-diagonal
//! entries are the matrix entries, `−∫xy dm`), SI. Out: values, or an [`InertiaError`]
//! naming the condition that fails.
//!
//! `C(q) = (q4² − |e|²) I + 2 e eᵀ − 2 q4 [e×]`, `e = [q1, q2, q3]`, for a unit `q`. The
//! document's quaternion `[q0, q1, q2, q3]` (scalar first, same rotation, same passive
//! meaning: MathWorks' `quat2dcm([q0 q1 q2 q3])` equals this `C`) is blk's
//! `[q1, q2, q3, q0]`: a reordering, no sign change.

use std::fmt;

use super::linalg::{Mat3, Quat, Vec3, cross, dot, mat_vec};

/// `C(q)`: the DCM of a unit scalar-last quaternion (inertial → body).
pub fn quaternion_to_dcm(q: Quat) -> Mat3 {
    let [x, y, z, w] = q;
    let d = w * w - (x * x + y * y + z * z);
    [
        [
            d + 2.0 * x * x,
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ],
        [
            2.0 * (x * y - w * z),
            d + 2.0 * y * y,
            2.0 * (y * z + w * x),
        ],
        [
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            d + 2.0 * z * z,
        ],
    ]
}

/// The unit scalar-last quaternion of a rotation matrix, with `q4 ≥ 0` (Shepperd's method:
/// from the largest of `q1², …, q4²`, so no division by a small number).
pub fn dcm_to_quaternion(c: &Mat3) -> Quat {
    let trace = c[0][0] + c[1][1] + c[2][2];
    // 4 q_k² for k = 4, 1, 2, 3.
    let candidates = [
        1.0 + trace,
        1.0 + 2.0 * c[0][0] - trace,
        1.0 + 2.0 * c[1][1] - trace,
        1.0 + 2.0 * c[2][2] - trace,
    ];
    let mut largest = 0;
    for k in 1..4 {
        if candidates[k] > candidates[largest] {
            largest = k;
        }
    }
    let root = candidates[largest].max(0.0).sqrt();
    let four = 2.0 * root;
    let q = match largest {
        0 => [
            (c[1][2] - c[2][1]) / four,
            (c[2][0] - c[0][2]) / four,
            (c[0][1] - c[1][0]) / four,
            root / 2.0,
        ],
        1 => [
            root / 2.0,
            (c[0][1] + c[1][0]) / four,
            (c[2][0] + c[0][2]) / four,
            (c[1][2] - c[2][1]) / four,
        ],
        2 => [
            (c[0][1] + c[1][0]) / four,
            root / 2.0,
            (c[1][2] + c[2][1]) / four,
            (c[2][0] - c[0][2]) / four,
        ],
        _ => [
            (c[2][0] + c[0][2]) / four,
            (c[1][2] + c[2][1]) / four,
            root / 2.0,
            (c[0][1] - c[1][0]) / four,
        ],
    };
    if q[3] < 0.0 {
        [-q[0], -q[1], -q[2], -q[3]]
    } else {
        q
    }
}

/// The document's scalar-first `[q0, q1, q2, q3]` as blk's scalar-last `[q1, q2, q3, q0]`.
pub fn scalar_first_to_scalar_last(q: [f64; 4]) -> Quat {
    [q[1], q[2], q[3], q[0]]
}

/// blk's scalar-last quaternion as the document's scalar-first one.
pub fn scalar_last_to_scalar_first(q: Quat) -> [f64; 4] {
    [q[3], q[0], q[1], q[2]]
}

/// blk's quaternion kinematics, `q̇ = ½ q ⊗ (ω_B, 0)` (Hamilton product, scalar last), for
/// body rates `omega` in body axes.
pub fn quaternion_rate(q: Quat, omega: Vec3) -> Quat {
    let e = [q[0], q[1], q[2]];
    let ex = cross(e, omega);
    [
        0.5 * (q[3] * omega[0] + ex[0]),
        0.5 * (q[3] * omega[1] + ex[1]),
        0.5 * (q[3] * omega[2] + ex[2]),
        -0.5 * dot(e, omega),
    ]
}

/// The gravity-gradient torque of a spherical central body, body axes (the document's
/// "Rotational system equations"): `M = 3μ/|r|⁵ (r_B × I r_B)`, `r_B = C(q) r_I`, with `r_I`
/// the position relative to the body's centre in inertial axes and `q` the inertial →
/// body quaternion. `r` must not be zero.
pub fn gravity_gradient_torque(mu: f64, r_inertial: Vec3, q: Quat, inertia: &Mat3) -> Vec3 {
    let r_body = mat_vec(&quaternion_to_dcm(q), r_inertial);
    let r2 = dot(r_body, r_body);
    let k = 3.0 * mu / (r2 * r2 * r2.sqrt());
    let m = cross(r_body, mat_vec(inertia, r_body));
    [k * m[0], k * m[1], k * m[2]]
}

/// Why an inertia tensor was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum InertiaError {
    /// An entry is NaN or infinite.
    NotFinite,
    /// `I[row][col] ≠ I[col][row]` (0-based indices).
    NotSymmetric {
        /// The row of the first entry found.
        row: usize,
        /// Its column.
        col: usize,
        /// `I[row][col]`.
        upper: f64,
        /// `I[col][row]`.
        lower: f64,
    },
    /// A principal moment is not positive.
    NotPositiveDefinite {
        /// The principal moments, ascending.
        moments: [f64; 3],
    },
    /// The largest principal moment exceeds the sum of the other two, which no mass
    /// distribution gives (`I1 + I2 ≥ I3` for every body).
    TriangleInequality {
        /// The principal moments, ascending.
        moments: [f64; 3],
    },
}

impl fmt::Display for InertiaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InertiaError::NotFinite => {
                write!(f, "the inertia tensor has an entry that is not finite")
            }
            InertiaError::NotSymmetric {
                row,
                col,
                upper,
                lower,
            } => write!(
                f,
                "the inertia tensor is not symmetric: I{}{} = {upper} but I{}{} = {lower}",
                row + 1,
                col + 1,
                col + 1,
                row + 1
            ),
            InertiaError::NotPositiveDefinite { moments } => write!(
                f,
                "the inertia tensor is not positive definite: its principal moments are {} {} {}",
                moments[0], moments[1], moments[2]
            ),
            InertiaError::TriangleInequality { moments } => write!(
                f,
                "the inertia tensor is not physical: its principal moments {} {} {} break the \
                 triangle inequality ({} + {} < {})",
                moments[0], moments[1], moments[2], moments[0], moments[1], moments[2]
            ),
        }
    }
}

impl std::error::Error for InertiaError {}

/// Check that `inertia` is a rigid body's tensor: finite, symmetric, positive definite,
/// and with principal moments that satisfy the triangle inequality (equality, a flat
/// plate, is allowed). Returns the principal moments, ascending. The checks allow rounding
/// of 1e-12 of the largest entry (symmetry) and of the trace (the inequality).
pub fn validate_inertia(inertia: &Mat3) -> Result<[f64; 3], InertiaError> {
    if inertia.iter().flatten().any(|v| !v.is_finite()) {
        return Err(InertiaError::NotFinite);
    }
    let largest = inertia
        .iter()
        .flatten()
        .fold(0.0_f64, |m, v| m.max(v.abs()));
    for (row, col) in [(0, 1), (0, 2), (1, 2)] {
        let (upper, lower) = (inertia[row][col], inertia[col][row]);
        if (upper - lower).abs() > 1e-12 * largest {
            return Err(InertiaError::NotSymmetric {
                row,
                col,
                upper,
                lower,
            });
        }
    }
    let moments = symmetric_eigenvalues(inertia);
    if moments[0] <= 0.0 {
        return Err(InertiaError::NotPositiveDefinite { moments });
    }
    let trace = moments[0] + moments[1] + moments[2];
    if moments[0] + moments[1] < moments[2] - 1e-12 * trace {
        return Err(InertiaError::TriangleInequality { moments });
    }
    Ok(moments)
}

/// The eigenvalues of the symmetric part of `a`, ascending, in closed form (the
/// trigonometric solution of the characteristic cubic; O. K. Smith, "Eigenvalues of a
/// symmetric 3 × 3 matrix", Comm. ACM 4(4), 1961): no iteration, so no failure to converge.
fn symmetric_eigenvalues(a: &Mat3) -> [f64; 3] {
    let a01 = 0.5 * (a[0][1] + a[1][0]);
    let a02 = 0.5 * (a[0][2] + a[2][0]);
    let a12 = 0.5 * (a[1][2] + a[2][1]);
    let off = a01 * a01 + a02 * a02 + a12 * a12;
    let mut values = if off == 0.0 {
        [a[0][0], a[1][1], a[2][2]]
    } else {
        let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
        let (d0, d1, d2) = (a[0][0] - q, a[1][1] - q, a[2][2] - q);
        let p = ((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * off) / 6.0).sqrt();
        // det((A − qI)/p) / 2, clamped against rounding.
        let det = d0 * (d1 * d2 - a12 * a12) - a01 * (a01 * d2 - a12 * a02)
            + a02 * (a01 * a12 - d1 * a02);
        let r = (det / (2.0 * p * p * p)).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        let largest = q + 2.0 * p * phi.cos();
        let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
        [smallest, 3.0 * q - largest - smallest, largest]
    };
    values.sort_by(f64::total_cmp);
    values
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // a failed unwrap is a failed test
mod tests {
    use super::*;

    #[test]
    fn quaternion_and_dcm_round_trip_in_every_branch() {
        for q in [
            [0.1, -0.2, 0.3, 0.9],
            [0.9, 0.1, -0.3, 0.2],
            [0.1, 0.9, 0.2, -0.3],
            [0.2, -0.1, 0.95, 0.1],
        ] {
            let n = dot([q[0], q[1], q[2]], [q[0], q[1], q[2]]) + q[3] * q[3];
            let q = q.map(|v| v / n.sqrt());
            let back = dcm_to_quaternion(&quaternion_to_dcm(q));
            let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
            for k in 0..4 {
                assert!((back[k] - sign * q[k]).abs() < 1e-15, "{q:?} {back:?}");
            }
        }
    }

    #[test]
    fn a_45_degree_z_rotation_passively() {
        // gg_torque.csv case 1's quaternion: 45° about z; an inertial +y vector is seen
        // along (sin 45°, cos 45°, 0) in the body.
        let s = std::f64::consts::FRAC_PI_8.sin();
        let c = std::f64::consts::FRAC_PI_8.cos();
        let v = mat_vec(&quaternion_to_dcm([0.0, 0.0, s, c]), [0.0, 1.0, 0.0]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((v[0] - h).abs() < 1e-15 && (v[1] - h).abs() < 1e-15);
    }

    #[test]
    fn the_documents_kinematics_is_blks_with_a_factor_minus_one_half() {
        // The document prints q̇ = Ω(ω) q with Ω's first row [0, ω1, ω2, ω3], scalar first,
        // without a factor (docs/design.md §8, erratum 5). With the factor −½ it equals blk's
        // q̇ = ½ q ⊗ (ω, 0) after the reordering above.
        let q = scalar_last_to_scalar_first([0.2, -0.1, 0.3, 0.9]);
        let [w1, w2, w3] = [0.3, -1.2, 0.7];
        let omega = [
            [0.0, w1, w2, w3],
            [-w1, 0.0, -w3, w2],
            [-w2, w3, 0.0, -w1],
            [-w3, -w2, w1, 0.0],
        ];
        let printed: Vec<f64> = omega
            .iter()
            .map(|row| -0.5 * (0..4).map(|k| row[k] * q[k]).sum::<f64>())
            .collect();
        let blk = scalar_last_to_scalar_first(quaternion_rate(
            scalar_first_to_scalar_last(q),
            [w1, w2, w3],
        ));
        for k in 0..4 {
            assert!((printed[k] - blk[k]).abs() < 1e-15, "{printed:?} {blk:?}");
        }
    }

    #[test]
    fn inertia_errors_name_the_condition() {
        let ok = [[10.0, 0.2, -0.1], [0.2, 20.0, 0.3], [-0.1, 0.3, 29.9]];
        let moments = validate_inertia(&ok).unwrap();
        assert!(moments[0] > 9.9 && moments[2] < 30.0);
        // attitude_torquefree.csv's tensor: principal moments break the inequality by ~0.019.
        let flat = [[10.0, 0.2, -0.1], [0.2, 20.0, 0.3], [-0.1, 0.3, 30.0]];
        assert!(matches!(
            validate_inertia(&flat),
            Err(InertiaError::TriangleInequality { .. })
        ));
        // The flat-plate limit itself is a body.
        assert!(validate_inertia(&[[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]]).is_ok());
        let skew = [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(matches!(
            validate_inertia(&skew),
            Err(InertiaError::NotSymmetric { row: 0, col: 1, .. })
        ));
        let indefinite = [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(matches!(
            validate_inertia(&indefinite),
            Err(InertiaError::NotPositiveDefinite { .. })
        ));
        let negative = [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
        assert!(matches!(
            validate_inertia(&negative),
            Err(InertiaError::NotPositiveDefinite { .. })
        ));
        let nan = [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert_eq!(validate_inertia(&nan), Err(InertiaError::NotFinite));
        let text = validate_inertia(&flat).unwrap_err().to_string();
        assert!(text.contains("triangle inequality"), "{text}");
    }

    #[test]
    fn closed_form_eigenvalues_agree_with_the_invariants() {
        let a = [[4.0, 1.0, -2.0], [1.0, 3.0, 0.5], [-2.0, 0.5, 5.0]];
        let l = symmetric_eigenvalues(&a);
        let trace = 12.0;
        let det = 4.0 * (15.0 - 0.25) - 1.0 * (5.0 + 1.0) + (-2.0) * (0.5 + 6.0);
        assert!((l[0] + l[1] + l[2] - trace).abs() < 1e-12);
        assert!((l[0] * l[1] * l[2] - det).abs() < 1e-11);
    }
}
