//! Tests of the evaluators: the kernels against independent references, the compiled
//! evaluator against the tree-walking oracle (bit for bit), faults and their origins,
//! sharing, the derivative cone, allocation-freedom, and the 6-DOF benchmark model. In order:
//! a tiny random generator (xorshift64*), builders of flat models by hand, the kernels, the
//! compiled evaluator against the oracle on every operator and built-in, faults, structure,
//! and the benchmark model elaborated by hand (benches/WORKLOAD.md).

use super::kernels::{self, FaultKind};
use super::{BuildError, CompiledModel, Evaluator, Fault, compile, tree};
use crate::base::Span;
use crate::check::types::Shape;
use crate::elab::flat::{FlatEquation, FlatExpr, FlatModel, FlatSignal, Origin, SlotRange};
use crate::resolve::Builtin;
use crate::syntax::ast::{BinOp, UnaryOp};

struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn vec3(&mut self) -> [f64; 3] {
        [
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
        ]
    }
    fn unit_quat(&mut self) -> [f64; 4] {
        loop {
            let q = [
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            ];
            let n = kernels::norm(&q);
            if n > 0.1 && n < 1.0 {
                return [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
            }
        }
    }
}

fn origin(what: &str) -> Origin {
    Origin {
        instance: "model".to_string(),
        what: what.to_string(),
        span: Span::default(),
    }
}

fn k(x: f64) -> FlatExpr {
    FlatExpr::Const(vec![x], Shape::Scalar)
}

fn kv(v: &[f64]) -> FlatExpr {
    FlatExpr::Const(v.to_vec(), Shape::Vector(v.len() as u32))
}

fn km(v: &[f64], r: u32, c: u32) -> FlatExpr {
    FlatExpr::Const(v.to_vec(), Shape::Matrix(r, c))
}

fn kb(b: bool) -> FlatExpr {
    FlatExpr::Const(vec![if b { 1.0 } else { 0.0 }], Shape::Bool)
}

fn slots(start: usize, shape: Shape) -> FlatExpr {
    FlatExpr::Slots(SlotRange {
        start: start as u32,
        shape,
    })
}

fn bin(op: BinOp, a: FlatExpr, b: FlatExpr) -> FlatExpr {
    FlatExpr::Binary(op, Box::new(a), Box::new(b))
}
fn add(a: FlatExpr, b: FlatExpr) -> FlatExpr {
    bin(BinOp::Add, a, b)
}
fn sub(a: FlatExpr, b: FlatExpr) -> FlatExpr {
    bin(BinOp::Sub, a, b)
}
fn mul(a: FlatExpr, b: FlatExpr) -> FlatExpr {
    bin(BinOp::Mul, a, b)
}
fn div(a: FlatExpr, b: FlatExpr) -> FlatExpr {
    bin(BinOp::Div, a, b)
}
fn pow(a: FlatExpr, b: FlatExpr) -> FlatExpr {
    bin(BinOp::Pow, a, b)
}
fn neg(a: FlatExpr) -> FlatExpr {
    FlatExpr::Unary(UnaryOp::Neg, Box::new(a))
}
fn cmp(op: BinOp, a: FlatExpr, b: FlatExpr) -> FlatExpr {
    FlatExpr::Compare(op, Box::new(a), Box::new(b))
}
fn iff(c: FlatExpr, a: FlatExpr, b: FlatExpr) -> FlatExpr {
    FlatExpr::If(Box::new(c), Box::new(a), Box::new(b))
}
fn call(f: Builtin, args: Vec<FlatExpr>) -> FlatExpr {
    FlatExpr::Call(f, args)
}
fn el(a: FlatExpr, i: u32) -> FlatExpr {
    FlatExpr::Element(Box::new(a), i)
}
fn row(a: FlatExpr, r: u32, c: u32) -> FlatExpr {
    FlatExpr::Row(Box::new(a), r, c)
}
fn cat(parts: Vec<FlatExpr>, shape: Shape) -> FlatExpr {
    FlatExpr::Concat(parts, shape)
}

/// Builds a model: states first (their derivatives after them), then signals.
struct Builder {
    state_count: usize,
    states: Vec<FlatSignal>,
    next: usize,
    equations: Vec<FlatEquation>,
    initial: Vec<FlatEquation>,
    order: Vec<Result<usize, usize>>,
}

impl Builder {
    /// States of the given shapes; returns their slot expressions.
    fn new(states: &[(&str, Shape)]) -> (Builder, Vec<FlatExpr>) {
        let mut at = 0;
        let mut signals = Vec::new();
        let mut exprs = Vec::new();
        for (name, shape) in states {
            signals.push(FlatSignal {
                path: format!("model.{name}"),
                slots: SlotRange {
                    start: at as u32,
                    shape: *shape,
                },
                unit: String::new(),
                span: Span::default(),
            });
            exprs.push(slots(at, *shape));
            at += shape.slot_count();
        }
        (
            Builder {
                state_count: at,
                states: signals,
                next: 2 * at,
                equations: Vec::new(),
                initial: Vec::new(),
                order: Vec::new(),
            },
            exprs,
        )
    }

    /// A signal `what = expr` of a shape; returns its slots.
    fn signal(&mut self, what: &str, shape: Shape, expr: FlatExpr) -> FlatExpr {
        let start = self.next;
        self.next += shape.slot_count();
        self.equations.push(FlatEquation {
            target: SlotRange {
                start: start as u32,
                shape,
            },
            expr,
            origin: origin(what),
        });
        slots(start, shape)
    }

    /// `der state = expr`.
    fn der(&mut self, state: usize, expr: FlatExpr) {
        let s = &self.states[state];
        let target = SlotRange {
            start: s.slots.start + self.state_count as u32,
            shape: s.slots.shape,
        };
        let what = format!("der {}", s.path);
        self.equations.push(FlatEquation {
            target,
            expr,
            origin: origin(&what),
        });
    }

    /// `state = expr` at t0.
    fn init(&mut self, state: usize, expr: FlatExpr) {
        let s = &self.states[state];
        self.order.push(Err(self.initial.len()));
        self.initial.push(FlatEquation {
            target: s.slots,
            expr,
            origin: origin(&format!("initial {}", s.path)),
        });
    }

    fn build(mut self) -> FlatModel {
        let order = if self.order.is_empty() {
            (0..self.equations.len()).map(Ok).collect()
        } else {
            // Initial values first, then every equation.
            let mut order = std::mem::take(&mut self.order);
            order.extend((0..self.equations.len()).map(Ok));
            order
        };
        FlatModel {
            slot_count: self.next,
            state_count: self.state_count,
            states: self.states.clone(),
            equations: self.equations,
            initial: self.initial,
            initial_order: order,
            signals: self.states,
            warnings: Vec::new(),
            modes: Vec::new(),
        }
    }
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn compiled(model: &FlatModel) -> CompiledModel {
    match compile(model) {
        Ok(c) => c,
        Err(e) => panic!("compile failed: {e}"),
    }
}

/// Run both evaluators on random states; they must agree bit for bit, faults included.
fn assert_same(
    model: &FlatModel,
    trials: usize,
    seed: u64,
    mut state: impl FnMut(&mut Rng, usize) -> f64,
) {
    let mut fast = compiled(model);
    let mut oracle = tree(model);
    let mut rng = Rng::new(seed);
    let n = model.state_count;
    assert_eq!(fast.initialize(0.0), oracle.initialize(0.0));
    for _ in 0..trials {
        let x: Vec<f64> = (0..n).map(|i| state(&mut rng, i)).collect();
        let t = rng.range(0.0, 10.0);
        let a = fast.evaluate_all(t, &x);
        let b = oracle.evaluate_all(t, &x);
        assert_eq!(a, b, "evaluate_all at t = {t}, x = {x:?}");
        if a.is_ok() {
            for (i, (p, q)) in fast.slots().iter().zip(oracle.slots()).enumerate() {
                assert_eq!(
                    p.to_bits(),
                    q.to_bits(),
                    "slot s{i}: compiled {p:e}, tree {q:e} (x = {x:?})"
                );
            }
        }
        let mut dx_fast = vec![0.0; n];
        let mut dx_tree = vec![0.0; n];
        let a = fast.derivatives(t, &x, &mut dx_fast);
        let b = oracle.derivatives(t, &x, &mut dx_tree);
        assert_eq!(a, b, "derivatives at t = {t}");
        assert_eq!(bits(&dx_fast), bits(&dx_tree));
    }
}

fn mat3_from(m: &[f64; 9]) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::from_row_slice(m)
}

fn random_mat3(rng: &mut Rng, dominance: f64) -> [f64; 9] {
    let mut m = [0.0; 9];
    for (i, x) in m.iter_mut().enumerate() {
        *x = rng.range(-1.0, 1.0) + if i % 4 == 0 { dominance } else { 0.0 };
    }
    m
}

#[test]
fn inverse_times_matrix_is_identity() {
    let mut rng = Rng::new(1);
    for _ in 0..1000 {
        let m = random_mat3(&mut rng, 3.0);
        let inv = match kernels::inv3(&m) {
            Ok(inv) => inv,
            Err(e) => panic!("{e:?}"),
        };
        let product = kernels::mat3_mat3(&inv, &m);
        for i in 0..3 {
            for j in 0..3 {
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((product[3 * i + j] - expected).abs() < 1e-14, "{product:?}");
            }
        }
        let reference = mat3_from(&m).try_inverse().map(|r| r.transpose());
        let Some(reference) = reference else {
            panic!("nalgebra: singular")
        };
        for (a, b) in inv.iter().zip(reference.as_slice()) {
            assert!((a - b).abs() < 1e-14 * (1.0 + b.abs()));
        }
        let det = kernels::det3(&m);
        assert!((det - mat3_from(&m).determinant()).abs() < 1e-13 * det.abs().max(1.0));
    }
    // General sizes (Gauss–Jordan, LU) against nalgebra.
    for n in [1usize, 2, 4, 5, 7] {
        for _ in 0..100 {
            let m: Vec<f64> = (0..n * n)
                .map(|i| {
                    rng.range(-1.0, 1.0)
                        + if i % (n + 1) == 0 {
                            2.0 * n as f64
                        } else {
                            0.0
                        }
                })
                .collect();
            let mut out = vec![0.0; n * n];
            let mut scratch = vec![0.0; n * n];
            assert!(kernels::inv(&m, n, &mut out, &mut scratch).is_ok());
            let reference = nalgebra::DMatrix::from_row_slice(n, n, &m);
            let Some(inverse) = reference.clone().try_inverse() else {
                panic!("singular");
            };
            for i in 0..n {
                for j in 0..n {
                    assert!((out[i * n + j] - inverse[(i, j)]).abs() < 1e-13);
                }
            }
            let det = kernels::det(&m, n, &mut scratch);
            assert!((det - reference.determinant()).abs() < 1e-12 * det.abs().max(1.0));
        }
    }
}

#[test]
fn singular_matrices_fault_scale_free() {
    // Exactly singular: two equal rows.
    let m = [1.0, 2.0, 3.0, 1.0, 2.0, 3.0, 0.0, 1.0, 5.0];
    assert_eq!(
        kernels::inv3(&m).map(|_| ()).map_err(|e| e.kind),
        Err(FaultKind::SingularMatrix)
    );
    // Rank one, with round-off in the determinant.
    let m = [0.1, 0.2, 0.3, 0.2, 0.4, 0.6, 0.3, 0.6, 0.9];
    assert!(kernels::inv3(&m).is_err());
    // Tiny but well-conditioned (units of 1e-100): not singular.
    let m = [1e-100, 0.0, 0.0, 0.0, 2e-100, 0.0, 0.0, 0.0, 3e-100];
    assert!(kernels::inv3(&m).is_ok());
    // Rows of very different sizes: not singular either (the test is per row).
    let m = [1e-10, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1e10];
    assert!(kernels::inv3(&m).is_ok());
    let mut out = [0.0; 16];
    let mut scratch = [0.0; 16];
    let mut m4 = [0.0; 16];
    m4[0] = 1.0;
    m4[5] = 1.0;
    m4[10] = 1.0;
    assert!(kernels::inv(&m4, 4, &mut out, &mut scratch).is_err());
    assert!(kernels::inv(&[0.0], 1, &mut out, &mut scratch).is_err());
    assert!(kernels::inv(&[1.0, 2.0, 2.0, 4.0], 2, &mut out, &mut scratch).is_err());
}

/// The passive DCM of a rotation by `angle` about the unit `axis`, by Rodrigues' formula:
/// `C = cos θ I + (1 - cos θ) e eᵀ - sin θ [e×]`.
fn rodrigues(axis: [f64; 3], angle: f64) -> [f64; 9] {
    let (s, c) = angle.sin_cos();
    let e = axis;
    let skew = kernels::skew3(&e);
    let mut m = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            let identity = if i == j { 1.0 } else { 0.0 };
            m[3 * i + j] = c * identity + (1.0 - c) * e[i] * e[j] - s * skew[3 * i + j];
        }
    }
    m
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn dcm_matches_rodrigues_and_quat_inverts_it() {
    let mut rng = Rng::new(2);
    let mut angles: Vec<f64> = (0..2000)
        .map(|_| rng.range(-std::f64::consts::PI, std::f64::consts::PI))
        .collect();
    // Near 180°, where the trace is near -1 and Shepperd's method must take another branch.
    for i in 0..500 {
        angles.push(std::f64::consts::PI - 1e-9 * i as f64);
        angles.push(std::f64::consts::PI - 1e-4 * rng.unit());
    }
    angles.push(std::f64::consts::PI);
    angles.push(0.0);
    for angle in angles {
        let axis = kernels::normalize3(&rng.vec3());
        let (s, c) = (angle / 2.0).sin_cos();
        let q = [axis[0] * s, axis[1] * s, axis[2] * s, c];
        let m = kernels::dcm(&q);
        assert!(close(&m, &rodrigues(axis, angle), 1e-14), "angle {angle}");
        // Orthonormal.
        let mtm = kernels::mat3_mat3(&m, &{
            let mut t = [0.0; 9];
            kernels::transpose(&m, 3, 3, &mut t);
            t
        });
        assert!(close(
            &mtm,
            &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            1e-14
        ));
        let back = kernels::quat_of_dcm(&m);
        assert!(back[3] >= 0.0);
        assert!(
            close(&kernels::dcm(&back), &m, 1e-14),
            "angle {angle}: {back:?} vs {q:?}"
        );
        let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
        // The quaternion itself (up to sign); loose near 180° where w ≈ 0.
        assert!(
            close(&back, &q.map(|x| sign * x), 1e-8),
            "{back:?} vs {q:?}"
        );
        // qrot is dcm · v.
        let v = rng.vec3();
        assert_eq!(kernels::qrot(&q, &v), kernels::mat3_vec3(&m, &v));
    }
}

#[test]
fn qmul_composes_rotations_in_order() {
    let mut rng = Rng::new(3);
    for _ in 0..1000 {
        let a = rng.unit_quat();
        let b = rng.unit_quat();
        let left = kernels::dcm(&kernels::qmul(&a, &b));
        let right = kernels::mat3_mat3(&kernels::dcm(&b), &kernels::dcm(&a));
        assert!(close(&left, &right, 1e-14));
        // The conjugate undoes a rotation.
        let id = kernels::qmul(&a, &kernels::qconj(&a));
        assert!(close(&id, &[0.0, 0.0, 0.0, 1.0], 1e-15));
    }
    // A rotation about z by 90°, then about x by 90°, as frames: v_B = C_x C_z v_A.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let qz = [0.0, 0.0, h, h];
    let qx = [h, 0.0, 0.0, h];
    let both = kernels::dcm(&kernels::qmul(&qz, &qx));
    let expected = kernels::mat3_mat3(
        &rodrigues([1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2),
        &rodrigues([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2),
    );
    assert!(close(&both, &expected, 1e-15));
}

#[test]
fn vector_identities() {
    let mut rng = Rng::new(4);
    for _ in 0..1000 {
        let a = rng.vec3();
        let b = rng.vec3();
        let c = kernels::cross3(&a, &b);
        assert!(kernels::dot3(&a, &c).abs() < 1e-15);
        assert!(kernels::dot3(&b, &c).abs() < 1e-15);
        let lagrange =
            kernels::dot3(&a, &a) * kernels::dot3(&b, &b) - kernels::dot3(&a, &b).powi(2);
        assert!((kernels::dot3(&c, &c) - lagrange).abs() < 1e-14);
        let na = nalgebra::Vector3::from(a);
        let nc = na.cross(&nalgebra::Vector3::from(b));
        assert!(close(&c, nc.as_slice(), 1e-16));
        assert_eq!(kernels::mat3_vec3(&kernels::skew3(&a), &b), c);
        assert_eq!(kernels::dot(&a, &b), kernels::dot3(&a, &b));
        assert_eq!(kernels::norm(&a), kernels::norm3(&a));
        let mut n = [0.0; 3];
        kernels::normalize(&a, &mut n);
        assert_eq!(n, kernels::normalize3(&a));
        assert!((kernels::norm3(&n) - 1.0).abs() < 1e-15);
        let mut out = [0.0; 3];
        let m = random_mat3(&mut rng, 0.0);
        kernels::mat_vec(&m, &a, &mut out);
        assert_eq!(out, kernels::mat3_vec3(&m, &a));
        let mut t = [0.0; 9];
        kernels::transpose(&m, 3, 3, &mut t);
        assert_eq!(kernels::mat3t_vec3(&m, &a), kernels::mat3_vec3(&t, &a));
    }
    assert_eq!(kernels::normalize3(&[0.0; 3]), [0.0; 3]);
    let mut out = [1.0; 4];
    kernels::normalize(&[0.0; 4], &mut out);
    assert_eq!(out, [0.0; 4]);
}

#[test]
fn scalar_kernels() {
    assert_eq!(kernels::rem(-7.0, 3.0), Ok(-1.0));
    assert_eq!(kernels::modulo(-7.0, 3.0), Ok(2.0));
    assert_eq!(kernels::modulo(7.0, -3.0), Ok(-2.0));
    assert_eq!(kernels::modulo(6.0, -3.0), Ok(0.0));
    assert!(kernels::rem(1.0, 0.0).is_err());
    assert!(kernels::modulo(1.0, 0.0).is_err());
    assert_eq!(kernels::sign(-0.0), 0.0);
    assert_eq!(kernels::sign(-2.0), -1.0);
    assert!(kernels::sign(f64::NAN).is_nan());
    assert!(kernels::min(f64::NAN, 1.0).is_nan());
    assert_eq!(kernels::max(1.0, 2.0), 2.0);
    assert_eq!(kernels::clamp(5.0, 0.0, 1.0), 1.0);
    assert_eq!(kernels::clamp(-5.0, 0.0, 1.0), 0.0);
    assert_eq!(kernels::clamp(5.0, 2.0, 1.0), 1.0);
    assert_eq!(kernels::pow_plan(2.0), kernels::PowPlan::Int(2));
    assert_eq!(kernels::pow_plan(0.5), kernels::PowPlan::Sqrt);
    assert_eq!(kernels::pow_plan(1.5), kernels::PowPlan::General);
    assert_eq!(kernels::pow_plan(1e6), kernels::PowPlan::General);
    assert!(kernels::pow(0.0, -1.0).is_err());
    assert!(kernels::pow(-2.0, 0.5).is_err());
    assert!(kernels::pow(-2.0, 1.5).is_err());
    assert_eq!(kernels::pow(-2.0, 3.0), Ok(-8.0));
    assert!(kernels::sqrt(-1e-300).is_err());
    assert_eq!(
        kernels::sqrt(-0.0).map(f64::to_bits),
        Ok((-0.0f64).to_bits())
    );
    assert!(kernels::asin(1.0).is_ok());
    assert!(kernels::asin(1.0 + f64::EPSILON).is_err());
    assert!(kernels::acos(-1.0 - f64::EPSILON).is_err());
    assert!(kernels::log(0.0).is_err());
    assert!(kernels::log10(-1.0).is_err());
    assert!(kernels::sqrt(f64::NAN).is_ok_and(f64::is_nan));
    // powi's order for small exponents, which the compiler's unrolled forms rely on (the
    // exponent hidden from the optimizer, which may expand a constant one its own way).
    let mut rng = Rng::new(5);
    for _ in 0..1000 {
        let x = rng.range(-10.0, 10.0);
        let n = |n: i32| std::hint::black_box(n);
        assert_eq!(x.powi(n(2)).to_bits(), (x * x).to_bits());
        assert_eq!(x.powi(n(3)).to_bits(), (x * (x * x)).to_bits());
        assert_eq!(x.powi(n(4)).to_bits(), ((x * x) * (x * x)).to_bits());
        assert_eq!(x.powi(n(5)).to_bits(), (x * ((x * x) * (x * x))).to_bits());
    }
}

#[test]
fn interp_clamps_and_starts_from_the_last_interval() {
    let xs = [0.0, 1.0, 2.0, 4.0];
    let ys = [10.0, 20.0, 0.0, 4.0];
    let mut hint = 0;
    assert_eq!(kernels::interp(&xs, &ys, -1.0, &mut hint), 10.0);
    assert_eq!(kernels::interp(&xs, &ys, 9.0, &mut hint), 4.0);
    assert_eq!(hint, 2);
    assert_eq!(kernels::interp(&xs, &ys, 3.0, &mut hint), 2.0);
    assert_eq!(kernels::interp(&xs, &ys, 0.5, &mut hint), 15.0);
    assert_eq!(hint, 0);
    // At a breakpoint the interval to its right is used, from any hint.
    for start in 0..4 {
        let mut hint = start;
        assert_eq!(kernels::interp(&xs, &ys, 2.0, &mut hint), 0.0);
        assert_eq!(hint, 2);
    }
    assert!(kernels::interp(&xs, &ys, f64::NAN, &mut hint).is_nan());
    // The same result from every hint, on random points.
    let mut rng = Rng::new(6);
    for _ in 0..1000 {
        let x = rng.range(-1.0, 5.0);
        let mut from_zero = 0;
        let reference = kernels::interp(&xs, &ys, x, &mut from_zero);
        let mut hint = (rng.next() % 10) as usize;
        assert_eq!(
            kernels::interp(&xs, &ys, x, &mut hint).to_bits(),
            reference.to_bits()
        );
    }
}

/// A model that uses every operator and built-in on every interesting shape; its states
/// are the random inputs.
fn everything_model() -> FlatModel {
    use Builtin::*;
    let (mut b, s) = Builder::new(&[
        ("a", Shape::Scalar),         // 0: [-3, 3]
        ("p", Shape::Scalar),         // 1: (0.1, 5)
        ("u", Shape::Scalar),         // 2: [-1, 1]
        ("v", Shape::Vector(3)),      // 3..6
        ("w", Shape::Vector(3)),      // 6..9
        ("m", Shape::Matrix(3, 3)),   // 9..18, well-conditioned
        ("q", Shape::Quat),           // 18..22
        ("r", Shape::Quat),           // 22..26
        ("v2", Shape::Vector(2)),     // 26..28
        ("m23", Shape::Matrix(2, 3)), // 28..34
        ("m4", Shape::Matrix(4, 4)),  // 34..50, well-conditioned
        ("z", Shape::Vector(5)),      // 50..55
        ("flag", Shape::Bool),        // 55
    ]);
    let [a, p, u, v, w, m, q, r, v2, m23, m4, z, flag] =
        <[FlatExpr; 13]>::try_from(s).unwrap_or_else(|_| panic!());
    let scalar = Shape::Scalar;
    let v3 = Shape::Vector(3);
    let m3 = Shape::Matrix(3, 3);
    // Arithmetic on each size.
    for (name, x, y, shape) in [
        ("s", a.clone(), p.clone(), scalar),
        ("v3", v.clone(), w.clone(), v3),
        ("q", q.clone(), r.clone(), Shape::Quat),
        ("m3", m.clone(), m.clone(), m3),
        ("v2", v2.clone(), v2.clone(), Shape::Vector(2)),
        ("v5", z.clone(), z.clone(), Shape::Vector(5)),
    ] {
        b.signal(&format!("add {name}"), shape, add(x.clone(), y.clone()));
        b.signal(&format!("sub {name}"), shape, sub(x.clone(), y.clone()));
        b.signal(&format!("neg {name}"), shape, neg(x.clone()));
        b.signal(
            &format!("plus {name}"),
            shape,
            FlatExpr::Unary(UnaryOp::Plus, Box::new(x.clone())),
        );
        b.signal(&format!("scale {name}"), shape, mul(a.clone(), x.clone()));
        b.signal(
            &format!("scale right {name}"),
            shape,
            mul(x.clone(), p.clone()),
        );
        b.signal(&format!("div {name}"), shape, div(x.clone(), p.clone()));
        b.signal(&format!("abs {name}"), shape, call(Abs, vec![x.clone()]));
        b.signal(&format!("sign {name}"), shape, call(Sign, vec![x.clone()]));
        for f in [
            Floor, Ceil, Round, Cbrt, Exp, Sin, Cos, Tan, Atan, Sinh, Cosh, Tanh,
        ] {
            b.signal(
                &format!("{} {name}", f.name()),
                shape,
                call(f, vec![x.clone()]),
            );
        }
        b.signal(
            &format!("sqrt {name}"),
            shape,
            call(Sqrt, vec![call(Abs, vec![x.clone()])]),
        );
        b.signal(
            &format!("log {name}"),
            shape,
            call(Log, vec![call(Exp, vec![y.clone()])]),
        );
    }
    // Two scalar operations, fused or not, on either side.
    let arith = [BinOp::Add, BinOp::Sub, BinOp::Mul, BinOp::Div];
    for f in arith {
        for g in arith {
            let inner = || bin(f, a.clone(), p.clone());
            b.signal(
                &format!("({f:?}) {g:?} u"),
                scalar,
                bin(g, inner(), u.clone()),
            );
            b.signal(
                &format!("u {g:?} ({f:?})"),
                scalar,
                bin(g, u.clone(), inner()),
            );
            b.signal(
                &format!("({f:?}) {g:?} const"),
                scalar,
                bin(g, inner(), k(0.3)),
            );
        }
    }
    // Vector combinations, fused or not.
    for g in [BinOp::Add, BinOp::Sub] {
        let scaled = || mul(a.clone(), v.clone());
        let divided = || div(v.clone(), u.clone());
        b.signal(&format!("k v {g:?} w"), v3, bin(g, scaled(), w.clone()));
        b.signal(&format!("w {g:?} k v"), v3, bin(g, w.clone(), scaled()));
        b.signal(&format!("v / k {g:?} w"), v3, bin(g, divided(), w.clone()));
        b.signal(&format!("w {g:?} v / k"), v3, bin(g, w.clone(), divided()));
        b.signal(
            &format!("w {g:?} v k"),
            v3,
            bin(g, w.clone(), mul(v.clone(), p.clone())),
        );
    }
    // Scalar functions.
    for f in [Log, Log10] {
        b.signal(f.name(), scalar, call(f, vec![p.clone()]));
    }
    for f in [Asin, Acos] {
        b.signal(f.name(), scalar, call(f, vec![u.clone()]));
    }
    b.signal("atan2", scalar, call(Atan2, vec![a.clone(), u.clone()]));
    b.signal("hypot", scalar, call(Hypot, vec![a.clone(), u.clone()]));
    b.signal("rem", scalar, call(Rem, vec![a.clone(), p.clone()]));
    b.signal("mod", scalar, call(Modulo, vec![a.clone(), p.clone()]));
    b.signal("min2", scalar, call(Min, vec![a.clone(), u.clone()]));
    b.signal("max2", scalar, call(Max, vec![a.clone(), u.clone()]));
    b.signal(
        "min4",
        scalar,
        call(Min, vec![a.clone(), u.clone(), p.clone(), k(0.5)]),
    );
    b.signal(
        "max3",
        scalar,
        call(Max, vec![a.clone(), u.clone(), p.clone()]),
    );
    b.signal(
        "clamp",
        scalar,
        call(Clamp, vec![a.clone(), k(-1.0), p.clone()]),
    );
    b.signal("pi", scalar, mul(call(Pi, vec![]), a.clone()));
    b.signal("time", scalar, add(call(Time, vec![]), FlatExpr::Time));
    for e in [2.0, 3.0, -2.0, 5.0, 0.0, 1.0, 0.5, 1.7, -0.25] {
        b.signal(&format!("p^{e}"), scalar, pow(p.clone(), k(e)));
    }
    b.signal("a^3", scalar, pow(a.clone(), k(3.0)));
    b.signal("p^a", scalar, pow(p.clone(), a.clone()));
    b.signal(
        "p^round(a)",
        scalar,
        pow(p.clone(), call(Round, vec![a.clone()])),
    );
    // Comparisons and logic.
    for op in [
        BinOp::Eq,
        BinOp::Ne,
        BinOp::Lt,
        BinOp::Le,
        BinOp::Gt,
        BinOp::Ge,
    ] {
        b.signal(
            &format!("{op:?}"),
            Shape::Bool,
            cmp(op, a.clone(), u.clone()),
        );
        b.signal(
            &format!("{op:?} in binary"),
            Shape::Bool,
            bin(op, round(&a), round(&u)),
        );
    }
    let positive = cmp(BinOp::Gt, a.clone(), k(0.0));
    let big = cmp(BinOp::Gt, u.clone(), k(0.5));
    b.signal(
        "and",
        Shape::Bool,
        bin(BinOp::And, positive.clone(), big.clone()),
    );
    b.signal(
        "or",
        Shape::Bool,
        bin(BinOp::Or, positive.clone(), flag.clone()),
    );
    b.signal(
        "not",
        Shape::Bool,
        FlatExpr::Unary(UnaryOp::Not, Box::new(flag.clone())),
    );
    b.signal(
        "and const",
        Shape::Bool,
        bin(BinOp::And, kb(true), big.clone()),
    );
    b.signal(
        "or const",
        Shape::Bool,
        bin(BinOp::Or, kb(true), big.clone()),
    );
    // Lazy: sqrt(a) only when a > 0.
    let guarded = cmp(BinOp::Gt, call(Sqrt, vec![a.clone()]), k(1.0));
    b.signal(
        "lazy and",
        Shape::Bool,
        bin(BinOp::And, positive.clone(), guarded.clone()),
    );
    let non_positive = cmp(BinOp::Le, a.clone(), k(0.0));
    b.signal(
        "lazy or",
        Shape::Bool,
        bin(BinOp::Or, non_positive.clone(), guarded),
    );
    b.signal(
        "if scalar",
        scalar,
        iff(
            positive.clone(),
            call(Sqrt, vec![a.clone()]),
            neg(a.clone()),
        ),
    );
    b.signal(
        "if vec3",
        v3,
        iff(
            big.clone(),
            mul(call(Log, vec![a.clone()]), v.clone()),
            iff(flag.clone(), w.clone(), kv(&[1.0, 2.0, 3.0])),
        ),
    );
    b.signal(
        "if matrix",
        m3,
        iff(flag.clone(), call(Inv, vec![m.clone()]), m.clone()),
    );
    b.signal(
        "if const",
        scalar,
        iff(kb(false), call(Sqrt, vec![k(-1.0)]), a.clone()),
    );
    b.signal(
        "if shared",
        scalar,
        iff(
            positive.clone(),
            add(call(Sqrt, vec![a.clone()]), call(Sqrt, vec![a.clone()])),
            k(0.0),
        ),
    );
    b.signal(
        "nested if",
        scalar,
        iff(
            positive.clone(),
            iff(
                big.clone(),
                call(Log, vec![call(Sqrt, vec![a.clone()])]),
                div(k(1.0), a.clone()),
            ),
            call(Exp, vec![a.clone()]),
        ),
    );
    // Views and literals.
    b.signal("element", scalar, el(v.clone(), 2));
    b.signal("element of op", scalar, el(add(v.clone(), w.clone()), 1));
    b.signal("element of const", scalar, el(kv(&[1.0, 2.0, 3.0]), 1));
    b.signal("row", v3, row(m.clone(), 1, 3));
    b.signal("row of op", v3, row(mul(m.clone(), m.clone()), 2, 3));
    b.signal(
        "literal",
        v3,
        cat(vec![a.clone(), k(2.0), mul(a.clone(), p.clone())], v3),
    );
    b.signal(
        "literal of elements",
        v3,
        cat(
            vec![el(v.clone(), 0), el(v.clone(), 1), el(v.clone(), 2)],
            v3,
        ),
    );
    b.signal(
        "literal of permuted elements",
        v3,
        cat(
            vec![el(v.clone(), 2), el(v.clone(), 1), el(v.clone(), 0)],
            v3,
        ),
    );
    b.signal(
        "matrix literal",
        m3,
        cat(
            vec![
                cat(vec![a.clone(), k(0.0), u.clone()], v3),
                add(v.clone(), w.clone()),
                kv(&[7.0, 8.0, 9.0]),
            ],
            m3,
        ),
    );
    b.signal(
        "quat literal",
        Shape::Quat,
        cat(vec![cross(&v, &w), neg(a.clone())], Shape::Quat),
    );
    b.signal(
        "quat_xyzw",
        Shape::Quat,
        call(QuatLit, vec![a.clone(), u.clone(), p.clone(), k(1.0)]),
    );
    // Vectors and matrices.
    b.signal("norm", scalar, call(Norm, vec![v.clone()]));
    b.signal("norm5", scalar, call(Norm, vec![z.clone()]));
    b.signal("norm q", scalar, call(Norm, vec![q.clone()]));
    b.signal("dot", scalar, call(Dot, vec![v.clone(), w.clone()]));
    b.signal("dot5", scalar, call(Dot, vec![z.clone(), z.clone()]));
    b.signal("cross", v3, cross(&v, &w));
    b.signal("normalize", v3, call(Normalize, vec![v.clone()]));
    b.signal(
        "normalize zero",
        v3,
        call(Normalize, vec![sub(v.clone(), v.clone())]),
    );
    b.signal(
        "normalize5",
        Shape::Vector(5),
        call(Normalize, vec![z.clone()]),
    );
    b.signal("normalize q", Shape::Quat, call(Normalize, vec![q.clone()]));
    b.signal("m v", v3, mul(m.clone(), v.clone()));
    b.signal("m m", m3, mul(m.clone(), call(Transpose, vec![m.clone()])));
    b.signal("mT v", v3, mul(call(Transpose, vec![m.clone()]), w.clone()));
    b.signal("m23 v", Shape::Vector(2), mul(m23.clone(), v.clone()));
    b.signal(
        "m23T v2",
        v3,
        mul(call(Transpose, vec![m23.clone()]), v2.clone()),
    );
    b.signal("m23 m", Shape::Matrix(2, 3), mul(m23.clone(), m.clone()));
    b.signal(
        "m23 m32",
        Shape::Matrix(2, 2),
        mul(m23.clone(), call(Transpose, vec![m23.clone()])),
    );
    b.signal("transpose", m3, call(Transpose, vec![m.clone()]));
    b.signal(
        "transpose23",
        Shape::Matrix(3, 2),
        call(Transpose, vec![m23.clone()]),
    );
    b.signal("inv", m3, call(Inv, vec![m.clone()]));
    b.signal("inv4", Shape::Matrix(4, 4), call(Inv, vec![m4.clone()]));
    b.signal(
        "inv2",
        Shape::Matrix(2, 2),
        call(
            Inv,
            vec![mul(m23.clone(), call(Transpose, vec![m23.clone()]))],
        ),
    );
    b.signal(
        "inv const",
        m3,
        call(
            Inv,
            vec![km(&[2.0, 0.1, 0.0, 0.1, 3.0, 0.0, 0.0, 0.0, 4.0], 3, 3)],
        ),
    );
    b.signal("det", scalar, call(Det, vec![m.clone()]));
    b.signal("det4", scalar, call(Det, vec![m4.clone()]));
    b.signal("trace", scalar, call(Trace, vec![m.clone()]));
    b.signal("trace4", scalar, call(Trace, vec![m4.clone()]));
    b.signal("diag", m3, call(Diag, vec![v.clone()]));
    b.signal("diag2", Shape::Matrix(2, 2), call(Diag, vec![v2.clone()]));
    b.signal("eye", m3, mul(a.clone(), call(Eye, vec![k(3.0)])));
    b.signal("outer", m3, call(Outer, vec![v.clone(), w.clone()]));
    b.signal(
        "outer32",
        Shape::Matrix(3, 2),
        call(Outer, vec![v.clone(), v2.clone()]),
    );
    b.signal("skew", m3, call(Skew, vec![v.clone()]));
    // Quaternions.
    b.signal("qmul", Shape::Quat, call(Qmul, vec![q.clone(), r.clone()]));
    b.signal("qconj", Shape::Quat, call(Qconj, vec![q.clone()]));
    b.signal("qrot", v3, call(Qrot, vec![q.clone(), v.clone()]));
    let c = b.signal("dcm", m3, call(Dcm, vec![q.clone()]));
    b.signal("quat", Shape::Quat, call(QuatOf, vec![c.clone()]));
    b.signal(
        "quat of product",
        Shape::Quat,
        call(QuatOf, vec![mul(c.clone(), call(Dcm, vec![r.clone()]))]),
    );
    // Tables.
    let xs = kv(&[-2.0, -1.0, 0.0, 0.5, 2.0]);
    let ys = kv(&[1.0, -1.0, 3.0, 4.0, 0.0]);
    b.signal(
        "interp",
        scalar,
        call(Interp, vec![xs.clone(), ys.clone(), a.clone()]),
    );
    b.signal(
        "interp signal table",
        scalar,
        call(
            Interp,
            vec![xs.clone(), mul(p.clone(), ys.clone()), u.clone()],
        ),
    );
    // Equations whose value is a plain slot, a constant, or equal to another's.
    b.signal("copy", v3, v.clone());
    b.signal("copy scalar", scalar, a.clone());
    b.signal("constant", v3, kv(&[1.0, 2.0, 3.0]));
    b.signal("same as m v", v3, mul(m.clone(), v.clone()));
    b.signal(
        "folded",
        scalar,
        add(k(1.0), mul(k(2.0), call(Sqrt, vec![k(9.0)]))),
    );
    // Derivatives: something of every state.
    b.der(0, mul(k(-1.0), a.clone()));
    b.der(3, cross(&v, &w));
    b.der(4, call(Qrot, vec![q.clone(), w.clone()]));
    b.der(6, mul(k(0.5), call(Qmul, vec![q.clone(), r.clone()])));
    b.build()
}

fn round(x: &FlatExpr) -> FlatExpr {
    call(Builtin::Round, vec![x.clone()])
}

fn cross(a: &FlatExpr, b: &FlatExpr) -> FlatExpr {
    call(Builtin::Cross, vec![a.clone(), b.clone()])
}

/// Random states for [`everything_model`], each in its domain.
fn everything_state(rng: &mut Rng, i: usize) -> f64 {
    match i {
        0 => rng.range(-3.0, 3.0),
        1 => rng.range(0.1, 5.0),
        2 => rng.range(-1.0, 1.0),
        9 | 13 | 17 => rng.range(2.0, 3.0),
        34 | 39 | 44 | 49 => rng.range(4.0, 5.0),
        55 => (rng.next() % 2) as f64,
        _ => rng.range(-1.0, 1.0),
    }
}

#[test]
fn compiled_matches_tree_on_every_operator() {
    let model = everything_model();
    assert_same(&model, 500, 7, everything_state);
}

#[test]
fn compiled_matches_tree_with_extreme_inputs() {
    // Zeros, negative zeros, infinities and NaNs where the domain allows them: the same
    // faults, or the same bits.
    let model = everything_model();
    let specials = [0.0, -0.0, 1.0, -1.0, 1e308, -1e-308, f64::INFINITY];
    assert_same(&model, 300, 8, |rng, i| {
        if rng.next() % 3 == 0 {
            specials[(rng.next() % specials.len() as u64) as usize]
        } else {
            everything_state(rng, i)
        }
    });
}

fn both_fault(model: &FlatModel, x: &[f64]) -> Fault {
    let mut fast = compiled(model);
    let mut oracle = tree(model);
    let a = fast.evaluate_all(1.5, x);
    let b = oracle.evaluate_all(1.5, x);
    assert_eq!(a, b);
    let n = model.state_count;
    let (mut d1, mut d2) = (vec![0.0; n], vec![0.0; n]);
    let c = fast.derivatives(1.5, x, &mut d1);
    let d = oracle.derivatives(1.5, x, &mut d2);
    assert_eq!(c, d);
    match a {
        Err(fault) => fault,
        Ok(()) => panic!("no fault"),
    }
}

#[test]
fn domain_faults_carry_the_origin() {
    use Builtin::*;
    let scalar = Shape::Scalar;
    let x = || slots(0, Shape::Scalar);
    let cases: Vec<(FlatExpr, Shape, f64, &str, Option<f64>)> = vec![
        (
            call(Sqrt, vec![x()]),
            scalar,
            -4.0,
            "square root",
            Some(0.5),
        ),
        (call(Log, vec![x()]), scalar, 0.0, "logarithm", Some(0.5)),
        (call(Log10, vec![x()]), scalar, -1.0, "logarithm", Some(0.5)),
        (call(Asin, vec![x()]), scalar, 1.5, "asin", Some(0.5)),
        (call(Acos, vec![x()]), scalar, -1.0000001, "acos", Some(0.5)),
        (div(k(1.0), x()), scalar, 0.0, "division by zero", Some(0.5)),
        (
            div(kv(&[1.0, 2.0, 3.0]), x()),
            Shape::Vector(3),
            0.0,
            "division by zero",
            Some(0.5),
        ),
        (
            div(kv(&[1.0, 2.0]), x()),
            Shape::Vector(2),
            0.0,
            "division by zero",
            Some(0.5),
        ),
        (
            call(Rem, vec![k(1.0), x()]),
            scalar,
            0.0,
            "division by zero",
            Some(0.5),
        ),
        (
            call(Modulo, vec![k(1.0), x()]),
            scalar,
            -0.0,
            "division by zero",
            Some(0.5),
        ),
        (pow(x(), k(-2.0)), scalar, 0.0, "zero raised", Some(0.5)),
        (
            pow(x(), k(0.5)),
            scalar,
            -1.0,
            "fractional power",
            Some(0.5),
        ),
        (
            pow(x(), k(1.5)),
            scalar,
            -1.0,
            "fractional power",
            Some(0.5),
        ),
        (
            pow(k(-2.0), x()),
            scalar,
            0.3,
            "fractional power",
            Some(2.0),
        ),
        (
            call(
                Inv,
                vec![mul(
                    x(),
                    km(&[1.0, 2.0, 0.0, 2.0, 4.0, 0.0, 0.0, 0.0, 1.0], 3, 3),
                )],
            ),
            Shape::Matrix(3, 3),
            2.0,
            "singular",
            None,
        ),
        (
            call(Inv, vec![mul(x(), call(Eye, vec![k(5.0)]))]),
            Shape::Matrix(5, 5),
            0.0,
            "singular",
            Some(0.5),
        ),
        (
            call(Inv, vec![mul(x(), call(Eye, vec![k(2.0)]))]),
            Shape::Matrix(2, 2),
            0.0,
            "singular",
            Some(0.5),
        ),
        (
            call(Sqrt, vec![mul(x(), kv(&[1.0, 2.0, 3.0]))]),
            Shape::Vector(3),
            -1.0,
            "square root",
            Some(0.5),
        ),
    ];
    for (expr, shape, x, message, good) in cases {
        let (mut b, s) = Builder::new(&[("x", Shape::Scalar)]);
        b.signal("fine", Shape::Scalar, add(s[0].clone(), k(1.0)));
        let value = b.signal("bad", shape, expr);
        b.der(0, el(value, 0));
        let model = b.build();
        let fault = both_fault(&model, &[x]);
        assert!(
            fault.message.contains(message),
            "{}: {}",
            message,
            fault.message
        );
        assert_eq!(fault.time, 1.5);
        assert_eq!(
            fault.origin.as_ref().map(|o| o.what.as_str()),
            Some("bad"),
            "{}",
            fault.message
        );
        // The same model in its domain does not fault.
        if let Some(good) = good {
            let mut fast = compiled(&model);
            assert!(fast.evaluate_all(0.0, &[good]).is_ok(), "{message}");
        }
    }
}

#[test]
fn a_fault_in_an_untaken_branch_is_no_fault() {
    use Builtin::*;
    let (mut b, s) = Builder::new(&[("x", Shape::Scalar)]);
    let x = s[0].clone();
    let positive = cmp(BinOp::Gt, x.clone(), k(0.0));
    let y = b.signal(
        "y",
        Shape::Scalar,
        iff(positive.clone(), call(Sqrt, vec![x.clone()]), k(0.0)),
    );
    let z = b.signal(
        "z",
        Shape::Bool,
        bin(
            BinOp::And,
            positive.clone(),
            cmp(BinOp::Gt, call(Log, vec![x.clone()]), k(0.0)),
        ),
    );
    b.der(0, add(y, iff(z, k(1.0), k(0.0))));
    let model = b.build();
    let mut fast = compiled(&model);
    let mut oracle = tree(&model);
    let mut dx = [0.0];
    assert!(fast.derivatives(0.0, &[-1.0], &mut dx).is_ok());
    assert_eq!(dx, [0.0]);
    assert!(oracle.derivatives(0.0, &[-1.0], &mut dx).is_ok());
    assert!(fast.derivatives(0.0, &[4.0], &mut dx).is_ok());
    assert_eq!(dx, [3.0]);
    assert!(fast.stats().guards >= 2, "{:?}", fast.stats());
    assert_same(&model, 200, 9, |rng, _| rng.range(-2.0, 2.0));
}

#[test]
fn non_finite_derivatives_fault_with_the_derivative_origin() {
    let (mut b, s) = Builder::new(&[("x", Shape::Scalar), ("v", Shape::Vector(3))]);
    let big = b.signal("big", Shape::Scalar, call(Builtin::Exp, vec![s[0].clone()]));
    b.der(0, k(1.0));
    b.der(1, mul(big, s[1].clone()));
    let model = b.build();
    let fault = both_fault(&model, &[1000.0, 1.0, -1.0, 0.0]);
    assert!(
        fault.message.contains("`model.v` (element 1)"),
        "{}",
        fault.message
    );
    assert!(fault.message.contains("not finite"), "{}", fault.message);
    assert_eq!(
        fault.origin.map(|o| o.what),
        Some("der model.v".to_string())
    );
}

#[test]
fn a_shared_fault_is_reported_on_the_first_equation_that_needs_it() {
    let (mut b, s) = Builder::new(&[("x", Shape::Scalar)]);
    let root = call(Builtin::Sqrt, vec![s[0].clone()]);
    b.signal("logged first", Shape::Scalar, add(root.clone(), k(1.0)));
    let y = b.signal("needed", Shape::Scalar, mul(root, k(2.0)));
    b.der(0, y);
    let model = b.build();
    let fault = both_fault(&model, &[-1.0]);
    assert_eq!(
        fault.origin.map(|o| o.what),
        Some("logged first".to_string())
    );
    // In the derivative cone the logged equation is not evaluated: the fault is the next one's.
    let mut fast = compiled(&model);
    let mut oracle = tree(&model);
    let mut dx = [0.0];
    let a = fast.derivatives(0.0, &[-1.0], &mut dx);
    assert_eq!(a, oracle.derivatives(0.0, &[-1.0], &mut dx));
    assert_eq!(
        a.err().and_then(|f| f.origin).map(|o| o.what),
        Some("needed".to_string())
    );
}

#[test]
fn initial_values_may_depend_on_inputs_and_fault_there() {
    let (mut b, s) = Builder::new(&[("x", Shape::Scalar), ("v", Shape::Vector(3))]);
    let input = b.signal(
        "input",
        Shape::Vector(3),
        mul(FlatExpr::Time, kv(&[1.0, 2.0, 3.0])),
    );
    b.der(0, s[0].clone());
    b.der(1, neg(s[1].clone()));
    b.init(0, call(Builtin::Sqrt, vec![sub(FlatExpr::Time, k(1.0))]));
    b.init(1, add(input.clone(), kv(&[1.0, 1.0, 1.0])));
    let mut model = b.build();
    // The input before the state that needs it.
    model.initial_order = vec![Ok(0), Err(0), Err(1), Ok(1), Ok(2)];
    let mut fast = compiled(&model);
    let mut oracle = tree(&model);
    assert_eq!(fast.initialize(5.0), Ok(()));
    assert_eq!(oracle.initialize(5.0), Ok(()));
    assert_eq!(&fast.slots()[..4], &[2.0, 6.0, 11.0, 16.0]);
    assert_eq!(bits(fast.slots()), bits(oracle.slots()));
    let a = fast.initialize(0.0);
    assert_eq!(a, oracle.initialize(0.0));
    assert_eq!(
        a.err().and_then(|f| f.origin).map(|o| o.what),
        Some("initial model.x".to_string())
    );
}

#[test]
fn common_subexpressions_are_computed_once() {
    let shared = |b: &mut Builder, s: &[FlatExpr], second: FlatExpr| {
        let e = call(
            Builtin::Norm,
            vec![mul(call(Builtin::Dcm, vec![s[1].clone()]), s[0].clone())],
        );
        let y1 = b.signal("y1", Shape::Scalar, add(e, k(1.0)));
        let y2 = b.signal("y2", Shape::Scalar, add(second, k(2.0)));
        b.der(0, add(mul(y1, s[0].clone()), mul(y2, s[0].clone())));
    };
    let states = [("v", Shape::Vector(3)), ("q", Shape::Quat)];
    let (mut b, s) = Builder::new(&states);
    let same = call(
        Builtin::Norm,
        vec![mul(call(Builtin::Dcm, vec![s[1].clone()]), s[0].clone())],
    );
    shared(&mut b, &s, same);
    b.der(1, call(Builtin::Qconj, vec![s[1].clone()]));
    let with_sharing = compiled(&b.build()).stats();
    let (mut b, s) = Builder::new(&states);
    let different = call(
        Builtin::Norm,
        vec![mul(
            call(Builtin::Dcm, vec![s[1].clone()]),
            neg(s[0].clone()),
        )],
    );
    shared(&mut b, &s, different);
    b.der(1, call(Builtin::Qconj, vec![s[1].clone()]));
    let without = compiled(&b.build()).stats();
    // dcm, m·v and norm once instead of twice (the different one also needs a negation).
    assert!(
        with_sharing.ops + 3 <= without.ops,
        "{with_sharing:?} vs {without:?}"
    );
    assert!(
        with_sharing.all_ops + 3 <= without.all_ops,
        "{with_sharing:?} vs {without:?}"
    );
}

#[test]
fn the_derivative_cone_leaves_out_logged_signals() {
    let (mut b, s) = Builder::new(&[("x", Shape::Vector(3))]);
    let x = s[0].clone();
    let needed = b.signal(
        "needed",
        Shape::Scalar,
        call(Builtin::Norm, vec![x.clone()]),
    );
    let logged = b.signal(
        "logged",
        Shape::Matrix(3, 3),
        call(Builtin::Outer, vec![x.clone(), x.clone()]),
    );
    b.signal(
        "logged too",
        Shape::Scalar,
        call(Builtin::Trace, vec![logged]),
    );
    b.der(0, mul(neg(needed), x.clone()));
    let model = b.build();
    let mut fast = compiled(&model);
    let stats = fast.stats();
    assert_eq!(stats.derivative_ops, 3, "{stats:?}");
    assert_eq!(stats.all_ops, 5, "{stats:?}");
    let mut dx = [0.0; 3];
    assert!(fast.derivatives(0.0, &[1.0, 2.0, 2.0], &mut dx).is_ok());
    assert_eq!(dx, [-3.0, -6.0, -6.0]);
    // logged (slots 7..16) and logged too (16) are untouched.
    assert!(fast.slots()[7..17].iter().all(|v| *v == 0.0));
    assert!(fast.evaluate_all(0.0, &[1.0, 2.0, 2.0]).is_ok());
    assert_eq!(fast.slots()[16], 9.0);
    assert_same(&model, 50, 10, |rng, _| rng.range(-1.0, 1.0));
}

fn build_error(model: &FlatModel) -> BuildError {
    match compile(model) {
        Ok(_) => panic!("compiled an inconsistent model"),
        Err(e) => e,
    }
}

#[test]
fn inconsistent_models_are_build_errors() {
    let bad_exprs = [
        add(slots(0, Shape::Vector(3)), k(1.0)),
        mul(slots(0, Shape::Vector(3)), slots(0, Shape::Vector(3))),
        div(k(1.0), slots(0, Shape::Vector(3))),
        call(Builtin::Cross, vec![slots(0, Shape::Vector(3))]),
        call(
            Builtin::Cross,
            vec![slots(0, Shape::Vector(3)), kv(&[1.0, 2.0])],
        ),
        el(slots(0, Shape::Vector(3)), 3),
        row(slots(0, Shape::Vector(3)), 0, 3),
        cat(vec![k(1.0), k(2.0)], Shape::Vector(3)),
        FlatExpr::Const(vec![1.0], Shape::Vector(3)),
        slots(1000, Shape::Scalar),
        iff(kb(true), k(1.0), k(2.0)),
        iff(slots(0, Shape::Vector(3)), k(1.0), k(2.0)),
        iff(
            cmp(BinOp::Gt, el(slots(0, Shape::Vector(3)), 0), k(0.0)),
            k(1.0),
            kv(&[1.0, 2.0, 3.0]),
        ),
        call(Builtin::Eye, vec![el(slots(0, Shape::Vector(3)), 0)]),
        cmp(BinOp::Add, k(1.0), k(2.0)),
    ];
    for (i, expr) in bad_exprs.into_iter().enumerate() {
        let (mut b, s) = Builder::new(&[("x", Shape::Vector(3))]);
        b.signal("bad", Shape::Scalar, expr.clone());
        b.der(0, s[0].clone());
        let model = b.build();
        if i == 10 {
            // A constant condition folds: only the target size can be wrong, and it is not.
            assert!(compile(&model).is_ok());
            continue;
        }
        let error = build_error(&model);
        assert_eq!(
            error.origin.as_ref().map(|o| o.what.as_str()),
            Some("bad"),
            "{expr:?}: {error}"
        );
        // The oracle does not panic either.
        let mut oracle = tree(&model);
        let _ = oracle.evaluate_all(0.0, &[1.0, 2.0, 3.0]);
    }
    // An equation reading a slot computed after it.
    let (mut b, s) = Builder::new(&[("x", Shape::Scalar)]);
    b.signal("early", Shape::Scalar, slots(3, Shape::Scalar));
    b.signal("late", Shape::Scalar, s[0].clone());
    b.der(0, k(0.0));
    let error = build_error(&b.build());
    assert!(error.message.contains("before"), "{error}");
    // Two equations writing one slot; an equation writing a state.
    let (mut b, s) = Builder::new(&[("x", Shape::Scalar)]);
    b.der(0, k(0.0));
    b.der(0, s[0].clone());
    assert!(build_error(&b.build()).message.contains("written by"));
    let (mut b, s) = Builder::new(&[("x", Shape::Scalar)]);
    b.der(0, k(0.0));
    let mut model = b.build();
    model.equations[0].target.start = 0;
    model.equations[0].expr = s[0].clone();
    assert!(build_error(&model).message.contains("state"));
}

#[test]
fn evaluators_can_move_to_other_threads() {
    fn send<T: Send>() {}
    send::<CompiledModel>();
    send::<super::TreeModel>();
}

#[test]
fn wrong_lengths_are_faults_not_panics() {
    let (mut b, s) = Builder::new(&[("x", Shape::Scalar)]);
    b.der(0, s[0].clone());
    let model = b.build();
    let mut fast = compiled(&model);
    let mut oracle = tree(&model);
    let mut dx = [0.0; 2];
    assert!(fast.derivatives(0.0, &[1.0, 2.0], &mut dx).is_err());
    assert!(fast.derivatives(0.0, &[1.0], &mut dx).is_err());
    assert!(oracle.derivatives(0.0, &[1.0], &mut dx).is_err());
    assert!(oracle.evaluate_all(0.0, &[]).is_err());
}

const DENSITY: [(f64, f64); 109] = [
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

const RE: f64 = 6378137.0;

/// The model as the elaborator would give it for a `.blk` written with one `let` per
/// quantity of benches/WORKLOAD.md (no native blocks).
fn ballistic_model() -> FlatModel {
    use Builtin::*;
    let (mut b, s) = Builder::new(&[
        ("r", Shape::Vector(3)),
        ("v", Shape::Vector(3)),
        ("q", Shape::Quat),
        ("w", Shape::Vector(3)),
        ("xf", Shape::Scalar),
    ]);
    let [r, v, q, w, xf] = <[FlatExpr; 5]>::try_from(s).unwrap_or_else(|_| panic!());
    let sc = Shape::Scalar;
    let v3 = Shape::Vector(3);
    let (mu, j2, j3, j4, j5) = (
        3.986004418e14,
        1.08262668e-3,
        -2.53265649e-6,
        -1.61962159e-6,
        -2.27296083e-7,
    );
    // Gravity, zonal J2..J5: with (k+1) P_k + s P_k' = P_{k+1}'.
    let rm = b.signal("grav.rm", sc, call(Norm, vec![r.clone()]));
    let sz = b.signal("grav.s", sc, div(el(r.clone(), 2), rm.clone()));
    let u = b.signal("grav.u", sc, div(k(RE), rm.clone()));
    let s2 = b.signal("grav.s2", sc, pow(sz.clone(), k(2.0)));
    let dp2 = b.signal("grav.dP2", sc, mul(k(3.0), sz.clone()));
    let dp3 = b.signal("grav.dP3", sc, sub(mul(k(7.5), s2.clone()), k(1.5)));
    let dp4 = b.signal(
        "grav.dP4",
        sc,
        mul(sub(mul(k(17.5), s2.clone()), k(7.5)), sz.clone()),
    );
    let dp5 = b.signal(
        "grav.dP5",
        sc,
        div(
            add(
                mul(sub(mul(k(315.0), s2.clone()), k(210.0)), s2.clone()),
                k(15.0),
            ),
            k(8.0),
        ),
    );
    let dp6 = b.signal(
        "grav.dP6",
        sc,
        div(
            mul(
                add(
                    mul(sub(mul(k(693.0), s2.clone()), k(630.0)), s2.clone()),
                    k(105.0),
                ),
                sz.clone(),
            ),
            k(8.0),
        ),
    );
    let c2 = b.signal("grav.c2", sc, mul(k(j2), pow(u.clone(), k(2.0))));
    let c3 = b.signal("grav.c3", sc, mul(k(j3), pow(u.clone(), k(3.0))));
    let c4 = b.signal("grav.c4", sc, mul(k(j4), pow(u.clone(), k(4.0))));
    let c5 = b.signal("grav.c5", sc, mul(k(j5), pow(u.clone(), k(5.0))));
    let big_a = b.signal(
        "grav.A",
        sc,
        add(
            add(
                add(
                    add(k(-1.0), mul(c2.clone(), dp3.clone())),
                    mul(c3.clone(), dp4.clone()),
                ),
                mul(c4.clone(), dp5.clone()),
            ),
            mul(c5.clone(), dp6),
        ),
    );
    let big_b = b.signal(
        "grav.B",
        sc,
        add(
            add(add(mul(c2, dp2), mul(c3, dp3)), mul(c4, dp4)),
            mul(c5, dp5),
        ),
    );
    let g = b.signal(
        "grav.g",
        v3,
        mul(
            div(k(mu), pow(rm.clone(), k(2.0))),
            sub(
                mul(div(big_a, rm.clone()), r.clone()),
                mul(big_b, kv(&[0.0, 0.0, 1.0])),
            ),
        ),
    );
    // Atmosphere.
    let h = b.signal("atm.h", sc, sub(rm, k(RE)));
    let xs: Vec<f64> = DENSITY.iter().map(|(km, _)| km * 1000.0).collect();
    let ys: Vec<f64> = DENSITY.iter().map(|(_, rho)| *rho).collect();
    let rho = b.signal("atm.rho", sc, call(Interp, vec![kv(&xs), kv(&ys), h]));
    // Drag.
    let c = b.signal("body.C", Shape::Matrix(3, 3), call(Dcm, vec![q.clone()]));
    let vb = b.signal("drag.vb", v3, mul(c.clone(), v.clone()));
    let fb = b.signal(
        "drag.Fb",
        v3,
        mul(
            mul(mul(k(-0.5 * 0.3 * 0.01), rho), call(Norm, vec![vb.clone()])),
            vb,
        ),
    );
    let fi = b.signal("drag.Fi", v3, mul(call(Transpose, vec![c]), fb));
    // Torques and the roll filter.
    let torque = b.signal(
        "fcs.T",
        v3,
        cat(
            vec![
                mul(k(-0.2), xf.clone()),
                mul(k(-0.05), el(w.clone(), 1)),
                mul(k(-0.05), el(w.clone(), 2)),
            ],
            v3,
        ),
    );
    let inertia = km(&[0.5, 0.01, 0.0, 0.01, 2.0, 0.0, 0.0, 0.0, 2.0], 3, 3);
    // Equations of motion.
    b.der(0, v.clone());
    b.der(1, add(g, div(fi, k(50.0))));
    let qv = cat(
        vec![el(q.clone(), 0), el(q.clone(), 1), el(q.clone(), 2)],
        v3,
    );
    b.der(
        2,
        mul(
            k(0.5),
            cat(
                vec![
                    sub(
                        mul(el(q.clone(), 3), w.clone()),
                        call(Cross, vec![w.clone(), qv.clone()]),
                    ),
                    neg(call(Dot, vec![w.clone(), qv])),
                ],
                Shape::Quat,
            ),
        ),
    );
    b.der(
        3,
        mul(
            call(Inv, vec![inertia.clone()]),
            sub(
                torque,
                call(Cross, vec![w.clone(), mul(inertia, w.clone())]),
            ),
        ),
    );
    b.der(4, div(sub(el(w, 0), xf.clone()), k(0.05)));
    b.build()
}

fn ballistic_initial_state() -> Vec<f64> {
    vec![
        RE + 1000.0,
        0.0,
        0.0,
        250.0,
        0.0,
        400.0,
        0.0,
        0.0,
        0.0,
        1.0,
        20.0,
        0.1,
        0.0,
        0.0,
    ]
}

/// Classic RK4 with the quaternion normalized after each step (benches/WORKLOAD.md).
fn rk4(evaluator: &mut dyn Evaluator, steps: usize, dt: f64) -> Vec<f64> {
    let mut x = ballistic_initial_state();
    let n = x.len();
    let (mut k1, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut y = vec![0.0; n];
    for step in 0..steps {
        let t = step as f64 * dt;
        let ok = |r: Result<(), Fault>| {
            if let Err(f) = r {
                panic!("{f}");
            }
        };
        ok(evaluator.derivatives(t, &x, &mut k1));
        for i in 0..n {
            y[i] = x[i] + 0.5 * dt * k1[i];
        }
        ok(evaluator.derivatives(t + 0.5 * dt, &y, &mut k2));
        for i in 0..n {
            y[i] = x[i] + 0.5 * dt * k2[i];
        }
        ok(evaluator.derivatives(t + 0.5 * dt, &y, &mut k3));
        for i in 0..n {
            y[i] = x[i] + dt * k3[i];
        }
        ok(evaluator.derivatives(t + dt, &y, &mut k4));
        for i in 0..n {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let qn = kernels::norm(&x[6..10]);
        for v in &mut x[6..10] {
            *v /= qn;
        }
    }
    x
}

#[test]
#[allow(
    clippy::excessive_precision,
    reason = "the reference values as printed in benches/WORKLOAD.md"
)]
fn ballistic_matches_the_native_reference_and_the_oracle() {
    let model = ballistic_model();
    let mut fast = compiled(&model);
    let stats = fast.stats();
    // The closure budget of docs/design.md §6, recorded: see benches/README.md.
    println!("{stats:?}\n{}", fast.listing());
    // 59 ops in 3 closures: two tapes around the table lookup.
    assert!(stats.derivative_steps <= 3, "{stats:?}");
    assert!(stats.derivative_ops <= 59, "{stats:?}");
    let mut oracle = tree(&model);
    // The oracle and the compiled evaluator agree bit for bit along a trajectory.
    let a = rk4(&mut fast, 200, 1e-3);
    let b = rk4(&mut oracle, 200, 1e-3);
    assert_eq!(bits(&a), bits(&b));
    // And the compiled one reproduces the native program's state at 2 s.
    let x = rk4(&mut fast, 2000, 1e-3);
    let reference = [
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
    for (i, (got, want)) in x.iter().zip(reference).enumerate() {
        let want: f64 = want;
        // ry and vy are round-off (benches/WORKLOAD.md items 4/5): magnitude only.
        let tolerance = if i == 1 || i == 4 {
            1e-9
        } else {
            1e-11 * want.abs().max(1.0)
        };
        assert!(
            (got - want).abs() <= tolerance,
            "x[{i}] = {got:e}, reference {want:e}"
        );
    }
    assert_same(&model, 50, 11, |rng, i| {
        let x0 = ballistic_initial_state();
        x0[i] * (1.0 + 0.01 * rng.range(-1.0, 1.0)) + 0.01 * rng.range(-1.0, 1.0)
    });
}

/// The fused micro-ops (`fuse.rs`): powers of one base, a dot of a matrix-vector product
/// and adjacent copies give the oracle's bits, and a fault after them is still reported at
/// the equation that faulted, not at one that was fused before it.
#[test]
fn fused_micro_ops_agree_with_the_oracle_and_keep_fault_origins() {
    let (mut b, s) = Builder::new(&[("x", Shape::Scalar), ("v", Shape::Vector(5))]);
    let x = || s[0].clone();
    let powers: Vec<FlatExpr> = (2..=5)
        .map(|n| b.signal(&format!("x{n}"), Shape::Scalar, pow(x(), k(f64::from(n)))))
        .collect();
    let m = km(
        &[
            1.5, 0.0, -2.0, 0.25, 3.0, 0.0, 7.0, 0.0, -1.0, 0.5, 2.0, 1.0, 0.0, 0.0, -4.0,
        ],
        3,
        5,
    );
    let weights = b.signal(
        "weights",
        Shape::Vector(3),
        cat(powers[..3].to_vec(), Shape::Vector(3)),
    );
    let dotted = b.signal(
        "dotted",
        Shape::Scalar,
        call(Builtin::Dot, vec![weights, mul(m, s[1].clone())]),
    );
    let copied = b.signal(
        "copied",
        Shape::Vector(4),
        cat(
            vec![
                el(s[1].clone(), 0),
                el(s[1].clone(), 1),
                el(s[1].clone(), 2),
                k(0.0),
            ],
            Shape::Vector(4),
        ),
    );
    let bad = b.signal("bad", Shape::Scalar, div(dotted, sub(x(), k(1.0))));
    b.der(0, add(bad, add(powers[3].clone(), el(copied, 2))));
    b.der(1, mul(x(), s[1].clone()));
    let model = b.build();
    assert_same(&model, 200, 7, |rng, _| rng.range(-3.0, 3.0));
    let fault = both_fault(&model, &[1.0, 0.5, -1.0, 2.0, 0.25, 4.0]);
    assert!(fault.message.contains("division by zero"), "{fault}");
    assert_eq!(
        fault.origin.as_ref().map(|o| o.what.as_str()),
        Some("bad"),
        "{fault}"
    );
}
