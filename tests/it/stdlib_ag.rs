//! `stdlib/ag.blk` against independent references: scipy's matrices and Hamilton products
//! (`rotations.csv`, `quaternions.csv`), products of elementary rotations and quaternions
//! computed here with nalgebra, and the algebraic properties (orthonormality, round trips,
//! TRIAD alignment). Every block runs through the real pipeline.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::stdlib_harness::{literal, numbers, reference_csv, run_text};

const SEQUENCES: [&str; 12] = [
    "123", "132", "213", "231", "312", "321", "121", "131", "212", "232", "313", "323",
];

/// A small deterministic generator (SplitMix64), so the test needs no seed management.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// Active elementary rotation about axis `n` (1, 2, 3) by `angle`, from nalgebra.
fn active(n: char, angle: f64) -> Matrix3<f64> {
    let axis = match n {
        '1' => Vector3::x_axis(),
        '2' => Vector3::y_axis(),
        _ => Vector3::z_axis(),
    };
    Rotation3::from_axis_angle(&axis, angle).into_inner()
}

/// `C_BA` of the space (extrinsic) sequence: B rotates about A's axes, so the active
/// rotation is `R_k(a3) R_j(a2) R_i(a1)` and `C_BA` its transpose.
fn space_reference(seq: &str, a: [f64; 3]) -> Matrix3<f64> {
    let axes: Vec<char> = seq.chars().collect();
    (active(axes[2], a[2]) * active(axes[1], a[1]) * active(axes[0], a[0])).transpose()
}

/// `C_BA` of the body (intrinsic) sequence: active `R_i(a1) R_j(a2) R_k(a3)`, transposed.
fn body_reference(seq: &str, a: [f64; 3]) -> Matrix3<f64> {
    let axes: Vec<char> = seq.chars().collect();
    (active(axes[0], a[0]) * active(axes[1], a[1]) * active(axes[2], a[2])).transpose()
}

fn row_major(m: &Matrix3<f64>) -> Vec<f64> {
    (0..3)
        .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
        .collect()
}

fn matrix(values: &[f64]) -> Matrix3<f64> {
    Matrix3::from_row_slice(values)
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A sim stepping through `n` rows of tabulated inputs, one per second, logging every second.
fn table_sim(n: usize, body: &str, log: &str) -> String {
    format!(
        "use ag::*\n\nblock T {{\n{body}\n}}\n\nsim s {{\n    model = T()\n    solver = euler(dt = 1 s)\n    stop = {} s\n    log {log} every 1 s\n}}\n",
        n - 1
    )
}

fn times(n: usize) -> String {
    format!(
        "{} s",
        literal(&(0..n).map(|i| i as f64).collect::<Vec<_>>())
    )
}

/// Angles per row: three tables and the lets that read them.
fn angle_lets(angles: &[[f64; 3]]) -> String {
    let n = angles.len();
    let ts = times(n);
    let mut text = String::new();
    for k in 0..3 {
        let column: Vec<f64> = angles.iter().map(|a| a[k]).collect();
        text += &format!(
            "    let a{} = interp({ts}, {}, time)\n",
            k + 1,
            literal(&column)
        );
    }
    text
}

/// Runs both blocks of one sequence on `angles`; returns (space, body) outputs per row.
fn run_sequence(seq: &str, angles: &[[f64; 3]]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let body = format!(
        "{}    space = AgSpace{seq}ToDcm(a1 = a1, a2 = a2, a3 = a3)\n    body = AgBody{seq}ToDcm(a1 = a1, a2 = a2, a3 = a3)",
        angle_lets(angles)
    );
    let history = run_text(&table_sim(
        angles.len(),
        &body,
        "model.space.c as space, model.body.c as body",
    ));
    assert_eq!(history.rows.len(), angles.len());
    (history.value("space"), history.value("body"))
}

#[test]
fn the_24_rotation_blocks_match_scipy_including_gimbal_lock() {
    let (header, rows) = reference_csv("rotations.csv");
    let seqs = numbers(&header, &rows, "seq");
    let names = [
        "r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33",
    ];
    let r: Vec<Vec<f64>> = names.iter().map(|n| numbers(&header, &rows, n)).collect();
    let a: Vec<Vec<f64>> = ["a1_rad", "a2_rad", "a3_rad"]
        .iter()
        .map(|n| numbers(&header, &rows, n))
        .collect();
    let kind_column = header.iter().position(|h| h == "kind").expect("kind");
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for seq in SEQUENCES {
        for (kind, space) in [("extrinsic", true), ("intrinsic", false)] {
            let selected: Vec<usize> = (0..rows.len())
                .filter(|&i| {
                    seqs[i] == seq.parse::<f64>().expect("digits") && rows[i][kind_column] == kind
                })
                .collect();
            assert!(
                selected.len() >= 30,
                "{seq} {kind}: {} rows",
                selected.len()
            );
            let angles: Vec<[f64; 3]> = selected
                .iter()
                .map(|&i| [a[0][i], a[1][i], a[2][i]])
                .collect();
            let (space_out, body_out) = run_sequence(seq, &angles);
            let out = if space { space_out } else { body_out };
            for (row, &i) in selected.iter().enumerate() {
                // scipy's matrices are active (v_A = R v_B): C_BA = Rᵀ.
                let active: Vec<f64> = (0..9).map(|k| r[k][i]).collect();
                let expected = row_major(&matrix(&active).transpose());
                let diff = max_abs_diff(&out[row], &expected);
                worst = worst.max(diff);
                assert!(
                    diff <= 1e-14,
                    "{seq} {kind} row {i}: {:?} vs {expected:?}",
                    out[row]
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, rows.len());
    eprintln!("rotations.csv: {checked} matrices, worst element difference {worst:e}");
}

#[test]
fn each_sequence_is_the_product_of_its_elementary_rotations_and_orthonormal() {
    let mut rng = Rng(4);
    let pi = std::f64::consts::PI;
    for seq in SEQUENCES {
        let mut angles: Vec<[f64; 3]> = (0..200)
            .map(|_| {
                [
                    rng.uniform(-pi, pi),
                    rng.uniform(-pi, pi),
                    rng.uniform(-pi, pi),
                ]
            })
            .collect();
        // The singular middle angles of both families of sequences.
        angles.push([0.3, pi / 2.0, -0.2]);
        angles.push([0.3, 0.0, -0.2]);
        angles.push([0.3, pi, -0.2]);
        let (space, body) = run_sequence(seq, &angles);
        for (row, a) in angles.iter().enumerate() {
            let expected_space = row_major(&space_reference(seq, *a));
            let expected_body = row_major(&body_reference(seq, *a));
            assert!(
                max_abs_diff(&space[row], &expected_space) <= 1e-14,
                "{seq} {a:?}"
            );
            assert!(
                max_abs_diff(&body[row], &expected_body) <= 1e-14,
                "{seq} {a:?}"
            );
            // Body = space of the reversed sequence with reversed angles.
            let reversed: String = seq.chars().rev().collect();
            let swapped = row_major(&space_reference(&reversed, [a[2], a[1], a[0]]));
            assert!(max_abs_diff(&body[row], &swapped) <= 1e-14, "{seq} {a:?}");
            for c in [&space[row], &body[row]] {
                let m = matrix(c);
                let identity = row_major(&(m * m.transpose()));
                assert!(max_abs_diff(&identity, &row_major(&Matrix3::identity())) <= 1e-14);
                assert!((m.determinant() - 1.0).abs() <= 1e-14);
            }
        }
    }
}

fn quaternion_columns(header: &[String], rows: &[Vec<String>], prefix: &str) -> Vec<[f64; 4]> {
    let c: Vec<Vec<f64>> = ["x", "y", "z", "w"]
        .iter()
        .map(|axis| numbers(header, rows, &format!("{prefix}_{axis}")))
        .collect();
    (0..rows.len())
        .map(|i| [c[0][i], c[1][i], c[2][i], c[3][i]])
        .collect()
}

fn quat_lets(name: &str, quats: &[[f64; 4]]) -> String {
    let ts = times(quats.len());
    let mut text = String::new();
    for (k, axis) in ["x", "y", "z", "w"].iter().enumerate() {
        let column: Vec<f64> = quats.iter().map(|q| q[k]).collect();
        text += &format!(
            "    let {name}{axis} = interp({ts}, {}, time)\n",
            literal(&column)
        );
    }
    text += &format!("    let {name} = quat_xyzw({name}x, {name}y, {name}z, {name}w)\n");
    text
}

#[test]
fn quaternion_multiplier_and_dcm_match_scipy() {
    let (header, rows) = reference_csv("quaternions.csv");
    let p = quaternion_columns(&header, &rows, "p");
    let q = quaternion_columns(&header, &rows, "q");
    let pq = quaternion_columns(&header, &rows, "pq");
    let body = format!(
        "{}{}    mul = AgQuaternionMultiplier(q1 = p, q2 = q)\n    cp = AgQuaternionToDcm(q = p)\n    cq = AgQuaternionToDcm(q = q)\n    cpq = AgQuaternionToDcm(q = mul.q)\n    back = AgDcmToQuaternion(c = cpq.c)",
        quat_lets("p", &p),
        quat_lets("q", &q)
    );
    let history = run_text(&table_sim(
        rows.len(),
        &body,
        "model.mul.q as pq, model.cp.c as cp, model.cq.c as cq, model.cpq.c as cpq, model.back.q as back",
    ));
    let out_pq = history.value("pq");
    let out_cp = history.value("cp");
    let out_cq = history.value("cq");
    let out_cpq = history.value("cpq");
    let out_back = history.value("back");
    let rp: Vec<Vec<f64>> = (1..=3)
        .flat_map(|i| (1..=3).map(move |j| format!("Rp{i}{j}")))
        .map(|n| numbers(&header, &rows, &n))
        .collect();
    let rpq: Vec<Vec<f64>> = (1..=3)
        .flat_map(|i| (1..=3).map(move |j| format!("Rpq{i}{j}")))
        .map(|n| numbers(&header, &rows, &n))
        .collect();
    for i in 0..rows.len() {
        // The Hamilton product p ⊗ q, raw sign, as the file computes it.
        assert!(max_abs_diff(&out_pq[i], &pq[i]) <= 1e-14, "row {i}");
        // Passive DCMs are the transposes of scipy's active matrices.
        let active_p: Vec<f64> = (0..9).map(|k| rp[k][i]).collect();
        let active_pq: Vec<f64> = (0..9).map(|k| rpq[k][i]).collect();
        assert!(max_abs_diff(&out_cp[i], &row_major(&matrix(&active_p).transpose())) <= 1e-14);
        assert!(max_abs_diff(&out_cpq[i], &row_major(&matrix(&active_pq).transpose())) <= 1e-14);
        // docs/design.md §7: dcm(qmul(a, b)) = dcm(b) · dcm(a) — p first, then q.
        let composed = matrix(&out_cq[i]) * matrix(&out_cp[i]);
        assert!(max_abs_diff(&out_cpq[i], &row_major(&composed)) <= 1e-14);
        // Back to the quaternion: ± the product, with the scalar part made non-negative.
        let sign = if pq[i][3] < 0.0 { -1.0 } else { 1.0 };
        let expected: Vec<f64> = pq[i].iter().map(|v| sign * v).collect();
        assert!(max_abs_diff(&out_back[i], &expected) <= 1e-14, "row {i}");
    }
}

#[test]
fn dcm_to_quaternion_round_trips_over_100000_attitudes() {
    // Pseudo-random unit quaternions from the time (all signs, all Shepperd branches,
    // rotations near 180°); the reference is nalgebra's conversion of the logged DCM.
    let n = 100_000;
    let text = format!(
        "use ag::*\n\nblock T {{\n    let k = time / (1 s)\n    let raw = quat_xyzw(sin(12.9898 * k), sin(78.233 * k), sin(37.719 * k), sin(4.1414 * k + 0.5))\n    let q = raw / norm(raw)\n    to_dcm = AgQuaternionToDcm(q = q)\n    to_quat = AgDcmToQuaternion(c = to_dcm.c)\n    again = AgQuaternionToDcm(q = to_quat.q)\n}}\n\nsim s {{\n    model = T()\n    solver = euler(dt = 1 s)\n    stop = {} s\n    log model.q as q, model.to_dcm.c as c, model.to_quat.q as back, model.again.c as again every 1 s\n}}\n",
        n - 1
    );
    let history = run_text(&text);
    assert_eq!(history.rows.len(), n);
    let q = history.value("q");
    let c = history.value("c");
    let back = history.value("back");
    let again = history.value("again");
    let mut worst_q: f64 = 0.0;
    let mut worst_c: f64 = 0.0;
    let mut branches = [0usize; 4];
    for i in 0..n {
        let m = matrix(&c[i]);
        // nalgebra's own conversion, made scalar-last with w >= 0. dcm(q) = C_BA is the
        // transpose of the active rotation R(q), so q is nalgebra's quaternion of C_BAᵀ.
        let reference =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m.transpose()));
        let mut expected = [reference.i, reference.j, reference.k, reference.w];
        if expected[3] < 0.0 {
            expected = expected.map(|v| -v);
        }
        worst_q = worst_q.max(max_abs_diff(&back[i], &expected));
        // The original quaternion, up to sign.
        let sign = if q[i][3] < 0.0 { -1.0 } else { 1.0 };
        let original: Vec<f64> = q[i].iter().map(|v| sign * v).collect();
        let near_half_turn = q[i][3].abs() < 1e-12;
        if !near_half_turn {
            assert!(max_abs_diff(&back[i], &original) <= 1e-14, "row {i}");
        }
        worst_c = worst_c.max(max_abs_diff(&again[i], &c[i]));
        assert!(back[i][3] >= 0.0);
        let norm = back[i].iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() <= 1e-15, "row {i}: |q| = {norm}");
        let largest = (0..4)
            .max_by(|&a, &b| q[i][a].abs().total_cmp(&q[i][b].abs()))
            .expect("four");
        branches[largest] += 1;
    }
    eprintln!(
        "round trip: worst |q - nalgebra| {worst_q:e}, worst |C - C'| {worst_c:e}, largest components {branches:?}"
    );
    assert!(worst_q <= 1e-14, "{worst_q}");
    assert!(worst_c <= 1e-14, "{worst_c}");
    assert!(branches.iter().all(|&count| count > 10_000), "{branches:?}");
}

#[test]
fn dcm_to_quaternion_handles_half_turns_about_every_axis() {
    // 180° about x, y, z and a diagonal axis: the trace is -1, the w branch is unusable.
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let quats = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [s, s, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let body = format!(
        "{}    to_dcm = AgQuaternionToDcm(q = p)\n    to_quat = AgDcmToQuaternion(c = to_dcm.c)",
        quat_lets("p", &quats)
    );
    let history = run_text(&table_sim(quats.len(), &body, "model.to_quat.q as back"));
    let back = history.value("back");
    for (i, q) in quats.iter().enumerate() {
        // q and -q are the same rotation; these all have w = 0 (or are the identity).
        let plus = max_abs_diff(&back[i], q);
        let minus = max_abs_diff(&back[i], &q.map(|v| -v));
        assert!(plus.min(minus) <= 1e-15, "{q:?} gave {:?}", back[i]);
    }
}

fn random_matrix(rng: &mut Rng) -> Vec<f64> {
    (0..9).map(|_| rng.uniform(-2.0, 2.0)).collect()
}

fn table_of(name: &str, rows: &[Vec<f64>]) -> String {
    let ts = times(rows.len());
    let width = rows[0].len();
    let mut text = String::new();
    for k in 0..width {
        let column: Vec<f64> = rows.iter().map(|r| r[k]).collect();
        text += &format!(
            "    let {name}{k} = interp({ts}, {}, time)\n",
            literal(&column)
        );
    }
    let cells: Vec<String> = (0..width).map(|k| format!("{name}{k}")).collect();
    if width == 9 {
        text += &format!(
            "    let {name} = [{}; {}; {}]\n",
            cells[0..3].join(", "),
            cells[3..6].join(", "),
            cells[6..9].join(", ")
        );
    } else {
        text += &format!("    let {name} = [{}]\n", cells.join(", "));
    }
    text
}

#[test]
fn vector_and_matrix_blocks_match_nalgebra() {
    let mut rng = Rng(11);
    let n = 100;
    let a: Vec<Vec<f64>> = (0..n).map(|_| random_matrix(&mut rng)).collect();
    let b: Vec<Vec<f64>> = (0..n).map(|_| random_matrix(&mut rng)).collect();
    let mut v: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..3).map(|_| rng.uniform(-5.0, 5.0)).collect())
        .collect();
    v[0] = vec![0.0, 0.0, 0.0];
    let body = format!(
        "{}{}{}    norm = AgNormalize3Vector(v = v * (1 m))\n    tr = AgTranspose3x3Matrix(m = a)\n    inverse = AgInvert3x3Matrix(m = a * (1 kg))\n    mv = AgMatrixVectorMultiply3x3(m = a * (1 kg), v = v * (1 m))\n    mm = AgMultiply3x3Matrices(a = a, b = b * (1 s))",
        table_of("a", &a),
        table_of("b", &b),
        table_of("v", &v)
    );
    let history = run_text(&table_sim(
        n,
        &body,
        "model.norm.u as u, model.tr.t as t, model.inverse.inverse as inv, model.mv.y as mv, model.mm.p as mm",
    ));
    let u = history.value("u");
    let t = history.value("t");
    let inv = history.value("inv");
    let mv = history.value("mv");
    let mm = history.value("mm");
    assert_eq!(
        u[0],
        vec![0.0, 0.0, 0.0],
        "the zero vector normalizes to zero"
    );
    for i in 0..n {
        let ma = matrix(&a[i]);
        let mb = matrix(&b[i]);
        let vv = Vector3::new(v[i][0], v[i][1], v[i][2]);
        if i > 0 {
            let expected = vv.normalize();
            assert!(max_abs_diff(&u[i], expected.as_slice()) <= 1e-15);
        }
        assert_eq!(t[i], row_major(&ma.transpose()));
        let expected_inv = ma.try_inverse().expect("a random matrix is regular");
        let scale = expected_inv.abs().max();
        assert!(
            max_abs_diff(&inv[i], &row_major(&expected_inv)) <= 1e-12 * scale,
            "row {i}"
        );
        let product = ma * vv;
        assert!(max_abs_diff(&mv[i], product.as_slice()) <= 1e-14 * product.abs().max().max(1.0));
        let product = ma * mb;
        assert!(max_abs_diff(&mm[i], &row_major(&product)) <= 1e-14 * product.abs().max().max(1.0));
    }
}

#[test]
fn inverting_a_singular_matrix_stops_the_run_naming_the_block() {
    let text = "use ag::*\n\nblock T {\n    inverse = AgInvert3x3Matrix(m = [1, 2, 3; 2, 4, 6; 0, 0, time / (1 s)])\n}\n\nsim s {\n    model = T()\n    solver = euler(dt = 1 s)\n    stop = 2 s\n    log model.inverse.inverse every 1 s\n}\n";
    let history = run_text(text);
    let blk::solve::run::RunEnd::Fault(fault) = &history.end else {
        panic!(
            "a singular matrix must fault, not end with {:?}",
            history.end
        )
    };
    let message = format!("{fault:?}");
    assert!(message.contains("inverse"), "{message}");
}

#[test]
fn cross_product_attitude_determination_recovers_the_dcm_and_keeps_v1_exact() {
    let mut rng = Rng(99);
    let n = 100;
    let mut true_c = Vec::new();
    let mut rows = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
    for i in 0..n {
        let q = UnitQuaternion::from_euler_angles(
            rng.uniform(-3.0, 3.0),
            rng.uniform(-1.5, 1.5),
            rng.uniform(-3.0, 3.0),
        );
        let c_ab = q.to_rotation_matrix().into_inner();
        let v1b = Vector3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        );
        let v2b = Vector3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        );
        let mut v1a = c_ab * v1b;
        let mut v2a = c_ab * v2b;
        // Every other row carries measurement noise in A.
        if i % 2 == 1 {
            v1a += Vector3::new(rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), 0.01);
            v2a += Vector3::new(rng.uniform(-0.05, 0.05), 0.02, rng.uniform(-0.05, 0.05));
        }
        for (k, v) in [v1a, v1b, v2a, v2b].iter().enumerate() {
            rows[k].push(vec![v.x, v.y, v.z]);
        }
        true_c.push(c_ab);
    }
    let body = format!(
        "{}{}{}{}    cpad = AgCpadCrossProductAttDet(v1a = p * (1 m), v1b = q * (1 m), v2a = r * (1 m), v2b = s * (1 m))",
        table_of("p", &rows[0]),
        table_of("q", &rows[1]),
        table_of("r", &rows[2]),
        table_of("s", &rows[3])
    );
    let history = run_text(&table_sim(n, &body, "model.cpad.c_ab as c"));
    let c = history.value("c");
    let vec3 = |v: &Vec<f64>| Vector3::new(v[0], v[1], v[2]);
    for i in 0..n {
        let m = matrix(&c[i]);
        let (v1a, v1b, v2a, v2b) = (
            vec3(&rows[0][i]),
            vec3(&rows[1][i]),
            vec3(&rows[2][i]),
            vec3(&rows[3][i]),
        );
        if i % 2 == 0 {
            assert!(
                max_abs_diff(&c[i], &row_major(&true_c[i])) <= 1e-14,
                "row {i}"
            );
        }
        // V1 is aligned exactly, noise or not.
        let aligned = (m * v1b).normalize() - v1a.normalize();
        assert!(aligned.abs().max() <= 1e-15, "row {i}: {aligned:?}");
        // V2 in A, V2 in B (mapped to A) and V1 are coplanar.
        let triple = v1a
            .normalize()
            .dot(&v2a.normalize().cross(&(m * v2b).normalize()));
        assert!(triple.abs() <= 1e-15, "row {i}: {triple}");
        // The result is a proper rotation.
        assert!(
            max_abs_diff(
                &row_major(&(m * m.transpose())),
                &row_major(&Matrix3::identity())
            ) <= 1e-14
        );
    }
}
