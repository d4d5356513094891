//! Remote rollout workers over Zenoh, end to end: the real `orchestrator train --listen`,
//! `learner` and `worker --connect` binaries. On loopback: a remote worker's episodes are
//! learned and the curve is the single-process one at lag 0; a wrong secret is refused; a
//! peer that sends malformed episodes changes nothing. Across two hosts (two network
//! namespaces joined by a veth pair, made by the test as root and removed at its end): the
//! same, and a link cut mid-run, after which the learner drops the remote worker and a
//! local one replays its tasks.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use zenoh::Wait as _;

mod common;
use common::fleet::{bin_dir, config, curve_rows, json, orchestrator, wait_until};
use common::{p, text};

/// A free TCP port on this host (bound, then let go).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `program`, inside a namespace when `prefix` is `ip netns exec NS`.
fn command_in(prefix: &[&str], program: &Path) -> Command {
    match prefix {
        [] => Command::new(program),
        [first, rest @ ..] => {
            let mut c = Command::new(first);
            c.args(rest).arg(program);
            c
        }
    }
}

/// `orchestrator train` with one local and one remote slot, lag 0, one learner thread.
fn listening_train(
    prefix: &[&str],
    config: &Path,
    out: &Path,
    listen: &str,
    hang: &str,
    extra: &[&str],
) -> Child {
    let program = PathBuf::from(orchestrator().get_program());
    command_in(prefix, &program)
        .args(["train", p(config), "--out", p(out), "--device", "cpu"])
        .args(["--workers", "1", "--max-policy-lag", "0", "--threads", "1"])
        .args([
            "--listen",
            listen,
            "--remote-workers",
            "1",
            "--hang-timeout",
            hang,
        ])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A remote worker joining `endpoint` with the secret in `secret`.
fn remote_worker(prefix: &[&str], endpoint: &str, secret: &Path, log: &Path) -> Child {
    command_in(prefix, &bin_dir().join("worker"))
        .args(["--connect", endpoint, "--secret-file", p(secret)])
        .args(["--join-timeout", "30"])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap()
}

fn single_process_curve(config: &Path, dir: &Path) -> String {
    let single = dir.join("single");
    let o = orchestrator()
        .args(["train", p(config), "--out", p(&single), "--device", "cpu"])
        .args(["--workers", "0", "--threads", "1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    std::fs::read_to_string(single.join("curve.csv")).unwrap()
}

/// Waits for a training run; its stderr.
fn finish(child: Child) -> String {
    let o = child.wait_with_output().unwrap();
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    err
}

/// The run's secret in `out`, once the learner has written it.
fn secret_of(out: &Path) -> PathBuf {
    let secret = out.join("remote.secret");
    wait_until("the run's secret", Duration::from_secs(120), || {
        secret.exists()
    });
    secret
}

/// Waits for the run and its remote worker; the run's curve must be `expected`, and one
/// remote worker must have joined and sent episodes. The learner's summary.
fn joined_run(train: Child, mut worker: Child, out: &Path, expected: &str) -> serde_json::Value {
    finish(train);
    assert!(worker.wait().unwrap().success());
    assert_eq!(
        std::fs::read_to_string(out.join("curve.csv")).unwrap(),
        expected
    );
    let summary = json(&out.join("learner-summary.json"));
    assert_eq!(summary["remote_joined"], 1, "{summary}");
    assert!(
        remote_received(&summary) > 0,
        "no episodes of the remote slot: {summary}"
    );
    summary
}

/// Episodes the learner received from the remote slot (slot 1, its first incarnation).
fn remote_received(summary: &serde_json::Value) -> u64 {
    summary["incarnations"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["worker"] == 1 && l["incarnation"] == 0)
        .map(|l| l["received"].as_u64().unwrap())
        .sum()
}

/// Puts `bytes` on the episodes key as a peer holding the secret.
fn put_raw(endpoint: &str, secret: &Path, messages: &[Vec<u8>]) {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"client\"".to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("connect/endpoints", format!("[\"{endpoint}\"]")),
        ("transport/auth/usrpwd/user", "\"worker\"".into()),
        (
            "transport/auth/usrpwd/password",
            format!("\"{}\"", std::fs::read_to_string(secret).unwrap().trim()),
        ),
    ] {
        c.insert_json5(k, &v).unwrap();
    }
    let session = zenoh::open(c).wait().unwrap();
    for m in messages {
        session
            .put(uav_remote::keys::EPISODES, m.clone())
            .wait()
            .unwrap();
    }
    session.close().wait().unwrap();
}

/// Malformed episodes: not a message, a bad checksum, a task far outside the run.
fn malformed() -> Vec<Vec<u8>> {
    let h = uav_fleet::EpisodeHeader {
        task: 1 << 40,
        steps: 1,
        steps_cap: 1,
        rollouts: 1,
        n_uavs: 1,
        n_targets: 1,
        ..Default::default()
    };
    let words = vec![7u64; h.shape().words()];
    let good_shape = uav_remote::wire::encode_episode(&h, &words);
    let mut bad_sum = good_shape.clone();
    *bad_sum.last_mut().unwrap() ^= 0x10;
    vec![b"not an episode".to_vec(), bad_sum, good_shape]
}

#[test]
fn a_remote_worker_on_loopback_learns_like_a_local_one_and_bad_peers_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path(), 48);
    let expected = single_process_curve(&config, dir.path());
    let out = dir.path().join("remote");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let train = listening_train(&[], &config, &out, &endpoint, "60", &[]);
    let secret = secret_of(&out);
    let mode =
        std::os::unix::fs::PermissionsExt::mode(&std::fs::metadata(&secret).unwrap().permissions());
    assert_eq!(mode & 0o777, 0o600);

    // A worker with a wrong secret is refused.
    let wrong = dir.path().join("wrong.secret");
    std::fs::write(&wrong, "0123456789abcdef0123456789abcdef\n").unwrap();
    let o = Command::new(bin_dir().join("worker"))
        .args([
            "--connect",
            &endpoint,
            "--secret-file",
            p(&wrong),
            "--join-timeout",
            "3",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("refused"), "{}", text(&o.stderr));

    // A peer with the secret sends malformed episodes; then the real worker joins.
    put_raw(&endpoint, &secret, &malformed());
    let worker = remote_worker(&[], &endpoint, &secret, &dir.path().join("worker.log"));
    let summary = joined_run(train, worker, &out, &expected);
    assert_eq!(summary["malformed"], 3, "{summary}");
    assert!(
        summary["remote_auth_refused"].as_u64().unwrap() >= 1,
        "the wrong secret's sessions are counted: {summary}"
    );
    assert_eq!(curve_rows(&out), 48);
}

/// Two network namespaces joined by a veth pair, removed when dropped.
struct Hosts;

const A: &str = "uavtest-a";
const B: &str = "uavtest-b";

fn ip(args: &[&str]) {
    let o = Command::new("ip").args(args).output().unwrap();
    assert!(
        o.status.success(),
        "ip {}: {}",
        args.join(" "),
        text(&o.stderr)
    );
}

impl Hosts {
    fn make() -> Hosts {
        let _ = Command::new("ip").args(["netns", "del", A]).output();
        let _ = Command::new("ip").args(["netns", "del", B]).output();
        let hosts = Hosts;
        ip(&["netns", "add", A]);
        ip(&["netns", "add", B]);
        ip(&[
            "link", "add", "uavA", "type", "veth", "peer", "name", "uavB",
        ]);
        ip(&["link", "set", "uavA", "netns", A]);
        ip(&["link", "set", "uavB", "netns", B]);
        ip(&["-n", A, "addr", "add", "10.77.0.1/24", "dev", "uavA"]);
        ip(&["-n", B, "addr", "add", "10.77.0.2/24", "dev", "uavB"]);
        for (ns, dev) in [(A, "uavA"), (B, "uavB")] {
            ip(&["-n", ns, "link", "set", dev, "up"]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        hosts
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "del", A]).output();
        let _ = Command::new("ip").args(["netns", "del", B]).output();
    }
}

fn in_ns(ns: &'static str) -> [&'static str; 4] {
    ["ip", "netns", "exec", ns]
}

#[test]
fn across_two_hosts_a_remote_worker_counts_and_a_cut_link_is_replayed_locally() {
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: network namespaces need root");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path(), 96);
    let expected = single_process_curve(&config, dir.path());
    let _hosts = Hosts::make();
    let endpoint = "tcp/10.77.0.1:7447";

    // The whole run with the remote worker in the other namespace, started by the
    // orchestrator itself (`--remote-launch`, as with `ssh HOST`).
    let out = dir.path().join("across");
    let train = listening_train(
        &in_ns(A),
        &config,
        &out,
        endpoint,
        "60",
        &["--remote-launch", &format!("ip netns exec {B}")],
    );
    finish(train);
    assert_eq!(
        std::fs::read_to_string(out.join("curve.csv")).unwrap(),
        expected
    );
    let summary = json(&out.join("learner-summary.json"));
    assert_eq!(summary["remote_joined"], 1, "{summary}");
    assert!(remote_received(&summary) > 0, "{summary}");

    // The link cut once the remote worker has played some tasks: after the hang timeout
    // its slot goes to a local worker, and the curve is still the single-process one.
    let out = dir.path().join("cut");
    let train = listening_train(&in_ns(A), &config, &out, endpoint, "4", &[]);
    let secret = secret_of(&out);
    let mut worker = remote_worker(&in_ns(B), endpoint, &secret, &dir.path().join("w2.log"));
    wait_until("the first updates", Duration::from_secs(300), || {
        curve_rows(&out) >= 16
    });
    ip(&["-n", B, "link", "set", "uavB", "down"]);
    let err = finish(train);
    let _ = worker.kill();
    let _ = worker.wait();
    assert_eq!(
        std::fs::read_to_string(out.join("curve.csv")).unwrap(),
        expected,
        "{err}"
    );
    let workers = json(&out.join("workers.json"));
    let slot1: Vec<&serde_json::Value> = workers
        .as_array()
        .unwrap()
        .iter()
        .filter(|w| w["slot"] == 1)
        .collect();
    assert!(
        slot1.iter().any(|w| w["remote"] == true) && slot1.iter().any(|w| w["remote"] == false),
        "the remote slot was replayed locally: {workers}"
    );
}
