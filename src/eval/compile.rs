//! The closure compiler: a [`FlatModel`] becomes three lists of boxed closures over
//! one slot vector — the initial program, the derivative cone and the whole model.
//!
//! Steps:
//! 1. **Check** the model once: slots in range, each slot written by one equation, no
//!    equation writes a state, every equation reads only slots computed before it.
//! 2. **Lower** each expression into ops (one per vector/matrix operation or built-in call,
//!    never per scalar of a vector), with shapes resolved here. Ops whose operands are all
//!    constant are folded (by running the op's own closure, so folding gives the run-time
//!    bits); identical ops are hash-consed across equations (a common subexpression is
//!    computed once); `v.x`, `m[2]` and the like are views, not ops; `transpose(m) * v` is
//!    one op.
//! 3. **Lay out** the slots: the model's, then the time, temporaries, constants, the
//!    ops' working slots and a last slot for a fault's value. The last op of an equation
//!    writes straight into the equation's target, and a part of a vector or matrix literal
//!    straight into its place in the literal (no copies); constant parts of literals and
//!    constant equations are stored once, when the model is built.
//! 4. **Emit** the programs: each op is one closure; slot indices are checked against the
//!    slot vector here, once.
//!
//! `if`, `and` and `or` evaluate lazily, as in the oracle: an op that can fault and is only
//! needed by one branch runs only when that branch is taken (a guard step skips it).
//! Ops that cannot fault are evaluated eagerly wherever that saves work or code: the result
//! of an untaken branch is unused, so the difference cannot be seen.

/// The compiler's maps (common subexpressions, constants): keyed by small integers and
/// short vectors, built once per model and never exposed to input an attacker picks, so a
/// fast fixed hash (foldhash) instead of the default SipHash, which was a fifth of the
/// start-up of a 1 000-satellite constellation.
type HashMap<K, V> = std::collections::HashMap<K, V, foldhash::fast::FixedState>;

use super::closures;
use super::kernels::{self, FaultCode, PowPlan};
use super::ops::{BinFn, Closure, Kind, MapFn, Stop, Wiring};
use super::tape::{self, Micro};
use super::{
    BuildError, Evaluator, Fault, check_derivatives, derivative_cone, derivative_owners,
    wrong_length,
};
use crate::check::types::Shape;
use crate::elab::flat::{FlatExpr, FlatModel, Origin};
use crate::resolve::Builtin;
use crate::syntax::ast::{BinOp, UnaryOp};

/// The compiled evaluator (see the module docs).
pub struct CompiledModel {
    model: FlatModel,
    slots: Vec<f64>,
    time_slot: usize,
    initial: Program,
    all: Program,
    cone: Program,
    /// What can fault outside the cone, with what it needs (see [`Evaluator::watch`]).
    watch: Program,
    owners: Vec<Option<usize>>,
    stats: CompileStats,
    /// The lowered constants, for the listing.
    consts: Vec<Vec<f64>>,
}

/// Counts that describe a compiled model, for tests, benchmarks and `--stats`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CompileStats {
    /// Distinct ops after folding and common-subexpression sharing.
    pub ops: usize,
    /// Closures called per derivative evaluation when no branch is skipped (guards count).
    pub derivative_steps: usize,
    /// Ops run per derivative evaluation (a tape's micro-ops counted one by one).
    pub derivative_ops: usize,
    /// Dispatches per derivative evaluation: closures and a tape's micro-ops once fused
    /// (`fuse.rs`), a batch counting one per op of its body.
    pub derivative_dispatches: usize,
    /// Closures of the whole model (`evaluate_all`).
    pub all_steps: usize,
    /// Ops of the whole model (a tape's micro-ops counted one by one).
    pub all_ops: usize,
    /// Closures run after an accepted step that is not logged ([`Evaluator::watch`]).
    pub watch_steps: usize,
    /// Closures of the initial program.
    pub initial_steps: usize,
    /// Guard steps among `all_steps`.
    pub guards: usize,
    /// Temporary slots.
    pub temporaries: usize,
    /// Constant slots.
    pub constants: usize,
    /// Length of the whole slot vector.
    pub total_slots: usize,
}

/// Compile a flat model. Fails only on an inconsistent model (see [`BuildError`]).
pub fn compile(model: &FlatModel) -> Result<CompiledModel, BuildError> {
    validate(model)?;
    let mut lowerer = Lowerer::new(model);
    let mut main_roots = Vec::with_capacity(model.equations.len());
    for equation in &model.equations {
        lowerer.origin = Some(&equation.origin);
        let value = lowerer.lower(&equation.expr)?;
        lowerer.check_target(value, equation.target.len())?;
        if let Loc::Const(c) = value.loc {
            // Later readers of a constant equation's slots see the constant (and fold).
            for (offset, slot) in equation.target.range().enumerate() {
                lowerer.const_slots.insert(slot as u32, (c, offset as u32));
            }
        }
        main_roots.push(value);
    }
    let mut initial_roots = Vec::with_capacity(model.initial.len());
    for equation in &model.initial {
        lowerer.origin = Some(&equation.origin);
        let value = lowerer.lower(&equation.expr)?;
        lowerer.check_target(value, equation.target.len())?;
        initial_roots.push(value);
    }
    let layout = Layout::new(&lowerer, &main_roots, &initial_roots)?;

    let cone = derivative_cone(model);
    let all_items: Vec<Item> = (0..model.equations.len()).map(Item::Main).collect();
    let cone_items: Vec<Item> = (0..model.equations.len())
        .filter(|i| cone[*i])
        .map(Item::Main)
        .collect();
    let initial_items: Vec<Item> = model
        .initial_order
        .iter()
        .map(|item| match item {
            Ok(i) => Item::Main(*i),
            Err(i) => Item::Initial(*i),
        })
        .collect();
    let watch_items: Vec<Item> = watch_set(model, &lowerer, &main_roots, &cone)
        .into_iter()
        .map(Item::Main)
        .collect();
    let all = layout.program(&lowerer, &all_items, false)?;
    let cone_program = layout.program(&lowerer, &cone_items, false)?;
    let watch = layout.program(&lowerer, &watch_items, false)?;
    let initial = layout.program(&lowerer, &initial_items, true)?;

    // A model that fits gets exactly `WIDE` slots, on which tapes need no bounds checks
    // (`tape::slots::Mem`); the slots past `total` are never read, except the last, which
    // holds a fault's value (as the last slot of any slot vector does).
    let capacity = if layout.total <= tape::slots::WIDE {
        tape::slots::WIDE
    } else {
        layout.total
    };
    let mut slots = vec![0.0; capacity];
    for (at, values) in &layout.prestore {
        slots[*at..*at + values.len()].copy_from_slice(values);
    }
    for (c, at) in layout.const_slot.iter().enumerate() {
        if let Some(at) = at {
            let values = &lowerer.consts[c];
            slots[*at..*at + values.len()].copy_from_slice(values);
        }
    }
    let stats = CompileStats {
        ops: layout.live.iter().filter(|l| **l).count(),
        derivative_steps: cone_program.steps.len(),
        derivative_ops: cone_program.micro_ops,
        derivative_dispatches: cone_program.dispatches,
        all_steps: all.steps.len(),
        all_ops: all.micro_ops,
        watch_steps: watch.steps.len(),
        initial_steps: initial.steps.len(),
        guards: all.guards,
        temporaries: layout.temporaries,
        constants: layout.constants,
        total_slots: layout.total,
    };
    Ok(CompiledModel {
        model: model.clone(),
        slots,
        time_slot: model.slot_count,
        initial,
        all,
        cone: cone_program,
        watch,
        owners: derivative_owners(model),
        stats,
        consts: lowerer.consts,
    })
}

impl CompiledModel {
    /// Counts of ops, closures and slots.
    pub fn stats(&self) -> CompileStats {
        self.stats
    }

    /// The compiled programs, one step a line (for `--dump` and for reading in tests).
    pub fn listing(&self) -> String {
        let mut text = String::new();
        for (name, program) in [
            ("initial", &self.initial),
            ("derivatives", &self.cone),
            ("watch", &self.watch),
            ("all", &self.all),
        ] {
            text.push_str(&format!("{name}: {} steps\n", program.steps.len()));
            for (index, note) in program.notes.iter().enumerate() {
                text.push_str(&format!("  {index:3} {}\n", self.render(note)));
            }
        }
        text
    }

    fn render(&self, note: &Note) -> String {
        let what = |item: &Item| {
            match *item {
                Item::Main(i) => self.model.equations.get(i).map(|e| e.origin.what.as_str()),
                Item::Initial(i) => self.model.initial.get(i).map(|e| e.origin.what.as_str()),
            }
            .unwrap_or("?")
        };
        let show = |v: &Shown| match v {
            Shown::Const(c) => self
                .consts
                .get(*c as usize)
                .map(|values| format!("{values:?}"))
                .unwrap_or_default(),
            Shown::Slot(slot) => format!("s{slot}"),
        };
        match note {
            Note::Op(kind, args, out, item) => {
                let args: Vec<String> = args.iter().map(show).collect();
                format!("{kind:?}({}) -> s{out}  [{}]", args.join(", "), what(item))
            }
            Note::Copy(from, to, item) => {
                format!("Copy({}) -> s{to}  [{}]", show(from), what(item))
            }
            Note::Guard(cond, when, len, item) => format!(
                "Guard({} is {when}, else skip {len})  [{}]",
                show(cond),
                what(item)
            ),
            Note::Tape(parts) => {
                let mut text = format!("Tape of {} ops", parts.len());
                for part in parts {
                    text.push_str("\n        ");
                    text.push_str(&self.render(part));
                }
                text
            }
        }
    }

    fn load(&mut self, t: f64, x: &[f64]) -> Result<(), Fault> {
        let n = self.model.state_count;
        if x.len() != n {
            return Err(wrong_length(t, "the state vector", x.len(), n));
        }
        // A plain loop: for a few states it beats the call to `memcpy`.
        for (slot, value) in self.slots[..n].iter_mut().zip(x) {
            *slot = *value;
        }
        self.slots[self.time_slot] = t;
        Ok(())
    }

    fn fault(&self, program: &Program, step: usize, stop: Stop, time: f64) -> Fault {
        let item = match stop {
            Stop::TapeFault(_, micro) => program
                .tape_origin
                .get(step)
                .and_then(|items| items.get(micro as usize)),
            _ => program.origin.get(step),
        };
        let origin = item.and_then(|item| match item {
            Item::Main(i) => self.model.equations.get(*i).map(|e| e.origin.clone()),
            Item::Initial(i) => self.model.initial.get(*i).map(|e| e.origin.clone()),
        });
        let message = match stop {
            Stop::Fault(kind) | Stop::TapeFault(kind, _) => {
                let value = self.slots.last().copied().unwrap_or(f64::NAN);
                FaultCode::new(kind, value).message()
            }
            Stop::Skip(_) => "internal: a skip escaped its program".to_string(),
        };
        Fault {
            time,
            message,
            origin,
        }
    }
}

impl Evaluator for CompiledModel {
    fn initialize(&mut self, t0: f64) -> Result<(), Fault> {
        self.slots[self.time_slot] = t0;
        if let Err((step, stop)) = run(&self.initial, &mut self.slots) {
            return Err(self.fault(&self.initial, step, stop, t0));
        }
        Ok(())
    }

    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        self.load(t, x)?;
        if let Err((step, stop)) = run(&self.cone, &mut self.slots) {
            return Err(self.fault(&self.cone, step, stop, t));
        }
        let n = self.model.state_count;
        if dx.len() != n {
            return Err(wrong_length(t, "the derivative vector", dx.len(), n));
        }
        // Copy out and test finiteness in one pass: `d * 0.0` is 0 for a finite d and NaN
        // otherwise, and NaN survives the sum; the fault itself is made by the shared check.
        let mut poison = 0.0;
        for (d, slot) in dx.iter_mut().zip(&self.slots[n..2 * n]) {
            *d = *slot;
            poison += *slot * 0.0;
        }
        if poison == 0.0 {
            return Ok(());
        }
        check_derivatives(&self.model, &self.owners, t, dx)
    }

    fn evaluate_all(&mut self, t: f64, x: &[f64]) -> Result<(), Fault> {
        self.load(t, x)?;
        if let Err((step, stop)) = run(&self.all, &mut self.slots) {
            return Err(self.fault(&self.all, step, stop, t));
        }
        let n = self.model.state_count;
        check_derivatives(&self.model, &self.owners, t, &self.slots[n..2 * n])
    }

    fn watch(&mut self, t: f64, x: &[f64]) -> Result<(), Fault> {
        if self.watch.steps.is_empty() {
            return Ok(());
        }
        self.load(t, x)?;
        if let Err((step, stop)) = run(&self.watch, &mut self.slots) {
            return Err(self.fault(&self.watch, step, stop, t));
        }
        Ok(())
    }

    fn slots(&self) -> &[f64] {
        &self.slots[..self.model.slot_count]
    }

    fn hold(&mut self, slot: usize, value: f64) {
        if slot < self.model.slot_count
            && let Some(cell) = self.slots.get_mut(slot)
        {
            *cell = value;
        }
    }

    fn state_count(&self) -> usize {
        self.model.state_count
    }
}

/// The equations [`Evaluator::watch`] runs, in order: none when every equation that can
/// fault lies in the derivative cone (the next derivative evaluation finds its fault at the
/// same time and state); else every equation that can fault and what it reads, so that the
/// first fault in equation order is the one `evaluate_all` would report. The conditions of
/// `warn when` and the modes' comparisons and switching functions (and what they read) are
/// always in it: the runner reads them at every step.
fn watch_set(model: &FlatModel, lw: &Lowerer, roots: &[Val], cone: &[bool]) -> Vec<usize> {
    // Ops are made after their operands, so one pass in id order propagates.
    let mut can_fault = vec![false; lw.ops.len()];
    for (id, op) in lw.ops.iter().enumerate() {
        can_fault[id] = op.kind.fallible()
            || op
                .args
                .iter()
                .any(|a| a.op().is_some_and(|a| a < id && can_fault[a]));
    }
    // A warning's condition is read after every accepted step, like what can fault, and
    // so are the modes' comparisons and switching functions.
    let warned: std::collections::HashSet<u32> = (model.warnings.iter().map(|w| w.slot))
        .chain(model.modes.iter().flat_map(|m| [m.cond, m.switching]))
        .collect();
    let seeds: Vec<bool> = roots
        .iter()
        .zip(&model.equations)
        .map(|(root, equation)| {
            root.op().is_some_and(|id| can_fault[id]) || warned.contains(&equation.target.start)
        })
        .collect();
    if !seeds
        .iter()
        .zip(cone)
        .any(|(seed, in_cone)| *seed && !*in_cone)
    {
        return Vec::new();
    }
    let marked = super::dependency_closure(model, seeds);
    (0..marked.len()).filter(|i| marked[*i]).collect()
}

/// Which equation a step belongs to (for fault origins).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Item {
    Main(usize),
    Initial(usize),
}

struct Program {
    steps: Vec<Closure>,
    origin: Vec<Item>,
    /// For a tape step, the item of each of its micro-ops (empty for other steps).
    tape_origin: Vec<Vec<Item>>,
    /// Ops run when no branch is skipped (a tape counts its micro-ops).
    micro_ops: usize,
    /// Dispatches when no branch is skipped (see [`CompileStats::derivative_dispatches`]).
    dispatches: usize,
    guards: usize,
    /// What each step does, for [`CompiledModel::listing`].
    notes: Vec<Note>,
}

/// Run a program. Straight-line programs (no guards) take the tight loop.
fn run(program: &Program, slots: &mut [f64]) -> Result<(), (usize, Stop)> {
    if program.guards == 0 {
        for (index, step) in program.steps.iter().enumerate() {
            if let Err(stop) = step(slots) {
                return Err((index, stop));
            }
        }
        return Ok(());
    }
    let mut index = 0;
    while let Some(step) = program.steps.get(index) {
        match step(slots) {
            Ok(()) => index += 1,
            Err(Stop::Skip(n)) => index += 1 + n as usize,
            Err(stop) => return Err((index, stop)),
        }
    }
    Ok(())
}

fn validate(model: &FlatModel) -> Result<(), BuildError> {
    let n = model.state_count;
    let count = model.slot_count;
    if 2 * n > count {
        return Err(BuildError::new(
            format!("{n} states need {} slots, the model has {count}", 2 * n),
            None,
        ));
    }
    let mut writer: Vec<Option<usize>> = vec![None; count];
    for (index, equation) in model.equations.iter().enumerate() {
        let target = equation.target.range();
        let origin = Some(&equation.origin);
        if target.end > count {
            return Err(BuildError::new(
                format!("target slots {target:?} out of range"),
                origin,
            ));
        }
        if target.start < n {
            return Err(BuildError::new(
                format!("an equation writes state slots {target:?}"),
                origin,
            ));
        }
        for slot in target {
            if let Some(other) = writer[slot] {
                return Err(BuildError::new(
                    format!("slot s{slot} is written by equations {other} and {index}"),
                    origin,
                ));
            }
            writer[slot] = Some(index);
        }
    }
    let mut ranges = Vec::new();
    for (index, equation) in model.equations.iter().enumerate() {
        ranges.clear();
        crate::elab::flat::reads(&equation.expr, &mut ranges);
        for range in ranges.iter().map(|range| range.range()) {
            if range.end > count {
                return Err(BuildError::new(
                    format!("reads slots {range:?} out of range"),
                    Some(&equation.origin),
                ));
            }
            for slot in range.clone() {
                if let Some(w) = writer[slot]
                    && w >= index
                {
                    return Err(BuildError::new(
                        format!("reads slot s{slot} before equation {w} computes it"),
                        Some(&equation.origin),
                    ));
                }
            }
        }
    }
    for equation in &model.initial {
        if equation.target.range().end > count {
            return Err(BuildError::new(
                "initial value target out of range",
                Some(&equation.origin),
            ));
        }
    }
    for item in &model.initial_order {
        let ok = match item {
            Ok(i) => *i < model.equations.len(),
            Err(i) => *i < model.initial.len(),
        };
        if !ok {
            return Err(BuildError::new(
                format!("initial order names {item:?}"),
                None,
            ));
        }
    }
    Ok(())
}

/// Where a value lives before the layout: a constant, model slots, or an op's output
/// (`offset` slots into it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Loc {
    Const(u32),
    Slot(u32),
    Op(u32, u32),
}

/// A lowered value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Val {
    loc: Loc,
    shape: Shape,
}

impl Val {
    fn len(self) -> usize {
        self.shape.slot_count()
    }

    fn op(self) -> Option<usize> {
        match self.loc {
            Loc::Op(id, _) => Some(id as usize),
            _ => None,
        }
    }
}

/// A branch of a conditional (region 0 is the unconditional program).
struct Region {
    parent: u32,
    depth: u32,
}

struct Op {
    kind: Kind,
    args: Vec<Val>,
    shape: Shape,
    /// The innermost branch the op must stay inside: its own branch for an op that can
    /// fault or a conditional, else the innermost among its operands'.
    region: u32,
    /// For a conditional: the regions of the `then` and `else` values, when lazy.
    branches: Option<(Option<u32>, Option<u32>)>,
}

type Key = (Kind, Vec<Val>, u32);

struct Lowerer<'m> {
    model: &'m FlatModel,
    origin: Option<&'m Origin>,
    consts: Vec<Vec<f64>>,
    const_ids: HashMap<Vec<u64>, u32>,
    ops: Vec<Op>,
    op_ids: HashMap<Key, u32>,
    regions: Vec<Region>,
    current: u32,
    /// Slots of equations whose value is constant: the constant and the offset in it.
    const_slots: HashMap<u32, (u32, u32)>,
}

type Lowered<T> = Result<T, BuildError>;

impl<'m> Lowerer<'m> {
    fn new(model: &'m FlatModel) -> Lowerer<'m> {
        Lowerer {
            model,
            origin: None,
            consts: Vec::new(),
            const_ids: HashMap::default(),
            ops: Vec::new(),
            op_ids: HashMap::default(),
            regions: vec![Region {
                parent: 0,
                depth: 0,
            }],
            current: 0,
            const_slots: HashMap::default(),
        }
    }

    fn err<T>(&self, message: impl Into<String>) -> Lowered<T> {
        Err(BuildError::new(message, self.origin))
    }

    fn check_target(&self, value: Val, len: usize) -> Lowered<()> {
        if value.len() == len {
            Ok(())
        } else {
            self.err(format!("a {} value for {len} target slots", value.shape))
        }
    }

    fn time(&self) -> Val {
        Val {
            loc: Loc::Slot(self.model.slot_count as u32),
            shape: Shape::Scalar,
        }
    }

    fn constant(&mut self, values: Vec<f64>, shape: Shape) -> Val {
        let key: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
        let id = match self.const_ids.get(&key) {
            Some(id) => *id,
            None => {
                let id = self.consts.len() as u32;
                self.consts.push(values);
                self.const_ids.insert(key, id);
                id
            }
        };
        Val {
            loc: Loc::Const(id),
            shape,
        }
    }

    fn const_values(&self, value: Val) -> Option<&[f64]> {
        match value.loc {
            Loc::Const(c) => self.consts.get(c as usize).map(Vec::as_slice),
            _ => None,
        }
    }

    /// The value of a constant scalar.
    fn const_scalar(&self, value: Val) -> Option<f64> {
        match self.const_values(value) {
            Some([x]) => Some(*x),
            _ => None,
        }
    }

    /// A view of part of a value.
    fn part(&mut self, value: Val, offset: usize, shape: Shape) -> Lowered<Val> {
        if offset + shape.slot_count() > value.len() {
            return self.err(format!("{shape} at {offset} of a {}", value.shape));
        }
        Ok(match value.loc {
            Loc::Const(c) => {
                let values = self.consts[c as usize][offset..offset + shape.slot_count()].to_vec();
                self.constant(values, shape)
            }
            Loc::Slot(s) => Val {
                loc: Loc::Slot(s + offset as u32),
                shape,
            },
            Loc::Op(id, o) => Val {
                loc: Loc::Op(id, o + offset as u32),
                shape,
            },
        })
    }

    fn depth(&self, region: u32) -> u32 {
        self.regions[region as usize].depth
    }

    /// The innermost region among the operands' (they all lie on the current chain).
    fn deepest(&self, args: &[Val]) -> u32 {
        args.iter()
            .filter_map(|a| a.op())
            .map(|id| self.ops[id].region)
            .max_by_key(|r| self.depth(*r))
            .unwrap_or(0)
    }

    fn new_region(&mut self) -> u32 {
        let id = self.regions.len() as u32;
        self.regions.push(Region {
            parent: self.current,
            depth: self.depth(self.current) + 1,
        });
        id
    }

    /// Fold by running the op's closure on a scratch vector.
    fn fold(&self, kind: Kind, args: &[Val], shape: Shape) -> Option<Vec<f64>> {
        let mut scratch = Vec::new();
        let mut starts = Vec::with_capacity(args.len());
        let mut copies = Vec::new();
        let len = shape.slot_count();
        for arg in args {
            starts.push(scratch.len());
            scratch.extend_from_slice(self.const_values(*arg)?);
        }
        let out = scratch.len();
        if let Kind::Concat(_) = kind {
            let mut offset = 0;
            for (arg, start) in args.iter().zip(&starts) {
                copies.push((*start, out + offset, arg.len()));
                offset += arg.len();
            }
        }
        scratch.resize(out + len + kind.scratch_len(), 0.0);
        let aux = scratch.len();
        scratch.resize(aux + kind.aux_len() + 1, 0.0);
        let closure = closures::build(
            kind,
            &Wiring {
                args: &starts,
                out,
                aux,
                copies: &copies,
            },
        );
        closure(&mut scratch).ok()?;
        Some(scratch[out..out + len].to_vec())
    }

    /// Make (or find) an op.
    fn make(&mut self, kind: Kind, mut args: Vec<Val>, shape: Shape) -> Lowered<Val> {
        let commutes = match kind {
            Kind::Bin(f) => f.commutes(),
            Kind::AddN(_) => true,
            _ => false,
        };
        if commutes {
            args.sort_by_key(|a| a.loc);
        }
        if args.iter().all(|a| matches!(a.loc, Loc::Const(_)))
            && let Some(values) = self.fold(kind, &args, shape)
        {
            return Ok(self.constant(values, shape));
        }
        // `x * 1`, `1 * x`, `x / 1` are `x`, bit for bit (units written as `* 1 s`).
        let one = |v: &Val| self.const_scalar(*v) == Some(1.0);
        match (kind, args.as_slice()) {
            (Kind::Bin(BinFn::Mul), [a, b]) if one(a) => return Ok(*b),
            (Kind::Bin(BinFn::Mul), [a, b]) if one(b) => return Ok(*a),
            (Kind::Scale(_), [k, x]) if one(k) => return Ok(*x),
            (Kind::Bin(BinFn::Div) | Kind::DivN(_), [x, k]) if one(k) => return Ok(*x),
            _ => {}
        }
        // `(a op b) op c` in one closure.
        if let Kind::Bin(g) = kind
            && g.is_arith()
        {
            for side in 0..2 {
                if let Loc::Op(id, 0) = args[side].loc
                    && let Kind::Bin(f) = self.ops[id as usize].kind
                    && f.is_arith()
                {
                    let inner = &self.ops[id as usize].args;
                    let fused = vec![inner[0], inner[1], args[1 - side]];
                    return self.make(Kind::Arith2(f, g, side == 0), fused, shape);
                }
            }
        }
        // `k * x ± y`, `x / k ± y` on 3-vectors in one closure.
        if let Kind::AddN(3) | Kind::SubN(3) = kind {
            for side in 0..2 {
                if let Loc::Op(id, 0) = args[side].loc {
                    let inner = &self.ops[id as usize];
                    let (div, scalar, vector) = match inner.kind {
                        Kind::Scale(3) => (false, inner.args[0], inner.args[1]),
                        Kind::DivN(3) => (true, inner.args[1], inner.args[0]),
                        _ => continue,
                    };
                    let fused = Kind::Axpy3 {
                        sub: matches!(kind, Kind::SubN(_)),
                        div,
                        left: side == 0,
                    };
                    return self.make(fused, vec![scalar, vector, args[1 - side]], shape);
                }
            }
        }
        let pinned = kind.fallible();
        let region = if pinned {
            self.current
        } else {
            self.deepest(&args)
        };
        Ok(self.intern(kind, args, shape, region, pinned, None))
    }

    fn intern(
        &mut self,
        kind: Kind,
        args: Vec<Val>,
        shape: Shape,
        region: u32,
        search_up: bool,
        branches: Option<(Option<u32>, Option<u32>)>,
    ) -> Val {
        let mut key = (kind, args, region);
        loop {
            if let Some(id) = self.op_ids.get(&key) {
                return Val {
                    loc: Loc::Op(*id, 0),
                    shape,
                };
            }
            if !search_up || key.2 == 0 {
                break;
            }
            key.2 = self.regions[key.2 as usize].parent;
        }
        key.2 = region;
        let id = self.ops.len() as u32;
        self.ops.push(Op {
            kind,
            args: key.1.clone(),
            shape,
            region,
            branches,
        });
        self.op_ids.insert(key, id);
        Val {
            loc: Loc::Op(id, 0),
            shape,
        }
    }

    fn has_ops_since(&self, first_op: usize, region: u32) -> bool {
        self.ops[first_op..].iter().any(|op| op.region >= region)
    }

    fn select(
        &mut self,
        cond: Val,
        then: Val,
        otherwise: Val,
        branches: (Option<u32>, Option<u32>),
    ) -> Val {
        let kind = Kind::Select(then.len() as u32);
        let shape = then.shape;
        self.intern(
            kind,
            vec![cond, then, otherwise],
            shape,
            self.current,
            true,
            Some(branches),
        )
    }

    fn scalar(&self, value: Val, what: &str) -> Lowered<()> {
        if value.len() == 1 {
            Ok(())
        } else {
            self.err(format!("{what} is a {}", value.shape))
        }
    }

    fn lower(&mut self, expr: &FlatExpr) -> Lowered<Val> {
        match expr {
            FlatExpr::Const(values, shape) => {
                if values.len() != shape.slot_count() {
                    return self.err(format!("a {shape} constant with {} elements", values.len()));
                }
                Ok(self.constant(values.clone(), *shape))
            }
            FlatExpr::Slots(range) => {
                if range.range().end > self.model.slot_count {
                    return self.err(format!("slots {:?} out of range", range.range()));
                }
                if let Some(&(c, offset)) = self.const_slots.get(&range.start) {
                    let whole = range.range().enumerate().all(|(i, slot)| {
                        self.const_slots.get(&(slot as u32)) == Some(&(c, offset + i as u32))
                    });
                    if whole {
                        let constant = Val {
                            loc: Loc::Const(c),
                            shape: range.shape,
                        };
                        let values = &self.consts[c as usize];
                        if offset == 0 && values.len() == range.len() {
                            return Ok(constant);
                        }
                        let values =
                            values[offset as usize..offset as usize + range.len()].to_vec();
                        return Ok(self.constant(values, range.shape));
                    }
                }
                Ok(Val {
                    loc: Loc::Slot(range.start),
                    shape: range.shape,
                })
            }
            FlatExpr::Time => Ok(self.time()),
            FlatExpr::Unary(op, a) => {
                let a = self.lower(a)?;
                match op {
                    UnaryOp::Plus => Ok(a),
                    UnaryOp::Neg => {
                        self.make(Kind::Map(MapFn::Neg, a.len() as u32), vec![a], a.shape)
                    }
                    UnaryOp::Not => {
                        self.scalar(a, "the operand of `not`")?;
                        self.make(Kind::Map(MapFn::Not, 1), vec![a], Shape::Bool)
                    }
                }
            }
            FlatExpr::Binary(op, a, b) => self.binary(*op, a, b),
            FlatExpr::Compare(op, a, b) => {
                let a = self.lower(a)?;
                let b = self.lower(b)?;
                self.compare(*op, a, b)
            }
            FlatExpr::If(c, a, b) => self.conditional(c, a, b),
            FlatExpr::Call(builtin, args) => self.call(*builtin, args),
            FlatExpr::Native(f, args) => {
                let lens = super::native::arg_lens(*f);
                let mut vals = Vec::with_capacity(args.len());
                for (arg, len) in args.iter().zip(&lens) {
                    let val = self.lower(arg)?;
                    if val.len() != *len {
                        return self.err(format!("a native argument of {} elements", val.len()));
                    }
                    vals.push(val);
                }
                if vals.len() != lens.len() {
                    return self.err(format!("{f:?} with {} arguments", vals.len()));
                }
                let n = super::native::out_len(*f) as u32;
                self.make(Kind::Native(*f), vals, Shape::Vector(n))
            }
            FlatExpr::Element(a, k) => {
                let a = self.lower(a)?;
                self.part(a, *k as usize, Shape::Scalar)
            }
            FlatExpr::Row(a, r, c) => {
                let a = self.lower(a)?;
                match a.shape {
                    Shape::Matrix(rows, cols) if cols == *c && r < &rows => {
                        self.part(a, (*r * *c) as usize, Shape::Vector(*c))
                    }
                    _ => self.err(format!("row {r} of a {} as {c} columns", a.shape)),
                }
            }
            FlatExpr::Concat(parts, shape) => {
                let mut values = Vec::with_capacity(parts.len());
                for part in parts {
                    values.push(self.lower(part)?);
                }
                let total: usize = values.iter().map(|v| v.len()).sum();
                if total != shape.slot_count() {
                    return self.err(format!("a {shape} made of {total} elements"));
                }
                if let Some(loc) = contiguous(&values) {
                    // One part, or `[q.x, q.y, q.z]`: a view, not a copy.
                    return Ok(Val { loc, shape: *shape });
                }
                self.make(Kind::Concat(total as u32), values, *shape)
            }
        }
    }

    fn compare(&mut self, op: BinOp, a: Val, b: Val) -> Lowered<Val> {
        self.scalar(a, "a compared value")?;
        self.scalar(b, "a compared value")?;
        let f = match op {
            BinOp::Eq => BinFn::Eq,
            BinOp::Ne => BinFn::Ne,
            BinOp::Lt => BinFn::Lt,
            BinOp::Le => BinFn::Le,
            BinOp::Gt => BinFn::Gt,
            BinOp::Ge => BinFn::Ge,
            _ => return self.err(format!("`{op:?}` is not a comparison")),
        };
        self.make(Kind::Bin(f), vec![a, b], Shape::Bool)
    }

    fn conditional(&mut self, c: &FlatExpr, a: &FlatExpr, b: &FlatExpr) -> Lowered<Val> {
        let cond = self.lower(c)?;
        self.scalar(cond, "an if condition")?;
        if let Some(value) = self.const_scalar(cond) {
            return if value != 0.0 {
                self.lower(a)
            } else {
                self.lower(b)
            };
        }
        let parent = self.current;
        let then_region = self.new_region();
        self.current = then_region;
        let then = self.lower(a);
        self.current = parent;
        let then = then?;
        let else_region = self.new_region();
        self.current = else_region;
        let otherwise = self.lower(b);
        self.current = parent;
        let otherwise = otherwise?;
        if then.shape != otherwise.shape {
            return self.err(format!(
                "the branches of an if are a {} and a {}",
                then.shape, otherwise.shape
            ));
        }
        Ok(self.select(
            cond,
            then,
            otherwise,
            (Some(then_region), Some(else_region)),
        ))
    }

    /// `a and b`, `a or b`: `b` is evaluated only when it decides.
    fn logical(&mut self, op: BinOp, a: &FlatExpr, b: &FlatExpr) -> Lowered<Val> {
        let is_and = op == BinOp::And;
        let f = if is_and { BinFn::And } else { BinFn::Or };
        let left = self.lower(a)?;
        self.scalar(left, "a boolean operand")?;
        if let Some(value) = self.const_scalar(left) {
            if (value != 0.0) != is_and {
                return Ok(self.constant(vec![kernels::truth(!is_and)], Shape::Bool));
            }
            let right = self.lower(b)?;
            self.scalar(right, "a boolean operand")?;
            return self.make(Kind::Bin(f), vec![left, right], Shape::Bool);
        }
        let parent = self.current;
        let first_op = self.ops.len();
        let region = self.new_region();
        self.current = region;
        let right = self.lower(b);
        self.current = parent;
        let right = right?;
        self.scalar(right, "a boolean operand")?;
        if !self.has_ops_since(first_op, region) {
            return self.make(Kind::Bin(f), vec![left, right], Shape::Bool);
        }
        let decided = self.constant(vec![kernels::truth(!is_and)], Shape::Bool);
        Ok(if is_and {
            self.select(left, right, decided, (Some(region), None))
        } else {
            self.select(left, decided, right, (None, Some(region)))
        })
    }

    fn binary(&mut self, op: BinOp, a: &FlatExpr, b: &FlatExpr) -> Lowered<Val> {
        if matches!(op, BinOp::And | BinOp::Or) {
            return self.logical(op, a, b);
        }
        let a = self.lower(a)?;
        let b = self.lower(b)?;
        match op {
            BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => {
                self.compare(op, a, b)
            }
            BinOp::Add | BinOp::Sub => {
                if a.shape != b.shape {
                    return self.err(format!("{} {op:?} {}", a.shape, b.shape));
                }
                let n = a.len() as u32;
                let kind = match (op, n) {
                    (BinOp::Add, 1) => Kind::Bin(BinFn::Add),
                    (BinOp::Sub, 1) => Kind::Bin(BinFn::Sub),
                    (BinOp::Add, _) => Kind::AddN(n),
                    _ => Kind::SubN(n),
                };
                self.make(kind, vec![a, b], a.shape)
            }
            BinOp::Mul => self.multiply(a, b),
            BinOp::Div => {
                if b.shape != Shape::Scalar {
                    return self.err(format!("{} / {}", a.shape, b.shape));
                }
                if a.len() == 1 {
                    self.make(Kind::Bin(BinFn::Div), vec![a, b], a.shape)
                } else {
                    self.make(Kind::DivN(a.len() as u32), vec![a, b], a.shape)
                }
            }
            BinOp::Pow => {
                self.scalar(a, "a base")?;
                self.scalar(b, "an exponent")?;
                let shape = Shape::Scalar;
                match self.const_scalar(b).map(kernels::pow_plan) {
                    Some(PowPlan::Int(n)) => self.make(Kind::PowInt(n), vec![a], shape),
                    Some(PowPlan::Sqrt) => self.make(Kind::PowHalf, vec![a], shape),
                    _ => self.make(Kind::Bin(BinFn::Pow), vec![a, b], shape),
                }
            }
            _ => self.err(format!("`{op:?}` in a binary expression")),
        }
    }

    fn multiply(&mut self, a: Val, b: Val) -> Lowered<Val> {
        match (a.shape, b.shape) {
            (Shape::Scalar, Shape::Scalar) => {
                self.make(Kind::Bin(BinFn::Mul), vec![a, b], Shape::Scalar)
            }
            (Shape::Scalar, shape) => self.make(Kind::Scale(b.len() as u32), vec![a, b], shape),
            (shape, Shape::Scalar) => self.make(Kind::Scale(a.len() as u32), vec![b, a], shape),
            (Shape::Matrix(r, k), Shape::Vector(n)) if k == n => {
                // `transpose(m) * v` is one op.
                if let Loc::Op(id, 0) = a.loc
                    && let Kind::Transpose(rows, cols) = self.ops[id as usize].kind
                {
                    let m = self.ops[id as usize].args[0];
                    return self.make(Kind::MatTVec(rows, cols), vec![m, b], Shape::Vector(r));
                }
                self.make(Kind::MatVec(r, k), vec![a, b], Shape::Vector(r))
            }
            (Shape::Matrix(r, k), Shape::Matrix(n, c)) if k == n => {
                self.make(Kind::MatMat(r, k, c), vec![a, b], Shape::Matrix(r, c))
            }
            (x, y) => self.err(format!("{x} * {y}")),
        }
    }

    fn call(&mut self, builtin: Builtin, args: &[FlatExpr]) -> Lowered<Val> {
        use Builtin::*;
        match builtin {
            Pi => return Ok(self.constant(vec![std::f64::consts::PI], Shape::Scalar)),
            Time => return Ok(self.time()),
            _ => {}
        }
        let mut vals = Vec::with_capacity(args.len());
        for arg in args {
            vals.push(self.lower(arg)?);
        }
        let count = |n: usize| -> Lowered<()> {
            if vals.len() == n {
                Ok(())
            } else {
                self.err(format!(
                    "`{}` with {} arguments",
                    builtin.name(),
                    vals.len()
                ))
            }
        };
        let map = match builtin {
            Sqrt => Some(MapFn::Sqrt),
            Cbrt => Some(MapFn::Cbrt),
            Exp => Some(MapFn::Exp),
            Log => Some(MapFn::Log),
            Log10 => Some(MapFn::Log10),
            Sin => Some(MapFn::Sin),
            Cos => Some(MapFn::Cos),
            Tan => Some(MapFn::Tan),
            Asin => Some(MapFn::Asin),
            Acos => Some(MapFn::Acos),
            Atan => Some(MapFn::Atan),
            Sinh => Some(MapFn::Sinh),
            Cosh => Some(MapFn::Cosh),
            Tanh => Some(MapFn::Tanh),
            Abs => Some(MapFn::Abs),
            Sign => Some(MapFn::Sign),
            Floor => Some(MapFn::Floor),
            Ceil => Some(MapFn::Ceil),
            Round => Some(MapFn::Round),
            _ => None,
        };
        if let Some(f) = map {
            count(1)?;
            let x = vals[0];
            return self.make(Kind::Map(f, x.len() as u32), vec![x], x.shape);
        }
        let scalars = |n: usize| -> Lowered<()> {
            if (n != 0 && vals.len() != n) || vals.iter().any(|v| v.len() != 1) {
                return self.err(format!("`{}` needs {n} scalars", builtin.name()));
            }
            Ok(())
        };
        let len = |i: usize| vals[i].len() as u32;
        let square = |i: usize| -> Lowered<u32> {
            match vals[i].shape {
                Shape::Matrix(r, c) if r == c => Ok(r),
                shape => self.err(format!("`{}` of a {shape}", builtin.name())),
            }
        };
        let sized = |i: usize, n: usize| -> Lowered<()> {
            if vals[i].len() == n {
                Ok(())
            } else {
                self.err(format!("`{}` of a {}", builtin.name(), vals[i].shape))
            }
        };
        let (kind, shape) = match builtin {
            Atan2 | Hypot | Rem | Modulo => {
                scalars(2)?;
                let f = match builtin {
                    Atan2 => BinFn::Atan2,
                    Hypot => BinFn::Hypot,
                    Rem => BinFn::Rem,
                    _ => BinFn::Mod,
                };
                (Kind::Bin(f), Shape::Scalar)
            }
            Min | Max => {
                scalars(0)?;
                let is_max = builtin == Max;
                match vals.len() {
                    0 => return self.err("`min`/`max` of nothing"),
                    1 => return Ok(vals[0]),
                    2 => (
                        Kind::Bin(if is_max { BinFn::Max } else { BinFn::Min }),
                        Shape::Scalar,
                    ),
                    n => (Kind::MinMax(is_max, n as u32), Shape::Scalar),
                }
            }
            Clamp => {
                scalars(3)?;
                (Kind::Clamp, Shape::Scalar)
            }
            Norm => {
                count(1)?;
                (Kind::Norm(len(0)), Shape::Scalar)
            }
            Dot => {
                count(2)?;
                if len(0) != len(1) {
                    return self.err("`dot` of vectors of different lengths");
                }
                (Kind::Dot(len(0)), Shape::Scalar)
            }
            Cross => {
                count(2)?;
                sized(0, 3)?;
                sized(1, 3)?;
                (Kind::Cross, Shape::Vector(3))
            }
            Normalize => {
                count(1)?;
                (Kind::Normalize(len(0)), vals[0].shape)
            }
            Transpose => {
                count(1)?;
                match vals[0].shape {
                    Shape::Matrix(r, c) => (Kind::Transpose(r, c), Shape::Matrix(c, r)),
                    shape => return self.err(format!("`transpose` of a {shape}")),
                }
            }
            Inv => {
                count(1)?;
                let n = square(0)?;
                (Kind::Inv(n), vals[0].shape)
            }
            Det => {
                count(1)?;
                (Kind::Det(square(0)?), Shape::Scalar)
            }
            Trace => {
                count(1)?;
                (Kind::Trace(square(0)?), Shape::Scalar)
            }
            Diag => {
                count(1)?;
                (Kind::Diag(len(0)), Shape::Matrix(len(0), len(0)))
            }
            Eye => {
                scalars(1)?;
                let Some(n) = self.const_scalar(vals[0]) else {
                    return self.err("`eye` of a size that is not constant");
                };
                if !(n.fract() == 0.0 && (1.0..=256.0).contains(&n)) {
                    return self.err(format!("`eye({n})`"));
                }
                let n = n as usize;
                let mut values = vec![0.0; n * n];
                kernels::diag_identity(&mut values, n);
                return Ok(self.constant(values, Shape::Matrix(n as u32, n as u32)));
            }
            Outer => {
                count(2)?;
                (Kind::Outer(len(0), len(1)), Shape::Matrix(len(0), len(1)))
            }
            Skew => {
                count(1)?;
                sized(0, 3)?;
                (Kind::Skew, Shape::Matrix(3, 3))
            }
            Qmul => {
                count(2)?;
                sized(0, 4)?;
                sized(1, 4)?;
                (Kind::Qmul, Shape::Quat)
            }
            Qconj => {
                count(1)?;
                sized(0, 4)?;
                (Kind::Qconj, Shape::Quat)
            }
            Qrot => {
                count(2)?;
                sized(0, 4)?;
                sized(1, 3)?;
                (Kind::Qrot, Shape::Vector(3))
            }
            Dcm => {
                count(1)?;
                sized(0, 4)?;
                (Kind::Dcm, Shape::Matrix(3, 3))
            }
            QuatOf => {
                count(1)?;
                sized(0, 9)?;
                (Kind::QuatOf, Shape::Quat)
            }
            QuatLit => {
                scalars(4)?;
                (Kind::Concat(4), Shape::Quat)
            }
            Interp => {
                count(3)?;
                if len(0) != len(1) || len(2) != 1 {
                    return self.err("`interp` with tables of different lengths");
                }
                (Kind::Interp(len(0)), Shape::Scalar)
            }
            _ => return self.err(format!("`{}` is not handled", builtin.name())),
        };
        self.make(kind, vals, shape)
    }
}

/// The start of `values` when they lie side by side in one place (a single part, or the
/// consecutive elements of one value).
fn contiguous(values: &[Val]) -> Option<Loc> {
    let first = values.first()?;
    let mut expected = first.loc;
    for value in values {
        if value.loc != expected {
            return None;
        }
        let len = value.len() as u32;
        expected = match value.loc {
            Loc::Slot(s) => Loc::Slot(s + len),
            Loc::Op(id, offset) => Loc::Op(id, offset + len),
            Loc::Const(_) if values.len() == 1 => value.loc,
            Loc::Const(_) => return None,
        };
    }
    Some(first.loc)
}

/// What follows an equation's ops.
#[derive(Clone, Copy)]
enum Final {
    /// Nothing: its last op wrote the target, or it is a constant stored at build time.
    Nothing,
    /// Copy the value into the target.
    Copy(Val, usize),
}

struct Layout {
    live: Vec<bool>,
    out: Vec<usize>,
    aux: Vec<usize>,
    const_slot: Vec<Option<usize>>,
    /// For each concat op, the copies `(part, offset)` that remain.
    remaining: Vec<Vec<(Val, usize)>>,
    main_roots: Vec<Val>,
    main_finals: Vec<Final>,
    initial_roots: Vec<Val>,
    initial_finals: Vec<Final>,
    prestore: Vec<(usize, Vec<f64>)>,
    temporaries: usize,
    constants: usize,
    total: usize,
}

impl Layout {
    fn new(lw: &Lowerer, main_roots: &[Val], initial_roots: &[Val]) -> Lowered<Layout> {
        let model = lw.model;
        let ops = &lw.ops;
        // Live ops: reachable from some equation.
        let mut live = vec![false; ops.len()];
        let mut work: Vec<usize> = main_roots
            .iter()
            .chain(initial_roots)
            .filter_map(|v| v.op())
            .collect();
        while let Some(id) = work.pop() {
            if live[id] {
                continue;
            }
            live[id] = true;
            work.extend(ops[id].args.iter().filter_map(|v| v.op()));
        }
        let mut uses = vec![0u32; ops.len()];
        for (id, op) in ops.iter().enumerate() {
            if live[id] {
                for arg in &op.args {
                    if let Some(a) = arg.op() {
                        uses[a] += 1;
                    }
                }
            }
        }
        for root in main_roots.iter().chain(initial_roots) {
            if let Some(a) = root.op() {
                uses[a] += 1;
            }
        }

        let mut out: Vec<Option<usize>> = vec![None; ops.len()];
        let mut prestore = Vec::new();
        let mut main_finals = Vec::with_capacity(main_roots.len());
        for (equation, root) in model.equations.iter().zip(main_roots) {
            let target = equation.target.start as usize;
            let last = match root.loc {
                Loc::Const(c) => {
                    prestore.push((target, lw.consts[c as usize].clone()));
                    Final::Nothing
                }
                Loc::Op(id, 0)
                    if ops[id as usize].shape.slot_count() == root.len()
                        && out[id as usize].is_none()
                        && ops[id as usize].kind.scratch_len() == 0 =>
                {
                    out[id as usize] = Some(target);
                    Final::Nothing
                }
                _ => Final::Copy(*root, target),
            };
            main_finals.push(last);
        }
        let initial_finals = model
            .initial
            .iter()
            .zip(initial_roots)
            .map(|(equation, root)| Final::Copy(*root, equation.target.start as usize))
            .collect();

        // Temporaries, from the last op back, so that a literal's place is known before its
        // parts are placed in it.
        let mut next = model.slot_count + 1;
        let mut remaining = vec![Vec::new(); ops.len()];
        for id in (0..ops.len()).rev() {
            if !live[id] {
                continue;
            }
            let op = &ops[id];
            let at = match out[id] {
                Some(at) => at,
                None => {
                    let at = next;
                    next += op.shape.slot_count() + op.kind.scratch_len();
                    out[id] = Some(at);
                    at
                }
            };
            if let Kind::Concat(_) = op.kind {
                let mut offset = 0;
                for part in &op.args {
                    match part.loc {
                        Loc::Op(p, 0)
                            if ops[p as usize].shape.slot_count() == part.len()
                                && uses[p as usize] == 1
                                && out[p as usize].is_none()
                                && ops[p as usize].kind.scratch_len() == 0 =>
                        {
                            out[p as usize] = Some(at + offset);
                        }
                        Loc::Const(c) => {
                            prestore.push((at + offset, lw.consts[c as usize].clone()))
                        }
                        _ => remaining[id].push((*part, offset)),
                    }
                    offset += part.len();
                }
            }
        }
        let temporaries = next - model.slot_count - 1;

        // Constants that some step reads.
        let mut const_slot = vec![None; lw.consts.len()];
        let mut constants = 0;
        let mut place = |v: &Val, next: &mut usize| {
            if let Loc::Const(c) = v.loc
                && const_slot[c as usize].is_none()
            {
                const_slot[c as usize] = Some(*next);
                *next += lw.consts[c as usize].len();
                constants += lw.consts[c as usize].len();
            }
        };
        for (id, op) in ops.iter().enumerate() {
            if !live[id] {
                continue;
            }
            match op.kind {
                Kind::Concat(_) => {
                    for (part, _) in &remaining[id] {
                        place(part, &mut next);
                    }
                }
                _ => {
                    for arg in &op.args {
                        place(arg, &mut next);
                    }
                }
            }
        }
        for last in main_finals.iter().chain(&initial_finals) {
            if let Final::Copy(v, _) = last {
                place(v, &mut next);
            }
        }
        let mut aux = vec![0; ops.len()];
        for (id, op) in ops.iter().enumerate() {
            if live[id] && op.kind.aux_len() > 0 {
                aux[id] = next;
                next += op.kind.aux_len();
            }
        }
        let total = next + 1;
        Ok(Layout {
            live,
            out: out.into_iter().map(|o| o.unwrap_or(0)).collect(),
            aux,
            const_slot,
            remaining,
            main_roots: main_roots.to_vec(),
            main_finals,
            initial_roots: initial_roots.to_vec(),
            initial_finals,
            prestore,
            temporaries,
            constants,
            total,
        })
    }

    fn slot(&self, v: Val) -> usize {
        match v.loc {
            Loc::Const(c) => self.const_slot[c as usize].unwrap_or(0),
            Loc::Slot(s) => s as usize,
            Loc::Op(id, offset) => self.out[id as usize] + offset as usize,
        }
    }

    /// Emit the program of `items`. With `fresh`, each item recomputes everything it needs
    /// (the initial program: its order need not be one where sharing is sound).
    fn program(&self, lw: &Lowerer, items: &[Item], fresh: bool) -> Lowered<Program> {
        let mut emitter = Emitter {
            lw,
            layout: self,
            mark: vec![0; lw.ops.len()],
            hoist_mark: vec![0; lw.ops.len()],
            generation: 1,
            hoist_generation: 0,
            specs: Vec::new(),
            item: Item::Main(0),
        };
        for item in items {
            if fresh {
                emitter.generation += 1;
            }
            emitter.item = *item;
            let (root, last) = match *item {
                Item::Main(i) => (self.main_roots[i], self.main_finals[i]),
                Item::Initial(i) => (self.initial_roots[i], self.initial_finals[i]),
            };
            emitter.value(root, 0);
            if let Final::Copy(from, to) = last {
                emitter.specs.push((Spec::Copy(from, to), *item));
            }
        }
        let mut steps = Vec::with_capacity(emitter.specs.len());
        let mut origin = Vec::with_capacity(emitter.specs.len());
        let mut tape_origin = Vec::with_capacity(emitter.specs.len());
        let mut guards = 0;
        let mut notes = Vec::with_capacity(emitter.specs.len());
        // Guards skip a number of steps, so only straight-line programs get tapes.
        let straight = !emitter
            .specs
            .iter()
            .any(|(spec, _)| matches!(spec, Spec::Guard(..)));
        let mut run: Vec<(Micro, Item, Note)> = Vec::new();
        let mut dispatches = 0;
        let flush = |run: &mut Vec<(Micro, Item, Note)>,
                     dispatches: &mut usize,
                     steps: &mut Vec<Closure>,
                     origin: &mut Vec<Item>,
                     tape_origin: &mut Vec<Vec<Item>>,
                     notes: &mut Vec<Note>| {
            if run.is_empty() {
                return;
            }
            let mut parts = Vec::with_capacity(run.len());
            let mut items = Vec::with_capacity(run.len());
            let mut micros = Vec::with_capacity(run.len());
            for (micro, item, note) in run.drain(..) {
                parts.push(note);
                items.push(item);
                micros.push(micro);
            }
            origin.push(items[0]);
            tape_origin.push(items);
            notes.push(Note::Tape(parts));
            let (tape, count) = tape::make(micros);
            *dispatches += count;
            steps.push(tape);
        };
        let mut micros = Vec::new();
        for (spec, item) in &emitter.specs {
            micros.clear();
            if straight && self.micros(lw, spec, &mut micros)? {
                let note = self.note(lw, spec, item);
                for micro in &micros {
                    run.push((*micro, *item, note.clone()));
                }
                continue;
            }
            flush(
                &mut run,
                &mut dispatches,
                &mut steps,
                &mut origin,
                &mut tape_origin,
                &mut notes,
            );
            origin.push(*item);
            tape_origin.push(Vec::new());
            notes.push(self.note(lw, spec, item));
            let step = match *spec {
                Spec::Op(id) => self.closure(lw, id)?,
                Spec::Copy(from, to) => {
                    let n = from.len();
                    let from = self.slot(from);
                    self.check(&[(from, n)], (to, n), true)?;
                    closures::build(
                        Kind::Copy(n as u32),
                        &Wiring {
                            args: &[from],
                            out: to,
                            aux: 0,
                            copies: &[],
                        },
                    )
                }
                Spec::Guard(cond, when, len) => {
                    guards += 1;
                    let cond = self.slot(cond);
                    self.check(&[(cond, 1)], (cond, 0), false)?;
                    closures::guard(cond, when, len)
                }
            };
            steps.push(step);
            dispatches += 1;
        }
        flush(
            &mut run,
            &mut dispatches,
            &mut steps,
            &mut origin,
            &mut tape_origin,
            &mut notes,
        );
        let micro_ops = tape_origin.iter().map(|items| items.len().max(1)).sum();
        Ok(Program {
            steps,
            origin,
            tape_origin,
            guards,
            notes,
            micro_ops,
            dispatches,
        })
    }

    /// The micro-ops of a step, when it has them (checked like [`Layout::closure`]).
    fn micros(&self, lw: &Lowerer, spec: &Spec, micros: &mut Vec<Micro>) -> Lowered<bool> {
        let micro = self.micro(lw, spec)?;
        if let Some(micro) = micro {
            micros.push(micro);
            return Ok(true);
        }
        let Spec::Op(id) = *spec else {
            return Ok(false);
        };
        let op = &lw.ops[id];
        if !matches!(op.kind, Kind::Concat(_)) {
            return Ok(false);
        }
        // A literal's remaining parts: one copy each.
        let out = self.out[id];
        let mut inputs = Vec::new();
        for (part, offset) in &self.remaining[id] {
            let from = self.slot(*part);
            let n = part.len();
            let Some(micro) = Micro::of(Kind::Copy(n as u32), &[from], out + offset, &|_| None)
            else {
                micros.clear();
                return Ok(false);
            };
            micros.push(micro);
            inputs.push((from, n));
        }
        self.check(&inputs, (out, op.shape.slot_count()), false)?;
        Ok(true)
    }

    /// The micro-op of a step, when it has one (checked like [`Layout::closure`]).
    fn micro(&self, lw: &Lowerer, spec: &Spec) -> Lowered<Option<Micro>> {
        match *spec {
            Spec::Op(id) => {
                let op = &lw.ops[id];
                let lookup = matches!(op.kind, Kind::Interp(_));
                if matches!(op.kind, Kind::Concat(_)) || (op.kind.aux_len() > 0 && !lookup) {
                    return Ok(None);
                }
                let out = self.out[id];
                let args: Vec<usize> = op.args.iter().map(|a| self.slot(*a)).collect();
                let micro = if let Kind::Interp(n) = op.kind {
                    // The lookup's interval hint is its one working slot.
                    let aux = self.aux[id];
                    self.check(&[], (aux, 1), true)?;
                    Micro::interp(n, &args, aux, out)
                } else {
                    let constant = |i: usize| op.args.get(i).and_then(|a| lw.const_scalar(*a));
                    Micro::of(op.kind, &args, out, &constant)
                };
                let Some(micro) = micro else {
                    return Ok(None);
                };
                let inputs: Vec<(usize, usize)> = op
                    .args
                    .iter()
                    .zip(&args)
                    .map(|(a, s)| (*s, a.len()))
                    .collect();
                self.check(&inputs, (out, op.shape.slot_count()), false)?;
                Ok(Some(micro))
            }
            Spec::Copy(from, to) => {
                let n = from.len();
                let from_slot = self.slot(from);
                let Some(micro) = Micro::of(Kind::Copy(n as u32), &[from_slot], to, &|_| None)
                else {
                    return Ok(None);
                };
                self.check(&[(from_slot, n)], (to, n), true)?;
                Ok(Some(micro))
            }
            Spec::Guard(..) => Ok(None),
        }
    }

    /// What the listing shows for a step (rendered only when asked for).
    fn note(&self, lw: &Lowerer, spec: &Spec, item: &Item) -> Note {
        let show = |v: &Val| match v.loc {
            Loc::Const(c) => Shown::Const(c),
            _ => Shown::Slot(self.slot(*v)),
        };
        match spec {
            Spec::Op(id) => {
                let op = &lw.ops[*id];
                let args: Vec<Shown> = match op.kind {
                    Kind::Concat(_) => self.remaining[*id].iter().map(|(v, _)| show(v)).collect(),
                    _ => op.args.iter().map(show).collect(),
                };
                Note::Op(op.kind, args, self.out[*id], *item)
            }
            Spec::Copy(from, to) => Note::Copy(show(from), *to, *item),
            Spec::Guard(cond, when, len) => Note::Guard(show(cond), *when, *len, *item),
        }
    }

    /// Check that ranges lie in the slot vector and that the output overlaps no input.
    fn check(
        &self,
        inputs: &[(usize, usize)],
        out: (usize, usize),
        overlap_ok: bool,
    ) -> Lowered<()> {
        let (o, olen) = out;
        if o + olen > self.total {
            return Err(BuildError::new(
                format!("internal: output s{o}+{olen} out of range"),
                None,
            ));
        }
        for (i, len) in inputs {
            if i + len > self.total {
                return Err(BuildError::new(
                    format!("internal: input s{i}+{len} out of range"),
                    None,
                ));
            }
            if !overlap_ok && *i < o + olen && o < i + len {
                return Err(BuildError::new(
                    format!("internal: output s{o}+{olen} overlaps input s{i}+{len}"),
                    None,
                ));
            }
        }
        Ok(())
    }

    fn closure(&self, lw: &Lowerer, id: usize) -> Lowered<Closure> {
        let op = &lw.ops[id];
        let out = self.out[id];
        let out_len = op.shape.slot_count() + op.kind.scratch_len();
        let aux = self.aux[id];
        if op.kind.aux_len() > 0 {
            self.check(&[], (aux, op.kind.aux_len()), true)?;
        }
        if let Kind::Concat(_) = op.kind {
            let mut copies = Vec::new();
            let mut inputs = Vec::new();
            for (part, offset) in &self.remaining[id] {
                let from = self.slot(*part);
                copies.push((from, out + offset, part.len()));
                inputs.push((from, part.len()));
            }
            self.check(&inputs, (out, out_len), false)?;
            return Ok(closures::build(
                op.kind,
                &Wiring {
                    args: &[],
                    out,
                    aux,
                    copies: &copies,
                },
            ));
        }
        let args: Vec<usize> = op.args.iter().map(|a| self.slot(*a)).collect();
        let inputs: Vec<(usize, usize)> = op
            .args
            .iter()
            .zip(&args)
            .map(|(a, s)| (*s, a.len()))
            .collect();
        self.check(&inputs, (out, out_len), false)?;
        Ok(closures::build(
            op.kind,
            &Wiring {
                args: &args,
                out,
                aux,
                copies: &[],
            },
        ))
    }
}

/// An argument as the listing shows it.
#[derive(Clone, Debug)]
enum Shown {
    Slot(usize),
    Const(u32),
}

/// A step as the listing shows it.
#[derive(Clone, Debug)]
enum Note {
    Op(Kind, Vec<Shown>, usize, Item),
    Copy(Shown, usize, Item),
    Guard(Shown, bool, u32, Item),
    Tape(Vec<Note>),
}

#[derive(Clone, Copy)]
enum Spec {
    Op(usize),
    Copy(Val, usize),
    /// Go on when the condition is `true`/`false`, else skip this many steps.
    Guard(Val, bool, u32),
}

struct Emitter<'a, 'm> {
    lw: &'a Lowerer<'m>,
    layout: &'a Layout,
    mark: Vec<u32>,
    hoist_mark: Vec<u32>,
    generation: u32,
    hoist_generation: u32,
    specs: Vec<(Spec, Item)>,
    item: Item,
}

impl Emitter<'_, '_> {
    fn value(&mut self, v: Val, region: u32) {
        if let Some(id) = v.op() {
            self.op(id, region);
        }
    }

    /// True when region `inner` lies inside region `outer` (or is it).
    fn within(&self, inner: u32, outer: u32) -> bool {
        let regions = &self.lw.regions;
        let mut r = inner;
        while regions[r as usize].depth > regions[outer as usize].depth {
            r = regions[r as usize].parent;
        }
        r == outer
    }

    /// Emit, in `region`, every op reachable from `v` that lies outside `branch`.
    fn hoist(&mut self, v: Val, branch: u32, region: u32) {
        let Some(id) = v.op() else {
            return;
        };
        if self.mark[id] == self.generation || self.hoist_mark[id] == self.hoist_generation {
            return;
        }
        let lw = self.lw;
        if self.within(lw.ops[id].region, branch) {
            self.hoist_mark[id] = self.hoist_generation;
            for arg in &lw.ops[id].args {
                self.hoist(*arg, branch, region);
            }
        } else {
            self.op(id, region);
        }
    }

    fn op(&mut self, id: usize, region: u32) {
        if self.mark[id] == self.generation {
            return;
        }
        let lw = self.lw;
        let op = &lw.ops[id];
        if let (Some((then_region, else_region)), [cond, then, otherwise]) =
            (op.branches, op.args.as_slice())
        {
            self.value(*cond, region);
            for (v, branch) in [(*then, then_region), (*otherwise, else_region)] {
                match branch {
                    Some(branch) => {
                        self.hoist_generation += 1;
                        self.hoist(v, branch, region);
                    }
                    None => self.value(v, region),
                }
            }
            for (v, branch, when) in [(*then, then_region, true), (*otherwise, else_region, false)]
            {
                if let Some(branch) = branch {
                    let at = self.specs.len();
                    self.specs.push((Spec::Guard(*cond, when, 0), self.item));
                    self.value(v, branch);
                    let len = self.specs.len() - at - 1;
                    if len == 0 {
                        self.specs.pop();
                    } else {
                        self.specs[at].0 = Spec::Guard(*cond, when, len as u32);
                    }
                }
            }
        } else {
            for arg in &op.args {
                self.value(*arg, region);
            }
        }
        self.mark[id] = self.generation;
        let skip = matches!(op.kind, Kind::Concat(_)) && self.layout.remaining[id].is_empty();
        if !skip {
            self.specs.push((Spec::Op(id), self.item));
        }
    }
}
