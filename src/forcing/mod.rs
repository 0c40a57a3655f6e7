//! External forcing: geostrophic wind and ocean current as [`VectorField`]s of plane position and
//! time since the run start. This module holds the analytic fields of the idealised scenarios
//! (uniform, Hunke 2001 box, Mehlmann et al. 2021); gridded and buoy-derived forcing plug in
//! behind the same trait.

use std::f64::consts::PI;

use anyhow::{Context, Result};

use chrono::NaiveDateTime;

use crate::base::time::DAY_S;
use crate::geo::{DomainConfig, Projection};

pub mod currents;
pub mod latlon;
mod options;
pub mod slp;

pub use options::{
    AirTemperatureSource, DEFAULT_SLP_MIN_BUOYS, DEFAULT_SLP_SMOOTHING, DragArea, ForcingConfig,
    NETCDF_WIND_DRAG, NETCDF_WIND_TURNING_DEG, VectorFieldConfig, WaterDragLaw,
};

/// Where and when a run is, as the forcing fields need it beyond their own section.
#[derive(Debug, Clone)]
pub struct Setting<'a> {
    /// Map projection of the model plane.
    pub projection: Projection,
    /// The basin: the box of the analytic fields, the region a gridded field covers.
    pub domain: &'a DomainConfig,
    /// Corners [x0, y0, x1, y1] of the initial lattice, m: what a gridded field covers where no
    /// basin bounds the cells.
    pub lattice: [f64; 4],
    /// The buoy records of the real forcing (`forcing.buoys`).
    pub buoys: &'a str,
    /// Air density, kg/m³ (the geostrophic wind of a pressure field).
    pub rho_air: f64,
    /// Start of the run.
    pub start: NaiveDateTime,
    /// Run length, s.
    pub duration_s: f64,
}

/// A vector field (m/s, plane axes) of time `t` (s since start) and position (m).
pub trait VectorField: Sync + Send {
    /// Value at (t, x, y).
    fn at(&self, t: f64, x: f64, y: f64) -> [f64; 2];
    /// Whether the field does not depend on `t` (its time derivative is then skipped).
    fn is_steady(&self) -> bool {
        false
    }
}

/// A uniform, steady field.
#[derive(Debug, Clone, Copy)]
pub struct Uniform(pub [f64; 2]);

impl VectorField for Uniform {
    fn at(&self, _t: f64, _x: f64, _y: f64) -> [f64; 2] {
        self.0
    }
    fn is_steady(&self) -> bool {
        true
    }
}

/// The rectangle an analytic field is defined over.
#[derive(Debug, Clone, Copy)]
pub struct BoxExtent {
    /// West edge, m.
    pub xmin: f64,
    /// South edge, m.
    pub ymin: f64,
    /// Width, m.
    pub lx: f64,
    /// Height, m.
    pub ly: f64,
}

impl BoxExtent {
    fn frac(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.xmin) / self.lx, (y - self.ymin) / self.ly)
    }
}

/// Hunke (2001) / CICE `box2001` wind: with i, j the fractional position across the box,
/// u = 5 + (sin(2πt/T) − 3) sin(2πi) sin(πj), v = 5 + (sin(2πt/T) − 3) sin(πi) sin(2πj).
#[derive(Debug, Clone, Copy)]
pub struct Box2001Wind {
    /// The box.
    pub extent: BoxExtent,
    /// Period T, s.
    pub period_s: f64,
}

impl VectorField for Box2001Wind {
    fn at(&self, t: f64, x: f64, y: f64) -> [f64; 2] {
        let (i, j) = self.extent.frac(x, y);
        let m = (2.0 * PI * t / self.period_s).sin() - 3.0;
        [
            5.0 + m * (2.0 * PI * i).sin() * (PI * j).sin(),
            5.0 + m * (PI * i).sin() * (2.0 * PI * j).sin(),
        ]
    }
}

/// Hunke (2001) box ocean: u = 0.2j − 0.1, v = −0.2i + 0.1.
#[derive(Debug, Clone, Copy)]
pub struct Box2001Ocean {
    /// The box.
    pub extent: BoxExtent,
}

impl VectorField for Box2001Ocean {
    fn at(&self, _t: f64, x: f64, y: f64) -> [f64; 2] {
        let (i, j) = self.extent.frac(x, y);
        [0.2 * j - 0.1, -0.2 * i + 0.1]
    }
    fn is_steady(&self) -> bool {
        true
    }
}

/// Mehlmann et al. (2021) moving anticyclone: centre m = 256 km + 51.2 km·t/day on the diagonal
/// (scaled to the box), s = exp(−r/100 km)/100, u = −30 s [cos72°(x−m) + sin72°(y−m)]/1000,
/// v = −30 s [−sin72°(x−m) + cos72°(y−m)]/1000 (x in m, relative to the box origin).
#[derive(Debug, Clone, Copy)]
pub struct Mehlmann2021Wind {
    /// The box.
    pub extent: BoxExtent,
}

impl VectorField for Mehlmann2021Wind {
    fn at(&self, t: f64, x: f64, y: f64) -> [f64; 2] {
        let (x, y) = (x - self.extent.xmin, y - self.extent.ymin);
        let m = 256e3 + 51.2e3 * t / DAY_S;
        let (dx, dy) = (x - m, y - m);
        let r = dx.hypot(dy);
        let s = (-r / 100e3).exp() / 100.0;
        let (sa, ca) = 72f64.to_radians().sin_cos();
        [
            -30.0 * s * (ca * dx + sa * dy) / 1000.0,
            -30.0 * s * (-sa * dx + ca * dy) / 1000.0,
        ]
    }
}

/// Mehlmann et al. (2021) ocean gyre: u = 0.01(2y − L)/L, v = 0.01(L − 2x)/L.
#[derive(Debug, Clone, Copy)]
pub struct Mehlmann2021Ocean {
    /// The box.
    pub extent: BoxExtent,
}

impl VectorField for Mehlmann2021Ocean {
    fn at(&self, _t: f64, x: f64, y: f64) -> [f64; 2] {
        let (x, y) = (x - self.extent.xmin, y - self.extent.ymin);
        let l = self.extent.lx;
        [0.01 * (2.0 * y - l) / l, 0.01 * (l - 2.0 * x) / l]
    }
    fn is_steady(&self) -> bool {
        true
    }
}

/// Which forcing a field configuration drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Geostrophic wind.
    Wind,
    /// Ocean current.
    Ocean,
}

/// The committed Levitus geostrophic surface currents on a 50-km plane grid
/// (`sphice prep currents`).
pub const BUILTIN_LEVITUS_CURRENTS: &str = include_str!("../../assets/levitus_currents_50km.csv");

/// The SLP-analysis grid: the domain polygon's bounding box plus 300 km, or ±3500 km.
pub fn slp_grid(run: &Setting, spacing: f64) -> slp::GridSpec {
    let (mut x0, mut x1, mut y0, mut y1) = (-3500e3, 3500e3, -3500e3, 3500e3);
    if !run.domain.region_lonlat.is_empty() {
        (x0, x1, y0, y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for [x, y] in run.projection.lonlat_to_xy(&run.domain.region_lonlat) {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        (x0, x1, y0, y1) = (x0 - 300e3, x1 + 300e3, y0 - 300e3, y1 + 300e3);
    }
    slp::GridSpec {
        x0,
        y0,
        dx: spacing,
        nx: ((x1 - x0) / spacing).ceil() as usize + 1,
        ny: ((y1 - y0) / spacing).ceil() as usize + 1,
    }
}

/// Settings of a thin-plate analysis of buoy values, 12-hourly, gaps of at most 36 h.
fn buoy_analysis(
    run: &Setting,
    source: slp::PressureSource,
    smoothing: f64,
    min_buoys: usize,
) -> slp::SlpAnalysis {
    slp::SlpAnalysis {
        source,
        smoothing,
        min_buoys,
        max_gap_s: 1.5 * DAY_S,
        rho_air: run.rho_air,
    }
}

/// The 2-m air temperature (°C, first component) for the air-temperature thermodynamics: the
/// buoys' `iTa_2m` in `forcing.buoys`, analysed every 12 h on a 100-km grid, or a NetCDF field.
pub fn air_temperature(
    run: &Setting,
    source: &AirTemperatureSource,
) -> Result<Box<dyn VectorField>> {
    if let AirTemperatureSource::Netcdf {
        file,
        var,
        time_var,
        lat_var,
        lon_var,
        grid_spacing_m,
    } = source
    {
        let names = crate::io::netcdf::CoordNames {
            time: time_var.clone(),
            lat: lat_var.clone(),
            lon: lon_var.clone(),
        };
        let q = latlon::LatLonQuantity::Temperature { var: var.clone() };
        let f = latlon::from_netcdf(run, file, &q, &names, *grid_spacing_m)
            .with_context(|| format!("air temperature from {file}"))?;
        return Ok(Box::new(f));
    }
    let records = crate::io::iabp::read_records_of_key(run.buoys, "forcing.buoys")?;
    // the pressure analysis's default smoothing and buoy count
    let analysis = buoy_analysis(
        run,
        slp::PressureSource::Reanalysis,
        DEFAULT_SLP_SMOOTHING,
        DEFAULT_SLP_MIN_BUOYS,
    );
    let f = slp::air_temperature_from_buoys(
        &records,
        &run.projection,
        run.start,
        run.duration_s,
        slp_grid(run, 100e3),
        &analysis,
    )
    .with_context(|| format!("air temperature from the buoys in {}", run.buoys))?;
    Ok(Box::new(f))
}

/// Build the field a configuration section asks for.
pub fn from_section(
    run: &Setting,
    f: &VectorFieldConfig,
    role: Role,
) -> Result<Box<dyn VectorField>> {
    let d = run.domain;
    let extent = BoxExtent {
        xmin: d.xmin_m,
        ymin: d.ymin_m,
        lx: d.xmax_m - d.xmin_m,
        ly: d.ymax_m - d.ymin_m,
    };
    Ok(match (f, role) {
        (
            VectorFieldConfig::IabpSlp {
                source,
                grid_spacing_m,
                smoothing,
                min_buoys,
            },
            _,
        ) => {
            let records = crate::io::iabp::read_records_of_key(run.buoys, "forcing.buoys")?;
            let source = if source == "bp" {
                slp::PressureSource::Barometer
            } else {
                slp::PressureSource::Reanalysis
            };
            let analysis = buoy_analysis(run, source, *smoothing, *min_buoys);
            let field = slp::geostrophic_from_buoys(
                &records,
                &run.projection,
                run.start,
                run.duration_s,
                slp_grid(run, *grid_spacing_m),
                &analysis,
            )
            .with_context(|| format!("geostrophic wind from the buoys in {}", run.buoys))?;
            Box::new(field)
        }
        (VectorFieldConfig::Gridded { file }, _) => {
            let grid = if file == "builtin:levitus" {
                crate::io::planegrid::PlaneGrid::parse(BUILTIN_LEVITUS_CURRENTS, "builtin:levitus")?
            } else {
                crate::io::planegrid::PlaneGrid::read(std::path::Path::new(file))?
            };
            Box::new(
                currents::GridCurrents::from_grid(grid)
                    .with_context(|| format!("vector field {file}"))?,
            )
        }
        (
            VectorFieldConfig::Netcdf {
                file,
                u_var,
                v_var,
                slp_var,
                time_var,
                lat_var,
                lon_var,
                grid_spacing_m,
                ..
            },
            _,
        ) => {
            let q = match (slp_var, u_var, v_var) {
                (Some(var), _, _) => latlon::LatLonQuantity::Slp { var: var.clone() },
                (None, Some(u), Some(v)) => latlon::LatLonQuantity::Vector {
                    u_var: u.clone(),
                    v_var: v.clone(),
                },
                _ => {
                    anyhow::bail!("config section {role:?}: set `u_var` and `v_var`, or `slp_var`")
                }
            };
            let names = crate::io::netcdf::CoordNames {
                time: time_var.clone(),
                lat: lat_var.clone(),
                lon: lon_var.clone(),
            };
            Box::new(
                latlon::from_netcdf(run, file, &q, &names, *grid_spacing_m).with_context(|| {
                    format!(
                        "{} forcing from {file}",
                        if role == Role::Wind { "wind" } else { "ocean" }
                    )
                })?,
            )
        }
        (VectorFieldConfig::Zero, _) => Box::new(Uniform([0.0, 0.0])),
        (VectorFieldConfig::Uniform { u_ms, v_ms }, _) => Box::new(Uniform([*u_ms, *v_ms])),
        (VectorFieldConfig::Box2001 { period_days }, Role::Wind) => Box::new(Box2001Wind {
            extent,
            period_s: period_days * DAY_S,
        }),
        (VectorFieldConfig::Box2001 { .. }, Role::Ocean) => Box::new(Box2001Ocean { extent }),
        (VectorFieldConfig::Mehlmann2021, Role::Wind) => Box::new(Mehlmann2021Wind { extent }),
        (VectorFieldConfig::Mehlmann2021, Role::Ocean) => Box::new(Mehlmann2021Ocean { extent }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXT: BoxExtent = BoxExtent {
        xmin: 0.0,
        ymin: 0.0,
        lx: 512e3,
        ly: 512e3,
    };

    /// A field that says it is steady is skipped in ROS2's ∂F/∂t: it must not change in time,
    /// and the time-dependent fields must not say so.
    #[test]
    fn fields_that_claim_to_be_steady_do_not_change_in_time() {
        let period_s = 4.0 * DAY_S;
        let fields: [(&dyn VectorField, bool); 5] = [
            (&Uniform([0.1, -0.2]), true),
            (&Box2001Ocean { extent: EXT }, true),
            (&Mehlmann2021Ocean { extent: EXT }, true),
            (
                &Box2001Wind {
                    extent: EXT,
                    period_s,
                },
                false,
            ),
            (&Mehlmann2021Wind { extent: EXT }, false),
        ];
        for (k, (f, steady)) in fields.iter().enumerate() {
            assert_eq!(f.is_steady(), *steady, "field {k}");
            let changes = [(100e3, 200e3), (300e3, 150e3), (256e3 + 60e3, 256e3)]
                .iter()
                .any(|&(x, y)| f.at(0.0, x, y) != f.at(0.7 * DAY_S, x, y));
            assert_eq!(changes, !steady, "field {k}");
        }
    }

    #[test]
    fn mehlmann_wind_is_an_anticyclone_of_the_published_strength() {
        let w = Mehlmann2021Wind { extent: EXT };
        // zero at the centre
        assert_eq!(w.at(0.0, 256e3, 256e3), [0.0, 0.0]);
        // speed 30 r/1000 exp(−r/100 km)/100: at r = 100 km, 30·e⁻¹ ≈ 11.04 m/s
        let [u, v] = w.at(0.0, 356e3, 256e3);
        assert!((u.hypot(v) - 30.0 * (-1f64).exp()).abs() < 1e-9);
        // the centre has moved 51.2 km along the diagonal after one day
        assert_eq!(w.at(DAY_S, 307.2e3, 307.2e3), [0.0, 0.0]);
    }

    #[test]
    fn box_fields_match_hunke_2001() {
        let w = Box2001Wind {
            extent: EXT,
            period_s: 4.0 * DAY_S,
        };
        // at the box centre sin(2πi) = 0: the wind is (5, 5)
        let [u, v] = w.at(0.3 * DAY_S, 256e3, 256e3);
        assert!((u - 5.0).abs() < 1e-12 && (v - 5.0).abs() < 1e-12);
        let o = Box2001Ocean { extent: EXT };
        assert_eq!(o.at(0.0, 0.0, 0.0), [-0.1, 0.1]);
        let [u, v] = o.at(0.0, 512e3, 512e3);
        assert!((u - 0.1).abs() < 1e-12 && (v + 0.1).abs() < 1e-12);
    }
}
