//! The `[sph]` section: the kernel convention, length scales, smoothing and the choices of the
//! stress-point sums (docs/model.md §2–§4).

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

use crate::base::check::resolved;

/// Interpolation of h and A to the stress points (docs/model.md §4.1 step 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StressInterpolation {
    /// The un-normalised eq-2 sum Σ a W f (docs/model.md §4.1, literally). Over the 20 neighbours at L = 1.5Δx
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

/// Kernel convention (docs/model.md §2.1 **[choice]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum KernelKind {
    /// W = exp(−r²/L²)/(πL²) (Monaghan 1992; 1/e radius = L).
    #[default]
    Gaussian,
    /// W = exp(−r²/2L²)/(2πL²) (L = standard deviation).
    GaussianStd,
}

/// Reference velocity in the strain-rate sums at stress points (docs/model.md §2.3 **[choice]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum StressRefKind {
    /// f_ref = velocity of the parent cell.
    #[default]
    Parent,
    /// f_ref = SPH-interpolated velocity at the stress point.
    Interpolated,
}

/// The advecting velocity û of eqs (6)–(7) (docs/model.md §4.2 **[choice]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum AdvectKind {
    /// Shepard-normalised SPH smooth over the cell's neighbours, coastal points included.
    #[default]
    Sph,
    /// The cell's own velocity.
    Own,
}

/// The discretisation of strain rates, stress divergence and continuity (docs/model.md §4, §13).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// The paper's sums: Gaussian kernel over the 20 nearest neighbours, strain rates at four
    /// stress points around each cell, the coastal points as thick ice at rest, the SPH
    /// advecting velocity (docs/model.md §2–§4). The keys `stress_interpolation`,
    /// `gradient_correction`, `stress_ref`, `advect`, `advect_length_m` and `advect_coast`
    /// belong to it.
    LindsayStern,
    /// The consistent operator pair (docs/model.md §13): Wendland C2 kernel over every
    /// particle within `support_m`, corrected strain rates at the cells and the stress force
    /// as their exact negative adjoint (momentum-conserving and dissipative), continuity with
    /// the same divergence, and boundary particles on land (`wall`) that hold the ice without
    /// pushing it. The default: it passes the physical tests the paper's sums fail
    /// (docs/model.md §13.9).
    #[default]
    Consistent,
}

/// How the boundary particles of the consistent scheme move (docs/model.md §13.4).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WallKind {
    /// At rest: the ice sticks to the coast (u = 0 on land, as Eulerian VP models have it).
    #[default]
    NoSlip,
    /// The tangential part of the nearby ice's mean velocity: no flux through the coast and
    /// no tangential drag on the ice.
    FreeSlip,
}

/// The consistent scheme's strain-rate operator at the cells (docs/model.md §13.9).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GradientKind {
    /// The corrected Wendland kernel sums over the support ([`super::ConsistentOperator`]).
    #[default]
    Kernel,
    /// The boundary integral over each cell's Voronoi polygon among cells and boundary
    /// particles ([`super::VoronoiOperator`]): a uniform stress puts no force on any cell
    /// the polygons close around, however irregular the cells.
    Voronoi,
}

/// When a cell touches a coast under the Voronoi gradient (docs/model.md §13.8).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WallContact {
    /// Within the polygons' clip radius r_s/2 of it.
    #[default]
    Clip,
    /// When its image is no farther than 1.05 times its spacing: when its ice reaches the
    /// coast. The ridging ramp is within 2.3 %, but a cell moved off a coast by more than 5 %
    /// of its spacing lets go of it, so a jittered pack in a box is not held.
    Spacing,
}

/// SPH operator settings (docs/model.md §2).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SphConfig {
    /// The discretisation (docs/model.md §13 **[choice]**).
    pub scheme: Scheme,
    /// Support radius of the consistent scheme's Wendland kernel, m (default 2.5Δx).
    pub support_m: Option<f64>,
    /// How the consistent scheme's boundary particles move.
    pub wall: WallKind,
    /// The consistent scheme's strain-rate operator **[choice]** (resolved: `"voronoi"` with
    /// the consistent scheme, `"kernel"` with the paper's, which reads neither).
    pub gradient: Option<GradientKind>,
    /// When a cell touches a coast under the Voronoi gradient **[choice]** (resolved:
    /// `"spacing"` with the consistent scheme, `"clip"` with the paper's).
    pub wall_contact: Option<WallContact>,
    /// The consistent scheme's hourglass control c: the pairwise damping, at c times the
    /// local shear viscosity, of the velocity differences the gradients do not explain
    /// (docs/model.md §13.3) **[choice]** 1.
    pub hourglass: f64,
    /// Kernel convention.
    pub kernel: KernelKind,
    /// SPH length scale L for strain rates and interpolation, m (Table 1: 150 km; default 1.5Δx).
    pub length_scale_m: Option<f64>,
    /// Smoothing length scale L_smth, m (Table 1: 100 km; default Δx).
    pub smoothing_length_m: Option<f64>,
    /// Smooth velocities once per full step (false = the "L_smth none" row of Table 2; default
    /// true with the paper's scheme, false with the consistent one, whose stress dissipates).
    pub smooth_velocity: Option<bool>,
    /// Smooth h and A once per full step (default as `smooth_velocity`).
    pub smooth_ice: Option<bool>,
    /// Number of neighbours (Table 1: 20).
    pub neighbours: usize,
    /// Shepard-normalise the velocity smoothing sums **[choice]** false.
    pub shepard: bool,
    /// How h and A are interpolated to the stress points **[choice]**.
    pub stress_interpolation: StressInterpolation,
    /// Replace ∇W by M⁻¹∇W in gradient sums **[choice]** false.
    pub gradient_correction: bool,
    /// Reference velocity at stress points.
    pub stress_ref: StressRefKind,
    /// Advecting velocity.
    pub advect: AdvectKind,
    /// Length scale of the SPH advecting velocity û, m **[choice]** (default L).
    pub advect_length_m: Option<f64>,
    /// Include coastal points (u = 0) in û **[choice]** true.
    pub advect_coast: bool,
    /// How h and A are smoothed **[choice]** Shepard.
    pub ice_smoothing: IceSmoothing,
    /// The key `ice_smoothing` replaced (true: `shepard`, false: `literal`); read from older
    /// `config.toml` files and checkpoints, never written.
    #[serde(skip_serializing)]
    pub smooth_ice_shepard: Option<bool>,
}

/// The smoothing of h and A once per full step (docs/model.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IceSmoothing {
    /// Shepard-normalised Σ a W f / Σ a W over the cells **[choice]**. It does not conserve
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
            scheme: Scheme::default(),
            support_m: None,
            wall: WallKind::default(),
            gradient: None,
            wall_contact: None,
            hourglass: 1.0,
            kernel: KernelKind::Gaussian,
            length_scale_m: None,
            smoothing_length_m: None,
            smooth_velocity: None,
            smooth_ice: None,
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

impl SphConfig {
    /// The consistent scheme's strain-rate operator (resolved).
    pub fn gradient(&self) -> GradientKind {
        self.gradient.expect("resolved")
    }

    /// The Voronoi gradient's contact rule (resolved).
    pub fn wall_contact(&self) -> WallContact {
        self.wall_contact.expect("resolved")
    }

    /// Whether velocities are smoothed once per full step (resolved).
    pub fn smooths_velocity(&self) -> bool {
        self.smooth_velocity.expect("resolved")
    }

    /// Whether h and A are smoothed once per full step (resolved).
    pub fn smooths_ice(&self) -> bool {
        self.smooth_ice.expect("resolved")
    }

    /// Check the resolved lengths and the neighbour count; errors name the key.
    pub fn check(&self) -> Result<()> {
        resolved("sph.length_scale_m", self.length_scale_m)?;
        resolved("sph.smoothing_length_m", self.smoothing_length_m)?;
        resolved("sph.advect_length_m", self.advect_length_m)?;
        resolved("sph.support_m", self.support_m)?;
        if !(self.hourglass.is_finite() && self.hourglass >= 0.0) {
            bail!(
                "config key `sph.hourglass` must be a finite number ≥ 0, got {}",
                self.hourglass
            );
        }
        for (key, v) in [
            ("smooth_velocity", self.smooth_velocity),
            ("smooth_ice", self.smooth_ice),
        ] {
            if v.is_none() {
                bail!("config key `sph.{key}` was not resolved");
            }
        }
        if self.neighbours < 3 {
            bail!(
                "config key `sph.neighbours` must be at least 3, got {}",
                self.neighbours
            );
        }
        Ok(())
    }
}
