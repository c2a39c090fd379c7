//! The instance-tree walk: one [`Node`] per instance from the sim's model down, params
//! folded (overrides, then arguments, then defaults), instance arrays expanded with their
//! loop values; and the way back from a node to the instance statement that made it, and
//! from a study path to its node.
//!
//! In: the program and the root instance's arguments. Out: `Lowering::nodes`, diagnostics
//! for a tree too large or a native block with no primitive. It must not allocate slots or
//! lower equations (that needs every node first).

use std::collections::HashMap;

use super::expr::constant_shape;
use super::{Lowering, MAX_NODES, Node};
use crate::base::{Code, Diagnostic};
use crate::check::consteval::{self, ConstEnv, Value};
use crate::check::types::Shape;
use crate::elab::flat::FlatExpr;
use crate::resolve::hir;

impl<'p> Lowering<'p> {
    /// The arguments of a sim's model instance as flat expressions. What constant folding
    /// cannot reduce to a number or a vector (a call such as `diag(…)` or `quat_xyzw(…)`,
    /// a matrix literal) is lowered like any expression, in a scratch node of the root
    /// block that is dropped again: the arguments name no locals, so the node only lends
    /// its block. (Dropping such an argument would silently leave the param at its
    /// default.)
    pub(super) fn root_args(
        &mut self,
        instance: &hir::Instance,
        root_block: hir::BlockId,
    ) -> Vec<(hir::LocalId, FlatExpr)> {
        let scratch = self.nodes.len();
        let locals = self.program.block(root_block).locals.len();
        self.nodes.push(Node {
            block: root_block,
            path: "model".to_string(),
            params: vec![None; locals],
            loop_values: HashMap::new(),
            values: vec![None; locals],
            slots: vec![None; locals],
            children: Vec::new(),
            parent: None,
            instance: 0,
            filter: None,
        });
        let args = instance
            .args
            .iter()
            .filter_map(|arg| {
                let value = match self.constant_expr(&arg.value, None) {
                    Some(value) => value,
                    None => self.expr(&arg.value, scratch)?,
                };
                Some((arg.target?, value))
            })
            .collect();
        self.nodes.truncate(scratch);
        args
    }

    /// Known scalar/vector values of a node's params and loop variables, for folding, by
    /// local index.
    pub(super) fn param_values(&self, node: usize) -> &[Option<Value>] {
        &self.nodes[node].values
    }

    /// Set a node's param (by local index), and what folding knows of it.
    pub(super) fn set_param(&mut self, node: usize, index: usize, value: Option<FlatExpr>) {
        self.nodes[node].params[index] = value;
        self.refresh_value(node, index);
    }

    /// Set (`Some`) or clear a node's loop variable, and what folding knows of it.
    pub(super) fn set_loop_value(&mut self, node: usize, var: hir::LocalId, value: Option<f64>) {
        match value {
            Some(value) => self.nodes[node].loop_values.insert(var, value),
            None => self.nodes[node].loop_values.remove(&var),
        };
        self.refresh_value(node, var.index());
    }

    /// Recompute `Node::values[index]`: the loop variable's value, else the param's folded
    /// scalar or vector.
    fn refresh_value(&mut self, node: usize, index: usize) {
        let this = &self.nodes[node];
        let known = match this.loop_values.get(&hir::LocalId(index as u32)) {
            Some(value) => Some(Value::Scalar(*value)),
            None => match this.params.get(index) {
                Some(Some(FlatExpr::Const(values, Shape::Scalar))) => {
                    values.first().map(|v| Value::Scalar(*v))
                }
                Some(Some(FlatExpr::Const(values, Shape::Vector(_)))) => {
                    Some(Value::Vector(values.clone()))
                }
                _ => None,
            },
        };
        if let Some(slot) = self.nodes[node].values.get_mut(index) {
            *slot = known;
        }
    }

    pub(super) fn build(
        &mut self,
        block_id: hir::BlockId,
        path: String,
        args: &[(hir::LocalId, FlatExpr)],
        parent: Option<(usize, usize)>,
        depth: usize,
    ) -> usize {
        let block = self.program.block(block_id);
        let id = self.nodes.len();
        self.nodes.push(Node {
            block: block_id,
            path,
            params: vec![None; block.locals.len()],
            loop_values: HashMap::new(),
            values: vec![None; block.locals.len()],
            slots: vec![None; block.locals.len()],
            children: Vec::new(),
            parent: parent.map(|(parent, _)| parent),
            instance: parent.map_or(0, |(_, instance)| instance),
            filter: None,
        });
        if self.nodes.len() > MAX_NODES || depth > crate::check::MAX_DEPTH {
            self.diagnostics.push(Diagnostic::new(
                Code::LimitExceeded,
                "the model is too large to elaborate",
                block.span,
                "here",
            ));
            return id;
        }
        if block.native
            && !crate::elab::native_fn::known(&block.name.name)
            && let Err(message) = crate::elab::native::primitive(block)
        {
            self.diagnostics.push(
                Diagnostic::new(
                    Code::NativeBody,
                    format!("native block `{}` {message}", block.name.name),
                    block.name.span,
                    "no primitive behind it",
                )
                .with_help(crate::elab::native_fn::help()),
            );
        }
        // Params: arguments, else defaults, in declaration order (repeated so that a default
        // may use a param declared after it).
        for _ in 0..2 {
            for (index, local) in block.locals.iter().enumerate() {
                if local.kind != hir::LocalKind::Param || self.nodes[id].params[index].is_some() {
                    continue;
                }
                let key = format!("{}.{}", self.nodes[id].path, local.name.name);
                let shape = self
                    .ty(block_id, hir::LocalId(index as u32))
                    .map(|ty| ty.shape);
                if let (Some(values), Some(shape)) = (self.overrides.get(&key), shape)
                    && values.len() == shape.slot_count()
                {
                    self.set_param(id, index, Some(FlatExpr::Const(values.to_vec(), shape)));
                    continue;
                }
                let value = match args.iter().find(|(target, _)| target.index() == index) {
                    Some((_, value)) => Some(value.clone()),
                    None => local
                        .value
                        .as_ref()
                        .and_then(|default| self.constant_expr(default, Some(id))),
                };
                // An unsized native param (`vec<1>`, any length) takes an override's numbers,
                // in the shape of the value they replace when it has as many elements (a
                // matrix stays a matrix), else as a vector.
                if let (Some(values), Some(Shape::Vector(0))) = (self.overrides.get(&key), shape)
                    && !values.is_empty()
                {
                    let replaced = value.as_ref().and_then(constant_shape);
                    let shape = replaced
                        .filter(|shape| shape.slot_count() == values.len())
                        .unwrap_or(Shape::Vector(values.len() as u32));
                    self.set_param(id, index, Some(FlatExpr::Const(values.to_vec(), shape)));
                    continue;
                }
                let value = value.map(|value| match (value, shape) {
                    (FlatExpr::Const(values, _), Some(shape))
                        if values.len() == shape.slot_count() =>
                    {
                        FlatExpr::Const(values, shape)
                    }
                    (value, _) => value,
                });
                self.set_param(id, index, value);
            }
        }
        for (instance_index, instance) in block.instances.iter().enumerate() {
            let mut children = Vec::new();
            let Some(child_block) = instance.block else {
                self.nodes[id].children.push(children);
                continue;
            };
            let elements: Vec<Option<f64>> = match &instance.array {
                None => vec![None],
                Some(array) => self.iterate(id, array).into_iter().map(Some).collect(),
            };
            for (position, element) in elements.into_iter().enumerate() {
                if let (Some(array), Some(value)) = (&instance.array, element) {
                    self.set_loop_value(id, array.var, Some(value));
                }
                let child_args: Vec<(hir::LocalId, FlatExpr)> = instance
                    .args
                    .iter()
                    .filter(|arg| {
                        arg.target.is_some_and(|target| {
                            self.program.block(child_block).local(target).kind
                                == hir::LocalKind::Param
                        })
                    })
                    .filter_map(|arg| {
                        Some((arg.target?, self.constant_expr(&arg.value, Some(id))?))
                    })
                    .collect();
                let base = &self.nodes[id].path;
                let child_path = if instance.array.is_some() {
                    format!("{base}.{}[{}]", instance.name.name, position + 1)
                } else {
                    format!("{base}.{}", instance.name.name)
                };
                let child = self.build(
                    child_block,
                    child_path,
                    &child_args,
                    Some((id, instance_index)),
                    depth + 1,
                );
                children.push(child);
            }
            if let Some(array) = &instance.array {
                self.set_loop_value(id, array.var, None);
            }
            self.nodes[id].children.push(children);
        }
        id
    }

    pub(super) fn iterate(&mut self, node: usize, array: &hir::ArraySpec) -> Vec<f64> {
        let values = self.param_values(node);
        let env = ConstEnv {
            program: self.program,
            block: Some(self.nodes[node].block),
            locals: Some(values),
        };
        match &array.iter.kind {
            hir::ExprKind::Range { lo, hi } => match (
                consteval::eval(lo, env).and_then(|v| v.scalar()),
                consteval::eval(hi, env).and_then(|v| v.scalar()),
            ) {
                (Some(lo), Some(hi)) if hi >= lo && hi - lo < MAX_NODES as f64 => {
                    (0..=((hi - lo) as u64)).map(|k| lo + k as f64).collect()
                }
                _ => Vec::new(),
            },
            _ => match consteval::eval(&array.iter, env) {
                Some(Value::Vector(values)) => values,
                _ => Vec::new(),
            },
        }
    }

    /// The instance statement that made a node, in its parent's block (`None` for the
    /// sim's model).
    pub(super) fn instance_of(&self, node: usize) -> Option<&'p hir::Instance> {
        let program = self.program;
        let parent = self.nodes[node].parent?;
        program
            .block(self.nodes[parent].block)
            .instances
            .get(self.instance_index(node)?)
    }

    /// The index of the instance statement that made a node in its parent's block, once
    /// the parent has its children of that statement (`None` while they are being built,
    /// and for the sim's model). O(1): the node keeps it.
    pub(super) fn instance_index(&self, node: usize) -> Option<usize> {
        let parent = self.nodes[node].parent?;
        let instance = self.nodes[node].instance;
        (self.nodes[parent].children.len() > instance).then_some(instance)
    }

    pub(super) fn node_of(&self, path: &hir::SignalPath) -> Option<usize> {
        let mut node = 0usize;
        for step in &path.instances {
            let element = match &step.index {
                Some(index) => (consteval::eval(
                    index,
                    ConstEnv {
                        program: self.program,
                        block: None,
                        locals: None,
                    },
                )?
                .scalar()? as usize)
                    .checked_sub(1)?,
                None => 0,
            };
            node = *self
                .nodes
                .get(node)?
                .children
                .get(step.instance.index())?
                .get(element)?;
        }
        Some(node)
    }
}
