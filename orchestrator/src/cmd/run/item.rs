//! One work item of a run's solve jobs solved in this process: a solver built once per
//! thread and method, the timed solves (a batch for the RL decoders), and a row of the
//! results for each.

use std::collections::HashMap;
use std::path::PathBuf;

use uav_model::{Scenario, swarm_cost};
use uav_policy::PolicyCheckpoint;
use uav_report::SolveRow;
use uav_report::frames::PEAK_OF_RUN;
use uav_solvers::alone::peak_rss_mib;
use uav_solvers::{Solved, Solver, solve_timed_batch};

use crate::experiment::{SolveJob, p_mode_name};

/// Solves one work item in this process, with a solver built once per thread and method.
pub fn solve_item(
    item: &[&SolveJob],
    checkpoints: &HashMap<String, PathBuf>,
    solvers: &mut HashMap<String, Box<dyn Solver>>,
) -> anyhow::Result<Vec<SolveRow>> {
    let first = item[0];
    if !solvers.contains_key(&first.solver) {
        let rl = PolicyCheckpoint::cpu(
            first
                .policy()
                .map(|p| checkpoints[p].clone())
                .unwrap_or_default(),
        );
        let solver = first.method().build(&first.solver_options(), &rl)?;
        solvers.insert(first.solver.clone(), solver);
    }
    let solver = solvers[&first.solver].as_ref();
    let scenarios: Vec<Scenario> = item
        .iter()
        .map(|j| j.scenario())
        .collect::<anyhow::Result<_>>()?;
    let refs: Vec<&Scenario> = scenarios.iter().collect();
    let seeds: Vec<u64> = item.iter().map(|j| j.point.seed).collect();
    let solved = solve_timed_batch(solver, &refs, &seeds)?;
    Ok(item
        .iter()
        .zip(&scenarios)
        .zip(solved)
        .map(|((job, scenario), solved)| row(job, scenario, solved))
        .collect())
}

/// A solve's row of the results.
pub fn row(job: &SolveJob, scenario: &Scenario, solved: Solved) -> SolveRow {
    let p = &job.point;
    let cost = swarm_cost(scenario);
    SolveRow {
        job: job.id.clone(),
        uavs: job.uavs() as u32,
        targets: job.targets() as u32,
        // An instance file's own rules, not the generator's defaults.
        layout: if p.file.is_some() {
            "file"
        } else {
            p.layout.as_str()
        }
        .into(),
        p_mode: if p.file.is_some() {
            "-"
        } else {
            p_mode_name(p.p_mode)
        }
        .into(),
        distance_model: scenario.distance_model.as_str().into(),
        time_limit_h: scenario.time_limit_h,
        seed: p.seed,
        instance: job.instance.clone(),
        method: job.method().name(),
        policy: job.policy().map(str::to_string),
        ga_generations: job.ga().map(|g| g.0 as u32),
        ga_population: job.ga().map(|g| g.1 as u32),
        effectiveness: solved.effectiveness,
        benefit: solved.effectiveness - cost,
        cost,
        seconds: solved.seconds,
        batch: solved.batch as u32,
        tasks: solved.solution.n_tasks() as u32,
        feasible: solved.feasible(),
        upper_bound: solved.bounds.as_ref().map(|b| b.upper),
        iterations: solved.bounds.as_ref().map(|b| b.iterations as u32),
        file: p.file.clone(),
        total_value: Some(scenario.targets.iter().map(|t| t.value).sum()),
        peak_rss_mib: peak_rss_mib(),
        peak_rss_of: Some(PEAK_OF_RUN.into()),
        search_kicks: solved.search.map(|w| w.kicks),
        search_timed_out: solved.search.map(|w| w.timed_out),
        status: solved
            .bounds
            .as_ref()
            .map(|b| b.status.as_str().to_string()),
    }
}
