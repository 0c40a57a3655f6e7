//! Resolution: every optional length filled from the cell spacing Δx in Table 1's ratios, the
//! NetCDF fields' default variables and surface-wind stress, and the renamed keys of older
//! files mapped to their successors, so the resolved configuration holds every number a run
//! uses.

use super::IntegratorKind;
use super::{Config, IceInit};
use crate::forcing::{NETCDF_WIND_DRAG, NETCDF_WIND_TURNING_DEG, VectorFieldConfig};
use crate::rheology::PressureKind;
use crate::sph::{GradientKind, IceSmoothing, Scheme, WallContact};

impl Config {
    /// Fill every optional length from the cell spacing Δx in Table 1's ratios.
    pub fn resolve(&mut self) {
        if let Some(shepard) = self.sph.smooth_ice_shepard.take() {
            self.sph.ice_smoothing = if shepard {
                IceSmoothing::Shepard
            } else {
                IceSmoothing::Literal
            };
        }
        let dx = self.grid.dx_m;
        let fill = |o: &mut Option<f64>, v: f64| {
            if o.is_none() {
                *o = Some(v);
            }
        };
        let consistent = self.sph.scheme == Scheme::Consistent;
        fill(&mut self.sph.length_scale_m, 1.5 * dx);
        fill(&mut self.sph.support_m, 2.5 * dx);
        // the paper smooths as a stabiliser; the consistent scheme's stress dissipates itself
        self.sph.smooth_velocity.get_or_insert(!consistent);
        self.sph.smooth_ice.get_or_insert(!consistent);
        fill(&mut self.sph.smoothing_length_m, dx);
        // open water inside a cell catches no wind in the consistent scheme: a cell that takes
        // up the lead opening at a coast would otherwise pass that wind on to the pack
        self.physics.drag_area.get_or_insert(if consistent {
            crate::forcing::DragArea::Ice
        } else {
            crate::forcing::DragArea::Cell
        });
        // the consistent scheme's own choices (docs/model.md §13): the Voronoi gradient (its
        // stress meets the integration constraint on any pack), the contact at the ice's
        // spacing, the replacement pressure (the paper's P_r = P adds energy in the viscous
        // regime) and the implicit solve (the viscous regime is too stiff for explicit steps);
        // the paper's scheme keeps its own, and each is one key away
        self.sph.gradient.get_or_insert(if consistent {
            GradientKind::Voronoi
        } else {
            GradientKind::Kernel
        });
        self.sph.wall_contact.get_or_insert(if consistent {
            WallContact::Spacing
        } else {
            WallContact::Clip
        });
        self.physics.pressure.get_or_insert(if consistent {
            PressureKind::Replacement
        } else {
            PressureKind::Hibler79
        });
        // the consistent stress is the continuum's, so its strength is the continuum models'
        // (Hibler 1979); Table 1's P* was set with the paper's sums
        self.physics.p_star.get_or_insert(if consistent {
            super::physics::HIBLER_P_STAR
        } else {
            super::physics::PAPER_P_STAR
        });
        self.time.integrator.get_or_insert(if consistent {
            IntegratorKind::Implicit
        } else {
            IntegratorKind::Rkf45
        });
        let l = self.sph.length_scale_m.expect("just filled");
        fill(&mut self.sph.advect_length_m, l);
        fill(&mut self.domain.coast_spacing_m, 0.25 * dx);
        fill(&mut self.domain.coast_area_m2, 0.25 * dx * dx);
        fill(&mut self.domain.stress_offset_m, 0.25 * dx);
        fill(&mut self.domain.merge_distance_m, 0.4 * dx);
        fill(&mut self.domain.min_coast_distance_m, 0.5 * dx);
        fill(&mut self.physics.coast_force_length_m, 0.25 * dx);
        fill(&mut self.physics.coast_force_rmin_m, 0.025 * dx);
        // with boundary particles holding the ice, the coastal force only stops penetration
        fill(
            &mut self.physics.coast_force_rcut_m,
            if consistent { 0.1 * dx } else { 2.0 * dx },
        );
        fill(&mut self.cells.create_distance_m, 0.75 * dx);
        fill(&mut self.watchdog.min_substep_s, self.time.min_substep_s);
        if let IceInit::Gridded {
            a_file: Some(_),
            a_var,
            ..
        } = &mut self.ice
        {
            a_var.get_or_insert_with(|| "siconc".into());
        }
        for (section, f) in [("wind", &mut self.wind), ("ocean", &mut self.ocean)] {
            if let VectorFieldConfig::Netcdf {
                u_var,
                v_var,
                slp_var,
                drag,
                turning_deg,
                ..
            } = f
                && slp_var.is_none()
            {
                u_var.get_or_insert_with(|| "u10".into());
                v_var.get_or_insert_with(|| "v10".into());
                if section == "wind" {
                    fill(drag, NETCDF_WIND_DRAG);
                    fill(turning_deg, NETCDF_WIND_TURNING_DEG);
                }
            }
        }
    }
}
