//! Experiment files: what `orchestrator run` reads.
//!
//! ```toml
//! name = "table5"
//! instances = 20          # per scale
//! seed = 1000             # instance k of every scale has seed + k; randomized solvers reuse it
//! scales = ["50x10", "10x3"]
//! methods = ["rsa", "greedy", "ga"]
//!
//! [generator]             # optional; the paper's values by default
//! p_mode = "pair"         # pair | uav | constant
//! distance_model = "sequential"
//! time_limit_h = 0.1
//!
//! [ga]                    # optional
//! generations = 200
//! population = 60
//! ```
//!
//! Unknown keys and bad values are errors that name the file, the key and its line.

use std::path::Path;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use toml::Spanned;
use uav_model::DistanceModel;
use uav_model::generator::{Formation, GeneratorConfig, PMode};
use uav_solvers::{GaConfig, SolverOptions};

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    pub name: String,
    pub instances: u64,
    pub seed: u64,
    pub scales: Vec<Spanned<String>>,
    pub methods: Vec<Spanned<String>>,
    #[serde(default)]
    pub generator: GeneratorSection,
    #[serde(default)]
    pub ga: GaSection,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GeneratorSection {
    #[serde(default)]
    pub p_mode: PMode,
    #[serde(default)]
    pub distance_model: DistanceModel,
    #[serde(default = "default_time_limit")]
    pub time_limit_h: f64,
}

fn default_time_limit() -> f64 {
    GeneratorConfig::default().time_limit_h
}

impl Default for GeneratorSection {
    fn default() -> Self {
        GeneratorSection {
            p_mode: PMode::default(),
            distance_model: DistanceModel::default(),
            time_limit_h: default_time_limit(),
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GaSection {
    #[serde(default = "default_generations")]
    pub generations: usize,
    #[serde(default = "default_population")]
    pub population: usize,
}

fn default_generations() -> usize {
    GaConfig::default().generations
}

fn default_population() -> usize {
    GaConfig::default().population
}

impl Default for GaSection {
    fn default() -> Self {
        GaSection {
            generations: default_generations(),
            population: default_population(),
        }
    }
}

/// A swarm size and a target count, written `MxN`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Scale {
    pub uavs: usize,
    pub targets: usize,
}

impl std::fmt::Display for Scale {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.uavs, self.targets)
    }
}

impl Experiment {
    /// Reads and validates an experiment file.
    pub fn read(path: &Path) -> anyhow::Result<(Experiment, Vec<Scale>)> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let exp: Experiment =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let at = |span: std::ops::Range<usize>| line_of(&text, span.start);
        let mut scales = Vec::new();
        for s in &exp.scales {
            match parse_scale(s.get_ref()) {
                Some(scale) => scales.push(scale),
                None => bail!(
                    "{}: line {}: key `scales`: `{}` is not a scale like \"10x3\" (UAVs x targets, targets 3, 6 or 10)",
                    path.display(),
                    at(s.span()),
                    s.get_ref()
                ),
            }
        }
        for m in &exp.methods {
            if !crate::methods::known(m.get_ref()) {
                bail!(
                    "{}: line {}: key `methods`: unknown method `{}` (known: {})",
                    path.display(),
                    at(m.span()),
                    m.get_ref(),
                    crate::methods::names()
                );
            }
        }
        let checks = [
            (exp.instances == 0, "instances", "must be at least 1"),
            (scales.is_empty(), "scales", "must name at least one scale"),
            (
                exp.methods.is_empty(),
                "methods",
                "must name at least one method",
            ),
            (
                !(exp.generator.time_limit_h.is_finite() && exp.generator.time_limit_h >= 0.0),
                "generator.time_limit_h",
                "must be a non-negative number of hours",
            ),
            (
                exp.ga.population == 0,
                "ga.population",
                "must be at least 1",
            ),
        ];
        if let Some((_, key, why)) = checks.iter().find(|c| c.0) {
            bail!("{}: key `{key}`: {why}", path.display());
        }
        Ok((exp, scales))
    }

    pub fn generator(&self, scale: Scale) -> GeneratorConfig {
        GeneratorConfig {
            n_uavs: scale.uavs,
            formation: Formation::for_targets(scale.targets),
            p_mode: self.generator.p_mode,
            distance_model: self.generator.distance_model,
            time_limit_h: self.generator.time_limit_h,
            ..GeneratorConfig::default()
        }
    }

    pub fn solver_options(&self) -> SolverOptions {
        SolverOptions {
            ga: GaConfig {
                generations: self.ga.generations,
                population: self.ga.population,
                ..GaConfig::default()
            },
            ..SolverOptions::default()
        }
    }

    pub fn method_names(&self) -> Vec<String> {
        self.methods.iter().map(|m| m.get_ref().clone()).collect()
    }
}

fn parse_scale(s: &str) -> Option<Scale> {
    let (uavs, targets) = uav_model::generator::parse_scale(s)?;
    Some(Scale { uavs, targets })
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> anyhow::Result<(Experiment, Vec<Scale>)> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.toml");
        std::fs::write(&path, text).unwrap();
        Experiment::read(&path)
    }

    const GOOD: &str = "name = \"t\"\ninstances = 2\nseed = 1\nscales = [\"10x3\", \"20x6\"]\nmethods = [\"rsa\", \"greedy\"]\n";

    #[test]
    fn reads_a_good_file() {
        let (exp, scales) = read(GOOD).unwrap();
        assert_eq!(
            scales,
            [
                Scale {
                    uavs: 10,
                    targets: 3
                },
                Scale {
                    uavs: 20,
                    targets: 6
                }
            ]
        );
        assert_eq!(exp.method_names(), ["rsa", "greedy"]);
        assert_eq!(exp.ga.generations, 200);
    }

    #[test]
    fn names_key_and_line_of_bad_input() {
        let e = read(&GOOD.replace("\"greedy\"", "\"magic\""))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 5") && e.contains("magic") && e.contains("methods"),
            "{e}"
        );
        let e = read(&GOOD.replace("\"20x6\"", "\"20x7\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 4") && e.contains("scales"), "{e}");
        let e = read(&format!("{GOOD}colour = 3\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 6") && e.contains("colour"), "{e}");
        let e = read(&format!("{GOOD}[generator]\np_mode = \"always\"\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 7") && e.contains("always"), "{e}");
    }
}
