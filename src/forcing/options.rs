//! The `[wind]`, `[ocean]` and `[forcing]` sections: the kind of each prescribed vector field
//! with its parameters and defaults, and the buoy records of the real forcing.

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

use crate::base::check::{nonneg, positive};
use crate::geo::{DomainKind, ProjectionKind};

/// A prescribed vector field (wind or current), m/s in plane axes.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum VectorFieldConfig {
    /// Zero everywhere.
    #[default]
    Zero,
    /// Uniform and steady.
    Uniform {
        /// x component, m/s.
        u_ms: f64,
        /// y component, m/s.
        v_ms: f64,
    },
    /// The Hunke (2001) box wind or ocean (depending on the section), over the domain box.
    Box2001 {
        /// Period T of the wind's time modulation, days (wind only; default 4 days).
        #[serde(default = "box2001_period_days")]
        period_days: f64,
    },
    /// Mehlmann et al. (2021) moving-cyclone wind or the gyre ocean, over the domain box.
    Mehlmann2021,
    /// A steady field from a plane-grid CSV with fields `u`, `v` (m/s, plane axes):
    /// `builtin:levitus` (annual-mean geostrophic surface currents relative to 500 dbar from the
    /// Levitus climatology, `sphice prep currents`) or a file. Zero where the grid has no value.
    Gridded {
        /// The grid file.
        file: String,
    },
    /// Geostrophic wind from a thin-plate-spline SLP analysis of the buoy pressures in
    /// `forcing.buoys`, every 12 h, on a polar-stereographic grid (wind only).
    IabpSlp {
        /// `ibp` (reanalysis SLP at the buoys, default) or `bp` (buoy barometers, where valid).
        #[serde(default = "default_slp_source")]
        source: String,
        /// Analysis grid spacing, m.
        #[serde(default = "default_slp_grid")]
        grid_spacing_m: f64,
        /// Spline smoothing λ (0 interpolates).
        #[serde(default = "default_slp_smoothing")]
        smoothing: f64,
        /// Analysis times with fewer buoys are skipped.
        #[serde(default = "default_slp_min_buoys")]
        min_buoys: usize,
    },
    /// A field on a regular latitude–longitude grid from a NetCDF-3 or NetCDF-4 file with CF
    /// time units: ERA5 (`u10`, `v10`, `msl`), the FNOC monthly winds (`UWND`, `VWND`), reanalysis
    /// or model currents. Either a vector (`u_var`, `v_var`: east and north components) or, for
    /// the wind, sea-level pressure (`slp_var`), from which the geostrophic wind is computed
    /// (docs/model.md §7.2). Units come from each variable's `units` attribute. The field is resampled every
    /// record onto a polar-stereographic grid and interpolated linearly in space and time.
    Netcdf {
        /// The NetCDF file.
        file: String,
        /// Eastward component (default `u10` unless `slp_var` is set).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        u_var: Option<String>,
        /// Northward component (default `v10` unless `slp_var` is set).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        v_var: Option<String>,
        /// Sea-level pressure (wind only): the wind is then geostrophic, with `physics.cg` and
        /// `physics.wind_turning_deg`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        slp_var: Option<String>,
        /// Time coordinate, when the CF detection (units `... since ...`) does not find it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        time_var: Option<String>,
        /// Latitude coordinate, when the CF detection (`degrees_north`) does not find it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lat_var: Option<String>,
        /// Longitude coordinate, when the CF detection (`degrees_east`) does not find it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lon_var: Option<String>,
        /// Spacing of the plane grid the field is resampled onto, m.
        #[serde(default = "default_netcdf_grid")]
        grid_spacing_m: f64,
        /// Air drag coefficient of a surface (10-m) wind, replacing `physics.cg` (wind only;
        /// default 1.7e-3, which gives the paper's geostrophic stress, see `NETCDF_WIND_DRAG`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        drag: Option<f64>,
        /// Turning angle of a surface (10-m) wind's stress, degrees counter-clockwise, replacing
        /// `physics.wind_turning_deg` (wind only; default 11°, see `NETCDF_WIND_TURNING_DEG`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        turning_deg: Option<f64>,
    },
}

/// The 2-m air temperature of the air-temperature growth law.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum AirTemperatureSource {
    /// The buoys' `iTa_2m` in `forcing.buoys` (the reanalysis temperature IABP interpolated to
    /// each buoy), analysed every 12 h on a 100-km grid.
    #[default]
    Buoys,
    /// A field on a regular latitude–longitude grid from a NetCDF-3 or NetCDF-4 file, such as
    /// ERA5's `t2m`; units K or °C from the variable's `units`. Resampled every record onto a
    /// polar-stereographic grid and interpolated linearly in space and time, as the NetCDF winds.
    Netcdf {
        /// The NetCDF file.
        file: String,
        /// The temperature variable (default `t2m`, as in ERA5).
        #[serde(default = "default_t2m")]
        var: String,
        /// Time coordinate, when the CF detection (units `... since ...`) does not find it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        time_var: Option<String>,
        /// Latitude coordinate, when the CF detection (`degrees_north`) does not find it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lat_var: Option<String>,
        /// Longitude coordinate, when the CF detection (`degrees_east`) does not find it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lon_var: Option<String>,
        /// Spacing of the plane grid the field is resampled onto, m.
        #[serde(default = "default_t2m_grid")]
        grid_spacing_m: f64,
    },
}

fn default_t2m() -> String {
    "t2m".into()
}

fn default_t2m_grid() -> f64 {
    50e3
}

/// How the ice–ocean drag coefficient depends on the ice (`physics.water_drag_law`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaterDragLaw {
    /// `physics.cw` everywhere (the paper's, Hibler 1979's).
    #[default]
    Constant,
    /// Half skin drag, half the form drag of keels, which grows with the ice's mean thickness:
    /// C_w (1 + h/h_ref)/2, h_ref = `physics.water_drag_h_ref_m`, so C_w at h_ref, C_w/2 for
    /// thin ice and 1.5 C_w at twice h_ref (after the thickness-dependent drift of Brunette et
    /// al. 2022 and the keel drag of Tsamados et al. 2014).
    Thickness,
}

impl WaterDragLaw {
    /// The factor on `physics.cw` for ice of mean thickness `h` (m), `h_ref` the reference.
    pub fn factor(self, h: f64, h_ref: f64) -> f64 {
        match self {
            WaterDragLaw::Constant => 1.0,
            WaterDragLaw::Thickness => 0.5 * (1.0 + h.max(0.0) / h_ref),
        }
    }
}

/// Default drag coefficient of a 10-m wind. Chosen so a 10-m wind gives the paper's stress: the
/// surface wind over the ice is about 0.83 of the geostrophic speed, turned about 19° to its left
/// (the Jan–Jun 2024 buoy `iWind` against our geostrophic analysis, `../shared/data/README.md`),
/// so C₁₀ = C_g/0.83² = 1.7e-3 (within the 1.2–2.0e-3 range of Leppäranta 2011, §4).
pub const NETCDF_WIND_DRAG: f64 = 1.7e-3;

/// Default turning angle of a 10-m wind's stress: the paper's 30° less the 19° the surface wind
/// is already turned from the geostrophic, degrees.
pub const NETCDF_WIND_TURNING_DEG: f64 = 11.0;

fn default_netcdf_grid() -> f64 {
    50e3
}

fn default_slp_source() -> String {
    "ibp".into()
}

fn default_slp_grid() -> f64 {
    100e3
}

/// Default spline smoothing λ of the buoy analyses (`wind.smoothing`).
pub const DEFAULT_SLP_SMOOTHING: f64 = 1e-3;

/// Default fewest buoys per analysis time (`wind.min_buoys`).
pub const DEFAULT_SLP_MIN_BUOYS: usize = 10;

fn default_slp_smoothing() -> f64 {
    DEFAULT_SLP_SMOOTHING
}

fn default_slp_min_buoys() -> usize {
    DEFAULT_SLP_MIN_BUOYS
}

/// Input data of the real forcing.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ForcingConfig {
    /// 12-hourly buoy records: `builtin:iabp-2024h1` (the committed Jan–Jun 2024 file) or a CSV
    /// written by `sphice prep iabp`.
    pub buoys: String,
}

impl Default for ForcingConfig {
    fn default() -> Self {
        Self {
            buoys: "builtin:iabp-2024h1".into(),
        }
    }
}

fn box2001_period_days() -> f64 {
    4.0
}

impl VectorFieldConfig {
    /// Check the field of section `name` (`wind` or `ocean`) against its own ranges and the
    /// basin kind and projection it needs; errors name the key.
    pub fn check(&self, name: &str, domain: DomainKind, projection: ProjectionKind) -> Result<()> {
        let needs_box = matches!(
            self,
            VectorFieldConfig::Box2001 { .. } | VectorFieldConfig::Mehlmann2021
        );
        if needs_box && domain != DomainKind::Box {
            bail!(
                "config section `{name}`: this field is defined over the domain box, so `domain.kind` must be \"box\""
            );
        }
        if let VectorFieldConfig::Box2001 { period_days } = self {
            positive(&format!("{name}.period_days"), *period_days)?;
        }
        if let VectorFieldConfig::Netcdf {
            file,
            u_var,
            v_var,
            slp_var,
            grid_spacing_m,
            drag,
            turning_deg,
            ..
        } = self
        {
            if file.is_empty() {
                bail!("config key `{name}.file` must name a NetCDF file");
            }
            if projection != ProjectionKind::PolarStereographic {
                bail!(
                    "config section `{name}`: kind \"netcdf\" needs `geo.projection = \"polar-stereographic\"`"
                );
            }
            positive(&format!("{name}.grid_spacing_m"), *grid_spacing_m)?;
            if slp_var.is_some() {
                if name != "wind" {
                    bail!("config key `{name}.slp_var`: sea-level pressure is a wind forcing");
                }
                if u_var.is_some() || v_var.is_some() {
                    bail!(
                        "config section `wind`: set either `slp_var` (geostrophic wind) or `u_var` and `v_var` (surface wind), not both"
                    );
                }
                if drag.is_some() || turning_deg.is_some() {
                    bail!(
                        "config section `wind`: `drag` and `turning_deg` belong to a surface (u_var, v_var) wind; a geostrophic wind from `slp_var` uses `physics.cg` and `physics.wind_turning_deg`"
                    );
                }
            } else if u_var.is_none() || v_var.is_none() {
                bail!("config section `{name}`: set both `u_var` and `v_var`");
            }
            if name == "ocean" && (drag.is_some() || turning_deg.is_some()) {
                bail!(
                    "config section `ocean`: `drag` and `turning_deg` are for the wind; the water drag is `physics.cw`, `physics.water_turning_deg`"
                );
            }
            if let Some(c) = drag {
                nonneg("wind.drag", *c)?;
            }
            if let Some(a) = turning_deg
                && !(a.is_finite() && a.abs() <= 90.0)
            {
                bail!("config key `wind.turning_deg` must be within ±90°, got {a}");
            }
        }
        if let VectorFieldConfig::IabpSlp {
            source,
            grid_spacing_m,
            smoothing,
            min_buoys,
        } = self
        {
            if name != "wind" {
                bail!("config section `{name}`: kind \"iabp-slp\" is a wind forcing");
            }
            if projection != ProjectionKind::PolarStereographic {
                bail!(
                    "config section `wind`: kind \"iabp-slp\" needs `geo.projection = \"polar-stereographic\"`"
                );
            }
            if source != "ibp" && source != "bp" {
                bail!("config key `wind.source` must be \"ibp\" or \"bp\", got \"{source}\"");
            }
            positive("wind.grid_spacing_m", *grid_spacing_m)?;
            nonneg("wind.smoothing", *smoothing)?;
            if *min_buoys < 3 {
                bail!("config key `wind.min_buoys` must be at least 3, got {min_buoys}");
            }
        }
        Ok(())
    }
}

/// The area the air and water stresses act on (`physics.drag_area`, docs/model.md §4.3).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum DragArea {
    /// The whole cell, open water included (the paper's eq 8–9 and Hibler 1979): the default
    /// of `sph.scheme = "lindsay-stern"`.
    Cell,
    /// The ice-covered fraction A of the cell (CICE's a_i factor): the default of
    /// `sph.scheme = "consistent"`. Free drift is unchanged, since both stresses scale alike.
    Ice,
}

impl DragArea {
    /// The factor on τ_a and τ_w of a cell of compactness `a`.
    pub fn weight(self, a: f64) -> f64 {
        match self {
            DragArea::Cell => 1.0,
            DragArea::Ice => a,
        }
    }
}
