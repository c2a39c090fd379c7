//! Held values between major steps (docs/design.md §4): zero-order holds, sampled noise, the
//! latched BOOM elements (triggers, hold, crossing counters) and the modes of the
//! derivative cone's `if` conditions (`elab::modes`).
//!
//! In: the plan's [`DiscreteUpdate`]s. The runner asks for the next sample instant (it
//! ends a major step there) and, after each accepted step, applies the updates due then:
//! all new values are computed from the signals before any is written, then written into
//! the evaluator's held slots. Minor (integrator stage) evaluations never see a change.
//! A mode takes its comparison's value at every update, except at the instant the runner
//! located its switch, where it flips whatever the comparison says (the comparison may be
//! just short of switching there); after the updates, [`Held::settle`] renews the modes
//! whose comparisons read other held values that just changed, until none changes.
//! Noise draws come from one `ChaCha8Rng` per update, seeded from the sim's seed and the
//! instance path and set to the run's stream: the same seed, run index and model give the
//! same numbers on any machine and thread count.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, StandardNormal};

use crate::elab::RunPlan;
use crate::elab::flat::{DiscreteKind, DiscreteUpdate, SlotRange};
use crate::eval::Evaluator;

/// The held values of a run and when they change next.
pub(super) struct Held<'p> {
    updates: &'p [DiscreteUpdate],
    start: f64,
    /// Per update, the index k of its next sample instant start + k·period.
    next: Vec<u64>,
    rngs: Vec<ChaCha8Rng>,
    /// New values of the due updates (slot, value), written after all are computed.
    pending: Vec<(usize, f64)>,
    /// Per update, what a latched element remembers between its updates: the watched
    /// input at the previous one (NaN before the first), or 1 once a hold has tripped.
    memory: Vec<f64>,
    /// Per update, its switching function at its previous update (NaN: none, or it can no
    /// longer switch); see [`Held::switch_function`].
    switch_before: Vec<f64>,
    /// Per update, whether the runner ended this step at its located switching instant,
    /// where its switching function is zero or just past it: the latch switches there even
    /// when its condition is strict (`|u| > level`).
    located: Vec<bool>,
    /// Per update, the instant of its latest located switch (NaN: none yet), for the
    /// runner's guard against chattering.
    located_at: Vec<f64>,
}

/// FNV-1a of the instance path: a stable key for an instance's random stream.
fn path_key(path: &str) -> u64 {
    path.bytes().fold(0xcbf2_9ce4_8422_2325, |hash, byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl<'p> Held<'p> {
    pub(super) fn new(plan: &'p RunPlan) -> Held<'p> {
        let rngs = plan
            .discrete
            .iter()
            .map(|update| {
                let mut rng =
                    ChaCha8Rng::seed_from_u64(plan.seed ^ path_key(&update.origin.instance));
                rng.set_stream(plan.stream);
                rng
            })
            .collect();
        Held {
            updates: &plan.discrete,
            start: plan.start,
            next: vec![0; plan.discrete.len()],
            rngs,
            pending: Vec::new(),
            memory: vec![f64::NAN; plan.discrete.len()],
            switch_before: vec![f64::NAN; plan.discrete.len()],
            located: vec![false; plan.discrete.len()],
            located_at: vec![f64::NAN; plan.discrete.len()],
        }
    }

    /// The switching function g of latched update `index` on the signals in `slots`: the
    /// latch switches where g rises through zero (`|u| - level` for a trigger and a hold's
    /// trip, `u - level` for a positive trigger and a rising crossing, `level - u` for a
    /// falling one; for a mode, positive where its comparison disagrees with it, with the
    /// magnitude of the comparison's switching function). `None` for updates that are not
    /// latches or modes, have a period, or can no longer switch (a tripped trigger or hold).
    pub(super) fn switch_function(&self, index: usize, slots: &[f64]) -> Option<f64> {
        let update = self.updates.get(index)?;
        if update.period > 0.0 {
            return None;
        }
        let read = |range: &SlotRange| scalar(slots, range);
        let output = read(&update.target);
        match &update.kind {
            DiscreteKind::Trigger { input, level } if output != 1.0 => {
                Some(read(input).abs() - level)
            }
            DiscreteKind::PositiveTrigger { input, level } if output != 1.0 => {
                Some(read(input) - level)
            }
            DiscreteKind::Hold { trip, level, .. } if self.memory[index] != 1.0 => {
                Some(read(trip).abs() - level)
            }
            DiscreteKind::Crossing {
                input,
                level,
                rising,
                ..
            } => Some(if *rising {
                read(input) - level
            } else {
                level - read(input)
            }),
            DiscreteKind::Mode { cond, switching } => {
                // Never zero: the sign is the comparison's, so that a zero of the switching
                // function counts on the side the comparison puts it (`>=` or `>`).
                let magnitude = read(switching).abs().clamp(f64::MIN_POSITIVE, f64::MAX);
                let holds = read(cond) != 0.0;
                Some(if holds == (output != 0.0) {
                    -magnitude
                } else {
                    magnitude
                })
            }
            _ => None,
        }
    }

    /// Say that the step ends at update `index`'s located switching instant.
    pub(super) fn locate(&mut self, index: usize) {
        if let Some(located) = self.located.get_mut(index) {
            *located = true;
        }
    }

    /// The instant of update `index`'s latest located switch (NaN: none yet).
    pub(super) fn located_at(&self, index: usize) -> f64 {
        self.located_at.get(index).copied().unwrap_or(f64::NAN)
    }

    /// The latches whose switching function rose through zero since their previous update
    /// (`slots` are the signals at the end of the step): (update, g then, g now).
    pub(super) fn switching(&self, slots: &[f64]) -> Vec<(usize, f64, f64)> {
        (0..self.updates.len())
            .filter_map(|index| {
                let before = self.switch_before[index];
                let after = self.switch_function(index, slots)?;
                (before < 0.0 && after >= 0.0).then_some((index, before, after))
            })
            .collect()
    }

    /// The earliest sample instant still to come (periodic updates only).
    pub(super) fn next_time(&self) -> Option<f64> {
        self.updates
            .iter()
            .zip(&self.next)
            .filter(|(update, _)| update.period > 0.0)
            .map(|(update, k)| self.start + *k as f64 * update.period)
            .min_by(f64::total_cmp)
    }

    /// Whether update `index` is due at `t` (every step for one without a period).
    fn due(&self, index: usize, t: f64) -> bool {
        let period = self.updates[index].period;
        period <= 0.0
            || t >= self.start + self.next[index] as f64 * period - 1e-9 * t.abs().max(1.0)
    }

    /// Whether an update that samples the signals is due at `t` (the modes are not counted:
    /// they read only their own slots, which `Evaluator::watch` evaluates).
    pub(super) fn is_due(&self, t: f64) -> bool {
        (0..self.updates.len()).any(|index| {
            !matches!(self.updates[index].kind, DiscreteKind::Mode { .. }) && self.due(index, t)
        })
    }

    /// Apply the updates due at `t` (the end of an accepted step, or the start); true when
    /// any applied, so the caller re-evaluates the signals that read them.
    pub(super) fn apply(&mut self, t: f64, evaluator: &mut dyn Evaluator) -> bool {
        self.pending.clear();
        let tolerance = 1e-9 * t.abs().max(1.0);
        for (index, update) in self.updates.iter().enumerate() {
            if !self.due(index, t) {
                continue;
            }
            if update.period > 0.0 {
                // Count every instant reached (one, unless a step passed several).
                while self.start + self.next[index] as f64 * update.period <= t + tolerance {
                    self.next[index] += 1;
                }
            }
            let target = update.target.range();
            match &update.kind {
                DiscreteKind::Sample(input) => {
                    for (slot, from) in target.zip(input.range()) {
                        let value = evaluator.slots().get(from).copied().unwrap_or(f64::NAN);
                        self.pending.push((slot, value));
                    }
                }
                DiscreteKind::Uniform { low, high } => {
                    let rng = &mut self.rngs[index];
                    for ((slot, low), high) in target.zip(low).zip(high) {
                        let u: f64 = rng.random();
                        self.pending.push((slot, low + (high - low) * u));
                    }
                }
                DiscreteKind::Gaussian { mean, sd } => {
                    let rng = &mut self.rngs[index];
                    for ((slot, mean), sd) in target.zip(mean).zip(sd) {
                        let z: f64 = StandardNormal.sample(rng);
                        self.pending.push((slot, mean + sd * z));
                    }
                }
                DiscreteKind::Mode { cond, .. } => {
                    let slots = evaluator.slots();
                    let current = scalar(slots, &update.target);
                    let value = if self.located[index] {
                        1.0 - current
                    } else {
                        f64::from(scalar(slots, cond) != 0.0)
                    };
                    // Only a change counts (the caller re-evaluates after any update).
                    if value != current {
                        self.pending.push((update.target.start as usize, value));
                    }
                }
                kind => {
                    let slots = evaluator.slots();
                    let read = |range: &SlotRange| scalar(slots, range);
                    let current = read(&update.target);
                    let memory = &mut self.memory[index];
                    let value = latched(kind, current, memory, self.located[index], &read);
                    self.pending.push((update.target.start as usize, value));
                }
            }
        }
        for &(slot, value) in &self.pending {
            evaluator.hold(slot, value);
        }
        for (located, at) in self.located.iter_mut().zip(&mut self.located_at) {
            if *located {
                *at = t;
            }
            *located = false;
        }
        self.remember(evaluator.slots());
        !self.pending.is_empty()
    }

    /// After [`Held::apply`] changed held values and the caller re-evaluated the signals:
    /// set each mode to its comparison where they differ (a comparison that reads another
    /// mode or held value), except the modes that switched at their located instant `t`.
    /// True when any changed: the caller re-evaluates and asks again (the modes depend on
    /// each other without a cycle, as the signals do, so this ends).
    pub(super) fn settle(&mut self, t: f64, evaluator: &mut dyn Evaluator) -> bool {
        self.pending.clear();
        for (index, update) in self.updates.iter().enumerate() {
            let DiscreteKind::Mode { cond, .. } = &update.kind else {
                continue;
            };
            if self.located_at[index] == t {
                continue;
            }
            let slots = evaluator.slots();
            let value = f64::from(scalar(slots, cond) != 0.0);
            if value != scalar(slots, &update.target) {
                self.pending.push((update.target.start as usize, value));
            }
        }
        for &(slot, value) in &self.pending {
            evaluator.hold(slot, value);
        }
        !self.pending.is_empty()
    }

    /// Where each latch and mode stands after this instant (`slots`: the signals), for
    /// locating its next switch.
    pub(super) fn remember(&mut self, slots: &[f64]) {
        for index in 0..self.updates.len() {
            self.switch_before[index] = self.switch_function(index, slots).unwrap_or(f64::NAN);
        }
    }

    /// Number of updates.
    pub(super) fn len(&self) -> usize {
        self.updates.len()
    }
}

/// The scalar at the start of `range` (NaN when out of range).
fn scalar(slots: &[f64], range: &SlotRange) -> f64 {
    slots.get(range.start as usize).copied().unwrap_or(f64::NAN)
}

/// The new value of a latched element's output from its current output, its memory
/// (updated here) and the signals before this instant's updates; `located`: this instant
/// is the element's located switching instant (its trip level reached).
fn latched(
    kind: &DiscreteKind,
    current: f64,
    memory: &mut f64,
    located: bool,
    read: &dyn Fn(&SlotRange) -> f64,
) -> f64 {
    let trips = |u: f64, level: f64| u.abs() > level || (located && u.abs() >= level);
    match kind {
        DiscreteKind::Trigger { input, level } => {
            if current == 1.0 || trips(read(input), *level) {
                1.0
            } else {
                0.0
            }
        }
        DiscreteKind::PositiveTrigger { input, level } => {
            let u = read(input);
            // NaN before the first update: nothing has risen yet.
            let rose = u > *memory;
            *memory = u;
            if current == 1.0 || (rose && u >= *level) {
                1.0
            } else {
                0.0
            }
        }
        DiscreteKind::Hold { trip, input, level } => {
            if *memory == 1.0 {
                return current;
            }
            if trips(read(trip), *level) {
                *memory = 1.0;
            }
            read(input)
        }
        DiscreteKind::Crossing {
            input,
            level,
            rising,
            count,
        } => {
            let u = read(input);
            let previous = *memory;
            *memory = u;
            let crossed = if *rising {
                previous < *level && u >= *level
            } else {
                previous > *level && u <= *level
            };
            match (crossed, *count) {
                (true, true) => current + 1.0,
                (true, false) => u,
                (false, _) => current,
            }
        }
        // Samples, noise and modes are renewed by `Held::apply` itself.
        DiscreteKind::Sample(_)
        | DiscreteKind::Uniform { .. }
        | DiscreteKind::Gaussian { .. }
        | DiscreteKind::Mode { .. } => current,
    }
}
