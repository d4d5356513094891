//! `bench transport`'s Zenoh rows: episodes as the remote workers send them (the played
//! part of each record under its checksum, `uav_remote::wire`), over Zenoh TCP with the
//! run's user-password authentication, decoded, checked and held by the receiver as the
//! learner does (into a pool of buffers, a window at a time). On loopback in this process;
//! with `--namespaces` (root), between two processes in two network namespaces joined by a
//! veth pair, which the bench makes and removes.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use uav_fleet::EpisodeHeader;
use uav_model::sim::RecordBuf;
use uav_remote::wire::{decode_episode, frame_episode};
use uav_remote::{RecordPool, Secret, keys, session};

use super::measure::{Measured, episode, process_cpu, tempfile_dir, thread_cpu};
use zenoh::Wait as _;
use zenoh::qos::CongestionControl;

fn header(rec: &RecordBuf, k: u64) -> EpisodeHeader {
    EpisodeHeader::of((0, 0, k), k, 0, rec.shape, rec.steps)
}

/// A secret and its dictionary in `dir`.
fn secret_in(dir: &Path) -> anyhow::Result<(Secret, PathBuf, PathBuf)> {
    let secret = Secret::generate()?;
    let (path, users) = (dir.join("bench.secret"), dir.join("bench.users"));
    secret.write(&path)?;
    secret.write_dictionary(&users)?;
    Ok((secret, path, users))
}

/// Episodes the receiver holds before it drops them all, as the learner holds an update's
/// (the default training file's 64), decoded into buffers it then uses again.
const HELD: usize = 64;

/// How long the receiver sleeps when nothing has arrived: the learner's own pause between
/// looks at its inputs (`FleetRollouts::gather`, one `FleetNode::tick` of 1 ms).
const LOOK: Duration = Duration::from_millis(1);

/// Receives `n` episodes on `endpoint` as the learner does: subscribed with the learner's
/// queue (`uav_remote::episode_queue`), it takes every message that has arrived
/// (`try_recv`, as `RemoteHub::episodes`), decoding and checking each, and sleeps
/// [`LOOK`] when there is none, so Zenoh's threads queue what arrives in between and no
/// message wakes the receiving thread. It holds the episodes in windows of [`HELD`]. The
/// first window only fills the pool of buffers: the clock starts with the message after it,
/// so what is measured is the steady state of a long run. `ready` is called once the
/// listener is up.
fn receive(
    endpoint: &str,
    secret: &Secret,
    users: &Path,
    (n, max_words): (usize, usize),
    cpu: fn() -> f64,
    ready: impl FnOnce(),
) -> anyhow::Result<Measured> {
    let session = session::listen(endpoint, secret, users)?;
    let sub = session
        .declare_subscriber(keys::EPISODES)
        .with(uav_remote::episode_queue(HELD))
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing: {e}"))?;
    ready();
    let (mut start, mut cpu0) = (Instant::now(), 0.0);
    let (mut received, mut bytes, mut wire) = (0, 0u64, 0u64);
    let (pool, mut held) = (RecordPool::new(HELD), Vec::with_capacity(HELD));
    let mut counting = false;
    let mut last = Instant::now();
    while received < n {
        let Some(sample) = sub
            .try_recv()
            .map_err(|e| anyhow::anyhow!("receiving: {e}"))?
        else {
            anyhow::ensure!(
                last.elapsed() < Duration::from_secs(60),
                "no episode for 60 s"
            );
            std::thread::sleep(LOOK);
            continue;
        };
        last = Instant::now();
        if !counting && received >= HELD {
            (start, cpu0, counting) = (Instant::now(), cpu(), true);
        }
        let (h, words) = decode_episode(&sample.payload().to_bytes(), max_words, &pool)?;
        std::hint::black_box(words.iter().step_by(512).fold(0, |a, &w| a ^ w));
        if counting {
            bytes += h.shape().words() as u64 * 8;
            wire += sample.payload().len() as u64;
        }
        received += 1;
        held.push(words);
        if held.len() == HELD {
            held.clear();
        }
    }
    Ok(Measured {
        seconds: start.elapsed().as_secs_f64(),
        bytes,
        wire_bytes: wire,
        receiver_cpu: cpu() - cpu0,
    })
}

/// Sends `n` episodes of `rec` to `endpoint`. The record is made compact once, as a
/// worker's rollout writes its record once; each message is then framed afresh (header,
/// checksum, copy), as iceoryx2's producer copies the record and its checksum into each
/// sample. So the rows time the transport and the receiver, not the sender's compaction,
/// which had held the 50x10 rows to about 3,500 messages a second.
fn send(endpoint: &str, secret: &Secret, rec: &RecordBuf, n: usize) -> anyhow::Result<()> {
    let compact = rec.record().compact();
    let session = session::connect(endpoint, secret)?;
    let publisher = session
        .declare_publisher(keys::EPISODES)
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the publisher: {e}"))?;
    // Let the subscriber's declaration reach this session before the first put.
    std::thread::sleep(Duration::from_millis(300));
    for k in 0..n as u64 {
        publisher
            .put(frame_episode(&header(rec, k), &compact))
            .wait()
            .map_err(|e| anyhow::anyhow!("putting: {e}"))?;
    }
    // Zenoh sends in the background: give it the time to flush before closing.
    std::thread::sleep(Duration::from_millis(500));
    Ok(())
}

/// A free port on loopback.
fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// Sender and receiver threads in this process, over loopback TCP.
pub fn loopback(rec: &RecordBuf, n: usize) -> anyhow::Result<Measured> {
    let dir = tempfile_dir()?;
    let (secret, _, users) = secret_in(&dir)?;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let (tx, rx) = std::sync::mpsc::channel();
    let m = std::thread::scope(|scope| {
        let receiver = scope.spawn(|| {
            receive(
                &endpoint,
                &secret,
                &users,
                (n, rec.shape.words()),
                thread_cpu,
                || tx.send(()).unwrap(),
            )
        });
        rx.recv().context("the receiver never listened")?;
        send(&endpoint, &secret, rec, n)?;
        receiver.join().expect("the receiver thread")
    });
    let _ = std::fs::remove_dir_all(&dir);
    m
}

/// `bench zenoh-peer`: one end of the namespaces bench, run inside a namespace.
#[derive(clap::Args)]
pub struct PeerArgs {
    /// receive (listens; prints seconds, bytes and process CPU seconds) or send.
    #[arg(long)]
    role: String,
    #[arg(long)]
    endpoint: String,
    #[arg(long)]
    secret_file: PathBuf,
    #[arg(long)]
    scale: String,
    #[arg(long)]
    rollouts: usize,
    #[arg(long)]
    episodes: usize,
}

pub fn peer(a: PeerArgs) -> anyhow::Result<()> {
    let secret = Secret::read(&a.secret_file)?;
    match a.role.as_str() {
        "receive" => {
            let users = a.secret_file.with_extension("users");
            let ready = a.secret_file.with_extension("ready");
            let (u, v) = uav_model::generator::parse_scale(&a.scale).context("--scale")?;
            let max_words = episode(u, v, a.rollouts, 1).shape.words();
            let m = receive(
                &a.endpoint,
                &secret,
                &users,
                (a.episodes, max_words),
                process_cpu,
                || {
                    let _ = std::fs::write(&ready, "");
                },
            )?;
            println!(
                "{} {} {} {}",
                m.seconds, m.bytes, m.wire_bytes, m.receiver_cpu
            );
        }
        "send" => {
            let (u, v) = uav_model::generator::parse_scale(&a.scale).context("--scale")?;
            send(
                &a.endpoint,
                &secret,
                &episode(u, v, a.rollouts, 1),
                a.episodes,
            )?;
        }
        other => bail!("--role {other}: receive or send"),
    }
    Ok(())
}

/// Two namespaces joined by a veth pair, removed when dropped.
struct Namespaces;

const NS_A: &str = "uavbench-a";
const NS_B: &str = "uavbench-b";

fn ip(args: &[&str]) -> anyhow::Result<()> {
    let o = Command::new("ip")
        .args(args)
        .output()
        .context("running ip")?;
    if !o.status.success() {
        bail!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    Ok(())
}

impl Namespaces {
    fn make() -> anyhow::Result<Namespaces> {
        drop(Namespaces);
        let made = Namespaces;
        ip(&["netns", "add", NS_A])?;
        ip(&["netns", "add", NS_B])?;
        ip(&["link", "add", "ubA", "type", "veth", "peer", "name", "ubB"])?;
        ip(&["link", "set", "ubA", "netns", NS_A])?;
        ip(&["link", "set", "ubB", "netns", NS_B])?;
        ip(&["-n", NS_A, "addr", "add", "10.78.0.1/24", "dev", "ubA"])?;
        ip(&["-n", NS_B, "addr", "add", "10.78.0.2/24", "dev", "ubB"])?;
        for (ns, dev) in [(NS_A, "ubA"), (NS_B, "ubB")] {
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(made)
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for ns in [NS_A, NS_B] {
            let _ = Command::new("ip").args(["netns", "del", ns]).output();
        }
    }
}

/// A receiver process in one namespace, a sender process in the other.
pub fn across_namespaces(scale: &str, rollouts: usize, n: usize) -> anyhow::Result<Measured> {
    let dir = tempfile_dir()?;
    let (_, secret_path, _) = secret_in(&dir)?;
    let _ns = Namespaces::make()?;
    let exe = std::env::current_exe()?;
    let endpoint = "tcp/10.78.0.1:7447";
    let peer = |ns: &str, role: &str| {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns])
            .arg(&exe)
            .args([
                "bench",
                "zenoh-peer",
                "--role",
                role,
                "--endpoint",
                endpoint,
            ])
            .arg("--secret-file")
            .arg(&secret_path)
            .args(["--scale", scale, "--episodes", &n.to_string()])
            .args(["--rollouts", &rollouts.to_string()]);
        c
    };
    let receiver = peer(NS_A, "receive")
        .stdout(std::process::Stdio::piped())
        .spawn()
        .context("starting the receiver")?;
    let ready = secret_path.with_extension("ready");
    let started = Instant::now();
    while !ready.exists() {
        if started.elapsed() > Duration::from_secs(30) {
            bail!("the receiver never listened");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent = peer(NS_B, "send").status().context("running the sender")?;
    let out = receiver.wait_with_output()?;
    let _ = std::fs::remove_dir_all(&dir);
    if !sent.success() || !out.status.success() {
        bail!(
            "the namespaces bench failed (sender {sent}, receiver {})",
            out.status
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|w| w.parse())
        .collect::<Result<_, _>>()
        .with_context(|| format!("the receiver printed `{}`", text.trim()))?;
    anyhow::ensure!(v.len() == 4, "the receiver printed `{}`", text.trim());
    Ok(Measured {
        seconds: v[0],
        bytes: v[1] as u64,
        wire_bytes: v[2] as u64,
        receiver_cpu: v[3],
    })
}
