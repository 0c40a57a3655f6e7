//! The embedded default ocean current (docs/model.md §7.3): annual-mean geostrophic surface currents
//! relative to 500 dbar, derived from the Levitus (1982) temperature and salinity climatology,
//! and the [`VectorField`] that serves such a field from a plane-grid asset.
//!
//! This module owns the whole derivation (`sphice prep` calls [`levitus_currents`]):
//!
//! 1. **Equation of state.** The UNESCO International Equation of State of seawater, EOS-80
//!    (Millero & Poisson 1981 for one atmosphere; Millero et al. 1980 for the secant bulk
//!    modulus), as set out by Fofonoff & Millard (1983, UNESCO Tech. Pap. Mar. Sci. 44,
//!    pp. 15–19): [`density_eos80`], [`secant_bulk_modulus`], [`specific_volume_anomaly`].
//!    Temperatures are taken as given (IPTS-68, the scale of the 1982 climatology).
//! 2. **Pressure from depth.** Saunders (1981, J. Phys. Oceanogr. 11, 573–574):
//!    p = [(1 − c₁) − √((1 − c₁)² − 8.84·10⁻⁶ z)] / 4.42·10⁻⁶ dbar, c₁ = (5.92 + 5.25 sin²φ)·10⁻³
//!    ([`pressure_from_depth`]).
//! 3. **Dynamic height.** For each 1° column north of [`MIN_LAT_DEG`] with valid T and S at every
//!    level down to the reference pressure, ΔD = ∫₀^{500 dbar} δ(S, T, p) dp (trapezoid in p,
//!    p in Pa, the last interval cut at 500 dbar by linear interpolation of δ), in J/kg = m²/s²;
//!    the steric height is η = ΔD/g ([`dynamic_height`]).
//! 4. **Geostrophy.** On the latitude–longitude grid, with centred differences:
//!    u_e = −(1/(f R)) ∂ΔD/∂φ, v_n = (1/(f R cos φ)) ∂ΔD/∂λ, f = 2Ω sin φ, R = 6371 km
//!    (e.g. Pond & Pickard 1983, §8.4). The longitude wraps; the top row's northern neighbour is
//!    the same row 180° away (across the pole). Where a neighbour is missing (land, shallow
//!    water) the current of an ocean column is zero; land columns have none. North of
//!    [`POLAR_CAP_LAT_DEG`] the lon/lat difference is ill-conditioned (zonal steps of a few km
//!    across a field that keeps its 1° structure around the pole, giving spurious currents of
//!    up to 65 cm/s); there the same centred difference is taken along the axes of a local
//!    polar-stereographic plane over ±1° of latitude in true distance.
//! 5. **The model plane.** At each 1° column the current is rotated to EPSG:3413 plane axes
//!    ([`Projection::en_to_xy`] at the column's own longitude, so the components stay smooth
//!    across the pole), then interpolated bilinearly in longitude and latitude to the nodes of a
//!    regular plane grid (±3500 km), stored as a [`PlaneGrid`] with fields `u`, `v` (m/s).
//!
//! [`GridCurrents`] reads such a grid back as the ocean-current forcing: bilinear in the plane,
//! zero where a value is missing or outside the grid.

use std::fmt;
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail, ensure};
use netcdf3::{DataVector, FileReader};

use crate::forcing::VectorField;
use crate::geo::{Ellipsoid, OMEGA, Projection};
use crate::io::planegrid::PlaneGrid;

/// Reference (level of no motion) pressure, dbar.
pub const REFERENCE_PRESSURE_DBAR: f64 = 500.0;

/// Columns are used from this latitude northwards, degrees north (the plane grid reaches about
/// 58° N at the middle of its edges; further south its nodes have no value).
pub const MIN_LAT_DEG: f64 = 57.0;

/// North of this latitude (degrees north) the gradient is taken in a local plane rather than
/// by lon/lat differences (see `geostrophic`).
pub const POLAR_CAP_LAT_DEG: f64 = 87.0;

/// Acceleration of gravity used for steric height, m/s².
pub const GRAVITY: f64 = 9.81;

/// Earth radius for the geostrophic differences, m.
pub const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// Half-width of the plane grid, m (x, y ∈ [−3500, 3500] km).
pub const HALF_WIDTH_M: f64 = 3_500e3;

/// Radius of the circle around the Beaufort Gyre centre for the circulation check, m.
pub const GYRE_CIRCLE_RADIUS_M: f64 = 300e3;

/// Where the report samples the steric height: (name, lat, lon), degrees.
pub const STERIC_SITES: [(&str, f64, f64); 3] = [
    ("Beaufort Gyre", 75.0, -150.0),
    ("Eurasian Basin", 85.0, 60.0),
    ("Fram Strait", 79.0, 0.0),
];

// ---------------------------------------------------------------------------------------------
// EOS-80
// ---------------------------------------------------------------------------------------------

/// Density of seawater at one standard atmosphere, kg/m³ (Millero & Poisson 1981; Fofonoff &
/// Millard 1983, eqs 13–14): ρ(S, t, 0) = ρ_w(t) + A S + B S^{3/2} + C S², with ρ_w the density of
/// standard mean ocean water (Bigg 1967). S practical salinity, t °C (IPTS-68).
pub fn density_surface(s: f64, t: f64) -> f64 {
    let rho_w = 999.842594
        + t * (6.793952e-2
            + t * (-9.095290e-3 + t * (1.001685e-4 + t * (-1.120083e-6 + t * 6.536332e-9))));
    let a = 8.24493e-1 + t * (-4.0899e-3 + t * (7.6438e-5 + t * (-8.2467e-7 + t * 5.3875e-9)));
    let b = -5.72466e-3 + t * (1.0227e-4 + t * -1.6546e-6);
    let c = 4.8314e-4;
    rho_w + s * (a + s.sqrt() * b + c * s)
}

/// Secant bulk modulus K(S, t, p) of EOS-80, bar (Millero et al. 1980; Fofonoff & Millard 1983,
/// eqs 15–19): K = K(S, t, 0) + A p + B p², p in bar (here taken in dbar and divided by 10).
pub fn secant_bulk_modulus(s: f64, t: f64, p_dbar: f64) -> f64 {
    let p = p_dbar / 10.0;
    let s15 = s * s.sqrt();
    let kw = 19652.21 + t * (148.4206 + t * (-2.327105 + t * (1.360477e-2 + t * -5.155288e-5)));
    let k0 = kw
        + s * (54.6746 + t * (-0.603459 + t * (1.09987e-2 + t * -6.1670e-5)))
        + s15 * (7.944e-2 + t * (1.6483e-2 + t * -5.3009e-4));
    let aw = 3.239908 + t * (1.43713e-3 + t * (1.16092e-4 + t * -5.77905e-7));
    let a = aw + s * (2.2838e-3 + t * (-1.0981e-5 + t * -1.6078e-6)) + 1.91075e-4 * s15;
    let bw = 8.50935e-5 + t * (-6.12293e-6 + t * 5.2787e-8);
    let b = bw + s * (-9.9348e-7 + t * (2.0816e-8 + t * 9.1697e-10));
    k0 + p * (a + p * b)
}

/// In-situ density of EOS-80, kg/m³: ρ(S, t, p) = ρ(S, t, 0) / (1 − p/K(S, t, p)) (Fofonoff &
/// Millard 1983, eq. 7; p in bar). Check value ρ(35, 25, 10000 dbar) = 1062.53817 kg/m³.
pub fn density_eos80(s: f64, t: f64, p_dbar: f64) -> f64 {
    density_surface(s, t) / (1.0 - (p_dbar / 10.0) / secant_bulk_modulus(s, t, p_dbar))
}

/// Specific volume anomaly δ(S, t, p) = 1/ρ(S, t, p) − 1/ρ(35, 0, p), m³/kg (Fofonoff & Millard
/// 1983, `SVAN`; check value 981.3021·10⁻⁸ m³/kg at S = 40, t = 40 °C, p = 10000 dbar).
pub fn specific_volume_anomaly(s: f64, t: f64, p_dbar: f64) -> f64 {
    1.0 / density_eos80(s, t, p_dbar) - 1.0 / density_eos80(35.0, 0.0, p_dbar)
}

/// Pressure (dbar) at depth `z_m` (m, positive down) and latitude `lat_deg` (Saunders 1981):
/// p = [(1 − c₁) − √((1 − c₁)² − 8.84·10⁻⁶ z)] / 4.42·10⁻⁶, c₁ = (5.92 + 5.25 sin²φ)·10⁻³.
pub fn pressure_from_depth(z_m: f64, lat_deg: f64) -> f64 {
    let s2 = lat_deg.to_radians().sin().powi(2);
    let c1 = (5.92 + 5.25 * s2) * 1e-3;
    ((1.0 - c1) - ((1.0 - c1).powi(2) - 8.84e-6 * z_m).sqrt()) / 4.42e-6
}

/// Dynamic height anomaly ΔD = ∫₀^{p_ref} δ dp (J/kg = m²/s²) of one column: `depth_m` the
/// level depths (m, increasing), `s`, `t` salinity and temperature at those levels (None where
/// missing), trapezoid in p with p in Pa and the pressure of each level from
/// [`pressure_from_depth`]. The last interval is cut at `p_ref_dbar` with δ interpolated linearly
/// in p; above the first level δ is taken constant. None unless every level down to (and
/// including the first one at or below) `p_ref_dbar` is valid.
pub fn dynamic_height(
    depth_m: &[f64],
    s: &[Option<f64>],
    t: &[Option<f64>],
    lat_deg: f64,
    p_ref_dbar: f64,
) -> Option<f64> {
    let mut prev: Option<(f64, f64)> = None; // (p dbar, δ)
    let mut sum = 0.0;
    for (k, &z) in depth_m.iter().enumerate() {
        let (sk, tk) = (s.get(k).copied()??, t.get(k).copied()??);
        let p = pressure_from_depth(z, lat_deg);
        let d = specific_volume_anomaly(sk, tk, p);
        let (p0, d0) = prev.unwrap_or((0.0, d));
        if p >= p_ref_dbar {
            let d_ref = if p > p0 {
                d0 + (d - d0) * (p_ref_dbar - p0) / (p - p0)
            } else {
                d
            };
            sum += 0.5 * (d0 + d_ref) * (p_ref_dbar - p0);
            return Some(sum * 1e4);
        }
        sum += 0.5 * (d0 + d) * (p - p0);
        prev = Some((p, d));
    }
    None
}

// ---------------------------------------------------------------------------------------------
// The latitude–longitude grid
// ---------------------------------------------------------------------------------------------

/// A regular latitude–longitude grid (cell centres), row-major with longitude fastest.
#[derive(Debug, Clone)]
struct LatLonGrid {
    /// Latitude of row 0, degrees.
    lat0: f64,
    /// Row spacing, degrees (> 0).
    dlat: f64,
    /// Number of rows.
    nlat: usize,
    /// Longitude of column 0, degrees.
    lon0: f64,
    /// Column spacing, degrees (> 0).
    dlon: f64,
    /// Number of columns.
    nlon: usize,
}

impl LatLonGrid {
    fn lat(&self, j: usize) -> f64 {
        self.lat0 + j as f64 * self.dlat
    }

    fn lon(&self, i: usize) -> f64 {
        self.lon0 + i as f64 * self.dlon
    }

    /// Whether the columns close around the globe.
    fn global(&self) -> bool {
        (self.nlon as f64 * self.dlon - 360.0).abs() < 1e-6 * 360.0
    }

    /// Whether row `j` is the last one before the pole of its hemisphere (its outward neighbour
    /// is the same row across the pole), so the pole can be crossed there.
    fn crosses_pole(&self, j: usize) -> bool {
        self.global()
            && self.nlon.is_multiple_of(2)
            && (90.0 - self.lat(j).abs() - 0.5 * self.dlat).abs() < 1e-6
    }

    /// Column index across the pole from `i`.
    fn opposite(&self, i: usize) -> usize {
        (i + self.nlon / 2) % self.nlon
    }

    /// The column east (`step` = 1) or west (−1) of `i`, wrapping on a global grid.
    fn step_lon(&self, i: usize, step: isize) -> Option<usize> {
        let k = i as isize + step;
        if self.global() {
            Some(k.rem_euclid(self.nlon as isize) as usize)
        } else {
            (0..self.nlon as isize).contains(&k).then_some(k as usize)
        }
    }

    /// The neighbour of (j, i) one row north (`step` = 1) or south (−1): (row, column), across
    /// the pole where the grid allows.
    fn step_lat(&self, j: usize, i: usize, step: isize) -> Option<(usize, usize)> {
        let k = j as isize + step;
        if (0..self.nlat as isize).contains(&k) {
            Some((k as usize, i))
        } else if self.crosses_pole(j) && (self.lat(j) > 0.0) == (step > 0) {
            Some((j, self.opposite(i)))
        } else {
            None
        }
    }

    /// Interpolate `value(j, i)` bilinearly in longitude and latitude at (lat, lon); None where
    /// a corner is missing or outside. Beyond the last row before a pole, the row across the pole
    /// (at lon + 180°) serves as the next row.
    fn sample<const N: usize>(
        &self,
        lat: f64,
        lon: f64,
        value: &dyn Fn(usize, usize) -> Option<[f64; N]>,
    ) -> Option<[f64; N]> {
        let along = |j: usize, lon: f64| -> Option<[f64; N]> {
            let mut fx = (lon - self.lon0) / self.dlon;
            if self.global() {
                fx = fx.rem_euclid(self.nlon as f64);
            } else if !(0.0..=(self.nlon - 1) as f64).contains(&fx) {
                return None;
            }
            let i0 = (fx.floor() as usize).min(self.nlon - 1);
            let sx = fx - i0 as f64;
            let i1 = if self.global() {
                (i0 + 1) % self.nlon
            } else {
                (i0 + 1).min(self.nlon - 1)
            };
            let (a, b) = (value(j, i0)?, value(j, i1)?);
            Some(std::array::from_fn(|k| (1.0 - sx) * a[k] + sx * b[k]))
        };
        let fy = (lat - self.lat0) / self.dlat;
        let top = (self.nlat - 1) as f64;
        let (lo, hi, sy) = if (0.0..=top).contains(&fy) {
            let j0 = (fy.floor() as usize).min(self.nlat.saturating_sub(2));
            let sy = fy - j0 as f64;
            (
                along(j0, lon)?,
                along((j0 + 1).min(self.nlat - 1), lon)?,
                sy,
            )
        } else if fy > top && fy <= top + 1.0 && self.crosses_pole(self.nlat - 1) {
            let j = self.nlat - 1;
            (along(j, lon)?, along(j, lon + 180.0)?, fy - top)
        } else if (-1.0..0.0).contains(&fy) && self.crosses_pole(0) {
            (along(0, lon + 180.0)?, along(0, lon)?, fy + 1.0)
        } else {
            return None;
        };
        Some(std::array::from_fn(|k| (1.0 - sy) * lo[k] + sy * hi[k]))
    }
}

/// Geostrophic surface current (u_e, v_n), m/s, from dynamic height `dd` (J/kg) on `g`:
/// u_e = −(1/(f R)) ∂ΔD/∂φ, v_n = (1/(f R cos φ)) ∂ΔD/∂λ, centred differences. Zero where a
/// neighbour is missing (or within 5° of the equator); None where `dd` is.
///
/// North of [`POLAR_CAP_LAT_DEG`] the zonal step R cos φ Δλ shrinks to a few
/// km while the climatology keeps its 1° structure around the pole, and the zonal difference
/// turns a gridding artefact into currents of tens of cm/s. There the gradient is taken in a
/// local polar-stereographic plane (sphere of radius R) instead: centred differences of ΔD,
/// interpolated bilinearly in lon/lat, over ±R Δφ true distance along both plane axes (the
/// meridional stencil of the grid, made isotropic), u = −(1/f) ∂ΔD/∂y, v = (1/f) ∂ΔD/∂x,
/// rotated back to east/north.
fn geostrophic(g: &LatLonGrid, dd: &[Option<f64>]) -> Vec<Option<[f64; 2]>> {
    let at = |(j, i): (usize, usize)| dd[j * g.nlon + i];
    let dd_at = |j: usize, i: usize| dd[j * g.nlon + i].map(|d| [d]);
    let cap = Projection::polar_stereographic(Ellipsoid::sphere(EARTH_RADIUS_M));
    let h = EARTH_RADIUS_M * g.dlat.to_radians();
    let mut out = vec![None; dd.len()];
    for j in 0..g.nlat {
        let lat = g.lat(j);
        let phi = lat.to_radians();
        let f = 2.0 * OMEGA * phi.sin();
        for i in 0..g.nlon {
            if at((j, i)).is_none() {
                continue;
            }
            let lon = g.lon(i);
            let grad = || -> Option<[f64; 2]> {
                if lat.abs() < 5.0 {
                    return None;
                }
                if lat >= POLAR_CAP_LAT_DEG {
                    let (x, y) = cap.to_xy(lat, lon);
                    let step = h * cap.scale_factor_at_lat(lat);
                    let d = |dx: f64, dy: f64| {
                        let (la, lo) = cap.to_latlon(x + dx, y + dy);
                        g.sample(la, lo, &dd_at).map(|[d]| d)
                    };
                    let ddx = (d(step, 0.0)? - d(-step, 0.0)?) / (2.0 * h);
                    let ddy = (d(0.0, step)? - d(0.0, -step)?) / (2.0 * h);
                    let (ue, vn) = cap.xy_to_en(lon, -ddy / f, ddx / f);
                    return Some([ue, vn]);
                }
                let n = at(g.step_lat(j, i, 1)?)?;
                let s = at(g.step_lat(j, i, -1)?)?;
                let e = at((j, g.step_lon(i, 1)?))?;
                let w = at((j, g.step_lon(i, -1)?))?;
                let dphi = 2.0 * g.dlat.to_radians();
                let dlam = 2.0 * g.dlon.to_radians();
                Some([
                    -(n - s) / dphi / (f * EARTH_RADIUS_M),
                    (e - w) / dlam / (f * EARTH_RADIUS_M * phi.cos()),
                ])
            };
            out[j * g.nlon + i] = Some(grad().unwrap_or([0.0, 0.0]));
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Reading the climatology
// ---------------------------------------------------------------------------------------------

/// The T, S climatology north of [`MIN_LAT_DEG`]: level depths and per-column values.
struct Climatology {
    grid: LatLonGrid,
    depth_m: Vec<f64>,
    /// [level][j * nlon + i], None where missing.
    temp: Vec<Vec<Option<f64>>>,
    salt: Vec<Vec<Option<f64>>>,
}

/// A variable as f64 whatever its stored type.
fn read_f64(reader: &mut FileReader, name: &str) -> Result<Vec<f64>> {
    let v = reader
        .read_var(name)
        .map_err(|e| anyhow!("cannot read variable `{name}`: {e}"))?;
    Ok(match v {
        DataVector::F32(x) => x.into_iter().map(f64::from).collect(),
        DataVector::F64(x) => x,
        DataVector::I16(x) => x.into_iter().map(f64::from).collect(),
        DataVector::I32(x) => x.into_iter().map(f64::from).collect(),
        DataVector::I8(x) => x.into_iter().map(f64::from).collect(),
        DataVector::U8(x) => x.into_iter().map(f64::from).collect(),
    })
}

/// The fill values (`_FillValue`, `missing_value`) of a variable.
fn fill_values(reader: &FileReader, var: &str) -> Vec<f64> {
    let ds = reader.data_set();
    let mut out = vec![];
    for name in ["_FillValue", "missing_value"] {
        if let Some(v) = ds.get_var_attr_f32(var, name) {
            out.extend(v.iter().map(|&x| f64::from(x)));
        }
        if let Some(v) = ds.get_var_attr_f64(var, name) {
            out.extend_from_slice(v);
        }
    }
    out
}

/// A regular axis: (first value, spacing); errors if irregular.
fn regular_axis(v: &[f64], name: &str) -> Result<(f64, f64)> {
    ensure!(v.len() >= 2, "axis `{name}` has fewer than 2 points");
    let d = (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64;
    ensure!(d > 0.0, "axis `{name}` is not increasing");
    for (k, x) in v.iter().enumerate() {
        ensure!(
            (x - (v[0] + k as f64 * d)).abs() < 1e-3 * d,
            "axis `{name}` is not evenly spaced"
        );
    }
    Ok((v[0], d))
}

fn read_climatology(path: &Path) -> Result<Climatology> {
    let mut reader = FileReader::open(path).map_err(|e| anyhow!("cannot open as NetCDF-3: {e}"))?;
    let mut dims = None;
    for var in ["TEMP", "SALT"] {
        let Some(v) = reader.data_set().get_var(var) else {
            bail!("no variable `{var}` (expected {var}(depth, lat, lon))");
        };
        let d = v.dim_names();
        ensure!(
            d.len() == 3,
            "variable `{var}` has dimensions {d:?}, expected (depth, lat, lon)"
        );
        if let Some(prev) = &dims {
            ensure!(*prev == d, "TEMP and SALT have different dimensions");
        }
        dims = Some(d);
    }
    let dims = dims.unwrap_or_default();
    let axis = |reader: &mut FileReader, d: &str| -> Result<Vec<f64>> {
        if reader.data_set().get_var(d).is_none() {
            bail!("no coordinate variable for dimension `{d}`");
        }
        read_f64(reader, d)
    };
    let depth_m: Vec<f64> = axis(&mut reader, &dims[0])?
        .into_iter()
        .map(f64::abs)
        .collect();
    ensure!(
        depth_m.windows(2).all(|w| w[1] > w[0]),
        "depth axis `{}` is not increasing downwards",
        dims[0]
    );
    let lat = axis(&mut reader, &dims[1])?;
    let lon = axis(&mut reader, &dims[2])?;
    let (lat0, dlat) = regular_axis(&lat, &dims[1])?;
    let (lon0, dlon) = regular_axis(&lon, &dims[2])?;
    let (nz, ny, nx) = (depth_m.len(), lat.len(), lon.len());
    // Keep the rows from MIN_LAT_DEG northwards.
    let j_first = lat
        .iter()
        .position(|&l| l >= MIN_LAT_DEG)
        .ok_or_else(|| anyhow!("no latitude row north of {MIN_LAT_DEG}° N in `{}`", dims[1]))?;
    let grid = LatLonGrid {
        lat0: lat0 + j_first as f64 * dlat,
        dlat,
        nlat: ny - j_first,
        lon0,
        dlon,
        nlon: nx,
    };
    let mut field =
        |var: &str, valid: std::ops::RangeInclusive<f64>| -> Result<Vec<Vec<Option<f64>>>> {
            let fills = fill_values(&reader, var);
            let data = read_f64(&mut reader, var)?;
            ensure!(
                data.len() == nz * ny * nx,
                "variable `{var}` has {} values, expected {nz} × {ny} × {nx}",
                data.len()
            );
            Ok((0..nz)
                .map(|k| {
                    data[(k * ny + j_first) * nx..(k + 1) * ny * nx]
                        .iter()
                        .map(|&x| {
                            let fill = fills.iter().any(|&f| {
                                x == f || (f.abs() > 1e6 && (x - f).abs() <= 1e-6 * f.abs())
                            });
                            (!fill && x.is_finite() && valid.contains(&x)).then_some(x)
                        })
                        .collect()
                })
                .collect())
        };
    let temp = field("TEMP", -3.0..=40.0)?;
    let salt = field("SALT", 0.0..=45.0)?;
    Ok(Climatology {
        grid,
        depth_m,
        temp,
        salt,
    })
}

// ---------------------------------------------------------------------------------------------
// The prep
// ---------------------------------------------------------------------------------------------

/// What [`levitus_currents`] found: checks against the known Arctic circulation.
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentsReport {
    /// Plane-grid nodes along x and y.
    pub nx: usize,
    /// Plane-grid nodes along y.
    pub ny: usize,
    /// Plane-grid spacing, m.
    pub spacing_m: f64,
    /// 1° columns with a dynamic height 0/500 dbar (north of [`MIN_LAT_DEG`]).
    pub columns: usize,
    /// Plane-grid nodes with a current.
    pub nodes_with_current: usize,
    /// Plane-grid nodes north of 70° N with a current.
    pub nodes_n70: usize,
    /// Largest current speed at the plane-grid nodes north of 70° N, m/s.
    pub max_speed_n70: f64,
    /// Median current speed at the plane-grid nodes north of 70° N, m/s.
    pub median_speed_n70: f64,
    /// Median current speed at the 1° columns north of 70° N with a defined gradient, m/s.
    pub median_speed_n70_columns: f64,
    /// Steric height 0/500 dbar (m) at [`STERIC_SITES`], in that order; None where undefined.
    pub steric_height_m: [Option<f64>; 3],
    /// Circulation ∮ u·dl (m²/s), counterclockwise, of the plane current around a circle of
    /// radius [`GYRE_CIRCLE_RADIUS_M`] centred on the Beaufort Gyre site (75° N, 150° W);
    /// negative = clockwise = anticyclonic in the northern hemisphere.
    pub beaufort_circulation_m2s: f64,
}

impl CurrentsReport {
    /// Sense of rotation of the Beaufort Gyre from the sign of the circulation.
    pub fn beaufort_sense(&self) -> &'static str {
        if self.beaufort_circulation_m2s < 0.0 {
            "anticyclonic (clockwise)"
        } else if self.beaufort_circulation_m2s > 0.0 {
            "cyclonic (counterclockwise)"
        } else {
            "none"
        }
    }
}

impl fmt::Display for CurrentsReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "plane grid {} × {} at {:.0} km; {} 1° columns with ΔD(0/{:.0} dbar); {} nodes with a current",
            self.nx,
            self.ny,
            self.spacing_m / 1e3,
            self.columns,
            REFERENCE_PRESSURE_DBAR,
            self.nodes_with_current
        )?;
        writeln!(
            f,
            "north of 70°N ({} nodes): max speed {:.1} cm/s, median {:.2} cm/s (1° columns: {:.2} cm/s)",
            self.nodes_n70,
            100.0 * self.max_speed_n70,
            100.0 * self.median_speed_n70,
            100.0 * self.median_speed_n70_columns
        )?;
        for ((name, lat, lon), h) in STERIC_SITES.iter().zip(self.steric_height_m) {
            let h = h.map_or_else(|| "undefined".to_string(), |h| format!("{h:.3} m"));
            writeln!(f, "steric height 0/500 dbar, {name} ({lat}°N {lon}°E): {h}")?;
        }
        write!(
            f,
            "Beaufort Gyre: circulation {:.3e} m²/s around a {:.0}-km circle: {}",
            self.beaufort_circulation_m2s,
            GYRE_CIRCLE_RADIUS_M / 1e3,
            self.beaufort_sense()
        )
    }
}

/// Median of a list (0 if empty).
fn median(mut v: Vec<f64>) -> f64 {
    crate::base::numeric::median(&mut v).unwrap_or(0.0)
}

/// Circulation ∮ u·dl (m²/s) counterclockwise around a circle of radius `r` centred at (xc, yc)
/// in the plane, by the midpoint rule over 144 arcs.
fn circulation(field: &dyn VectorField, xc: f64, yc: f64, r: f64) -> f64 {
    let n = 144;
    let dth = 2.0 * std::f64::consts::PI / n as f64;
    (0..n)
        .map(|k| {
            let th = (k as f64 + 0.5) * dth;
            let (s, c) = th.sin_cos();
            let [u, v] = field.at(0.0, xc + r * c, yc + r * s);
            (-u * s + v * c) * r * dth
        })
        .sum()
}

/// The prep of the embedded default ocean current: annual-mean geostrophic surface currents
/// relative to 500 dbar from the Levitus (1982) T, S climatology at `path` (NetCDF-3 with
/// `TEMP`, `SALT` on (depth, lat, lon)), on a regular EPSG:3413 grid of spacing `spacing_m`
/// over x, y ∈ [−3500, 3500] km, with the checks of [`CurrentsReport`]. See the module
/// documentation for the method.
pub fn levitus_currents(path: &Path, spacing_m: f64) -> Result<(PlaneGrid, CurrentsReport)> {
    ensure!(
        (1e3..=HALF_WIDTH_M).contains(&spacing_m),
        "grid spacing {spacing_m} m: expected 1 km to 3500 km"
    );
    if !path.exists() {
        bail!("Levitus climatology {} does not exist", path.display());
    }
    let clim = read_climatology(path)
        .with_context(|| format!("Levitus climatology {}", path.display()))?;
    let g = &clim.grid;
    let ncol = g.nlat * g.nlon;

    // Dynamic height of each column.
    let mut dd = vec![None; ncol];
    let mut s = vec![None; clim.depth_m.len()];
    let mut t = vec![None; clim.depth_m.len()];
    for j in 0..g.nlat {
        for i in 0..g.nlon {
            let c = j * g.nlon + i;
            for k in 0..clim.depth_m.len() {
                s[k] = clim.salt[k][c];
                t[k] = clim.temp[k][c];
            }
            dd[c] = dynamic_height(&clim.depth_m, &s, &t, g.lat(j), REFERENCE_PRESSURE_DBAR);
        }
    }
    let columns = dd.iter().filter(|d| d.is_some()).count();
    ensure!(
        columns > 0,
        "{}: no column north of {MIN_LAT_DEG}° N has valid T and S down to {REFERENCE_PRESSURE_DBAR} dbar",
        path.display()
    );

    // Geostrophic current on the 1° grid, rotated to the plane axes at each column.
    let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
    let en = geostrophic(g, &dd);
    let uv: Vec<Option<[f64; 2]>> = en
        .iter()
        .enumerate()
        .map(|(c, e)| {
            e.map(|[ue, vn]| {
                let (u, v) = proj.en_to_xy(g.lon(c % g.nlon), ue, vn);
                [u, v]
            })
        })
        .collect();
    let median_speed_n70_columns = median(
        (0..ncol)
            .filter(|&c| g.lat(c / g.nlon) >= 70.0)
            .filter_map(|c| en[c])
            .filter(|[u, v]| *u != 0.0 || *v != 0.0)
            .map(|[u, v]| u.hypot(v))
            .collect(),
    );

    // The plane grid.
    let n = (2.0 * HALF_WIDTH_M / spacing_m).ceil() as usize + 1;
    let mut grid = PlaneGrid::new(-HALF_WIDTH_M, -HALF_WIDTH_M, spacing_m, n, n, &["u", "v"]);
    let uv_at = |j: usize, i: usize| uv[j * g.nlon + i];
    let mut speeds_n70 = vec![];
    let mut nodes_with_current = 0;
    for jj in 0..n {
        for ii in 0..n {
            let (x, y) = grid.node(ii, jj);
            let (lat, lon) = proj.to_latlon(x, y);
            if let Some([u, v]) = g.sample(lat, lon, &uv_at) {
                grid.values[0][jj * n + ii] = Some(u);
                grid.values[1][jj * n + ii] = Some(v);
                nodes_with_current += 1;
                if lat >= 70.0 {
                    speeds_n70.push(u.hypot(v));
                }
            }
        }
    }
    let file = path.file_name().map_or_else(
        || path.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    );
    grid.meta.extend([
        (
            "source".to_string(),
            format!("Levitus (1982) annual-mean temperature and salinity climatology ({file})"),
        ),
        (
            "units".to_string(),
            "m/s (u, v along the plane x, y axes)".to_string(),
        ),
        (
            "method".to_string(),
            "geostrophic surface current from the dynamic height anomaly 0/500 dbar; UNESCO \
             EOS-80 specific volume anomaly (Fofonoff & Millard 1983); pressure from depth after \
             Saunders (1981); trapezoid in p; centred differences on the 1-degree grid (north of \
             87N along local polar-stereographic axes over +-1 degree of latitude); rotated \
             to plane axes and bilinear in lon/lat; zero where a neighbour column is missing"
                .to_string(),
        ),
        (
            "reference_level".to_string(),
            format!("{REFERENCE_PRESSURE_DBAR} dbar"),
        ),
        (
            "projection".to_string(),
            "EPSG:3413 (WGS84 north polar stereographic, true scale 70N, -45E down y)".to_string(),
        ),
    ]);

    // Checks.
    let dd_at = |j: usize, i: usize| dd[j * g.nlon + i].map(|d| [d]);
    let steric_height_m =
        STERIC_SITES.map(|(_, lat, lon)| g.sample(lat, lon, &dd_at).map(|[d]| d / GRAVITY));
    let field = GridCurrents::from_grid(grid.clone())?;
    let (xc, yc) = proj.to_xy(STERIC_SITES[0].1, STERIC_SITES[0].2);
    let report = CurrentsReport {
        nx: n,
        ny: n,
        spacing_m,
        columns,
        nodes_with_current,
        nodes_n70: speeds_n70.len(),
        max_speed_n70: speeds_n70.iter().copied().fold(0.0, f64::max),
        median_speed_n70: median(speeds_n70),
        median_speed_n70_columns,
        steric_height_m,
        beaufort_circulation_m2s: circulation(&field, xc, yc, GYRE_CIRCLE_RADIUS_M),
    };
    Ok((grid, report))
}

// ---------------------------------------------------------------------------------------------
// The forcing field
// ---------------------------------------------------------------------------------------------

/// An ocean current read from a plane grid with fields `u`, `v` (m/s, plane axes): bilinear in
/// the plane, zero where a corner is missing or outside the grid.
#[derive(Debug, Clone)]
pub struct GridCurrents {
    grid: PlaneGrid,
    iu: usize,
    iv: usize,
}

impl GridCurrents {
    /// Wrap a grid; it must have fields `u` and `v`.
    pub fn from_grid(grid: PlaneGrid) -> Result<Self> {
        let (Some(iu), Some(iv)) = (grid.field("u"), grid.field("v")) else {
            bail!(
                "a current grid needs fields `u` and `v`, found {:?}",
                grid.names
            );
        };
        Ok(GridCurrents { grid, iu, iv })
    }

    /// The grid.
    pub fn grid(&self) -> &PlaneGrid {
        &self.grid
    }
}

impl VectorField for GridCurrents {
    fn at(&self, _t: f64, x: f64, y: f64) -> [f64; 2] {
        match (
            self.grid.bilinear(self.iu, x, y),
            self.grid.bilinear(self.iv, x, y),
        ) {
            (Some(u), Some(v)) => [u, v],
            _ => [0.0, 0.0],
        }
    }
    fn is_steady(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use netcdf3::{DataSet, FileWriter, Version};

    /// A fresh scratch directory.
    fn scratch(tag: &str) -> std::path::PathBuf {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "sphice-currents-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    const DEPTHS: [f64; 8] = [0.0, 10.0, 30.0, 50.0, 100.0, 200.0, 300.0, 500.0];
    const FILL: f32 = -1e10;

    /// A Levitus-like NetCDF-3 file, 1° in lon, 1° in lat from 55.5° N to 89.5° N, levels
    /// [`DEPTHS`], T = 0 °C, S = `salt(lat, lon, depth)` (None → fill); `vars` the variables to
    /// write (of "TEMP", "SALT").
    fn write_nc(path: &Path, vars: &[&str], salt: &dyn Fn(f64, f64, f64) -> Option<f64>) {
        let lats: Vec<f64> = (0..35).map(|j| 55.5 + f64::from(j)).collect();
        let lons: Vec<f64> = (0..360).map(|i| 20.5 + f64::from(i)).collect();
        let mut ds = DataSet::new();
        ds.add_fixed_dim("X", lons.len()).unwrap();
        ds.add_fixed_dim("Y", lats.len()).unwrap();
        ds.add_fixed_dim("Z", DEPTHS.len()).unwrap();
        ds.add_var_f64("X", &["X"]).unwrap();
        ds.add_var_f64("Y", &["Y"]).unwrap();
        ds.add_var_f64("Z", &["Z"]).unwrap();
        for v in vars {
            ds.add_var_f32(v, &["Z", "Y", "X"]).unwrap();
            ds.add_var_attr_f32(v, "_FillValue", vec![FILL]).unwrap();
        }
        let mut s = vec![];
        let mut t = vec![];
        for &z in &DEPTHS {
            for &la in &lats {
                for &lo in &lons {
                    let v = salt(la, lo, z);
                    s.push(v.map_or(FILL, |v| v as f32));
                    t.push(if v.is_some() { 0.0 } else { FILL });
                }
            }
        }
        let mut w = FileWriter::open(path).unwrap();
        w.set_def(&ds, Version::Classic, 0).unwrap();
        w.write_var_f64("X", &lons).unwrap();
        w.write_var_f64("Y", &lats).unwrap();
        w.write_var_f64("Z", &DEPTHS).unwrap();
        for v in vars {
            w.write_var_f32(v, if *v == "SALT" { &s } else { &t })
                .unwrap();
        }
        w.close().unwrap();
    }

    #[test]
    fn eos80_matches_the_unesco_check_values() {
        // Fofonoff & Millard (1983), p. 19 and SVAN.
        assert!((density_eos80(0.0, 5.0, 0.0) - 999.96675).abs() < 1e-4);
        assert!((density_eos80(35.0, 5.0, 0.0) - 1027.67547).abs() < 1e-4);
        assert!((density_eos80(35.0, 25.0, 10000.0) - 1062.53817).abs() < 1e-4);
        assert!((density_eos80(35.0, 25.0, 0.0) - 1023.34306).abs() < 1e-4);
        assert!((secant_bulk_modulus(0.0, 5.0, 0.0) - 20337.80375).abs() < 1e-4);
        assert!((secant_bulk_modulus(35.0, 5.0, 0.0) - 22185.93358).abs() < 1e-4);
        assert!((secant_bulk_modulus(35.0, 25.0, 10000.0) - 27108.94504).abs() < 1e-4);
        // SVAN's check value is quoted to 7 figures from a single-precision code: 3e-12 m³/kg.
        assert!((specific_volume_anomaly(40.0, 40.0, 10000.0) - 981.3021e-8).abs() < 3e-12);
        assert!((density_eos80(40.0, 40.0, 10000.0) - 1000.0 - 59.82037).abs() < 1e-4);
        // The standard ocean has no anomaly.
        assert!(specific_volume_anomaly(35.0, 0.0, 500.0).abs() < 1e-18);
    }

    #[test]
    fn saunders_pressure_is_close_to_the_depth() {
        // Saunders (1981): 10000 dbar at 30° N is about 9713 m deep (Fofonoff & Millard 1983).
        let p = pressure_from_depth(9712.653, 30.0);
        assert!((p - 10000.0).abs() < 10.0, "{p}");
        assert_eq!(pressure_from_depth(0.0, 75.0), 0.0);
        let p = pressure_from_depth(500.0, 75.0);
        // about z/(1 − c₁) near the surface: 1.1 % more than the depth at 75° N
        assert!(p > 505.5 && p < 506.5, "{p}");
    }

    #[test]
    fn dynamic_height_of_a_uniform_column_is_delta_times_pressure() {
        // Constant S, T: ΔD ≈ δ(500 dbar-mean) · 5e6 Pa; the standard ocean gives zero.
        let s = vec![Some(35.0); DEPTHS.len()];
        let t = vec![Some(0.0); DEPTHS.len()];
        let d = dynamic_height(&DEPTHS, &s, &t, 75.0, 500.0).unwrap();
        assert!(d.abs() < 1e-12);
        let s = vec![Some(30.0); DEPTHS.len()];
        let d = dynamic_height(&DEPTHS, &s, &t, 75.0, 500.0).unwrap();
        let d0 = specific_volume_anomaly(30.0, 0.0, 0.0) * 5e6;
        assert!(d > 0.0 && (d - d0).abs() < 0.01 * d0, "{d} {d0}");
        // A gap above 500 dbar leaves it undefined; so does a column that stops short.
        let mut s2 = s.clone();
        s2[4] = None;
        assert_eq!(dynamic_height(&DEPTHS, &s2, &t, 75.0, 500.0), None);
        assert_eq!(
            dynamic_height(&DEPTHS[..7], &s[..7], &t[..7], 75.0, 500.0),
            None
        );
    }

    #[test]
    fn linear_in_latitude_gives_the_textbook_zonal_current() {
        let g = LatLonGrid {
            lat0: 60.5,
            dlat: 1.0,
            nlat: 20,
            lon0: 0.5,
            dlon: 1.0,
            nlon: 360,
        };
        // ΔD = a + b φ (φ in degrees): u_e = −b (180/π) / (f R), v_n = 0.
        let b = 0.05;
        let dd: Vec<Option<f64>> = (0..g.nlat * g.nlon)
            .map(|c| Some(3.0 + b * g.lat(c / g.nlon)))
            .collect();
        let uv = geostrophic(&g, &dd);
        for j in [1, 5, 14] {
            let lat = g.lat(j);
            let f = 2.0 * OMEGA * lat.to_radians().sin();
            let want = -b * 180.0 / std::f64::consts::PI / (f * EARTH_RADIUS_M);
            for i in [0, 17, 359] {
                let [u, v] = uv[j * g.nlon + i].unwrap();
                assert!((u - want).abs() < 1e-12 * want.abs().max(1.0), "{u} {want}");
                assert!(v.abs() < 1e-12);
            }
        }
        // The southern row has no southern neighbour: zero, not missing.
        assert_eq!(uv[5], Some([0.0, 0.0]));
        // A westward (u < 0) current for ΔD rising northwards in the northern hemisphere.
        assert!(uv[g.nlon * 3].unwrap()[0] < 0.0);
    }

    #[test]
    fn the_polar_cap_differences_in_the_plane() {
        // ΔD = c·y on the polar-stereographic plane: u = −c k/f, v = 0 along the plane axes.
        let g = LatLonGrid {
            lat0: 80.5,
            dlat: 1.0,
            nlat: 10,
            lon0: 0.5,
            dlon: 1.0,
            nlon: 360,
        };
        let cap = Projection::polar_stereographic(Ellipsoid::sphere(EARTH_RADIUS_M));
        let c = 1e-5;
        let dd: Vec<Option<f64>> = (0..g.nlat * g.nlon)
            .map(|k| Some(c * cap.to_xy(g.lat(k / g.nlon), g.lon(k % g.nlon)).1))
            .collect();
        let uv = geostrophic(&g, &dd);
        for j in [7, 8, 9] {
            let lat = g.lat(j);
            assert!(lat >= POLAR_CAP_LAT_DEG);
            let want = -c * cap.scale_factor_at_lat(lat) / (2.0 * OMEGA * lat.to_radians().sin());
            for i in [0, 90, 200] {
                let [ue, vn] = uv[j * g.nlon + i].unwrap();
                let (u, v) = cap.en_to_xy(g.lon(i), ue, vn);
                assert!((u - want).abs() < 0.05 * want.abs(), "{lat} {u} {want}");
                assert!(v.abs() < 0.05 * want.abs(), "{lat} {v}");
            }
        }
    }

    #[test]
    fn a_dynamic_height_high_turns_clockwise() {
        // A fresh lens (high dynamic height) centred at 75° N 150° W, over 0-200 m.
        let dir = scratch("bowl");
        let path = dir.join("bowl.cdf");
        let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
        let (xc, yc) = proj.to_xy(75.0, -150.0);
        write_nc(&path, &["TEMP", "SALT"], &|lat, lon, z| {
            let (x, y) = proj.to_xy(lat, lon);
            let r2 = ((x - xc).powi(2) + (y - yc).powi(2)) / (500e3f64).powi(2);
            let fresh = if z <= 200.0 { 3.0 * (-r2).exp() } else { 0.0 };
            Some(34.8 - fresh)
        });
        let (grid, rep) = levitus_currents(&path, 100e3).unwrap();
        println!("{rep}");
        assert!(rep.beaufort_circulation_m2s < 0.0);
        assert_eq!(rep.beaufort_sense(), "anticyclonic (clockwise)");
        let h = rep.steric_height_m[0].unwrap();
        assert!(h > 0.1 && h < 1.0, "{h}");
        // East of the centre the flow is southward along the plane's local north…
        let f = GridCurrents::from_grid(grid).unwrap();
        let (xe, ye) = proj.to_xy(75.0, -140.0);
        let (ue, vn) = proj.xy_to_en(-140.0, f.at(0.0, xe, ye)[0], f.at(0.0, xe, ye)[1]);
        assert!(vn < 0.0 && vn.abs() > ue.abs(), "{ue} {vn}");
        // …and the pole (across the top row) has a finite value.
        assert!(f.grid().bilinear(0, 0.0, 0.0).is_some());
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn errors_name_the_file_and_variable() {
        let dir = scratch("err");
        let path = dir.join("nosalt.cdf");
        write_nc(&path, &["TEMP"], &|_, _, _| Some(35.0));
        let e = format!("{:#}", levitus_currents(&path, 100e3).unwrap_err());
        assert!(e.contains("SALT") && e.contains("nosalt.cdf"), "{e}");
        let e = format!(
            "{:#}",
            levitus_currents(&dir.join("absent.cdf"), 100e3).unwrap_err()
        );
        assert!(e.contains("absent.cdf"), "{e}");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn grid_currents_are_bilinear_and_zero_where_missing() {
        let mut g = PlaneGrid::new(0.0, 0.0, 10.0, 2, 2, &["v", "u"]);
        g.values[1] = vec![Some(1.0), Some(3.0), Some(1.0), Some(3.0)];
        g.values[0] = vec![Some(0.0), Some(0.0), Some(2.0), Some(2.0)];
        let f = GridCurrents::from_grid(g.clone()).unwrap();
        assert_eq!(f.at(0.0, 5.0, 5.0), [2.0, 1.0]);
        g.values[0][3] = None;
        let f = GridCurrents::from_grid(g).unwrap();
        assert_eq!(f.at(0.0, 5.0, 5.0), [0.0, 0.0], "a missing corner");
        assert_eq!(f.at(0.0, -5.0, 0.0), [0.0, 0.0], "outside");
        let e = GridCurrents::from_grid(PlaneGrid::new(0.0, 0.0, 1.0, 2, 2, &["h"])).unwrap_err();
        assert!(e.to_string().contains("`u`"));
    }

    #[test]
    fn real_levitus_currents() {
        let path = Path::new("/work/shared/data/levitus/levitus_climatology.cdf");
        if !path.exists() {
            println!("skipped: {} is absent", path.display());
            return;
        }
        let (grid, rep) = levitus_currents(path, 50e3).unwrap();
        println!("{rep}");
        assert_eq!(rep.beaufort_sense(), "anticyclonic (clockwise)");
        let h = rep.steric_height_m[0].unwrap();
        assert!((0.4..=0.8).contains(&h), "Beaufort steric height {h}");
        assert!(
            (0.005..=0.05).contains(&rep.median_speed_n70),
            "median speed {}",
            rep.median_speed_n70
        );
        assert!(rep.max_speed_n70 < 0.15, "max speed {}", rep.max_speed_n70);
        let back = PlaneGrid::parse(&grid.to_csv(), "t").unwrap();
        assert_eq!(back.nx, grid.nx);
    }
}
