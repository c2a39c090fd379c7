//! Exact rational numbers, used for the exponents of dimensions and unit variables.
//!
//! All arithmetic is checked: an operation whose exact result does not fit in an
//! `i64` numerator and a positive `i64` denominator returns `None`. There are no
//! operator trait impls on purpose, so nothing here can overflow-panic.

use std::cmp::Ordering;
use std::fmt;

/// An exact rational number `num/den`, always normalized: `den > 0` and
/// `gcd(|num|, den) == 1` (zero is `0/1`).
///
/// Because the representation is canonical, the derived `Eq` and `Hash` are
/// value equality. `Ord` compares values. `Display` prints `3`, `-1/2`.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rational {
    num: i64,
    den: i64,
}

/// Greatest common divisor of two unsigned values (`gcd(0, 0) == 0`).
fn gcd(mut a: u128, mut b: u128) -> u128 {
    while b != 0 {
        let t = a % b;
        a = b;
        b = t;
    }
    a
}

impl Rational {
    /// The number 0.
    pub const ZERO: Self = Self { num: 0, den: 1 };
    /// The number 1.
    pub const ONE: Self = Self { num: 1, den: 1 };
    /// The number -1.
    pub const MINUS_ONE: Self = Self { num: -1, den: 1 };

    /// `num/den`, normalized. `None` if `den == 0` or if the normalized value
    /// does not fit (e.g. `i64::MIN / -1`, or `1 / i64::MIN`, whose denominator
    /// would be 2^63).
    pub fn new(num: i64, den: i64) -> Option<Self> {
        Self::from_i128(i128::from(num), i128::from(den))
    }

    /// The integer `n` as a rational (`n/1`); never fails.
    pub const fn integer(n: i64) -> Self {
        Self { num: n, den: 1 }
    }

    /// Normalizes a wide fraction; `None` if `den == 0` or it does not fit.
    fn from_i128(num: i128, den: i128) -> Option<Self> {
        if den == 0 {
            return None;
        }
        let negative = (num < 0) != (den < 0);
        let n = num.unsigned_abs();
        let d = den.unsigned_abs();
        // d != 0, so g >= 1.
        let g = gcd(n, d);
        let n = n / g;
        let d = d / g;
        let den = i64::try_from(d).ok()?;
        let n = i128::try_from(n).ok()?;
        let signed = if negative { -n } else { n };
        let num = i64::try_from(signed).ok()?;
        Some(Self { num, den })
    }

    /// True for 0.
    pub fn is_zero(&self) -> bool {
        self.num == 0
    }

    /// True if the denominator is 1.
    pub fn is_integer(&self) -> bool {
        self.den == 1
    }

    /// True if the value is below zero.
    pub fn is_negative(&self) -> bool {
        self.num < 0
    }

    /// True if the value is above zero.
    pub fn is_positive(&self) -> bool {
        self.num > 0
    }

    /// The numerator of the normalized form (carries the sign).
    pub fn numer(&self) -> i64 {
        self.num
    }

    /// The denominator of the normalized form (always `> 0`).
    pub fn denom(&self) -> i64 {
        self.den
    }

    /// The nearest `f64` (up to the rounding of one division).
    pub fn to_f64(&self) -> f64 {
        self.num as f64 / self.den as f64
    }

    /// `self + other`, or `None` if the exact result does not fit.
    pub fn checked_add(&self, other: &Self) -> Option<Self> {
        let (a, b) = (i128::from(self.num), i128::from(self.den));
        let (c, d) = (i128::from(other.num), i128::from(other.den));
        // Each product is below 2^126 in magnitude; only the sum can overflow,
        // and if it does the exact result cannot fit in i64 anyway.
        let num = (a * d).checked_add(c * b)?;
        Self::from_i128(num, b * d)
    }

    /// `self - other`, or `None` if the exact result does not fit.
    pub fn checked_sub(&self, other: &Self) -> Option<Self> {
        let (a, b) = (i128::from(self.num), i128::from(self.den));
        let (c, d) = (i128::from(other.num), i128::from(other.den));
        let num = (a * d).checked_sub(c * b)?;
        Self::from_i128(num, b * d)
    }

    /// `self * other`, or `None` if the exact result does not fit.
    pub fn checked_mul(&self, other: &Self) -> Option<Self> {
        let num = i128::from(self.num) * i128::from(other.num);
        let den = i128::from(self.den) * i128::from(other.den);
        Self::from_i128(num, den)
    }

    /// `self / other`, or `None` if `other` is zero or the exact result does not fit.
    pub fn checked_div(&self, other: &Self) -> Option<Self> {
        let num = i128::from(self.num) * i128::from(other.den);
        let den = i128::from(self.den) * i128::from(other.num);
        Self::from_i128(num, den)
    }

    /// `-self`, or `None` for `i64::MIN` (whose negation does not fit).
    pub fn checked_neg(&self) -> Option<Self> {
        Some(Self {
            num: self.num.checked_neg()?,
            den: self.den,
        })
    }

    /// `1 / self`, or `None` for zero or if it does not fit.
    pub fn checked_recip(&self) -> Option<Self> {
        Self::from_i128(i128::from(self.den), i128::from(self.num))
    }

    /// `|self|`, or `None` for a numerator of `i64::MIN`.
    pub fn checked_abs(&self) -> Option<Self> {
        Some(Self {
            num: self.num.checked_abs()?,
            den: self.den,
        })
    }
}

impl Default for Rational {
    /// Zero.
    fn default() -> Self {
        Self::ZERO
    }
}

impl From<i64> for Rational {
    fn from(n: i64) -> Self {
        Self::integer(n)
    }
}

impl From<i32> for Rational {
    fn from(n: i32) -> Self {
        Self::integer(i64::from(n))
    }
}

impl PartialOrd for Rational {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Rational {
    fn cmp(&self, other: &Self) -> Ordering {
        // Denominators are positive, so cross-multiplying keeps the order;
        // the products fit in i128.
        let lhs = i128::from(self.num) * i128::from(other.den);
        let rhs = i128::from(other.num) * i128::from(self.den);
        lhs.cmp(&rhs)
    }
}

impl fmt::Display for Rational {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.den == 1 {
            write!(f, "{}", self.num)
        } else {
            write!(f, "{}/{}", self.num, self.den)
        }
    }
}

impl fmt::Debug for Rational {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(n: i64, d: i64) -> Rational {
        Rational::new(n, d).expect("valid rational")
    }

    /// Tiny xorshift64* generator so the property tests need no dependency.
    struct XorShift(u64);
    impl XorShift {
        fn next(&mut self) -> u64 {
            let mut x = self.0;
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            self.0 = x;
            x.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn small(&mut self, bound: i64) -> i64 {
            (self.next() % (2 * bound as u64 + 1)) as i64 - bound
        }
        fn extreme(&mut self) -> i64 {
            const POOL: [i64; 12] = [
                i64::MIN,
                i64::MIN + 1,
                i64::MAX,
                i64::MAX - 1,
                0,
                1,
                -1,
                2,
                -2,
                1 << 62,
                -(1 << 62),
                4_611_686_018_427_387_847, // a large prime below 2^62
            ];
            match self.next() % 3 {
                0 => POOL[(self.next() % POOL.len() as u64) as usize],
                1 => self.next() as i64,
                _ => self.small(1000),
            }
        }
    }

    fn assert_normalized(x: Rational) {
        assert!(x.den > 0, "{x:?}");
        assert_eq!(
            gcd(
                u128::from(x.num.unsigned_abs()),
                u128::from(x.den.unsigned_abs())
            ),
            if x.num == 0 {
                u128::from(x.den.unsigned_abs())
            } else {
                1
            }
        );
        if x.num == 0 {
            assert_eq!(x.den, 1);
        }
    }

    #[test]
    fn normalization() {
        assert_eq!(r(2, 4), r(1, 2));
        assert_eq!(r(-2, -4), r(1, 2));
        assert_eq!(r(2, -4), r(-1, 2));
        assert_eq!(r(2, -4).numer(), -1);
        assert_eq!(r(2, -4).denom(), 2);
        assert_eq!(r(0, -5), Rational::ZERO);
        assert_eq!(r(0, -5).denom(), 1);
        assert_eq!(r(6, 3), Rational::integer(2));
        assert!(r(6, 3).is_integer());
        assert_eq!(Rational::new(1, 0), None);
        assert_eq!(Rational::new(0, 0), None);
        assert_eq!(r(i64::MIN, 1).numer(), i64::MIN);
        assert_eq!(r(i64::MIN, 2).numer(), i64::MIN / 2);
        assert_eq!(r(i64::MAX, i64::MAX), Rational::ONE);
        assert_eq!(r(i64::MIN, i64::MIN), Rational::ONE);
        assert_eq!(r(2, i64::MIN), r(-1, 1 << 62));
    }

    #[test]
    fn construction_overflow() {
        // i64::MIN / -1 = 2^63 does not fit.
        assert_eq!(Rational::new(i64::MIN, -1), None);
        // 1 / i64::MIN = -1 / 2^63: the denominator does not fit.
        assert_eq!(Rational::new(1, i64::MIN), None);
        assert_eq!(Rational::new(-1, i64::MIN), None);
    }

    #[test]
    fn arithmetic() {
        assert_eq!(r(1, 2).checked_add(&r(1, 3)), Some(r(5, 6)));
        assert_eq!(r(1, 2).checked_sub(&r(1, 3)), Some(r(1, 6)));
        assert_eq!(r(2, 3).checked_mul(&r(3, 4)), Some(r(1, 2)));
        assert_eq!(r(2, 3).checked_div(&r(4, 3)), Some(r(1, 2)));
        assert_eq!(r(2, 3).checked_div(&Rational::ZERO), None);
        assert_eq!(r(-2, 3).checked_neg(), Some(r(2, 3)));
        assert_eq!(r(-2, 3).checked_recip(), Some(r(-3, 2)));
        assert_eq!(Rational::ZERO.checked_recip(), None);
        assert_eq!(r(-2, 3).checked_abs(), Some(r(2, 3)));
        assert_eq!(r(1, 2).checked_add(&r(1, 2)), Some(Rational::ONE));
        assert_eq!(r(1, 2).checked_sub(&r(1, 2)), Some(Rational::ZERO));
    }

    #[test]
    fn arithmetic_overflow() {
        let max = Rational::integer(i64::MAX);
        let min = Rational::integer(i64::MIN);
        assert_eq!(max.checked_add(&Rational::ONE), None);
        assert_eq!(min.checked_sub(&Rational::ONE), None);
        assert_eq!(max.checked_mul(&Rational::integer(2)), None);
        assert_eq!(min.checked_neg(), None);
        assert_eq!(min.checked_abs(), None);
        assert_eq!(min.checked_div(&Rational::MINUS_ONE), None);
        assert_eq!(min.checked_recip(), None);
        assert_eq!(r(1, i64::MAX).checked_mul(&r(1, 2)), None);
        assert_eq!(
            r(1, i64::MAX).checked_add(&r(1, i64::MAX - 1)),
            None,
            "denominator product does not fit"
        );
        // Large intermediate values that reduce back into range are fine.
        assert_eq!(max.checked_mul(&r(1, i64::MAX)), Some(Rational::ONE));
        assert_eq!(
            r(i64::MAX, 3).checked_add(&r(i64::MAX, 3)),
            None,
            "2*(2^63-1)/3 does not fit"
        );
        assert_eq!(min.checked_add(&max), Some(Rational::MINUS_ONE));
        assert_eq!(min.checked_div(&min), Some(Rational::ONE));
        assert_eq!(max.checked_sub(&max), Some(Rational::ZERO));
    }

    #[test]
    fn ordering() {
        assert!(r(1, 3) < r(1, 2));
        assert!(r(-1, 2) < r(-1, 3));
        assert!(Rational::integer(i64::MIN) < r(i64::MIN + 1, i64::MAX));
        assert!(r(i64::MAX - 1, i64::MAX) < r(i64::MAX, i64::MAX - 1));
        assert_eq!(r(2, 4).cmp(&r(1, 2)), Ordering::Equal);
        let mut v = vec![r(3, 2), r(-1, 2), Rational::ZERO, r(1, 3)];
        v.sort();
        assert_eq!(v, vec![r(-1, 2), Rational::ZERO, r(1, 3), r(3, 2)]);
    }

    #[test]
    fn display_and_float() {
        assert_eq!(Rational::integer(3).to_string(), "3");
        assert_eq!(r(-1, 2).to_string(), "-1/2");
        assert_eq!(r(1, -2).to_string(), "-1/2");
        assert_eq!(Rational::ZERO.to_string(), "0");
        assert_eq!(format!("{:?}", r(3, 4)), "3/4");
        assert_eq!(r(1, 4).to_f64(), 0.25);
        assert_eq!(r(-3, 2).to_f64(), -1.5);
        assert_eq!(Rational::default(), Rational::ZERO);
        assert_eq!(Rational::from(7i32), Rational::integer(7));
        assert_eq!(Rational::from(-7i64), Rational::integer(-7));
        assert!(r(-1, 3).is_negative() && r(1, 3).is_positive() && Rational::ZERO.is_zero());
    }

    /// Exact results on values small enough that i128 cross-multiplication is a
    /// reference implementation.
    #[test]
    fn property_small_values_exact() {
        let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
        for _ in 0..20_000 {
            let (a, b) = (rng.small(1 << 30), rng.small(1 << 30));
            let (c, d) = (rng.small(1 << 30), rng.small(1 << 30));
            let (Some(x), Some(y)) = (Rational::new(a, b), Rational::new(c, d)) else {
                assert!(b == 0 || d == 0);
                continue;
            };
            assert_normalized(x);
            // x == a/b  <=>  x.num * b == a * x.den
            assert_eq!(
                i128::from(x.num) * i128::from(b),
                i128::from(a) * i128::from(x.den)
            );
            let same = |q: Rational, n: i128, m: i128| {
                assert_normalized(q);
                assert_eq!(i128::from(q.num) * m, n * i128::from(q.den));
            };
            let (xn, xd) = (i128::from(x.num), i128::from(x.den));
            let (yn, yd) = (i128::from(y.num), i128::from(y.den));
            // With |a|, |b|, |c|, |d| <= 2^30 every result fits, so none may fail.
            same(x.checked_add(&y).expect("fits"), xn * yd + yn * xd, xd * yd);
            same(x.checked_sub(&y).expect("fits"), xn * yd - yn * xd, xd * yd);
            same(x.checked_mul(&y).expect("fits"), xn * yn, xd * yd);
            match x.checked_div(&y) {
                Some(q) => same(q, xn * yd * yn.signum(), xd * yn.abs()),
                None => assert!(y.is_zero()),
            }
            assert_eq!(
                x.cmp(&y),
                (xn * yd).cmp(&(yn * xd)),
                "order of {x:?} and {y:?}"
            );
        }
    }

    /// Extreme values: never panic, always normalized, and algebraic identities
    /// hold whenever every step succeeds.
    #[test]
    fn property_extreme_values_never_panic() {
        let mut rng = XorShift(0x1234_5678_9abc_def1);
        for _ in 0..50_000 {
            let x = Rational::new(rng.extreme(), rng.extreme());
            let y = Rational::new(rng.extreme(), rng.extreme());
            let (Some(x), Some(y)) = (x, y) else {
                continue;
            };
            assert_normalized(x);
            assert_normalized(y);
            for z in [
                x.checked_add(&y),
                x.checked_sub(&y),
                x.checked_mul(&y),
                x.checked_div(&y),
                x.checked_neg(),
                x.checked_recip(),
                x.checked_abs(),
            ]
            .into_iter()
            .flatten()
            {
                assert_normalized(z);
            }
            if let Some(s) = x.checked_add(&y)
                && let Some(back) = s.checked_sub(&y)
            {
                assert_eq!(back, x);
            }
            if let Some(p) = x.checked_mul(&y)
                && let Some(back) = p.checked_div(&y)
            {
                assert_eq!(back, x);
            }
            if let Some(n) = x.checked_neg() {
                assert_eq!(x.checked_add(&n), Some(Rational::ZERO));
            }
            // Ordering agrees with the float approximation when the floats
            // are clearly apart.
            let (fx, fy) = (x.to_f64(), y.to_f64());
            if (fx - fy).abs() > 1e-9 * (fx.abs() + fy.abs()) {
                assert_eq!(x < y, fx < fy, "{x:?} vs {y:?}");
            }
            let _ = x.to_string();
        }
    }
}
