//! Solvers for UAV task assignment, all behind one [`Solver`] trait.
//!
//! - [`Rsa`]: the random search algorithm of the paper, a uniformly random feasible pair
//!   at each step of the decision process;
//! - [`Greedy`]: greedy maximum marginal return, the feasible pair with the largest
//!   val_j^t * p_ij at each step (ties: the first pair in UAV-major order);
//! - [`Ga`]: a genetic algorithm over attack-slot encodings (see [`ga`]).
//!
//! Every method is reachable by name through [`by_name`], so the command line, the
//! experiment grids and the reports pick up a new method from one registry line. The RL
//! decoders of the policy crate implement the same trait.

pub mod ga;
mod greedy;
mod rsa;

use uav_model::{Scenario, Solution};

pub use ga::{Ga, GaConfig};
pub use greedy::{Greedy, greedy_episode};
pub use rsa::{Rsa, random_episode};

/// A method that turns a scenario into a feasible solution.
pub trait Solver: Send + Sync {
    /// The method's name, as written in solution files and reports.
    fn name(&self) -> String;

    /// Solves `scenario`. `seed` drives all randomness: the same seed gives the same
    /// solution. Deterministic methods ignore it.
    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError>;
}

/// A solver that could not produce a solution.
#[derive(Debug, thiserror::Error)]
#[error("{method}: {message}")]
pub struct SolveError {
    pub method: String,
    pub message: String,
}

/// A method name the registry does not know.
#[derive(Debug, thiserror::Error)]
#[error("unknown method `{0}` (known: {known})", known = METHODS.join(", "))]
pub struct UnknownMethod(pub String);

/// The methods [`by_name`] knows.
pub const METHODS: &[&str] = &["rsa", "greedy", "ga"];

/// Settings of the methods that have any.
#[derive(Debug, Clone, Default)]
pub struct SolverOptions {
    pub ga: GaConfig,
}

/// The solver called `name`.
pub fn by_name(name: &str, options: &SolverOptions) -> Result<Box<dyn Solver>, UnknownMethod> {
    Ok(match name {
        "rsa" => Box::new(Rsa),
        "greedy" => Box::new(Greedy),
        "ga" => Box::new(Ga::new(options.ga.clone())),
        other => return Err(UnknownMethod(other.to_string())),
    })
}

/// A solve, timed and verified.
#[derive(Debug, Clone, PartialEq)]
pub struct Solved {
    pub solution: Solution,
    pub effectiveness: f64,
    /// The solver's wall time, s.
    pub seconds: f64,
}

/// Runs `solver` on `scenario`, times it, and checks that what it returns is feasible.
pub fn solve_timed(
    solver: &dyn Solver,
    scenario: &Scenario,
    seed: u64,
) -> Result<Solved, SolveError> {
    let start = std::time::Instant::now();
    let solution = solver.solve(scenario, seed)?;
    let seconds = start.elapsed().as_secs_f64();
    uav_model::check(scenario, &solution).map_err(|v| SolveError {
        method: solver.name(),
        message: format!("returned an infeasible solution: {v}"),
    })?;
    Ok(Solved {
        effectiveness: uav_model::effectiveness(scenario, &solution),
        solution,
        seconds,
    })
}
