//! `orchestrator run --executor slurm` on a real one-node Slurm cluster, started by the
//! test (`scripts/slurm-cluster.sh`, Debian's slurmctld, slurmd and munge) and stopped at
//! its end. It needs root; without it, the test says so and checks nothing.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

mod common;
use common::runs::{frames, orchestrator, read, root, run_dir, same_frames};
use common::{p, text};

/// The cluster, stopped when dropped.
struct Cluster {
    dir: tempfile::TempDir,
}

impl Cluster {
    fn start() -> Cluster {
        let dir = tempfile::tempdir().unwrap();
        let o = Command::new(root().join("scripts/slurm-cluster.sh"))
            .args(["start", p(dir.path())])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "the cluster did not start: {}{}",
            text(&o.stdout),
            text(&o.stderr)
        );
        Cluster { dir }
    }

    fn conf(&self) -> PathBuf {
        self.dir.path().join("slurm.conf")
    }

    /// A Slurm command against this cluster.
    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", self.conf());
        c
    }

    /// The orchestrator, with this cluster's configuration.
    fn orchestrator(&self, args: &[&str]) -> Output {
        orchestrator()
            .env("SLURM_CONF", self.conf())
            .args(args)
            .output()
            .unwrap()
    }

    /// `orchestrator run experiments/quick.toml --out OUT --executor slurm EXTRA...`; its
    /// stderr, once it succeeded.
    fn run_quick(&self, out: &Path, extra: &[&str]) -> String {
        let mut args = vec![
            "run",
            "experiments/quick.toml",
            "--out",
            p(out),
            "--executor",
            "slurm",
        ];
        args.extend_from_slice(extra);
        let o = self.orchestrator(&args);
        let err = text(&o.stderr);
        assert!(o.status.success(), "{err}");
        err
    }

    /// Waits until none of job `id`'s tasks is pending or running.
    fn wait_idle(&self, id: &str) {
        let started = Instant::now();
        loop {
            let o = self
                .command("squeue")
                .args(["-h", "-r", "-j", id, "-o", "%T"])
                .output()
                .unwrap();
            let states = text(&o.stdout);
            if !states
                .lines()
                .any(|s| ["PENDING", "RUNNING", "CONFIGURING", "COMPLETING"].contains(&s.trim()))
            {
                return;
            }
            assert!(
                started.elapsed() < Duration::from_secs(600),
                "job {id} never ended: {states}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(root().join("scripts/slurm-cluster.sh"))
            .args(["stop", p(self.dir.path())])
            .status();
    }
}

/// How many records each job has over the run folder's jobs files.
fn records(dir: &Path) -> HashMap<String, usize> {
    let mut count = HashMap::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        if !(name.starts_with("jobs") && name.ends_with(".jsonl")) {
            continue;
        }
        for line in read(&path).lines() {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            let id = v["job"]
                .as_str()
                .or(v["name"].as_str())
                .unwrap()
                .to_string();
            *count.entry(id).or_default() += 1;
        }
    }
    count
}

#[test]
fn quick_on_slurm_gives_the_local_frames_and_a_cancelled_task_resumes() {
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: a Slurm cluster needs root");
        return;
    }
    let cluster = Cluster::start();
    let dir = tempfile::tempdir().unwrap();
    let local = dir.path().join("local");
    let o = cluster.orchestrator(&["run", "experiments/quick.toml", "--out", p(&local)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let expected = frames(&run_dir(&local, "quick"));

    // The whole grid as one array of four shards, after the job that trains the policy.
    let slurm = dir.path().join("slurm");
    let err = cluster.run_quick(&slurm, &["--shards", "4"]);
    assert!(err.contains("submitted 4 of 4 shards"), "{err}");
    let run = run_dir(&slurm, "quick");
    same_frames(&frames(&run), &expected);
    for k in 0..4 {
        assert!(run.join(format!("jobs-shard{k}of4.jsonl")).exists());
    }
    assert!(run.join("jobs-policies.jsonl").exists());
    assert!(records(&run).values().all(|&n| n == 1));

    // Detached; one array task cancelled mid-run, once its training job has started: the
    // run is then incomplete, says which task, and a resume submits only that shard.
    let cut = dir.path().join("cut");
    cluster.run_quick(&cut, &["--shards", "4", "--detach"]);
    let run = run_dir(&cut, "quick");
    let submitted: serde_json::Value =
        serde_json::from_str(&read(&run.join("slurm/slurm.json"))).unwrap();
    let array = submitted["submissions"][1]["job"]
        .as_str()
        .unwrap()
        .to_string();
    let log = run.join(format!("slurm/{array}_0.log"));
    let started = Instant::now();
    while !std::fs::read_to_string(&log).is_ok_and(|t| t.contains("training job")) {
        assert!(
            started.elapsed() < Duration::from_secs(600),
            "shard 0 never started"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = cluster
        .command("scancel")
        .arg(format!("{array}_0"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    cluster.wait_idle(&array);
    let o = cluster.orchestrator(&["status", p(&run)]);
    let status = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        status.contains(&format!(
            "shard 0/4 has jobs missing: Slurm job {array}_0, CANCELLED"
        )),
        "{status}"
    );
    assert!(status.contains(&format!("slurm/{array}_0.log")), "{status}");
    let err = cluster.run_quick(&cut, &["--resume"]);
    assert!(err.contains("submitted 1 of 4 shards"), "{err}");
    assert!(
        !err.contains("named policies"),
        "the policy is not trained again: {err}"
    );
    same_frames(&frames(&run), &expected);
    let records = records(&run);
    assert_eq!(records.len(), 1 + 4 + 72, "{records:?}");
    assert!(
        records.values().all(|&n| n == 1),
        "every job exactly once: {records:?}"
    );
}
