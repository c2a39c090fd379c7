//! The native primitives: which `native block` declarations have an implementation, and
//! the interface each must declare. Elaboration turns an instance of one into a held value
//! ([`super::flat::DiscreteUpdate`]); the runner renews it between major steps.

use crate::resolve::hir::{Block, LocalKind};

/// A primitive with an implementation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Primitive {
    /// `y` takes the value of `u` at `start + k * period` and holds it.
    ZeroOrderHold,
    /// `y` is a fresh uniform draw on [low, high) at every sample instant.
    UniformNoise,
    /// `y` is a fresh Gaussian draw (mean, sd) at every sample instant.
    GaussianNoise,
}

/// Names of the primitives, for messages.
pub const PRIMITIVES: &[&str] = &["ZeroOrderHold", "UniformNoise", "GaussianNoise"];

/// The primitive a native block declares, or why it has none: its name is unknown, or its
/// params and ports are not the primitive's.
pub fn primitive(block: &Block) -> Result<Primitive, String> {
    let (primitive, params, inputs): (Primitive, &[&str], &[&str]) = match block.name.name.as_str()
    {
        "ZeroOrderHold" => (Primitive::ZeroOrderHold, &["period"], &["u"]),
        "UniformNoise" => (Primitive::UniformNoise, &["low", "high", "period"], &[]),
        "GaussianNoise" => (Primitive::GaussianNoise, &["mean", "sd", "period"], &[]),
        _ => return Err("has no implementation".to_string()),
    };
    let names = |kind: LocalKind| -> Vec<&str> {
        block
            .locals
            .iter()
            .filter(|local| local.kind == kind)
            .map(|local| local.name.name.as_str())
            .collect()
    };
    let declared = (
        names(LocalKind::Param),
        names(LocalKind::Input),
        names(LocalKind::Output),
    );
    if declared.0 != params || declared.1 != inputs || declared.2 != ["y"] {
        return Err(format!(
            "does not declare the primitive's interface: params {}, inputs {}, output y",
            list(params),
            list(inputs)
        ));
    }
    Ok(primitive)
}

fn list(names: &[&str]) -> String {
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}
