//! Instance files: `uav-task-assignment/instance/v1`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::file::{FileError, expect_format, parse, read_text, write_text};
use crate::{DistanceModel, Scenario, Target, Uav};

pub const INSTANCE_FORMAT: &str = "uav-task-assignment/instance/v1";

#[derive(Serialize, Deserialize)]
struct InstanceRecord {
    format: String,
    name: String,
    time_limit_h: f64,
    distance_model: DistanceModel,
    uavs: Vec<UavRecord>,
    targets: Vec<TargetRecord>,
    p: Vec<Vec<f64>>,
}

#[derive(Serialize, Deserialize)]
struct UavRecord {
    #[serde(rename = "type")]
    kind: String,
    x: f64,
    y: f64,
    speed_kmh: f64,
    attacks: u32,
    range_km: f64,
    cost: f64,
}

#[derive(Serialize, Deserialize)]
struct TargetRecord {
    x: f64,
    y: f64,
    value: f64,
}

/// Reads and validates an instance file.
pub fn read_instance(path: impl AsRef<Path>) -> Result<Scenario, FileError> {
    let path = path.as_ref();
    instance_from_str(path, &read_text(path)?)
}

/// Parses an instance from text; `path` only names the source in errors.
pub fn instance_from_str(path: &Path, text: &str) -> Result<Scenario, FileError> {
    expect_format(path, text, INSTANCE_FORMAT)?;
    let r: InstanceRecord = parse(path, text)?;
    let uavs = r
        .uavs
        .into_iter()
        .map(|u| Uav {
            kind: u.kind,
            x: u.x,
            y: u.y,
            speed_kmh: u.speed_kmh,
            attacks: u.attacks,
            range_km: u.range_km,
            cost: u.cost,
        })
        .collect();
    let targets = r
        .targets
        .into_iter()
        .map(|t| Target {
            x: t.x,
            y: t.y,
            value: t.value,
        })
        .collect();
    Scenario::new(r.name, r.time_limit_h, r.distance_model, uavs, targets, r.p)
        .map_err(|e| FileError::field(path, e.field, e.reason))
}

pub fn instance_to_string(s: &Scenario) -> String {
    let record = InstanceRecord {
        format: INSTANCE_FORMAT.into(),
        name: s.name.clone(),
        time_limit_h: s.time_limit_h,
        distance_model: s.distance_model,
        uavs: s
            .uavs
            .iter()
            .map(|u| UavRecord {
                kind: u.kind.clone(),
                x: u.x,
                y: u.y,
                speed_kmh: u.speed_kmh,
                attacks: u.attacks,
                range_km: u.range_km,
                cost: u.cost,
            })
            .collect(),
        targets: s
            .targets
            .iter()
            .map(|t| TargetRecord {
                x: t.x,
                y: t.y,
                value: t.value,
            })
            .collect(),
        p: s.p_rows(),
    };
    serde_json::to_string(&record).expect("instances serialize")
}

pub fn write_instance(path: impl AsRef<Path>, s: &Scenario) -> Result<(), FileError> {
    write_text(path.as_ref(), &instance_to_string(s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{GeneratorConfig, generate};

    fn text() -> String {
        instance_to_string(&generate(&GeneratorConfig::paper(5, 3), 4))
    }

    fn reject(text: &str) -> (String, String) {
        match instance_from_str(Path::new("bad.json"), text).unwrap_err() {
            FileError::Field {
                field,
                message,
                path,
            } => {
                assert_eq!(path, Path::new("bad.json"));
                (field, message)
            }
            e => panic!("{e}"),
        }
    }

    #[test]
    fn round_trip() {
        let s = generate(&GeneratorConfig::paper(7, 6), 9);
        let back = instance_from_str(Path::new("x"), &instance_to_string(&s)).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn rejects_with_field_names() {
        let t = text();
        assert_eq!(reject(&t.replace("instance/v1", "instance/v9")).0, "format");
        assert_eq!(
            reject(&t.replace(r#""format":"uav-task-assignment/instance/v1","#, "")).0,
            "format"
        );
        assert_eq!(
            reject(&t.replacen(r#""speed_kmh":400.0"#, r#""speed_kmh":-400.0"#, 1)).0,
            "uavs[0].speed_kmh"
        );
        assert_eq!(
            reject(&t.replacen(r#""range_km":15.0,"#, "", 1)).0,
            "uavs[0]"
        );
        assert_eq!(
            reject(&t.replacen(r#""attacks":1"#, r#""attacks":1.5"#, 1)).0,
            "uavs[0].attacks"
        );
        assert_eq!(
            reject(&t.replacen(r#""attacks":1"#, r#""attacks":-1"#, 1)).0,
            "uavs[0].attacks"
        );
        let (field, message) = reject(&t.replacen(r#""x":10.0"#, r#""x":NaN"#, 1));
        // A syntax error stops inside the list: the path names the list, the message the spot.
        assert_eq!(field, "targets … x");
        assert!(
            message.contains("NaN") && message.contains("column"),
            "{message}"
        );
        assert_eq!(
            reject(&t.replacen(r#""value":50.0"#, r#""value":-50.0"#, 1)).0,
            "targets[0].value"
        );
        assert_eq!(
            reject(&t.replacen(r#""time_limit_h":0.1"#, r#""time_limit_h":-0.1"#, 1)).0,
            "time_limit_h"
        );
        assert_eq!(
            reject(&t.replacen(
                r#""distance_model":"sequential""#,
                r#""distance_model":"curved""#,
                1
            ))
            .0,
            "distance_model"
        );
    }

    #[test]
    fn rejects_bad_p() {
        let s = generate(&GeneratorConfig::paper(2, 3), 1);
        let mut v: serde_json::Value = serde_json::from_str(&instance_to_string(&s)).unwrap();
        v["p"][1] = serde_json::json!([0.2, 0.2]);
        assert_eq!(reject(&v.to_string()).0, "p[1]");
        v["p"][1] = serde_json::json!([0.2, 1.2, 0.2]);
        assert_eq!(reject(&v.to_string()).0, "p[1][1]");
        v["p"] = serde_json::json!([[0.2, 0.2, 0.2]]);
        assert_eq!(reject(&v.to_string()).0, "p");
    }

    #[test]
    fn reads_the_independent_examples() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/examples");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let path = e.unwrap().path();
            let name = path.file_name().unwrap().to_str().unwrap();
            if name.ends_with(".json") && name.matches('.').count() == 1 {
                let s = read_instance(&path).unwrap();
                assert!(s.n_uavs() >= 10);
                n += 1;
            }
        }
        assert!(n >= 4);
    }
}
