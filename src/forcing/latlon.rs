//! Forcing from fields on latitude–longitude grids (NetCDF, [`crate::io::netcdf`]): each record is
//! resampled onto a polar-stereographic plane grid over the domain and the result is a
//! [`GriddedField`], linear in space and time.
//!
//! Vectors are rotated to plane axes at every source node *before* interpolation, so the field
//! stays smooth across the pole, where east and north turn with longitude. Sea-level pressure is
//! interpolated as a scalar and turned into geostrophic wind on the plane grid (docs/model.md §7.2). Nodes
//! the file does not cover are missing; a missing value at a node the cells can reach is an
//! error naming the file, variable, record and position.

use anyhow::{Result, anyhow, bail};
use chrono::NaiveDateTime;

use super::Setting;
use super::slp::{Geostrophic, GridSpec, GriddedField};
use crate::base::ring::in_ring;
use crate::base::time::format_time;
use crate::geo::{DomainKind, Projection};
use crate::io::netcdf::{CoordNames, LatLonFile, Quantity, Stencil, apply, stencil};

/// What a lat/lon file provides.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LatLonQuantity {
    /// A vector from its east and north components.
    Vector {
        /// Eastward component.
        u_var: String,
        /// Northward component.
        v_var: String,
    },
    /// Sea-level pressure, turned into geostrophic wind.
    Slp {
        /// The pressure variable.
        var: String,
    },
    /// An air temperature, °C, as the field's first component (the second is 0).
    Temperature {
        /// The temperature variable.
        var: String,
    },
}

/// The plane grid of a lat/lon forcing: the domain's bounding box plus two spacings.
pub fn forcing_grid(run: &Setting, spacing: f64) -> GridSpec {
    let (x0, x1, y0, y1) = domain_bbox(run);
    let m = 2.0 * spacing;
    GridSpec {
        x0: x0 - m,
        y0: y0 - m,
        dx: spacing,
        nx: ((x1 - x0 + 2.0 * m) / spacing).ceil() as usize + 1,
        ny: ((y1 - y0 + 2.0 * m) / spacing).ceil() as usize + 1,
    }
}

fn domain_polygon(run: &Setting) -> Vec<[f64; 2]> {
    let d = run.domain;
    match d.kind {
        DomainKind::Region => run.projection.lonlat_to_xy(&d.region_lonlat),
        DomainKind::Box => vec![
            [d.xmin_m, d.ymin_m],
            [d.xmax_m, d.ymin_m],
            [d.xmax_m, d.ymax_m],
            [d.xmin_m, d.ymax_m],
        ],
        DomainKind::None => {
            let [x0, y0, x1, y1] = run.lattice;
            vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
        }
    }
}

fn domain_bbox(run: &Setting) -> (f64, f64, f64, f64) {
    let poly = domain_polygon(run);
    poly.iter().fold(
        (f64::MAX, f64::MIN, f64::MAX, f64::MIN),
        |(x0, x1, y0, y1), p| (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1])),
    )
}

/// Nodes the cells can reach: inside the domain, or one spacing from it.
fn needed_nodes(run: &Setting, grid: &GridSpec) -> Vec<bool> {
    let poly = domain_polygon(run);
    let s = grid.dx;
    let mut out = Vec::with_capacity(grid.nx * grid.ny);
    for j in 0..grid.ny {
        for i in 0..grid.nx {
            let (x, y) = (grid.x0 + i as f64 * s, grid.y0 + j as f64 * s);
            let near = (-1..=1)
                .any(|a| (-1..=1).any(|b| in_ring(&poly, x + a as f64 * s, y + b as f64 * s)));
            out.push(near);
        }
    }
    out
}

/// Indices of the records covering [start, start + duration]: from the last at or before the
/// start to the first at or after the end. A file without a time axis is steady.
fn covering_records(
    file: &LatLonFile,
    var: &str,
    start: NaiveDateTime,
    duration_s: f64,
) -> Result<Vec<(usize, f64)>> {
    if file.times.len() <= 1 {
        return Ok(vec![(0, 0.0)]);
    }
    let secs: Vec<f64> = file
        .times
        .iter()
        .map(|t| (*t - start).num_milliseconds() as f64 / 1000.0)
        .collect();
    let first = secs.iter().rposition(|&s| s <= 0.0);
    let last = secs.iter().position(|&s| s >= duration_s);
    match (first, last) {
        (Some(a), Some(b)) => Ok((a..=b).map(|k| (k, secs[k])).collect()),
        _ => {
            let end = start + chrono::Duration::milliseconds((duration_s * 1000.0) as i64);
            bail!(
                "{}: `{var}` covers {} to {}, but the run needs {} to {}",
                file.path().display(),
                format_time(file.times[0]),
                format_time(*file.times.last().expect("two or more")),
                format_time(start),
                format_time(end)
            )
        }
    }
}

/// Build the forcing field of a lat/lon NetCDF file over the run.
pub fn from_netcdf(
    run: &Setting,
    path: &str,
    q: &LatLonQuantity,
    names: &CoordNames,
    spacing: f64,
) -> Result<GriddedField> {
    let proj = run.projection;
    let primary = match q {
        LatLonQuantity::Vector { u_var, .. } => u_var,
        LatLonQuantity::Slp { var } | LatLonQuantity::Temperature { var } => var,
    };
    let file = LatLonFile::open(std::path::Path::new(path), primary, names)?;
    let grid = forcing_grid(run, spacing);
    let needed = needed_nodes(run, &grid);
    let stencils: Vec<Option<Stencil>> = (0..grid.ny)
        .flat_map(|j| (0..grid.nx).map(move |i| (i, j)))
        .map(|(i, j)| {
            let (la, lo) =
                proj.to_latlon(grid.x0 + i as f64 * grid.dx, grid.y0 + j as f64 * grid.dx);
            stencil(&file.lat, &file.lon, la, lo)
        })
        .collect();
    let resample = |vals: &[f64]| -> Vec<f64> {
        stencils
            .iter()
            .map(|s| s.as_ref().map_or(f64::NAN, |s| apply(s, vals)))
            .collect()
    };
    let records = covering_records(&file, primary, run.start, run.duration_s)?;
    let mut field = GriddedField {
        grid,
        times: vec![],
        data: Vec::with_capacity(records.len() * grid.nx * grid.ny),
    };
    let geo_op = Geostrophic::new(&grid, &proj, run.rho_air);
    for (k, t) in records {
        let nodes: Vec<[f64; 2]> = match q {
            LatLonQuantity::Vector { u_var, v_var } => {
                let u = file.read(u_var, k, Quantity::Speed)?;
                let v = file.read(v_var, k, Quantity::Speed)?;
                let nlon = u.lon.len();
                let (mut ux, mut uy) = (vec![0.0; u.values.len()], vec![0.0; u.values.len()]);
                for (n, (a, b)) in u.values.iter().zip(&v.values).enumerate() {
                    (ux[n], uy[n]) = proj.en_to_xy(u.lon[n % nlon], *a, *b);
                }
                let (x, y) = (resample(&ux), resample(&uy));
                x.into_iter().zip(y).map(|(a, b)| [a, b]).collect()
            }
            LatLonQuantity::Slp { var } => {
                let p = file.read(var, k, Quantity::Pressure)?;
                geo_op.apply(&resample(&p.values))
            }
            LatLonQuantity::Temperature { var } => {
                let t = file.read(var, k, Quantity::Temperature)?;
                resample(&t.values).into_iter().map(|t| [t, 0.0]).collect()
            }
        };
        if let Some(n) =
            (0..nodes.len()).find(|&n| needed[n] && !nodes[n].iter().all(|c| c.is_finite()))
        {
            let (i, j) = (n % grid.nx, n / grid.nx);
            let (la, lo) =
                proj.to_latlon(grid.x0 + i as f64 * grid.dx, grid.y0 + j as f64 * grid.dx);
            let when = file
                .times
                .get(k)
                .map(|t| format!(" at {}", format_time(*t)))
                .unwrap_or_default();
            return Err(anyhow!(
                "{path}: `{primary}`{when} has no value at {la:.2}°N {lo:.2}°E, inside the domain (missing data, or outside the file's grid: latitudes {:.2} to {:.2})",
                file.lat.iter().copied().fold(f64::MAX, f64::min),
                file.lat.iter().copied().fold(f64::MIN, f64::max),
            ));
        }
        field.times.push(t);
        field.data.extend(nodes);
    }
    Ok(field)
}

/// A scalar field (a fraction, such as sea-ice compactness) of record `k` at the plane points
/// `xy`; `None` where the file has no value.
pub fn fraction_at(
    proj: &Projection,
    path: &str,
    var: &str,
    names: &CoordNames,
    when: NaiveDateTime,
    xy: &[[f64; 2]],
) -> Result<Vec<Option<f64>>> {
    let file = LatLonFile::open(std::path::Path::new(path), var, names)?;
    // the record nearest to `when`
    let k = (0..file.times.len())
        .min_by_key(|&k| (file.times[k] - when).num_seconds().abs())
        .unwrap_or(0);
    let f = file.read(var, k, Quantity::Fraction)?;
    Ok(xy
        .iter()
        .map(|p| {
            let (la, lo) = proj.to_latlon(p[0], p[1]);
            stencil(&f.lat, &f.lon, la, lo)
                .map(|s| apply(&s, &f.values))
                .filter(|v| v.is_finite())
        })
        .collect())
}
