//! The `[policies]` section: the named policies the RL methods decode.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;
use toml::{Spanned, Value};

use super::grid::{Reader, path_value};
use crate::training::TrainFile;

/// Where a named policy comes from.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicySource {
    /// A training file: its `checkpoint` when that exists, else trained in the run.
    Train {
        file: PathBuf,
        train: Box<TrainFile>,
    },
    /// A checkpoint file.
    Checkpoint(PathBuf),
}

/// The named policies of the section, each checked: a training file that reads, or a
/// checkpoint that exists.
pub fn read(
    r: &Reader,
    value: Option<&Spanned<Value>>,
) -> anyhow::Result<BTreeMap<String, PolicySource>> {
    let Some(value) = value else {
        return Ok(BTreeMap::new());
    };
    let line = r.line(value.span());
    let table = value.get_ref().as_table().ok_or_else(|| {
        r.fail(
            line,
            "policies",
            "must be a table of name = \"file\" entries",
        )
    })?;
    let mut out = BTreeMap::new();
    for (name, v) in table {
        let key = format!("policies.{name}");
        let file = path_value(v).ok_or_else(|| {
            r.fail(
                line,
                &key,
                "must be the path of a .toml or .safetensors file",
            )
        })?;
        let source = if file.extension().is_some_and(|e| e == "toml") {
            let train = TrainFile::read(&file).map_err(|e| r.fail(line, &key, format!("{e:#}")))?;
            PolicySource::Train {
                file,
                train: Box::new(train),
            }
        } else {
            if !file.exists() {
                return Err(r.fail(line, &key, format!("no checkpoint at {}", file.display())));
            }
            PolicySource::Checkpoint(file)
        };
        out.insert(name.clone(), source);
    }
    Ok(out)
}
