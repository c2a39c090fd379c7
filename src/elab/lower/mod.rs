//! Lowering a checked sim to a flat model, one file per phase: the instance-tree walk
//! (`tree.rs`: params folded, arrays expanded, one node per instance), the slots
//! (`slots.rs`: states first, then their derivatives, then the rest, with their units),
//! the equations and their order (`equations.rs`), the native instances
//! (`native_instances.rs`: filters, held values, lookups), expressions (`expr.rs`) and the
//! logged columns (`logging.rs`). Each adds an `impl` to the one [`Lowering`] they share.
//!
//! In: a `hir::Program`, its `Checked` types and a sim (with [`Overrides`]). Out:
//! [`Elaborated`], the [`FlatModel`] and its [`RunPlan`], or the diagnostics of what could
//! not be lowered. It must not know about closures or integrators, read files, or
//! evaluate a signal.

mod equations;
mod expr;
mod logging;
mod native_instances;
mod slots;
mod tree;

use std::collections::HashMap;

use super::plan::{Overrides, RunPlan};
use crate::base::{Code, Diagnostic, Span};
use crate::check::Checked;
use crate::check::consteval::{self, ConstEnv};
use crate::check::types::{Shape, Ty};
use crate::elab::flat::{
    DiscreteKind, DiscreteUpdate, FlatEquation, FlatExpr, FlatMode, FlatModel, Origin, SlotRange,
};
use crate::resolve::hir;
use crate::syntax::ast;

/// Most instances elaborated.
const MAX_NODES: usize = 1_000_000;

/// Deepest flat expression elaborated. A run of one precedence level is one flat `Chain`
/// in the source but becomes nested binary operations here, as deep as the run is long,
/// and the evaluators walk them recursively: beyond this, elaboration reports E-level
/// `LimitExceeded` at the expression rather than let a later stage overflow its stack.
/// Measured (release): elaboration and both evaluators survive 3 000 levels on a 2 MB
/// thread stack and overflow at 4 000, so this keeps a margin of about three on the 8 MB
/// that `blk run` and the `mc` workers have (`tests/it/elab_depth.rs`).
const MAX_FLAT_DEPTH: usize = 4_096;

#[derive(Clone, Debug, PartialEq)]
pub struct Elaborated {
    /// The flat model.
    pub model: FlatModel,
    /// Settings and logging.
    pub plan: RunPlan,
}

struct Node {
    block: hir::BlockId,
    path: String,
    /// Param values (constant flat expressions), by local index.
    params: Vec<Option<FlatExpr>>,
    /// Loop variable values.
    loop_values: HashMap<hir::LocalId, f64>,
    /// What folding knows of each local (by index): a loop variable's value, else a param's
    /// folded scalar or vector. Kept in step with `params` and `loop_values` by
    /// `set_param` and `set_loop_value`, so that folding does not rebuild it for every
    /// expression (quadratic in a block with many locals and instances).
    values: Vec<Option<consteval::Value>>,
    /// Slots of the block's signals, by local index.
    slots: Vec<Option<SlotRange>>,
    /// Children per instance (one for a single instance, n for an array).
    children: Vec<Vec<usize>>,
    /// The node that instantiates this one.
    parent: Option<usize>,
    /// The instance statement in the parent's block that made this node (0 for the sim's
    /// model): kept, so that finding it does not scan the parent's children.
    instance: usize,
    /// A transfer-function primitive: its form and its state slots.
    filter: Option<(crate::elab::native::LinearFilter, SlotRange)>,
}

struct Lowering<'p> {
    program: &'p hir::Program,
    checked: &'p Checked,
    overrides: &'p Overrides,
    nodes: Vec<Node>,
    diagnostics: Vec<Diagnostic>,
}

/// Elaborate a sim.
pub fn elaborate(
    program: &hir::Program,
    checked: &Checked,
    sim: hir::StudyId,
) -> Result<Elaborated, Vec<Diagnostic>> {
    elaborate_with(program, checked, sim, &Overrides::new(), &[])
}

/// Elaborate a sim with some params overridden (`--set`, a dispersion's draws) and extra
/// signals to record at the end of the run (a dispersion's `record`).
pub fn elaborate_with(
    program: &hir::Program,
    checked: &Checked,
    sim: hir::StudyId,
    overrides: &Overrides,
    records: &[hir::LogEntry],
) -> Result<Elaborated, Vec<Diagnostic>> {
    let study = &program.studies[sim.index()];
    let fail = |message: &str, span: Span| {
        vec![Diagnostic::new(
            Code::MissingSetting,
            message.to_string(),
            span,
            "here",
        )]
    };
    if study.kind != ast::StudyKind::Sim {
        return Err(fail("not a sim", study.name.span));
    }
    let mut model_instance = None;
    let mut settings: HashMap<&str, &hir::Expr> = HashMap::new();
    let mut stop_when = None;
    let mut logs: Vec<(&hir::LogEntry, Option<&hir::Expr>)> = Vec::new();
    for stmt in &study.stmts {
        match stmt {
            hir::StudyStmt::Setting { key, value, .. } => {
                if let (true, hir::ExprKind::Model(instance)) = (key.name == "model", &value.kind) {
                    model_instance = Some(instance.as_ref());
                }
                settings.insert(key.name.as_str(), value);
            }
            hir::StudyStmt::When { cond, .. } => stop_when = Some(cond),
            hir::StudyStmt::Directive { entries, every, .. } => {
                logs.extend(entries.iter().map(|entry| (entry, every.as_ref())))
            }
            hir::StudyStmt::Vary { .. } => {}
        }
    }
    let Some(instance) = model_instance else {
        return Err(fail("the sim has no model", study.name.span));
    };
    let Some(root_block) = instance.block else {
        return Err(fail("the model's block is unknown", instance.span));
    };
    let mut lowering = Lowering {
        program,
        checked,
        overrides,
        nodes: Vec::new(),
        diagnostics: Vec::new(),
    };
    let root_args = lowering.root_args(instance, root_block);
    lowering.build(root_block, "model".to_string(), &root_args, None, 0);
    if !lowering.diagnostics.is_empty() {
        return Err(lowering.diagnostics);
    }
    let mut slot_count = 0u32;
    lowering.allocate(&mut slot_count);
    let model = lowering.equations(instance);
    let constant = |name: &str, default: f64| -> f64 {
        settings
            .get(name)
            .and_then(|value| {
                consteval::eval(
                    value,
                    ConstEnv {
                        program,
                        block: None,
                        locals: None,
                    },
                )
            })
            .and_then(|value| value.scalar())
            .unwrap_or(default)
    };
    let solver = match settings.get("solver").map(|value| &value.kind) {
        Some(hir::ExprKind::Apply { name, args }) => {
            let values = args
                .iter()
                .filter_map(|(name, value)| {
                    Some((
                        name.as_ref()?.name.clone(),
                        consteval::eval(
                            value,
                            ConstEnv {
                                program,
                                block: None,
                                locals: None,
                            },
                        )?
                        .scalar()?,
                    ))
                })
                .collect();
            (name.name.clone(), values)
        }
        _ => return Err(fail("the sim has no solver", study.name.span)),
    };
    let mut columns = Vec::new();
    for (entry, _) in &logs {
        lowering.columns(entry, &mut columns);
    }
    let mut recorded = Vec::new();
    for entry in records {
        lowering.columns(entry, &mut recorded);
    }
    let every = logs
        .iter()
        .find_map(|(_, every)| *every)
        .and_then(|every| {
            consteval::eval(
                every,
                ConstEnv {
                    program,
                    block: None,
                    locals: None,
                },
            )
        })
        .and_then(|v| v.scalar());
    let mut model = model;
    let stop_when = match stop_when.map(|cond| &cond.kind) {
        Some(hir::ExprKind::Compare { op, lhs, rhs }) => {
            let lhs = lowering
                .expr(lhs, 0)
                .and_then(|lowered| lowering.bounded(lowered, lhs.span));
            let rhs = lowering
                .expr(rhs, 0)
                .and_then(|lowered| lowering.bounded(lowered, rhs.span));
            let (Some(lhs), Some(rhs)) = (lhs, rhs) else {
                return Err(lowering.diagnostics);
            };
            let slot = model.slot_count;
            model.slot_count += 1;
            let origin = Origin {
                instance: "sim".to_string(),
                what: "stop when".to_string(),
                span: study.span,
            };
            model.equations.push(FlatEquation {
                target: SlotRange {
                    start: slot as u32,
                    shape: Shape::Scalar,
                },
                expr: FlatExpr::Binary(ast::BinOp::Sub, Box::new(lhs), Box::new(rhs)),
                origin,
            });
            let rising = matches!(op, ast::BinOp::Gt | ast::BinOp::Ge);
            Some((slot, rising))
        }
        Some(_) => {
            let span = stop_when.map(|cond| cond.span).unwrap_or(study.span);
            return Err(vec![
                Diagnostic::new(
                    Code::InvalidArgument,
                    "`stop when` runs on a comparison in this version",
                    span,
                    "not a comparison",
                )
                .with_help("write `stop when model.h < 0 m`"),
            ]);
        }
        None => None,
    };
    let discrete = lowering.discrete_updates();
    if !lowering.diagnostics.is_empty() {
        return Err(lowering.diagnostics);
    }
    let plan = RunPlan {
        solver,
        start: constant("start", 0.0),
        stop: constant("stop", 0.0),
        stop_when,
        every,
        columns,
        seed: constant("seed", 0.0) as u64,
        unit_quaternions: model
            .states
            .iter()
            .filter(|state| state.slots.shape == Shape::Quat)
            .map(|state| state.slots.start as usize)
            .collect(),
        records: recorded,
        discrete: discrete
            .into_iter()
            .chain(model.modes.iter().map(mode_update))
            .collect(),
        stream: 0,
        warnings: model.warnings.clone(),
    };
    Ok(Elaborated { model, plan })
}

/// The held update that renews a mode after every accepted major step.
fn mode_update(mode: &FlatMode) -> DiscreteUpdate {
    let slot = |start: u32, shape: Shape| SlotRange { start, shape };
    DiscreteUpdate {
        target: slot(mode.slot, Shape::Bool),
        kind: DiscreteKind::Mode {
            cond: slot(mode.cond, Shape::Bool),
            switching: slot(mode.switching, Shape::Scalar),
        },
        period: 0.0,
        origin: mode.origin.clone(),
    }
}

/// The unit text (as log columns show it) of each param path of a sim's model, `""` when
/// dimensionless or unknown.
pub fn param_units(
    program: &hir::Program,
    checked: &Checked,
    sim: hir::StudyId,
    paths: &[&hir::SignalPath],
) -> Vec<String> {
    let study = &program.studies[sim.index()];
    let instance = study.stmts.iter().find_map(|stmt| match stmt {
        hir::StudyStmt::Setting { key, value, .. } if key.name == "model" => match &value.kind {
            hir::ExprKind::Model(instance) => Some(instance.as_ref()),
            _ => None,
        },
        _ => None,
    });
    let overrides = Overrides::new();
    let mut lowering = Lowering {
        program,
        checked,
        overrides: &overrides,
        nodes: Vec::new(),
        diagnostics: Vec::new(),
    };
    if let Some((instance, root_block)) = instance.and_then(|i| Some((i, i.block?))) {
        let root_args = lowering.root_args(instance, root_block);
        lowering.build(root_block, "model".to_string(), &root_args, None, 0);
    }
    paths
        .iter()
        .map(|path| {
            lowering
                .node_of(path)
                .zip(path.signal)
                .filter(|(node, _)| *node < lowering.nodes.len())
                .map(|(node, (_, local))| lowering.signal_unit(node, local))
                .unwrap_or_default()
        })
        .collect()
}

impl<'p> Lowering<'p> {
    fn ty(&self, block: hir::BlockId, local: hir::LocalId) -> Option<&Ty> {
        self.checked
            .block_types
            .get(block.index())?
            .locals
            .get(local.index())?
            .as_ref()
    }
}
