//! Solution files: `uav-task-assignment/solution/v1`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::file::{FileError, expect_format, parse, read_text, write_text};
use crate::{Scenario, Solution};

pub const SOLUTION_FORMAT: &str = "uav-task-assignment/solution/v1";

/// A solution file: the plans, who made them, their value and the solver's wall time, plus
/// whatever extra fields the solver adds (bounds, status), kept as they are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolutionFile {
    pub format: String,
    pub instance: String,
    pub method: String,
    pub plans: Vec<Vec<usize>>,
    pub effectiveness: f64,
    pub seconds: f64,
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl SolutionFile {
    pub fn new(
        instance: &str,
        method: &str,
        solution: &Solution,
        effectiveness: f64,
        seconds: f64,
    ) -> Self {
        SolutionFile {
            format: SOLUTION_FORMAT.into(),
            instance: instance.into(),
            method: method.into(),
            plans: solution.plans.clone(),
            effectiveness,
            seconds,
            extra: serde_json::Map::new(),
        }
    }

    pub fn solution(&self) -> Solution {
        Solution::new(self.plans.clone())
    }
}

/// Reads a solution file and checks its plans against the instance they are for: one plan
/// per UAV, every index a target of the instance.
pub fn read_solution(
    path: impl AsRef<Path>,
    scenario: &Scenario,
) -> Result<SolutionFile, FileError> {
    let path = path.as_ref();
    solution_from_str(path, &read_text(path)?, scenario)
}

pub fn solution_from_str(
    path: &Path,
    text: &str,
    scenario: &Scenario,
) -> Result<SolutionFile, FileError> {
    expect_format(path, text, SOLUTION_FORMAT)?;
    let file: SolutionFile = parse(path, text)?;
    for (name, v) in [
        ("effectiveness", file.effectiveness),
        ("seconds", file.seconds),
    ] {
        if !v.is_finite() {
            return Err(FileError::field(
                path,
                name,
                format!("must be finite, got {v}"),
            ));
        }
    }
    if file.plans.len() != scenario.n_uavs() {
        return Err(FileError::field(
            path,
            "plans",
            format!(
                "has {} plans, expected {} (one per UAV of instance `{}`)",
                file.plans.len(),
                scenario.n_uavs(),
                scenario.name
            ),
        ));
    }
    for (i, plan) in file.plans.iter().enumerate() {
        for (k, &j) in plan.iter().enumerate() {
            if j >= scenario.n_targets() {
                return Err(FileError::field(
                    path,
                    format!("plans[{i}][{k}]"),
                    format!(
                        "target {j} does not exist (the instance has {} targets)",
                        scenario.n_targets()
                    ),
                ));
            }
        }
    }
    Ok(file)
}

pub fn write_solution(path: impl AsRef<Path>, file: &SolutionFile) -> Result<(), FileError> {
    write_text(
        path.as_ref(),
        &serde_json::to_string(file).expect("solutions serialize"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{GeneratorConfig, generate};

    #[test]
    fn round_trip_keeps_extra_fields() {
        let s = generate(&GeneratorConfig::paper(2, 3), 1);
        let mut f = SolutionFile::new(
            &s.name,
            "greedy",
            &Solution::new(vec![vec![2], vec![0, 1]]),
            1.5,
            0.25,
        );
        f.extra.insert("status".into(), "optimal".into());
        let text = serde_json::to_string(&f).unwrap();
        assert_eq!(solution_from_str(Path::new("x"), &text, &s).unwrap(), f);
    }

    #[test]
    fn rejects_bad_plans() {
        let s = generate(&GeneratorConfig::paper(2, 3), 1);
        let f = SolutionFile::new(
            &s.name,
            "greedy",
            &Solution::new(vec![vec![3], vec![]]),
            1.0,
            0.0,
        );
        let e = solution_from_str(Path::new("s.json"), &serde_json::to_string(&f).unwrap(), &s)
            .unwrap_err();
        assert_eq!(e.field_name(), Some("plans[0][0]"));
        assert!(e.to_string().starts_with("s.json: "));
        let f = SolutionFile::new(&s.name, "greedy", &Solution::new(vec![vec![]]), 1.0, 0.0);
        let e = solution_from_str(Path::new("s.json"), &serde_json::to_string(&f).unwrap(), &s)
            .unwrap_err();
        assert_eq!(e.field_name(), Some("plans"));
        let text = r#"{"format":"uav-task-assignment/solution/v1","instance":"a","method":"m","plans":[[-1],[]],"effectiveness":1,"seconds":0}"#;
        let e = solution_from_str(Path::new("s.json"), text, &s).unwrap_err();
        assert_eq!(e.field_name(), Some("plans[0][0]"));
        let text = r#"{"format":"uav-task-assignment/solution/v1","instance":"a","method":"m","plans":[[0],[]],"seconds":0}"#;
        let e = solution_from_str(Path::new("s.json"), text, &s).unwrap_err();
        assert!(e.to_string().contains("effectiveness"), "{e}");
    }
}
