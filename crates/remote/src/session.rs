//! The Zenoh sessions: a listening peer that binds only where it is told, and a client.

use std::path::Path;

use zenoh::{Config, Session, Wait as _};

use crate::secret::WORKER_USER;
use crate::{RemoteError, Result, Secret};

fn set(config: &mut Config, key: &str, value: &str) -> Result<()> {
    config
        .insert_json5(key, value)
        .map_err(|e| RemoteError::zenoh(format!("setting {key} = {value}"), e))
}

fn json(s: &str) -> String {
    serde_json::to_string(s).expect("a string")
}

/// What both ends share: no scouting of any kind, no other endpoint.
fn base(mode: &str) -> Result<Config> {
    let mut c = Config::default();
    set(&mut c, "mode", &json(mode))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    Ok(c)
}

/// A peer listening on `endpoint` only (e.g. `tcp/10.0.0.1:7447`), admitting the sessions
/// that present the secret of `dictionary` (`Secret::write_dictionary`).
pub fn listen(endpoint: &str, secret: &Secret, dictionary: &Path) -> Result<Session> {
    let mut c = base("peer")?;
    set(&mut c, "listen/endpoints", &format!("[{}]", json(endpoint)))?;
    set(&mut c, "connect/endpoints", "[]")?;
    set(&mut c, "transport/auth/usrpwd/user", &json("learner"))?;
    set(
        &mut c,
        "transport/auth/usrpwd/password",
        &json(secret.as_str()),
    )?;
    set(
        &mut c,
        "transport/auth/usrpwd/dictionary_file",
        &json(&dictionary.to_string_lossy()),
    )?;
    zenoh::open(c)
        .wait()
        .map_err(|e| RemoteError::zenoh(format!("listening on {endpoint}"), e))
}

/// A client connected to `endpoint` with the secret; fails when the learner refuses it or
/// cannot be reached.
pub fn connect(endpoint: &str, secret: &Secret) -> Result<Session> {
    let mut c = base("client")?;
    set(
        &mut c,
        "connect/endpoints",
        &format!("[{}]", json(endpoint)),
    )?;
    set(&mut c, "listen/endpoints", "[]")?;
    set(&mut c, "transport/auth/usrpwd/user", &json(WORKER_USER))?;
    set(
        &mut c,
        "transport/auth/usrpwd/password",
        &json(secret.as_str()),
    )?;
    zenoh::open(c).wait().map_err(|e| RemoteError::Join {
        endpoint: endpoint.to_string(),
        detail: format!("refused or unreachable (a wrong secret is refused): {e}"),
    })
}
