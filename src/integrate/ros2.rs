//! Second-order Rosenbrock–W integrator (ROS2) with a cell-local, linearised implicit part.
//!
//! This file holds the [`Ros2`] stepper: its stages, the 2 × 2 block solves and its constants
//! of the step-size controller (the adaptive loop is [`super::Adaptive`]). It is an
//! alternative to [`super::Rkf45`] for the stiffness that limits the paper's integrator in the
//! Arctic runs: the ice–ocean drag. Its rate 2ρ_w C_w |U_w − u| /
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
//! ([`super::StepControl::Elementary`]) or Gustafsson's PI controller with the exponents of an order-2
//! estimate, h ← 0.9 E^{−0.35} E_prev^{0.2} h ([`super::StepControl::Pi`]).
//!
//! [`super::StepControl`] is the driver's; the error estimate is of order k = 2.

use super::{Branch, ControlLaw, OdeSystem, Root, Stepper, Trial};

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

/// ROS2's step-size law for its order-2 estimate: h ← 0.9 / √E h within [0.2, 5] after an
/// accepted step (5 at E = 0) and at least 0.1 after a rejected one; PI exponents ki = 0.7/2,
/// kp = 0.4/2.
pub const ROS2_LAW: ControlLaw = ControlLaw {
    safety: 0.9,
    root: Root::Sqrt,
    grow: Branch {
        bounds: [0.2, 5.0],
        ratio: 0.0,
        fixed: 5.0,
    },
    shrink: Branch {
        bounds: [0.1, f64::INFINITY],
        ratio: f64::INFINITY,
        fixed: 0.1,
    },
    pi: Some([0.35, 0.2]),
};

/// The ROS2 stepper (see the module documentation): F(tₙ, yₙ), the stage vectors, ∂F/∂t and
/// the Jacobian blocks of the current step.
#[derive(Debug, Clone, Default)]
pub struct Ros2 {
    f0: Vec<f64>,
    k1: Vec<f64>,
    k2: Vec<f64>,
    stage: Vec<f64>,
    ft: Vec<f64>,
    has_ft: bool,
    blocks: Vec<Block2>,
}

impl Ros2 {
    /// A stepper with empty buffers.
    pub fn new() -> Self {
        Self::default()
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
}

impl Stepper for Ros2 {
    fn law(&self) -> ControlLaw {
        ROS2_LAW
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

    fn start<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, y: &[f64]) -> u64 {
        self.linearise(sys, t, y);
        1
    }

    fn attempt<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &S,
        t: f64,
        h: f64,
        y: &[f64],
        tol: &[f64],
    ) -> Option<Trial> {
        self.step(sys, t, h, y);
        Some(Trial::of(tol, &self.stage, 1, |j| self.k2[j]))
    }

    fn candidate(&self) -> &[f64] {
        &self.stage
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_systems::{Forced, Inertial, fixed_steps, forced_exact};
    use super::super::{Adaptive, StepControl, StepOptions, StepStats};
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

    fn global_error(sys: &dyn OdeSystem, y0: &[f64], t1: f64, h: f64, exact: &[f64]) -> f64 {
        let n = (t1 / h).round() as usize;
        fixed_steps(&mut Ros2::new(), sys, y0, t1, n)
            .iter()
            .zip(exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn ros2_converges_at_second_order_with_and_without_a_jacobian() {
        // non-autonomous forcing (no Jacobian: Heun's method)
        let ex = [forced_exact(1.0, 2.0)];
        let e1 = global_error(&Forced, &[1.0], 2.0, 0.02, &ex);
        let e2 = global_error(&Forced, &[1.0], 2.0, 0.01, &ex);
        let order = (e1 / e2).log2();
        assert!((order - 2.0).abs() < 0.1, "order {order} ({e1:e}, {e2:e})");
        // the inertial oscillation with its friction block
        let s0 = [0.0, 0.0, 0.1, 0.0];
        let sys = InertialJ(Inertial::new());
        let ex = sys.0.exact(s0, 43200.0);
        let (e1, e2) = (
            global_error(&sys, &s0, 43200.0, 600.0, &ex),
            global_error(&sys, &s0, 43200.0, 300.0, &ex),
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
            let mut r = Adaptive::new(Ros2::new(), StepOptions::default());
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
            let mut r = Adaptive::new(
                Ros2::new(),
                StepOptions {
                    control,
                    ..Default::default()
                },
            );
            let (mut y, mut stats) = (s0, StepStats::default());
            let tol = [25.0, 25.0, 1e-4, 1e-4];
            r.integrate(&mut sys, 0.0, 43200.0, &mut y, &tol, &mut stats)
                .unwrap();
            let ex_x = (y[0] - ex[0]).abs().max((y[1] - ex[1]).abs());
            let ex_u = (y[2] - ex[2]).abs().max((y[3] - ex[3]).abs());
            assert!(ex_x < 250.0 && ex_u < 1e-3, "{control:?}: {y:?} vs {ex:?}");
            assert_eq!(r.state().h, r.h());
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
        let mut r = Adaptive::new(Ros2::new(), StepOptions::default());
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
