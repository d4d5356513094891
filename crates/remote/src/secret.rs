//! The run's secret: what a remote worker must present to get in.

use std::io::{Read as _, Write as _};
use std::os::unix::fs::OpenOptionsExt as _;
use std::path::Path;

use crate::{RemoteError, Result};

/// A run's secret: 32 random bytes as hex.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("Secret(..)")
    }
}

/// The user name remote workers present.
pub const WORKER_USER: &str = "worker";

/// Writes `text` to a new file readable by its owner only (mode 600).
fn write_private(path: &Path, text: &str) -> Result<()> {
    let io = |e: std::io::Error| RemoteError::Io(format!("writing {}: {e}", path.display()));
    let _ = std::fs::remove_file(path);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .map_err(io)?;
    f.write_all(text.as_bytes()).map_err(io)
}

impl Secret {
    /// A fresh secret from the system's random source.
    pub fn generate() -> Result<Secret> {
        let mut bytes = [0u8; 32];
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut bytes))
            .map_err(|e| RemoteError::Io(format!("reading /dev/urandom: {e}")))?;
        Ok(Secret(bytes.iter().map(|b| format!("{b:02x}")).collect()))
    }

    /// The secret in `path` (its first line, at least 16 characters, no `:`).
    pub fn read(path: &Path) -> Result<Secret> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| RemoteError::Io(format!("reading the secret {}: {e}", path.display())))?;
        let secret = text.lines().next().unwrap_or("").trim().to_string();
        if secret.len() < 16 || secret.contains(':') || secret.contains(char::is_whitespace) {
            return Err(RemoteError::Io(format!(
                "{}: a secret is one line of at least 16 characters, without `:` or spaces",
                path.display()
            )));
        }
        Ok(Secret(secret))
    }

    /// Writes the secret to `path` with mode 600.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_private(path, &format!("{}\n", self.0))
    }

    /// Writes the learner's user-password dictionary to `path`, mode 600: the one user
    /// remote workers present, with this secret.
    pub fn write_dictionary(&self, path: &Path) -> Result<()> {
        write_private(path, &format!("{WORKER_USER}:{}\n", self.0))
    }

    pub(crate) fn as_str(&self) -> &str {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt as _;

    #[test]
    fn a_secret_is_written_for_its_owner_only_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("remote.secret");
        let s = Secret::generate().unwrap();
        assert_eq!(s.as_str().len(), 64);
        s.write(&path).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        assert_eq!(Secret::read(&path).unwrap(), s);
        let users = dir.path().join("remote.users");
        s.write_dictionary(&users).unwrap();
        assert_eq!(
            std::fs::metadata(&users).unwrap().permissions().mode() & 0o777,
            0o600
        );
        assert!(
            std::fs::read_to_string(users)
                .unwrap()
                .starts_with("worker:")
        );
        std::fs::write(dir.path().join("short"), "abc\n").unwrap();
        assert!(Secret::read(&dir.path().join("short")).is_err());
    }
}
