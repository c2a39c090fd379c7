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

/// Whether a native block of this name has a primitive.
pub(super) fn known(name: &str) -> bool {
    matches!(name, "GrvSphericalHarmonics")
}

/// The right-hand side of each output of a native instance.
pub(super) fn lower(
    name: &str,
    param: &dyn Fn(&str) -> Option<Vec<f64>>,
    input: &dyn Fn(&str) -> Option<FlatExpr>,
) -> Result<Vec<(&'static str, FlatExpr)>, String> {
    match name {
        "GrvSphericalHarmonics" => gravity_harmonics(param, input),
        _ => Err(format!("no primitive implements `{name}`")),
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
