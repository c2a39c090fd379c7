//! The BOOM sensors of `stdlib/fcs.blk` (§3.1.41–3.1.49): each error term (bias, scale
//! factor, cross-axis sensitivity, sensor frame, lever arm) against values worked out by
//! hand in the comments, the solar sensor's slit boundary, the noise's statistics, and the
//! IMU's dead reckoning against the true state of an `srb::SrbRigidBody` with zero noise.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::stdlib_harness::{History, format_exact, literal, run_text};

/// Run `body` as block `T` (no ports) for `stop` seconds, RK4 at `dt`, logging `log`.
fn run_block(body: &str, stop: &str, dt: &str, log: &str, every: &str) -> History {
    let text = format!(
        "use fcs::*\nuse srb::*\n\nblock T {{\n{body}\n}}\n\nsim s {{\n    model = T()\n    solver = rk4(dt = {dt})\n    stop = {stop}\n    seed = 7\n    log {log} every {every}\n}}\n"
    );
    run_text(&text)
}

fn close(got: &[f64], want: &[f64], tolerance: f64) -> bool {
    got.len() == want.len()
        && got
            .iter()
            .zip(want)
            .all(|(g, w)| (g - w).abs() <= tolerance)
}

#[test]
fn accelerometers_apply_lever_arm_frame_bias_scale_and_cross_axis_terms() {
    // Case 1: spin r = 2 rad/s about body z, sensor 0.5 m ahead of the mass centre along
    // body x: centripetal ω × (ω × r) = [-2, 0, 0] m/s², so with acc_b = [1, 2, 3] the point
    // accelerates at [-1, 2, 3]. t_sb picks body y, z, x as sensor x, y, z: a_S = [2, 3, -1].
    // Readings, bias + S a_S with S = [1.1, 0.01, -0.02; 0.03, 0.9, 0; 0, 0.05, 1]:
    //   x: 0.1 + 2.2 + 0.03 + 0.02 = 2.35; y: -0.2 + 0.06 + 2.7 = 2.56; z: 0.3 + 0.15 - 1 = -0.55.
    // The single-axis accelerometer with the first row: 0.1 + 2.35 - 0.1 = 2.35.
    // Case 2: q̇ = 1 rad/s² and the sensor 0.2 m along body z (waterline) from the mass
    // centre, no rate: α × r = [0.2, 0, 0] (the vector form of eq. 92; the printed eq. 93
    // would give -0.2 for its (pr - q̇) Δ_WL term), identity sensor: [0.2, 0, 0].
    let body = "
    let spin = [0, 0, 2] rad/s
    let still = [0, 0, 0] rad/s
    let no_alpha = [0, 0, 0] rad/s^2
    three = FcsThreeAxisAccelerometer(sl = 1.5 m, wl = -0.3 m, bl = 0.2 m,
        bias = [0.1, -0.2, 0.3] m/s^2,
        sensitivity = [1.1, 0.01, -0.02; 0.03, 0.9, 0; 0, 0.05, 1],
        t_sb = [0, 1, 0; 0, 0, 1; 1, 0, 0],
        acc_b = [1, 2, 3] m/s^2, w_b = spin, alpha_b = no_alpha, cg = [1, 0.2, -0.3] m)
    single = FcsSingleAxisAccelerometer(sl = 1.5 m, wl = -0.3 m, bl = 0.2 m,
        bias = 0.1 m/s^2, scale = 1.1, cross_y = 0.01, cross_z = -0.02,
        t_sb = [0, 1, 0; 0, 0, 1; 1, 0, 0],
        acc_b = [1, 2, 3] m/s^2, w_b = spin, alpha_b = no_alpha, cg = [1, 0.2, -0.3] m)
    pitch = FcsThreeAxisAccelerometer(wl = 0.2 m, acc_b = [0, 0, 0] m/s^2, w_b = still,
        alpha_b = [0, 1, 0] rad/s^2)
";
    let history = run_block(
        body,
        "0.01 s",
        "1 ms",
        "model.three.reading, model.single.reading, model.pitch.reading",
        "10 ms",
    );
    let three = history.value("three.reading");
    let single = history.column("single.reading");
    let pitch = history.value("pitch.reading");
    for i in 0..three.len() {
        assert!(
            close(&three[i], &[2.35, 2.56, -0.55], 1e-14),
            "{:?}",
            three[i]
        );
        assert!((single[i] - 2.35).abs() <= 1e-14, "{}", single[i]);
        assert!(close(&pitch[i], &[0.2, 0.0, 0.0], 1e-15), "{:?}", pitch[i]);
    }
}

#[test]
fn gyroscopes_and_magnetometers_apply_frame_bias_scale_and_cross_axis_terms() {
    // Gyro: w_b = [0.1, -0.2, 0.3]; t_sb = C3(90°) = [0, 1, 0; -1, 0, 0; 0, 0, 1] gives
    // w_S = [-0.2, -0.1, 0.3]. S = [2, 0.1, 0; 0, 1, -0.5; 0.2, 0, 1], bias [0.01, 0.02, 0.03]:
    //   x: 0.01 - 0.4 - 0.01 = -0.4; y: 0.02 - 0.1 - 0.15 = -0.23; z: 0.03 - 0.04 + 0.3 = 0.29.
    // Single-axis with the first row: -0.4.
    // Magnetometer: field [0.6, 0, 0.8] inertial; the body is rolled 90° (c_bn = C1(90°) =
    // [1, 0, 0; 0, 0, 1; 0, -1, 0]): m_B = [0.6, 0.8, 0]; identity sensor frame;
    // S = [1, 0, 0.5; 0.1, 1.2, 0; 0, 0, 1], bias [0, -0.1, 0.05]:
    //   x: 0.6; y: -0.1 + 0.06 + 0.96 = 0.92; z: 0.05. Single-axis, scale 0.9, cross_y 0.25:
    //   0.54 + 0.2 = 0.74, plus bias 0.01 = 0.75.
    let body = "
    gyro = FcsThreeAxisRateGyroscope(bias = [0.01, 0.02, 0.03] rad/s,
        sensitivity = [2, 0.1, 0; 0, 1, -0.5; 0.2, 0, 1],
        t_sb = [0, 1, 0; -1, 0, 0; 0, 0, 1], w_b = [0.1, -0.2, 0.3] rad/s)
    gyro1 = FcsSingleAxisRateGyroscope(bias = 0.01 rad/s, scale = 2, cross_y = 0.1,
        t_sb = [0, 1, 0; -1, 0, 0; 0, 0, 1], w_b = [0.1, -0.2, 0.3] rad/s)
    mag = FcsThreeAxisMagnetometer(field_n = [0.6, 0, 0.8], bias = [0, -0.1, 0.05],
        sensitivity = [1, 0, 0.5; 0.1, 1.2, 0; 0, 0, 1], c_bn = [1, 0, 0; 0, 0, 1; 0, -1, 0])
    mag1 = FcsSingleAxisMagnetometer(field_n = [0.6, 0, 0.8], bias = 0.01, scale = 0.9,
        cross_y = 0.25, c_bn = [1, 0, 0; 0, 0, 1; 0, -1, 0])
    gps = FcsGps(pos_bias = [1, -2, 3] m, vel_bias = [0.5, 0, -0.5] m/s,
        pos_n = [100, 200, -300] m, vel_n = [10, 20, 30] m/s)
";
    let history = run_block(
        body,
        "0.01 s",
        "1 ms",
        "model.gyro.reading, model.gyro1.reading, model.mag.reading, model.mag1.reading, model.gps.position, model.gps.velocity",
        "10 ms",
    );
    for row in history.value("gyro.reading") {
        assert!(close(&row, &[-0.4, -0.23, 0.29], 1e-15), "{row:?}");
    }
    for v in history.column("gyro1.reading") {
        assert!((v + 0.4).abs() <= 1e-15, "{v}");
    }
    for row in history.value("mag.reading") {
        assert!(close(&row, &[0.6, 0.92, 0.05], 1e-15), "{row:?}");
    }
    for v in history.column("mag1.reading") {
        assert!((v - 0.75).abs() <= 1e-15, "{v}");
    }
    for row in history.value("gps.position") {
        assert!(close(&row, &[101.0, 198.0, -297.0], 1e-12), "{row:?}");
    }
    for row in history.value("gps.velocity") {
        assert!(close(&row, &[10.5, 20.0, 29.5], 1e-14), "{row:?}");
    }
}

#[test]
fn solar_sensor_sees_the_sun_only_through_its_slit() {
    // Slit half-widths 5° (XY plane) and 4° (XZ plane); body and sensor aligned with the
    // inertial axes unless stated. The sun's inertial direction is
    // [cos θ cos ψ, cos θ sin ψ, -sin θ].
    let cases = [
        ("azimuth_inside", "psi_sun = 4.9 deg", "eye(3)", 1.0),
        ("azimuth_outside", "psi_sun = 5.1 deg", "eye(3)", 0.0),
        ("azimuth_negative", "psi_sun = -4.9 deg", "eye(3)", 1.0),
        ("elevation_inside", "theta_sun = 3.9 deg", "eye(3)", 1.0),
        ("elevation_outside", "theta_sun = -4.1 deg", "eye(3)", 0.0),
        ("behind", "psi_sun = 180 deg", "eye(3)", 0.0),
        // Body yawed by 90° (c_bn = C3(90°)) and the sun at azimuth 90°: straight ahead.
        (
            "yawed",
            "psi_sun = 90 deg",
            "[0, 1, 0; -1, 0, 0; 0, 0, 1]",
            1.0,
        ),
        (
            "yawed_away",
            "psi_sun = 0 deg",
            "[0, 1, 0; -1, 0, 0; 0, 0, 1]",
            0.0,
        ),
    ];
    let mut body = String::new();
    let mut log = Vec::new();
    for (name, sun, c_bn, _) in &cases {
        body += &format!(
            "    {name} = FcsSolarSensor(gamma_ij = 5 deg, gamma_ik = 4 deg, {sun}, c_bn = {c_bn})\n"
        );
        log.push(format!("model.{name}.lit"));
    }
    let history = run_block(&body, "0.01 s", "1 ms", &log.join(", "), "10 ms");
    for (name, _, _, expected) in &cases {
        for v in history.column(&format!("{name}.lit")) {
            assert_eq!(v, *expected, "{name}");
        }
    }
}

#[test]
fn sensor_noise_has_the_given_mean_and_standard_deviation() {
    // 10^4 draws, one per 1 ms major step: the mean within 4 standard errors of the bias
    // and the sample standard deviation within 4 of its standard errors (sd/sqrt(2n)).
    let body = "
    gyro = FcsThreeAxisRateGyroscope(bias = [0.5, 0, -0.5] rad/s, sd = [0.1, 0.2, 0.05] rad/s,
        w_b = [0, 0, 0] rad/s)
";
    let history = run_block(body, "9.999 s", "1 ms", "model.gyro.reading", "1 ms");
    let rows = history.value("gyro.reading");
    let n = rows.len() as f64;
    assert!(rows.len() >= 10_000, "{}", rows.len());
    for (axis, (bias, sd)) in [(0.5, 0.1), (0.0, 0.2), (-0.5, 0.05)]
        .into_iter()
        .enumerate()
    {
        let mean = rows.iter().map(|r| r[axis]).sum::<f64>() / n;
        let var = rows.iter().map(|r| (r[axis] - mean).powi(2)).sum::<f64>() / (n - 1.0);
        assert!(
            (mean - bias).abs() <= 4.0 * sd / n.sqrt(),
            "axis {axis}: mean {mean}"
        );
        assert!(
            (var.sqrt() - sd).abs() <= 4.0 * sd / (2.0 * n).sqrt(),
            "axis {axis}: sd {}",
            var.sqrt()
        );
    }
    // The three axes draw independently.
    let distinct = rows.iter().filter(|r| r[0] - 0.5 != r[1]).count();
    assert!(distinct as f64 > 0.99 * n);
}

/// 3-2-1 Euler angles of a `C_BN` (`C_BN = C1(φ) C2(θ) C3(ψ)`).
fn euler_of(c: &Matrix3<f64>) -> [f64; 3] {
    [
        c[(1, 2)].atan2(c[(2, 2)]),
        -c[(0, 2)].asin(),
        c[(0, 1)].atan2(c[(0, 0)]),
    ]
}

#[test]
fn imu_dead_reckons_the_true_state_with_perfect_sensors() {
    // A pushed, torqued, tumbling body in a flat-Earth NED frame (gravity +z). Two zero-noise
    // IMUs at the mass centre, one with a rotated sensor frame: both must integrate back the
    // true position, body velocity and Euler angles.
    let (phi, theta, psi) = (0.3, -0.2, 1.0);
    // C_BN = C1(φ) C2(θ) C3(ψ) is the transpose of the active rotation Rz(ψ) Ry(θ) Rx(φ).
    let active = Rotation3::from_euler_angles(phi, theta, psi);
    let q = UnitQuaternion::from_rotation_matrix(&active);
    // nalgebra's quaternion is the active body-to-inertial rotation; the inertial-to-body
    // quaternion of docs/design.md §7 has the same vector part and scalar (its DCM is the transpose).
    let q0 = format!(
        "quat_xyzw({}, {}, {}, {})",
        format_exact(q.i),
        format_exact(q.j),
        format_exact(q.k),
        format_exact(q.w)
    );
    let body = format!(
        "
    body = SrbRigidBody(mass = 5 kg, inertia = [0.4, 0.01, 0; 0.01, 0.6, 0.02; 0, 0.02, 0.7] kg*m^2,
        pos0_n = [0, 0, -1000] m, vel0_n = [200, 10, -30] m/s, w0_b = [3, 0.2, -0.1] rad/s,
        q0 = {q0}, g_n = [0, 0, 9.80665] m/s^2, f_b = [-20, 3, -5] N,
        torque_b = [0.05, 0.02, -0.03] N*m)
    let acc_b = body.c_bn * body.acc_n
    imu = FcsInertialMeasurementUnit(pos0_n = body.pos_n, euler0 = {} rad,
        vel0_b = body.c_bn * body.vel_n, acc_b = acc_b, w_b = body.w_b, alpha_b = body.alpha_b)
    turned = FcsInertialMeasurementUnit(t_sb = [0, 0, 1; 1, 0, 0; 0, 1, 0],
        pos0_n = body.pos_n, euler0 = {} rad,
        vel0_b = body.c_bn * body.vel_n, acc_b = acc_b, w_b = body.w_b, alpha_b = body.alpha_b)
",
        literal(&[phi, theta, psi]),
        literal(&[phi, theta, psi]),
    );
    let log = "model.body.pos_n, model.body.vel_n, model.body.c_bn, model.body.w_b, \
        model.imu.pos_n, model.imu.vel_b, model.imu.euler, model.imu.gyro, model.imu.accel, \
        model.turned.pos_n, model.turned.vel_b, model.turned.euler, model.turned.gyro";
    let history = run_block(&body, "5 s", "1 ms", log, "100 ms");
    let pos = history.value("body.pos_n");
    let vel = history.value("body.vel_n");
    let dcm = history.value("body.c_bn");
    let rate = history.value("body.w_b");
    assert_eq!(pos.len(), 51);
    // The roll angle wraps; compare angles through their sine and cosine.
    let angle_error = |a: f64, b: f64| (a - b).sin().abs().max(1.0 - (a - b).cos());
    // Both sides integrate the same motion with RK4 at 1 ms, the truth through a quaternion
    // and the IMU through Euler angles, so they differ by truncation errors only; the
    // bounds are about ten times what was measured (position 7.1e-9 m, velocity
    // 3.0e-9 m/s of 200 m/s, angles 1.1e-12 rad).
    for imu in ["imu", "turned"] {
        let imu_pos = history.value(&format!("{imu}.pos_n"));
        let imu_vel = history.value(&format!("{imu}.vel_b"));
        let imu_euler = history.value(&format!("{imu}.euler"));
        let (mut worst_p, mut worst_v, mut worst_e) = (0.0_f64, 0.0_f64, 0.0_f64);
        for i in 0..pos.len() {
            let c = Matrix3::from_row_slice(&dcm[i]);
            let v_b = c * Vector3::from_row_slice(&vel[i]);
            let truth = euler_of(&c);
            assert!(truth[1].abs() < 1.2, "pitch {} too near 90°", truth[1]);
            let p_err =
                (Vector3::from_row_slice(&imu_pos[i]) - Vector3::from_row_slice(&pos[i])).norm();
            worst_p = worst_p.max(p_err);
            worst_v = worst_v.max((Vector3::from_row_slice(&imu_vel[i]) - v_b).norm());
            for k in 0..3 {
                worst_e = worst_e.max(angle_error(imu_euler[i][k], truth[k]));
            }
        }
        eprintln!("{imu}: position {worst_p:e} m, velocity {worst_v:e} m/s, angles {worst_e:e}");
        assert!(worst_p <= 1e-7, "{imu} position off by {worst_p:e} m");
        assert!(worst_v <= 3e-8, "{imu} velocity off by {worst_v:e} m/s");
        assert!(
            worst_e <= 1e-10,
            "{imu} Euler angles off by {worst_e:e} rad"
        );
    }
    // The gyro outputs are the body rates in sensor axes.
    let gyro = history.value("imu.gyro");
    let turned = history.value("turned.gyro");
    for i in 0..rate.len() {
        let w = Vector3::from_row_slice(&rate[i]);
        assert!(close(&gyro[i], w.as_slice(), 1e-15));
        assert!(
            close(&turned[i], &[w.z, w.x, w.y], 1e-15),
            "{:?}",
            turned[i]
        );
    }
}
