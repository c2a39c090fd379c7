//! The table of the built-in functions: for each, how many arguments it takes and its
//! signature as shown in help lines and hover. In: a [`Builtin`]. Out: its [`Entry`]. Data
//! only: the checker (`check::infer`, `call.rs`) interprets it and holds the typing rules;
//! this file must not know the checker.

use crate::resolve::Builtin;

/// What the table says of one built-in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Entry {
    /// The signature as shown in help lines: `sqrt(x: U^2) -> U`.
    pub shown: &'static str,
    /// The fewest arguments it takes.
    pub min_args: usize,
    /// The most arguments it takes; `None` for any number from `min_args` on.
    pub max_args: Option<usize>,
}

/// A built-in that takes exactly `count` arguments.
const fn exactly(shown: &'static str, count: usize) -> Entry {
    Entry {
        shown,
        min_args: count,
        max_args: Some(count),
    }
}

/// The table's entry for a built-in.
pub fn entry(func: Builtin) -> Entry {
    use Builtin::*;
    match func {
        Pi => exactly("pi: 1", 0),
        Time => exactly("time: s", 0),
        Sqrt => exactly("sqrt(x: U^2) -> U", 1),
        Cbrt => exactly("cbrt(x: U^3) -> U", 1),
        Exp | Log | Log10 | Sin | Cos | Tan | Sinh | Cosh | Tanh | Asin | Acos | Atan => {
            exactly("f(x: 1) -> 1 (element-wise on vectors)", 1)
        }
        Atan2 => exactly("atan2(y: U, x: U) -> 1", 2),
        Abs | Floor | Ceil | Round => exactly("f(x: T) -> T (element-wise)", 1),
        Sign => exactly("sign(x: T<U>) -> T<1>", 1),
        Min | Max => Entry {
            shown: "f(a: U, b: U, …) -> U",
            min_args: 2,
            max_args: None,
        },
        Clamp => exactly("clamp(x: U, lo: U, hi: U) -> U", 3),
        Hypot => exactly("hypot(a: U, b: U) -> U", 2),
        Rem | Modulo => exactly("f(a: U, b: U) -> U", 2),
        Norm => exactly("norm(v: vecN<U>) -> U", 1),
        Dot => exactly("dot(a: vecN<U>, b: vecN<V>) -> U*V", 2),
        Cross => exactly("cross(a: vec3<U>, b: vec3<V>) -> vec3<U*V>", 2),
        Normalize => exactly("normalize(v: vecN<U>) -> vecN<1>", 1),
        Transpose => exactly("transpose(m: matRxC<U>) -> matCxR<U>", 1),
        Inv => exactly("inv(m: matN<U>) -> matN<1/U>", 1),
        Det => exactly("det(m: matN<U>) -> U^N", 1),
        Trace => exactly("trace(m: matN<U>) -> U", 1),
        Diag => exactly("diag(v: vecN<U>) -> matN<U>", 1),
        Eye => exactly("eye(n: constant integer) -> matN<1>", 1),
        Outer => exactly("outer(a: vecR<U>, b: vecC<V>) -> matRxC<U*V>", 2),
        Skew => exactly("skew(v: vec3<U>) -> mat3<U>", 1),
        Qmul => exactly("qmul(a: quat, b: quat) -> quat", 2),
        Qconj => exactly("qconj(q: quat<U>) -> quat<U>", 1),
        Qrot => exactly("qrot(q: quat, v: vec3<U>) -> vec3<U>", 2),
        Dcm => exactly("dcm(q: quat) -> mat3<1>", 1),
        QuatOf => exactly("quat(c: mat3<1>) -> quat", 1),
        QuatLit => exactly("quat_xyzw(x: 1, y: 1, z: 1, w: 1) -> quat", 4),
        Interp => exactly("interp(xs: vecN<U>, ys: vecN<V>, x: U) -> V", 3),
    }
}

/// The signature of a built-in as shown in help lines.
pub fn signature(func: Builtin) -> &'static str {
    entry(func).shown
}
