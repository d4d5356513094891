//! The batch scripts a Slurm run submits, and `sbatch` itself.

use std::path::Path;
use std::process::Command;

use anyhow::{Context, bail};

/// A word for a POSIX shell, single-quoted where it needs to be.
pub fn quote(word: &str) -> String {
    if !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
    {
        return word.to_string();
    }
    format!("'{}'", word.replace('\'', r"'\''"))
}

/// A batch script that runs `command` (already quoted words) in `cwd`.
pub fn script(what: &str, cwd: &Path, command: &[String]) -> String {
    format!(
        "#!/bin/bash\n\
         # Written by `orchestrator run --executor slurm`: {what}.\n\
         set -euo pipefail\n\
         cd {}\n\
         exec {}\n",
        quote(&cwd.to_string_lossy()),
        command.join(" ")
    )
}

/// Submits `script` with `args` (before the script) and returns Slurm's job id.
pub fn submit(script: &Path, args: &[String]) -> anyhow::Result<String> {
    let o = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .context("running sbatch (is Slurm installed here?)")?;
    if !o.status.success() {
        bail!(
            "sbatch {} {} failed: {}",
            args.join(" "),
            script.display(),
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    // `--parsable` prints `JOBID` or `JOBID;CLUSTER`.
    let out = String::from_utf8_lossy(&o.stdout);
    let id = out.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed no job id: `{}`", out.trim());
    }
    Ok(id)
}

/// `0,2,5-7` for shards 0, 2, 5, 6, 7 (`sbatch --array`).
pub fn array_spec(shards: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < shards.len() {
        let mut j = i;
        while j + 1 < shards.len() && shards[j + 1] == shards[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            shards[i].to_string()
        } else {
            format!("{}-{}", shards[i], shards[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_are_quoted_only_where_needed() {
        assert_eq!(quote("solve.grid.uavs=[5,10]"), "'solve.grid.uavs=[5,10]'");
        assert_eq!(quote("/a/b.toml"), "/a/b.toml");
        assert_eq!(quote("it's"), r"'it'\''s'");
        assert_eq!(quote(""), "''");
    }

    #[test]
    fn array_specs_fold_runs() {
        assert_eq!(array_spec(&[0, 2, 5, 6, 7]), "0,2,5-7");
        assert_eq!(array_spec(&[3]), "3");
        assert_eq!(array_spec(&[0, 1, 2, 3]), "0-3");
    }
}
