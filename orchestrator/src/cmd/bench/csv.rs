//! Every bench's table, also written as CSV with `--csv`.

use std::path::Path;

use anyhow::Context;

/// Writes a bench's table (header and rows, one line each) as CSV to `path`, if given.
pub fn write_csv(path: Option<&Path>, rows: &[String]) -> anyhow::Result<()> {
    if let Some(path) = path {
        std::fs::write(path, rows.join("\n") + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
