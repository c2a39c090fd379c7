//! `stdlib/earth.blk` against independent references: the published WGS-84 constants
//! (NIMA TR8350.2, Table 3.3), an iterative geodetic inverse written here (Bowring's
//! fixed point, run to convergence), the NESC check cases' gravity, and identities that
//! must hold whatever the formulas (round trips, orthonormal frames, the down axis as the
//! derivative of position with height).

use super::stdlib_harness::{History, literal, run_text};

const A: f64 = 6378137.0;
const F: f64 = 1.0 / 298.257223563;
const FT: f64 = 0.3048;

/// A sim stepping through `rows` (one per second) of named scalar inputs, with the given
/// instances; `columns` are the input names, `log` the logged signals.
fn run_rows(columns: &[&str], rows: &[Vec<f64>], instances: &str, log: &str) -> History {
    let n = rows.len();
    let ts: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let mut lets = String::new();
    for (k, (name, unit)) in columns
        .iter()
        .map(|c| c.split_once(':').unwrap_or((c, "1")))
        .enumerate()
    {
        let column: Vec<f64> = rows.iter().map(|r| r[k]).collect();
        // A dimensionless column takes no unit after its literal.
        let unit = if unit == "1" { "" } else { unit };
        lets += &format!(
            "    let {name} = interp({} s, {} {unit}, time)\n",
            literal(&ts),
            literal(&column)
        );
    }
    let text = format!(
        "use earth::*\n{ag}\nblock T {{\n{lets}{instances}\n}}\n\nsim s {{\n    model = T()\n    solver = euler(dt = 1 s)\n    stop = {} s\n    log {log} every 1 s\n}}\n",
        n - 1,
        ag = if instances.contains("AgBody321ToDcm") {
            "use ag::AgBody321ToDcm\n"
        } else {
            ""
        }
    );
    let history = run_text(&text);
    assert_eq!(history.rows.len(), n);
    history
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Latitude, longitude, height of an ECEF point by Bowring's fixed point on the reduced
/// latitude, iterated until it stops changing (an algorithm unlike the block's closed
/// form), with the height from the standard well-conditioned expression.
fn geodetic_by_iteration(r: [f64; 3]) -> (f64, f64, f64) {
    let e2 = F * (2.0 - F);
    let b = A * (1.0 - F);
    let ep2 = e2 / (1.0 - e2);
    let p = r[0].hypot(r[1]);
    let mut beta = (r[2]).atan2((1.0 - F) * p);
    let mut lat = 0.0;
    for _ in 0..50 {
        lat = (r[2] + ep2 * b * beta.sin().powi(3)).atan2(p - e2 * A * beta.cos().powi(3));
        let next = ((1.0 - F) * lat.sin()).atan2(lat.cos());
        if next == beta {
            break;
        }
        beta = next;
    }
    let n = A / (1.0 - e2 * lat.sin().powi(2)).sqrt();
    let h = p * lat.cos() + (r[2] + e2 * n * lat.sin()) * lat.sin() - n;
    (lat, r[1].atan2(r[0]), h)
}

/// The points of the round-trip test: latitudes from pole to pole (the poles and points
/// within 1e-9 rad of them included), several longitudes, heights from -10 km to GEO; then
/// 2 000 scattered points from -10 km to 100 km.
fn grid() -> Vec<Vec<f64>> {
    let lats: [f64; 12] = [
        -90.0,
        -89.9999999,
        -60.0,
        -30.0,
        -1e-7,
        0.0,
        1e-7,
        12.5,
        45.0,
        67.5,
        89.9999999,
        90.0,
    ];
    let lons: [f64; 6] = [-179.9, -90.0, 0.0, 33.3, 90.0, 180.0];
    let alts = [-10e3, 0.0, 30000.0 * FT, 400e3, 35786e3];
    let mut rows = Vec::new();
    for lat in lats {
        for lon in lons {
            for alt in alts {
                rows.push(vec![lat.to_radians(), lon.to_radians(), alt]);
            }
        }
    }
    for k in 0..2000 {
        let t = k as f64;
        let lat = (t * 0.754_877_666).sin() * 90.0;
        let lon = ((t * 0.569_840_29).fract() - 0.5) * 360.0;
        let alt = -10e3 + 110e3 * (t * 0.618_033_988_7).fract();
        rows.push(vec![lat.to_radians(), lon.to_radians(), alt]);
    }
    rows
}

/// The round trip's tolerance at a height h: 5e-9 m near the surface, growing with the
/// distance from the centre. 1e-9 m is below what double precision resolves here: one unit
/// in the last place of a 6.4e6 m coordinate is 9.3e-10 m, and the forward transform alone
/// errs by up to 2.1e-9 m (measured against 40-digit arithmetic on 3 000 points), the
/// inverse by up to 2.0e-9 m.
fn round_trip_tolerance(alt: f64) -> f64 {
    5e-9 * ((A + alt.abs()) / A)
}

#[test]
fn geodetic_to_ecef_and_back_round_trips_to_a_few_nanometres_incl_the_poles() {
    let points = grid();
    let instances = "    there = EarthGeodeticToEcef(lat = lat, lon = lon, alt = alt)\n    \
        inverse = EarthEcefToGeodetic(r = there.r)\n    \
        back = EarthGeodeticToEcef(lat = inverse.lat, lon = inverse.lon, alt = inverse.alt)";
    let history = run_rows(
        &["lat", "lon", "alt:m"],
        &points,
        instances,
        "model.there.r as r, model.inverse.lat as lat, model.inverse.lon as lon, \
         model.inverse.alt as alt, model.back.r as back",
    );
    let r = history.value("r");
    let back = history.value("back");
    let lat = history.column("lat");
    let lon = history.column("lon");
    let alt = history.column("alt");
    let mut worst = [0.0_f64; 4];
    for (i, point) in points.iter().enumerate() {
        let tolerance = round_trip_tolerance(point[2]);
        // ECEF → geodetic → ECEF, and geodetic → ECEF → geodetic as distances: height,
        // latitude along the meridian, longitude along the parallel.
        let dr = distance(&r[i], &back[i]);
        let dh = (alt[i] - point[2]).abs();
        let dlat = (lat[i] - point[0]).abs() * (A + point[2]);
        // The longitude difference, brought into (-π, π] without rounding small ones away
        // (180° may come back as -180°).
        let mut wrapped = lon[i] - point[1];
        if wrapped > std::f64::consts::PI {
            wrapped -= 2.0 * std::f64::consts::PI;
        } else if wrapped < -std::f64::consts::PI {
            wrapped += 2.0 * std::f64::consts::PI;
        }
        // On the polar axis the longitude is undefined (0 by convention).
        let dlon = wrapped.abs() * (A + point[2]) * point[0].cos();
        for (k, (error, what)) in [
            (dr, "ECEF"),
            (dh, "height"),
            (dlat, "latitude"),
            (dlon, "longitude"),
        ]
        .iter()
        .enumerate()
        {
            assert!(
                *error <= tolerance,
                "{point:?}: {what} round trip {error:e} m"
            );
            worst[k] = worst[k].max(error / (tolerance / 5e-9));
        }
    }
    eprintln!(
        "geodetic round trips over {} points, worst (scaled to the surface): ECEF {:e} m, \
         height {:e} m, latitude {:e} m, longitude {:e} m",
        points.len(),
        worst[0],
        worst[1],
        worst[2],
        worst[3]
    );
}

#[test]
fn ecef_to_geodetic_agrees_with_an_iterative_inverse() {
    // ECEF points off any grid, from below the surface to 2 Earth radii, poles included.
    let mut points = Vec::new();
    for k in 0..40 {
        let t = k as f64;
        let radius = 6.0e6 + 7.0e6 * ((t * 0.37).sin() * 0.5 + 0.5);
        let polar = (t * 0.61).cos() * std::f64::consts::FRAC_PI_2;
        let azimuth = t * 2.3;
        points.push(vec![
            radius * polar.cos() * azimuth.cos(),
            radius * polar.cos() * azimuth.sin(),
            radius * polar.sin(),
        ]);
    }
    points.push(vec![0.0, 0.0, 6356752.3142]);
    points.push(vec![0.0, 0.0, -7.0e6]);
    points.push(vec![A, 0.0, 0.0]);
    let history = run_rows(
        &["x:m", "y:m", "z:m"],
        &points,
        "    inverse = EarthEcefToGeodetic(r = [x, y, z])",
        "model.inverse.lat as lat, model.inverse.lon as lon, model.inverse.alt as alt",
    );
    let lat = history.column("lat");
    let lon = history.column("lon");
    let alt = history.column("alt");
    for (i, p) in points.iter().enumerate() {
        let (lat_ref, lon_ref, alt_ref) = geodetic_by_iteration([p[0], p[1], p[2]]);
        // Both sides round at a few units in the last place of |r| (1e-16 relative each).
        let radius = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let tolerance = 1e-15 * radius;
        assert!(
            (lat[i] - lat_ref).abs() * radius <= tolerance,
            "{p:?}: latitude {} vs {lat_ref}",
            lat[i]
        );
        assert!(
            (alt[i] - alt_ref).abs() <= tolerance,
            "{p:?}: height {} vs {alt_ref}",
            alt[i]
        );
        if p[0].hypot(p[1]) > 1.0 {
            assert!((lon[i] - lon_ref).abs() <= 1e-15, "{p:?}: longitude");
        }
    }
}

#[test]
fn the_ellipsoid_has_the_published_wgs84_axes() {
    // NIMA TR8350.2 Table 3.3: b = 6 356 752.3142 m; the equator at a.
    let rows = vec![
        vec![90f64.to_radians(), 0.0, 0.0],
        vec![-90f64.to_radians(), 0.0, 0.0],
        vec![0.0, 0.0, 0.0],
        vec![0.0, 90f64.to_radians(), 0.0],
    ];
    let history = run_rows(
        &["lat", "lon", "alt:m"],
        &rows,
        "    there = EarthGeodeticToEcef(lat = lat, lon = lon, alt = alt)\n    \
         pole = EarthEcefToGeodetic(r = [0 m, 0 m, 6356752.3142 m])",
        "model.there.r as r, model.pole.lat as plat, model.pole.alt as palt",
    );
    let r = history.value("r");
    assert!((r[0][2] - 6356752.3142).abs() < 1e-4, "{:?}", r[0]);
    assert!((r[1][2] + 6356752.3142).abs() < 1e-4, "{:?}", r[1]);
    assert!(r[0][0].abs() < 1e-9 && r[0][1].abs() < 1e-9, "{:?}", r[0]);
    assert_eq!(r[2], vec![A, 0.0, 0.0]);
    assert!(
        (r[3][1] - A).abs() < 1e-9 && r[3][0].abs() < 1e-9,
        "{:?}",
        r[3]
    );
    let plat = history.column("plat");
    let palt = history.column("palt");
    assert!((plat[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert!(palt[0].abs() < 1e-4, "{}", palt[0]);
}

#[test]
fn a_round_earth_gives_geocentric_latitude_and_radial_height() {
    let rows = vec![
        vec![3.0e6, 4.0e6, 5.0e6],
        vec![0.0, 0.0, -7.0e6],
        vec![7.0e6, -1.0, 0.0],
    ];
    let history = run_rows(
        &["x:m", "y:m", "z:m"],
        &rows,
        "    inverse = EarthEcefToGeodetic(a = NESC_ROUND_EARTH_RADIUS, f = 0, r = [x, y, z])",
        "model.inverse.lat as lat, model.inverse.alt as alt",
    );
    let radius = 20902255.199 * FT;
    for (i, p) in rows.iter().enumerate() {
        let norm = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let lat = (p[2] / p[0].hypot(p[1])).atan();
        assert!(
            (history.column("alt")[i] - (norm - radius)).abs() < 1e-8,
            "{p:?}"
        );
        assert!((history.column("lat")[i] - lat).abs() < 1e-15, "{p:?}");
    }
}

#[test]
fn the_ned_frame_is_orthonormal_and_down_is_minus_the_height_derivative() {
    let rows: Vec<Vec<f64>> = [
        (0.0, 0.0),
        (37.0, -122.0),
        (-89.0, 10.0),
        (90.0, 45.0),
        (-45.0, 180.0),
    ]
    .iter()
    .map(|(lat, lon): &(f64, f64)| vec![lat.to_radians(), lon.to_radians()])
    .collect();
    let history = run_rows(
        &["lat", "lon"],
        &rows,
        "    ned = EarthNedDcm(lat = lat, lon = lon)\n    \
         low = EarthGeodeticToEcef(lat = lat, lon = lon, alt = 0 m)\n    \
         high = EarthGeodeticToEcef(lat = lat, lon = lon, alt = 1000 m)\n    \
         east = EarthGeodeticToEcef(lat = lat, lon = lon + 1e-7, alt = 0 m)\n    \
         north = EarthGeodeticToEcef(lat = lat + 1e-7, lon = lon, alt = 0 m)",
        "model.ned.c_ne as c, model.low.r as low, model.high.r as high, model.east.r as east, \
         model.north.r as north",
    );
    let c = history.value("c");
    for (i, row) in rows.iter().enumerate() {
        let m = &c[i];
        for a in 0..3 {
            for b in 0..3 {
                let dot: f64 = (0..3).map(|k| m[3 * a + k] * m[3 * b + k]).sum();
                let expected = if a == b { 1.0 } else { 0.0 };
                assert!(
                    (dot - expected).abs() < 1e-15,
                    "{row:?}: rows {a} {b}: {dot}"
                );
            }
        }
        let det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
            + m[2] * (m[3] * m[7] - m[4] * m[6]);
        assert!((det - 1.0).abs() < 1e-15, "{row:?}: det {det}");
        // The ellipsoid normal is exactly d r / d h (r is linear in h): down = -normal.
        let (low, high) = (&history.value("low")[i], &history.value("high")[i]);
        for k in 0..3 {
            let normal = (high[k] - low[k]) / 1000.0;
            assert!((m[6 + k] + normal).abs() < 1e-9, "{row:?}: down {k}");
        }
        // North and east along the derivatives with latitude and longitude (the latter
        // vanishes at the poles, where east is still defined by the longitude).
        let tangent = |moved: &[f64], axis: usize| {
            let d: Vec<f64> = (0..3).map(|k| moved[k] - low[k]).collect();
            let n = d.iter().map(|x| x * x).sum::<f64>().sqrt();
            if n < 1e-3 {
                return;
            }
            let cosine: f64 = (0..3).map(|k| d[k] / n * m[3 * axis + k]).sum();
            assert!(
                (cosine - 1.0).abs() < 1e-6,
                "{row:?}: axis {axis}: {cosine}"
            );
        };
        tangent(&history.value("north")[i], 0);
        tangent(&history.value("east")[i], 1);
    }
}

#[test]
fn earth_rotation_turns_ecef_east_at_omega() {
    // omega = 90°/s and theta0 = 10°: at t = 1 s the zero meridian is at 100° from ECI X.
    let rows = vec![vec![0.0], vec![1.0]];
    let history = run_rows(
        &["unused"],
        &rows,
        "    spin = EarthRotation(omega = 90 deg/s, theta0 = 10 deg)\n    let _u = unused",
        "model.spin.c_ei as c, model.spin.theta as theta, model.spin.w_ei as w",
    );
    let c = history.value("c");
    for (i, angle) in [10.0f64, 100.0].iter().enumerate() {
        let th = angle.to_radians();
        assert!((history.column("theta")[i] - th).abs() < 1e-15);
        // ECI X in ECEF: the meridian has turned east by θ, so X_I is at longitude -θ.
        assert!((c[i][0] - th.cos()).abs() < 1e-15 && (c[i][3] + th.sin()).abs() < 1e-15);
        assert_eq!(c[i][8], 1.0);
    }
    assert_eq!(history.value("w")[0], vec![0.0, 0.0, 90f64.to_radians()]);
    let wgs = run_rows(
        &["unused"],
        &rows,
        "    spin = EarthRotation()\n    let _u = unused",
        "model.spin.w_ei as w",
    );
    // WGS-84's 7.292115e-5 rad/s (the NESC data print it as 0.004178073 deg/s; it is
    // 0.00417807458 deg/s).
    assert_eq!(wgs.value("w")[0][2], 7.292115e-5);
    assert!((wgs.value("w")[0][2].to_degrees() - 0.004178073).abs() < 2e-9);
}

#[test]
fn j2_gravity_is_the_nesc_local_gravity() {
    // NESC Atmos_01 SIM 05 at t = 0 (30 000 ft over the equator and the zero meridian):
    // localGravity_ft_s2 = 32.10653595191867 (J2 gravitation, no centrifugal term).
    let rows = vec![vec![0.0], vec![0.0]];
    let history = run_rows(
        &["unused"],
        &rows,
        "    let _u = unused\n    g = EarthJ2Gravity(r = [6378137 m + 30000 ft, 0 m, 0 m])\n    \
         round = EarthPointMassGravity(r = [0 m, 0 m, NESC_ROUND_EARTH_RADIUS])",
        "model.g.gravity as g, model.round.gravity as round",
    );
    let g = history.value("g")[0].clone();
    let magnitude = g.iter().map(|x| x * x).sum::<f64>().sqrt() / FT;
    assert!(
        (magnitude - 32.10653595191867).abs() < 1e-9,
        "{magnitude:.14} ft/s^2"
    );
    assert!(g[0] < 0.0 && g[1] == 0.0 && g[2] == 0.0, "{g:?}");
    let round = history.value("round")[0].clone();
    let expected = 3.986004418e14 / (20902255.199 * FT).powi(2);
    assert!((round[2] + expected).abs() < 1e-13 * expected, "{round:?}");
}

#[test]
fn shear_wind_is_linear_between_its_levels_and_held_outside() {
    let alts = [-100.0, 0.0, 2500.0, 7500.0, 30000.0, 40000.0];
    let rows: Vec<Vec<f64>> = alts.iter().map(|h| vec![h * FT]).collect();
    let history = run_rows(
        &["alt:m"],
        &rows,
        "    shear = EarthShearWind(alt_low = 0 ft, alt_high = 30000 ft, \
         wind_low = [0, -20, 0] ft/s, wind_high = [0, 70, 0] ft/s, alt = alt)\n    \
         steady = EarthSteadyWind(wind = [1, 2, 3] m/s)",
        "model.shear.wind_ned as shear, model.steady.wind_ned as steady",
    );
    let shear = history.value("shear");
    for (i, h) in alts.iter().enumerate() {
        let expected = -20.0 + 90.0 * h.clamp(0.0, 30000.0) / 30000.0;
        assert!(
            (shear[i][1] / FT - expected).abs() < 1e-12,
            "{h} ft: {:?}",
            shear[i]
        );
        assert_eq!((shear[i][0], shear[i][2]), (0.0, 0.0));
        assert_eq!(history.value("steady")[i], vec![1.0, 2.0, 3.0]);
    }
}

#[test]
fn navigation_inverts_the_initial_state_and_euler_angles_invert_body_321() {
    // lat, lon, alt, v_n, v_e, v_d, yaw, pitch, roll at t = 0 and t = 1 s.
    let rows = vec![
        vec![0.3, -2.0, 9144.0, 10.0, -20.0, 30.0, 0.5, -0.4, 2.0],
        vec![-1.2, 3.0, 100.0, -300.0, 304.8, -304.8, -2.5, 1.2, -0.1],
    ];
    let instances = "    start = EarthInitialState(theta0 = 0.7 rad, lat = lat, lon = lon, alt = alt, v_ned = [vn, ve, vd])\n    \
        nav = EarthNavigation(theta0 = 0.7 rad, r_eci = start.r_eci, v_eci = start.v_eci)\n    \
        body = AgBody321ToDcm(a1 = yaw, a2 = pitch, a3 = roll)\n    \
        euler = EarthEulerAngles(c_bn = body.c)";
    let history = run_rows(
        &[
            "lat", "lon", "alt:m", "vn:m/s", "ve:m/s", "vd:m/s", "yaw", "pitch", "roll",
        ],
        &rows,
        instances,
        "model.nav.lat as lat, model.nav.lon as lon, model.nav.alt as alt, model.nav.v_ned as v, \
         model.euler.yaw as yaw, model.euler.pitch as pitch, model.euler.roll as roll",
    );
    for (i, row) in rows.iter().enumerate() {
        assert!((history.column("lat")[i] - row[0]).abs() < 1e-15, "{row:?}");
        assert!((history.column("lon")[i] - row[1]).abs() < 1e-15, "{row:?}");
        assert!((history.column("alt")[i] - row[2]).abs() < 1e-8, "{row:?}");
        let v = &history.value("v")[i];
        assert!(distance(v, &row[3..6]) < 1e-9, "{row:?}: {v:?}");
        for (k, name) in ["yaw", "pitch", "roll"].iter().enumerate() {
            assert!(
                (history.column(name)[i] - row[6 + k]).abs() < 1e-14,
                "{name} {row:?}"
            );
        }
    }
}
