//! The 1-D ridging test case and its analytic steady state, and the score of a run against it
//! (`scenarios/ridging.toml`).
//!
//! # The case
//!
//! Compact ice (A = 1, mean thickness h₀) of length L₀ lies in a closed channel and is pushed by
//! a uniform wind U along +x onto the downwind wall; f = 0, the ocean is at rest, there are no
//! turning angles. In the steady state the ice is at rest and the water stress vanishes, so the
//! air stress alone is balanced by the internal stress:
//!
//! ∂σ_xx/∂x + τ_a = 0,  τ_a = ρ_a C_a |U|²            ([`RidgingCase::tau_air`]).
//!
//! The ice is in uniaxial plastic compression (ε̇_xx < 0, ε̇_yy = ε̇_xy = 0). With the strain
//! rates of docs/model.md §3, D_D = D_T = ε̇_xx, D_S = 0 and Δ = |ε̇_xx| √(1 + e⁻²); on the yield
//! curve ζ = P/(2Δ), η = ζ/e², and with the replacement pressure P_r = 2Δζ = P:
//!
//! σ_xx = (ζ + η) ε̇_xx − P/2 = −k P,  k = (1 + √(1 + e⁻²))/2   ([`RidgingCase::k`]),
//!
//! with the strength P = P* h exp(−C(1 − A)) = P* h at A = 1. Let s be the distance from the
//! upwind edge of the ice (free, σ_xx = 0 there). Integrating the balance from the edge gives
//! k P* h(s) = τ_a s where the ice has yielded; where τ_a s < k P* h₀ the ice is undeformed.
//! So
//!
//! h(s) = max(h₀, τ_a s/(k P*)) for 0 ≤ s ≤ L_f, and no ice beyond ([`RidgingCase::h_at`]):
//!
//! - the first ℓ = k P* h₀/τ_a stays undeformed ([`RidgingCase::undeformed_length_m`]);
//! - the volume per unit width, V(s) = ∫₀^s h ds' = h₀ s for s ≤ ℓ and
//!   h₀ ℓ + h₀ (s² − ℓ²)/(2ℓ) beyond ([`RidgingCase::volume_to`]), equals h₀ L₀ at the final
//!   length L_f = √(ℓ (2L₀ − ℓ)) ([`RidgingCase::final_length_m`]);
//! - h at the wall is h₀ L_f/ℓ ([`RidgingCase::wall_thickness_m`]).
//!
//! When ℓ ≥ L₀ the wind cannot deform the ice: L_f = L₀ and h = h₀ throughout. The ice density,
//! the water drag and Δ_min do not enter the steady state; they set how the model gets there
//! (with the replacement pressure ice at rest carries no stress, so a model's "steady" pack
//! creeps at strain rates of order Δ_min, a speed of order Δ_min L_f ≈ 1 mm/s).
//!
//! With the defaults (P* = 27.5 kPa, e = 2, h₀ = 1 m, L₀ = 500 km, U = 10 m/s, ρ_a = 1.3,
//! C_a = 1.2 × 10⁻³): τ_a = 0.156 N m⁻², k = 1.0590, ℓ = 186.7 km, L_f = 389.7 km,
//! h_wall = 2.087 m.
//!
//! # The score ([`score`], [`score_trajectories`])
//!
//! The run's cells lie in a channel of width W with `rows` cells across it
//! ([`Channel`]); a cell of area a_i spans δ_i = a_i · rows/W along the channel.
//!
//! - **Upwind edge** of the ice as the model places it: x_e = min_i (x_i + δ_i/2 − A_i δ_i).
//!   A cell with A_i < 1 holds open water as well as ice: at the upwind edge that is the lead
//!   opening between the ice and the upwind wall, so its ice lies on the downwind part of its
//!   span (for A_i = 1 the edge is x_i − δ_i/2). Each cell's distance from it is s_i = x_i − x_e,
//!   taken at the cell's centre.
//! - **Ramp error**: over the cells with ℓ < s_i ≤ L_f (the ramp, by cell centre), the rms of
//!   h_i/h̄_i − 1, where h̄_i = [V(s_i + δ_i/2) − V(s_i − δ_i/2)]/δ_i is the analytic profile's
//!   mean over the cell's own span (a cell's h is a mean over its area; V is flat beyond L_f).
//!   NaN without ramp cells. Cells with s_i > L_f, where the steady state has no ice, are
//!   counted apart.
//! - **Length** of the ice: Σ A_i a_i/W from the ice areas, and max(x_i + δ_i/2) − x_e from the
//!   positions.
//! - **Undeformed part** (cells with s_i ≤ ℓ): the thickness of its ice Σ a_i h_i/Σ a_i A_i
//!   (h₀ if undeformed, whatever open water the cells hold) and the area-weighted compactness
//!   Σ a_i A_i/Σ a_i (NaN without such cells).
//! - **Largest speed** max_i √(u_i² + v_i²).
//! - **Relative volume change** Σ a_i h_i/V₀ − 1, with V₀ the initial volume: h₀ L₀ W for
//!   [`score`] with [`RidgingCase::initial_volume_m3`], the first record's Σ a h for
//!   [`score_trajectories`] unless it is given one.

use anyhow::{Result, bail};

use crate::io::trajectories::Trajectories;

/// The parameters of the ridging case (SI units). The default is the case of
/// `scenarios/ridging.toml`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RidgingCase {
    /// Ice strength constant P*, N m⁻².
    pub p_star: f64,
    /// Strength concentration parameter C (enters only where A < 1).
    pub strength_c: f64,
    /// Yield-ellipse aspect ratio e.
    pub ellipse_e: f64,
    /// Δ_min, s⁻¹ (the model's creep; not in the steady state).
    pub delta_min: f64,
    /// Ice density ρ_i, kg m⁻³ (not in the steady state).
    pub rho_ice: f64,
    /// Air density ρ_a, kg m⁻³.
    pub rho_air: f64,
    /// Air drag coefficient C_a.
    pub drag_air: f64,
    /// Water drag coefficient C_w (not in the steady state).
    pub drag_water: f64,
    /// Wind speed U along +x, m/s.
    pub wind_ms: f64,
    /// Initial mean thickness h₀, m.
    pub h0_m: f64,
    /// Initial compactness (1: the analytic state assumes compact ice).
    pub a0: f64,
    /// Initial length of the ice L₀, m.
    pub length_m: f64,
    /// Length of the box, m (the ice starts against its upwind wall).
    pub box_length_m: f64,
}

impl Default for RidgingCase {
    fn default() -> Self {
        RidgingCase {
            p_star: 27_500.0,
            strength_c: 20.0,
            ellipse_e: 2.0,
            delta_min: 2e-9,
            rho_ice: 900.0,
            rho_air: 1.3,
            drag_air: 1.2e-3,
            drag_water: 5.5e-3,
            wind_ms: 10.0,
            h0_m: 1.0,
            a0: 1.0,
            length_m: 500_000.0,
            box_length_m: 600_000.0,
        }
    }
}

impl RidgingCase {
    /// The case a run's configuration sets up, with the channel it runs in: a box domain, a
    /// uniform wind along +x, uniform initial ice over the cell grid (its `nx` columns give L₀)
    /// starting at the upwind wall. Anything else is an error naming the key.
    pub fn from_config(cfg: &crate::config::Config) -> Result<(RidgingCase, Channel)> {
        use crate::config::IceInit;
        use crate::forcing::VectorFieldConfig;
        let d = &cfg.domain;
        if d.kind != crate::geo::DomainKind::Box {
            let kind = format!("{:?}", d.kind).to_lowercase();
            bail!("a ridging run needs `domain.kind = \"box\"`, got \"{kind}\"");
        }
        let VectorFieldConfig::Uniform { u_ms, v_ms } = cfg.wind else {
            bail!("a ridging run needs `wind.kind = \"uniform\"`");
        };
        if v_ms != 0.0 || u_ms <= 0.0 {
            bail!(
                "a ridging run needs a wind along +x (`wind.u_ms` > 0, `wind.v_ms` = 0), got ({u_ms}, {v_ms}) m/s"
            );
        }
        let IceInit::Uniform { h_m, a } = cfg.ice else {
            bail!("a ridging run needs `ice.kind = \"uniform\"`");
        };
        let p = &cfg.physics;
        let g = &cfg.grid;
        let case = RidgingCase {
            p_star: p.p_star(),
            strength_c: p.strength_c,
            ellipse_e: p.ellipse_e,
            delta_min: p.delta_min,
            rho_ice: p.rho_ice,
            rho_air: p.rho_air,
            drag_air: p.cg,
            drag_water: p.cw,
            wind_ms: u_ms,
            h0_m: h_m,
            a0: a,
            length_m: g.nx as f64 * g.dx_m,
            box_length_m: d.xmax_m - d.xmin_m,
        };
        let channel = Channel {
            width_m: d.ymax_m - d.ymin_m,
            rows: g.ny,
        };
        Ok((case, channel))
    }

    /// The air stress τ_a = ρ_a C_a |U|², N m⁻².
    pub fn tau_air(&self) -> f64 {
        self.rho_air * self.drag_air * self.wind_ms * self.wind_ms
    }

    /// The uniaxial compression factor k = (1 + √(1 + e⁻²))/2: σ_xx = −kP.
    pub fn k(&self) -> f64 {
        (1.0 + (1.0 + self.ellipse_e.powi(-2)).sqrt()) / 2.0
    }

    /// The undeformed length ℓ = k P* h₀/τ_a, m.
    pub fn undeformed_length_m(&self) -> f64 {
        self.k() * self.p_star * self.h0_m / self.tau_air()
    }

    /// The final length L_f = √(ℓ(2L₀ − ℓ)), or L₀ when ℓ ≥ L₀, m.
    pub fn final_length_m(&self) -> f64 {
        let l = self.undeformed_length_m();
        if l >= self.length_m {
            self.length_m
        } else {
            (l * (2.0 * self.length_m - l)).sqrt()
        }
    }

    /// The thickness at the wall, h₀ L_f/ℓ (h₀ when the ice does not deform), m.
    pub fn wall_thickness_m(&self) -> f64 {
        let l = self.undeformed_length_m();
        self.h0_m * (self.final_length_m() / l).max(1.0)
    }

    /// The analytic steady thickness at distance `s` from the upwind edge:
    /// max(h₀, τ_a s/(kP*)) on [0, L_f], 0 outside, m.
    pub fn h_at(&self, s: f64) -> f64 {
        if !(0.0..=self.final_length_m()).contains(&s) {
            return 0.0;
        }
        self.h0_m.max(self.tau_air() * s / (self.k() * self.p_star))
    }

    /// The steady volume per unit width from the upwind edge to `s`, V(s) = ∫₀^s h ds'
    /// (exact: h₀s to ℓ, then h₀ℓ + h₀(s² − ℓ²)/(2ℓ)), with s clamped to [0, L_f], m².
    pub fn volume_to(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.final_length_m());
        let l = self.undeformed_length_m();
        if s <= l {
            self.h0_m * s
        } else {
            self.h0_m * l + self.h0_m * (s * s - l * l) / (2.0 * l)
        }
    }

    /// The distance s at which V(s) = `v` (the inverse of [`Self::volume_to`]), for
    /// 0 ≤ v ≤ h₀L₀, m.
    pub fn s_of_volume(&self, v: f64) -> f64 {
        let l = self.undeformed_length_m();
        if v <= self.h0_m * l {
            v / self.h0_m
        } else {
            (2.0 * l * v / self.h0_m - l * l).sqrt()
        }
    }

    /// The analytic profile's mean thickness over [s0, s1], m.
    pub fn mean_h(&self, s0: f64, s1: f64) -> f64 {
        (self.volume_to(s1) - self.volume_to(s0)) / (s1 - s0)
    }

    /// The initial volume of ice in a channel, h₀ L₀ W, m³.
    pub fn initial_volume_m3(&self, channel: &Channel) -> f64 {
        self.h0_m * self.length_m * channel.width_m
    }

    /// A pack laid out exactly on the steady profile: columns of equal mass (h₀ · `cell_m` per
    /// unit width, L₀/`cell_m` of them) from the upwind edge at `x_edge`, each `channel.rows`
    /// cells across, with h the profile's mean over the column, A = 1 and at rest.
    pub fn steady_pack(&self, channel: &Channel, cell_m: f64, x_edge: f64) -> Pack {
        let n = (self.length_m / cell_m).round() as usize;
        let w = channel.width_m / channel.rows as f64;
        let mut p = Pack::default();
        for j in 0..n {
            let s0 = self.s_of_volume(self.h0_m * cell_m * j as f64);
            let s1 = self.s_of_volume(self.h0_m * cell_m * (j + 1) as f64);
            for _ in 0..channel.rows {
                p.x.push(x_edge + 0.5 * (s0 + s1));
                p.h.push(self.h0_m * cell_m / (s1 - s0));
                p.a.push(1.0);
                p.area.push((s1 - s0) * w);
                p.u.push(0.0);
                p.v.push(0.0);
            }
        }
        p
    }
}

/// The channel the ice lies in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Channel {
    /// Width across the channel (along y), m.
    pub width_m: f64,
    /// Cells across the channel.
    pub rows: usize,
}

impl Channel {
    /// The channel of `scenarios/ridging.toml`: 200 km wide, 8 cells across.
    pub fn scenario() -> Channel {
        Channel {
            width_m: 200_000.0,
            rows: 8,
        }
    }
}

/// The cells of one state: position along the channel, mean thickness, compactness, area and
/// velocity.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Pack {
    /// Position along the channel, m.
    pub x: Vec<f64>,
    /// Mean thickness, m.
    pub h: Vec<f64>,
    /// Compactness.
    pub a: Vec<f64>,
    /// Cell area, m².
    pub area: Vec<f64>,
    /// Velocity along x, m/s.
    pub u: Vec<f64>,
    /// Velocity along y, m/s.
    pub v: Vec<f64>,
}

impl Pack {
    /// The cells that exist at output time `k` of a trajectory record.
    pub fn from_trajectories(t: &Trajectories, k: usize) -> Pack {
        let mut p = Pack::default();
        for r in 0..t.ids.len() {
            let i = t.at(r, k);
            if t.x[i].is_finite() {
                p.x.push(t.x[i]);
                p.h.push(t.h[i]);
                p.a.push(t.a[i]);
                p.area.push(t.area[i]);
                p.u.push(t.u[i]);
                p.v.push(t.v[i]);
            }
        }
        p
    }

    /// Ice volume Σ a·h, m³.
    pub fn volume(&self) -> f64 {
        self.area.iter().zip(&self.h).map(|(a, h)| a * h).sum()
    }
}

/// A state scored against the steady profile (module doc).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RidgingScore {
    /// The upwind edge of the ice x_e, m (module doc).
    pub upwind_edge_m: f64,
    /// Rms of h/h̄ − 1 over the ramp cells (NaN without any).
    pub ramp_rms_rel_error: f64,
    /// Cells on the ramp (centre beyond ℓ, within L_f).
    pub ramp_cells: usize,
    /// Cells beyond L_f, where the steady state has no ice.
    pub beyond_cells: usize,
    /// Ice length Σ A a/W, m.
    pub length_from_area_m: f64,
    /// Ice length from the positions and spans, m.
    pub length_from_positions_m: f64,
    /// Ice thickness Σ a h/Σ a A of the undeformed part (centre within ℓ), m.
    pub undeformed_mean_h_m: f64,
    /// Area-weighted mean A of the undeformed part.
    pub undeformed_mean_a: f64,
    /// Cells of the undeformed part.
    pub undeformed_cells: usize,
    /// Largest cell speed, m/s.
    pub max_speed_ms: f64,
    /// Σ a h/V₀ − 1.
    pub volume_change_rel: f64,
}

/// Score `pack` against the steady profile of `case` in `channel`, with the initial volume
/// `initial_volume_m3` (module doc).
pub fn score(
    case: &RidgingCase,
    channel: &Channel,
    pack: &Pack,
    initial_volume_m3: f64,
) -> Result<RidgingScore> {
    let n = pack.x.len();
    if n == 0 {
        bail!("no cells to score");
    }
    if [&pack.h, &pack.a, &pack.area, &pack.u, &pack.v]
        .iter()
        .any(|c| c.len() != n)
    {
        bail!("the pack's arrays differ in length");
    }
    let span = |i: usize| pack.area[i] * channel.rows as f64 / channel.width_m;
    let edge = (0..n)
        .map(|i| pack.x[i] + (0.5 - pack.a[i]) * span(i))
        .fold(f64::INFINITY, f64::min);
    let far = (0..n)
        .map(|i| pack.x[i] + 0.5 * span(i))
        .fold(f64::NEG_INFINITY, f64::max);
    let (l, lf) = (case.undeformed_length_m(), case.final_length_m());
    let (mut sq, mut ramp, mut beyond) = (0.0, 0usize, 0usize);
    let (mut und_a, mut und_h, mut und_conc, mut und) = (0.0, 0.0, 0.0, 0usize);
    for i in 0..n {
        let s = pack.x[i] - edge;
        if s > lf {
            beyond += 1;
        } else if s > l {
            let d = span(i);
            let hbar = case.mean_h(s - 0.5 * d, s + 0.5 * d);
            sq += (pack.h[i] / hbar - 1.0).powi(2);
            ramp += 1;
        } else {
            und_a += pack.area[i];
            und_h += pack.area[i] * pack.h[i];
            und_conc += pack.area[i] * pack.a[i];
            und += 1;
        }
    }
    let max_speed = (0..n)
        .map(|i| pack.u[i].hypot(pack.v[i]))
        .fold(0.0, f64::max);
    Ok(RidgingScore {
        upwind_edge_m: edge,
        ramp_rms_rel_error: if ramp > 0 {
            (sq / ramp as f64).sqrt()
        } else {
            f64::NAN
        },
        ramp_cells: ramp,
        beyond_cells: beyond,
        length_from_area_m: pack
            .area
            .iter()
            .zip(&pack.a)
            .map(|(s, a)| s * a)
            .sum::<f64>()
            / channel.width_m,
        length_from_positions_m: far - edge,
        undeformed_mean_h_m: und_h / und_conc,
        undeformed_mean_a: und_conc / und_a,
        undeformed_cells: und,
        max_speed_ms: max_speed,
        volume_change_rel: pack.volume() / initial_volume_m3 - 1.0,
    })
}

/// Score the last output time of a run's trajectories that holds cells against the initial
/// volume `initial_volume_m3`, or the first record's where `None` (a `crash-state.nc` holds
/// only the last good state: give it [`RidgingCase::initial_volume_m3`]).
pub fn score_trajectories(
    case: &RidgingCase,
    channel: &Channel,
    t: &Trajectories,
    initial_volume_m3: Option<f64>,
) -> Result<RidgingScore> {
    let Some(last) = (0..t.times_s.len())
        .rev()
        .find(|&k| (0..t.ids.len()).any(|r| t.x[t.at(r, k)].is_finite()))
    else {
        bail!("the trajectories hold no cells");
    };
    let v0 = initial_volume_m3.unwrap_or_else(|| Pack::from_trajectories(t, 0).volume());
    score(case, channel, &Pack::from_trajectories(t, last), v0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-300)
    }

    /// The default numbers by hand: τ_a = 1.3 · 1.2e-3 · 10² = 0.156 N/m²,
    /// k = (1 + √1.25)/2 = 1.0590169943749475, ℓ = k · 27 500 · 1/0.156 = 186 685.688 m,
    /// L_f = √(ℓ (10⁶ − ℓ)) = 389 659.007 m, h_wall = L_f/ℓ = 2.087246 m.
    #[test]
    fn default_numbers_match_the_hand_computation() {
        let c = RidgingCase::default();
        assert!(close(c.tau_air(), 0.156, 1e-14), "{}", c.tau_air());
        assert!(close(c.k(), 1.059_016_994_374_947_5, 1e-15), "{}", c.k());
        let l = c.undeformed_length_m();
        let lf = c.final_length_m();
        let hw = c.wall_thickness_m();
        eprintln!("ℓ = {l:.3} m, L_f = {lf:.3} m, h_wall = {hw:.6} m");
        assert!(close(l, 186_685.688, 1e-8), "{l}");
        assert!(close(lf, 389_659.007, 1e-8), "{lf}");
        assert!(close(hw, 2.087_246, 1e-6), "{hw}");
        // the brief's rounded values
        assert!((l / 1e3 - 186.7).abs() < 0.05);
        assert!((lf / 1e3 - 389.7).abs() < 0.05);
        assert!((hw - 2.087).abs() < 5e-4);
        // the wall value is the profile's end
        assert!(close(c.h_at(lf), hw, 1e-14));
        assert_eq!(c.h_at(lf * (1.0 + 1e-12)), 0.0);
        assert_eq!(c.h_at(-1.0), 0.0);
    }

    #[test]
    fn the_profile_conserves_volume() {
        let c = RidgingCase::default();
        let (l, lf, h0) = (c.undeformed_length_m(), c.final_length_m(), c.h0_m);
        let v0 = h0 * c.length_m;
        // exact piecewise integral, written out: h₀ℓ + τ_a (L_f² − ℓ²)/(2kP*)
        let exact = h0 * l + c.tau_air() * (lf * lf - l * l) / (2.0 * c.k() * c.p_star);
        assert!(close(exact, v0, 1e-12), "{exact} vs {v0}");
        assert!(close(c.volume_to(lf), v0, 1e-12));
        // midpoint quadrature of h_at, split at ℓ (exact on each linear piece)
        let quad = |a: f64, b: f64, n: usize| {
            let d = (b - a) / n as f64;
            (0..n)
                .map(|i| c.h_at(a + (i as f64 + 0.5) * d) * d)
                .sum::<f64>()
        };
        let q = quad(0.0, l, 1000) + quad(l, lf, 1000);
        assert!(close(q, v0, 1e-12), "{q} vs {v0}");
        // and unsplit, fine: the kink costs O(d²)
        let q = quad(0.0, lf, 1_000_000);
        assert!(close(q, v0, 1e-10), "{q} vs {v0}");
        // the inverse of V
        for s in [0.0, 1e3, l, 0.5 * (l + lf), lf] {
            assert!((c.s_of_volume(c.volume_to(s)) - s).abs() < 1e-6, "{s}");
        }
    }

    #[test]
    fn the_profile_is_continuous_at_l() {
        let c = RidgingCase::default();
        let l = c.undeformed_length_m();
        let (below, at, above) = (
            c.h_at(l * (1.0 - 1e-12)),
            c.h_at(l),
            c.h_at(l * (1.0 + 1e-12)),
        );
        assert_eq!(below, c.h0_m);
        assert!(close(at, c.h0_m, 1e-15));
        assert!(close(above, c.h0_m, 1e-11));
        // the ramp's slope is τ_a/(kP*)
        let d = 1e3;
        let slope = (c.h_at(l + 2.0 * d) - c.h_at(l + d)) / d;
        assert!(close(slope, c.tau_air() / (c.k() * c.p_star), 1e-9));
    }

    #[test]
    fn weak_wind_leaves_the_ice_undeformed() {
        let c = RidgingCase {
            wind_ms: 1.0,
            ..Default::default()
        };
        assert!(c.undeformed_length_m() > c.length_m);
        assert_eq!(c.final_length_m(), c.length_m);
        assert_eq!(c.wall_thickness_m(), c.h0_m);
        assert!(close(c.volume_to(c.length_m), c.h0_m * c.length_m, 1e-15));
    }

    #[test]
    fn the_steady_pack_scores_zero() {
        let c = RidgingCase::default();
        let ch = Channel::scenario();
        let p = c.steady_pack(&ch, 25e3, 210e3);
        assert_eq!(p.x.len(), 20 * 8);
        // equal masses
        for i in 0..p.x.len() {
            assert!(close(p.area[i] * p.h[i], 25e3 * 25e3, 1e-12), "cell {i}");
        }
        let s = score(&c, &ch, &p, c.initial_volume_m3(&ch)).unwrap();
        eprintln!("{s:?}");
        assert!(s.ramp_rms_rel_error < 1e-13, "{}", s.ramp_rms_rel_error);
        // 7 columns end by 175 km < ℓ; the 8th spans [175, 199.56] km, centre 187.28 > ℓ
        assert_eq!(s.undeformed_cells, 7 * 8);
        assert_eq!(s.ramp_cells, 13 * 8);
        assert_eq!(s.beyond_cells, 0);
        assert!((s.upwind_edge_m - 210e3).abs() < 1e-6);
        assert!(close(s.length_from_area_m, 389_659.007, 1e-8));
        assert!(close(s.length_from_positions_m, 389_659.007, 1e-8));
        assert!(close(s.undeformed_mean_h_m, 1.0, 1e-14));
        assert!(close(s.undeformed_mean_a, 1.0, 1e-14));
        assert_eq!(s.max_speed_ms, 0.0);
        assert!(s.volume_change_rel.abs() < 1e-14, "{}", s.volume_change_rel);
    }

    /// `scenarios/ridging.toml` sets up the default case in the scenario's channel.
    #[test]
    fn the_scenario_is_the_default_case() {
        let cfg = crate::scenario::read("scenarios/ridging.toml", &[]).unwrap();
        let (c, ch) = RidgingCase::from_config(&cfg).unwrap();
        assert_eq!(c, RidgingCase::default());
        assert_eq!((ch.width_m, ch.rows), (200e3, 8));
        let bad = crate::scenario::read("free-drift", &[]).unwrap();
        let e = RidgingCase::from_config(&bad).unwrap_err().to_string();
        assert!(e.contains("ridging run needs"), "{e}");
    }

    /// The steady pack whose upwind column took up a lead: each of its cells keeps its ice and
    /// its downwind side and spans 1/0.6 times as far upwind (A = 0.6, h = 0.6 m). The ice edge,
    /// the ramp, the ice length and the thickness of the undeformed ice stay those of the
    /// steady pack; only the undeformed compactness drops.
    #[test]
    fn a_lead_at_the_upwind_edge_moves_neither_the_ice_edge_nor_the_ramp() {
        let c = RidgingCase::default();
        let ch = Channel::scenario();
        let base = c.steady_pack(&ch, 25e3, 210e3);
        let s0 = score(&c, &ch, &base, c.initial_volume_m3(&ch)).unwrap();
        let mut p = base.clone();
        let first = p.x.iter().cloned().fold(f64::INFINITY, f64::min);
        let a = 0.6;
        for i in 0..p.x.len() {
            if p.x[i] == first {
                let span = p.area[i] * 8.0 / 200e3;
                p.x[i] -= 0.5 * span * (1.0 / a - 1.0);
                p.area[i] /= a;
                p.h[i] *= a;
                p.a[i] = a;
            }
        }
        let s = score(&c, &ch, &p, c.initial_volume_m3(&ch)).unwrap();
        assert!(
            (s.upwind_edge_m - 210e3).abs() < 1e-6,
            "{}",
            s.upwind_edge_m
        );
        assert!(s.ramp_rms_rel_error < 1e-13, "{}", s.ramp_rms_rel_error);
        assert_eq!((s.ramp_cells, s.undeformed_cells), (13 * 8, 7 * 8));
        assert!(close(s.length_from_area_m, s0.length_from_area_m, 1e-12));
        assert!(close(s.undeformed_mean_h_m, 1.0, 1e-14));
        // 7 columns of 25 km, the first now 25/0.6 km at A = 0.6
        let want = (6.0 * 25.0 + 25.0) / (6.0 * 25.0 + 25.0 / a);
        assert!(
            close(s.undeformed_mean_a, want, 1e-12),
            "{}",
            s.undeformed_mean_a
        );
        assert!(s.volume_change_rel.abs() < 1e-14);
    }

    #[test]
    fn a_perturbed_pack_scores_the_perturbation() {
        let c = RidgingCase::default();
        let ch = Channel::scenario();
        let base = c.steady_pack(&ch, 25e3, 210e3);
        let l = c.undeformed_length_m();
        // 1 % thicker on the ramp (centres beyond ℓ = 186.7 km from the edge at 210 km), the
        // areas kept: 13 of 20 columns gain 1 % of their volume
        let mut p = base.clone();
        for i in 0..p.x.len() {
            if p.x[i] - 210e3 > l {
                p.h[i] *= 1.01;
            }
        }
        p.u[5] = 0.3;
        p.v[5] = -0.4;
        let s = score(&c, &ch, &p, c.initial_volume_m3(&ch)).unwrap();
        assert!(
            close(s.ramp_rms_rel_error, 0.01, 1e-12),
            "{}",
            s.ramp_rms_rel_error
        );
        assert!(close(s.volume_change_rel, 0.01 * 13.0 / 20.0, 1e-12));
        assert!(close(s.max_speed_ms, 0.5, 1e-15));
        assert!(close(s.undeformed_mean_h_m, 1.0, 1e-14));
        // alternating ±2 % on the ramp: rms 2 %; thinner undeformed ice by 3 %, A = 0.9 behind
        // the upwind column (A < 1 there would move the ice edge)
        let mut p = base.clone();
        let mut k = 0;
        for i in 0..p.x.len() {
            if p.x[i] - 210e3 > l {
                p.h[i] *= if (i / 8) % 2 == 0 { 1.02 } else { 0.98 };
                k += 1;
            } else {
                p.h[i] *= 0.97;
                if p.x[i] - 210e3 > 25e3 {
                    p.a[i] = 0.9;
                }
            }
        }
        assert_eq!(k, 13 * 8);
        let s = score(&c, &ch, &p, c.initial_volume_m3(&ch)).unwrap();
        assert!(
            close(s.ramp_rms_rel_error, 0.02, 1e-12),
            "{}",
            s.ramp_rms_rel_error
        );
        // 7 equal columns of 0.97 m, six of them at A = 0.9: ice 0.97·7/6.4 m thick
        let a_mean = (6.0 * 0.9 + 1.0) / 7.0;
        assert!(close(s.undeformed_mean_h_m, 0.97 / a_mean, 1e-14));
        assert!(close(s.undeformed_mean_a, a_mean, 1e-14));
        // columns 7..19: the six even ones at +2 %, the seven odd ones at −2 %; columns 0..6 at
        // −3 %
        let dv = (6.0 * 0.02 - 7.0 * 0.02 - 7.0 * 0.03) / 20.0;
        assert!(
            close(s.volume_change_rel, dv, 1e-12),
            "{}",
            s.volume_change_rel
        );
        // a pack at the upwind wall, undeformed over L₀: length L₀, all of ℓ undeformed
        let flat = RidgingCase { wind_ms: 1.0, ..c }.steady_pack(&ch, 25e3, 0.0);
        let s = score(&c, &ch, &flat, c.initial_volume_m3(&ch)).unwrap();
        assert!(close(s.length_from_area_m, 500e3, 1e-14));
        assert!(close(s.length_from_positions_m, 500e3, 1e-14));
        // centres 12.5, 37.5, …, 162.5 km are within ℓ; 187.5 … 387.5 km on the ramp (L_f =
        // 389.66 km); 412.5 … 487.5 km beyond
        assert_eq!(s.undeformed_cells, 7 * 8);
        assert_eq!(s.ramp_cells, 9 * 8);
        assert_eq!(s.beyond_cells, 4 * 8);
        assert!(s.ramp_rms_rel_error.is_finite());
    }

    /// A two-record trajectory, the initial flat pack then the steady pack (same cells), with
    /// a third record where the cells no longer exist: the last record with cells is scored
    /// against the first record's volume.
    #[test]
    fn trajectories_are_scored_at_their_last_record() {
        let c = RidgingCase::default();
        let ch = Channel::scenario();
        let flat = RidgingCase { wind_ms: 1.0, ..c }.steady_pack(&ch, 25e3, 0.0);
        let steady = c.steady_pack(&ch, 25e3, 210e3);
        let n = flat.x.len();
        let start = chrono::NaiveDate::from_ymd_opt(2000, 1, 1)
            .unwrap()
            .and_hms_opt(0, 0, 0)
            .unwrap();
        let mut t = Trajectories::empty(start, vec![0.0, 86_400.0, 172_800.0]);
        t.ids = (0..n as u64).collect();
        let col = |f: fn(&Pack) -> &Vec<f64>| -> Vec<f64> {
            (0..n)
                .flat_map(|i| [f(&flat)[i], f(&steady)[i], f64::NAN])
                .collect()
        };
        t.x = col(|p| &p.x);
        t.y = vec![0.0; 3 * n];
        t.u = col(|p| &p.u);
        t.v = col(|p| &p.v);
        t.h = col(|p| &p.h);
        t.a = col(|p| &p.a);
        t.area = col(|p| &p.area);
        assert_eq!(Pack::from_trajectories(&t, 1), steady);
        let s = score_trajectories(&c, &ch, &t, None).unwrap();
        assert!(s.ramp_rms_rel_error < 1e-13);
        assert!(s.volume_change_rel.abs() < 1e-14);
        assert!((s.upwind_edge_m - 210e3).abs() < 1e-6);
        let mut none = t.clone();
        none.x.iter_mut().for_each(|x| *x = f64::NAN);
        assert!(score_trajectories(&c, &ch, &none, None).is_err());
    }

    #[test]
    fn the_score_rejects_empty_and_ragged_packs() {
        let c = RidgingCase::default();
        let ch = Channel::scenario();
        assert!(score(&c, &ch, &Pack::default(), 1.0).is_err());
        let mut p = c.steady_pack(&ch, 25e3, 0.0);
        p.u.pop();
        assert!(score(&c, &ch, &p, 1.0).is_err());
    }
}
