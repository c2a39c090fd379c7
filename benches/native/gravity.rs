//! Zonal gravity, J2..J5 (benches/WORKLOAD.md, "Right-hand side" item 1).
//!
//! The acceleration is the analytic gradient of
//! `U(r) = mu/|r| [1 - sum_{k=2..5} Jk (Re/|r|)^k Pk(s)]`, `s = rz/|r|`,
//! written as in benches/WORKLOAD.md:
//!
//! ```text
//! a = mu/|r|^2 [ (-1 + sum_k Jk u^k ((k+1) Pk + s Pk')) r/|r| - (sum_k Jk u^k Pk') z ]
//! ```
//!
//! The tests check it against a central-difference gradient of `U`, both in
//! total and for the perturbing part alone, as benches/WORKLOAD.md asks.

use crate::linalg::{Vec3, norm};

/// Earth gravitational parameter mu, m^3/s^2.
pub const MU: f64 = 3.986004418e14;

/// Earth equatorial radius Re, m.
pub const RE: f64 = 6_378_137.0;

/// Second zonal harmonic J2.
pub const J2: f64 = 1.08262668e-3;

/// Zonal harmonics (J2, J3, J4, J5) of the ballistic workload.
pub const J2_TO_J5: [f64; 4] = [J2, -2.53265649e-6, -1.61962159e-6, -2.27296083e-7];

/// Legendre polynomials P2..P5 and their derivatives P2'..P5' at `s`, with
/// the closed forms listed in benches/WORKLOAD.md item 1.
#[inline(always)]
fn legendre(s: f64) -> ([f64; 4], [f64; 4]) {
    let s2 = s * s;
    let s3 = s2 * s;
    let s4 = s2 * s2;
    let s5 = s4 * s;
    let p = [
        (3.0 * s2 - 1.0) / 2.0,
        (5.0 * s3 - 3.0 * s) / 2.0,
        (35.0 * s4 - 30.0 * s2 + 3.0) / 8.0,
        (63.0 * s5 - 70.0 * s3 + 15.0 * s) / 8.0,
    ];
    let dp = [
        3.0 * s,
        (15.0 * s2 - 3.0) / 2.0,
        (35.0 * s3 - 15.0 * s) / 2.0,
        (315.0 * s4 - 210.0 * s2 + 15.0) / 8.0,
    ];
    (p, dp)
}

/// The two zonal sums of the acceleration formula at `s = rz/|r|`,
/// `u = Re/|r|`: `(sum_k Jk u^k ((k+1) Pk + s Pk'), sum_k Jk u^k Pk')`.
#[inline(always)]
fn zonal_sums(j: &[f64; 4], s: f64, u: f64) -> (f64, f64) {
    let (p, dp) = legendre(s);
    let mut u_k = u * u;
    let mut radial = 0.0;
    let mut axial = 0.0;
    for k in 0..4 {
        let degree = (k + 2) as f64;
        let c = j[k] * u_k;
        radial += c * ((degree + 1.0) * p[k] + s * dp[k]);
        axial += c * dp[k];
        u_k *= u;
    }
    (radial, axial)
}

/// Total gravitational acceleration (point mass plus the zonal terms `j` =
/// (J2, J3, J4, J5)) at ECI position `r`, m/s^2.
#[inline(always)]
pub fn zonal_acceleration(r: &Vec3, j: &[f64; 4]) -> Vec3 {
    let r_norm = norm(r);
    let (radial, axial) = zonal_sums(j, r[2] / r_norm, RE / r_norm);
    let g = MU / (r_norm * r_norm);
    let radial_factor = g * (-1.0 + radial) / r_norm;
    [
        radial_factor * r[0],
        radial_factor * r[1],
        radial_factor * r[2] - g * axial,
    ]
}

/// Perturbing part of [`zonal_acceleration`] alone, i.e. without the
/// point-mass term `-mu r/|r|^3`; kept separate so the test can check the
/// small zonal terms without losing them in the round-off of the total.
#[cfg(test)]
pub fn perturbing_acceleration(r: &Vec3, j: &[f64; 4]) -> Vec3 {
    let r_norm = norm(r);
    let (radial, axial) = zonal_sums(j, r[2] / r_norm, RE / r_norm);
    let g = MU / (r_norm * r_norm);
    let radial_factor = g * radial / r_norm;
    [
        radial_factor * r[0],
        radial_factor * r[1],
        radial_factor * r[2] - g * axial,
    ]
}

/// Point mass plus J2 only (the constellation variant: benches/WORKLOAD.md's formula
/// with J3 = J4 = J5 = 0), specialised so the hot loop does not evaluate
/// terms that are identically zero.
#[inline(always)]
pub fn j2_acceleration(r: &Vec3) -> Vec3 {
    let r_norm = norm(r);
    let s = r[2] / r_norm;
    let u = RE / r_norm;
    let c = J2 * u * u;
    // k = 2: (k+1) P2 + s P2' = 3 (3s^2 - 1)/2 + 3 s^2, and P2' = 3 s.
    let s2 = s * s;
    let radial = c * (3.0 * ((3.0 * s2 - 1.0) / 2.0) + s * (3.0 * s));
    let axial = c * (3.0 * s);
    let g = MU / (r_norm * r_norm);
    let radial_factor = g * (-1.0 + radial) / r_norm;
    [
        radial_factor * r[0],
        radial_factor * r[1],
        radial_factor * r[2] - g * axial,
    ]
}

/// Gravitational potential `U(r)` of benches/WORKLOAD.md item 1 (point mass plus
/// zonal terms), m^2/s^2; only needed to test the gradient.
#[cfg(test)]
pub fn potential(r: &Vec3, j: &[f64; 4]) -> f64 {
    MU / norm(r) * (1.0 - zonal_potential_sum(r, j))
}

/// Perturbing part of [`potential`]: `-mu/|r| sum_k Jk u^k Pk(s)`.
#[cfg(test)]
pub fn perturbing_potential(r: &Vec3, j: &[f64; 4]) -> f64 {
    -MU / norm(r) * zonal_potential_sum(r, j)
}

/// `sum_k Jk u^k Pk(s)` at position `r`.
#[cfg(test)]
fn zonal_potential_sum(r: &Vec3, j: &[f64; 4]) -> f64 {
    let r_norm = norm(r);
    let u = RE / r_norm;
    let (p, _) = legendre(r[2] / r_norm);
    (0..4).map(|k| j[k] * u.powi(k as i32 + 2) * p[k]).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Test positions: near the surface and in LEO, at several latitudes of
    /// both signs so that the odd harmonics (J3, J5) contribute.
    fn sample_points() -> Vec<Vec3> {
        let mut points = vec![[RE + 1000.0, 0.0, 0.0]];
        for &(radius, lat_deg, lon_deg) in &[
            (RE + 1000.0, 0.07, 0.0),
            (RE + 3_000.0, 35.0, 10.0),
            (RE + 500e3, 53.0, -120.0),
            (RE + 500e3, -28.0, 200.0),
            (RE + 20_000e3, -75.0, 45.0),
            (RE - 2_500.0, 88.0, 3.0),
        ] {
            let (lat, lon) = (f64::to_radians(lat_deg), f64::to_radians(lon_deg));
            points.push([
                radius * lat.cos() * lon.cos(),
                radius * lat.cos() * lon.sin(),
                radius * lat.sin(),
            ]);
        }
        points
    }

    /// Central-difference gradient of `f` at `r` with step `h` (m).
    fn central_gradient(f: impl Fn(&Vec3) -> f64, r: &Vec3, h: f64) -> Vec3 {
        let mut grad = [0.0; 3];
        for (axis, g) in grad.iter_mut().enumerate() {
            let (mut plus, mut minus) = (*r, *r);
            plus[axis] += h;
            minus[axis] -= h;
            *g = (f(&plus) - f(&minus)) / (2.0 * h);
        }
        grad
    }

    /// Largest component error of `a` against `b`, relative to `|b|`.
    fn relative_error(a: &Vec3, b: &Vec3) -> f64 {
        let diff = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        norm(&diff) / norm(b)
    }

    #[test]
    fn total_acceleration_is_gradient_of_potential() {
        for r in sample_points() {
            let analytic = zonal_acceleration(&r, &J2_TO_J5);
            // Step 1 m: round-off ~eps U / h ~ 1e-8 m/s^2 against |a| ~ 10.
            let numeric = central_gradient(|x| potential(x, &J2_TO_J5), &r, 1.0);
            let err = relative_error(&analytic, &numeric);
            assert!(
                err < 1e-8,
                "at {r:?}: {analytic:?} vs {numeric:?} ({err:e})"
            );
        }
    }

    #[test]
    fn perturbing_acceleration_is_gradient_of_perturbing_potential() {
        // All four harmonics together, then each alone, so that a slip in
        // the small J3..J5 terms cannot hide behind J2 (J5/J2 ~ 2e-4).
        let mut cases = vec![J2_TO_J5];
        for k in 0..4 {
            let mut only = [0.0; 4];
            only[k] = J2_TO_J5[k];
            cases.push(only);
        }
        for j in cases {
            for r in sample_points() {
                let analytic = perturbing_acceleration(&r, &j);
                let numeric = central_gradient(|x| perturbing_potential(x, &j), &r, 50.0);
                let err = relative_error(&analytic, &numeric);
                assert!(
                    err < 1e-7,
                    "J = {j:?} at {r:?}: {analytic:?} vs {numeric:?} ({err:e})"
                );
            }
        }
    }

    #[test]
    fn total_is_point_mass_plus_perturbation() {
        for r in sample_points() {
            let total = zonal_acceleration(&r, &J2_TO_J5);
            let pert = perturbing_acceleration(&r, &J2_TO_J5);
            let r3 = norm(&r).powi(3);
            let sum = [
                -MU * r[0] / r3 + pert[0],
                -MU * r[1] / r3 + pert[1],
                -MU * r[2] / r3 + pert[2],
            ];
            assert!(relative_error(&total, &sum) < 1e-15);
        }
    }

    #[test]
    fn j2_specialisation_matches_general_formula() {
        for r in sample_points() {
            let general = zonal_acceleration(&r, &[J2, 0.0, 0.0, 0.0]);
            let special = j2_acceleration(&r);
            assert!(relative_error(&special, &general) < 1e-15);
        }
    }
}
