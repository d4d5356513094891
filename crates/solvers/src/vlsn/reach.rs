//! Where each attack slot of a UAV on a flight budget may go, kept across improvement graphs.
//!
//! A graph asks, per node, which targets its UAV can fly with that slot moved there, and
//! whether it can fly without it: a flight check per target, most of a graph's cost where
//! budgets bind. The answers depend on the UAV's plan alone, and the states a search visits
//! differ from its best solution in a few UAVs' plans, so they are kept per UAV and plan (its
//! last [`PLANS`] plans) instead of computed afresh for every graph.

use std::rc::Rc;

/// Plans kept per UAV: the best solution's, and those of the last states near it.
const PLANS: usize = 4;

/// Per slot of one plan: the targets the slot may move to, and whether it may be dropped.
struct Entry {
    plan: Vec<usize>,
    moves: Vec<Option<Rc<[bool]>>>,
    drops: Vec<Option<bool>>,
}

/// The kept answers, per UAV, newest plan last.
pub(crate) struct Reach {
    per_uav: Vec<Vec<Entry>>,
}

impl Reach {
    pub fn new(n_uavs: usize) -> Self {
        Reach {
            per_uav: (0..n_uavs).map(|_| Vec::new()).collect(),
        }
    }

    fn entry(&self, uav: usize, plan: &[usize]) -> Option<&Entry> {
        self.per_uav[uav].iter().find(|e| e.plan == plan)
    }

    /// Per target, whether slot k of UAV `uav` flying `plan` may move there, if kept.
    pub fn moves(&self, uav: usize, plan: &[usize], k: usize) -> Option<Rc<[bool]>> {
        self.entry(uav, plan)?.moves.get(slot(plan, k))?.clone()
    }

    /// Whether slot k of UAV `uav` flying `plan` may be dropped, if kept.
    pub fn drops(&self, uav: usize, plan: &[usize], k: usize) -> Option<bool> {
        *self.entry(uav, plan)?.drops.get(slot(plan, k))?
    }

    /// Keeps the answers for slot k of UAV `uav` flying `plan` (of `slots` attack slots).
    pub fn keep(&mut self, (uav, plan, slots): (usize, &[usize], usize), k: usize, found: Found) {
        let entries = &mut self.per_uav[uav];
        let at = match entries.iter().position(|e| e.plan == plan) {
            Some(at) => at,
            None => {
                if entries.len() == PLANS {
                    entries.remove(0);
                }
                entries.push(Entry {
                    plan: plan.to_vec(),
                    moves: vec![None; slots],
                    drops: vec![None; slots],
                });
                entries.len() - 1
            }
        };
        let (entry, k) = (&mut entries[at], slot(plan, k));
        match found {
            Found::Moves(row) => entry.moves[k] = Some(row),
            Found::Drops(drops) => entry.drops[k] = Some(drops),
        }
    }
}

/// Where slot k's answers are kept: every slot past the plan's end is a new task, the same.
fn slot(plan: &[usize], k: usize) -> usize {
    k.min(plan.len())
}

/// One answer a graph computed.
pub(crate) enum Found {
    Moves(Rc<[bool]>),
    Drops(bool),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_are_kept_per_plan_and_the_oldest_plan_goes_first() {
        let mut reach = Reach::new(2);
        let row: Rc<[bool]> = Rc::from(vec![true, false, true]);
        reach.keep((0, &[1, 2], 3), 1, Found::Moves(row.clone()));
        reach.keep((0, &[1, 2], 3), 2, Found::Drops(true));
        assert_eq!(reach.moves(0, &[1, 2], 1).as_deref(), Some(&row[..]));
        assert_eq!(reach.moves(0, &[1, 2], 0), None);
        // Spare slots share their answers.
        assert_eq!(reach.drops(0, &[1, 2], 5), Some(true));
        assert_eq!(reach.drops(0, &[1, 2], 2), Some(true));
        // Another order is another plan, another UAV another entry.
        assert_eq!(reach.moves(0, &[2, 1], 1), None);
        assert_eq!(reach.moves(1, &[1, 2], 1), None);
        for t in 0..PLANS {
            reach.keep((0, &[t + 10], 3), 0, Found::Drops(false));
        }
        assert_eq!(reach.moves(0, &[1, 2], 1), None);
        assert_eq!(reach.drops(0, &[10 + PLANS - 1], 0), Some(false));
    }
}
