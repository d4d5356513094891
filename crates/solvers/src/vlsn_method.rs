//! The `vlsn` method: a start, then the neighbourhood search of [`crate::vlsn`].
//!
//! The start is greedy's solution. Where every UAV is counts with no flight budget (the WTA
//! case: UAVs that never move), the exact solver's Lagrangian bound gives a second one over
//! the attack sets its column generation found ([`exact::lagrangian_start`]: the master LP's
//! primal made integral, or the whole restricted master by HiGHS where that is better in
//! time): the column generation may take up to [`BOUND_SHARE`] of the budget, the whole
//! start up to [`START_SHARE`]. It runs on a thread of its own while the search goes on from
//! greedy beside it, until [`START_SHARE`] of the budget or its stale-kick limit; then the
//! search goes on, with the rest of the budget, from the better of the two. Where the first
//! search ended on its own and the start is no better, that is the answer (so the same seed
//! gives the same solution whenever neither stops on the clock).
//!
//! From greedy alone, the search's progress at mu = 3 comes in rare jumps: on random
//! 500x1000 instances 10 s end 1.3% above the bound and 60 s 0.7% (`random:500:3:3001`:
//! 11.5551 and 11.4854, bound 11.4062). With the start, 10 s end at 11.4090 (README).

use std::time::{Duration, Instant};

use uav_model::{Scenario, Solution, effectiveness};

use crate::{Greedy, Outcome, SolveError, Solver, exact, vlsn};

/// The share of the budget the column generation of the start may take.
pub const BOUND_SHARE: f64 = 0.4;
/// The share of the budget the whole start may take; the search has the rest.
pub const START_SHARE: f64 = 0.7;

/// The search from the best start; `budget` bounds the whole solve. `chains` searches run
/// at once, each on a thread of its own ([`vlsn::search_chains`]); 1 is the single search.
#[derive(Debug, Clone)]
pub struct Vlsn {
    pub budget: Duration,
    pub chains: usize,
}

impl Solver for Vlsn {
    fn name(&self) -> String {
        "vlsn".into()
    }

    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError> {
        Ok(self.solve_reported(scenario, seed)?.solution)
    }

    fn solve_reported(&self, scenario: &Scenario, seed: u64) -> Result<Outcome, SolveError> {
        let started = Instant::now();
        let greedy = Greedy.solve(scenario, seed)?;
        let Some(rows) = exact::start_rows(scenario) else {
            let (solution, work) =
                vlsn::search_chains(scenario, &greedy, self.budget, None, seed, self.chains);
            return Ok(Outcome::searched(solution, work));
        };
        // The start on a thread of its own, the search from greedy beside it.
        let at = |share: f64| started + self.budget.mul_f64(share);
        let (lagrangian, (early, early_work)) = std::thread::scope(|scope| {
            let start = scope.spawn(|| {
                exact::lagrangian_start(scenario, rows, &greedy, at(BOUND_SHARE), at(START_SHARE))
            });
            let left = at(START_SHARE).saturating_duration_since(Instant::now());
            let early = vlsn::search_with_work(scenario, &greedy, left, None, seed);
            let lagrangian = start
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            (lagrangian, early)
        });
        // Better beyond rounding: the same assignment in another order differs in its last
        // digits.
        let total: f64 = scenario.targets.iter().map(|t| t.value).sum();
        let margin = 1e-9 * total.max(1.0);
        let better = lagrangian
            .filter(|l| effectiveness(scenario, l) > effectiveness(scenario, &early) + margin);
        let from = match (better, early_work.timed_out) {
            (Some(found), _) => found,
            (None, true) => early,
            // The search ended on its own and the start is no better: nothing to go on with.
            (None, false) => return Ok(Outcome::searched(early, early_work)),
        };
        let left = self.budget.saturating_sub(started.elapsed());
        let (solution, work) = vlsn::search_chains(scenario, &from, left, None, seed, self.chains);
        Ok(Outcome::searched(solution, early_work.and(work)))
    }

    fn chains(&self) -> Option<usize> {
        Some(self.chains)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use uav_model::DistanceModel;
    use uav_model::generator::{Formation, GeneratorConfig, generate, random_wta};

    /// On WTA instances (the Lagrangian start), `from-start` and `sequential` ones
    /// (greedy's start only), the method's solution flies and is no worse than greedy's.
    #[test]
    fn flies_and_never_falls_below_greedy() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3001);
        let wta = random_wta("wta", 15, 3, &mut rng);
        let swarm = |model| {
            let config = GeneratorConfig {
                n_uavs: 12,
                formation: Formation::Uniform { count: 8 },
                distance_model: model,
                ..GeneratorConfig::default()
            };
            generate(&config, 3002)
        };
        let method = Vlsn {
            budget: Duration::from_secs(2),
            chains: 1,
        };
        for s in [
            wta,
            swarm(DistanceModel::FromStart),
            swarm(DistanceModel::Sequential),
        ] {
            let greedy = Greedy.solve(&s, 0).unwrap();
            let found = method.solve(&s, 0).unwrap();
            assert!(uav_model::check(&s, &found).is_ok());
            assert!(effectiveness(&s, &found) >= effectiveness(&s, &greedy));
        }
    }
}
