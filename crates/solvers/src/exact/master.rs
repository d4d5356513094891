//! The master LP of the Lagrangian bound's column generation ([`super::lagrange`]): per
//! target, the weights of its attack sets, summing to 1; per UAV, its attack row and, under
//! `from-start`, its budget row; each set's cost the target's surviving value under it.

use highs::{ColProblem, Model, Row, Sense};
use uav_model::geometry::leg;
use uav_model::{BUDGET_TOLERANCE_KM, DistanceModel, Scenario, Solution};

use super::patterns::UavPart;
use super::pricing::{NODE_LIMIT, Unit, cheapest_set};
use super::survival::log_miss;

/// One UAV's rows: its attacks and, under `from-start`, its flight budget.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct UavRows {
    pub attacks: f64,
    /// The budget and the distance to each target (`None` where out of reach).
    pub room: Option<f64>,
    pub dist: Vec<Option<f64>>,
}

/// The rows of each UAV, if every UAV is counts.
pub(super) fn uav_rows(s: &Scenario, parts: &[UavPart]) -> Option<Vec<UavRows>> {
    parts
        .iter()
        .enumerate()
        .map(|(i, part)| match part {
            UavPart::Patterns { .. } => None,
            UavPart::Counts { cols, attacks, .. } => {
                let reached = |j: usize| cols[j].is_some().then(|| distance(s, i, j));
                Some(rows_of(s, i, *attacks, reached))
            }
        })
        .collect()
}

/// The rows of each UAV where every UAV is counts without the MILP's pattern search:
/// under `from-start`, or where no UAV moves (the WTA case); else `None`.
pub(super) fn plain_counts_rows(s: &Scenario) -> Option<Vec<UavRows>> {
    let still = || (0..s.n_uavs()).all(|i| (0..s.n_targets()).all(|j| distance(s, i, j) == 0.0));
    if s.distance_model != DistanceModel::FromStart && !still() {
        return None;
    }
    let room = |i: usize| s.budget_km(i) + BUDGET_TOLERANCE_KM;
    let rows = (0..s.n_uavs()).map(|i| {
        let attacks = s.uavs[i].attacks as usize;
        let reached = |j| Some(distance(s, i, j)).filter(|&d| attacks > 0 && d <= room(i));
        rows_of(s, i, attacks, reached)
    });
    Some(rows.collect())
}

/// UAV `i`'s rows, with the flight to each target it reaches (`reached`, `None` where it
/// does not).
fn rows_of(
    s: &Scenario,
    i: usize,
    attacks: usize,
    reached: impl Fn(usize) -> Option<f64>,
) -> UavRows {
    let knapsack = s.distance_model == DistanceModel::FromStart;
    UavRows {
        attacks: attacks as f64,
        room: knapsack.then(|| s.budget_km(i) + BUDGET_TOLERANCE_KM),
        dist: (0..s.n_targets()).map(reached).collect(),
    }
}

/// The flight from UAV `i`'s start to target `j`.
fn distance(s: &Scenario, i: usize, j: usize) -> f64 {
    let (uav, t) = (&s.uavs[i], &s.targets[j]);
    leg([uav.x, uav.y], [t.x, t.y], uav.range_km).0
}

/// The master's row duals, as prices: per UAV (attack, budget), per target its own.
pub(super) struct Duals {
    pub uav: Vec<(f64, f64)>,
    pub target: Vec<f64>,
}

/// A target and one of its attack sets, as (UAV, count).
pub(super) type TargetSet = (usize, Vec<(usize, u32)>);

/// The master LP: one row per target (its sets' weights sum to 1), one per UAV row.
pub(super) struct Master<'a> {
    s: &'a Scenario,
    rows: &'a [UavRows],
    model: Option<Model>,
    pending: Option<ColProblem>,
    /// Each row and its index among the master's rows (targets', then UAVs').
    target_rows: Vec<(Row, usize)>,
    attack_rows: Vec<(Row, usize)>,
    budget_rows: Vec<Option<(Row, usize)>>,
    /// Each column's target and set, in column order.
    sets: Vec<TargetSet>,
    /// Each column's weight in the last solve's primal (the columns added since: none).
    weights: Vec<f64>,
    /// Each target's units, whatever the prices.
    units: Vec<TargetUnits>,
}

impl<'a> Master<'a> {
    /// The master with, per target, the empty set and `start`'s set.
    pub(super) fn new(s: &'a Scenario, rows: &'a [UavRows], start: &Solution) -> Self {
        let mut pb = ColProblem::default();
        let mut n = 0;
        let mut row = |pb: &mut ColProblem, bounds: std::ops::RangeInclusive<f64>| {
            n += 1;
            (pb.add_row(bounds), n - 1)
        };
        let target_rows = (0..s.n_targets())
            .map(|_| row(&mut pb, 1.0..=1.0))
            .collect();
        let attack_rows = rows
            .iter()
            .map(|r| row(&mut pb, f64::NEG_INFINITY..=r.attacks))
            .collect();
        let budget_rows = rows
            .iter()
            .map(|r| r.room.map(|room| row(&mut pb, f64::NEG_INFINITY..=room)))
            .collect();
        let mut master = Master {
            s,
            rows,
            model: None,
            pending: Some(pb),
            target_rows,
            attack_rows,
            budget_rows,
            sets: Vec::new(),
            weights: Vec::new(),
            units: (0..s.n_targets())
                .map(|j| TargetUnits::of(s, rows, j))
                .collect(),
        };
        let mut sets: Vec<Vec<(usize, u32)>> = vec![Vec::new(); s.n_targets()];
        for (i, plan) in start.plans.iter().enumerate() {
            for &j in plan {
                match sets[j].iter_mut().find(|e| e.0 == i) {
                    Some(e) => e.1 += 1,
                    None => sets[j].push((i, 1)),
                }
            }
        }
        for (j, set) in sets.iter().enumerate() {
            master.add(j, &[]);
            if !set.is_empty() {
                master.add(j, set);
            }
        }
        master
    }

    /// Adds target `j`'s set `set` as a column.
    fn add(&mut self, j: usize, set: &[(usize, u32)]) {
        let factors = set_factors(
            self.rows,
            (j, set),
            self.target_rows[j].0,
            |i| self.attack_rows[i].0,
            |i| self.budget_rows[i].map(|r| r.0),
        );
        let cost = self.cost(j, set);
        match (&mut self.model, &mut self.pending) {
            (Some(model), _) => {
                model.add_col(cost, 0.0.., factors);
            }
            (None, Some(pb)) => pb.add_column(cost, 0.0.., factors),
            (None, None) => unreachable!("the master is a problem or a model"),
        }
        self.sets.push((j, set.to_vec()));
    }

    /// The master's columns.
    pub(super) fn columns(&self) -> usize {
        self.sets.len()
    }

    /// Each column's target, set and weight in the last solve (0 for a column added since),
    /// in column order.
    pub(super) fn into_weighted_sets(self) -> Vec<(TargetSet, f64)> {
        let weights = self.weights.into_iter().chain(std::iter::repeat(0.0));
        self.sets.into_iter().zip(weights).collect()
    }

    /// Solves the master: its value and its row duals as prices.
    pub(super) fn solve(&mut self) -> (f64, Duals) {
        let model = match self.model.take() {
            Some(model) => model,
            None => {
                let mut model = self
                    .pending
                    .take()
                    .expect("the master is a problem or a model")
                    .optimise(Sense::Minimise);
                model.make_quiet();
                model
            }
        };
        let solved = model.solve();
        let value = solved.objective_value();
        let solution = solved.get_solution();
        let dual = solution.dual_rows().to_vec();
        self.weights = solution.columns().to_vec();
        self.model = Some(Model::from(solved));
        // A <= row's dual is <= 0 in a minimization; its price is the opposite.
        let price = |(_, k): (Row, usize)| (-dual[k]).max(0.0);
        let uav = (0..self.rows.len())
            .map(|i| {
                let beta = self.budget_rows[i].map_or(0.0, price);
                (price(self.attack_rows[i]), beta)
            })
            .collect();
        let target = self.target_rows.iter().map(|&(_, k)| dual[k]).collect();
        (value, Duals { uav, target })
    }

    /// The bound at `prices` (`None` if a target's search did not finish), adding each
    /// target's cheapest set where its reduced cost at `duals` is negative (all, without).
    pub(super) fn price_and_add(
        &mut self,
        prices: &[(f64, f64)],
        duals: Option<&Duals>,
    ) -> Option<(f64, Vec<f64>)> {
        let s = self.s;
        let mut value = -prices
            .iter()
            .zip(self.rows)
            .map(|(p, r)| p.0 * r.attacks + p.1 * r.room.unwrap_or(0.0))
            .sum::<f64>();
        let mut exact = true;
        let mut least_of = Vec::with_capacity(s.n_targets());
        for j in 0..s.n_targets() {
            let mut units = self.units[j].at(prices);
            let (least, set) = cheapest_set(s.targets[j].value, &mut units, NODE_LIMIT);
            match least {
                Some(v) => {
                    value += v;
                    least_of.push(v);
                }
                None => exact = false,
            }
            let enters = match duals {
                None => !set.is_empty(),
                Some(d) => self.reduced_cost(j, &set, d) < -1e-6,
            };
            if enters {
                self.add(j, &set);
            }
        }
        exact.then_some((value, least_of))
    }

    /// [`Self::price_and_add`] at the master's `duals`, with the number of sets added.
    pub(super) fn price_and_add_counted(
        &mut self,
        prices: &[(f64, f64)],
        duals: &Duals,
    ) -> (Option<(f64, Vec<f64>)>, usize) {
        let before = self.columns();
        let value = self.price_and_add(prices, Some(duals));
        (value, self.columns() - before)
    }

    fn cost(&self, j: usize, set: &[(usize, u32)]) -> f64 {
        set_cost(self.s, j, set)
    }

    /// Target `j`'s set's cost less what the master's duals pay for it.
    fn reduced_cost(&self, j: usize, set: &[(usize, u32)], d: &Duals) -> f64 {
        let paid: f64 = set
            .iter()
            .map(|&(i, n)| n as f64 * price_at(d.uav[i], self.rows[i].dist[j].unwrap_or(0.0)))
            .sum();
        self.cost(j, set) + paid - d.target[j]
    }
}

/// Target `j`'s set's cost: the value the target keeps under it.
/// The coefficients of target `j`'s set `set` as a column: 1 in the target's row `target`,
/// n in each of its UAVs' attack rows and n times the flight in their budget rows, if any.
pub(super) fn set_factors(
    rows: &[UavRows],
    (j, set): (usize, &[(usize, u32)]),
    target: Row,
    attack: impl Fn(usize) -> Row,
    budget: impl Fn(usize) -> Option<Row>,
) -> Vec<(Row, f64)> {
    let mut factors = vec![(target, 1.0)];
    for &(i, n) in set {
        factors.push((attack(i), n as f64));
        if let (Some(row), Some(d)) = (budget(i), rows[i].dist[j]) {
            factors.push((row, d * n as f64));
        }
    }
    factors
}

pub(super) fn set_cost(s: &Scenario, j: usize, set: &[(usize, u32)]) -> f64 {
    let surv: f64 = set
        .iter()
        .map(|&(i, n)| (1.0 - s.p(i, j)).powi(n as i32))
        .product();
    s.targets[j].value * surv
}

/// Target `j`'s units at `prices`.
pub(super) fn units(s: &Scenario, rows: &[UavRows], j: usize, prices: &[(f64, f64)]) -> Vec<Unit> {
    TargetUnits::of(s, rows, j).at(prices)
}

/// What a target's units are whatever the prices: each reaching UAV's p, log-kill and
/// attack cap, and its flight to the target. Built once per bound, it saves every pricing
/// round a logarithm per (UAV, target) pair.
pub(super) struct TargetUnits {
    units: Vec<Unit>,
    km: Vec<f64>,
}

impl TargetUnits {
    /// Target `j`'s, with prices 0.
    pub(super) fn of(s: &Scenario, rows: &[UavRows], j: usize) -> TargetUnits {
        let (mut units, mut km) = (Vec::new(), Vec::new());
        for (i, r) in rows.iter().enumerate() {
            let Some(d) = r.dist[j] else { continue };
            let p = s.p(i, j);
            // Under a budget, no more attacks than the budget flies.
            let fits = match r.room {
                Some(room) if d > 0.0 => (room / d).floor().min(r.attacks),
                _ => r.attacks,
            };
            units.push(Unit {
                uav: i,
                p,
                kill: -log_miss(p),
                cap: fits as u32,
                price: 0.0,
            });
            km.push(d);
        }
        TargetUnits { units, km }
    }

    /// The units at `prices`.
    pub(super) fn at(&self, prices: &[(f64, f64)]) -> Vec<Unit> {
        self.units
            .iter()
            .zip(&self.km)
            .map(|(u, &d)| Unit {
                price: price_at(prices[u.uav], d),
                ..*u
            })
            .collect()
    }
}

/// The price of one attack `d` km away at a UAV's (attack, budget km) prices.
pub(super) fn price_at((attack, km): (f64, f64), d: f64) -> f64 {
    attack + km * d
}
