//! Reading and writing the files, with errors that name the file and the field: what every
//! reader and writer of [`super`] shares.

use std::path::{Path, PathBuf};

/// A file that could not be read, parsed or accepted.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: line {line}: {message}", path.display())]
    Line {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{}: field `{field}`: {message}", path.display())]
    Field {
        path: PathBuf,
        field: String,
        message: String,
    },
}

impl FileError {
    pub fn field(path: &Path, field: impl Into<String>, message: impl Into<String>) -> Self {
        FileError::Field {
            path: path.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// The field the error names, if any.
    pub fn field_name(&self) -> Option<&str> {
        match self {
            FileError::Field { field, .. } => Some(field),
            FileError::Io { .. } | FileError::Line { .. } => None,
        }
    }
}

pub(super) fn read_text(path: &Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

pub(super) fn write_text(path: &Path, text: &str) -> Result<(), FileError> {
    std::fs::write(path, text).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Deserializes `text`, naming the JSON path of the first field that fails.
pub(super) fn parse<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<T, FileError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = match e.path().to_string() {
            p if p == "." => "(document)".to_string(),
            p => p,
        };
        let inner = e.into_inner();
        let mut message = inner.to_string();
        let mut field = field;
        if inner.is_syntax() {
            // A syntax error stops the path at the enclosing list: name the key it was in.
            if let Some(key) = key_before(text, inner.line(), inner.column()) {
                field = format!("{field} … {key}");
            }
            if non_json_number_at(text, inner.line(), inner.column()) {
                message.push_str(" (NaN and infinities are not JSON numbers)");
            }
        }
        FileError::field(path, field, message)
    })
}

/// Is the token at (line, column) — 1-based, as serde_json reports them — NaN or Infinity?
fn non_json_number_at(text: &str, line: usize, column: usize) -> bool {
    let Some(l) = text.lines().nth(line.saturating_sub(1)) else {
        return false;
    };
    let start = column.saturating_sub(1).min(l.len());
    // serde_json points at or just past the first bad character.
    let window = &l[start.saturating_sub(1)..];
    let window = window.trim_start_matches([' ', ':', ',', '[']);
    ["NaN", "Infinity", "-Infinity", "aN", "nfinity"]
        .iter()
        .any(|w| window.starts_with(w))
}

/// The last object key that starts before (line, column).
fn key_before(text: &str, line: usize, column: usize) -> Option<String> {
    let offset: usize = text
        .lines()
        .take(line.saturating_sub(1))
        .map(|l| l.len() + 1)
        .sum::<usize>()
        + column.saturating_sub(1);
    let before = text.get(..offset.min(text.len()))?;
    let colon = before.rfind("\":")?;
    let open = before[..colon].rfind('"')?;
    Some(before[open + 1..colon].to_string())
}

/// Checks the `format` field before anything else, so a file of another kind is named as such.
pub(super) fn expect_format(path: &Path, text: &str, expected: &str) -> Result<(), FileError> {
    #[derive(serde::Deserialize)]
    struct Header {
        format: Option<serde_json::Value>,
    }
    let header: Header = parse(path, text)?;
    match header.format {
        None => Err(FileError::field(path, "format", "missing field `format`")),
        Some(serde_json::Value::String(f)) if f == expected => Ok(()),
        Some(other) => Err(FileError::field(
            path,
            "format",
            format!("unknown format {other}, expected \"{expected}\""),
        )),
    }
}
