//! Second-order Rosenbrock–W integrator (ROS2) with a cell-local, linearised implicit part.
//!
//! This module owns [`Ros2`], an alternative to [`super::Rkf45`] for the stiffness that limits
//! the paper's integrator in the Arctic runs: the ice–ocean drag. Its rate 2ρ_w C_w |U_w − u| /
//! (ρ_i h) reaches 2e-3 s⁻¹ in thin, fast ice, and RKF45 (stable for h·λ ≲ 3) then needs
//! sub-steps of ~1000 s whatever its tolerance. ROS2 treats only the 2 × 2 velocity block of each
//! cell implicitly: the linearised water drag and any nudging, as the system
//! reports them through [`OdeSystem::local_jacobian`]. The stress divergence, the wind, the coast
//! and the positions stay explicit. No global linear system is solved.
//!
//! The scheme (Verwer, Spee, Blom & Hundsdorfer 1999, SIAM J. Sci. Comput. 20, 1456), with
//! γ = 1 + 1/√2 and W = I − γ h J:
//!
//! ```text
//! W k₁ = F(tₙ, yₙ) + γ h ∂F/∂t
//! W k₂ = F(tₙ + h, yₙ + h k₁) − 2 k₁ − γ h ∂F/∂t
//! yₙ₊₁ = yₙ + (3/2) h k₁ + (1/2) h k₂
//! ```
//!
//! (the autonomous form applied to (t, y), with the time row of the Jacobian, ∂F/∂t, from
//! [`OdeSystem::time_derivative`]). Without ∂F/∂t a stiff component that relaxes toward a
//! moving target lags it at first order, and so does the embedded solution: on the
//! Prothero–Robinson problem the steps then shrink to a few tens of seconds.
//!
//! It is a W-method: second order for *any* J, so an approximate, block-diagonal Jacobian costs
//! accuracy constants, never the order; with J = 0 it is Heun's method. It is L-stable for the
//! part J describes exactly. Two rhs evaluations per step. The local error estimate is the
//! difference to the embedded first-order solution yₙ + h k₁, i.e. (h/2)(k₁ + k₂), tested against
//! the same per-component absolute tolerances as RKF45's (a conservative estimate: it is the
//! first-order solution's error), with the step controller h ← 0.9 E^{−1/2} h within [0.2, 5]
//! ([`StepControl::Elementary`]) or Gustafsson's PI controller with the exponents of an order-2
//! estimate, h ← 0.9 E^{−0.35} E_prev^{0.2} h ([`StepControl::Pi`]).
//!
//! The calling contract (exact arrival at `tout`, `accepted` callback, [`StepStats`],
//! [`IntegrateError`] guards) is that of [`super::Rkf45::integrate`].

use super::{
    IntegrateError, OdeSystem, StepControl, StepStats, check_inputs, error_ratio, notify_accepted,
    pi_factor, plan_step, underflow,
};

/// γ = 1 + 1/√2 of ROS2.
pub const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

/// A 2 × 2 block of the Jacobian ∂F/∂y acting on components `offset` and `offset + 1`:
/// `j = [[∂F₀/∂y₀, ∂F₀/∂y₁], [∂F₁/∂y₀, ∂F₁/∂y₁]]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Block2 {
    /// Index of the first of the two components.
    pub offset: usize,
    /// The block, row-major.
    pub j: [[f64; 2]; 2],
}

/// Options of the [`Ros2`] integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ros2Options {
    /// First proposed step size, seconds (default 600).
    pub h_initial: f64,
    /// Smallest step size a rejection may reduce the step to, seconds (default 1).
    pub h_min: f64,
    /// Maximum number of step attempts (accepted + rejected) per call of [`Ros2::integrate`]
    /// (default 20000).
    pub max_substeps: usize,
    /// How the next step size follows from the error ratios (default: elementary).
    pub control: StepControl,
}

impl Default for Ros2Options {
    fn default() -> Self {
        Self {
            h_initial: 600.0,
            h_min: 1.0,
            max_substeps: 20000,
            control: StepControl::Elementary,
        }
    }
}

/// The ROS2 Rosenbrock–W integrator (see the module documentation).
#[derive(Debug, Clone)]
pub struct Ros2 {
    opts: Ros2Options,
    h: f64,
    f0: Vec<f64>,
    k1: Vec<f64>,
    k2: Vec<f64>,
    stage: Vec<f64>,
    ft: Vec<f64>,
    has_ft: bool,
    blocks: Vec<Block2>,
    /// Error ratio of the last accepted step (for [`StepControl::Pi`]).
    e_prev: f64,
}

impl Ros2 {
    /// Create an integrator; the first proposed step is `opts.h_initial`.
    pub fn new(opts: Ros2Options) -> Self {
        Self {
            opts,
            h: opts.h_initial,
            f0: Vec::new(),
            k1: Vec::new(),
            k2: Vec::new(),
            stage: Vec::new(),
            ft: Vec::new(),
            has_ft: false,
            blocks: Vec::new(),
            e_prev: 1.0,
        }
    }

    /// The options this integrator was created with.
    pub fn options(&self) -> &Ros2Options {
        &self.opts
    }

    /// Current proposed step size.
    pub fn h(&self) -> f64 {
        self.h
    }

    /// Override the current proposed step size (e.g. after a restart).
    pub fn set_h(&mut self, h: f64) {
        self.h = h;
    }

    /// The controller's memory between calls: the proposed step size and the last accepted
    /// step's error ratio (for checkpoints).
    pub fn controller_state(&self) -> [f64; 2] {
        [self.h, self.e_prev]
    }

    /// Restore [`Ros2::controller_state`].
    pub fn set_controller_state(&mut self, s: [f64; 2]) {
        [self.h, self.e_prev] = s;
    }

    fn resize(&mut self, n: usize) {
        for v in [
            &mut self.f0,
            &mut self.k1,
            &mut self.k2,
            &mut self.stage,
            &mut self.ft,
        ] {
            v.resize(n, 0.0);
        }
    }

    /// F(t, y), the Jacobian blocks and ∂F/∂t at the start of a step.
    fn linearise<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, y: &[f64]) {
        self.blocks.clear();
        sys.rhs_and_local_jacobian(t, y, &mut self.f0, &mut self.blocks);
        self.has_ft = sys.time_derivative(t, y, &mut self.ft);
    }

    /// k ← W⁻¹ k in place, W = I − γ h J: identity outside the blocks, a 2 × 2 solve on each.
    /// A singular block (det 0, which needs γ h J to have eigenvalue 1: not the case for a
    /// dissipative J) leaves its components non-finite, so the step is rejected.
    fn solve(blocks: &[Block2], gh: f64, k: &mut [f64]) {
        for b in blocks {
            let (a, bb, c, d) = (
                1.0 - gh * b.j[0][0],
                -gh * b.j[0][1],
                -gh * b.j[1][0],
                1.0 - gh * b.j[1][1],
            );
            let det = a * d - bb * c;
            let (r0, r1) = (k[b.offset], k[b.offset + 1]);
            k[b.offset] = (d * r0 - bb * r1) / det;
            k[b.offset + 1] = (a * r1 - c * r0) / det;
        }
    }

    /// One step of size h from (t, y) with F(t, y) in `self.f0` and J in `self.blocks`: the
    /// new state in `self.stage`, the error estimate (h/2)(k₁ + k₂) left in `self.k2`. Two
    /// evaluations of F are counted by the caller; this makes one.
    fn step<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, h: f64, y: &[f64]) {
        let gh = GAMMA * h;
        self.k1.copy_from_slice(&self.f0);
        if self.has_ft {
            for (k, ft) in self.k1.iter_mut().zip(&self.ft) {
                *k += gh * ft;
            }
        }
        Self::solve(&self.blocks, gh, &mut self.k1);
        for ((s, yi), k) in self.stage.iter_mut().zip(y).zip(&self.k1) {
            *s = yi + h * k;
        }
        sys.rhs(t + h, &self.stage, &mut self.k2);
        for (k2, k1) in self.k2.iter_mut().zip(&self.k1) {
            *k2 -= 2.0 * k1;
        }
        if self.has_ft {
            for (k, ft) in self.k2.iter_mut().zip(&self.ft) {
                *k -= gh * ft;
            }
        }
        Self::solve(&self.blocks, gh, &mut self.k2);
        for ((s, yi), (k1, k2)) in self
            .stage
            .iter_mut()
            .zip(y)
            .zip(self.k1.iter().zip(self.k2.iter_mut()))
        {
            *s = yi + h * (1.5 * k1 + 0.5 * *k2);
            *k2 = 0.5 * h * (k1 + *k2);
        }
    }

    /// Take one step of size `h` from (t, y) without error control: `y` is replaced by the
    /// second-order solution and `err` receives the error estimate. Two evaluations of F.
    ///
    /// # Panics
    /// If `sys.len()`, `y.len()` and `err.len()` disagree.
    pub fn step_fixed<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &S,
        t: f64,
        h: f64,
        y: &mut [f64],
        err: &mut [f64],
    ) {
        let n = sys.len();
        assert!(
            y.len() == n && err.len() == n,
            "step_fixed: dimension mismatch"
        );
        self.resize(n);
        self.linearise(sys, t, y);
        self.step(sys, t, h, y);
        err.copy_from_slice(&self.k2);
        y.copy_from_slice(&self.stage);
    }

    /// Advance y from t0 to tout, calling `sys.accepted` after each accepted sub-step;
    /// accumulates into `stats`. A step is accepted iff max_j |err_j| / tol_j ≤ 1. The final
    /// sub-step ends exactly at `tout`. On error, `y` holds the state at the end of the last
    /// accepted sub-step.
    pub fn integrate<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t0: f64,
        tout: f64,
        y: &mut [f64],
        tol: &[f64],
        stats: &mut StepStats,
    ) -> Result<(), IntegrateError> {
        let n = sys.len();
        check_inputs(n, y, tol, t0, tout, self.h)?;
        if t0 == tout {
            return Ok(());
        }
        self.resize(n);
        let mut t = t0;
        let mut attempts = 0usize;
        // f0 = F(t, y) and the blocks are valid (reusable after a rejection)
        let mut f0_valid = false;
        let mut rejected_since_accept = false;
        loop {
            if attempts >= self.opts.max_substeps {
                return Err(IntegrateError::TooManySubsteps {
                    t,
                    tout,
                    h: self.h,
                    max: self.opts.max_substeps,
                });
            }
            attempts += 1;
            let (h, last) = plan_step(self.h, tout - t);
            if !f0_valid {
                self.linearise(sys, t, y);
                stats.rhs_evals += 1;
                f0_valid = true;
            }
            self.step(sys, t, h, y);
            stats.rhs_evals += 1;

            let (e_ratio, worst, finite) = error_ratio(tol, &self.stage, |j| self.k2[j]);
            stats.count_limiting(sys.component_class(worst), 1);

            if e_ratio <= 1.0 {
                y.copy_from_slice(&self.stage);
                let t_start = t;
                t = if last { tout } else { t + h };
                stats.accepted += 1;
                stats.substeps.push(h);
                let mut s = match self.opts.control {
                    StepControl::Elementary if e_ratio > 0.0 => {
                        (0.9 / e_ratio.sqrt()).clamp(0.2, 5.0)
                    }
                    StepControl::Elementary => 5.0,
                    StepControl::Pi => pi_factor(e_ratio, self.e_prev, 0.35, 0.2),
                };
                self.e_prev = e_ratio.max(1e-4);
                if rejected_since_accept {
                    s = s.min(1.0);
                }
                self.h = s * h;
                rejected_since_accept = false;
                f0_valid = false;
                notify_accepted(sys, t_start, h, y)?;
                if last {
                    return Ok(());
                }
            } else {
                stats.rejected += 1;
                rejected_since_accept = true;
                let s = if e_ratio.is_finite() {
                    (0.9 / e_ratio.sqrt()).max(0.1)
                } else {
                    0.1
                };
                let h_new = s * h;
                if h_new < self.opts.h_min {
                    return Err(underflow(finite, t, h_new, self.opts.h_min, e_ratio, worst));
                }
                self.h = h_new;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_systems::{Forced, Inertial, forced_exact};
    use super::*;

    /// The inertial oscillation with its friction block reported (the Coriolis term stays
    /// explicit, as in the cell system).
    struct InertialJ(Inertial);
    impl OdeSystem for InertialJ {
        fn len(&self) -> usize {
            4
        }
        fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
            self.0.rhs(t, y, d)
        }
        fn local_jacobian(&self, _t: f64, _y: &[f64], out: &mut Vec<Block2>) {
            let k = self.0.k;
            out.push(Block2 {
                offset: 2,
                j: [[-k, 0.0], [0.0, -k]],
            });
        }
    }

    fn global_error(sys: &mut dyn OdeSystem, y0: &[f64], t1: f64, h: f64, exact: &[f64]) -> f64 {
        let mut r = Ros2::new(Ros2Options::default());
        let mut y = y0.to_vec();
        let mut err = vec![0.0; y.len()];
        let n = (t1 / h).round() as usize;
        for i in 0..n {
            r.step_fixed(sys, i as f64 * h, h, &mut y, &mut err);
        }
        y.iter()
            .zip(exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn ros2_converges_at_second_order_with_and_without_a_jacobian() {
        // non-autonomous forcing (no Jacobian: Heun's method)
        let ex = [forced_exact(1.0, 2.0)];
        let e1 = global_error(&mut Forced, &[1.0], 2.0, 0.02, &ex);
        let e2 = global_error(&mut Forced, &[1.0], 2.0, 0.01, &ex);
        let order = (e1 / e2).log2();
        assert!((order - 2.0).abs() < 0.1, "order {order} ({e1:e}, {e2:e})");
        // the inertial oscillation with its friction block
        let s0 = [0.0, 0.0, 0.1, 0.0];
        let mut sys = InertialJ(Inertial::new());
        let ex = sys.0.exact(s0, 43200.0);
        let (e1, e2) = (
            global_error(&mut sys, &s0, 43200.0, 600.0, &ex),
            global_error(&mut sys, &s0, 43200.0, 300.0, &ex),
        );
        let order = (e1 / e2).log2();
        assert!((order - 2.0).abs() < 0.15, "order {order} ({e1:e}, {e2:e})");
    }

    #[test]
    fn ros2_steps_far_beyond_the_explicit_stability_limit_of_a_stiff_relaxation() {
        // Prothero–Robinson: y' = −λ (y − g) + g', g = sin ωt, exact y = g. λ = 1e-2 s⁻¹
        // holds an explicit method to h ≲ 2/λ–3/λ = 200–300 s; ROS2 with the block follows
        // the slow solution with steps set by its accuracy alone.
        let lambda = 1e-2;
        let omega = 2.0 * std::f64::consts::PI / 86400.0;
        let tol = [1e-3, 1e-3];
        let run = |with_block: bool| {
            let mut sys = ProtheroRobinson {
                lambda,
                omega,
                with_block,
            };
            let mut r = Ros2::new(Ros2Options::default());
            let mut y = vec![0.0, 0.0];
            let mut stats = StepStats::default();
            r.integrate(&mut sys, 0.0, 86400.0, &mut y, &tol, &mut stats)
                .unwrap();
            (y[0] - (omega * 86400.0).sin(), stats)
        };
        let (err, stats) = run(true);
        assert!(err.abs() < 1e-2, "error {err}");
        let (_, med, _) = stats.min_median_max().unwrap();
        assert!(med > 5.0 / lambda, "median step {med} s");
        // without the block (Heun's method) it is held near h λ ≤ 2
        let (err, explicit) = run(false);
        assert!(err.abs() < 1e-2, "error {err}");
        let (_, med, _) = explicit.min_median_max().unwrap();
        assert!(med < 2.5 / lambda, "median step {med} s");
        assert!(explicit.accepted > 4 * stats.accepted);
    }

    /// `time.step_control = "pi"` reaches ROS2 too (it had been RKF45's only): the PI
    /// controller picks other steps than the elementary one and meets the same tolerance on the
    /// inertial oscillation.
    #[test]
    fn ros2_pi_control_takes_its_own_steps_and_meets_the_tolerance() {
        let s0 = [0.0, 0.0, 0.1, 0.0];
        let mut sys = InertialJ(Inertial::new());
        let ex = sys.0.exact(s0, 43200.0);
        let mut run = |control| {
            let mut r = Ros2::new(Ros2Options {
                control,
                ..Default::default()
            });
            let (mut y, mut stats) = (s0, StepStats::default());
            let tol = [25.0, 25.0, 1e-4, 1e-4];
            r.integrate(&mut sys, 0.0, 43200.0, &mut y, &tol, &mut stats)
                .unwrap();
            let ex_x = (y[0] - ex[0]).abs().max((y[1] - ex[1]).abs());
            let ex_u = (y[2] - ex[2]).abs().max((y[3] - ex[3]).abs());
            assert!(ex_x < 250.0 && ex_u < 1e-3, "{control:?}: {y:?} vs {ex:?}");
            assert_eq!(r.controller_state()[0], r.h());
            stats
        };
        let (el, pi) = (run(StepControl::Elementary), run(StepControl::Pi));
        eprintln!(
            "inertial oscillation: elementary {} accepted {} rejected, PI {} / {}",
            el.accepted, el.rejected, pi.accepted, pi.rejected
        );
        assert_ne!(el.substeps, pi.substeps);
    }

    struct ProtheroRobinson {
        lambda: f64,
        omega: f64,
        with_block: bool,
    }
    impl OdeSystem for ProtheroRobinson {
        fn len(&self) -> usize {
            2
        }
        fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
            let (g, dg) = ((self.omega * t).sin(), self.omega * (self.omega * t).cos());
            d[0] = -self.lambda * (y[0] - g) + dg;
            d[1] = 0.0;
        }
        fn local_jacobian(&self, _t: f64, _y: &[f64], out: &mut Vec<Block2>) {
            if self.with_block {
                out.push(Block2 {
                    offset: 0,
                    j: [[-self.lambda, 0.0], [0.0, 0.0]],
                });
            }
        }
        fn time_derivative(&self, t: f64, _y: &[f64], ft: &mut [f64]) -> bool {
            // ∂/∂t [λ g + g'] = λ g' + g''
            let w = self.omega;
            ft[0] = self.lambda * w * (w * t).cos() - w * w * (w * t).sin();
            ft[1] = 0.0;
            true
        }
    }

    #[test]
    fn ros2_meets_its_tolerance_on_the_inertial_oscillation_and_arrives_exactly() {
        let s0 = [0.0, 0.0, 0.1, 0.0];
        let mut sys = InertialJ(Inertial::new());
        let mut r = Ros2::new(Ros2Options::default());
        let mut y = s0;
        let mut stats = StepStats::default();
        let tol = [25.0, 25.0, 1e-4, 1e-4];
        for i in 0..4 {
            let (t0, t1) = (i as f64 * 10800.0, (i + 1) as f64 * 10800.0);
            r.integrate(&mut sys, t0, t1, &mut y, &tol, &mut stats)
                .unwrap();
        }
        let ex = sys.0.exact(s0, 43200.0);
        // the global error over the half day is a few local tolerances
        assert!(
            (y[0] - ex[0]).abs().max((y[1] - ex[1]).abs()) < 250.0,
            "{y:?} vs {ex:?}"
        );
        assert!(
            (y[2] - ex[2]).abs().max((y[3] - ex[3]).abs()) < 1e-3,
            "{y:?} vs {ex:?}"
        );
        let total: f64 = stats.substeps.iter().sum();
        assert!((total - 43200.0).abs() < 1e-6, "{total}");
        // one evaluation per attempt, and F(tₙ, yₙ) once per accepted step
        assert_eq!(stats.rhs_evals, 2 * stats.accepted + stats.rejected);
    }
}
