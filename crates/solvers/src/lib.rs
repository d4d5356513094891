//! Solvers for UAV task assignment, all behind one [`Solver`] trait.
//!
//! - [`Rsa`]: the random search algorithm of the paper, a uniformly random feasible pair
//!   at each step of the decision process;
//! - [`Greedy`]: greedy maximum marginal return, the feasible pair with the largest
//!   val_j^t * p_ij at each step (ties: the first pair in UAV-major order);
//! - [`Ga`]: a genetic algorithm over attack-slot encodings (see [`ga`]);
//! - [`Exact`]: proven optima with bounds, a MILP over task patterns solved by HiGHS (see
//!   [`exact`]);
//! - [`Vlsn`]: greedy (or, where every UAV is counts, a start from the exact solver's
//!   Lagrangian bound), then a very large-scale neighbourhood search (cyclic transfers and
//!   ejection chains as negative cycles of an improvement graph), iterated (see [`vlsn`]
//!   and [`vlsn_method`]);
//! - `{method}+polish`: any method followed by the local search of [`polish`].
//!
//! Every method name is parsed once into a [`Method`] ([`method`]): the registry of
//! classical methods is one list there, so the command line, the experiment grids and the
//! reports pick up a new method from one registry line. The RL decoders of the policy crate
//! implement the same trait and are built through [`method::BuildRl`].

pub mod alone;
pub mod exact;
pub mod ga;
mod greedy;
pub mod method;
mod multistart;
pub mod polish;
mod rsa;
pub mod teacher;
pub mod vlsn;
pub mod vlsn_method;

use uav_model::{Scenario, Solution};

pub use exact::{Exact, ExactConfig, tangent_error_in_range};
pub use ga::{Ga, GaConfig};
pub use greedy::{Greedy, greedy_episode, greedy_step};
pub use method::{
    Base, BuildError, BuildRl, Decoding, Method, NoPolicy, Param, UnknownMethod, classical_names,
};
pub use multistart::MultiStartGreedy;
pub use polish::{Polished, polish, polish_starts, polish_starts_with_work};
pub use rsa::{Rsa, random_episode};
pub use teacher::Teacher;
pub use vlsn_method::Vlsn;

/// A method that turns a scenario into a feasible solution.
pub trait Solver: Send + Sync {
    /// The method's name, as written in solution files and reports.
    fn name(&self) -> String;

    /// Solves `scenario`. `seed` drives all randomness: the same seed gives the same
    /// solution. Deterministic methods ignore it.
    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError>;

    /// Solves and, for methods that prove bounds, returns them too.
    fn solve_with_bounds(
        &self,
        scenario: &Scenario,
        seed: u64,
    ) -> Result<(Solution, Option<Bounds>), SolveError> {
        Ok((self.solve(scenario, seed)?, None))
    }

    /// Solves and says what the method knows of its solve beside the solution: its bounds
    /// ([`Solver::solve_with_bounds`]) and, for a time-bounded search, the work it did
    /// ([`SearchWork`]).
    fn solve_reported(&self, scenario: &Scenario, seed: u64) -> Result<Outcome, SolveError> {
        let (solution, bounds) = self.solve_with_bounds(scenario, seed)?;
        Ok(Outcome {
            solution,
            bounds,
            search: None,
        })
    }

    /// [`Solver::solve_batch`] with what [`Solver::solve_reported`] says of each solve: one
    /// batch for a method that [batches](Solver::batches), else each scenario alone.
    fn solve_batch_reported(
        &self,
        scenarios: &[&Scenario],
        seeds: &[u64],
    ) -> Result<Vec<Outcome>, SolveError> {
        if !self.batches() {
            return scenarios
                .iter()
                .zip(seeds)
                .map(|(s, &seed)| self.solve_reported(s, seed))
                .collect();
        }
        Ok(self
            .solve_batch(scenarios, seeds)?
            .into_iter()
            .map(Outcome::solution)
            .collect())
    }

    /// Whether [`Solver::solve_batch`] solves several scenarios faster than one by one (an
    /// RL decoder runs them as one batch of forward passes). Callers batch only such
    /// methods, so every other method's time stays its single-instance time.
    fn batches(&self) -> bool {
        false
    }

    /// For a method that runs several searches at once, a thread each, how many (its wall
    /// time is theirs): `vlsn`'s chains, also under `+polish`. Solution files record it.
    fn chains(&self) -> Option<usize> {
        None
    }

    /// The distinct solutions the method ends with for each scenario, best first, the first
    /// being what [`Solver::solve_batch`] returns: a multi-rollout decoder's rollouts,
    /// multi-start's starts. What `+polish` starts from ([`polish::polish_starts`]). By
    /// default the one solution of [`Solver::solve_batch`].
    fn candidates_batch(
        &self,
        scenarios: &[&Scenario],
        seeds: &[u64],
    ) -> Result<Vec<Vec<Solution>>, SolveError> {
        Ok(self
            .solve_batch(scenarios, seeds)?
            .into_iter()
            .map(|s| vec![s])
            .collect())
    }

    /// Solves `scenarios[i]` with `seeds[i]`, each giving what [`Solver::solve`] would.
    fn solve_batch(
        &self,
        scenarios: &[&Scenario],
        seeds: &[u64],
    ) -> Result<Vec<Solution>, SolveError> {
        scenarios
            .iter()
            .zip(seeds)
            .map(|(s, &seed)| self.solve(s, seed))
            .collect()
    }
}

/// Scored solutions (E, solution) without repeats, best E first; among equal E the earlier
/// keeps its place. A solution must have the same score wherever it repeats.
pub fn best_first(scored: impl IntoIterator<Item = (f64, Solution)>) -> Vec<Solution> {
    let mut distinct: Vec<(f64, Solution)> = Vec::new();
    for (e, solution) in scored {
        if !distinct.iter().any(|(_, d)| *d == solution) {
            distinct.push((e, solution));
        }
    }
    distinct.sort_by(|a, b| b.0.total_cmp(&a.0));
    distinct.into_iter().map(|(_, s)| s).collect()
}

/// Whether the exact solver proved its solution optimal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProofStatus {
    /// (UB - LB) / LB is within the requested gap.
    Optimal,
    /// The time limit came first: the solution is the best found, UB a valid bound.
    TimeLimit,
}

impl ProofStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            ProofStatus::Optimal => "optimal",
            ProofStatus::TimeLimit => "time_limit",
        }
    }
}

/// What an exact method proves about its solution.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bounds {
    /// E of the returned solution.
    pub lower: f64,
    /// No feasible solution has a larger E.
    pub upper: f64,
    /// (upper - lower) / lower.
    pub gap: f64,
    pub status: ProofStatus,
    /// MILP solves it took.
    pub iterations: usize,
    /// Pattern columns in the MILP.
    pub patterns: usize,
}

/// A solution and what its method knows of how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub solution: Solution,
    /// From a method that proves bounds.
    pub bounds: Option<Bounds>,
    /// From a time-bounded search (`vlsn`, `+polish`).
    pub search: Option<SearchWork>,
}

impl Outcome {
    /// A solution with nothing more to say of it.
    pub fn solution(solution: Solution) -> Outcome {
        Outcome {
            solution,
            bounds: None,
            search: None,
        }
    }

    /// The solution of a search that did `work`.
    pub fn searched(solution: Solution, work: SearchWork) -> Outcome {
        Outcome {
            search: Some(work),
            ..Outcome::solution(solution)
        }
    }
}

/// How much a time-bounded search did: its result depends on the machine's speed exactly
/// when its time budget stopped it, and the kicks say how much search that budget bought.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SearchWork {
    /// Kicks made: perturbations of the best solution, each followed by the descent (of all
    /// its chains or starts together).
    pub kicks: u64,
    /// Whether the time budget ran out before the search ended on its own (no better
    /// solution for its stale-kick limit, every kick made, or its kick limit reached).
    pub timed_out: bool,
}

impl SearchWork {
    /// The work of two searches together: their kicks, and timed out where either was.
    pub fn and(self, other: SearchWork) -> SearchWork {
        SearchWork {
            kicks: self.kicks + other.kicks,
            timed_out: self.timed_out || other.timed_out,
        }
    }
}

/// A solver that could not produce a solution.
#[derive(Debug, thiserror::Error)]
#[error("{method}: {message}")]
pub struct SolveError {
    pub method: String,
    pub message: String,
}

/// Settings of the methods that have any.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolverOptions {
    pub ga: GaConfig,
    pub exact: ExactConfig,
    /// Time budget of the local search of `+polish` methods and of `vlsn`.
    pub polish_budget: std::time::Duration,
    /// `vlsn`'s searches at once, a thread each ([`vlsn::search_chains`]).
    pub search_chains: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            ga: GaConfig::default(),
            exact: ExactConfig::default(),
            polish_budget: std::time::Duration::from_secs(10),
            search_chains: 1,
        }
    }
}

/// The solver of a method name that needs no policy (`greedy`, `ga+polish`, ...).
pub fn by_name(name: &str, options: &SolverOptions) -> Result<Box<dyn Solver>, BuildError> {
    by_name_with(name, options, &NoPolicy)
}

/// The solver of any method name, its RL decoders built by `rl`.
pub fn by_name_with(
    name: &str,
    options: &SolverOptions,
    rl: &dyn BuildRl,
) -> Result<Box<dyn Solver>, BuildError> {
    let method: Method = name.parse().map_err(|e: UnknownMethod| BuildError {
        method: name.to_string(),
        message: e.to_string(),
    })?;
    method.build(options, rl)
}

/// A solve, timed and verified.
#[derive(Debug, Clone, PartialEq)]
pub struct Solved {
    pub solution: Solution,
    pub effectiveness: f64,
    /// The solver's wall time, s.
    pub seconds: f64,
    /// Bounds, from methods that prove them.
    pub bounds: Option<Bounds>,
    /// A time-bounded search's work.
    pub search: Option<SearchWork>,
    /// The first constraint the solution breaks, `None` when it is feasible. An infeasible
    /// solution is a solver's bug; it is kept, flagged, so that tables count it.
    pub violation: Option<uav_model::Violation>,
    /// How many instances were solved together; `seconds` is then the batch's wall time
    /// divided by them (1: solved alone, `seconds` its own time).
    pub batch: usize,
}

impl Solved {
    /// A solve's outcome, checked, with its time and batch size.
    pub fn of(scenario: &Scenario, outcome: Outcome, seconds: f64, batch: usize) -> Solved {
        Solved {
            effectiveness: uav_model::effectiveness(scenario, &outcome.solution),
            violation: uav_model::check(scenario, &outcome.solution).err(),
            solution: outcome.solution,
            seconds,
            bounds: outcome.bounds,
            search: outcome.search,
            batch,
        }
    }

    pub fn feasible(&self) -> bool {
        self.violation.is_none()
    }
}

/// Runs `solver` on `scenario`, times it, and checks whether what it returns is feasible
/// (the one place every method's solutions are checked).
pub fn solve_timed(
    solver: &dyn Solver,
    scenario: &Scenario,
    seed: u64,
) -> Result<Solved, SolveError> {
    let start = std::time::Instant::now();
    let outcome = solver.solve_reported(scenario, seed)?;
    let seconds = start.elapsed().as_secs_f64();
    Ok(Solved::of(scenario, outcome, seconds, 1))
}

/// Solves `scenarios` with `seeds` as one batch ([`Solver::solve_batch`]) and checks each
/// solution; each one's `seconds` is the batch's wall time divided by the instances, and
/// its `batch` says how many there were. A batch of one is [`solve_timed`].
pub fn solve_timed_batch(
    solver: &dyn Solver,
    scenarios: &[&Scenario],
    seeds: &[u64],
) -> Result<Vec<Solved>, SolveError> {
    if let ([scenario], [seed]) = (scenarios, seeds) {
        return Ok(vec![solve_timed(solver, scenario, *seed)?]);
    }
    let start = std::time::Instant::now();
    let outcomes = solver.solve_batch_reported(scenarios, seeds)?;
    let seconds = start.elapsed().as_secs_f64() / scenarios.len().max(1) as f64;
    Ok(outcomes
        .into_iter()
        .zip(scenarios)
        .map(|(outcome, scenario)| Solved::of(scenario, outcome, seconds, scenarios.len()))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use uav_model::generator::{GeneratorConfig, generate};

    /// A broken solver: every attack of every UAV on target 0, and once more.
    struct OverAttacks;

    impl Solver for OverAttacks {
        fn name(&self) -> String {
            "over-attacks".into()
        }

        fn solve(&self, scenario: &Scenario, _seed: u64) -> Result<Solution, SolveError> {
            Ok(Solution::new(
                scenario
                    .uavs
                    .iter()
                    .map(|u| vec![0; u.attacks as usize + 1])
                    .collect(),
            ))
        }
    }

    #[test]
    fn an_infeasible_solution_is_kept_and_flagged() {
        let s = generate(&GeneratorConfig::paper(5, 3), 1);
        let solved = solve_timed(&OverAttacks, &s, 0).unwrap();
        assert!(!solved.feasible());
        assert!(solved.violation.unwrap().to_string().contains("attack"));
        assert!(solve_timed(&Greedy, &s, 0).unwrap().feasible());
    }
}
