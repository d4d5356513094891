//! The paper's instance generator (docs/model.md §2, Tables 2 and 3).
//!
//! Every quantity is a field of [`GeneratorConfig`] whose `Default` is the paper's value.
//! Generation is a pure function of the configuration and a seed: the random stream is
//! ChaCha8 seeded with the seed, drawn in a fixed order (UAV start positions, UAV type by
//! UAV type, then damage probabilities row by row; uniform targets, when asked for, first).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{DistanceModel, Scenario, Target, Uav};

/// A UAV type (Table 3, with the unit costs of Sec. 4.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavType {
    pub name: String,
    pub speed_kmh: f64,
    pub attacks: u32,
    pub range_km: f64,
    pub cost: f64,
}

impl UavType {
    /// Types I, II and III of Table 3.
    pub fn paper() -> [UavType; 3] {
        let t = |name: &str, speed_kmh, attacks, range_km, cost| UavType {
            name: name.into(),
            speed_kmh,
            attacks,
            range_km,
            cost,
        };
        [
            t("I", 400.0, 1, 15.0, 1.0),
            t("II", 500.0, 2, 20.0, 2.0),
            t("III", 600.0, 3, 25.0, 3.0),
        ]
    }
}

/// How an experiment places its targets: in the paper's formation of that size (3, 6 or 10
/// targets), or uniformly at random (any number).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    #[default]
    Formation,
    Uniform,
}

impl Layout {
    /// The formation of `n` targets in this layout, if there is one.
    pub fn formation(self, n: usize) -> Option<Formation> {
        match self {
            Layout::Formation => Formation::paper(n),
            Layout::Uniform => (n > 0).then_some(Formation::Uniform { count: n }),
        }
    }

    /// `MxN` (UAVs x targets) with at least one UAV and a target count this layout has.
    pub fn parse_scale(self, s: &str) -> Option<(usize, usize)> {
        let (m, n) = s.split_once('x')?;
        let (m, n) = (m.trim().parse().ok()?, n.trim().parse().ok()?);
        (m > 0 && self.formation(n).is_some()).then_some((m, n))
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Layout::Formation => "formation",
            Layout::Uniform => "uniform",
        }
    }
}

/// Where the targets stand (Table 2), or a uniform random layout of any size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Formation {
    F3,
    F6,
    F10,
    /// `count` targets uniform in the target area, each worth 50 (or 100 with probability 1/5,
    /// the share of high-value targets in F6 and F10).
    Uniform {
        count: usize,
    },
}

impl Formation {
    /// The paper's formation with `n` targets, or a uniform layout for any other `n`.
    pub fn for_targets(n: usize) -> Formation {
        match n {
            3 => Formation::F3,
            6 => Formation::F6,
            10 => Formation::F10,
            count => Formation::Uniform { count },
        }
    }

    /// The paper's formation with exactly `n` targets, if there is one.
    pub fn paper(n: usize) -> Option<Formation> {
        match Formation::for_targets(n) {
            Formation::Uniform { .. } => None,
            f => Some(f),
        }
    }

    pub fn n_targets(self) -> usize {
        match self {
            Formation::F3 => 3,
            Formation::F6 => 6,
            Formation::F10 => 10,
            Formation::Uniform { count } => count,
        }
    }

    /// The fixed positions and values of Table 2, `None` for a uniform layout.
    pub fn table2(self) -> Option<&'static [(f64, f64, f64)]> {
        const F3: [(f64, f64, f64); 3] = [(10., 15., 50.), (20., 20., 50.), (20., 10., 50.)];
        const F6: [(f64, f64, f64); 6] = [
            (0., 15., 50.),
            (10., 25., 50.),
            (10., 5., 50.),
            (20., 15., 100.),
            (30., 25., 50.),
            (30., 5., 50.),
        ];
        const F10: [(f64, f64, f64); 10] = [
            (0., 20., 50.),
            (0., 10., 50.),
            (10., 30., 50.),
            (10., 0., 50.),
            (15., 20., 100.),
            (15., 10., 100.),
            (20., 30., 50.),
            (20., 0., 50.),
            (30., 20., 50.),
            (30., 10., 50.),
        ];
        match self {
            Formation::F3 => Some(&F3),
            Formation::F6 => Some(&F6),
            Formation::F10 => Some(&F10),
            Formation::Uniform { .. } => None,
        }
    }
}

/// How damage probabilities are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PMode {
    /// Independently per UAV-target pair (the paper's text).
    #[default]
    Pair,
    /// One draw per UAV, used for all its targets.
    Uav,
    /// `p_constant` everywhere.
    Constant,
}

impl std::str::FromStr for PMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "pair" => Ok(PMode::Pair),
            "uav" => Ok(PMode::Uav),
            "constant" => Ok(PMode::Constant),
            other => Err(format!(
                "unknown p mode `{other}` (expected `pair`, `uav` or `constant`)"
            )),
        }
    }
}

/// An axis-aligned rectangle, km.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Area {
    pub x: [f64; 2],
    pub y: [f64; 2],
}

/// Every parameter of the generator; `Default` gives the paper's instances.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratorConfig {
    pub n_uavs: usize,
    pub formation: Formation,
    /// Types I, II, III in that order: the mix below refers to them by position.
    pub uav_types: [UavType; 3],
    pub p_mode: PMode,
    /// Bounds of the uniform draw of p (modes `pair` and `uav`).
    pub p_range: [f64; 2],
    /// p of every pair in mode `constant`.
    pub p_constant: f64,
    /// UAV start area: west of the target area.
    pub start_area: Area,
    /// Target area, for uniform layouts.
    pub target_area: Area,
    pub time_limit_h: f64,
    pub distance_model: DistanceModel,
}

impl GeneratorConfig {
    /// The paper's generator for `n_uavs` UAVs and the formation with `n_targets` targets.
    pub fn paper(n_uavs: usize, n_targets: usize) -> Self {
        GeneratorConfig {
            n_uavs,
            formation: Formation::for_targets(n_targets),
            ..GeneratorConfig::default()
        }
    }
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        GeneratorConfig {
            n_uavs: 10,
            formation: Formation::F3,
            uav_types: UavType::paper(),
            p_mode: PMode::Pair,
            p_range: [0.1, 0.3],
            p_constant: 0.2,
            start_area: Area {
                x: [-30.0, 0.0],
                y: [0.0, 30.0],
            },
            target_area: Area {
                x: [0.0, 30.0],
                y: [0.0, 30.0],
            },
            time_limit_h: 0.1,
            distance_model: DistanceModel::Sequential,
        }
    }
}

/// Parses a scale `MxN` (UAVs x targets) with M >= 1 and N one of the paper's formations
/// (3, 6 or 10 targets).
pub fn parse_scale(s: &str) -> Option<(usize, usize)> {
    Layout::Formation.parse_scale(s)
}

/// Numbers of type I, II and III UAVs in a swarm of `m` (docs/model.md §2):
/// n_III = round(m/5), n_I = ceil((m - n_III)/2), n_II = m - n_III - n_I.
pub fn type_mix(m: usize) -> [usize; 3] {
    // m/5 never ends in .5, so rounding has no ties: round(m/5) = floor((m + 2)/5).
    let n3 = (m + 2) / 5;
    let n1 = (m - n3).div_ceil(2);
    [n1, m - n3 - n1, n3]
}

/// A random WTA instance like the public ones of Andersen, Pavlikov and Toffolo (2022):
/// `weapons` weapons of `mu` attacks each, twice as many targets, values uniform in 1..=100,
/// damage probabilities uniform in [0, 1), drawn from `rng` in that order (values, then p
/// weapon by weapon). What the search is tuned on, so that the public files stay a test.
pub fn random_wta(name: &str, weapons: usize, mu: u32, rng: &mut impl Rng) -> Scenario {
    let values = (0..2 * weapons)
        .map(|_| rng.random_range(1..=100i32) as f64)
        .collect();
    let p = (0..weapons)
        .map(|_| (0..2 * weapons).map(|_| rng.random::<f64>()).collect())
        .collect();
    crate::io::wta_scenario(name, values, p, mu).expect("values and probabilities in range")
}

/// Generates the scenario for `seed`. The name is `{M}x{N}-s{seed}`.
pub fn generate(config: &GeneratorConfig, seed: u64) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n_targets = config.formation.n_targets();
    let targets: Vec<Target> = match config.formation.table2() {
        Some(fixed) => fixed
            .iter()
            .map(|&(x, y, value)| Target { x, y, value })
            .collect(),
        None => (0..n_targets)
            .map(|_| Target {
                x: uniform(&mut rng, config.target_area.x),
                y: uniform(&mut rng, config.target_area.y),
                value: if rng.random_bool(0.2) { 100.0 } else { 50.0 },
            })
            .collect(),
    };

    let mut uavs = Vec::with_capacity(config.n_uavs);
    for (ty, count) in config.uav_types.iter().zip(type_mix(config.n_uavs)) {
        for _ in 0..count {
            uavs.push(Uav {
                kind: ty.name.clone(),
                x: uniform(&mut rng, config.start_area.x),
                y: uniform(&mut rng, config.start_area.y),
                speed_kmh: ty.speed_kmh,
                attacks: ty.attacks,
                range_km: ty.range_km,
                cost: ty.cost,
            });
        }
    }

    let p: Vec<Vec<f64>> = (0..config.n_uavs)
        .map(|_| match config.p_mode {
            PMode::Pair => (0..n_targets)
                .map(|_| uniform(&mut rng, config.p_range))
                .collect(),
            PMode::Uav => vec![uniform(&mut rng, config.p_range); n_targets],
            PMode::Constant => vec![config.p_constant; n_targets],
        })
        .collect();

    Scenario::new(
        format!("{}x{}-s{}", config.n_uavs, n_targets, seed),
        config.time_limit_h,
        config.distance_model,
        uavs,
        targets,
        p,
    )
    .expect("the generator's configuration yields valid scenarios")
}

fn uniform(rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_random_wta_instance_is_the_public_format_of_its_draws() {
        let s = random_wta("r", 4, 2, &mut ChaCha8Rng::seed_from_u64(3));
        assert_eq!((s.n_uavs(), s.n_targets()), (4, 8));
        assert!(s.uavs.iter().all(|u| u.attacks == 2));
        // The same draws written as a WTA file read back as the same instance.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut text = "4 8 2\n".to_string();
        for _ in 0..8 {
            text += &format!("{}\n", rng.random_range(1..=100i32));
        }
        for i in 0..4 {
            for j in 0..8 {
                text += &format!("{i} {j} {}\n", rng.random::<f64>());
            }
        }
        let read = crate::io::wta_from_str(std::path::Path::new("r.txt"), "r", &text).unwrap();
        assert_eq!(read, s);
    }

    #[test]
    fn type_mix_of_paper_sizes() {
        assert_eq!(type_mix(10), [4, 4, 2]);
        assert_eq!(type_mix(12), [5, 5, 2]);
        assert_eq!(type_mix(50), [20, 20, 10]);
        assert_eq!(type_mix(1), [1, 0, 0]);
        assert_eq!(type_mix(3), [1, 1, 1]);
        for m in 0..200 {
            let [a, b, c] = type_mix(m);
            assert_eq!(a + b + c, m);
            assert_eq!(c, (m as f64 / 5.0).round() as usize);
        }
    }

    #[test]
    fn scales() {
        assert_eq!(parse_scale("50x10"), Some((50, 10)));
        assert_eq!(parse_scale(" 7 x 3"), Some((7, 3)));
        for bad in ["0x3", "10x4", "10", "x3", "10x"] {
            assert_eq!(parse_scale(bad), None, "{bad}");
        }
    }

    #[test]
    fn deterministic_for_a_seed() {
        let cfg = GeneratorConfig::paper(20, 6);
        assert_eq!(generate(&cfg, 7), generate(&cfg, 7));
        assert_ne!(generate(&cfg, 7), generate(&cfg, 8));
    }

    #[test]
    fn paper_instance_shape() {
        let s = generate(&GeneratorConfig::paper(10, 3), 1);
        assert_eq!(s.name, "10x3-s1");
        assert_eq!(s.n_targets(), 3);
        let kinds: Vec<&str> = s.uavs.iter().map(|u| u.kind.as_str()).collect();
        assert_eq!(
            kinds,
            ["I", "I", "I", "I", "II", "II", "II", "II", "III", "III"]
        );
        for u in &s.uavs {
            assert!((-30.0..=0.0).contains(&u.x) && (0.0..=30.0).contains(&u.y));
        }
        for i in 0..10 {
            for &p in s.p_row(i) {
                assert!((0.1..=0.3).contains(&p));
            }
        }
    }

    #[test]
    fn p_modes() {
        let mut cfg = GeneratorConfig::paper(10, 6);
        cfg.p_mode = PMode::Uav;
        let s = generate(&cfg, 3);
        for i in 0..10 {
            assert!(s.p_row(i).iter().all(|&p| p == s.p(i, 0)));
        }
        cfg.p_mode = PMode::Constant;
        let s = generate(&cfg, 3);
        assert!((0..10).all(|i| s.p_row(i).iter().all(|&p| p == 0.2)));
    }

    #[test]
    fn uniform_layouts_for_other_sizes() {
        let s = generate(&GeneratorConfig::paper(5, 7), 2);
        assert_eq!(s.n_targets(), 7);
        assert!(s.targets.iter().all(|t| (0.0..=30.0).contains(&t.x)));
    }
}
