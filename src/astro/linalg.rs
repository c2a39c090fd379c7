//! The 3-vector, 3×3 matrix and quaternion arithmetic the astro modules share, on plain
//! arrays (the layout `sofars` uses and the evaluator's slots take as they are).
//!
//! In: arrays. Out: arrays. Matrices are row-major `[[row 1], [row 2], [row 3]]`, as they
//! cross blk's ports (docs/design.md §7). The elementary rotations are *passive* (they rotate the
//! frame, as SOFA's `iauRx`/`iauRz`): `r_x(θ) v` gives the coordinates of `v` in a frame
//! turned by `θ` about x. No allocation, no panics.

/// A 3-vector.
pub type Vec3 = [f64; 3];
/// A 3×3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];
/// A quaternion, scalar last: `[q1, q2, q3, q4]`, `q4 = cos(θ/2)` (docs/design.md §7).
pub type Quat = [f64; 4];

/// The identity matrix.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `a · b`.
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `a × b`.
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `|a|`.
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// `k a`.
pub fn scale(k: f64, a: Vec3) -> Vec3 {
    [k * a[0], k * a[1], k * a[2]]
}

/// `a + b`.
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a - b`.
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `m v`.
pub fn mat_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// `mᵀ v`.
pub fn mat_t_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// `a b`.
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate() {
            *cell = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    out
}

/// `mᵀ`.
pub fn transpose(m: &Mat3) -> Mat3 {
    [
        [m[0][0], m[1][0], m[2][0]],
        [m[0][1], m[1][1], m[2][1]],
        [m[0][2], m[1][2], m[2][2]],
    ]
}

/// The passive rotation about x by `angle`.
pub fn r_x(angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]]
}

/// The passive rotation about y by `angle`.
pub fn r_y(angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]
}

/// The passive rotation about z by `angle`.
pub fn r_z(angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// The frame `C = R3(ψ) R1(θ) R3(φ)` of a 3-1-3 Euler sequence and its angular velocity
/// relative to the reference frame, expressed in the new frame, from the angles and their
/// rates (`ω = [φ̇ sθ sψ + θ̇ cψ, φ̇ sθ cψ − θ̇ sψ, φ̇ cθ + ψ̇]`).
pub fn euler_313(angles: Vec3, rates: Vec3) -> (Mat3, Vec3) {
    let [phi, theta, psi] = angles;
    let [phi_dot, theta_dot, psi_dot] = rates;
    let dcm = mat_mul(&r_z(psi), &mat_mul(&r_x(theta), &r_z(phi)));
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    let omega = [
        phi_dot * st * sp + theta_dot * cp,
        phi_dot * st * cp - theta_dot * sp,
        phi_dot * ct + psi_dot,
    ];
    (dcm, omega)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // a failed unwrap is a failed test
mod tests {
    use super::*;

    #[test]
    fn passive_rotations_turn_the_frame() {
        // A vector on x, seen from a frame turned by +90° about z, lies on -y.
        let v = mat_vec(&r_z(std::f64::consts::FRAC_PI_2), [1.0, 0.0, 0.0]);
        assert!((v[1] + 1.0).abs() < 1e-15 && v[0].abs() < 1e-15);
        let v = mat_vec(&r_x(std::f64::consts::FRAC_PI_2), [0.0, 1.0, 0.0]);
        assert!((v[2] + 1.0).abs() < 1e-15);
        let v = mat_vec(&r_y(std::f64::consts::FRAC_PI_2), [0.0, 0.0, 1.0]);
        assert!((v[0] + 1.0).abs() < 1e-15);
    }

    #[test]
    fn euler_rates_match_a_finite_difference_of_the_matrix() {
        // Ω× = −Ċ Cᵀ for a frame C that transforms reference into frame coordinates.
        let angles = [0.3, 1.1, -2.0];
        let rates = [0.01, -0.02, 0.5];
        let (c, omega) = euler_313(angles, rates);
        let h = 1e-6;
        let step = |k: f64| {
            let a = [0, 1, 2].map(|i| angles[i] + k * h * rates[i]);
            euler_313(a, rates).0
        };
        let (plus, minus) = (step(1.0), step(-1.0));
        let mut c_dot = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                c_dot[i][j] = (plus[i][j] - minus[i][j]) / (2.0 * h);
            }
        }
        let w = mat_mul(&c_dot, &transpose(&c));
        // −Ċ Cᵀ = [ω×]: element (2,1) is ω3, (0,2) is ω2, (1,0)... read the skew part.
        let measured = [-w[2][1], -w[0][2], -w[1][0]];
        for k in 0..3 {
            assert!(
                (measured[k] - omega[k]).abs() < 1e-9,
                "{measured:?} {omega:?}"
            );
        }
    }
}
