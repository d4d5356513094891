//! Service names of one run.

/// The services of the run `run_id` (any string of letters, digits, `-` and `_`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    pub episodes: String,
    pub weights: String,
    pub heartbeats: String,
}

impl ServiceNames {
    pub fn of(run_id: &str) -> Self {
        ServiceNames {
            episodes: format!("uav-fleet/{run_id}/episodes"),
            weights: format!("uav-fleet/{run_id}/weights"),
            heartbeats: format!("uav-fleet/{run_id}/heartbeats"),
        }
    }
}
