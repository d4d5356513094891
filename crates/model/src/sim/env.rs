//! One environment: state, mask, transition, reward, termination.

use rand::Rng;

use crate::geometry::{Point, after_leg, leg};
use crate::{BUDGET_TOLERANCE_KM, Scenario, Solution};

/// An action: UAV `uav` attacks target `target`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Pair {
    pub uav: usize,
    pub target: usize,
}

/// A step with a pair the mask forbids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("UAV {} cannot attack target {}: the pair is infeasible in this state", .0.uav, .0.target)]
pub struct InfeasibleAction(pub Pair);

/// One episode of the decision process on a scenario.
#[derive(Debug, Clone)]
pub struct Env<'a> {
    scenario: &'a Scenario,
    /// Current UAV positions (the start under `from-start`).
    position: Vec<Point>,
    attacks_left: Vec<u32>,
    /// Distance flown so far, km.
    flown_km: Vec<f64>,
    /// val_j^t: the expected value that target j still holds.
    value_left: Vec<f64>,
    /// Distance UAV i must fly to bring target j within range, km (row-major).
    leg_km: Vec<f64>,
    feasible: Vec<bool>,
    n_feasible: usize,
    effectiveness: f64,
    actions: Vec<Pair>,
}

impl<'a> Env<'a> {
    /// A fresh episode at the initial state.
    pub fn new(scenario: &'a Scenario) -> Self {
        let (nu, nv) = (scenario.n_uavs(), scenario.n_targets());
        let mut env = Env {
            scenario,
            position: Vec::with_capacity(nu),
            attacks_left: Vec::with_capacity(nu),
            flown_km: vec![0.0; nu],
            value_left: Vec::with_capacity(nv),
            leg_km: vec![0.0; nu * nv],
            feasible: vec![false; nu * nv],
            n_feasible: 0,
            effectiveness: 0.0,
            actions: Vec::with_capacity(scenario.total_attacks()),
        };
        env.reset();
        env
    }

    /// Back to the initial state, reusing every buffer.
    pub fn reset(&mut self) {
        let s = self.scenario;
        self.position.clear();
        self.position.extend(s.uavs.iter().map(|u| [u.x, u.y]));
        self.attacks_left.clear();
        self.attacks_left.extend(s.uavs.iter().map(|u| u.attacks));
        self.flown_km.fill(0.0);
        self.value_left.clear();
        self.value_left.extend(s.targets.iter().map(|t| t.value));
        self.effectiveness = 0.0;
        self.actions.clear();
        self.feasible.fill(false);
        self.n_feasible = 0;
        for i in 0..s.n_uavs() {
            self.refresh_row(i);
        }
    }

    pub fn scenario(&self) -> &'a Scenario {
        self.scenario
    }

    /// The episode is over when no pair is feasible.
    #[inline]
    pub fn is_done(&self) -> bool {
        self.n_feasible == 0
    }

    /// The feasibility mask, row-major over (UAV, target): `true` = a legal action.
    #[inline]
    pub fn mask(&self) -> &[bool] {
        &self.feasible
    }

    #[inline]
    pub fn n_feasible(&self) -> usize {
        self.n_feasible
    }

    /// A pair drawn uniformly among the feasible ones (one draw of `rng`: the k-th feasible
    /// pair in row-major order, k uniform below [`Env::n_feasible`]); `None`, with no draw,
    /// once the episode is over.
    pub fn random_feasible(&self, rng: &mut impl Rng) -> Option<Pair> {
        if self.is_done() {
            return None;
        }
        let k = rng.random_range(0..self.n_feasible);
        let flat = (0..self.feasible.len())
            .filter(|&x| self.feasible[x])
            .nth(k)
            .expect("n_feasible counts the mask");
        let nv = self.scenario.n_targets();
        Some(Pair {
            uav: flat / nv,
            target: flat % nv,
        })
    }

    #[inline]
    pub fn is_feasible(&self, pair: Pair) -> bool {
        self.feasible[pair.uav * self.scenario.n_targets() + pair.target]
    }

    /// E(S_t) of the partial solution built so far (the sum of the rewards).
    #[inline]
    pub fn effectiveness(&self) -> f64 {
        self.effectiveness
    }

    /// val_j^t for every target.
    #[inline]
    pub fn value_left(&self) -> &[f64] {
        &self.value_left
    }

    /// The reward the pair would earn now: val_j^t * p_ij (Eq. 12).
    #[inline]
    pub fn marginal_return(&self, pair: Pair) -> f64 {
        self.value_left[pair.target] * self.scenario.p(pair.uav, pair.target)
    }

    #[inline]
    pub fn attacks_left(&self, uav: usize) -> u32 {
        self.attacks_left[uav]
    }

    #[inline]
    pub fn position(&self, uav: usize) -> Point {
        self.position[uav]
    }

    /// time_i^t: flight time UAV i has left, hours.
    #[inline]
    pub fn time_left_h(&self, uav: usize) -> f64 {
        let u = &self.scenario.uavs[uav];
        ((self.scenario.budget_km(uav) - self.flown_km[uav]) / u.speed_kmh).max(0.0)
    }

    /// tc_ij^t (Eq. 11): the flight time UAV i needs to bring target j within range, hours.
    #[inline]
    pub fn time_cost_h(&self, pair: Pair) -> f64 {
        self.leg_km[pair.uav * self.scenario.n_targets() + pair.target]
            / self.scenario.uavs[pair.uav].speed_kmh
    }

    /// The pairs chosen so far, in order.
    pub fn actions(&self) -> &[Pair] {
        &self.actions
    }

    /// Applies a feasible action and returns its reward (Eq. 10-12).
    pub fn step(&mut self, pair: Pair) -> Result<f64, InfeasibleAction> {
        let nv = self.scenario.n_targets();
        if pair.uav >= self.scenario.n_uavs() || pair.target >= nv || !self.is_feasible(pair) {
            return Err(InfeasibleAction(pair));
        }
        let (i, j) = (pair.uav, pair.target);
        let uav = &self.scenario.uavs[i];
        let t = &self.scenario.targets[j];
        let (d, end) = leg(self.position[i], [t.x, t.y], uav.range_km);
        self.position[i] = after_leg(self.scenario.distance_model, [uav.x, uav.y], end);
        self.flown_km[i] += d;
        self.attacks_left[i] -= 1;

        let reward = self.marginal_return(pair);
        self.value_left[j] *= 1.0 - self.scenario.p(i, j);
        self.effectiveness += reward;
        self.actions.push(pair);
        self.refresh_row(i);
        Ok(reward)
    }

    /// The solution the actions so far describe.
    pub fn solution(&self) -> Solution {
        let mut sol = Solution::empty(self.scenario.n_uavs());
        for a in &self.actions {
            sol.plans[a.uav].push(a.target);
        }
        sol
    }

    /// Recomputes UAV i's legs and mask row after it moved or spent an attack.
    fn refresh_row(&mut self, i: usize) {
        let s = self.scenario;
        let nv = s.n_targets();
        let uav = &s.uavs[i];
        let pos = self.position[i];
        let room = s.budget_km(i) + BUDGET_TOLERANCE_KM;
        let armed = self.attacks_left[i] > 0;
        let row = i * nv..(i + 1) * nv;
        for ((t, leg_km), feasible) in s
            .targets
            .iter()
            .zip(&mut self.leg_km[row.clone()])
            .zip(&mut self.feasible[row])
        {
            let (d, _) = leg(pos, [t.x, t.y], uav.range_km);
            *leg_km = d;
            let now = armed && self.flown_km[i] + d <= room;
            self.n_feasible = self.n_feasible + now as usize - *feasible as usize;
            *feasible = now;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::tests::two_by_two;
    use crate::{DistanceModel, check, effectiveness};

    #[test]
    fn episode_on_the_hand_example() {
        let s = two_by_two(DistanceModel::Sequential);
        let mut env = Env::new(&s);
        assert_eq!(env.n_feasible(), 4);
        let r = env.step(Pair { uav: 0, target: 0 }).unwrap();
        assert_eq!(r, 5.0);
        assert_eq!(env.position(0), [9.0, 0.0]);
        assert!((env.time_left_h(0) - 0.91).abs() < 1e-12);
        let r = env.step(Pair { uav: 0, target: 1 }).unwrap();
        assert!((r - 4.0).abs() < 1e-12);
        // UAV 0 is out of attacks: its row is masked.
        assert_eq!(env.n_feasible(), 2);
        assert!(env.step(Pair { uav: 0, target: 0 }).is_err());
        let r = env.step(Pair { uav: 1, target: 1 }).unwrap();
        assert!((r - 8.0).abs() < 1e-12);
        assert!(env.is_done());
        let sol = env.solution();
        assert_eq!(sol.plans, vec![vec![0, 1], vec![1]]);
        assert!(check(&s, &sol).is_ok());
        assert!((env.effectiveness() - effectiveness(&s, &sol)).abs() < 1e-12);
    }

    #[test]
    fn budget_masks_far_targets() {
        let mut s = two_by_two(DistanceModel::FromStart);
        s.time_limit_h = 0.1; // 10 km: UAV 0 reaches A (9 km) but not B (13.1 km).
        let env = Env::new(&s);
        assert!(env.is_feasible(Pair { uav: 0, target: 0 }));
        assert!(!env.is_feasible(Pair { uav: 0, target: 1 }));
    }

    #[test]
    fn reset_restores_the_initial_state() {
        let s = two_by_two(DistanceModel::Sequential);
        let mut env = Env::new(&s);
        let fresh = env.mask().to_vec();
        // UAV 1 has one attack: the step empties its row, so the reset must refill it.
        env.step(Pair { uav: 1, target: 1 }).unwrap();
        env.reset();
        assert_eq!(env.mask(), &fresh[..]);
        assert_eq!(env.n_feasible(), 4);
        env.step(Pair { uav: 0, target: 0 }).unwrap();
        env.reset();
        assert_eq!(env.mask(), &fresh[..]);
        assert_eq!(env.effectiveness(), 0.0);
        assert!(env.actions().is_empty());
    }
}
