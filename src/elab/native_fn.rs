//! Native functions: which `native block`s are pure functions computed in Rust, and how an
//! instance's folded params and its input slots become one [`FlatExpr::Native`] per output
//! (the primitives with states or held values are in `super::native`).
//!
//! In: the block's name, its params (folded constants) and inputs by name. Out: the
//! equations' right-hand sides by output name, or a message saying why the instance
//! cannot be lowered. The math itself is in `crate::eval::native`; this file knows only
//! the interfaces, as the `.blk` declarations document them.

use super::flat::{FlatExpr, NativeFn};
use crate::check::types::Shape;
use crate::resolve::Builtin;
use crate::syntax::ast;

/// How the outputs of one native function are computed from its params and inputs.
type Lowering = fn(
    &dyn Fn(&str) -> Option<Vec<f64>>,
    &dyn Fn(&str) -> Option<FlatExpr>,
) -> Result<Vec<(&'static str, FlatExpr)>, String>;

/// The native functions by block name: what [`known`], [`lower`] and [`help`] read.
const FUNCTIONS: &[(&str, Lowering)] = &[
    ("GrvSphericalHarmonics", gravity_harmonics),
    ("FcsOneDTableLookupWithInterpolation", |param, input| {
        table_lookup(param, input, true)
    }),
    ("FcsOneDTableLookupWithoutInterpolation", |param, input| {
        table_lookup(param, input, false)
    }),
    ("FcsSingleAxisTransformation", single_axis),
];

/// The param that holds a native function's table breakpoints, if it has one: they are
/// checked like `interp`'s (`crate::resolve::breakpoints`) before the function is lowered.
pub(super) fn breakpoints_param(name: &str) -> Option<&'static str> {
    matches!(
        name,
        "FcsOneDTableLookupWithInterpolation" | "FcsOneDTableLookupWithoutInterpolation"
    )
    .then_some("xs")
}

/// Whether a native block of this name has a primitive.
pub(super) fn known(name: &str) -> bool {
    FUNCTIONS.iter().any(|(function, _)| *function == name)
}

/// The help of E008 for a native block with no implementation: what a `native block` can
/// name, the primitives with states or held values (`super::native`) and the functions.
pub(super) fn help() -> String {
    let primitives: Vec<&str> = super::native::PRIMITIVES
        .iter()
        .map(|(name, ..)| *name)
        .collect();
    let functions: Vec<&str> = FUNCTIONS.iter().map(|(name, _)| *name).collect();
    format!(
        "the primitives: {}; the native functions: {}",
        primitives.join(", "),
        functions.join(", ")
    )
}

/// The right-hand side of each output of a native instance.
pub(super) fn lower(
    name: &str,
    param: &dyn Fn(&str) -> Option<Vec<f64>>,
    input: &dyn Fn(&str) -> Option<FlatExpr>,
) -> Result<Vec<(&'static str, FlatExpr)>, String> {
    match FUNCTIONS.iter().find(|(function, _)| *function == name) {
        Some((_, lowering)) => lowering(param, input),
        None => Err(format!("no primitive implements `{name}`")),
    }
}

fn scalar(param: &dyn Fn(&str) -> Option<Vec<f64>>, name: &str) -> Result<f64, String> {
    match param(name).as_deref() {
        Some([value]) => Ok(*value),
        _ => Err(format!("param `{name}` must be a known scalar")),
    }
}

/// `GrvSphericalHarmonics`: params `mu`, `re`, `degree`, `order`, fully normalized
/// `cbar`, `sbar` (triangular, `n(n+1)/2 + m`); input `r`; output `gravity`. The
/// coefficients are unnormalized here, once, for the primitive.
fn gravity_harmonics(
    param: &dyn Fn(&str) -> Option<Vec<f64>>,
    input: &dyn Fn(&str) -> Option<FlatExpr>,
) -> Result<Vec<(&'static str, FlatExpr)>, String> {
    let mu = scalar(param, "mu")?;
    let re = scalar(param, "re")?;
    let degree = scalar(param, "degree")?;
    let order = scalar(param, "order")?;
    let cbar = param("cbar").ok_or("param `cbar` must be known")?;
    let sbar = param("sbar").ok_or("param `sbar` must be known")?;
    if cbar.len() != sbar.len() {
        return Err("`cbar` and `sbar` differ in length".into());
    }
    // The table's degree: (N + 1)(N + 2)/2 coefficients.
    let table = (0..=200usize)
        .find(|n| (n + 1) * (n + 2) / 2 == cbar.len())
        .ok_or("the coefficient tables are not triangular (n(n+1)/2 + m, n = 0…N)")?;
    let whole = |x: f64| x >= 0.0 && x.fract() == 0.0;
    if !whole(degree) || degree as usize > table {
        return Err(format!(
            "`degree` must be a whole number from 0 to {table}, the coefficients' degree"
        ));
    }
    if !whole(order) || order > degree {
        return Err("`order` must be a whole number from 0 to `degree`".into());
    }
    let r = input("r").ok_or("input `r` has no slots")?;
    let mut c = cbar;
    let mut s = sbar;
    for n in 0..=table {
        for m in 0..=n {
            let k = n * (n + 1) / 2 + m;
            let factor = unnormalization(n, m);
            c[k] *= factor;
            s[k] *= factor;
        }
    }
    let count = c.len() as u32;
    let args = vec![
        r,
        FlatExpr::Const(vec![mu], Shape::Scalar),
        FlatExpr::Const(vec![re], Shape::Scalar),
        FlatExpr::Const(c, Shape::Vector(count)),
        FlatExpr::Const(s, Shape::Vector(count)),
    ];
    let f = NativeFn::GravityHarmonics {
        degree: degree as u32,
        order: order as u32,
        coefficients: count,
    };
    Ok(vec![("gravity", FlatExpr::Native(f, args))])
}

/// `N_nm = sqrt((2 - δ_m0)(2n+1)(n-m)!/(n+m)!)`, so that `C_nm = N_nm C̄_nm` (no
/// Condon–Shortley phase), as a product: no factorial overflows.
fn unnormalization(n: usize, m: usize) -> f64 {
    let mut ratio = 1.0;
    for k in (n - m + 1)..=(n + m) {
        ratio /= k as f64;
    }
    let delta = if m == 0 { 1.0 } else { 2.0 };
    (delta * (2 * n + 1) as f64 * ratio).sqrt()
}

/// BOOM §3.1.26–27: params `xs`, `ys`; input `u`; output `y`. With interpolation it is the
/// `interp` builtin (linear, the end values outside the table); without, the `ys` entry
/// of the last breakpoint at or below `u` (the first below the table), as a chain of
/// comparisons from the top.
fn table_lookup(
    param: &dyn Fn(&str) -> Option<Vec<f64>>,
    input: &dyn Fn(&str) -> Option<FlatExpr>,
    interpolate: bool,
) -> Result<Vec<(&'static str, FlatExpr)>, String> {
    let xs = param("xs").ok_or("param `xs` must be known")?;
    let ys = param("ys").ok_or("param `ys` must be known")?;
    if xs.is_empty() || xs.len() != ys.len() {
        return Err(format!(
            "needs `xs` and `ys` of one length, at least 1: found {} and {}",
            xs.len(),
            ys.len()
        ));
    }
    if xs.iter().chain(&ys).any(|v| !v.is_finite()) {
        return Err("has a table value that is not finite".into());
    }
    // `lower` reports this at the instance's argument first (`breakpoints_param`).
    if let Some(fault) = crate::resolve::breakpoints::unordered(&xs) {
        return Err(format!(
            "needs `xs` strictly increasing: breakpoint {} ({}) is not above breakpoint {} ({})",
            fault.index + 1,
            fault.value,
            fault.index,
            fault.previous
        ));
    }
    let u = input("u").ok_or("input `u` has no slots")?;
    let constant = |value: f64| FlatExpr::Const(vec![value], Shape::Scalar);
    if interpolate {
        let n = xs.len() as u32;
        let expr = FlatExpr::Call(
            Builtin::Interp,
            vec![
                FlatExpr::Const(xs, Shape::Vector(n)),
                FlatExpr::Const(ys, Shape::Vector(n)),
                u,
            ],
        );
        return Ok(vec![("y", expr)]);
    }
    let mut expr = constant(ys[0]);
    for (x, y) in xs.iter().zip(&ys).skip(1) {
        let at_or_above =
            FlatExpr::Compare(ast::BinOp::Ge, Box::new(u.clone()), Box::new(constant(*x)));
        expr = FlatExpr::If(
            Box::new(at_or_above),
            Box::new(constant(*y)),
            Box::new(expr),
        );
    }
    Ok(vec![("y", expr)])
}

/// BOOM §3.1.29, eqs. 74–79: param `kind` (1 … 6, the equation's order); inputs `cx`, `cy`,
/// `cz`, `eta`; outputs `x`, `y`, `z`. Odd kinds transform coordinates into a frame
/// rotated by η about x, y, z (eqs. 74, 76, 78); even kinds rotate by −η (eqs. 75, 77, 79).
fn single_axis(
    param: &dyn Fn(&str) -> Option<Vec<f64>>,
    input: &dyn Fn(&str) -> Option<FlatExpr>,
) -> Result<Vec<(&'static str, FlatExpr)>, String> {
    let kind = scalar(param, "kind")?;
    if !(1.0..=6.0).contains(&kind) || kind.fract() != 0.0 {
        return Err(format!(
            "param `kind` must be 1, 2, 3, 4, 5 or 6 (eqs. 74–79), found {kind}"
        ));
    }
    let kind = kind as usize;
    let port = |name: &str| input(name).ok_or(format!("input `{name}` has no slots"));
    let c = [port("cx")?, port("cy")?, port("cz")?];
    let eta = port("eta")?;
    let cos = FlatExpr::Call(Builtin::Cos, vec![eta.clone()]);
    let sin = FlatExpr::Call(Builtin::Sin, vec![eta]);
    // The axis (0, 1, 2) and the sign of the sine terms: row i of the transformation
    // about axis a is c_i on the axis, and for the other two axes j → k (cyclic order)
    // ĉ_j = cos c_j + s sin c_k, ĉ_k = −s sin c_j + cos c_k, s = +1 for odd kinds.
    let axis = (kind - 1) / 2;
    let sign = if kind % 2 == 1 { 1.0 } else { -1.0 };
    let (j, k) = ((axis + 1) % 3, (axis + 2) % 3);
    let times = |a: &FlatExpr, b: &FlatExpr| {
        FlatExpr::Binary(ast::BinOp::Mul, Box::new(a.clone()), Box::new(b.clone()))
    };
    let signed_sin = FlatExpr::Binary(
        ast::BinOp::Mul,
        Box::new(FlatExpr::Const(vec![sign], Shape::Scalar)),
        Box::new(sin),
    );
    let mut out: [FlatExpr; 3] = [c[0].clone(), c[1].clone(), c[2].clone()];
    out[j] = FlatExpr::Binary(
        ast::BinOp::Add,
        Box::new(times(&cos, &c[j])),
        Box::new(times(&signed_sin, &c[k])),
    );
    out[k] = FlatExpr::Binary(
        ast::BinOp::Sub,
        Box::new(times(&cos, &c[k])),
        Box::new(times(&signed_sin, &c[j])),
    );
    let [x, y, z] = out;
    Ok(vec![("x", x), ("y", y), ("z", z)])
}
