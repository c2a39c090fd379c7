//! US Standard Atmosphere 1976 density table and its lookup (benches/WORKLOAD.md,
//! "Right-hand side" item 3 and "Density table").

/// Breakpoints of the density table: (geometric altitude in km, density in
/// kg/m^3), copied from the "Density table" section of benches/WORKLOAD.md
/// (`ussa1976` 0.3.4, rounded to 7 significant digits).
const TABLE_KM: [(f64, f64); 109] = [
    (0.0, 1.225000e+00),
    (1.0, 1.111660e+00),
    (2.0, 1.006554e+00),
    (3.0, 9.092544e-01),
    (4.0, 8.193467e-01),
    (5.0, 7.364287e-01),
    (6.0, 6.601113e-01),
    (7.0, 5.900184e-01),
    (8.0, 5.257860e-01),
    (9.0, 4.670629e-01),
    (10.0, 4.135103e-01),
    (11.0, 3.648014e-01),
    (12.0, 3.119380e-01),
    (13.0, 2.665959e-01),
    (14.0, 2.278559e-01),
    (15.0, 1.947549e-01),
    (16.0, 1.664707e-01),
    (17.0, 1.423012e-01),
    (18.0, 1.216469e-01),
    (19.0, 1.039955e-01),
    (20.0, 8.890977e-02),
    (21.0, 7.571473e-02),
    (22.0, 6.450971e-02),
    (23.0, 5.500559e-02),
    (24.0, 4.693777e-02),
    (25.0, 4.008379e-02),
    (26.0, 3.425649e-02),
    (27.0, 2.929825e-02),
    (28.0, 2.507622e-02),
    (29.0, 2.147837e-02),
    (30.0, 1.841012e-02),
    (31.0, 1.579155e-02),
    (32.0, 1.355511e-02),
    (33.0, 1.157300e-02),
    (34.0, 9.887368e-03),
    (35.0, 8.463344e-03),
    (36.0, 7.257891e-03),
    (37.0, 6.235441e-03),
    (38.0, 5.366536e-03),
    (39.0, 4.626724e-03),
    (40.0, 3.995661e-03),
    (41.0, 3.456392e-03),
    (42.0, 2.994751e-03),
    (43.0, 2.598882e-03),
    (44.0, 2.258840e-03),
    (45.0, 1.966271e-03),
    (46.0, 1.714139e-03),
    (47.0, 1.496513e-03),
    (48.0, 1.316693e-03),
    (49.0, 1.162766e-03),
    (50.0, 1.026873e-03),
    (51.0, 9.068966e-04),
    (52.0, 8.056117e-04),
    (53.0, 7.179031e-04),
    (54.0, 6.390005e-04),
    (55.0, 5.680956e-04),
    (56.0, 5.044474e-04),
    (57.0, 4.473767e-04),
    (58.0, 3.962619e-04),
    (59.0, 3.505347e-04),
    (60.0, 3.096758e-04),
    (61.0, 2.732111e-04),
    (62.0, 2.407084e-04),
    (63.0, 2.117739e-04),
    (64.0, 1.860493e-04),
    (65.0, 1.632087e-04),
    (66.0, 1.429565e-04),
    (67.0, 1.250241e-04),
    (68.0, 1.091684e-04),
    (69.0, 9.516940e-05),
    (70.0, 8.282800e-05),
    (71.0, 7.196458e-05),
    (72.0, 6.237268e-05),
    (73.0, 5.382344e-05),
    (74.0, 4.638487e-05),
    (75.0, 3.992074e-05),
    (76.0, 3.431052e-05),
    (77.0, 2.944772e-05),
    (78.0, 2.523829e-05),
    (79.0, 2.159934e-05),
    (80.0, 1.845786e-05),
    (81.0, 1.574962e-05),
    (82.0, 1.341819e-05),
    (83.0, 1.141404e-05),
    (84.0, 9.693778e-06),
    (85.0, 8.219419e-06),
    (86.0, 6.957754e-06),
    (90.0, 3.416449e-06),
    (95.0, 1.393974e-06),
    (100.0, 5.612265e-07),
    (110.0, 9.749094e-08),
    (120.0, 2.239309e-08),
    (130.0, 8.238747e-09),
    (140.0, 3.882529e-09),
    (150.0, 2.109212e-09),
    (160.0, 1.256808e-09),
    (180.0, 5.321559e-10),
    (200.0, 2.616934e-10),
    (250.0, 6.334436e-11),
    (300.0, 2.018564e-11),
    (350.0, 7.439394e-12),
    (400.0, 2.984289e-12),
    (450.0, 1.263132e-12),
    (500.0, 5.562978e-13),
    (600.0, 1.206530e-13),
    (700.0, 3.215630e-14),
    (800.0, 1.167072e-14),
    (900.0, 5.823911e-15),
    (1000.0, 3.571862e-15),
];

/// Number of breakpoints in the table.
const LEN: usize = TABLE_KM.len();

/// Breakpoint altitudes converted to metres once, at compile time, so the
/// lookup interpolates in the same unit as `h` (no per-call scaling).
const ALT_M: [f64; LEN] = {
    let mut alt = [0.0; LEN];
    let mut i = 0;
    while i < LEN {
        alt[i] = TABLE_KM[i].0 * 1000.0;
        i += 1;
    }
    alt
};

/// Breakpoint densities, kg/m^3, in the same order as [`ALT_M`].
const RHO: [f64; LEN] = {
    let mut rho = [0.0; LEN];
    let mut i = 0;
    while i < LEN {
        rho[i] = TABLE_KM[i].1;
        i += 1;
    }
    rho
};

/// The table is spaced every 1 km from 0 to this altitude (index = km), which
/// lets the lookup compute the interval directly instead of searching.
const UNIFORM_TOP_M: f64 = 86_000.0;

/// Air density (kg/m^3) at geometric altitude `h` (m).
///
/// Linear interpolation *in density* (not in log density) between the table
/// breakpoints; below 0 m the sea-level value 1.225 is returned and above
/// 1000 km the 1000 km value (benches/WORKLOAD.md item 3: clamping, not
/// extrapolation — the 60 s trajectory ends about 2.5 km below h = 0).
pub fn density(h: f64) -> f64 {
    if h <= ALT_M[0] {
        return RHO[0];
    }
    if h >= ALT_M[LEN - 1] {
        return RHO[LEN - 1];
    }
    // `lo` is the index of the last breakpoint <= h, so `lo + 1 < LEN`.
    let lo = if h < UNIFORM_TOP_M {
        // h / 1000 can round up to the next integer just below a breakpoint;
        // step back in that case so that ALT_M[lo] <= h always holds.
        let guess = (h / 1000.0) as usize;
        if ALT_M[guess] > h { guess - 1 } else { guess }
    } else {
        ALT_M.partition_point(|&alt| alt <= h) - 1
    };
    let (h0, h1) = (ALT_M[lo], ALT_M[lo + 1]);
    let (rho0, rho1) = (RHO[lo], RHO[lo + 1]);
    rho0 + (rho1 - rho0) * ((h - h0) / (h1 - h0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn breakpoints_are_strictly_increasing() {
        assert!(ALT_M.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(ALT_M[86], UNIFORM_TOP_M);
        assert_eq!(ALT_M[LEN - 1], 1.0e6);
    }

    #[test]
    fn reproduces_every_breakpoint() {
        for (alt, rho) in ALT_M.iter().zip(RHO.iter()) {
            assert_eq!(density(*alt), *rho, "at h = {alt} m");
        }
    }

    #[test]
    fn interpolates_linearly_in_density() {
        let mid = density(2500.0);
        let expected = 0.5 * (1.006554 + 9.092544e-1);
        assert!((mid - expected).abs() < 1e-15, "{mid} vs {expected}");
        // Non-uniform part of the table (search path): 95 km .. 100 km.
        let q = density(96_250.0);
        let expected = 1.393974e-6 + 0.25 * (5.612265e-7 - 1.393974e-6);
        assert!((q - expected).abs() < 1e-20, "{q} vs {expected}");
    }

    #[test]
    fn just_below_a_breakpoint_stays_in_lower_interval() {
        let h = f64::from_bits(3000.0_f64.to_bits() - 1);
        let rho = density(h);
        assert!((rho - 9.092544e-1).abs() < 1e-15);
        assert!(rho >= 9.092544e-1);
    }

    #[test]
    fn clamps_outside_the_table() {
        assert_eq!(density(-2500.0), 1.225);
        assert_eq!(density(0.0), 1.225);
        assert_eq!(density(2.0e6), 3.571862e-15);
    }
}
