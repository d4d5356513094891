//! A scenario: the swarm, the targets, the damage probabilities and the rules of flight.

use serde::{Deserialize, Serialize};

/// One UAV (docs/model.md §1). `kind` is a free label; only the numeric fields matter.
#[derive(Debug, Clone, PartialEq)]
pub struct Uav {
    pub kind: String,
    /// Start position, km.
    pub x: f64,
    pub y: f64,
    pub speed_kmh: f64,
    pub attacks: u32,
    pub range_km: f64,
    pub cost: f64,
}

impl Uav {
    /// How far this UAV may fly within the time limit, km.
    pub fn budget_km(&self, time_limit_h: f64) -> f64 {
        self.speed_kmh * time_limit_h
    }
}

/// One stationary target.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    pub x: f64,
    pub y: f64,
    pub value: f64,
}

/// How flight distance is counted (docs/model.md §1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistanceModel {
    /// The UAV flies toward each target in turn until it is within range (the MDP's model).
    #[default]
    Sequential,
    /// Every task is charged its distance from the start position; the UAV never moves (Eq. 9).
    FromStart,
}

impl DistanceModel {
    pub fn as_str(self) -> &'static str {
        match self {
            DistanceModel::Sequential => "sequential",
            DistanceModel::FromStart => "from-start",
        }
    }
}

impl std::str::FromStr for DistanceModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sequential" => Ok(DistanceModel::Sequential),
            "from-start" => Ok(DistanceModel::FromStart),
            other => Err(format!(
                "unknown distance model `{other}` (expected `sequential` or `from-start`)"
            )),
        }
    }
}

/// A validated scenario. Build it with [`Scenario::new`], which checks every field.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub time_limit_h: f64,
    pub distance_model: DistanceModel,
    pub uavs: Vec<Uav>,
    pub targets: Vec<Target>,
    /// Damage probabilities, row-major: `p[i * n_targets + j]`.
    p: Vec<f64>,
}

/// A field of a scenario that breaks the rules of docs/model.md §8, named by its JSON path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct InvalidScenario {
    pub field: String,
    pub reason: String,
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> InvalidScenario {
    InvalidScenario {
        field: field.into(),
        reason: reason.into(),
    }
}

impl Scenario {
    /// Validates and builds a scenario. `p` has one row per UAV and one entry per target.
    pub fn new(
        name: impl Into<String>,
        time_limit_h: f64,
        distance_model: DistanceModel,
        uavs: Vec<Uav>,
        targets: Vec<Target>,
        p: Vec<Vec<f64>>,
    ) -> Result<Self, InvalidScenario> {
        non_negative("time_limit_h", time_limit_h)?;
        for (i, u) in uavs.iter().enumerate() {
            finite(&format!("uavs[{i}].x"), u.x)?;
            finite(&format!("uavs[{i}].y"), u.y)?;
            finite(&format!("uavs[{i}].speed_kmh"), u.speed_kmh)?;
            if u.speed_kmh <= 0.0 {
                return Err(invalid(
                    format!("uavs[{i}].speed_kmh"),
                    format!("must be positive, got {}", u.speed_kmh),
                ));
            }
            non_negative(&format!("uavs[{i}].range_km"), u.range_km)?;
            non_negative(&format!("uavs[{i}].cost"), u.cost)?;
        }
        for (j, t) in targets.iter().enumerate() {
            finite(&format!("targets[{j}].x"), t.x)?;
            finite(&format!("targets[{j}].y"), t.y)?;
            non_negative(&format!("targets[{j}].value"), t.value)?;
        }
        if p.len() != uavs.len() {
            return Err(invalid(
                "p",
                format!(
                    "has {} rows, expected {} (one per UAV)",
                    p.len(),
                    uavs.len()
                ),
            ));
        }
        let mut flat = Vec::with_capacity(uavs.len() * targets.len());
        for (i, row) in p.iter().enumerate() {
            if row.len() != targets.len() {
                return Err(invalid(
                    format!("p[{i}]"),
                    format!(
                        "has {} entries, expected {} (one per target)",
                        row.len(),
                        targets.len()
                    ),
                ));
            }
            for (j, &pij) in row.iter().enumerate() {
                if !(0.0..=1.0).contains(&pij) {
                    return Err(invalid(
                        format!("p[{i}][{j}]"),
                        format!("must lie in [0, 1], got {pij}"),
                    ));
                }
                flat.push(pij);
            }
        }
        Ok(Scenario {
            name: name.into(),
            time_limit_h,
            distance_model,
            uavs,
            targets,
            p: flat,
        })
    }

    pub fn n_uavs(&self) -> usize {
        self.uavs.len()
    }

    pub fn n_targets(&self) -> usize {
        self.targets.len()
    }

    /// Damage probability of one attack of UAV `i` on target `j`.
    #[inline]
    pub fn p(&self, i: usize, j: usize) -> f64 {
        self.p[i * self.targets.len() + j]
    }

    /// The damage probabilities of UAV `i`, one per target.
    #[inline]
    pub fn p_row(&self, i: usize) -> &[f64] {
        let n = self.targets.len();
        &self.p[i * n..(i + 1) * n]
    }

    /// The matrix as rows, for writing files.
    pub fn p_rows(&self) -> Vec<Vec<f64>> {
        (0..self.n_uavs()).map(|i| self.p_row(i).to_vec()).collect()
    }

    /// Flight budget of UAV `i`, km.
    #[inline]
    pub fn budget_km(&self, i: usize) -> f64 {
        self.uavs[i].budget_km(self.time_limit_h)
    }

    /// Total number of attacks the swarm carries: an upper bound on episode length.
    pub fn total_attacks(&self) -> usize {
        self.uavs.iter().map(|u| u.attacks as usize).sum()
    }
}

fn finite(field: &str, v: f64) -> Result<(), InvalidScenario> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, format!("must be a finite number, got {v}")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), InvalidScenario> {
    finite(field, v)?;
    if v < 0.0 {
        return Err(invalid(field, format!("must not be negative, got {v}")));
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The hand-computed 2-UAV, 2-target scenario used across the unit tests.
    ///
    /// UAV 0 at (0, 0), speed 100, 2 attacks, range 1; UAV 1 at (0, 10), speed 100,
    /// 1 attack, range 2; T = 1 h. Targets A = (10, 0) worth 10, B = (10, 10) worth 20.
    pub fn two_by_two(model: DistanceModel) -> Scenario {
        let uav = |x, y, attacks, range_km| Uav {
            kind: "test".into(),
            x,
            y,
            speed_kmh: 100.0,
            attacks,
            range_km,
            cost: 1.0,
        };
        Scenario::new(
            "2x2",
            1.0,
            model,
            vec![uav(0.0, 0.0, 2, 1.0), uav(0.0, 10.0, 1, 2.0)],
            vec![
                Target {
                    x: 10.0,
                    y: 0.0,
                    value: 10.0,
                },
                Target {
                    x: 10.0,
                    y: 10.0,
                    value: 20.0,
                },
            ],
            vec![vec![0.5, 0.2], vec![0.4, 0.5]],
        )
        .unwrap()
    }

    #[test]
    fn rejects_ragged_and_out_of_range_p() {
        let s = two_by_two(DistanceModel::Sequential);
        let mut rows = s.p_rows();
        rows[1].pop();
        let e = Scenario::new(
            "x",
            1.0,
            s.distance_model,
            s.uavs.clone(),
            s.targets.clone(),
            rows,
        )
        .unwrap_err();
        assert_eq!(e.field, "p[1]");
        let mut rows = s.p_rows();
        rows[0][1] = 1.5;
        let e = Scenario::new(
            "x",
            1.0,
            s.distance_model,
            s.uavs.clone(),
            s.targets.clone(),
            rows,
        )
        .unwrap_err();
        assert_eq!(e.field, "p[0][1]");
    }

    #[test]
    fn rejects_negative_fields() {
        let s = two_by_two(DistanceModel::Sequential);
        let mut uavs = s.uavs.clone();
        uavs[1].range_km = -1.0;
        let e = Scenario::new(
            "x",
            1.0,
            s.distance_model,
            uavs,
            s.targets.clone(),
            s.p_rows(),
        )
        .unwrap_err();
        assert_eq!(e.field, "uavs[1].range_km");
        let e = Scenario::new(
            "x",
            f64::NAN,
            s.distance_model,
            s.uavs.clone(),
            s.targets.clone(),
            s.p_rows(),
        )
        .unwrap_err();
        assert_eq!(e.field, "time_limit_h");
    }
}
