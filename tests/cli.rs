//! End-to-end tests of the real `orchestrator` binary: generate, solve, check, train.
//! Experiment runs are in `experiments.rs`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{curve_episodes, p, text};

fn orchestrator(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .args(args)
        .output()
        .expect("the orchestrator binary runs")
}

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/examples")
}

#[test]
fn generate_writes_named_deterministic_instances() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for out in [&a, &b] {
        let o = orchestrator(&[
            "generate",
            "--uavs",
            "20",
            "--targets",
            "6",
            "--seed",
            "5",
            "--count",
            "3",
            "--out",
            p(out),
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
    }
    for seed in 5..8 {
        let name = format!("20x6-s{seed}.json");
        let (x, y) = (
            std::fs::read(a.join(&name)).unwrap(),
            std::fs::read(b.join(&name)).unwrap(),
        );
        assert_eq!(x, y, "{name} differs between two runs");
    }
    assert!(!a.join("20x6-s8.json").exists());
    let o = orchestrator(&["generate", "--uavs", "5", "--targets", "4", "--out", p(&a)]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("--uniform-targets"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn solve_writes_solutions_and_survives_a_bad_instance() {
    let dir = tempfile::tempdir().unwrap();
    let inst = dir.path().join("inst");
    let out = dir.path().join("out");
    let o = orchestrator(&[
        "generate",
        "--uavs",
        "10",
        "--targets",
        "3",
        "--seed",
        "1",
        "--count",
        "2",
        "--out",
        p(&inst),
    ]);
    assert!(o.status.success());
    let bad = inst.join("broken.json");
    let good = std::fs::read_to_string(inst.join("10x3-s1.json")).unwrap();
    std::fs::write(
        &bad,
        good.replacen("\"speed_kmh\":400.0", "\"speed_kmh\":-1.0", 1),
    )
    .unwrap();

    let o = orchestrator(&[
        "solve",
        "--method",
        "rsa,greedy",
        "--method",
        "ga",
        "--out",
        p(&out),
        p(&inst.join("10x3-s1.json")),
        p(&bad),
        p(&inst.join("10x3-s2.json")),
    ]);
    assert!(
        !o.status.success(),
        "a bad instance makes the exit code non-zero"
    );
    let err = text(&o.stderr);
    assert!(
        err.contains("broken.json") && err.contains("uavs[0].speed_kmh"),
        "{err}"
    );
    let stdout = text(&o.stdout);
    assert_eq!(
        stdout.lines().count(),
        6,
        "one summary line per instance and method:\n{stdout}"
    );
    for stem in ["10x3-s1", "10x3-s2"] {
        for method in ["rsa", "greedy", "ga"] {
            let path = out.join(format!("{stem}.{method}.json"));
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            assert_eq!(v["format"], "uav-task-assignment/solution/v1");
            assert_eq!(v["method"], method);
            assert!(v["effectiveness"].as_f64().unwrap() > 0.0);
            assert!(v["seconds"].as_f64().unwrap() >= 0.0);
            let c = orchestrator(&["check", p(&inst.join(format!("{stem}.json"))), p(&path)]);
            assert!(c.status.success(), "{}{}", text(&c.stdout), text(&c.stderr));
            assert!(text(&c.stdout).starts_with("feasible"));
        }
    }
}

#[test]
fn check_recomputes_the_independent_optimum_and_rejects_corruptions() {
    let dir = tempfile::tempdir().unwrap();
    let inst = examples().join("10x3-s101.json");
    let exact = examples().join("10x3-s101.exact.json");
    let o = orchestrator(&["check", p(&inst), p(&exact)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("E = 118.569157"),
        "{}",
        text(&o.stdout)
    );

    let original = std::fs::read_to_string(&exact).unwrap();
    let corrupt = |from: &str, to: &str| {
        let path = dir.path().join("s.json");
        assert!(original.contains(from));
        std::fs::write(&path, original.replacen(from, to, 1)).unwrap();
        orchestrator(&["check", p(&inst), p(&path)])
    };
    // A type I UAV (one attack) given two tasks.
    let o = corrupt("\"plans\": [[1],", "\"plans\": [[1, 1],");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stdout).contains("plans[0]") && text(&o.stdout).contains("constraint 6"),
        "{}",
        text(&o.stdout)
    );
    // A target that does not exist.
    let o = corrupt("\"plans\": [[1],", "\"plans\": [[7],");
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("plans[0][0]"),
        "{}",
        text(&o.stderr)
    );
    // A stated value that the plans do not give.
    let o = corrupt("\"effectiveness\": 118.5", "\"effectiveness\": 119.5");
    assert!(!o.status.success());
    assert!(text(&o.stdout).contains("mismatch"));
}

#[test]
fn bad_json_names_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(examples().join("10x3-s101.json")).unwrap();
    for (from, to, field) in [
        ("instance/v1", "instance/v2", "format"),
        ("\"range_km\": 15, ", "", "uavs[0]"),
        (
            "[0.20151598162983397, 0.17418714054206222, 0.11104057078944203]",
            "[0.2, 0.1]",
            "p[0]",
        ),
        ("0.20151598162983397", "1.20151598162983397", "p[0][0]"),
        ("\"attacks\": 1,", "\"attacks\": -1,", "uavs[0].attacks"),
    ] {
        assert!(good.contains(from), "{from}");
        let path = dir.path().join("x.json");
        std::fs::write(&path, good.replacen(from, to, 1)).unwrap();
        let o = orchestrator(&[
            "solve",
            "--method",
            "greedy",
            "--out",
            p(dir.path()),
            p(&path),
        ]);
        assert!(!o.status.success());
        let err = text(&o.stderr);
        assert!(
            err.contains("x.json") && err.contains(&format!("`{field}`")),
            "{field}: {err}"
        );
    }
}

#[test]
fn bad_numbers_on_the_command_line_name_their_flag() {
    let dir = tempfile::tempdir().unwrap();
    let instance = examples().join("10x3-s101.json");
    for (flag, value) in [
        ("--exact-time-limit", "0"),
        ("--exact-time-limit", "inf"),
        ("--polish-seconds", "-1"),
        ("--polish-seconds", "NaN"),
        ("--exact-surviving-gap", "-0.01"),
        ("--exact-surviving-gap", "inf"),
        ("--exact-tangent-error", "1"),
    ] {
        // `--flag=value`: clap would read a separate "-1" as a flag of its own.
        let o = orchestrator(&[
            "solve",
            "--method",
            "exact",
            &format!("{flag}={value}"),
            "--out",
            p(dir.path()),
            p(&instance),
        ]);
        assert!(!o.status.success(), "{flag} {value} was accepted");
        let err = text(&o.stderr);
        assert!(err.contains(flag), "{flag} {value}: {err}");
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn exact_solves_an_imported_wta_instance_to_its_known_optimum() {
    let dir = tempfile::tempdir().unwrap();
    let inst = dir.path().join("inst");
    let truncated = dir.path().join("cut.txt");
    let full = std::fs::read_to_string(examples().join("wta_3x4x2.txt")).unwrap();
    let kept: Vec<&str> = full.lines().take(10).collect();
    std::fs::write(&truncated, kept.join("\n")).unwrap();
    let o = orchestrator(&[
        "import-wta",
        p(&examples().join("wta_3x4x2.txt")),
        p(&truncated),
        "--out",
        p(&inst),
    ]);
    assert!(!o.status.success(), "the truncated file fails the run");
    let err = text(&o.stderr);
    assert!(
        err.contains("cut.txt: line 11") && err.contains("truncated"),
        "{err}"
    );
    assert!(
        inst.join("wta_3x4x2.json").exists(),
        "the good file is still imported"
    );

    let out = dir.path().join("sol");
    let o = orchestrator(&[
        "solve",
        "--method",
        "exact,greedy,ga",
        "--compare",
        "--out",
        p(&out),
        p(&inst.join("wta_3x4x2.json")),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    let exact = stdout.lines().find(|l| l.contains(" exact ")).unwrap();
    // Known optimum (brute force): surviving value 35.4125, E = 107 - 35.4125.
    assert!(
        exact.contains("E =    71.5875") && exact.contains("surviving =    35.4125"),
        "{exact}"
    );
    assert!(
        stdout.contains("per scale") && stdout.contains("gap %"),
        "{stdout}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("wta_3x4x2.exact.json")).unwrap())
            .unwrap();
    assert_eq!(v["status"], "optimal");
    assert!(v["upper_bound"].as_f64().unwrap() >= v["lower_bound"].as_f64().unwrap());
    assert!(v["gap"].as_f64().unwrap() <= 1e-6);
}

#[test]
fn solve_reads_a_public_wta_file_directly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sol");
    let o = orchestrator(&[
        "solve",
        "--method",
        "exact,vlsn,vlsn+polish",
        "--search-chains",
        "3",
        "--out",
        p(&out),
        p(&examples().join("wta_3x4x2.txt")),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    let exact = stdout.lines().find(|l| l.contains(" exact ")).unwrap();
    // The same known optimum as through import-wta: surviving value 35.4125.
    assert!(exact.contains("surviving =    35.4125"), "{exact}");
    assert!(out.join("wta_3x4x2.exact.json").exists());
    // vlsn's file says how many searches ran at once (its seconds are their wall time).
    let vlsn: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("wta_3x4x2.vlsn.json")).unwrap())
            .unwrap();
    assert_eq!(vlsn["chains"], 3);
    // Under +polish too: the chains run first.
    let polished: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("wta_3x4x2.vlsn+polish.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(polished["chains"], 3);
    let vlsn_line = stdout.lines().find(|l| l.contains(" vlsn ")).unwrap();
    assert!(vlsn_line.contains("surviving =    35.4125"), "{vlsn_line}");
}

#[test]
fn polish_names_methods_of_their_own() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sol");
    let inst = examples().join("20x6-s102.json");
    let o = orchestrator(&[
        "solve",
        "--method",
        "greedy",
        "--polish",
        "--out",
        p(&out),
        p(&inst),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("20x6-s102.greedy+polish.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(v["method"], "greedy+polish");
    // The independent greedy reaches 285.4838 here, the optimum 288.4947.
    let e = v["effectiveness"].as_f64().unwrap();
    assert!((285.4838..=288.4948).contains(&e), "{e}");
}

#[test]
fn train_then_solve_with_the_rl_decoders() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("tiny.toml");
    let out = dir.path().join("train");
    std::fs::write(
        &config,
        "episodes = 8\nepisodes_per_update = 4\nseed = 1\ngamma = 0.98\nlr_policy = 1e-3\nlr_critic = 1e-3\n\
         baseline = \"critic\"\nscales = [\"10x3\"]\nvalidation_instances = 2\nvalidate_every = 4\n\
         out = \"unused\"\n[network]\nhidden = 16\nstacks = 1\nheads = 2\nff = 32\n",
    )
    .unwrap();
    let train = |extra: &[&str]| {
        let args = ["train", p(&config), "--out", p(&out), "--device", "cpu"];
        orchestrator(&[&args[..], extra].concat())
    };
    let o = train(&["--workers", "0"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let curve = std::fs::read_to_string(out.join("curve.csv")).unwrap();
    assert_eq!(curve.lines().count(), 1 + 8, "{curve}");
    // Resuming from the run's own checkpoint continues its episodes and its curve up to
    // the run's total; a run that has its total trains nothing more.
    let resume = |total: &str| train(&["--resume", "--episodes", total]);
    let o = resume("12");
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(curve_episodes(&out), (1..=12).collect::<Vec<_>>());
    assert!(text(&o.stdout).contains("12 episodes (4 in this run"));
    let o = resume("12");
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("nothing to train"),
        "{}",
        text(&o.stdout)
    );
    assert_eq!(curve_episodes(&out), (1..=12).collect::<Vec<_>>());
    let checkpoint = out.join("policy.safetensors");
    let sol = dir.path().join("sol");
    let inst = examples().join("10x3-s101.json");
    let o = orchestrator(&[
        "solve",
        "--method",
        "rl-greedy,rl-sample,rl-sample-3+polish",
        "--samples",
        "4",
        "--checkpoint",
        p(&checkpoint),
        "--device",
        "cpu",
        "--out",
        p(&sol),
        p(&inst),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for method in ["rl-greedy", "rl-sample-4", "rl-sample-3+polish"] {
        let path = sol.join(format!("10x3-s101.{method}.json"));
        let c = orchestrator(&["check", p(&inst), p(&path)]);
        assert!(c.status.success(), "{method}: {}", text(&c.stdout));
    }
    let o = orchestrator(&[
        "solve",
        "--method",
        "rl-greedy",
        "--checkpoint",
        p(&dir.path().join("none.safetensors")),
        "--out",
        p(&sol),
        p(&inst),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("no checkpoint"),
        "{}",
        text(&o.stderr)
    );
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(&config)
            .unwrap()
            .replace("\"critic\"", "\"oracle\""),
    )
    .unwrap();
    let o = orchestrator(&["train", p(&bad), "--out", p(&out)]);
    assert!(
        !o.status.success() && text(&o.stderr).contains("baseline"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn a_quick_training_try_never_replaces_the_files_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    // The committed policy, copied: the training file below names the copy as its
    // `checkpoint`, as experiments/train-10x3.toml names the committed file.
    let committed =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../checkpoints/policy-10x3.safetensors");
    let checkpoint = dir.path().join("policy.safetensors");
    std::fs::copy(&committed, &checkpoint).unwrap();
    let original = std::fs::read(&checkpoint).unwrap();
    let config = dir.path().join("train.toml");
    std::fs::write(
        &config,
        format!(
            "episodes = 8\nepisodes_per_update = 4\nseed = 1\ngamma = 0.98\nlr_policy = 1e-3\nlr_critic = 1e-3\n\
             baseline = \"critic\"\nscales = [\"10x3\"]\nvalidation_instances = 2\nvalidate_every = 4\n\
             out = \"{}\"\ncheckpoint = \"{}\"\n[network]\nhidden = 16\nstacks = 1\nheads = 2\nff = 32\n",
            dir.path().join("own").display(),
            checkpoint.display()
        ),
    )
    .unwrap();
    let train = |extra: &[&str]| {
        let mut args = vec!["train", p(&config), "--device", "cpu", "--workers", "0"];
        args.extend_from_slice(extra);
        orchestrator(&args)
    };
    let scratch = dir.path().join("scratch");
    for extra in [&["--episodes", "4"][..], &["--out", p(&scratch)][..]] {
        let o = train(extra);
        assert!(o.status.success(), "{extra:?}: {}", text(&o.stderr));
        assert!(
            text(&o.stdout).contains("not exported to") && text(&o.stdout).contains("--export"),
            "{extra:?}: {}",
            text(&o.stdout)
        );
        assert_eq!(std::fs::read(&checkpoint).unwrap(), original, "{extra:?}");
    }
    // The file's own configuration would replace a policy it did not start from: refused
    // before training, unless forced.
    let own_curve = dir.path().join("own").join("curve.csv");
    let before = std::fs::read(&own_curve).unwrap();
    let o = train(&[]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("--force"), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read(&own_curve).unwrap(),
        before,
        "refused before training"
    );
    assert_eq!(std::fs::read(&checkpoint).unwrap(), original);
    // --export writes where it is told, and says so.
    let elsewhere = dir.path().join("mine.safetensors");
    let o = train(&["--episodes", "4", "--export", p(&elsewhere)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains(&format!(
            "exported the policy (without its training state) to {}",
            elsewhere.display()
        )),
        "{}",
        text(&o.stdout)
    );
    assert!(elsewhere.exists());
    assert_eq!(std::fs::read(&checkpoint).unwrap(), original);
    // --export onto the checkpoint replaces it only with --force.
    let o = train(&["--episodes", "4", "--export", p(&checkpoint)]);
    assert!(!o.status.success() && text(&o.stderr).contains("--force"));
    assert_eq!(std::fs::read(&checkpoint).unwrap(), original);
    let o = train(&["--episodes", "4", "--export", p(&checkpoint), "--force"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_ne!(std::fs::read(&checkpoint).unwrap(), original);
}

#[test]
fn batched_rl_solves_give_the_plans_of_single_solves() {
    let dir = tempfile::tempdir().unwrap();
    let inst = dir.path().join("inst");
    for (uavs, targets, count) in [("10", "3", "3"), ("20", "6", "2")] {
        let o = orchestrator(&[
            "generate",
            "--uavs",
            uavs,
            "--targets",
            targets,
            "--count",
            count,
            "--seed",
            "40",
            "--out",
            p(&inst),
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(&inst)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let checkpoint =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../checkpoints/policy-10x3.safetensors");
    let solve = |out: &Path, batch: &str| {
        let mut args = vec![
            "solve",
            "--method",
            "rl-greedy,rl-sample-3",
            "--checkpoint",
            p(&checkpoint),
            "--device",
            "cpu",
            "--precision",
            "f32",
            "--batch",
            batch,
            "--out",
            p(out),
        ];
        args.extend(files.iter().map(|f| p(f)));
        let o = orchestrator(&args);
        assert!(o.status.success(), "{}", text(&o.stderr));
        text(&o.stdout)
    };
    let (single, batched) = (dir.path().join("single"), dir.path().join("batched"));
    solve(&single, "1");
    let stdout = solve(&batched, "0");
    assert!(
        stdout.contains("(batch of 3)") && stdout.contains("(batch of 2)"),
        "{stdout}"
    );
    for f in &files {
        let stem = f.file_stem().unwrap().to_str().unwrap();
        for method in ["rl-greedy", "rl-sample-3"] {
            let read = |d: &Path| -> serde_json::Value {
                let path = d.join(format!("{stem}.{method}.json"));
                serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
            };
            let (a, b) = (read(&single), read(&batched));
            assert_eq!(a["plans"], b["plans"], "{stem} {method}");
            assert_eq!(a["batch"], 1);
            let expected = if stem.starts_with("10x3") { 3 } else { 2 };
            assert_eq!(b["batch"], expected, "{stem} {method}");
        }
    }
}

#[test]
fn the_default_checkpoint_solves_every_scale_of_the_suite_feasibly() {
    let dir = tempfile::tempdir().unwrap();
    let (inst, out) = (dir.path().join("inst"), dir.path().join("out"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let scales = [
        (50, 10),
        (20, 10),
        (10, 10),
        (50, 6),
        (20, 6),
        (10, 6),
        (30, 3),
        (20, 3),
        (10, 3),
    ];
    let mut files = Vec::new();
    for (m, n) in scales {
        let (m, n) = (m.to_string(), n.to_string());
        let o = orchestrator(&[
            "generate",
            "--uavs",
            &m,
            "--targets",
            &n,
            "--seed",
            "77",
            "--out",
            p(&inst),
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        files.push(inst.join(format!("{m}x{n}-s77.json")));
    }
    // No --checkpoint: the default one (the mixed-scale policy), found from the repository
    // root as a user runs it; then the 10x3 policy of the paper's Table 5, multi-start.
    let mut args = vec!["solve", "--method", "rl-greedy", "--out", p(&out)];
    args.extend(files.iter().map(|f| p(f)));
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .args(&args)
        .current_dir(&root)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let paper = root.join("checkpoints/policy-10x3.safetensors");
    let paper_out = dir.path().join("10x3");
    let mut args = vec![
        "solve",
        "--method",
        "rl-multistart-4",
        "--checkpoint",
        p(&paper),
        "--out",
        p(&paper_out),
    ];
    args.extend(files.iter().map(|f| p(f)));
    let o = orchestrator(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for (f, (folder, method)) in files.iter().flat_map(|f| {
        [(&out, "rl-greedy"), (&paper_out, "rl-multistart-4")]
            .into_iter()
            .map(move |x| (f, x))
    }) {
        let stem = f.file_stem().unwrap().to_str().unwrap();
        let solution = folder.join(format!("{stem}.{method}.json"));
        let c = orchestrator(&["check", p(f), p(&solution)]);
        assert!(
            c.status.success() && text(&c.stdout).starts_with("feasible"),
            "{stem}: {}{}",
            text(&c.stdout),
            text(&c.stderr)
        );
    }
}

#[test]
fn calibrate_writes_a_copy_with_statistics_per_scale_and_never_over_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let policy =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../checkpoints/policy-10x3.safetensors");
    let copy = dir.path().join("calibrated.safetensors");
    let calibrate = |out: &Path, more: &[&str]| {
        let mut args = vec![
            "calibrate",
            p(&policy),
            "--out",
            p(out),
            "--scales",
            "4x3,5x6",
            "--instances",
            "2",
            "--rollouts",
            "2",
        ];
        args.extend(more);
        orchestrator(&args)
    };
    let o = calibrate(&copy, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("statistics for 2 scales"));
    let names: Vec<String> = tch::Tensor::read_safetensors(&copy)
        .unwrap()
        .into_iter()
        .map(|(n, _)| n)
        .filter(|n| n.starts_with("scale_statistics."))
        .collect();
    // 2 scales x 8 batch norms x (mean, variance).
    assert_eq!(names.len(), 32, "{names:?}");
    assert!(
        names
            .iter()
            .any(|n| n.starts_with("scale_statistics.5x6.trunk.stack1."))
    );
    // The same calibration again gives the same file; it replaces one only when asked.
    let before = std::fs::read(&copy).unwrap();
    let o = calibrate(&copy, &[]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("--force"), "{}", text(&o.stderr));
    let o = calibrate(&copy, &["--force"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(&copy).unwrap(), before);
    // The calibrated copy decodes.
    let inst = dir.path().join("inst");
    let o = orchestrator(&[
        "generate",
        "--uavs",
        "5",
        "--targets",
        "6",
        "--seed",
        "3",
        "--out",
        p(&inst),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = orchestrator(&[
        "solve",
        "--method",
        "rl-greedy",
        "--checkpoint",
        p(&copy),
        "--out",
        p(&dir.path().join("sol")),
        p(&inst.join("5x6-s3.json")),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // Never over the checkpoint itself, and a bad scale names its flag.
    let o = calibrate(&policy, &["--force"]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("is the checkpoint being calibrated"));
    let o = orchestrator(&[
        "calibrate",
        p(&policy),
        "--out",
        p(&copy),
        "--scales",
        "4by3",
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("--scales: `4by3`"),
        "{}",
        text(&o.stderr)
    );
}
