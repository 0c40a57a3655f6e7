//! The `[geo]` and `[domain]` sections (the projection and the basin), and the geographic
//! options of `[physics]`: how the Coriolis parameter and the distance to the coast are found.

use serde::{Deserialize, Serialize};

/// How the Coriolis parameter is found.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CoriolisKind {
    /// f = 2Ω sin φ at the cell's latitude (from the projection).
    #[default]
    Latitude,
    /// f = `physics.coriolis_f` everywhere.
    Constant,
}

/// Which point of the coastline the coastal force is measured from (docs/model.md §5 **[choice]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CoastDistanceKind {
    /// The nearest coastal point (literal, cheap).
    #[default]
    NearestPoint,
    /// The nearest point on the polyline joining consecutive coastal points (a true normal).
    Polyline,
}

/// Map projection of the model plane.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ProjectionKind {
    /// An idealised plane at a nominal latitude and longitude.
    #[default]
    Plane,
    /// NSIDC north polar stereographic (EPSG:3413, WGS84).
    PolarStereographic,
}

/// Geography settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct GeoConfig {
    /// Projection of the model plane.
    pub projection: ProjectionKind,
    /// Nominal latitude of an idealised plane, degrees north.
    pub plane_lat_deg: f64,
    /// Nominal longitude of an idealised plane, degrees east.
    pub plane_lon_deg: f64,
    /// Ellipsoid of the polar-stereographic projection **[choice]** (the paper's is unknown).
    pub ellipsoid: EllipsoidKind,
}

/// Earth model of the polar-stereographic projection.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EllipsoidKind {
    /// WGS84, as EPSG:3413.
    #[default]
    Wgs84,
    /// Hughes (1980), as the older NSIDC SSM/I grids.
    Hughes1980,
    /// A sphere of radius 6371 km.
    Sphere,
}

impl Default for GeoConfig {
    fn default() -> Self {
        Self {
            projection: ProjectionKind::Plane,
            plane_lat_deg: 80.0,
            plane_lon_deg: 0.0,
            ellipsoid: EllipsoidKind::Wgs84,
        }
    }
}

/// Basin shape.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DomainKind {
    /// Unbounded plane, no coastal points.
    #[default]
    None,
    /// A closed rectangle `[xmin, xmax] × [ymin, ymax]` lined with coastal points.
    Box,
    /// A region drawn in lon/lat (`region_lonlat`) on the polar-stereographic plane, bounded by a
    /// real coastline; some region edges are open boundaries.
    Region,
}

/// An open edge of the domain region: ice that crosses it leaves the model as export.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OpenBoundary {
    /// Name, e.g. "Fram Strait".
    pub name: String,
    /// Index i of the region edge from vertex i to vertex i + 1 (the last edge closes the ring).
    pub edge: usize,
}

/// The basin and the lengths tied to the cell spacing.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct DomainConfig {
    /// Basin shape.
    pub kind: DomainKind,
    /// Box west edge, m.
    pub xmin_m: f64,
    /// Box east edge, m.
    pub xmax_m: f64,
    /// Box south edge, m.
    pub ymin_m: f64,
    /// Box north edge, m.
    pub ymax_m: f64,
    /// Coastal point spacing, m (Table 1: 25 km; default Δx/4).
    pub coast_spacing_m: Option<f64>,
    /// Area of a coastal point in the SPH sums, m² (paper: 2500 km² at Δx = 100 km; default
    /// (Δx/2)²).
    pub coast_area_m2: Option<f64>,
    /// Stress-point offset d, m (paper: 25 km; default Δx/4).
    pub stress_offset_m: Option<f64>,
    /// Merge distance, m (paper: 0.4Δx).
    pub merge_distance_m: Option<f64>,
    /// Region domains: the coastline, `builtin:ne110m` (the committed Natural Earth 1:110m
    /// asset), a GeoJSON asset written by `sphice prep coastline`, or an ESRI shapefile.
    pub coastline: String,
    /// Region domains: the region's vertices as [lon, lat] pairs, degrees. Edges are straight
    /// lines in the plane.
    pub region_lonlat: Vec<[f64; 2]>,
    /// Region domains: the open edges.
    pub open_boundaries: Vec<OpenBoundary>,
    /// Initial cells are placed only at least this far from every coastal point, m (default
    /// 0.5Δx).
    pub min_coast_distance_m: Option<f64>,
}

impl Default for DomainConfig {
    fn default() -> Self {
        Self {
            kind: DomainKind::None,
            xmin_m: 0.0,
            xmax_m: 0.0,
            ymin_m: 0.0,
            ymax_m: 0.0,
            coast_spacing_m: None,
            coast_area_m2: None,
            stress_offset_m: None,
            merge_distance_m: None,
            coastline: "builtin:ne110m".into(),
            region_lonlat: vec![],
            open_boundaries: vec![],
            min_coast_distance_m: None,
        }
    }
}
