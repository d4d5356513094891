//! One target's share of the Lagrangian bound: the attack multiset that minimizes the
//! target's surviving value plus the prices of the attacks it takes,
//! min over counts x_u <= cap_u of v prod_u (1 - p_u)^x_u + sum_u price_u x_u,
//! solved exactly by a depth-first search over multisets.
//!
//! The search starts from the greedy set (the unit that lowers the value most, while one
//! does), and four rules keep it small, each exact:
//! - an attack whose price is at least what it removes at the survival it joins
//!   (v S p_u <= price_u) is never needed: dropping it from a set never costs more, so some
//!   optimal set has none; the survival only falls as a set grows, so a unit ruled out at a
//!   node stays ruled out below it;
//! - a unit is in no set better than the greedy one if its price plus the least completion
//!   of the rest (rule three, at v (1 - p_u) and the lowest price per log-kill of all)
//!   reaches the greedy set's value: on random 500x1000 instances with mu = 3 this leaves
//!   about 8 of a target's 500 units;
//! - below a node of survival S and cost C, no completion costs less than
//!   C + min over A >= 0 of v S e^-A + r A, with r the lowest price per unit of log-kill
//!   (price_u / -ln(1 - p_u)) among the units still allowed;
//! - the units are tried cheapest log-kill first, so the third rule's r is the next unit's,
//!   and once it fails for one unit it fails for every later one.

/// One UAV's units at this target.
#[derive(Debug, Clone, Copy)]
pub(super) struct Unit {
    pub uav: usize,
    pub p: f64,
    /// -ln(1 - p), kept finite.
    pub kill: f64,
    pub cap: u32,
    pub price: f64,
}

/// The search's answer: the least value, and the set reaching it as (uav, count).
pub(super) struct Priced {
    pub value: f64,
    pub set: Vec<(usize, u32)>,
}

/// The nodes one target's search may visit for the bound; past them the answer is not known
/// to be the least and the caller must not take it for a bound.
pub(super) const NODE_LIMIT: usize = 1_000_000;

/// The least value of target `v`'s subproblem over `units` (any order), or `None` past
/// `limit` nodes, with the best set found so far.
pub(super) fn cheapest_set(
    v: f64,
    units: &mut Vec<Unit>,
    limit: usize,
) -> (Option<f64>, Vec<(usize, u32)>) {
    units.retain(|u| u.cap > 0 && u.kill > 0.0 && v * u.p > u.price);
    let ratio = |u: &Unit| u.price / u.kill;
    let start = greedy_set(v, units);
    // A unit of a set better than the greedy one costs its price plus at least the least
    // completion of the rest, which faces v (1 - p_u) at no lower price per log-kill than
    // the lowest of all.
    let lowest = units.iter().map(ratio).fold(f64::INFINITY, f64::min);
    units.retain(|u| u.price + completion(v * (1.0 - u.p), lowest) < start.value);
    units.sort_by(|a, b| ratio(a).total_cmp(&ratio(b)).then(a.uav.cmp(&b.uav)));
    let mut search = Search {
        units,
        v,
        best: start,
        set: Vec::new(),
        nodes: 0,
        limit,
    };
    let finished = search.from(1.0, 0.0, 0, 0);
    (finished.then_some(search.best.value), search.best.set)
}

/// The set that adds, one at a time, the unit that lowers the value most, while one does.
fn greedy_set(v: f64, units: &[Unit]) -> Priced {
    let mut taken = vec![0u32; units.len()];
    let (mut surv, mut cost) = (1.0, 0.0);
    loop {
        let at = v * surv;
        let pick = (0..units.len())
            .filter(|&k| taken[k] < units[k].cap)
            .map(|k| (at * units[k].p - units[k].price, k))
            .filter(|&(gain, _)| gain > 0.0)
            .max_by(|a, b| a.0.total_cmp(&b.0));
        let Some((_, k)) = pick else { break };
        taken[k] += 1;
        surv *= 1.0 - units[k].p;
        cost += units[k].price;
    }
    let set = (0..units.len())
        .filter(|&k| taken[k] > 0)
        .map(|k| (units[k].uav, taken[k]))
        .collect();
    Priced {
        value: v * surv + cost,
        set,
    }
}

/// The least value a set's completion can add at surviving value `at`, where every unit
/// costs at least `r` per unit of log-kill: min over A >= 0 of at e^-A + r A (non-decreasing
/// in r).
fn completion(at: f64, r: f64) -> f64 {
    match r > 0.0 && at > r {
        true => r * (1.0 + (at / r).ln()),
        false if r <= 0.0 => 0.0,
        false => at,
    }
}

struct Search<'a> {
    units: &'a [Unit],
    v: f64,
    best: Priced,
    set: Vec<(usize, u32)>,
    nodes: usize,
    limit: usize,
}

impl Search<'_> {
    /// Extends the current set (survival `surv`, prices `cost`) with units from `first` on,
    /// `used` of unit `first` already taken. False once past the node limit.
    fn from(&mut self, surv: f64, cost: f64, first: usize, used: u32) -> bool {
        self.nodes += 1;
        if self.nodes > self.limit {
            return false;
        }
        let here = self.v * surv + cost;
        if here < self.best.value {
            self.best = Priced {
                value: here,
                set: self.set.clone(),
            };
        }
        let at = self.v * surv;
        let allowed = |k: usize, u: &Unit| {
            let left = if k == first { u.cap - used } else { u.cap };
            left > 0 && at * u.p > u.price
        };
        let ratio = |u: &Unit| u.price / u.kill;
        for k in first..self.units.len() {
            let u = self.units[k];
            if !allowed(k, &u) {
                continue;
            }
            // Every set below takes units from k on, whose prices per log-kill are at least
            // unit k's (the units are in that order): where even that cannot beat the best
            // set, no later unit can either.
            if cost + completion(at, ratio(&u)) >= self.best.value {
                break;
            }
            match self.set.last_mut() {
                Some(last) if last.0 == u.uav => last.1 += 1,
                _ => self.set.push((u.uav, 1)),
            }
            let taken = if k == first { used + 1 } else { 1 };
            let done = self.from(surv * (1.0 - u.p), cost + u.price, k, taken);
            let last = self.set.last_mut().expect("pushed above");
            last.1 -= 1;
            if last.1 == 0 {
                self.set.pop();
            }
            if !done {
                return false;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn value(v: f64, units: &[Unit], counts: &[u32]) -> f64 {
        let surv: f64 = units
            .iter()
            .zip(counts)
            .map(|(u, &c)| (1.0 - u.p).powi(c as i32))
            .product();
        v * surv
            + units
                .iter()
                .zip(counts)
                .map(|(u, &c)| u.price * c as f64)
                .sum::<f64>()
    }

    /// The least value over every count vector, by enumeration.
    fn brute(v: f64, units: &[Unit]) -> f64 {
        let mut counts = vec![0u32; units.len()];
        let mut best = f64::INFINITY;
        loop {
            best = best.min(value(v, units, &counts));
            let mut k = 0;
            while k < units.len() && counts[k] == units[k].cap {
                counts[k] = 0;
                k += 1;
            }
            if k == units.len() {
                return best;
            }
            counts[k] += 1;
        }
    }

    proptest! {
        #[test]
        fn the_search_finds_the_least_value(
            v in 1.0f64..100.0,
            raw in prop::collection::vec((0.0f64..0.99, 0u32..4, 0.0f64..30.0), 0..7),
        ) {
            let units: Vec<Unit> = raw
                .iter()
                .enumerate()
                .map(|(uav, &(p, cap, price))| Unit {
                    uav,
                    p,
                    kill: -(1.0 - p).ln().max(-34.5),
                    cap,
                    price,
                })
                .collect();
            let want = brute(v, &units);
            let (got, set) = cheapest_set(v, &mut units.clone(), NODE_LIMIT);
            let got = got.expect("small searches finish");
            prop_assert!((got - want).abs() <= 1e-9 * v, "{got} against {want}");
            // The set it returns has the value it reports.
            let mut counts = vec![0u32; units.len()];
            set.iter().for_each(|&(u, c)| counts[u] = c);
            prop_assert!(counts.iter().zip(&units).all(|(c, u)| *c <= u.cap));
            prop_assert!((value(v, &units, &counts) - got).abs() <= 1e-9 * v);
        }
    }
}
