//! Running `orchestrator run` from the tests, and comparing what runs wrote.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The orchestrator, run from the repository root (experiment files name paths from it).
pub fn orchestrator() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
    c.current_dir(root());
    c
}

pub fn run(args: &[&str]) -> Output {
    orchestrator()
        .args(args)
        .output()
        .expect("the orchestrator binary runs")
}

/// The only run folder of experiment `name` under `results`.
pub fn run_dir(results: &Path, name: &str) -> PathBuf {
    let dirs: Vec<PathBuf> = std::fs::read_dir(results.join(name))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs[0].clone()
}

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A CSV line's cells (a quoted cell may hold commas).
pub fn cells(line: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let (mut start, mut quoted) = (0, false);
    for (i, c) in line.char_indices() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => {
                out.push(&line[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&line[start..]);
    out
}

/// The columns that measure the machine, not the computation: they differ between runs.
const MEASURED: [&str; 4] = [
    "seconds",
    "peak_rss_mib",
    "search_kicks",
    "search_timed_out",
];

/// A CSV without its timing, memory and search-work columns (they differ between runs;
/// nothing else may).
pub fn untimed(csv: &str) -> String {
    let mut lines = csv.lines();
    let header = cells(lines.next().unwrap_or(""));
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !MEASURED.contains(&header[i]))
        .collect();
    let pick = |row: Vec<&str>| {
        keep.iter()
            .map(|&i| row.get(i).copied().unwrap_or(""))
            .collect::<Vec<_>>()
            .join(",")
    };
    std::iter::once(pick(header.clone()))
        .chain(lines.map(|l| pick(cells(l))))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The run's frames, timing columns aside: results, curves, table5.
pub fn frames(run_dir: &Path) -> [String; 3] {
    [
        untimed(&read(&run_dir.join("results.csv"))),
        read(&run_dir.join("curves.csv")),
        untimed(&read(&run_dir.join("table5.csv"))),
    ]
}

/// Equal frames, or a panic that shows the first line that differs.
pub fn same_frames(got: &[String; 3], want: &[String; 3]) {
    for ((g, w), name) in got
        .iter()
        .zip(want)
        .zip(["results.csv", "curves.csv", "table5.csv"])
    {
        if g != w {
            let (i, (a, b)) = g
                .lines()
                .zip(w.lines())
                .enumerate()
                .find(|(_, (a, b))| a != b)
                .unwrap_or((0, ("(lengths differ)", "")));
            panic!("{name} differs at line {}:\n  got  {a}\n  want {b}", i + 1);
        }
    }
}
