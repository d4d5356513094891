//! How each UAV enters the exact solver's MILP: integer counts per target where they describe
//! it exactly, else its *patterns*, the task multisets it can fly (see the module above).

use std::collections::HashMap;

use uav_model::geometry::{after_leg, leg};
use uav_model::{BUDGET_TOLERANCE_KM, DistanceModel, Scenario, plan_fits};

/// A task multiset of one UAV and an order in which it fits the budget.
pub(super) struct Pattern {
    /// (target, times), each target once.
    pub counts: Vec<(usize, u32)>,
    pub order: Vec<usize>,
}

/// How one UAV enters the MILP.
pub(super) enum UavPart {
    /// One binary per pattern (columns `first..first + patterns.len()`).
    Patterns {
        first: usize,
        patterns: Vec<Pattern>,
    },
    /// Integer counts per target (`cols[j]`, `None` where the target is out of reach).
    Counts {
        cols: Vec<Option<usize>>,
        /// For UAVs that move, where some orders of a multiset may not fly: the multiset
        /// the MILP picks is filled up to full size (E only grows) and flown in its first
        /// order that fits ([`flyable_order`]; every full-size multiset has one).
        ordered: bool,
        attacks: usize,
    },
}

/// How a UAV's choices are modelled.
pub(super) enum UavForm {
    /// Every multiset over the reachable targets of up to a_i tasks flies (subject, under
    /// `from-start`, to the knapsack row): integer counts describe the UAV exactly.
    Counts {
        reach: Vec<bool>,
        knapsack: bool,
        /// Whether an order must be found for the multiset the MILP picks
        /// ([`UavPart::Counts`]).
        ordered: bool,
    },
    Patterns(Vec<Pattern>),
}

/// How UAV `i` enters the MILP: counts where they are exact, else its patterns.
pub(super) fn uav_form(s: &Scenario, i: usize, max_sequences: usize) -> Result<UavForm, String> {
    let uav = &s.uavs[i];
    let start = [uav.x, uav.y];
    let room = s.budget_km(i) + BUDGET_TOLERANCE_KM;
    let singles: Vec<f64> = s
        .targets
        .iter()
        .map(|t| leg(start, [t.x, t.y], uav.range_km).0)
        .collect();
    // Flying straight to a target is the cheapest way to reach it, so these are the
    // targets any plan can contain.
    let reach: Vec<bool> = singles
        .iter()
        .map(|&d| uav.attacks > 0 && d <= room)
        .collect();
    if s.distance_model == DistanceModel::FromStart || singles.iter().all(|&d| d == 0.0) {
        return Ok(UavForm::Counts {
            knapsack: s.distance_model == DistanceModel::FromStart,
            reach,
            ordered: false,
        });
    }
    let mut found: HashMap<Vec<usize>, Vec<usize>> = HashMap::new();
    let mut visited = 0usize;
    let mut seq = Vec::with_capacity(uav.attacks as usize);
    #[allow(clippy::too_many_arguments)]
    fn dfs(
        s: &Scenario,
        i: usize,
        pos: [f64; 2],
        flown: f64,
        room: f64,
        seq: &mut Vec<usize>,
        found: &mut HashMap<Vec<usize>, Vec<usize>>,
        visited: &mut usize,
        limit: usize,
    ) -> Result<(), String> {
        let uav = &s.uavs[i];
        for (j, t) in s.targets.iter().enumerate() {
            let (d, end) = leg(pos, [t.x, t.y], uav.range_km);
            if flown + d > room {
                continue;
            }
            *visited += 1;
            if *visited > limit {
                return Err(format!(
                    "UAV {i}: more than {limit} feasible task sequences; the instance is too large for the pattern formulation"
                ));
            }
            seq.push(j);
            let mut key = seq.clone();
            key.sort_unstable();
            found.entry(key).or_insert_with(|| seq.clone());
            if seq.len() < uav.attacks as usize {
                let next = after_leg(s.distance_model, [uav.x, uav.y], end);
                dfs(s, i, next, flown + d, room, seq, found, visited, limit)?;
            }
            seq.pop();
        }
        Ok(())
    }
    if uav.attacks > 0 {
        dfs(
            s,
            i,
            start,
            0.0,
            room,
            &mut seq,
            &mut found,
            &mut visited,
            max_sequences,
        )?;
    }
    let a = uav.attacks as usize;
    let reachable = reach.iter().filter(|&&r| r).count();
    let full = found.keys().filter(|k| k.len() == a).count();
    if a > 0 && full as f64 == multisets(reachable, a) {
        // The orders are not kept: at 500x100 under `sequential` they were most of the
        // solver's memory, and the plan read from the MILP needs one multiset's only.
        return Ok(UavForm::Counts {
            reach,
            knapsack: false,
            ordered: true,
        });
    }
    let mut keys: Vec<&Vec<usize>> = found.keys().collect();
    keys.sort();
    let mut patterns = Vec::new();
    for key in keys {
        let extendable = key.len() < uav.attacks as usize
            && (0..s.n_targets()).any(|j| {
                let mut bigger = key.clone();
                bigger.push(j);
                bigger.sort_unstable();
                found.contains_key(&bigger)
            });
        if !extendable {
            let mut counts: Vec<(usize, u32)> = Vec::new();
            for &j in key {
                match counts.last_mut() {
                    Some((t, c)) if *t == j => *c += 1,
                    _ => counts.push((j, 1)),
                }
            }
            patterns.push(Pattern {
                counts,
                order: found[key].clone(),
            });
        }
    }
    Ok(UavForm::Patterns(patterns))
}

/// The first order of the multiset `tasks` (lexicographically, over its distinct
/// orders) that UAV `i` flies within its budget: the one the search of [`uav_form`] meets
/// first. `None` where none flies.
pub(super) fn flyable_order(s: &Scenario, i: usize, tasks: &[usize]) -> Option<Vec<usize>> {
    let mut seq = tasks.to_vec();
    seq.sort_unstable();
    loop {
        if plan_fits(s, i, &seq) {
            return Some(seq);
        }
        if !next_order(&mut seq) {
            return None;
        }
    }
}

/// The next order of `seq` in lexicographic order (each distinct order once); false after
/// the last.
fn next_order(seq: &mut [usize]) -> bool {
    let Some(k) = (1..seq.len()).rev().find(|&k| seq[k - 1] < seq[k]) else {
        return false;
    };
    let l = (k..seq.len())
        .rev()
        .find(|&l| seq[l] > seq[k - 1])
        .expect("seq[k] is one");
    seq.swap(k - 1, l);
    seq[k..].reverse();
    true
}

/// Number of multisets of size k over n kinds: C(n + k - 1, k).
fn multisets(n: usize, k: usize) -> f64 {
    (1..=k).map(|t| (n + t - 1) as f64 / t as f64).product()
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use uav_model::generator::{Formation, GeneratorConfig, generate};
    use uav_model::{DistanceModel, Solution};

    use super::*;

    #[test]
    fn next_order_visits_each_distinct_order_once_in_order() {
        let mut seq = vec![1, 1, 2];
        let mut seen = vec![seq.clone()];
        while next_order(&mut seq) {
            seen.push(seq.clone());
        }
        assert_eq!(seen, vec![vec![1, 1, 2], vec![1, 2, 1], vec![2, 1, 1]]);
        assert!(!next_order(&mut [3]) && !next_order(&mut []));
    }

    /// Every order of `tasks`, the repeats included.
    fn all_orders(tasks: &[usize]) -> Vec<Vec<usize>> {
        if tasks.is_empty() {
            return vec![vec![]];
        }
        let mut out = Vec::new();
        for k in 0..tasks.len() {
            let mut rest = tasks.to_vec();
            let first = rest.remove(k);
            for mut tail in all_orders(&rest) {
                tail.insert(0, first);
                out.push(tail);
            }
        }
        out
    }

    #[test]
    fn the_order_found_is_the_least_one_the_model_lets_fly() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut checked = 0;
        for round in 0..6 {
            let config = GeneratorConfig {
                n_uavs: 12,
                formation: Formation::Uniform { count: 8 },
                distance_model: DistanceModel::Sequential,
                ..GeneratorConfig::default()
            };
            let s = generate(&config, round);
            for i in 0..s.n_uavs() {
                for _ in 0..10 {
                    let n = rng.random_range(1..=s.uavs[i].attacks as usize);
                    let tasks: Vec<usize> =
                        (0..n).map(|_| rng.random_range(0..s.n_targets())).collect();
                    let flies = |order: &Vec<usize>| {
                        let mut plans = vec![vec![]; s.n_uavs()];
                        plans[i] = order.clone();
                        uav_model::check(&s, &Solution::new(plans)).is_ok()
                    };
                    let mut orders = all_orders(&tasks);
                    orders.sort();
                    let want = orders.into_iter().find(flies);
                    assert_eq!(flyable_order(&s, i, &tasks), want, "UAV {i}, {tasks:?}");
                    checked += usize::from(want.is_some());
                }
            }
        }
        assert!(checked > 100, "only {checked} multisets fly");
    }
}
