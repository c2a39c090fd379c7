//! The unit catalog: unit names, their dimensions and their scale to SI.
//!
//! A value written `3 ft` is stored as `3 * 0.3048` (in metres): for every
//! unit, `value_SI = value * scale`. There are no offsets: affine temperature
//! scales (`degC`, `degF`) are refused with an explanation, because units here
//! multiply and values are stored in SI.
//!
//! # Names
//!
//! A name is either a catalog entry or one SI prefix followed by an entry
//! that takes prefixes. Exact entries win over prefixed readings. A name that
//! is neither may be a known misspelling or a deliberately unsupported unit
//! (`sec`, `in`, `degC`), which gives an error with an explanation; anything
//! else gives an error with the closest known name, if one is close.
//!
//! # Decisions on ambiguous names
//!
//! | name  | means                               | and not                               |
//! |-------|-------------------------------------|---------------------------------------|
//! | `T`   | tesla                               | tera- (a prefix needs a unit)         |
//! | `t`   | tonne, 1000 kg; takes no prefix     | femto-tonne in `ft`, kilotonne `kt`   |
//! | `h`   | hour                                | hecto- (`hPa` is hectopascal)         |
//! | `min` | minute                              | milli-inch (the inch takes no prefix) |
//! | `mm`  | millimetre                          |                                       |
//! | `ms`  | millisecond                         | metre-second (write `m*s`)            |
//! | `Pa`  | pascal                              | peta-anything                         |
//! | `cd`  | candela                             | centi-day (`day` takes no prefix)     |
//! | `kn`  | knot, 1852/3600 m/s                 | kilo-anything                         |
//! | `kt`  | error suggesting `kn`               | kilotonne                             |
//! | `nmi` | nautical mile, 1852 m               | nano-mile (`mi` takes no prefix)      |
//! | `nm`  | nanometre                           | nautical mile                         |
//! | `NM`  | error suggesting `nmi`              | nanometre                             |
//! | `Nm`  | error suggesting `N*m`              |                                       |
//! | `ft`  | foot                                | femto-tonne                           |
//! | `Gy`  | gray                                | giga-anything                         |
//! | `Sv`  | sievert                             |                                       |
//! | `g`   | gram, 1e-3 kg                       | standard gravity (`9.80665 m/s^2`)    |
//! | `kg`  | kilogram, scale exactly 1           | a prefixable unit: `mkg` is an error suggesting `g` |
//! | `da`  | deca- prefix (`dam`)                | only on units that take prefixes      |
//! | `in`  | error (a keyword) suggesting `inch` |                                       |
//! | `d`   | error suggesting `day`              | deci- (a prefix needs a unit)         |
//! | `l`   | error suggesting `L` (litre)        | (`l` looks like `1`)                  |
//! | `u`   | micro-, like `µ` U+00B5, `μ` U+03BC |                                       |
//! | `Ω`   | ohm, like `Ω` U+2126 and `ohm`      |                                       |
//! | `1`   | the pure number                     |                                       |
//!
//! Prefixes apply to the SI units (base and derived, `rad` and `sr`
//! included, `kg` excluded), to the gram, and to the two non-SI units that are
//! customarily prefixed: the litre (`mL`) and the bar (`mbar`). No other
//! non-SI unit takes a prefix (`kft`, `mdeg`, `kt` are errors).
//!
//! # Sources of the non-SI factors
//!
//! NIST Special Publication 811 (2008), Appendix B, and the definitions it
//! cites. "Exact" means the factor is a definition, not a measurement.
//! Derived factors are computed as a quotient of integers that are exactly
//! representable in `f64`, so the stored `f64` is the correctly rounded value.

use std::f64::consts::PI;
use std::fmt;

use super::dimension::Dimension;
use super::rational::Rational;

/// What the catalog knows about a unit: `value_SI = value * scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnitInfo {
    /// The unit's dimension.
    pub dimension: Dimension,
    /// The factor from this unit to the coherent SI unit of its dimension.
    pub scale: f64,
}

impl UnitInfo {
    /// The pure number `1` (dimensionless, scale 1).
    pub const ONE: Self = Self {
        dimension: Dimension::NONE,
        scale: 1.0,
    };

    /// The coherent SI unit of `dimension` (scale 1).
    pub fn coherent(dimension: Dimension) -> Self {
        Self {
            dimension,
            scale: 1.0,
        }
    }

    /// The product unit (`kg*m`): dimensions multiply, scales multiply.
    /// `None` on exponent overflow or a non-finite or zero scale.
    pub fn checked_mul(&self, other: &Self) -> Option<Self> {
        Self::checked(
            self.dimension.checked_mul(&other.dimension)?,
            self.scale * other.scale,
        )
    }

    /// The quotient unit (`m/s`). `None` on exponent overflow or a non-finite
    /// or zero scale.
    pub fn checked_div(&self, other: &Self) -> Option<Self> {
        Self::checked(
            self.dimension.checked_div(&other.dimension)?,
            self.scale / other.scale,
        )
    }

    /// The power unit (`ft^2`, `Hz^(1/2)`). Integer exponents use repeated
    /// multiplication, others `powf`. `None` on exponent overflow or a
    /// non-finite or zero scale.
    pub fn checked_pow(&self, exponent: Rational) -> Option<Self> {
        let dimension = self.dimension.checked_pow(exponent)?;
        let scale = match i32::try_from(exponent.numer()) {
            Ok(n) if exponent.is_integer() => self.scale.powi(n),
            _ => self.scale.powf(exponent.to_f64()),
        };
        Self::checked(dimension, scale)
    }

    fn checked(dimension: Dimension, scale: f64) -> Option<Self> {
        (scale.is_finite() && scale != 0.0).then_some(Self { dimension, scale })
    }
}

/// The SI prefixes and their powers of ten. `µ` appears three times: U+00B5
/// (micro sign), U+03BC (Greek mu) and ASCII `u`.
pub const SI_PREFIXES: [(&str, i32); 26] = [
    ("Q", 30),
    ("R", 27),
    ("Y", 24),
    ("Z", 21),
    ("E", 18),
    ("P", 15),
    ("T", 12),
    ("G", 9),
    ("M", 6),
    ("k", 3),
    ("h", 2),
    ("da", 1),
    ("d", -1),
    ("c", -2),
    ("m", -3),
    ("\u{b5}", -6),
    ("\u{3bc}", -6),
    ("u", -6),
    ("n", -9),
    ("p", -12),
    ("f", -15),
    ("a", -18),
    ("z", -21),
    ("y", -24),
    ("r", -27),
    ("q", -30),
];

/// Powers of ten from 1e-33 to 1e35, as correctly rounded literals (computing
/// them with `powi` would not be exact for negative powers).
const POW10: [f64; 69] = [
    1e-33, 1e-32, 1e-31, 1e-30, 1e-29, 1e-28, 1e-27, 1e-26, 1e-25, 1e-24, 1e-23, 1e-22, 1e-21,
    1e-20, 1e-19, 1e-18, 1e-17, 1e-16, 1e-15, 1e-14, 1e-13, 1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7,
    1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10,
    1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22, 1e23, 1e24, 1e25, 1e26,
    1e27, 1e28, 1e29, 1e30, 1e31, 1e32, 1e33, 1e34, 1e35,
];

fn pow10(n: i32) -> Option<f64> {
    let index = usize::try_from(n.checked_add(33)?).ok()?;
    POW10.get(index).copied()
}

/// One catalog entry.
struct Entry {
    name: &'static str,
    dimension: Dimension,
    /// Scale = `factor * 10^exp10`; prefixes add to `exp10`.
    factor: f64,
    exp10: i32,
    prefixable: bool,
    description: &'static str,
}

const fn si(name: &'static str, dims: [i64; 7], description: &'static str) -> Entry {
    Entry {
        name,
        dimension: Dimension::from_ints(dims),
        factor: 1.0,
        exp10: 0,
        prefixable: true,
        description,
    }
}

const fn decimal(
    name: &'static str,
    dims: [i64; 7],
    exp10: i32,
    description: &'static str,
) -> Entry {
    Entry {
        name,
        dimension: Dimension::from_ints(dims),
        factor: 1.0,
        exp10,
        prefixable: true,
        description,
    }
}

const fn fixed(
    name: &'static str,
    dims: [i64; 7],
    factor: f64,
    description: &'static str,
) -> Entry {
    Entry {
        name,
        dimension: Dimension::from_ints(dims),
        factor,
        exp10: 0,
        prefixable: false,
        description,
    }
}

// Exponents in storage order: m, kg, s, A, K, mol, cd.
const ONE: [i64; 7] = [0, 0, 0, 0, 0, 0, 0];
const M: [i64; 7] = [1, 0, 0, 0, 0, 0, 0];
const KG: [i64; 7] = [0, 1, 0, 0, 0, 0, 0];
const S: [i64; 7] = [0, 0, 1, 0, 0, 0, 0];
const PER_S: [i64; 7] = [0, 0, -1, 0, 0, 0, 0];
const SPEED: [i64; 7] = [1, 0, -1, 0, 0, 0, 0];
const VOLUME: [i64; 7] = [3, 0, 0, 0, 0, 0, 0];
const FORCE: [i64; 7] = [1, 1, -2, 0, 0, 0, 0];
const PRESSURE: [i64; 7] = [-1, 1, -2, 0, 0, 0, 0];
const ENERGY: [i64; 7] = [2, 1, -2, 0, 0, 0, 0];
const TEMP: [i64; 7] = [0, 0, 0, 0, 1, 0, 0];
const DOSE: [i64; 7] = [2, 0, -2, 0, 0, 0, 0];
const OHM: [i64; 7] = [2, 1, -3, -2, 0, 0, 0];

/// Pound-force: lb * g_n = 0.45359237 kg * 9.80665 m/s^2 = 4.4482216152605 N
/// exactly (NIST SP 811 B.8; g_n from the 3rd CGPM, 1901) = 8896443230521 /
/// 2e12 N.
const LBF: f64 = 4.448_221_615_260_5;

/// The catalog. Order matters only for suggestions (earlier wins ties).
const ENTRIES: &[Entry] = &[
    // SI base units (BIPM SI Brochure, 9th ed.). `kg` is the base unit but
    // takes no prefix; prefixes go on the gram.
    si("m", M, "metre, SI base unit of length"),
    fixed("kg", KG, 1.0, "kilogram, SI base unit of mass"),
    si("s", S, "second, SI base unit of time"),
    si(
        "A",
        [0, 0, 0, 1, 0, 0, 0],
        "ampere, SI base unit of current",
    ),
    si("K", TEMP, "kelvin, SI base unit of temperature"),
    si(
        "mol",
        [0, 0, 0, 0, 0, 1, 0],
        "mole, SI base unit of amount of substance",
    ),
    si(
        "cd",
        [0, 0, 0, 0, 0, 0, 1],
        "candela, SI base unit of luminous intensity",
    ),
    decimal("g", KG, -3, "gram, 1e-3 kg (exact)"),
    // Dimensionless.
    fixed("1", ONE, 1.0, "the pure number 1"),
    si("rad", ONE, "radian, m/m (SI: dimensionless)"),
    si("sr", ONE, "steradian, m^2/m^2 (SI: dimensionless)"),
    // SI derived units with special names (SI Brochure table 4).
    si("N", FORCE, "newton, kg*m/s^2"),
    si("Pa", PRESSURE, "pascal, N/m^2"),
    si("J", ENERGY, "joule, N*m"),
    si("W", [2, 1, -3, 0, 0, 0, 0], "watt, J/s"),
    si("C", [0, 0, 1, 1, 0, 0, 0], "coulomb, A*s"),
    si("V", [2, 1, -3, -1, 0, 0, 0], "volt, W/A"),
    si("ohm", OHM, "ohm, V/A"),
    si("\u{3a9}", OHM, "ohm, V/A (Greek capital omega)"),
    si("\u{2126}", OHM, "ohm, V/A (ohm sign)"),
    si("S", [-2, -1, 3, 2, 0, 0, 0], "siemens, A/V"),
    si("F", [-2, -1, 4, 2, 0, 0, 0], "farad, C/V"),
    si("Wb", [2, 1, -2, -1, 0, 0, 0], "weber, V*s"),
    si("T", [0, 1, -2, -1, 0, 0, 0], "tesla, Wb/m^2"),
    si("H", [2, 1, -2, -2, 0, 0, 0], "henry, Wb/A"),
    si("Hz", PER_S, "hertz, 1/s"),
    si("Bq", PER_S, "becquerel, 1/s"),
    si("lm", [0, 0, 0, 0, 0, 0, 1], "lumen, cd*sr"),
    si("lx", [-2, 0, 0, 0, 0, 0, 1], "lux, lm/m^2"),
    si("Gy", DOSE, "gray, J/kg"),
    si("Sv", DOSE, "sievert, J/kg"),
    si("kat", [0, 0, -1, 0, 0, 1, 0], "katal, mol/s"),
    // Non-SI units accepted for use with the SI that take prefixes.
    decimal("L", VOLUME, -3, "litre, 1e-3 m^3 (exact, 12th CGPM 1964)"),
    decimal("bar", PRESSURE, 5, "bar, 1e5 Pa (exact, NIST SP 811 B.8)"),
    // Mass.
    fixed("t", KG, 1000.0, "tonne (metric ton), 1000 kg (exact)"),
    fixed(
        "lb",
        KG,
        0.453_592_37,
        "pound (avoirdupois), 0.45359237 kg (exact, NIST SP 811 B.8)",
    ),
    fixed("lbm", KG, 0.453_592_37, "pound-mass, same as lb"),
    // slug = lbf*s^2/ft = 8896443230521 / (2e12 * 0.3048) kg.
    fixed(
        "slug",
        KG,
        8_896_443_230_521.0 / 609_600_000_000.0,
        "slug, lbf*s^2/ft = 14.5939029372... kg (from exact definitions)",
    ),
    // Angle (dimensionless). NIST SP 811 B.8: degree = pi/180 rad, etc.
    fixed("deg", ONE, PI / 180.0, "degree of arc, pi/180 rad"),
    fixed("arcmin", ONE, PI / 10_800.0, "minute of arc, pi/10800 rad"),
    fixed(
        "arcsec",
        ONE,
        PI / 648_000.0,
        "second of arc, pi/648000 rad",
    ),
    fixed("rev", ONE, 2.0 * PI, "revolution, 2*pi rad"),
    fixed(
        "rpm",
        PER_S,
        2.0 * PI / 60.0,
        "revolution per minute, 2*pi/60 rad/s",
    ),
    // Time (NIST SP 811 B.8, exact).
    fixed("min", S, 60.0, "minute, 60 s (exact)"),
    fixed("h", S, 3600.0, "hour, 3600 s (exact)"),
    fixed("day", S, 86_400.0, "day, 86400 s (exact)"),
    // Length: international yard and pound agreement, 1959 (NIST SP 811 B.8).
    fixed("ft", M, 0.3048, "foot (international), 0.3048 m (exact)"),
    fixed(
        "inch",
        M,
        0.0254,
        "inch, 0.0254 m (exact); `in` is a keyword",
    ),
    fixed("yd", M, 0.9144, "yard, 0.9144 m (exact)"),
    fixed(
        "mi",
        M,
        1609.344,
        "mile (international statute), 1609.344 m (exact)",
    ),
    fixed("nmi", M, 1852.0, "nautical mile, 1852 m (exact)"),
    // Speed: knot = nmi/h = 1852/3600 m/s (exact).
    fixed(
        "kn",
        SPEED,
        1852.0 / 3600.0,
        "knot, 1 nmi/h = 1852/3600 m/s (exact)",
    ),
    // Force.
    fixed("lbf", FORCE, LBF, "pound-force, 4.4482216152605 N (exact)"),
    fixed("kgf", FORCE, 9.806_65, "kilogram-force, 9.80665 N (exact)"),
    // Pressure. psi = lbf/inch^2 = 8896443230521 / (2e12 * 0.0254^2) Pa.
    fixed(
        "psi",
        PRESSURE,
        8_896_443_230_521.0 / 1_290_320_000.0,
        "pound-force per square inch, 6894.757... Pa (from exact definitions)",
    ),
    fixed(
        "atm",
        PRESSURE,
        101_325.0,
        "standard atmosphere, 101325 Pa (exact)",
    ),
    // Temperature interval: the Rankine degree is 5/9 K (no offset is needed
    // for a scale that starts at absolute zero).
    fixed(
        "degR",
        TEMP,
        5.0 / 9.0,
        "degree Rankine, 5/9 K (absolute scale)",
    ),
];

/// How a hint answers a name.
#[derive(Clone, Copy)]
enum HintKind {
    /// A common spelling of a catalog unit.
    Spelling,
    /// A unit that is deliberately not supported.
    Unsupported,
}

/// Names that are not units here but deserve a precise answer.
struct Hint {
    name: &'static str,
    kind: HintKind,
    suggestion: Option<&'static str>,
    note: &'static str,
}

const fn spelling(name: &'static str, suggestion: &'static str, note: &'static str) -> Hint {
    Hint {
        name,
        kind: HintKind::Spelling,
        suggestion: Some(suggestion),
        note,
    }
}

const fn unsupported(
    name: &'static str,
    suggestion: Option<&'static str>,
    note: &'static str,
) -> Hint {
    Hint {
        name,
        kind: HintKind::Unsupported,
        suggestion,
        note,
    }
}

const AFFINE_C: &str = "affine temperature scales are not supported (units multiply and values \
                        are stored in SI); use `K` and convert the offset explicitly";
const AFFINE_F: &str = "affine temperature scales are not supported (units multiply and values \
                        are stored in SI); use `degR` (Rankine) or `K` and convert the offset \
                        explicitly";
const GRAVITY: &str = "standard gravity is not a unit (`g` is the gram); write `9.80665 m/s^2`";

const HINTS: &[Hint] = &[
    spelling("sec", "s", "the second is `s`"),
    spelling("secs", "s", "the second is `s`"),
    spelling("second", "s", "the second is `s`"),
    spelling("seconds", "s", "the second is `s`"),
    spelling("hr", "h", "the hour is `h`"),
    spelling("hrs", "h", "the hour is `h`"),
    spelling("hour", "h", "the hour is `h`"),
    spelling("hours", "h", "the hour is `h`"),
    spelling("mins", "min", "the minute is `min`"),
    spelling("minute", "min", "the minute is `min`"),
    spelling("minutes", "min", "the minute is `min`"),
    spelling("d", "day", "the day is `day`"),
    spelling("days", "day", "the day is `day`"),
    spelling("in", "inch", "`in` is a keyword; the inch is `inch`"),
    spelling("inches", "inch", "the inch is `inch`"),
    spelling("foot", "ft", "the foot is `ft`"),
    spelling("feet", "ft", "the foot is `ft`"),
    spelling("meter", "m", "the metre is `m`"),
    spelling("meters", "m", "the metre is `m`"),
    spelling("metre", "m", "the metre is `m`"),
    spelling("metres", "m", "the metre is `m`"),
    spelling("micron", "um", "the micrometre is `um` (or `µm`)"),
    spelling("gram", "g", "the gram is `g`"),
    spelling("grams", "g", "the gram is `g`"),
    spelling("tonne", "t", "the tonne is `t`"),
    spelling("lbs", "lb", "the pound is `lb`"),
    spelling(
        "kt",
        "kn",
        "the knot is `kn` (and the tonne takes no prefix)",
    ),
    spelling("kts", "kn", "the knot is `kn`"),
    spelling("knot", "kn", "the knot is `kn`"),
    spelling("knots", "kn", "the knot is `kn`"),
    spelling(
        "NM",
        "nmi",
        "the nautical mile is `nmi` (`nm` is the nanometre)",
    ),
    spelling("Nm", "N*m", "write products with `*`"),
    spelling("kph", "km/h", "write speeds as quotients"),
    spelling("kmh", "km/h", "write speeds as quotients"),
    spelling("mph", "mi/h", "write speeds as quotients"),
    spelling("fps", "ft/s", "write speeds as quotients"),
    spelling("l", "L", "the litre is `L`"),
    spelling("ml", "mL", "the litre is `L`"),
    spelling("degree", "deg", "the degree of arc is `deg`"),
    spelling("degrees", "deg", "the degree of arc is `deg`"),
    spelling("\u{b0}", "deg", "the degree of arc is `deg`"),
    spelling("radian", "rad", "the radian is `rad`"),
    spelling("radians", "rad", "the radian is `rad`"),
    spelling("amp", "A", "the ampere is `A`"),
    spelling("amps", "A", "the ampere is `A`"),
    spelling("ohms", "ohm", "the ohm is `ohm`"),
    spelling("degK", "K", "the kelvin is `K`, without a degree"),
    spelling("\u{b0}K", "K", "the kelvin is `K`, without a degree"),
    spelling("\u{b0}R", "degR", "the Rankine degree is `degR`"),
    spelling("psia", "psi", "pressures are absolute; the unit is `psi`"),
    unsupported("degC", Some("K"), AFFINE_C),
    unsupported("\u{b0}C", Some("K"), AFFINE_C),
    unsupported("\u{2103}", Some("K"), AFFINE_C),
    unsupported("celsius", Some("K"), AFFINE_C),
    unsupported("Celsius", Some("K"), AFFINE_C),
    unsupported("degF", Some("degR"), AFFINE_F),
    unsupported("\u{b0}F", Some("degR"), AFFINE_F),
    unsupported("\u{2109}", Some("degR"), AFFINE_F),
    unsupported("fahrenheit", Some("degR"), AFFINE_F),
    unsupported("Fahrenheit", Some("degR"), AFFINE_F),
    unsupported("g0", None, GRAVITY),
    unsupported("gn", None, GRAVITY),
    unsupported("gee", None, GRAVITY),
    unsupported(
        "psig",
        Some("psi"),
        "gauge pressure needs an offset; use absolute `psi`",
    ),
    unsupported(
        "ton",
        Some("t"),
        "`ton` is ambiguous (short, long, metric); use `t` (1000 kg) or `lb`",
    ),
];

/// Why [`lookup`] refused a name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnitLookupReason {
    /// The name was empty.
    Empty,
    /// No unit has this name.
    Unknown,
    /// The name is an SI prefix on a unit that takes none (`kft`, `mdeg`,
    /// `mkg`: prefixes go on `g`).
    PrefixNotAllowed {
        /// The prefix as written, e.g. `k`.
        prefix: &'static str,
        /// The catalog unit it was put on, e.g. `ft`.
        unit: &'static str,
    },
    /// A common spelling that the catalog writes differently (`sec`, `hr`,
    /// `in`, `kt`); the error's suggestion holds the catalog spelling.
    OtherSpelling {
        /// A short explanation, e.g. "`in` is a keyword; the inch is `inch`".
        note: &'static str,
    },
    /// A unit that is deliberately not supported (`degC`, `degF`, `g0`).
    Unsupported {
        /// Why, and what to write instead.
        note: &'static str,
    },
}

/// A unit name [`lookup`] could not resolve.
///
/// `Display` gives a complete one-line message, e.g. ``unknown unit `sec`:
/// the second is `s`; did you mean `s`?``.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnitLookupError {
    /// The name as given.
    pub name: String,
    /// Why it was refused.
    pub reason: UnitLookupReason,
    /// The closest known name (or expression, e.g. `N*m`) to offer as
    /// "did you mean ...?", if there is a good one.
    pub suggestion: Option<String>,
}

impl fmt::Display for UnitLookupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = &self.name;
        match self.reason {
            UnitLookupReason::Empty => f.write_str("empty unit name")?,
            UnitLookupReason::Unknown => write!(f, "unknown unit `{name}`")?,
            UnitLookupReason::PrefixNotAllowed { prefix, unit } => {
                if unit == "kg" {
                    write!(
                        f,
                        "unknown unit `{name}`: `kg` takes no prefix `{prefix}`; prefixes go on the gram `g`"
                    )?;
                } else {
                    write!(f, "unknown unit `{name}`: `{unit}` takes no SI prefix")?;
                }
            }
            UnitLookupReason::OtherSpelling { note } => {
                write!(f, "unknown unit `{name}`: {note}")?;
            }
            UnitLookupReason::Unsupported { note } => {
                write!(f, "unsupported unit `{name}`: {note}")?;
            }
        }
        if let Some(s) = &self.suggestion {
            write!(f, "; did you mean `{s}`?")?;
        }
        Ok(())
    }
}

impl std::error::Error for UnitLookupError {}

/// A catalog entry as listed by [`catalog`] (for hover text and completion).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CatalogEntry {
    /// The name as written in source, e.g. `ft`.
    pub name: &'static str,
    /// What it is and where its factor comes from.
    pub description: &'static str,
    /// Dimension and scale.
    pub info: UnitInfo,
    /// Whether SI prefixes may be put in front of it.
    pub takes_prefixes: bool,
}

impl Entry {
    fn scale_with(&self, prefix_exp10: i32) -> Option<f64> {
        Some(self.factor * pow10(self.exp10.checked_add(prefix_exp10)?)?)
    }

    fn info_with(&self, prefix_exp10: i32) -> Option<UnitInfo> {
        Some(UnitInfo {
            dimension: self.dimension,
            scale: self.scale_with(prefix_exp10)?,
        })
    }
}

/// Every unprefixed catalog entry, in catalog order.
pub fn catalog() -> impl Iterator<Item = CatalogEntry> {
    ENTRIES.iter().filter_map(|e| {
        Some(CatalogEntry {
            name: e.name,
            description: e.description,
            info: e.info_with(0)?,
            takes_prefixes: e.prefixable,
        })
    })
}

fn find_entry(name: &str) -> Option<&'static Entry> {
    ENTRIES.iter().find(|e| e.name == name)
}

/// Looks a unit name up: a catalog entry (`ft`, `N`, `kg`) or an SI prefix on
/// an entry that takes prefixes (`km`, `µs`, `us`, `MPa`, `mrad`, `mbar`).
///
/// Products and powers (`m/s^2`) are not names: combine the parts with
/// [`UnitInfo::checked_mul`] and friends.
///
/// # Errors
///
/// A [`UnitLookupError`] saying why (see [`UnitLookupReason`]) and, when
/// there is a good candidate, which name was probably meant.
pub fn lookup(name: &str) -> Result<UnitInfo, UnitLookupError> {
    let error = |reason, suggestion: Option<String>| UnitLookupError {
        name: name.to_string(),
        reason,
        suggestion,
    };
    if name.is_empty() {
        return Err(error(UnitLookupReason::Empty, None));
    }
    if let Some(info) = find_unit(name) {
        return Ok(info);
    }
    if let Some(hint) = HINTS.iter().find(|h| h.name == name) {
        let reason = match hint.kind {
            HintKind::Spelling => UnitLookupReason::OtherSpelling { note: hint.note },
            HintKind::Unsupported => UnitLookupReason::Unsupported { note: hint.note },
        };
        return Err(error(reason, hint.suggestion.map(str::to_string)));
    }
    let refused = SI_PREFIXES.iter().find_map(|&(prefix, exp10)| {
        let entry = find_entry(name.strip_prefix(prefix)?)?;
        (!entry.prefixable).then_some((prefix, exp10, entry))
    });
    if let Some((prefix, exp10, entry)) = refused {
        // `mkg` means `g`, `kkg` means `Mg`: offer the gram with the combined prefix.
        let suggestion = if entry.name == "kg" {
            gram_with_exp10(exp10.saturating_add(3))
        } else {
            None
        };
        return Err(error(
            UnitLookupReason::PrefixNotAllowed {
                prefix,
                unit: entry.name,
            },
            suggestion,
        ));
    }
    Err(error(UnitLookupReason::Unknown, closest_name(name)))
}

/// A catalog entry, or an SI prefix on an entry that takes prefixes.
fn find_unit(name: &str) -> Option<UnitInfo> {
    if let Some(entry) = find_entry(name) {
        return entry.info_with(0);
    }
    SI_PREFIXES.iter().find_map(|&(prefix, exp10)| {
        let entry = find_entry(name.strip_prefix(prefix)?)?;
        if entry.prefixable {
            entry.info_with(exp10)
        } else {
            None
        }
    })
}

/// For a prefix on a misspelt unit (`msec`, `kmeter`), the prefix on the
/// catalog spelling (`ms`, `km`), if that is a valid unit.
fn prefixed_spelling(name: &str) -> Option<String> {
    SI_PREFIXES.iter().find_map(|&(prefix, _)| {
        let rest = name.strip_prefix(prefix)?;
        let hint = HINTS.iter().find(|h| h.name == rest)?;
        let candidate = format!("{prefix}{}", hint.suggestion?);
        find_unit(&candidate).map(|_| candidate)
    })
}

/// The gram with the prefix for `10^exp10` (`g` for 0), if that prefix exists.
fn gram_with_exp10(exp10: i32) -> Option<String> {
    if exp10 == 0 {
        return Some("g".to_string());
    }
    if exp10 == 3 {
        return Some("kg".to_string());
    }
    SI_PREFIXES
        .iter()
        .find(|&&(_, e)| e == exp10)
        .map(|&(p, _)| format!("{p}g"))
}

/// Levenshtein distance over `char`s.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = i;
        let mut current = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let above = row.get(j + 1).copied().unwrap_or(usize::MAX);
            let substitute = diagonal + usize::from(ca != cb);
            let next = substitute.min(above.saturating_add(1)).min(current + 1);
            diagonal = above;
            if let Some(slot) = row.get_mut(j) {
                *slot = current;
            }
            current = next;
        }
        if let Some(last) = row.last_mut() {
            *last = current;
        }
    }
    row.last().copied().unwrap_or(0)
}

/// The known name closest to `name`, if it is close enough to be a useful
/// "did you mean". A prefix on a known misspelling (`msec`) gives the prefix
/// on the catalog spelling (`ms`). Otherwise a case-insensitive match wins; otherwise the smallest edit
/// distance within a budget that grows with the length of `name` (none for
/// one- or two-letter names, which are too close to everything), unprefixed
/// names before prefixed ones, then catalog order.
fn closest_name(name: &str) -> Option<String> {
    if let Some(candidate) = prefixed_spelling(name) {
        return Some(candidate);
    }
    let len = name.chars().count();
    let budget = match len {
        0..=2 => 0,
        3..=4 => 1,
        5..=7 => 2,
        _ => 3,
    };
    let lower = name.to_lowercase();
    let mut best: Option<((usize, usize, usize), String)> = None;
    let mut consider = |candidate: String, prefixed: usize, order: usize| {
        let key = if candidate.to_lowercase() == lower {
            (0, prefixed, order)
        } else {
            let d = edit_distance(name, &candidate);
            if d > budget || d >= len {
                return;
            }
            (1 + d, prefixed, order)
        };
        if best.as_ref().is_none_or(|(k, _)| key < *k) {
            best = Some((key, candidate));
        }
    };
    for (i, entry) in ENTRIES.iter().enumerate() {
        consider(entry.name.to_string(), 0, i);
    }
    let ascii_prefixes = SI_PREFIXES.iter().filter(|(p, _)| p.is_ascii());
    for (j, (prefix, _)) in ascii_prefixes.enumerate() {
        for (i, entry) in ENTRIES.iter().enumerate().filter(|(_, e)| e.prefixable) {
            consider(
                format!("{prefix}{}", entry.name),
                1,
                i * SI_PREFIXES.len() + j,
            );
        }
    }
    best.map(|(_, candidate)| candidate)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(name: &str) -> UnitInfo {
        match lookup(name) {
            Ok(i) => i,
            Err(e) => panic!("lookup({name:?}) failed: {e}"),
        }
    }

    fn err(name: &str) -> UnitLookupError {
        match lookup(name) {
            Ok(i) => panic!("lookup({name:?}) unexpectedly gave {i:?}"),
            Err(e) => e,
        }
    }

    fn assert_close(actual: f64, expected: f64, what: &str) {
        let rel = ((actual - expected) / expected).abs();
        assert!(
            rel <= 1e-15,
            "{what}: {actual:e} vs {expected:e} (relative error {rel:e})"
        );
    }

    fn d(e: [i64; 7]) -> Dimension {
        Dimension::from_ints(e)
    }

    /// Expected scale and dimension of every catalog entry, from the exact
    /// definitions (computed independently of the table above where possible).
    fn expected(name: &str) -> Option<(f64, Dimension)> {
        let lbf = 0.453_592_37 * 9.806_65;
        Some(match name {
            "m" => (1.0, Dimension::LENGTH),
            "kg" => (1.0, Dimension::MASS),
            "s" => (1.0, Dimension::TIME),
            "A" => (1.0, Dimension::CURRENT),
            "K" => (1.0, Dimension::TEMPERATURE),
            "mol" => (1.0, Dimension::AMOUNT),
            "cd" => (1.0, Dimension::LUMINOUS_INTENSITY),
            "g" => (0.001, Dimension::MASS),
            "1" | "rad" | "sr" => (1.0, Dimension::NONE),
            "N" => (1.0, d(FORCE)),
            "Pa" => (1.0, d(PRESSURE)),
            "J" => (1.0, d(ENERGY)),
            "W" => (1.0, d([2, 1, -3, 0, 0, 0, 0])),
            "C" => (1.0, d([0, 0, 1, 1, 0, 0, 0])),
            "V" => (1.0, d([2, 1, -3, -1, 0, 0, 0])),
            "ohm" | "\u{3a9}" | "\u{2126}" => (1.0, d(OHM)),
            "S" => (1.0, d([-2, -1, 3, 2, 0, 0, 0])),
            "F" => (1.0, d([-2, -1, 4, 2, 0, 0, 0])),
            "Wb" => (1.0, d([2, 1, -2, -1, 0, 0, 0])),
            "T" => (1.0, d([0, 1, -2, -1, 0, 0, 0])),
            "H" => (1.0, d([2, 1, -2, -2, 0, 0, 0])),
            "Hz" | "Bq" => (1.0, d(PER_S)),
            "lm" => (1.0, Dimension::LUMINOUS_INTENSITY),
            "lx" => (1.0, d([-2, 0, 0, 0, 0, 0, 1])),
            "Gy" | "Sv" => (1.0, d(DOSE)),
            "kat" => (1.0, d([0, 0, -1, 0, 0, 1, 0])),
            "L" => (0.001, d(VOLUME)),
            "bar" => (100_000.0, d(PRESSURE)),
            "t" => (1000.0, Dimension::MASS),
            "lb" | "lbm" => (0.453_592_37, Dimension::MASS),
            "slug" => (14.593_902_937_206_364, Dimension::MASS),
            "deg" => (std::f64::consts::PI / 180.0, Dimension::NONE),
            "arcmin" => (std::f64::consts::PI / 180.0 / 60.0, Dimension::NONE),
            "arcsec" => (std::f64::consts::PI / 180.0 / 3600.0, Dimension::NONE),
            "rev" => (std::f64::consts::TAU, Dimension::NONE),
            "rpm" => (std::f64::consts::TAU / 60.0, d(PER_S)),
            "min" => (60.0, Dimension::TIME),
            "h" => (3600.0, Dimension::TIME),
            "day" => (86_400.0, Dimension::TIME),
            "ft" => (0.3048, Dimension::LENGTH),
            "inch" => (0.0254, Dimension::LENGTH),
            "yd" => (3.0 * 0.3048, Dimension::LENGTH),
            "mi" => (5280.0 * 0.3048, Dimension::LENGTH),
            "nmi" => (1852.0, Dimension::LENGTH),
            "kn" => (0.514_444_444_444_444_4, d(SPEED)),
            "lbf" => (lbf, d(FORCE)),
            "kgf" => (9.806_65, d(FORCE)),
            "psi" => (6_894.757_293_168_361, d(PRESSURE)),
            "atm" => (101_325.0, d(PRESSURE)),
            "degR" => (5.0 / 9.0, Dimension::TEMPERATURE),
            _ => return None,
        })
    }

    #[test]
    fn every_entry_has_the_expected_scale() {
        let mut count = 0;
        for entry in catalog() {
            let Some((scale, dim)) = expected(entry.name) else {
                panic!("no expectation for catalog entry `{}`", entry.name);
            };
            assert_close(entry.info.scale, scale, entry.name);
            assert_eq!(entry.info.dimension, dim, "{}", entry.name);
            assert_eq!(info(entry.name), entry.info, "{}", entry.name);
            assert!(!entry.description.is_empty());
            count += 1;
        }
        assert_eq!(count, ENTRIES.len());
    }

    #[test]
    fn named_scales() {
        assert_eq!(info("ft").scale, 0.3048);
        assert_eq!(info("lbf").scale, 4.448_221_615_260_5);
        assert_close(info("lbf").scale, 0.453_592_37 * 9.806_65, "lbf");
        assert_close(info("slug").scale, 14.593_902_937_206_364, "slug");
        assert_close(
            info("slug").scale,
            info("lbf").scale / info("ft").scale,
            "slug = lbf*s^2/ft",
        );
        assert_close(
            info("psi").scale,
            info("lbf").scale / (info("inch").scale * info("inch").scale),
            "psi = lbf/inch^2",
        );
        assert_eq!(info("nmi").scale, 1852.0);
        assert_close(info("kn").scale, 1852.0 / 3600.0, "kn");
        assert_close(
            info("kn").scale,
            info("nmi").scale / info("h").scale,
            "kn = nmi/h",
        );
        assert_close(info("deg").scale, std::f64::consts::PI / 180.0, "deg");
        assert_close(
            info("rpm").scale,
            info("rev").scale / info("min").scale,
            "rpm",
        );
        assert_eq!(info("mi").scale, 1609.344);
        assert_eq!(info("kg").scale, 1.0);
        assert_eq!(info("atm").scale, 101_325.0);
    }

    #[test]
    fn prefixes() {
        assert_eq!(info("km").scale, 1e3);
        assert_eq!(info("km").dimension, Dimension::LENGTH);
        assert_eq!(info("mm").scale, 1e-3);
        assert_eq!(info("dam").scale, 10.0);
        for micro_s in ["\u{b5}s", "\u{3bc}s", "us"] {
            assert_eq!(info(micro_s).scale, 1e-6, "{micro_s}");
            assert_eq!(info(micro_s).dimension, Dimension::TIME);
        }
        assert_eq!(info("ms").scale, 1e-3);
        assert_eq!(info("ns").scale, 1e-9);
        assert_eq!(info("kN").scale, 1e3);
        assert_eq!(info("MPa").scale, 1e6);
        assert_eq!(info("kPa").scale, 1e3);
        assert_eq!(info("hPa").scale, 1e2);
        assert_eq!(info("GHz").scale, 1e9);
        assert_eq!(info("mrad").scale, 1e-3);
        assert_eq!(info("mrad").dimension, Dimension::NONE);
        assert_eq!(info("\u{b5}rad").scale, 1e-6);
        assert_eq!(info("urad").scale, 1e-6);
        assert_eq!(info("mg").scale, 1e-6);
        assert_eq!(info("ug").scale, 1e-9);
        assert_eq!(info("Mg").scale, 1e3);
        assert_eq!(info("g").scale, 1e-3);
        assert_eq!(info("mbar").scale, 100.0);
        assert_eq!(info("mL").scale, 1e-6);
        assert_eq!(info("kohm").scale, 1e3);
        assert_eq!(info("k\u{3a9}").scale, 1e3);
        assert_eq!(info("mT").dimension, info("T").dimension);
        assert_eq!(info("mT").scale, 1e-3);
        assert_eq!(info("Qm").scale, 1e30);
        assert_eq!(info("qg").scale, 1e-33);
        assert_eq!(info("Qbar").scale, 1e35);
        assert_eq!(info("mmol").scale, 1e-3);
        assert_eq!(info("mcd").scale, 1e-3);
        assert_eq!(info("kK").scale, 1e3);
    }

    #[test]
    fn every_prefix_on_every_prefixable_unit() {
        for entry in ENTRIES.iter().filter(|e| e.prefixable) {
            for &(prefix, exp10) in &SI_PREFIXES {
                let name = format!("{prefix}{}", entry.name);
                let got = info(&name);
                assert_eq!(got.dimension, entry.dimension, "{name}");
                let expected: f64 = format!("1e{}", exp10 + entry.exp10)
                    .parse()
                    .expect("float literal");
                assert_eq!(got.scale, expected * entry.factor, "{name}");
            }
        }
    }

    #[test]
    fn ambiguous_names_resolve_as_documented() {
        assert_eq!(
            info("T").dimension,
            d([0, 1, -2, -1, 0, 0, 0]),
            "T is tesla"
        );
        assert_eq!(info("t").scale, 1000.0, "t is the tonne");
        assert_eq!(info("t").dimension, Dimension::MASS);
        assert_eq!(info("h").scale, 3600.0, "h is the hour");
        assert_eq!(info("Pa").scale, 1.0, "Pa is the pascal");
        assert_eq!(info("Pa").dimension, d(PRESSURE));
        assert_eq!(info("min").scale, 60.0, "min is the minute");
        assert_eq!(info("mm").dimension, Dimension::LENGTH);
        assert_eq!(info("ms").dimension, Dimension::TIME);
        assert_eq!(info("cd").dimension, Dimension::LUMINOUS_INTENSITY);
        assert_eq!(info("cd").scale, 1.0);
        assert_eq!(info("kn").dimension, d(SPEED), "kn is the knot");
        assert_eq!(info("nmi").scale, 1852.0, "nmi is the nautical mile");
        assert_eq!(info("nm").scale, 1e-9, "nm is the nanometre");
        assert_eq!(info("ft").scale, 0.3048, "ft is the foot");
        assert_eq!(info("Gy").dimension, d(DOSE));
        assert_eq!(info("Sv").dimension, d(DOSE));
        assert_eq!(info("g").dimension, Dimension::MASS, "g is the gram");
        assert_eq!(info("rad").dimension, Dimension::NONE);
        assert_eq!(info("deg").dimension, Dimension::NONE);
        assert_eq!(info("1"), UnitInfo::ONE);

        let e = err("in");
        assert_eq!(e.suggestion.as_deref(), Some("inch"));
        assert!(matches!(e.reason, UnitLookupReason::OtherSpelling { .. }));
        assert!(e.to_string().contains("keyword"), "{e}");
        assert_eq!(err("kt").suggestion.as_deref(), Some("kn"));
        assert_eq!(err("NM").suggestion.as_deref(), Some("nmi"));
        assert_eq!(err("Nm").suggestion.as_deref(), Some("N*m"));
        assert_eq!(err("d").suggestion.as_deref(), Some("day"));
        assert_eq!(err("l").suggestion.as_deref(), Some("L"));
    }

    #[test]
    fn prefixes_only_where_allowed() {
        for (name, unit) in [
            ("kft", "ft"),
            ("mdeg", "deg"),
            ("kmin", "min"),
            ("Mt", "t"),
            ("dh", "h"),
            ("kinch", "inch"),
            ("mkg", "kg"),
            ("k1", "1"),
            ("dalbf", "lbf"),
        ] {
            let e = err(name);
            match e.reason {
                UnitLookupReason::PrefixNotAllowed { unit: u, .. } => assert_eq!(u, unit, "{name}"),
                other => panic!("{name}: {other:?}"),
            }
        }
        assert_eq!(err("mkg").suggestion.as_deref(), Some("g"));
        assert_eq!(err("kkg").suggestion.as_deref(), Some("Mg"));
        assert_eq!(err("ukg").suggestion.as_deref(), Some("mg"));
        assert_eq!(err("ckg").suggestion.as_deref(), Some("dag"));
        assert_eq!(err("Qkg").suggestion, None, "no prefix for 10^33");
        assert!(err("mkg").to_string().contains("gram"));
        assert!(err("kft").to_string().contains("`ft` takes no SI prefix"));
        // Two prefixes are never allowed.
        assert!(lookup("kkm").is_err());
        assert!(lookup("mus").is_err());
    }

    /// No catalog entry or hint hides a valid prefixed unit, and no hint
    /// hides a catalog entry: the decisions table is the only shadowing.
    #[test]
    fn no_accidental_shadowing() {
        for entry in ENTRIES.iter().filter(|e| e.prefixable) {
            for &(prefix, _) in &SI_PREFIXES {
                let name = format!("{prefix}{}", entry.name);
                if let Some(shadow) = find_entry(&name) {
                    // The one deliberate case: `kg` is `k` + `g` with the same value.
                    assert_eq!(name, "kg", "entry `{name}` shadows a prefixed unit");
                    assert_eq!(shadow.info_with(0), entry.info_with(3));
                }
                assert!(
                    HINTS.iter().all(|h| h.name != name),
                    "hint `{name}` shadows a prefixed unit"
                );
            }
        }
        for (i, hint) in HINTS.iter().enumerate() {
            assert!(
                find_entry(hint.name).is_none(),
                "hint `{}` shadows an entry",
                hint.name
            );
            assert!(
                HINTS[i + 1..].iter().all(|h| h.name != hint.name),
                "duplicate hint `{}`",
                hint.name
            );
            // A suggestion that is a plain name must itself resolve.
            if let Some(s) = hint.suggestion
                && !s.contains(['*', '/'])
            {
                assert!(
                    lookup(s).is_ok(),
                    "hint `{}` suggests unknown `{s}`",
                    hint.name
                );
            }
        }
        for (i, entry) in ENTRIES.iter().enumerate() {
            assert!(
                ENTRIES[i + 1..].iter().all(|e| e.name != entry.name),
                "duplicate entry `{}`",
                entry.name
            );
        }
    }

    #[test]
    fn unsupported_units_explain() {
        for name in ["degC", "\u{b0}C", "degF", "\u{b0}F", "celsius"] {
            let e = err(name);
            assert!(
                matches!(e.reason, UnitLookupReason::Unsupported { .. }),
                "{name}"
            );
            assert!(e.to_string().contains("affine"), "{e}");
        }
        assert_eq!(err("degC").suggestion.as_deref(), Some("K"));
        assert_eq!(err("degF").suggestion.as_deref(), Some("degR"));
        let e = err("g0");
        assert!(e.to_string().contains("9.80665"), "{e}");
        assert_eq!(e.suggestion, None);
    }

    #[test]
    fn suggestions() {
        assert_eq!(err("sec").suggestion.as_deref(), Some("s"));
        assert_eq!(err("msec").suggestion.as_deref(), Some("ms"));
        assert_eq!(err("KG").suggestion.as_deref(), Some("kg"));
        assert_eq!(err("hz").suggestion.as_deref(), Some("Hz"));
        assert_eq!(err("KM").suggestion.as_deref(), Some("km"));
        assert_eq!(err("Ohm").suggestion.as_deref(), Some("ohm"));
        assert_eq!(err("slugs").suggestion.as_deref(), Some("slug"));
        assert_eq!(err("arcsecs").suggestion.as_deref(), Some("arcsec"));
        assert_eq!(err("lbff").suggestion.as_deref(), Some("lbf"));
        assert_eq!(err("nmii").suggestion.as_deref(), Some("nmi"));
        assert_eq!(err("x").suggestion, None);
        assert_eq!(err("xy").suggestion, None);
        assert_eq!(err("zzzzzzzzzz").suggestion, None);
        let e = err("sec");
        assert_eq!(
            e.to_string(),
            "unknown unit `sec`: the second is `s`; did you mean `s`?"
        );
        let e = err("msec");
        assert_eq!(e.reason, UnitLookupReason::Unknown);
        assert_eq!(e.to_string(), "unknown unit `msec`; did you mean `ms`?");
        assert_eq!(err("").reason, UnitLookupReason::Empty);
        assert_eq!(err("").to_string(), "empty unit name");
    }

    #[test]
    fn edit_distances() {
        assert_eq!(edit_distance("", ""), 0);
        assert_eq!(edit_distance("abc", ""), 3);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("msec", "ms"), 2);
        assert_eq!(edit_distance("\u{b5}s", "us"), 1);
        assert_eq!(edit_distance("flaw", "lawn"), 2);
    }

    #[test]
    fn weird_inputs_never_panic() {
        for name in [
            "\u{b5}",
            "\u{3bc}",
            "da",
            "u",
            "m\u{b5}",
            "\u{0}",
            "m m",
            "m/s",
            "m^2",
            "kmkmkmkmkmkmkmkmkmkmkmkmkmkmkmkmkmkmkmkm",
            "\u{1F600}",
            "\u{b5}\u{b5}s",
            "daa",
        ] {
            let _ = lookup(name).map_err(|e| e.to_string());
        }
    }

    #[test]
    fn unit_info_algebra() {
        let ft2 = info("ft").checked_pow(Rational::integer(2)).expect("fits");
        assert_eq!(ft2.dimension, d([2, 0, 0, 0, 0, 0, 0]));
        assert_close(ft2.scale, 0.3048 * 0.3048, "ft^2");
        let speed = info("km").checked_div(&info("h")).expect("fits");
        assert_eq!(speed.dimension, d(SPEED));
        assert_close(speed.scale, 1000.0 / 3600.0, "km/h");
        let torque = info("lbf").checked_mul(&info("ft")).expect("fits");
        assert_eq!(torque.dimension, d(ENERGY));
        let half = Rational::new(1, 2).expect("valid");
        let root = info("Hz").checked_pow(half).expect("fits");
        assert_eq!(root.dimension.to_string(), "1/s^(1/2)");
        assert_eq!(UnitInfo::coherent(Dimension::TIME), info("s"));
        // Scale overflow is refused, not turned into infinity.
        assert_eq!(info("Qm").checked_pow(Rational::integer(20)), None);
        assert_eq!(info("qm").checked_pow(Rational::integer(20)), None);
        assert_eq!(
            info("m")
                .checked_pow(Rational::integer(i64::MAX))
                .map(|u| u.scale),
            Some(1.0)
        );
        assert_eq!(
            info("m")
                .checked_pow(Rational::integer(i64::MAX))
                .and_then(|u| u.checked_mul(&info("m"))),
            None,
            "exponent overflow"
        );
    }
}
