//! Slots: where each signal of each node lives in the one vector of scalars — the states
//! first (the declared ones, then those of the linear filters), their derivatives in the
//! same order after them, then inputs, outputs and lets — with the shape a sized port
//! takes from its primitive, and the unit each signal shows, made concrete along its
//! instance path.
//!
//! In: the nodes of the tree walk. Out: `Node::slots` and `Node::filter` filled, and unit
//! texts. It must not lower expressions or order anything.

use super::Lowering;
use crate::check::types::{Shape, show_unit};
use crate::elab::flat::SlotRange;
use crate::resolve::hir;

impl<'p> Lowering<'p> {
    pub(super) fn allocate(&mut self, slot_count: &mut u32) {
        let mut states = Vec::new();
        for node in 0..self.nodes.len() {
            let block = self.program.block(self.nodes[node].block);
            for (index, local) in block.locals.iter().enumerate() {
                if local.kind == hir::LocalKind::State {
                    states.push((node, index));
                }
            }
        }
        let place = |this: &mut Self, node: usize, index: usize, count: &mut u32| {
            let block = this.nodes[node].block;
            let Some(mut shape) = this
                .ty(block, hir::LocalId(index as u32))
                .map(|ty| ty.shape)
            else {
                return;
            };
            // A port that a primitive sizes from its params (`check::sized_ports`).
            if shape == Shape::Vector(0) {
                let Some(sized) = this.sized_port_shape(node, index) else {
                    return;
                };
                shape = sized;
            }
            this.nodes[node].slots[index] = Some(SlotRange {
                start: *count,
                shape,
            });
            *count += shape.slot_count() as u32;
        };
        for (node, index) in &states {
            place(self, *node, *index, slot_count);
        }
        // Then the states of transfer functions, their number set by their params.
        for node in 0..self.nodes.len() {
            if let Some(canonical) = self.linear_filter(node) {
                let n = canonical.order() as u32;
                let slots = SlotRange {
                    start: *slot_count,
                    shape: Shape::Vector(n),
                };
                if n > 0 {
                    *slot_count += n;
                }
                self.nodes[node].filter = Some((canonical, slots));
            }
        }
        // Derivatives follow the states in the same order.
        *slot_count *= 2;
        for node in 0..self.nodes.len() {
            let block = self.program.block(self.nodes[node].block);
            for (index, local) in block.locals.iter().enumerate() {
                if matches!(
                    local.kind,
                    hir::LocalKind::Input | hir::LocalKind::Output | hir::LocalKind::Let
                ) {
                    place(self, node, index, slot_count);
                }
            }
        }
    }

    /// The shape of a port that its primitive sizes from a param (`check::sized_ports`):
    /// the shape the checker gave the instance's port, which the parent's equations were
    /// checked against (for the sim's model itself, from the folded param).
    pub(super) fn sized_port_shape(&self, node: usize, index: usize) -> Option<Shape> {
        let block = self.program.block(self.nodes[node].block);
        let local = block.locals.get(index)?;
        let (param, extent) =
            crate::check::sized_ports::sizing_param(&block.name.name, &local.name.name)?;
        if let Some(parent) = self.nodes[node].parent {
            let position = self.instance_index(node)?;
            return self
                .checked
                .block_types
                .get(self.nodes[parent].block.index())?
                .port_shapes
                .get(&(hir::InstanceId(position as u32), hir::LocalId(index as u32)))
                .copied();
        }
        crate::check::sized_ports::port_shape(self.native_shape(node, param)?, extent)
    }

    pub(super) fn signal_unit(&self, node: usize, local: hir::LocalId) -> String {
        let Some(ty) = self.ty(self.nodes[node].block, local) else {
            return String::new();
        };
        let unit = self.resolved_unit(node, &ty.unit);
        let text = show_unit(&unit, &|_| "?".to_string());
        if text == "1" {
            String::new()
        } else {
            text.split(' ').next().unwrap_or("").to_string()
        }
    }

    /// A unit in terms of a node's unit parameters, made concrete along its path.
    pub(super) fn resolved_unit(
        &self,
        node: usize,
        unit: &crate::units::UnitTerm,
    ) -> crate::units::UnitTerm {
        // Walk up: each parent's instance_units give the child's unit params.
        let mut chain = Vec::new();
        let mut current = node;
        while let Some(parent) = self.nodes[current].parent {
            chain.push((parent, self.instance_index(current).unwrap_or(0)));
            current = parent;
        }
        let mut unit = unit.clone();
        for (parent, instance) in chain {
            let block = self.nodes[parent].block;
            let Some(terms) = self
                .checked
                .block_types
                .get(block.index())
                .and_then(|types| types.instance_units.get(instance))
            else {
                break;
            };
            unit = crate::check::infer::substitute_terms(&unit, terms).unwrap_or(unit);
        }
        unit
    }
}
