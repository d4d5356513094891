//! How each UAV enters the exact solver's MILP: integer counts per target where they describe
//! it exactly, else its *patterns*, the task multisets it can fly (see the module above).

use std::collections::HashMap;

use uav_model::geometry::{after_leg, leg};
use uav_model::{BUDGET_TOLERANCE_KM, DistanceModel, Scenario};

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
        /// For UAVs that move: a flyable order of every full-size multiset. A smaller
        /// multiset the MILP picks is filled up to full size (E only grows) and flown in
        /// that order. `None` when any order of any allowed multiset flies.
        orders: Option<Orders>,
        attacks: usize,
    },
}

/// Sorted multiset -> an order that flies it.
pub(super) type Orders = HashMap<Vec<usize>, Vec<usize>>;

/// How a UAV's choices are modelled.
pub(super) enum UavForm {
    /// Every multiset over the reachable targets of up to a_i tasks flies (subject, under
    /// `from-start`, to the knapsack row): integer counts describe the UAV exactly.
    Counts {
        reach: Vec<bool>,
        knapsack: bool,
        orders: Option<Orders>,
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
            orders: None,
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
        return Ok(UavForm::Counts {
            reach,
            knapsack: false,
            orders: Some(found),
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

/// Number of multisets of size k over n kinds: C(n + k - 1, k).
fn multisets(n: usize, k: usize) -> f64 {
    (1..=k).map(|t| (n + t - 1) as f64 / t as f64).product()
}
