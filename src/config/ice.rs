//! The `[ice]` section: the initial ice fields.

use serde::{Deserialize, Serialize};

/// Initial ice fields.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum IceInit {
    /// Uniform thickness and compactness.
    Uniform {
        /// Mean thickness, m.
        h_m: f64,
        /// Compactness, 0–1.
        a: f64,
    },
    /// Hunke (2001) / CICE `box2001`: A rising linearly from `a_floor` at the west wall to 1 at
    /// the east wall, ice `thickness_m` thick where present (mean thickness h = thickness·A).
    Box2001 {
        /// Ice thickness where present, m (CICE: 2 m).
        thickness_m: f64,
        /// Smallest compactness, so that every cell carries ice.
        a_floor: f64,
    },
    /// Mehlmann et al. (2021): A = 1, h = 0.3 + 0.005[sin(6e−5 x) + sin(3e−5 y)] m.
    Mehlmann2021,
    /// Mean thickness from a plane-grid field `h` (`builtin:icesat-fm`, the ICESat Feb–Mar
    /// climatology, or a CSV from `sphice prep icesat`), uniform compactness. Where the field is
    /// missing or below 5 cm, the mean of the positive nodes within two grid spacings is used,
    /// else `fallback_h_m`.
    Gridded {
        /// The thickness grid.
        file: String,
        /// Thickness where the grid has none nearby, m.
        fallback_h_m: f64,
        /// Compactness: everywhere, or where `a_file` has no value.
        a: f64,
        /// Initial compactness from a lat/lon NetCDF field (ERA5 `siconc`, a satellite
        /// concentration regridded to lat/lon), the record nearest `time.start`, units 1 or %.
        /// The mean thickness is then A times the thickness of `file`, which is that of the ice.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        a_file: Option<String>,
        /// Compactness variable of `a_file` (default `siconc`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        a_var: Option<String>,
    },
}

impl Default for IceInit {
    fn default() -> Self {
        IceInit::Uniform { h_m: 2.5, a: 1.0 }
    }
}
