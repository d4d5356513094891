//! The search's state: the plans, each target's surviving value kept incrementally, and
//! what a UAV's plan may become.
//!
//! E = sum_j v_j - sum_j w_j, where w_j = v_j prod_i q_ij^m_ij is target j's surviving value
//! and q_ij = 1 - p_ij. The search works on w: a unit of UAV i leaving target a raises w_a by
//! w_a (1 / q_ia - 1), one arriving at b changes w_b by w_b (q_ib - 1), one replacing a unit
//! of UAV k at b by w_b (q_ib / q_kb - 1). Each is O(1). w_j is kept as v_j e^{L_j} with
//! L_j = sum ln q_ij, so it never drifts however many moves are made.

use uav_model::geometry::leg;
use uav_model::{Scenario, Solution};

use crate::polish::arrange;

/// Smallest q kept, so p = 1 stays finite in the log domain (a survival of 1e-15 is zero to
/// every digit of E).
const MIN_Q: f64 = 1e-15;

/// What plans UAV i may fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flight {
    /// Every target is within range of the start, so the UAV never moves: any plan of at
    /// most `attacks` tasks flies (the WTA case).
    Free,
    /// The flight budget decides: the plan, or an order of it, must fit.
    Budget,
}

/// What never changes during a search: q, 1 / q and ln q per pair, and how each UAV flies.
pub(crate) struct Tables {
    /// ln q_ij, q_ij and 1 / q_ij, row-major; q_ij column-major too, for the scans of all
    /// UAVs at one target.
    lq: Vec<f64>,
    q: Vec<f64>,
    inv_q: Vec<f64>,
    q_by_target: Vec<f64>,
    flight: Vec<Flight>,
}

impl Tables {
    pub fn new(s: &Scenario) -> Self {
        let (nu, nv) = (s.n_uavs(), s.n_targets());
        let mut q = Vec::with_capacity(nu * nv);
        for i in 0..nu {
            q.extend(s.p_row(i).iter().map(|&p| (1.0 - p).max(MIN_Q)));
        }
        let flight = s
            .uavs
            .iter()
            .map(|u| {
                // Under either distance model, a UAV with every target in range never flies.
                let still = s
                    .targets
                    .iter()
                    .all(|t| leg([u.x, u.y], [t.x, t.y], u.range_km).0 == 0.0);
                if still { Flight::Free } else { Flight::Budget }
            })
            .collect();
        let q_by_target = (0..nv)
            .flat_map(|j| (0..nu).map(move |i| (i, j)))
            .map(|(i, j)| q[i * nv + j])
            .collect();
        Tables {
            lq: q.iter().map(|q| q.ln()).collect(),
            inv_q: q.iter().map(|q| 1.0 / q).collect(),
            q,
            q_by_target,
            flight,
        }
    }
}

/// A solution under search. Cloning it copies the plans and two numbers per target.
#[derive(Clone)]
pub(crate) struct State<'a> {
    pub s: &'a Scenario,
    t: &'a Tables,
    pub plans: Vec<Vec<usize>>,
    /// L_j and w_j.
    l: Vec<f64>,
    pub w: Vec<f64>,
}

impl<'a> State<'a> {
    /// The state of a solution; its plans are taken as they are (the caller checks them).
    pub fn new(s: &'a Scenario, t: &'a Tables, solution: &Solution) -> Self {
        let nv = s.n_targets();
        let mut state = State {
            s,
            t,
            plans: solution.plans.clone(),
            l: vec![0.0; nv],
            w: vec![0.0; nv],
        };
        state.recompute();
        state
    }

    /// L and w from the plans, from scratch.
    pub fn recompute(&mut self) {
        let nv = self.s.n_targets();
        self.l.iter_mut().for_each(|l| *l = 0.0);
        for (i, plan) in self.plans.iter().enumerate() {
            for &j in plan {
                self.l[j] += self.t.lq[i * nv + j];
            }
        }
        for j in 0..nv {
            self.w[j] = self.s.targets[j].value * self.l[j].exp();
        }
    }

    pub fn n_uavs(&self) -> usize {
        self.s.n_uavs()
    }

    pub fn n_targets(&self) -> usize {
        self.s.n_targets()
    }

    pub fn attacks(&self, i: usize) -> usize {
        self.s.uavs[i].attacks as usize
    }

    #[inline]
    pub fn q(&self, i: usize, j: usize) -> f64 {
        self.t.q[i * self.s.n_targets() + j]
    }

    /// q_ij for every target j.
    #[inline]
    pub fn q_row(&self, i: usize) -> &[f64] {
        let nv = self.s.n_targets();
        &self.t.q[i * nv..(i + 1) * nv]
    }

    /// q_ij for every UAV i.
    #[inline]
    pub fn q_col(&self, j: usize) -> &[f64] {
        let nu = self.s.n_uavs();
        &self.t.q_by_target[j * nu..(j + 1) * nu]
    }

    #[inline]
    pub fn inv_q(&self, i: usize, j: usize) -> f64 {
        self.t.inv_q[i * self.s.n_targets() + j]
    }

    /// The surviving value sum_j w_j (what the search lowers).
    pub fn surviving(&self) -> f64 {
        self.w.iter().sum()
    }

    /// Whether UAV i may fly any plan of at most its attacks.
    pub fn free(&self, i: usize) -> bool {
        self.t.flight[i] == Flight::Free
    }

    /// `plan` as UAV i can fly it (reordered if needed), or `None`.
    pub fn fits(&self, i: usize, plan: Vec<usize>) -> Option<Vec<usize>> {
        if plan.len() > self.attacks(i) {
            return None;
        }
        match self.t.flight[i] {
            Flight::Free => Some(plan),
            Flight::Budget => arrange(self.s, i, plan),
        }
    }

    /// UAV i's plan with the task at `k` (or, for `k` past its end, a new task) on `target`
    /// (or dropped, for `None`), if it flies.
    pub fn changed(&self, i: usize, k: usize, target: Option<usize>) -> Option<Vec<usize>> {
        let mut plan = self.plans[i].clone();
        match (k < plan.len(), target) {
            (true, Some(b)) => plan[k] = b,
            (true, None) => {
                plan.remove(k);
            }
            (false, Some(b)) => plan.push(b),
            (false, None) => return Some(plan),
        }
        if self.free(i) && plan.len() <= self.attacks(i) {
            return Some(plan);
        }
        self.fits(i, plan)
    }

    /// Replaces UAV i's plan, updating L and w of the targets it touches.
    pub fn set_plan(&mut self, i: usize, plan: Vec<usize>) {
        let nv = self.s.n_targets();
        let old = std::mem::replace(&mut self.plans[i], plan);
        for &j in &old {
            self.l[j] -= self.t.lq[i * nv + j];
        }
        for k in 0..self.plans[i].len() {
            let j = self.plans[i][k];
            self.l[j] += self.t.lq[i * nv + j];
        }
        for &j in old.iter().chain(&self.plans[i].clone()) {
            self.w[j] = self.s.targets[j].value * self.l[j].exp();
        }
    }

    /// Applies new plans for some UAVs if they lower the surviving value by more than
    /// `min_gain`; otherwise leaves the state as it was. Returns the drop applied.
    pub fn try_plans(&mut self, changes: Vec<(usize, Vec<usize>)>, min_gain: f64) -> Option<f64> {
        let touched: Vec<usize> = changes
            .iter()
            .flat_map(|(i, plan)| self.plans[*i].iter().chain(plan).copied())
            .collect();
        let before = self.touched_sum(&touched);
        let mut undo = Vec::with_capacity(changes.len());
        for (i, plan) in changes {
            undo.push((i, self.plans[i].clone()));
            self.set_plan(i, plan);
        }
        let drop = before - self.touched_sum(&touched);
        if drop > min_gain {
            return Some(drop);
        }
        for (i, plan) in undo.into_iter().rev() {
            self.set_plan(i, plan);
        }
        None
    }

    /// The sum of w over a list of targets, each counted once.
    fn touched_sum(&self, targets: &[usize]) -> f64 {
        let mut seen: Vec<usize> = targets.to_vec();
        seen.sort_unstable();
        seen.dedup();
        seen.iter().map(|&j| self.w[j]).sum()
    }

    pub fn solution(&self) -> Solution {
        Solution::new(self.plans.clone())
    }
}
