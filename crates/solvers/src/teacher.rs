//! A classical method's solution as the decision process's steps: what a policy learns to
//! reproduce when it is trained by imitation (`imitate` in a training file).
//!
//! A solution fixes each UAV's targets in order, not how the UAVs' steps interleave. The
//! steps here take, of the UAVs whose next planned target is feasible, the pair with the
//! largest marginal return (ties: the lowest UAV index), the rule greedy marginal return
//! applies to all pairs, so a greedy solution comes back as greedy's own episode. UAVs act
//! apart (a step changes only its UAV's flight, attacks and mask row, and a target's value),
//! so a feasible solution is replayed whole. Once no planned pair is left (or feasible),
//! the episode ends as greedy marginal return would end it: the decision process only stops
//! when no pair is feasible, and an attack left over only adds to E.

use std::time::Duration;

use uav_model::sim::{Env, Pair};
use uav_model::{Scenario, Solution};

use crate::{SolveError, Solver, SolverOptions, by_name, greedy_episode};

/// The steps that carry out `solution` on `scenario`, then greedy to the episode's end.
pub fn steps_of(scenario: &Scenario, solution: &Solution) -> Vec<Pair> {
    let mut env = Env::new(scenario);
    let mut next = vec![0usize; scenario.n_uavs()];
    loop {
        let mut choice: Option<(f64, Pair)> = None;
        for (uav, plan) in solution.plans.iter().enumerate() {
            let Some(&target) = plan.get(next[uav]) else {
                continue;
            };
            let pair = Pair { uav, target };
            if target >= scenario.n_targets() || !env.is_feasible(pair) {
                continue;
            }
            let gain = env.marginal_return(pair);
            if choice.is_none_or(|(g, _)| gain > g) {
                choice = Some((gain, pair));
            }
        }
        let Some((_, pair)) = choice else { break };
        env.step(pair).expect("a feasible pair");
        next[pair.uav] += 1;
    }
    greedy_episode(&mut env);
    env.actions().to_vec()
}

/// A teacher: a classical method whose solutions a policy imitates.
pub struct Teacher {
    solver: Box<dyn Solver>,
}

/// The time budget a teacher's search gets. Its steps must follow from the scenario and the
/// seed alone, so a search that this budget stops (its result then depends on the
/// machine's speed) is an error, never a silent difference between two runs.
pub const TEACHER_BUDGET: Duration = Duration::from_secs(600);

impl Teacher {
    /// The teacher of method `name` (`greedy+polish`, ...): any method that needs no
    /// policy.
    pub fn named(name: &str) -> Result<Teacher, crate::BuildError> {
        let options = SolverOptions {
            polish_budget: TEACHER_BUDGET,
            ..SolverOptions::default()
        };
        Ok(Teacher {
            solver: by_name(name, &options)?,
        })
    }

    /// The method's name.
    pub fn name(&self) -> String {
        self.solver.name()
    }

    /// The teacher's steps on `scenario` (its solve drawn from `seed`).
    pub fn steps(&self, scenario: &Scenario, seed: u64) -> Result<Vec<Pair>, SolveError> {
        let outcome = self.solver.solve_reported(scenario, seed)?;
        if outcome.search.is_some_and(|w| w.timed_out) {
            return Err(SolveError {
                method: self.name(),
                message: format!(
                    "its search ran into the teacher's {} s budget, so its steps would \
                     depend on the machine's speed",
                    TEACHER_BUDGET.as_secs()
                ),
            });
        }
        if let Err(v) = uav_model::check(scenario, &outcome.solution) {
            return Err(SolveError {
                method: self.name(),
                message: format!("its solution is infeasible: {v}"),
            });
        }
        Ok(steps_of(scenario, &outcome.solution))
    }
}

#[cfg(test)]
mod tests {
    use uav_model::generator::{GeneratorConfig, generate};

    use super::*;
    use crate::Greedy;

    fn scenario(u: usize, v: usize, seed: u64) -> Scenario {
        generate(&GeneratorConfig::paper(u, v), seed)
    }

    #[test]
    fn a_greedy_solution_comes_back_as_greedys_episode() {
        for seed in 0..5 {
            let s = scenario(10, 6, seed);
            let mut env = Env::new(&s);
            greedy_episode(&mut env);
            let greedy = Greedy.solve(&s, 0).unwrap();
            assert_eq!(steps_of(&s, &greedy), env.actions());
        }
    }

    #[test]
    fn the_steps_carry_out_the_teachers_plan_and_end_the_episode() {
        let teacher = Teacher::named("greedy+polish").unwrap();
        for seed in 0..5 {
            let s = scenario(20, 10, seed);
            let solution = teacher.solver.solve(&s, seed).unwrap();
            let steps = teacher.steps(&s, seed).unwrap();
            let mut env = Env::new(&s);
            for &pair in &steps {
                env.step(pair).unwrap();
            }
            assert!(env.is_done());
            let played = env.solution();
            for (plan, done) in solution.plans.iter().zip(&played.plans) {
                assert_eq!(plan[..], done[..plan.len()], "each UAV's plan, in order");
            }
            let e = uav_model::effectiveness(&s, &solution);
            assert!(env.effectiveness() >= e - 1e-9);
        }
    }

    #[test]
    fn an_infeasible_plan_is_cut_where_it_breaks() {
        let s = scenario(3, 3, 1);
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let first = Env::new(&s).random_feasible(&mut rng).unwrap();
        // Far more attacks on one target than its UAV has: the plan stops at its last one.
        let mut plans = vec![vec![]; 3];
        plans[first.uav] = vec![first.target; 50];
        let steps = steps_of(&s, &Solution::new(plans));
        let mut env = Env::new(&s);
        for &pair in &steps {
            env.step(pair).unwrap();
        }
        assert!(env.is_done());
        let repeats = steps.iter().take_while(|&&p| p == first);
        assert_eq!(repeats.count(), s.uavs[first.uav].attacks as usize);
    }

    #[test]
    fn a_method_that_needs_a_policy_is_no_teacher() {
        assert!(Teacher::named("rl-greedy").is_err());
        assert!(Teacher::named("nonsense").is_err());
        assert_eq!(Teacher::named("greedy+polish").unwrap().name(), "greedy+polish");
    }
}
