//! A solution: one ordered task list per UAV.

/// `plans[i]` lists the targets UAV `i` attacks, in order; a target may repeat.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Solution {
    pub plans: Vec<Vec<usize>>,
}

impl Solution {
    /// The empty solution for a swarm of `n_uavs`.
    pub fn empty(n_uavs: usize) -> Self {
        Solution {
            plans: vec![Vec::new(); n_uavs],
        }
    }

    pub fn new(plans: Vec<Vec<usize>>) -> Self {
        Solution { plans }
    }

    /// Number of tasks in the whole solution.
    pub fn n_tasks(&self) -> usize {
        self.plans.iter().map(Vec::len).sum()
    }
}
