//! Ports of native primitives whose length follows a param: the multiple-input,
//! multiple-output state space (`core::StateSpaceMimo`, `fcs::FcsStateSpaceFilterMimo`)
//! has an input `u: vec<U>` as long as B has columns and an output `y: vec<Y>` as long as
//! C has rows, as Simulink's State-Space block sizes its ports from its matrices.
//!
//! In: a native block's name, a port's name and the shape of a param's value. Out: the
//! port's shape. The checker sizes each instance's ports with it (from the static shapes of
//! the instance's arguments) and the elaborator with the same rule (from the folded
//! values), so both agree; no other port may be declared without a size.

use super::types::Shape;

/// Which extent of a param's value gives a port's length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Extent {
    /// The number of rows (a vector is one row).
    Rows,
    /// The number of columns (a vector's length).
    Columns,
}

/// The native blocks that are the multiple-input, multiple-output state space.
pub const MIMO_STATE_SPACE: &[&str] = &["StateSpaceMimo", "FcsStateSpaceFilterMimo"];

/// For an unsized port of a native block: the param whose value sizes it, and how.
pub fn sizing_param(block: &str, port: &str) -> Option<(&'static str, Extent)> {
    if !MIMO_STATE_SPACE.contains(&block) {
        return None;
    }
    match port {
        "u" => Some(("b", Extent::Columns)),
        "y" => Some(("c", Extent::Rows)),
        _ => None,
    }
}

/// Rows and columns of a param's value read as a matrix: a vector is one row (as MATLAB
/// reads `[1, 2]`), a scalar 1×1; `None` for other shapes.
pub fn matrix_extents(shape: Shape) -> Option<(u32, u32)> {
    match shape {
        Shape::Scalar => Some((1, 1)),
        Shape::Vector(n) if n > 0 => Some((1, n)),
        Shape::Matrix(rows, columns) => Some((rows, columns)),
        _ => None,
    }
}

/// The shape of a port sized by `extent` of a param value of shape `param`: a vector of
/// that length (`None` when the value is not a matrix, a vector or a scalar).
pub fn port_shape(param: Shape, extent: Extent) -> Option<Shape> {
    let (rows, columns) = matrix_extents(param)?;
    let length = match extent {
        Extent::Rows => rows,
        Extent::Columns => columns,
    };
    (length > 0).then_some(Shape::Vector(length))
}
