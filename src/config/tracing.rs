//! The `[tracing]` section: the source regions whose ice the cells keep account of.

use serde::{Deserialize, Serialize};

/// A named region whose ice is traced: [lon, lat] vertices, edges straight in the plane.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TracingRegion {
    /// Name, e.g. "Laptev shelf".
    pub name: String,
    /// [lon, lat] vertices (at least 3).
    pub lonlat: Vec<[f64; 2]>,
}

/// Source-region tracing: each cell carries the area fractions of its ice by region of origin
/// (the regions in order, then "elsewhere").
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TracingConfig {
    /// The regions (none by default).
    pub regions: Vec<TracingRegion>,
}
