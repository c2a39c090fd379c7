//! Structure of blocks and of the instance tree: every signal defined exactly once, unused
//! names, blocks that contain themselves, and size limits.

use std::collections::HashMap;

use super::constant::reads;
use super::consteval::{self, ConstEnv, Value};
use crate::base::{Code, Diagnostic, Span};
use crate::resolve::hir;
use crate::syntax::ast;

/// Largest number of instances in one model.
pub const MAX_INSTANCES: u64 = 1_000_000;
/// Deepest nesting of instances.
pub const MAX_DEPTH: usize = 64;

/// Definitions and uses inside each block.
pub fn check_block(program: &hir::Program, id: hir::BlockId, diagnostics: &mut Vec<Diagnostic>) {
    let block = program.block(id);
    // A native block has no equations; a block with a syntax error would only repeat it.
    if block.native || block.has_syntax_errors {
        return;
    }
    // Who defines each output and state derivative.
    let mut defined: HashMap<hir::LocalId, Span> = HashMap::new();
    let mut derived: HashMap<hir::LocalId, Span> = HashMap::new();
    // (instance, port, element index if constant) → span of the driver.
    let mut driven: HashMap<(hir::InstanceId, hir::LocalId, Option<i64>), Span> = HashMap::new();
    for (index, instance) in block.instances.iter().enumerate() {
        for arg in &instance.args {
            if let Some(target) = arg.target {
                driven.insert((hir::InstanceId(index as u32), target, None), arg.name.span);
            }
        }
    }
    for equation in &block.equations {
        match &equation.target {
            hir::Target::Output(local) => twice(
                &mut defined,
                *local,
                equation.span,
                block,
                diagnostics,
                "output",
            ),
            hir::Target::Warn(_) => {}
            hir::Target::Der(local) => twice(
                &mut derived,
                *local,
                equation.span,
                block,
                diagnostics,
                "derivative of",
            ),
            hir::Target::InstanceInput {
                instance,
                index,
                port,
                span,
            } => {
                let element = index
                    .as_deref()
                    .and_then(|index| {
                        consteval::eval(
                            index,
                            ConstEnv {
                                program,
                                block: Some(id),
                                locals: None,
                            },
                        )
                    })
                    .and_then(|value| value.scalar())
                    .map(|value| value as i64);
                let all = (*instance, *port, None);
                if let Some(previous) = driven.get(&all).copied().or_else(|| {
                    element
                        .and_then(|element| driven.get(&(*instance, *port, Some(element))).copied())
                }) {
                    let name = port_name(program, block, *instance, *port);
                    diagnostics.push(
                        Diagnostic::new(Code::MultipleDrivers, format!("input `{name}` is driven twice"), *span, "driven again here")
                            .with_label(previous, "first driven here")
                            .with_help("an input takes one signal; add the two with a `let` if that is what you mean"),
                    );
                    continue;
                }
                driven.insert((*instance, *port, element), *span);
            }
        }
    }
    for (index, local) in block.locals.iter().enumerate() {
        let local_id = hir::LocalId(index as u32);
        match local.kind {
            hir::LocalKind::Output if !defined.contains_key(&local_id) => diagnostics.push(
                Diagnostic::new(
                    Code::UndefinedOutput,
                    format!("output `{}` is never defined", local.name.name),
                    local.name.span,
                    "no equation defines it",
                )
                .with_help(format!("add an equation `{} = …`", local.name.name)),
            ),
            hir::LocalKind::State if !derived.contains_key(&local_id) => diagnostics.push(
                Diagnostic::new(
                    Code::StateWithoutDerivative,
                    format!("state `{}` has no derivative", local.name.name),
                    local.name.span,
                    "no `der` equation",
                )
                .with_help(format!("add `der {} = …`", local.name.name)),
            ),
            _ => {}
        }
    }
    let driven_ports: std::collections::HashSet<(hir::InstanceId, hir::LocalId)> = driven
        .keys()
        .map(|(instance, port, _)| (*instance, *port))
        .collect();
    for (index, instance) in block.instances.iter().enumerate() {
        let Some(child) = instance.block else {
            continue;
        };
        let child_block = program.block(child);
        // Checked here, not per input: a block without inputs can be arrayed too.
        if let Some(length) = instance
            .array
            .as_ref()
            .and_then(|array| consteval::array_length(program, id, array))
            && length > MAX_INSTANCES
        {
            diagnostics.push(
                Diagnostic::new(
                    Code::LimitExceeded,
                    format!("instance array of {length} elements"),
                    instance.span,
                    "too many instances",
                )
                .with_help(format!("a model holds at most {MAX_INSTANCES} instances")),
            );
        }
        for (port, local) in child_block.locals_of(hir::LocalKind::Input) {
            let instance_id = hir::InstanceId(index as u32);
            let any = driven_ports.contains(&(instance_id, port));
            // An instance array with a known length: every element needs its driver.
            let length = instance
                .array
                .as_ref()
                .and_then(|array| consteval::array_length(program, id, array));
            let all = driven.contains_key(&(instance_id, port, None));
            if let (true, false, Some(length)) = (any, all, length)
                && local.value.is_none()
                && length <= 10_000
            {
                let missing: Vec<String> = (1..=length as i64)
                    .filter(|element| !driven.contains_key(&(instance_id, port, Some(*element))))
                    .map(|element| {
                        format!("`{}[{element}].{}`", instance.name.name, local.name.name)
                    })
                    .collect();
                if !missing.is_empty() {
                    let shown: Vec<String> = missing.iter().take(8).cloned().collect();
                    let more = if missing.len() > 8 {
                        format!(" and {} more", missing.len() - 8)
                    } else {
                        String::new()
                    };
                    diagnostics.push(
                        Diagnostic::new(Code::UndrivenInput, format!("input {}{more} not driven", shown.join(", ")), instance.name.span, format!("{} element(s) need a signal", missing.len()))
                            .with_label(local.name.span, "declared here without a default")
                            .with_help(format!("connect each element, `{}[k].{} = …`, or pass it to all in the instantiation", instance.name.name, local.name.name)),
                    );
                }
            }
            if !any && local.value.is_none() {
                diagnostics.push(
                    Diagnostic::new(
                        Code::UndrivenInput,
                        format!(
                            "input `{}.{}` is not driven",
                            instance.name.name, local.name.name
                        ),
                        instance.name.span,
                        format!("`{}` needs a signal", local.name.name),
                    )
                    .with_label(local.name.span, "declared here without a default")
                    .with_help(format!(
                        "connect it, `{}.{} = …`, or pass it: `{}({} = …)`",
                        instance.name.name, local.name.name, child_block.name.name, local.name.name
                    )),
                );
            }
        }
    }
    unused(program, id, diagnostics);
}

fn port_name(
    program: &hir::Program,
    block: &hir::Block,
    instance: hir::InstanceId,
    port: hir::LocalId,
) -> String {
    let inst = &block.instances[instance.index()];
    let port = inst
        .block
        .map(|child| program.block(child).local(port).name.name.clone())
        .unwrap_or_default();
    format!("{}.{port}", inst.name.name)
}

fn twice(
    map: &mut HashMap<hir::LocalId, Span>,
    local: hir::LocalId,
    span: Span,
    block: &hir::Block,
    diagnostics: &mut Vec<Diagnostic>,
    what: &str,
) {
    if let Some(previous) = map.get(&local) {
        diagnostics.push(
            Diagnostic::new(
                Code::MultipleDrivers,
                format!("{what} `{}` is defined twice", block.local(local).name.name),
                span,
                "defined again here",
            )
            .with_label(*previous, "first defined here")
            .with_help("keep one equation"),
        );
        return;
    }
    map.insert(local, span);
}

/// Lets nothing reads, inputs nothing reads, child outputs nothing reads.
fn unused(program: &hir::Program, id: hir::BlockId, diagnostics: &mut Vec<Diagnostic>) {
    let block = program.block(id);
    let mut read_locals = vec![false; block.locals.len()];
    let mut read_ports: HashMap<(hir::InstanceId, hir::LocalId), ()> = HashMap::new();
    let mut visit = |expr: &hir::Expr| match &expr.kind {
        hir::ExprKind::Local(local) => {
            if let Some(flag) = read_locals.get_mut(local.index()) {
                *flag = true;
            }
        }
        hir::ExprKind::InstancePort { instance, port, .. } => {
            read_ports.insert((*instance, *port), ());
        }
        _ => {}
    };
    for local in &block.locals {
        if let Some(value) = &local.value {
            reads(value, &mut visit);
        }
    }
    for instance in &block.instances {
        for arg in &instance.args {
            reads(&arg.value, &mut visit);
        }
        if let Some(array) = &instance.array {
            reads(&array.iter, &mut visit);
        }
    }
    for dropped in &block.dropped {
        reads(dropped, &mut visit);
    }
    for equation in &block.equations {
        reads(&equation.value, &mut visit);
        if let hir::Target::InstanceInput {
            index: Some(index), ..
        } = &equation.target
        {
            reads(index, &mut visit);
        }
    }
    for (index, local) in block.locals.iter().enumerate() {
        // A leading `_` says "unused on purpose".
        if read_locals[index] || local.name.name.starts_with('_') {
            continue;
        }
        match local.kind {
            hir::LocalKind::Let => diagnostics.push(
                Diagnostic::new(
                    Code::UnusedLet,
                    format!("`{}` is never used", local.name.name),
                    local.name.span,
                    "never read",
                )
                .with_help(format!(
                    "remove it, or prefix it with `_` (`_{}`) to keep it for logging",
                    local.name.name
                )),
            ),
            hir::LocalKind::Input => diagnostics.push(
                Diagnostic::new(
                    Code::UnusedInput,
                    format!("input `{}` is never used", local.name.name),
                    local.name.span,
                    "never read",
                )
                .with_help("remove it, or prefix it with `_` to keep the port"),
            ),
            _ => {}
        }
    }
    for (index, instance) in block.instances.iter().enumerate() {
        let Some(child) = instance.block else {
            continue;
        };
        let outputs: Vec<String> = program
            .block(child)
            .locals_of(hir::LocalKind::Output)
            .filter(|(port, _)| !read_ports.contains_key(&(hir::InstanceId(index as u32), *port)))
            .map(|(_, local)| format!("`{}`", local.name.name))
            .collect();
        let total = program
            .block(child)
            .locals_of(hir::LocalKind::Output)
            .count();
        if !outputs.is_empty() && total > 0 && !instance.name.name.starts_with('_') {
            diagnostics.push(
                Diagnostic::new(
                    Code::UnusedOutput,
                    format!(
                        "output{} {} of `{}` never read",
                        if outputs.len() == 1 { "" } else { "s" },
                        outputs.join(", "),
                        instance.name.name
                    ),
                    instance.name.span,
                    "instance with unread outputs",
                )
                .with_help(format!(
                    "connect them, or name the instance `_{}` if they are not needed",
                    instance.name.name
                )),
            );
        }
    }
}

/// Blocks that contain themselves: each cycle of the block graph once, with its chain.
pub fn check_recursion(program: &hir::Program, diagnostics: &mut Vec<Diagnostic>) -> Vec<bool> {
    let count = program.blocks.len();
    let mut in_cycle = vec![false; count];
    let mut state = vec![0u8; count]; // 0 new, 1 on stack, 2 done
    for start in 0..count {
        if state[start] != 0 {
            continue;
        }
        // Iterative depth-first search keeping the path of (block, instance index).
        let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
        state[start] = 1;
        while let Some((block, next)) = stack.last().copied() {
            let instances = &program.blocks[block].instances;
            if next >= instances.len() {
                state[block] = 2;
                stack.pop();
                continue;
            }
            if let Some(last) = stack.last_mut() {
                last.1 += 1;
            }
            let Some(child) = instances[next].block else {
                continue;
            };
            let child = child.index();
            match state[child] {
                0 => {
                    state[child] = 1;
                    stack.push((child, 0));
                }
                1 => {
                    let from = stack.iter().position(|(b, _)| *b == child).unwrap_or(0);
                    let chain: Vec<(usize, usize)> = stack[from..]
                        .iter()
                        .map(|(b, n)| (*b, n.saturating_sub(1)))
                        .collect();
                    report_cycle(program, &chain, diagnostics);
                    for (b, _) in &chain {
                        in_cycle[*b] = true;
                    }
                }
                _ => {}
            }
        }
    }
    in_cycle
}

fn report_cycle(
    program: &hir::Program,
    chain: &[(usize, usize)],
    diagnostics: &mut Vec<Diagnostic>,
) {
    let mut names: Vec<String> = chain
        .iter()
        .map(|(block, _)| program.blocks[*block].name.name.clone())
        .collect();
    if let Some(first) = names.first().cloned() {
        names.push(first);
    }
    let (first_block, first_instance) = chain[chain.len() - 1];
    let instance = &program.blocks[first_block].instances[first_instance];
    let mut diagnostic = Diagnostic::new(
        Code::RecursiveBlock,
        if chain.len() == 1 { format!("block `{}` instantiates itself", names[0]) } else { format!("block `{}` instantiates itself through other blocks", names[0]) },
        instance.span,
        "this instance closes the cycle",
    )
    .with_note(format!("the chain: {}", names.join(" → ")))
    .with_help("a block cannot contain itself; break the chain or use an instance array of a different block");
    for (block, index) in &chain[..chain.len() - 1] {
        let instance = &program.blocks[*block].instances[*index];
        diagnostic = diagnostic.with_label(
            instance.span,
            format!(
                "`{}` contains `{}`",
                program.blocks[*block].name.name, instance.block_name.name
            ),
        );
    }
    diagnostics.push(diagnostic);
}

/// Walk the instance tree of every sim's model, folding params, and enforce the limits.
pub fn check_instance_trees(
    program: &hir::Program,
    in_cycle: &[bool],
    diagnostics: &mut Vec<Diagnostic>,
) {
    for study in &program.studies {
        if study.kind != ast::StudyKind::Sim {
            continue;
        }
        for stmt in &study.stmts {
            let hir::StudyStmt::Setting { key, value, .. } = stmt else {
                continue;
            };
            let (true, hir::ExprKind::Model(instance)) = (key.name == "model", &value.kind) else {
                continue;
            };
            let Some(root) = instance.block else { continue };
            if in_cycle.get(root.index()).copied().unwrap_or(true) {
                continue;
            }
            let args: Vec<(hir::LocalId, Option<Value>)> = instance
                .args
                .iter()
                .filter_map(|arg| {
                    Some((
                        arg.target?,
                        consteval::eval(
                            &arg.value,
                            ConstEnv {
                                program,
                                block: None,
                                locals: None,
                            },
                        ),
                    ))
                })
                .collect();
            let mut walk = TreeWalk {
                program,
                in_cycle,
                count: 0,
                reported: false,
                diagnostics,
                span: instance.span,
                faults: std::collections::HashSet::new(),
            };
            walk.visit(root, &args, 1);
        }
    }
}

struct TreeWalk<'w> {
    program: &'w hir::Program,
    in_cycle: &'w [bool],
    count: u64,
    reported: bool,
    diagnostics: &'w mut Vec<Diagnostic>,
    span: Span,
    /// Values that are not finite with the params of some instance (T010), reported once
    /// per expression however many instances share it.
    faults: std::collections::HashSet<Span>,
}

impl TreeWalk<'_> {
    fn visit(
        &mut self,
        block_id: hir::BlockId,
        args: &[(hir::LocalId, Option<Value>)],
        depth: usize,
    ) {
        if self.reported {
            return;
        }
        self.count += 1;
        if self.count > MAX_INSTANCES || depth > MAX_DEPTH {
            self.reported = true;
            let (what, limit) = if depth > MAX_DEPTH {
                ("is nested deeper than", MAX_DEPTH as u64)
            } else {
                ("has more instances than", MAX_INSTANCES)
            };
            self.diagnostics.push(
                Diagnostic::new(
                    Code::LimitExceeded,
                    format!("the model {what} {limit}"),
                    self.span,
                    "this model",
                )
                .with_help("reduce the size of instance arrays or the depth of the hierarchy"),
            );
            return;
        }
        let block = self.program.block(block_id);
        // Param values: arguments, else defaults in declaration order.
        let mut values: Vec<Option<Value>> = vec![None; block.locals.len()];
        for (index, local) in block.locals.iter().enumerate() {
            if local.kind != hir::LocalKind::Param {
                continue;
            }
            let given = args
                .iter()
                .find(|(target, _)| target.index() == index)
                .map(|(_, value)| value.clone());
            values[index] = match given {
                Some(value) => value,
                None => local.value.as_ref().and_then(|default| {
                    self.fold(
                        default,
                        ConstEnv {
                            program: self.program,
                            block: Some(block_id),
                            locals: Some(&values),
                        },
                    )
                }),
            };
        }
        for instance in &block.instances {
            let Some(child) = instance.block else {
                continue;
            };
            if self.in_cycle.get(child.index()).copied().unwrap_or(true) {
                continue;
            }
            let elements: Vec<Option<Value>> = match &instance.array {
                None => vec![None],
                Some(array) => match self.iterate(block_id, &values, array) {
                    Some(elements) => elements
                        .into_iter()
                        .map(|value| Some(Value::Scalar(value)))
                        .collect(),
                    None => continue,
                },
            };
            for element in elements {
                if self.reported {
                    return;
                }
                // The array's variable is bound in place and unbound after, not in a copy
                // of every local per element: a copy made the walk O(instances × locals).
                let bound = match (&instance.array, element) {
                    (Some(array), Some(element)) => values
                        .get_mut(array.var.index())
                        .map(|slot| (array.var.index(), slot.replace(element))),
                    _ => None,
                };
                let child_args: Vec<(hir::LocalId, Option<Value>)> = instance
                    .args
                    .iter()
                    .filter_map(|arg| {
                        let value = self.fold(
                            &arg.value,
                            ConstEnv {
                                program: self.program,
                                block: Some(block_id),
                                locals: Some(&values),
                            },
                        );
                        Some((arg.target?, value))
                    })
                    .collect();
                if let Some((index, previous)) = bound
                    && let Some(slot) = values.get_mut(index)
                {
                    *slot = previous;
                }
                self.visit(child, &child_args, depth + 1);
            }
        }
    }

    /// Fold a param's value with the params of its instance; one that is not finite only
    /// with them (the checker reported those that are not finite without) is T010.
    fn fold(&mut self, expr: &hir::Expr, env: ConstEnv) -> Option<Value> {
        let (value, fault) = consteval::eval_traced(expr, env);
        if let Some(fault) = fault
            && !self.faults.contains(&expr.span)
            && consteval::eval(
                expr,
                ConstEnv {
                    locals: None,
                    ..env
                },
            )
            .is_none()
        {
            self.faults.insert(expr.span);
            self.diagnostics.push(
                fault.diagnostic(expr.span).with_note(
                    "with the params this instance is given; other instances may differ",
                ),
            );
        }
        value
    }

    /// The values an instance array iterates over.
    fn iterate(
        &mut self,
        block: hir::BlockId,
        values: &[Option<Value>],
        array: &hir::ArraySpec,
    ) -> Option<Vec<f64>> {
        let env = ConstEnv {
            program: self.program,
            block: Some(block),
            locals: Some(values),
        };
        match &array.iter.kind {
            hir::ExprKind::Range { lo, hi } => {
                let (lo_value, hi_value) = (
                    consteval::eval(lo, env)?.scalar()?,
                    consteval::eval(hi, env)?.scalar()?,
                );
                if lo_value.fract() != 0.0 || hi_value.fract() != 0.0 {
                    self.diagnostics.push(Diagnostic::new(
                        Code::InvalidArgument,
                        "range bounds must be whole numbers",
                        array.iter.span,
                        "not whole",
                    ));
                    return None;
                }
                let length = hi_value - lo_value + 1.0;
                // A constant array that is too long was reported with its block.
                let constant = consteval::array_length(self.program, block, array).is_some();
                if length > MAX_INSTANCES as f64 && constant {
                    self.reported = true;
                    return None;
                }
                if length > MAX_INSTANCES as f64 {
                    self.reported = true;
                    self.diagnostics.push(
                        Diagnostic::new(
                            Code::LimitExceeded,
                            format!("instance array of {length} elements"),
                            array.iter.span,
                            "too many instances",
                        )
                        .with_help(format!("a model holds at most {MAX_INSTANCES} instances")),
                    );
                    return None;
                }
                if length < 1.0 {
                    return Some(Vec::new());
                }
                Some((0..length as u64).map(|k| lo_value + k as f64).collect())
            }
            _ => match consteval::eval(&array.iter, env)? {
                Value::Vector(values) => Some(values),
                _ => None,
            },
        }
    }
}
