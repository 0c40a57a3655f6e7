//! Run configuration: the TOML schema, its defaults (Table 1 of Lindsay & Stern 2004 and the
//! SPEC.md **[DEC]** choices), `--set` overrides by dotted path, validation and resolution of the
//! length scales that scale with the cell spacing.
//!
//! Every key has a default, so an empty file is a valid configuration of the paper's model on a
//! default lattice. Unknown keys are errors that name the key. [`Config::resolve`] fills every
//! optional length from the cell spacing Δx in Table 1's ratios, so the resolved configuration
//! written next to the outputs contains every number the run used.

use std::path::Path;

use anyhow::{Context, Result, bail};
use chrono::NaiveDateTime;
use serde::{Deserialize, Serialize};

pub use crate::base::time::{DAY_S, format_time, parse_time};
use crate::integrate::StepControl;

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

/// What the assimilation of buoy drift (issue 11, [`crate::assimilate`]) does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AssimilateMode {
    /// No assimilation (the paper's model).
    #[default]
    None,
    /// Newtonian nudging of cell velocities toward the buoys' latest observed drift.
    Velocity,
    /// Each buoy is tied to a cell, whose track (and, by SPH weights, its neighbours') is
    /// pulled toward the buoy's observed track.
    Position,
}

/// Assimilation of buoy drift (issue 11): the observations, their weights, the relaxation and
/// the split of the buoys into assimilated and withheld sets.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AssimilateConfig {
    /// `none`, `velocity` or `position`.
    pub mode: AssimilateMode,
    /// The buoys: `builtin:iabp-2024h1`, a prepared CSV (`sphice prep iabp`), or raw IABP
    /// files/directories separated by `;` (`sphice run --assimilate PATH` sets it).
    pub buoys: String,
    /// Length scale of the SPH weights exp(−r²/L²) that spread an observation to cells, m
    /// **[DEC]** 100 km.
    pub length_scale_m: f64,
    /// Relaxation time of the velocity nudging, s **[DEC]** 1 h: the water drag relaxes a
    /// cell's velocity in about 0.5–2 h, so a nudge much slower than that barely moves it
    /// (1 day changed the January RMSD at withheld buoys by < 1 %).
    pub timescale_s: f64,
    /// Position mode: the track misfit is removed over this window, s **[DEC]** 12 h, one full
    /// step, so each step's misfit is removed in the next (at least `time.full_step_s`: the
    /// misfit is measured once per full step, and a shorter window over-corrects).
    pub window_s: f64,
    /// An observation whose latest fix is older than this (at the model time) is not used, s.
    pub max_age_s: f64,
    /// Two fixes farther apart than this give no velocity, s.
    pub max_interval_s: f64,
    /// A buoy velocity above this is a bad fix and not used, m/s.
    pub max_speed_ms: f64,
    /// Position mode: the drift correction fades linearly to zero toward the coast over this
    /// distance from the nearest coastal point, m **[DEC]** 50 km (2 L_coast). The coast
    /// holds cells off by a force on their momentum, which a kinematic drift into it would
    /// overpower (the first Jan–Jun run at L = 300 km pinned a cell 1 km off the coast).
    pub coast_taper_m: f64,
    /// Fraction of the buoys (by id) withheld from the assimilation, for cross-validation.
    pub withhold_fraction: f64,
    /// Seed of the split by id.
    pub seed: u64,
    /// The withheld buoys: filled in at the start of an assimilated run from the fraction and
    /// the seed, or given to choose the split by hand.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub withheld_ids: Option<Vec<String>>,
}

impl Default for AssimilateConfig {
    fn default() -> Self {
        Self {
            mode: AssimilateMode::None,
            buoys: "builtin:iabp-2024h1".into(),
            length_scale_m: 100e3,
            timescale_s: 3600.0,
            window_s: 43200.0,
            max_age_s: 86400.0,
            max_interval_s: 86400.0,
            max_speed_ms: 1.0,
            coast_taper_m: 50e3,
            withhold_fraction: 0.0,
            seed: 0,
            withheld_ids: None,
        }
    }
}

/// The watchdog (issue 10): after every full step the run stops, with a diagnostic of the
/// culprit cell and a `crash-state.nc`, on a non-finite value, a cell faster than
/// `max_speed_ms`, or an accepted sub-step shorter than `min_substep_s`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogConfig {
    /// Largest believable ice speed, m/s **[DEC]** 2.
    pub max_speed_ms: f64,
    /// Shortest believable accepted sub-step, s (default `time.min_substep_s`).
    pub min_substep_s: Option<f64>,
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        Self {
            max_speed_ms: 2.0,
            min_substep_s: None,
        }
    }
}

/// A named region whose ice is traced: [lon, lat] vertices, edges straight in the plane.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TracingRegion {
    /// Name, e.g. "Laptev shelf".
    pub name: String,
    /// [lon, lat] vertices (at least 3).
    pub lonlat: Vec<[f64; 2]>,
}

/// Source-region tracing: each cell carries the area fractions of its ice by region of origin
/// (the regions in order, then "elsewhere").
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TracingConfig {
    /// The regions (none by default).
    pub regions: Vec<TracingRegion>,
}

/// Scenario name and description.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioMeta {
    /// Short name, used in titles.
    pub name: String,
    /// One-line description.
    pub description: String,
    /// The scenario this one starts from (a built-in name or a path relative to this file):
    /// its keys are read first and this file's keys override them, table by table; an array
    /// (e.g. `tracing.regions`) replaces the base's array whole. Empty: none.
    pub base: String,
}

impl Default for ScenarioMeta {
    fn default() -> Self {
        Self {
            name: "unnamed".into(),
            description: String::new(),
            base: String::new(),
        }
    }
}

/// Time span, full step, RKF45 tolerances and guards (SPEC §8.1).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TimeConfig {
    /// Start, ISO date or datetime (UTC), e.g. `2024-01-01` or `2024-01-01T00:00:00`.
    pub start: String,
    /// End, ISO date or datetime (UTC).
    pub end: String,
    /// Full step Δt = output interval, s (Table 1: 0.5 day).
    pub full_step_s: f64,
    /// RKF45 absolute tolerance on positions, m (Table 1: 25 m).
    pub tol_position_m: f64,
    /// RKF45 absolute tolerance on velocities, m/s (Table 1: 1e-4).
    pub tol_velocity_ms: f64,
    /// First RKF45 sub-step, s **[DEC]** 600 s.
    pub initial_substep_s: f64,
    /// Smallest allowed sub-step, s **[DEC]** 1 s.
    pub min_substep_s: f64,
    /// Largest number of sub-steps in one full step **[DEC]** 20 000.
    pub max_substeps: usize,
    /// Neighbour lists are rebuilt at this interval, s (paper: once per day).
    pub neighbour_refresh_s: f64,
    /// Time integrator of positions and velocities.
    pub integrator: IntegratorKind,
    /// Step-size controller of RKF45 and ROS2 (`elementary`, the classic 0.9 E^{−1/k} with
    /// k = 5 for RKF45 and 2 for ROS2, or `pi`, Gustafsson's proportional-integral one).
    pub step_control: StepControl,
    /// What ROS2 treats implicitly in each cell's 2 × 2 velocity block: `drag` (the water
    /// drag and any nudging) or `drag-and-stress` (and the cell's own stress self-coupling
    /// where it damps).
    pub ros2_jacobian: Ros2Jacobian,
}

/// The cell-local Jacobian of the ROS2 integrator (`time.ros2_jacobian`). ROS2 is a W-method:
/// second order for any Jacobian, so the choice changes the step sizes it can take, not what
/// it converges to.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Ros2Jacobian {
    /// The linearised water drag and any assimilation nudging.
    #[default]
    Drag,
    /// Also ∂(stress divergence)/∂(own velocity) of each cell
    /// ([`crate::dynamics::Dynamics::stress_self_jacobian`]), where its eigenvalues have no
    /// positive real part: the stiffness of a dissipative stress (`sph.stress_ref =
    /// "interpolated"`) at fine resolution.
    DragAndStress,
}

/// The time integrator.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKind {
    /// Adaptive Runge–Kutta–Fehlberg 4(5), as in the paper.
    #[default]
    Rkf45,
    /// Adaptive second-order Runge–Kutta–Chebyshev: many cheap stages, stable far beyond
    /// RKF45's step where the viscous-plastic law is stiff.
    Rkc,
    /// Adaptive second-order Rosenbrock–W (ROS2) with each cell's water drag and nudging
    /// linearised and implicit: not held to RKF45's drag-stability limit.
    Ros2,
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            start: "2000-01-01".into(),
            end: "2000-01-06".into(),
            full_step_s: 0.5 * DAY_S,
            tol_position_m: 25.0,
            tol_velocity_ms: 1e-4,
            initial_substep_s: 600.0,
            min_substep_s: 1.0,
            max_substeps: 20_000,
            neighbour_refresh_s: DAY_S,
            integrator: IntegratorKind::Rkf45,
            step_control: StepControl::Elementary,
            ros2_jacobian: Ros2Jacobian::Drag,
        }
    }
}

/// The rheology law (internal stress).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RheologyKind {
    /// Hibler (1979) viscous-plastic law, elliptical yield curve (paper default).
    #[default]
    ViscousPlastic,
    /// No internal stress: free drift.
    FreeDrift,
}

/// Pressure term of the VP stress (SPEC §3, **[FLAG]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PressureKind {
    /// P_r = P (Hibler 1979): a force at rest where P varies.
    #[default]
    Hibler79,
    /// Replacement pressure P_r = 2Δζ: zero stress at zero strain rate.
    Replacement,
}

/// How the Coriolis parameter is found.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CoriolisKind {
    /// f = 2Ω sin φ at the cell's latitude (from the projection).
    #[default]
    Latitude,
    /// f = `physics.coriolis_f` everywhere.
    Constant,
}

/// Which point of the coastline the coastal force is measured from (SPEC §5 **[DEC]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CoastDistanceKind {
    /// The nearest coastal point (literal, cheap).
    #[default]
    NearestPoint,
    /// The nearest point on the polyline joining consecutive coastal points (a true normal).
    Polyline,
}

/// Interpolation of h and A to the stress points (SPEC §4.1 step 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StressInterpolation {
    /// The un-normalised eq-2 sum Σ a W f (SPEC literal). Over the 20 neighbours at L = 1.5Δx
    /// its gain is about 0.94, so a compact pack (A = 1) gets A_p ≈ 0.94 and, through
    /// exp(−C(1 − A)), only 30 % of its strength.
    #[default]
    Literal,
    /// Shepard-normalised Σ a W f / Σ a W: exact for uniform fields, biased toward the parent
    /// cell for gradients (85 % of a linear thickness gradient at the stress points).
    Shepard,
    /// Moving least squares, linear: exact for linear fields; A clipped to [0, 1], h ≥ 0.
    Linear,
}

/// Momentum balance and rheology parameters (Table 1, SPEC §1.4, §3–§5).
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
    /// Ice strength constant P*, N/m² (Table 1: 5000).
    pub p_star: f64,
    /// Yield-ellipse aspect ratio e (Table 1: 2).
    pub ellipse_e: f64,
    /// Strength concentration parameter C (Hibler 1979: 20).
    pub strength_c: f64,
    /// Ice density, kg/m³ **[FLAG]** 910.
    pub rho_ice: f64,
    /// Air density, kg/m³ **[FLAG]** 1.3.
    pub rho_air: f64,
    /// Water density, kg/m³ **[FLAG]** 1026.
    pub rho_water: f64,
    /// ζ_max = zeta_max_factor_s · P, s (Hibler 1979: 2.5e8 s).
    pub zeta_max_factor_s: f64,
    /// Δ_min, 1/s **[DEC]** 2e-9.
    pub delta_min: f64,
    /// Lower bound on ζ, kg/s (0 = off, the default **[FLAG]**).
    pub zeta_min: f64,
    /// Pressure term of the VP stress.
    pub pressure: PressureKind,
    /// Rheology law.
    pub rheology: RheologyKind,
    /// Thin-ice regularisation: h in 1/(ρ_i h) is at least this, m **[DEC]** 0.05.
    pub h_min_m: f64,
    /// How f is found.
    pub coriolis: CoriolisKind,
    /// Constant Coriolis parameter, 1/s (used when `coriolis = "constant"`).
    pub coriolis_f: f64,
    /// Coastal-force strength F_coast at R = L_coast, N/m² (Table 1: 0.1).
    pub coast_force_n_m2: f64,
    /// Coastal-force length L_coast, m (Table 1: 25 km; default Δx/4).
    pub coast_force_length_m: Option<f64>,
    /// Smallest distance used in the coastal force, m **[DEC]** (default Δx/40 = 2.5 km).
    pub coast_force_rmin_m: Option<f64>,
    /// No coastal force beyond this distance, m **[DEC]** (default 2Δx = 200 km).
    pub coast_force_rcut_m: Option<f64>,
    /// Distance to the coast for the coastal force.
    pub coast_distance: CoastDistanceKind,
    /// Thickness of coastal points, m (paper: 10 m).
    pub coast_h_m: f64,
    /// Compactness of coastal points **[DEC]** 1.
    pub coast_a: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            cg: 0.0012,
            cw: 0.0055,
            wind_turning_deg: 30.0,
            water_turning_deg: 25.0,
            p_star: 5000.0,
            ellipse_e: 2.0,
            strength_c: 20.0,
            rho_ice: 910.0,
            rho_air: 1.3,
            rho_water: 1026.0,
            zeta_max_factor_s: 2.5e8,
            delta_min: 2e-9,
            zeta_min: 0.0,
            pressure: PressureKind::Hibler79,
            rheology: RheologyKind::ViscousPlastic,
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
        }
    }
}

/// Kernel convention (SPEC §2.1 **[FLAG]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum KernelKind {
    /// W = exp(−r²/L²)/(πL²) (Monaghan 1992; 1/e radius = L).
    #[default]
    Gaussian,
    /// W = exp(−r²/2L²)/(2πL²) (L = standard deviation).
    GaussianStd,
}

/// Reference velocity in the strain-rate sums at stress points (SPEC §2.3 **[DEC]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum StressRefKind {
    /// f_ref = velocity of the parent cell.
    #[default]
    Parent,
    /// f_ref = SPH-interpolated velocity at the stress point.
    Interpolated,
}

/// The advecting velocity û of eqs (6)–(7) (SPEC §4.2 **[FLAG]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum AdvectKind {
    /// Shepard-normalised SPH smooth over the cell's neighbours, coastal points included.
    #[default]
    Sph,
    /// The cell's own velocity.
    Own,
}

/// SPH operator settings (SPEC §2).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SphConfig {
    /// Kernel convention.
    pub kernel: KernelKind,
    /// SPH length scale L for strain rates and interpolation, m (Table 1: 150 km; default 1.5Δx).
    pub length_scale_m: Option<f64>,
    /// Smoothing length scale L_smth, m (Table 1: 100 km; default Δx).
    pub smoothing_length_m: Option<f64>,
    /// Smooth velocities once per full step (false = the "L_smth none" row of Table 2).
    pub smooth_velocity: bool,
    /// Smooth h and A once per full step.
    pub smooth_ice: bool,
    /// Number of neighbours (Table 1: 20).
    pub neighbours: usize,
    /// Shepard-normalise the velocity smoothing sums **[DEC]** false.
    pub shepard: bool,
    /// How h and A are interpolated to the stress points **[DEC]**.
    pub stress_interpolation: StressInterpolation,
    /// Replace ∇W by M⁻¹∇W in gradient sums **[DEC]** false.
    pub gradient_correction: bool,
    /// Reference velocity at stress points.
    pub stress_ref: StressRefKind,
    /// Advecting velocity.
    pub advect: AdvectKind,
    /// Length scale of the SPH advecting velocity û, m **[FLAG]** (default L).
    pub advect_length_m: Option<f64>,
    /// Include coastal points (u = 0) in û **[DEC]** true.
    pub advect_coast: bool,
    /// How h and A are smoothed **[DEC]** Shepard.
    pub ice_smoothing: IceSmoothing,
    /// The key `ice_smoothing` replaced (true: `shepard`, false: `literal`); read from older
    /// `config.toml` files and checkpoints, never written.
    #[serde(skip_serializing)]
    pub smooth_ice_shepard: Option<bool>,
}

/// The smoothing of h and A once per full step (SPEC §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IceSmoothing {
    /// Shepard-normalised Σ a W f / Σ a W over the cells **[DEC]**. It does not conserve
    /// volume: where cell area and thickness are correlated its weighted mean leans toward the
    /// large cells' values, and the ten-year FNOC run gained 2 400–6 700 km³ a year this way.
    #[default]
    Shepard,
    /// The un-normalised sum Σ a W f (the paper's literal eq 2).
    Literal,
    /// Pairwise exchange: a_i h_i gains a_i a_j W_ij (h_j − h_i)/max(D_i, D_j) from every
    /// neighbour j and j loses the same, D = Σ a W over the pair's neighbourhood. Conserves
    /// Σ a h and Σ a A to rounding, keeps values between their neighbours' (so h ≥ 0 and
    /// 0 ≤ A ≤ 1), and leaves uniform fields alone.
    Conserving,
}

impl Default for SphConfig {
    fn default() -> Self {
        Self {
            kernel: KernelKind::Gaussian,
            length_scale_m: None,
            smoothing_length_m: None,
            smooth_velocity: true,
            smooth_ice: true,
            neighbours: 20,
            shepard: false,
            stress_interpolation: StressInterpolation::default(),
            gradient_correction: false,
            stress_ref: StressRefKind::Parent,
            advect: AdvectKind::Sph,
            advect_length_m: None,
            advect_coast: true,
            ice_smoothing: IceSmoothing::Shepard,
            smooth_ice_shepard: None,
        }
    }
}

/// Map projection of the model plane.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ProjectionKind {
    /// An idealised plane at a nominal latitude and longitude.
    #[default]
    Plane,
    /// NSIDC north polar stereographic (EPSG:3413, WGS84).
    PolarStereographic,
}

/// Geography settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct GeoConfig {
    /// Projection of the model plane.
    pub projection: ProjectionKind,
    /// Nominal latitude of an idealised plane, degrees north.
    pub plane_lat_deg: f64,
    /// Nominal longitude of an idealised plane, degrees east.
    pub plane_lon_deg: f64,
    /// Ellipsoid of the polar-stereographic projection **[FLAG]** (the paper's is unknown).
    pub ellipsoid: EllipsoidKind,
}

/// Earth model of the polar-stereographic projection.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EllipsoidKind {
    /// WGS84, as EPSG:3413.
    #[default]
    Wgs84,
    /// Hughes (1980), as the older NSIDC SSM/I grids.
    Hughes1980,
    /// A sphere of radius 6371 km.
    Sphere,
}

impl Default for GeoConfig {
    fn default() -> Self {
        Self {
            projection: ProjectionKind::Plane,
            plane_lat_deg: 80.0,
            plane_lon_deg: 0.0,
            ellipsoid: EllipsoidKind::Wgs84,
        }
    }
}

/// The initial lattice: `nx × ny` cells at spacing `dx_m`, the first at (`x0_m`, `y0_m`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct GridConfig {
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Cell spacing Δx, m (Table 1: 100 km).
    pub dx_m: f64,
    /// x of the first cell, m.
    pub x0_m: f64,
    /// y of the first cell, m.
    pub y0_m: f64,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            nx: 30,
            ny: 30,
            dx_m: 100e3,
            x0_m: 0.0,
            y0_m: 0.0,
        }
    }
}

/// Basin shape.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DomainKind {
    /// Unbounded plane, no coastal points.
    #[default]
    None,
    /// A closed rectangle `[xmin, xmax] × [ymin, ymax]` lined with coastal points.
    Box,
    /// A region drawn in lon/lat (`region_lonlat`) on the polar-stereographic plane, bounded by a
    /// real coastline; some region edges are open boundaries.
    Region,
}

/// An open edge of the domain region: ice that crosses it leaves the model as export.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OpenBoundary {
    /// Name, e.g. "Fram Strait".
    pub name: String,
    /// Index i of the region edge from vertex i to vertex i + 1 (the last edge closes the ring).
    pub edge: usize,
}

/// The basin and the lengths tied to the cell spacing.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct DomainConfig {
    /// Basin shape.
    pub kind: DomainKind,
    /// Box west edge, m.
    pub xmin_m: f64,
    /// Box east edge, m.
    pub xmax_m: f64,
    /// Box south edge, m.
    pub ymin_m: f64,
    /// Box north edge, m.
    pub ymax_m: f64,
    /// Coastal point spacing, m (Table 1: 25 km; default Δx/4).
    pub coast_spacing_m: Option<f64>,
    /// Area of a coastal point in the SPH sums, m² (paper: 2500 km² at Δx = 100 km; default
    /// (Δx/2)²).
    pub coast_area_m2: Option<f64>,
    /// Stress-point offset d, m (paper: 25 km; default Δx/4).
    pub stress_offset_m: Option<f64>,
    /// Merge distance, m (paper: 0.4Δx).
    pub merge_distance_m: Option<f64>,
    /// Region domains: the coastline, `builtin:ne110m` (the committed Natural Earth 1:110m
    /// asset), a GeoJSON asset written by `sphice prep coastline`, or an ESRI shapefile.
    pub coastline: String,
    /// Region domains: the region's vertices as [lon, lat] pairs, degrees. Edges are straight
    /// lines in the plane.
    pub region_lonlat: Vec<[f64; 2]>,
    /// Region domains: the open edges.
    pub open_boundaries: Vec<OpenBoundary>,
    /// Initial cells are placed only at least this far from every coastal point, m (default
    /// 0.5Δx).
    pub min_coast_distance_m: Option<f64>,
}

impl Default for DomainConfig {
    fn default() -> Self {
        Self {
            kind: DomainKind::None,
            xmin_m: 0.0,
            xmax_m: 0.0,
            ymin_m: 0.0,
            ymax_m: 0.0,
            coast_spacing_m: None,
            coast_area_m2: None,
            stress_offset_m: None,
            merge_distance_m: None,
            coastline: "builtin:ne110m".into(),
            region_lonlat: vec![],
            open_boundaries: vec![],
            min_coast_distance_m: None,
        }
    }
}

/// Initial ice fields.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum IceInit {
    /// Uniform thickness and compactness.
    Uniform {
        /// Mean thickness, m.
        h_m: f64,
        /// Compactness, 0–1.
        a: f64,
    },
    /// Hunke (2001) / CICE `box2001`: A rising linearly from `a_floor` at the west wall to 1 at
    /// the east wall, ice `thickness_m` thick where present (mean thickness h = thickness·A).
    Box2001 {
        /// Ice thickness where present, m (CICE: 2 m).
        thickness_m: f64,
        /// Smallest compactness, so that every cell carries ice.
        a_floor: f64,
    },
    /// Mehlmann et al. (2021): A = 1, h = 0.3 + 0.005[sin(6e−5 x) + sin(3e−5 y)] m.
    Mehlmann2021,
    /// Mean thickness from a plane-grid field `h` (`builtin:icesat-fm`, the ICESat Feb–Mar
    /// climatology, or a CSV from `sphice prep icesat`), uniform compactness. Where the field is
    /// missing or below 5 cm, the mean of the positive nodes within two grid spacings is used,
    /// else `fallback_h_m`.
    Gridded {
        /// The thickness grid.
        file: String,
        /// Thickness where the grid has none nearby, m.
        fallback_h_m: f64,
        /// Compactness: everywhere, or where `a_file` has no value.
        a: f64,
        /// Initial compactness from a lat/lon NetCDF field (ERA5 `siconc`, a satellite
        /// concentration regridded to lat/lon), the record nearest `time.start`, units 1 or %.
        /// The mean thickness is then A times the thickness of `file`, which is that of the ice.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        a_file: Option<String>,
        /// Compactness variable of `a_file` (default `siconc`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        a_var: Option<String>,
    },
}

impl Default for IceInit {
    fn default() -> Self {
        IceInit::Uniform { h_m: 2.5, a: 1.0 }
    }
}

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
    /// (SPEC §7.2). Units come from each variable's `units` attribute. The field is resampled every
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

/// Time discretisation of the divergence terms of eqs (10)–(11) (SPEC §6 **[DEC]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DivergenceUpdate {
    /// Exact over the sub-step with D frozen: h, A ← ·e^{−Dδt}, a ← a e^{Dδt}. Conserves a·h
    /// and a·A to rounding (this project's default).
    #[default]
    Exponential,
    /// The spec's forward Euler for h and A (h ← h(1 − Dδt)) with a ← a e^{Dδt}; loses
    /// O((Dδt)²) of volume per sub-step.
    Euler,
}

/// Settings of the ice-state update between RKF45 sub-steps and of the thermodynamics.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ThermoConfig {
    /// Time discretisation of −hD, −AD and aD.
    pub divergence_update: DivergenceUpdate,
    /// Thermodynamic sources S_h, S_A (eqs 12–13).
    pub sources: ThermoSources,
    /// Growth-rate table f(h, month), cm/day: `builtin:placeholder` (SPEC §6.2, not the
    /// Thorndike et al. 1975 values) or a CSV of the same layout.
    pub growth_table: String,
    /// Hibler's lead-closing thickness h_lead of eq 13, m (0.5).
    pub h_lead_m: f64,
    /// Between months the table is a step function (`step`, default) or linear between
    /// mid-month values (`linear`).
    pub month_interpolation: MonthInterpolation,
}

impl Default for ThermoConfig {
    fn default() -> Self {
        Self {
            divergence_update: DivergenceUpdate::default(),
            sources: ThermoSources::default(),
            growth_table: "builtin:placeholder".into(),
            h_lead_m: 0.5,
            month_interpolation: MonthInterpolation::default(),
        }
    }
}

/// The cell lifecycle (SPEC §9).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CellsConfig {
    /// A cell with h at or below this has lost its ice and is removed, m **[DEC]** 1e-3.
    pub remove_h_m: f64,
    /// A cell with A at or below this has lost its ice and is removed **[DEC]** 1e-3.
    pub remove_a: f64,
    /// Merge pairs of cells closer than `domain.merge_distance_m` (0.4Δx) once per full step.
    pub merge: bool,
    /// How a merged cell's state is made.
    pub merge_rule: MergeRule,
    /// Create new cells at the initial lattice sites farther than `create_distance_m` from
    /// every cell and coastal point, where open water freezes (f(0) > 0; needs a thermodynamics
    /// law with a growth rate).
    pub create: bool,
    /// Distance to the nearest cell or coastal point beyond which a site gets a new cell, m
    /// **[DEC]** (default 0.75Δx).
    pub create_distance_m: Option<f64>,
    /// A site gets a new cell only where the SPH number density Σ Δx² W(r_k) of the cells (and
    /// Σ a_c W of the coastal points) is at most this **[DEC]** (default 0.9; the initial
    /// lattice sums to about 1, and 1.1 or more is SPEC §9's distance rule alone). A sheared,
    /// disordered pack at the initial density has gaps wider than 0.75Δx; filling them drives
    /// the cell count up without bound. At L = 1.5Δx a cleared 3 × 3 block scores about 0.26 at
    /// its centre and 0.54 at its corners, one cell pushed 0.8Δx off its site leaves 0.97, and
    /// a pack thinned to a spacing s scores (Δx/s)², so creation keeps the density near 0.9.
    pub create_max_density: f64,
    /// Mean thickness of a new cell, m (Table 1 h_0: 0.1).
    pub h_new_m: f64,
    /// Compactness of a new cell **[DEC]** 1 (option h_new/h_lead = 0.2).
    pub a_new: f64,
    /// How cell areas are kept (SPEC §8.5).
    pub areas: AreaUpdate,
}

/// How cell areas are kept (SPEC §8.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AreaUpdate {
    /// By the divergence alone, da/dt = aD (the default until the Voronoi reset is measured).
    #[default]
    Divergence,
    /// Reset every full step to the Voronoi polygon of each cell among all generators (cells
    /// and coastal points), clipped to the domain and capped at 2Δx²; h and A are kept (the
    /// paper's literal reading).
    Voronoi,
    /// The Voronoi reset, with h and A rescaled so a·h and a·A are kept.
    VoronoiConserving,
}

impl Default for CellsConfig {
    fn default() -> Self {
        Self {
            remove_h_m: 1e-3,
            remove_a: 1e-3,
            merge: true,
            merge_rule: MergeRule::default(),
            create: true,
            create_distance_m: None,
            create_max_density: 0.9,
            h_new_m: 0.1,
            a_new: 1.0,
            areas: AreaUpdate::default(),
        }
    }
}

/// The state of a merged cell (SPEC §9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MergeRule {
    /// Area-weighted position, h and A, volume-weighted (a·h) velocity, a = a₁ + a₂: conserves
    /// area, volume, ice area and momentum (SPEC's recommended option).
    #[default]
    Conserving,
    /// The paper's literal arithmetic means of position, velocity, h and A, a = a₁ + a₂
    /// (does not conserve volume when the areas differ).
    Mean,
}

/// Which thermodynamic sources drive h and A.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThermoSources {
    /// None: h and A change only by divergence (the default until the cell lifecycle, which
    /// removes melted cells and makes new ones, is in place).
    #[default]
    None,
    /// Hibler (1979) sources from the growth-rate table `growth_table` (the paper's choice).
    GrowthTable,
    /// Hibler sources from a zero-layer conduction law driven by the buoys' 2-m air
    /// temperature (`iTa_2m` of `forcing.buoys`, analysed every 12 h), with SPEC §6.2's
    /// constants and monthly melt.
    AirTemperature,
}

/// How the monthly growth table is read between months.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MonthInterpolation {
    /// The calendar month's column (SPEC §6.2 [DEC]).
    #[default]
    Step,
    /// Linear between mid-month values.
    Linear,
}

/// Output settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Write `trajectories.nc`.
    pub trajectories: bool,
    /// Also write `grid.nc` (SPH to a regular EPSG:3413 grid) at this spacing, m (none: off).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grid_spacing_m: Option<f64>,
    /// Interval of the gridded output, s (a multiple of `time.full_step_s`).
    pub grid_interval_s: f64,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            trajectories: true,
            grid_spacing_m: None,
            grid_interval_s: 86400.0,
        }
    }
}

impl Config {
    /// Read a TOML file, apply `--set key=value` overrides, deserialize, resolve and validate.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Config> {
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
        fill(&mut self.sph.length_scale_m, 1.5 * dx);
        fill(&mut self.sph.smoothing_length_m, dx);
        let l = self.sph.length_scale_m.expect("just filled");
        fill(&mut self.sph.advect_length_m, l);
        fill(&mut self.domain.coast_spacing_m, 0.25 * dx);
        fill(&mut self.domain.coast_area_m2, 0.25 * dx * dx);
        fill(&mut self.domain.stress_offset_m, 0.25 * dx);
        fill(&mut self.domain.merge_distance_m, 0.4 * dx);
        fill(&mut self.domain.min_coast_distance_m, 0.5 * dx);
        fill(&mut self.physics.coast_force_length_m, 0.25 * dx);
        fill(&mut self.physics.coast_force_rmin_m, 0.025 * dx);
        fill(&mut self.physics.coast_force_rcut_m, 2.0 * dx);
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

    /// Check ranges and consistency; errors name the key and what was expected.
    pub fn validate(&self) -> Result<()> {
        fn positive(key: &str, v: f64) -> Result<()> {
            if !(v.is_finite() && v > 0.0) {
                bail!("config key `{key}` must be a positive number, got {v}");
            }
            Ok(())
        }
        fn nonneg(key: &str, v: f64) -> Result<()> {
            if !(v.is_finite() && v >= 0.0) {
                bail!("config key `{key}` must be a non-negative number, got {v}");
            }
            Ok(())
        }
        let t = &self.time;
        positive("time.full_step_s", t.full_step_s)?;
        positive("time.tol_position_m", t.tol_position_m)?;
        positive("time.tol_velocity_ms", t.tol_velocity_ms)?;
        positive("time.initial_substep_s", t.initial_substep_s)?;
        positive("time.min_substep_s", t.min_substep_s)?;
        positive("time.neighbour_refresh_s", t.neighbour_refresh_s)?;
        if t.max_substeps == 0 {
            bail!("config key `time.max_substeps` must be at least 1");
        }
        if t.integrator == IntegratorKind::Rkc && t.step_control != StepControl::Elementary {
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
        nonneg("physics.cw", p.cw)?;
        nonneg("physics.p_star", p.p_star)?;
        positive("physics.ellipse_e", p.ellipse_e)?;
        nonneg("physics.strength_c", p.strength_c)?;
        positive("physics.rho_ice", p.rho_ice)?;
        positive("physics.rho_air", p.rho_air)?;
        positive("physics.rho_water", p.rho_water)?;
        positive("physics.zeta_max_factor_s", p.zeta_max_factor_s)?;
        positive("physics.delta_min", p.delta_min)?;
        nonneg("physics.zeta_min", p.zeta_min)?;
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
        let opt = |k: &str, v: Option<f64>| positive(k, v.unwrap_or(f64::NAN));
        opt("physics.coast_force_length_m", p.coast_force_length_m)?;
        opt("physics.coast_force_rmin_m", p.coast_force_rmin_m)?;
        opt("physics.coast_force_rcut_m", p.coast_force_rcut_m)?;
        let s = &self.sph;
        opt("sph.length_scale_m", s.length_scale_m)?;
        opt("sph.smoothing_length_m", s.smoothing_length_m)?;
        opt("sph.advect_length_m", s.advect_length_m)?;
        if s.neighbours < 3 {
            bail!(
                "config key `sph.neighbours` must be at least 3, got {}",
                s.neighbours
            );
        }
        let g = &self.grid;
        positive("grid.dx_m", g.dx_m)?;
        if g.nx == 0 || g.ny == 0 {
            bail!("config keys `grid.nx` and `grid.ny` must be at least 1");
        }
        let d = &self.domain;
        opt("domain.coast_spacing_m", d.coast_spacing_m)?;
        opt("domain.coast_area_m2", d.coast_area_m2)?;
        opt("domain.stress_offset_m", d.stress_offset_m)?;
        opt("domain.merge_distance_m", d.merge_distance_m)?;
        opt("cells.create_distance_m", self.cells.create_distance_m)?;
        opt("watchdog.min_substep_s", self.watchdog.min_substep_s)?;
        positive("watchdog.max_speed_ms", self.watchdog.max_speed_ms)?;
        let a = &self.assimilate;
        positive("assimilate.length_scale_m", a.length_scale_m)?;
        positive("assimilate.timescale_s", a.timescale_s)?;
        positive("assimilate.window_s", a.window_s)?;
        positive("assimilate.max_age_s", a.max_age_s)?;
        positive("assimilate.max_interval_s", a.max_interval_s)?;
        positive("assimilate.max_speed_ms", a.max_speed_ms)?;
        nonneg("assimilate.coast_taper_m", a.coast_taper_m)?;
        if a.mode == AssimilateMode::Position && a.window_s < self.time.full_step_s {
            bail!(
                "config key `assimilate.window_s` = {} s is shorter than the full step `time.full_step_s` = {} s: \
                 the misfit, measured once per full step, would be over-corrected and grow (use at least one full step)",
                a.window_s,
                self.time.full_step_s
            );
        }
        if !(0.0..1.0).contains(&a.withhold_fraction) {
            bail!(
                "config key `assimilate.withhold_fraction` must be in [0, 1), got {}",
                a.withhold_fraction
            );
        }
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
            opt("domain.min_coast_distance_m", d.min_coast_distance_m)?;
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
        positive("thermo.h_lead_m", self.thermo.h_lead_m)?;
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
            let needs_box = matches!(
                f,
                VectorFieldConfig::Box2001 { .. } | VectorFieldConfig::Mehlmann2021
            );
            if needs_box && d.kind != DomainKind::Box {
                bail!(
                    "config section `{name}`: this field is defined over the domain box, so `domain.kind` must be \"box\""
                );
            }
            if let VectorFieldConfig::Box2001 { period_days } = f {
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
            } = f
            {
                if file.is_empty() {
                    bail!("config key `{name}.file` must name a NetCDF file");
                }
                if self.geo.projection != ProjectionKind::PolarStereographic {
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
            } = f
            {
                if name != "wind" {
                    bail!("config section `{name}`: kind \"iabp-slp\" is a wind forcing");
                }
                if self.geo.projection != ProjectionKind::PolarStereographic {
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
        }
        Ok(())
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

    /// Shorten (or lengthen) the run to `days` days from the start.
    pub fn set_days(&mut self, days: f64) -> Result<()> {
        if !(days.is_finite() && (0.0..=1e6).contains(&days)) {
            bail!("--days must be a number from 0 to 1e6, got {days}");
        }
        let end = self.start() + chrono::Duration::milliseconds((days * DAY_S * 1000.0) as i64);
        self.time.end = format_time(end);
        Ok(())
    }

    /// The resolved configuration as TOML text.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string_pretty(self).context("cannot serialise the configuration")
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

/// Merge `over` into `base`: tables merge key by key (recursively), except that a table whose
/// `kind` differs from the base's replaces it whole (a wind of another kind keeps none of the
/// old one's keys); every other value, arrays included, replaces the base's.
pub fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o))
                if o.get("kind").is_none_or(|kind| b.get("kind") == Some(kind)) =>
            {
                merge_tables(b, o)
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Apply one `key=value` override to a TOML table. The value is parsed as a TOML value
/// (number, boolean, string, array); a bare word that is not valid TOML is taken as a string.
pub fn apply_override(table: &mut toml::Table, spec: &str) -> Result<()> {
    let (key, raw) = spec
        .split_once('=')
        .with_context(|| format!("--set `{spec}`: expected key=value, e.g. physics.cg=0.0018"))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() {
        bail!("--set `{spec}`: empty key");
    }
    let value: toml::Value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed key v"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    for part in &parts[..parts.len() - 1] {
        let entry = cur
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry
            .as_table_mut()
            .with_context(|| format!("--set `{spec}`: `{part}` is not a table"))?;
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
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

    #[test]
    fn empty_config_has_table1_defaults() {
        let c = Config::from_toml_str("", &[]).unwrap();
        assert_eq!(c.physics.cg, 0.0012);
        assert_eq!(c.physics.cw, 0.0055);
        assert_eq!(c.physics.wind_turning_deg, 30.0);
        assert_eq!(c.physics.water_turning_deg, 25.0);
        assert_eq!(c.physics.p_star, 5000.0);
        assert_eq!(c.physics.ellipse_e, 2.0);
        assert_eq!(c.sph.neighbours, 20);
        assert_eq!(c.length_scale(), 150e3);
        assert_eq!(c.smoothing_length(), 100e3);
        assert_eq!(c.domain.coast_spacing_m, Some(25e3));
        assert_eq!(c.domain.merge_distance_m, Some(40e3));
        assert_eq!(c.domain.coast_area_m2, Some(2.5e9), "2500 km² (SPEC §1.2)");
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
        let e = Config::load(Path::new("/nonexistent/sphice.toml"), &[]).unwrap_err();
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
