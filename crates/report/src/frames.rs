//! The result rows, and their frames on disk (Parquet, the stored form, and CSV beside it).
//!
//! A run stores `results.parquet` (one [`SolveRow`] per job: one instance of one grid
//! point solved by one method) and `curves.parquet` (one [`CurveRow`] per training episode
//! of every training job). The CSV files are always written from the Parquet frames, by
//! [`crate::write_reports`], so `orchestrator report` reproduces them byte for byte.

use std::fs::File;
use std::path::Path;

use polars::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{ReportError, Result};

/// One solve: one instance of one grid point, by one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolveRow {
    /// The job's id: every parameter that decides its result.
    pub job: String,
    pub uavs: u32,
    pub targets: u32,
    /// `formation` (the paper's) or `uniform`.
    #[serde(default = "formation")]
    pub layout: String,
    pub p_mode: String,
    pub distance_model: String,
    pub time_limit_h: f64,
    /// The instance's generator seed.
    pub seed: u64,
    /// Unique per generated instance (scale, generator settings and seed).
    pub instance: String,
    pub method: String,
    /// The named policy of an RL method.
    pub policy: Option<String>,
    /// The GA's settings, for the GA.
    pub ga_generations: Option<u32>,
    pub ga_population: Option<u32>,
    /// E(S).
    pub effectiveness: f64,
    /// B(S, U) = E(S) - C(U).
    pub benefit: f64,
    /// C(U): the unit costs of the swarm.
    pub cost: f64,
    /// The solver's wall time; for an instance solved in a batch, the batch's divided by
    /// its instances.
    pub seconds: f64,
    /// How many instances were solved together (1: alone).
    #[serde(default = "one")]
    pub batch: u32,
    pub tasks: u32,
    /// Whether the solution passed the independent feasibility check.
    pub feasible: bool,
    /// From a method that proves bounds (the exact solver).
    pub upper_bound: Option<f64>,
    pub status: Option<String>,
    /// MILP solves of the exact solver.
    #[serde(default)]
    pub iterations: Option<u32>,
    /// The instance file, for instances read from one (`None`: generated).
    #[serde(default)]
    pub file: Option<String>,
    /// sum_j v_j: E plus the expected surviving value (the WTA objective).
    #[serde(default)]
    pub total_value: Option<f64>,
    /// The solving process's peak resident memory when the solve ended, MiB; whose process
    /// it was is [`SolveRow::peak_rss_of`].
    #[serde(default)]
    pub peak_rss_mib: Option<f64>,
    /// Whose peak `peak_rss_mib` is: `solve` (a process that ran this solve alone, as
    /// `orchestrator run` runs the exact solver) or `run` (the run's own process: an upper
    /// bound on the solve's, since the jobs before and beside it count too; also where the
    /// field is missing, in files written before it was added).
    #[serde(default)]
    pub peak_rss_of: Option<String>,
    /// A time-bounded search's kicks (`vlsn`'s, all its chains'; `+polish`'s, all its
    /// starts'): how much search its time bought on the machine that ran it.
    #[serde(default)]
    pub search_kicks: Option<u64>,
    /// Whether that search's time budget stopped it before it ended on its own: its result
    /// then depends on the machine's speed.
    #[serde(default)]
    pub search_timed_out: Option<bool>,
}

/// [`SolveRow::peak_rss_of`] of a solve that had a process of its own.
pub const PEAK_OF_SOLVE: &str = "solve";
/// [`SolveRow::peak_rss_of`] of a solve that shared the run's process.
pub const PEAK_OF_RUN: &str = "run";

fn all_steps() -> f64 {
    1.0
}

/// One training episode of one training job (a line of its `curve.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    pub job: String,
    /// The training scales, `+`-joined (e.g. `10x10`).
    pub train_scales: String,
    pub baseline: String,
    /// The learning pass's number format (f32 or bf16).
    pub precision: String,
    /// The share of each update's steps the learning pass took (1 for runs made before).
    #[serde(default = "all_steps")]
    pub step_fraction: f64,
    pub seed: u64,
    pub episodes: u32,
    pub episodes_per_update: u32,
    pub samples_per_instance: u32,
    pub lr_policy: f64,
    pub lr_critic: f64,
    pub gamma: f64,
    pub episode: u32,
    /// The scale of this episode's instance.
    pub scale: String,
    /// E(S) of the episode's sampled solution.
    pub sampled_effectiveness: f64,
    pub loss: f64,
    pub critic_loss: f64,
    pub entropy: f64,
    /// The greedy decoder's mean E on the validation instances, where measured.
    pub validation_greedy: Option<f64>,
    /// Its mean ratio to greedy marginal return's E, where measured (none in older runs).
    #[serde(default)]
    pub validation_ratio: Option<f64>,
}

fn one() -> u32 {
    1
}

fn formation() -> String {
    "formation".into()
}

fn strs<'a, T: 'a>(rows: &'a [T], f: impl Fn(&'a T) -> &'a str) -> Vec<&'a str> {
    rows.iter().map(f).collect()
}

fn col<T, V>(name: &str, rows: &[T], f: impl Fn(&T) -> V) -> Column
where
    Series: NamedFrom<Vec<V>, [V]>,
{
    Column::new(name.into(), rows.iter().map(f).collect::<Vec<V>>())
}

/// The frame of solve rows, in the rows' order.
pub fn solve_frame(rows: &[SolveRow]) -> Result<DataFrame> {
    let scale: Vec<String> = rows
        .iter()
        .map(|r| format!("{}x{}", r.uavs, r.targets))
        .collect();
    Ok(DataFrame::new_infer_height(vec![
        Column::new("job".into(), strs(rows, |r| &r.job)),
        Column::new("scale".into(), scale),
        col("uavs", rows, |r| r.uavs),
        col("targets", rows, |r| r.targets),
        Column::new("layout".into(), strs(rows, |r| &r.layout)),
        Column::new("p_mode".into(), strs(rows, |r| &r.p_mode)),
        Column::new("distance_model".into(), strs(rows, |r| &r.distance_model)),
        col("time_limit_h", rows, |r| r.time_limit_h),
        col("seed", rows, |r| r.seed),
        Column::new("instance".into(), strs(rows, |r| &r.instance)),
        Column::new("method".into(), strs(rows, |r| &r.method)),
        Column::new(
            "policy".into(),
            rows.iter().map(|r| r.policy.as_deref()).collect::<Vec<_>>(),
        ),
        col("ga_generations", rows, |r| r.ga_generations),
        col("ga_population", rows, |r| r.ga_population),
        col("effectiveness", rows, |r| r.effectiveness),
        col("benefit", rows, |r| r.benefit),
        col("cost", rows, |r| r.cost),
        col("seconds", rows, |r| r.seconds),
        col("batch", rows, |r| r.batch),
        col("tasks", rows, |r| r.tasks),
        col("feasible", rows, |r| r.feasible),
        col("upper_bound", rows, |r| r.upper_bound),
        Column::new(
            "status".into(),
            rows.iter().map(|r| r.status.as_deref()).collect::<Vec<_>>(),
        ),
        col("iterations", rows, |r| r.iterations),
        Column::new(
            "file".into(),
            rows.iter().map(|r| r.file.as_deref()).collect::<Vec<_>>(),
        ),
        col("total_value", rows, |r| r.total_value),
        col("peak_rss_mib", rows, |r| r.peak_rss_mib),
        Column::new(
            "peak_rss_of".into(),
            rows.iter()
                .map(|r| {
                    r.peak_rss_mib
                        .map(|_| r.peak_rss_of.as_deref().unwrap_or(PEAK_OF_RUN))
                })
                .collect::<Vec<_>>(),
        ),
        col("search_kicks", rows, |r| r.search_kicks),
        col("search_timed_out", rows, |r| r.search_timed_out),
    ])?)
}

/// The frame of curve rows, in the rows' order.
pub fn curve_frame(rows: &[CurveRow]) -> Result<DataFrame> {
    Ok(DataFrame::new_infer_height(vec![
        Column::new("job".into(), strs(rows, |r| &r.job)),
        Column::new("train_scales".into(), strs(rows, |r| &r.train_scales)),
        Column::new("baseline".into(), strs(rows, |r| &r.baseline)),
        Column::new("precision".into(), strs(rows, |r| &r.precision)),
        col("step_fraction", rows, |r| r.step_fraction),
        col("seed", rows, |r| r.seed),
        col("episodes", rows, |r| r.episodes),
        col("episodes_per_update", rows, |r| r.episodes_per_update),
        col("samples_per_instance", rows, |r| r.samples_per_instance),
        col("lr_policy", rows, |r| r.lr_policy),
        col("lr_critic", rows, |r| r.lr_critic),
        col("gamma", rows, |r| r.gamma),
        col("episode", rows, |r| r.episode),
        Column::new("scale".into(), strs(rows, |r| &r.scale)),
        col("sampled_effectiveness", rows, |r| r.sampled_effectiveness),
        col("loss", rows, |r| r.loss),
        col("critic_loss", rows, |r| r.critic_loss),
        col("entropy", rows, |r| r.entropy),
        col("validation_greedy", rows, |r| r.validation_greedy),
        col("validation_ratio", rows, |r| r.validation_ratio),
    ])?)
}

/// Writes `frame` to `path` as Parquet (the form `report` reads back).
pub fn write_parquet(frame: &mut DataFrame, path: &Path) -> Result<()> {
    let file = File::create(path).map_err(ReportError::io(path))?;
    ParquetWriter::new(file)
        .finish(frame)
        .map_err(|source| ReportError::Frame {
            path: path.into(),
            source,
        })?;
    Ok(())
}

/// Reads a Parquet frame.
pub fn read_parquet(path: &Path) -> Result<DataFrame> {
    let file = File::open(path).map_err(ReportError::io(path))?;
    ParquetReader::new(file)
        .finish()
        .map_err(|source| ReportError::Frame {
            path: path.into(),
            source,
        })
}

/// Writes `frame` to `path` as CSV (header, full float precision, empty for null).
pub fn write_csv(frame: &mut DataFrame, path: &Path) -> Result<()> {
    let mut file = File::create(path).map_err(ReportError::io(path))?;
    CsvWriter::new(&mut file)
        .n_threads(1)
        .finish(frame)
        .map_err(|source| ReportError::Frame {
            path: path.into(),
            source,
        })
}

/// A string column's values (null as "").
pub fn str_values(frame: &DataFrame, name: &str) -> Result<Vec<String>> {
    Ok(frame
        .column(name)?
        .str()?
        .iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect())
}

/// Any column's values as text (null as ""): the keys of a group.
pub fn text_values(frame: &DataFrame, name: &str) -> Result<Vec<String>> {
    let text = frame.column(name)?.cast(&DataType::String)?;
    Ok(text
        .str()?
        .iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect())
}

/// A numeric column's values as f64 (null as None).
pub fn f64_values(frame: &DataFrame, name: &str) -> Result<Vec<Option<f64>>> {
    let column = frame.column(name)?.cast(&DataType::Float64)?;
    Ok(column.f64()?.iter().collect())
}

/// A solve's peak memory as a report shows it: its own, or its run process's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakMemory {
    pub mib: f64,
    /// From a process that ran the solve alone.
    pub own: bool,
}

impl PeakMemory {
    /// The larger of two peaks: a solve's own only where both are.
    pub fn max(self, other: PeakMemory) -> PeakMemory {
        PeakMemory {
            mib: self.mib.max(other.mib),
            own: self.own && other.own,
        }
    }
}

impl std::fmt::Display for PeakMemory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.own {
            true => write!(f, "{:.0} MiB", self.mib),
            false => write!(f, "≤ {:.0} MiB (run)", self.mib),
        }
    }
}

/// The search work of one solve or a group's: how many of them a time-bounded search made,
/// their kicks, and how many its time budget stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SearchTally {
    pub solves: u64,
    pub kicks: u64,
    pub timed_out: u64,
}

impl SearchTally {
    /// One solve's.
    pub fn one(kicks: u64, timed_out: bool) -> SearchTally {
        SearchTally {
            solves: 1,
            kicks,
            timed_out: timed_out as u64,
        }
    }

    pub fn add(&mut self, other: SearchTally) {
        self.solves += other.solves;
        self.kicks += other.kicks;
        self.timed_out += other.timed_out;
    }
}

impl std::fmt::Display for SearchTally {
    /// `1630 kicks, time limit` for one solve; `1630 kicks (mean), 10/10 at the time limit`
    /// for several.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.solves {
            0 => write!(f, "-"),
            1 if self.timed_out == 1 => write!(f, "{} kicks, time limit", self.kicks),
            1 => write!(f, "{} kicks, ended", self.kicks),
            n => write!(
                f,
                "{:.0} kicks (mean), {}/{n} at the time limit",
                self.kicks as f64 / n as f64,
                self.timed_out
            ),
        }
    }
}

/// Each row's search work, where it has some (frames written before the columns were added
/// have none).
pub fn search_tally_values(frame: &DataFrame) -> Result<Vec<Option<SearchTally>>> {
    let (Ok(_), Ok(_)) = (
        frame.column("search_kicks"),
        frame.column("search_timed_out"),
    ) else {
        return Ok(vec![None; frame.height()]);
    };
    let kicks = f64_values(frame, "search_kicks")?;
    let timed_out = f64_values(frame, "search_timed_out")?;
    Ok(kicks
        .into_iter()
        .zip(timed_out)
        .map(|(k, t)| Some(SearchTally::one(k? as u64, t? != 0.0)))
        .collect())
}

/// Each row's peak memory, where it has one; every row's is its run process's in frames
/// written before `peak_rss_of` was added.
pub fn peak_memory_values(frame: &DataFrame) -> Result<Vec<Option<PeakMemory>>> {
    if frame.column("peak_rss_mib").is_err() {
        return Ok(vec![None; frame.height()]);
    }
    let of = match frame.column("peak_rss_of") {
        Ok(_) => str_values(frame, "peak_rss_of")?,
        Err(_) => vec![String::new(); frame.height()],
    };
    Ok(f64_values(frame, "peak_rss_mib")?
        .into_iter()
        .zip(of)
        .map(|(mib, of)| {
            mib.map(|mib| PeakMemory {
                mib,
                own: of == PEAK_OF_SOLVE,
            })
        })
        .collect())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A solve row for the crate's tests; method `bad` is infeasible.
    pub(crate) fn row(method: &str, uavs: u32, seed: u64, e: f64) -> SolveRow {
        SolveRow {
            job: format!("{uavs}x3/s{seed}/{method}"),
            uavs,
            targets: 3,
            layout: "formation".into(),
            p_mode: "pair".into(),
            distance_model: "sequential".into(),
            time_limit_h: 0.1,
            seed,
            instance: format!("{uavs}x3-pair-s{seed}"),
            method: method.into(),
            policy: method.starts_with("rl").then(|| "10x3".into()),
            ga_generations: (method == "ga").then_some(200),
            ga_population: (method == "ga").then_some(60),
            effectiveness: e,
            benefit: e - 10.0,
            cost: 10.0,
            seconds: 0.01,
            batch: 1,
            tasks: 12,
            feasible: method != "bad",
            upper_bound: (method == "exact").then_some(e),
            status: (method == "exact").then(|| "optimal".into()),
            iterations: (method == "exact").then_some(2),
            file: None,
            total_value: Some(300.0),
            peak_rss_mib: None,
            peak_rss_of: None,
            search_kicks: None,
            search_timed_out: None,
        }
    }

    #[test]
    fn parquet_round_trip_gives_the_same_csv() {
        let dir = tempfile::tempdir().unwrap();
        let rows = vec![
            row("greedy", 10, 1, 120.123_456_789_012_34),
            row("exact", 10, 1, 121.5),
            row("rl-greedy", 20, 2, 1.0 / 3.0),
        ];
        let mut frame = solve_frame(&rows).unwrap();
        write_csv(&mut frame, &dir.path().join("a.csv")).unwrap();
        write_parquet(&mut frame, &dir.path().join("a.parquet")).unwrap();
        let mut back = read_parquet(&dir.path().join("a.parquet")).unwrap();
        assert!(back.equals_missing(&frame));
        write_csv(&mut back, &dir.path().join("b.csv")).unwrap();
        let (a, b) = (
            std::fs::read(dir.path().join("a.csv")).unwrap(),
            std::fs::read(dir.path().join("b.csv")).unwrap(),
        );
        assert_eq!(a, b);
        let text = String::from_utf8(a).unwrap();
        assert!(text.starts_with("job,scale,uavs,targets,"), "{text}");
        assert!(
            text.contains("0.3333333333333333"),
            "full precision: {text}"
        );
    }

    #[test]
    fn a_peak_is_a_solves_own_only_where_its_row_says_so() {
        let mut own = row("exact", 10, 1, 121.5);
        own.peak_rss_mib = Some(80.0);
        own.peak_rss_of = Some(PEAK_OF_SOLVE.into());
        let mut old = row("greedy", 10, 1, 120.0);
        old.peak_rss_mib = Some(300.0);
        let none = row("ga", 10, 1, 119.0);
        let frame = solve_frame(&[own, old, none]).unwrap();
        let peaks = peak_memory_values(&frame).unwrap();
        let (a, b) = (peaks[0].unwrap(), peaks[1].unwrap());
        assert_eq!((a.own, b.own, peaks[2]), (true, false, None));
        assert_eq!(str_values(&frame, "peak_rss_of").unwrap()[1], PEAK_OF_RUN);
        assert_eq!(a.to_string(), "80 MiB");
        assert_eq!(a.max(b).to_string(), "≤ 300 MiB (run)");
        let older = frame.drop("peak_rss_of").unwrap();
        assert!(!peak_memory_values(&older).unwrap()[0].unwrap().own);
    }

    #[test]
    fn a_searchs_work_reads_back_from_its_frame_and_adds_up_by_group() {
        let mut cut = row("vlsn", 10, 1, 121.0);
        (cut.search_kicks, cut.search_timed_out) = (Some(1500), Some(true));
        let mut ended = row("vlsn", 10, 2, 121.0);
        (ended.search_kicks, ended.search_timed_out) = (Some(700), Some(false));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.parquet");
        write_parquet(
            &mut solve_frame(&[cut, ended, row("greedy", 10, 1, 120.0)]).unwrap(),
            &path,
        )
        .unwrap();
        let frame = read_parquet(&path).unwrap();
        let work = search_tally_values(&frame).unwrap();
        assert_eq!(work[2], None);
        let (a, b) = (work[0].unwrap(), work[1].unwrap());
        assert_eq!(a.to_string(), "1500 kicks, time limit");
        assert_eq!(b.to_string(), "700 kicks, ended");
        let mut both = a;
        both.add(b);
        assert_eq!(both.to_string(), "1100 kicks (mean), 1/2 at the time limit");
        let older = frame.drop("search_kicks").unwrap();
        assert_eq!(search_tally_values(&older).unwrap(), vec![None; 3]);
    }
}
