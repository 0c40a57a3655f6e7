//! Run configuration: the [`Config`] of a run, read from a TOML file ([`Config::read`]), text
//! ([`Config::from_toml_str`]) or table ([`Config::from_table`]). Each section's schema and
//! defaults (Table 1 of Lindsay & Stern 2004 and the **[choice]** choices of docs/model.md) live with
//! the module that owns it (`[sph]` in [`crate::sph`], `[cells]` in [`crate::cells`], …) and are
//! re-exported here; the sections read by several modules are files of this module. `--set`
//! overrides and base scenarios are in [`overrides`], the Δx-scaled defaults in `resolve.rs`, the
//! checks in `validate.rs`.
//!
//! Every key has a default, so an empty file is a valid configuration of the paper's model on a
//! default lattice. Unknown keys are errors that name the key. [`Config::resolve`] fills every
//! optional length from the cell spacing Δx in Table 1's ratios, so the resolved configuration
//! written next to the outputs contains every number the run used.

use std::path::Path;

use anyhow::{Context, Result, bail};
use chrono::NaiveDateTime;
use serde::{Deserialize, Serialize};

use crate::geo::Projection;

mod grid;
mod ice;
mod meta;
mod output;
pub mod overrides;
mod physics;
mod resolve;
mod time;
mod tracing;
mod validate;
mod watchdog;

pub use grid::GridConfig;
pub use ice::IceInit;
pub use meta::ScenarioMeta;
pub use output::OutputConfig;
pub use overrides::{apply_override, merge_tables};
pub use physics::PhysicsConfig;
pub use time::TimeConfig;
pub use tracing::{TracingConfig, TracingRegion};
pub use watchdog::WatchdogConfig;

pub use crate::assimilate::{AssimilateConfig, AssimilateMode};
pub use crate::base::time::{DAY_S, format_time, parse_time};
pub use crate::cells::{AreaUpdate, CellsConfig, MergeRule};
pub use crate::forcing::{
    DEFAULT_SLP_MIN_BUOYS, DEFAULT_SLP_SMOOTHING, ForcingConfig, NETCDF_WIND_DRAG,
    NETCDF_WIND_TURNING_DEG, VectorFieldConfig,
};
pub use crate::geo::{
    CoastDistanceKind, CoriolisKind, DomainConfig, DomainKind, EllipsoidKind, GeoConfig,
    OpenBoundary, ProjectionKind,
};
pub use crate::integrate::{ImplicitMotion, IntegratorKind, Ros2Jacobian, StepControl};
pub use crate::rheology::{PressureKind, RheologyKind};
pub use crate::sph::{
    AdvectKind, IceSmoothing, KernelKind, Scheme, SphConfig, StressInterpolation, StressRefKind,
    WallKind,
};
pub use crate::thermo::{DivergenceUpdate, MonthInterpolation, ThermoConfig, ThermoSources};

/// The complete configuration of a run.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Name and description of the scenario.
    pub scenario: ScenarioMeta,
    /// Time span, step and tolerances.
    pub time: TimeConfig,
    /// Physical constants and choices of the momentum balance and rheology.
    pub physics: PhysicsConfig,
    /// SPH operators.
    pub sph: SphConfig,
    /// Map projection of the model plane.
    pub geo: GeoConfig,
    /// The initial lattice of cells.
    pub grid: GridConfig,
    /// The basin: coastline and coastal points.
    pub domain: DomainConfig,
    /// Initial ice state.
    pub ice: IceInit,
    /// Ice thickness, compactness and area updates between sub-steps.
    pub thermo: ThermoConfig,
    /// The cell lifecycle: removal of ice-free cells.
    pub cells: CellsConfig,
    /// Input data of the real forcing.
    pub forcing: ForcingConfig,
    /// Geostrophic wind forcing.
    pub wind: VectorFieldConfig,
    /// Ocean current forcing.
    pub ocean: VectorFieldConfig,
    /// What to write.
    pub output: OutputConfig,
    /// Source-region tags of the cells.
    pub tracing: TracingConfig,
    /// Checks after every full step that stop a run going wrong.
    pub watchdog: WatchdogConfig,
    /// Assimilation of buoy drift (off by default).
    pub assimilate: AssimilateConfig,
}

impl Config {
    /// Read a TOML file, apply `--set key=value` overrides, deserialize, resolve and validate.
    pub fn read(path: &Path, overrides: &[String]) -> Result<Config> {
        let text = crate::base::limits::read_config_text(path, "config file")?;
        Self::from_toml_str(&text, overrides)
            .with_context(|| format!("in config file {}", path.display()))
    }

    /// Parse TOML text, apply overrides, deserialize, resolve and validate.
    pub fn from_toml_str(text: &str, overrides: &[String]) -> Result<Config> {
        let table: toml::Table = text.parse().context("TOML syntax error")?;
        Self::from_table(table, overrides)
    }

    /// [`Config::from_toml_str`] for an already parsed (and base-merged) table.
    pub fn from_table(mut table: toml::Table, overrides: &[String]) -> Result<Config> {
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let value = toml::Value::Table(table);
        let mut cfg: Config = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            anyhow::anyhow!("config key `{path}`: {}", e.into_inner())
        })?;
        cfg.resolve();
        cfg.validate()?;
        Ok(cfg)
    }

    /// Air drag coefficient and stress turning angle (degrees) of the configured wind: those of
    /// a NetCDF surface wind when set, else `physics.cg` and `physics.wind_turning_deg`.
    pub fn wind_stress(&self) -> (f64, f64) {
        match &self.wind {
            VectorFieldConfig::Netcdf {
                drag, turning_deg, ..
            } => (
                drag.unwrap_or(self.physics.cg),
                turning_deg.unwrap_or(self.physics.wind_turning_deg),
            ),
            _ => (self.physics.cg, self.physics.wind_turning_deg),
        }
    }

    /// Start time.
    pub fn start(&self) -> NaiveDateTime {
        parse_time(&self.time.start).expect("validated")
    }

    /// Run length, s.
    pub fn duration_s(&self) -> f64 {
        let end = parse_time(&self.time.end).expect("validated");
        (end - self.start()).num_milliseconds() as f64 / 1000.0
    }

    /// The full steps from the start to the end (the last may be short).
    pub fn n_full_steps(&self) -> usize {
        (self.duration_s() / self.time.full_step_s - 1e-9).ceil() as usize
    }

    /// Shorten (or lengthen) the run to `days` days from the start.
    pub fn set_days(&mut self, days: f64) -> Result<()> {
        if !(days.is_finite() && (0.0..=1e6).contains(&days)) {
            bail!("--days must be a number from 0 to 1e6, got {days}");
        }
        let end = self.start() + chrono::Duration::milliseconds((days * DAY_S * 1000.0) as i64);
        self.time.end = format_time(end);
        Ok(())
    }

    /// The configuration of this one's spin-up: the same from `time.spin_up_days` before the
    /// start to the start, with no spin-up of its own; `None` without one.
    pub fn spin_up(&self) -> Option<Config> {
        let days = self.time.spin_up_days;
        if days <= 0.0 {
            return None;
        }
        let mut c = self.clone();
        let start = self.start() - chrono::Duration::milliseconds((days * DAY_S * 1000.0) as i64);
        c.time.start = format_time(start);
        c.time.end = format_time(self.start());
        c.time.spin_up_days = 0.0;
        Some(c)
    }

    /// The resolved configuration as TOML text.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string_pretty(self).context("cannot serialise the configuration")
    }

    /// Where and when the run is, as the forcing fields and the air temperature need it.
    pub fn forcing_setting(&self) -> crate::forcing::Setting<'_> {
        let g = &self.grid;
        let (x1, y1) = (
            g.x0_m + (g.nx.max(1) - 1) as f64 * g.dx_m,
            g.y0_m + (g.ny.max(1) - 1) as f64 * g.dx_m,
        );
        crate::forcing::Setting {
            projection: Projection::from_section(&self.geo),
            domain: &self.domain,
            lattice: [g.x0_m, g.y0_m, x1, y1],
            buoys: &self.forcing.buoys,
            rho_air: self.physics.rho_air,
            start: self.start(),
            duration_s: self.duration_s(),
        }
    }

    /// SPH length scale L, m (resolved).
    pub fn length_scale(&self) -> f64 {
        self.sph.length_scale_m.expect("resolved")
    }

    /// Smoothing length L_smth, m (resolved).
    pub fn smoothing_length(&self) -> f64 {
        self.sph.smoothing_length_m.expect("resolved")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Run directories and checkpoints written before `sph.ice_smoothing` carry the bool it
    /// replaced: they still load, with the same meaning, and the key is not written again.
    #[test]
    fn the_old_smooth_ice_shepard_key_still_loads() {
        for (old, rule) in [
            ("true", IceSmoothing::Shepard),
            ("false", IceSmoothing::Literal),
        ] {
            let c = Config::from_toml_str(&format!("[sph]\nsmooth_ice_shepard = {old}\n"), &[])
                .unwrap();
            assert_eq!(c.sph.ice_smoothing, rule);
            let t = c.to_toml().unwrap();
            assert!(!t.contains("smooth_ice_shepard"), "{t}");
            assert_eq!(Config::from_toml_str(&t, &[]).unwrap(), c);
        }
    }

    /// `sph.scheme` (default `consistent`) brings its own defaults, each one key away: the
    /// paper's scheme its
    /// pressure, explicit RKF45 and the drag on whole cells; the consistent one the Voronoi
    /// gradient, the contact at the ice's spacing, the replacement pressure, the implicit solve
    /// and the drag on the ice.
    #[test]
    fn each_scheme_resolves_its_own_defaults() {
        use crate::forcing::DragArea;
        use crate::rheology::PressureKind;
        use crate::sph::{GradientKind, WallContact};
        let keys = |c: &Config| {
            (
                c.sph.gradient(),
                c.sph.wall_contact(),
                c.physics.pressure,
                c.time.integrator(),
                c.physics.drag_area,
                c.physics.p_star,
            )
        };
        assert_eq!(
            Config::from_toml_str("", &[]).unwrap().sph.scheme,
            Scheme::Consistent
        );
        let paper = Config::from_toml_str("", &["sph.scheme=\"lindsay-stern\"".into()]).unwrap();
        assert_eq!(
            keys(&paper),
            (
                GradientKind::Kernel,
                WallContact::Clip,
                Some(PressureKind::Hibler79),
                IntegratorKind::Rkf45,
                Some(DragArea::Cell),
                Some(5000.0)
            )
        );
        let set = |extra: &[&str]| {
            let mut o = vec!["sph.scheme=\"consistent\"".to_string()];
            o.extend(extra.iter().map(|s| s.to_string()));
            Config::from_toml_str("", &o).unwrap()
        };
        assert_eq!(
            keys(&set(&[])),
            (
                GradientKind::Voronoi,
                WallContact::Spacing,
                Some(PressureKind::Replacement),
                IntegratorKind::Implicit,
                Some(DragArea::Ice),
                Some(27_500.0)
            )
        );
        let own = set(&[
            "sph.gradient=\"kernel\"",
            "sph.wall_contact=\"clip\"",
            "physics.pressure=\"hibler79\"",
            "time.integrator=\"rkf45\"",
            "physics.drag_area=\"cell\"",
            "physics.p_star=5000.0",
        ]);
        assert_eq!(keys(&own), keys(&paper));
    }

    /// Table 1's values under the paper's scheme; the consistent scheme's own defaults are
    /// in `each_scheme_resolves_its_own_defaults`.
    #[test]
    fn empty_config_has_table1_defaults() {
        let c = Config::from_toml_str("", &["sph.scheme=\"lindsay-stern\"".into()]).unwrap();
        assert_eq!(c.physics.cg, 0.0012);
        assert_eq!(c.physics.cw, 0.0055);
        assert_eq!(c.physics.wind_turning_deg, 30.0);
        assert_eq!(c.physics.water_turning_deg, 25.0);
        assert_eq!(c.physics.p_star(), 5000.0);
        assert_eq!(c.physics.ellipse_e, 2.0);
        assert_eq!(c.sph.neighbours, 20);
        assert_eq!(c.length_scale(), 150e3);
        assert_eq!(c.smoothing_length(), 100e3);
        assert_eq!(c.domain.coast_spacing_m, Some(25e3));
        assert_eq!(c.domain.merge_distance_m, Some(40e3));
        assert_eq!(
            c.domain.coast_area_m2,
            Some(2.5e9),
            "2500 km² (docs/model.md §1.2)"
        );
        assert_eq!(c.time.full_step_s, 43_200.0);
        assert_eq!(c.time.tol_position_m, 25.0);
        assert_eq!(c.time.tol_velocity_ms, 1e-4);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = Config::from_toml_str("[physics]\ncgg = 1.0\n", &[]).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("physics") && msg.contains("cgg"), "{msg}");
        let e = Config::from_toml_str("", &["sph.neighbors=10".into()]).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("neighbors"), "{msg}");
    }

    #[test]
    fn negative_tolerance_is_rejected() {
        let e = Config::from_toml_str("[time]\ntol_position_m = -1.0\n", &[]).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("time.tol_position_m"), "{msg}");
    }

    #[test]
    fn a_pi_controller_for_rkc_is_refused_by_name() {
        let toml = "[time]\nintegrator = \"rkc\"\nstep_control = \"pi\"\n";
        let msg = format!("{:#}", Config::from_toml_str(toml, &[]).unwrap_err());
        assert!(
            msg.contains("time.step_control") && msg.contains("RKC"),
            "{msg}"
        );
        let toml = "[time]\nintegrator = \"ros2\"\nstep_control = \"pi\"\n";
        assert!(Config::from_toml_str(toml, &[]).is_ok());
    }

    #[test]
    fn missing_file_is_named() {
        let e = Config::read(Path::new("/nonexistent/sphice.toml"), &[]).unwrap_err();
        assert!(format!("{e:#}").contains("/nonexistent/sphice.toml"));
    }

    #[test]
    fn overrides_and_resolved_roundtrip() {
        let c = Config::from_toml_str(
            "[grid]\ndx_m = 40000.0\n",
            &[
                "physics.cg=0.0018".into(),
                "time.end=2000-01-03".into(),
                "physics.rheology=free-drift".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.physics.cg, 0.0018);
        assert_eq!(c.physics.rheology, RheologyKind::FreeDrift);
        assert_eq!(c.length_scale(), 60e3);
        assert_eq!(c.duration_s(), 2.0 * DAY_S);
        let again = Config::from_toml_str(&c.to_toml().unwrap(), &[]).unwrap();
        assert_eq!(again, c);
    }

    #[test]
    fn bad_dates_are_rejected() {
        let e = Config::from_toml_str("[time]\nstart = \"2024-13-01\"\n", &[]).unwrap_err();
        assert!(format!("{e:#}").contains("time.start"));
        let e = Config::from_toml_str(
            "[time]\nstart = \"2024-01-05\"\nend = \"2024-01-01\"\n",
            &[],
        )
        .unwrap_err();
        assert!(format!("{e:#}").contains("time.end"));
    }
}
