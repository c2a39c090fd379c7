//! Equations and their order: every let, output, derivative, driven input and `warn
//! when` condition of every node becomes a flat equation on its slots (undriven inputs
//! take root arguments or defaults), the filters' equations are added, the modes are
//! frozen (`super::super::modes`), and the equations are ordered once, with the initial
//! values interleaved at t0.
//!
//! In: nodes with their slots. Out: the [`FlatModel`]. It must not fold params (the tree
//! walk did) or decide anything about the run (the plan does).

use std::collections::{HashMap, HashSet};

use super::Lowering;
use crate::base::Span;
use crate::check::types::Shape;
use crate::elab::flat::{
    FlatEquation, FlatExpr, FlatModel, FlatSignal, FlatWarning, Origin, SlotRange,
};
use crate::resolve::hir;

impl<'p> Lowering<'p> {
    pub(super) fn equations(&mut self, root: &hir::Instance) -> FlatModel {
        let mut equations: Vec<FlatEquation> = Vec::new();
        let mut initial: Vec<FlatEquation> = Vec::new();
        let mut states = Vec::new();
        let mut signals = Vec::new();
        // States fill slots 0..n (allocated first); their derivatives n..2n.
        let state_total: u32 = (0..self.nodes.len())
            .flat_map(|node| {
                let block = self.program.block(self.nodes[node].block);
                block
                    .locals
                    .iter()
                    .enumerate()
                    .filter(|(_, local)| local.kind == hir::LocalKind::State)
                    .map(move |(index, _)| (node, index))
                    .collect::<Vec<_>>()
            })
            .filter_map(|(node, index)| {
                self.nodes[node].slots[index].map(|slots| slots.len() as u32)
            })
            .sum::<u32>()
            + self
                .nodes
                .iter()
                .filter_map(|node| node.filter.as_ref())
                .map(|(canonical, _)| canonical.order() as u32)
                .sum::<u32>();
        let mut driven: HashSet<(usize, hir::LocalId)> = HashSet::new();
        // `warn when` conditions, given their slots once the signals have theirs.
        let mut pending_warnings: Vec<(FlatWarning, FlatExpr)> = Vec::new();
        for node in 0..self.nodes.len() {
            let block = self.program.block(self.nodes[node].block);
            let path = self.nodes[node].path.clone();
            let origin = |what: String, span: Span| Origin {
                instance: path.clone(),
                what,
                span,
            };
            for (index, local) in block.locals.iter().enumerate() {
                let local_id = hir::LocalId(index as u32);
                let Some(slots) = self.nodes[node].slots[index] else {
                    continue;
                };
                let signal = FlatSignal {
                    path: format!("{path}.{}", local.name.name),
                    slots,
                    unit: self.signal_unit(node, local_id),
                    span: local.name.span,
                };
                match local.kind {
                    hir::LocalKind::State => {
                        states.push(signal.clone());
                        if let Some(value) = &local.value
                            && let Some(expr) = self.required(value, node)
                        {
                            initial.push(FlatEquation {
                                target: slots,
                                expr,
                                origin: origin(format!("initial {}", local.name.name), local.span),
                            });
                        }
                    }
                    hir::LocalKind::Let => {
                        if let Some(value) = &local.value
                            && let Some(expr) = self.required(value, node)
                        {
                            equations.push(FlatEquation {
                                target: slots,
                                expr,
                                origin: origin(local.name.name.clone(), local.span),
                            });
                        }
                    }
                    _ => {}
                }
                signals.push(signal);
            }
            if block.native && crate::elab::native_fn::known(&block.name.name) {
                self.native_equations(node, &mut equations);
            }
            for equation in &block.equations {
                let Some(expr) = self.required(&equation.value, node) else {
                    continue;
                };
                match &equation.target {
                    hir::Target::Warn(message) => {
                        let warning = FlatWarning {
                            slot: 0,
                            message: message.clone(),
                            origin: origin("warn when".to_string(), equation.span),
                        };
                        pending_warnings.push((warning, expr));
                    }
                    hir::Target::Output(local) => {
                        if let Some(slots) = self.nodes[node].slots[local.index()] {
                            equations.push(FlatEquation {
                                target: slots,
                                expr,
                                origin: origin(
                                    block.local(*local).name.name.clone(),
                                    equation.span,
                                ),
                            });
                        }
                    }
                    hir::Target::Der(local) => {
                        if let Some(slots) = self.nodes[node].slots[local.index()] {
                            let target = SlotRange {
                                start: slots.start + state_total,
                                shape: slots.shape,
                            };
                            equations.push(FlatEquation {
                                target,
                                expr,
                                origin: origin(
                                    format!("der {}", block.local(*local).name.name),
                                    equation.span,
                                ),
                            });
                        }
                    }
                    hir::Target::InstanceInput {
                        instance,
                        index,
                        port,
                        ..
                    } => {
                        let element = index
                            .as_deref()
                            .and_then(|index| self.index_value(index, node))
                            .map(|k| k.saturating_sub(1))
                            .unwrap_or(0);
                        let Some(&child) = self.nodes[node]
                            .children
                            .get(instance.index())
                            .and_then(|children| children.get(element))
                        else {
                            continue;
                        };
                        if let Some(slots) = self.nodes[child].slots[port.index()] {
                            driven.insert((child, *port));
                            let what = format!(
                                "{}.{}",
                                block.instances[instance.index()].name.name,
                                self.program
                                    .block(self.nodes[child].block)
                                    .local(*port)
                                    .name
                                    .name
                            );
                            equations.push(FlatEquation {
                                target: slots,
                                expr,
                                origin: origin(what, equation.span),
                            });
                        }
                    }
                }
            }
            // Instance arguments that drive inputs, per element.
            for (instance_index, instance) in block.instances.iter().enumerate() {
                let children = self.nodes[node]
                    .children
                    .get(instance_index)
                    .cloned()
                    .unwrap_or_default();
                // The loop values once per instance, not once per element.
                let values: Vec<f64> = instance
                    .array
                    .as_ref()
                    .map(|array| self.iterate(node, array))
                    .unwrap_or_default();
                for (position, child) in children.iter().enumerate() {
                    if let (Some(array), Some(value)) = (&instance.array, values.get(position)) {
                        self.set_loop_value(node, array.var, Some(*value));
                    }
                    for arg in &instance.args {
                        let Some(target) = arg.target else { continue };
                        if self
                            .program
                            .block(self.nodes[*child].block)
                            .local(target)
                            .kind
                            != hir::LocalKind::Input
                        {
                            continue;
                        }
                        let Some(expr) = self.required(&arg.value, node) else {
                            continue;
                        };
                        if let Some(slots) = self.nodes[*child].slots[target.index()] {
                            driven.insert((*child, target));
                            equations.push(FlatEquation {
                                target: slots,
                                expr,
                                origin: origin(
                                    format!("{}.{}", instance.name.name, arg.name.name),
                                    arg.value.span,
                                ),
                            });
                        }
                    }
                }
                if let Some(array) = &instance.array {
                    self.set_loop_value(node, array.var, None);
                }
            }
        }
        // Inputs not driven: root arguments, else defaults.
        for node in 0..self.nodes.len() {
            let block = self.program.block(self.nodes[node].block);
            for (index, local) in block.locals.iter().enumerate() {
                let local_id = hir::LocalId(index as u32);
                if local.kind != hir::LocalKind::Input || driven.contains(&(node, local_id)) {
                    continue;
                }
                let Some(slots) = self.nodes[node].slots[index] else {
                    continue;
                };
                let value = if node == 0 {
                    root.args
                        .iter()
                        .find(|arg| arg.target == Some(local_id))
                        .map(|arg| &arg.value)
                } else {
                    None
                };
                let expr = match value {
                    // A root argument names no locals: what does not fold (a call, a
                    // matrix literal) is lowered as an expression of the root node.
                    Some(value) => self
                        .constant_expr(value, None)
                        .or_else(|| self.expr(value, 0))
                        .and_then(|lowered| self.bounded(lowered, value.span)),
                    None => local
                        .value
                        .as_ref()
                        .and_then(|default| self.required(default, node)),
                };
                if let Some(expr) = expr {
                    equations.push(FlatEquation {
                        target: slots,
                        expr,
                        origin: Origin {
                            instance: self.nodes[node].path.clone(),
                            what: local.name.name.clone(),
                            span: local.span,
                        },
                    });
                }
            }
        }
        self.filter_equations(state_total, &mut equations, &mut initial, &mut states);
        let state_slots = slot_count_of(&states);
        let mut total = signals
            .iter()
            .map(|signal| signal.slots.start as usize + signal.slots.len())
            .max()
            .unwrap_or(0)
            .max(state_slots * 2);
        // Each warning's condition gets a slot after the signals.
        let mut warnings = Vec::with_capacity(pending_warnings.len());
        for (mut warning, expr) in pending_warnings {
            warning.slot = total as u32;
            total += 1;
            equations.push(FlatEquation {
                target: SlotRange {
                    start: warning.slot,
                    shape: Shape::Scalar,
                },
                expr,
                origin: warning.origin.clone(),
            });
            warnings.push(warning);
        }
        let mut equations = order(equations, state_slots * 2);
        let modes =
            crate::elab::modes::freeze(&mut equations, &mut initial, state_slots, &mut total);
        let (equations, initial, initial_order) = initial_order(equations, initial, state_slots);
        FlatModel {
            slot_count: total,
            state_count: state_slots,
            states,
            equations,
            initial,
            initial_order,
            signals,
            warnings,
            modes,
        }
    }
}

pub(super) fn slot_count_of(states: &[FlatSignal]) -> usize {
    states.iter().map(|state| state.slots.len()).sum()
}

/// Order equations so that each comes after those writing what it reads (slots below
/// `given` — states and derivatives — are inputs to the step, not dependencies).
pub(super) fn order(equations: Vec<FlatEquation>, given: usize) -> Vec<FlatEquation> {
    let mut writer: HashMap<usize, usize> = HashMap::new();
    for (index, equation) in equations.iter().enumerate() {
        for slot in equation.target.range() {
            writer.insert(slot, index);
        }
    }
    let successors: Vec<Vec<usize>> = equations
        .iter()
        .map(|equation| {
            let mut ranges = Vec::new();
            crate::elab::flat::reads(&equation.expr, &mut ranges);
            let mut deps: Vec<usize> = ranges
                .iter()
                .flat_map(|range| range.range())
                .filter(|slot| *slot >= given)
                .filter_map(|slot| writer.get(&slot).copied())
                .collect();
            deps.sort_unstable();
            deps.dedup();
            deps
        })
        .collect();
    let order = crate::check::dependency_order(&successors);
    let mut slots: Vec<Option<FlatEquation>> = equations.into_iter().map(Some).collect();
    order
        .into_iter()
        .filter_map(|index| slots[index].take())
        .collect()
}

/// At t0 the initial values and the algebraic equations interleave: an initial value may
/// read inputs, and the equations read states.
pub(super) fn initial_order(
    equations: Vec<FlatEquation>,
    initial: Vec<FlatEquation>,
    state_slots: usize,
) -> (
    Vec<FlatEquation>,
    Vec<FlatEquation>,
    Vec<Result<usize, usize>>,
) {
    let mut writer: HashMap<usize, Result<usize, usize>> = HashMap::new();
    for (index, equation) in equations.iter().enumerate() {
        for slot in equation.target.range() {
            writer.insert(slot, Ok(index));
        }
    }
    for (index, equation) in initial.iter().enumerate() {
        for slot in equation.target.range() {
            writer.insert(slot, Err(index));
        }
    }
    let items: Vec<Result<usize, usize>> = (0..equations.len())
        .map(Ok)
        .chain((0..initial.len()).map(Err))
        .collect();
    let position = |item: Result<usize, usize>| match item {
        Ok(index) => index,
        Err(index) => equations.len() + index,
    };
    let successors: Vec<Vec<usize>> = items
        .iter()
        .map(|item| {
            let expr = match item {
                Ok(index) => &equations[*index].expr,
                Err(index) => &initial[*index].expr,
            };
            let mut ranges = Vec::new();
            crate::elab::flat::reads(expr, &mut ranges);
            let mut deps: Vec<usize> = ranges
                .iter()
                .flat_map(|range| range.range())
                .filter(|slot| *slot < state_slots || *slot >= 2 * state_slots)
                .filter_map(|slot| writer.get(&slot).copied().map(position))
                .collect();
            deps.sort_unstable();
            deps.dedup();
            deps
        })
        .collect();
    let order = crate::check::dependency_order(&successors)
        .into_iter()
        .map(|index| items[index])
        .collect();
    (equations, initial, order)
}
