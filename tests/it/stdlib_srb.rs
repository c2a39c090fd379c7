//! `stdlib/srb.blk` against closed-form references computed here: constant and
//! variable-mass translation, torque-free axisymmetric nutation (body rates and the whole
//! attitude), and the first integrals of the torque-free asymmetric body (inertial angular
//! momentum, kinetic energy) over 100 s of RK4 at 1 ms; plus the quaternion's unit norm and
//! the DCM output against the quaternion output. Every model runs through the real pipeline.

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

use super::stdlib_harness::{History, format_exact, literal, run_text};

/// A unit quaternion literal `quat_xyzw(…)` along `axis` by `angle` (scalar last).
fn quaternion_literal(axis: [f64; 3], angle: f64) -> (String, [f64; 4]) {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let s = (angle / 2.0).sin() / n;
    let q = [axis[0] * s, axis[1] * s, axis[2] * s, (angle / 2.0).cos()];
    let cells: Vec<String> = q.iter().map(|v| format_exact(*v)).collect();
    (format!("quat_xyzw({})", cells.join(", ")), q)
}

/// `C_BN` of a scalar-last quaternion, written out here from the textbook form (Shuster's
/// attitude matrix), independently of the library's `dcm`.
fn attitude_matrix(q: &[f64]) -> Matrix3<f64> {
    let [x, y, z, w] = [q[0], q[1], q[2], q[3]];
    Matrix3::new(
        w * w + x * x - y * y - z * z,
        2.0 * (x * y + z * w),
        2.0 * (x * z - y * w),
        2.0 * (x * y - z * w),
        w * w - x * x + y * y - z * z,
        2.0 * (y * z + x * w),
        2.0 * (x * z + y * w),
        2.0 * (y * z - x * w),
        w * w - x * x - y * y + z * z,
    )
}

fn row_major(values: &[f64]) -> Matrix3<f64> {
    Matrix3::from_row_slice(values)
}

fn vector(values: &[f64]) -> Vector3<f64> {
    Vector3::new(values[0], values[1], values[2])
}

fn matrix_literal(m: &Matrix3<f64>) -> String {
    let rows: Vec<String> = (0..3)
        .map(|i| {
            let cells: Vec<String> = (0..3).map(|j| format_exact(m[(i, j)])).collect();
            cells.join(", ")
        })
        .collect();
    format!("[{}]", rows.join("; "))
}

/// A sim of `model` (a `SrbRigidBody(…)` or a block of `blocks`), RK4 at 1 ms.
fn sim(blocks: &str, model: &str, stop: f64, every: f64) -> History {
    let text = format!(
        "use srb::*\n\n{blocks}\n\nsim s {{\n    model = {model}\n    solver = rk4(dt = 1 ms)\n    stop = {stop:e} s\n    log model.acc_n, model.vel_n, model.pos_n, model.alpha_b, model.w_b, model.q_bn, model.c_bn every {every:e} s\n}}\n"
    );
    run_text(&text)
}

fn max_norm_error(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (a - b).norm()
}

#[test]
fn constant_force_in_both_frames_gives_the_parabola() {
    // A body at rest in attitude q0 with no rate: the body force is the constant inertial
    // force C_BNᵀ f_b, so a = g + (f_n + C_BNᵀ f_b)/m and the path is a parabola, which RK4
    // integrates exactly (to rounding).
    let (q0, q) = quaternion_literal([0.3, -0.5, 0.8], 1.1);
    let mass = 2.5;
    let g = Vector3::new(0.0, 0.0, -9.80665);
    let f_n = Vector3::new(3.0, -1.0, 2.0);
    let f_b = Vector3::new(-0.5, 4.0, 1.5);
    let p0 = Vector3::new(10.0, -20.0, 300.0);
    let v0 = Vector3::new(15.0, 2.0, 40.0);
    let model = format!(
        "SrbRigidBody(mass = {mass:e} kg, inertia = diag([0.5, 2, 2]) kg*m^2, pos0_n = {} m, vel0_n = {} m/s, q0 = {q0}, g_n = {} m/s^2, f_n = {} N, f_b = {} N)",
        literal(p0.as_slice()),
        literal(v0.as_slice()),
        literal(g.as_slice()),
        literal(f_n.as_slice()),
        literal(f_b.as_slice()),
    );
    let history = sim("", &model, 10.0, 0.5);
    let c0 = attitude_matrix(&q);
    let a = g + (f_n + c0.transpose() * f_b) / mass;
    let t = history.column("t");
    let acc = history.value("acc_n");
    let vel = history.value("vel_n");
    let pos = history.value("pos_n");
    assert_eq!(t.len(), 21);
    for i in 0..t.len() {
        let time = t[i];
        let v = v0 + a * time;
        let p = p0 + v0 * time + a * (0.5 * time * time);
        assert!(
            max_norm_error(&vector(&acc[i]), &a) <= 1e-13 * a.norm(),
            "t = {time}"
        );
        assert!(
            max_norm_error(&vector(&vel[i]), &v) <= 1e-12 * v.norm(),
            "t = {time}"
        );
        assert!(
            max_norm_error(&vector(&pos[i]), &p) <= 1e-12 * p.norm(),
            "t = {time}"
        );
    }
}

/// The top level with all 32 inputs: a mass and an inertia that fall linearly with time
/// (`mass = m0 - k t`, `izz = i0 - c t`), constant inertial force and a torque about body z,
/// and initial conditions driven by signals that change after t0 (which must be ignored).
const VARIABLE_MASS: &str = "block VariableMass {
    param m0: kg = 100 kg
    param k: kg/s = 4 kg/s
    param i0: kg*m^2 = 20 kg*m^2
    param c: kg*m^2/s = 0.5 kg*m^2/s
    out acc_n: vec3<m/s^2>
    out vel_n: vec3<m/s>
    out pos_n: vec3<m>
    out alpha_b: vec3<rad/s^2>
    out w_b: vec3<rad/s>
    out q_bn: quat
    out c_bn: mat3<1>
    body = SrbATopLevel(g_n = [0, 0, 0] m/s^2, f_n = [200, 0, -100] N, f_b = [0, 0, 0] N,
        torque_b = [0, 0, 3] N*m, mass = m0 - k * time,
        ixx = 10 kg*m^2, iyy = 12 kg*m^2, izz = i0 - c * time,
        ixy = 0 kg*m^2, iyz = 0 kg*m^2, izx = 0 kg*m^2,
        vel0_n = [1, 2, 3] m/s + time * [5, 5, 5] m/s^2,
        pos0_n = [10, 20, 30] m - time * [1, 1, 1] m/s,
        w0_b = [0, 0, 0.2] rad/s + time * [1, 1, 1] rad/s^2,
        q0 = quat_xyzw(0, 0, 0, 1))
    acc_n = body.acc_n
    vel_n = body.vel_n
    pos_n = body.pos_n
    alpha_b = body.alpha_b
    w_b = body.w_b
    q_bn = body.q_bn
    c_bn = body.c_bn
}";

#[test]
fn variable_mass_and_inertia_follow_the_rocket_equation() {
    let history = sim(VARIABLE_MASS, "VariableMass()", 20.0, 1.0);
    let (m0, k, i0, c) = (100.0, 4.0, 20.0, 0.5);
    let force = Vector3::new(200.0, 0.0, -100.0);
    let (v0, p0) = (Vector3::new(1.0, 2.0, 3.0), Vector3::new(10.0, 20.0, 30.0));
    let t = history.column("t");
    let vel = history.value("vel_n");
    let pos = history.value("pos_n");
    let acc = history.value("acc_n");
    let rate = history.value("w_b");
    let alpha = history.value("alpha_b");
    assert_eq!(t.len(), 21);
    for i in 0..t.len() {
        let time = t[i];
        let m = m0 - k * time;
        // v = v0 + F/k ln(m0/m); x = x0 + v0 t + F/k (t + m/k ln(m/m0)).
        let v = v0 + force / k * (m0 / m).ln();
        let p = p0 + v0 * time + force / k * (time + m / k * (m / m0).ln());
        let inertia = i0 - c * time;
        let wz = 0.2 + 3.0 / c * (i0 / inertia).ln();
        assert!(
            max_norm_error(&vector(&acc[i]), &(force / m)) <= 1e-13,
            "t = {time}"
        );
        assert!(
            max_norm_error(&vector(&vel[i]), &v) <= 1e-10 * v.norm(),
            "t = {time}"
        );
        assert!(
            max_norm_error(&vector(&pos[i]), &p) <= 1e-10 * p.norm(),
            "t = {time}"
        );
        let expected_rate = Vector3::new(0.0, 0.0, wz);
        assert!(
            max_norm_error(&vector(&rate[i]), &expected_rate) <= 1e-10,
            "t = {time}"
        );
        let expected_alpha = Vector3::new(0.0, 0.0, 3.0 / inertia);
        assert!(
            max_norm_error(&vector(&alpha[i]), &expected_alpha) <= 1e-13,
            "t = {time}"
        );
    }
    // Spinning about z from the identity: the attitude is the rotation by the integral of
    // wz, so q = [0, 0, sin(φ/2), cos(φ/2)] with φ = 0.2 t + 3/c ∫ ln(i0/I) dt.
    let q = history.value("q_bn");
    for i in 0..t.len() {
        let time = t[i];
        let inertia = i0 - c * time;
        let phi = 0.2 * time + 3.0 / c * (time + inertia / c * (inertia / i0).ln());
        let expected = [0.0, 0.0, (phi / 2.0).sin(), (phi / 2.0).cos()];
        for (got, want) in q[i].iter().zip(expected) {
            assert!((got - want).abs() <= 1e-10, "t = {time}: {:?}", q[i]);
        }
    }
}

#[test]
fn torque_free_axisymmetric_body_nutates_as_the_closed_form() {
    // J = diag(It, It, Ia): ω3 is constant, (ω1 + iω2) turns at λ = (It − Ia) ω3 / It, and
    // the attitude is a rotation about the fixed inertial H at |H|/It composed with a spin
    // about body z at λ: R(t) = Rot(h, |H| t / It) R0 Rot(z, λ t), C_BN = Rᵀ.
    let (it, ia) = (2.0, 1.2);
    let w0 = Vector3::new(0.3, -0.2, 1.5);
    let (q0, q) = quaternion_literal([1.0, 2.0, -0.5], 0.7);
    let model = format!(
        "SrbRigidBody(mass = 3 kg, inertia = diag([{it:e}, {it:e}, {ia:e}]) kg*m^2, w0_b = {} rad/s, q0 = {q0})",
        literal(w0.as_slice())
    );
    let history = sim("", &model, 20.0, 0.1);
    let c0 = attitude_matrix(&q);
    let inertia = Matrix3::from_diagonal(&Vector3::new(it, it, ia));
    let h_n = c0.transpose() * inertia * w0;
    let lambda = (it - ia) * w0.z / it;
    let t = history.column("t");
    let rates = history.value("w_b");
    let dcms = history.value("c_bn");
    assert_eq!(t.len(), 201);
    let mut worst_rate: f64 = 0.0;
    let mut worst_dcm: f64 = 0.0;
    for i in 0..t.len() {
        let time = t[i];
        let (s, c) = (lambda * time).sin_cos();
        let expected = Vector3::new(w0.x * c + w0.y * s, w0.y * c - w0.x * s, w0.z);
        worst_rate = worst_rate.max((vector(&rates[i]) - expected).norm());
        let precession =
            Rotation3::from_axis_angle(&Unit::new_normalize(h_n), h_n.norm() / it * time);
        let spin = Rotation3::from_axis_angle(&Vector3::z_axis(), lambda * time);
        let r = precession.matrix() * c0.transpose() * spin.matrix();
        worst_dcm = worst_dcm.max((row_major(&dcms[i]) - r.transpose()).abs().max());
    }
    eprintln!(
        "nutation: worst body rate error {worst_rate:e} rad/s, worst DCM element {worst_dcm:e}"
    );
    assert!(worst_rate <= 1e-10, "body rates off by {worst_rate:e}");
    assert!(worst_dcm <= 1e-10, "attitude off by {worst_dcm:e}");
}

/// The asymmetric tumbling body of the conservation test, with products of inertia.
fn tumbling() -> (Matrix3<f64>, Vector3<f64>, [f64; 4], History) {
    let inertia = Matrix3::new(3.0, 0.1, -0.2, 0.1, 2.0, 0.05, -0.2, 0.05, 1.0);
    // Mostly about the intermediate axis, so the body tumbles.
    let w0 = Vector3::new(0.05, 1.0, -0.1);
    let (q0, q) = quaternion_literal([-0.4, 0.1, 0.9], 2.3);
    let model = format!(
        "SrbRigidBody(mass = 7 kg, inertia = {} kg*m^2, w0_b = {} rad/s, q0 = {q0})",
        matrix_literal(&inertia),
        literal(w0.as_slice())
    );
    let history = sim("", &model, 100.0, 0.5);
    (inertia, w0, q, history)
}

#[test]
fn torque_free_asymmetric_body_keeps_momentum_and_energy() {
    let (inertia, w0, q0, history) = tumbling();
    let h0 = attitude_matrix(&q0).transpose() * inertia * w0;
    let energy0 = 0.5 * w0.dot(&(inertia * w0));
    let rates = history.value("w_b");
    let dcms = history.value("c_bn");
    assert_eq!(rates.len(), 201);
    // The body really tumbles: the rate about the intermediate axis changes sign.
    assert!(rates.iter().any(|w| w[1] < -0.5), "no tumble");
    let mut worst_h: f64 = 0.0;
    let mut worst_e: f64 = 0.0;
    for (w, c) in rates.iter().zip(&dcms) {
        let w = vector(w);
        let h = row_major(c).transpose() * inertia * w;
        worst_h = worst_h.max((h - h0).norm() / h0.norm());
        worst_e = worst_e.max((0.5 * w.dot(&(inertia * w)) - energy0).abs() / energy0);
    }
    eprintln!(
        "tumbler over 100 s: |H_N - H_N(0)|/|H_N(0)| {worst_h:e}, |T - T(0)|/T(0) {worst_e:e}"
    );
    assert!(
        worst_h <= 1e-9,
        "inertial angular momentum drifts by {worst_h:e}"
    );
    assert!(worst_e <= 1e-9, "kinetic energy drifts by {worst_e:e}");
}

#[test]
fn quaternion_keeps_unit_norm_and_the_dcm_is_its_matrix() {
    // The quaternion state is renormalized after every accepted step, so the norm is 1 to
    // rounding. Without that, RK4 lets it drift: the same body with a plain `vec4` state
    // (below) ends the 100 s more than 1e-15 off, so the bound here can fail.
    let (_, _, _, history) = tumbling();
    let quaternions = history.value("q_bn");
    let dcms = history.value("c_bn");
    let mut worst_norm: f64 = 0.0;
    let mut worst_dcm: f64 = 0.0;
    let mut worst_orthonormal: f64 = 0.0;
    for (q, c) in quaternions.iter().zip(&dcms) {
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        worst_norm = worst_norm.max((norm - 1.0).abs());
        let c = row_major(c);
        worst_dcm = worst_dcm.max((c - attitude_matrix(q)).abs().max());
        worst_orthonormal =
            worst_orthonormal.max((c * c.transpose() - Matrix3::identity()).abs().max());
    }
    eprintln!(
        "quaternion: norm {worst_norm:e}, DCM vs dcm(q) {worst_dcm:e}, C Cᵀ - I {worst_orthonormal:e}"
    );
    assert!(worst_norm <= 1e-15, "quaternion norm off by {worst_norm:e}");
    assert!(
        worst_dcm <= 1e-15,
        "DCM differs from dcm(q) by {worst_dcm:e}"
    );
    assert!(
        worst_orthonormal <= 4e-15,
        "DCM not orthonormal: {worst_orthonormal:e}"
    );
}

/// The tumbling body's attitude as a plain `vec4` state (not renormalized): the norm's
/// drift, the control for the bound above.
const UNNORMALIZED: &str = "block Free {
    param inertia: mat3<kg*m^2> = [3, 0.1, -0.2; 0.1, 2, 0.05; -0.2, 0.05, 1] kg*m^2
    out drift: 1
    state rate: vec3<rad/s> = [0.05, 1, -0.1] rad/s
    state att: vec4<1> = [0, 0, 0, 1]
    let q = quat_xyzw(att[1], att[2], att[3], att[4])
    let dq = 0.5 * qmul(q, quat_xyzw(rate.x * 1 s, rate.y * 1 s, rate.z * 1 s, 0)) / 1 s
    der rate = inv(inertia) * (-cross(rate, inertia * rate))
    der att = [dq.x, dq.y, dq.z, dq.w]
    drift = norm(att) - 1
}

sim s {
    model = Free()
    solver = rk4(dt = 1 ms)
    stop = 100 s
    log model.drift every 10 s
}
";

#[test]
fn without_renormalization_the_norm_drifts_beyond_the_bound() {
    let history = run_text(UNNORMALIZED);
    let worst = history
        .column("drift")
        .iter()
        .fold(0.0_f64, |worst, d| worst.max(d.abs()));
    eprintln!("unnormalized vec4 control: norm drift {worst:e}");
    assert!(worst > 1e-15, "the control does not drift: {worst:e}");
}

#[test]
fn root_arguments_that_are_calls_or_matrix_literals_reach_the_model() {
    // `model = SrbRigidBody(inertia = diag(…), q0 = quat_xyzw(…))`: arguments of the sim's
    // model that constant folding does not reduce (calls, matrix literals) once fell back
    // to the params' defaults without a word. A 90° yaw must show in the DCM at t0 and
    // the inertia in the angular acceleration under a torque.
    let (q0, _) = quaternion_literal([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
    let model = format!(
        "SrbRigidBody(inertia = diag([2, 4, 8]) kg*m^2, q0 = {q0}, torque_b = [2, 4, 8] N*m)"
    );
    let history = sim("", &model, 0.001, 0.001);
    let c = row_major(&history.value("c_bn")[0]);
    let expected = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    assert!((c - expected).abs().max() <= 1e-15, "{c}");
    let alpha = vector(&history.value("alpha_b")[0]);
    assert!(
        (alpha - Vector3::new(1.0, 1.0, 1.0)).norm() <= 1e-15,
        "{alpha}"
    );
}
