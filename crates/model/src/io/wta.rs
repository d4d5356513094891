//! The public weapon-target assignment format of Andersen, Pavlikov and Toffolo (Annals of
//! OR 2022): a first line `m n mu`, then n target values one per line, then `i j p_ij` lines
//! (0-based indices), one per weapon-target pair.
//!
//! Each weapon becomes a UAV with `attacks = mu` that never has to move (every target within
//! its range), so the instance is a plain WTA: E = sum_j v_j - (expected surviving value).

use std::path::Path;

use super::file::{FileError, read_text};
use crate::{DistanceModel, Scenario, Target, Uav};

/// Reads a WTA file as a scenario named after the file's stem.
pub fn read_wta(path: impl AsRef<Path>) -> Result<Scenario, FileError> {
    let path = path.as_ref();
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "wta".into());
    wta_from_str(path, &name, &read_text(path)?)
}

pub fn wta_from_str(path: &Path, name: &str, text: &str) -> Result<Scenario, FileError> {
    let at = |line: usize, message: String| FileError::Line {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let last_line = text.lines().count();
    let mut next = |what: &str| {
        lines.next().ok_or_else(|| {
            at(
                last_line + 1,
                format!("the file ends where {what} should be (truncated?)"),
            )
        })
    };

    let (line, header) = next("the header `m n mu`")?;
    let fields: Vec<&str> = header.split_whitespace().collect();
    let [m, n, mu] = fields[..] else {
        return Err(at(line, format!("expected `m n mu`, got `{header}`")));
    };
    let count = |s: &str, what: &str| {
        s.parse::<usize>()
            .map_err(|_| at(line, format!("{what} `{s}` is not a non-negative integer")))
    };
    let (m, n, mu) = (count(m, "m")?, count(n, "n")?, count(mu, "mu")?);
    let mu = u32::try_from(mu).map_err(|_| at(line, format!("mu {mu} is too large")))?;

    let mut targets = Vec::with_capacity(n);
    for j in 0..n {
        let (line, text) = next(&format!("the value of target {j} (of {n})"))?;
        let value: f64 = text
            .parse()
            .map_err(|_| at(line, format!("target value `{text}` is not a number")))?;
        if !(value.is_finite() && value >= 0.0) {
            return Err(at(
                line,
                format!("target value {value} must be a non-negative number"),
            ));
        }
        targets.push(Target {
            x: 0.0,
            y: 0.0,
            value,
        });
    }

    let mut p = vec![vec![f64::NAN; n]; m];
    for k in 0..m * n {
        let (line, text) = next(&format!(
            "damage probability {} of {} (`i j p_ij`)",
            k + 1,
            m * n
        ))?;
        let fields: Vec<&str> = text.split_whitespace().collect();
        let [i, j, pij] = fields[..] else {
            return Err(at(line, format!("expected `i j p_ij`, got `{text}`")));
        };
        let index = |s: &str, bound: usize, what: &str| {
            s.parse::<usize>()
                .ok()
                .filter(|&v| v < bound)
                .ok_or_else(|| at(line, format!("{what} `{s}` is not an index below {bound}")))
        };
        let (i, j) = (index(i, m, "weapon")?, index(j, n, "target")?);
        let pij: f64 = pij
            .parse()
            .ok()
            .filter(|v: &f64| (0.0..=1.0).contains(v))
            .ok_or_else(|| at(line, format!("p `{pij}` is not a probability in [0, 1]")))?;
        if !p[i][j].is_nan() {
            return Err(at(
                line,
                format!("a second probability for weapon {i} and target {j}"),
            ));
        }
        p[i][j] = pij;
    }
    if let Some((line, text)) = lines.next() {
        return Err(at(
            line,
            format!(
                "unexpected text after the {} probabilities: `{text}`",
                m * n
            ),
        ));
    }

    wta_scenario(name, targets.iter().map(|t| t.value).collect(), p, mu)
        .map_err(|e| FileError::field(path, e.field, e.reason))
}

/// The WTA instance of target values `values` and damage probabilities `p[weapon][target]`,
/// each weapon with `mu` attacks: a UAV that never has to move.
pub fn wta_scenario(
    name: &str,
    values: Vec<f64>,
    p: Vec<Vec<f64>>,
    mu: u32,
) -> Result<Scenario, crate::InvalidScenario> {
    let targets = values
        .into_iter()
        .map(|value| Target {
            x: 0.0,
            y: 0.0,
            value,
        })
        .collect();
    let uavs = (0..p.len())
        .map(|_| Uav {
            kind: "weapon".into(),
            x: 0.0,
            y: 0.0,
            speed_kmh: 1.0,
            attacks: mu,
            range_km: 1.0,
            cost: 0.0,
        })
        .collect();
    Scenario::new(name, 1.0, DistanceModel::Sequential, uavs, targets, p)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "2 2 1\n10\n20\n0 0 0.5\n0 1 0.2\n1 0 0.1\n1 1 0.4\n";

    #[test]
    fn reads_a_small_file() {
        let s = wta_from_str(Path::new("w.txt"), "w", SMALL).unwrap();
        assert_eq!((s.n_uavs(), s.n_targets()), (2, 2));
        assert_eq!(s.p(1, 1), 0.4);
        assert_eq!(s.uavs[0].attacks, 1);
    }

    fn line_of(text: &str) -> usize {
        match wta_from_str(Path::new("w.txt"), "w", text).unwrap_err() {
            FileError::Line { line, .. } => line,
            e => panic!("{e}"),
        }
    }

    #[test]
    fn rejects_with_the_line() {
        // Truncated after the second probability: the error points past the last line.
        let truncated: String = SMALL.lines().take(5).map(|l| format!("{l}\n")).collect();
        assert_eq!(line_of(&truncated), 6);
        assert_eq!(line_of(&SMALL.replace("0 1 0.2", "0 1 1.2")), 5);
        assert_eq!(line_of(&SMALL.replace("0 1 0.2", "0 0 0.2")), 5);
        assert_eq!(line_of(&SMALL.replace("1 0 0.1", "2 0 0.1")), 6);
        assert_eq!(line_of(&SMALL.replace("2 2 1", "2 2")), 1);
        assert_eq!(line_of(&SMALL.replace("\n20\n", "\nabc\n")), 3);
        assert_eq!(line_of(&format!("{SMALL}0 0 0.3\n")), 8);
    }
}
