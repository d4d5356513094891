//! `--shard K/N`: which jobs of an experiment one process of a sharded run takes.
//!
//! The split depends only on the experiment and N, never on what is done, so a resumed
//! shard takes the same jobs. Training job i goes to shard i mod N: with N at least the
//! number of training jobs T, each training job is a shard of its own. The solve stage is
//! split into work items (one job, or the repeats an RL decoder solves as one batch) in
//! instance order, and dealt round the solve shards (shards T.. when N > T, all N
//! otherwise), each instance's first item one shard further on than the instance's
//! before. A grid's instances each have the same methods in the same order, so a plain
//! round would give a method the same shard at every instance whenever the methods are a
//! multiple of the shards: `quick.toml`'s 4 shards had every exact solve in two of them
//! (10 and 2), and each is a process of its own.

use std::collections::HashMap;
use std::fmt;

use crate::experiment::{Experiment, SolveJob};

/// Shard `index` of `count` (`--shard K/N`, 0 <= K < N).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("`{s}`: expected K/N with 0 <= K < N, e.g. 0/4");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = k.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Whether training job `i` (in grid order) is this shard's.
    pub fn has_train(&self, i: usize) -> bool {
        i % self.count == self.index
    }
}

/// The shard of each solve work item among `count` shards, with `train` training jobs:
/// round the solve shards in order, each instance starting one shard past the last one's
/// start.
pub fn item_shards(items: &[Vec<&SolveJob>], train: usize, count: usize) -> Vec<usize> {
    let instances = items.iter().map(|item| item[0].instance.as_str());
    shards_of_items(instances, train, count)
}

/// [`item_shards`] of the items whose first jobs' instances are `instances`, in order.
fn shards_of_items<'a>(
    instances: impl IntoIterator<Item = &'a str>,
    train: usize,
    count: usize,
) -> Vec<usize> {
    let (first, shards) = match count > train {
        true => (train, count - train),
        false => (0, count),
    };
    let mut out = Vec::new();
    let (mut start, mut at) = (0, 0);
    let mut last: Option<&str> = None;
    for instance in instances {
        if last.is_some_and(|l| l != instance) {
            start += 1;
            at = start;
        }
        last = Some(instance);
        out.push(first + at % shards);
        at += 1;
    }
    out
}

/// The shards of `count` that hold at least one of the jobs `wanted` says are wanted
/// (e.g. not done yet), in order.
pub fn shards_with(
    exp: &Experiment,
    batch: usize,
    count: usize,
    wanted_train: impl Fn(&str) -> bool,
    wanted_solve: impl Fn(&str) -> bool,
) -> Vec<usize> {
    let mut shards = vec![false; count];
    for (i, job) in exp.train.iter().enumerate() {
        if wanted_train(&job.id) {
            shards[i % count] = true;
        }
    }
    let items = work_items(&exp.solve, batch);
    for (item, shard) in items
        .iter()
        .zip(item_shards(&items, exp.train.len(), count))
    {
        if item.iter().any(|job| wanted_solve(&job.id)) {
            shards[shard] = true;
        }
    }
    (0..count).filter(|&s| shards[s]).collect()
}

/// The solve stage's work items: what one thread solves at once. One job, or the jobs an
/// RL decoder solves as one batch (one method, one grid point's repeats, at most `batch`
/// of them; 0: all), in the order of their first job, the jobs sorted by instance: the
/// methods of an instance run together, so the threads mostly run different methods side
/// by side (a MILP beside a policy's forward passes). In grid order they ran the same RL
/// decoder side by side, and each RL job took about 1.5 times as long (Table 5,
/// rl-sample-10 at 50x10: 137 s against 88 s).
pub fn work_items(jobs: &[SolveJob], batch: usize) -> Vec<Vec<&SolveJob>> {
    let mut sorted: Vec<&SolveJob> = jobs.iter().collect();
    sorted.sort_by(|a, b| a.instance.cmp(&b.instance));
    let mut items: Vec<Vec<&SolveJob>> = Vec::new();
    let mut open: HashMap<(&str, &str), usize> = HashMap::new();
    for job in sorted {
        if !job.method().needs_policy() {
            items.push(vec![job]);
            continue;
        }
        let key = (job.solver.as_str(), job.group.as_str());
        match open.get(&key) {
            Some(&i) if batch == 0 || items[i].len() < batch => items[i].push(job),
            _ => {
                open.insert(key, items.len());
                items.push(vec![job]);
            }
        }
    }
    items
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_bad_ones_say_what_is_expected() {
        assert_eq!("2/4".parse(), Ok(Shard { index: 2, count: 4 }));
        for bad in ["4/4", "1", "a/2", "1/0", "-1/3"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("expected K/N"), "{bad}: {e}");
        }
    }

    #[test]
    fn training_jobs_get_shards_of_their_own_when_there_are_enough() {
        // 3 training jobs, 5 shards: jobs 0, 1, 2 in shards 0, 1, 2; solves in 3 and 4.
        let s = |index| Shard { index, count: 5 };
        assert!(s(1).has_train(1) && !s(1).has_train(2));
        let solve = shards_of_items(["a"; 6], 3, 5);
        assert_eq!(solve, [3, 4, 3, 4, 3, 4]);
        // Fewer shards than training jobs: everything round over all of them.
        assert_eq!(shards_of_items(["a"; 4], 3, 2), [0, 1, 0, 1]);
        assert!(Shard { index: 0, count: 2 }.has_train(2));
    }

    #[test]
    fn a_method_at_the_same_place_in_every_instance_goes_round_all_shards() {
        // 4 instances of 4 items each (4 methods), 4 shards: a plain round would give each
        // method one shard; each instance starts one further on.
        let instances = ["a", "b", "c", "d"].iter().flat_map(|&i| [i; 4]);
        let shards = shards_of_items(instances, 0, 4);
        assert_eq!(
            shards,
            [0, 1, 2, 3, 1, 2, 3, 0, 2, 3, 0, 1, 3, 0, 1, 2],
            "each instance's items in order, one shard further on per instance"
        );
        for method in 0..4 {
            let mut of_method: Vec<usize> = (0..4).map(|i| shards[4 * i + method]).collect();
            of_method.sort();
            assert_eq!(of_method, [0, 1, 2, 3], "method {method}");
        }
        // Each shard gets as many items as the others.
        for shard in 0..4 {
            assert_eq!(shards.iter().filter(|&&s| s == shard).count(), 4);
        }
    }
}
