//! Very large-scale neighbourhoods (Ahuja, Kumar, Jha and Orlin, 2007): cyclic transfers and
//! ejection chains of tasks among UAVs, found as negative cycles of an improvement graph.
//!
//! **The graph.** A node per attack slot of each UAV (a task, or a spare attack) and one
//! dummy node D. An arc u -> w means "u's attack goes to w's target, and w's attack leaves
//! it" (to go on along w's own arc). Its cost is the change of the surviving value of w's
//! target alone: w_b (q_ib / q_kb - 1) for u of UAV i and w of UAV k on target b; 0 where w
//! is a spare (u's attack is dropped, w's UAV gains the next one's target). D -> w is w
//! leaving its target with no replacement, w_b (1 / q_kb - 1); u -> D is u's attack going
//! to a target outside the cycle, its best such one. An arc exists where the UAV's changed
//! plan still flies.
//!
//! A cycle whose nodes have distinct UAVs and distinct targets changes each touched target
//! once, so its cost is exactly the change of the surviving value: a negative cycle is an
//! improving move. Through D it is an ejection chain (a path), otherwise a cyclic transfer.
//! Swaps are the 2-cycles, relocations the chains D -> u -> D.
//!
//! **The search** is the label-correcting one of the paper: paths grow one arc at a time up
//! to [`MAX_NODES`] nodes, each node keeping the cheapest path of each length that ends
//! there, and each level its [`BEAM`] cheapest paths; only paths whose cost stays negative
//! grow (every negative cycle has a rotation whose partial sums are all negative), and only
//! disjoint ones (no UAV, target or node twice). Each closing arc gives a candidate; the best
//! candidates are re-evaluated exactly (the sink target, order-dependent budgets) and the
//! first that improves is applied. One label per node misses cycles in a search from every
//! node ([`super::FULL_EVERY`] says why that search stays one).

use std::cell::{OnceCell, RefCell};
use std::rc::Rc;

use super::beam::{BEAM, keep_cheapest};
use super::budget::{ByTarget, budget_arcs, budget_sinks};
use super::lists::{Diff, Lists, OUT_ARCS, SINKS, cheapest, free_sinks, merge, shared_arcs};
use super::nodes::{Node, node_weights, nodes_of};
use super::reach::{Found, Reach};
use super::state::State;

/// The most nodes in a cycle. Each level of the search keeps one path per node, so its cost
/// grows with the length only as far as paths stay negative. Twelve, not six: the moves that
/// separate a mu = 2 local optimum from the optimum are often one long cyclic transfer (on
/// `random:100:2:1`, 20 UAVs each handing one target on to the next), and with 12 the 10 s
/// search reaches the optimum on all nine random 100x200x2 and 150x300x2 instances whose
/// optimum the exact solver proved (with six: on five of them), and the flight-budget swarms
/// of 200x40 and 500x100 end where they did (within 0.016% either way). Not 24: at mu = 3
/// with 400 and 500 weapons many improving moves have the full 12 attacks, but with 24 a
/// search costs about twice as much, and 10 s searches of `random:400:3:1` and
/// `random:500:3:1` ended higher (10.78 and 11.12, against 10.73 and 11.00; with 24 only in
/// the searches of the whole graph, 10.78 and 11.03).
pub(crate) const MAX_NODES: usize = 12;

/// Candidate cycles re-evaluated exactly after a search.
const CANDIDATES: usize = 16;

#[derive(Clone, Copy)]
struct Path {
    cost: f64,
    nodes: [u32; MAX_NODES],
    len: usize,
    /// Bit `u % 64` of every UAV u on the path and bit `b % 64` of every target b: a node
    /// whose UAV's and target's bits are both clear is disjoint from the path without a look
    /// at its nodes ([`Graph::disjoint`]).
    uavs: u64,
    targets: u64,
}

/// The bits of [`Path::uavs`] and [`Path::targets`] of a node's UAV and target.
fn key_bits((uav, target): (u32, u32)) -> (u64, u64) {
    let target_bit = match target {
        NO_TARGET => 0,
        t => 1 << (t % 64),
    };
    (1 << (uav % 64), target_bit)
}

impl Path {
    fn nodes(&self) -> &[u32] {
        &self.nodes[..self.len]
    }
}

/// The improvement graph of a state. What each node needs (where its attack may go, its
/// sinks, its cheapest arcs) is computed when the search first reaches it, so a search that
/// starts near a few targets pays for the nodes it visits only.
struct Graph<'s, 'a> {
    st: &'s State<'a>,
    /// How the state differs from the one of the kept candidate lists, where they are kept
    /// and it is near.
    diff: Option<Diff<'s>>,
    nodes: Vec<Node>,
    /// What is kept of the flight checks of earlier graphs, and what this one adds to it.
    reach: &'s Reach,
    found: RefCell<Vec<(Node, Found)>>,
    /// Per node and target: whether the node's UAV can fly its plan with that slot on the
    /// target (`None` for UAVs that fly anything).
    moves_to: Vec<OnceCell<Option<Rc<[bool]>>>>,
    /// Per node: whether its UAV flies its plan without that slot.
    drops: Vec<OnceCell<bool>>,
    /// Per node: its best sink targets and their costs.
    sinks: Vec<OnceCell<Vec<(f64, usize)>>>,
    /// Per node (the dummy last): its [`OUT_ARCS`] cheapest arcs, cheapest first; for the
    /// nodes of UAVs that fly anything, the arcs but the one to D (see [`Graph::shared`]).
    out: Vec<OnceCell<Vec<(f64, u32)>>>,
    /// The arcs of free UAVs, which are the same for all their tasks (and for all their
    /// spare attacks): per UAV, tasks then spares.
    shared: Vec<OnceCell<Vec<(f64, u32)>>>,
    /// Per node: w_b / q_kb and w_b for a task of UAV k on b (0 for spares), so an arc into
    /// it costs one multiply.
    w_over_q: Vec<f64>,
    w_at: Vec<f64>,
    /// The nodes by target, for the arcs of UAVs on a flight budget.
    by_target: ByTarget,
    /// Per node (the dummy last, a UAV of its own): its UAV and its target ([`NO_TARGET`] for
    /// spares and the dummy), for the test of [`Graph::disjoint`].
    keys: Vec<(u32, u32)>,
}

const NO_TARGET: u32 = u32::MAX;

impl<'s, 'a> Graph<'s, 'a> {
    fn new(st: &'s State<'a>, lists: Option<&'s Lists>, reach: &'s Reach) -> Self {
        let nodes = nodes_of(st);
        let n = nodes.len();
        let (w_over_q, w_at) = node_weights(st, &nodes);
        let by_target = ByTarget::new(st, &nodes, &w_over_q);
        let key = |x: &Node| (x.uav as u32, x.target.map_or(NO_TARGET, |b| b as u32));
        let keys = nodes
            .iter()
            .map(key)
            .chain([(st.n_uavs() as u32, NO_TARGET)])
            .collect();
        Graph {
            st,
            diff: lists.and_then(|l| l.diff(st, &nodes, &w_over_q)),
            nodes,
            reach,
            found: RefCell::new(Vec::new()),
            moves_to: (0..n).map(|_| OnceCell::new()).collect(),
            drops: (0..n).map(|_| OnceCell::new()).collect(),
            sinks: (0..n + st.n_uavs()).map(|_| OnceCell::new()).collect(),
            out: (0..=n).map(|_| OnceCell::new()).collect(),
            shared: (0..2 * st.n_uavs()).map(|_| OnceCell::new()).collect(),
            w_over_q,
            w_at,
            by_target,
            keys,
        }
    }

    /// Whether node u's arcs are those of [`Graph::shared`] plus its arc to D.
    fn is_shared(&self, u: usize) -> bool {
        u < self.nodes.len() && self.st.free(self.nodes[u].uav)
    }

    /// The cheapest arcs, but the one to D, of any task (or any spare attack) of a free
    /// UAV: one tight pass over the nodes.
    fn shared(&self, u: usize) -> &[(f64, u32)] {
        let node = self.nodes[u];
        let spare = node.target.is_none();
        self.shared[2 * node.uav + usize::from(spare)].get_or_init(|| {
            let weights = (&self.w_over_q[..], &self.w_at[..]);
            let patched = self
                .diff
                .as_ref()
                .and_then(|d| d.shared(self.st, &self.nodes, weights, node.uav, spare, OUT_ARCS));
            patched.unwrap_or_else(|| {
                shared_arcs(self.st, &self.nodes, weights, node.uav, spare, OUT_ARCS).0
            })
        })
    }

    fn moves_to(&self, x: usize, b: usize) -> bool {
        let st = self.st;
        let n = self.nodes[x];
        if st.free(n.uav) {
            return true;
        }
        self.moves_to[x]
            .get_or_init(|| {
                let plan = &st.plans[n.uav];
                if let Some(row) = self.reach.moves(n.uav, plan, n.k) {
                    return Some(row);
                }
                let row: Rc<[bool]> = (0..st.n_targets())
                    .map(|b| st.changed(n.uav, n.k, Some(b)).is_some())
                    .collect();
                self.found.borrow_mut().push((n, Found::Moves(row.clone())));
                Some(row)
            })
            .as_ref()
            .is_none_or(|m| m[b])
    }

    fn drops(&self, x: usize) -> bool {
        let (st, n) = (self.st, self.nodes[x]);
        if st.free(n.uav) {
            return true;
        }
        *self.drops[x].get_or_init(|| {
            let plan = &st.plans[n.uav];
            if let Some(drops) = self.reach.drops(n.uav, plan, n.k) {
                return drops;
            }
            let drops = st.changed(n.uav, n.k, None).is_some();
            self.found.borrow_mut().push((n, Found::Drops(drops)));
            drops
        })
    }

    /// The best targets for node x's attack, by insertion into a short sorted list:
    /// O(targets). For a free UAV the list is its UAV's, shared by its nodes, and may hold the
    /// node's own target: callers skip it.
    fn sinks(&self, x: usize) -> &[(f64, usize)] {
        let n = self.nodes[x];
        let free = self.st.free(n.uav);
        let key = if free { self.nodes.len() + n.uav } else { x };
        self.sinks[key].get_or_init(|| {
            let st = self.st;
            if free {
                let keep = SINKS + 1;
                let patched = self.diff.as_ref().and_then(|d| d.sinks(st, n.uav, keep));
                return patched.unwrap_or_else(|| free_sinks(st, n.uav, keep).0);
            }
            let moves_to = |b| self.moves_to(x, b);
            let patched = self
                .diff
                .as_ref()
                .and_then(|d| d.budget_sinks(st, n, x, moves_to, SINKS));
            patched.unwrap_or_else(|| budget_sinks(st, n.uav, n.target, moves_to, SINKS))
        })
    }

    /// Node u's cheapest arcs, cheapest first.
    fn out(&self, u: usize) -> &[(f64, u32)] {
        if self.is_shared(u) {
            return self.shared(u);
        }
        self.out[u].get_or_init(|| {
            let d = self.dummy();
            if u == d {
                let mut arcs = Vec::with_capacity(d);
                arcs.extend((0..d).filter_map(|w| self.arc(u, w).map(|c| (c, w as u32))));
                return cheapest(arcs, OUT_ARCS);
            }
            let (st, nodes) = (self.st, &self.nodes[..]);
            let weights = (&self.w_over_q[..], &self.w_at[..]);
            let drops = nodes[u].target.is_some() && self.drops(u);
            let moves_to = |b| self.moves_to(u, b);
            let patched = self
                .diff
                .as_ref()
                .and_then(|diff| diff.budget(st, nodes, weights, u, moves_to, drops, OUT_ARCS));
            let arcs = patched.unwrap_or_else(|| {
                let by = &self.by_target;
                budget_arcs(st, nodes, weights, by, u, moves_to, drops, OUT_ARCS)
            });
            let to_dummy = self.arc(u, d).map(|c| (c, d as u32));
            merge(arcs, to_dummy.into_iter().collect(), OUT_ARCS)
        })
    }

    fn dummy(&self) -> usize {
        self.nodes.len()
    }

    /// The cost of arc u -> w, `None` where there is none.
    fn arc(&self, u: usize, w: usize) -> Option<f64> {
        let st = self.st;
        let d = self.dummy();
        if u == w {
            return None;
        }
        if u == d {
            let n = self.nodes[w];
            return n
                .target
                .map(|b| st.w[b] * (st.inv_q(n.uav, b) - 1.0))
                .filter(|_| self.drops(w));
        }
        let nu = self.nodes[u];
        if w == d {
            // A spare going nowhere changes nothing.
            let best = self
                .sinks(u)
                .iter()
                .find(|s| Some(s.1) != nu.target)
                .map_or(0.0, |s| s.0.min(0.0));
            return (nu.target.is_some() || best < 0.0).then_some(best);
        }
        let nw = self.nodes[w];
        if nu.uav == nw.uav {
            return None;
        }
        match nw.target {
            None if nu.target.is_some() && self.drops(u) => Some(0.0),
            None => None,
            Some(b) => {
                if !self.moves_to(u, b) {
                    return None;
                }
                // As the lists compute it: w_b / q_kb q_ib - w_b.
                Some(self.w_over_q[w] * st.q(nu.uav, b) - self.w_at[w])
            }
        }
    }

    /// Whether node x can extend `path` (no node, UAV or target twice). A node is on the
    /// path only if its UAV is, so clear bits of its UAV and target say so at once.
    #[inline(always)]
    fn disjoint(&self, path: &Path, x: usize) -> bool {
        let (uav, target) = self.keys[x];
        let (uav_bit, target_bit) = key_bits((uav, target));
        if path.uavs & uav_bit == 0 && path.targets & target_bit == 0 {
            return true;
        }
        path.nodes().iter().all(|&y| {
            let (u, t) = self.keys[y as usize];
            y as usize != x && u != uav && (t == NO_TARGET || t != target)
        })
    }

    /// The cheapest closed cycles found, best first; with `near`, only paths that start at
    /// a node on one of those targets (or a spare attack of a UAV with a task on one).
    fn negative_cycles(&self, min_gain: f64, near: Option<&[bool]>) -> Vec<Path> {
        let n = self.nodes.len() + 1;
        let starts = |u: usize| match near {
            None => true,
            Some(near) => self.nodes.get(u).is_some_and(|node| {
                node.target.map_or_else(
                    || self.st.plans[node.uav].iter().any(|&t| near[t]),
                    |t| near[t],
                )
            }),
        };
        let mut level: Vec<Option<Path>> = (0..n)
            .map(|u| {
                if !starts(u) {
                    return None;
                }
                let mut nodes = [0; MAX_NODES];
                nodes[0] = u as u32;
                let (uavs, targets) = key_bits(self.keys[u]);
                Some(Path {
                    cost: 0.0,
                    nodes,
                    len: 1,
                    uavs,
                    targets,
                })
            })
            .collect();
        let mut found: Vec<Path> = Vec::new();
        let mut costs: Vec<f64> = Vec::new();
        for len in 1..=MAX_NODES {
            let mut next: Vec<Option<Path>> = vec![None; n];
            for path in level.iter().flatten() {
                let last = path.nodes[path.len - 1] as usize;
                let first = path.nodes[0] as usize;
                let closed = self.arc(last, first).map(|c| path.cost + c);
                if let Some(cost) = closed.filter(|&c| len > 1 && c < -min_gain) {
                    found.push(Path { cost, ..*path });
                }
                if len == MAX_NODES {
                    continue;
                }
                for &(c, x) in self.out(last) {
                    if path.cost + c >= -min_gain {
                        // The list is sorted: no later arc keeps the path negative.
                        break;
                    }
                    self.grow(path, x as usize, c, min_gain, &mut next);
                }
                // A shared list leaves out the arc to D.
                let to_dummy = self.is_shared(last).then(|| self.arc(last, n - 1));
                if let Some(c) = to_dummy.flatten() {
                    self.grow(path, n - 1, c, min_gain, &mut next);
                }
            }
            keep_cheapest(&mut next, BEAM, |p| p.cost, &mut costs);
            level = next;
        }
        found.sort_by(|a, b| a.cost.total_cmp(&b.cost));
        found.truncate(CANDIDATES);
        found
    }

    /// Grows `path` by the arc to x, into `next` where it is the cheapest path of its length
    /// ending at x, negative and disjoint.
    #[inline(always)]
    fn grow(&self, path: &Path, x: usize, c: f64, min_gain: f64, next: &mut [Option<Path>]) {
        let cost = path.cost + c;
        if cost >= -min_gain || next[x].is_some_and(|p| p.cost <= cost) || !self.disjoint(path, x) {
            return;
        }
        let (uav_bit, target_bit) = key_bits(self.keys[x]);
        let mut grown = *path;
        grown.nodes[path.len] = x as u32;
        grown.len = path.len + 1;
        grown.cost = cost;
        grown.uavs |= uav_bit;
        grown.targets |= target_bit;
        next[x] = Some(grown);
    }

    /// The new plans of a cycle's UAVs, if each flies.
    fn plans_of(&self, cycle: &[u32]) -> Option<Changes> {
        let st = self.st;
        let d = self.dummy();
        let targets: Vec<usize> = cycle
            .iter()
            .filter(|&&x| x as usize != d)
            .filter_map(|&x| self.nodes[x as usize].target)
            .collect();
        let mut changes = Vec::new();
        for (pos, &x) in cycle.iter().enumerate() {
            let x = x as usize;
            if x == d {
                continue;
            }
            let next = cycle[(pos + 1) % cycle.len()] as usize;
            let node = self.nodes[x];
            let to = if next == d {
                self.sinks(x)
                    .iter()
                    .find(|(c, b)| *c < 0.0 && !targets.contains(b))
                    .map(|&(_, b)| b)
            } else {
                self.nodes[next].target
            };
            if node.target.is_none() && to.is_none() {
                continue;
            }
            changes.push((node.uav, st.changed(node.uav, node.k, to)?));
        }
        Some(changes)
    }
}

/// The candidate lists of `st`, to patch for the states near it; the flight checks they
/// need are taken from `reach` and kept there.
pub(crate) fn lists_of(st: &State, reach: &mut Reach) -> Lists {
    let (lists, found) = {
        let graph = Graph::new(st, None, reach);
        let lists = Lists::new(st, |u, b| graph.moves_to(u, b), |u| graph.drops(u));
        (lists, graph.found.into_inner())
    };
    keep_found(st, reach, found);
    lists
}

/// Keeps in `reach` the flight checks a graph of `st` computed.
fn keep_found(st: &State, reach: &mut Reach, found: Vec<(Node, Found)>) {
    for (n, found) in found {
        reach.keep((n.uav, &st.plans[n.uav], st.attacks(n.uav)), n.k, found);
    }
}

/// The new plans of a move's UAVs.
type Changes = Vec<(usize, Vec<usize>)>;

/// Finds and applies one improving cyclic transfer or ejection chain, and returns the
/// targets it touched; `None` when the best candidates of the search all fail the exact
/// check. With `near` (a flag per target), only cycles through those targets are sought.
pub(crate) fn improve_by_cycle(
    st: &mut State,
    lists: Option<&Lists>,
    reach: &mut Reach,
    min_gain: f64,
    near: Option<&[bool]>,
) -> Option<Vec<usize>> {
    let (moves, found): (Vec<Changes>, _) = {
        let graph = Graph::new(st, lists, reach);
        let moves = graph
            .negative_cycles(min_gain, near)
            .iter()
            .filter_map(|c| graph.plans_of(c.nodes()))
            .collect();
        (moves, graph.found.into_inner())
    };
    keep_found(st, reach, found);
    for changes in moves {
        let touched: Vec<usize> = changes
            .iter()
            .flat_map(|(i, plan)| st.plans[*i].iter().chain(plan).copied())
            .collect();
        if st.try_plans(changes, min_gain).is_some() {
            return Some(touched);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use uav_model::generator::{Formation, GeneratorConfig, generate};
    use uav_model::{DistanceModel, Solution};

    use super::*;
    use crate::vlsn::state::Tables;

    /// A swarm on flight budgets (either distance model) and random plans that fly, some
    /// attacks left spare.
    fn budget_swarm(round: u64, rng: &mut ChaCha8Rng) -> (uav_model::Scenario, Solution) {
        let config = GeneratorConfig {
            n_uavs: rng.random_range(20..60),
            formation: Formation::Uniform {
                count: rng.random_range(4..30),
            },
            distance_model: if round.is_multiple_of(2) {
                DistanceModel::Sequential
            } else {
                DistanceModel::FromStart
            },
            ..GeneratorConfig::default()
        };
        let s = generate(&config, round);
        let plans = {
            let tables = Tables::new(&s);
            let mut st = State::new(&s, &tables, &Solution::new(vec![vec![]; s.n_uavs()]));
            random_moves(&mut st, 3 * s.n_uavs(), rng);
            st.solution()
        };
        (s, plans)
    }

    /// `count` random changes of a slot's target, each where the plan still flies.
    fn random_moves(st: &mut State, count: usize, rng: &mut ChaCha8Rng) {
        for _ in 0..count {
            let i = rng.random_range(0..st.n_uavs());
            let k = rng.random_range(0..st.attacks(i));
            let b = rng.random_range(0..st.n_targets());
            if let Some(plan) = st.changed(i, k, Some(b)) {
                st.set_plan(i, plan);
            }
        }
    }

    /// Every node's list is the `OUT_ARCS` cheapest of all its arcs, ties to the lower node:
    /// the lists of the UAVs on a flight budget, read target by target, miss none.
    #[test]
    fn out_lists_are_the_cheapest_of_all_arcs() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut budget_nodes = 0;
        for round in 0..24 {
            let (s, plans) = budget_swarm(round, &mut rng);
            let tables = Tables::new(&s);
            let st = State::new(&s, &tables, &plans);
            let reach = Reach::new(s.n_uavs());
            let graph = Graph::new(&st, None, &reach);
            let n = graph.nodes.len() + 1;
            for u in (0..n).filter(|&u| !graph.is_shared(u)) {
                let all: Vec<(f64, u32)> = (0..n)
                    .filter_map(|w| graph.arc(u, w).map(|c| (c, w as u32)))
                    .collect();
                assert_eq!(graph.out(u), &cheapest(all, OUT_ARCS)[..], "node {u}");
                budget_nodes += 1;
            }
        }
        assert!(budget_nodes > 1000, "{budget_nodes}");
    }

    /// The lists of a state near the reference, patched from the reference's (and from the
    /// flight checks kept in `reach`), are the lists computed afresh.
    #[test]
    fn patched_budget_lists_are_the_lists_computed_afresh() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut patched, mut compared) = (0, 0);
        for round in 0..24 {
            let (s, plans) = budget_swarm(round, &mut rng);
            let tables = Tables::new(&s);
            let reference = State::new(&s, &tables, &plans);
            let mut reach = Reach::new(s.n_uavs());
            let lists = lists_of(&reference, &mut reach);
            let mut near = reference.clone();
            random_moves(&mut near, rng.random_range(1..=4), &mut rng);
            let kept = Graph::new(&near, Some(&lists), &reach);
            let nothing_kept = Reach::new(s.n_uavs());
            let fresh = Graph::new(&near, None, &nothing_kept);
            patched += usize::from(kept.diff.is_some());
            for u in 0..=fresh.nodes.len() {
                assert_eq!(kept.out(u), fresh.out(u), "round {round}, node {u}");
                if u < fresh.nodes.len() {
                    assert_eq!(kept.sinks(u), fresh.sinks(u), "round {round}, node {u}");
                }
                compared += 1;
            }
        }
        assert!(patched > 12 && compared > 1000, "{patched} {compared}");
    }
}
