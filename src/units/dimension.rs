//! Physical dimensions: rational exponents over the seven SI base dimensions.

use std::fmt;

use super::rational::Rational;

/// Number of SI base dimensions.
pub const BASE_COUNT: usize = 7;

/// The SI base unit symbol of each base dimension, in storage order:
/// length, mass, time, current, temperature, amount, luminous intensity.
pub const BASE_SYMBOLS: [&str; BASE_COUNT] = ["m", "kg", "s", "A", "K", "mol", "cd"];

/// The name of each base dimension, in storage order.
pub const BASE_NAMES: [&str; BASE_COUNT] = [
    "length",
    "mass",
    "time",
    "electric current",
    "temperature",
    "amount of substance",
    "luminous intensity",
];

/// Order in which base dimensions are printed: kg, m, A, K, mol, cd, and
/// time last, so that units read as engineers write them: `kg*m/s^2` (N),
/// `kg/(m*s^2)` (Pa), `A*s` (C), `kg*m^2/(A*s^3)` (V). Storage order stays
/// m, kg, s, A, K, mol, cd.
const DISPLAY_ORDER: [usize; BASE_COUNT] = [1, 0, 3, 4, 5, 6, 2];

/// A physical dimension: exponents over the seven SI base dimensions, in the
/// order length (m), mass (kg), time (s), current (A), temperature (K),
/// amount (mol), luminous intensity (cd).
///
/// Exponents are exact rationals, so `m^(1/2)` is a dimension. Angles are
/// dimensionless (SI), so `rad` and `1` are both [`Dimension::NONE`].
///
/// `Display` gives a readable form in base units: `1`, `m/s^2`, `kg*m^2`,
/// `kg/(m*s^2)`, `m^(1/2)`, `1/s`, `A*s`: positive exponents first, joined by
/// `*`, in the order kg, m, A, K, mol, cd, s; then `/` and the negative ones
/// (parenthesized when more than one); fractional exponents as `^(1/2)`. `Debug` is `Dimension(<display>)`.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Dimension([Rational; BASE_COUNT]);

impl Dimension {
    /// The dimensionless dimension (all exponents zero).
    pub const NONE: Self = Self([Rational::ZERO; BASE_COUNT]);
    /// Length, `m`.
    pub const LENGTH: Self = Self::from_ints([1, 0, 0, 0, 0, 0, 0]);
    /// Mass, `kg`.
    pub const MASS: Self = Self::from_ints([0, 1, 0, 0, 0, 0, 0]);
    /// Time, `s`.
    pub const TIME: Self = Self::from_ints([0, 0, 1, 0, 0, 0, 0]);
    /// Electric current, `A`.
    pub const CURRENT: Self = Self::from_ints([0, 0, 0, 1, 0, 0, 0]);
    /// Thermodynamic temperature, `K`.
    pub const TEMPERATURE: Self = Self::from_ints([0, 0, 0, 0, 1, 0, 0]);
    /// Amount of substance, `mol`.
    pub const AMOUNT: Self = Self::from_ints([0, 0, 0, 0, 0, 1, 0]);
    /// Luminous intensity, `cd`.
    pub const LUMINOUS_INTENSITY: Self = Self::from_ints([0, 0, 0, 0, 0, 0, 1]);

    /// A dimension from its seven exponents (storage order, see the type docs).
    pub const fn new(exponents: [Rational; BASE_COUNT]) -> Self {
        Self(exponents)
    }

    /// A dimension from seven integer exponents (storage order).
    pub const fn from_ints(exponents: [i64; BASE_COUNT]) -> Self {
        let mut out = [Rational::ZERO; BASE_COUNT];
        let mut i = 0;
        while i < BASE_COUNT {
            out[i] = Rational::integer(exponents[i]);
            i += 1;
        }
        Self(out)
    }

    /// The base dimension number `index` (0 = length, ..., 6 = luminous
    /// intensity) to the power 1; `None` if `index >= 7`.
    pub fn base(index: usize) -> Option<Self> {
        let mut out = Self::NONE;
        *out.0.get_mut(index)? = Rational::ONE;
        Some(out)
    }

    /// True if every exponent is zero (a pure number, or an angle).
    pub fn is_none(&self) -> bool {
        self.0.iter().all(Rational::is_zero)
    }

    /// The seven exponents, in storage order.
    pub fn exponents(&self) -> &[Rational; BASE_COUNT] {
        &self.0
    }

    /// The product `self * other` (exponents add); `None` on overflow.
    pub fn checked_mul(&self, other: &Self) -> Option<Self> {
        let mut out = Self::NONE;
        for ((o, a), b) in out.0.iter_mut().zip(&self.0).zip(&other.0) {
            *o = a.checked_add(b)?;
        }
        Some(out)
    }

    /// The quotient `self / other` (exponents subtract); `None` on overflow.
    pub fn checked_div(&self, other: &Self) -> Option<Self> {
        let mut out = Self::NONE;
        for ((o, a), b) in out.0.iter_mut().zip(&self.0).zip(&other.0) {
            *o = a.checked_sub(b)?;
        }
        Some(out)
    }

    /// The power `self ^ exponent` (exponents scale); `None` on overflow.
    pub fn checked_pow(&self, exponent: Rational) -> Option<Self> {
        let mut out = Self::NONE;
        for (o, a) in out.0.iter_mut().zip(&self.0) {
            *o = a.checked_mul(&exponent)?;
        }
        Some(out)
    }

    /// The inverse `1 / self`; `None` on overflow.
    pub fn checked_recip(&self) -> Option<Self> {
        Self::NONE.checked_div(self)
    }

    /// The display form followed by the SI derived unit name when there is
    /// one, for messages: `kg*m/s^2 (N)`, `m/s`, `1`.
    pub fn describe(&self) -> String {
        match named_unit_for(self) {
            Some(name) => format!("{self} ({name})"),
            None => self.to_string(),
        }
    }
}

/// Writes `name` with an exponent of magnitude `num/den` (`num > 0`), e.g.
/// `m`, `s^2`, `m^(1/2)`. Takes the magnitude as unsigned so that an exponent
/// of `i64::MIN` prints without overflow.
fn write_power(f: &mut fmt::Formatter<'_>, name: &str, num: u64, den: i64) -> fmt::Result {
    f.write_str(name)?;
    match (num, den) {
        (1, 1) => Ok(()),
        (n, 1) => write!(f, "^{n}"),
        (n, d) => write!(f, "^({n}/{d})"),
    }
}

/// Writes a product of named factors with rational exponents in the readable
/// form used throughout the crate: positive exponents joined by `*`, then `/`
/// and the negative ones (parenthesized when there is more than one), `1` for
/// the empty product. Zero exponents are skipped; the order of `factors` is
/// kept.
pub(crate) fn write_factors(
    f: &mut fmt::Formatter<'_>,
    factors: &[(&str, Rational)],
) -> fmt::Result {
    let positive: Vec<&(&str, Rational)> =
        factors.iter().filter(|(_, e)| e.is_positive()).collect();
    let negative: Vec<&(&str, Rational)> =
        factors.iter().filter(|(_, e)| e.is_negative()).collect();
    if positive.is_empty() {
        f.write_str("1")?;
    }
    for (i, (name, e)) in positive.iter().enumerate() {
        if i > 0 {
            f.write_str("*")?;
        }
        write_power(f, name, e.numer().unsigned_abs(), e.denom())?;
    }
    if negative.is_empty() {
        return Ok(());
    }
    f.write_str("/")?;
    let parens = negative.len() > 1;
    if parens {
        f.write_str("(")?;
    }
    for (i, (name, e)) in negative.iter().enumerate() {
        if i > 0 {
            f.write_str("*")?;
        }
        write_power(f, name, e.numer().unsigned_abs(), e.denom())?;
    }
    if parens {
        f.write_str(")")?;
    }
    Ok(())
}

impl Dimension {
    /// The base factors in display order, for [`write_factors`].
    pub(crate) fn display_factors(&self) -> impl Iterator<Item = (&'static str, Rational)> + '_ {
        DISPLAY_ORDER
            .iter()
            .filter_map(|&i| Some((*BASE_SYMBOLS.get(i)?, *self.0.get(i)?)))
    }
}

impl fmt::Display for Dimension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let factors: Vec<(&str, Rational)> = self.display_factors().collect();
        write_factors(f, &factors)
    }
}

impl fmt::Debug for Dimension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Dimension({self})")
    }
}

/// One canonical SI derived-unit name per dimension.
///
/// Decisions: `1/s` is `Hz` (not `Bq`); `m^2/s^2` gets no name (it is a
/// squared speed far more often than a dose in `Gy`/`Sv`); `cd` (= `lm`, the
/// steradian being dimensionless) and `cd/m^2` (`lx` is `lm/m^2`, but
/// `cd/m^2` is also luminance) get none; base units get none (they already
/// are names); `kg*m^2/s^2` is `J` (torque `N*m` shares it).
const NAMED: [(Dimension, &str); 14] = [
    (Dimension::from_ints([1, 1, -2, 0, 0, 0, 0]), "N"),
    (Dimension::from_ints([-1, 1, -2, 0, 0, 0, 0]), "Pa"),
    (Dimension::from_ints([2, 1, -2, 0, 0, 0, 0]), "J"),
    (Dimension::from_ints([2, 1, -3, 0, 0, 0, 0]), "W"),
    (Dimension::from_ints([0, 0, 1, 1, 0, 0, 0]), "C"),
    (Dimension::from_ints([2, 1, -3, -1, 0, 0, 0]), "V"),
    (Dimension::from_ints([2, 1, -3, -2, 0, 0, 0]), "ohm"),
    (Dimension::from_ints([-2, -1, 3, 2, 0, 0, 0]), "S"),
    (Dimension::from_ints([-2, -1, 4, 2, 0, 0, 0]), "F"),
    (Dimension::from_ints([2, 1, -2, -1, 0, 0, 0]), "Wb"),
    (Dimension::from_ints([0, 1, -2, -1, 0, 0, 0]), "T"),
    (Dimension::from_ints([2, 1, -2, -2, 0, 0, 0]), "H"),
    (Dimension::from_ints([0, 0, -1, 0, 0, 0, 0]), "Hz"),
    (Dimension::from_ints([0, 0, -1, 0, 0, 1, 0]), "kat"),
];

/// The SI derived unit whose dimension is exactly `dim`, if there is one:
/// `N`, `Pa`, `J`, `W`, `C`, `V`, `ohm`, `S`, `F`, `Wb`, `T`, `H`, `Hz`, `kat`.
///
/// `None` for base dimensions, for dimensionless, and for dimensions without
/// a conventional name (e.g. `m/s`, `m^2/s^2`). Meant for messages such as
/// `kg*m/s^2 (N)`; see [`Dimension::describe`].
pub fn named_unit_for(dim: &Dimension) -> Option<&'static str> {
    NAMED.iter().find(|(d, _)| d == dim).map(|&(_, name)| name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(n: i64, d: i64) -> Rational {
        Rational::new(n, d).expect("valid rational")
    }

    fn dim(e: [i64; 7]) -> Dimension {
        Dimension::from_ints(e)
    }

    #[test]
    fn constants_and_base() {
        assert!(Dimension::NONE.is_none());
        assert_eq!(Dimension::default(), Dimension::NONE);
        let bases = [
            Dimension::LENGTH,
            Dimension::MASS,
            Dimension::TIME,
            Dimension::CURRENT,
            Dimension::TEMPERATURE,
            Dimension::AMOUNT,
            Dimension::LUMINOUS_INTENSITY,
        ];
        for (i, b) in bases.iter().enumerate() {
            assert_eq!(Dimension::base(i), Some(*b));
            assert!(!b.is_none());
            assert_eq!(b.to_string(), BASE_SYMBOLS[i]);
            assert_eq!(b.exponents()[i], Rational::ONE);
        }
        assert_eq!(Dimension::base(7), None);
        assert_eq!(Dimension::base(usize::MAX), None);
    }

    #[test]
    fn arithmetic() {
        let v = Dimension::LENGTH
            .checked_div(&Dimension::TIME)
            .expect("no overflow");
        assert_eq!(v, dim([1, 0, -1, 0, 0, 0, 0]));
        let a = v.checked_div(&Dimension::TIME).expect("no overflow");
        let n = a.checked_mul(&Dimension::MASS).expect("no overflow");
        assert_eq!(n, dim([1, 1, -2, 0, 0, 0, 0]));
        assert_eq!(
            Dimension::LENGTH
                .checked_pow(r(1, 2))
                .expect("fits")
                .exponents()[0],
            r(1, 2)
        );
        assert_eq!(
            v.checked_pow(Rational::integer(2)),
            Some(dim([2, 0, -2, 0, 0, 0, 0]))
        );
        assert_eq!(v.checked_pow(Rational::ZERO), Some(Dimension::NONE));
        assert_eq!(v.checked_recip(), Some(dim([-1, 0, 1, 0, 0, 0, 0])));
        assert_eq!(
            v.checked_mul(&v.checked_recip().expect("fits")),
            Some(Dimension::NONE)
        );
    }

    #[test]
    fn arithmetic_overflow() {
        let huge = dim([i64::MAX, 0, 0, 0, 0, 0, 0]);
        assert_eq!(huge.checked_mul(&Dimension::LENGTH), None);
        assert_eq!(huge.checked_pow(Rational::integer(2)), None);
        assert_eq!(dim([i64::MIN, 0, 0, 0, 0, 0, 0]).checked_recip(), None);
        assert_eq!(dim([i64::MIN, 0, 0, 0, 0, 0, 0]).checked_div(&huge), None);
    }

    #[test]
    fn display() {
        let cases: [(Dimension, &str); 16] = [
            (Dimension::NONE, "1"),
            (dim([1, 0, -2, 0, 0, 0, 0]), "m/s^2"),
            (dim([2, 1, 0, 0, 0, 0, 0]), "kg*m^2"),
            (dim([1, 1, -2, 0, 0, 0, 0]), "kg*m/s^2"),
            (dim([-1, 1, -2, 0, 0, 0, 0]), "kg/(m*s^2)"),
            (dim([0, 0, -1, 0, 0, 0, 0]), "1/s"),
            (dim([-3, 1, 0, 0, 0, 0, 0]), "kg/m^3"),
            (dim([0, 0, 1, 1, 0, 0, 0]), "A*s"),
            (dim([2, 1, -2, 0, 0, 0, 0]), "kg*m^2/s^2"),
            (dim([2, 1, -3, -1, 0, 0, 0]), "kg*m^2/(A*s^3)"),
            (dim([-1, 0, -1, 0, 0, 0, 0]), "1/(m*s)"),
            (dim([0, 0, 0, 0, 1, -1, 1]), "K*cd/mol"),
            (dim([1, 0, 0, 0, 0, 0, 0]), "m"),
            (dim([3, 0, 0, 0, 0, 0, 0]), "m^3"),
            (dim([0, 0, -2, 0, 0, 0, 0]), "1/s^2"),
            (dim([-2, -1, 4, 2, 0, 0, 0]), "A^2*s^4/(kg*m^2)"),
        ];
        for (d, text) in cases {
            assert_eq!(d.to_string(), text, "{:?}", d.exponents());
        }
        let mut half = [Rational::ZERO; 7];
        half[0] = r(1, 2);
        assert_eq!(Dimension::new(half).to_string(), "m^(1/2)");
        half[0] = r(-1, 2);
        assert_eq!(Dimension::new(half).to_string(), "1/m^(1/2)");
        half[2] = r(-3, 2);
        half[1] = r(2, 3);
        assert_eq!(
            Dimension::new(half).to_string(),
            "kg^(2/3)/(m^(1/2)*s^(3/2))"
        );
        assert_eq!(
            dim([i64::MIN, 0, 0, 0, 0, 0, 0]).to_string(),
            "1/m^9223372036854775808"
        );
        assert_eq!(format!("{:?}", Dimension::TIME), "Dimension(s)");
    }

    #[test]
    fn named_units() {
        let cases = [
            ([1, 1, -2, 0, 0, 0, 0], Some("N")),
            ([-1, 1, -2, 0, 0, 0, 0], Some("Pa")),
            ([2, 1, -2, 0, 0, 0, 0], Some("J")),
            ([2, 1, -3, 0, 0, 0, 0], Some("W")),
            ([0, 0, 1, 1, 0, 0, 0], Some("C")),
            ([2, 1, -3, -1, 0, 0, 0], Some("V")),
            ([2, 1, -3, -2, 0, 0, 0], Some("ohm")),
            ([0, 0, -1, 0, 0, 0, 0], Some("Hz")),
            ([0, 1, -2, -1, 0, 0, 0], Some("T")),
            ([1, 0, -1, 0, 0, 0, 0], None),
            ([2, 0, -2, 0, 0, 0, 0], None),
            ([1, 0, 0, 0, 0, 0, 0], None),
            ([0, 0, 0, 0, 0, 0, 0], None),
        ];
        for (e, name) in cases {
            assert_eq!(named_unit_for(&dim(e)), name, "{e:?}");
        }
        // Every name is distinct and every dimension is distinct.
        for (i, (d, n)) in NAMED.iter().enumerate() {
            for (d2, n2) in &NAMED[i + 1..] {
                assert_ne!(d, d2);
                assert_ne!(n, n2);
            }
        }
        assert_eq!(dim([1, 1, -2, 0, 0, 0, 0]).describe(), "kg*m/s^2 (N)");
        assert_eq!(dim([1, 0, -1, 0, 0, 0, 0]).describe(), "m/s");
    }
}
