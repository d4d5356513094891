//! Every report drawn from synthetic frames: the files appear, the CSV are rewritten byte
//! for byte, and a second drawing gives the same tables. The figures are left in
//! `target/tmp/report-demo/` to look at.

use std::path::Path;

use uav_report::frames::{curve_frame, solve_frame, write_parquet};
use uav_report::{CURVES, CurveRow, RESULTS, ReportKind, RunReport, SolveRow, write_reports};

fn solve_row(
    method: &str,
    policy: Option<&str>,
    uavs: u32,
    targets: u32,
    seed: u64,
    p_mode: &str,
) -> SolveRow {
    // A smooth, method-dependent value with some instance noise.
    let base =
        12.0 * uavs as f64 * (targets as f64).sqrt() / (1.0 + uavs as f64 / (8.0 * targets as f64));
    let noise = ((seed * 7919 % 13) as f64 - 6.0) * 0.4;
    let factor = match method {
        "exact" => 1.0,
        "greedy" => 0.995,
        "rl-greedy" => 0.98 - if policy == Some("20x6") { 0.01 } else { 0.0 },
        "ga" => 0.97,
        _ => 0.9,
    };
    let e = base * factor + noise * factor;
    let cost = uavs as f64 * 1.8;
    SolveRow {
        job: format!("{uavs}x{targets}/{p_mode}/s{seed}/{method}/{policy:?}"),
        uavs,
        targets,
        layout: "formation".into(),
        p_mode: p_mode.into(),
        distance_model: "sequential".into(),
        time_limit_h: 0.1,
        seed,
        instance: format!("{uavs}x{targets}-{p_mode}-s{seed}"),
        method: method.into(),
        policy: policy.map(str::to_string),
        ga_generations: (method == "ga").then_some(200),
        ga_population: (method == "ga").then_some(60),
        effectiveness: e,
        benefit: e - cost,
        cost,
        seconds: 0.001 * uavs as f64,
        batch: 1,
        tasks: uavs,
        feasible: true,
        upper_bound: (method == "exact").then_some(e),
        status: (method == "exact").then(|| "optimal".into()),
        iterations: (method == "exact").then_some(3),
        file: None,
        total_value: Some(500.0),
        peak_rss_mib: Some(40.0),
        peak_rss_of: Some("solve".into()),
        search_kicks: (method == "vlsn").then_some(400),
        search_timed_out: (method == "vlsn").then_some(true),
    }
}

fn write_frames(dir: &Path) {
    let mut rows = Vec::new();
    for p_mode in ["pair", "constant"] {
        for (uavs, targets) in [(10, 3), (20, 3), (10, 6), (20, 6), (10, 10), (50, 10)] {
            for seed in 0..5 {
                for method in ["rsa", "ga", "greedy", "exact"] {
                    let mut row = solve_row(method, None, uavs, targets, seed, p_mode);
                    // One exact solve that stops at its time limit, 0.1% below its bound.
                    if method == "exact" && (uavs, p_mode, seed) == (50, "constant", 4) {
                        row.status = Some("time_limit".into());
                        row.upper_bound = Some(row.effectiveness * 1.001);
                    }
                    rows.push(row);
                }
                for policy in ["10x3", "20x6"] {
                    rows.push(solve_row(
                        "rl-greedy",
                        Some(policy),
                        uavs,
                        targets,
                        seed,
                        p_mode,
                    ));
                }
            }
        }
        for targets in [3, 6, 10] {
            for uavs in (5..=40).step_by(5) {
                for seed in 0..4 {
                    rows.push(solve_row("greedy", None, uavs, targets, 100 + seed, p_mode));
                }
            }
        }
    }
    // Two public WTA instances, read from files beside their published table.
    std::fs::create_dir_all(dir.join("wta")).unwrap();
    std::fs::write(
        dir.join("wta/results.csv"),
        "Approach: a\n,|W|,|T|,\\mi,delta,LB,UB,Gap,Time(s)\n,5,10,1,,480.0,490.0,2%,7200.0\n",
    )
    .unwrap();
    for (k, method) in ["exact", "vlsn", "exact", "greedy"].into_iter().enumerate() {
        let mut row = solve_row(method, None, 5, 10, k as u64 / 2, "pair");
        let stem = ["wta_5x10x1", "wta_5x10x2"][k / 2];
        row.file = Some(dir.join(format!("wta/{stem}.txt")).display().to_string());
        row.instance = format!("file={stem}");
        row.total_value = Some(row.effectiveness + 500.0 - 10.0 * k as f64);
        rows.push(row);
    }
    write_parquet(&mut solve_frame(&rows).unwrap(), &dir.join(RESULTS)).unwrap();
    let mut curves = Vec::new();
    for scale in ["10x10", "50x10"] {
        for baseline in ["none", "critic"] {
            for seed in 0..3u64 {
                let rate = if baseline == "critic" { 60.0 } else { 150.0 };
                let top = if scale == "10x10" { 210.0 } else { 515.0 };
                for episode in 1..=300u32 {
                    let wobble = ((episode as u64 * 31 + seed * 17) % 11) as f64 - 5.0;
                    curves.push(CurveRow {
                        precision: "f32".into(),
                        step_fraction: 1.0,
                        job: format!("{scale}-{baseline}-{seed}"),
                        train_scales: scale.into(),
                        baseline: baseline.into(),
                        seed,
                        episodes: 300,
                        episodes_per_update: 10,
                        samples_per_instance: 1,
                        lr_policy: 1e-4,
                        lr_critic: 1e-3,
                        gamma: 0.98,
                        episode,
                        scale: scale.into(),
                        sampled_effectiveness: top * (1.0 - 0.3 * (-(episode as f64) / rate).exp())
                            + wobble,
                        loss: 0.0,
                        critic_loss: 0.0,
                        entropy: 1.0,
                        validation_greedy: (episode % 100 == 0).then_some(top),
                        validation_ratio: (episode % 100 == 0).then_some(1.0),
                    });
                }
            }
        }
    }
    write_parquet(&mut curve_frame(&curves).unwrap(), &dir.join(CURVES)).unwrap();
}

#[test]
fn every_report_is_drawn_and_redrawn_identically() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report-demo");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    write_frames(&dir);
    let report = RunReport {
        dir: dir.clone(),
        name: "demo".into(),
        source: "Synthetic frames of the report crate's test.".into(),
        kinds: ReportKind::names()
            .into_iter()
            .filter_map(ReportKind::parse)
            .collect(),
    };
    write_reports(&report).unwrap();
    for f in [
        "results.csv",
        "curves.csv",
        "table5.md",
        "table5.csv",
        "README.md",
        "fig3.png",
        "fig3.svg",
        "fig4.png",
        "fig4.svg",
        "fig5.png",
        "fig5.svg",
        "heatmap.png",
        "heatmap.svg",
        "summary.md",
        "summary.csv",
        "wta.md",
        "wta.csv",
    ] {
        assert!(dir.join(f).exists(), "{f} is missing");
    }
    // The WTA table: ours in surviving value beside the published best.
    let wta = std::fs::read_to_string(dir.join("wta.md")).unwrap();
    assert!(
        wta.contains("| wta_5x10x1 | 490.0000 | 480.0000 | not proven | 500.0000 |"),
        "{wta}"
    );
    assert!(wta.contains("| wta_5x10x2 | - | - | not proven |"), "{wta}");
    // The heatmap's section says where each policy generalizes.
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    assert!(
        readme.contains(
            "- policy 10x3, rl-greedy: beyond 1% of the optimum at every scale: 10x3 (2.00%)"
        ),
        "{readme}"
    );
    // The summary groups by every instance parameter, and names the optimum's rows; where
    // the exact solver stopped at its limit, its row gives its gap to its bound instead.
    let summary = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    let row = |start: &str| summary.lines().find(|l| l.starts_with(start)).unwrap_or("");
    assert!(
        summary.contains("| layout | p_mode | distance_model | scale | label |")
            && row("| formation | pair | sequential | 50x10 | exact |").contains("| optimum |")
            && row("| formation | constant | sequential | 50x10 | exact |")
                .contains("| bound: 0.020 (0.100) |"),
        "{summary}"
    );
    let read = |f: &str| std::fs::read(dir.join(f)).unwrap();
    let first: Vec<Vec<u8>> = [
        "results.csv",
        "curves.csv",
        "table5.csv",
        "table5.md",
        "README.md",
        "fig5.svg",
        "summary.md",
        "summary.csv",
    ]
    .iter()
    .map(|f| read(f))
    .collect();
    write_reports(&report).unwrap();
    for (f, bytes) in [
        "results.csv",
        "curves.csv",
        "table5.csv",
        "table5.md",
        "README.md",
        "fig5.svg",
        "summary.md",
        "summary.csv",
    ]
    .iter()
    .zip(&first)
    {
        assert_eq!(&read(f), bytes, "{f} changed on redrawing");
    }
    let readme = String::from_utf8(read("README.md")).unwrap();
    assert!(
        readme.contains("![") && readme.contains("fig4.png"),
        "{readme}"
    );
    assert!(readme.contains("peaks: rsa, p pair: F3 at M ="), "{readme}");
}

#[test]
fn a_report_without_its_frame_is_an_error_that_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let report = RunReport {
        dir: dir.path().into(),
        name: "empty".into(),
        source: String::new(),
        kinds: vec![ReportKind::parse("fig3").unwrap()],
    };
    let e = write_reports(&report).unwrap_err().to_string();
    assert!(e.contains("fig3") && e.contains("curves.parquet"), "{e}");
}
