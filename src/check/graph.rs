//! Orders over the small dependency graphs of the checker and of elaboration (lets,
//! constants, params): successors in, an order out. Iterative, so that a chain of 100 000
//! lets cannot exhaust the stack. It knows nothing of what the nodes are.

/// Post-order of a graph (every node after its successors), iteratively.
pub fn dependency_order(successors: &[Vec<usize>]) -> Vec<usize> {
    let mut visited = vec![false; successors.len()];
    let mut order = Vec::with_capacity(successors.len());
    for root in 0..successors.len() {
        if visited[root] {
            continue;
        }
        visited[root] = true;
        let mut stack = vec![(root, 0usize)];
        while let Some(&mut (node, ref mut next)) = stack.last_mut() {
            if let Some(&successor) = successors[node].get(*next) {
                *next += 1;
                if !visited[successor] {
                    visited[successor] = true;
                    stack.push((successor, 0));
                }
            } else {
                order.push(node);
                stack.pop();
            }
        }
    }
    order
}
