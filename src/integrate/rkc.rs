//! Second-order Runge–Kutta–Chebyshev (RKC2) stepper for stiff, near-parabolic cell systems.
//!
//! This file holds the damped Chebyshev stepper [`Rkc`] (Sommeijer, Shampine & Verwer 1997,
//! "RKC: an explicit solver for parabolic PDEs", J. Comput. Appl. Math. 88; Verwer, Sommeijer &
//! Hundsdorfer 2004). It is an explicit alternative to [`super::Rkf45`] for systems whose Jacobian
//! has large, nearly real negative eigenvalues (the viscous-plastic rheology acts as a nonlinear
//! diffusion of momentum). An s-stage step is stable for h·ρ ≤ β(s) ≈ 0.653 (s² − 1), where ρ is
//! the spectral radius of the Jacobian, so the cost per unit time grows like √ρ instead of ρ.
//!
//! It holds the Chebyshev recursion, the spectral-radius estimate, the stage-count choice and
//! the stability cap on the step, and RKC's constants of the step-size controller; the adaptive
//! loop is [`super::Adaptive`]. Each step
//! * estimates ρ by a nonlinear power iteration on F in the tolerance-weighted norm (warm-started
//!   from the previous dominant vector; redone at the start of every call, every
//!   [`RHO_REFRESH_STEPS`] accepted steps and after every rejection),
//! * picks the smallest s ≥ 2 whose damped stability bound covers 1.2 ρ h (reducing h if even
//!   `max_stages` stages are not enough),
//! * advances with the three-term Chebyshev recursion, and
//! * tests the RKC2 local error estimate (1/15)[12 (yₙ − yₙ₊₁) + 6 h (Fₙ + Fₙ₊₁)] against
//!   per-component *absolute* tolerances (an estimate of order k = 3).
//!
//! The spectral direction of the last estimate warm-starts the next one, across calls too: it
//! is the stepper's [`Stepper::memory`], so a checkpoint saves it.

use super::{Branch, ControlLaw, OdeSystem, Root, Stepper, Trial};

/// Safety factor applied to the spectral-radius estimate when choosing stages.
const RHO_SAFETY: f64 = 1.2;
/// Accepted steps after which the spectral radius is re-estimated.
pub const RHO_REFRESH_STEPS: usize = 25;
/// Maximum number of power-iteration sweeps per spectral-radius estimate.
const RHO_MAX_ITER: usize = 20;
/// Relative change of the estimate below which the power iteration stops.
const RHO_REL_TOL: f64 = 0.01;

/// RKC's step-size law for its order-3 estimate: h ← 0.8 E^{−1/3} h within [0.1, 10] after an
/// accepted step (10 at E = 0) and within [0.1, 1] after a rejected one (0.1 if E is not
/// finite); no PI controller.
pub const RKC_LAW: ControlLaw = ControlLaw {
    safety: 0.8,
    root: Root::Pow(1.0 / 3.0),
    grow: Branch {
        bounds: [0.1, 10.0],
        ratio: 0.0,
        fixed: 10.0,
    },
    shrink: Branch {
        bounds: [0.1, 1.0],
        ratio: f64::INFINITY,
        fixed: 0.1,
    },
    pi: None,
};

/// Options of the [`Rkc`] stepper (the driver's are [`super::StepOptions`]; its `h_min` does not
/// bound steps limited by stability, when more than `max_stages` stages would be needed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RkcOptions {
    /// Maximum number of stages per step (default 200); values below 2 act as 2.
    pub max_stages: usize,
    /// Damping parameter ε of the shifted Chebyshev polynomial, w₀ = 1 + ε/s² (default 2/13).
    pub damping: f64,
}

impl Default for RkcOptions {
    fn default() -> Self {
        Self {
            max_stages: 200,
            damping: 2.0 / 13.0,
        }
    }
}

/// Chebyshev polynomial T_s and its first two derivatives at x, by the three-term recursion.
fn chebyshev(s: usize, x: f64) -> (f64, f64, f64) {
    // (T_{j-1}, T'_{j-1}, T''_{j-1}) and (T_j, T'_j, T''_j), starting at j = 1.
    let (mut t0, mut d0, mut dd0) = (1.0, 0.0, 0.0);
    let (mut t1, mut d1, mut dd1) = (x, 1.0, 0.0);
    if s == 0 {
        return (t0, d0, dd0);
    }
    for _ in 2..=s {
        let t2 = 2.0 * x * t1 - t0;
        let d2 = 2.0 * t1 + 2.0 * x * d1 - d0;
        let dd2 = 4.0 * d1 + 2.0 * x * dd1 - dd0;
        (t0, d0, dd0) = (t1, d1, dd1);
        (t1, d1, dd1) = (t2, d2, dd2);
    }
    (t1, d1, dd1)
}

/// Real stability bound β(s) = (w₀ + 1) T_s''(w₀) / T_s'(w₀) of the damped s-stage RKC2 method:
/// the step is stable for eigenvalues in [−β(s)/h, 0].
pub fn stability_bound(s: usize, damping: f64) -> f64 {
    let w0 = 1.0 + damping / (s * s) as f64;
    let (_, d, dd) = chebyshev(s, w0);
    (w0 + 1.0) * dd / d
}

/// Smallest s in [2, max_stages] with β(s) ≥ hρ, or `None` if even `max_stages` is not enough
/// (or hρ is not finite).
fn stages_for(hrho: f64, max_stages: usize, damping: f64) -> Option<usize> {
    if !hrho.is_finite() || stability_bound(max_stages, damping) < hrho {
        return None;
    }
    // β(s) ≈ 0.653 (s² − 1); start there and correct with the exact bound.
    let guess = (1.0 + hrho / 0.653).sqrt().ceil();
    let mut s = if guess.is_finite() {
        (guess as usize).clamp(2, max_stages)
    } else {
        max_stages
    };
    while s < max_stages && stability_bound(s, damping) < hrho {
        s += 1;
    }
    while s > 2 && stability_bound(s - 1, damping) >= hrho {
        s -= 1;
    }
    Some(s)
}

/// Deterministic pseudo-random number in [−1, 1) for component `i` (SplitMix64 finaliser).
fn pseudo_random(i: usize) -> f64 {
    let mut z = (i as u64)
        .wrapping_add(1)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// The damped second-order Runge–Kutta–Chebyshev stepper.
///
/// Keeps the spectral-radius estimate and its dominant vector (for warm restarts) between
/// calls, and owns all work buffers, so a step does not allocate.
#[derive(Debug, Clone)]
pub struct Rkc {
    opts: RkcOptions,
    /// `max_stages`, at least 2.
    max_stages: usize,
    /// β(max_stages): the largest h ρ a step can take.
    beta_max: f64,
    /// Whether the next step re-estimates ρ first.
    need_rho: bool,
    /// Accepted steps since the last estimate.
    steps_since_rho: usize,
    /// Last raw spectral-radius estimate, 1/s (NaN before the first estimate).
    rho: f64,
    /// Dominant direction of the last estimate, tolerance-weighted, unit 2-norm.
    v: Vec<f64>,
    /// Whether `v` holds a usable vector.
    v_valid: bool,
    /// Stages used by the last step attempt.
    last_stages: usize,
    /// F(tₙ, yₙ).
    f0: Vec<f64>,
    /// F at the previous stage, then F(tₙ₊₁, yₙ₊₁).
    fj: Vec<f64>,
    /// Stage values Y_{j−2}, Y_{j−1}, Y_j (rotated); the step result ends up in `ym1`.
    ym2: Vec<f64>,
    ym1: Vec<f64>,
    yj: Vec<f64>,
}

impl Rkc {
    /// A stepper with empty buffers.
    pub fn new(opts: RkcOptions) -> Self {
        let max_stages = opts.max_stages.max(2);
        Self {
            opts,
            max_stages,
            beta_max: stability_bound(max_stages, opts.damping),
            need_rho: true,
            steps_since_rho: 0,
            rho: f64::NAN,
            v: Vec::new(),
            v_valid: false,
            last_stages: 0,
            f0: Vec::new(),
            fj: Vec::new(),
            ym2: Vec::new(),
            ym1: Vec::new(),
            yj: Vec::new(),
        }
    }

    /// The options this stepper was created with.
    pub fn options(&self) -> &RkcOptions {
        &self.opts
    }

    /// Last spectral radius estimate (1/s), for diagnostics; NaN before the first estimate.
    /// This is the raw power-iteration value, without the safety factor used for stage selection.
    pub fn spectral_radius(&self) -> f64 {
        self.rho
    }

    /// Number of stages of the last step attempt (0 before the first step).
    pub fn last_stages(&self) -> usize {
        self.last_stages
    }

    /// One s-stage RKC2 step of size h from (t, y), assuming `self.f0` holds F(t, y). Leaves the
    /// new solution in `self.ym1`; s − 1 evaluations.
    fn stages<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, h: f64, s: usize, y: &[f64]) {
        debug_assert!(s >= 2);
        let Self {
            f0,
            fj,
            ym2,
            ym1,
            yj,
            opts,
            ..
        } = self;
        let w0 = 1.0 + opts.damping / (s * s) as f64;
        let (_, ds, dds) = chebyshev(s, w0);
        let w1 = ds / dds;

        // j = 0, 1 values of T, T', T''; b0 = b1 = b2.
        let (mut t_m2, mut d_m2, mut dd_m2) = (1.0, 0.0, 0.0);
        let (mut t_m1, mut d_m1, mut dd_m1) = (w0, 1.0, 0.0);
        let b2 = 1.0 / (4.0 * w0 * w0); // T2''/T2'^2 = 4/(4 w0)^2
        let (mut b_m2, mut b_m1) = (b2, b2);

        // Y1 = y + μ̃1 h F0, c1 = μ̃1.
        let mu1 = b2 * w1;
        ym2.copy_from_slice(y);
        for ((y1, &y0), &f) in ym1.iter_mut().zip(y).zip(f0.iter()) {
            *y1 = y0 + mu1 * h * f;
        }
        let mut c_m1 = mu1;

        for j in 2..=s {
            let tj = 2.0 * w0 * t_m1 - t_m2;
            let dj = 2.0 * t_m1 + 2.0 * w0 * d_m1 - d_m2;
            let ddj = 4.0 * d_m1 + 2.0 * w0 * dd_m1 - dd_m2;
            let bj = ddj / (dj * dj);
            let mu = 2.0 * bj * w0 / b_m1;
            let nu = -bj / b_m2;
            let mut_ = 2.0 * bj * w1 / b_m1;
            let gam = -(1.0 - b_m1 * t_m1) * mut_;
            let cj = if j == s { 1.0 } else { w1 * ddj / dj };

            sys.rhs(t + c_m1 * h, ym1, fj);
            let c0 = 1.0 - mu - nu;
            for i in 0..y.len() {
                yj[i] = c0 * y[i] + mu * ym1[i] + nu * ym2[i] + h * (mut_ * fj[i] + gam * f0[i]);
            }
            std::mem::swap(ym2, ym1);
            std::mem::swap(ym1, yj);

            (t_m2, d_m2, dd_m2) = (t_m1, d_m1, dd_m1);
            (t_m1, d_m1, dd_m1) = (tj, dj, ddj);
            (b_m2, b_m1) = (b_m1, bj);
            c_m1 = cj;
        }
    }

    /// Nonlinear power iteration for the spectral radius of ∂F/∂y at (t, y), assuming `self.f0`
    /// holds F(t, y). Works in the tolerance-weighted variables yⱼ/tolⱼ (a similarity transform,
    /// so the eigenvalues are unchanged). Uses `ym1`/`fj` as scratch. Returns the number of
    /// evaluations; stores the estimate (NaN if a derivative was not finite) and the vector.
    fn estimate_rho<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &S,
        t: f64,
        y: &[f64],
        tol: &[f64],
    ) -> u64 {
        let n = y.len();
        let Self {
            f0,
            fj,
            ym1: z,
            v,
            v_valid,
            rho,
            ..
        } = self;
        let norm = |a: &[f64]| a.iter().map(|x| x * x).sum::<f64>().sqrt();
        let ynorm = y
            .iter()
            .zip(tol)
            .map(|(y, t)| (y / t) * (y / t))
            .sum::<f64>()
            .sqrt();
        // Perturbation size in the weighted norm.
        let delta = f64::EPSILON.sqrt() * ynorm.max(1.0);

        let mut evals = 0u64;
        let usable = |x: f64| x.is_finite() && x > 0.0;
        let mut fresh_start = !*v_valid || !usable(norm(v));
        let mut restarted = false;
        let mut est = f64::NAN;
        let mut prev = f64::NAN;
        let mut iter = 0;
        while iter < RHO_MAX_ITER {
            if fresh_start {
                for (i, vi) in v.iter_mut().enumerate() {
                    *vi = pseudo_random(i);
                }
                fresh_start = false;
            }
            let vn = norm(v);
            if !usable(vn) {
                // Empty system (or degenerate start): nothing to estimate.
                est = 0.0;
                break;
            }
            for i in 0..n {
                z[i] = y[i] + delta * (v[i] / vn) * tol[i];
            }
            sys.rhs(t, z, fj);
            evals += 1;
            iter += 1;
            for i in 0..n {
                v[i] = (fj[i] - f0[i]) / tol[i] / delta;
            }
            est = norm(v);
            if !est.is_finite() {
                est = f64::NAN;
                break;
            }
            if est == 0.0 {
                if !restarted {
                    // The warm vector (or the random one) may lie in the null space: one restart.
                    restarted = true;
                    fresh_start = true;
                    prev = f64::NAN;
                    continue;
                }
                break;
            }
            if (est - prev).abs() <= RHO_REL_TOL * est {
                break;
            }
            prev = est;
        }
        let vn = norm(v);
        if est.is_finite() && vn > 0.0 {
            v.iter_mut().for_each(|x| *x /= vn);
            *v_valid = true;
        } else {
            *v_valid = false;
        }
        *rho = est;
        evals
    }

    /// Take one s-stage RKC2 step of size `h` from (t, y) without any error control; `y` is
    /// replaced by the new solution. Uses s derivative evaluations. Does not call
    /// [`OdeSystem::accepted`] and does not estimate the spectral radius.
    ///
    /// # Panics
    /// If `s < 2` or `sys.len() != y.len()`.
    pub fn step_fixed<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &S,
        t: f64,
        h: f64,
        s: usize,
        y: &mut [f64],
    ) {
        assert!(s >= 2, "step_fixed: RKC needs at least 2 stages");
        let n = sys.len();
        assert!(y.len() == n, "step_fixed: dimension mismatch");
        self.resize(n);
        sys.rhs(t, y, &mut self.f0);
        self.stages(sys, t, h, s, y);
        self.last_stages = s;
        y.copy_from_slice(&self.ym1);
    }
}

impl Stepper for Rkc {
    fn law(&self) -> ControlLaw {
        RKC_LAW
    }

    fn resize(&mut self, n: usize) {
        if self.v.len() != n {
            self.v.clear();
            self.v.resize(n, 0.0);
            self.v_valid = false;
        }
        for b in [
            &mut self.f0,
            &mut self.fj,
            &mut self.ym2,
            &mut self.ym1,
            &mut self.yj,
        ] {
            b.resize(n, 0.0);
        }
    }

    fn begin(&mut self) {
        // The system may have changed since the last call: always re-estimate first.
        self.need_rho = true;
    }

    fn start<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, y: &[f64]) -> u64 {
        sys.rhs(t, y, &mut self.f0);
        1
    }

    /// Re-estimate ρ when due, then cap h at the stability bound of `max_stages` stages.
    fn limit<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &S,
        t: f64,
        y: &[f64],
        tol: &[f64],
        h: f64,
    ) -> (f64, u64) {
        let mut evals = 0;
        if self.need_rho {
            evals = self.estimate_rho(sys, t, y, tol);
            self.need_rho = false;
            self.steps_since_rho = 0;
        }
        let rho_b = RHO_SAFETY * self.rho;
        let h = if rho_b * h > self.beta_max {
            self.beta_max / rho_b
        } else {
            h
        };
        (h, evals)
    }

    /// `None` when the spectral radius is not finite.
    fn attempt<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &S,
        t: f64,
        h: f64,
        y: &[f64],
        tol: &[f64],
    ) -> Option<Trial> {
        let rho_b = RHO_SAFETY * self.rho;
        if !rho_b.is_finite() {
            return None;
        }
        // h was capped for stability, so None only happens through rounding at the cap.
        let s =
            stages_for(h * rho_b, self.max_stages, self.opts.damping).unwrap_or(self.max_stages);
        self.stages(sys, t, h, s, y);
        self.last_stages = s;
        sys.rhs(t + h, &self.ym1, &mut self.fj);
        Some(Trial::of(tol, &self.ym1, s as u64, |j| {
            (12.0 * (y[j] - self.ym1[j]) + 6.0 * h * (self.f0[j] + self.fj[j])) / 15.0
        }))
    }

    fn candidate(&self) -> &[f64] {
        &self.ym1
    }

    fn accepted(&mut self) {
        self.steps_since_rho += 1;
        if self.steps_since_rho >= RHO_REFRESH_STEPS {
            self.need_rho = true;
        }
    }

    fn rejected(&mut self) {
        self.need_rho = true;
    }

    /// The dominant direction of the last estimate (empty if it is not usable).
    fn memory(&self) -> Vec<f64> {
        if self.v_valid {
            self.v.clone()
        } else {
            Vec::new()
        }
    }

    fn restore(&mut self, memory: &[f64]) {
        self.v.clear();
        self.v.extend_from_slice(memory);
        self.v_valid = !memory.is_empty();
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_systems::*;
    use super::super::{Adaptive, Rkf45, StepOptions, StepStats};
    use super::*;
    use std::cell::Cell;
    use std::f64::consts::PI;
    use std::time::Instant;

    /// Semi-discrete 1-D heat equation u_t = nu u_xx on (0, 1), u(0) = u(1) = 0, `n` interior
    /// points x_i = i dx, dx = 1/(n+1). Counts its own derivative evaluations.
    struct Heat {
        n: usize,
        nu: f64,
        evals: Cell<u64>,
    }
    impl Heat {
        fn new(n: usize, nu: f64) -> Self {
            Self {
                n,
                nu,
                evals: Cell::new(0),
            }
        }
        fn dx(&self) -> f64 {
            1.0 / (self.n + 1) as f64
        }
        /// Eigenvalue of discrete sine mode m (the discrete sine modes are exact eigenvectors).
        fn lambda(&self, m: usize) -> f64 {
            let dx = self.dx();
            -4.0 * self.nu / (dx * dx) * (m as f64 * PI / (2.0 * (self.n + 1) as f64)).sin().powi(2)
        }
        fn mode(&self, m: usize) -> Vec<f64> {
            (1..=self.n)
                .map(|i| (m as f64 * PI * i as f64 * self.dx()).sin())
                .collect()
        }
        /// Exact semi-discrete solution from sin(pi x) + sin(50 pi x).
        fn exact(&self, t: f64) -> Vec<f64> {
            let (a, b) = (self.mode(1), self.mode(50));
            let (ea, eb) = ((self.lambda(1) * t).exp(), (self.lambda(50) * t).exp());
            a.iter().zip(&b).map(|(a, b)| ea * a + eb * b).collect()
        }
    }
    impl OdeSystem for Heat {
        fn len(&self) -> usize {
            self.n
        }
        fn rhs(&self, _t: f64, u: &[f64], d: &mut [f64]) {
            self.evals.set(self.evals.get() + 1);
            let c = self.nu / (self.dx() * self.dx());
            for i in 0..self.n {
                let l = if i > 0 { u[i - 1] } else { 0.0 };
                let r = if i + 1 < self.n { u[i + 1] } else { 0.0 };
                d[i] = c * (l - 2.0 * u[i] + r);
            }
        }
    }

    #[test]
    fn chebyshev_matches_cosine_form() {
        // T_s(cos th) = cos(s th), T_s'(cos th) = s sin(s th) / sin th; T_s(1) = 1, T_s'(1) = s^2,
        // T_s''(1) = s^2 (s^2 - 1) / 3.
        for s in [2usize, 3, 7, 40] {
            let th = 0.3f64;
            let (t, d, _) = chebyshev(s, th.cos());
            assert!((t - (s as f64 * th).cos()).abs() < 1e-11);
            assert!((d - s as f64 * (s as f64 * th).sin() / th.sin()).abs() < 1e-9 * s as f64);
            let (t1, d1, dd1) = chebyshev(s, 1.0);
            let sf = s as f64;
            assert!((t1 - 1.0).abs() < 1e-12);
            assert!((d1 - sf * sf).abs() < 1e-9 * sf * sf);
            assert!((dd1 - sf * sf * (sf * sf - 1.0) / 3.0).abs() < 1e-9 * sf.powi(4));
        }
        // Undamped bound is 2 (s^2 - 1) / 3; damped with eps = 2/13 about 0.653 (s^2 - 1).
        for s in [2usize, 5, 20, 200] {
            let sf = s as f64;
            let b0 = stability_bound(s, 0.0);
            assert!(
                (b0 - 2.0 * (sf * sf - 1.0) / 3.0).abs() < 1e-8 * sf * sf,
                "{s}: {b0}"
            );
            let b = stability_bound(s, 2.0 / 13.0) / (sf * sf - 1.0);
            assert!((0.645..0.66).contains(&b), "{s}: {b}");
        }
    }

    #[test]
    fn linear_stability_interval() {
        // Step y' = lambda y once with h = 1: the amplification factor must satisfy |R| <= 1 on
        // [-beta(s), 0] and exceed 1 beyond it (the damped polynomial crosses -1 a bit after
        // -beta(s), where the Chebyshev argument leaves [-1, 1]; 1.3 beta is past it for all s).
        let mut rk = Rkc::new(RkcOptions::default());
        for s in [2usize, 3, 10, 50] {
            let beta = stability_bound(s, 2.0 / 13.0);
            for k in 0..=400 {
                let z = -beta * k as f64 / 400.0;
                let mut y = [1.0];
                rk.step_fixed(&Decay(-z), 0.0, 1.0, s, &mut y);
                assert!(y[0].abs() <= 1.0 + 1e-12, "s {s} z {z}: R = {}", y[0]);
                if k == 1 {
                    // Near z = 0 the method is second order: R = 1 + z + z^2/2 + O(z^3).
                    let ex = 1.0 + z + 0.5 * z * z;
                    assert!((y[0] - ex).abs() < 2.0 * z.abs().powi(3), "s {s}");
                }
            }
            let mut y = [1.0];
            rk.step_fixed(&Decay(1.3 * beta), 0.0, 1.0, s, &mut y);
            assert!(
                y[0].abs() > 1.0,
                "s {s}: unstable beyond beta, R = {}",
                y[0]
            );
        }
    }

    #[test]
    fn stage_count_selection() {
        let eps = 2.0 / 13.0;
        assert_eq!(stages_for(0.0, 200, eps), Some(2));
        assert_eq!(stages_for(f64::NAN, 200, eps), None);
        assert_eq!(stages_for(1e9, 200, eps), None);
        for hrho in [0.5, 1.9, 2.5, 10.0, 100.0, 1234.5, 26000.0] {
            let s = stages_for(hrho, 200, eps).unwrap();
            assert!(stability_bound(s, eps) >= hrho);
            assert!(s == 2 || stability_bound(s - 1, eps) < hrho, "{hrho}: {s}");
        }
    }

    /// Global error at tend with `nsteps` fixed steps of s stages.
    fn fixed_global_error(s: usize, y0: f64, tend: f64, nsteps: usize) -> f64 {
        let mut rk = Rkc::new(RkcOptions::default());
        let h = tend / nsteps as f64;
        let mut y = [y0];
        for i in 0..nsteps {
            rk.step_fixed(&Forced, i as f64 * h, h, s, &mut y);
        }
        (y[0] - forced_exact(y0, tend)).abs()
    }

    #[test]
    fn second_order_global_convergence() {
        // Non-autonomous forcing also checks the stage times c_j.
        let (y0, tend) = (1.0, 4.0);
        for s in [2usize, 5, 12] {
            let errs: Vec<f64> = [16usize, 32, 64, 128]
                .iter()
                .map(|&n| fixed_global_error(s, y0, tend, n))
                .collect();
            for w in errs.windows(2) {
                let p = order(w[0], w[1]);
                eprintln!("s = {s}: err {:.3e} -> {:.3e}, order {p:.3}", w[0], w[1]);
                assert!((1.8..=2.2).contains(&p), "s = {s}: observed order {p}");
            }
        }
    }

    #[test]
    fn error_estimate_scales_like_h3() {
        // The RKC2 estimate is O(h^3) (the local error of a second-order method).
        let mut rk = Rkc::new(RkcOptions::default());
        let y0 = 1.0;
        let mut ests = Vec::new();
        for h in [0.2, 0.1, 0.05, 0.025] {
            let mut y = [y0];
            rk.step_fixed(&Forced, 0.0, h, 4, &mut y);
            let (mut f0, mut f1) = ([0.0], [0.0]);
            Forced.rhs(0.0, &[y0], &mut f0);
            Forced.rhs(h, &y, &mut f1);
            let est = (12.0 * (y0 - y[0]) + 6.0 * h * (f0[0] + f1[0])) / 15.0;
            let true_err = forced_exact(y0, h) - y[0];
            eprintln!("h {h}: estimate {est:.3e}, true local error {true_err:.3e}");
            ests.push(est.abs());
        }
        for w in ests.windows(2) {
            let p = order(w[0], w[1]);
            eprintln!("estimate order {p:.3}");
            assert!((2.7..=3.3).contains(&p), "estimate order {p}");
        }
    }

    const HEAT_N: usize = 100;
    /// nu pi^2 T = 1 over T = 1: mode 1 decays by e^-1; rho = 4 nu / dx^2 ~ 4.1e3, so explicit
    /// Euler would need dt < 2 / rho ~ 4.8e-4 T.
    const HEAT_NU: f64 = 1.0 / (PI * PI);
    const HEAT_T: f64 = 1.0;
    /// Absolute tolerance, 1e-4 of the initial amplitudes. (At 1e-5 the resolution of the
    /// sin(50 pi x) transient, which needs h |lambda_50| <~ 0.05 for a second-order method,
    /// dominates and RKC only wins by ~8x over T = 1.)
    const HEAT_TOL: f64 = 1e-4;

    #[test]
    fn stiff_heat_equation() {
        let sys0 = Heat::new(HEAT_N, HEAT_NU);
        let rho_exact = -sys0.lambda(HEAT_N);
        assert!(
            2.0 / rho_exact < 1e-3 * HEAT_T,
            "problem is not stiff enough"
        );
        let u0 = sys0.exact(0.0);
        let exact = sys0.exact(HEAT_T);
        let tol = vec![HEAT_TOL; HEAT_N];

        let mut sys = Heat::new(HEAT_N, HEAT_NU);
        let mut u = u0.clone();
        let mut rk = Adaptive::new(
            Rkc::new(RkcOptions::default()),
            StepOptions {
                h_initial: 1e-4,
                h_min: 1e-12,
                ..Default::default()
            },
        );
        let mut st = StepStats::default();
        let t_rkc = Instant::now();
        rk.integrate(&mut sys, 0.0, HEAT_T, &mut u, &tol, &mut st)
            .unwrap();
        let t_rkc = t_rkc.elapsed();
        let err = u
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let (mn, md, mx) = st.min_median_max().unwrap();
        eprintln!(
            "heat RKC: max err {err:.3e} (tol {}); acc {} rej {} evals {}; h \
             min/med/max {mn:.2e}/{md:.2e}/{mx:.2e}; last s {}; rho {:.1} (exact {rho_exact:.1}); \
             {t_rkc:?}",
            HEAT_TOL,
            st.accepted,
            st.rejected,
            st.rhs_evals,
            rk.stepper().last_stages(),
            rk.stepper().spectral_radius()
        );
        assert_eq!(st.rhs_evals, sys.evals.get(), "every evaluation is counted");
        assert!(err <= 10.0 * HEAT_TOL, "heat error {err}");
        // The sine mode's amplitude follows the exact decay e^{lambda_1 T} (~ e^{-1}).
        let amp1: f64 =
            u.iter().zip(sys.mode(1)).map(|(a, m)| a * m).sum::<f64>() * 2.0 / (HEAT_N + 1) as f64;
        let amp1_exact = (sys.lambda(1) * HEAT_T).exp();
        eprintln!("mode-1 amplitude {amp1:.8} vs exact {amp1_exact:.8}");
        assert!((amp1 - amp1_exact).abs() < 10.0 * HEAT_TOL);
        // Spectral radius of the heat operator within 10 %.
        let rel = (rk.stepper().spectral_radius() - rho_exact).abs() / rho_exact;
        assert!(rel < 0.1, "rho estimate off by {rel}");

        // RKF45 with the same tolerances.
        let mut sys45 = Heat::new(HEAT_N, HEAT_NU);
        let mut u45 = u0.clone();
        let mut rk45 = Adaptive::new(
            Rkf45::new(),
            StepOptions {
                h_initial: 1e-4,
                h_min: 1e-12,
                max_substeps: 1_000_000,
                ..Default::default()
            },
        );
        let mut st45 = StepStats::default();
        let t45 = Instant::now();
        rk45.integrate(&mut sys45, 0.0, HEAT_T, &mut u45, &tol, &mut st45)
            .unwrap();
        let t45 = t45.elapsed();
        let err45 = u45
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "heat RKF45: max err {err45:.3e}; acc {} rej {} evals {}; {t45:?}; ratio {:.1}",
            st45.accepted,
            st45.rejected,
            st45.rhs_evals,
            st45.rhs_evals as f64 / st.rhs_evals as f64
        );
        assert!(
            st45.rhs_evals >= 10 * st.rhs_evals,
            "RKC {} vs RKF45 {} evaluations",
            st.rhs_evals,
            st45.rhs_evals
        );
    }

    #[test]
    fn spectral_radius_of_heat_operator() {
        let sys = Heat::new(HEAT_N, HEAT_NU);
        let rho_exact = 4.0
            * HEAT_NU
            * ((HEAT_N + 1) as f64).powi(2)
            * (HEAT_N as f64 * PI / (2.0 * (HEAT_N + 1) as f64))
                .sin()
                .powi(2);
        assert!((rho_exact + sys.lambda(HEAT_N)).abs() < 1e-9 * rho_exact);
        let u = sys.exact(0.0);
        let tol = vec![HEAT_TOL; HEAT_N];
        let mut rk = Rkc::new(RkcOptions::default());
        rk.resize(HEAT_N);
        sys.rhs(0.0, &u, &mut rk.f0);
        // Cold start (the state only holds modes 1 and 50, so starting from F0 would find
        // lambda_50 ~ rho / 2).
        let evals = rk.estimate_rho(&sys, 0.0, &u, &tol);
        let rel = (rk.spectral_radius() - rho_exact).abs() / rho_exact;
        eprintln!(
            "cold: rho {:.2} exact {rho_exact:.2} ({evals} evals, rel err {rel:.3})",
            rk.spectral_radius()
        );
        assert!(rel < 0.1, "cold estimate off by {rel}");
        assert!(
            rk.spectral_radius() <= rho_exact * (1.0 + 1e-6),
            "overestimate"
        );
        // A warm restart from the stored vector only improves it and converges quickly.
        let evals = rk.estimate_rho(&sys, 0.0, &u, &tol);
        let rel2 = (rk.spectral_radius() - rho_exact).abs() / rho_exact;
        eprintln!("warm: rel err {rel2:.3} ({evals} evals)");
        assert!(rel2 <= rel + 1e-9 && evals < 10);

        // Scaling: weights differing by 1e6 between components do not change the result.
        let mut tol2 = tol.clone();
        for (i, t) in tol2.iter_mut().enumerate() {
            if i % 2 == 0 {
                *t *= 1e6;
            }
        }
        let mut rk = Rkc::new(RkcOptions::default());
        rk.resize(HEAT_N);
        sys.rhs(0.0, &u, &mut rk.f0);
        rk.estimate_rho(&sys, 0.0, &u, &tol2);
        let rel3 = (rk.spectral_radius() - rho_exact).abs() / rho_exact;
        eprintln!("scaled weights: rel err {rel3:.3}");
        assert!(rel3 < 0.1);
    }

    #[test]
    fn stiff_decay_is_stable_with_few_evaluations() {
        // y' = -1e4 y over 36 s: forward Euler would need 36 * 1e4 / 2 = 1.8e5 evaluations. Once the
        // transient has decayed RKC runs at its stability limit with max_stages stages,
        // h = beta(200) / (1.2 rho) ~ 2.2 s, i.e. ~ rho / 109 evaluations per second.
        let mut rk = Adaptive::new(
            Rkc::new(RkcOptions::default()),
            StepOptions {
                h_min: 1e-9,
                ..Default::default()
            },
        );
        let mut st = StepStats::default();
        let mut y = [1.0];
        rk.integrate(&mut Decay(1e4), 0.0, 36.0, &mut y, &[1e-6], &mut st)
            .unwrap();
        let (_, _, mx) = st.min_median_max().unwrap();
        eprintln!(
            "stiff decay: y {:.3e}, acc {} rej {} evals {}, h max {mx:.1}, rho {:.1}, s {}",
            y[0],
            st.accepted,
            st.rejected,
            st.rhs_evals,
            rk.stepper().spectral_radius(),
            rk.stepper().last_stages()
        );
        assert!(y[0].abs() < 1e-6);
        assert!((rk.stepper().spectral_radius() - 1e4).abs() < 1e-3 * 1e4);
        assert!(st.rhs_evals < 180_000 / 20, "{} evaluations", st.rhs_evals);
        let beta = stability_bound(200, 2.0 / 13.0);
        assert!(
            mx > 0.9 * beta / (1.2 * 1e4),
            "steps at the stability limit: {mx}"
        );
        assert!(mx <= beta / 1e4, "never beyond the stability bound: {mx}");
    }

    /// The spectral radius is re-estimated for each new system size (the warm vector no longer
    /// fits): Many(n) has ρ = 1e-4 whatever n.
    #[test]
    fn the_spectral_radius_follows_the_system_size() {
        let mut rk = Adaptive::new(Rkc::new(RkcOptions::default()), StepOptions::default());
        let mut st = StepStats::default();
        for (i, n) in [3usize, 7, 2, 5].into_iter().enumerate() {
            let mut y = vec![1.0; n];
            let tol = vec![1e-8; n];
            let t0 = i as f64 * 3600.0;
            rk.integrate(&mut Many(n), t0, t0 + 3600.0, &mut y, &tol, &mut st)
                .unwrap();
            assert!((rk.stepper().spectral_radius() - 1e-4).abs() < 1e-9);
            assert_eq!(rk.stepper().memory().len(), n);
        }
    }
}
