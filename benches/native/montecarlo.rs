//! Variant `montecarlo` (benches/WORKLOAD.md): M runs of the ballistic workload with
//! perturbed initial velocity, split across threads.

use crate::ballistic::{self, DT, Vehicle};
use crate::linalg::Vec3;

/// Default seed of benches/WORKLOAD.md's reference.
pub const DEFAULT_SEED: u64 = 42;

/// Default number of runs M.
pub const DEFAULT_RUNS: usize = 1000;

/// Default run length, s (10 000 steps: the body stays above ground).
pub const T_FINAL: f64 = 10.0;

/// Standard deviation of each initial-velocity perturbation component, m/s.
const SIGMA_V: f64 = 3.0;

/// Multiplier that decorrelates the per-run generator states (benches/WORKLOAD.md).
const RUN_STRIDE: u64 = 0xD1B5_4A32_D192_ED03;

/// SplitMix64 pseudo-random generator, exactly as benches/WORKLOAD.md specifies.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// Generator with the given initial state.
    pub fn new(state: u64) -> Self {
        SplitMix64 { state }
    }

    /// Next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform deviate in (0, 1]: `((next >> 11) + 1) 2^-53`; never zero, so
    /// `ln u` in Box–Muller is always finite.
    pub fn next_uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The three standard normal deviates (n0, n1, n2) of run `run`: Box–Muller
/// on (u1, u2) gives n0 (cos) and n1 (sin); on (u3, u4) it gives n2 (cos).
pub fn normals(seed: u64, run: u64) -> Vec3 {
    let mut rng = SplitMix64::new(seed ^ run.wrapping_mul(RUN_STRIDE));
    let tau = 2.0 * std::f64::consts::PI;
    let (u1, u2) = (rng.next_uniform(), rng.next_uniform());
    let (u3, u4) = (rng.next_uniform(), rng.next_uniform());
    let radius_a = (-2.0 * u1.ln()).sqrt();
    let radius_b = (-2.0 * u3.ln()).sqrt();
    [
        radius_a * (tau * u2).cos(),
        radius_a * (tau * u2).sin(),
        radius_b * (tau * u4).cos(),
    ]
}

/// Final position of run `run`: the ballistic workload with v0 perturbed by
/// `3 (n0, n1, n2)` m/s, recording every 100 steps like the nominal run.
fn final_position(seed: u64, run: u64, steps: usize, vehicle: &Vehicle) -> Vec3 {
    let mut x0 = ballistic::initial_state();
    let n = normals(seed, run);
    for axis in 0..3 {
        x0[3 + axis] += SIGMA_V * n[axis];
    }
    let rows = ballistic::simulate(&x0, steps, DT, vehicle);
    // `simulate` always records at least the t = 0 row.
    let last = rows.last().map_or(x0, ballistic::row_state);
    [last[0], last[1], last[2]]
}

/// Runs `runs` perturbed simulations of `t_final` seconds on `jobs` threads
/// and returns the final positions in run order (independent of `jobs`).
pub fn run_all(runs: usize, jobs: usize, seed: u64, t_final: f64) -> Vec<Vec3> {
    let steps = ballistic::step_count(t_final, DT);
    let vehicle = Vehicle::reference();
    let jobs = jobs.clamp(1, runs.max(1));
    // Contiguous chunks whose sizes differ by at most one.
    let (base, extra) = (runs / jobs, runs % jobs);
    let mut bounds = Vec::with_capacity(jobs);
    let mut start = 0;
    for j in 0..jobs {
        let len = base + usize::from(j < extra);
        bounds.push(start..start + len);
        start += len;
    }
    std::thread::scope(|scope| {
        let handles: Vec<_> = bounds
            .into_iter()
            .map(|range| {
                let vehicle = &vehicle;
                scope.spawn(move || {
                    range
                        .map(|i| final_position(seed, i as u64, steps, vehicle))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

/// Mean and sample standard deviation (divisor M - 1) of each coordinate.
pub fn mean_and_std(points: &[Vec3]) -> (Vec3, Vec3) {
    let m = points.len() as f64;
    let mut mean = [0.0; 3];
    for p in points {
        for axis in 0..3 {
            mean[axis] += p[axis];
        }
    }
    mean = mean.map(|s| s / m);
    let mut var = [0.0; 3];
    for p in points {
        for axis in 0..3 {
            let d = p[axis] - mean[axis];
            var[axis] += d * d;
        }
    }
    let std = var.map(|s| (s / (m - 1.0)).sqrt());
    (mean, std)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_published_sequence() {
        // First outputs of SplitMix64 from state 0 (Vigna's reference code).
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(rng.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn uniform_is_in_open_closed_unit_interval() {
        let mut rng = SplitMix64::new(7);
        for _ in 0..10_000 {
            let u = rng.next_uniform();
            assert!(u > 0.0 && u <= 1.0);
        }
    }

    #[test]
    fn split_across_threads_does_not_change_results() {
        let one = run_all(5, 1, DEFAULT_SEED, 0.5);
        let three = run_all(5, 3, DEFAULT_SEED, 0.5);
        assert_eq!(one, three);
        assert_eq!(run_all(2, 8, DEFAULT_SEED, 0.1).len(), 2);
    }

    #[test]
    fn matches_reference_statistics_for_seed_42() {
        let finals = run_all(DEFAULT_RUNS, 2, DEFAULT_SEED, T_FINAL);
        let (mean, std) = mean_and_std(&finals);
        let printed: Vec<String> = mean
            .iter()
            .chain(&std)
            .map(|v| format!("{v:.11e}"))
            .collect();
        let reference = [
            "6.38100502775e6",
            "-1.29276573432e0",
            "3.73910780235e3",
            "2.71541370639e1",
            "2.76575370922e1",
            "2.61436470001e1",
        ];
        assert_eq!(printed, reference);
    }
}
