//! Where a training run's final policy goes beyond its own folder, and the rule that keeps a
//! quick try from replacing a policy it did not start from.
//!
//! A run always leaves its checkpoint (with the training state) in its own folder. It also
//! exports the policy (without the state, a third of the size: the file `solve` loads) to
//! - `--export PATH`, when given;
//! - else the training file's `checkpoint`, but only when the run trains the file's own
//!   configuration into the file's own `out` (no `--episodes`, `--seed` or other `--out`).
//!
//! Either way an existing file there is replaced only when it holds the weights the run
//! started from (a resumed run re-exporting its own policy) or with `--force`.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use uav_policy::Policy;

/// What a run will do with its final policy.
#[derive(Debug, Clone, PartialEq)]
pub enum Export {
    /// Write it here.
    To(PathBuf),
    /// The file names a checkpoint, but the run does not train the file's configuration.
    Withheld {
        target: PathBuf,
        because: Vec<String>,
    },
    /// Nowhere: the file names no checkpoint.
    Nowhere,
}

impl Export {
    /// The export of a run of a training file whose `checkpoint` is `file_checkpoint`:
    /// `explicit` (`--export`), else the file's checkpoint unless `overrides` (the
    /// command-line options that changed the file's configuration) is non-empty.
    pub fn decide(
        file_checkpoint: Option<&Path>,
        explicit: Option<&Path>,
        overrides: Vec<String>,
    ) -> Export {
        match (explicit, file_checkpoint) {
            (Some(path), _) => Export::To(path.to_path_buf()),
            (None, Some(target)) if overrides.is_empty() => Export::To(target.to_path_buf()),
            (None, Some(target)) => Export::Withheld {
                target: target.to_path_buf(),
                because: overrides,
            },
            (None, None) => Export::Nowhere,
        }
    }

    /// What to print at the end of the run, for a withheld export.
    pub fn withheld_note(&self) -> Option<String> {
        match self {
            Export::Withheld { target, because } => Some(format!(
                "not exported to {} (the file's checkpoint): {} changed the file's configuration; \
                 pass --export {} to write it there",
                target.display(),
                because.join(", "),
                target.display()
            )),
            _ => None,
        }
    }
}

/// Whether an export target may be replaced, decided before the run changes anything.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replace {
    /// Nothing is there yet.
    Missing,
    /// It holds the weights the run starts from, or `--force` was given.
    Allowed,
}

/// Checks, before training, that the run may later write `target`: it is missing, holds
/// the weights of `started_from` (the checkpoint the run resumes), or `force` is set.
pub fn may_replace(
    target: &Path,
    started_from: Option<&Path>,
    force: bool,
) -> anyhow::Result<Replace> {
    if !target.exists() {
        return Ok(Replace::Missing);
    }
    if force || started_from.is_some_and(|s| same_weights(s, target).unwrap_or(false)) {
        return Ok(Replace::Allowed);
    }
    bail!(
        "{} exists and is not the policy this run starts from: the run would replace it. \
         Pass --force to replace it, or --export PATH to write the policy elsewhere",
        target.display()
    )
}

/// Writes the policy and critic of the training checkpoint `from` to `to` without the
/// training state, keeping to what [`may_replace`] allowed before the run: a file that
/// appeared at `to` during the run is not replaced without `force`.
pub fn export(from: &Path, to: &Path, allowed: Replace, force: bool) -> anyhow::Result<()> {
    if allowed == Replace::Missing && to.exists() && !force {
        bail!(
            "{} appeared while the run trained; not replacing it (the run's own checkpoint is {}; \
             pass --force to replace it)",
            to.display(),
            from.display()
        );
    }
    if let Some(dir) = to.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Policy::load(from, tch::Device::Cpu)?
        .save(to)
        .with_context(|| format!("writing {}", to.display()))
}

/// Whether two checkpoints hold the same policy weights.
fn same_weights(a: &Path, b: &Path) -> anyhow::Result<bool> {
    let load = |p: &Path| Policy::load(p, tch::Device::Cpu).map(|p| p.flat_weights());
    Ok(load(a)? == load(b)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exports_only_the_files_own_configuration_unless_asked() {
        let file = Some(Path::new("checkpoints/p.safetensors"));
        assert_eq!(
            Export::decide(file, None, vec![]),
            Export::To("checkpoints/p.safetensors".into())
        );
        let withheld = Export::decide(file, None, vec!["--episodes".into()]);
        assert!(matches!(withheld, Export::Withheld { .. }));
        let note = withheld.withheld_note().unwrap();
        assert!(
            note.contains("--episodes") && note.contains("--export"),
            "{note}"
        );
        assert_eq!(
            Export::decide(file, Some(Path::new("x.safetensors")), vec!["--out".into()]),
            Export::To("x.safetensors".into())
        );
        assert_eq!(Export::decide(None, None, vec![]), Export::Nowhere);
    }

    #[test]
    fn an_existing_policy_is_replaced_only_when_started_from_or_forced() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (
            dir.path().join("a.safetensors"),
            dir.path().join("b.safetensors"),
        );
        let config = uav_policy::NetworkConfig {
            hidden: 8,
            stacks: 1,
            heads: 2,
            ff: 8,
        };
        Policy::seeded(config, tch::Device::Cpu, 1)
            .save(&a)
            .unwrap();
        Policy::seeded(config, tch::Device::Cpu, 2)
            .save(&b)
            .unwrap();
        let missing = dir.path().join("c.safetensors");
        assert_eq!(
            may_replace(&missing, None, false).unwrap(),
            Replace::Missing
        );
        assert!(may_replace(&b, None, false).is_err());
        assert!(may_replace(&b, Some(&a), false).is_err());
        assert_eq!(may_replace(&a, Some(&a), false).unwrap(), Replace::Allowed);
        assert_eq!(may_replace(&b, None, true).unwrap(), Replace::Allowed);
        // A file that appeared during the run is kept.
        assert!(export(&a, &b, Replace::Missing, false).is_err());
        export(&a, &missing, Replace::Missing, false).unwrap();
        assert!(same_weights(&a, &missing).unwrap());
    }
}
