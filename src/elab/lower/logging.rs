//! Logging: the columns of a `log` or `record` entry — one per scalar component, named
//! `path.x`, `path[i]` or `path[i,j]`, with the unit shown in the header and the scale
//! that converts the slot's SI value to it.
//!
//! In: a study's log entry, after the slots are allocated. Out: [`LogColumn`]s. It must
//! not add equations or slots: a logged signal is read where it already is.

use super::Lowering;
use crate::check::types::{Shape, read_unit};
use crate::elab::plan::LogColumn;
use crate::resolve::hir;
use crate::syntax::ast;

impl<'p> Lowering<'p> {
    pub(super) fn columns(&mut self, entry: &hir::LogEntry, columns: &mut Vec<LogColumn>) {
        let hir::ExprKind::Path(path) = &entry.path.kind else {
            return;
        };
        let Some((slots, offset)) = self.path_slots(path) else {
            return;
        };
        let base = entry
            .alias
            .as_ref()
            .map(|alias| alias.name.clone())
            .unwrap_or_else(|| path.text.clone());
        let (unit_text, scale) = match &entry.unit {
            Some(unit) => (
                unit.factors
                    .iter()
                    .map(|f| f.name.name.clone())
                    .collect::<Vec<_>>()
                    .join("*"),
                read_unit(unit, &[], &mut Vec::new())
                    .map(|read| read.scale)
                    .unwrap_or(1.0),
            ),
            None => {
                let node = self.node_of(path);
                let unit = node
                    .zip(path.signal)
                    .map(|(node, (_, local))| self.signal_unit(node, local))
                    .unwrap_or_default();
                (unit, 1.0)
            }
        };
        let unit_text = match &entry.unit {
            Some(unit) => unit_source(unit).unwrap_or(unit_text),
            None => unit_text,
        };
        if let Some(offset) = offset {
            columns.push(LogColumn {
                name: base,
                unit: unit_text,
                scale,
                slot: slots.start as usize + offset as usize,
            });
            return;
        }
        let names = component_names(slots.shape);
        for (index, suffix) in names.iter().enumerate() {
            columns.push(LogColumn {
                name: format!("{base}{suffix}"),
                unit: unit_text.clone(),
                scale,
                slot: slots.start as usize + index,
            });
        }
    }
}

/// A unit as written, for column headers.
pub(super) fn unit_source(unit: &ast::UnitExpr) -> Option<String> {
    let mut positive = Vec::new();
    let mut negative = Vec::new();
    for factor in &unit.factors {
        let power = |num: i64, den: i64| {
            if den == 1 && num == 1 {
                String::new()
            } else if den == 1 {
                format!("^{num}")
            } else {
                format!("^({num}/{den})")
            }
        };
        if factor.exp_num < 0 {
            negative.push(format!(
                "{}{}",
                factor.name.name,
                power(-factor.exp_num, factor.exp_den)
            ));
        } else {
            positive.push(format!(
                "{}{}",
                factor.name.name,
                power(factor.exp_num, factor.exp_den)
            ));
        }
    }
    let top = if positive.is_empty() {
        "1".to_string()
    } else {
        positive.join("*")
    };
    Some(match negative.len() {
        0 => top,
        1 => format!("{top}/{}", negative[0]),
        _ => format!("{top}/({})", negative.join("*")),
    })
}

/// Column suffixes of a value: `.x .y .z` for vec3, `.x .y .z .w` for quaternions,
/// `[i]` for other vectors, `[i,j]` for matrices.
pub(super) fn component_names(shape: Shape) -> Vec<String> {
    match shape {
        Shape::Scalar | Shape::Bool | Shape::Str => vec![String::new()],
        Shape::Vector(2) => vec![".x".into(), ".y".into()],
        Shape::Vector(3) => vec![".x".into(), ".y".into(), ".z".into()],
        Shape::Quat => vec![".x".into(), ".y".into(), ".z".into(), ".w".into()],
        Shape::Vector(n) => (1..=n).map(|i| format!("[{i}]")).collect(),
        Shape::Matrix(r, c) => (1..=r)
            .flat_map(|i| (1..=c).map(move |j| format!("[{i},{j}]")))
            .collect(),
    }
}
