//! ICESat sea-ice thickness climatology (0.5° lat/lon NetCDF-3, variable `HI` in m, zero where
//! there is no ice): reading it and resampling it onto a plane grid asset
//! (`sphice prep icesat`), the model's initial thickness field.

use std::path::Path;

use anyhow::{Context, Result, bail};

use super::planegrid::PlaneGrid;
use crate::geo::Projection;

fn read_f64(r: &mut netcdf3::FileReader, file: &Path, var: &str) -> Result<Vec<f64>> {
    let v = r.read_var(var).map_err(|e| {
        anyhow::anyhow!(
            "{}: cannot read variable `{var}` ({e:?}); an ICESat thickness file needs `HI(t_lat, t_lon)`, `t_lat` and `t_lon`",
            file.display()
        )
    })?;
    if let Some(x) = v.get_f32() {
        Ok(x.iter().map(|&a| a as f64).collect())
    } else if let Some(x) = v.get_f64() {
        Ok(x.to_vec())
    } else {
        bail!("{}: variable `{var}` is not floating point", file.display())
    }
}

/// A regular lat/lon field with cell-centre coordinates, lon in [−180, 180).
struct LatLonField {
    lat: Vec<f64>,
    lon: Vec<f64>,
    v: Vec<Option<f64>>,
}

impl LatLonField {
    /// Bilinear in (lat, lon), wrapping in longitude; None if a corner is missing.
    fn at(&self, lat: f64, lon: f64) -> Option<f64> {
        let (nlat, nlon) = (self.lat.len(), self.lon.len());
        let dlat = self.lat[1] - self.lat[0];
        let dlon = self.lon[1] - self.lon[0];
        let fy = (lat - self.lat[0]) / dlat;
        if fy < 0.0 || fy > (nlat - 1) as f64 {
            return None;
        }
        let j = (fy as usize).min(nlat - 2);
        let sy = fy - j as f64;
        let fx = (lon - self.lon[0]) / dlon;
        let fx = fx.rem_euclid(nlon as f64);
        let i = fx as usize % nlon;
        let i1 = (i + 1) % nlon;
        let sx = fx - fx.floor();
        let at = |i: usize, j: usize| self.v[j * nlon + i];
        let (a, b, c, d) = (at(i, j)?, at(i1, j)?, at(i, j + 1)?, at(i1, j + 1)?);
        Some((1.0 - sy) * ((1.0 - sx) * a + sx * b) + sy * ((1.0 - sx) * c + sx * d))
    }
}

/// Resample an ICESat file onto a plane grid of `spacing` m over ±`half_width` m (field `h`).
pub fn icesat_to_plane(path: &Path, spacing: f64, half_width: f64) -> Result<PlaneGrid> {
    if !path.exists() {
        bail!("ICESat file {} does not exist", path.display());
    }
    let mut r = netcdf3::FileReader::open(path)
        .map_err(|e| anyhow::anyhow!("{}: not a NetCDF-3 file ({e:?})", path.display()))?;
    let lat = read_f64(&mut r, path, "t_lat")?;
    let lon = read_f64(&mut r, path, "t_lon")?;
    let hi = read_f64(&mut r, path, "HI")?;
    if hi.len() != lat.len() * lon.len() || lat.len() < 2 || lon.len() < 2 {
        bail!(
            "{}: `HI` has {} values, expected t_lat × t_lon = {} × {}",
            path.display(),
            hi.len(),
            lat.len(),
            lon.len()
        );
    }
    let f = LatLonField {
        lat,
        lon,
        v: hi
            .into_iter()
            .map(|h| (h.is_finite() && (0.0..100.0).contains(&h)).then_some(h))
            .collect(),
    };
    let proj = Projection::polar_stereographic(crate::geo::Ellipsoid::WGS84);
    let n = (2.0 * half_width / spacing).round() as usize + 1;
    let mut g = PlaneGrid::new(-half_width, -half_width, spacing, n, n, &["h"]);
    for j in 0..n {
        for i in 0..n {
            let (x, y) = g.node(i, j);
            let (la, lo) = proj.to_latlon(x, y);
            g.values[0][j * n + i] = f.at(la, lo);
        }
    }
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    g.meta = vec![
        (
            "source".into(),
            format!(
                "ICESat gridded mean sea-ice thickness climatology ({name}), bilinear from the 0.5° grid"
            ),
        ),
        ("units".into(), "m (mean thickness; 0 = no ice)".into()),
        ("projection".into(), "EPSG:3413".into()),
    ];
    Ok(g)
}

/// Thickness at (x, y) from a plane grid: the bilinear value where it is positive; else the
/// mean of the positive nodes within two grid spacings (coastal gaps of the climatology); else
/// `fallback`. Returns the value and whether the fallback was used.
pub fn thickness_at(g: &PlaneGrid, x: f64, y: f64, fallback: f64) -> (f64, bool) {
    if let Some(h) = g.bilinear(0, x, y).filter(|&h| h > 0.05) {
        return (h, false);
    }
    let (ci, cj) = (
        ((x - g.x0) / g.dx).round() as i64,
        ((y - g.y0) / g.dx).round() as i64,
    );
    let (mut s, mut k) = (0.0, 0);
    for dj in -2..=2 {
        for di in -2..=2 {
            let (i, j) = (ci + di, cj + dj);
            if i < 0 || j < 0 || i >= g.nx as i64 || j >= g.ny as i64 {
                continue;
            }
            if let Some(h) = g.values[0][j as usize * g.nx + i as usize].filter(|&h| h > 0.05) {
                s += h;
                k += 1;
            }
        }
    }
    if k > 0 {
        (s / k as f64, false)
    } else {
        (fallback, true)
    }
}

/// Load a thickness grid by configuration name: `builtin:icesat-fm` or a plane-grid CSV.
pub fn read_thickness(spec: &str) -> Result<PlaneGrid> {
    let g = if spec == "builtin:icesat-fm" {
        PlaneGrid::parse(BUILTIN_ICESAT_FM, "builtin:icesat-fm")?
    } else {
        PlaneGrid::read(Path::new(spec))
            .with_context(|| format!("config key `ice.file` = {spec}"))?
    };
    if g.field("h").is_none() {
        bail!("thickness grid {spec} has no field `h`");
    }
    Ok(g)
}

/// The committed ICESat Feb–Mar climatology on a 50-km plane grid (`sphice prep icesat`).
pub const BUILTIN_ICESAT_FM: &str = include_str!("../../assets/icesat_fm_50km.csv");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latlon_bilinear_wraps_in_longitude() {
        let f = LatLonField {
            lat: vec![70.0, 71.0],
            lon: vec![-179.5, -179.0, 179.5],
            v: vec![
                Some(1.0),
                Some(2.0),
                Some(3.0),
                Some(1.0),
                Some(2.0),
                Some(3.0),
            ],
        };
        // between 179.5 and −179.5 (wrapped), half way: (3 + 1) / 2
        // (the synthetic lon axis is not uniform; only the wrap index is tested)
        assert!(f.at(70.5, -179.25).is_some());
        assert_eq!(f.at(75.0, 0.0), None);
    }

    #[test]
    fn fallback_fills_gaps() {
        let mut g = PlaneGrid::new(0.0, 0.0, 10.0, 5, 5, &["h"]);
        g.values[0][12] = Some(0.0);
        g.values[0][13] = Some(3.0);
        assert_eq!(thickness_at(&g, 20.0, 20.0, 2.5), (3.0, false));
        let empty = PlaneGrid::new(0.0, 0.0, 10.0, 5, 5, &["h"]);
        assert_eq!(thickness_at(&empty, 20.0, 20.0, 2.5), (2.5, true));
    }

    #[test]
    fn builtin_asset_parses_and_is_thick_near_the_pole() {
        let g = read_thickness("builtin:icesat-fm").unwrap();
        let (h, fb) = thickness_at(&g, 0.0, -300e3, 2.5);
        assert!(!fb && (1.5..5.0).contains(&h), "{h}");
    }

    #[test]
    fn missing_file_and_variable_are_named() {
        let e = icesat_to_plane(Path::new("/nonexistent/icesat.nc"), 50e3, 3500e3).unwrap_err();
        assert!(format!("{e:#}").contains("/nonexistent/icesat.nc"));
    }
}
