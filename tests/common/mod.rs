//! Helpers of the end-to-end tests (`cli` and `fleet`).
#![allow(dead_code)] // each test binary uses its own share

use std::path::Path;

pub mod fleet;
pub mod runs;

pub fn text(out: &[u8]) -> String {
    String::from_utf8_lossy(out).into_owned()
}

pub fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The episode numbers of a training curve, in file order.
pub fn curve_episodes(out: &Path) -> Vec<usize> {
    std::fs::read_to_string(out.join("curve.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}
