//! The `[watchdog]` section: the checks after every full step that stop a run going wrong.

use serde::{Deserialize, Serialize};

/// The watchdog: after every full step the run stops, with a diagnostic of the
/// culprit cell and a `crash-state.nc`, on a non-finite value, a cell faster than
/// `max_speed_ms`, or an accepted sub-step shorter than `min_substep_s`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogConfig {
    /// Largest believable ice speed, m/s **[choice]** 2.
    pub max_speed_ms: f64,
    /// Shortest believable accepted sub-step, s (default `time.min_substep_s`).
    pub min_substep_s: Option<f64>,
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        Self {
            max_speed_ms: 2.0,
            min_substep_s: None,
        }
    }
}
