//! The buoy flags: stationary (landfast ice or a stuck GPS) and on land (the median position on
//! the committed coastline's land).

use anyhow::Result;
use chrono::TimeDelta;

use super::raw::BuoyTrack;
use crate::base::ring::in_ring;
use crate::geo::coastline::Coastline;
use crate::geo::domain::read_coastline;
use crate::geo::{Ellipsoid, Projection};

/// A day is "still" when every fix stays within this distance of the day's first fix, km.
pub const STILL_DAY_KM: f64 = 1.0;

/// Mean Earth radius for great-circle distances, km.
const EARTH_RADIUS_KM: f64 = 6371.0088;

/// Great-circle distance between two (lat, lon) points, km.
pub(super) fn distance_km(lat1: f64, lon1: f64, lat2: f64, lon2: f64) -> f64 {
    let (p1, p2) = (lat1.to_radians(), lat2.to_radians());
    let dp = p2 - p1;
    let dl = (lon2 - lon1).to_radians();
    let h = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
    2.0 * EARTH_RADIUS_KM * h.sqrt().min(1.0).asin()
}

/// Stillness of a track: (days checked, still days). A UTC day is checked when its fixes span
/// at least 12 h, and still when every fix is within [`STILL_DAY_KM`] of the day's first fix.
pub fn still_days(track: &BuoyTrack) -> (usize, usize) {
    let (mut checked, mut still) = (0, 0);
    let fixes = &track.fixes;
    let mut start = 0;
    while start < fixes.len() {
        let day = fixes[start].time.date();
        let mut end = start + 1;
        while end < fixes.len() && fixes[end].time.date() == day {
            end += 1;
        }
        let group = &fixes[start..end];
        let span = group[group.len() - 1].time - group[0].time;
        if span >= TimeDelta::hours(12) {
            checked += 1;
            let f0 = &group[0];
            if group
                .iter()
                .all(|f| distance_km(f0.lat, f0.lon, f.lat, f.lon) < STILL_DAY_KM)
            {
                still += 1;
            }
        }
        start = end;
    }
    (checked, still)
}

/// Land polygons projected to the EPSG:3413 plane, for point-on-land tests.
#[derive(Debug, Clone)]
pub struct LandMask {
    proj: Projection,
    rings: Vec<Vec<[f64; 2]>>,
    bbox: Vec<[f64; 4]>,
}

impl LandMask {
    /// Projects the land rings of `coast` (even–odd rule over all rings).
    pub fn from_coastline(coast: &Coastline) -> LandMask {
        let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
        let rings: Vec<Vec<[f64; 2]>> = coast.land.iter().map(|r| proj.lonlat_to_xy(r)).collect();
        let bbox = rings
            .iter()
            .map(|r| {
                r.iter().fold(
                    [
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                    ],
                    |b, p| {
                        [
                            b[0].min(p[0]),
                            b[1].max(p[0]),
                            b[2].min(p[1]),
                            b[3].max(p[1]),
                        ]
                    },
                )
            })
            .collect();
        LandMask { proj, rings, bbox }
    }

    /// The committed Natural Earth 1:110m coastline (`builtin:ne110m`, 55–90° N).
    pub fn builtin() -> Result<LandMask> {
        Ok(LandMask::from_coastline(&read_coastline("builtin:ne110m")?))
    }

    /// Whether the plane point (x, y) is on land. The point is nudged by ~0.1 mm so that it
    /// never sits exactly on an edge two rings share (the antimeridian cut).
    pub fn is_land_xy(&self, x: f64, y: f64) -> bool {
        let (x, y) = (x + 1.234e-4, y + 0.987e-4);
        let mut inside = false;
        for (r, b) in self.rings.iter().zip(&self.bbox) {
            if x >= b[0] && x <= b[1] && y >= b[2] && y <= b[3] && in_ring(r, x, y) {
                inside = !inside;
            }
        }
        inside
    }

    /// Whether (lat, lon) is on land.
    pub fn is_land(&self, lat: f64, lon: f64) -> bool {
        let (x, y) = self.proj.to_xy(lat, lon);
        self.is_land_xy(x, y)
    }
}

/// Median position of a track, (lat, lon): the component-wise median of its fixes in the
/// EPSG:3413 plane, mapped back. `None` for a track without fixes.
pub fn median_position(track: &BuoyTrack) -> Option<(f64, f64)> {
    let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
    let (mut xs, mut ys): (Vec<f64>, Vec<f64>) =
        track.fixes.iter().map(|f| proj.to_xy(f.lat, f.lon)).unzip();
    let median = crate::base::numeric::median;
    Some(proj.to_latlon(median(&mut xs)?, median(&mut ys)?))
}

/// Sets the track's `stationary` and `on_land` flags (see the module docs); returns the
/// stillness counts (days checked, still days).
pub fn set_flags(track: &mut BuoyTrack, land: &LandMask) -> (usize, usize) {
    let (checked, still) = still_days(track);
    track.stationary = checked > 0 && 2 * still > checked;
    track.on_land = median_position(track).is_some_and(|(lat, lon)| land.is_land(lat, lon));
    (checked, still)
}
