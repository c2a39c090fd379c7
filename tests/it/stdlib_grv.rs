//! `stdlib/grv.blk` against `zonal_gravity.csv` (the analytic gradient of the zonal
//! potential, cross-checked there by complex-step differentiation): each J term alone and
//! all together, the equator and both poles included, plus the spherical and J2 models.

use super::stdlib_harness::{History, literal, numbers, reference_csv, run_text};

const MU: f64 = 3.986004418e14;
const RE: f64 = 6378137.0;

/// The file's J2…J5 (its header: GGM03S, used as printed).
fn zonal_coefficients() -> [f64; 4] {
    let (header, rows) = reference_csv("zonal_J.csv");
    let model = header.iter().position(|h| h == "model").expect("model");
    let n = numbers(&header, &rows, "n");
    let j = numbers(&header, &rows, "J_n");
    let mut out = [0.0; 4];
    for (i, row) in rows.iter().enumerate() {
        if row[model] == "GGM03S" && (2.0..=5.0).contains(&n[i]) {
            out[n[i] as usize - 2] = j[i];
        }
    }
    assert!(out.iter().all(|v| *v != 0.0), "{out:?}");
    out
}

struct Reference {
    positions: Vec<[f64; 3]>,
    central: Vec<[f64; 3]>,
    terms: [Vec<[f64; 3]>; 4],
    total: Vec<[f64; 3]>,
}

fn reference() -> Reference {
    let (header, rows) = reference_csv("zonal_gravity.csv");
    let columns = |names: [String; 3]| -> Vec<[f64; 3]> {
        let c: Vec<Vec<f64>> = names.iter().map(|n| numbers(&header, &rows, n)).collect();
        (0..rows.len())
            .map(|i| [c[0][i], c[1][i], c[2][i]])
            .collect()
    };
    let triple = |prefix: &str| columns(["x", "y", "z"].map(|axis| format!("{prefix}{axis}")));
    Reference {
        positions: columns(["x_m", "y_m", "z_m"].map(str::to_string)),
        central: triple("c_"),
        terms: [
            triple("dJ2_"),
            triple("dJ3_"),
            triple("dJ4_"),
            triple("dJ5_"),
        ],
        total: triple("a_"),
    }
}

/// A sim stepping through the positions, one per second, with the given instances.
fn run_positions(positions: &[[f64; 3]], instances: &str, log: &str) -> History {
    let n = positions.len();
    let ts: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let mut lets = String::new();
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let column: Vec<f64> = positions.iter().map(|p| p[k]).collect();
        lets += &format!(
            "    let {axis} = interp({} s, {} m, time)\n",
            literal(&ts),
            literal(&column)
        );
    }
    let text = format!(
        "use grv::*\n\nblock T {{\n{lets}    let r = [x, y, z]\n{instances}\n}}\n\nsim s {{\n    model = T()\n    solver = euler(dt = 1 s)\n    stop = {} s\n    log {log} every 1 s\n}}\n",
        n - 1
    );
    let history = run_text(&text);
    assert_eq!(history.rows.len(), n);
    history
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// |a - b| / |b| over the vector.
fn vector_rel(a: &[f64], b: &[f64; 3]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    norm(&d) / norm(b)
}

fn add(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[test]
fn fifth_order_model_matches_the_zonal_gradient_term_by_term() {
    let reference = reference();
    let j = zonal_coefficients();
    let params = |mask: [bool; 4]| -> String {
        let mut text = format!("mu = {MU:e} m^3/s^2, re = {RE:e} m");
        for (k, on) in mask.iter().enumerate() {
            let value = if *on { j[k] } else { 0.0 };
            text += &format!(", j{} = {value:e}", k + 2);
        }
        text
    };
    let mut instances = format!(
        "    all = GrvFifthOrderModel({}, r = r)\n    none = GrvFifthOrderModel({}, r = r)\n",
        params([true; 4]),
        params([false; 4])
    );
    for k in 0..4 {
        let mut mask = [false; 4];
        mask[k] = true;
        instances += &format!(
            "    only{} = GrvFifthOrderModel({}, r = r)\n",
            k + 2,
            params(mask)
        );
    }
    let log = "model.all.gravity as all, model.none.gravity as none, model.only2.gravity as only2, model.only3.gravity as only3, model.only4.gravity as only4, model.only5.gravity as only5";
    let history = run_positions(&reference.positions, &instances, log);
    let all = history.value("all");
    let none = history.value("none");
    let mut worst: f64 = 0.0;
    for i in 0..reference.positions.len() {
        assert!(
            all[i].iter().all(|v| v.is_finite()),
            "row {i}: {:?}",
            all[i]
        );
        let e = vector_rel(&all[i], &reference.total[i]);
        assert!(e <= 1e-12, "row {i} all terms: {e:e}");
        worst = worst.max(e);
        let e = vector_rel(&none[i], &reference.central[i]);
        assert!(e <= 1e-12, "row {i} central: {e:e}");
    }
    for k in 0..4 {
        let only = history.value(&format!("only{}", k + 2));
        for i in 0..reference.positions.len() {
            let expected = add(&reference.central[i], &reference.terms[k][i]);
            let e = vector_rel(&only[i], &expected);
            assert!(e <= 1e-12, "row {i} J{} alone: {e:e}", k + 2);
            worst = worst.max(e);
            // The term itself, isolated by difference: right to the rounding of the total.
            // (A J3 in place of J4, or a J4 term of the wrong sign, fails this by far.)
            let term: Vec<f64> = only[i].iter().zip(&none[i]).map(|(a, b)| a - b).collect();
            let diff: Vec<f64> = term
                .iter()
                .zip(&reference.terms[k][i])
                .map(|(a, b)| a - b)
                .collect();
            assert!(
                norm(&diff) <= 1e-14 * norm(&reference.total[i]),
                "row {i} J{} term {term:?} vs {:?}",
                k + 2,
                reference.terms[k][i]
            );
        }
    }
    eprintln!("zonal_gravity.csv: worst relative error {worst:e}");
}

#[test]
fn poles_and_equator_are_finite_and_exact() {
    // Rows 0–4 of the file: equator, north pole, south pole, 42 000 km, equator on y.
    let reference = reference();
    let rows = 5;
    let j = zonal_coefficients();
    let instances = format!(
        "    all = GrvFifthOrderModel(mu = {MU:e} m^3/s^2, re = {RE:e} m, j2 = {:e}, j3 = {:e}, j4 = {:e}, j5 = {:e}, r = r)\n    j2only = GrvJ2(mu = {MU:e} m^3/s^2, re = {RE:e} m, j2 = {:e}, r = r)",
        j[0], j[1], j[2], j[3], j[0]
    );
    let history = run_positions(
        &reference.positions[..rows],
        &instances,
        "model.all.gravity as all, model.j2only.gravity as j2",
    );
    let all = history.value("all");
    let j2 = history.value("j2");
    for i in 0..rows {
        assert!(all[i].iter().chain(&j2[i]).all(|v| v.is_finite()));
        assert!(vector_rel(&all[i], &reference.total[i]) <= 1e-12, "row {i}");
        let expected = add(&reference.central[i], &reference.terms[0][i]);
        assert!(vector_rel(&j2[i], &expected) <= 1e-12, "row {i}");
    }
    // On the equator the odd zonals pull along z only; at the poles nothing is horizontal.
    assert_eq!(all[0][1], 0.0);
    assert!(all[0][2] != 0.0, "J3 and J5 act on the equator");
    assert_eq!((all[1][0], all[1][1]), (0.0, 0.0));
}

#[test]
fn spherical_and_j2_models_match_the_reference_everywhere() {
    let reference = reference();
    let j = zonal_coefficients();
    let g = MU / (RE * RE);
    let instances = format!(
        "    sphere = GrvSphericalModel(g = {g:e} m/s^2, re = {RE:e} m, r = r)\n    j2only = GrvJ2(mu = {MU:e} m^3/s^2, re = {RE:e} m, j2 = {:e}, r = r)\n    defaults = GrvSphericalModel(r = r)",
        j[0]
    );
    let history = run_positions(
        &reference.positions,
        &instances,
        "model.sphere.gravity as sphere, model.j2only.gravity as j2, model.defaults.gravity as defaults",
    );
    let sphere = history.value("sphere");
    let j2 = history.value("j2");
    let defaults = history.value("defaults");
    for i in 0..reference.positions.len() {
        assert!(
            vector_rel(&sphere[i], &reference.central[i]) <= 1e-12,
            "row {i}"
        );
        // The defaults are WGS-84's GM at its equatorial radius, i.e. the same field.
        assert!(
            vector_rel(&defaults[i], &reference.central[i]) <= 1e-12,
            "row {i}"
        );
        let expected = add(&reference.central[i], &reference.terms[0][i]);
        assert!(vector_rel(&j2[i], &expected) <= 1e-12, "row {i}");
    }
}

#[test]
fn fifth_order_defaults_are_ggm03s_and_the_manual_values_are_available() {
    // The defaults equal GGM03S's own GM, radius and J2–J5, written out here from the
    // coefficient file's header and zonal_J.csv; the manual's (corrected) set differs.
    let reference = reference();
    let j = zonal_coefficients();
    let instances = format!(
        "    defaults = GrvFifthOrderModel(r = r)\n    explicit = GrvFifthOrderModel(mu = 3.986004415e14 m^3/s^2, re = 6378136.3 m, j2 = {:e}, j3 = {:e}, j4 = {:e}, j5 = {:e}, r = r)\n    manual = GrvFifthOrderModel(j2 = GRV_MANUAL_J2, j3 = GRV_MANUAL_J3, j4 = GRV_MANUAL_J4, j5 = GRV_MANUAL_J5, r = r)",
        j[0], j[1], j[2], j[3]
    );
    let history = run_positions(
        &reference.positions,
        &instances,
        "model.defaults.gravity as d, model.explicit.gravity as e, model.manual.gravity as m",
    );
    let d = history.value("d");
    let e = history.value("e");
    let m = history.value("m");
    for i in 0..reference.positions.len() {
        assert_eq!(d[i], e[i], "row {i}");
        let diff: Vec<f64> = m[i].iter().zip(&d[i]).map(|(a, b)| a - b).collect();
        // The manual's J2 misprint (0.0018263) would move the field by ~1e-3 relative;
        // the corrected set stays within the J3–J5 differences and J2 rounding (< 1e-7).
        assert!(norm(&diff) <= 1e-7 * norm(&d[i]), "row {i}: {diff:?}");
    }
}

/// GGM03S from `ggm03s_deg50.csv`, with `cbar[n][m]`, `sbar[n][m]`.
struct Field {
    gm: f64,
    re: f64,
    cbar: Vec<Vec<f64>>,
    sbar: Vec<Vec<f64>>,
}

fn ggm03s() -> Field {
    let (header, rows) = reference_csv("ggm03s_deg50.csv");
    let n = numbers(&header, &rows, "n");
    let m = numbers(&header, &rows, "m");
    let c = numbers(&header, &rows, "Cbar_nm");
    let s = numbers(&header, &rows, "Sbar_nm");
    let degree = n.iter().fold(0.0f64, |a, b| a.max(*b)) as usize;
    let mut cbar = vec![vec![0.0; degree + 1]; degree + 1];
    let mut sbar = cbar.clone();
    for i in 0..rows.len() {
        cbar[n[i] as usize][m[i] as usize] = c[i];
        sbar[n[i] as usize][m[i] as usize] = s[i];
    }
    // The file's header line: GM and reference radius.
    Field {
        gm: 3.986004415e14,
        re: 6378136.3,
        cbar,
        sbar,
    }
}

/// An independent reference: the gradient of the normalized potential in spherical
/// coordinates (radius, geocentric latitude, longitude) from the standard column
/// recursion of P̄_nm(sin φ) and dP̄_nm/dφ, converted to Cartesian. Not valid at the poles.
fn spherical_reference(r: [f64; 3], degree: usize, order: usize) -> [f64; 3] {
    let Field { gm, re, cbar, sbar } = ggm03s();
    let rn = norm(&r);
    let lat = (r[2] / rn).asin();
    let lon = r[1].atan2(r[0]);
    let (s, c) = lat.sin_cos();
    let top = degree + 1;
    let mut p = vec![0.0; tri(top + 2, 0)];
    p[tri(0, 0)] = 1.0;
    for m in 1..=top {
        let k = if m == 1 {
            3.0f64.sqrt()
        } else {
            ((2 * m + 1) as f64 / (2 * m) as f64).sqrt()
        };
        p[tri(m, m)] = k * c * p[tri(m - 1, m - 1)];
    }
    for n in 1..=top {
        for m in 0..n {
            let (nf, mf) = (n as f64, m as f64);
            let a = ((2.0 * nf - 1.0) * (2.0 * nf + 1.0) / ((nf - mf) * (nf + mf))).sqrt();
            let b = if n >= m + 2 {
                ((2.0 * nf + 1.0) * (nf + mf - 1.0) * (nf - mf - 1.0)
                    / ((nf - mf) * (nf + mf) * (2.0 * nf - 3.0)))
                    .sqrt()
            } else {
                0.0
            };
            let below = if n >= m + 2 { p[tri(n - 2, m)] } else { 0.0 };
            p[tri(n, m)] = a * s * p[tri(n - 1, m)] - b * below;
        }
    }
    let (mut dr, mut dlat, mut dlon) = (0.0, 0.0, 0.0);
    for n in 0..=degree {
        let ratio = (re / rn).powi(n as i32);
        for m in 0..=order.min(n) {
            let (sm, cm) = (m as f64 * lon).sin_cos();
            let cs = cbar[n][m] * cm + sbar[n][m] * sm;
            let dcs = m as f64 * (-cbar[n][m] * sm + sbar[n][m] * cm);
            let factor = if m == 0 { 0.5 } else { 1.0 };
            let up = if m < n { p[tri(n, m + 1)] } else { 0.0 };
            let dp = (factor * ((n - m) * (n + m + 1)) as f64).sqrt() * up
                - m as f64 * lat.tan() * p[tri(n, m)];
            dr -= (n + 1) as f64 * ratio * p[tri(n, m)] * cs;
            dlat += ratio * dp * cs;
            dlon += ratio * p[tri(n, m)] * dcs;
        }
    }
    let k = gm / rn;
    let (ar, alat, alon) = (k * dr / rn, k * dlat / rn, k * dlon / (rn * c));
    let (sl, cl) = lon.sin_cos();
    [
        ar * c * cl - alat * s * cl - alon * sl,
        ar * c * sl - alat * s * sl + alon * cl,
        ar * s + alat * c,
    ]
}

/// Triangular index of degree n, order m.
fn tri(n: usize, m: usize) -> usize {
    n * (n + 1) / 2 + m
}

fn positions_for_harmonics() -> Vec<[f64; 3]> {
    // Deterministic spread: radii 6.4e6…4.2e7 m, latitudes up to ±88°, all longitudes.
    (0..40)
        .map(|i| {
            let f = i as f64;
            let radius = 6.4e6 * (1.0 + 5.5 * ((f * 0.37).sin() * 0.5 + 0.5).powi(3));
            let lat = 88f64.to_radians() * (f * 1.91).sin();
            let lon = (f * 2.39) % std::f64::consts::TAU - std::f64::consts::PI;
            [
                radius * lat.cos() * lon.cos(),
                radius * lat.cos() * lon.sin(),
                radius * lat.sin(),
            ]
        })
        .collect()
}

#[test]
fn spherical_harmonics_to_degree_and_order_50_match_an_independent_expansion() {
    let positions = positions_for_harmonics();
    let instances = "    full = GrvSphericalHarmonics(r = r)\n    part = GrvSphericalHarmonics(degree = 12, order = 7, r = r)";
    let history = run_positions(
        &positions,
        instances,
        "model.full.gravity as full, model.part.gravity as part",
    );
    let full = history.value("full");
    let part = history.value("part");
    let mut worst: f64 = 0.0;
    for (i, r) in positions.iter().enumerate() {
        let expected = spherical_reference(*r, 50, 50);
        let e = vector_rel(&full[i], &expected);
        worst = worst.max(e);
        assert!(
            e <= 1e-12,
            "row {i} {r:?}: {:?} vs {expected:?} ({e:e})",
            full[i]
        );
        let expected = spherical_reference(*r, 12, 7);
        assert!(
            vector_rel(&part[i], &expected) <= 1e-12,
            "row {i} degree 12 order 7"
        );
        // The non-zonal terms are really in: they move the field by more than 1e-7 here.
        let zonal = spherical_reference(*r, 50, 0);
        assert!(vector_rel(&full[i], &zonal) > 1e-9, "row {i}");
    }
    eprintln!("spherical harmonics 50x50: worst relative difference {worst:e}");
}

#[test]
fn spherical_harmonics_reduce_to_the_zonal_models_and_stay_finite_at_the_poles() {
    let Field { gm, re, cbar, .. } = ggm03s();
    let j: Vec<f64> = (0..=5)
        .map(|n| -((2 * n + 1) as f64).sqrt() * cbar[n][0])
        .collect();
    let reference = reference();
    let mut positions = reference.positions.clone();
    positions.extend(positions_for_harmonics());
    let instances = format!(
        "    j2 = GrvJ2(mu = {gm:e} m^3/s^2, re = {re:e} m, j2 = {:e}, r = r)\n    c20 = GrvSphericalHarmonics(degree = 2, order = 0, r = r)\n    fifth = GrvFifthOrderModel(mu = {gm:e} m^3/s^2, re = {re:e} m, j2 = {:e}, j3 = {:e}, j4 = {:e}, j5 = {:e}, r = r)\n    zonal = GrvSphericalHarmonics(degree = 5, order = 0, r = r)\n    full = GrvSphericalHarmonics(r = r)",
        j[2], j[2], j[3], j[4], j[5]
    );
    let history = run_positions(
        &positions,
        &instances,
        "model.j2.gravity as j2, model.c20.gravity as c20, model.fifth.gravity as fifth, model.zonal.gravity as zonal, model.full.gravity as full",
    );
    let (j2, c20, fifth, zonal, full) = (
        history.value("j2"),
        history.value("c20"),
        history.value("fifth"),
        history.value("zonal"),
        history.value("full"),
    );
    for i in 0..positions.len() {
        let as_array = |v: &Vec<f64>| [v[0], v[1], v[2]];
        assert!(
            vector_rel(&c20[i], &as_array(&j2[i])) <= 1e-12,
            "row {i}: C20 vs GrvJ2"
        );
        assert!(
            vector_rel(&zonal[i], &as_array(&fifth[i])) <= 1e-12,
            "row {i}: zonal vs fifth order"
        );
        assert!(
            full[i].iter().all(|v| v.is_finite()),
            "row {i}: {:?}",
            full[i]
        );
    }
    // At the poles (rows 1 and 2 of zonal_gravity.csv) the full field is continuous: equal
    // to the independent expansion a nanoradian off the axis, to its change over 6 mm.
    for (i, z) in [(1usize, 6.4e6f64), (2, -7.0e6)] {
        assert_eq!(positions[i], [0.0, 0.0, z]);
        let off = [z.abs() * 1e-9, 0.0, z];
        let expected = spherical_reference(off, 50, 50);
        assert!(
            vector_rel(&full[i], &expected) <= 1e-8,
            "pole {i}: {:?} vs {expected:?}",
            full[i]
        );
    }
}

#[test]
fn spherical_harmonics_agree_bit_for_bit_in_both_evaluators_and_reject_a_bad_degree() {
    let text = "use grv::*\n\nblock T {\n    state r: vec3<m> = [7000000, 0, 100000] m\n    state v: vec3<m/s> = [0, 7546, 0] m/s\n    field = GrvSphericalHarmonics(r = r)\n    der r = v\n    der v = field.gravity\n}\n\nsim s {\n    model = T()\n    solver = rk4(dt = 1 s)\n    stop = 60 s\n    log model.r, model.field.gravity every 10 s\n}\n";
    let analysis = blk::front::analyze_text("orbit.blk", text);
    assert!(!analysis.has_errors());
    let elaborated = blk::elab::elaborate(
        &analysis.program,
        &analysis.checked,
        blk::resolve::hir::StudyId(0),
    )
    .expect("elaborates");
    let mut compiled = blk::eval::compile(&elaborated.model).expect("compiles");
    let mut tree = blk::eval::tree(&elaborated.model);
    let collect = |evaluator: &mut dyn blk::eval::Evaluator| {
        let mut rows: Vec<Vec<u64>> = Vec::new();
        let plan = &elaborated.plan;
        blk::solve::run::run(evaluator, plan, &mut |t, slots| {
            let mut row = vec![t.to_bits()];
            row.extend(plan.columns.iter().map(|c| slots[c.slot].to_bits()));
            rows.push(row);
            Ok(())
        })
        .expect("runs");
        rows
    };
    let a = collect(&mut compiled);
    let b = collect(&mut tree);
    assert_eq!(a.len(), 7);
    assert_eq!(a, b, "compiled and tree evaluators differ");
    // A degree beyond the tables is reported at elaboration, naming the block.
    let bad = text.replace(
        "GrvSphericalHarmonics(r = r)",
        "GrvSphericalHarmonics(degree = 51, r = r)",
    );
    let analysis = blk::front::analyze_text("bad.blk", &bad);
    let error = match blk::elab::elaborate(
        &analysis.program,
        &analysis.checked,
        blk::resolve::hir::StudyId(0),
    ) {
        Ok(_) => panic!("degree 51 must be refused"),
        Err(diagnostics) => diagnostics,
    };
    assert!(
        error.iter().any(|d| d.message.contains("degree")),
        "{:?}",
        error.iter().map(|d| &d.message).collect::<Vec<_>>()
    );
}
