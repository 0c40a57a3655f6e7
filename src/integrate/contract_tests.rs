//! The contract every stepper meets in the [`Adaptive`] driver, written once and run on RKF45,
//! RKC and ROS2 (`contract!` at the end instantiates each test per stepper). What differs is
//! stated per stepper in [`Case`]: the order of the method and of its error estimate, and how
//! far the global error may exceed the local tolerance.

use super::test_systems::*;
use super::*;

/// A stepper under the contract, with what the contract expects of it.
trait Case: Stepper + Clone {
    /// Order p of the propagated solution (global error ∝ hᵖ): 5 for RKF45 (it propagates
    /// the 5th-order solution), 2 for RKC2 and ROS2.
    const ORDER: f64;
    /// Order k of the error estimate (local error ∝ hᵏ): the step count grows like
    /// tol^(−1/k) when the tolerance is tightened.
    const ESTIMATE_ORDER: f64;
    /// The largest final velocity error on the inertial oscillation at the loose tolerance,
    /// in velocity tolerances: 10 (RKF45, ROS2), 15 for RKC, whose phase error of a second-order
    /// method, (f h)³/6 per step, accumulates to 11.6 tolerances over ~50 steps.
    const INERTIAL_U: f64;
    /// Whether the tolerances of the inertial test set the step (RKF45's loose steps are held
    /// at the 3600-s output interval, so the laws of tightening do not apply to it).
    const TOLERANCE_SETS_STEPS: bool;
    /// The absolute tolerance of the smooth scalar problem ([`Forced`] over 7 s): 1e-10 for
    /// RKF45, 1e-8 for RKC, 1e-6 for ROS2, whose estimate, the error of its first-order
    /// embedded solution, is O(h²) (at 1e-8 it would need ~10⁵ steps of 10⁻⁴ s).
    const FINE_TOL: f64;
    /// Whether `h_min` bounds a step held short by stability (explicit Runge–Kutta steppers);
    /// RKC caps such steps below `h_min` by design and takes more stages instead.
    const H_MIN_BOUNDS_STABILITY: bool;
    /// A fresh stepper.
    fn make() -> Self;
}

impl Case for Rkf45 {
    const ORDER: f64 = 5.0;
    const ESTIMATE_ORDER: f64 = 5.0;
    const INERTIAL_U: f64 = 10.0;
    const TOLERANCE_SETS_STEPS: bool = false;
    const FINE_TOL: f64 = 1e-10;
    const H_MIN_BOUNDS_STABILITY: bool = true;
    fn make() -> Self {
        Rkf45::new()
    }
}

impl Case for Rkc {
    const ORDER: f64 = 2.0;
    const ESTIMATE_ORDER: f64 = 3.0;
    const INERTIAL_U: f64 = 15.0;
    const TOLERANCE_SETS_STEPS: bool = true;
    const FINE_TOL: f64 = 1e-8;
    const H_MIN_BOUNDS_STABILITY: bool = false;
    fn make() -> Self {
        Rkc::new(RkcOptions::default())
    }
}

impl Case for Ros2 {
    const ORDER: f64 = 2.0;
    // the embedded solution is first order: its local error, the estimate, is O(h²)
    const ESTIMATE_ORDER: f64 = 2.0;
    const INERTIAL_U: f64 = 10.0;
    const TOLERANCE_SETS_STEPS: bool = true;
    const FINE_TOL: f64 = 1e-6;
    const H_MIN_BOUNDS_STABILITY: bool = true;
    fn make() -> Self {
        Ros2::new()
    }
}

fn driver<T: Case>(opts: StepOptions) -> Adaptive<T> {
    Adaptive::new(T::make(), opts)
}

/// Fixed steps converge at the stepper's order on a forced linear and a nonlinear problem,
/// within 8 % of it (RKF45: 4.6–5.4).
fn converges_at_its_order<T: Case>() {
    let p = T::ORDER;
    // fewer steps for the fifth-order method, whose error reaches rounding sooner; the
    // second-order ones start at h = 1/8, inside their asymptotic range (at h = 1/4 ROS2's
    // first ratio is 2.18)
    let n0 = if p > 4.0 { 8 } else { 32 };
    let problems: [(&dyn OdeSystem, f64, f64, f64, usize); 2] = [
        (&Forced, 1.0, 4.0, forced_exact(1.0, 4.0), n0),
        (&Logistic, 0.1, 2.0, logistic_exact(0.1, 2.0), 2 * n0),
    ];
    for (sys, y0, tend, exact, n) in problems {
        let errs: Vec<f64> = [n, 2 * n, 4 * n, 8 * n]
            .iter()
            .map(|&n| (fixed_steps(&mut T::make(), sys, &[y0], tend, n)[0] - exact).abs())
            .collect();
        let orders: Vec<f64> = errs.windows(2).map(|w| order(w[0], w[1])).collect();
        eprintln!("errors {errs:?}, orders {orders:.3?}");
        for q in orders {
            assert!(
                (q - p).abs() <= 0.08 * p,
                "observed order {q}, expected {p}"
            );
        }
    }
}

fn run_inertial<T: Case>(tol_x: f64, tol_u: f64, h_initial: f64) -> (f64, f64, StepStats) {
    let mut rk = driver::<T>(StepOptions {
        h_initial,
        ..Default::default()
    });
    run_inertial_with(&mut rk, tol_x, tol_u, 12)
}

/// The tolerances bound the error on the inertial oscillation, and tightening them by 10³
/// reduces it. Where the tolerances set the steps, h ∝ tol^(1/k) for an estimate of order k
/// and the global error ∝ hᵖ: tightening multiplies the step count by 10^(3/k) (within 40 %)
/// and divides the error by 10^(3p/k) (within a factor 2): 100 for RKC, 1000 for ROS2.
fn tolerance_controls_the_error<T: Case>() {
    let (tx, tu) = (25.0, 1e-4);
    let (ex, eu, st) = run_inertial::<T>(tx, tu, 600.0);
    let (mn, md, mx) = st.min_median_max().unwrap();
    eprintln!(
        "loose: x err {ex:.3e} m (tol {tx}), u err {eu:.3e} m/s (tol {tu}); acc {} rej {} \
         evals {}; h min/med/max {mn:.0}/{md:.0}/{mx:.0}",
        st.accepted, st.rejected, st.rhs_evals
    );
    assert!(ex <= 10.0 * tx, "position error {ex}");
    assert!(eu <= T::INERTIAL_U * tu, "velocity error {eu}");

    let (ex2, eu2, st2) = run_inertial::<T>(tx * 1e-3, tu * 1e-3, 600.0);
    let steps = st2.accepted as f64 / st.accepted as f64;
    eprintln!(
        "tight: x err {ex2:.3e} m, u err {eu2:.3e} m/s; acc {} rej {}; error reduction x {:.0}, \
         u {:.0}; step ratio {steps:.2}",
        st2.accepted,
        st2.rejected,
        ex / ex2,
        eu / eu2
    );
    assert!(ex2 < ex && eu2 < eu, "tightening tol must reduce the error");
    assert!(st2.accepted > st.accepted);
    if T::TOLERANCE_SETS_STEPS {
        let want = 1e3f64.powf(1.0 / T::ESTIMATE_ORDER);
        assert!(
            (0.6 * want..=1.4 * want).contains(&steps),
            "step ratio {steps}, expected {want}"
        );
        let want = 1e3f64.powf(T::ORDER / T::ESTIMATE_ORDER);
        for r in [ex / ex2, eu / eu2] {
            assert!(
                (0.5 * want..=2.0 * want).contains(&r),
                "error reduction {r}, expected {want}"
            );
        }
    }
}

/// A huge first step is rejected and recovered from: the result is as accurate as from a
/// sensible first step.
fn a_huge_first_step_is_rejected_and_recovers<T: Case>() {
    let (tx, tu) = (1.0, 1e-5);
    let mut rk = driver::<T>(StepOptions {
        h_initial: 1e5,
        ..Default::default()
    });
    let (ex, eu, st) = run_inertial_with(&mut rk, tx, tu, 1);
    let mut rk = driver::<T>(StepOptions::default());
    let (ex0, eu0, _) = run_inertial_with(&mut rk, tx, tu, 1);
    eprintln!(
        "h0=1e5: rejected {}, accepted {}, errs {ex:.3e} {eu:.3e} (h0=600: {ex0:.3e} {eu0:.3e})",
        st.rejected, st.accepted
    );
    assert!(st.rejected > 0);
    assert!(ex <= 2.0 * ex0 && eu <= 2.0 * eu0);
}

/// Every step starts from a fresh F(t, y) after the `accepted` callback changed the system,
/// and every evaluation is counted. y' = a with a frozen during a step and set by the callback:
/// each stepper is exact for a constant derivative, so y(T) = Σ a_k h_k exactly iff no stale
/// F(t, y) mixes a_{k−1} into step k (which would also make the error estimate nonzero).
fn steps_start_from_fresh_derivatives_and_every_evaluation_is_counted<T: Case>() {
    let mut sys = Frozen {
        a: 1.0,
        log: Vec::new(),
        evals: Default::default(),
    };
    let mut rk = driver::<T>(StepOptions {
        h_initial: 10.0,
        ..Default::default()
    });
    let mut st = StepStats::default();
    let mut y = [0.0];
    for i in 0..10 {
        let t0 = 100.0 * i as f64;
        rk.integrate(&mut sys, t0, t0 + 100.0, &mut y, &[1e-9], &mut st)
            .unwrap();
    }
    let expect: f64 = sys.log.iter().map(|(a, h)| a * h).sum();
    eprintln!("frozen: {} steps, y {} vs {expect}", sys.log.len(), y[0]);
    assert!(sys.log.len() >= 10);
    assert_eq!(st.rejected, 0);
    assert!((y[0] - expect).abs() < 1e-9 * expect);
    assert_eq!(st.rhs_evals, sys.evals.get());
}

/// Contiguous sub-steps that end exactly at each `tout` of an awkward output interval, without
/// slivers; over a long interval with tiny steps the look-ahead balances the last two.
fn arrives_at_tout_exactly_without_slivers<T: Case>() {
    let mut sys = Inertial::new();
    let s0 = [0.0, 0.0, 0.1, 0.0];
    let mut y = s0;
    let tol = [25.0, 25.0, 1e-4, 1e-4];
    let mut rk = driver::<T>(StepOptions::default());
    let mut total = StepStats::default();
    let full = 1000.3;
    let mut t0 = 0.0;
    for i in 1..=40 {
        let tout = i as f64 * full;
        let mut stats = StepStats::default();
        sys.log.clear();
        rk.integrate(&mut sys, t0, tout, &mut y, &tol, &mut stats)
            .unwrap();
        let remaining = tout - t0;
        assert_eq!(sys.log[0].0, t0);
        for w in sys.log.windows(2) {
            assert_eq!(w[1].0, w[0].0 + w[0].1);
        }
        let &(tl, dtl) = sys.log.last().unwrap();
        assert!(((tl + dtl) - tout).abs() <= 4.0 * f64::EPSILON * tout);
        let (mn, _, mx) = stats.min_median_max().unwrap();
        assert!(mn >= 1e-6 * remaining, "sliver step {mn}");
        assert!(mn >= 0.2 * mx, "call {i}: steps {:?}", stats.substeps);
        total.merge(&stats);
        t0 = tout;
    }
    let ex = sys.exact(s0, t0);
    assert!((y[0] - ex[0]).abs() <= 10.0 * tol[0]);
    assert!((y[2] - ex[2]).abs() <= 10.0 * tol[2]);
    assert_eq!(total.accepted as usize, total.substeps.len());

    let mut rk = driver::<T>(StepOptions {
        h_initial: 0.3,
        h_min: 1e-6,
        ..Default::default()
    });
    let mut stats = StepStats::default();
    let mut y = [1.0];
    rk.integrate(&mut Forced, 0.0, 7.0, &mut y, &[T::FINE_TOL], &mut stats)
        .unwrap();
    let n = stats.substeps.len();
    let (last, prev) = (stats.substeps[n - 1], stats.substeps[n - 2]);
    assert!(last >= 0.3 * prev, "last {last} prev {prev}");
    let sum: f64 = stats.substeps.iter().sum();
    assert!((sum - 7.0).abs() < 1e-12);
    let err = (y[0] - forced_exact(1.0, 7.0)).abs();
    eprintln!(
        "forced to 7 s: err {err:.3e} ({:.1} tol), {n} steps",
        err / T::FINE_TOL
    );
    assert!(err < 100.0 * T::FINE_TOL, "{err}");
}

/// A step the error test keeps rejecting below `h_min` fails at the start with the state
/// untouched: by accuracy, and for explicit steppers by stability too.
fn h_min_guard<T: Case>() {
    let mut cases = vec![(1.0, 1e-12)];
    if T::H_MIN_BOUNDS_STABILITY {
        cases.push((1e6, 1e-6));
    }
    for (lambda, tol) in cases {
        let mut rk = driver::<T>(StepOptions::default());
        let mut stats = StepStats::default();
        let mut y = [1.0];
        let r = rk.integrate(&mut Decay(lambda), 0.0, 3600.0, &mut y, &[tol], &mut stats);
        let e = r.unwrap_err();
        eprintln!("{e}");
        assert!(
            matches!(e, IntegrateError::StepSizeUnderflow { t, h, h_min, error_ratio, .. }
                if t == 0.0 && h < 1.0 && h_min == 1.0 && error_ratio > 1.0),
            "{e:?}"
        );
        assert_eq!(y, [1.0], "state untouched when no step was accepted");
    }
}

fn max_substeps_guard<T: Case>() {
    let mut rk = driver::<T>(StepOptions {
        h_initial: 1.0,
        h_min: 1e-3,
        max_substeps: 5,
        ..Default::default()
    });
    let mut stats = StepStats::default();
    let mut y = [1.0];
    let r = rk.integrate(&mut Decay(1.0), 0.0, 100.0, &mut y, &[1e-6], &mut stats);
    let e = r.unwrap_err();
    eprintln!("{e}");
    assert!(
        matches!(e, IntegrateError::TooManySubsteps { max: 5, t, tout, .. }
            if t > 0.0 && t < 100.0 && tout == 100.0),
        "{e:?}"
    );
    assert_eq!(stats.accepted + stats.rejected, 5);
}

/// Non-finite derivatives that persist fail with [`IntegrateError::NonFinite`] and a finite
/// state (also when they poison the start, and RKC's spectral estimate); a non-finite region
/// ahead is survived by shrinking h.
fn non_finite_guard<T: Case>() {
    let mut rk = driver::<T>(StepOptions::default());
    let mut stats = StepStats::default();
    let mut y = [1.0];
    let e = rk
        .integrate(&mut Blowup, 0.0, 3600.0, &mut y, &[1e-6], &mut stats)
        .unwrap_err();
    eprintln!("{e}");
    assert!(matches!(e, IntegrateError::NonFinite { .. }), "{e:?}");
    assert!(y[0].is_finite());

    let mut rk = driver::<T>(StepOptions::default());
    let mut y = [1.0, 2.0];
    let e = rk
        .integrate(&mut Nan, 0.0, 3600.0, &mut y, &[1e-6; 2], &mut stats)
        .unwrap_err();
    assert!(
        matches!(e, IntegrateError::NonFinite { t, .. } if t == 0.0),
        "{e:?}"
    );
    assert_eq!(y, [1.0, 2.0]);

    let mut rk = driver::<T>(StepOptions::default());
    let mut y = [0.0];
    rk.integrate(&mut Spike, 0.0, 100.0, &mut y, &[1e-6], &mut stats)
        .unwrap();
    assert!((y[0] - 100.0).abs() < 1e-9);
}

/// An error from [`OdeSystem::accepted`] aborts after that step, naming it.
fn the_accepted_callback_error_aborts<T: Case>() {
    let mut rk = driver::<T>(StepOptions {
        h_initial: 10.0,
        ..Default::default()
    });
    let mut stats = StepStats::default();
    let e = rk
        .integrate(&mut Stop(0), 0.0, 1e4, &mut [0.0], &[1.0], &mut stats)
        .unwrap_err();
    assert!(
        matches!(&e, IntegrateError::Callback { message, t, dt }
            if message.contains("domain") && *t == 10.0 && *dt > 0.0),
        "{e:?}"
    );
    assert_eq!(stats.accepted, 2);
}

fn input_validation<T: Case>() {
    let mut rk = driver::<T>(StepOptions::default());
    let mut st = StepStats::default();
    let e = rk.integrate(&mut Decay(1.0), 0.0, 1.0, &mut [1.0, 2.0], &[1.0], &mut st);
    assert!(matches!(e, Err(IntegrateError::DimensionMismatch { .. })));
    for bad in [0.0, f64::NAN] {
        let e = rk.integrate(&mut Decay(1.0), 0.0, 1.0, &mut [1.0], &[bad], &mut st);
        assert!(matches!(
            e,
            Err(IntegrateError::InvalidTolerance { index: 0, .. })
        ));
    }
    let e = rk.integrate(&mut Decay(1.0), 1.0, 0.0, &mut [1.0], &[1.0], &mut st);
    assert!(matches!(e, Err(IntegrateError::InvalidInterval { .. })));
    let mut y = [1.0];
    rk.integrate(&mut Decay(1.0), 5.0, 5.0, &mut y, &[1.0], &mut st)
        .unwrap();
    assert_eq!((y, st.rhs_evals), ([1.0], 0));
    let mut rk = driver::<T>(StepOptions {
        h_initial: 0.0,
        ..Default::default()
    });
    let e = rk.integrate(&mut Decay(1.0), 0.0, 1.0, &mut [1.0], &[1.0], &mut st);
    assert!(matches!(e, Err(IntegrateError::InvalidStepSize { .. })));
}

/// One driver integrates systems of changing size; the statistics merge.
fn buffers_follow_system_size<T: Case>() {
    let mut rk = driver::<T>(StepOptions::default());
    let mut st = StepStats::default();
    for (i, n) in [3usize, 7, 2, 0, 5].into_iter().enumerate() {
        let mut y = vec![1.0; n];
        let tol = vec![1e-8; n];
        let t0 = i as f64 * 3600.0;
        rk.integrate(&mut Many(n), t0, t0 + 3600.0, &mut y, &tol, &mut st)
            .unwrap();
        for v in &y {
            let err = (v - (-0.36f64).exp()).abs();
            // 10 tolerances for RKF45, 100 for the second-order steppers
            assert!(err < 10f64.powf(6.0 / T::ORDER) * 1e-8, "{n}: {err}");
        }
    }
    let mut other = StepStats::default();
    other.merge(&st);
    other.merge(&st);
    assert_eq!(other.accepted, 2 * st.accepted);
    assert_eq!(other.substeps.len(), 2 * st.substeps.len());
}

/// Every attempt is counted once, under the class whose tolerance set its error ratio: a tight
/// position tolerance puts them all under positions, a tight velocity one under velocities.
fn step_limits_are_counted_by_the_class_of_the_limiting_component<T: Case>() {
    for (tol_x, tol_u, class) in [(1e-3, 1e3, 0), (1e9, 1e-7, 1)] {
        let mut rk = driver::<T>(StepOptions::default());
        let mut sys = Classed(Inertial::new());
        let mut y = [0.0, 0.0, 0.1, 0.0];
        let mut stats = StepStats::default();
        let tol = [tol_x, tol_x, tol_u, tol_u];
        rk.integrate(&mut sys, 0.0, 86400.0, &mut y, &tol, &mut stats)
            .unwrap();
        let attempts = stats.accepted + stats.rejected;
        assert!(attempts > 10, "{attempts}");
        let mut want = [0; 2];
        want[class] = attempts;
        assert_eq!(stats.limiting, want[..=class].to_vec(), "class {class}");
        let mut merged = StepStats::default();
        merged.merge(&stats);
        merged.merge(&stats);
        assert_eq!(merged.limiting[class], 2 * attempts);
    }
}

/// The driver's state saved after 6 of 12 full steps and restored into a fresh driver
/// continues the run bit for bit, under each controller the stepper offers.
fn a_restored_state_continues_the_run_bit_for_bit<T: Case>() {
    let mut controls = vec![StepControl::Elementary];
    if T::make().law().pi.is_some() {
        controls.push(StepControl::Pi);
    }
    for control in controls {
        let opts = StepOptions {
            control,
            ..Default::default()
        };
        let tol = [25.0, 25.0, 1e-4, 1e-4];
        let full = 3600.0;
        let run = |rk: &mut Adaptive<T>, y: &mut [f64; 4], steps: std::ops::Range<usize>| {
            let mut stats = StepStats::default();
            for i in steps {
                let (t0, t1) = (i as f64 * full, (i + 1) as f64 * full);
                rk.integrate(&mut Inertial::new(), t0, t1, y, &tol, &mut stats)
                    .unwrap();
            }
            stats
        };
        let mut straight = driver::<T>(opts);
        let mut y = [0.0, 0.0, 0.1, 0.0];
        let all = run(&mut straight, &mut y, 0..12);

        let mut first = driver::<T>(opts);
        let mut y2 = [0.0, 0.0, 0.1, 0.0];
        let mut split = run(&mut first, &mut y2, 0..6);
        let saved = first.state();
        let mut second = driver::<T>(opts);
        second.set_state(&saved);
        assert_eq!(second.state(), saved);
        split.merge(&run(&mut second, &mut y2, 6..12));

        assert_eq!(y.map(f64::to_bits), y2.map(f64::to_bits), "{control:?}");
        assert_eq!(all, split, "{control:?}");
    }
}

/// The contract tests for one stepper type, in a module of that name.
macro_rules! contract {
    ($name:ident, $stepper:ty) => {
        mod $name {
            use super::*;

            #[test]
            fn converges_at_its_order() {
                super::converges_at_its_order::<$stepper>();
            }
            #[test]
            fn tolerance_controls_the_error() {
                super::tolerance_controls_the_error::<$stepper>();
            }
            #[test]
            fn a_huge_first_step_is_rejected_and_recovers() {
                super::a_huge_first_step_is_rejected_and_recovers::<$stepper>();
            }
            #[test]
            fn steps_start_from_fresh_derivatives_and_every_evaluation_is_counted() {
                super::steps_start_from_fresh_derivatives_and_every_evaluation_is_counted::<
                    $stepper,
                >();
            }
            #[test]
            fn arrives_at_tout_exactly_without_slivers() {
                super::arrives_at_tout_exactly_without_slivers::<$stepper>();
            }
            #[test]
            fn h_min_guard() {
                super::h_min_guard::<$stepper>();
            }
            #[test]
            fn max_substeps_guard() {
                super::max_substeps_guard::<$stepper>();
            }
            #[test]
            fn non_finite_guard() {
                super::non_finite_guard::<$stepper>();
            }
            #[test]
            fn the_accepted_callback_error_aborts() {
                super::the_accepted_callback_error_aborts::<$stepper>();
            }
            #[test]
            fn input_validation() {
                super::input_validation::<$stepper>();
            }
            #[test]
            fn buffers_follow_system_size() {
                super::buffers_follow_system_size::<$stepper>();
            }
            #[test]
            fn step_limits_are_counted_by_the_class_of_the_limiting_component() {
                super::step_limits_are_counted_by_the_class_of_the_limiting_component::<
                    $stepper,
                >();
            }
            #[test]
            fn a_restored_state_continues_the_run_bit_for_bit() {
                super::a_restored_state_continues_the_run_bit_for_bit::<$stepper>();
            }
        }
    };
}

contract!(rkf45, Rkf45);
contract!(rkc, Rkc);
contract!(ros2, Ros2);
