//! The `[grid]` section: the initial lattice of cells.

use serde::{Deserialize, Serialize};

/// The initial lattice: `nx × ny` cells at spacing `dx_m`, the first at (`x0_m`, `y0_m`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct GridConfig {
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Cell spacing Δx, m (Table 1: 100 km).
    pub dx_m: f64,
    /// x of the first cell, m.
    pub x0_m: f64,
    /// y of the first cell, m.
    pub y0_m: f64,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            nx: 30,
            ny: 30,
            dx_m: 100e3,
            x0_m: 0.0,
            y0_m: 0.0,
        }
    }
}
