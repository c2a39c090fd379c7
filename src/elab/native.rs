//! The native primitives: which `native block` declarations have an implementation, and
//! the interface each must declare. Elaboration turns an instance of one into a held value
//! ([`super::flat::DiscreteUpdate`]); the runner renews it between major steps.

use crate::resolve::hir;

/// A primitive with an implementation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Primitive {
    /// `y` takes the value of `u` at `start + k * period` and holds it.
    ZeroOrderHold,
    /// `y` is a fresh uniform draw on [low, high) at every sample instant.
    UniformNoise,
    /// `y` is a fresh Gaussian draw (mean, sd) at every sample instant.
    GaussianNoise,
    /// `y` is `u` through num(s)/den(s), strictly proper (no direct feedthrough).
    TransferFunction,
    /// `y` is `u` through num(s)/den(s), proper (direct feedthrough when the degrees are
    /// equal).
    ProperTransferFunction,
    /// x' = A x + B u, y = C x + D u (single input, single output).
    StateSpace,
    /// x' = A x + B u, y = C x + D u with u of m values and y of p
    /// (`StateSpaceMimo`, `FcsStateSpaceFilterMimo`).
    StateSpaceMimo,
    /// `FcsPolynomialFilter`: `u` through N(s)/D(s), coefficients in ascending powers of s
    /// (BOOM eq. 80), proper.
    PolynomialFilter,
    /// `FcsTrigger`: `y` becomes 1 where |u| first exceeds level (located in the step), and stays.
    Trigger,
    /// `FcsPositiveTrigger`: `y` becomes 1 at the first major step where u >= level and u
    /// rose since the previous major step, and stays.
    PositiveTrigger,
    /// `FcsHold`: `y` samples `u2` at every major step until |u1| > level, then freezes.
    Hold,
    /// `FcsCrossingCounter`: `y` counts the crossings of `level` by `u` in one direction.
    CrossingCounter,
    /// `FcsCrossingValue`: `y` is the value of `u` at its latest crossing of `level`.
    CrossingValue,
}

/// Every primitive a `native block` can name: its block name, the primitive, its params and
/// its inputs in declaration order (the output is `y`). The one list [`primitive`] matches
/// against and the E008 help names.
// One primitive per line: it reads as the table it is.
#[rustfmt::skip]
pub const PRIMITIVES: &[(&str, Primitive, &[&str], &[&str])] = &[
    ("ZeroOrderHold", Primitive::ZeroOrderHold, &["period"], &["u"]),
    ("UniformNoise", Primitive::UniformNoise, &["low", "high", "period"], &[]),
    ("GaussianNoise", Primitive::GaussianNoise, &["mean", "sd", "period"], &[]),
    ("TransferFunction", Primitive::TransferFunction, &["num", "den"], &["u"]),
    ("ProperTransferFunction", Primitive::ProperTransferFunction, &["num", "den"], &["u"]),
    ("StateSpace", Primitive::StateSpace, &["a", "b", "c", "d", "x0"], &["u"]),
    ("StateSpaceMimo", Primitive::StateSpaceMimo, &["a", "b", "c", "d", "x0"], &["u"]),
    ("FcsPolynomialFilter", Primitive::PolynomialFilter, &["num", "den"], &["u"]),
    ("FcsStateSpaceFilter", Primitive::StateSpace, &["a", "b", "c", "d", "x0"], &["u"]),
    ("FcsStateSpaceFilterMimo", Primitive::StateSpaceMimo, &["a", "b", "c", "d", "x0"], &["u"]),
    ("FcsTrigger", Primitive::Trigger, &["level"], &["u"]),
    ("FcsPositiveTrigger", Primitive::PositiveTrigger, &["level"], &["u"]),
    ("FcsHold", Primitive::Hold, &["level"], &["u1", "u2"]),
    ("FcsCrossingCounter", Primitive::CrossingCounter, &["level", "direction"], &["u"]),
    ("FcsCrossingValue", Primitive::CrossingValue, &["level", "direction"], &["u"]),
];

/// A linear filter x' = A x + B u, y = C x + D u, x(0) = x0, with n states, m inputs and
/// p outputs (m = p = 1 for the single-input, single-output primitives).
#[derive(Clone, Debug, PartialEq)]
pub struct LinearFilter {
    /// A, n×n, row-major.
    pub a: Vec<f64>,
    /// B, n×m, row-major.
    pub b: Vec<f64>,
    /// C, p×n, row-major.
    pub c: Vec<f64>,
    /// D, p×m, row-major.
    pub d: Vec<f64>,
    /// The initial state, n numbers.
    pub x0: Vec<f64>,
    /// m, the number of inputs.
    pub inputs: usize,
    /// p, the number of outputs.
    pub outputs: usize,
}

/// A matrix param of the multiple-input, multiple-output state space: its values (row
/// after row) and its rows and columns as written (a vector is one row, as MATLAB reads
/// `[1, 2]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatrixParam<'v> {
    /// The values, row-major.
    pub values: &'v [f64],
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub columns: usize,
}

impl MatrixParam<'_> {
    fn extents(&self) -> String {
        format!("{}×{}", self.rows, self.columns)
    }
}

impl LinearFilter {
    /// A transfer function in controllable canonical form.
    pub fn from_transfer_function(
        num: &[f64],
        den: &[f64],
        strict: bool,
    ) -> Result<LinearFilter, String> {
        let canonical = Canonical::new(num, den, strict)?;
        let n = canonical.order();
        let (a, b0) = (&canonical.a, canonical.b[0]);
        // Companion form: x_k' = x_{k+1}, x_n' = u - Σ a_{n+1-k} x_k.
        let mut matrix = vec![0.0; n * n];
        for k in 0..n.saturating_sub(1) {
            matrix[k * n + k + 1] = 1.0;
        }
        for j in 0..n {
            matrix[(n - 1) * n + j] = -a[n - 1 - j];
        }
        let mut input = vec![0.0; n];
        if let Some(last) = input.last_mut() {
            *last = 1.0;
        }
        let output = (0..n)
            .map(|k| canonical.b[n - k] - a[n - 1 - k] * b0)
            .collect();
        Ok(LinearFilter {
            a: matrix,
            b: input,
            c: output,
            d: vec![b0],
            x0: vec![0.0; n],
            inputs: 1,
            outputs: 1,
        })
    }

    /// State-space matrices and the initial state (one value: every state's; none: zero);
    /// the order n is B's length.
    pub fn from_state_space(
        a: &[f64],
        b: &[f64],
        c: &[f64],
        d: f64,
        x0: &[f64],
    ) -> Result<LinearFilter, String> {
        let n = b.len();
        if a.len() != n * n || c.len() != n {
            return Err(format!(
                "needs A of n×n = {} elements, B and C of n = {n}: found A {}, B {n}, C {}",
                n * n,
                a.len(),
                c.len()
            ));
        }
        let initial = initial_state(x0, n)?;
        if a.iter()
            .chain(b)
            .chain(c)
            .chain([&d])
            .chain(x0)
            .any(|x| !x.is_finite())
        {
            return Err("has a coefficient that is not finite".to_string());
        }
        Ok(LinearFilter {
            a: a.to_vec(),
            b: b.to_vec(),
            c: c.to_vec(),
            d: vec![d],
            x0: initial,
            inputs: 1,
            outputs: 1,
        })
    }

    /// The multiple-input, multiple-output state space, sized as Simulink's State-Space
    /// block: n = B's rows, m = B's columns, p = C's rows; A n×n (a matrix, or n² numbers
    /// row after row), C p×n, D p×m (or a single 0: zero), x0 n numbers or one for all
    /// (none: zero). A wrong size is an error naming every matrix's size.
    pub fn from_state_space_mimo(
        a: MatrixParam,
        b: MatrixParam,
        c: MatrixParam,
        d: MatrixParam,
        x0: &[f64],
    ) -> Result<LinearFilter, String> {
        let (n, m, p) = (b.rows, b.columns, c.rows);
        let a_fits = a.values.len() == n * n && (a.rows == 1 || (a.rows == n && a.columns == n));
        let d_zero = d.values.len() == 1 && d.values[0] == 0.0;
        let d_fits = (d.rows == p && d.columns == m) || d_zero;
        if n == 0 || m == 0 || p == 0 || !a_fits || c.columns != n || !d_fits {
            return Err(format!(
                "needs A n×n, B n×m, C p×n and D p×m (n states, m inputs, p outputs; B gives n = {n} and m = {m}, C gives p = {p}): found A {}, B {}, C {}, D {}",
                a.extents(),
                b.extents(),
                c.extents(),
                d.extents()
            ));
        }
        let initial = initial_state(x0, n)?;
        if a.values
            .iter()
            .chain(b.values)
            .chain(c.values)
            .chain(d.values)
            .chain(x0)
            .any(|x| !x.is_finite())
        {
            return Err("has a coefficient that is not finite".to_string());
        }
        Ok(LinearFilter {
            a: a.values.to_vec(),
            b: b.values.to_vec(),
            c: c.values.to_vec(),
            d: if d_zero && p * m != 1 {
                vec![0.0; p * m]
            } else {
                d.values.to_vec()
            },
            x0: initial,
            inputs: m,
            outputs: p,
        })
    }

    /// Number of states.
    pub fn order(&self) -> usize {
        self.x0.len()
    }
}

/// A transfer function num(s)/den(s) in controllable canonical form, normalized so that
/// den is monic: den = s^n + a[0] s^(n-1) + … + a[n-1], num = b[0] s^n + … + b[n].
#[derive(Clone, Debug, PartialEq)]
pub struct Canonical {
    /// a_1 … a_n.
    pub a: Vec<f64>,
    /// b_0 … b_n (b_0 = 0 when strictly proper).
    pub b: Vec<f64>,
}

impl Canonical {
    /// The coefficients, in descending powers of s as Simulink and MATLAB write them;
    /// `strict` asks for a strictly proper function.
    pub fn new(num: &[f64], den: &[f64], strict: bool) -> Result<Canonical, String> {
        if num.iter().chain(den).any(|c| !c.is_finite()) {
            return Err("has a coefficient that is not finite".to_string());
        }
        let Some(&lead) = den.first().filter(|lead| **lead != 0.0) else {
            return Err(
                "needs a denominator whose first (highest-power) coefficient is not 0".to_string(),
            );
        };
        let n = den.len() - 1;
        if num.len() > den.len() || (strict && num.len() == den.len()) {
            return Err(if strict {
                format!(
                    "must be strictly proper: num has {} coefficients, den {} (use ProperTransferFunction for direct feedthrough)",
                    num.len(),
                    den.len()
                )
            } else {
                format!(
                    "must be proper: num has {} coefficients, more than den's {}",
                    num.len(),
                    den.len()
                )
            });
        }
        let mut b = vec![0.0; n + 1 - num.len()];
        b.extend(num.iter().map(|c| c / lead));
        let a = den[1..].iter().map(|c| c / lead).collect();
        Ok(Canonical { a, b })
    }

    /// Number of states.
    pub fn order(&self) -> usize {
        self.a.len()
    }
}

/// The primitive a native block declares, or why it has none: its name is unknown, or its
/// params and ports are not the primitive's.
pub fn primitive(block: &hir::Block) -> Result<Primitive, String> {
    let Some(&(_, primitive, params, inputs)) = PRIMITIVES
        .iter()
        .find(|(name, ..)| *name == block.name.name)
    else {
        return Err("has no implementation".to_string());
    };
    let names = |kind: hir::LocalKind| -> Vec<&str> {
        block
            .locals
            .iter()
            .filter(|local| local.kind == kind)
            .map(|local| local.name.name.as_str())
            .collect()
    };
    let declared = (
        names(hir::LocalKind::Param),
        names(hir::LocalKind::Input),
        names(hir::LocalKind::Output),
    );
    if declared.0 != params || declared.1 != inputs || declared.2 != ["y"] {
        return Err(format!(
            "does not declare the primitive's interface: params {}, inputs {}, output y",
            list(params),
            list(inputs)
        ));
    }
    Ok(primitive)
}

/// The initial state of n states: the values given, one value for every state (as in
/// Simulink's State-Space block), or zero when none is given.
/// The n initial states from x0 as written: n numbers, one for all, or none (zero).
fn initial_state(x0: &[f64], n: usize) -> Result<Vec<f64>, String> {
    match x0 {
        [] => Ok(vec![0.0; n]),
        [all] => Ok(vec![*all; n]),
        _ if x0.len() == n => Ok(x0.to_vec()),
        _ => Err(format!(
            "needs an initial state x0 of n = {n} elements, or one for all: found {}",
            x0.len()
        )),
    }
}

fn list(names: &[&str]) -> String {
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}
