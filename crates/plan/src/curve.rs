//! A training run's curve, `curve.csv`: one [`CurvePoint`] per training episode, written as
//! the run goes and read back by column name.

use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

/// One training episode.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    pub episode: usize,
    /// The scale (UAVs, targets) of the episode's instance.
    pub scale: (usize, usize),
    /// E(S) of the episode's sampled solution.
    pub sampled_effectiveness: f64,
    /// The update's actor and critic losses and mean entropy.
    pub loss: f64,
    pub critic_loss: f64,
    pub entropy: f64,
    /// Mean greedy E on the validation set, on the episodes where it is measured.
    pub validation_greedy: Option<f64>,
    /// Mean over the validation instances of the greedy decoder's E divided by greedy
    /// marginal return's on the same instance (above 1: the policy beats it), where
    /// measured; the measure `keep = "best"` selects by. Curves written before it have none.
    pub validation_ratio: Option<f64>,
}

/// The columns of `curve.csv`, in order.
pub const CURVE_HEADER: &str = "episode,scale,sampled_effectiveness,loss,critic_loss,entropy,validation_greedy,validation_ratio";

/// The columns every curve file has; `validation_ratio`, the last of [`CURVE_HEADER`], came
/// later and may be missing.
const REQUIRED_COLUMNS: usize = 7;

/// A curve file that cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CurveError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: line {line}: {message}")]
    Malformed {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

impl CurvePoint {
    /// The point as a line of `curve.csv` (without the newline).
    pub fn csv(&self) -> String {
        format!(
            "{},{}x{},{},{},{},{},{},{}",
            self.episode,
            self.scale.0,
            self.scale.1,
            self.sampled_effectiveness,
            self.loss,
            self.critic_loss,
            self.entropy,
            optional(self.validation_greedy),
            optional(self.validation_ratio),
        )
    }
}

fn optional(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

/// Every point of the curve file at `path`, in file order. Columns are found by their names
/// in the header, so a reader never depends on their positions.
pub fn read_curve(path: &Path) -> Result<Vec<CurvePoint>, CurveError> {
    let text = std::fs::read_to_string(path).map_err(|source| CurveError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |line: usize, message: String| CurveError::Malformed {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let index = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| bad(1, format!("no column `{name}` in the header")))
    };
    let names: Vec<&str> = CURVE_HEADER.split(',').collect();
    let mut columns: Vec<Option<usize>> = names[..REQUIRED_COLUMNS]
        .iter()
        .map(|name| index(name).map(Some))
        .collect::<Result<_, _>>()?;
    columns.extend(
        names[REQUIRED_COLUMNS..]
            .iter()
            .map(|name| header.iter().position(|h| h == name)),
    );
    lines
        .enumerate()
        .map(|(i, line)| {
            let n = i + 2;
            let fields: Vec<&str> = line.split(',').collect();
            // A missing optional column reads as empty.
            let field = |c: usize| -> Result<&str, CurveError> {
                let Some(column) = columns[c] else {
                    return Ok("");
                };
                fields
                    .get(column)
                    .copied()
                    .ok_or_else(|| bad(n, format!("no `{}`", names[c])))
            };
            let maybe = |c: usize| -> Result<Option<f64>, CurveError> {
                let v = field(c)?;
                if v.is_empty() {
                    return Ok(None);
                }
                v.parse()
                    .map(Some)
                    .map_err(|_| bad(n, format!("`{v}` is not a number")))
            };
            let num = |c: usize| -> Result<f64, CurveError> {
                let v = field(c)?;
                v.parse()
                    .map_err(|_| bad(n, format!("`{v}` is not a number")))
            };
            let scale = field(1)?;
            let parsed = scale
                .split_once('x')
                .and_then(|(u, t)| Some((u.parse().ok()?, t.parse().ok()?)));
            Ok(CurvePoint {
                episode: num(0)? as usize,
                scale: parsed.ok_or_else(|| bad(n, format!("`{scale}` is not a scale")))?,
                sampled_effectiveness: num(2)?,
                loss: num(3)?,
                critic_loss: num(4)?,
                entropy: num(5)?,
                validation_greedy: maybe(6)?,
                validation_ratio: maybe(7)?,
            })
        })
        .collect()
}

/// The curve file `path`, ready to append to: a fresh one with its header, or (resuming at
/// `episode` > 0) the existing one cut back to the points up to `episode`, so a curve that
/// ran ahead of its last checkpoint never holds an episode twice.
pub fn open_curve(path: &Path, episode: usize) -> Result<BufWriter<std::fs::File>, CurveError> {
    let io = |source| CurveError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file =
        BufWriter::new(std::fs::File::create(path.with_extension("csv.partial")).map_err(io)?);
    writeln!(file, "{CURVE_HEADER}").map_err(io)?;
    if episode > 0 {
        for point in read_curve(path)?.iter().filter(|p| p.episode <= episode) {
            writeln!(file, "{}", point.csv()).map_err(io)?;
        }
    }
    file.into_inner()
        .map_err(|e| io(e.into_error()))?
        .sync_all()
        .map_err(io)?;
    std::fs::rename(path.with_extension("csv.partial"), path).map_err(io)?;
    let file = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(io)?;
    Ok(BufWriter::new(file))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(episode: usize, validation: Option<f64>) -> CurvePoint {
        CurvePoint {
            episode,
            scale: (10, 3),
            sampled_effectiveness: 110.25 + episode as f64,
            loss: -0.5,
            critic_loss: 0.0,
            entropy: 1.75,
            validation_greedy: validation,
            validation_ratio: validation.map(|v| v / 110.0),
        }
    }

    #[test]
    fn a_curve_reads_back_what_was_written_and_resumes_without_repeats() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.csv");
        let mut w = open_curve(&path, 0).unwrap();
        let points: Vec<CurvePoint> = (1..=4)
            .map(|e| point(e, (e == 2).then_some(111.5)))
            .collect();
        for p in &points {
            writeln!(w, "{}", p.csv()).unwrap();
        }
        drop(w);
        assert_eq!(read_curve(&path).unwrap(), points);
        // Resumed from a checkpoint at episode 2: the rows past it go.
        drop(open_curve(&path, 2).unwrap());
        assert_eq!(read_curve(&path).unwrap(), points[..2]);
    }

    #[test]
    fn columns_are_read_by_name_and_bad_rows_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.csv");
        let reordered = "scale,episode,validation_greedy,entropy,critic_loss,loss,sampled_effectiveness\n10x3,7,,0.5,0,1,99\n";
        std::fs::write(&path, reordered).unwrap();
        // A curve from before `validation_ratio` reads, without it.
        let p = &read_curve(&path).unwrap()[0];
        assert_eq!(
            (p.episode, p.scale, p.sampled_effectiveness),
            (7, (10, 3), 99.0)
        );
        assert_eq!(p.validation_ratio, None);
        std::fs::write(&path, format!("{CURVE_HEADER}\n1,10x3,x,0,0,0,\n")).unwrap();
        let e = read_curve(&path).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("`x`"), "{e}");
        std::fs::write(&path, "episode,scale\n").unwrap();
        assert!(
            read_curve(&path)
                .unwrap_err()
                .to_string()
                .contains("sampled_effectiveness")
        );
    }
}
