//! `stdlib/atm.blk`: the 1976 closed form against ICAO 1993 as computed by PyPI `ambiance`
//! (`icao1993_ambiance.csv`), the 1962 table model at every node of `us1962_table.csv` and
//! the published layer bases (`us1962_layers.csv`), its interpolation error between nodes
//! against an independent closed form of the 1962 layers (written here), and the clamping.

use super::stdlib_harness::{History, literal, numbers, reference_csv, rel, run_text};

/// Runs both atmospheres on altitudes `alt[i]` at t = i s.
fn run_altitudes(alt: &[f64]) -> History {
    let ts: Vec<f64> = (0..alt.len()).map(|i| i as f64).collect();
    let text = format!(
        "use atm::*\n\nblock T {{\n    let alt = interp({} s, {} m, time)\n    a76 = Atmosphere1976(alt = alt)\n    i93 = AtmosphereIcao1993(alt = alt)\n    a62 = Atmosphere1962(alt = alt)\n}}\n\nsim s {{\n    model = T()\n    solver = euler(dt = 1 s)\n    stop = {} s\n    log model.alt as alt, model.a76.p as p76, model.a76.rho as rho76, model.a76.temp as t76, model.a76.a as a76, model.i93.p as p93, model.i93.rho as rho93, model.i93.temp as t93, model.i93.a as a93, model.a62.p as p62, model.a62.rho as rho62, model.a62.temp as t62, model.a62.a as a62 every 1 s\n}}\n",
        literal(&ts),
        literal(alt),
        alt.len() - 1
    );
    let history = run_text(&text);
    assert_eq!(history.rows.len(), alt.len());
    assert_eq!(
        history.column("alt"),
        alt,
        "altitudes reach the blocks exactly"
    );
    history
}

/// An independent closed form of US1976 below 86 km (its defining constants; base
/// pressures chained layer by layer in a loop).
fn closed_form_1976(z: f64) -> (f64, f64) {
    let hb = [0.0, 11e3, 20e3, 32e3, 47e3, 51e3, 71e3];
    let lb = [-6.5e-3, 0.0, 1e-3, 2.8e-3, 0.0, -2.8e-3, -2e-3];
    let (g0, r, r0) = (9.80665, 8314.32 / 28.9644, 6356766.0);
    let h = r0 * z / (r0 + z);
    let (mut t, mut p) = (288.15, 101_325.0);
    let mut layer = 0;
    loop {
        let top = if layer + 1 < hb.len() {
            hb[layer + 1]
        } else {
            f64::INFINITY
        };
        let dh = h.min(top) - hb[layer];
        let (t_next, p_next) = if lb[layer] == 0.0 {
            (t, p * (-g0 * dh / (r * t)).exp())
        } else {
            let t_next = t + lb[layer] * dh;
            (t_next, p * (t / t_next).powf(g0 / (r * lb[layer])))
        };
        if h <= top {
            return (p_next, t_next);
        }
        (t, p) = (t_next, p_next);
        layer += 1;
    }
}

#[test]
fn atmosphere_1976_matches_icao_1993_and_its_own_closed_form() {
    let (header, rows) = reference_csv("icao1993_ambiance.csv");
    let z = numbers(&header, &rows, "Z_m");
    let history = run_altitudes(&z);
    // `AtmosphereIcao1993` (the 1976 layers with ICAO's R = 287.05287 J/(kg·K) and its
    // six-digit base pressures) to 1e-6 in every output. `Atmosphere1976` itself, with
    // US1976's R*/M0 = 287.05307 and base pressures chained from 101325 Pa (22632.06 Pa at
    // 11 km' against ICAO's 22632.0), to 1e-6 in T and a, and 2e-5 in p and ρ, which those
    // constants move by up to 9e-6 at 80 km.
    let mut worst = [0.0f64; 8];
    for (k, (ours, theirs, tolerance)) in [
        ("p93", "p_Pa", 1e-6),
        ("rho93", "rho_kg_m3", 1e-6),
        ("t93", "T_K", 1e-6),
        ("a93", "a_m_s", 1e-6),
        ("p76", "p_Pa", 2e-5),
        ("rho76", "rho_kg_m3", 2e-5),
        ("t76", "T_K", 1e-6),
        ("a76", "a_m_s", 1e-6),
    ]
    .into_iter()
    .enumerate()
    {
        let got = history.column(ours);
        let expected = numbers(&header, &rows, theirs);
        for i in 0..z.len() {
            let e = rel(got[i], expected[i], 0.0);
            worst[k] = worst[k].max(e);
            assert!(
                e <= tolerance,
                "{ours} at {} m: {} vs {}",
                z[i],
                got[i],
                expected[i]
            );
        }
    }
    eprintln!(
        "ambiance over {} altitudes: ICAO 1993 worst p {:e}, rho {:e}, T {:e}, a {:e}; \
         US 1976 worst p {:e}, rho {:e}, T {:e}, a {:e}",
        z.len(),
        worst[0],
        worst[1],
        worst[2],
        worst[3],
        worst[4],
        worst[5],
        worst[6],
        worst[7]
    );
    // Against US1976's own constants, computed independently here, to rounding.
    let fine: Vec<f64> = (0..=182).map(|k| -5000.0 + 500.0 * k as f64).collect();
    let history = run_altitudes(&fine);
    let (p, rho, t) = (
        history.column("p76"),
        history.column("rho76"),
        history.column("t76"),
    );
    for (i, z) in fine.iter().enumerate() {
        let (pc, tc) = closed_form_1976(*z);
        assert!(rel(p[i], pc, 0.0) <= 1e-12, "p at {z} m: {} vs {pc}", p[i]);
        assert!(rel(t[i], tc, 0.0) <= 1e-12, "T at {z} m");
        assert!(
            rel(rho[i], pc / (8314.32 / 28.9644 * tc), 0.0) <= 1e-12,
            "rho at {z} m"
        );
    }
    // And the base pressures US1976 publishes (Table 4, seven digits) at 11…71 km'.
    let r0 = 6356766.0;
    let published = [
        (11e3, 22632.06),
        (20e3, 5474.889),
        (32e3, 868.0187),
        (47e3, 110.9063),
        (51e3, 66.93887),
        (71e3, 3.956420),
    ];
    let bases: Vec<f64> = published.iter().map(|(h, _)| r0 * h / (r0 - h)).collect();
    let history = run_altitudes(&bases);
    let p = history.column("p76");
    for (i, (h, pb)) in published.iter().enumerate() {
        assert!(rel(p[i], *pb, 0.0) <= 3e-7, "p at {h} m': {} vs {pb}", p[i]);
    }
}

/// The published kinetic temperature above 90 km, straight between layer bases.
fn kinetic_temperature(layers_z: &[f64], layers_t: &[f64], z: f64) -> f64 {
    let i = layers_z
        .windows(2)
        .position(|w| z >= w[0] && z <= w[1])
        .expect("inside the layers");
    let f = (z - layers_z[i]) / (layers_z[i + 1] - layers_z[i]);
    layers_t[i] + f * (layers_t[i + 1] - layers_t[i])
}

#[test]
fn atmosphere_1962_is_exact_at_every_table_node_and_layer_base() {
    let (header, rows) = reference_csv("us1962_table.csv");
    let z = numbers(&header, &rows, "Z_m");
    let p = numbers(&header, &rows, "p_Pa");
    let rho = numbers(&header, &rows, "rho_kg_m3");
    let tm = numbers(&header, &rows, "TM_K");
    let a = numbers(&header, &rows, "a_m_s");
    let (lheader, lrows) = reference_csv("us1962_layers.csv");
    let base_z: Vec<f64> = numbers(&lheader, &lrows, "Z_km")
        .iter()
        .map(|z| z * 1000.0)
        .collect();
    let base_t = numbers(&lheader, &lrows, "T_kinetic_K");
    let above: Vec<usize> = (0..base_z.len())
        .filter(|&i| base_z[i] >= 90_000.0)
        .collect();
    let high_z: Vec<f64> = above.iter().map(|&i| base_z[i]).collect();
    let high_t: Vec<f64> = above.iter().map(|&i| base_t[i]).collect();
    // The table's nodes and the layer bases above 90 km (all of which are table nodes).
    let history = run_altitudes(&z);
    let (gp, grho, gt, ga) = (
        history.column("p62"),
        history.column("rho62"),
        history.column("t62"),
        history.column("a62"),
    );
    let a90 = a[z.iter().position(|z| *z == 90_000.0).expect("a 90 km node")];
    for i in 0..z.len() {
        assert!(
            rel(gp[i], p[i], 0.0) <= 1e-9,
            "p at {} m: {} vs {}",
            z[i],
            gp[i],
            p[i]
        );
        assert!(rel(grho[i], rho[i], 0.0) <= 1e-9, "rho at {} m", z[i]);
        let t = if z[i] <= 90_000.0 {
            tm[i]
        } else {
            kinetic_temperature(&high_z, &high_t, z[i])
        };
        assert!(
            rel(gt[i], t, 0.0) <= 1e-9,
            "T at {} m: {} vs {t}",
            z[i],
            gt[i]
        );
        let expected_a = if z[i] <= 90_000.0 { a[i] } else { a90 };
        assert!(rel(ga[i], expected_a, 0.0) <= 1e-9, "a at {} m", z[i]);
    }
    // The published kinetic temperature at each layer base above 90 km, exactly.
    for (zb, tb) in high_z.iter().zip(&high_t) {
        let i = z
            .iter()
            .position(|z| z == zb)
            .expect("layer bases are table nodes");
        assert!(rel(gt[i], *tb, 0.0) <= 1e-12, "{zb} m");
    }
}

/// An independent closed form of the 1962 model below 90 km: molecular-scale temperature
/// linear in geopotential altitude within each layer of `us1962_layers.csv`, hydrostatic
/// pressure chained from 101 325 Pa.
fn closed_form_1962(z: f64) -> (f64, f64, f64) {
    let (header, rows) = reference_csv("us1962_layers.csv");
    let hb: Vec<f64> = numbers(&header, &rows, "H_km")
        .iter()
        .map(|h| h * 1000.0)
        .collect();
    let tb = numbers(&header, &rows, "TM_base_K");
    let lb: Vec<f64> = numbers(&header, &rows, "L_K_per_km")
        .iter()
        .map(|l| l / 1000.0)
        .collect();
    let (g0, rstar, m0, r0) = (9.80665, 8314.32, 28.9644, 6356766.0);
    let gmr = g0 * m0 / rstar;
    let h = r0 * z / (r0 + z);
    let pressure_at = |layer: usize, p_base: f64, h: f64| -> f64 {
        let dh = h - hb[layer];
        if lb[layer] == 0.0 {
            p_base * (-gmr * dh / tb[layer]).exp()
        } else {
            p_base * (tb[layer] / (tb[layer] + lb[layer] * dh)).powf(gmr / lb[layer])
        }
    };
    let mut p_base = 101_325.0;
    let mut layer = 0;
    while layer + 1 < hb.len() && h >= hb[layer + 1] && hb[layer + 1] < 88_000.0 {
        p_base = pressure_at(layer, p_base, hb[layer + 1]);
        layer += 1;
    }
    let t = tb[layer] + lb[layer] * (h - hb[layer]);
    let p = pressure_at(layer, p_base, h);
    (p, p * m0 / (rstar * t), t)
}

#[test]
fn atmosphere_1962_interpolation_error_between_nodes_is_as_documented() {
    // Midpoints of the 1 km nodes from 0 to 90 km against the closed form; above 90 km the
    // error of log-linear interpolation estimated from the table's second differences.
    let mid: Vec<f64> = (0..90).map(|k| k as f64 * 1000.0 + 500.0).collect();
    let history = run_altitudes(&mid);
    let (gp, grho, gt) = (
        history.column("p62"),
        history.column("rho62"),
        history.column("t62"),
    );
    let (mut ep, mut erho, mut et): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for (i, z) in mid.iter().enumerate() {
        let (p, rho, t) = closed_form_1962(*z);
        ep = ep.max(rel(gp[i], p, 0.0));
        erho = erho.max(rel(grho[i], rho, 0.0));
        et = et.max(rel(gt[i], t, 0.0));
    }
    let (header, rows) = reference_csv("us1962_table.csv");
    let z = numbers(&header, &rows, "Z_m");
    let p = numbers(&header, &rows, "p_Pa");
    let mut high: f64 = 0.0;
    for i in 1..z.len() - 1 {
        // Only where the spacing is uniform around the node.
        if z[i] > 90_000.0 && (z[i + 1] - z[i] - (z[i] - z[i - 1])).abs() < 1e-9 {
            let second = p[i + 1].ln() - 2.0 * p[i].ln() + p[i - 1].ln();
            high = high.max(second.abs() / 8.0);
        }
    }
    eprintln!(
        "1962 midpoints 0-90 km: p {ep:e}, rho {erho:e}, T {et:e}; above 90 km log-linear error ~{high:e}"
    );
    // The bounds the block's documentation states.
    assert!(ep <= 7e-4 && erho <= 2e-3, "p {ep:e}, rho {erho:e}");
    assert!(et <= 2e-6, "T {et:e}");
    assert!(high <= 1.5e-2, "{high:e}");
    // And the closed form itself agrees with the table at the nodes (a check of the check).
    for i in 0..z.len() {
        if (0.0..=90_000.0).contains(&z[i]) {
            let (pc, _, _) = closed_form_1962(z[i]);
            assert!(rel(pc, p[i], 0.0) <= 1e-6, "closed form at {} m", z[i]);
        }
    }
}

#[test]
fn both_atmospheres_clamp_outside_their_range() {
    let history = run_altitudes(&[
        -10_000.0, -5_000.0, 86_000.0, 120_000.0, 700_000.0, 900_000.0,
    ]);
    for name in ["p76", "rho76", "t76", "a76"] {
        let v = history.column(name);
        assert_eq!(v[0], v[1], "{name} below -5 km");
        assert_eq!(v[2], v[3], "{name} above 86 km");
    }
    for name in ["p62", "rho62", "t62", "a62"] {
        let v = history.column(name);
        assert_eq!(v[0], v[1], "{name} below -5 km");
        assert_eq!(v[4], v[5], "{name} above 700 km");
    }
    // Each clamp warns once, at the first instant outside the range: below -5 km at t = 0
    // (every model), above 86 km at t = 3 s (120 km; 86 km itself is in range), above
    // 700 km at t = 5 s.
    let mut warned: Vec<(String, f64, String)> = history
        .warnings
        .iter()
        .map(|w| {
            let first_words = w.message.split(',').next().unwrap_or("").to_string();
            (w.origin.instance.clone(), w.time, first_words)
        })
        .collect();
    warned.sort_by(|a, b| a.partial_cmp(b).expect("no NaN"));
    let expected = [
        ("model.a62", 0.0, "altitude below -5 km"),
        ("model.a62", 5.0, "altitude above 700 km"),
        ("model.a76", 0.0, "altitude below -5 km"),
        ("model.a76", 3.0, "altitude above 86 km"),
        ("model.i93.air", 0.0, "altitude below -5 km"),
        ("model.i93.air", 3.0, "altitude above 86 km"),
    ];
    let expected: Vec<(String, f64, String)> = expected
        .iter()
        .map(|(path, t, text)| (path.to_string(), *t, text.to_string()))
        .collect();
    assert_eq!(warned, expected);
}
