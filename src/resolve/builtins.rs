//! The names of built-in functions and constants. Their signatures (types, shapes, units)
//! live in `check::builtins`; here only the names, so that `resolve` can bind them.

macro_rules! builtins {
    ($( $variant:ident = $name:literal, $doc:literal; )*) => {
        /// A built-in function or constant.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum Builtin { $( #[doc = $doc] $variant, )* }

        impl Builtin {
            /// Every built-in.
            pub const ALL: &'static [Builtin] = &[$(Builtin::$variant,)*];

            /// The name as written in source.
            pub fn name(self) -> &'static str {
                match self { $(Builtin::$variant => $name,)* }
            }

            /// One line of documentation (hover, completion).
            pub fn doc(self) -> &'static str {
                match self { $(Builtin::$variant => $doc,)* }
            }

            /// True for the built-in values (`pi`, `time`), which are not called.
            pub fn is_value(self) -> bool {
                matches!(self, Builtin::Pi | Builtin::Time)
            }

            /// Look a name up.
            pub fn from_name(name: &str) -> Option<Builtin> {
                match name { $($name => Some(Builtin::$variant),)* _ => None }
            }
        }
    };
}

builtins! {
    Pi = "pi", "The constant π (dimensionless).";
    Time = "time", "The simulation time, in s (a signal, not a constant).";
    Sqrt = "sqrt", "Square root; halves the unit's exponents: sqrt(m^2) is m.";
    Cbrt = "cbrt", "Cube root; divides the unit's exponents by three.";
    Exp = "exp", "Exponential of a dimensionless value.";
    Log = "log", "Natural logarithm of a dimensionless value.";
    Log10 = "log10", "Base-10 logarithm of a dimensionless value.";
    Sin = "sin", "Sine of a dimensionless angle (rad = 1, so `sin(30 deg)` works).";
    Cos = "cos", "Cosine of a dimensionless angle.";
    Tan = "tan", "Tangent of a dimensionless angle.";
    Asin = "asin", "Arc sine in rad; argument in [-1, 1].";
    Acos = "acos", "Arc cosine in rad; argument in [-1, 1].";
    Atan = "atan", "Arc tangent in rad.";
    Atan2 = "atan2", "atan2(y, x): angle of (x, y) in rad, in (-π, π]; y and x share a unit.";
    Sinh = "sinh", "Hyperbolic sine of a dimensionless value.";
    Cosh = "cosh", "Hyperbolic cosine of a dimensionless value.";
    Tanh = "tanh", "Hyperbolic tangent of a dimensionless value.";
    Abs = "abs", "Absolute value (element-wise on vectors and matrices).";
    Sign = "sign", "Sign: -1, 0 or 1 (dimensionless).";
    Floor = "floor", "Largest integer not above the value, in the value's unit.";
    Ceil = "ceil", "Smallest integer not below the value, in the value's unit.";
    Round = "round", "Nearest integer, halves away from zero, in the value's unit.";
    Min = "min", "Smallest of two or more scalars of one unit.";
    Max = "max", "Largest of two or more scalars of one unit.";
    Clamp = "clamp", "clamp(x, lo, hi): x limited to [lo, hi], all of one unit.";
    Hypot = "hypot", "hypot(a, b) = sqrt(a² + b²) without overflow; a and b share a unit.";
    Rem = "rem", "rem(a, b): remainder of a / b with the sign of a (truncated division).";
    Modulo = "mod", "mod(a, b): remainder of a / b with the sign of b (floored division).";
    Norm = "norm", "Euclidean norm of a vector, in the vector's unit.";
    Dot = "dot", "Dot product of two vectors of one length.";
    Cross = "cross", "Cross product of two 3-vectors.";
    Normalize = "normalize", "Unit vector along a vector (the zero vector gives zero); dimensionless.";
    Transpose = "transpose", "Transpose of a matrix.";
    Inv = "inv", "Inverse of a square matrix; the unit is inverted.";
    Det = "det", "Determinant of a square matrix; the unit to the power n.";
    Trace = "trace", "Sum of the diagonal of a square matrix.";
    Diag = "diag", "diag(v): the square matrix with v on its diagonal.";
    Eye = "eye", "eye(n): the n×n identity matrix (n a constant integer).";
    Outer = "outer", "outer(a, b): the matrix a bᵀ.";
    Skew = "skew", "skew(v): the cross-product matrix [v×] of a 3-vector.";
    Qmul = "qmul", "qmul(a, b): rotation a followed by rotation b (scalar-last quaternions): dcm(qmul(a, b)) = dcm(b)·dcm(a).";
    Qconj = "qconj", "Conjugate of a quaternion (the inverse rotation for unit quaternions).";
    Qrot = "qrot", "qrot(q, v): v expressed in the rotated frame, dcm(q)·v.";
    Dcm = "dcm", "The direction cosine matrix C_BA of a quaternion q_BA (scalar last).";
    QuatOf = "quat", "quat(C): the unit quaternion (scalar last, q4 ≥ 0) of a direction cosine matrix.";
    QuatLit = "quat_xyzw", "quat_xyzw(x, y, z, w): a quaternion from its four components, scalar last.";
    Interp = "interp", "interp(xs, ys, x): linear interpolation in a table, clamped at both ends.";
}
