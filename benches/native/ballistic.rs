//! The 14-state 6-DOF ballistic workload `ballistic6dof` (benches/WORKLOAD.md,
//! "State", "Constants", "Right-hand side", "Initial state, integrator,
//! output").

use crate::atmosphere::density;
use crate::gravity::{J2_TO_J5, RE, zonal_acceleration};
use crate::linalg::{Mat3, Vec3, cross, dot, inverse, mat_t_vec, mat_vec, norm};

/// Number of states: r (3), v (3), q (4, scalar last), w (3), x_f (1).
pub const STATES: usize = 14;

/// The state vector, in benches/WORKLOAD.md order:
/// `rx ry rz vx vy vz qx qy qz qw p q r x_f`.
pub type State = [f64; STATES];

/// One recorded row: `t` followed by the 14 states.
pub type Row = [f64; STATES + 1];

/// CSV header of the recorded rows (benches/WORKLOAD.md, "What `blk run` must write").
pub const CSV_HEADER: &str = "t,r.x,r.y,r.z,v.x,v.y,v.z,q.x,q.y,q.z,q.w,w.x,w.y,w.z,xf";

/// Short names of the states, for printing the final state.
pub const STATE_NAMES: [&str; STATES] = [
    "rx", "ry", "rz", "vx", "vy", "vz", "qx", "qy", "qz", "qw", "p", "q", "r", "xf",
];

/// Fixed RK4 step, s.
pub const DT: f64 = 1e-3;

/// A row is recorded every this many steps (plus t = 0 and the final step).
pub const RECORD_EVERY: usize = 100;

/// Vehicle mass, kg.
const MASS: f64 = 50.0;
/// Drag coefficient times reference area, m^2 (Cd = 0.3, S = 0.01 m^2).
const CD_S: f64 = 0.3 * 0.01;
/// Roll-rate filter time constant, s.
const TAU: f64 = 0.05;
/// Roll gain k_L on the filtered roll rate, N m s.
const K_ROLL: f64 = 0.2;
/// Pitch/yaw rate damping k_D, N m s.
const K_DAMP: f64 = 0.05;
/// Full inertia matrix, kg m^2 (with the 0.01 product of inertia).
const INERTIA: Mat3 = [[0.5, 0.01, 0.0], [0.01, 2.0, 0.0], [0.0, 0.0, 2.0]];

/// Vehicle properties needed at every evaluation of the right-hand side.
#[derive(Clone, Debug)]
pub struct Vehicle {
    /// Inertia matrix I, kg m^2.
    inertia: Mat3,
    /// Its inverse, precomputed once (allowed by benches/WORKLOAD.md item 8).
    inertia_inv: Mat3,
}

impl Vehicle {
    /// The vehicle of benches/WORKLOAD.md "Constants".
    pub fn reference() -> Self {
        // The constant matrix is regular (det = 1.9998), so the inverse
        // always exists; a failure here would be a programming error.
        let inertia_inv = inverse(&INERTIA).expect("reference inertia is regular");
        Vehicle {
            inertia: INERTIA,
            inertia_inv,
        }
    }
}

/// The initial state of benches/WORKLOAD.md: r0 = (Re + 1000, 0, 0) m,
/// v0 = (250, 0, 400) m/s, q0 = identity, w0 = (20, 0.1, 0) rad/s, x_f0 = 0.
pub fn initial_state() -> State {
    let mut x = [0.0; STATES];
    x[0] = RE + 1000.0;
    x[3] = 250.0;
    x[5] = 400.0;
    x[9] = 1.0;
    x[10] = 20.0;
    x[11] = 0.1;
    x
}

/// Direction cosine matrix inertial -> body from q = (x, y, z, w), in exactly
/// the unit-quaternion form of benches/WORKLOAD.md item 4: inside the RK4 stages `q`
/// is not exactly unit, and this particular form is what fixes the round-off
/// driven out-of-plane motion (ry, vy).
#[inline(always)]
pub fn dcm(q: &[f64; 4]) -> Mat3 {
    let [x, y, z, w] = *q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + z * w),
            2.0 * (x * z - y * w),
        ],
        [
            2.0 * (x * y - z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + x * w),
        ],
        [
            2.0 * (x * z + y * w),
            2.0 * (y * z - x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Quaternion kinematics, scalar last, passive (benches/WORKLOAD.md item 9):
/// `d(qx,qy,qz)/dt = 0.5 (qw w - w × qv)`, `dqw/dt = -0.5 w · qv`.
#[inline(always)]
pub fn quaternion_rate(q: &[f64; 4], w: &Vec3) -> [f64; 4] {
    let qv = [q[0], q[1], q[2]];
    let qw = q[3];
    let wxq = cross(w, &qv);
    [
        0.5 * (qw * w[0] - wxq[0]),
        0.5 * (qw * w[1] - wxq[1]),
        0.5 * (qw * w[2] - wxq[2]),
        -0.5 * dot(w, &qv),
    ]
}

/// Right-hand side f(x) of benches/WORKLOAD.md items 1–9.
#[inline(always)]
pub fn rhs(x: &State, vehicle: &Vehicle) -> State {
    let r = [x[0], x[1], x[2]];
    let v = [x[3], x[4], x[5]];
    let q = [x[6], x[7], x[8], x[9]];
    let w = [x[10], x[11], x[12]];
    let x_f = x[13];

    // 1-3: gravity, altitude, density. The atmosphere is at rest in ECI, so
    // the air-relative velocity is the inertial velocity.
    let a_grav = zonal_acceleration(&r, &J2_TO_J5);
    let rho = density(norm(&r) - RE);

    // 4-5: drag in body axes, rotated back with Cᵀ (C is not exactly
    // orthogonal inside the RK4 stages; that is intended, see item 5).
    let c = dcm(&q);
    let v_body = mat_vec(&c, &v);
    let drag_factor = -0.5 * rho * norm(&v_body) * CD_S;
    let f_body = v_body.map(|vb| drag_factor * vb);
    let f_inertial = mat_t_vec(&c, &f_body);

    // 7: body torques and the first-order roll-rate filter.
    let torque = [-K_ROLL * x_f, -K_DAMP * w[1], -K_DAMP * w[2]];
    let dx_f = (w[0] - x_f) / TAU;

    // 8: Euler's equations with the full inertia matrix.
    let gyro = cross(&w, &mat_vec(&vehicle.inertia, &w));
    let net = [
        torque[0] - gyro[0],
        torque[1] - gyro[1],
        torque[2] - gyro[2],
    ];
    let dw = mat_vec(&vehicle.inertia_inv, &net);

    // 9: quaternion kinematics.
    let dq = quaternion_rate(&q, &w);

    // 6: translational dynamics.
    [
        v[0],
        v[1],
        v[2],
        a_grav[0] + f_inertial[0] / MASS,
        a_grav[1] + f_inertial[1] / MASS,
        a_grav[2] + f_inertial[2] / MASS,
        dq[0],
        dq[1],
        dq[2],
        dq[3],
        dw[0],
        dw[1],
        dw[2],
        dx_f,
    ]
}

/// `x + h k`, componentwise.
#[inline(always)]
fn offset(x: &State, h: f64, k: &State) -> State {
    std::array::from_fn(|i| x[i] + h * k[i])
}

/// One classic RK4 step of size `dt`, followed by the normalisation of q
/// (after each full step only, never inside the stages: benches/WORKLOAD.md
/// "Initial state, integrator, output").
#[inline(always)]
pub fn rk4_step(x: &mut State, dt: f64, vehicle: &Vehicle) {
    let half = 0.5 * dt;
    let k1 = rhs(x, vehicle);
    let k2 = rhs(&offset(x, half, &k1), vehicle);
    let k3 = rhs(&offset(x, half, &k2), vehicle);
    let k4 = rhs(&offset(x, dt, &k3), vehicle);
    let sixth = dt / 6.0;
    for i in 0..STATES {
        x[i] += sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    // Scaling by the reciprocal rather than dividing each component: with it
    // every state except the round-off driven ry, vy comes out bit-identical
    // to benches/WORKLOAD.md's 17-digit reference states (dividing differs in the
    // last bits of q, and through q in w, x_f).
    let inv_norm = 1.0 / (x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9]).sqrt();
    for qi in &mut x[6..10] {
        *qi *= inv_norm;
    }
}

/// Number of steps for a run of length `t_final`: `round(t_final / dt)`.
pub fn step_count(t_final: f64, dt: f64) -> usize {
    (t_final / dt).round() as usize
}

/// Integrates from `x0` for `steps` RK4 steps of `dt`, recording `t` and the
/// state in memory every [`RECORD_EVERY`] steps, including t = 0 and the
/// final step (601 rows for 60 s). `t` is `n dt`, never accumulated.
pub fn simulate(x0: &State, steps: usize, dt: f64, vehicle: &Vehicle) -> Vec<Row> {
    let mut rows = Vec::with_capacity(steps / RECORD_EVERY + 2);
    let mut x = *x0;
    rows.push(make_row(0.0, &x));
    for n in 1..=steps {
        rk4_step(&mut x, dt, vehicle);
        if n % RECORD_EVERY == 0 || n == steps {
            rows.push(make_row(n as f64 * dt, &x));
        }
    }
    rows
}

/// Packs `t` and the state into one recorded row.
fn make_row(t: f64, x: &State) -> Row {
    let mut row = [0.0; STATES + 1];
    row[0] = t;
    row[1..].copy_from_slice(x);
    row
}

/// The state part of a recorded row.
pub fn row_state(row: &Row) -> State {
    let mut x = [0.0; STATES];
    x.copy_from_slice(&row[1..]);
    x
}

/// Writes the rows as CSV with [`CSV_HEADER`]; numbers use Rust's `{}`
/// formatting of `f64`, which is the shortest string that round-trips.
pub fn write_csv(out: &mut impl std::io::Write, rows: &[Row]) -> std::io::Result<()> {
    writeln!(out, "{CSV_HEADER}")?;
    for row in rows {
        let mut sep = "";
        for value in row {
            write!(out, "{sep}{value}")?;
            sep = ",";
        }
        writeln!(out)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 17-digit reference final state for t_final = 2 s (benches/WORKLOAD.md).
    #[allow(
        clippy::excessive_precision,
        reason = "kept digit for digit as printed in benches/WORKLOAD.md"
    )]
    const REF_2S: State = [
        6.3796100375605905e6,
        6.8721342538926582e-11,
        7.8794218992724325e2,
        2.2328687224474683e2,
        4.7367934010246025e-11,
        3.8819295136935636e2,
        9.8249848299332332e-1,
        -8.6057706365720316e-3,
        -3.5216066976619817e-2,
        1.8270878537790028e-1,
        9.0238975303754447e0,
        -1.6713621620009717e-1,
        -1.9426237085543349e-1,
        9.2124932078686257e0,
    ];

    /// 17-digit reference final state for t_final = 60 s (benches/WORKLOAD.md).
    #[allow(
        clippy::excessive_precision,
        reason = "kept digit for digit as printed in benches/WORKLOAD.md"
    )]
    const REF_60S: State = [
        6.3756043636919986e6,
        2.2506023429461495e-9,
        1.7912922634935097e4,
        -3.0051206524920531e2,
        2.7325048060944369e-11,
        2.1420077709632730e2,
        2.0908769092422544e-1,
        2.4759636764629087e-1,
        3.3257792519872165e-1,
        -8.8564682571714337e-1,
        6.7946862297382345e-5,
        5.0887887420517572e-2,
        1.1545731193148247e-2,
        6.8032293606468756e-5,
    ];

    /// Index ranges of the physical groups r, v, q, w, x_f.
    const GROUPS: [(usize, usize); 5] = [(0, 3), (3, 6), (6, 10), (10, 13), (13, 14)];

    /// Runs to `t_final` and returns the recorded rows.
    fn run(t_final: f64) -> Vec<Row> {
        simulate(
            &initial_state(),
            step_count(t_final, DT),
            DT,
            &Vehicle::reference(),
        )
    }

    /// Checks a final state against a reference: ~1e-12 relative (benches/WORKLOAD.md)
    /// for every component, measured against the norm of its physical group,
    /// except ry and vy, which are round-off driven and must only agree in
    /// order of magnitude (benches/WORKLOAD.md items 4/5).
    fn assert_matches(x: &State, reference: &State) {
        for (lo, hi) in GROUPS {
            let scale = reference[lo..hi].iter().map(|c| c * c).sum::<f64>().sqrt();
            for i in lo..hi {
                if i == 1 || i == 4 {
                    continue;
                }
                let rel = (x[i] - reference[i]).abs() / scale;
                assert!(
                    rel < 1e-12,
                    "{} = {:e} vs reference {:e} (relative {rel:e})",
                    STATE_NAMES[i],
                    x[i],
                    reference[i]
                );
            }
        }
        for i in [1, 4] {
            let decades = (x[i].abs() / reference[i].abs()).log10().abs();
            assert!(
                decades < 1.0,
                "{} = {:e} vs reference {:e}: different magnitude",
                STATE_NAMES[i],
                x[i],
                reference[i]
            );
        }
    }

    #[test]
    fn matches_reference_after_2_s() {
        let rows = run(2.0);
        assert_eq!(rows.len(), 21);
        let last = rows.last().expect("at least the t = 0 row");
        assert_eq!(last[0], 2.0);
        assert_matches(&row_state(last), &REF_2S);
    }

    #[test]
    fn matches_reference_after_60_s() {
        let rows = run(60.0);
        assert_eq!(rows.len(), 601, "t = 0, every 100 steps, final step");
        assert_eq!(rows[0], make_row(0.0, &initial_state()));
        assert_eq!(rows[1][0], 100.0 * DT);
        let last = rows.last().expect("at least the t = 0 row");
        assert_eq!(last[0], 60.0);
        assert_matches(&row_state(last), &REF_60S);
    }

    #[test]
    fn final_step_is_recorded_when_not_a_multiple_of_100() {
        let rows = run(0.25);
        let times: Vec<f64> = rows.iter().map(|row| row[0]).collect();
        assert_eq!(times, vec![0.0, 0.1, 0.2, 0.25]);
    }

    #[test]
    fn dcm_of_unit_quaternion_is_orthogonal() {
        let raw = [0.3, -0.5, 0.2, 0.7];
        let n = raw.iter().map(|c| c * c).sum::<f64>().sqrt();
        let q = raw.map(|c| c / n);
        let c = dcm(&q);
        for i in 0..3 {
            for j in 0..3 {
                let ctc: f64 = (0..3).map(|k| c[k][i] * c[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((ctc - want).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn dcm_is_passive_inertial_to_body() {
        // A rotation of the body by +90° about z: q = (0, 0, sin 45°, cos 45°).
        // The inertial x axis then appears as -y in body coordinates.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let c = dcm(&[0.0, 0.0, h, h]);
        let xb = mat_vec(&c, &[1.0, 0.0, 0.0]);
        for (got, want) in xb.iter().zip([0.0, -1.0, 0.0]) {
            assert!((got - want).abs() < 1e-15, "{xb:?}");
        }
    }

    #[test]
    fn quaternion_kinematics_give_dc_dt_equal_minus_w_cross_c() {
        // dC/dt from a central difference of C along q̇, against -[w×] C.
        let raw = [0.3, -0.5, 0.2, 0.7];
        let n = raw.iter().map(|c| c * c).sum::<f64>().sqrt();
        let q = raw.map(|c| c / n);
        for w in [[20.0, 0.1, 0.0], [0.3, -1.2, 0.7], [0.0, 0.0, -2.0]] {
            let q_dot = quaternion_rate(&q, &w);
            let eps = 1e-6;
            let c_plus = dcm(&std::array::from_fn(|i| q[i] + eps * q_dot[i]));
            let c_minus = dcm(&std::array::from_fn(|i| q[i] - eps * q_dot[i]));
            let c = dcm(&q);
            let w_cross = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]];
            for i in 0..3 {
                for j in 0..3 {
                    let numeric = (c_plus[i][j] - c_minus[i][j]) / (2.0 * eps);
                    let expected: f64 = -(0..3).map(|k| w_cross[i][k] * c[k][j]).sum::<f64>();
                    assert!(
                        (numeric - expected).abs() < 1e-7 * (1.0 + norm(&w)),
                        "w = {w:?}, C'[{i}][{j}] = {numeric} vs {expected}"
                    );
                }
            }
        }
    }

    #[test]
    fn quaternion_rate_matches_omega_matrix() {
        let q = [0.1, 0.2, -0.3, 0.9];
        let [p, qq, r] = [0.4, -0.7, 1.1];
        let omega = [
            [0.0, r, -qq, p],
            [-r, 0.0, p, qq],
            [qq, -p, 0.0, r],
            [-p, -qq, -r, 0.0],
        ];
        let got = quaternion_rate(&q, &[p, qq, r]);
        for (i, row) in omega.iter().enumerate() {
            let want: f64 = 0.5 * (0..4).map(|k| row[k] * q[k]).sum::<f64>();
            assert!((got[i] - want).abs() < 1e-15);
        }
    }

    #[test]
    fn csv_has_header_and_round_trips() {
        let rows = run(0.2);
        let mut buf = Vec::new();
        write_csv(&mut buf, &rows).expect("writing to memory");
        let text = String::from_utf8(buf).expect("CSV is ASCII");
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(CSV_HEADER));
        let parsed: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|f| f.parse().expect("number")).collect())
            .collect();
        assert_eq!(parsed.len(), rows.len());
        for (p, r) in parsed.iter().zip(&rows) {
            assert_eq!(p.as_slice(), r.as_slice());
        }
    }
}
