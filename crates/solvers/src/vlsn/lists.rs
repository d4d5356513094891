//! The candidate lists of the graph's nodes (their best sink targets, their cheapest arcs)
//! kept for one reference state, the search's best solution (or an earlier one while the best
//! stays near it, [`Lists::still_near`]), and patched for the states near it: per free UAV
//! (its nodes share their lists), and per node of a UAV on a flight budget.
//!
//! Most of an improvement graph's cost is these lists: O(targets) and O(attacks) per node
//! it visits. A kick changes a few targets, so a list of the reference, a few entries longer
//! than the graph keeps ([`MARGIN`]), holds all but those few entries of the list of the
//! kicked state: [`Diff`] drops the entries whose target or surviving value changed and adds
//! those entries anew, O(list + changes) per node. A budget UAV's list is patched only where
//! its plan is the reference's (where it may fly depends on its plan). The patched list is
//! the list the graph would compute from scratch (ties broken alike), or it is not used.
//!
//! The free UAVs' lists computed from scratch are here too, for [`super::cycles`] to use
//! where nothing is kept; the budget UAVs' are in [`super::budget`].

use super::budget::{ByTarget, budget_arcs, budget_sinks};
use super::dirty::DirtyNodes;
use super::nodes::{Node, node_weights, nodes_of};
use super::state::State;

/// Arcs kept per node, its cheapest: the paths grow only along these (a candidate list), so a
/// level of the search costs O(nodes x OUT_ARCS) instead of O(nodes^2).
pub(super) const OUT_ARCS: usize = 32;

/// Sink targets kept per node, best first (one more for a free UAV, whose list may hold the
/// node's own target).
pub(super) const SINKS: usize = 4;

/// The cost of the arc from a node of free UAV `i` (a spare one with `spare`) into node x,
/// but the one to D: `None` where there is none.
#[inline]
pub(super) fn shared_arc(
    nodes: &[Node],
    w_over_q: &[f64],
    w_at: &[f64],
    q: &[f64],
    i: usize,
    spare: bool,
    x: usize,
) -> Option<f64> {
    let other = nodes[x];
    if other.uav == i {
        return None;
    }
    match other.target {
        Some(b) => Some(w_over_q[x] * q[b] - w_at[x]),
        // A task of a free UAV can always be dropped.
        None if !spare => Some(0.0),
        None => None,
    }
}

/// The `limit` cheapest arcs of [`shared_arc`] into any node, cheapest first, and whether
/// they are all of them.
pub(super) fn shared_arcs(
    st: &State,
    nodes: &[Node],
    (w_over_q, w_at): (&[f64], &[f64]),
    i: usize,
    spare: bool,
    limit: usize,
) -> (Vec<(f64, u32)>, bool) {
    let q = st.q_row(i);
    let mut arcs: Vec<(f64, u32)> = Vec::with_capacity(nodes.len());
    arcs.extend(
        (0..nodes.len()).filter_map(|x| {
            shared_arc(nodes, w_over_q, w_at, q, i, spare, x).map(|c| (c, x as u32))
        }),
    );
    let all = arcs.len() <= limit;
    (cheapest(arcs, limit), all)
}

/// The `keep` best targets of free UAV i by the change of their surviving value, best first
/// (ties: the lower target), and whether they are all of them.
pub(super) fn free_sinks(st: &State, i: usize, keep: usize) -> (Vec<(f64, usize)>, bool) {
    let mut best: Vec<(f64, usize)> = Vec::with_capacity(keep + 1);
    for (b, q) in st.q_row(i).iter().enumerate() {
        let c = st.w[b] * (q - 1.0);
        if best.len() == keep && c >= best[keep - 1].0 {
            continue;
        }
        let at = best.partition_point(|e| e.0 <= c);
        best.insert(at, (c, b));
        best.truncate(keep);
    }
    (best, st.n_targets() <= keep)
}

/// The `limit` cheapest of `arcs`, cheapest first (ties: the lower node).
pub(super) fn cheapest(mut arcs: Vec<(f64, u32)>, limit: usize) -> Vec<(f64, u32)> {
    let order = |a: &(f64, u32), b: &(f64, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    if arcs.len() > limit {
        arcs.select_nth_unstable_by(limit, order);
        arcs.truncate(limit);
    }
    arcs.sort_unstable_by(order);
    arcs
}

/// Entries kept beyond what a graph uses, for the ones a kick changes.
const MARGIN: usize = 24;

/// A new best solution keeps the lists of the last while at most one node in this many
/// differs ([`Lists::still_near`]). Where every UAV is free (WTA), recomputing the lists at
/// every new best took 10-14% of the search's instructions (cachegrind, `KICKS=100-150`);
/// keeping them saved 12.3% on `random:500:3:2`, 6.7% on `random:300:3:1` (at 16) and 3.0%
/// on `random:400:2:3`, and cost 3.4% on `random:200:2:2` (at 16). With UAVs on a budget,
/// nearly every new best changes one's plan, and the lists are recomputed as before.
const REBUILD_SHARE: usize = 12;

/// A list of the reference and whether it holds every candidate.
type Kept<T> = Option<(Vec<T>, bool)>;

/// The free UAVs' lists of a reference state.
pub(crate) struct Lists {
    w: Vec<f64>,
    targets: Vec<Option<usize>>,
    /// Per UAV (free ones only): its best sink targets.
    sinks: Vec<Kept<(f64, usize)>>,
    /// Per UAV and kind of node (task, spare; free UAVs only): its cheapest arcs.
    shared: Vec<Kept<(f64, u32)>>,
    /// Per node of a UAV on a flight budget: its cheapest arcs but the one to D, and its
    /// best sink targets.
    budget: Vec<Kept<(f64, u32)>>,
    budget_sinks: Vec<Kept<(f64, usize)>>,
}

impl Lists {
    /// The lists of `st`; for the nodes of UAVs on a flight budget, from where each may go:
    /// per node, whether it `moves_to` a target, and whether it `drops` its task.
    pub fn new(
        st: &State,
        moves_to: impl Fn(usize, usize) -> bool,
        drops: impl Fn(usize) -> bool,
    ) -> Self {
        let nodes = nodes_of(st);
        let (w_over_q, w_at) = node_weights(st, &nodes);
        let weights = (&w_over_q[..], &w_at[..]);
        let by_target = ByTarget::new(st, &nodes, &w_over_q);
        let limit = OUT_ARCS + MARGIN;
        let budget = (0..nodes.len())
            .map(|u| {
                (!st.free(nodes[u].uav)).then(|| {
                    let drops = nodes[u].target.is_some() && drops(u);
                    let moves = |b| moves_to(u, b);
                    let list = budget_arcs(st, &nodes, weights, &by_target, u, moves, drops, limit);
                    let all = list.len() < limit;
                    (list, all)
                })
            })
            .collect();
        let keep = SINKS + MARGIN;
        let budget_sinks = (0..nodes.len())
            .map(|x| {
                let n = nodes[x];
                (!st.free(n.uav)).then(|| {
                    let list = budget_sinks(st, n.uav, n.target, |b| moves_to(x, b), keep);
                    let all = list.len() < keep;
                    (list, all)
                })
            })
            .collect();
        let nu = st.n_uavs();
        let mut sinks = vec![None; nu];
        let mut shared = vec![None; 2 * nu];
        for i in (0..nu).filter(|&i| st.free(i)) {
            sinks[i] = Some(free_sinks(st, i, SINKS + 1 + MARGIN));
            let limit = OUT_ARCS + MARGIN;
            if !st.plans[i].is_empty() {
                shared[2 * i] = Some(shared_arcs(st, &nodes, weights, i, false, limit));
            }
            if st.plans[i].len() < st.attacks(i) {
                shared[2 * i + 1] = Some(shared_arcs(st, &nodes, weights, i, true, limit));
            }
        }
        Lists {
            w: st.w.clone(),
            targets: nodes.iter().map(|x| x.target).collect(),
            sinks,
            shared,
            budget,
            budget_sinks,
        }
    }

    /// Whether target b's surviving value in `st` is not the reference's, to the bit.
    fn value_changed(&self, st: &State, b: usize) -> bool {
        st.w[b].to_bits() != self.w[b].to_bits()
    }

    /// Whether the lists still serve the graphs of `st` and the states near it as well as
    /// lists of `st` itself would, so a new best solution need not recompute them: every UAV
    /// on a flight budget flies the reference's plan (its lists are patched only then), and
    /// at most one node in [`REBUILD_SHARE`] differs from the reference's (its target, or
    /// the target's surviving value).
    pub fn still_near(&self, st: &State) -> bool {
        let (mut at, mut dirty) = (0, 0);
        for (i, plan) in st.plans.iter().enumerate() {
            for k in 0..st.attacks(i) {
                let target = plan.get(k).copied();
                if target != self.targets[at] {
                    if !st.free(i) {
                        return false;
                    }
                    dirty += 1;
                } else if target.is_some_and(|b| self.value_changed(st, b)) {
                    dirty += 1;
                }
                at += 1;
            }
        }
        REBUILD_SHARE * dirty <= self.targets.len()
    }

    /// How `st` (with these nodes and their [`node_weights`]' w_b / q_kb) differs from the
    /// reference; `None` where it differs in more than a quarter of its nodes, and patching
    /// would not pay.
    pub fn diff(&self, st: &State, nodes: &[Node], w_over_q: &[f64]) -> Option<Diff<'_>> {
        let changed: Vec<bool> = (0..st.n_targets())
            .map(|b| self.value_changed(st, b))
            .collect();
        let dirty_node: Vec<bool> = nodes
            .iter()
            .zip(&self.targets)
            .map(|(x, &was)| x.target != was || x.target.is_some_and(|b| changed[b]))
            .collect();
        let dirty_nodes: Vec<u32> = (0..nodes.len() as u32)
            .filter(|&x| dirty_node[x as usize])
            .collect();
        if 4 * dirty_nodes.len() > nodes.len() {
            return None;
        }
        // A UAV's plan is the reference's where each of its slots holds the same target.
        let mut same_plan = vec![true; st.n_uavs()];
        for (x, &was) in nodes.iter().zip(&self.targets) {
            if x.target != was {
                same_plan[x.uav] = false;
            }
        }
        Some(Diff {
            lists: self,
            same_plan,
            dirty_targets: (0..changed.len()).filter(|&b| changed[b]).collect(),
            changed,
            dirty_node,
            dirty: DirtyNodes::new(nodes, w_over_q, &dirty_nodes),
        })
    }
}

/// What changed between the reference and a state near it.
pub(crate) struct Diff<'l> {
    lists: &'l Lists,
    /// Per target: whether its surviving value changed; the ones that did.
    changed: Vec<bool>,
    dirty_targets: Vec<usize>,
    /// Per node: whether its target or that target's surviving value changed; the ones that
    /// did.
    dirty_node: Vec<bool>,
    dirty: DirtyNodes,
    /// Per UAV: whether its plan is the reference's (so are then where its slots may go).
    same_plan: Vec<bool>,
}

impl Diff<'_> {
    /// Free UAV i's `keep` best sinks in `st`, from the reference's; `None` where too many of
    /// the reference's changed.
    pub fn sinks(&self, st: &State, i: usize, keep: usize) -> Option<Vec<(f64, usize)>> {
        let (kept, all) = self.lists.sinks[i].as_ref()?;
        let mut list: Vec<(f64, usize)> = Vec::with_capacity(kept.len());
        list.extend(kept.iter().filter(|&&(_, b)| !self.changed[b]));
        if !all && list.len() < keep {
            return None;
        }
        let q = st.q_row(i);
        let mut fresh = Vec::with_capacity(self.dirty_targets.len());
        fresh.extend(
            self.dirty_targets
                .iter()
                .map(|&b| (st.w[b] * (q[b] - 1.0), b)),
        );
        Some(merge(list, fresh, keep))
    }

    /// The `limit` cheapest arcs of a node of free UAV i (a spare one with `spare`) in `st`,
    /// from the reference's; `None` where too many of the reference's changed.
    pub fn shared(
        &self,
        st: &State,
        nodes: &[Node],
        (w_over_q, w_at): (&[f64], &[f64]),
        i: usize,
        spare: bool,
        limit: usize,
    ) -> Option<Vec<(f64, u32)>> {
        let (kept, all) = self.lists.shared[2 * i + usize::from(spare)].as_ref()?;
        let mut list: Vec<(f64, u32)> = Vec::with_capacity(kept.len());
        list.extend(kept.iter().filter(|&&(_, x)| !self.dirty_node[x as usize]));
        if !all && list.len() < limit {
            return None;
        }
        // As `shared_arc` gives them; past the limit-th kept arc, none makes the list.
        let last = list.get(limit.wrapping_sub(1)).map(|e| e.0);
        let weights = (w_over_q, w_at);
        let mut fresh = self.dirty.task_arcs(st, nodes, weights, i, |_| true, last);
        if !spare {
            self.dirty.spare_arcs(nodes, i, &mut fresh);
        }
        Some(merge(list, fresh, limit))
    }
}

impl Diff<'_> {
    /// The `limit` cheapest arcs but the one to D of node u of a UAV on a flight budget in
    /// `st`, from the reference's, as [`budget_arcs`] gives them; `None` where its UAV's plan
    /// changed or too many of the reference's arcs did.
    #[allow(clippy::too_many_arguments)]
    pub fn budget(
        &self,
        st: &State,
        nodes: &[Node],
        (w_over_q, w_at): (&[f64], &[f64]),
        u: usize,
        moves_to: impl Fn(usize) -> bool,
        drops: bool,
        limit: usize,
    ) -> Option<Vec<(f64, u32)>> {
        let i = nodes[u].uav;
        if !self.same_plan[i] {
            return None;
        }
        let (kept, all) = self.lists.budget[u].as_ref()?;
        let mut list: Vec<(f64, u32)> = Vec::with_capacity(kept.len());
        list.extend(kept.iter().filter(|&&(_, x)| !self.dirty_node[x as usize]));
        if !all && list.len() < limit {
            return None;
        }
        // Past the limit-th kept arc, none makes the list.
        let last = list.get(limit.wrapping_sub(1)).map(|e| e.0);
        let weights = (w_over_q, w_at);
        let mut fresh = self.dirty.task_arcs(st, nodes, weights, i, moves_to, last);
        if nodes[u].target.is_some() && drops {
            self.dirty.spare_arcs(nodes, i, &mut fresh);
        }
        Some(merge(list, fresh, limit))
    }

    /// The `keep` best sinks of node x of a UAV on a flight budget in `st`, from the
    /// reference's, as [`budget_sinks`] gives them; `None` where its UAV's plan changed or too
    /// many of the reference's sinks did.
    pub fn budget_sinks(
        &self,
        st: &State,
        x: Node,
        node: usize,
        moves_to: impl Fn(usize) -> bool,
        keep: usize,
    ) -> Option<Vec<(f64, usize)>> {
        if !self.same_plan[x.uav] {
            return None;
        }
        let (kept, all) = self.lists.budget_sinks[node].as_ref()?;
        let mut list: Vec<(f64, usize)> = Vec::with_capacity(kept.len());
        list.extend(kept.iter().filter(|&&(_, b)| !self.changed[b]));
        if !all && list.len() < keep {
            return None;
        }
        let q = st.q_row(x.uav);
        let mut fresh = Vec::with_capacity(self.dirty_targets.len());
        fresh.extend(
            self.dirty_targets
                .iter()
                .filter(|&&b| Some(b) != x.target && moves_to(b))
                .map(|&b| (st.w[b] * (q[b] - 1.0), b)),
        );
        Some(merge(list, fresh, keep))
    }
}

/// The `limit` cheapest of a sorted list and some fresh entries, cheapest first (ties: the
/// lower id), as a sort of them all would give: the fresh ones are sorted, then merged.
pub(super) fn merge<T: Copy + Ord>(
    kept: Vec<(f64, T)>,
    mut fresh: Vec<(f64, T)>,
    limit: usize,
) -> Vec<(f64, T)> {
    let order = |a: &(f64, T), b: &(f64, T)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    // A fresh entry past the limit-th kept one never makes the list.
    if let Some(last) = kept.get(limit.wrapping_sub(1)) {
        fresh.retain(|e| order(e, last).is_lt());
    }
    if fresh.is_empty() {
        let mut kept = kept;
        kept.truncate(limit);
        return kept;
    }
    if let [one] = fresh[..] {
        // One entry: into its place.
        let mut kept = kept;
        let at = kept.partition_point(|e| order(e, &one).is_le());
        kept.insert(at, one);
        kept.truncate(limit);
        return kept;
    }
    fresh.sort_unstable_by(order);
    let mut out = Vec::with_capacity(limit.min(kept.len() + fresh.len()));
    let (mut a, mut b) = (kept.into_iter().peekable(), fresh.into_iter().peekable());
    while out.len() < limit {
        let next = match (a.peek(), b.peek()) {
            (Some(x), Some(y)) if order(x, y).is_le() => a.next(),
            (Some(_), Some(_)) => b.next(),
            (Some(_), None) => a.next(),
            (None, _) => b.next(),
        };
        let Some(next) = next else { break };
        out.push(next);
    }
    out
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use uav_model::Solution;

    use super::*;
    use crate::vlsn::state::Tables;

    /// A WTA instance (every UAV free) of `w` weapons with `mu` attacks each and 2w targets.
    fn wta(w: usize, mu: u32, rng: &mut ChaCha8Rng) -> uav_model::Scenario {
        uav_model::generator::random_wta("t", w, mu, rng)
    }

    /// A random plan for every UAV, some attacks left spare.
    fn random_plans(s: &uav_model::Scenario, rng: &mut ChaCha8Rng) -> Solution {
        let plans = s
            .uavs
            .iter()
            .map(|u| {
                let n = rng.random_range(0..=u.attacks as usize);
                (0..n).map(|_| rng.random_range(0..s.n_targets())).collect()
            })
            .collect();
        Solution::new(plans)
    }

    /// Wherever a patched list is given, it is the list the graph computes from scratch.
    #[test]
    fn patched_lists_are_the_lists_computed_afresh() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut patched, mut fell_back) = (0, 0);
        for round in 0..40 {
            let s = wta(30, 1 + round % 3, &mut rng);
            let tables = Tables::new(&s);
            let reference = State::new(&s, &tables, &random_plans(&s, &mut rng));
            let lists = Lists::new(&reference, |_, _| true, |_| true);
            let mut near = reference.clone();
            for _ in 0..rng.random_range(1..=6) {
                let i = rng.random_range(0..s.n_uavs());
                let k = rng.random_range(0..near.attacks(i));
                let to = rng
                    .random_bool(0.9)
                    .then(|| rng.random_range(0..s.n_targets()));
                if let Some(plan) = near.changed(i, k, to) {
                    near.set_plan(i, plan);
                }
            }
            let nodes = nodes_of(&near);
            let (w_over_q, w_at) = node_weights(&near, &nodes);
            let weights = (&w_over_q[..], &w_at[..]);
            let Some(diff) = lists.diff(&near, &nodes, &w_over_q) else {
                fell_back += 1;
                continue;
            };
            for i in 0..s.n_uavs() {
                let keep = SINKS + 1;
                match diff.sinks(&near, i, keep) {
                    Some(list) => {
                        assert_eq!(list, free_sinks(&near, i, keep).0);
                        patched += 1;
                    }
                    None => fell_back += 1,
                }
                for spare in [false, true] {
                    let fresh = shared_arcs(&near, &nodes, weights, i, spare, OUT_ARCS).0;
                    match diff.shared(&near, &nodes, weights, i, spare, OUT_ARCS) {
                        Some(list) => {
                            assert_eq!(list, fresh);
                            patched += 1;
                        }
                        None => fell_back += 1,
                    }
                }
            }
        }
        // Both ways are exercised.
        assert!(patched > 1000 && fell_back > 0, "{patched} {fell_back}");
    }

    /// A free UAV's new plan keeps the lists while few nodes differ; many changes, or one
    /// plan of a UAV on a flight budget, do not.
    #[test]
    fn lists_stay_near_until_a_budget_plan_or_many_nodes_change() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let s = wta(60, 2, &mut rng);
        let tables = Tables::new(&s);
        let reference = State::new(&s, &tables, &random_plans(&s, &mut rng));
        let lists = Lists::new(&reference, |_, _| true, |_| true);
        assert!(lists.still_near(&reference));
        let mut near = reference.clone();
        let (i, b) = (
            0,
            (reference.plans[0].first().copied().unwrap_or(0) + 1) % s.n_targets(),
        );
        let plan = near
            .changed(i, 0, Some(b))
            .expect("a free UAV flies anything");
        near.set_plan(i, plan);
        assert!(lists.still_near(&near), "one free UAV's move");
        for i in 0..s.n_uavs() {
            let b = rng.random_range(0..s.n_targets());
            if let Some(plan) = near.changed(i, 0, Some(b)) {
                near.set_plan(i, plan);
            }
        }
        assert!(!lists.still_near(&near), "most nodes changed");

        let config = uav_model::generator::GeneratorConfig {
            distance_model: uav_model::DistanceModel::FromStart,
            ..uav_model::generator::GeneratorConfig::paper(20, 10)
        };
        let s = uav_model::generator::generate(&config, 3);
        let tables = Tables::new(&s);
        let reference = State::new(&s, &tables, &Solution::new(vec![vec![]; s.n_uavs()]));
        let lists = Lists::new(&reference, |_, _| true, |_| true);
        let i = (0..s.n_uavs())
            .find(|&i| !reference.free(i))
            .expect("a UAV on a budget");
        let moved = (0..s.n_targets()).find_map(|b| reference.changed(i, 0, Some(b)));
        let mut near = reference.clone();
        near.set_plan(i, moved.expect("a target in range"));
        assert!(!lists.still_near(&near), "a budget UAV's new plan");
    }
}
