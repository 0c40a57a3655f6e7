//! Validation of a resolved configuration: the ranges of every section's numbers and the checks
//! across sections (a region domain needs the polar-stereographic projection, a box wind a box
//! domain, …). Every error names the key and what was expected.

use anyhow::{Context, Result, bail};

use super::{Config, IceInit};
use crate::base::check::{nonneg, positive, resolved};
use crate::base::time::parse_time;
use crate::geo::{DomainKind, ProjectionKind};
use crate::integrate::{IntegratorKind, StepControl};

impl Config {
    /// Check ranges and consistency; errors name the key and what was expected.
    pub fn validate(&self) -> Result<()> {
        let t = &self.time;
        positive("time.full_step_s", t.full_step_s)?;
        positive("time.tol_position_m", t.tol_position_m)?;
        positive("time.tol_velocity_ms", t.tol_velocity_ms)?;
        positive("time.initial_substep_s", t.initial_substep_s)?;
        positive("time.min_substep_s", t.min_substep_s)?;
        positive("time.neighbour_refresh_s", t.neighbour_refresh_s)?;
        positive("time.implicit_step_s", t.implicit_step_s)?;
        if !(t.spin_up_days.is_finite() && (0.0..=1e5).contains(&t.spin_up_days)) {
            bail!(
                "config key `time.spin_up_days` must be a number of days from 0 to 1e5, got {}",
                t.spin_up_days
            );
        }
        positive("time.picard_tol", t.picard_tol)?;
        positive("time.krylov_tol", t.krylov_tol)?;
        if !(t.newton_weight > 0.0 && t.newton_weight <= 1.0) {
            bail!(
                "config key `time.newton_weight` must be in (0, 1], got {}",
                t.newton_weight
            );
        }
        if t.picard_max_iterations == 0 || t.krylov_max_iterations == 0 {
            bail!(
                "config keys `time.picard_max_iterations` and `time.krylov_max_iterations` must be at least 1"
            );
        }
        if t.integrator() == IntegratorKind::Implicit
            && self.sph.scheme != crate::config::Scheme::Consistent
        {
            bail!(
                "config key `time.integrator` = \"implicit\" needs `sph.scheme` = \"consistent\" \
                 (the paper's four-point sums have no implicit solve)"
            );
        }
        if t.max_substeps == 0 {
            bail!("config key `time.max_substeps` must be at least 1");
        }
        if t.integrator() == IntegratorKind::Rkc && t.step_control != StepControl::Elementary {
            bail!(
                "config key `time.step_control` = \"pi\" applies to `time.integrator` = \"rkf45\" \
                 or \"ros2\"; the RKC integrator has its own controller"
            );
        }
        let start = parse_time(&t.start).context("config key `time.start`")?;
        let end = parse_time(&t.end).context("config key `time.end`")?;
        if end < start {
            bail!(
                "config key `time.end` ({}) must not be before `time.start` ({})",
                t.end,
                t.start
            );
        }
        let p = &self.physics;
        nonneg("physics.cg", p.cg)?;
        positive("physics.water_drag_h_ref_m", p.water_drag_h_ref_m)?;
        nonneg("physics.cw", p.cw)?;
        nonneg("physics.p_star", p.p_star())?;
        positive("physics.ellipse_e", p.ellipse_e)?;
        nonneg("physics.strength_c", p.strength_c)?;
        positive("physics.rho_ice", p.rho_ice)?;
        positive("physics.rho_air", p.rho_air)?;
        positive("physics.rho_water", p.rho_water)?;
        positive("physics.zeta_max_factor_s", p.zeta_max_factor_s)?;
        positive("physics.delta_min", p.delta_min)?;
        nonneg("physics.zeta_min", p.zeta_min)?;
        nonneg("physics.linear_zeta", p.linear_zeta)?;
        nonneg("physics.linear_eta", p.linear_eta)?;
        positive("physics.h_min_m", p.h_min_m)?;
        nonneg("physics.coast_force_n_m2", p.coast_force_n_m2)?;
        positive("physics.coast_h_m", p.coast_h_m)?;
        if !(0.0..=1.0).contains(&p.coast_a) {
            bail!(
                "config key `physics.coast_a` must be in [0, 1], got {}",
                p.coast_a
            );
        }
        for (k, v) in [
            ("physics.wind_turning_deg", p.wind_turning_deg),
            ("physics.water_turning_deg", p.water_turning_deg),
            ("physics.coriolis_f", p.coriolis_f),
        ] {
            if !v.is_finite() {
                bail!("config key `{k}` must be finite, got {v}");
            }
        }
        resolved("physics.coast_force_length_m", p.coast_force_length_m)?;
        resolved("physics.coast_force_rmin_m", p.coast_force_rmin_m)?;
        resolved("physics.coast_force_rcut_m", p.coast_force_rcut_m)?;
        self.sph.check()?;
        let g = &self.grid;
        positive("grid.dx_m", g.dx_m)?;
        if g.nx == 0 || g.ny == 0 {
            bail!("config keys `grid.nx` and `grid.ny` must be at least 1");
        }
        let d = &self.domain;
        resolved("domain.coast_spacing_m", d.coast_spacing_m)?;
        resolved("domain.coast_area_m2", d.coast_area_m2)?;
        resolved("domain.stress_offset_m", d.stress_offset_m)?;
        resolved("domain.merge_distance_m", d.merge_distance_m)?;
        resolved("cells.create_distance_m", self.cells.create_distance_m)?;
        resolved("watchdog.min_substep_s", self.watchdog.min_substep_s)?;
        positive("watchdog.max_speed_ms", self.watchdog.max_speed_ms)?;
        self.assimilate.check(self.time.full_step_s)?;
        if d.kind == DomainKind::Box && !(d.xmax_m > d.xmin_m && d.ymax_m > d.ymin_m) {
            bail!(
                "config keys `domain.xmin_m < domain.xmax_m` and `domain.ymin_m < domain.ymax_m` are required for a box domain"
            );
        }
        if d.kind == DomainKind::Region {
            if self.geo.projection != ProjectionKind::PolarStereographic {
                bail!(
                    "config key `domain.kind = \"region\"` needs `geo.projection = \"polar-stereographic\"`"
                );
            }
            if d.region_lonlat.len() < 3 {
                bail!(
                    "config key `domain.region_lonlat` must list at least 3 [lon, lat] vertices, got {}",
                    d.region_lonlat.len()
                );
            }
            for (i, p) in d.region_lonlat.iter().enumerate() {
                if !((-180.0..=180.0).contains(&p[0]) && (0.0..=90.0).contains(&p[1])) {
                    bail!(
                        "config key `domain.region_lonlat[{i}]` = [{}, {}] is not [lon, lat] with lon in [-180, 180] and lat in [0, 90] (northern hemisphere)",
                        p[0],
                        p[1]
                    );
                }
            }
            for b in &d.open_boundaries {
                if b.edge >= d.region_lonlat.len() {
                    bail!(
                        "config key `domain.open_boundaries`: edge {} of `{}` does not exist (the region has {} edges, 0 to {})",
                        b.edge,
                        b.name,
                        d.region_lonlat.len(),
                        d.region_lonlat.len() - 1
                    );
                }
            }
            resolved("domain.min_coast_distance_m", d.min_coast_distance_m)?;
        }
        if !(-90.0..=90.0).contains(&self.geo.plane_lat_deg) {
            bail!(
                "config key `geo.plane_lat_deg` must be a latitude in [-90, 90], got {}",
                self.geo.plane_lat_deg
            );
        }
        match &self.ice {
            IceInit::Uniform { h_m, a } => {
                nonneg("ice.h_m", *h_m)?;
                if !(0.0..=1.0).contains(a) {
                    bail!("config key `ice.a` must be in [0, 1], got {a}");
                }
            }
            IceInit::Box2001 {
                thickness_m,
                a_floor,
            } => {
                positive("ice.thickness_m", *thickness_m)?;
                if !(0.0..1.0).contains(a_floor) {
                    bail!("config key `ice.a_floor` must be in [0, 1), got {a_floor}");
                }
            }
            IceInit::Mehlmann2021 => {}
            IceInit::Gridded {
                fallback_h_m,
                a,
                a_file,
                ..
            } => {
                positive("ice.fallback_h_m", *fallback_h_m)?;
                if !(0.0..=1.0).contains(a) {
                    bail!("config key `ice.a` must be in [0, 1], got {a}");
                }
                if a_file.is_some() && self.geo.projection != ProjectionKind::PolarStereographic {
                    bail!(
                        "config key `ice.a_file` needs `geo.projection = \"polar-stereographic\"`"
                    );
                }
            }
        }
        self.thermo.check()?;
        nonneg("cells.remove_h_m", self.cells.remove_h_m)?;
        positive("cells.h_new_m", self.cells.h_new_m)?;
        if !(self.cells.create_max_density >= 0.0 && self.cells.create_max_density.is_finite()) {
            bail!(
                "config key `cells.create_max_density` must be a number >= 0, got {}",
                self.cells.create_max_density
            );
        }
        if !(self.cells.a_new > 0.0 && self.cells.a_new <= 1.0) {
            bail!(
                "config key `cells.a_new` must be in (0, 1], got {}",
                self.cells.a_new
            );
        }
        if !(0.0..1.0).contains(&self.cells.remove_a) {
            bail!(
                "config key `cells.remove_a` must be in [0, 1), got {}",
                self.cells.remove_a
            );
        }
        let mut names: Vec<&str> = vec![];
        for (k, r) in self.tracing.regions.iter().enumerate() {
            let key = format!("tracing.regions[{k}]");
            if r.name.trim().is_empty() || r.name == "elsewhere" {
                bail!("config key `{key}.name` must be a name other than \"elsewhere\"");
            }
            if names.contains(&r.name.as_str()) {
                bail!(
                    "config key `{key}.name`: the region `{}` is named twice",
                    r.name
                );
            }
            names.push(&r.name);
            if r.lonlat.len() < 3 {
                bail!("config key `{key}.lonlat` needs at least 3 [lon, lat] vertices");
            }
            if let Some(p) = r
                .lonlat
                .iter()
                .find(|p| !(p[1].abs() <= 90.0 && p[0].is_finite()))
            {
                bail!("config key `{key}.lonlat` has the vertex {p:?}: latitudes lie in [-90, 90]");
            }
            if self.geo.projection != ProjectionKind::PolarStereographic {
                bail!(
                    "config section `tracing`: regions need `geo.projection = \"polar-stereographic\"`"
                );
            }
        }
        if let Some(s) = self.output.grid_spacing_m {
            positive("output.grid_spacing_m", s)?;
            if !self.output.trajectories
                || self.geo.projection != ProjectionKind::PolarStereographic
            {
                bail!(
                    "config key `output.grid_spacing_m` needs `output.trajectories = true` and `geo.projection = \"polar-stereographic\"`"
                );
            }
            let steps = self.output.grid_interval_s / self.time.full_step_s;
            if !(steps >= 1.0 && (steps - steps.round()).abs() < 1e-9) {
                bail!(
                    "config key `output.grid_interval_s` ({}) must be a whole number of full steps ({} s)",
                    self.output.grid_interval_s,
                    self.time.full_step_s
                );
            }
        }
        for (name, f) in [("wind", &self.wind), ("ocean", &self.ocean)] {
            f.check(name, d.kind, self.geo.projection)?;
        }
        Ok(())
    }
}
