//! Astrodynamics for the spacecraft blocks: epochs and time scales, Earth orientation
//! (ICRF ↔ ITRF, IAU 2006/2000A with IERS EOP), the IAU WGCCRE 2006 rotation of the other
//! bodies, central-body constants, orbital elements ↔ state vectors, ICGEM gravity-field
//! files, the gravity-gradient torque and the checks of an inertia tensor.
//!
//! A library, not a stage (like `crate::units`). What comes in: numbers in SI (radians,
//! seconds, metres), calendar dates as `[Y, M, D, h, m, s]` arrays, and the *text* of the
//! data files (IERS `finals2000A`, ICGEM `.gfc`), which the caller reads through the
//! project's loader. What goes out: values — matrices, quaternions (blk's scalar-last,
//! inertial → fixed/body convention, docs/design.md §7), states, coefficient tables — or an
//! [`AstroError`] that says what is wrong and where (line numbers for files). What it must
//! not do: no IO, no syntax tree, spans or diagnostics (callers turn errors into
//! diagnostics), and no panics on any input: dates, elements and file contents are
//! checked before any arithmetic that could fail.
//!
//! Submodules: `time` (epochs, UTC/TAI/TT/UT1, ERA; `sofars`, the Rust port of IAU SOFA),
//! `eop` (the `finals2000A` reader and interpolation), `earth` (ICRF → ITRF),
//! `rotation` (WGCCRE 2006 poles and meridians, the Moon's libration frame, a custom spin
//! axis), `bodies` (μ, radii, flattening, J2), `elements` (Keplerian elements),
//! `gravity` (ICGEM `.gfc`), `attitude` (quaternions, gravity gradient, inertia), and
//! `linalg` (the 3-vector and 3×3 arithmetic they share). `docs/spacecraft.md` states the
//! frames, conventions, sources and accuracies.

pub mod attitude;
pub mod bodies;
pub mod earth;
pub mod elements;
pub mod eop;
pub mod gravity;
pub mod linalg;
pub mod rotation;
pub mod time;

use std::fmt;

pub use attitude::{
    InertiaError, dcm_to_quaternion, gravity_gradient_torque, quaternion_to_dcm,
    scalar_first_to_scalar_last, scalar_last_to_scalar_first, validate_inertia,
};
pub use bodies::{Body, CentralBody};
pub use earth::{
    CelestialToTerrestrial, FrameOrientation, celestial_to_terrestrial, celestial_to_terrestrial_at,
};
pub use elements::{OrbitalElements, elements_to_state, state_to_elements};
pub use eop::{EarthOrientation, EopRecord, EopTable};
pub use gravity::{GravityField, HarmonicTables, Normalization};
pub use linalg::{Mat3, Quat, Vec3};
pub use rotation::{IauRotation, PoleAndMeridian, SpinAxis};
pub use time::{Epoch, JulianDate, earth_rotation_angle};

/// Why an astrodynamics computation or a data file was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum AstroError {
    /// A calendar date, a time of day or a Julian date that is not a valid UTC instant.
    Epoch(String),
    /// A number that must be finite, positive or within a range is not.
    Value(String),
    /// Orbital elements that describe no closed orbit, or a state that has none.
    Orbit(String),
    /// A malformed IERS EOP file; `line` is 1-based when one line is at fault.
    Eop {
        /// The line at fault, if one is.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// An epoch outside the days an EOP table covers (MJD UTC).
    EopRange {
        /// The epoch asked for.
        mjd: f64,
        /// The first day of the table.
        first: f64,
        /// The last day of the table.
        last: f64,
    },
    /// A malformed ICGEM gravity-field file, or a degree it does not have.
    Gfc {
        /// The line at fault, if one is.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// An inertia tensor that no rigid body has.
    Inertia(InertiaError),
}

impl fmt::Display for AstroError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AstroError::Epoch(message) => write!(f, "invalid epoch: {message}"),
            AstroError::Value(message) => write!(f, "{message}"),
            AstroError::Orbit(message) => write!(f, "invalid orbit: {message}"),
            AstroError::Eop {
                line: Some(line),
                message,
            } => write!(f, "EOP file, line {line}: {message}"),
            AstroError::Eop {
                line: None,
                message,
            } => write!(f, "EOP file: {message}"),
            AstroError::EopRange { mjd, first, last } => write!(
                f,
                "the EOP data cover MJD {first} to {last} (UTC), not MJD {mjd:.5}"
            ),
            AstroError::Gfc {
                line: Some(line),
                message,
            } => write!(f, "gravity-field file, line {line}: {message}"),
            AstroError::Gfc {
                line: None,
                message,
            } => write!(f, "gravity-field file: {message}"),
            AstroError::Inertia(error) => write!(f, "{error}"),
        }
    }
}

impl std::error::Error for AstroError {}

impl From<InertiaError> for AstroError {
    fn from(error: InertiaError) -> Self {
        AstroError::Inertia(error)
    }
}

/// `Err(Value)` unless every number is finite.
pub(crate) fn require_finite(what: &str, values: &[f64]) -> Result<(), AstroError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(AstroError::Value(format!("{what} must be finite")))
    }
}
