//! The Runge–Kutta–Fehlberg 4(5) stepper (docs/model.md §8.1), the paper's integrator.
//!
//! This file holds the Fehlberg (1969) tableau, the six stages of one step, the embedded error
//! estimate and RKF45's constants of the step-size controller; the adaptive loop around it is
//! [`super::Adaptive`]. The 5th-order solution is propagated (local extrapolation, as in the
//! Watts & Shampine RKF45 code) and the embedded 4th-order solution only provides the error
//! estimate, of order k = 5 (local error ∝ h⁵), which the driver tests against per-component
//! *absolute* tolerances. F(t, y) at the start of a step is reused after a rejection, so a
//! rejected attempt costs five evaluations and an accepted one six.

use super::{Branch, ControlLaw, OdeSystem, Root, Stepper, Trial};

// Fehlberg (1969) tableau.
const C2: f64 = 1.0 / 4.0;
const C3: f64 = 3.0 / 8.0;
const C4: f64 = 12.0 / 13.0;
const C5: f64 = 1.0;
const C6: f64 = 1.0 / 2.0;

const A21: f64 = 1.0 / 4.0;
const A31: f64 = 3.0 / 32.0;
const A32: f64 = 9.0 / 32.0;
const A41: f64 = 1932.0 / 2197.0;
const A42: f64 = -7200.0 / 2197.0;
const A43: f64 = 7296.0 / 2197.0;
const A51: f64 = 439.0 / 216.0;
const A52: f64 = -8.0;
const A53: f64 = 3680.0 / 513.0;
const A54: f64 = -845.0 / 4104.0;
const A61: f64 = -8.0 / 27.0;
const A62: f64 = 2.0;
const A63: f64 = -3544.0 / 2565.0;
const A64: f64 = 1859.0 / 4104.0;
const A65: f64 = -11.0 / 40.0;

// 5th-order weights (propagated); b5_2 = 0.
const B5_1: f64 = 16.0 / 135.0;
const B5_3: f64 = 6656.0 / 12825.0;
const B5_4: f64 = 28561.0 / 56430.0;
const B5_5: f64 = -9.0 / 50.0;
const B5_6: f64 = 2.0 / 55.0;

// Error weights b5 - b4; the second one is 0.
const E1: f64 = 1.0 / 360.0;
const E3: f64 = -128.0 / 4275.0;
const E4: f64 = -2197.0 / 75240.0;
const E5: f64 = 1.0 / 50.0;
const E6: f64 = 2.0 / 55.0;

/// RKF45's step-size law: h ← 0.9 E^{−1/5} h, at most 5 after an accepted step (reached at
/// E = 0.18⁵) and at least 0.1 after a rejected one (reached at E = 9⁵), the classic
/// thresholds on E rather than bounds on the factor; Gustafsson's PI exponents ki = 0.7/5,
/// kp = 0.4/5.
pub const RKF45_LAW: ControlLaw = ControlLaw {
    safety: 0.9,
    root: Root::Pow(0.2),
    grow: Branch {
        bounds: [f64::NEG_INFINITY, f64::INFINITY],
        ratio: 1.889568e-4,
        fixed: 5.0,
    },
    shrink: Branch {
        bounds: [f64::NEG_INFINITY, f64::INFINITY],
        ratio: 59049.0,
        fixed: 0.1,
    },
    pi: Some([0.14, 0.08]),
};

/// The RKF45 stepper: the six stage derivatives and the candidate state, sized to the system
/// on every call of the driver, so a step does not allocate.
#[derive(Debug, Clone, Default)]
pub struct Rkf45 {
    k: [Vec<f64>; 6],
    stage: Vec<f64>,
}

impl Rkf45 {
    /// A stepper with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// One RKF45 step of size h from (t, y), assuming `self.k[0]` already holds F(t, y).
    /// Leaves the 5th-order solution in `self.stage` and `k[1..6]` filled; five evaluations.
    fn stages<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, h: f64, y: &[f64]) {
        let [k1, k2, k3, k4, k5, k6] = &mut self.k;
        let st = &mut self.stage;

        for i in 0..y.len() {
            st[i] = y[i] + h * A21 * k1[i];
        }
        sys.rhs(t + C2 * h, st, k2);
        for i in 0..y.len() {
            st[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
        }
        sys.rhs(t + C3 * h, st, k3);
        for i in 0..y.len() {
            st[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        sys.rhs(t + C4 * h, st, k4);
        for i in 0..y.len() {
            st[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        sys.rhs(t + C5 * h, st, k5);
        for i in 0..y.len() {
            st[i] =
                y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        sys.rhs(t + C6 * h, st, k6);
        for i in 0..y.len() {
            st[i] = y[i]
                + h * (B5_1 * k1[i] + B5_3 * k3[i] + B5_4 * k4[i] + B5_5 * k5[i] + B5_6 * k6[i]);
        }
    }

    /// Local error estimate (b5 − b4 combination) of component i of the last step.
    #[inline]
    fn err_component(&self, h: f64, i: usize) -> f64 {
        let k = &self.k;
        h * (E1 * k[0][i] + E3 * k[2][i] + E4 * k[3][i] + E5 * k[4][i] + E6 * k[5][i])
    }

    /// Take one step of size `h` from (t, y) without any error control: `y` is replaced by the
    /// propagated 5th-order solution and `err` receives the embedded error estimate
    /// (5th minus 4th order solution). Uses six derivative evaluations. Does not call
    /// [`OdeSystem::accepted`].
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
        sys.rhs(t, y, &mut self.k[0]);
        self.stages(sys, t, h, y);
        for (i, e) in err.iter_mut().enumerate() {
            *e = self.err_component(h, i);
        }
        y.copy_from_slice(&self.stage);
    }
}

impl Stepper for Rkf45 {
    fn law(&self) -> ControlLaw {
        RKF45_LAW
    }

    fn resize(&mut self, n: usize) {
        for k in &mut self.k {
            k.resize(n, 0.0);
        }
        self.stage.resize(n, 0.0);
    }

    fn start<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, y: &[f64]) -> u64 {
        sys.rhs(t, y, &mut self.k[0]);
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
        self.stages(sys, t, h, y);
        Some(Trial::of(tol, &self.stage, 5, |j| self.err_component(h, j)))
    }

    fn candidate(&self) -> &[f64] {
        &self.stage
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_systems::*;
    use super::super::{Adaptive, StepControl, StepOptions, StepStats};
    use super::*;

    #[test]
    fn tableau_is_consistent() {
        let rows: [(f64, &[f64]); 5] = [
            (C2, &[A21]),
            (C3, &[A31, A32]),
            (C4, &[A41, A42, A43]),
            (C5, &[A51, A52, A53, A54]),
            (C6, &[A61, A62, A63, A64, A65]),
        ];
        for (c, a) in rows {
            assert!((a.iter().sum::<f64>() - c).abs() < 1e-14);
        }
        let b5 = B5_1 + B5_3 + B5_4 + B5_5 + B5_6;
        assert!((b5 - 1.0).abs() < 1e-14);
        assert!((E1 + E3 + E4 + E5 + E6).abs() < 1e-14);
        // b4 = b5 - e must match the 4th-order weights of docs/model.md §8.1.
        let b4 = [B5_1 - E1, B5_3 - E3, B5_4 - E4, B5_5 - E5, B5_6 - E6];
        let spec = [25.0 / 216.0, 1408.0 / 2565.0, 2197.0 / 4104.0, -0.2, 0.0];
        for (x, s) in b4.iter().zip(spec) {
            assert!((x - s).abs() < 1e-15, "{x} vs {s}");
        }
    }

    /// The driver's law with RKF45's constants is the piecewise form RKF45 has always used,
    /// to the bit: after an accepted step 0.9 E^{−1/5} above E = 0.18⁵ and 5 below; after a
    /// rejected one 0.9 E^{−1/5} below E = 9⁵ and 0.1 above. (A clamp to [0.1, 5] would differ:
    /// 0.9 E^{−1/5} is 5.000000000000001 just above 0.18⁵ and 0.09999999999999999 just below
    /// 9⁵.) Checked over 10⁵ ulps either side of both thresholds.
    #[test]
    fn the_control_law_is_the_piecewise_rkf45_one() {
        const E_ACCEPT_CEIL: f64 = 1.889568e-4;
        const E_REJECT_FLOOR: f64 = 59049.0;
        let near = |x: f64, d: i64| f64::from_bits((x.to_bits() as i64 + d) as u64);
        for d in -100_000..100_000 {
            let e = near(E_ACCEPT_CEIL, d);
            let old = if e > E_ACCEPT_CEIL {
                0.9 * e.powf(-0.2)
            } else {
                5.0
            };
            assert_eq!(RKF45_LAW.grow(e).to_bits(), old.to_bits(), "accept {e:e}");
            let e = near(E_REJECT_FLOOR, d);
            let old = if e < E_REJECT_FLOOR {
                0.9 * e.powf(-0.2)
            } else {
                0.1
            };
            assert_eq!(RKF45_LAW.shrink(e).to_bits(), old.to_bits(), "reject {e:e}");
        }
        assert_eq!(RKF45_LAW.grow(0.0), 5.0);
        assert_eq!(RKF45_LAW.shrink(f64::INFINITY), 0.1);
    }

    #[test]
    fn error_estimate_scales_like_h5() {
        // One step from t = 0 for a sequence of halved h: the embedded estimate is the local error
        // of the 4th-order solution, O(h^5); it must also agree with the true local error of the
        // 4th-order solution to leading order.
        let mut rk = Rkf45::new();
        let y0 = 0.1;
        let hs = [0.2, 0.1, 0.05, 0.025];
        let mut ests = Vec::new();
        for &h in &hs {
            let mut y = [y0];
            let mut err = [0.0];
            rk.step_fixed(&Logistic, 0.0, h, &mut y, &mut err);
            let y4 = y[0] - err[0];
            let true_err4 = logistic_exact(y0, h) - y4;
            let rel = (err[0] - true_err4).abs() / true_err4.abs();
            eprintln!(
                "h {h}: estimate {:.3e}, true 4th-order local error {true_err4:.3e}",
                err[0]
            );
            assert!(rel < 0.3, "estimate off by {rel}");
            ests.push(err[0].abs());
        }
        for w in ests.windows(2) {
            let p = order(w[0], w[1]);
            eprintln!("estimate order {p:.3}");
            assert!((4.6..=5.4).contains(&p), "estimate order {p}");
        }
    }

    #[test]
    fn exact_inertial_solution_is_right() {
        // Sanity check of the test's own exact solution against a very tight integration.
        let sys = Inertial::new();
        let s = sys.exact([0.0, 0.0, 0.1, 0.0], 2.0 * std::f64::consts::PI / sys.f);
        // After one inertial period the velocity is back to u0 * e^{-kT}.
        let decay = (-sys.k * 2.0 * std::f64::consts::PI / sys.f).exp();
        assert!((s[2] - 0.1 * decay).abs() < 1e-12 && s[3].abs() < 1e-12);
        let mut rk = Adaptive::new(Rkf45::new(), StepOptions::default());
        let (ex, eu, _) = run_inertial_with(&mut rk, 1e-6, 1e-12, 12);
        assert!(ex < 1e-4 && eu < 1e-10, "{ex} {eu}");
    }

    /// The global error on the inertial oscillation stays within 10 tolerances, also with the
    /// tolerances tightened by 10³ and after a huge first step: RKF45 propagates the
    /// 5th-order solution, whose error is far below the 4th-order estimate.
    #[test]
    fn the_global_error_stays_within_ten_tolerances() {
        for (tx, tu, h_initial, nfull) in [(25e-3, 1e-7, 600.0, 12), (1.0, 1e-5, 1e5, 1)] {
            let opts = StepOptions {
                h_initial,
                ..Default::default()
            };
            let mut rk = Adaptive::new(Rkf45::new(), opts);
            let (ex, eu, _) = run_inertial_with(&mut rk, tx, tu, nfull);
            assert!(ex <= 10.0 * tx && eu <= 10.0 * tu, "{ex} {eu}");
        }
    }

    /// A fast decay from a 600-s first step is resolved to 10 tolerances, and F(t, y) is reused
    /// after each rejection: five evaluations per rejected attempt, six per accepted one.
    #[test]
    fn a_fast_decay_is_resolved_and_a_rejection_reuses_the_first_stage() {
        let mut rk = Adaptive::new(
            Rkf45::new(),
            StepOptions {
                h_min: 1e-6,
                ..Default::default()
            },
        );
        let mut stats = StepStats::default();
        let mut y = [1.0];
        rk.integrate(&mut Decay(50.0), 0.0, 0.2, &mut y, &[1e-9], &mut stats)
            .unwrap();
        assert!(stats.rejected > 0);
        assert!((y[0] - (-10.0f64).exp()).abs() < 1e-8);
        assert_eq!(
            stats.rhs_evals,
            6 * stats.accepted + 5 * stats.rejected,
            "k1 is reused after a rejection"
        );
    }

    /// The PI controller meets the same tolerances on the inertial oscillation, and on a stiff
    /// relaxation (where stability, not accuracy, bounds the step) it rejects fewer steps than
    /// the elementary controller's accept–reject cycle.
    #[test]
    fn pi_control_meets_the_tolerances_and_damps_rejections_when_stiff() {
        let pi = StepOptions {
            control: StepControl::Pi,
            ..Default::default()
        };
        let mut rk = Adaptive::new(Rkf45::new(), pi);
        let (ex, eu, _) = run_inertial_with(&mut rk, 25.0, 1e-4, 12);
        assert!(ex <= 250.0 && eu <= 1e-3, "{ex} {eu}");
        // y' = −λ (y − cos ωt): the solution follows cos ωt smoothly, so accuracy would
        // allow long steps, and only stability (h λ ≲ 3) bounds them
        struct Relax;
        impl OdeSystem for Relax {
            fn len(&self) -> usize {
                1
            }
            fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
                d[0] = -0.01 * (y[0] - (1e-5 * t).cos());
            }
        }
        let stiff = |control| {
            let mut rk = Adaptive::new(
                Rkf45::new(),
                StepOptions {
                    control,
                    h_initial: 1.0,
                    ..Default::default()
                },
            );
            let (mut y, mut st) = ([1.0], StepStats::default());
            rk.integrate(&mut Relax, 0.0, 2e5, &mut y, &[1e-6], &mut st)
                .unwrap();
            // the quasi-steady solution y ≈ cos ωt + (ω/λ) sin ωt
            let want = (2.0f64).cos() + 1e-3 * (2.0f64).sin();
            assert!(
                (y[0] - want).abs() < 1e-5,
                "{control:?}: {} vs {want}",
                y[0]
            );
            st
        };
        let (el, pi) = (stiff(StepControl::Elementary), stiff(StepControl::Pi));
        eprintln!(
            "stiff decay: elementary {} accepted {} rejected, PI {} accepted {} rejected",
            el.accepted, el.rejected, pi.accepted, pi.rejected
        );
        assert!(pi.rejected * 2 < el.rejected, "{el:?} {pi:?}");
    }
}
