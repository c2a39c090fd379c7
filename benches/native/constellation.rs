//! Variant `constellation` (benches/WORKLOAD.md): N independent satellites under
//! point-mass + J2 gravity, integrated as one system of 6N states.

use crate::gravity::{MU, RE, j2_acceleration};

/// States per satellite: r (3) then v (3), stored contiguously.
pub const STATES_PER_SAT: usize = 6;

/// RK4 step, s.
pub const DT: f64 = 10.0;

/// Default propagation span: one day, s (8640 steps).
pub const T_FINAL: f64 = 86_400.0;

/// Orbit semi-major axis: Re + 500 km, m.
const SEMI_MAJOR_AXIS: f64 = RE + 500e3;

/// Orbit inclination, degrees.
const INCLINATION_DEG: f64 = 53.0;

/// Initial state of `n` satellites: circular orbits, RAAN 0, argument of
/// latitude `u_i = 2π i / n` (benches/WORKLOAD.md, variant `constellation`).
pub fn initial_state(n: usize) -> Vec<f64> {
    let a = SEMI_MAJOR_AXIS;
    let speed = (MU / a).sqrt();
    let (sin_i, cos_i) = INCLINATION_DEG.to_radians().sin_cos();
    let mut x = Vec::with_capacity(STATES_PER_SAT * n);
    for i in 0..n {
        let u = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
        let (sin_u, cos_u) = u.sin_cos();
        x.extend_from_slice(&[
            a * cos_u,
            a * sin_u * cos_i,
            a * sin_u * sin_i,
            -speed * sin_u,
            speed * cos_u * cos_i,
            speed * cos_u * sin_i,
        ]);
    }
    x
}

/// Right-hand side of the whole 6N system: `dx` receives d/dt of `x`.
#[inline]
fn rhs(x: &[f64], dx: &mut [f64]) {
    for (sat, d) in x
        .chunks_exact(STATES_PER_SAT)
        .zip(dx.chunks_exact_mut(STATES_PER_SAT))
    {
        let a = j2_acceleration(&[sat[0], sat[1], sat[2]]);
        d[0] = sat[3];
        d[1] = sat[4];
        d[2] = sat[5];
        d[3] = a[0];
        d[4] = a[1];
        d[5] = a[2];
    }
}

/// Classic RK4 over the whole state vector, with scratch buffers reused
/// across steps so that the timed loop does not allocate.
pub struct Propagator {
    /// Stage input `x + c dt k`.
    stage: Vec<f64>,
    /// Current stage derivative.
    k: Vec<f64>,
    /// Running weighted sum `k1 + 2 k2 + 2 k3 + k4`.
    sum: Vec<f64>,
}

impl Propagator {
    /// Scratch space for a system of `len` states.
    pub fn new(len: usize) -> Self {
        Propagator {
            stage: vec![0.0; len],
            k: vec![0.0; len],
            sum: vec![0.0; len],
        }
    }

    /// One RK4 step of size `dt` on `x` (length must match [`Self::new`]).
    ///
    /// Each stage is evaluated over all satellites before the next one
    /// starts, i.e. RK4 is applied to the 6N vector as one system, as
    /// benches/WORKLOAD.md specifies. The weighted sum accumulates in the order
    /// k1 + 2k2 + 2k3 + k4, like the ballistic integrator.
    pub fn step(&mut self, x: &mut [f64], dt: f64) {
        let half = 0.5 * dt;
        let Propagator { stage, k, sum } = self;

        rhs(x, k); // k1
        for i in 0..x.len() {
            sum[i] = k[i];
            stage[i] = x[i] + half * k[i];
        }
        rhs(stage, k); // k2
        for i in 0..x.len() {
            sum[i] += 2.0 * k[i];
            stage[i] = x[i] + half * k[i];
        }
        rhs(stage, k); // k3
        for i in 0..x.len() {
            sum[i] += 2.0 * k[i];
            stage[i] = x[i] + dt * k[i];
        }
        rhs(stage, k); // k4
        let sixth = dt / 6.0;
        for i in 0..x.len() {
            x[i] += sixth * (sum[i] + k[i]);
        }
    }
}

/// Propagates `n` satellites for `steps` steps of [`DT`] and returns the
/// final 6N state.
pub fn propagate(n: usize, steps: usize) -> Vec<f64> {
    let mut x = initial_state(n);
    let mut propagator = Propagator::new(x.len());
    for _ in 0..steps {
        propagator.step(&mut x, DT);
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ballistic::step_count;

    /// benches/WORKLOAD.md reference for satellite 0 of N = 1 after one day, as
    /// printed there (12 significant digits).
    const REFERENCE: [f64; 6] = [
        3.75001478827e5,
        4.12181062855e6,
        5.48447250997e6,
        -7.58701544131e3,
        6.37682567620e2,
        3.18351165614e1,
    ];

    #[test]
    fn single_satellite_matches_reference_after_one_day() {
        let steps = step_count(T_FINAL, DT);
        assert_eq!(steps, 8640);
        let x = propagate(1, steps);
        // Each component must agree with the printed value to its printing
        // precision (half a unit in the 12th digit, 5e-12 relative) plus
        // 1e-12 of its vector's magnitude. The second term is round-off
        // accumulated over 8640 steps: equivalent evaluation orders of the
        // J2 formula scatter rx and vz (the components that are small against
        // |r|, |v|) by a few units in their 12th digit, ~4e-13 of |r| and
        // |v|, so the last printed digit of those two is not reproducible.
        for (lo, hi) in [(0, 3), (3, 6)] {
            let magnitude = REFERENCE[lo..hi].iter().map(|c| c * c).sum::<f64>().sqrt();
            for i in lo..hi {
                let tolerance = 5e-12 * REFERENCE[i].abs() + 1e-12 * magnitude;
                assert!(
                    (x[i] - REFERENCE[i]).abs() <= tolerance,
                    "component {i}: {:.11e} vs reference {:.11e}",
                    x[i],
                    REFERENCE[i]
                );
            }
        }
    }

    #[test]
    fn satellites_are_independent() {
        // Satellite 0 of a 4-satellite system starts like the single
        // satellite and must follow it bit for bit.
        let one = propagate(1, 50);
        let four = propagate(4, 50);
        assert_eq!(one.as_slice(), &four[..STATES_PER_SAT]);
    }

    #[test]
    fn initial_orbits_are_circular_at_500_km() {
        for sat in initial_state(7).chunks_exact(STATES_PER_SAT) {
            let r = (sat[0] * sat[0] + sat[1] * sat[1] + sat[2] * sat[2]).sqrt();
            let v = (sat[3] * sat[3] + sat[4] * sat[4] + sat[5] * sat[5]).sqrt();
            let radial_v = sat[0] * sat[3] + sat[1] * sat[4] + sat[2] * sat[5];
            assert!((r - (RE + 500e3)).abs() < 1e-6);
            assert!((v - (MU / r).sqrt()).abs() < 1e-9);
            assert!(radial_v.abs() < 1e-3);
        }
    }
}
