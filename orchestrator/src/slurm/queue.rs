//! What Slurm says of submitted jobs: `squeue` (with accounting off, it is the one source;
//! it keeps an ended job for the controller's MinJobAge, then forgets it).

use std::collections::BTreeMap;
use std::process::Command;

use anyhow::Context;

/// The states of a job that has ended.
const ENDED: &[&str] = &[
    "COMPLETED",
    "CANCELLED",
    "FAILED",
    "TIMEOUT",
    "NODE_FAIL",
    "PREEMPTED",
    "OUT_OF_MEMORY",
    "BOOT_FAIL",
    "DEADLINE",
];

/// Whether a job in `state` has ended.
pub fn ended(state: &str) -> bool {
    ENDED.contains(&state)
}

/// The state of every task of the jobs `ids` that Slurm still knows, by task id
/// (`123_4` for array task 4 of job 123, `122` for a plain job).
pub fn states(ids: &[String]) -> anyhow::Result<BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    for id in ids {
        let o = Command::new("squeue")
            .args(["-h", "-r", "--states=all", "-o", "%i|%T", "-j", id])
            .output()
            .context("running squeue (is Slurm installed here?)")?;
        if o.status.success() {
            out.extend(parse(&String::from_utf8_lossy(&o.stdout)));
            continue;
        }
        // An id the controller has forgotten is an error of squeue's: nothing known. Any
        // other failure (the controller unreachable a moment) says nothing of the jobs.
        let err = String::from_utf8_lossy(&o.stderr);
        if !err.contains("Invalid job id") {
            anyhow::bail!("squeue -j {id}: {}", err.trim());
        }
    }
    Ok(out)
}

/// `squeue -o '%i|%T'` lines into (task id, state).
fn parse(text: &str) -> impl Iterator<Item = (String, String)> + '_ {
    text.lines().filter_map(|l| {
        let (id, state) = l.trim().split_once('|')?;
        Some((id.to_string(), state.to_string()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squeue_lines_parse_into_task_states() {
        let got: Vec<(String, String)> =
            parse("12_0|COMPLETED\n12_1|RUNNING\n\n13|PENDING\n").collect();
        assert_eq!(got.len(), 3);
        assert_eq!(got[1], ("12_1".into(), "RUNNING".into()));
        assert!(ended("CANCELLED") && !ended("PENDING") && !ended("COMPLETING"));
    }
}
