//! End-to-end tests of `orchestrator run` and `orchestrator report` on experiment files:
//! the real binary, the real fleet for training jobs, the real frames and figures.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

mod common;
use common::runs::{
    cells as csv_cells, frames, orchestrator, read, root, run, run_dir, same_frames, untimed,
};
use common::{p, text};

#[test]
fn untimed_drops_the_seconds_cell_of_quoted_rows() {
    let csv = "job,seconds,e\n\"a=1,b=2\",0.5,3\n";
    assert_eq!(untimed(csv), "job,e\n\"a=1,b=2\",3");
}

#[test]
fn quick_runs_end_to_end_and_report_redraws_it_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path().join("results");
    let o = run(&["run", "experiments/quick.toml", "--out", p(&results)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let run_dir = run_dir(&results, "quick");
    let files = [
        "manifest.json",
        "jobs.jsonl",
        "results.parquet",
        "results.csv",
        "curves.parquet",
        "curves.csv",
        "table5.md",
        "table5.csv",
        "fig3.png",
        "fig3.svg",
        "fig4.png",
        "fig4.svg",
        "fig5.png",
        "fig5.svg",
        "heatmap.png",
        "heatmap.svg",
        "README.md",
    ];
    for f in files {
        assert!(run_dir.join(f).exists(), "{f} is missing");
    }
    // 2 x 2 scales x 3 instances x (2 RL policies + 4 other methods).
    let csv = read(&run_dir.join("results.csv"));
    assert_eq!(csv.lines().count(), 1 + 4 * 3 * 6, "{csv}");
    assert!(
        csv.lines().skip(1).all(|l| l.contains(",true,")),
        "all feasible: {csv}"
    );
    // 4 training jobs of 48 episodes.
    assert_eq!(
        read(&run_dir.join("curves.csv")).lines().count(),
        1 + 4 * 48
    );
    let readme = read(&run_dir.join("README.md"));
    for want in [
        "![",
        "fig3.png",
        "fig4.png",
        "fig5.png",
        "heatmap.png",
        "### E(S)",
        "paper",
    ] {
        assert!(readme.contains(want), "README lacks {want}:\n{readme}");
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&read(&run_dir.join("manifest.json"))).unwrap();
    assert_eq!(manifest["finished"], true);
    assert_eq!(manifest["resolved"]["solve_jobs"], 72);
    assert!(
        manifest["machine"]["torch"]
            .as_str()
            .unwrap()
            .starts_with("2.11"),
        "{manifest}"
    );
    assert!(manifest["git_revision"].is_string() || manifest["git_revision"].is_null());

    // `report` redraws every table from the stored frames, byte for byte.
    let tables = [
        "results.csv",
        "curves.csv",
        "table5.csv",
        "table5.md",
        "README.md",
    ];
    let before: Vec<String> = tables.iter().map(|f| read(&run_dir.join(f))).collect();
    for f in tables.iter().chain(&["fig3.png", "fig5.svg"]) {
        std::fs::remove_file(run_dir.join(f)).unwrap();
    }
    let o = run(&["report", p(&run_dir)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for (f, b) in tables.iter().zip(&before) {
        assert_eq!(&read(&run_dir.join(f)), b, "{f} differs after `report`");
    }
    assert!(run_dir.join("fig3.png").exists() && run_dir.join("fig5.svg").exists());
}

/// A small grid with a training stage and a solve stage.
fn resumable(dir: &Path) -> PathBuf {
    let config = dir.join("resumable.toml");
    std::fs::write(
        &config,
        r#"name = "resumable"
reports = ["table5", "fig3"]

[train]
base = "experiments/train-quick.toml"
episodes = 96
validate_every = 48

[train.grid]
seed = [3, 4]

[solve]
repeats = 4
seed = 10
generations = 10

[solve.grid]
scale = ["10x3", "20x6"]
method = ["rsa", "greedy", "ga"]
"#,
    )
    .unwrap();
    config
}

/// The frames of `config` run whole, into `dir/whole`.
fn uninterrupted_frames(config: &Path, dir: &Path) -> [String; 3] {
    let whole = dir.join("whole");
    let o = run(&["run", p(config), "--out", p(&whole)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    frames(&run_dir(&whole, "resumable"))
}

#[test]
fn an_interrupted_grid_resumes_to_the_same_frames() {
    let dir = tempfile::tempdir().unwrap();
    let config = resumable(dir.path());
    let expected = uninterrupted_frames(&config, dir.path());

    // Ctrl-C in the middle of the first training job: the run stops with 130 and keeps
    // the job's checkpoint; --resume continues it and runs the rest.
    let cut = dir.path().join("cut");
    let mut child = orchestrator()
        .args(["run", p(&config), "--out", p(&cut)])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let curve = loop {
        let found = std::fs::read_dir(cut.join("resumable"))
            .ok()
            .and_then(|mut d| d.next())
            .map(|e| e.unwrap().path().join("train/seed=3/curve.csv"))
            .filter(|c| read_lines(c) > 20);
        if let Some(c) = found {
            break c;
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "the first training job never got going"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "stopped by Ctrl-C");
    let stopped_at = read_lines(&curve);
    assert!(
        stopped_at < 1 + 96,
        "stopped before the job's end ({stopped_at} lines)"
    );
    let run_cut = run_dir(&cut, "resumable");
    assert!(!run_cut.join("results.parquet").exists());
    let o = run(&["run", p(&config), "--out", p(&cut), "--resume"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    same_frames(&frames(&run_cut), &expected);

    // As if killed in the solve stage: the last solves gone, the last line torn.
    let jobs = read(&run_cut.join("jobs.jsonl"));
    let lines: Vec<&str> = jobs.lines().collect();
    assert_eq!(lines.len(), 2 + 2 * 4 * 3);
    let kept = lines[..lines.len() - 5].join("\n") + "\n" + &lines[lines.len() - 5][..30];
    std::fs::write(run_cut.join("jobs.jsonl"), kept).unwrap();
    for f in ["results.parquet", "results.csv", "table5.csv"] {
        std::fs::remove_file(run_cut.join(f)).unwrap();
    }
    let o = run(&["run", p(&config), "--out", p(&cut), "--resume"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("solving 5 jobs (19 done before)"), "{err}");
    assert!(
        !err.contains("training job 1/"),
        "no training job runs again: {err}"
    );
    same_frames(&frames(&run_cut), &expected);

    // Nothing to resume elsewhere is an error naming the folder.
    let o = run(&[
        "run",
        p(&config),
        "--out",
        p(&dir.path().join("none")),
        "--resume",
    ]);
    assert!(!o.status.success() && text(&o.stderr).contains("no runs of `resumable`"));
}

fn read_lines(path: &Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count())
}

#[test]
fn a_malformed_experiment_names_the_key_and_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path().join("results");
    let good = read(&root().join("experiments/quick.toml"));
    for (from, to, wanted) in [
        (
            "method = [\"rl-greedy\",",
            "method = [\"rl-magic\",",
            &["quick.toml", "line 31", "method", "rl-magic"][..],
        ),
        (
            "repeats = 3",
            "repeats = 3\nspeed = 4",
            &["line 24", "solve.speed", "unknown key"],
        ),
        (
            "uavs = [5, 10]",
            "uavs = { from = 10, to = 5 }",
            &["line 30", "solve.grid.uavs", "from <= to"],
        ),
        (
            "baseline = [\"none\", \"critic\"]",
            "baseline = [\"none\", \"crtic\"]",
            &["line 19", "baseline", "crtic"],
        ),
        (
            "\"heatmap\"]",
            "\"heatmaps\"]",
            &["line 7", "reports", "heatmaps"],
        ),
        ("seed = 1000", "seed = 1000\nseed = 2", &["line 25", "seed"]),
    ] {
        assert!(good.contains(from), "{from}");
        let path = dir.path().join("quick.toml");
        std::fs::write(&path, good.replacen(from, to, 1)).unwrap();
        let o = run(&["run", p(&path), "--out", p(&results)]);
        assert!(!o.status.success());
        let err = text(&o.stderr);
        for w in wanted {
            assert!(err.contains(w), "`{w}` not in: {err}");
        }
        assert!(!results.exists(), "a rejected file writes nothing");
    }
    let o = run(&["report", p(dir.path())]);
    assert!(!o.status.success() && text(&o.stderr).contains("manifest.json"));
}

#[test]
fn shards_run_by_hand_give_the_local_frames_and_each_job_once() {
    let dir = tempfile::tempdir().unwrap();
    let config = resumable(dir.path());
    let expected = uninterrupted_frames(&config, dir.path());

    // Three shards into one folder: the two training jobs get one each, the solves the third.
    let sharded = dir.path().join("sharded");
    for k in 0..3 {
        let shard = format!("{k}/3");
        let o = run(&["run", p(&config), "--dir", p(&sharded), "--shard", &shard]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(
            !sharded.join("results.csv").exists(),
            "a shard draws no report"
        );
    }
    let lines = |f: &str| read(&sharded.join(f)).lines().count();
    assert_eq!(lines("jobs-shard0of3.jsonl"), 1);
    assert_eq!(lines("jobs-shard1of3.jsonl"), 1);
    assert_eq!(lines("jobs-shard2of3.jsonl"), 2 * 4 * 3);
    // A run on the folder finds every job done and draws the reports.
    let o = run(&["run", p(&config), "--dir", p(&sharded)]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        !err.contains("training job 1/") && !err.contains("solving "),
        "{err}"
    );
    same_frames(&frames(&sharded), &expected);

    // Bad shards and Slurm options without Slurm are refused before anything runs.
    for (args, want) in [
        (&["--shard", "3/3", "--dir", "x"][..], "expected K/N"),
        (&["--shard", "0/2"][..], "--dir"),
        (
            &["--partition", "cpu"][..],
            "--partition is an option of --executor slurm",
        ),
        (
            &["--executor", "slurm", "--shard", "0/2", "--dir", "x"][..],
            "drop --executor slurm",
        ),
    ] {
        let mut all = vec!["run", p(&config)];
        all.extend_from_slice(args);
        let o = run(&all);
        assert!(!o.status.success(), "{args:?}");
        assert!(
            text(&o.stderr).contains(want),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
}

#[test]
fn a_shard_never_trains_a_named_policy_it_lacks() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = run(&[
        "run",
        "experiments/quick.toml",
        "--dir",
        p(&out),
        "--shard",
        "4/5",
    ]);
    assert!(!o.status.success());
    let err = text(&o.stderr);
    assert!(
        err.contains("policy `quick` is not trained yet") && err.contains("--policies-only"),
        "{err}"
    );
}

/// A small WTA file and a published table beside it, as in the public repository.
fn wta_folder(dir: &Path) -> PathBuf {
    let mut text = String::from("3 6 2\n");
    for j in 0..6 {
        text += &format!("{}\n", 10 + 7 * j);
    }
    for i in 0..3 {
        for j in 0..6 {
            text += &format!("{i} {j} {}\n", 0.2 + 0.1 * ((i * 5 + j * 3) % 7) as f64);
        }
    }
    std::fs::write(dir.join("wta_3x6x2.txt"), text).unwrap();
    std::fs::write(
        dir.join("results.csv"),
        "Approach: probchain\n\n,|W|,|T|,\\mi,delta,LB,UB,Gap,Time(s)\n,3,6,2,,1.0,99.0,99%,7200.0\n",
    )
    .unwrap();
    dir.join("wta_3x6x2.txt")
}

#[test]
fn a_grid_over_instance_files_reports_them_beside_the_published_table() {
    let dir = tempfile::tempdir().unwrap();
    let file = wta_folder(dir.path());
    let config = dir.path().join("wta.toml");
    let grid = |extra: &str| {
        format!(
            "name = \"wta\"\nreports = [\"wta\"]\n[solve]\nrepeats = 1\nexact_seconds = 30\n\
             search_seconds = 1\n{extra}[solve.grid]\nfile = [\"{}\"]\n\
             method = [\"greedy\", \"vlsn\", \"exact\"]\n",
            p(&file)
        )
    };
    std::fs::write(&config, grid("")).unwrap();
    let results = dir.path().join("results");
    let out = run(&["run", p(&config), "--out", p(&results)]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = read(&run_dir(&results, "wta").join("wta.md"));
    let row = md
        .lines()
        .find(|l| l.starts_with("| wta_3x6x2 "))
        .expect(&md);
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    // instance, best known, best LB, fastest proof, exact value, exact LB, gap, status, time,
    // memory, then (value, vs best known, time) for greedy and for vlsn.
    assert_eq!(&cells[2..5], ["99.0000", "1.0000", "not proven"], "{row}");
    assert_eq!(cells[8], "optimal", "{row}");
    let value = |k: usize| cells[k].parse::<f64>().unwrap();
    // The exact solver ran in a process of its own, so its peak is its own; the others
    // shared the run's process.
    assert!(
        cells[10].ends_with(" MiB") && !cells[10].contains("run"),
        "{row}"
    );
    let csv = read(&run_dir(&results, "wta").join("results.csv"));
    let header = csv_cells(csv.lines().next().unwrap());
    let column = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (method, of) = (column("method"), column("peak_rss_of"));
    let mut scopes: Vec<(String, String)> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let c = csv_cells(l);
            (c[method].to_string(), c[of].to_string())
        })
        .collect();
    scopes.sort();
    let want = [("exact", "solve"), ("greedy", "run"), ("vlsn", "run")];
    let want: Vec<(String, String)> = want.map(|(m, o)| (m.into(), o.into())).into();
    assert_eq!(scopes, want, "{csv}");
    // Its process links the solvers and not libtorch, which alone maps about 140 MiB.
    let peak = column("peak_rss_mib");
    for line in csv.lines().skip(1) {
        let c = csv_cells(line);
        if c[method] == "exact" {
            let mib: f64 = c[peak].parse().expect(line);
            assert!(mib > 0.0 && mib < 64.0, "{line}");
        }
    }
    // vlsn's time is followed by its work; on an instance this small it ends on its own,
    // and only the search has any.
    assert!(cells[16].ends_with(" kicks, ended)"), "{row}");
    let kicks = column("search_kicks");
    for line in csv.lines().skip(1) {
        let c = csv_cells(line);
        assert_eq!(c[kicks].is_empty(), c[method] != "vlsn", "{line}");
    }
    let (exact, lower, greedy, vlsn) = (value(5), value(6), value(11), value(14));
    assert!(
        lower <= exact + 1e-9 && exact <= vlsn + 1e-9 && vlsn <= greedy + 1e-9,
        "{row}"
    );

    // A file brings its own instance: a generator key beside it is an error naming it.
    std::fs::write(&config, grid("scale = \"10x3\"\n")).unwrap();
    let out = run(&["run", p(&config), "--out", p(&results)]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(err.contains("solve.scale") && err.contains("file"), "{err}");
}

#[test]
fn every_committed_experiment_and_training_file_checks_out_in_a_dry_run() {
    let listing = |dir: &Path| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
            .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        v.sort();
        v
    };
    let results = listing(&root().join("results"));
    let checkpoints = listing(&root().join("checkpoints"));
    let files: Vec<PathBuf> = listing(&root().join("experiments"))
        .into_iter()
        .filter(|f| f.extension().is_some_and(|e| e == "toml"))
        .collect();
    assert!(files.len() >= 10, "{files:?}");
    let dir = tempfile::tempdir().unwrap();
    for file in &files {
        let name = file.file_name().unwrap().to_str().unwrap();
        let relative = format!("experiments/{name}");
        // Training files are named train-*.toml; every other file is an experiment grid.
        let command = if name.starts_with("train-") {
            "train"
        } else {
            "run"
        };
        // A training file may leave `out` to its caller (train-quick.toml does).
        let nowhere = dir.path().join("never-written");
        let mut args = vec![command, &relative, "--dry-run"];
        if command == "train" {
            args.extend(["--out", p(&nowhere)]);
        }
        let o = run(&args);
        assert!(
            !nowhere.exists(),
            "{relative}: the dry run wrote {nowhere:?}"
        );
        // The public WTA instances live outside the repository (../shared/wta, never
        // committed): on a machine without them, a file that reads them must fail its dry
        // run by naming the missing file, once.
        let wta = std::fs::read_to_string(root().join(&relative)).unwrap();
        if wta.contains("../shared/wta/") && !root().join("../shared/wta").is_dir() {
            let err = text(&o.stderr);
            assert!(
                !o.status.success()
                    && err.contains("../shared/wta/")
                    && err.matches("No such file").count() == 1,
                "{relative}: {err}"
            );
            continue;
        }
        assert!(
            o.status.success(),
            "orchestrator {command} {relative} --dry-run: {}",
            text(&o.stderr)
        );
        let out = text(&o.stdout);
        let want = if command == "train" {
            "episodes in updates of"
        } else {
            "solve jobs"
        };
        assert!(out.contains(want), "{relative}: {out}");
    }
    // A dry run writes nothing.
    assert_eq!(listing(&root().join("results")), results);
    assert_eq!(listing(&root().join("checkpoints")), checkpoints);
    // And a broken file fails it with the file and the key.
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "base = \"experiments/train-10x3.toml\"\nlr_schedule = \"linear\"\n",
    )
    .unwrap();
    let o = run(&["train", p(&bad), "--dry-run"]);
    let err = text(&o.stderr);
    assert!(
        !o.status.success() && err.contains("bad.toml") && err.contains("lr_schedule"),
        "{err}"
    );
}
