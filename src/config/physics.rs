//! The `[physics]` section: the constants and choices of the momentum balance, the rheology and
//! the coastal force (Table 1, docs/model.md §1.4, §3–§5), read by several modules.

use serde::{Deserialize, Serialize};

use crate::forcing::{DragArea, WaterDragLaw};
use crate::geo::{CoastDistanceKind, CoriolisKind};
use crate::rheology::{self, PressureKind, Rheology, RheologyKind, ViscousPlastic};

/// Momentum balance and rheology parameters (Table 1, docs/model.md §1.4, §3–§5).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Geostrophic-wind drag coefficient C_g (Table 1: 0.0012).
    pub cg: f64,
    /// Water drag coefficient C_w (Table 1: 0.0055).
    pub cw: f64,
    /// Wind-stress turning angle α, degrees, counter-clockwise (Table 1: 30°).
    pub wind_turning_deg: f64,
    /// Water-stress turning angle β, degrees, counter-clockwise (Table 1: 25°).
    pub water_turning_deg: f64,
    /// Ice strength constant P*, N/m². The default follows `sph.scheme`: Table 1's 5000 with
    /// the paper's sums, Hibler's (1979) 27 500 with the consistent scheme, whose stress is the
    /// continuum's (docs/model.md §13.9).
    pub p_star: Option<f64>,
    /// Yield-ellipse aspect ratio e (Table 1: 2).
    pub ellipse_e: f64,
    /// Strength concentration parameter C (Hibler 1979: 20).
    pub strength_c: f64,
    /// Ice density, kg/m³ **[choice]** 910.
    pub rho_ice: f64,
    /// Air density, kg/m³ **[choice]** 1.3.
    pub rho_air: f64,
    /// Water density, kg/m³ **[choice]** 1026.
    pub rho_water: f64,
    /// ζ_max = zeta_max_factor_s · P, s (Hibler 1979: 2.5e8 s).
    pub zeta_max_factor_s: f64,
    /// Δ_min, 1/s **[choice]** 2e-9.
    pub delta_min: f64,
    /// Lower bound on ζ, kg/s (0 = off, the default **[choice]**).
    pub zeta_min: f64,
    /// Pressure term of the VP stress; the default follows `sph.scheme`: the paper's P with
    /// its scheme, the replacement pressure (which only dissipates) with the consistent one.
    pub pressure: Option<PressureKind>,
    /// Rheology law.
    pub rheology: RheologyKind,
    /// Bulk viscosity ζ of `rheology = "linear-viscous"`, kg/s.
    pub linear_zeta: f64,
    /// Shear viscosity η of `rheology = "linear-viscous"`, kg/s.
    pub linear_eta: f64,
    /// Thin-ice regularisation: h in 1/(ρ_i h) is at least this, m **[choice]** 0.05.
    pub h_min_m: f64,
    /// How f is found.
    pub coriolis: CoriolisKind,
    /// Constant Coriolis parameter, 1/s (used when `coriolis = "constant"`).
    pub coriolis_f: f64,
    /// Coastal-force strength F_coast at R = L_coast, N/m² (Table 1: 0.1).
    pub coast_force_n_m2: f64,
    /// Coastal-force length L_coast, m (Table 1: 25 km; default Δx/4).
    pub coast_force_length_m: Option<f64>,
    /// Smallest distance used in the coastal force, m **[choice]** (default Δx/40 = 2.5 km).
    pub coast_force_rmin_m: Option<f64>,
    /// No coastal force beyond this distance, m **[choice]** (default 2Δx = 200 km).
    pub coast_force_rcut_m: Option<f64>,
    /// Distance to the coast for the coastal force.
    pub coast_distance: CoastDistanceKind,
    /// Thickness of coastal points, m (paper: 10 m).
    pub coast_h_m: f64,
    /// Compactness of coastal points **[choice]** 1.
    pub coast_a: f64,
    /// The area the air and water stresses act on: the whole cell (`"cell"`, the paper's and
    /// Hibler 1979's) or its ice-covered fraction A (`"ice"`, CICE's); the default follows
    /// `sph.scheme` (docs/model.md §4.3).
    pub drag_area: Option<DragArea>,
    /// How the water drag coefficient depends on the ice: `"constant"` (`cw`, the paper's) or
    /// `"thickness"` (cw (1 + h/`water_drag_h_ref_m`)/2: skin drag and keel drag) **[choice]**
    /// `"constant"` (docs/model.md §4.3).
    pub water_drag_law: WaterDragLaw,
    /// The thickness at which `water_drag_law = "thickness"` gives `cw`, m **[choice]** 2.
    pub water_drag_h_ref_m: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            cg: 0.0012,
            cw: 0.0055,
            wind_turning_deg: 30.0,
            water_turning_deg: 25.0,
            p_star: None,
            ellipse_e: 2.0,
            strength_c: 20.0,
            rho_ice: 910.0,
            rho_air: 1.3,
            rho_water: 1026.0,
            zeta_max_factor_s: 2.5e8,
            delta_min: 2e-9,
            zeta_min: 0.0,
            pressure: None,
            rheology: RheologyKind::ViscousPlastic,
            linear_zeta: 1e12,
            linear_eta: 2.5e11,
            h_min_m: 0.05,
            coriolis: CoriolisKind::Latitude,
            coriolis_f: 1.46e-4,
            coast_force_n_m2: 0.1,
            coast_force_length_m: None,
            coast_force_rmin_m: None,
            coast_force_rcut_m: None,
            coast_distance: CoastDistanceKind::NearestPoint,
            coast_h_m: 10.0,
            coast_a: 1.0,
            drag_area: None,
            water_drag_law: WaterDragLaw::default(),
            water_drag_h_ref_m: 2.0,
        }
    }
}

/// Table 1's ice strength constant P*, N/m²: the paper's scheme's default.
pub const PAPER_P_STAR: f64 = 5000.0;

/// Hibler's (1979) ice strength constant P*, N/m²: the consistent scheme's default.
pub const HIBLER_P_STAR: f64 = 27_500.0;

impl PhysicsConfig {
    /// P*, N/m² (resolved; the paper's where it is not, as in a bare
    /// `PhysicsConfig::default()`).
    pub fn p_star(&self) -> f64 {
        self.p_star.unwrap_or(PAPER_P_STAR)
    }

    /// The viscous-plastic law of these constants; the paper's pressure where `pressure` is
    /// not resolved (a bare `PhysicsConfig::default()`).
    pub fn viscous_plastic(&self) -> ViscousPlastic {
        ViscousPlastic {
            p_star: self.p_star(),
            e: self.ellipse_e,
            c: self.strength_c,
            zeta_max_factor: self.zeta_max_factor_s,
            delta_min: self.delta_min,
            zeta_min: self.zeta_min,
            pressure: self.pressure.unwrap_or(PressureKind::Hibler79),
        }
    }

    /// The rheology law `physics.rheology` asks for.
    pub fn rheology_law(&self) -> Box<dyn Rheology> {
        let lin = rheology::LinearViscous {
            zeta: self.linear_zeta,
            eta: self.linear_eta,
        };
        rheology::new(self.rheology, self.viscous_plastic(), lin)
    }
}
