//! Fixed-step explicit methods: Euler, Heun, classic RK4, on a time grid computed from the
//! step count.

use super::{OdeSystem, Stats, StepInfo, check_finite, evaluate, non_finite_state};
use crate::solve::Fault;

/// A limit or a time this close to a grid point (in units of dt) counts as on it.
const GRID_SNAP: f64 = 1e-6;

/// Which fixed-step scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Scheme {
    Euler,
    Heun,
    Rk4,
}

/// The state of a fixed-step integrator: the grid and the last step's data for dense output.
#[derive(Debug)]
pub(super) struct FixedStepper {
    scheme: Scheme,
    dt: f64,
    /// The time of the first step's start; grid points are `origin + k·dt`.
    origin: Option<f64>,
    /// The state at the start of the last step.
    x_start: Vec<f64>,
    /// The state at the end of the last step.
    x_end: Vec<f64>,
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    stage: Vec<f64>,
    /// The last accepted step `(t_start, t_end, h)`, if any.
    last: Option<(f64, f64, f64)>,
    /// `(t_end, k)` when the last step ended on grid point k (so the next plan needs no
    /// rounding).
    grid_end: Option<(f64, f64)>,
}

/// Where the next step ends and with what step size.
struct Plan {
    t_end: f64,
    h: f64,
    reached_limit: bool,
    /// The grid index of `t_end`, when it is (within the snap) a grid point.
    grid_index: Option<f64>,
}

impl FixedStepper {
    pub(super) fn new(scheme: Scheme, dt: f64, dimension: usize) -> Self {
        let buffer = || vec![0.0; dimension];
        FixedStepper {
            scheme,
            dt,
            origin: None,
            x_start: buffer(),
            x_end: buffer(),
            k1: buffer(),
            k2: buffer(),
            k3: buffer(),
            k4: buffer(),
            stage: buffer(),
            last: None,
            grid_end: None,
        }
    }

    /// The end of the next step from `t`: the next grid point, or `t_limit` when that
    /// comes first or lies within `GRID_SNAP·dt` of the grid point.
    fn plan(&self, origin: f64, t: f64, t_limit: f64) -> Plan {
        let dt = self.dt;
        let (index, on_grid) = match self.grid_end {
            Some((t_end, index)) if t_end == t => (index, true),
            _ => {
                let position = (t - origin) / dt;
                let nearest = position.round();
                if (position - nearest).abs() <= GRID_SNAP {
                    (nearest, true)
                } else {
                    (position.floor(), false)
                }
            }
        };
        let next = index + 1.0;
        let t_grid = origin + next * dt;
        if (t_grid - t_limit).abs() <= GRID_SNAP * dt {
            Plan {
                t_end: t_limit,
                h: if on_grid { dt } else { t_limit - t },
                reached_limit: true,
                grid_index: Some(next),
            }
        } else if t_grid > t_limit {
            Plan {
                t_end: t_limit,
                h: t_limit - t,
                reached_limit: true,
                grid_index: None,
            }
        } else {
            Plan {
                t_end: t_grid,
                h: if on_grid { dt } else { t_grid - t },
                reached_limit: false,
                grid_index: Some(next),
            }
        }
    }

    pub(super) fn step(
        &mut self,
        system: &mut dyn OdeSystem,
        t: &mut f64,
        x: &mut [f64],
        t_limit: f64,
        stats: &mut Stats,
    ) -> Result<StepInfo, Fault> {
        let t_start = *t;
        let origin = *self.origin.get_or_insert(t_start);
        let Plan {
            t_end,
            h,
            reached_limit,
            grid_index,
        } = self.plan(origin, t_start, t_limit);
        self.last = None;
        // Plain loops: for a few states they beat the call to `memcpy`.
        for (start, value) in self.x_start.iter_mut().zip(x.iter()) {
            *start = *value;
        }
        // The new state is built in `x_end` so that a fault leaves the caller's `x` alone.
        match self.scheme {
            Scheme::Euler => self.euler(system, t_start, h, stats)?,
            Scheme::Heun => self.heun(system, t_start, t_end, h, stats)?,
            Scheme::Rk4 => self.rk4(system, t_start, t_end, h, stats)?,
        }
        if let Err(index) = check_finite(&self.x_end) {
            return Err(non_finite_state(index, t_end));
        }
        for (value, end) in x.iter_mut().zip(&self.x_end) {
            *value = *end;
        }
        *t = t_end;
        self.last = Some((t_start, t_end, h));
        self.grid_end = grid_index.map(|index| (t_end, index));
        stats.accepted_steps += 1;
        Ok(StepInfo {
            t_prev: t_start,
            t: t_end,
            h,
            rejected: 0,
            error_norm: 0.0,
            reached_limit,
        })
    }

    fn euler(
        &mut self,
        system: &mut dyn OdeSystem,
        t_start: f64,
        h: f64,
        stats: &mut Stats,
    ) -> Result<(), Fault> {
        evaluate(system, t_start, &self.x_start, &mut self.k1, stats)?;
        for ((end, start), k1) in self.x_end.iter_mut().zip(&self.x_start).zip(&self.k1) {
            *end = start + h * k1;
        }
        Ok(())
    }

    fn heun(
        &mut self,
        system: &mut dyn OdeSystem,
        t_start: f64,
        t_end: f64,
        h: f64,
        stats: &mut Stats,
    ) -> Result<(), Fault> {
        evaluate(system, t_start, &self.x_start, &mut self.k1, stats)?;
        for ((stage, start), k1) in self.stage.iter_mut().zip(&self.x_start).zip(&self.k1) {
            *stage = start + h * k1;
        }
        evaluate(system, t_end, &self.stage, &mut self.k2, stats)?;
        let half = 0.5 * h;
        for (((end, start), k1), k2) in self
            .x_end
            .iter_mut()
            .zip(&self.x_start)
            .zip(&self.k1)
            .zip(&self.k2)
        {
            *end = start + half * (k1 + k2);
        }
        Ok(())
    }

    /// Classic RK4, exactly k1 = f(x), k2 = f(x + h/2 k1), k3 = f(x + h/2 k2),
    /// k4 = f(x + h k3), x+ = x + h/6 (k1 + 2 k2 + 2 k3 + k4), the update in one pass.
    fn rk4(
        &mut self,
        system: &mut dyn OdeSystem,
        t_start: f64,
        t_end: f64,
        h: f64,
        stats: &mut Stats,
    ) -> Result<(), Fault> {
        let half = h / 2.0;
        let t_half = t_start + half;
        evaluate(system, t_start, &self.x_start, &mut self.k1, stats)?;
        for ((stage, start), k1) in self.stage.iter_mut().zip(&self.x_start).zip(&self.k1) {
            *stage = start + half * k1;
        }
        evaluate(system, t_half, &self.stage, &mut self.k2, stats)?;
        for ((stage, start), k2) in self.stage.iter_mut().zip(&self.x_start).zip(&self.k2) {
            *stage = start + half * k2;
        }
        evaluate(system, t_half, &self.stage, &mut self.k3, stats)?;
        for ((stage, start), k3) in self.stage.iter_mut().zip(&self.x_start).zip(&self.k3) {
            *stage = start + h * k3;
        }
        evaluate(system, t_end, &self.stage, &mut self.k4, stats)?;
        let sixth = h / 6.0;
        // One pass over the contiguous state (zipped, so without bounds checks).
        let stages = self
            .k1
            .iter()
            .zip(&self.k2)
            .zip(self.k3.iter().zip(&self.k4));
        for ((end, start), ((k1, k2), (k3, k4))) in
            self.x_end.iter_mut().zip(&self.x_start).zip(stages)
        {
            *end = start + sixth * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        Ok(())
    }

    pub(super) fn interpolate(&self, t: f64, out: &mut [f64]) {
        let Some((t_start, h)) =
            super::dense_endpoints(self.last, t, &self.x_start, &self.x_end, out)
        else {
            return;
        };
        let theta = (t - t_start) / h;
        match self.scheme {
            Scheme::Euler => {
                for ((value, start), end) in out.iter_mut().zip(&self.x_start).zip(&self.x_end) {
                    *value = start + theta * (end - start);
                }
            }
            Scheme::Heun => {
                // b1 = θ - θ²/2, b2 = θ²/2: the second-order continuous extension.
                let b2 = 0.5 * theta * theta;
                let b1 = theta - b2;
                for (index, value) in out.iter_mut().enumerate() {
                    *value = self.x_start[index] + h * (b1 * self.k1[index] + b2 * self.k2[index]);
                }
            }
            Scheme::Rk4 => {
                // b1 = θ - 3θ²/2 + 2θ³/3, b2 = b3 = θ² - 2θ³/3, b4 = -θ²/2 + 2θ³/3: the cubic
                // through x_start and x_end with slopes k1 and k4 at the ends.
                let theta2 = theta * theta;
                let theta3 = theta2 * theta;
                let b1 = theta - 1.5 * theta2 + (2.0 / 3.0) * theta3;
                let b23 = theta2 - (2.0 / 3.0) * theta3;
                let b4 = -0.5 * theta2 + (2.0 / 3.0) * theta3;
                for (index, value) in out.iter_mut().enumerate() {
                    *value = self.x_start[index]
                        + h * (b1 * self.k1[index]
                            + b23 * (self.k2[index] + self.k3[index])
                            + b4 * self.k4[index]);
                }
            }
        }
    }

    pub(super) fn dense_interval(&self) -> Option<(f64, f64)> {
        self.last.map(|(t_start, t_end, _)| (t_start, t_end))
    }
}
