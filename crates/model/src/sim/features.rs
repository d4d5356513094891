//! The twelve Table 1 features of every UAV-target pair, normalized.
//!
//! Layout: `out[(i * N_V + j) * FEATURES + f]`, `f32`, in this order:
//!
//! | f | feature | normalization |
//! |---|---|---|
//! | 0, 1 | UAV current position x, y | (coordinate - the scenario's lower-left corner) / L, in the scale's [`View`] |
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

/// The features of a pair that are its UAV's alone (0-5, the same in each of the UAV's
/// pairs) and its target's alone (6-8, the same in each of the target's pairs).
pub const UAV_FEATURES: std::ops::Range<usize> = 0..6;
pub const TARGET_FEATURES: std::ops::Range<usize> = 6..9;

/// The scales the features are divided by, computed once per scenario, and the view of the
/// plane the positions are written in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureScale {
    pub origin: [f64; 2],
    /// The extent of the positions along x and y, / L (the larger is 1).
    pub extent: [f64; 2],
    pub length_km: f64,
    pub speed_kmh: f64,
    pub attacks: f64,
    pub time_h: f64,
    pub value: f64,
    pub view: View,
}

/// One of the eight symmetries of the square (reflections and quarter turns) the positions
/// are written in. Every distance, and so every flight, time and feasibility, is the same in
/// all eight: each is the same instance seen in another orientation, and a policy decoded in
/// several views gives several solutions of the one instance (POMO's instance augmentation).
/// View 0 is the plane as it is, and the only one training uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct View(u8);

impl View {
    /// The eight views, the identity first.
    pub const COUNT: usize = 8;

    /// View `k` of [`View::COUNT`]: bit 0 mirrors x, bit 1 mirrors y, bit 2 then swaps x
    /// and y.
    pub fn nth(k: usize) -> View {
        View((k % Self::COUNT) as u8)
    }

    /// Normalized position (u, v), each in [0, extent], in this view.
    fn apply(self, [mut u, mut v]: [f64; 2], extent: [f64; 2]) -> [f64; 2] {
        if self.0 & 1 != 0 {
            u = extent[0] - u;
        }
        if self.0 & 2 != 0 {
            v = extent[1] - v;
        }
        if self.0 & 4 != 0 { [v, u] } else { [u, v] }
    }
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
        let length_km = positive(extent);
        let side = |k: usize| match hi[k] - lo[k] {
            d if d.is_finite() => d / length_km,
            _ => 0.0,
        };
        FeatureScale {
            origin: if lo[0].is_finite() { lo } else { [0.0; 2] },
            extent: [side(0), side(1)],
            length_km,
            speed_kmh: positive(s.uavs.iter().map(|u| u.speed_kmh).fold(0.0, f64::max)),
            attacks: positive(s.uavs.iter().map(|u| u.attacks as f64).fold(0.0, f64::max)),
            time_h: positive(s.time_limit_h),
            value: positive(s.targets.iter().map(|t| t.value).fold(0.0, f64::max)),
            view: View::default(),
        }
    }

    /// The same scales, positions written in `view`.
    pub fn in_view(self, view: View) -> Self {
        FeatureScale { view, ..self }
    }

    /// A position, normalized ((coordinate - origin) / L) and written in the view.
    fn position(&self, [x, y]: [f64; 2]) -> [f32; 2] {
        let uv = [
            (x - self.origin[0]) / self.length_km,
            (y - self.origin[1]) / self.length_km,
        ];
        self.view.apply(uv, self.extent).map(|c| c as f32)
    }
}

impl Env<'_> {
    /// Writes the state's features into `out` (length N_U * N_V * [`FEATURES`]).
    pub fn write_features(&self, scale: &FeatureScale, out: &mut [f32]) {
        let s = self.scenario();
        let nv = s.n_targets();
        assert_eq!(out.len(), s.n_uavs() * nv * FEATURES, "feature buffer size");
        for (i, uav) in s.uavs.iter().enumerate() {
            let pos = scale.position(self.position(i));
            let uav_part = [
                pos[0],
                pos[1],
                (uav.speed_kmh / scale.speed_kmh) as f32,
                (self.attacks_left(i) as f64 / scale.attacks) as f32,
                (uav.range_km / scale.length_km) as f32,
                (self.time_left_h(i) / scale.time_h) as f32,
            ];
            for (j, t) in s.targets.iter().enumerate() {
                let pair = Pair { uav: i, target: j };
                let f = &mut out[(i * nv + j) * FEATURES..(i * nv + j + 1) * FEATURES];
                f[..6].copy_from_slice(&uav_part);
                [f[6], f[7]] = scale.position([t.x, t.y]);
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

    /// View k writes the features of the instance mirrored (bit 0: x, bit 1: y) and then,
    /// with bit 2, with x and y swapped: the same instance in another orientation.
    #[test]
    fn a_view_writes_the_features_of_the_turned_instance() {
        use crate::generator::{GeneratorConfig, generate};
        let s = generate(&GeneratorConfig::paper(10, 6), 4);
        let play = |s: &Scenario, view: View| {
            let mut env = Env::new(s);
            env.step(Pair { uav: 3, target: 2 }).unwrap();
            let mut out = vec![0.0; s.n_uavs() * s.n_targets() * FEATURES];
            env.write_features(&FeatureScale::of(s).in_view(view), &mut out);
            out
        };
        for k in 0..View::COUNT {
            let turn = |x: f64, y: f64| {
                let (x, y) = (
                    if k & 1 != 0 { -x } else { x },
                    if k & 2 != 0 { -y } else { y },
                );
                if k & 4 != 0 { (y, x) } else { (x, y) }
            };
            let mut turned = s.clone();
            for u in &mut turned.uavs {
                (u.x, u.y) = turn(u.x, u.y);
            }
            for t in &mut turned.targets {
                (t.x, t.y) = turn(t.x, t.y);
            }
            let (seen, expected) = (play(&s, View::nth(k)), play(&turned, View::default()));
            for (a, b) in seen.iter().zip(&expected) {
                assert!((a - b).abs() < 1e-6, "view {k}: {a} against {b}");
            }
            assert_eq!(k == 0, seen == play(&s, View::default()), "view {k}");
        }
    }
}
