//! Event location: the first zero of an event function g(t) inside an accepted step.
//!
//! The simulation loop evaluates g at the two ends of each step, asks [`Direction::crosses`]
//! whether a crossing of the wanted kind happened, and if so calls [`locate_crossing`] with a
//! callback that evaluates g on [`Integrator::interpolate`](super::Integrator::interpolate)'s
//! dense output. A zero exactly at the start of a step belongs to the step before (it was
//! that step's `g(t1) == 0`), so it is not a crossing again.

use super::Fault;

/// Which sign changes of g count as events.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// g goes from negative to zero or positive.
    Rising,
    /// g goes from positive to zero or negative.
    Falling,
    /// Either.
    Either,
}

impl Direction {
    /// Whether g going from `g0` (step start) to `g1` (step end) is a crossing of this kind:
    /// `g0` is non-zero and `g1` is zero or of the other sign.
    pub fn crosses(self, g0: f64, g1: f64) -> bool {
        let rising = g0 < 0.0 && g1 >= 0.0;
        let falling = g0 > 0.0 && g1 <= 0.0;
        match self {
            Direction::Rising => rising,
            Direction::Falling => falling,
            Direction::Either => rising || falling,
        }
    }
}

/// The most evaluations of g one location may take; bisection alone would need about 60.
const MAX_EVALUATIONS: u32 = 200;

/// Find the first zero crossing of g on `[t0, t1]`, given `g0 = g(t0)` and `g1 = g(t1)` of
/// opposite signs (or `g1 == 0`), by the Illinois variant of regula falsi (Dowell & Jarratt,
/// BIT 11, 1971) with a bisection step whenever the bracket fails to halve in three tries.
///
/// Returns the end of the final bracket on `g1`'s side, `t*` with `g(t*)` zero or of `g1`'s
/// sign, so that the crossing has happened at the returned time; the bracket is then at most
/// `tol` wide (`tol` is raised to a few ulps of t when it is finer than the time can
/// resolve). A probe where g is exactly zero is returned at once. Errors: g's own faults, a
/// non-finite g, no sign change, or an unusable interval.
pub fn locate_crossing(
    g: &mut dyn FnMut(f64) -> Result<f64, Fault>,
    t0: f64,
    g0: f64,
    t1: f64,
    g1: f64,
    tol: f64,
) -> Result<f64, Fault> {
    if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
        return Err(Fault::new(format!(
            "event location needs an interval t0 < t1, not [{t0}, {t1}]"
        )));
    }
    if !(g0.is_finite() && g1.is_finite()) {
        return Err(Fault::new("event function is not finite at the step ends").or_time(t1));
    }
    if g1 == 0.0 && g0 != 0.0 {
        return Ok(t1);
    }
    if !Direction::Either.crosses(g0, g1) {
        return Err(Fault::new(format!(
            "event location needs a sign change, got g({t0}) = {g0} and g({t1}) = {g1}"
        )));
    }
    let resolution = 4.0 * f64::EPSILON * t0.abs().max(t1.abs());
    let tol = if tol.is_finite() && tol > resolution {
        tol
    } else {
        resolution
    };
    // The bracket: `low` on g0's side, `high` on g1's side; `g_low`, `g_high` are the
    // (possibly halved, Illinois) values used for the secant.
    let (mut low, mut g_low, mut high, mut g_high) = (t0, g0, t1, g1);
    // Which end moved last: -1 low, +1 high, 0 none yet.
    let mut last_moved = 0i8;
    let mut widths = [high - low; 3];
    for evaluation in 0..MAX_EVALUATIONS {
        let width = high - low;
        if width <= tol {
            return Ok(high);
        }
        let bisect = evaluation >= 3 && width > 0.5 * widths[evaluation as usize % 3];
        widths[evaluation as usize % 3] = width;
        let mut t = if bisect {
            low + 0.5 * width
        } else {
            (low * g_high - high * g_low) / (g_high - g_low)
        };
        // Keep the probe inside and at least tol/2 away from both ends, so that the bracket
        // can close to tol on the last step instead of creeping towards the zero.
        let margin = 0.5 * tol;
        if !t.is_finite() || t <= low || t >= high {
            t = low + 0.5 * width;
        }
        t = t.clamp(low + margin, high - margin);
        let value = g(t)?;
        if !value.is_finite() {
            return Err(Fault::new("event function is not finite").or_time(t));
        }
        if value == 0.0 {
            return Ok(t);
        }
        if (value > 0.0) == (g1 > 0.0) {
            high = t;
            g_high = value;
            if last_moved == 1 {
                g_low *= 0.5;
            }
            last_moved = 1;
        } else {
            low = t;
            g_low = value;
            if last_moved == -1 {
                g_high *= 0.5;
            }
            last_moved = -1;
        }
    }
    Err(Fault::new(format!(
        "event location did not converge in {MAX_EVALUATIONS} evaluations"
    ))
    .or_time(high))
}
