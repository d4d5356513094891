//! A recorded group of rollouts as plain memory: what a learner needs to compute an update
//! without re-simulating.
//!
//! A record holds R rollouts of one scenario, step by step. It is laid out in `u64` words so
//! that a rollout worker can write it in place into a shared-memory sample and a learner can
//! read its sections as tensors where they lie. Sections, in this order, each starting on an
//! 8-byte boundary, steps first so that the steps actually played are a contiguous prefix:
//!
//! | section | type | shape |
//! |---|---|---|
//! | features | f32 | [steps_cap, R, N_U, N_V, 12] |
//! | mask | u8 (1 = feasible) | [steps_cap, R, N_U * N_V] |
//! | actions | i32 (flat pair index, UAV-major; -1 once the rollout is over) | [steps_cap, R] |
//! | rewards | f32 | [steps_cap, R] |
//! | log_probs | f32 (behaviour policy's log pi(a_t \| s_t); 0 once over) | [steps_cap, R] |
//! | effectiveness | f64 (the rollout's E) | [R] |
//!
//! `steps_cap` bounds the steps of any rollout: every step spends one attack, so the sum of
//! the swarm's attacks is enough ([`RecordShape::of`]).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::batch::EnvBatch;
use super::compact::{self, CompactError, Read, Sections};
use super::env::Pair;
use super::shape::RecordShape;
use crate::Scenario;

/// A record being written: `steps` says how many steps are filled in so far.
pub struct RecordMut<'a> {
    pub shape: RecordShape,
    bytes: &'a mut [u8],
}

/// A finished record: its first `steps` steps are played. It lies whole (in shared
/// memory, or a buffer of its own) or in compact form ([`super::compact`]); either reads
/// the same.
#[derive(Clone, Copy)]
pub struct Record<'a> {
    pub shape: RecordShape,
    pub steps: usize,
    form: Form<'a>,
}

/// Where a record's values lie.
#[derive(Clone, Copy)]
pub(super) enum Form<'a> {
    Whole(&'a [u8]),
    Compact(&'a [u64], Sections),
}

impl<'a> RecordMut<'a> {
    /// A record over `words`, which must hold exactly `shape.words()` words.
    pub fn new(shape: RecordShape, words: &'a mut [u64]) -> Self {
        assert_eq!(words.len(), shape.words(), "record buffer size");
        RecordMut {
            shape,
            bytes: bytemuck::cast_slice_mut(words),
        }
    }

    fn section<T: bytemuck::Pod>(&mut self, start: usize, len: usize) -> &mut [T] {
        let n = len * std::mem::size_of::<T>();
        bytemuck::cast_slice_mut(&mut self.bytes[start..start + n])
    }

    /// The features of step `t`: `[R, N_U, N_V, 12]`.
    pub fn features_mut(&mut self, t: usize) -> &mut [f32] {
        let n = self.shape.rollouts * self.shape.features_per_row();
        &mut self.section::<f32>(0, self.shape.rows() * self.shape.features_per_row())
            [t * n..(t + 1) * n]
    }

    /// The masks of step `t`: `[R, N_U * N_V]`.
    pub fn mask_mut(&mut self, t: usize) -> &mut [u8] {
        let n = self.shape.rollouts * self.shape.pairs();
        let start = self.shape.layout().mask;
        &mut self.section::<u8>(start, self.shape.rows() * self.shape.pairs())[t * n..(t + 1) * n]
    }

    /// Writes the state of step `t` from `batch` (its R environments, in order): the
    /// features and the feasibility masks.
    pub fn write_state(&mut self, t: usize, batch: &EnvBatch) {
        assert_eq!(
            batch.len(),
            self.shape.rollouts,
            "one environment per rollout"
        );
        self.write_state_from(t, batch, 0);
    }

    /// [`RecordMut::write_state`] from the R environments of `batch` that start at `first`
    /// (one task among several played together).
    pub fn write_state_from(&mut self, t: usize, batch: &EnvBatch, first: usize) {
        let r = self.shape.rollouts;
        batch.write_features_of(first..first + r, self.features_mut(t));
        let pairs = self.shape.pairs();
        let envs = &batch.envs()[first..first + r];
        for (m, env) in self.mask_mut(t).chunks_exact_mut(pairs).zip(envs) {
            for (dst, &f) in m.iter_mut().zip(env.mask()) {
                *dst = f as u8;
            }
        }
    }

    /// Step `t`'s actions, rewards and behaviour log-probabilities, one per rollout.
    pub fn step_mut(&mut self, t: usize) -> (&mut [i32], &mut [f32], &mut [f32]) {
        let l = self.shape.layout();
        let (r, rows) = (self.shape.rollouts, self.shape.rows());
        let (_, rest) = self.bytes.split_at_mut(l.actions);
        let (actions, rest) = rest.split_at_mut(l.rewards - l.actions);
        let (rewards, rest) = rest.split_at_mut(l.log_probs - l.rewards);
        let (log_probs, _) = rest.split_at_mut(l.effectiveness - l.log_probs);
        let actions: &mut [i32] = bytemuck::cast_slice_mut(&mut actions[..rows * 4]);
        let rewards: &mut [f32] = bytemuck::cast_slice_mut(&mut rewards[..rows * 4]);
        let log_probs: &mut [f32] = bytemuck::cast_slice_mut(&mut log_probs[..rows * 4]);
        (
            &mut actions[t * r..(t + 1) * r],
            &mut rewards[t * r..(t + 1) * r],
            &mut log_probs[t * r..(t + 1) * r],
        )
    }

    /// Each rollout's E.
    pub fn effectiveness_mut(&mut self) -> &mut [f64] {
        let start = self.shape.layout().effectiveness;
        self.section::<f64>(start, self.shape.rollouts)
    }

    /// Copies a whole prepared record (`shape.words()` words) in.
    pub fn copy_from(&mut self, words: &[u64]) {
        self.bytes.copy_from_slice(bytemuck::cast_slice(words));
    }

    /// The record as finished after `steps` steps.
    pub fn finish(self, steps: usize) -> Record<'a> {
        assert!(
            steps <= self.shape.steps_cap,
            "more steps than the record holds"
        );
        Record::with_form(self.shape, steps, Form::Whole(self.bytes))
    }
}

impl<'a> Record<'a> {
    /// A finished record over `words` (exactly `shape.words()` of them).
    pub fn new(shape: RecordShape, steps: usize, words: &'a [u64]) -> Self {
        assert_eq!(words.len(), shape.words(), "record buffer size");
        assert!(steps <= shape.steps_cap, "more steps than the record holds");
        Record::with_form(shape, steps, Form::Whole(bytemuck::cast_slice(words)))
    }

    pub(super) fn with_form(shape: RecordShape, steps: usize, form: Form<'a>) -> Self {
        Record { shape, steps, form }
    }

    /// The record of `shape` with `steps` played that `words` (from [`Record::compact`])
    /// holds, read where it lies; checked first ([`CompactError`] for words
    /// [`Record::compact`] could not have written).
    pub fn from_compact(
        shape: RecordShape,
        steps: usize,
        words: &'a [u64],
    ) -> Result<Record<'a>, CompactError> {
        let sections = compact::check(shape, steps, words)?;
        Ok(Record::with_form(
            shape,
            steps,
            Form::Compact(words, sections),
        ))
    }

    /// [`Record::from_compact`] of words that it accepted before, without checking them
    /// again: a learner checks a remote episode once, as it arrives, then reads it at each
    /// update. Words it never accepted may read as garbage or panic (a slice out of range),
    /// never worse; debug builds check them anyway.
    pub fn from_checked_compact(shape: RecordShape, steps: usize, words: &'a [u64]) -> Self {
        debug_assert!(compact::check(shape, steps, words).is_ok());
        let sections = compact::sections(shape, steps);
        Record::with_form(shape, steps, Form::Compact(words, sections))
    }

    /// The record in compact form ([`super::compact`]): only its played steps, each step's
    /// features as the words that changed since the step before.
    pub fn compact(&self) -> Vec<u64> {
        match self.form {
            Form::Whole(_) => compact::encode(
                self.shape,
                [
                    bytemuck::cast_slice(self.actions()),
                    bytemuck::cast_slice(self.rewards()),
                    bytemuck::cast_slice(self.log_probs()),
                ],
                self.effectiveness(),
                |visit| self.states(visit),
            ),
            Form::Compact(words, _) => words.to_vec(),
        }
    }

    /// A compact record's reader, or the bytes of a whole one.
    fn form(&self) -> Result<&'a [u8], Read<'a>> {
        match self.form {
            Form::Whole(bytes) => Ok(bytes),
            Form::Compact(words, sections) => {
                Err(Read::new(self.shape, self.steps, words, sections))
            }
        }
    }

    /// The played steps' features, `[steps, R, N_U, N_V, 12]` flat, where the record lies
    /// whole (`None` in compact form: [`Record::states`] reads both).
    pub fn features(&self) -> Option<&'a [f32]> {
        let n = self.steps * self.shape.rollouts * self.shape.features_per_row();
        self.form().ok().map(|b| section(b, 0, n))
    }

    /// The played steps' masks, `[steps, R, N_U * N_V]` flat, where the record lies whole.
    pub fn mask(&self) -> Option<&'a [u8]> {
        let n = self.steps * self.shape.rollouts * self.shape.pairs();
        self.form()
            .ok()
            .map(|b| section(b, self.shape.layout().mask, n))
    }

    /// Visits each played step `t` with its features `[R, N_U, N_V, 12]` and masks
    /// `[R, N_U * N_V]`, in order.
    pub fn states(&self, mut visit: impl FnMut(usize, &[f32], &[u8])) {
        match self.form() {
            Ok(bytes) => {
                let r = self.shape.rollouts;
                let (f, p) = (r * self.shape.features_per_row(), r * self.shape.pairs());
                let features: &[f32] = section(bytes, 0, self.steps * f);
                let masks: &[u8] = section(bytes, self.shape.layout().mask, self.steps * p);
                for t in 0..self.steps {
                    visit(t, &features[t * f..(t + 1) * f], &masks[t * p..(t + 1) * p]);
                }
            }
            Err(compact) => compact.states(visit),
        }
    }

    /// `[steps, R]` flat.
    pub fn actions(&self) -> &'a [i32] {
        let n = self.steps * self.shape.rollouts;
        match self.form() {
            Ok(b) => section(b, self.shape.layout().actions, n),
            Err(compact) => compact.actions(),
        }
    }

    /// `[steps, R]` flat.
    pub fn rewards(&self) -> &'a [f32] {
        let n = self.steps * self.shape.rollouts;
        match self.form() {
            Ok(b) => section(b, self.shape.layout().rewards, n),
            Err(compact) => compact.rewards(),
        }
    }

    /// `[steps, R]` flat.
    pub fn log_probs(&self) -> &'a [f32] {
        let n = self.steps * self.shape.rollouts;
        match self.form() {
            Ok(b) => section(b, self.shape.layout().log_probs, n),
            Err(compact) => compact.log_probs(),
        }
    }

    /// `[R]`.
    pub fn effectiveness(&self) -> &'a [f64] {
        match self.form() {
            Ok(b) => section(b, self.shape.layout().effectiveness, self.shape.rollouts),
            Err(compact) => compact.effectiveness(),
        }
    }
}

/// `len` values of `T` from byte `start` of a whole record.
fn section<T: bytemuck::Pod>(bytes: &[u8], start: usize, len: usize) -> &[T] {
    let n = len * std::mem::size_of::<T>();
    bytemuck::cast_slice(&bytes[start..start + n])
}

/// A record in memory of its own (the single-process trainer's, and tests').
#[derive(Debug, Clone, PartialEq)]
pub struct RecordBuf {
    pub shape: RecordShape,
    pub steps: usize,
    pub words: Vec<u64>,
}

impl RecordBuf {
    pub fn new(shape: RecordShape) -> Self {
        RecordBuf {
            shape,
            steps: 0,
            words: vec![0; shape.words()],
        }
    }

    pub fn writer(&mut self) -> RecordMut<'_> {
        RecordMut::new(self.shape, &mut self.words)
    }

    pub fn record(&self) -> Record<'_> {
        Record::new(self.shape, self.steps, &self.words)
    }

    /// The record of `rollouts` rollouts of a uniformly random feasible policy on
    /// `scenario`, played to their end as the simulator writes them (seeded by `seed`):
    /// each step's reward, and the log-probability of the pick among its feasible pairs.
    /// A real episode for benchmarks and tests of what reads records.
    pub fn played_at_random(scenario: &Scenario, rollouts: usize, seed: u64) -> RecordBuf {
        let v = scenario.targets.len();
        let mut buf = RecordBuf::new(RecordShape::of(scenario, rollouts));
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut batch = EnvBatch::repeat(scenario, rollouts);
        let mut rec = buf.writer();
        let mut t = 0;
        let mut reward = vec![0.0; rollouts];
        while !batch.all_done() {
            rec.write_state(t, &batch);
            // A feasible pair for each rollout still going, and how many it was drawn among;
            // a finished one's is ignored.
            let picks: Vec<Option<(Pair, usize)>> = batch
                .envs()
                .iter()
                .map(|env| env.random_feasible(&mut rng).map(|p| (p, env.n_feasible())))
                .collect();
            let none = Pair { uav: 0, target: 0 };
            let chosen: Vec<Pair> = picks.iter().map(|p| p.map_or(none, |(p, _)| p)).collect();
            batch.step(&chosen, &mut reward).expect("a feasible pair");
            let (a, r, l) = rec.step_mut(t);
            for (j, p) in picks.iter().enumerate() {
                (a[j], r[j], l[j]) = match p {
                    Some((p, n)) => {
                        let k = p.uav * v + p.target;
                        (k as i32, reward[j] as f32, -(*n as f32).ln())
                    }
                    None => (-1, 0.0, 0.0),
                };
            }
            t += 1;
        }
        for (e, env) in rec.effectiveness_mut().iter_mut().zip(batch.envs()) {
            *e = env.effectiveness();
        }
        buf.steps = t;
        buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_do_not_overlap_and_read_back() {
        let shape = RecordShape {
            steps_cap: 5,
            rollouts: 3,
            n_uavs: 4,
            n_targets: 3,
        };
        let mut buf = RecordBuf::new(shape);
        let mut w = buf.writer();
        for t in 0..5 {
            w.features_mut(t).fill(t as f32 + 0.5);
            w.mask_mut(t).fill(t as u8 + 1);
            let (a, r, l) = w.step_mut(t);
            a.fill(t as i32 * 10);
            r.fill(t as f32 * 2.0);
            l.fill(-(t as f32));
        }
        w.effectiveness_mut().copy_from_slice(&[1.0, 2.0, 3.0]);
        buf.steps = 4;
        let rec = buf.record();
        let per_step = 3 * 12 * 12;
        assert_eq!(rec.features().unwrap().len(), 4 * per_step);
        assert!(
            rec.features().unwrap()[..per_step]
                .iter()
                .all(|&x| x == 0.5)
        );
        assert!(
            rec.features().unwrap()[3 * per_step..]
                .iter()
                .all(|&x| x == 3.5)
        );
        assert_eq!(rec.mask().unwrap().len(), 4 * 3 * 12);
        assert_eq!(rec.mask().unwrap()[3 * 36], 4);
        assert_eq!(
            rec.actions(),
            &[0, 0, 0, 10, 10, 10, 20, 20, 20, 30, 30, 30]
        );
        assert_eq!(rec.rewards()[11], 6.0);
        assert_eq!(rec.log_probs()[11], -3.0);
        assert_eq!(rec.effectiveness(), &[1.0, 2.0, 3.0]);
    }

    #[test]
    fn the_step_bound_is_the_swarm_s_attacks() {
        let s = crate::scenario::tests::two_by_two(crate::DistanceModel::Sequential);
        let shape = RecordShape::of(&s, 2);
        let attacks: u32 = s.uavs.iter().map(|u| u.attacks).sum();
        assert_eq!(shape.steps_cap, attacks as usize);
    }
}

#[cfg(test)]
mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Every section of every step reads back what was written there, whatever the shape:
        /// no two sections overlap and the played prefix is contiguous.
        #[test]
        fn every_section_reads_back(
            steps_cap in 1usize..12,
            rollouts in 1usize..5,
            n_uavs in 1usize..9,
            n_targets in 1usize..7,
            played in 0usize..12,
        ) {
            let shape = RecordShape { steps_cap, rollouts, n_uavs, n_targets };
            let steps = played.min(steps_cap);
            let mut buf = RecordBuf::new(shape);
            let mut w = buf.writer();
            for t in 0..steps_cap {
                w.features_mut(t).iter_mut().enumerate().for_each(|(k, x)| *x = (t * 1000 + k) as f32);
                w.mask_mut(t).iter_mut().enumerate().for_each(|(k, m)| *m = ((t + k) % 2) as u8);
                let (a, r, l) = w.step_mut(t);
                for k in 0..rollouts {
                    a[k] = (t * 10 + k) as i32;
                    r[k] = t as f32 + 0.25;
                    l[k] = -(k as f32);
                }
            }
            w.effectiveness_mut().iter_mut().enumerate().for_each(|(k, e)| *e = k as f64 + 0.5);
            buf.steps = steps;
            let rec = buf.record();
            let per_step = rollouts * n_uavs * n_targets * crate::sim::FEATURES;
            prop_assert_eq!(rec.features().unwrap().len(), steps * per_step);
            for (i, &x) in rec.features().unwrap().iter().enumerate() {
                prop_assert_eq!(x, ((i / per_step) * 1000 + i % per_step) as f32);
            }
            let pairs = rollouts * n_uavs * n_targets;
            for (i, &m) in rec.mask().unwrap().iter().enumerate() {
                prop_assert_eq!(m, ((i / pairs + i % pairs) % 2) as u8);
            }
            for (i, &a) in rec.actions().iter().enumerate() {
                prop_assert_eq!(a, ((i / rollouts) * 10 + i % rollouts) as i32);
                prop_assert_eq!(rec.rewards()[i], (i / rollouts) as f32 + 0.25);
                prop_assert_eq!(rec.log_probs()[i], -((i % rollouts) as f32));
            }
            for (k, &e) in rec.effectiveness().iter().enumerate() {
                prop_assert_eq!(e, k as f64 + 0.5);
            }
        }
    }
}
