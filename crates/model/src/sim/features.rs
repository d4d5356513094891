//! The twelve Table 1 features of every UAV-target pair, normalized.
//!
//! Layout: `out[(i * N_V + j) * FEATURES + f]`, `f32`, in this order:
//!
//! | f | feature | normalization |
//! |---|---|---|
//! | 0, 1 | UAV current position x, y | (coordinate - the scenario's lower-left corner) / L |
//! | 2 | UAV speed | / the fastest UAV's speed |
//! | 3 | available attacks a_i^t | / the largest initial attacks |
//! | 4 | effective range | / L |
//! | 5 | available time time_i^t | / T |
//! | 6, 7 | target position x, y | as 0, 1 |
//! | 8 | expected remaining value val_j^t | / the largest initial target value |
//! | 9 | damage probability p_ij | none (already in [0, 1]) |
//! | 10 | time cost tc_ij^t | / T |
//! | 11 | infeasibility flag inf_ij^t | 0 feasible, 1 infeasible |
//!
//! L is the side of the smallest square that holds every UAV start and every target (the
//! scenario's extent). Every scale comes from the scenario itself, so the same policy reads
//! a 30 km paper instance and a weapon-target instance alike, at any N_U x N_V.

use super::env::{Env, Pair};
use crate::Scenario;

/// Number of features per pair.
pub const FEATURES: usize = 12;

/// The scales the features are divided by, computed once per scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureScale {
    pub origin: [f64; 2],
    pub length_km: f64,
    pub speed_kmh: f64,
    pub attacks: f64,
    pub time_h: f64,
    pub value: f64,
}

impl FeatureScale {
    pub fn of(s: &Scenario) -> Self {
        let points = s
            .uavs
            .iter()
            .map(|u| [u.x, u.y])
            .chain(s.targets.iter().map(|t| [t.x, t.y]));
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let positive = |v: f64| if v > 0.0 && v.is_finite() { v } else { 1.0 };
        FeatureScale {
            origin: if lo[0].is_finite() { lo } else { [0.0; 2] },
            length_km: positive(extent),
            speed_kmh: positive(s.uavs.iter().map(|u| u.speed_kmh).fold(0.0, f64::max)),
            attacks: positive(s.uavs.iter().map(|u| u.attacks as f64).fold(0.0, f64::max)),
            time_h: positive(s.time_limit_h),
            value: positive(s.targets.iter().map(|t| t.value).fold(0.0, f64::max)),
        }
    }
}

impl Env<'_> {
    /// Writes the state's features into `out` (length N_U * N_V * [`FEATURES`]).
    pub fn write_features(&self, scale: &FeatureScale, out: &mut [f32]) {
        let s = self.scenario();
        let nv = s.n_targets();
        assert_eq!(out.len(), s.n_uavs() * nv * FEATURES, "feature buffer size");
        let len = |v: f64, k: usize| ((v - scale.origin[k]) / scale.length_km) as f32;
        for (i, uav) in s.uavs.iter().enumerate() {
            let pos = self.position(i);
            let uav_part = [
                len(pos[0], 0),
                len(pos[1], 1),
                (uav.speed_kmh / scale.speed_kmh) as f32,
                (self.attacks_left(i) as f64 / scale.attacks) as f32,
                (uav.range_km / scale.length_km) as f32,
                (self.time_left_h(i) / scale.time_h) as f32,
            ];
            for (j, t) in s.targets.iter().enumerate() {
                let pair = Pair { uav: i, target: j };
                let f = &mut out[(i * nv + j) * FEATURES..(i * nv + j + 1) * FEATURES];
                f[..6].copy_from_slice(&uav_part);
                f[6] = len(t.x, 0);
                f[7] = len(t.y, 1);
                f[8] = (self.value_left()[j] / scale.value) as f32;
                f[9] = s.p(i, j) as f32;
                f[10] = (self.time_cost_h(pair) / scale.time_h) as f32;
                f[11] = if self.is_feasible(pair) { 0.0 } else { 1.0 };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DistanceModel;
    use crate::scenario::tests::two_by_two;
    use crate::sim::Pair;

    #[test]
    fn features_of_the_hand_example() {
        let s = two_by_two(DistanceModel::Sequential);
        let scale = FeatureScale::of(&s);
        assert_eq!(scale.origin, [0.0, 0.0]);
        assert_eq!(scale.length_km, 10.0);
        let mut env = Env::new(&s);
        env.step(Pair { uav: 0, target: 0 }).unwrap();
        let mut out = vec![0.0; 2 * 2 * FEATURES];
        env.write_features(&scale, &mut out);
        let f = |i: usize, j: usize| &out[(i * 2 + j) * FEATURES..(i * 2 + j + 1) * FEATURES];
        // UAV 0 at (9, 0) with 1 of 2 attacks and 0.91 h of 1 h left, pair (0, 0).
        let expect = [0.9, 0.0, 1.0, 0.5, 0.1, 0.91, 1.0, 0.0, 0.25, 0.5, 0.0, 0.0];
        for (a, b) in f(0, 0).iter().zip(expect) {
            assert!((a - b).abs() < 1e-6, "{:?}", f(0, 0));
        }
        // Pair (1, 0): UAV 1 at (0, 10), range 2: leg sqrt(200) - 2 km, 0.1214 h.
        assert!((f(1, 0)[10] as f64 - (200f64.sqrt() - 2.0) / 100.0).abs() < 1e-6);
        assert_eq!(f(1, 0)[11], 0.0);
    }
}
