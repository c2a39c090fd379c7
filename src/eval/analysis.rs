//! Analysis both evaluators share: which equation writes each slot, the derivative cone and
//! the closure of a set of equations over what they read, who defines each derivative, and
//! the faults for a non-finite derivative or a state vector of the wrong length.
//!
//! In: a [`FlatModel`]. Out: per-slot and per-equation tables, and [`Fault`]s. Pure; no
//! evaluation happens here.

use super::Fault;
use crate::elab::flat::FlatModel;

/// For each slot, the (last) equation of `model.equations` that writes it.
fn writers(model: &FlatModel) -> Vec<Option<usize>> {
    let mut writer = vec![None; model.slot_count];
    for (index, equation) in model.equations.iter().enumerate() {
        for slot in equation.target.range() {
            if let Some(cell) = writer.get_mut(slot) {
                *cell = Some(index);
            }
        }
    }
    writer
}

/// Which equations the derivative slots depend on, transitively (through the slots they
/// read; both branches of an `if` count).
pub(crate) fn derivative_cone(model: &FlatModel) -> Vec<bool> {
    crate::elab::flat::derivative_cone(&model.equations, model.state_count)
}

/// The equations marked in `seeds` and, transitively, every equation they read.
pub(crate) fn dependency_closure(model: &FlatModel, seeds: Vec<bool>) -> Vec<bool> {
    crate::elab::flat::dependency_closure(&model.equations, seeds)
}

/// For each state, the equation that defines its derivative.
pub(crate) fn derivative_owners(model: &FlatModel) -> Vec<Option<usize>> {
    let n = model.state_count;
    let writer = writers(model);
    (0..n)
        .map(|j| writer.get(n + j).copied().flatten())
        .collect()
}

/// The fault for the first non-finite entry of `dx`, if any.
pub(crate) fn check_derivatives(
    model: &FlatModel,
    owners: &[Option<usize>],
    time: f64,
    dx: &[f64],
) -> Result<(), Fault> {
    if dx.iter().all(|d| d.is_finite()) {
        return Ok(());
    }
    let Some((j, value)) = dx.iter().enumerate().find(|(_, d)| !d.is_finite()) else {
        return Ok(());
    };
    let state = model
        .states
        .iter()
        .find(|s| s.slots.range().contains(&j))
        .map(|s| {
            let offset = j - s.slots.start as usize;
            if s.slots.len() > 1 {
                format!("`{}` (element {})", s.path, offset + 1)
            } else {
                format!("`{}`", s.path)
            }
        })
        .unwrap_or_else(|| format!("state slot s{j}"));
    let origin = owners
        .get(j)
        .copied()
        .flatten()
        .and_then(|index| model.equations.get(index))
        .map(|equation| equation.origin.clone());
    Err(Fault {
        time,
        message: format!("the derivative of {state} is not finite ({value})"),
        origin,
    })
}

/// The fault for a state vector of the wrong length.
pub(crate) fn wrong_length(time: f64, what: &str, found: usize, expected: usize) -> Fault {
    Fault {
        time,
        message: format!("internal: {what} has {found} elements, the model has {expected} states"),
        origin: None,
    }
}
