//! A genetic algorithm over attack slots.
//!
//! - **Encoding**: one gene per attack the swarm carries, grouped by UAV in UAV order
//!   (UAV i owns a_i consecutive slots). A gene is a target index or *empty*. UAV i's plan is
//!   its non-empty genes in slot order, so a chromosome encodes both the assignment and the
//!   order of each UAV's tasks, which matters under the `sequential` distance model.
//! - **Repair** (never scoring an infeasible child): each UAV's slots are flown in order and
//!   a task that would overrun the flight budget is emptied in the chromosome itself
//!   (Lamarckian repair), so every chromosome in the population is feasible.
//! - **Fitness**: E(S), from per-target log-survival sums.
//! - **Initial population**: every gene a uniformly random target, then repaired.
//! - **Selection**: tournaments of `tournament` individuals, the fittest wins.
//! - **Crossover** (probability `crossover_rate`): uniform over UAVs: the child takes each
//!   UAV's whole block of slots from one parent or the other, so a feasible route stays whole.
//! - **Mutation**: each gene, with probability `mutation_rate` (default 1/genes), becomes a
//!   random target (or empty, one time in ten); each UAV with two or more slots, with
//!   probability `swap_rate`, swaps two of its slots (reordering its route).
//! - **Elitism**: the `elites` fittest individuals pass to the next generation unchanged.
//!
//! The result is the best individual ever seen. All randomness comes from one ChaCha8
//! stream seeded by the solve's seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uav_model::geometry::{after_leg, leg};
use uav_model::{BUDGET_TOLERANCE_KM, Scenario, Solution};

use crate::{SolveError, Solver};

/// The GA's parameters; `Default` is what the tables use.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GaConfig {
    pub population: usize,
    pub generations: usize,
    pub tournament: usize,
    pub crossover_rate: f64,
    /// Per-gene mutation probability; `None` means 1 / (number of genes).
    pub mutation_rate: Option<f64>,
    pub swap_rate: f64,
    pub elites: usize,
}

impl Default for GaConfig {
    fn default() -> Self {
        GaConfig {
            population: 60,
            generations: 200,
            tournament: 3,
            crossover_rate: 0.9,
            mutation_rate: None,
            swap_rate: 0.05,
            elites: 2,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct Ga {
    pub config: GaConfig,
}

impl Ga {
    pub fn new(config: GaConfig) -> Self {
        Ga { config }
    }
}

impl Solver for Ga {
    fn name(&self) -> String {
        "ga".into()
    }

    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError> {
        let c = &self.config;
        if c.population == 0 || c.tournament == 0 || c.elites > c.population {
            return Err(SolveError {
                method: self.name(),
                message: format!(
                    "population ({}) and tournament ({}) must be positive and elites ({}) at most the population",
                    c.population, c.tournament, c.elites
                ),
            });
        }
        Ok(run(scenario, c, &mut ChaCha8Rng::seed_from_u64(seed)))
    }
}

const EMPTY: u32 = u32::MAX;

/// What decoding needs, laid out once per solve.
struct Layout<'a> {
    scenario: &'a Scenario,
    /// Slot range of each UAV: `slots[i]..slots[i + 1]`.
    slots: Vec<usize>,
    /// ln(1 - p_ij), row-major.
    log_miss: Vec<f64>,
}

impl<'a> Layout<'a> {
    fn new(scenario: &'a Scenario) -> Self {
        let mut slots = vec![0];
        for u in &scenario.uavs {
            slots.push(slots.last().unwrap() + u.attacks as usize);
        }
        let log_miss = (0..scenario.n_uavs())
            .flat_map(|i| scenario.p_row(i).iter().map(|&p| (1.0 - p).ln()))
            .collect();
        Layout {
            scenario,
            slots,
            log_miss,
        }
    }

    fn genes(&self) -> usize {
        *self.slots.last().unwrap()
    }

    /// Empties every gene whose task overruns its UAV's budget; returns E of what remains.
    fn repair_and_score(&self, genome: &mut [u32], log_survival: &mut [f64]) -> f64 {
        let s = self.scenario;
        let nv = s.n_targets();
        log_survival.fill(0.0);
        for (i, uav) in s.uavs.iter().enumerate() {
            let start = [uav.x, uav.y];
            let room = s.budget_km(i) + BUDGET_TOLERANCE_KM;
            let (mut pos, mut flown) = (start, 0.0);
            for gene in &mut genome[self.slots[i]..self.slots[i + 1]] {
                if *gene == EMPTY {
                    continue;
                }
                let j = *gene as usize;
                let t = &s.targets[j];
                let (d, end) = leg(pos, [t.x, t.y], uav.range_km);
                if flown + d <= room {
                    flown += d;
                    pos = after_leg(s.distance_model, start, end);
                    log_survival[j] += self.log_miss[i * nv + j];
                } else {
                    *gene = EMPTY;
                }
            }
        }
        s.targets
            .iter()
            .zip(log_survival.iter())
            .map(|(t, &l)| t.value * (1.0 - l.exp()))
            .sum()
    }

    fn solution(&self, genome: &[u32]) -> Solution {
        Solution::new(
            (0..self.scenario.n_uavs())
                .map(|i| {
                    genome[self.slots[i]..self.slots[i + 1]]
                        .iter()
                        .filter(|&&g| g != EMPTY)
                        .map(|&g| g as usize)
                        .collect()
                })
                .collect(),
        )
    }
}

fn run(scenario: &Scenario, c: &GaConfig, rng: &mut ChaCha8Rng) -> Solution {
    let layout = Layout::new(scenario);
    let (n, nv) = (layout.genes(), scenario.n_targets() as u32);
    if n == 0 || nv == 0 {
        return Solution::empty(scenario.n_uavs());
    }
    let mutation_rate = c.mutation_rate.unwrap_or(1.0 / n as f64);
    let mut log_survival = vec![0.0; scenario.n_targets()];

    let mut pop: Vec<u32> = (0..c.population * n)
        .map(|_| rng.random_range(0..nv))
        .collect();
    let mut fitness: Vec<f64> = pop
        .chunks_exact_mut(n)
        .map(|g| layout.repair_and_score(g, &mut log_survival))
        .collect();
    let mut next = pop.clone();
    let mut next_fitness = fitness.clone();
    let mut order: Vec<usize> = (0..c.population).collect();

    for _ in 0..c.generations {
        order.sort_by(|&a, &b| fitness[b].total_cmp(&fitness[a]));
        for (k, &e) in order.iter().take(c.elites).enumerate() {
            next[k * n..(k + 1) * n].copy_from_slice(&pop[e * n..(e + 1) * n]);
            next_fitness[k] = fitness[e];
        }
        for k in c.elites..c.population {
            let a = tournament(&fitness, c.tournament, rng);
            let b = tournament(&fitness, c.tournament, rng);
            let child = &mut next[k * n..(k + 1) * n];
            let cross = rng.random_bool(c.crossover_rate);
            for i in 0..scenario.n_uavs() {
                let from = if cross && rng.random_bool(0.5) { b } else { a };
                let block = layout.slots[i]..layout.slots[i + 1];
                child[block.clone()]
                    .copy_from_slice(&pop[from * n + block.start..from * n + block.end]);
            }
            mutate(child, &layout, mutation_rate, c.swap_rate, nv, rng);
            next_fitness[k] = layout.repair_and_score(child, &mut log_survival);
        }
        std::mem::swap(&mut pop, &mut next);
        std::mem::swap(&mut fitness, &mut next_fitness);
    }
    // The elites carry the best individual ever seen into the last population.
    let best = (0..c.population)
        .max_by(|&a, &b| fitness[a].total_cmp(&fitness[b]))
        .expect("a non-empty population");
    layout.solution(&pop[best * n..(best + 1) * n])
}

fn tournament(fitness: &[f64], size: usize, rng: &mut ChaCha8Rng) -> usize {
    let mut best = rng.random_range(0..fitness.len());
    for _ in 1..size {
        let other = rng.random_range(0..fitness.len());
        if fitness[other] > fitness[best] {
            best = other;
        }
    }
    best
}

fn mutate(
    genome: &mut [u32],
    layout: &Layout,
    rate: f64,
    swap_rate: f64,
    n_targets: u32,
    rng: &mut ChaCha8Rng,
) {
    for gene in genome.iter_mut() {
        if rng.random_bool(rate.min(1.0)) {
            *gene = if rng.random_bool(0.1) {
                EMPTY
            } else {
                rng.random_range(0..n_targets)
            };
        }
    }
    for w in layout.slots.windows(2) {
        let len = w[1] - w[0];
        if len >= 2 && rng.random_bool(swap_rate) {
            let (x, y) = (rng.random_range(0..len), rng.random_range(0..len));
            genome.swap(w[0] + x, w[0] + y);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uav_model::generator::{GeneratorConfig, generate};
    use uav_model::{check, effectiveness};

    #[test]
    fn same_seed_same_solution() {
        let s = generate(&GeneratorConfig::paper(20, 6), 3);
        let ga = Ga::default();
        assert_eq!(ga.solve(&s, 5).unwrap(), ga.solve(&s, 5).unwrap());
    }

    #[test]
    fn repair_keeps_chromosomes_feasible_and_scores_them_exactly() {
        let mut cfg = GeneratorConfig::paper(12, 10);
        cfg.time_limit_h = 0.05; // tight budgets: many tasks must be repaired away
        let s = generate(&cfg, 1);
        let layout = Layout::new(&s);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut ls = vec![0.0; s.n_targets()];
        for _ in 0..50 {
            let mut g: Vec<u32> = (0..layout.genes())
                .map(|_| rng.random_range(0..10))
                .collect();
            let score = layout.repair_and_score(&mut g, &mut ls);
            let sol = layout.solution(&g);
            assert!(check(&s, &sol).is_ok());
            assert!((score - effectiveness(&s, &sol)).abs() < 1e-9);
        }
    }

    #[test]
    fn rejects_a_bad_configuration() {
        let s = generate(&GeneratorConfig::paper(3, 3), 1);
        let ga = Ga::new(GaConfig {
            population: 0,
            ..GaConfig::default()
        });
        assert!(ga.solve(&s, 0).is_err());
    }
}
