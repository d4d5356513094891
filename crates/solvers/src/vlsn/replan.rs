//! The re-plan move: a UAV on a flight budget that leaves an attack spare flies the best plan
//! it can, the others' plans fixed (a best response).
//!
//! Where budgets bind, a spare attack often stays spare because no single change fits: the
//! plan must give up a far target for two near ones, say, which changes two or three slots
//! of one UAV at once, and the improvement graph changes one slot per UAV. The best response
//! is a depth-first search over the UAV's plans as multisets of targets, the targets with the
//! largest gain first; a plan's prefix that does not fly is not extended (a plan with more
//! tasks flies at least as far), and a branch that cannot beat the best plan so far with every
//! slot left at its best gain is cut.

use super::state::State;

/// Plans a best response looks at, at most: the search ends there with the best so far.
const MAX_VISITS: usize = 4096;

/// Re-plans every UAV on a flight budget with a spare attack where its best response lowers
/// the surviving value by more than `min_gain`; returns the targets whose surviving value
/// changed.
pub(crate) fn replan_spares(st: &mut State, min_gain: f64) -> Vec<usize> {
    let mut dirty = Vec::new();
    for i in 0..st.n_uavs() {
        if st.free(i) || st.plans[i].len() == st.attacks(i) {
            continue;
        }
        let Some(plan) = best_response(st, i, min_gain) else {
            continue;
        };
        let touched: Vec<usize> = st.plans[i].iter().chain(&plan).copied().collect();
        if st.try_plans(vec![(i, plan)], min_gain).is_some() {
            dirty.extend(touched);
        }
    }
    dirty.sort_unstable();
    dirty.dedup();
    dirty
}

/// UAV i's best plan given the others, in an order it flies, if it beats its current plan by
/// more than `min_gain`.
fn best_response(st: &State, i: usize, min_gain: f64) -> Option<Vec<usize>> {
    // The surviving values without UAV i's tasks.
    let mut bare = st.w.clone();
    for &j in &st.plans[i] {
        bare[j] *= st.inv_q(i, j);
    }
    let q = st.q_row(i);
    let mut targets: Vec<(f64, usize)> = (0..st.n_targets())
        .map(|j| (bare[j] * (1.0 - q[j]), j))
        .filter(|c| c.0 > 0.0)
        .collect();
    targets.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let current = gain(st, i, &bare, &st.plans[i]);
    let mut walk = Walk {
        st,
        i,
        targets,
        bare,
        plan: Vec::with_capacity(st.attacks(i)),
        best: (current + min_gain, None),
        visits: 0,
    };
    walk.extend(0, 0.0);
    walk.best.1
}

/// E gained by UAV i flying `plan` where the surviving values are `bare`.
fn gain(st: &State, i: usize, bare: &[f64], plan: &[usize]) -> f64 {
    let mut w = bare.to_vec();
    plan.iter()
        .map(|&j| {
            let g = w[j] * (1.0 - st.q(i, j));
            w[j] -= g;
            g
        })
        .sum()
}

/// The depth-first search of [`best_response`].
struct Walk<'s, 'a> {
    st: &'s State<'a>,
    i: usize,
    /// The targets where an attack of UAV i gains anything, largest gain first.
    targets: Vec<(f64, usize)>,
    /// The surviving values without UAV i's tasks, less what `plan` takes.
    bare: Vec<f64>,
    plan: Vec<usize>,
    /// The gain to beat, and the plan (in an order that flies) that beat it last.
    best: (f64, Option<Vec<usize>>),
    visits: usize,
}

impl Walk<'_, '_> {
    /// Extends `plan` (worth `gained`) by targets from `from` on, each any number of times.
    fn extend(&mut self, from: usize, gained: f64) {
        let left = self.st.attacks(self.i) - self.plan.len();
        for at in from..self.targets.len() {
            let (first, j) = self.targets[at];
            // No slot left gains more than this target's first attack.
            if left == 0 || gained + left as f64 * first <= self.best.0 {
                return;
            }
            if self.visits == MAX_VISITS {
                return;
            }
            self.visits += 1;
            let g = self.bare[j] * (1.0 - self.st.q(self.i, j));
            self.plan.push(j);
            if let Some(flown) = self.st.fits(self.i, self.plan.clone()) {
                if gained + g > self.best.0 {
                    self.best = (gained + g, Some(flown));
                }
                let before = self.bare[j];
                self.bare[j] -= g;
                self.extend(at, gained + g);
                self.bare[j] = before;
            }
            self.plan.pop();
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use uav_model::generator::{Formation, GeneratorConfig, generate};
    use uav_model::{DistanceModel, Scenario, Solution, Target, Uav, check};

    use super::*;
    use crate::vlsn::cycles::improve_by_cycle;
    use crate::vlsn::local::{relocate_pass, swap_pass};
    use crate::vlsn::reach::Reach;
    use crate::vlsn::state::Tables;

    /// One UAV of two attacks and a 10 km budget, counted from its start: a far target of
    /// value 10 (9 km) or both near ones of value 6 (4 km each), p = 0.5. Flying the far one,
    /// its spare attack fits nowhere; no change of one slot helps; the re-plan does.
    #[test]
    fn a_spare_attack_that_fits_nowhere_is_used_by_the_re_plan() {
        let uav = Uav {
            kind: "II".into(),
            x: 0.0,
            y: 0.0,
            speed_kmh: 100.0,
            attacks: 2,
            range_km: 0.0,
            cost: 1.0,
        };
        let at = |x: f64, value| Target { x, y: 0.0, value };
        let targets = vec![at(9.0, 10.0), at(4.0, 6.0), at(-4.0, 6.0)];
        let s = Scenario::new(
            "far or near",
            0.1,
            DistanceModel::FromStart,
            vec![uav],
            targets,
            vec![vec![0.5; 3]],
        )
        .unwrap();
        let tables = Tables::new(&s);
        let mut st = State::new(&s, &tables, &Solution::new(vec![vec![0]]));
        let before = st.surviving();
        assert!(!relocate_pass(&mut st, 1e-12) && !swap_pass(&mut st, 1e-12));
        let mut reach = Reach::new(1);
        assert!(improve_by_cycle(&mut st, None, &mut reach, 1e-12, None).is_none());
        let dirty = replan_spares(&mut st, 1e-12);
        let mut plan = st.plans[0].clone();
        plan.sort_unstable();
        assert_eq!(plan, vec![1, 2]);
        assert_eq!(dirty, vec![0, 1, 2]);
        assert!((before - st.surviving() - 1.0).abs() < 1e-12);
        assert!(check(&s, &st.solution()).is_ok());
    }

    /// On random swarms on flight budgets (both distance models) and random plans, the
    /// re-plans fly and never raise the surviving value.
    #[test]
    fn re_plans_fly_and_never_raise_the_surviving_value() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut replanned = 0;
        for round in 0..30 {
            let config = GeneratorConfig {
                n_uavs: rng.random_range(10..40),
                formation: Formation::Uniform {
                    count: rng.random_range(3..20),
                },
                distance_model: if round % 2 == 0 {
                    DistanceModel::Sequential
                } else {
                    DistanceModel::FromStart
                },
                ..GeneratorConfig::default()
            };
            let s = generate(&config, round);
            let tables = Tables::new(&s);
            let mut st = State::new(&s, &tables, &Solution::new(vec![vec![]; s.n_uavs()]));
            for _ in 0..s.n_uavs() {
                let i = rng.random_range(0..s.n_uavs());
                let b = rng.random_range(0..s.n_targets());
                if let Some(plan) = st.changed(i, st.plans[i].len(), Some(b)) {
                    st.set_plan(i, plan);
                }
            }
            let before = st.surviving();
            let dirty = replan_spares(&mut st, 1e-12);
            replanned += usize::from(!dirty.is_empty());
            assert!(st.surviving() <= before);
            assert!(check(&s, &st.solution()).is_ok(), "round {round}");
            st.recompute();
            assert!(st.surviving() <= before + 1e-9);
        }
        assert!(replanned > 10, "{replanned}");
    }
}
