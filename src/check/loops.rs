//! Algebraic loops: per-port direct feedthrough through the hierarchy, and cycles of
//! direct-feedthrough edges inside each block, each reported once with its hops.
//!
//! A block's summary says, for each output, which inputs it depends on without a state in
//! between. Children are summarized before their parents (native blocks declare theirs
//! with `from [...]`), so a loop through a child whose output does not depend on the looped
//! input is not a loop.

use std::collections::HashMap;

use super::constant::reads;
use super::consteval::{array_length, whole_index};
use crate::base::{Code, Diagnostic, Span};
use crate::resolve::hir;

/// For each block, for each local (by index): the inputs an output depends on directly.
pub type Feedthrough = Vec<Vec<Vec<hir::LocalId>>>;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Node {
    Local(hir::LocalId),
    /// An input of a child: instance, element (1-based in an array of known length, 0
    /// otherwise), port.
    ChildIn(hir::InstanceId, u32, hir::LocalId),
    /// An output of a child, likewise.
    ChildOut(hir::InstanceId, u32, hir::LocalId),
}

struct Graph {
    nodes: Vec<Node>,
    index: HashMap<Node, usize>,
    /// (from, to, span of the dependency)
    edges: Vec<Vec<(usize, Span)>>,
}

impl Graph {
    fn node(&mut self, node: Node) -> usize {
        if let Some(index) = self.index.get(&node) {
            return *index;
        }
        self.nodes.push(node);
        self.edges.push(Vec::new());
        self.index.insert(node, self.nodes.len() - 1);
        self.nodes.len() - 1
    }

    fn edge(&mut self, from: Node, to: Node, span: Span) {
        let (from, to) = (self.node(from), self.node(to));
        self.edges[from].push((to, span));
    }
}

/// Summaries of every block and L001 for every loop.
pub fn check_loops(
    program: &hir::Program,
    in_cycle: &[bool],
    diagnostics: &mut Vec<Diagnostic>,
) -> Feedthrough {
    let mut summaries: Feedthrough = program
        .blocks
        .iter()
        .map(|block| vec![Vec::new(); block.locals.len()])
        .collect();
    let mut done = vec![false; program.blocks.len()];
    for start in 0..program.blocks.len() {
        // Children first, iteratively.
        let mut stack = vec![(start, false)];
        while let Some((block, expanded)) = stack.pop() {
            if done[block] || in_cycle.get(block).copied().unwrap_or(true) {
                continue;
            }
            if expanded {
                let summary =
                    summarize(program, hir::BlockId(block as u32), &summaries, diagnostics);
                summaries[block] = summary;
                done[block] = true;
                continue;
            }
            stack.push((block, true));
            for instance in &program.blocks[block].instances {
                if let Some(child) = instance.block
                    && !done[child.index()]
                {
                    stack.push((child.index(), false));
                }
            }
        }
    }
    summaries
}

fn summarize(
    program: &hir::Program,
    id: hir::BlockId,
    summaries: &Feedthrough,
    diagnostics: &mut Vec<Diagnostic>,
) -> Vec<Vec<hir::LocalId>> {
    let block = program.block(id);
    let mut result = vec![Vec::new(); block.locals.len()];
    if block.native {
        let inputs: Vec<hir::LocalId> = block
            .locals_of(hir::LocalKind::Input)
            .map(|(local, _)| local)
            .collect();
        for (index, local) in block.locals.iter().enumerate() {
            if local.kind == hir::LocalKind::Output {
                result[index] = local.feedthrough.clone().unwrap_or_else(|| inputs.clone());
            }
        }
        return result;
    }
    let graph = build(program, id, summaries);
    report_cycles(program, block, &graph, diagnostics);
    // Backward reachability from each output to inputs.
    let mut reverse: Vec<Vec<usize>> = vec![Vec::new(); graph.nodes.len()];
    for (from, targets) in graph.edges.iter().enumerate() {
        for (to, _) in targets {
            reverse[*to].push(from);
        }
    }
    for (index, local) in block.locals.iter().enumerate() {
        if local.kind != hir::LocalKind::Output {
            continue;
        }
        let Some(&start) = graph.index.get(&Node::Local(hir::LocalId(index as u32))) else {
            continue;
        };
        let mut seen = vec![false; graph.nodes.len()];
        let mut stack = vec![start];
        seen[start] = true;
        let mut inputs = Vec::new();
        while let Some(node) = stack.pop() {
            if let Node::Local(local_id) = graph.nodes[node]
                && block.local(local_id).kind == hir::LocalKind::Input
            {
                inputs.push(local_id);
            }
            for &previous in &reverse[node] {
                if !seen[previous] {
                    seen[previous] = true;
                    stack.push(previous);
                }
            }
        }
        inputs.sort();
        result[index] = inputs;
    }
    result
}

fn build(program: &hir::Program, id: hir::BlockId, summaries: &Feedthrough) -> Graph {
    let block = program.block(id);
    let mut graph = Graph {
        nodes: Vec::new(),
        index: HashMap::new(),
        edges: Vec::new(),
    };
    // Elements of instance arrays of known length are nodes of their own, so that a chain
    // `arr[1] → arr[2]` is no loop.
    let lengths: Vec<Option<u64>> = block
        .instances
        .iter()
        .map(|instance| {
            instance
                .array
                .as_ref()
                .and_then(|array| array_length(program, id, array))
                .filter(|n| *n <= 10_000)
        })
        .collect();
    let element = |instance: hir::InstanceId, index: Option<&hir::Expr>| -> u32 {
        let (Some(Some(length)), Some(index)) = (lengths.get(instance.index()), index) else {
            return 0;
        };
        match whole_index(program, Some(id), index) {
            Some(k) if k.fract() == 0.0 && k >= 1.0 && k <= *length as f64 => k as u32,
            _ => 0,
        }
    };
    let elements = |instance: hir::InstanceId| -> Vec<u32> {
        match lengths.get(instance.index()) {
            Some(Some(length)) => (1..=*length as u32).collect(),
            _ => vec![0],
        }
    };
    let source = |expr: &hir::Expr| -> Option<Node> {
        match &expr.kind {
            hir::ExprKind::Local(local) => match block.local(*local).kind {
                hir::LocalKind::Input | hir::LocalKind::Let | hir::LocalKind::Output => {
                    Some(Node::Local(*local))
                }
                _ => None,
            },
            hir::ExprKind::InstancePort {
                instance,
                index,
                port,
            } => Some(Node::ChildOut(
                *instance,
                element(*instance, index.as_deref()),
                *port,
            )),
            _ => None,
        }
    };
    let add_reads = |graph: &mut Graph, value: &hir::Expr, to: Node| {
        let mut found = Vec::new();
        reads(value, |read| {
            if let Some(from) = source(read) {
                found.push((from, read.span));
            }
        });
        graph.node(to);
        for (from, span) in found {
            graph.edge(from, to, span);
        }
    };
    for (index, local) in block.locals.iter().enumerate() {
        if local.kind == hir::LocalKind::Let
            && let Some(value) = &local.value
        {
            add_reads(&mut graph, value, Node::Local(hir::LocalId(index as u32)));
        }
    }
    for equation in &block.equations {
        let to = match &equation.target {
            hir::Target::Output(local) => Node::Local(*local),
            hir::Target::InstanceInput {
                instance,
                index,
                port,
                ..
            } => Node::ChildIn(*instance, element(*instance, index.as_deref()), *port),
            // A warning's condition is read at accepted steps only, and feeds nothing.
            hir::Target::Der(_) | hir::Target::Warn(_) => continue,
        };
        add_reads(&mut graph, &equation.value, to);
    }
    for (index, instance) in block.instances.iter().enumerate() {
        let instance_id = hir::InstanceId(index as u32);
        let Some(child) = instance.block else {
            continue;
        };
        for arg in &instance.args {
            let Some(target) = arg.target else { continue };
            if program.block(child).local(target).kind == hir::LocalKind::Input {
                for element in elements(instance_id) {
                    add_reads(
                        &mut graph,
                        &arg.value,
                        Node::ChildIn(instance_id, element, target),
                    );
                }
            }
        }
        let Some(summary) = summaries.get(child.index()) else {
            continue;
        };
        for element in elements(instance_id) {
            for (output, inputs) in summary.iter().enumerate() {
                for input in inputs {
                    graph.edge(
                        Node::ChildIn(instance_id, element, *input),
                        Node::ChildOut(instance_id, element, hir::LocalId(output as u32)),
                        instance.span,
                    );
                }
            }
        }
    }
    graph
}

fn node_name(program: &hir::Program, block: &hir::Block, node: Node) -> String {
    match node {
        Node::Local(local) => block.local(local).name.name.clone(),
        Node::ChildIn(instance, element, port) | Node::ChildOut(instance, element, port) => {
            let inst = &block.instances[instance.index()];
            let port = inst
                .block
                .map(|child| program.block(child).local(port).name.name.clone())
                .unwrap_or_default();
            if element > 0 {
                format!("{}[{element}].{port}", inst.name.name)
            } else {
                format!("{}.{port}", inst.name.name)
            }
        }
    }
}

/// Tarjan's strongly connected components, iteratively; each cyclic component is reported
/// once, as one concrete cycle through it.
fn report_cycles(
    program: &hir::Program,
    block: &hir::Block,
    graph: &Graph,
    diagnostics: &mut Vec<Diagnostic>,
) {
    let successors: Vec<Vec<usize>> = graph
        .edges
        .iter()
        .map(|targets| targets.iter().map(|(to, _)| *to).collect())
        .collect();
    for component in cyclic_components(&successors) {
        report_cycle(program, block, graph, &component, diagnostics);
    }
}

/// The strongly connected components of a graph that contain a cycle (more than one node,
/// or a node with an edge to itself), by Tarjan's algorithm run iteratively.
pub(super) fn cyclic_components(successors: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let count = successors.len();
    let mut index_of = vec![usize::MAX; count];
    let mut low = vec![0usize; count];
    let mut on_stack = vec![false; count];
    let mut stack: Vec<usize> = Vec::new();
    let mut next_index = 0;
    let mut components: Vec<Vec<usize>> = Vec::new();
    for root in 0..count {
        if index_of[root] != usize::MAX {
            continue;
        }
        let mut call: Vec<(usize, usize)> = vec![(root, 0)];
        index_of[root] = next_index;
        low[root] = next_index;
        next_index += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (node, ref mut edge)) = call.last_mut() {
            if *edge < successors[node].len() {
                let next = successors[node][*edge];
                *edge += 1;
                if index_of[next] == usize::MAX {
                    index_of[next] = next_index;
                    low[next] = next_index;
                    next_index += 1;
                    stack.push(next);
                    on_stack[next] = true;
                    call.push((next, 0));
                } else if on_stack[next] {
                    low[node] = low[node].min(index_of[next]);
                }
                continue;
            }
            call.pop();
            if let Some(&(parent, _)) = call.last() {
                low[parent] = low[parent].min(low[node]);
            }
            if low[node] == index_of[node] {
                let mut component = Vec::new();
                while let Some(member) = stack.pop() {
                    on_stack[member] = false;
                    component.push(member);
                    if member == node {
                        break;
                    }
                }
                if component.len() > 1 || successors[node].contains(&node) {
                    components.push(component);
                }
            }
        }
    }
    components
}

fn report_cycle(
    program: &hir::Program,
    block: &hir::Block,
    graph: &Graph,
    component: &[usize],
    diagnostics: &mut Vec<Diagnostic>,
) {
    let member: std::collections::HashSet<usize> = component.iter().copied().collect();
    // Start at the member that comes first in the text, for stable messages.
    let start = component
        .iter()
        .copied()
        .min_by_key(|node| {
            graph.edges[*node]
                .iter()
                .filter(|(to, _)| member.contains(to))
                .map(|(_, span)| span.start)
                .min()
                .unwrap_or(u32::MAX)
        })
        .unwrap_or(component[0]);
    // Breadth-first search for the shortest way back to `start`.
    let mut previous: HashMap<usize, (usize, Span)> = HashMap::new();
    let mut queue = std::collections::VecDeque::from([start]);
    let mut found = false;
    'search: while let Some(node) = queue.pop_front() {
        for &(next, span) in &graph.edges[node] {
            if !member.contains(&next) {
                continue;
            }
            if next == start {
                previous.insert(usize::MAX, (node, span));
                found = true;
                break 'search;
            }
            if let std::collections::hash_map::Entry::Vacant(entry) = previous.entry(next) {
                entry.insert((node, span));
                queue.push_back(next);
            }
        }
    }
    if !found {
        return;
    }
    // Walk back from the closing edge.
    let mut hops: Vec<(usize, usize, Span)> = Vec::new();
    let (mut node, mut span) = previous[&usize::MAX];
    let mut to = start;
    loop {
        hops.push((node, to, span));
        if node == start {
            break;
        }
        let Some(&(before, before_span)) = previous.get(&node) else {
            break;
        };
        to = node;
        node = before;
        span = before_span;
    }
    hops.reverse();
    let mut names: Vec<String> = hops
        .iter()
        .map(|(from, _, _)| node_name(program, block, graph.nodes[*from]))
        .collect();
    names.dedup();
    if let Some(first) = names.first().cloned() {
        names.push(first);
    }
    let primary = hops
        .iter()
        .map(|(_, _, span)| *span)
        .min_by_key(|span| span.start)
        .unwrap_or(block.name.span);
    let mut diagnostic = Diagnostic::new(
        Code::AlgebraicLoop,
        format!(
            "algebraic loop in `{}`: {}",
            block.name.name,
            names.join(" → ")
        ),
        primary,
        "",
    );
    diagnostic.labels.clear();
    for (index, (from, to, span)) in hops.iter().enumerate() {
        let from_name = node_name(program, block, graph.nodes[*from]);
        let to_name = node_name(program, block, graph.nodes[*to]);
        let message = match (graph.nodes[*from], graph.nodes[*to]) {
            (Node::ChildIn(..), Node::ChildOut(..)) => {
                format!("`{to_name}` depends directly on `{from_name}`")
            }
            _ => format!("`{to_name}` reads `{from_name}`"),
        };
        let primary = index == 0;
        diagnostic.labels.push(crate::base::Label {
            span: *span,
            message,
            primary,
        });
    }
    let hint = hops.iter().find(|(from, to, _)| {
        !matches!(
            (graph.nodes[*from], graph.nodes[*to]),
            (Node::ChildIn(..), Node::ChildOut(..))
        )
    });
    let help = match hint {
        Some((from, to, _)) => format!(
            "a state on any hop breaks the loop: e.g. pass `{}` through a lag or integrator (`core::Lag`) or a discrete delay before `{}` uses it, or solve the equation by hand",
            node_name(program, block, graph.nodes[*from]),
            node_name(program, block, graph.nodes[*to])
        ),
        None => "a state on any hop breaks the loop: a lag or integrator (`core::Lag`) or a discrete delay, or solve the equation by hand".to_string(),
    };
    diagnostic = diagnostic.with_help(help);
    diagnostics.push(diagnostic);
}
