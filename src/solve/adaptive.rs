//! What the adaptive methods share: settings, the scaled error norm, the first step size,
//! and how a step is fitted to the caller's limit.

use super::{OdeSystem, Stats, evaluate};
use crate::solve::Fault;

/// Tolerances and step bounds of an adaptive method.
#[derive(Clone, Copy, Debug)]
pub(super) struct Settings {
    pub(super) rtol: f64,
    pub(super) atol: f64,
    /// The largest step (infinite when the user gave none).
    pub(super) dt_max: f64,
    pub(super) dt0: Option<f64>,
}

impl Settings {
    pub(super) fn new(rtol: f64, atol: f64, dt_max: Option<f64>, dt0: Option<f64>) -> Self {
        Settings {
            rtol,
            atol,
            dt_max: dt_max.unwrap_or(f64::INFINITY),
            dt0,
        }
    }
}

/// The root mean square of `error[i] / (atol + rtol·max(|x_start[i]|, |x_end[i]|))`.
pub(super) fn error_norm(
    error: &[f64],
    x_start: &[f64],
    x_end: &[f64],
    rtol: f64,
    atol: f64,
) -> f64 {
    if error.is_empty() {
        return 0.0;
    }
    let sum: f64 = error
        .iter()
        .zip(x_start.iter().zip(x_end))
        .map(|(error, (start, end))| {
            let scaled = error / (atol + rtol * start.abs().max(end.abs()));
            scaled * scaled
        })
        .sum();
    (sum / error.len() as f64).sqrt()
}

/// Whether `h` is too small to advance `t` meaningfully (or not a usable number at all).
pub(super) fn step_too_small(h: f64, t: f64) -> bool {
    h.is_nan() || h <= 16.0 * f64::EPSILON * t.abs() || h < f64::MIN_POSITIVE
}

/// The fault for a step size that shrank to nothing.
pub(super) fn step_size_fault(method: &str, h: f64, t: f64, non_finite: bool) -> Fault {
    let cause = if non_finite {
        "the derivatives or the state kept turning NaN or infinite"
    } else {
        "the error test or the Newton iteration kept failing"
    };
    Fault::new(format!(
        "{method}: step size fell to {h:e} s ({cause}); the system may be singular or too stiff"
    ))
    .or_time(t)
}

/// The step actually attempted from `t` with the proposed `h`: the rest of the way to
/// `t_limit` when `h` reaches within 1 % of it (so no sliver of a step is left over).
/// Returns `(h, t_end, reached_limit)`; `t_end` is `t_limit` itself when it is reached.
pub(super) fn fit_to_limit(h: f64, t: f64, t_limit: f64) -> (f64, f64, bool) {
    let remaining = t_limit - t;
    if 1.01 * h >= remaining {
        (remaining, t_limit, true)
    } else {
        (h, t + h, false)
    }
}

/// The point a first step starts from: t, x and f(t, x).
pub(super) struct StartPoint<'a> {
    pub(super) t: f64,
    pub(super) x: &'a [f64],
    pub(super) f: &'a [f64],
}

/// Work vectors the first-step heuristic borrows.
pub(super) struct Scratch<'a> {
    pub(super) state: &'a mut [f64],
    pub(super) derivative: &'a mut [f64],
}

/// The first step by the heuristic of Hairer, Nørsett & Wanner (*Solving ODEs I*, §II.4):
/// a step that makes the explicit Euler step small against the tolerances, refined with
/// one more evaluation of f so that the local error of an order-`order` estimate would
/// be about 1 % of the tolerance. At most `h_cap`.
pub(super) fn initial_step(
    system: &mut dyn OdeSystem,
    start: &StartPoint<'_>,
    settings: &Settings,
    order: u32,
    h_cap: f64,
    scratch: Scratch<'_>,
    stats: &mut Stats,
) -> Result<f64, Fault> {
    let Settings { rtol, atol, .. } = *settings;
    let (t, x_start, f_start) = (start.t, start.x, start.f);
    let scale = |x: f64| atol + rtol * x.abs();
    let rms = |values: &mut dyn Iterator<Item = f64>| {
        let (sum, count) = values.fold((0.0, 0usize), |(sum, count), v| (sum + v * v, count + 1));
        if count == 0 {
            0.0
        } else {
            (sum / count as f64).sqrt()
        }
    };
    let d0 = rms(&mut x_start.iter().map(|x| x / scale(*x)));
    let d1 = rms(&mut f_start.iter().zip(x_start).map(|(f, x)| f / scale(*x)));
    let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    h0 = h0.min(h_cap);
    for ((stage, x), f) in scratch.state.iter_mut().zip(x_start).zip(f_start) {
        *stage = x + h0 * f;
    }
    evaluate(system, t + h0, scratch.state, scratch.derivative, stats)?;
    let d2 = rms(&mut scratch
        .derivative
        .iter()
        .zip(f_start)
        .zip(x_start)
        .map(|((f1, f0), x)| (f1 - f0) / scale(*x)))
        / h0;
    let largest = d1.max(d2);
    let h1 = if largest <= 1e-15 || !largest.is_finite() {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / largest).powf(1.0 / f64::from(order + 1))
    };
    Ok((100.0 * h0).min(h1).min(h_cap))
}
