//! Experiment files: what `orchestrator run` reads, expanded into jobs.
//!
//! ```toml
//! name = "fig5"
//! reports = ["fig5"]            # table5, fig3, fig4, fig5, heatmap
//!
//! [policies]                    # named policies for the RL methods
//! "10x3" = "experiments/train-10x3.toml"   # a training file: its checkpoint, trained if missing
//! "mine" = "checkpoints/mine.safetensors"  # or a checkpoint
//!
//! [train]                       # training jobs (learning curves): a training file's keys
//! base = "experiments/train-10x3.toml"     # the keys not given here come from it
//! episodes = 1000
//! [train.grid]                  # every combination is a job
//! seed = { from = 0, to = 4 }   # a range: from, to (inclusive), step (default 1)
//! baseline = ["none", "critic"] # a list
//! scale = ["10x10", "50x10"]    # short for scales = ["10x10"], ...
//!
//! [solve]                       # solve jobs: instances x methods
//! repeats = 20                  # instances per grid point, seeds seed .. seed + repeats - 1
//! seed = 1000
//! p_mode = "pair"               # pair | uav | constant
//! [solve.grid]
//! uavs = { from = 5, to = 80, step = 5 }   # or scale = ["10x3", ...]
//! targets = [3, 6, 10]
//! method = ["greedy", "rl-greedy"]
//! ```
//!
//! Any key of a section can be a fixed value or a grid axis. Unknown keys and bad values
//! are errors that name the file, the key and its line; nothing is run or written before
//! the whole file is checked.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use toml::{Spanned, Value};
use uav_report::ReportKind;

mod grid;
mod policies;
mod solve;
mod train;

pub use grid::Override;
use grid::{GridSpans, Reader, Spans, fields_of};
pub use policies::PolicySource;
pub use solve::{SolveJob, SolvePoint, p_mode_name};
pub use train::TrainJob;

/// A checked experiment, expanded into its jobs.
#[derive(Debug, Clone, Serialize)]
pub struct Experiment {
    pub name: String,
    pub file: PathBuf,
    /// The `--set` overrides it was read with.
    pub overrides: Vec<Override>,
    pub reports: Vec<ReportKind>,
    pub policies: BTreeMap<String, PolicySource>,
    /// The training jobs, in grid order.
    pub train: Vec<TrainJob>,
    /// The solve grid's points (before repeats), for the manifest.
    pub solve_points: Vec<SolvePoint>,
    /// The solve jobs, in grid order, each once.
    pub solve: Vec<SolveJob>,
}

/// The top level of an experiment file: read key by key (with their lines); this type
/// says which keys there are.
#[derive(Deserialize)]
#[allow(dead_code)]
struct TopLevel {
    name: String,
    description: Option<String>,
    reports: Option<Value>,
    policies: Option<Value>,
    train: Option<Value>,
    solve: Option<Value>,
}

impl Experiment {
    /// Reads, checks and expands an experiment file.
    #[cfg(test)]
    pub fn read(path: &Path) -> anyhow::Result<Experiment> {
        Self::read_with(path, &[])
    }

    /// Reads an experiment file with `--set` overrides, checks and expands it.
    pub fn read_with(path: &Path, overrides: &[Override]) -> anyhow::Result<Experiment> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let r = Reader {
            path,
            text: &text,
            overrides,
        };
        let top: BTreeMap<String, Spanned<Value>> =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        for (k, v) in &top {
            let known = fields_of::<TopLevel>();
            if !known.contains(&k.as_str()) {
                return Err(r.fail(
                    r.line(v.span()),
                    k,
                    format!("unknown key (known: {})", known.join(", ")),
                ));
            }
        }
        let name = match top.get("name") {
            Some(v) => match v.get_ref().as_str() {
                Some(s) if !s.is_empty() && !s.contains(['/', '\\']) => s.to_string(),
                _ => {
                    return Err(r.fail(
                        r.line(v.span()),
                        "name",
                        "must be a non-empty string without slashes",
                    ));
                }
            },
            None => bail!("{}: key `name` is missing", path.display()),
        };
        let mut reports = Vec::new();
        if let Some(v) = top.get("reports") {
            let line = r.line(v.span());
            let items = v
                .get_ref()
                .as_array()
                .ok_or_else(|| r.fail(line, "reports", "must be a list"))?;
            for item in items {
                let kind = item.as_str().and_then(ReportKind::parse).ok_or_else(|| {
                    r.fail(
                        line,
                        "reports",
                        format!(
                            "unknown report `{item}` (known: {})",
                            ReportKind::names().join(", ")
                        ),
                    )
                })?;
                reports.push(kind);
            }
        }
        let policies = policies::read(&r, top.get("policies"))?;
        let spans: Spans =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let grids: GridSpans =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let train_section = r.section("train", spans.train, grids.train, &train::keys())?;
        let solve_keys = fields_of::<SolvePoint>();
        let solve_section = r.section("solve", spans.solve, grids.solve, solve_keys)?;
        if train_section.is_none() && solve_section.is_none() {
            bail!(
                "{}: nothing to run: add a [train] or a [solve] section",
                path.display()
            );
        }
        let train = match &train_section {
            Some(s) => train::train_jobs(&r, s)?,
            None => Vec::new(),
        };
        let (solve_points, solve) = match &solve_section {
            Some(s) => solve::solve_jobs(&r, s, &policies)?,
            None => (Vec::new(), Vec::new()),
        };
        Ok(Experiment {
            name,
            file: path.to_path_buf(),
            overrides: overrides.to_vec(),
            reports,
            policies,
            train,
            solve_points,
            solve,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uav_model::generator::PMode;

    fn read(text: &str) -> anyhow::Result<Experiment> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.toml");
        std::fs::write(&path, text).unwrap();
        Experiment::read(&path)
    }

    const GOOD: &str = "name = \"t\"\nreports = [\"table5\"]\n\n[solve]\nrepeats = 2\nseed = 7\n\n[solve.grid]\nscale = [\"10x3\", \"20x6\"]\nmethod = [\"rsa\", \"greedy\"]\n";

    #[test]
    fn expands_lists_in_file_order_with_repeats() {
        let e = read(GOOD).unwrap();
        let ids: Vec<&str> = e.solve.iter().map(|j| j.id.as_str()).collect();
        assert_eq!(ids.len(), 8);
        let id = |u: usize, t: usize, seed: u64, method: &str| {
            format!(
                "distance_model=sequential,layout=formation,p_mode=pair,seed={seed},targets={t},\
                 time_limit_h=0.1,uavs={u}/method={method}"
            )
        };
        assert_eq!(ids[0], id(10, 3, 7, "rsa"));
        assert_eq!(ids[1], id(10, 3, 8, "rsa"));
        assert_eq!(ids[2], id(10, 3, 7, "greedy"));
        assert_eq!(ids[4], id(20, 6, 7, "rsa"));
        assert_eq!(e.solve[0].instance, e.solve[2].instance);
        assert_eq!(e.reports, [ReportKind::parse("table5").unwrap()]);
    }

    #[test]
    fn uniform_layouts_take_any_number_of_targets_and_are_instances_of_their_own() {
        let text = "name = \"u\"\n[solve]\nrepeats = 1\nmethod = \"greedy\"\n[solve.grid]\nlayout = [\"formation\", \"uniform\"]\nscale = [\"10x3\"]\n";
        let e = read(text).unwrap();
        assert_eq!(e.solve.len(), 2);
        assert_ne!(e.solve[0].instance, e.solve[1].instance);
        assert!(matches!(
            e.solve[1].generator().formation,
            uav_model::generator::Formation::Uniform { count: 3 }
        ));
        let e = read(&text.replace("10x3", "7x4").replace("\"formation\", ", "")).unwrap();
        assert_eq!((e.solve[0].uavs(), e.solve[0].targets()), (7, 4));
        let err = format!("{:#}", read(&text.replace("10x3", "7x4")).unwrap_err());
        assert!(err.contains("line 7") && err.contains("uniform"), "{err}");
    }

    #[test]
    fn a_job_reads_only_the_parameters_of_its_method() {
        let e = read("name = \"p\"\n[solve]\nrepeats = 1\nscale = \"10x3\"\n[solve.grid]\nmethod = [\"greedy\", \"ga+polish\"]\npopulation = [10, 20]\n").unwrap();
        let ids: Vec<&str> = e.solve.iter().map(|j| j.solver.as_str()).collect();
        assert_eq!(
            ids,
            [
                "method=greedy",
                "method=ga+polish,generations=200,population=10",
                "method=ga+polish,generations=200,population=20"
            ]
        );
    }

    #[test]
    fn expands_ranges_and_drops_duplicate_jobs() {
        let e = read(
            "name = \"r\"\n[solve]\nrepeats = 1\n[solve.grid]\nuavs = { from = 5, to = 20, step = 5 }\ntargets = [3]\nmethod = [\"greedy\"]\ngenerations = [10, 20]\n",
        )
        .unwrap();
        // generations does not change what greedy computes: one job per size.
        let uavs: Vec<usize> = e.solve.iter().map(|j| j.uavs()).collect();
        assert_eq!(uavs, [5, 10, 15, 20]);
        assert!(e.solve.iter().all(|j| j.ga().is_none()));
        let e = read("name = \"r\"\n[solve]\nrepeats = 1\nmethod = \"ga\"\nscale = \"10x3\"\n[solve.grid]\ngenerations = { from = 10, to = 30, step = 10 }\n").unwrap();
        let ga: Vec<_> = e.solve.iter().map(|j| j.ga()).collect();
        assert_eq!(ga, [Some((10, 60)), Some((20, 60)), Some((30, 60))]);
        assert!(
            e.solve[0]
                .id
                .ends_with("/method=ga,generations=10,population=60")
        );
    }

    #[test]
    fn linked_values_set_several_keys_as_one_axis() {
        let text = "name = \"l\"\n[solve]\nrepeats = 1\nmethod = \"ga\"\n[solve.grid]\nscale = [\n  { scale = \"10x3\", population = 10, generations = 5 },\n  { scale = \"20x6\", population = 30, generations = 7 },\n]\np_mode = [\"pair\", \"constant\"]\n";
        let e = read(text).unwrap();
        let got: Vec<_> = e.solve.iter().map(|j| (j.uavs(), j.ga())).collect();
        assert_eq!(
            got,
            [
                (10, Some((5, 10))),
                (10, Some((5, 10))),
                (20, Some((7, 30))),
                (20, Some((7, 30)))
            ]
        );
        let bad = |from: &str, to: &str, wanted: &[&str]| {
            let t = text.replace(from, to);
            let e = format!("{:#}", read(&t).unwrap_err());
            for w in wanted {
                assert!(e.contains(w), "`{w}` not in: {e}\n--- for:\n{t}");
            }
        };
        bad("population = 30", "colour = 30", &["line 6", "colour"]);
        bad("population = 30, ", "", &["line 6", "same keys"]);
        bad("{ scale = \"20x6\",", "{", &["line 6", "`scale` itself"]);
        bad(
            "{ scale = \"10x3\", population = 10, generations = 5 }",
            "\"10x3\"",
            &["line 6", "every value"],
        );
        bad(
            "repeats = 1",
            "repeats = 1\npopulation = 4",
            &["line 7", "elsewhere"],
        );
        // A list in a linked value is an axis within it.
        let e = read(&text.replace("population = 30", "population = [30, 40]")).unwrap();
        let got: Vec<_> = e.solve.iter().map(|j| (j.uavs(), j.ga())).collect();
        assert_eq!(got.len(), 6);
        assert_eq!(got[2..4], [(20, Some((7, 30))), (20, Some((7, 30)))]);
        assert_eq!(got[4], (20, Some((7, 40))));
    }

    #[test]
    fn bad_input_names_the_key_and_the_line() {
        let cases: Vec<(String, &[&str])> = vec![
            (
                GOOD.replace("\"greedy\"", "\"magic\""),
                &["line 10", "magic", "method"],
            ),
            (
                GOOD.replace("\"20x6\"", "\"20x7\""),
                &["line 9", "scale", "20x7"],
            ),
            (format!("{GOOD}colour = 3\n"), &["line 11", "colour"]),
            (
                GOOD.replace("seed = 7", "seed = \"x\""),
                &["line 6", "solve.seed"],
            ),
            (
                GOOD.replace("repeats = 2", "repeats = 2\np_mode = \"always\""),
                &["line 6", "p_mode", "always"],
            ),
            (
                GOOD.replace("[\"table5\"]", "[\"fig9\"]"),
                &["line 2", "reports", "fig9"],
            ),
            (format!("colour = 1\n{GOOD}"), &["line 1", "colour"]),
            (
                GOOD.replace("scale = [\"10x3\", \"20x6\"]", "scale = { from = 1 }"),
                &["line 9", "range"],
            ),
            (
                GOOD.replace("method = [\"rsa\", \"greedy\"]", "method = [\"rl-greedy\"]"),
                &["line 10", "policy"],
            ),
            (
                GOOD.replace("seed = 7", "seed = 7\nmethod = \"rsa\""),
                &["line 11", "fixed value"],
            ),
            (GOOD.replace("seed = 7", "seed = 7 7"), &["line 6"]),
            (
                GOOD.replace("seed = 7", "seed = 7\nexact_tangent_error = 0"),
                &["line 7", "solve.exact_tangent_error", "between 0 and 1"],
            ),
        ];
        for (text, wanted) in cases {
            let e = format!("{:#}", read(&text).unwrap_err());
            for w in wanted {
                assert!(e.contains(w), "`{w}` not in: {e}\n--- for:\n{text}");
            }
        }
    }

    #[test]
    fn set_replaces_fixed_keys_and_axes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.toml");
        std::fs::write(&path, GOOD).unwrap();
        let set = |s: &[&str]| -> anyhow::Result<Experiment> {
            let o: Vec<Override> = s.iter().map(|x| x.parse().unwrap()).collect();
            Experiment::read_with(&path, &o)
        };
        let e = set(&["solve.grid.scale=[\"10x3\"]", "solve.repeats=1"]).unwrap();
        assert_eq!(e.solve.len(), 2);
        // An axis becomes a fixed value; a bare word is a string.
        let e = set(&["solve.method=greedy", "solve.p_mode=constant"]).unwrap();
        assert!(
            e.solve
                .iter()
                .all(|j| j.method().name() == "greedy" && j.point.p_mode == PMode::Constant)
        );
        assert_eq!(e.solve.len(), 4);
        let err = format!("{:#}", set(&["solve.colour=3"]).unwrap_err());
        assert!(
            err.contains("--set") && err.contains("solve.colour"),
            "{err}"
        );
        let err = format!("{:#}", set(&["solve.p_mode=always"]).unwrap_err());
        assert!(err.contains("--set") && err.contains("always"), "{err}");
        assert!("name=x".parse::<Override>().is_err());
        assert!("fleet.workers=1".parse::<Override>().is_err());
    }

    #[test]
    fn train_grid_overrides_a_base_file() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("base.toml");
        std::fs::write(
            &base,
            "episodes = 100\nepisodes_per_update = 8\nseed = 0\ngamma = 0.98\nlr_policy = 1e-4\nlr_critic = 1e-3\nbaseline = \"shared\"\nscales = [\"10x3\"]\nvalidation_instances = 4\nvalidate_every = 50\nout = \"somewhere\"\n",
        )
        .unwrap();
        let text = format!(
            "name = \"f\"\n[train]\nbase = \"{}\"\nepisodes = 30\n[train.grid]\nseed = {{ from = 0, to = 2 }}\nbaseline = [\"none\", \"critic\"]\nscale = [\"10x10\"]\n",
            base.display()
        );
        let e = read(&text).unwrap();
        assert_eq!(e.train.len(), 6);
        assert_eq!(e.train[0].id, "seed=0,baseline=none,scale=10x10");
        assert_eq!(e.train[5].id, "seed=2,baseline=critic,scale=10x10");
        assert!(
            e.train
                .iter()
                .all(|j| j.train.episodes == 30 && j.train.out.is_none())
        );
        assert_eq!(e.train[0].train.scales, ["10x10"]);
        let e = format!(
            "{:#}",
            read(&text.replace("\"critic\"", "\"magic\"")).unwrap_err()
        );
        assert!(
            e.contains("line 7") && e.contains("baseline") && e.contains("magic"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            read(&text.replace("\"10x10\"", "\"10x0\"")).unwrap_err()
        );
        assert!(e.contains("line 8") && e.contains("10x0"), "{e}");
        // Any target count is a scale: a uniform layout where no formation has it.
        assert!(read(&text.replace("\"10x10\"", "\"10x11\"")).is_ok());
    }
}
