//! One solve in a process of its own, so that the peak memory it reports is the solve's: a
//! run solves the methods that prove bounds this way, because their memory grows with the
//! instance and is one of the things a run measures.
//!
//! The process is `uav-solve-alone` (this crate's binary). It links the problem model and
//! the solvers and nothing else (no libtorch), so it starts in milliseconds and its bare
//! footprint is a few MiB, not the 140 MiB of a program that maps libtorch. It reads a
//! [`Request`] as JSON on standard input and writes its [`Reply`] as JSON on standard output.
//! The caller checks the reply on its own copy of the instance ([`Reply::solved`]).

use std::path::Path;

use serde::{Deserialize, Serialize};
use uav_model::io::{FileError, instance_from_str, instance_to_string};
use uav_model::{Scenario, Solution};

use crate::{
    Bounds, BuildError, Outcome, SearchWork, SolveError, Solved, SolverOptions, by_name,
    solve_timed,
};

/// The name of the program that serves a [`Request`].
pub const PROGRAM: &str = "uav-solve-alone";

/// One solve: a method that needs no policy, its settings, the seed and the instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Request {
    /// A classical method's name (`exact`, `exact+polish`, ...).
    pub method: String,
    pub options: SolverOptions,
    pub seed: u64,
    /// The instance, in the instance file format (docs/model.md), which holds a scenario
    /// bit for bit.
    pub instance: String,
}

impl Request {
    pub fn new(method: &str, options: &SolverOptions, scenario: &Scenario, seed: u64) -> Request {
        Request {
            method: method.to_string(),
            options: options.clone(),
            seed,
            instance: instance_to_string(scenario),
        }
    }
}

/// What the process found: the solution and what the method says of it, its wall time, and
/// the process's peak memory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reply {
    pub plans: Vec<Vec<usize>>,
    pub bounds: Option<Bounds>,
    pub search: Option<SearchWork>,
    /// The solver's wall time, s.
    pub seconds: f64,
    /// E of the plans on the instance the process read.
    pub effectiveness: f64,
    /// The process's peak resident memory, MiB, where the system tells it.
    pub peak_rss_mib: Option<f64>,
}

impl Reply {
    /// The reply as a solve of `scenario`, checked there ([`Solved::of`]). An error where the
    /// process's E is not the one found here: it would have solved another instance.
    pub fn solved(self, scenario: &Scenario) -> Result<Solved, AloneError> {
        let outcome = Outcome {
            solution: Solution::new(self.plans),
            bounds: self.bounds,
            search: self.search,
        };
        let solved = Solved::of(scenario, outcome, self.seconds, 1);
        if solved.effectiveness.to_bits() != self.effectiveness.to_bits() {
            return Err(AloneError::OtherInstance {
                here: solved.effectiveness,
                there: self.effectiveness,
            });
        }
        Ok(solved)
    }
}

/// Why a solve in its own process gave no reply.
#[derive(Debug, thiserror::Error)]
pub enum AloneError {
    #[error("the request is not a solve: {0}")]
    Request(serde_json::Error),
    #[error("the request's instance: {0}")]
    Instance(#[from] FileError),
    #[error(transparent)]
    Build(#[from] BuildError),
    #[error(transparent)]
    Solve(#[from] SolveError),
    #[error(
        "the solve's process found E = {there} where the caller finds {here}: it read another instance"
    )]
    OtherInstance { here: f64, there: f64 },
}

/// Serves one request (the JSON text of a [`Request`]) in this process.
pub fn serve(request: &str) -> Result<Reply, AloneError> {
    let request: Request = serde_json::from_str(request).map_err(AloneError::Request)?;
    let scenario = instance_from_str(Path::new("the request's instance"), &request.instance)?;
    let solver = by_name(&request.method, &request.options)?;
    let solved = solve_timed(solver.as_ref(), &scenario, request.seed)?;
    Ok(Reply {
        plans: solved.solution.plans,
        bounds: solved.bounds,
        search: solved.search,
        seconds: solved.seconds,
        effectiveness: solved.effectiveness,
        peak_rss_mib: peak_rss_mib(),
    })
}

/// This process's peak resident memory (`VmHWM` of /proc/self/status), MiB, where the
/// system tells it.
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use uav_model::generator::{GeneratorConfig, generate};

    fn request(method: &str, scenario: &Scenario) -> String {
        serde_json::to_string(&Request::new(
            method,
            &SolverOptions::default(),
            scenario,
            3,
        ))
        .unwrap()
    }

    #[test]
    fn a_served_request_gives_the_solve_of_this_process() {
        let scenario = generate(&GeneratorConfig::paper(6, 3), 11);
        let reply = serve(&request("exact", &scenario)).unwrap();
        assert!(reply.peak_rss_mib.is_some_and(|m| m > 0.0));
        let solved = reply.solved(&scenario).unwrap();
        let here = solve_timed(
            by_name("exact", &SolverOptions::default())
                .unwrap()
                .as_ref(),
            &scenario,
            3,
        )
        .unwrap();
        assert_eq!(solved.solution, here.solution);
        assert_eq!(solved.effectiveness, here.effectiveness);
        assert_eq!(
            solved.bounds.as_ref().map(|b| b.upper),
            here.bounds.map(|b| b.upper)
        );
        assert!(solved.feasible());
    }

    #[test]
    fn a_reply_checked_on_another_instance_is_refused() {
        let scenario = generate(&GeneratorConfig::paper(6, 3), 11);
        let reply = serve(&request("greedy", &scenario)).unwrap();
        let other = generate(&GeneratorConfig::paper(6, 3), 12);
        assert!(matches!(
            reply.solved(&other),
            Err(AloneError::OtherInstance { .. })
        ));
    }

    #[test]
    fn bad_requests_say_what_is_wrong() {
        let scenario = generate(&GeneratorConfig::paper(4, 3), 1);
        assert!(matches!(serve("{}"), Err(AloneError::Request(_))));
        let e = serve(&request("rl-greedy", &scenario)).unwrap_err();
        assert!(matches!(e, AloneError::Build(_)), "{e}");
        let mut broken: Request = serde_json::from_str(&request("exact", &scenario)).unwrap();
        broken.instance = "{\"format\": 1}".into();
        let e = serve(&serde_json::to_string(&broken).unwrap()).unwrap_err();
        assert!(matches!(e, AloneError::Instance(_)), "{e}");
    }
}
