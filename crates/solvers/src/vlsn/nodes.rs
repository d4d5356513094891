//! The nodes of the improvement graph, one per attack slot of each UAV, and the weights an
//! arc into each costs.

use super::state::State;

/// A node of the graph: attack slot `k` of `uav`, and its target (`None`: a spare attack).
#[derive(Clone, Copy)]
pub(super) struct Node {
    pub uav: usize,
    pub k: usize,
    pub target: Option<usize>,
}

/// The nodes of a state, every attack slot of every UAV in order: the same indices in every
/// state of one scenario.
pub(super) fn nodes_of(st: &State) -> Vec<Node> {
    let mut nodes = Vec::new();
    for i in 0..st.n_uavs() {
        for k in 0..st.attacks(i) {
            nodes.push(Node {
                uav: i,
                k,
                target: st.plans[i].get(k).copied(),
            });
        }
    }
    nodes
}

/// Per node: w_b / q_kb and w_b for a task of UAV k on b (0 for spares), so an arc into it
/// costs one multiply.
pub(super) fn node_weights(st: &State, nodes: &[Node]) -> (Vec<f64>, Vec<f64>) {
    let w_over_q = nodes
        .iter()
        .map(|x| x.target.map_or(0.0, |b| st.w[b] * st.inv_q(x.uav, b)))
        .collect();
    let w_at = nodes
        .iter()
        .map(|x| x.target.map_or(0.0, |b| st.w[b]))
        .collect();
    (w_over_q, w_at)
}
