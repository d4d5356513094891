//! End-to-end tests of the fleet: the real `orchestrator`, `learner` and `worker` binaries
//! over real iceoryx2 shared memory.

use std::process::Child;
use std::time::Duration;

mod common;
use common::fleet::{config, curve_rows, json, orchestrator, train, wait_until};
use common::{curve_episodes, p, text};

/// The pids of the processes whose command line contains `needle`.
fn pids_of(needle: &str) -> Vec<i32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let cmdline = std::fs::read(entry.path().join("cmdline")).unwrap_or_default();
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if cmdline.contains(needle) {
            out.push(pid);
        }
    }
    out
}

fn kill(pid: i32, signal: i32) {
    // SAFETY: kill with a pid and a valid signal number.
    unsafe {
        libc::kill(pid, signal);
    }
}

#[test]
fn two_workers_deliver_every_episode_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = train(
        &config(dir.path(), 64),
        &out,
        &["--workers", "2", "--max-policy-lag", "1"],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(curve_rows(&out), 64);
    let summary = json(&out.join("learner-summary.json"));
    assert_eq!(summary["learned"], 64);
    assert_eq!(summary["received"], 64, "{summary}");
    assert_eq!(summary["torn"], 0);
    assert_eq!(summary["dropped_repeat"], 0);
    let workers = json(&out.join("workers.json"));
    let incarnations = summary["incarnations"].as_array().unwrap();
    assert_eq!(incarnations.len(), 2);
    for log in incarnations {
        assert_eq!(log["gaps"], 0);
        assert_eq!(log["repeats"], 0);
        assert_eq!(log["first_seq"], 0);
        let received = log["received"].as_u64().unwrap();
        assert_eq!(log["last_seq"].as_u64().unwrap() + 1, received);
        // What each worker says it sent is what the learner got from it.
        let worker = workers
            .as_array()
            .unwrap()
            .iter()
            .find(|w| w["slot"] == log["worker"] && w["incarnation"] == log["incarnation"])
            .unwrap();
        assert_eq!(
            worker["episodes_sent"].as_u64().unwrap(),
            received,
            "{worker}"
        );
        assert_eq!(worker["finished"], true);
    }
}

#[test]
fn lag_zero_with_one_or_two_workers_is_the_single_process_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path(), 48);
    let single = dir.path().join("single");
    let o = train(&config, &single, &["--workers", "0", "--threads", "1"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let b = std::fs::read_to_string(single.join("curve.csv")).unwrap();
    assert_eq!(b.lines().count(), 49);
    for workers in ["1", "2"] {
        let fleet = dir.path().join(format!("fleet-{workers}"));
        let o = train(
            &config,
            &fleet,
            &[
                "--workers",
                workers,
                "--max-policy-lag",
                "0",
                "--threads",
                "1",
            ],
        );
        assert!(o.status.success(), "{}", text(&o.stderr));
        let a = std::fs::read_to_string(fleet.join("curve.csv")).unwrap();
        assert_eq!(a, b, "{workers} workers");
    }
}

#[test]
fn a_killed_worker_is_restarted_and_the_run_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run: Child = orchestrator()
        .args([
            "train",
            p(&config(dir.path(), 1200)),
            "--out",
            p(&out),
            "--workers",
            "2",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let plan = out.join("fleet.json");
    let worker = format!("--plan {} --slot 0", plan.display());
    wait_until("episodes", Duration::from_secs(60), || {
        curve_rows(&out) >= 64
    });
    let pids = pids_of(&worker);
    assert_eq!(pids.len(), 1, "one worker in slot 0");
    kill(pids[0], libc::SIGKILL);
    let o = run.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("1 restarts"),
        "{}",
        text(&o.stdout)
    );
    assert_eq!(curve_rows(&out), 1200);
    let summary = json(&out.join("learner-summary.json"));
    assert_eq!(summary["learned"], 1200);
    assert_eq!(summary["torn"], 0);
    let incarnations = summary["incarnations"].as_array().unwrap();
    assert!(
        incarnations
            .iter()
            .any(|l| l["worker"] == 0 && l["incarnation"] == 1),
        "the restarted worker delivered: {summary}"
    );
    assert!(
        incarnations
            .iter()
            .all(|l| l["gaps"] == 0 && l["repeats"] == 0)
    );
}

/// Kills the whole run (orchestrator, learner, workers) and starts a new one in the same
/// folder: it must start without any manual clean-up.
#[test]
fn a_new_run_after_a_killed_run_starts_cleanly() {
    use std::os::unix::process::CommandExt;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let config = config(dir.path(), 100_000);
    let mut run = orchestrator()
        .args(["train", p(&config), "--out", p(&out), "--workers", "2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .process_group(0)
        .spawn()
        .unwrap();
    let group = run.id() as i32;
    wait_until("episodes", Duration::from_secs(60), || {
        curve_rows(&out) >= 32
    });
    kill(-group, libc::SIGKILL);
    assert!(!run.wait().unwrap().success());
    let plan = out.join("fleet.json").display().to_string();
    wait_until(
        "the run's processes to die",
        Duration::from_secs(10),
        || pids_of(&plan).is_empty(),
    );
    let short = dir.path().join("short.toml");
    std::fs::write(
        &short,
        std::fs::read_to_string(&config)
            .unwrap()
            .replace("episodes = 100000", "episodes = 32"),
    )
    .unwrap();
    let o = train(&short, &out, &["--workers", "2"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(json(&out.join("learner-summary.json"))["learned"], 32);
}

#[test]
fn ctrl_c_stops_the_fleet_keeps_the_checkpoint_and_resumes() {
    use std::os::unix::process::CommandExt;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let config = config(dir.path(), 100_000);
    let mut run = orchestrator()
        .args(["train", p(&config), "--out", p(&out), "--workers", "2"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .process_group(0)
        .spawn()
        .unwrap();
    wait_until("episodes", Duration::from_secs(60), || {
        curve_rows(&out) >= 32
    });
    // What a terminal's Ctrl-C does: SIGINT to the whole process group.
    kill(-(run.id() as i32), libc::SIGINT);
    let status = run.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let plan = out.join("fleet.json").display().to_string();
    assert!(pids_of(&plan).is_empty(), "no process of the run is left");
    let done = curve_rows(&out);
    assert!(done >= 32 && out.join("policy.safetensors").exists());
    // --episodes is the run's total: the resumed run trains what it lacks.
    let total = (done + 16).to_string();
    let o = train(
        &config,
        &out,
        &["--workers", "2", "--resume", "--episodes", &total],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let episodes = curve_episodes(&out);
    assert_eq!(
        episodes.len(),
        *episodes.last().unwrap(),
        "each episode once"
    );
    assert_eq!(episodes.len(), done + 16);
    let said = format!("{} episodes (16 in this run", done + 16);
    assert!(text(&o.stdout).contains(&said), "{}", text(&o.stdout));
}
