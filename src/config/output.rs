//! The `[output]` section: what a run writes.

use serde::{Deserialize, Serialize};

/// Output settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Write `trajectories.nc`.
    pub trajectories: bool,
    /// Also write `grid.nc` (SPH to a regular EPSG:3413 grid) at this spacing, m (none: off).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grid_spacing_m: Option<f64>,
    /// Interval of the gridded output, s (a multiple of `time.full_step_s`).
    pub grid_interval_s: f64,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            trajectories: true,
            grid_spacing_m: None,
            grid_interval_s: 86400.0,
        }
    }
}
