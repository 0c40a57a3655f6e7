//! The momentum balance of every cell (docs/model.md §4–§5, eqs 6–9): advecting velocity, the four-point
//! stress-gradient scheme, air and water stress with turning angles, Coriolis and the coastal
//! force; and the [`CellSystem`] that hands the cell ODEs to the RKF45 integrator, updating
//! h, A and area after each accepted sub-step (eqs 10–11).

mod consistent;
mod energy;
mod implicit;

use rayon::prelude::*;

pub use consistent::{BlockMatrix, Consistent, Evaluated, Frame, Geometry};
pub use energy::EnergyBudget;
pub use implicit::ImplicitSettings;

use crate::cells::Cells;
use crate::config::{
    AdvectKind, CoastDistanceKind, Config, CoriolisKind, DivergenceUpdate, StressInterpolation,
    StressRefKind,
};
use crate::forcing::VectorField;
use crate::geo::projection::CoriolisTable;
use crate::geo::{Basin, Projection};
use crate::integrate::OdeSystem;
use crate::integrate::ros2::Block2;
use crate::rheology::{Rheology, StrainRate, Stress};
use crate::sph::{
    Gaussian, Include, Kernel, NearestPoint, NeighbourLists, Points, apply_correction,
};
use crate::thermo::{Thermodynamics, advance_ice};

/// Constants of the momentum balance, resolved from the configuration.
#[derive(Debug, Clone)]
pub struct MomentumParams {
    /// ρ_a C_g, kg/m³.
    pub air_drag: f64,
    /// ρ_w C_w, kg/m³.
    pub water_drag: f64,
    /// (cos α, sin α) of the wind turning angle.
    pub wind_turn: (f64, f64),
    /// (cos β, sin β) of the water turning angle.
    pub water_turn: (f64, f64),
    /// Ice density, kg/m³.
    pub rho_ice: f64,
    /// Thin-ice floor of h in 1/(ρ_i h), m.
    pub h_min: f64,
    /// Constant f, if the configuration asks for one.
    pub f_constant: Option<f64>,
    /// Coastal force F_coast, N/m².
    pub coast_force: f64,
    /// L_coast, m.
    pub coast_length: f64,
    /// Smallest R, m.
    pub coast_rmin: f64,
    /// Largest R with a force, m.
    pub coast_rcut: f64,
    /// Distance to the coast for the force.
    pub coast_distance: CoastDistanceKind,
    /// The area the air and water stresses act on.
    pub drag_area: DragArea,
    /// How the water drag depends on the thickness, and its reference thickness, m.
    pub water_law: (crate::forcing::WaterDragLaw, f64),
    /// Stress-point offset d, m.
    pub stress_offset: f64,
    /// Reference velocity at stress points.
    pub stress_ref: StressRefKind,
    /// Advecting velocity.
    pub advect: AdvectKind,
    /// Shepard-normalise the interpolation of h, A to stress points.
    pub stress_interpolation: StressInterpolation,
    /// Gradient correction in the strain-rate sums.
    pub gradient_correction: bool,
    /// Thickness of coastal points, m.
    pub coast_h: f64,
    /// Compactness of coastal points.
    pub coast_a: f64,
    /// Area of coastal points, m².
    pub coast_area: f64,
    /// Coastal point spacing, m.
    pub coast_spacing: f64,
    /// The coastal force's value at R_cut, subtracted so it falls to zero there: zero with the
    /// paper's scheme, F (L_coast/R_cut)² with the consistent one (a penetration force only).
    pub coast_floor: f64,
}

impl MomentumParams {
    /// The coastal force's magnitude F (L_coast/r)² less the floor at R_cut, N/m².
    fn coast_magnitude(&self, r: f64) -> f64 {
        self.coast_force * (self.coast_length / r).powi(2) - self.coast_floor
    }

    /// From a resolved configuration.
    pub fn from_config(cfg: &Config) -> Self {
        let p = &cfg.physics;
        let turn = |deg: f64| {
            let (s, c) = deg.to_radians().sin_cos();
            (c, s)
        };
        let spacing = cfg.domain.coast_spacing_m.expect("resolved");
        let (air_drag, wind_turning_deg) = cfg.wind_stress();
        MomentumParams {
            air_drag: p.rho_air * air_drag,
            water_drag: p.rho_water * p.cw,
            wind_turn: turn(wind_turning_deg),
            water_turn: turn(p.water_turning_deg),
            rho_ice: p.rho_ice,
            h_min: p.h_min_m,
            f_constant: (p.coriolis == CoriolisKind::Constant).then_some(p.coriolis_f),
            coast_force: p.coast_force_n_m2,
            coast_length: p.coast_force_length_m.expect("resolved"),
            coast_rmin: p.coast_force_rmin_m.expect("resolved"),
            coast_rcut: p.coast_force_rcut_m.expect("resolved"),
            coast_distance: p.coast_distance,
            drag_area: p.drag_area.expect("resolved"),
            water_law: (p.water_drag_law, p.water_drag_h_ref_m),
            stress_offset: cfg.domain.stress_offset_m.expect("resolved"),
            stress_ref: cfg.sph.stress_ref,
            advect: cfg.sph.advect,
            stress_interpolation: cfg.sph.stress_interpolation,
            gradient_correction: cfg.sph.gradient_correction,
            coast_h: p.coast_h_m,
            coast_a: p.coast_a,
            coast_area: cfg.domain.coast_area_m2.expect("resolved"),
            coast_spacing: spacing,
            coast_floor: match cfg.sph.scheme {
                crate::config::Scheme::LindsayStern => 0.0,
                crate::config::Scheme::Consistent => {
                    p.coast_force_n_m2
                        * (p.coast_force_length_m.expect("resolved")
                            / p.coast_force_rcut_m.expect("resolved"))
                        .powi(2)
                }
            },
        }
    }
}

pub use crate::forcing::DragArea;

/// Air stress τ_a = ρ_a C_g |U_g| R(α) U_g, N/m².
pub fn air_stress(p: &MomentumParams, ug: [f64; 2]) -> [f64; 2] {
    // √(x² + y²), not hypot: the components are O(1–100) m/s, and hypot's overflow guard
    // cost 5 % of the run
    let s = p.air_drag * (ug[0] * ug[0] + ug[1] * ug[1]).sqrt();
    let (c, sn) = p.wind_turn;
    [s * (ug[0] * c - ug[1] * sn), s * (ug[0] * sn + ug[1] * c)]
}

/// Water stress τ_w = ρ_w C_w |U_w − u| R(β) (U_w − u), N/m².
pub fn water_stress(p: &MomentumParams, uw: [f64; 2], u: [f64; 2]) -> [f64; 2] {
    let du = [uw[0] - u[0], uw[1] - u[1]];
    let s = p.water_drag * (du[0] * du[0] + du[1] * du[1]).sqrt();
    let (c, sn) = p.water_turn;
    [s * (du[0] * c - du[1] * sn), s * (du[0] * sn + du[1] * c)]
}

impl MomentumParams {
    /// The factor on the water stress of a cell with mean thickness `h` and compactness `a`:
    /// the drag area's and the drag law's.
    pub fn water_weight(&self, h: f64, a: f64) -> f64 {
        let (law, h_ref) = self.water_law;
        self.drag_area.weight(a) * law.factor(h, h_ref)
    }
}

/// Everything the right-hand side needs that does not change within a full step.
pub struct Dynamics {
    /// Momentum constants.
    pub params: MomentumParams,
    /// Kernel of length L for strain rates, interpolation and û.
    pub kernel: Gaussian,
    /// The constitutive law.
    pub rheology: Box<dyn Rheology>,
    /// Geostrophic wind.
    pub wind: Box<dyn VectorField>,
    /// Ocean current.
    pub ocean: Box<dyn VectorField>,
    /// Thermodynamic sources.
    pub thermo: Box<dyn Thermodynamics>,
    /// The basin and its coastal points.
    pub basin: Basin,
    /// Map projection (for f = 2Ω sin φ).
    pub projection: Projection,
    /// Kernel of the advecting velocity û.
    pub advect_kernel: Gaussian,
    /// Whether coastal points enter û.
    pub advect_coast: bool,
    /// Time discretisation of the divergence terms of h, A and area.
    pub divergence_update: DivergenceUpdate,
    /// The consistent scheme's kernel and boundary particles (`sph.scheme = "consistent"`,
    /// docs/model.md §13); `None` with the paper's scheme.
    pub consistent: Option<Consistent>,
    /// The implicit solve's settings (`time.integrator = "implicit"`).
    pub implicit: ImplicitSettings,
    /// Whether [`CellSystem::local_jacobian`] adds each cell's stress self-coupling
    /// ([`Dynamics::stress_self_jacobian`]) to the water drag (`time.ros2_jacobian`).
    pub implicit_stress: bool,
    coriolis: CoriolisTable,
    coast_index: NearestPoint,
    coast_prev: Vec<u32>,
    /// Half the longest coastline segment, m: the polyline distance is at least the distance
    /// to the nearest coastal point minus this.
    coast_half_segment: f64,
    /// The coastal points' stencil factors (they do not move); `None` when any is out of
    /// range (then no generator gets factors).
    coast_stencil: Option<Vec<[f64; 2]>>,
    /// exp(c d²) of the kernel when the SPH advecting velocity uses the same kernel: its
    /// weights then come out of the stress stencil's loop ([`Gaussian::centre_factor`]).
    fused_advect: Option<f64>,
}

/// The stress stencil's [`Gaussian::stencil_factor`]s of x and y at every point, or `None`
/// when any point is out of the factors' range.
fn stencil_factors(k: &Gaussian, d: f64, x: &[f64], y: &[f64]) -> Option<Vec<[f64; 2]>> {
    x.iter()
        .zip(y)
        .map(|(&x, &y)| Some([k.stencil_factor(d, x)?, k.stencil_factor(d, y)?]))
        .collect()
}

/// Diagnostic terms of the momentum balance of one cell, N/m² (for tests and output).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Terms {
    /// Internal stress divergence ∇·σ.
    pub stress_div: [f64; 2],
    /// Air stress.
    pub air: [f64; 2],
    /// Water stress.
    pub water: [f64; 2],
    /// Coastal force.
    pub coast: [f64; 2],
    /// Advecting velocity û, m/s.
    pub advect: [f64; 2],
    /// Coriolis parameter, 1/s.
    pub f: f64,
}

/// SPH sums at one stress point: Σ aW h, Σ aW A, Σ aW, Σ aW u, Σ aW v, Σ a u ∇W, Σ a v ∇W,
/// Σ a ∇W and the gradient-correction matrix.
#[derive(Debug, Clone, Copy, Default)]
struct StressPointSums {
    h: f64,
    conc: f64,
    w: f64,
    /// First and second weighted moments of the offsets r_k − q: Σ aW e, Σ aW e eᵀ.
    me: [f64; 2],
    mee: [f64; 3],
    /// Σ aW h e, Σ aW A e.
    he: [f64; 2],
    ae: [f64; 2],
    wu: f64,
    wv: f64,
    gu: [f64; 2],
    gv: [f64; 2],
    g1: [f64; 2],
    m: [f64; 4],
}

/// Which of the [`StressPointSums`] a configuration reads: the others are not accumulated.
#[derive(Debug, Clone, Copy)]
struct SumsWanted {
    /// The gradient-correction matrix `m`.
    correct: bool,
    /// The moments `me`, `mee`, `he`, `ae` of the linear fit.
    linear: bool,
    /// Σ aW u, Σ aW v of the interpolated reference velocity (`wu`, `wv`).
    velocity: bool,
}

impl StressPointSums {
    /// Add generator `k` with kernel value `w`, gradient factor `gr` and offset (dx, dy) = q − r_k.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn add(&mut self, w: f64, gr: f64, dx: f64, dy: f64, k: usize, pts: &Points, want: SumsWanted) {
        let a = pts.area[k];
        let wa = a * w;
        self.h += wa * pts.h[k];
        self.conc += wa * pts.conc[k];
        self.w += wa;
        if want.linear {
            let (ex, ey) = (-dx, -dy);
            self.me[0] += wa * ex;
            self.me[1] += wa * ey;
            self.mee[0] += wa * ex * ex;
            self.mee[1] += wa * ex * ey;
            self.mee[2] += wa * ey * ey;
            self.he[0] += wa * pts.h[k] * ex;
            self.he[1] += wa * pts.h[k] * ey;
            self.ae[0] += wa * pts.conc[k] * ex;
            self.ae[1] += wa * pts.conc[k] * ey;
        }
        if want.velocity {
            self.wu += wa * pts.u[k];
            self.wv += wa * pts.v[k];
        }
        let ga = a * gr;
        let (gx, gy) = (ga * dx, ga * dy);
        self.gu[0] += pts.u[k] * gx;
        self.gu[1] += pts.u[k] * gy;
        self.gv[0] += pts.v[k] * gx;
        self.gv[1] += pts.v[k] * gy;
        self.g1[0] += gx;
        self.g1[1] += gy;
        if want.correct {
            self.m[0] -= gx * dx;
            self.m[1] -= gx * dy;
            self.m[2] -= gy * dx;
            self.m[3] -= gy * dy;
        }
    }

    /// h and A at the stress point by weighted linear least squares over the generators:
    /// f(q) = c₀ of the fit f_k ≈ c₀ + c·(r_k − q). Falls back to Shepard when the moment
    /// matrix is near singular. A is clipped to [0, 1] and h to ≥ 0 (a fit may overshoot).
    fn linear_h_a(&self) -> (f64, f64) {
        let (s0, [sx, sy], [sxx, sxy, syy]) = (self.w, self.me, self.mee);
        // c₀ = (F₀ − [Sx Sy] B⁻¹ [Fx Fy]ᵀ) / (S₀ − [Sx Sy] B⁻¹ [Sx Sy]ᵀ), B = [[Sxx Sxy][Sxy Syy]]
        let det = sxx * syy - sxy * sxy;
        let scale = (sxx + syy) * (sxx + syy);
        if det.is_nan() || det <= 1e-9 * scale {
            return (self.h / s0, self.conc / s0);
        }
        let binv = |fx: f64, fy: f64| ((syy * fx - sxy * fy) / det, (sxx * fy - sxy * fx) / det);
        let (gx, gy) = binv(sx, sy);
        let denom = s0 - (sx * gx + sy * gy);
        if denom.is_nan() || denom <= 1e-9 * s0 {
            return (self.h / s0, self.conc / s0);
        }
        let c0 = |f0: f64, fe: [f64; 2]| {
            let (bx, by) = binv(fe[0], fe[1]);
            (f0 - (sx * bx + sy * by)) / denom
        };
        (
            c0(self.h, self.he).max(0.0),
            c0(self.conc, self.ae).clamp(0.0, 1.0),
        )
    }

    /// The stress from these sums, for a parent cell with velocity (ui, vi).
    fn stress(&self, p: &MomentumParams, rheology: &dyn Rheology, ui: f64, vi: f64) -> Stress {
        let (h, a) = match p.stress_interpolation {
            StressInterpolation::Shepard if self.w > 0.0 => (self.h / self.w, self.conc / self.w),
            StressInterpolation::Linear if self.w > 0.0 => self.linear_h_a(),
            _ => (self.h, self.conc),
        };
        let (ur, vr) = match p.stress_ref {
            StressRefKind::Parent => (ui, vi),
            StressRefKind::Interpolated if self.w > 0.0 => (self.wu / self.w, self.wv / self.w),
            StressRefKind::Interpolated => (ui, vi),
        };
        let g1 = self.g1;
        let mut du = [self.gu[0] - ur * g1[0], self.gu[1] - ur * g1[1]];
        let mut dv = [self.gv[0] - vr * g1[0], self.gv[1] - vr * g1[1]];
        if p.gradient_correction {
            du = apply_correction(self.m, du);
            dv = apply_correction(self.m, dv);
        }
        let e = StrainRate {
            xx: du[0],
            yy: dv[1],
            xy: 0.5 * (du[1] + dv[0]),
        };
        rheology.stress(e, h, a.clamp(0.0, 1.0))
    }
}

impl Dynamics {
    /// Assemble the dynamics.
    pub fn new(
        cfg: &Config,
        rheology: Box<dyn Rheology>,
        wind: Box<dyn VectorField>,
        ocean: Box<dyn VectorField>,
        thermo: Box<dyn Thermodynamics>,
        basin: Basin,
    ) -> Self {
        let coast_index = NearestPoint::new(&basin.coast_x, &basin.coast_y);
        let params = MomentumParams::from_config(cfg);
        let kernel = Gaussian::new(cfg.sph.kernel, cfg.length_scale());
        let coast_stencil = stencil_factors(
            &kernel,
            params.stress_offset,
            &basin.coast_x,
            &basin.coast_y,
        );
        let advect_kernel =
            Gaussian::new(cfg.sph.kernel, cfg.sph.advect_length_m.expect("resolved"));
        let fused_advect = (params.advect == AdvectKind::Sph && advect_kernel == kernel)
            .then(|| kernel.centre_factor(params.stress_offset));
        let mut coast_prev = vec![u32::MAX; basin.n_coast()];
        let mut longest: f64 = 0.0;
        for (i, &n) in basin.coast_next.iter().enumerate() {
            if n != u32::MAX {
                coast_prev[n as usize] = i as u32;
                let (dx, dy) = (
                    basin.coast_x[n as usize] - basin.coast_x[i],
                    basin.coast_y[n as usize] - basin.coast_y[i],
                );
                longest = longest.max(dx.hypot(dy));
            }
        }
        let consistent = (cfg.sph.scheme == crate::config::Scheme::Consistent).then(|| {
            Consistent::new(
                cfg.sph.support_m.expect("resolved"),
                cfg.sph.hourglass,
                cfg.sph.wall,
                cfg.sph.gradient(),
                &basin,
                [cfg.grid.x0_m, cfg.grid.y0_m],
                cfg.grid.dx_m,
            )
            .with_contact(cfg.sph.wall_contact())
        });
        Dynamics {
            params,
            kernel,
            rheology,
            wind,
            ocean,
            thermo,
            basin,
            projection: Projection::from_section(&cfg.geo),
            advect_kernel,
            advect_coast: cfg.sph.advect_coast,
            divergence_update: cfg.thermo.divergence_update,
            consistent,
            implicit: ImplicitSettings {
                picard_max: cfg.time.picard_max_iterations,
                picard_tol: cfg.time.picard_tol,
                krylov_tol: cfg.time.krylov_tol,
                krylov_max: cfg.time.krylov_max_iterations,
                motion: cfg.time.implicit_motion,
                anderson_depth: cfg.time.anderson_depth,
                preconditioner: cfg.time.implicit_preconditioner,
                backtracks: cfg.time.picard_backtracks,
                linearisation: cfg.time.implicit_linearisation,
                newton_weight: cfg.time.newton_weight,
            },
            implicit_stress: cfg.time.ros2_jacobian == crate::config::Ros2Jacobian::DragAndStress,
            coriolis: CoriolisTable::new(Projection::from_section(&cfg.geo)),
            coast_index,
            coast_prev,
            coast_half_segment: 0.5 * longest,
            coast_stencil,
            fused_advect,
        }
    }

    /// How far a point may move from (x, y) before it can feel the coastal force, m: the
    /// distance to the nearest coastal point less half the longest coastline segment and the
    /// cut-off R_cut. Negative near the coast; infinite without coastal points. A cell whose
    /// displacement from (x, y) stays below this has exactly zero coastal force (triangle
    /// inequality), so [`Dynamics::derivative`] may skip the nearest-point search.
    pub fn coast_clearance(&self, x: f64, y: f64) -> f64 {
        match self.coast_index.nearest(x, y) {
            None => f64::INFINITY,
            Some((_, r2)) => r2.sqrt() - self.coast_half_segment - self.params.coast_rcut,
        }
    }

    /// Distance to the nearest coastal point, m (infinite without coastal points).
    pub fn coast_point_distance(&self, x: f64, y: f64) -> f64 {
        self.coast_index
            .nearest(x, y)
            .map_or(f64::INFINITY, |(_, r2)| r2.sqrt())
    }

    /// Fill `pts` with all generators: the cells at state `y` (x, y, u, v per cell) with their
    /// h, A, area, then the coastal points.
    pub fn points(&self, cells: &Cells, y: &[f64], pts: &mut Points) {
        let n = cells.len();
        let nc = self.basin.n_coast();
        let p = &self.params;
        pts.n_cells = n;
        for v in [
            &mut pts.x,
            &mut pts.y,
            &mut pts.u,
            &mut pts.v,
            &mut pts.h,
            &mut pts.conc,
            &mut pts.area,
        ] {
            v.clear();
            v.reserve(n + nc);
        }
        for i in 0..n {
            pts.x.push(y[4 * i]);
            pts.y.push(y[4 * i + 1]);
            pts.u.push(y[4 * i + 2]);
            pts.v.push(y[4 * i + 3]);
        }
        pts.h.extend_from_slice(&cells.h);
        pts.conc.extend_from_slice(&cells.conc);
        pts.area.extend_from_slice(&cells.area);
        pts.x.extend_from_slice(&self.basin.coast_x);
        pts.y.extend_from_slice(&self.basin.coast_y);
        pts.u.resize(n + nc, 0.0);
        pts.v.resize(n + nc, 0.0);
        pts.h.resize(n + nc, p.coast_h);
        pts.conc.resize(n + nc, p.coast_a);
        pts.area.resize(n + nc, p.coast_area);
        pts.stencil.clear();
        let cells = stencil_factors(&self.kernel, p.stress_offset, &pts.x[..n], &pts.y[..n]);
        if let (Some(c), Some(coast)) = (cells, &self.coast_stencil) {
            pts.stencil.extend(c);
            pts.stencil.extend_from_slice(coast);
        }
    }

    /// Coriolis parameter at (x, y).
    pub fn f_at(&self, x: f64, y: f64) -> f64 {
        match self.params.f_constant {
            Some(f) => f,
            None => self.coriolis.f(x, y),
        }
    }

    /// Coastal repulsive force F (L_coast/R)² n̂ at (x, y), N/m² (docs/model.md §5).
    ///
    /// With `coast_distance = "polyline"` the force is continuous across the coast: R and n̂
    /// come from the nearest point q of the two segments at the nearest coastal point, and on
    /// the land side of the coast there (behind the segment's outward normal n, or the point's
    /// own normal at a vertex or an open end) the force turns smoothly toward n and grows to
    /// full strength F (L_coast/R_min)²: with the depth behind d = −(r − q)·n and
    /// r = |r − q|, R_eff = r − d and n̂ = ((r − q)(1 − d/r)/r + n d/r), normalised. At d = 0
    /// this is the ordinary force; directly behind q it is full strength along n. (The earlier
    /// rule switched to full strength where the 1:110m land mask began: a jump that pinned a cell
    /// near the end of a clipped coastline at 79°N 105°W to 5-s sub-steps.)
    pub fn coast_force(&self, x: f64, y: f64) -> [f64; 2] {
        let p = &self.params;
        let Some((k, r2)) = self.coast_index.nearest(x, y) else {
            return [0.0, 0.0];
        };
        let (cx, cy) = (self.basin.coast_x[k], self.basin.coast_y[k]);
        let (mut nx, mut ny, mut r) = (x - cx, y - cy, r2.sqrt());
        let mut normal = self.basin.coast_normal[k];
        if p.coast_distance == CoastDistanceKind::Polyline {
            for (a, b) in [
                (self.coast_prev[k], k as u32),
                (k as u32, self.basin.coast_next[k]),
            ] {
                if a == u32::MAX || b == u32::MAX {
                    continue;
                }
                let (a, b) = (a as usize, b as usize);
                let (ax, ay) = (self.basin.coast_x[a], self.basin.coast_y[a]);
                let (bx, by) = (self.basin.coast_x[b], self.basin.coast_y[b]);
                let (ex, ey) = (bx - ax, by - ay);
                let l2 = ex * ex + ey * ey;
                if l2 == 0.0 {
                    continue;
                }
                let s = (((x - ax) * ex + (y - ay) * ey) / l2).clamp(0.0, 1.0);
                let (qx, qy) = (x - (ax + s * ex), y - (ay + s * ey));
                let d = qx.hypot(qy);
                if d < r {
                    (nx, ny, r) = (qx, qy, d);
                    if s > 0.0 && s < 1.0 {
                        // the segment's normal, on the side its end points call ocean
                        let (na, nb) = (self.basin.coast_normal[a], self.basin.coast_normal[b]);
                        let l = l2.sqrt();
                        let (px, py) = (-ey / l, ex / l);
                        let sign = if px * (na[0] + nb[0]) + py * (na[1] + nb[1]) < 0.0 {
                            -1.0
                        } else {
                            1.0
                        };
                        normal = [sign * px, sign * py];
                    }
                }
            }
            if r > p.coast_rcut {
                return [0.0, 0.0];
            }
            let full = p.coast_magnitude(p.coast_rmin);
            if r < 1e-9 {
                return [full * normal[0], full * normal[1]];
            }
            let depth = -(nx * normal[0] + ny * normal[1]);
            if depth > 0.0 {
                let w = depth / r; // 0 on the coast's tangent, 1 directly behind q
                let (dx, dy) = (
                    nx / r * (1.0 - w) + normal[0] * w,
                    ny / r * (1.0 - w) + normal[1] * w,
                );
                let dl = dx.hypot(dy).max(1e-12);
                let r_eff = (r - depth).max(p.coast_rmin);
                let mag = p.coast_magnitude(r_eff);
                return [mag * dx / dl, mag * dy / dl];
            }
            let mag = p.coast_magnitude(r.max(p.coast_rmin));
            return [mag * nx / r, mag * ny / r];
        }
        if r > p.coast_rcut || r == 0.0 {
            return [0.0, 0.0];
        }
        // A cell that slipped between coastal points onto land (or out of a closed box) is
        // pushed back along the ocean-pointing normal at full strength: the direction away
        // from the point would push it further inland. The cheap side test only pre-filters;
        // the land mask decides (a cell far out at sea can sit "behind" a point's normal).
        if nx * normal[0] + ny * normal[1] < 0.0
            && r < 2.0 * p.coast_spacing
            && self.basin.is_behind_wall(x, y)
        {
            let mag = p.coast_magnitude(p.coast_rmin);
            return [mag * normal[0], mag * normal[1]];
        }
        let mag = p.coast_magnitude(r.max(p.coast_rmin));
        [mag * nx / r, mag * ny / r]
    }

    /// The momentum terms of cell `i` at time `t` with generators `pts`.
    pub fn terms(&self, t: f64, i: usize, nb: &[u32], pts: &Points) -> Terms {
        self.terms_near(t, i, nb, pts, true)
    }

    /// [`Dynamics::terms`], with the coastal force left at zero unless `near_coast` (the caller
    /// knows from [`Dynamics::coast_clearance`] that the cell is out of the force's reach).
    fn terms_near(&self, t: f64, i: usize, nb: &[u32], pts: &Points, near_coast: bool) -> Terms {
        self.terms_with_sums(t, i, nb, pts, near_coast).0
    }

    /// [`Dynamics::terms_near`] and the stress points' sums behind its stress divergence
    /// (`None` without a stress).
    fn terms_with_sums(
        &self,
        t: f64,
        i: usize,
        nb: &[u32],
        pts: &Points,
        near_coast: bool,
    ) -> (Terms, Option<[StressPointSums; 4]>) {
        let p = &self.params;
        let (xi, yi, ui, vi) = (pts.x[i], pts.y[i], pts.u[i], pts.v[i]);
        let mut out =
            self.forcing_terms(t, [xi, yi], [ui, vi], [pts.h[i], pts.conc[i]], near_coast);
        let (mut fused, mut sums) = (None, None);
        if self.rheology.has_stress() {
            let (sm, adv) = self.stress_sums(xi, yi, nb, pts);
            let st = sm.map(|s| s.stress(p, self.rheology.as_ref(), ui, vi));
            out.stress_div = stress_divergence(&st, p.stress_offset);
            (fused, sums) = (adv, Some(sm));
        }
        out.advect = match (p.advect, fused) {
            (AdvectKind::Own, _) => [ui, vi],
            (AdvectKind::Sph, Some([su, sv, sw])) => [su / sw, sv / sw],
            (AdvectKind::Sph, None) => {
                let (mut su, mut sv, mut sw) = (0.0, 0.0, 0.0);
                let ka = &self.advect_kernel;
                for &kk in nb {
                    let kk = kk as usize;
                    if !self.advect_coast && kk >= pts.n_cells {
                        continue;
                    }
                    let (dx, dy) = (xi - pts.x[kk], yi - pts.y[kk]);
                    let wa = pts.area[kk] * ka.w(dx * dx + dy * dy);
                    su += wa * pts.u[kk];
                    sv += wa * pts.v[kk];
                    sw += wa;
                }
                [su / sw, sv / sw]
            }
        };
        (out, sums)
    }

    /// The sums behind the stresses at the four stress points E, W, N, S of a cell at (xi, yi)
    /// with neighbour list `nb` (docs/model.md §4.1): h, A interpolated with coastal points included,
    /// strain rates by §2.3 once [`StressPointSums::stress`] is given the cell's velocity. One
    /// pass over the neighbours serves all four points ([`Kernel::w_grad_cross`]). With
    /// factored stencils and a fused advecting kernel, the same pass also returns the sums
    /// Σ aW u, Σ aW v, Σ aW of û.
    fn stress_sums(
        &self,
        xi: f64,
        yi: f64,
        nb: &[u32],
        pts: &Points,
    ) -> ([StressPointSums; 4], Option<[f64; 3]>) {
        let d = self.params.stress_offset;
        let offsets = stress_point_offsets(d);
        let mut sums = [StressPointSums::default(); 4];
        let want = SumsWanted {
            correct: self.params.gradient_correction,
            linear: self.params.stress_interpolation == StressInterpolation::Linear,
            velocity: self.params.stress_ref == StressRefKind::Interpolated,
        };
        // exp(−2c d (x_i − x_k)) = stencil_k / stencil(x_i)
        let k = &self.kernel;
        let inv = match (
            pts.stencil.is_empty(),
            k.stencil_factor(d, xi),
            k.stencil_factor(d, yi),
        ) {
            (false, Some(fx), Some(fy)) => Some([1.0 / fx, 1.0 / fy]),
            _ => None,
        };
        let centre = self.fused_advect.filter(|_| inv.is_some());
        let mut adv = [0.0; 3];
        for &kk in nb {
            let kk = kk as usize;
            let (dx, dy) = (xi - pts.x[kk], yi - pts.y[kk]);
            let wg = match inv {
                Some([ix, iy]) => {
                    let f = pts.stencil[kk];
                    let (wg, base) =
                        self.kernel
                            .w_grad_cross_factored(dx, dy, d, f[0] * ix, f[1] * iy);
                    if let Some(c) = centre
                        && (self.advect_coast || kk < pts.n_cells)
                    {
                        let wa = pts.area[kk] * base * c;
                        adv[0] += wa * pts.u[kk];
                        adv[1] += wa * pts.v[kk];
                        adv[2] += wa;
                    }
                    wg
                }
                None => self.kernel.w_grad_cross(dx, dy, d),
            };
            for ((s, (w, gr)), o) in sums.iter_mut().zip(wg).zip(offsets) {
                s.add(w, gr, dx + o[0], dy + o[1], kk, pts, want);
            }
        }
        (sums, centre.map(|_| adv))
    }

    /// ∂(du/dt, dv/dt)/∂(u_i, v_i) of the stress divergence of cell `i` of thickness `h`
    /// (neighbour list `nb`, itself first): how the cell's own velocity drives its stress,
    /// through the strain rates' reference velocity and its own term in the sums. A one-sided
    /// difference of 1e-4 m/s on the same sums (one pass over the neighbours); `None` without
    /// a stress. Where it has an eigenvalue with positive real part the cell's own motion is
    /// anti-dissipative: with `stress_ref = "parent"` over 20 neighbours almost everywhere
    /// (test `regression_twenty_neighbour_sums_with_the_parent_reference_push_a_cell_along_its_motion`).
    pub fn stress_self_jacobian(
        &self,
        i: usize,
        nb: &[u32],
        pts: &Points,
        h: f64,
    ) -> Option<[[f64; 2]; 2]> {
        if !self.rheology.has_stress() {
            return None;
        }
        let (p, rheology) = (&self.params, self.rheology.as_ref());
        let (sums, _) = self.stress_sums(pts.x[i], pts.y[i], nb, pts);
        let st = sums.map(|s| s.stress(p, rheology, pts.u[i], pts.v[i]));
        let base = stress_divergence(&st, p.stress_offset);
        Some(self.self_jacobian_from_sums(&sums, base, i, pts, h))
    }

    /// [`Dynamics::stress_self_jacobian`] from the cell's stress point sums and the stress
    /// divergence `base` they give at the cell's velocity.
    fn self_jacobian_from_sums(
        &self,
        sums: &[StressPointSums; 4],
        base: [f64; 2],
        i: usize,
        pts: &Points,
        h: f64,
    ) -> [[f64; 2]; 2] {
        const DELTA: f64 = 1e-4;
        let (p, rheology) = (&self.params, self.rheology.as_ref());
        let (ui, vi) = (pts.u[i], pts.v[i]);
        let d = p.stress_offset;
        let div = |st: [Stress; 4]| stress_divergence(&st, d);
        // the cell's own term at each stress point q = r_i + o (offset o, kernel value w)
        let own = self.kernel.w_grad_cross(0.0, 0.0, d);
        let offsets = stress_point_offsets(d);
        let a = pts.area[i];
        let m = p.rho_ice * h.max(p.h_min);
        // column c of the block: the response to δ in u (c = 0) or v (c = 1)
        let column = |c: usize| {
            let mut st = [Stress::default(); 4];
            for (q, s) in st.iter_mut().enumerate() {
                let mut sq = sums[q];
                let (w, gr) = own[q];
                let g = [a * gr * offsets[q][0], a * gr * offsets[q][1]];
                let (gs, ws) = if c == 0 {
                    (&mut sq.gu, &mut sq.wu)
                } else {
                    (&mut sq.gv, &mut sq.wv)
                };
                gs[0] += DELTA * g[0];
                gs[1] += DELTA * g[1];
                *ws += DELTA * a * w;
                let (up, vp) = if c == 0 {
                    (ui + DELTA, vi)
                } else {
                    (ui, vi + DELTA)
                };
                *s = sq.stress(p, rheology, up, vp);
            }
            let f = div(st);
            [
                (f[0] - base[0]) / (DELTA * m),
                (f[1] - base[1]) / (DELTA * m),
            ]
        };
        let (cu, cv) = (column(0), column(1));
        [[cu[0], cv[0]], [cu[1], cv[1]]]
    }

    /// Divergence D = ⟨∂u/∂x⟩ + ⟨∂v/∂y⟩ at cell `i` (eq 5, f_ref = the cell's own velocity).
    /// One pass over the neighbours serves ∂u/∂x and ∂v/∂y (the same sums as two
    /// [`crate::sph::gradient`]s, to the bit).
    pub fn divergence(&self, i: usize, nb: &[u32], pts: &Points) -> f64 {
        let (xi, yi, ui, vi) = (pts.x[i], pts.y[i], pts.u[i], pts.v[i]);
        let (mut ux, mut vy) = (0.0, 0.0);
        for &k in nb {
            let k = k as usize;
            let dx = xi - pts.x[k];
            let dy = yi - pts.y[k];
            let (_, gr) = self.kernel.w_grad(dx * dx + dy * dy);
            ux += pts.area[k] * (pts.u[k] - ui) * gr * dx;
            vy += pts.area[k] * (pts.v[k] - vi) * gr * dy;
        }
        ux + vy
    }

    /// Time derivative of (x, y, u, v) of cell `i` of thickness `h`; `near_coast = false`
    /// skips the coastal force (see [`Dynamics::coast_clearance`]).
    pub fn derivative(
        &self,
        t: f64,
        i: usize,
        nb: &[u32],
        pts: &Points,
        h: f64,
        near_coast: bool,
    ) -> [f64; 4] {
        let tm = self.terms_near(t, i, nb, pts, near_coast);
        self.derivative_from_terms(&tm, [pts.u[i], pts.v[i]], h)
    }

    /// [`Dynamics::derivative`] and, with a stress, [`Dynamics::stress_self_jacobian`] from the
    /// same pass over the neighbours.
    pub fn derivative_and_stress_jacobian(
        &self,
        t: f64,
        i: usize,
        nb: &[u32],
        pts: &Points,
        h: f64,
        near_coast: bool,
    ) -> ([f64; 4], Option<[[f64; 2]; 2]>) {
        let (tm, sums) = self.terms_with_sums(t, i, nb, pts, near_coast);
        (
            self.derivative_from_terms(&tm, [pts.u[i], pts.v[i]], h),
            sums.map(|s| self.self_jacobian_from_sums(&s, tm.stress_div, i, pts, h)),
        )
    }

    fn derivative_from_terms(&self, tm: &Terms, [u, v]: [f64; 2], h: f64) -> [f64; 4] {
        let m = self.params.rho_ice * h.max(self.params.h_min);
        [
            tm.advect[0],
            tm.advect[1],
            tm.f * v + (tm.air[0] + tm.water[0] + tm.stress_div[0] + tm.coast[0]) / m,
            -tm.f * u + (tm.air[1] + tm.water[1] + tm.stress_div[1] + tm.coast[1]) / m,
        ]
    }
}

impl Dynamics {
    /// The terms of a cell at (`x`, `y`) with velocity `u` and compactness `a` at time `t`
    /// that do not come from the internal stress: air and water stress, the coastal force
    /// (only where `near_coast`) and f; the stress divergence and the advecting velocity are
    /// left at zero.
    pub fn forcing_terms(
        &self,
        t: f64,
        [x, y]: [f64; 2],
        u: [f64; 2],
        [h, a]: [f64; 2],
        near_coast: bool,
    ) -> Terms {
        let p = &self.params;
        let (w, ww) = (p.drag_area.weight(a), p.water_weight(h, a));
        let (air, water) = (
            air_stress(p, self.wind.at(t, x, y)),
            water_stress(p, self.ocean.at(t, x, y), u),
        );
        Terms {
            air: [w * air[0], w * air[1]],
            water: [ww * water[0], ww * water[1]],
            coast: if near_coast {
                self.coast_force(x, y)
            } else {
                [0.0; 2]
            },
            f: self.f_at(x, y),
            ..Default::default()
        }
    }

    /// The consistent scheme's stress terms at the cells' state `y` (strain rates, forces and
    /// dissipation), or `None` with the paper's scheme or without a stress.
    pub fn consistent_stress(
        &self,
        frame: &Frame,
        cells: &Cells,
        y: &[f64],
        drift: &[[f64; 2]],
        force: bool,
    ) -> Option<Evaluated> {
        let c = self.consistent.as_ref()?;
        if force && !self.rheology.has_stress() {
            return None;
        }
        Some(c.evaluate(frame, self.rheology.as_ref(), cells, y, drift, force))
    }

    /// Time derivative of (x, y, u, v) of cell `i` under the consistent scheme, with the
    /// stress force `force` (N) on it.
    pub fn consistent_derivative(
        &self,
        t: f64,
        s: &[f64],
        cells: &Cells,
        i: usize,
        force: [f64; 2],
        near_coast: bool,
    ) -> [f64; 4] {
        let a = cells.area[i];
        let u = [s[2], s[3]];
        // the cells move with their own velocity
        let tm = Terms {
            stress_div: [force[0] / a, force[1] / a],
            advect: u,
            ..self.forcing_terms(t, [s[0], s[1]], u, [cells.h[i], cells.conc[i]], near_coast)
        };
        self.derivative_from_terms(&tm, u, cells.h[i])
    }

    /// ∂(du/dt, dv/dt)/∂t of a cell at (x, y) with velocity `u`, thickness `h` and
    /// compactness `a`: the tendency of the wind and water stresses as the forcing fields
    /// change in time, by a forward difference over 60 s (exact within a piece of the fields' piecewise-linear
    /// time interpolation). A steady field ([`VectorField::is_steady`]) adds nothing and is
    /// not evaluated.
    pub fn forcing_tendency(
        &self,
        t: f64,
        [x, y]: [f64; 2],
        u: [f64; 2],
        h: f64,
        a: f64,
    ) -> [f64; 2] {
        const DT: f64 = 60.0;
        let p = &self.params;
        let m = p.rho_ice * h.max(p.h_min);
        let (w, ww) = (p.drag_area.weight(a), p.water_weight(h, a));
        let mut df = [0.0; 2];
        let mut add = |f0: [f64; 2], f1: [f64; 2], k: f64| {
            df[0] += k * (f1[0] - f0[0]);
            df[1] += k * (f1[1] - f0[1]);
        };
        if !self.wind.is_steady() {
            let air = |t: f64| air_stress(p, self.wind.at(t, x, y));
            add(air(t), air(t + DT), w);
        }
        if !self.ocean.is_steady() {
            let water = |t: f64| water_stress(p, self.ocean.at(t, x, y), u);
            add(water(t), water(t + DT), ww);
        }
        [df[0] / (m * DT), df[1] / (m * DT)]
    }

    /// The stiff, cell-local part of ∂(du/dt, dv/dt)/∂(u, v) of a cell at (x, y) with velocity
    /// `u`, thickness `h` and compactness `a` at time `t`: the linearised water drag,
    /// `[[∂u̇/∂u, ∂u̇/∂v], [∂v̇/∂u, ∂v̇/∂v]]`. With τ_w = k |Δ| R(β) Δ, Δ = U_w − u,
    /// ∂τ_w/∂u = −k R(β) (|Δ| I + Δ Δᵀ/|Δ|). Left out, and so explicit in
    /// [`crate::integrate::ros2`] (which keeps its order with any such approximation): the
    /// Coriolis term (not stiff, h f < 3 up to 6 h; implicit, ROS2's large γ would damp the
    /// inertial oscillation) and the stress divergence (its dependence on the cell's own velocity
    /// runs through the neighbours' sums).
    pub fn local_velocity_jacobian(
        &self,
        t: f64,
        x: f64,
        y: f64,
        u: [f64; 2],
        h: f64,
        a: f64,
    ) -> [[f64; 2]; 2] {
        let p = &self.params;
        let m = p.rho_ice * h.max(p.h_min);
        let w = p.water_weight(h, a);
        drag_matrix(p, self.ocean.at(t, x, y), u, -w * p.water_drag / m)
    }
}

/// k R(β) (|Δ| I + Δ Δᵀ/|Δ|) with Δ = U_w − u (zero at Δ = 0): −∂τ_w/∂u of the water stress
/// τ_w = ρ_w C_w |Δ| R(β) Δ for k = ρ_w C_w, and its acceleration's ∂/∂u for k = −ρ_w C_w/m.
fn drag_matrix(p: &MomentumParams, uw: [f64; 2], u: [f64; 2], k: f64) -> [[f64; 2]; 2] {
    let d = [uw[0] - u[0], uw[1] - u[1]];
    let s = (d[0] * d[0] + d[1] * d[1]).sqrt();
    let mm = if s > 0.0 {
        [
            [s + d[0] * d[0] / s, d[0] * d[1] / s],
            [d[0] * d[1] / s, s + d[1] * d[1] / s],
        ]
    } else {
        [[0.0; 2]; 2]
    };
    let (c, sn) = p.water_turn;
    [
        [
            k * (c * mm[0][0] - sn * mm[1][0]),
            k * (c * mm[0][1] - sn * mm[1][1]),
        ],
        [
            k * (sn * mm[0][0] + c * mm[1][0]),
            k * (sn * mm[0][1] + c * mm[1][1]),
        ],
    ]
}

/// The offsets q − r_i of the stress points E, W, N, S at distance `d`, in the order of
/// [`Kernel::w_grad_cross`] and [`stress_divergence`].
fn stress_point_offsets(d: f64) -> [[f64; 2]; 4] {
    [[d, 0.0], [-d, 0.0], [0.0, d], [0.0, -d]]
}

/// The four-point stress divergence (σ_E − σ_W)/(2d) + (σ_N − σ_S)/(2d) of the stresses at
/// the stress points E, W, N, S offset by `d`, N/m².
fn stress_divergence(st: &[Stress; 4], d: f64) -> [f64; 2] {
    let [e, w, n, s] = st;
    [
        (e.xx - w.xx + n.xy - s.xy) / (2.0 * d),
        (e.xy - w.xy + n.yy - s.yy) / (2.0 * d),
    ]
}

/// Shepard-normalised interpolation of a generator field to cell `i`'s position.
pub fn shepard_at<K: Kernel>(
    kern: &K,
    i: usize,
    nb: &[u32],
    pts: &Points,
    f: &[f64],
    inc: Include,
) -> f64 {
    let (s, w) = crate::sph::interpolate(kern, [pts.x[i], pts.y[i]], nb, pts, f, inc);
    if w > 0.0 { s / w } else { f[i] }
}

/// The names of the [`CellSystem`]'s component classes
/// ([`crate::integrate::OdeSystem::component_class`]), by class.
pub const COMPONENT_CLASSES: [&str; 2] = ["position", "velocity"];

/// The cell ODE system over one full step: (x, y, u, v) of every cell, with h, A and area
/// frozen during a sub-step and advanced after each accepted one.
pub struct CellSystem<'a> {
    /// The dynamics.
    pub dynamics: &'a Dynamics,
    /// The cells (h, A, area are updated in `accepted`).
    pub cells: &'a mut Cells,
    /// Neighbour lists, fixed during the full step.
    pub neighbours: &'a NeighbourLists,
    /// Reusable generator buffer for `accepted`.
    pub scratch: Points,
    /// Volume added by the thermodynamic sources, Σ a·S_h·δt, and by the h ≥ 0 clip, m³.
    pub volume_sources: &'a mut [f64; 2],
    /// Per cell, (x₀, y₀, c): a position at the start of the full step and its
    /// [`Dynamics::coast_clearance`]. Empty: always evaluate the coastal force.
    pub coast_clear: Vec<[f64; 3]>,
    /// The assimilation's nudge of each cell over the full step (empty: none).
    pub nudge: &'a [crate::assimilate::Nudge],
    /// The consistent scheme's boundary particles in reach over the full step (`None` with the
    /// paper's scheme).
    pub frame: Option<Frame>,
    /// The energy budget of the implicit steps taken (`None` until one is).
    pub energy: Option<EnergyBudget>,
    /// The cells' divergence at the start of the implicit step just solved, 1/s, when its
    /// motion is trapezoidal: `accepted` averages it with the end's.
    pub start_divergence: Option<Vec<f64>>,
}

impl<'a> CellSystem<'a> {
    /// Whether cell `i` at state `y` may feel the coastal force (its clearance from the start
    /// of the full step is used up, or unknown).
    fn near_coast(&self, i: usize, y: &[f64]) -> bool {
        self.coast_clear.get(i).is_none_or(|&[x0, y0, c]| {
            let (dx, dy) = (y[4 * i] - x0, y[4 * i + 1] - y0);
            c <= 0.0 || dx * dx + dy * dy >= c * c
        })
    }

    /// Add the assimilation's nudge of cell `i` (drift correction and acceleration) to `d`.
    fn add_nudge(&self, i: usize, y: &[f64], d: &mut [f64; 4]) {
        if let Some(n) = self.nudge.get(i) {
            let a = n.acceleration([y[4 * i + 2], y[4 * i + 3]]);
            d[0] += n.drift[0];
            d[1] += n.drift[1];
            d[2] += a[0];
            d[3] += a[1];
        }
    }

    /// Cell `i`'s implicit block: the linearised water drag, any nudging, and the stress
    /// self-coupling `js` where it damps (both eigenvalues in the closed left half-plane: an
    /// anti-dissipative block would bring W = I − γhJ toward singular).
    fn block(&self, t: f64, i: usize, y: &[f64], js: Option<[[f64; 2]; 2]>) -> Block2 {
        let s = &y[4 * i..4 * i + 4];
        let mut j = self.dynamics.local_velocity_jacobian(
            t,
            s[0],
            s[1],
            [s[2], s[3]],
            self.cells.h[i],
            self.cells.conc[i],
        );
        if let Some(n) = self.nudge.get(i) {
            j[0][0] -= n.rate;
            j[1][1] -= n.rate;
        }
        if let Some(js) = js {
            let (tr, det) = (
                js[0][0] + js[1][1],
                js[0][0] * js[1][1] - js[0][1] * js[1][0],
            );
            if tr <= 0.0 && det >= 0.0 {
                for (row, add) in j.iter_mut().zip(js) {
                    row[0] += add[0];
                    row[1] += add[1];
                }
            }
        }
        Block2 {
            offset: 4 * i + 2,
            j,
        }
    }

    /// The system over a full step from the cells' present state, with their coastal
    /// clearances.
    pub fn new(
        dynamics: &'a Dynamics,
        cells: &'a mut Cells,
        neighbours: &'a NeighbourLists,
        volume_sources: &'a mut [f64; 2],
    ) -> Self {
        let coast_clear = Self::coast_clearances(dynamics, cells);
        let frame = dynamics
            .consistent
            .as_ref()
            .map(|c| c.frame(&cells.x, &cells.y));
        CellSystem {
            dynamics,
            cells,
            neighbours,
            scratch: Points::default(),
            volume_sources,
            coast_clear,
            nudge: &[],
            frame,
            energy: None,
            start_divergence: None,
        }
    }

    /// [`CellSystem::coast_clear`] for the cells' current positions.
    pub fn coast_clearances(dynamics: &Dynamics, cells: &Cells) -> Vec<[f64; 3]> {
        (0..cells.len())
            .into_par_iter()
            .map(|i| {
                let (x, y) = (cells.x[i], cells.y[i]);
                [x, y, dynamics.coast_clearance(x, y)]
            })
            .collect()
    }
}

impl OdeSystem for CellSystem<'_> {
    fn len(&self) -> usize {
        4 * self.cells.len()
    }

    /// 0 for a position (x, y), 1 for a velocity (u, v): see [`COMPONENT_CLASSES`].
    fn component_class(&self, j: usize) -> usize {
        usize::from(j % 4 >= 2)
    }

    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        if let Some(frame) = &self.frame {
            self.consistent_rhs(frame, t, y, dydt);
            return;
        }
        let mut pts = Points::default();
        self.dynamics.points(self.cells, y, &mut pts);
        let (cells, dynamics, nl) = (&*self.cells, self.dynamics, self.neighbours);
        dydt.par_chunks_mut(4).enumerate().for_each(|(i, out)| {
            let near = self.near_coast(i, y);
            let mut d = dynamics.derivative(t, i, nl.of(i), &pts, cells.h[i], near);
            self.add_nudge(i, y, &mut d);
            out.copy_from_slice(&d);
        });
    }

    fn local_jacobian(&self, t: f64, y: &[f64], out: &mut Vec<Block2>) {
        let (dynamics, cells) = (self.dynamics, &*self.cells);
        let mut pts = Points::default();
        if dynamics.implicit_stress {
            dynamics.points(cells, y, &mut pts);
        }
        let (pts, nl) = (&pts, self.neighbours);
        let blocks = (0..cells.len()).into_par_iter().map(|i| {
            let js = (dynamics.implicit_stress && self.frame.is_none())
                .then(|| dynamics.stress_self_jacobian(i, nl.of(i), pts, cells.h[i]))
                .flatten();
            self.block(t, i, y, js)
        });
        out.par_extend(blocks);
    }

    fn rhs_and_local_jacobian(&self, t: f64, y: &[f64], dydt: &mut [f64], out: &mut Vec<Block2>) {
        let dynamics = self.dynamics;
        if !dynamics.implicit_stress || self.frame.is_some() {
            self.rhs(t, y, dydt);
            self.local_jacobian(t, y, out);
            return;
        }
        // the stress self-coupling from the sums of F's own pass
        let mut pts = Points::default();
        dynamics.points(self.cells, y, &mut pts);
        let (cells, nl, pts) = (&*self.cells, self.neighbours, &pts);
        let blocks = dydt.par_chunks_mut(4).enumerate().map(|(i, d_out)| {
            let near = self.near_coast(i, y);
            let (mut d, js) =
                dynamics.derivative_and_stress_jacobian(t, i, nl.of(i), pts, cells.h[i], near);
            self.add_nudge(i, y, &mut d);
            d_out.copy_from_slice(&d);
            self.block(t, i, y, js)
        });
        out.par_extend(blocks);
    }

    fn time_derivative(&self, t: f64, y: &[f64], ft: &mut [f64]) -> bool {
        let (dynamics, cells) = (self.dynamics, &*self.cells);
        if dynamics.wind.is_steady() && dynamics.ocean.is_steady() {
            return false;
        }
        ft.par_chunks_mut(4).enumerate().for_each(|(i, out)| {
            let s = &y[4 * i..4 * i + 4];
            let d =
                dynamics.forcing_tendency(t, [s[0], s[1]], [s[2], s[3]], cells.h[i], cells.conc[i]);
            out.copy_from_slice(&[0.0, 0.0, d[0], d[1]]);
        });
        true
    }

    fn implicit_step(
        &mut self,
        t: f64,
        dt: f64,
        y: &mut [f64],
    ) -> Option<Result<crate::integrate::ImplicitReport, crate::integrate::ImplicitFailure>> {
        self.frame.is_some().then(|| self.solve_implicit(t, dt, y))
    }

    fn accepted(&mut self, t: f64, dt: f64, y: &[f64]) -> Result<(), String> {
        let dynamics = self.dynamics;
        let div = match &self.frame {
            Some(frame) => {
                let drift: Vec<[f64; 2]> = self.nudge.iter().map(|n| n.drift).collect();
                dynamics
                    .consistent_stress(frame, self.cells, y, &drift, false)
                    .expect("the consistent scheme")
                    .strain
                    .iter()
                    .map(|e| e.xx + e.yy)
                    .collect()
            }
            None => self.paper_divergence(y),
        };
        // a trapezoidal implicit step: the mean of the start's and the end's divergence
        let div: Vec<f64> = match self.start_divergence.take() {
            Some(d0) => div
                .iter()
                .zip(&d0)
                .map(|(d1, d0)| 0.5 * (d0 + d1))
                .collect(),
            None => div,
        };
        let c = &mut *self.cells;
        for (i, &d) in div.iter().enumerate() {
            let s = dynamics
                .thermo
                .sources(t + dt, c.x[i], c.y[i], c.h[i], c.conc[i]);
            let g = match dynamics.divergence_update {
                crate::config::DivergenceUpdate::Exponential => (-d * dt).exp(),
                crate::config::DivergenceUpdate::Euler => 1.0 - d * dt,
            };
            let (h_unclipped, area_new) = (c.h[i] * g + s.0 * dt, c.area[i] * (d * dt).exp());
            advance_ice(
                &mut c.h[i],
                &mut c.conc[i],
                &mut c.area[i],
                d,
                dt,
                s,
                dynamics.divergence_update,
            );
            self.volume_sources[0] += area_new * s.0 * dt;
            self.volume_sources[1] += area_new * (c.h[i] - h_unclipped);
            if !(c.h[i].is_finite() && c.conc[i].is_finite() && c.area[i].is_finite()) {
                return Err(format!(
                    "cell {} has non-finite ice state (h = {:.4e} m, A = {:.4e}, area = {:.4e} m²) at t = {:.1} s",
                    c.id[i],
                    c.h[i],
                    c.conc[i],
                    c.area[i],
                    t + dt
                ));
            }
        }
        c.unpack(y);
        Ok(())
    }
}

impl CellSystem<'_> {
    /// The right-hand side under the consistent scheme: one evaluation of the stress over all
    /// particles, then each cell's momentum balance.
    fn consistent_rhs(&self, frame: &Frame, t: f64, y: &[f64], dydt: &mut [f64]) {
        let (cells, dynamics) = (&*self.cells, self.dynamics);
        let stress = dynamics.consistent_stress(frame, cells, y, &[], true);
        dydt.par_chunks_mut(4).enumerate().for_each(|(i, out)| {
            let near = self.near_coast(i, y);
            let f = stress.as_ref().map_or([0.0; 2], |s| s.force[i]);
            let s = &y[4 * i..4 * i + 4];
            let mut d = dynamics.consistent_derivative(t, s, cells, i, f, near);
            self.add_nudge(i, y, &mut d);
            out.copy_from_slice(&d);
        });
    }

    /// The divergence of every cell at state `y` by the paper's sums (eq 5), the cells moving
    /// with u plus the assimilation's drift correction: continuity (the divergence of h, A and
    /// area) follows the whole motion.
    fn paper_divergence(&mut self, y: &[f64]) -> Vec<f64> {
        let mut pts = std::mem::take(&mut self.scratch);
        self.dynamics.points(self.cells, y, &mut pts);
        let (dynamics, nl) = (self.dynamics, self.neighbours);
        for (i, n) in self.nudge.iter().enumerate() {
            pts.u[i] += n.drift[0];
            pts.v[i] += n.drift[1];
        }
        let div = (0..self.cells.len())
            .into_par_iter()
            .map(|i| dynamics.divergence(i, nl.of(i), &pts))
            .collect();
        self.scratch = pts;
        div
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{DomainKind, IceInit, VectorFieldConfig};

    /// The override that selects the paper's scheme, for the tests of its sums.
    const PAPER: &str = "sph.scheme=\"lindsay-stern\"";

    fn dynamics(cfg: &Config) -> Dynamics {
        crate::scenario::build(cfg).unwrap().dynamics
    }

    /// The packed state (x, y, u, v per cell) of `cells` and the generators `d` builds from it.
    fn state_of(d: &Dynamics, cells: &Cells) -> (Vec<f64>, Points) {
        let mut y = vec![];
        cells.pack(&mut y);
        let mut pts = Points::default();
        d.points(cells, &y, &mut pts);
        (y, pts)
    }

    /// docs/model.md §4.3 magnitudes: |U_g| = 10 m/s → 0.156 N/m²; |ΔU| = 0.1 m/s → 0.056 N/m².
    #[test]
    fn drag_magnitudes_and_turning_direction() {
        let cfg = Config::from_toml_str("", &[]).unwrap();
        let p = MomentumParams::from_config(&cfg);
        let t = air_stress(&p, [10.0, 0.0]);
        assert!((t[0].hypot(t[1]) - 0.156).abs() < 1e-12);
        // turned 30° counter-clockwise (to the left) of the wind
        assert!((t[1].atan2(t[0]).to_degrees() - 30.0).abs() < 1e-9);
        let w = water_stress(&p, [0.0, 0.0], [-0.1, 0.0]);
        assert!((w[0].hypot(w[1]) - 0.0564300).abs() < 1e-6);
        assert!((w[1].atan2(w[0]).to_degrees() - 25.0).abs() < 1e-9);
    }

    /// ROS2's implicit block is the derivative of the water-drag acceleration: against central
    /// differences of [`water_stress`].
    #[test]
    fn local_velocity_jacobian_is_the_derivative_of_the_water_drag() {
        let cfg = Config::from_toml_str("", &[]).unwrap();
        let d = dynamics(&cfg);
        let (t, x, y, h) = (3600.0, 1.0e5, -2.0e5, 0.8);
        let m = d.params.rho_ice * h;
        let acc = |u: [f64; 2]| {
            let w = water_stress(&d.params, d.ocean.at(t, x, y), u);
            [w[0] / m, w[1] / m]
        };
        for u in [[0.13, -0.07], [-0.02, 0.31], [0.0, 1e-3]] {
            let j = d.local_velocity_jacobian(t, x, y, u, h, 1.0);
            let e = 1e-7;
            for c in 0..2 {
                let (mut up, mut um) = (u, u);
                up[c] += e;
                um[c] -= e;
                let (ap, am) = (acc(up), acc(um));
                for r in 0..2 {
                    let fd = (ap[r] - am[r]) / (2.0 * e);
                    assert!(
                        (j[r][c] - fd).abs() < 1e-6 * fd.abs().max(1e-6),
                        "u {u:?}: J[{r}][{c}] = {} against {fd}",
                        j[r][c]
                    );
                }
            }
        }
    }

    /// docs/model.md §5: 0.1 N/m² at 25 km, 0.025 at 50 km, pointing away from the coast; none beyond
    /// R_cut; the R_min clamp.
    #[test]
    fn coastal_force_values() {
        let cfg = Config::from_toml_str(
            "[domain]\nkind = \"box\"\nxmin_m = 0.0\nxmax_m = 2000e3\nymin_m = 0.0\nymax_m = 2000e3\n",
            &[PAPER.into()],
        )
        .unwrap();
        let d = dynamics(&cfg);
        // on a coastal point's normal line (x = 1000 km is a point of the 25-km lattice)
        let f = d.coast_force(1000e3, 25e3);
        assert!((f[1] - 0.1).abs() < 1e-12 && f[0].abs() < 1e-12, "{f:?}");
        let f = d.coast_force(1000e3, 50e3);
        assert!((f[1] - 0.025).abs() < 1e-12);
        assert_eq!(d.coast_force(1000e3, 1000e3), [0.0, 0.0]);
        let f = d.coast_force(1000e3, 1e3);
        assert!((f[1] - 0.1 * 100.0).abs() < 1e-9, "R_min clamp: {f:?}");
    }

    /// The regression of the FNOC run's 5-s sub-steps: beside the clipped end of the
    /// Ringnes Islands coastline (79.08°N 105.45°W) the polyline force jumped from about 1 to
    /// 10 N/m² where the 1:110m land mask began, and pinned a cell there. Now the force is
    /// continuous: along lines through that spot in x and y, 20-m steps change it by less than
    /// 1 N/m² (full strength is 10 N/m²), and directly behind the coast it is full strength.
    #[test]
    fn coastal_force_is_continuous_at_the_end_of_a_clipped_coastline() {
        let cfg = crate::scenario::read("arctic-2024", &[PAPER.into()]).unwrap();
        let d = dynamics(&cfg);
        let (x0, y0) = (-1_032_506.0, -585_384.0);
        let mut worst: f64 = 0.0;
        for dir in [
            [1.0, 0.0],
            [0.0, 1.0],
            [
                std::f64::consts::FRAC_1_SQRT_2,
                std::f64::consts::FRAC_1_SQRT_2,
            ],
        ] {
            let mut prev: Option<[f64; 2]> = None;
            for k in 0..=500 {
                let s = -5000.0 + 20.0 * k as f64;
                let f = d.coast_force(x0 + s * dir[0], y0 + s * dir[1]);
                if let Some(p) = prev {
                    worst = worst.max((f[0] - p[0]).hypot(f[1] - p[1]));
                }
                prev = Some(f);
            }
        }
        assert!(worst < 1.0, "largest change over 20 m: {worst} N/m²");
        // on the coast's polyline the force is full strength along its normal
        let p = &d.params;
        let full = p.coast_force * (p.coast_length / p.coast_rmin).powi(2);
        let (k, _) = d.coast_index.nearest(x0, y0).unwrap();
        let (cx, cy) = (d.basin.coast_x[k], d.basin.coast_y[k]);
        let f = d.coast_force(cx, cy);
        assert!((f[0].hypot(f[1]) - full).abs() < 1e-9 * full, "{f:?}");
    }

    /// The advecting velocity û taken from the stress stencil's loop (one exponential per pair
    /// for both) equals the separate SPH sum to rounding, cells and coastal points included,
    /// on the Arctic case.
    #[test]
    fn fused_advecting_velocity_equals_the_separate_sum() {
        let cfg = crate::scenario::read("arctic-2024", &[PAPER.into()]).unwrap();
        let mut sim = crate::simulation::Simulation::new(cfg).unwrap();
        sim.rebuild_neighbours();
        let mut pts = sim.points();
        // a varied velocity, so û is not trivial
        for k in 0..pts.n_cells {
            pts.u[k] = 0.1 * (0.37 * k as f64).sin();
            pts.v[k] = 0.08 * (0.11 * k as f64).cos();
        }
        let fused = &sim.dynamics;
        assert!(fused.fused_advect.is_some());
        let mut worst: f64 = 0.0;
        let mut sep = crate::simulation::Simulation::new(sim.cfg.clone()).unwrap();
        sep.dynamics.fused_advect = None;
        let nl = sim.neighbours();
        for i in 0..sim.cells.len() {
            let a = fused.terms(0.0, i, nl.of(i), &pts).advect;
            let b = sep.dynamics.terms(0.0, i, nl.of(i), &pts).advect;
            worst = worst.max((a[0] - b[0]).hypot(a[1] - b[1]) / b[0].hypot(b[1]));
        }
        assert!(
            worst > 0.0,
            "identical to the bit: the fused path did not run"
        );
        assert!(worst < 1e-12, "{worst:e}");
    }

    /// The regression of the first Jan–Jun position-mode runs: the assimilation's
    /// drift moved cells without their areas following, so near Fram Strait a cell's area grew
    /// to 150 000 km² (the unassimilated run's largest is 22 600) and the watchdog stopped the
    /// run at 2.3 m/s. A cell moved by a drift correction must change its area, h and A exactly
    /// as one moved by the same velocity.
    #[test]
    fn regression_a_drift_correction_deforms_the_cells_like_a_velocity() {
        let mut cfg = Config::from_toml_str("", &[PAPER.into()]).unwrap();
        cfg.grid.nx = 12;
        cfg.grid.ny = 12;
        cfg.ice = IceInit::Uniform { h_m: 2.0, a: 0.9 };
        cfg.wind = VectorFieldConfig::Zero;
        let init = crate::scenario::build(&cfg).unwrap();
        let field = |x: f64, y: f64| [2e-7 * x - 1e-7 * y, 0.5e-7 * x + 1e-7 * y];
        let step = |as_velocity: bool| {
            let mut cells = init.cells.clone();
            let mut nudge = vec![];
            for i in 0..cells.len() {
                let w = field(cells.x[i], cells.y[i]);
                if as_velocity {
                    (cells.u[i], cells.v[i]) = (w[0], w[1]);
                    nudge.push(crate::assimilate::Nudge::default());
                } else {
                    nudge.push(crate::assimilate::Nudge {
                        drift: w,
                        ..Default::default()
                    });
                }
            }
            let d = dynamics(&cfg);
            let (y, pts) = state_of(&d, &cells);
            let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, 20);
            let mut sources = [0.0; 2];
            let mut sys = CellSystem::new(&d, &mut cells, &nl, &mut sources);
            sys.nudge = &nudge;
            sys.accepted(0.0, 3600.0, &y).unwrap();
            (cells.area.clone(), cells.h.clone(), cells.conc.clone())
        };
        let (by_velocity, by_drift) = (step(true), step(false));
        assert_eq!(by_velocity, by_drift);
        // and the field does deform them: the interior areas grow
        assert!(by_drift.0[5 * 12 + 5] > init.cells.area[5 * 12 + 5] * (1.0 + 1e-4));
    }

    /// A uniform field in uniform translation has zero strain rate and a uniform pressure, so
    /// the four-point stress divergence vanishes in the interior (to rounding).
    #[test]
    fn uniform_translation_has_no_interior_stress_divergence() {
        let mut cfg = Config::from_toml_str("", &[PAPER.into()]).unwrap();
        cfg.grid.nx = 20;
        cfg.grid.ny = 20;
        cfg.ice = IceInit::Uniform { h_m: 2.0, a: 0.95 };
        cfg.wind = VectorFieldConfig::Zero;
        assert_eq!(cfg.domain.kind, DomainKind::None);
        let d = dynamics(&cfg);
        let mut init = crate::scenario::build(&cfg).unwrap();
        for i in 0..init.cells.len() {
            init.cells.u[i] = 0.12;
            init.cells.v[i] = -0.05;
        }
        let (_, pts) = state_of(&d, &init.cells);
        let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, 20);
        // scale of one stress term: P/(2d) with P ≈ P* h
        let scale = 5000.0 * 2.0 / (2.0 * 25e3);
        let mut edge_max: f64 = 0.0;
        for j in 0..20 {
            for i in 0..20 {
                let k = j * 20 + i;
                let t = d.terms(0.0, k, nl.of(k), &pts);
                let m = t.stress_div[0].hypot(t.stress_div[1]);
                if (4..16).contains(&i) && (4..16).contains(&j) {
                    assert!(m < 1e-12 * scale, "interior cell ({i},{j}): {m}");
                } else {
                    edge_max = edge_max.max(m);
                }
            }
        }
        // the free edges do feel a force: the test can fail
        assert!(edge_max > 1e-3 * scale);
    }

    /// The stress power of one cell moving at `speed` through a uniform pack at rest (h 2 m,
    /// A 0.95) in a closed 400-km box of 25-km cells: u · (F(u) − F(0)), F the cell's stress
    /// divergence, over eight directions of u; (min, max), W/m². The cell sits in the middle
    /// row, `col` columns from the west wall; neighbour lists of `nn`.
    fn own_motion_stress_power(sref: StressRefKind, col: usize, speed: f64, nn: usize) -> [f64; 2] {
        let init = box_pack(sref);
        let (d, k) = (&init.dynamics, 8 * 16 + col);
        let force = |u: [f64; 2]| {
            let mut cells = init.cells.clone();
            (cells.u[k], cells.v[k]) = (u[0], u[1]);
            let (_, pts) = state_of(d, &cells);
            let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, nn);
            d.terms(0.0, k, nl.of(k), &pts).stress_div
        };
        let f0 = force([0.0, 0.0]);
        (0..8).fold([f64::MAX, f64::MIN], |[lo, hi], a| {
            let a = a as f64 * std::f64::consts::FRAC_PI_4;
            let u = [speed * a.cos(), speed * a.sin()];
            let f = force(u);
            let p = u[0] * (f[0] - f0[0]) + u[1] * (f[1] - f0[1]);
            [lo.min(p), hi.max(p)]
        })
    }

    /// A uniform pack at rest (h 2 m, A 0.95) of 16 × 16 cells 25 km apart in a closed 400-km
    /// box, with the strain rates' reference velocity `sref`.
    fn box_pack(sref: StressRefKind) -> crate::scenario::Initial {
        let toml = r#"
[grid]
nx = 16
ny = 16
dx_m = 25000.0
x0_m = 12500.0
y0_m = 12500.0
[domain]
kind = "box"
xmin_m = 0.0
xmax_m = 400000.0
ymin_m = 0.0
ymax_m = 400000.0
[ice]
kind = "uniform"
h_m = 2.0
a = 0.95
[wind]
kind = "zero"
"#;
        let mut cfg = Config::from_toml_str(toml, &[PAPER.into()]).unwrap();
        cfg.sph.stress_ref = sref;
        crate::scenario::build(&cfg).unwrap()
    }

    /// The self-coupling from the sums' bookkeeping equals a full re-evaluation of the stress
    /// divergence with the cell's velocity changed by the same 1e-4 m/s, in a sheared pack by
    /// the wall and in the open, for both reference velocities; and its sign is that of the
    /// stress power above: damping with the interpolated reference, not with the parent one.
    #[test]
    fn stress_self_jacobian_is_the_derivative_of_the_stress_divergence() {
        for sref in [StressRefKind::Parent, StressRefKind::Interpolated] {
            let mut init = box_pack(sref);
            for k in 0..init.cells.len() {
                init.cells.u[k] = 0.05 + 2e-7 * init.cells.y[k];
                init.cells.v[k] = -0.02 + 1e-7 * init.cells.x[k];
            }
            let d = &init.dynamics;
            for k in [8 * 16, 8 * 16 + 1, 8 * 16 + 8] {
                let pts_with = |du: [f64; 2]| {
                    let mut cells = init.cells.clone();
                    cells.u[k] += du[0];
                    cells.v[k] += du[1];
                    let (_, pts) = state_of(d, &cells);
                    pts
                };
                let pts = pts_with([0.0, 0.0]);
                let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, 20);
                let j = d.stress_self_jacobian(k, nl.of(k), &pts, 2.0).unwrap();
                let m = d.params.rho_ice * 2.0;
                let f0 = d.terms(0.0, k, nl.of(k), &pts).stress_div;
                for (c, du) in [[1e-4, 0.0], [0.0, 1e-4]].into_iter().enumerate() {
                    let f = d.terms(0.0, k, nl.of(k), &pts_with(du)).stress_div;
                    for r in 0..2 {
                        let want = (f[r] - f0[r]) / (1e-4 * m);
                        let tol = 1e-6 * (j[0][0].abs() + j[1][1].abs());
                        assert!(
                            (j[r][c] - want).abs() < tol,
                            "{sref:?} cell {k}: J[{r}][{c}] = {} against {want}",
                            j[r][c]
                        );
                    }
                }
                let trace = j[0][0] + j[1][1];
                match sref {
                    StressRefKind::Interpolated => assert!(trace < 0.0, "cell {k}: {trace}"),
                    StressRefKind::Parent if k == 8 * 16 + 8 => {
                        assert!(trace > 0.0, "cell {k}: {trace}")
                    }
                    StressRefKind::Parent => {}
                }
            }
        }
    }

    /// ROS2's start-of-step call makes F and the blocks in one pass with
    /// `time.ros2_jacobian = "drag-and-stress"`: the same numbers, to the bit, as `rhs` and
    /// `local_jacobian` apart; and some blocks do take a stress part.
    #[test]
    fn fused_rhs_and_jacobian_equal_the_separate_calls() {
        use crate::integrate::OdeSystem;
        let mut init = box_pack(StressRefKind::Interpolated);
        init.dynamics.implicit_stress = true;
        for k in 0..init.cells.len() {
            init.cells.u[k] = 0.05 + 2e-7 * init.cells.y[k];
            init.cells.v[k] = -0.02 + 1e-7 * init.cells.x[k] + 1e-3 * (k % 3) as f64;
        }
        let d = &init.dynamics;
        let mut cells = init.cells.clone();
        let (y, pts) = state_of(d, &cells);
        let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, 20);
        let mut sources = [0.0; 2];
        let sys = CellSystem::new(d, &mut cells, &nl, &mut sources);
        let (mut f1, mut f2) = (vec![0.0; y.len()], vec![0.0; y.len()]);
        let (mut b1, mut b2) = (vec![], vec![]);
        sys.rhs(0.0, &y, &mut f1);
        sys.local_jacobian(0.0, &y, &mut b1);
        sys.rhs_and_local_jacobian(0.0, &y, &mut f2, &mut b2);
        assert_eq!(f1, f2);
        assert_eq!(b1, b2);
        let drag_only = |k: usize| {
            let s = &y[4 * k..4 * k + 4];
            d.local_velocity_jacobian(
                0.0,
                s[0],
                s[1],
                [s[2], s[3]],
                sys.cells.h[k],
                sys.cells.conc[k],
            )
        };
        let with_stress = (0..b1.len()).filter(|&k| b1[k].j != drag_only(k)).count();
        assert!(with_stress > b1.len() / 2, "{with_stress} of {}", b1.len());
    }

    /// Regression (the 25-km runs' step-setting cells, which circle at 0.5–0.7 m/s by
    /// the coasts). The viscous-plastic stress dissipates (σ : ε̇ ≥ 0), so ice at rest must
    /// resist a cell that moves through it: negative stress power. With the strain rates at the
    /// stress points referred to the parent cell's own velocity, the cell's velocity enters
    /// them only through −u_i Σ_k a_k ∇W(q − r_k), the gradient of the neighbours' kernel sum
    /// at q; truncated at the 20 nearest neighbours with L = 1.5 Δx that sum falls off outward
    /// and its gradient has the wrong sign, so the stress pushes the cell along its own motion
    /// (≈ +0.18 N/m² at 0.1 m/s in the open pack). Over 45 neighbours the sums are complete
    /// enough to dissipate, and so does the interpolated reference ⟨u⟩(q) over 20.
    #[test]
    fn regression_twenty_neighbour_sums_with_the_parent_reference_push_a_cell_along_its_motion() {
        use StressRefKind::{Interpolated, Parent};
        // the paper's 20 neighbours, parent reference: anti-dissipative in the open pack
        let [lo, _] = own_motion_stress_power(Parent, 8, 0.1, 20);
        assert!(lo > 0.01, "open pack, 20 neighbours: {lo} W/m²");
        for col in [0, 1, 2, 8] {
            let [_, hi] = own_motion_stress_power(Parent, col, 0.1, 45);
            assert!(hi < -0.01, "column {col}, 45 neighbours: {hi} W/m²");
            let [_, hi] = own_motion_stress_power(Interpolated, col, 0.1, 20);
            assert!(
                hi < -1e-3,
                "column {col}, interpolated reference: {hi} W/m²"
            );
        }
    }

    /// Ice at rest with a thickness rising linearly along x: the strain rates vanish, so the
    /// stress is the isotropic −P/2 (Hibler 1979, P_r = P) and its divergence is the analytic
    /// −∇P/2 = −(P* ∂h/∂x / 2, 0). This pins the magnitude of the whole chain (h and A to the
    /// stress points, the strength, the four-point gradient) for each interpolation.
    /// The literal un-normalised sums have a gain of about 0.94 over 20 neighbours at
    /// L = 1.5Δx; through exp(−C(1 − A)) with C = 20 that leaves 30 % of the strength of a
    /// compact pack (the bug this test found). Shepard fixes A but pulls the interpolated h
    /// toward the parent cell: 85 % of the gradient. The linear (MLS) fit is exact.
    fn strength_gradient_at_rest(si: StressInterpolation) -> f64 {
        let mut cfg = Config::from_toml_str("", &[PAPER.into()]).unwrap();
        cfg.grid.nx = 24;
        cfg.grid.ny = 24;
        cfg.ice = IceInit::Uniform { h_m: 2.0, a: 1.0 };
        cfg.wind = VectorFieldConfig::Zero;
        cfg.sph.stress_interpolation = si;
        let d = dynamics(&cfg);
        let mut init = crate::scenario::build(&cfg).unwrap();
        let g = 1e-6; // 1 m of thickness per 1000 km
        let x0 = init.cells.x[0];
        for i in 0..init.cells.len() {
            init.cells.h[i] = 2.0 + g * (init.cells.x[i] - x0);
        }
        let (_, pts) = state_of(&d, &init.cells);
        let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, 20);
        let want = -cfg.physics.p_star() * g / 2.0;
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for j in 8..16 {
            for i in 8..16 {
                let t = d.terms(0.0, j * 24 + i, nl.of(j * 24 + i), &pts);
                let r = t.stress_div[0] / want;
                (lo, hi) = (lo.min(r), hi.max(r));
                assert!(
                    t.stress_div[1].abs() < 1e-6 * want.abs(),
                    "{si:?} cell ({i},{j}): y component {}",
                    t.stress_div[1]
                );
            }
        }
        assert!(
            hi - lo < 1e-6,
            "{si:?}: ratio varies {lo}..{hi} over the interior"
        );
        lo
    }

    #[test]
    fn ice_at_rest_feels_minus_half_the_strength_gradient() {
        let linear = strength_gradient_at_rest(StressInterpolation::Linear);
        assert!((linear - 1.0).abs() < 1e-9, "linear: {linear}");
        let shepard = strength_gradient_at_rest(StressInterpolation::Shepard);
        assert!((0.80..0.90).contains(&shepard), "shepard: {shepard}");
        let literal = strength_gradient_at_rest(StressInterpolation::Literal);
        assert!((0.25..0.35).contains(&literal), "literal: {literal}");
    }
}
