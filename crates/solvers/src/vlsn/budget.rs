//! The candidate lists of a node of a UAV on a flight budget, computed from scratch: its
//! best sink targets and its cheapest arcs, among the targets it can fly to with its plan.
//!
//! A free UAV's arcs are the same for all its nodes and cost one pass over the nodes; a
//! budget UAV's differ per node, so they are read target by target, cheapest possible arc
//! first ([`ByTarget`]), until no target left can hold one of the cheapest.

use super::nodes::Node;
use super::state::State;

/// The `keep` best targets for slot `k` of UAV i on a flight budget by the change of their
/// surviving value, best first (ties: the lower target): but the slot's own target and those
/// it `moves_to` none of.
pub(super) fn budget_sinks(
    st: &State,
    i: usize,
    own: Option<usize>,
    moves_to: impl Fn(usize) -> bool,
    keep: usize,
) -> Vec<(f64, usize)> {
    let mut best: Vec<(f64, usize)> = Vec::with_capacity(keep + 1);
    for (b, q) in st.q_row(i).iter().enumerate() {
        if Some(b) == own {
            continue;
        }
        let c = st.w[b] * (q - 1.0);
        if best.len() == keep && c >= best[keep - 1].0 || !moves_to(b) {
            continue;
        }
        let at = best.partition_point(|e| e.0 <= c);
        best.insert(at, (c, b));
        best.truncate(keep);
    }
    best
}

/// The nodes on each target (in node order) and the spare ones, with the smallest w_b / q_kb
/// among each target's nodes (its cheapest arc from any UAV i: w_b / q_kb q_ib - w_b): what
/// the arcs of a UAV on a flight budget are read from.
pub(super) struct ByTarget {
    /// Target b's nodes are `on[start[b]..start[b + 1]]`.
    start: Vec<usize>,
    on: Vec<u32>,
    spares: Vec<u32>,
    least: Vec<f64>,
}

impl ByTarget {
    pub fn new(st: &State, nodes: &[Node], w_over_q: &[f64]) -> Self {
        let nv = st.n_targets();
        let mut count = vec![0; nv + 1];
        let mut least = vec![f64::INFINITY; nv];
        for (x, node) in nodes.iter().enumerate() {
            if let Some(b) = node.target {
                count[b + 1] += 1;
                least[b] = least[b].min(w_over_q[x]);
            }
        }
        for b in 0..nv {
            count[b + 1] += count[b];
        }
        let start = count.clone();
        let mut on = vec![0; start[nv]];
        let mut spares = Vec::new();
        for (x, node) in nodes.iter().enumerate() {
            match node.target {
                Some(b) => {
                    on[count[b]] = x as u32;
                    count[b] += 1;
                }
                None => spares.push(x as u32),
            }
        }
        ByTarget {
            start,
            on,
            spares,
            least,
        }
    }
}

/// Targets whose bounds [`budget_arcs`] sorts first.
const FIRST_TARGETS: usize = 12;

/// The `limit` cheapest arcs out of node u of a UAV on a flight budget but its arc to D,
/// cheapest first (ties: the lower node), as [`cheapest`](super::lists::cheapest) of all of
/// them gives: to the spare attacks of other UAVs (cost 0, where u's task `drops`), and to
/// the tasks of other UAVs on each target b its UAV `moves_to`. The targets are visited by the cheapest arc they could
/// hold (from [`ByTarget`]'s smallest w_b / q_kb), and the visit stops at the first that could
/// hold none of the `limit` cheapest: O(targets) and a few targets' nodes, instead of
/// O(nodes).
#[allow(clippy::too_many_arguments)]
pub(super) fn budget_arcs(
    st: &State,
    nodes: &[Node],
    (w_over_q, w_at): (&[f64], &[f64]),
    by: &ByTarget,
    u: usize,
    moves_to: impl Fn(usize) -> bool,
    drops: bool,
    limit: usize,
) -> Vec<(f64, u32)> {
    let i = nodes[u].uav;
    let q = st.q_row(i);
    let mut kept = Worst::new(limit);
    if nodes[u].target.is_some() && drops {
        // All cost 0: past a full list, no later (higher) spare gets in.
        for &x in by.spares.iter().filter(|&&x| nodes[x as usize].uav != i) {
            if !kept.offer(0.0, x) {
                break;
            }
        }
    }
    // The targets cheapest bound first; most visits end after a few of them, so only the
    // first few are sorted, the rest when they are reached.
    let mut bounds: Vec<(f64, usize)> = (0..st.n_targets())
        .filter(|&b| by.start[b] < by.start[b + 1] && moves_to(b))
        .map(|b| (by.least[b] * q[b] - st.w[b], b))
        .collect();
    let order = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    let head = FIRST_TARGETS.min(bounds.len());
    if head < bounds.len() {
        bounds.select_nth_unstable_by(head, order);
    }
    bounds[..head].sort_unstable_by(order);
    for at in 0..bounds.len() {
        if at == head {
            bounds[head..].sort_unstable_by(order);
        }
        let (bound, b) = bounds[at];
        if kept.beyond(bound) {
            break;
        }
        for &x in &by.on[by.start[b]..by.start[b + 1]] {
            if nodes[x as usize].uav != i {
                let x = x as usize;
                kept.offer(w_over_q[x] * q[b] - w_at[x], x as u32);
            }
        }
    }
    kept.into_sorted()
}

/// The `limit` cheapest arcs offered so far, cheapest first (ties: the lower node): a short
/// sorted list, as [`cheapest`](super::lists::cheapest) of all of them would give.
struct Worst {
    arcs: Vec<(f64, u32)>,
    limit: usize,
}

impl Worst {
    fn new(limit: usize) -> Self {
        Worst {
            arcs: Vec::with_capacity(limit + 1),
            limit,
        }
    }

    /// Keeps the arc if it is among the `limit` cheapest so far; says whether it is.
    fn offer(&mut self, cost: f64, x: u32) -> bool {
        let before = |e: &(f64, u32)| e.0.total_cmp(&cost).then(e.1.cmp(&x)).is_lt();
        if self.arcs.len() == self.limit && self.arcs.last().is_none_or(before) {
            return false;
        }
        let at = self.arcs.partition_point(before);
        self.arcs.insert(at, (cost, x));
        self.arcs.truncate(self.limit);
        true
    }

    /// Whether no arc of this cost or more can get in.
    fn beyond(&self, cost: f64) -> bool {
        self.arcs.len() == self.limit && self.arcs.last().is_some_and(|w| cost > w.0)
    }

    fn into_sorted(self) -> Vec<(f64, u32)> {
        self.arcs
    }
}
