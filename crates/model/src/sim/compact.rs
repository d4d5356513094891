//! A record in compact form: only what a learner reads, each step's features as a change
//! from the step before. It is how a record crosses a network (`uav-remote`) and how the
//! learner holds one that did: [`Record::from_compact`](super::Record::from_compact) reads
//! it where it lies, like a whole record, and expands each step's state only as it visits
//! it ([`Record::states`](super::Record::states)).
//!
//! A whole record is sized for the most steps any rollout could take, and from one step to
//! the next only the acting UAV's and the struck target's features change. The R rollouts
//! of a task start from the same state, so step 0 is one rollout's features and what the
//! others' differ by (nothing, unless the record says otherwise). And a pair's features
//! repeat its UAV's own ([`UAV_FEATURES`]) and its target's own ([`TARGET_FEATURES`]), so
//! the compact form keeps each step's features as their residual: those of each pair past
//! its UAV's first pair (for a UAV's features) or past the first UAV's pair of its target
//! (for a target's), XORed with that first pair's. A repeated value then reads as zero,
//! and a UAV's move changes one pair's words of it, not each of its pairs'. The XOR is
//! undone exactly whatever the values. The compact form keeps, as 32-bit words, for the
//! `steps` played steps only:
//!
//! | part | words |
//! |---|---|
//! | the rollouts' E | `2 R` (f64) |
//! | actions, rewards, log-probabilities | `steps * R` each |
//! | the masks, one bit per pair (1 = feasible) | `ceil(R * N_U * N_V / 32)` per step |
//! | step 0's residual of rollout 0 | `N_U * N_V * 12` |
//! | step 0's residual | `k`, then the `k` indices (ascending, past rollout 0's) of the words that differ from rollout 0's repeated for each rollout, then their `k` values |
//! | each later step's residual | `k`, then the `k` indices (ascending) of the words that differ from the step before, then their `k` new values |
//!
//! padded with a zero to whole 64-bit words. The words lie in the machine's order (the
//! wire is little-endian, like every machine this runs on). It is exact: every value a
//! learner reads comes back bit for bit.

use super::features::{FEATURES, TARGET_FEATURES, UAV_FEATURES};
use super::shape::RecordShape;

/// Why a compact record does not hold together.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("compact record: {0}")]
pub struct CompactError(pub String);

/// Where the sections of a compact record start, in 32-bit words.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Sections {
    actions: usize,
    rewards: usize,
    log_probs: usize,
    masks: usize,
    features: usize,
}

/// Sizes per step.
struct PerStep {
    rows: usize,
    /// Pairs of all R rollouts.
    pairs: usize,
    features: usize,
    /// Feature words of one rollout, its UAVs and its targets.
    block: usize,
    n_uavs: usize,
    n_targets: usize,
    mask_words: usize,
}

impl PerStep {
    fn of(shape: RecordShape) -> Self {
        let pairs = shape.rollouts * shape.pairs();
        PerStep {
            rows: shape.rollouts,
            pairs,
            features: pairs * FEATURES,
            block: shape.pairs() * FEATURES,
            n_uavs: shape.n_uavs,
            n_targets: shape.n_targets,
            mask_words: pairs.div_ceil(32),
        }
    }

    /// Turns each rollout's block of `features` into its residual, or a residual back into
    /// the features (the one is the other's inverse): each UAV's own features past its first
    /// pair (i, 0), and each target's own past its first UAV's pair (0, j), XORed with that
    /// first pair's, which are read and never written.
    fn residual(&self, features: &mut [u32]) {
        if self.block == 0 {
            return;
        }
        let row = self.n_targets * FEATURES;
        for block in features.chunks_exact_mut(self.block) {
            for uav in block.chunks_exact_mut(row) {
                let (first, rest) = uav.split_at_mut(FEATURES);
                for pair in rest.chunks_exact_mut(FEATURES) {
                    UAV_FEATURES.for_each(|f| pair[f] ^= first[f]);
                }
            }
            let (first, rest) = block.split_at_mut(row);
            for uav in rest.chunks_exact_mut(row) {
                for (pair, first) in uav
                    .chunks_exact_mut(FEATURES)
                    .zip(first.chunks_exact(FEATURES))
                {
                    TARGET_FEATURES.for_each(|f| pair[f] ^= first[f]);
                }
            }
        }
    }

    fn sections(&self, steps: usize) -> Sections {
        let actions = 2 * self.rows;
        let n = steps * self.rows;
        let masks = actions + 3 * n;
        Sections {
            actions,
            rewards: actions + n,
            log_probs: actions + 2 * n,
            masks,
            features: masks + steps * self.mask_words,
        }
    }
}

fn halves(words: &[u64]) -> &[u32] {
    bytemuck::cast_slice(words)
}

/// The compact form of a record of `shape`: its `[actions, rewards, log-probabilities]`
/// (`[steps, R]` each, as bits), its rollouts' E, and its played steps' states, which
/// `states` visits in order (features `[R, N_U, N_V, 12]`, masks `[R, N_U * N_V]`).
pub(super) fn encode(
    shape: RecordShape,
    rows: [&[u32]; 3],
    effectiveness: &[f64],
    states: impl FnOnce(&mut dyn FnMut(usize, &[f32], &[u8])),
) -> Vec<u64> {
    let per = PerStep::of(shape);
    let mut out: Vec<u32> = effectiveness
        .iter()
        .flat_map(|x| bytemuck::cast::<u64, [u32; 2]>(x.to_bits()))
        .collect();
    for r in rows {
        out.extend_from_slice(r);
    }
    let (mut masks, mut features) = (Vec::new(), Vec::with_capacity(per.features));
    let (mut last, mut step): (Vec<u32>, Vec<u32>) = (Vec::new(), Vec::new());
    states(&mut |t, f, mask| {
        masks.extend(mask.chunks(32).map(|bits| {
            bits.iter()
                .enumerate()
                .fold(0u32, |w, (b, &m)| w | (((m != 0) as u32) << b))
        }));
        step.clear();
        step.extend_from_slice(bytemuck::cast_slice(f));
        per.residual(&mut step);
        if t == 0 {
            // Step 0 is rollout 0's block, then its changes from that block repeated.
            let block = &step[..per.block];
            features.extend_from_slice(block);
            last = block.repeat(per.rows);
        }
        let at = features.len();
        features.push(0);
        // Blocks of 16 compared at once; only a block that differs is scanned.
        for (b, (x, y)) in step.chunks(16).zip(last.chunks(16)).enumerate() {
            if x != y {
                let changed = (0..x.len()).filter(|&i| x[i] != y[i]);
                features.extend(changed.map(|i| (b * 16 + i) as u32));
            }
        }
        let k = features.len() - at - 1;
        features[at] = k as u32;
        for n in at + 1..at + 1 + k {
            let i = features[n] as usize;
            features.push(step[i]);
        }
        std::mem::swap(&mut last, &mut step);
    });
    out.extend(masks);
    out.extend(features);
    if out.len() % 2 == 1 {
        out.push(0);
    }
    out.chunks_exact(2)
        .map(|w| bytemuck::cast([w[0], w[1]]))
        .collect()
}

/// The most 64-bit words a compact record of `shape` with `steps` played can take: every
/// later step with all its feature words changed. A reader can refuse a longer message
/// before it copies it.
pub fn max_words(shape: RecordShape, steps: usize) -> usize {
    let per = PerStep::of(shape);
    let later = steps.saturating_sub(1) * (1 + 2 * per.features);
    let first = if steps == 0 {
        0
    } else {
        per.block + 1 + 2 * (per.features - per.block)
    };
    (per.sections(steps).features + first + later).div_ceil(2)
}

/// Where the sections of a compact record of `shape` with `steps` played start.
pub(super) fn sections(shape: RecordShape, steps: usize) -> Sections {
    PerStep::of(shape).sections(steps)
}

/// Checks that `words` is a compact record of `shape` with `steps` played, as
/// `Record::compact` writes one: every length, every step's changed indices ascending and
/// in range, and every action -1 (the rollout is over) or a pair its step's mask allows.
pub(super) fn check(
    shape: RecordShape,
    steps: usize,
    words: &[u64],
) -> Result<Sections, CompactError> {
    let per = PerStep::of(shape);
    let sections = per.sections(steps);
    let w = halves(words);
    let short = || CompactError(format!("{} words for {steps} steps of {shape:?}", w.len()));
    let mut at = sections.features;
    for t in 0..steps {
        // Step 0 changes only the rollouts past rollout 0, whose block it holds whole.
        let first = if t == 0 { per.block } else { 0 };
        at += first;
        let k = *w.get(at).ok_or_else(short)? as usize;
        if k > per.features - first {
            return Err(CompactError(format!(
                "{k} changed features in a step of {}",
                per.features - first
            )));
        }
        let index = w.get(at + 1..at + 1 + k).ok_or_else(short)?;
        let ascending = index.windows(2).all(|p| p[0] < p[1]);
        let in_range = index.first().is_none_or(|&i| i as usize >= first)
            && index.last().is_none_or(|&i| (i as usize) < per.features);
        if !ascending || !in_range {
            return Err(CompactError(format!(
                "step {t}'s changed indices are out of order or range"
            )));
        }
        at += 1 + 2 * k;
    }
    let end = at + at % 2;
    if w.len() < end {
        return Err(short());
    }
    if w.len() > end || w[at..].iter().any(|&x| x != 0) {
        return Err(CompactError(format!(
            "{} words after the record",
            w.len() - at
        )));
    }
    let actions = &w[sections.actions..sections.rewards];
    let rollout_pairs = per.block / FEATURES;
    for (k, &a) in actions.iter().enumerate() {
        let (t, r) = (k / per.rows, k % per.rows);
        let bit = r * rollout_pairs + a as usize;
        let mask = &w[sections.masks + t * per.mask_words..];
        let allowed = (a as usize) < rollout_pairs && mask[bit / 32] >> (bit % 32) & 1 == 1;
        if a as i32 != -1 && !allowed {
            return Err(CompactError(format!(
                "step {t}, rollout {r}: action {} is not a pair its mask allows",
                a as i32
            )));
        }
    }
    Ok(sections)
}

/// The 8 bits of `byte`, one to a byte (0 or 1), lowest first: the product copies the byte
/// into all 8, the mask keeps bit j in byte j, and adding 0x7f to a byte sets its top bit
/// exactly when its bit was set (no byte carries into the next).
fn spread(byte: u8) -> [u8; 8] {
    let x = (byte as u64).wrapping_mul(0x0101_0101_0101_0101) & 0x8040_2010_0804_0201;
    (((x + 0x7f7f_7f7f_7f7f_7f7f) >> 7) & 0x0101_0101_0101_0101).to_le_bytes()
}

/// A compact record's sections, for a record's readers.
pub(super) struct Read<'a> {
    words: &'a [u32],
    sections: Sections,
    per: PerStep,
    steps: usize,
}

impl<'a> Read<'a> {
    pub(super) fn new(shape: RecordShape, steps: usize, words: &'a [u64], s: Sections) -> Self {
        Read {
            words: halves(words),
            sections: s,
            per: PerStep::of(shape),
            steps,
        }
    }

    pub(super) fn effectiveness(&self) -> &'a [f64] {
        bytemuck::cast_slice(&self.words[..self.sections.actions])
    }

    fn rows(&self, start: usize) -> &'a [u32] {
        &self.words[start..start + self.steps * self.per.rows]
    }

    pub(super) fn actions(&self) -> &'a [i32] {
        bytemuck::cast_slice(self.rows(self.sections.actions))
    }

    pub(super) fn rewards(&self) -> &'a [f32] {
        bytemuck::cast_slice(self.rows(self.sections.rewards))
    }

    pub(super) fn log_probs(&self) -> &'a [f32] {
        bytemuck::cast_slice(self.rows(self.sections.log_probs))
    }

    /// Visits each played step's features and masks, expanded into buffers of one step. The
    /// features follow the residual word by word, in the ascending order it keeps them: a
    /// changed word of a pair's own feature is itself, one of a UAV's or target's own
    /// features past the first pair is XORed with the first pair's word (already this
    /// step's: it comes before), and a change of a first pair's word is XORed into its UAV's
    /// or target's others (each the residual XOR that word, so the change carries over).
    pub(super) fn states(&self, mut visit: impl FnMut(usize, &[f32], &[u8])) {
        let w = self.words;
        let mut features = Vec::with_capacity(self.per.features);
        let mut mask = vec![0u8; self.per.pairs];
        let (nu, nv) = (self.per.n_uavs, self.per.n_targets);
        let row = nv * FEATURES;
        let mut at = self.sections.features;
        for t in 0..self.steps {
            if t == 0 {
                let block = &w[at..at + self.per.block];
                (0..self.per.rows).for_each(|_| features.extend_from_slice(block));
                at += self.per.block;
            }
            let k = w[at] as usize;
            let (index, value) = (&w[at + 1..at + 1 + k], &w[at + 1 + k..at + 1 + 2 * k]);
            if t == 0 {
                for (&i, &v) in index.iter().zip(value) {
                    features[i as usize] = v;
                }
                self.per.residual(&mut features);
            } else {
                // The block and the UAV row of the word at hand, moved on as the ascending
                // indices pass them.
                let (mut base, mut uav_start) = (0, 0);
                for (&i, &v) in index.iter().zip(value) {
                    let i = i as usize;
                    while i >= base + self.per.block {
                        base += self.per.block;
                        uav_start = base;
                    }
                    while i >= uav_start + row {
                        uav_start += row;
                    }
                    let (target, f) = ((i - uav_start) / FEATURES, (i - uav_start) % FEATURES);
                    if UAV_FEATURES.contains(&f) && target > 0 {
                        features[i] = v ^ features[uav_start + f];
                    } else if TARGET_FEATURES.contains(&f) && uav_start > base {
                        features[i] = v ^ features[base + target * FEATURES + f];
                    } else {
                        let change = features[i] ^ v;
                        features[i] = v;
                        if UAV_FEATURES.contains(&f) {
                            for j in (1..nv).map(|k| i + k * FEATURES) {
                                features[j] ^= change;
                            }
                        } else if TARGET_FEATURES.contains(&f) {
                            for j in (1..nu).map(|k| i + k * row) {
                                features[j] ^= change;
                            }
                        }
                    }
                }
            }
            at += 1 + 2 * k;
            let bits = &w[self.sections.masks + t * self.per.mask_words..];
            for (m, &b) in mask.chunks_mut(32).zip(bits) {
                for (dst, byte) in m.chunks_mut(8).zip(b.to_le_bytes()) {
                    dst.copy_from_slice(&spread(byte)[..dst.len()]);
                }
            }
            visit(t, bytemuck::cast_slice(&features), &mask);
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn spread_puts_each_bit_in_its_own_byte() {
        for byte in 0..=255u8 {
            let want: Vec<u8> = (0..8).map(|j| byte >> j & 1).collect();
            assert_eq!(super::spread(byte)[..], want[..], "{byte:#010b}");
        }
    }
}
