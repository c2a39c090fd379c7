//! The ten NASA NESC atmospheric check cases (`examples/nesc/atmos_NN.blk`) run through the
//! real binary (`blk run … -o`), read back from the CSV it writes.
//!
//! Names and units: NASA's column names end in their unit (`altitudeMsl_ft`,
//! `feVelocity_ft_s_X`, `eulerAngle_deg_Yaw`, `bodyAngularRateWrtEi_deg_s_Roll`,
//! `latitude_deg`); `blk run` writes `name [unit]`. The test requires each header to be
//! exactly the NASA name followed by the blk unit its suffix names (`_ft` → `[ft]`,
//! `_ft_s` → `[ft/s]`, `_deg` → `[deg]`, `_deg_s` → `[deg/s]`), so that the numbers are in
//! the same units and are compared as they are. blk's time column is `t [s]`, NASA's `time`.
//!
//! Cases 1, 2, 3, 6 and 9 have NASA reference trajectories (`tests/fixtures/nesc/`): every
//! logged value must lie inside the envelope of the reference simulations at its time
//! (their min and max), widened on each side by 10 % of the envelope's width plus an
//! absolute floor per unit: 0.01 ft, 0.001 ft/s, 0.001 deg (Euler angles), 0.001 deg/s and
//! 1e-7 deg (latitude and longitude, about 0.04 ft). Euler angles are compared modulo 360°
//! (relative to the first reference simulation that logs them), since yaw and roll wrap at ±180°.
//!
//! Every case (with or without reference data) must also be physically sane: finite values
//! at the 301 instants 0, 0.1, …, 30 s; the Jacobi energy `½|v_rel|² - U - ½ω²(x² + y²)`
//! (the energy in the Earth-fixed frame, computed here from the logged latitude, longitude,
//! height and NED velocity with this file's own ellipsoid and J2 formulas) conserved where
//! there is no drag and never increasing in still air with drag; the torque-free brick
//! conserves its rotational kinetic energy; dropped bodies fall monotonically; winds drag
//! the sphere toward their speed.

use super::support::blk;

const FT: f64 = 0.3048;
const GM: f64 = 3.986004418e14;
const J2: f64 = 1.08262982e-3;
const A: f64 = 6378137.0;
const F: f64 = 1.0 / 298.257223563;
const OMEGA: f64 = 7.292115e-5;
const ROUND_RADIUS: f64 = 20902255.199 * FT;

/// The logged columns, in order, as NASA names them.
const COLUMNS: [&str; 12] = [
    "altitudeMsl_ft",
    "feVelocity_ft_s_X",
    "feVelocity_ft_s_Y",
    "feVelocity_ft_s_Z",
    "eulerAngle_deg_Yaw",
    "eulerAngle_deg_Pitch",
    "eulerAngle_deg_Roll",
    "bodyAngularRateWrtEi_deg_s_Roll",
    "bodyAngularRateWrtEi_deg_s_Pitch",
    "bodyAngularRateWrtEi_deg_s_Yaw",
    "latitude_deg",
    "longitude_deg",
];

/// The blk unit a NASA column name's suffix names.
fn unit_of(name: &str) -> &'static str {
    if name.contains("_ft_s_") {
        "ft/s"
    } else if name.contains("_deg_s_") {
        "deg/s"
    } else if name.contains("_deg") {
        "deg"
    } else if name.ends_with("_ft") {
        "ft"
    } else {
        panic!("no unit suffix in {name}")
    }
}

/// The absolute floor of the envelope's widening for a column.
fn floor_of(name: &str) -> f64 {
    match (name, unit_of(name)) {
        ("latitude_deg" | "longitude_deg", _) => 1e-7,
        (_, "ft") => 0.01,
        // ft/s, deg (Euler angles) and deg/s.
        _ => 0.001,
    }
}

fn is_angle(name: &str) -> bool {
    name.starts_with("eulerAngle")
}

/// A CSV as a header and rows of numbers, `#` lines skipped.
fn read_csv(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| {
                    c.trim()
                        .parse::<f64>()
                        .unwrap_or_else(|_| panic!("`{c}` in {l}"))
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// One run of a case, by NASA column name.
struct Trajectory {
    time: Vec<f64>,
    columns: Vec<Vec<f64>>,
}

impl Trajectory {
    fn get(&self, name: &str) -> &[f64] {
        let i = COLUMNS
            .iter()
            .position(|c| *c == name)
            .expect("a NESC column");
        &self.columns[i]
    }
}

/// Run `examples/nesc/atmos_NN.blk` and read its CSV (`target/nesc/TAG_atmos_NN.csv`: the
/// tests run in parallel), checking the header.
fn run_case(case: u32, tag: &str) -> Trajectory {
    let out = format!("target/nesc/{tag}_atmos_{case:02}.csv");
    std::fs::create_dir_all(concat!(env!("CARGO_MANIFEST_DIR"), "/target/nesc"))
        .expect("target/nesc");
    let (code, _, stderr) = blk(&[
        "run",
        &format!("examples/nesc/atmos_{case:02}.blk"),
        "-o",
        &out,
    ]);
    assert_eq!(code, 0, "case {case}: {stderr}");
    let text =
        std::fs::read_to_string(format!("{}/{out}", env!("CARGO_MANIFEST_DIR"))).expect("the CSV");
    let (header, rows) = read_csv(&text);
    let mut expected = vec!["t [s]".to_string()];
    expected.extend(COLUMNS.iter().map(|c| format!("{c} [{}]", unit_of(c))));
    assert_eq!(header, expected, "case {case}: header");
    assert_eq!(rows.len(), 301, "case {case}: rows");
    for (i, row) in rows.iter().enumerate() {
        assert!(
            (row[0] - i as f64 * 0.1).abs() < 1e-9,
            "case {case}: time {}",
            row[0]
        );
        assert!(row.iter().all(|v| v.is_finite()), "case {case}: {row:?}");
    }
    Trajectory {
        time: rows.iter().map(|r| r[0]).collect(),
        columns: (1..=COLUMNS.len())
            .map(|k| rows.iter().map(|r| r[k]).collect())
            .collect(),
    }
}

/// One reference simulation: its times and the columns it has.
struct Reference {
    time: Vec<f64>,
    columns: Vec<Option<Vec<f64>>>,
}

/// The reference simulations of a case.
fn references(case: u32) -> Vec<Reference> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/nesc");
    let prefix = format!("Atmos_{case:02}_");
    let folder = std::fs::read_dir(&root)
        .expect("tests/fixtures/nesc")
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&prefix))
        })
        .expect("the case's folder");
    let mut files: Vec<_> = std::fs::read_dir(folder)
        .expect("its files")
        .flatten()
        .map(|e| e.path())
        .collect();
    files.sort();
    files
        .iter()
        .map(|file| {
            let (header, rows) = read_csv(&std::fs::read_to_string(file).expect("a reference"));
            // Not every simulation logged every column (Atmos_01 SIM 03 has no Euler
            // angles): a missing column leaves that simulation out of that envelope.
            let index = |name: &str| header.iter().position(|h| h == name);
            let time = index("time").expect("a time column");
            Reference {
                time: rows.iter().map(|r| r[time]).collect(),
                columns: COLUMNS
                    .iter()
                    .map(|c| index(c).map(|k| rows.iter().map(|r| r[k]).collect()))
                    .collect(),
            }
        })
        .collect()
}

/// An angle difference in (-180, 180].
fn wrap(degrees: f64) -> f64 {
    let w = (degrees + 180.0).rem_euclid(360.0) - 180.0;
    if w == -180.0 { 180.0 } else { w }
}

/// The worst use of the allowed widening over a case: 0 inside the raw envelope, 1 at the
/// edge of the widened one; with the column and time where it happens.
struct Worst {
    ratio: f64,
    column: &'static str,
    time: f64,
    inside_raw: usize,
    total: usize,
}

fn compare_with_envelope(case: u32, ours: &Trajectory, refs: &[Reference]) -> Worst {
    let mut worst = Worst {
        ratio: 0.0,
        column: "",
        time: 0.0,
        inside_raw: 0,
        total: 0,
    };
    for reference in refs {
        assert_eq!(
            reference.time.len(),
            ours.time.len(),
            "case {case}: reference rows"
        );
    }
    for (k, name) in COLUMNS.iter().enumerate() {
        for i in 0..ours.time.len() {
            for reference in refs {
                assert!(
                    (reference.time[i] - ours.time[i]).abs() < 1e-6,
                    "case {case}: times"
                );
            }
            let logged: Vec<f64> = refs
                .iter()
                .filter_map(|r| r.columns[k].as_ref().map(|c| c[i]))
                .collect();
            assert!(
                logged.len() >= 3,
                "case {case}: {name} in only {} references",
                logged.len()
            );
            let base = if is_angle(name) { logged[0] } else { 0.0 };
            let shift = |v: f64| if is_angle(name) { wrap(v - base) } else { v };
            let values: Vec<f64> = logged.iter().map(|v| shift(*v)).collect();
            let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let widening = 0.1 * (hi - lo) + floor_of(name);
            let v = shift(ours.columns[k][i]);
            let outside = (lo - v).max(v - hi).max(0.0);
            let ratio = outside / widening;
            worst.total += 1;
            if outside == 0.0 {
                worst.inside_raw += 1;
            }
            if ratio > worst.ratio {
                worst = Worst {
                    ratio,
                    column: name,
                    time: ours.time[i],
                    ..worst
                };
            }
            assert!(
                ratio <= 1.0,
                "case {case}: {name} at t = {} s is {} outside NASA's envelope [{}, {}] \
                 widened by {widening}",
                ours.time[i],
                ours.columns[k][i],
                lo + base,
                hi + base
            );
        }
    }
    worst
}

/// The Earth a case flies over: (a, f, ω, J2).
fn earth_of(case: u32) -> (f64, f64, f64, f64) {
    match case {
        4 => (ROUND_RADIUS, 0.0, 0.0, 0.0),
        5 => (ROUND_RADIUS, 0.0, OMEGA, 0.0),
        _ => (A, F, OMEGA, J2),
    }
}

/// The energy per unit mass in the Earth-fixed frame, `½|v_rel|² - U - ½ω²(x² + y²)`,
/// with `U = μ/r (1 - J2 (a/r)² P2(z/r))`, from the logged state at each instant.
fn jacobi_energy(case: u32, t: &Trajectory) -> Vec<f64> {
    let (a, f, omega, j2) = earth_of(case);
    let e2 = f * (2.0 - f);
    (0..t.time.len())
        .map(|i| {
            let lat = t.get("latitude_deg")[i].to_radians();
            let lon = t.get("longitude_deg")[i].to_radians();
            let h = t.get("altitudeMsl_ft")[i] * FT;
            let n = a / (1.0 - e2 * lat.sin().powi(2)).sqrt();
            let x = (n + h) * lat.cos() * lon.cos();
            let y = (n + h) * lat.cos() * lon.sin();
            let z = (n * (1.0 - e2) + h) * lat.sin();
            let r = (x * x + y * y + z * z).sqrt();
            let s = z / r;
            let potential = GM / r * (1.0 - j2 * (a / r).powi(2) * (1.5 * s * s - 0.5));
            let v2: f64 = [
                "feVelocity_ft_s_X",
                "feVelocity_ft_s_Y",
                "feVelocity_ft_s_Z",
            ]
            .iter()
            .map(|c| (t.get(c)[i] * FT).powi(2))
            .sum();
            0.5 * v2 - potential - 0.5 * omega * omega * (x * x + y * y)
        })
        .collect()
}

/// Physical sanity of any case; `still` is case 6 (the same sphere in still air), against
/// which the wind cases are compared.
fn check_physics(case: u32, t: &Trajectory, still: Option<&Trajectory>) {
    let energy = jacobi_energy(case, t);
    let still_air = !matches!(case, 7 | 8);
    let dragless = matches!(case, 1..=3);
    // Rounding of the energy (~6e7 m²/s²) and RK4's error at 10 ms: 1e-4 m²/s².
    let tolerance = 1e-4;
    if dragless {
        let drift = energy
            .iter()
            .map(|e| (e - energy[0]).abs())
            .fold(0.0, f64::max);
        assert!(
            drift < tolerance,
            "case {case}: energy drifts by {drift} m^2/s^2"
        );
    } else if still_air {
        for i in 1..energy.len() {
            assert!(
                energy[i] <= energy[i - 1] + tolerance,
                "case {case}: energy rises at t = {}",
                t.time[i]
            );
        }
        assert!(
            energy[300] < energy[0] - 1.0,
            "case {case}: drag must dissipate"
        );
    }
    let alt = t.get("altitudeMsl_ft");
    if case <= 8 {
        for i in 1..alt.len() {
            assert!(
                alt[i] < alt[i - 1],
                "case {case}: the drop is not monotone at {i}"
            );
        }
        // Not faster than free fall without drag from 30 000 ft (about 32.2 ft/s²).
        assert!(
            t.get("feVelocity_ft_s_Z")[300] < 32.3 * 30.0,
            "case {case}: too fast"
        );
    }
    if case == 2 {
        // Torque-free: the rotational kinetic energy is conserved.
        let inertia = [0.00189422, 0.006211019, 0.007194665];
        let rates = [
            t.get("bodyAngularRateWrtEi_deg_s_Roll"),
            t.get("bodyAngularRateWrtEi_deg_s_Pitch"),
            t.get("bodyAngularRateWrtEi_deg_s_Yaw"),
        ];
        let kinetic = |i: usize| -> f64 {
            (0..3)
                .map(|k| 0.5 * inertia[k] * rates[k][i].to_radians().powi(2))
                .sum()
        };
        for i in 0..alt.len() {
            let e = kinetic(i);
            assert!(
                (e - kinetic(0)).abs() < 1e-9 * kinetic(0),
                "case 2: spin energy {e}"
            );
        }
    }
    let east = t.get("feVelocity_ft_s_Y");
    match (case, still) {
        (7, Some(still)) => {
            // Dragged toward the 20 ft/s east wind, never past it: faster east than the
            // same sphere in still air (whose east drift is the Coriolis effect alone).
            let calm = still.get("feVelocity_ft_s_Y");
            for i in 1..east.len() {
                assert!(
                    east[i] > east[i - 1] && east[i] < 20.0,
                    "case 7 at {i}: {}",
                    east[i]
                );
                assert!(
                    east[i] > calm[i],
                    "case 7 at {i}: {} vs {}",
                    east[i],
                    calm[i]
                );
            }
        }
        (8, Some(still)) => {
            // The shear's wind is east above 6 667 ft (all of this fall) and at most 70 ft/s.
            let calm = still.get("feVelocity_ft_s_Y");
            for i in 1..east.len() {
                assert!(
                    east[i] > calm[i] && east[i] < 70.0,
                    "case 8 at {i}: {}",
                    east[i]
                );
            }
        }
        (9, _) => {
            let lon = t.get("longitude_deg");
            assert!(lon.windows(2).all(|w| w[1] > w[0]), "case 9: eastward");
        }
        (10, _) => {
            let lat = t.get("latitude_deg");
            assert!(lat.windows(2).all(|w| w[1] > w[0]), "case 10: northward");
            // Up and back: an apex below the drag-free 1000²/(2 g) ≈ 15 500 ft.
            let top = alt.iter().copied().fold(f64::MIN, f64::max);
            assert!(top > 5000.0 && top < 15600.0, "case 10: apex {top}");
        }
        (7 | 8, None) => panic!("case {case} needs the still-air case"),
        _ => {}
    }
}

#[test]
fn nesc_cases_with_reference_data_lie_inside_nasa_envelopes() {
    let mut report = String::new();
    for case in [1, 2, 3, 6, 9] {
        let ours = run_case(case, "envelope");
        let refs = references(case);
        assert!(refs.len() >= 5, "case {case}: {} references", refs.len());
        let worst = compare_with_envelope(case, &ours, &refs);
        check_physics(case, &ours, None);
        report += &if worst.ratio == 0.0 {
            format!("case {case:2}: every value inside the raw envelope\n")
        } else {
            format!(
                "case {case:2}: worst {:.2e} of the widening ({} at t = {:.1} s); {} of {} \
                 values inside the raw envelope\n",
                worst.ratio, worst.column, worst.time, worst.inside_raw, worst.total
            )
        };
    }
    eprintln!("{report}");
}

#[test]
fn nesc_cases_without_reference_data_run_and_are_physically_sane() {
    let still = run_case(6, "sanity");
    for case in [4, 5, 7, 8, 10] {
        let ours = run_case(case, "sanity");
        check_physics(case, &ours, Some(&still));
    }
}
