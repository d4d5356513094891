//! The cheap moves, each evaluated in O(1) from the surviving values: **relocate** one task
//! (or fill a spare attack) to the target where it lowers the surviving value most, and
//! **swap** two tasks of two UAVs. A pass applies every improving move it meets.

use super::state::State;

/// Moves each task (and each spare attack) to its best target where that helps; says
/// whether anything moved.
pub(crate) fn relocate_pass(st: &mut State, min_gain: f64) -> bool {
    let nv = st.n_targets();
    let mut moved = false;
    let mut candidates: Vec<(f64, usize)> = Vec::new();
    for i in 0..st.n_uavs() {
        for k in 0..st.attacks(i) {
            let a = st.plans[i].get(k).copied();
            let leave = a.map_or(0.0, |a| st.w[a] * (st.inv_q(i, a) - 1.0));
            candidates.clear();
            for b in (0..nv).filter(|&b| Some(b) != a) {
                let d = leave + st.w[b] * (st.q(i, b) - 1.0);
                if d < -min_gain {
                    candidates.push((d, b));
                }
            }
            if candidates.is_empty() {
                continue;
            }
            candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
            // A free UAV flies its best candidate; others try them in order.
            let tries = if st.free(i) { 1 } else { candidates.len() };
            for &(_, b) in &candidates[..tries] {
                let plan = st.changed(i, k, Some(b));
                if plan.is_some_and(|plan| st.try_plans(vec![(i, plan)], min_gain).is_some()) {
                    moved = true;
                    break;
                }
            }
        }
    }
    moved
}

/// A task: its UAV, its position in the plan, its target.
#[derive(Clone, Copy)]
struct Task {
    uav: usize,
    k: usize,
    target: usize,
}

fn tasks(st: &State) -> Vec<Task> {
    st.plans
        .iter()
        .enumerate()
        .flat_map(|(uav, plan)| {
            plan.iter()
                .enumerate()
                .map(move |(k, &target)| Task { uav, k, target })
        })
        .collect()
}

/// Exchanges the targets of two tasks of different UAVs where that helps; says whether
/// anything moved.
pub(crate) fn swap_pass(st: &mut State, min_gain: f64) -> bool {
    let mut list = tasks(st);
    let mut moved = false;
    for x in 0..list.len() {
        for y in x + 1..list.len() {
            let (u, v) = (list[x], list[y]);
            let (a, b) = (u.target, v.target);
            if u.uav == v.uav || a == b {
                continue;
            }
            let d = st.w[a] * (st.q(v.uav, a) * st.inv_q(u.uav, a) - 1.0)
                + st.w[b] * (st.q(u.uav, b) * st.inv_q(v.uav, b) - 1.0);
            if d >= -min_gain {
                continue;
            }
            let (Some(pu), Some(pv)) = (
                st.changed(u.uav, u.k, Some(b)),
                st.changed(v.uav, v.k, Some(a)),
            ) else {
                continue;
            };
            if st
                .try_plans(vec![(u.uav, pu), (v.uav, pv)], min_gain)
                .is_some()
            {
                moved = true;
                // Plans may have been reordered: the list follows them.
                list = tasks(st);
            }
        }
    }
    moved
}

/// Candidate moves kept per target by [`settle`], best first; more than one because a
/// budget-bound UAV's best move may not fly.
const TRIES: usize = 8;

/// The descent after a small change: only moves that touch a *dirty* target (one whose
/// surviving value changed) are examined, and a move applied makes its targets dirty in
/// turn, until no dirty target is left. At each dirty target j: the best attack to move onto
/// j, the best new target for each attack on j, and the best swap of an attack on j with one
/// elsewhere; O(attacks + targets) per target, where a full pass is O(attacks x targets).
///
/// Every target it made dirty is flagged in `touched`.
pub(crate) fn settle(st: &mut State, dirty: &mut Vec<usize>, touched: &mut [bool], min_gain: f64) {
    let mut queued = vec![false; st.n_targets()];
    for &j in dirty.iter() {
        queued[j] = true;
        touched[j] = true;
    }
    let mut candidates: Vec<(f64, Move)> = Vec::new();
    let mut slots = Slots::new(st);
    while let Some(j) = dirty.pop() {
        queued[j] = false;
        candidates.clear();
        moves_at(st, &slots, j, min_gain, &mut candidates);
        best_first(&mut candidates, TRIES);
        for &(_, m) in &candidates {
            let Some(changes) = m.plans(st) else { continue };
            let moved: Vec<usize> = changes
                .iter()
                .flat_map(|(i, plan)| st.plans[*i].iter().chain(plan).copied())
                .collect();
            let uavs: Vec<usize> = changes.iter().map(|c| c.0).collect();
            if st.try_plans(changes, min_gain).is_some() {
                for i in uavs {
                    slots.update(st, i);
                }
                for t in moved {
                    touched[t] = true;
                    if !queued[t] {
                        queued[t] = true;
                        dirty.push(t);
                    }
                }
                break;
            }
        }
    }
}

/// Every attack slot of every UAV in one array (a UAV's slots at a fixed offset): its UAV,
/// its task's target ([`SPARE`] for a spare attack) and 1 / q of the task, so the scans of
/// all tasks read three flat arrays, once per settle.
struct Slots {
    start: Vec<usize>,
    uav: Vec<u32>,
    target: Vec<u32>,
    inv: Vec<f64>,
}

const SPARE: u32 = u32::MAX;

impl Slots {
    fn new(st: &State) -> Self {
        let mut start = Vec::with_capacity(st.n_uavs() + 1);
        start.push(0);
        for i in 0..st.n_uavs() {
            start.push(start[i] + st.attacks(i));
        }
        let n = start[st.n_uavs()];
        let mut table = Slots {
            uav: (0..st.n_uavs())
                .flat_map(|i| std::iter::repeat_n(i as u32, st.attacks(i)))
                .collect(),
            target: vec![SPARE; n],
            inv: vec![0.0; n],
            start,
        };
        for i in 0..st.n_uavs() {
            table.update(st, i);
        }
        table
    }

    /// After UAV i's plan changed.
    fn update(&mut self, st: &State, i: usize) {
        let at = self.start[i];
        for k in 0..st.attacks(i) {
            let task = st.plans[i].get(k);
            self.target[at + k] = task.map_or(SPARE, |&a| a as u32);
            self.inv[at + k] = task.map_or(0.0, |&a| st.inv_q(i, a));
        }
    }

    /// The UAV of slot t and its position in the UAV's plan.
    #[inline]
    fn task(&self, t: usize) -> (usize, usize) {
        let i = self.uav[t] as usize;
        (i, t - self.start[i])
    }

    /// 1 / q of UAV i's tasks, in plan order.
    #[inline]
    fn inv_of(&self, st: &State, i: usize) -> &[f64] {
        let at = self.start[i];
        &self.inv[at..at + st.plans[i].len()]
    }
}

/// Keeps the `k` cheapest moves, cheapest first (ties: the one found first), in O(moves).
fn best_first(moves: &mut Vec<(f64, Move)>, k: usize) {
    let order = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    let mut keyed: Vec<(f64, usize)> = moves.iter().enumerate().map(|(i, m)| (m.0, i)).collect();
    if keyed.len() > k {
        keyed.select_nth_unstable_by(k - 1, order);
        keyed.truncate(k);
    }
    keyed.sort_unstable_by(order);
    let kept: Vec<(f64, Move)> = keyed.iter().map(|&(_, i)| moves[i]).collect();
    *moves = kept;
}

/// A move of [`settle`]: attack `k` of `uav` to `target`, or two attacks exchanged.
#[derive(Clone, Copy)]
enum Move {
    To {
        uav: usize,
        k: usize,
        target: usize,
    },
    Swap {
        a: (usize, usize),
        b: (usize, usize),
    },
}

impl Move {
    fn plans(self, st: &State) -> Option<Vec<(usize, Vec<usize>)>> {
        match self {
            Move::To { uav, k, target } => Some(vec![(uav, st.changed(uav, k, Some(target))?)]),
            Move::Swap { a, b } => {
                let (ta, tb) = (st.plans[a.0][a.1], st.plans[b.0][b.1]);
                Some(vec![
                    (a.0, st.changed(a.0, a.1, Some(tb))?),
                    (b.0, st.changed(b.0, b.1, Some(ta))?),
                ])
            }
        }
    }
}

/// Improving moves that touch target j, with their changes of the surviving value;
/// `slots` holds every attack slot's UAV, target and 1 / q.
fn moves_at(st: &State, slots: &Slots, j: usize, min_gain: f64, out: &mut Vec<(f64, Move)>) {
    let wj = st.w[j];
    let qj = st.q_col(j);
    // Onto j: a task from elsewhere, or a spare attack (one per UAV is enough).
    for (i, &qij) in qj.iter().enumerate() {
        let (plan, inv) = (&st.plans[i], slots.inv_of(st, i));
        let arrive = wj * (qij - 1.0);
        if plan.len() < st.attacks(i) && arrive < -min_gain {
            out.push((
                arrive,
                Move::To {
                    uav: i,
                    k: plan.len(),
                    target: j,
                },
            ));
        }
        for (k, (&a, &inv)) in plan.iter().zip(inv).enumerate() {
            if a == j {
                continue;
            }
            let d = st.w[a] * (inv - 1.0) + arrive;
            if d < -min_gain {
                out.push((
                    d,
                    Move::To {
                        uav: i,
                        k,
                        target: j,
                    },
                ));
            }
        }
    }
    // Off j: each task on j to its best target, or swapped with a task elsewhere.
    let on_j = slots
        .target
        .iter()
        .enumerate()
        .filter(|&(_, &b)| b as usize == j);
    for (i, k) in on_j.map(|(t, _)| slots.task(t)) {
        let (q, inv_qij) = (st.q_row(i), st.inv_q(i, j));
        let leave = wj * (inv_qij - 1.0);
        for (b, (&wb, &qb)) in st.w.iter().zip(q).enumerate() {
            let d = leave + wb * (qb - 1.0);
            if d < -min_gain && b != j {
                out.push((
                    d,
                    Move::To {
                        uav: i,
                        k,
                        target: b,
                    },
                ));
            }
        }
        let tasks = slots.target.iter().zip(&slots.uav).zip(&slots.inv);
        for (t, ((&b, &i2), &inv2)) in tasks.enumerate() {
            let (b, i2) = (b as usize, i2 as usize);
            if b == SPARE as usize || b == j || i2 == i {
                continue;
            }
            let stay = wj * qj[i2] * inv_qij - wj;
            let d = stay + st.w[b] * (q[b] * inv2 - 1.0);
            if d < -min_gain {
                out.push((
                    d,
                    Move::Swap {
                        a: (i, k),
                        b: slots.task(t),
                    },
                ));
            }
        }
    }
}
