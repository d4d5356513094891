//! A classical method's solution as the decision process's steps: what a policy learns to
//! reproduce when it is trained by imitation (`imitate` in a training file).
//!
//! A solution fixes each UAV's targets in order, not how the UAVs' steps interleave. A
//! [`Tutor`] follows it: at each step its *heads* are the pairs of the UAVs whose next
//! planned target is feasible, and the step takes one of them. Which one is the order's
//! choice: the largest marginal return ([`Tutor::by_gain`], ties: the lowest UAV index), the
//! rule greedy marginal return applies to all pairs, so a greedy solution comes back as
//! greedy's own episode ([`steps_of`]); or whichever the learner's policy rates most likely
//! (the policy crate's play). UAVs act apart (a step changes only its UAV's flight, attacks
//! and mask row, and a target's value), so a feasible solution is carried out whole in any
//! order. Once no head is left, the episode ends as greedy marginal return would end it
//! ([`greedy_step`]): the decision process only stops when no pair is feasible, and an
//! attack left over only adds to E.
//!
//! A [`Teacher`] is any method, built like every other ([`crate::by_name_with`]): a classical one,
//! or an RL decoder over the policy being trained (self-improvement), `+polish` or not.

use std::time::Duration;

use uav_model::sim::{Env, Pair};
use uav_model::{Scenario, Solution};

use crate::greedy::largest_gain;
use crate::{BuildError, BuildRl, SolveError, Solver, SolverOptions, by_name_with, greedy_step};

/// A solution being carried out, one step at a time.
#[derive(Debug, Clone)]
pub struct Tutor {
    plans: Vec<Vec<usize>>,
    /// Per UAV: how many of its planned targets it has attacked.
    next: Vec<usize>,
}

impl Tutor {
    pub fn new(solution: &Solution) -> Tutor {
        Tutor {
            plans: solution.plans.clone(),
            next: vec![0; solution.plans.len()],
        }
    }

    /// The feasible next planned pairs, by UAV.
    pub fn heads<'a>(&'a self, env: &'a Env) -> impl Iterator<Item = Pair> + 'a {
        let n_targets = env.scenario().n_targets();
        (0..self.plans.len()).filter_map(move |uav| {
            let &target = self.plans[uav].get(self.next[uav])?;
            let pair = Pair { uav, target };
            (target < n_targets && env.is_feasible(pair)).then_some(pair)
        })
    }

    /// The step by marginal return: the head with the largest (ties: the lowest UAV), or
    /// greedy's step once no head is left; `None` when the episode is over.
    pub fn by_gain(&self, env: &Env) -> Option<Pair> {
        largest_gain(env, self.heads(env)).or_else(|| greedy_step(env))
    }

    /// The targets UAV `uav` still has to attack, in order.
    pub fn remaining(&self, uav: usize) -> &[usize] {
        &self.plans[uav][self.next[uav].min(self.plans[uav].len())..]
    }

    /// Records the step `pair` taken: a head moves its UAV on to its next planned target.
    pub fn took(&mut self, pair: Pair) {
        if self.plans[pair.uav].get(self.next[pair.uav]) == Some(&pair.target) {
            self.next[pair.uav] += 1;
        }
    }
}

/// The steps that carry out `solution` on `scenario` by marginal return
/// ([`Tutor::by_gain`]), then greedy to the episode's end.
pub fn steps_of(scenario: &Scenario, solution: &Solution) -> Vec<Pair> {
    let mut env = Env::new(scenario);
    let mut tutor = Tutor::new(solution);
    while let Some(pair) = tutor.by_gain(&env) {
        env.step(pair).expect("a feasible pair");
        tutor.took(pair);
    }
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
    /// The teacher of method `name` (`greedy+polish`, `rl-greedy+polish`, ...), its RL
    /// decoders built by `rl`, its search given [`TEACHER_BUDGET`].
    pub fn named(name: &str, rl: &dyn BuildRl) -> Result<Teacher, BuildError> {
        let options = SolverOptions {
            polish_budget: TEACHER_BUDGET,
            ..SolverOptions::default()
        };
        Ok(Teacher {
            solver: by_name_with(name, &options, rl)?,
        })
    }

    /// The method's name.
    pub fn name(&self) -> String {
        self.solver.name()
    }

    /// The teacher's steps on `scenario` (its solve drawn from `seed`) by marginal return.
    pub fn steps(&self, scenario: &Scenario, seed: u64) -> Result<Vec<Pair>, SolveError> {
        Ok(steps_of(scenario, &self.solution(scenario, seed)?))
    }

    /// The teacher's solution of `scenario` (drawn from `seed`), checked.
    pub fn solution(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError> {
        let mut one = self.solutions(&[scenario], &[seed])?;
        Ok(one.pop().expect("one solution"))
    }

    /// The teacher's solutions of `scenarios` (each drawn from its seed in `seeds`), checked:
    /// one batch for a method that batches (an RL decoder).
    pub fn solutions(
        &self,
        scenarios: &[&Scenario],
        seeds: &[u64],
    ) -> Result<Vec<Solution>, SolveError> {
        let outcomes = self.solver.solve_batch_reported(scenarios, seeds)?;
        let fail = |message: String| SolveError {
            method: self.name(),
            message,
        };
        outcomes
            .into_iter()
            .zip(scenarios)
            .map(|(outcome, s)| {
                if outcome.search.is_some_and(|w| w.timed_out) {
                    return Err(fail(format!(
                        "its search ran into the teacher's {} s budget, so its steps would \
                         depend on the machine's speed",
                        TEACHER_BUDGET.as_secs()
                    )));
                }
                uav_model::check(s, &outcome.solution)
                    .map_err(|v| fail(format!("its solution is infeasible: {v}")))?;
                Ok(outcome.solution)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use uav_model::generator::{GeneratorConfig, generate};

    use super::*;
    use crate::{Greedy, NoPolicy, greedy_episode};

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
        let teacher = Teacher::named("greedy+polish", &NoPolicy).unwrap();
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
    fn an_rl_teacher_needs_a_policy_and_a_teacher_is_a_method() {
        assert!(Teacher::named("rl-greedy+polish", &NoPolicy).is_err());
        assert!(Teacher::named("nonsense", &NoPolicy).is_err());
        assert_eq!(
            Teacher::named("greedy+polish", &NoPolicy).unwrap().name(),
            "greedy+polish"
        );
    }
}
