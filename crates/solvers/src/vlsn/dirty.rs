//! The nodes of a state near the reference of the kept lists ([`super::lists`]) that differ
//! from the reference's, grouped so that a list patch offers arcs only into those that can
//! make the list.

use super::nodes::Node;
use super::state::State;

/// The nodes whose target or its surviving value changed, by target, each target's with
/// the smallest w_b / q_kb among them: an arc into any of them from UAV i costs at least
/// that times q_ib, less w_b (the product and the difference round monotonically), so a
/// patch passes over a target whose bound is past the last entry that can make its list.
pub(super) struct DirtyNodes {
    /// Per target with dirty tasks: the target, the least w_b / q_kb, its nodes in `on`.
    groups: Vec<(usize, f64, std::ops::Range<usize>)>,
    on: Vec<u32>,
    /// The dirty spare attacks.
    spares: Vec<u32>,
}

impl DirtyNodes {
    pub fn new(nodes: &[Node], w_over_q: &[f64], dirty: &[u32]) -> Self {
        let mut tasks: Vec<(usize, u32)> = Vec::with_capacity(dirty.len());
        let mut spares = Vec::new();
        for &x in dirty {
            match nodes[x as usize].target {
                Some(b) => tasks.push((b, x)),
                None => spares.push(x),
            }
        }
        tasks.sort_unstable();
        let on: Vec<u32> = tasks.iter().map(|t| t.1).collect();
        let mut groups: Vec<(usize, f64, std::ops::Range<usize>)> = Vec::new();
        for (at, &(b, x)) in tasks.iter().enumerate() {
            let weight = w_over_q[x as usize];
            match groups.last_mut() {
                Some(g) if g.0 == b => {
                    g.1 = g.1.min(weight);
                    g.2.end = at + 1;
                }
                _ => groups.push((b, weight, at..at + 1)),
            }
        }
        DirtyNodes { groups, on, spares }
    }

    /// The arcs from a node of UAV i into the dirty tasks, but those of UAV i itself, those
    /// of targets it does not `moves_to` and those of targets whose bound is past `last`.
    pub fn task_arcs(
        &self,
        st: &State,
        nodes: &[Node],
        (w_over_q, w_at): (&[f64], &[f64]),
        i: usize,
        moves_to: impl Fn(usize) -> bool,
        last: Option<f64>,
    ) -> Vec<(f64, u32)> {
        let mut out = Vec::new();
        let q = st.q_row(i);
        for (b, least, range) in &self.groups {
            let b = *b;
            if last.is_some_and(|last| least * q[b] - st.w[b] > last) || !moves_to(b) {
                continue;
            }
            let others = self.on[range.clone()]
                .iter()
                .filter(|&&x| nodes[x as usize].uav != i);
            out.extend(others.map(|&x| (w_over_q[x as usize] * q[b] - w_at[x as usize], x)));
        }
        out
    }

    /// The arcs of cost 0 into the dirty spare attacks of UAVs other than i.
    pub fn spare_arcs(&self, nodes: &[Node], i: usize, out: &mut Vec<(f64, u32)>) {
        let others = self.spares.iter().filter(|&&x| nodes[x as usize].uav != i);
        out.extend(others.map(|&x| (0.0, x)));
    }
}
