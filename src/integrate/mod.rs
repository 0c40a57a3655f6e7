//! Time stepping of the cell ODE system.
//!
//! This module owns the adaptive Runge–Kutta–Fehlberg 4(5) integrator (SPEC §8.1) that advances
//! the state vector of all cells from one output time to the next ("full step"), choosing its own
//! internal sub-steps. The 5th-order solution is propagated (local extrapolation, as in the
//! Watts & Shampine RKF45 code) and the embedded 4th-order solution only provides the error
//! estimate, which is tested against per-component *absolute* tolerances. [`rkc`] holds a
//! second-order Runge–Kutta–Chebyshev alternative for stiff (viscous-regime) configurations,
//! [`ros2`] a second-order Rosenbrock–W alternative that treats each cell's water drag
//! implicitly.

use thiserror::Error;

mod kinds;
pub use kinds::{IntegratorKind, Ros2Jacobian};

pub mod rkc;
pub mod ros2;
#[cfg(test)]
mod test_systems;

/// The integrator of a run: the paper's RKF45, RKC2 for viscous stiffness, or ROS2 for the
/// cell-local (drag) stiffness.
#[derive(Debug, Clone)]
pub enum Integrator {
    /// Runge–Kutta–Fehlberg 4(5) (the paper's choice).
    Rkf45(Rkf45),
    /// Second-order Runge–Kutta–Chebyshev.
    Rkc(rkc::Rkc),
    /// Second-order Rosenbrock–W with the cell-local velocity blocks implicit.
    Ros2(ros2::Ros2),
}

impl Integrator {
    /// Advance `y` from `t0` to `tout` (see [`Rkf45::integrate`]).
    pub fn integrate<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t0: f64,
        tout: f64,
        y: &mut [f64],
        tol: &[f64],
        stats: &mut StepStats,
    ) -> Result<(), IntegrateError> {
        match self {
            Integrator::Rkf45(r) => r.integrate(sys, t0, tout, y, tol, stats),
            Integrator::Rkc(r) => r.integrate(sys, t0, tout, y, tol, stats),
            Integrator::Ros2(r) => r.integrate(sys, t0, tout, y, tol, stats),
        }
    }
}

/// Validate the arguments every integrator's `integrate` takes: lengths, tolerances, interval
/// and the current step size.
pub(crate) fn check_inputs(
    n: usize,
    y: &[f64],
    tol: &[f64],
    t0: f64,
    tout: f64,
    h: f64,
) -> Result<(), IntegrateError> {
    if y.len() != n || tol.len() != n {
        return Err(IntegrateError::DimensionMismatch {
            system: n,
            y: y.len(),
            tol: tol.len(),
        });
    }
    if let Some((index, &value)) = tol
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v > 0.0))
    {
        return Err(IntegrateError::InvalidTolerance { index, value });
    }
    if !(t0.is_finite() && tout.is_finite() && t0 <= tout) {
        return Err(IntegrateError::InvalidInterval { t0, tout });
    }
    if !(h.is_finite() && h > 0.0) {
        return Err(IntegrateError::InvalidStepSize { h });
    }
    Ok(())
}

/// The next sub-step from a proposed step `h` with `remaining` = tout − t left, looking ahead
/// so that the last step is not a sliver: `(step, is_last)`.
pub(crate) fn plan_step(h: f64, remaining: f64) -> (f64, bool) {
    if h >= remaining {
        (remaining, true)
    } else if 2.0 * h > remaining {
        (0.5 * remaining, false)
    } else {
        (h, false)
    }
}

/// The error ratio E = max_j |err(j)| / tol_j of a step, its worst component, and whether every
/// error and new state `stage[j]` is finite (if not, E = ∞ and the first bad component).
pub(crate) fn error_ratio(
    tol: &[f64],
    stage: &[f64],
    err: impl Fn(usize) -> f64,
) -> (f64, usize, bool) {
    let (mut e_ratio, mut worst) = (0.0f64, 0);
    for (j, &tol_j) in tol.iter().enumerate() {
        let e = err(j);
        if !e.is_finite() || !stage[j].is_finite() {
            return (f64::INFINITY, j, false);
        }
        let r = e.abs() / tol_j;
        if r > e_ratio {
            e_ratio = r;
            worst = j;
        }
    }
    (e_ratio, worst, true)
}

/// The failure of a rejected step whose next size `h_new` fell below `h_min`.
pub(crate) fn underflow(
    finite: bool,
    t: f64,
    h_new: f64,
    h_min: f64,
    error_ratio: f64,
    component: usize,
) -> IntegrateError {
    if finite {
        IntegrateError::StepSizeUnderflow {
            t,
            h: h_new,
            h_min,
            error_ratio,
            component,
        }
    } else {
        IntegrateError::NonFinite { t, h: h_new, h_min }
    }
}

/// [`OdeSystem::accepted`] after the step from `t` of size `dt`, its refusal as an error.
pub(crate) fn notify_accepted<S: OdeSystem + ?Sized>(
    sys: &mut S,
    t: f64,
    dt: f64,
    y: &[f64],
) -> Result<(), IntegrateError> {
    sys.accepted(t, dt, y)
        .map_err(|message| IntegrateError::Callback { t, dt, message })
}

/// A system of ODEs dy/dt = F(t, y).
pub trait OdeSystem {
    /// Number of components.
    fn len(&self) -> usize;

    /// True if the system has no components.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Evaluate the derivative at (t, y) into dydt.
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]);

    /// Called after every accepted sub-step from t to t+dt with the new state y; the system may
    /// update quantities frozen during the step (default: nothing). Returning Err aborts the
    /// integration.
    fn accepted(&mut self, _t: f64, _dt: f64, _y: &[f64]) -> Result<(), String> {
        Ok(())
    }

    /// Append 2 × 2 blocks of the Jacobian ∂F/∂y at (t, y) that [`ros2::Ros2`] treats
    /// implicitly (default: none, and ROS2 is then Heun's method). The blocks may be any
    /// approximation: ROS2 keeps its order; they set only its stability.
    fn local_jacobian(&self, _t: f64, _y: &[f64], _out: &mut Vec<ros2::Block2>) {}

    /// F(t, y) into `dydt` and [`OdeSystem::local_jacobian`]'s blocks into `out`: what
    /// [`ros2::Ros2`] needs at the start of a step. The default makes the two calls; a system
    /// whose blocks come from the same sums as F overrides it to make one pass.
    fn rhs_and_local_jacobian(
        &self,
        t: f64,
        y: &[f64],
        dydt: &mut [f64],
        out: &mut Vec<ros2::Block2>,
    ) {
        self.rhs(t, y, dydt);
        self.local_jacobian(t, y, out);
    }

    /// Write (an approximation of) the explicit time derivative ∂F/∂t at (t, y) into `ft` and
    /// return true, or leave `ft` alone and return false (the default: ∂F/∂t = 0). ROS2 needs
    /// it where a stiff component relaxes toward a moving target (ice velocity toward the
    /// wind-driven drift): without it the step lags the target at first order.
    fn time_derivative(&self, _t: f64, _y: &[f64], _ft: &mut [f64]) -> bool {
        false
    }

    /// The class of component `j` for [`StepStats::limiting`] (default: all 0); the cell system
    /// tells positions (0) from velocities (1).
    fn component_class(&self, _j: usize) -> usize {
        0
    }
}

/// Options of the [`Rkf45`] integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rkf45Options {
    /// First proposed step size, seconds (default 600).
    pub h_initial: f64,
    /// Smallest step size a rejection may reduce the step to, seconds (default 1).
    pub h_min: f64,
    /// Maximum number of step attempts (accepted + rejected) per call of
    /// [`Rkf45::integrate`] (default 20000).
    pub max_substeps: usize,
    /// How the next step size follows from the error ratios (default: elementary).
    pub control: StepControl,
}

impl Default for Rkf45Options {
    fn default() -> Self {
        Self {
            h_initial: 600.0,
            h_min: 1.0,
            max_substeps: 20000,
            control: StepControl::Elementary,
        }
    }
}

/// Step-size controller of [`Rkf45`] and [`ros2::Ros2`]. Both accept a step only when every
/// component's error is within its tolerance (E ≤ 1); they differ only in the next step they
/// propose. The exponents below are RKF45's (error estimate of order k = 5); ROS2's estimate
/// is of order k = 2, and each 1/5 becomes 1/2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StepControl {
    /// h ← 0.9 E^{−1/5} h, within [0.1, 5] (the classic controller, e.g. Press et al.).
    #[default]
    Elementary,
    /// The proportional-integral controller of Gustafsson (1991; Hairer & Wanner II §IV.2):
    /// after an accepted step h ← 0.9 E^{−0.7/5} E_prev^{0.4/5} h, within [0.2, 5], where
    /// E_prev is the previous accepted step's ratio. Where stability limits the step, it damps
    /// the accept–reject cycle of the elementary controller. Rejections act as the elementary.
    Pi,
}

/// The PI controller's factor s of the next step h ← s h after an accepted step with error
/// ratio `e`, where `e_prev` is the previous accepted step's: s = 0.9 e^{−ki} e_prev^{kp}, within
/// [0.2, 5]. For an error estimate of order k (local error ∝ h^k) Gustafsson's exponents are
/// ki = 0.7/k and kp = 0.4/k.
pub(crate) fn pi_factor(e: f64, e_prev: f64, ki: f64, kp: f64) -> f64 {
    (0.9 * e.max(1e-10).powf(-ki) * e_prev.powf(kp)).clamp(0.2, 5.0)
}

/// Step statistics accumulated over one or more calls of [`Rkf45::integrate`].
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepStats {
    /// Number of accepted sub-steps.
    pub accepted: u64,
    /// Number of rejected step attempts.
    pub rejected: u64,
    /// Number of derivative (right-hand side) evaluations.
    pub rhs_evals: u64,
    /// Sizes of the accepted sub-steps, seconds, in the order they were taken.
    pub substeps: Vec<f64>,
    /// Step attempts (accepted and rejected) whose error ratio was set by a component of each
    /// [`OdeSystem::component_class`]: which tolerance limits the step. Counted since the start
    /// or the last restart (not in checkpoints).
    #[serde(skip)]
    pub limiting: Vec<u64>,
}

impl StepStats {
    /// Minimum, median and maximum accepted sub-step size, or `None` if no step was accepted.
    pub fn min_median_max(&self) -> Option<(f64, f64, f64)> {
        if self.substeps.is_empty() {
            return None;
        }
        let mut s = self.substeps.clone();
        let median = crate::numeric::median(&mut s)?;
        Some((s[0], median, s[s.len() - 1]))
    }

    /// Add the counts and sub-step sizes of `other` to `self`.
    pub fn merge(&mut self, other: &StepStats) {
        self.accepted += other.accepted;
        self.rejected += other.rejected;
        self.rhs_evals += other.rhs_evals;
        self.substeps.extend_from_slice(&other.substeps);
        for (class, &n) in other.limiting.iter().enumerate() {
            self.count_limiting(class, n);
        }
    }

    /// Count `n` attempts limited by a component of class `class`.
    pub fn count_limiting(&mut self, class: usize, n: u64) {
        if self.limiting.len() <= class {
            self.limiting.resize(class + 1, 0);
        }
        self.limiting[class] += n;
    }
}

/// Failure of [`Rkf45::integrate`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IntegrateError {
    /// The lengths of the state, the tolerances and the system disagree.
    #[error("dimension mismatch: system has {system} components, y has {y}, tol has {tol}")]
    DimensionMismatch {
        /// `OdeSystem::len()`.
        system: usize,
        /// Length of the state slice.
        y: usize,
        /// Length of the tolerance slice.
        tol: usize,
    },
    /// A tolerance is not a finite positive number.
    #[error("tolerance {index} is {value}; tolerances must be finite and > 0")]
    InvalidTolerance {
        /// Component index.
        index: usize,
        /// Offending value.
        value: f64,
    },
    /// The time interval is not finite or runs backwards.
    #[error("invalid time interval t0 = {t0} s, tout = {tout} s (need finite t0 <= tout)")]
    InvalidInterval {
        /// Start time.
        t0: f64,
        /// End time.
        tout: f64,
    },
    /// The proposed step size is not a finite positive number.
    #[error("invalid step size h = {h} s (need finite h > 0)")]
    InvalidStepSize {
        /// Offending step size.
        h: f64,
    },
    /// The error test kept failing until the step size would drop below `h_min`.
    #[error(
        "step size underflow at t = {t} s: rejected step (error ratio {error_ratio:.3e}, worst in \
         state component {component}) would need h = {h:.3e} s < h_min = {h_min} s"
    )]
    StepSizeUnderflow {
        /// Time at the start of the failing step.
        t: f64,
        /// Step size the controller asked for.
        h: f64,
        /// The configured minimum step size.
        h_min: f64,
        /// Error ratio E = max |err_j| / tol_j of the last rejected attempt.
        error_ratio: f64,
        /// The state component j with the largest |err_j| / tol_j.
        component: usize,
    },
    /// Non-finite derivatives or error estimates kept occurring until the step size would drop
    /// below `h_min`.
    #[error(
        "non-finite derivative or error estimate at t = {t} s: step reduced to h = {h:.3e} s \
         < h_min = {h_min} s"
    )]
    NonFinite {
        /// Time at the start of the failing step.
        t: f64,
        /// Step size the controller asked for.
        h: f64,
        /// The configured minimum step size.
        h_min: f64,
    },
    /// The maximum number of step attempts per call was exceeded.
    #[error(
        "too many sub-steps: {max} step attempts used, reached t = {t} s of tout = {tout} s \
         (current h = {h:.3e} s)"
    )]
    TooManySubsteps {
        /// Time reached.
        t: f64,
        /// Target time of the call.
        tout: f64,
        /// Current proposed step size.
        h: f64,
        /// The configured limit.
        max: usize,
    },
    /// [`OdeSystem::accepted`] returned an error.
    #[error("system aborted after accepted step from t = {t} s (dt = {dt} s): {message}")]
    Callback {
        /// Start of the accepted step.
        t: f64,
        /// Size of the accepted step.
        dt: f64,
        /// Message returned by the system.
        message: String,
    },
}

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

/// Above this error ratio a rejection shrinks h by the fixed factor 0.1 (0.9 E^{-1/5} = 0.1).
const E_REJECT_FLOOR: f64 = 59049.0;
/// Below this error ratio an acceptance grows h by the fixed factor 5 (0.9 E^{-1/5} = 5).
const E_ACCEPT_CEIL: f64 = 1.889568e-4;

/// Adaptive Runge–Kutta–Fehlberg 4(5) integrator with per-component absolute tolerances.
///
/// The integrator keeps the current proposed step size between calls and owns the stage
/// buffers, so the step loop does not allocate (apart from recording sub-step sizes in
/// [`StepStats`]).
#[derive(Debug, Clone)]
pub struct Rkf45 {
    opts: Rkf45Options,
    h: f64,
    k: [Vec<f64>; 6],
    stage: Vec<f64>,
    /// Error ratio of the last accepted step (for [`StepControl::Pi`]).
    e_prev: f64,
}

impl Rkf45 {
    /// Create an integrator; the first proposed step is `opts.h_initial`.
    pub fn new(opts: Rkf45Options) -> Self {
        Self {
            opts,
            h: opts.h_initial,
            k: Default::default(),
            stage: Vec::new(),
            e_prev: 1.0,
        }
    }

    /// The controller's memory between calls: the proposed step size and the last accepted
    /// step's error ratio (for checkpoints).
    pub fn controller_state(&self) -> [f64; 2] {
        [self.h, self.e_prev]
    }

    /// Restore [`Rkf45::controller_state`].
    pub fn set_controller_state(&mut self, s: [f64; 2]) {
        [self.h, self.e_prev] = s;
    }

    /// The options this integrator was created with.
    pub fn options(&self) -> &Rkf45Options {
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

    fn resize(&mut self, n: usize) {
        for k in &mut self.k {
            k.resize(n, 0.0);
        }
        self.stage.resize(n, 0.0);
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
    /// [`OdeSystem::accepted`] and does not change [`Rkf45::h`].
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

    /// Advance y from t0 to tout, calling sys.accepted after each accepted sub-step.
    /// Accumulates into stats.
    ///
    /// `tol[j]` is the absolute tolerance of component j: a step is accepted iff
    /// max_j |err_j| / tol_j ≤ 1. The final sub-step ends exactly at `tout`. On error, `y` holds
    /// the state at the end of the last accepted sub-step.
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

        let h_min = self.opts.h_min;
        let mut t = t0;
        let mut attempts = 0usize;
        // k[0] = F(t, y) is valid (reusable after a rejection, since y and t are unchanged).
        let mut k1_valid = false;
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

            if !k1_valid {
                sys.rhs(t, y, &mut self.k[0]);
                stats.rhs_evals += 1;
                k1_valid = true;
            }
            self.stages(sys, t, h, y);
            stats.rhs_evals += 5;

            // any non-finite derivative, error or new state forces E = inf
            let (e_ratio, worst, finite) =
                error_ratio(tol, &self.stage, |j| self.err_component(h, j));
            stats.count_limiting(sys.component_class(worst), 1);

            if e_ratio <= 1.0 {
                // Accept.
                y.copy_from_slice(&self.stage);
                let t_start = t;
                t = if last { tout } else { t + h };
                stats.accepted += 1;
                stats.substeps.push(h);

                let mut s = match self.opts.control {
                    StepControl::Elementary if e_ratio > E_ACCEPT_CEIL => 0.9 * e_ratio.powf(-0.2),
                    StepControl::Elementary => 5.0,
                    StepControl::Pi => pi_factor(e_ratio, self.e_prev, 0.14, 0.08),
                };
                self.e_prev = e_ratio.max(1e-4);
                if rejected_since_accept {
                    s = s.min(1.0);
                }
                self.h = s * h;
                rejected_since_accept = false;
                k1_valid = false;

                notify_accepted(sys, t_start, h, y)?;
                if last {
                    return Ok(());
                }
            } else {
                // Reject.
                stats.rejected += 1;
                rejected_since_accept = true;
                let s = if e_ratio < E_REJECT_FLOOR {
                    0.9 * e_ratio.powf(-0.2)
                } else {
                    0.1
                };
                let h_new = s * h;
                if h_new < h_min {
                    return Err(underflow(finite, t, h_new, h_min, e_ratio, worst));
                }
                self.h = h_new;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_systems::*;
    use super::*;

    /// Logistic y' = y (1 - y); exact y = 1 / (1 + (1/y0 - 1) e^{-t}).
    struct Logistic;
    impl OdeSystem for Logistic {
        fn len(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
            d[0] = y[0] * (1.0 - y[0]);
        }
    }
    fn logistic_exact(y0: f64, t: f64) -> f64 {
        1.0 / (1.0 + (1.0 / y0 - 1.0) * (-t).exp())
    }

    fn order(e_coarse: f64, e_fine: f64) -> f64 {
        (e_coarse / e_fine).log2()
    }

    /// The inertial oscillation with positions (class 0) told from velocities (class 1).
    struct Classed(Inertial);
    impl OdeSystem for Classed {
        fn len(&self) -> usize {
            4
        }
        fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
            self.0.rhs(t, y, d)
        }
        fn component_class(&self, j: usize) -> usize {
            usize::from(j >= 2)
        }
    }

    /// Every attempt is counted once, under the class whose tolerance set its error ratio:
    /// a tight position tolerance puts them all under positions, a tight velocity one under
    /// velocities.
    #[test]
    fn step_limits_are_counted_by_the_class_of_the_limiting_component() {
        for (tol_x, tol_u, class) in [(1e-3, 1e3, 0), (1e9, 1e-7, 1)] {
            for mut integ in [
                Integrator::Rkf45(Rkf45::new(Rkf45Options::default())),
                Integrator::Ros2(ros2::Ros2::new(ros2::Ros2Options::default())),
            ] {
                let mut sys = Classed(Inertial::new());
                let mut y = [0.0, 0.0, 0.1, 0.0];
                let mut stats = StepStats::default();
                integ
                    .integrate(
                        &mut sys,
                        0.0,
                        86400.0,
                        &mut y,
                        &[tol_x, tol_x, tol_u, tol_u],
                        &mut stats,
                    )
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
    }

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
        // b4 = b5 - e must match the spec's 4th-order weights.
        let b4 = [B5_1 - E1, B5_3 - E3, B5_4 - E4, B5_5 - E5, B5_6 - E6];
        let spec = [25.0 / 216.0, 1408.0 / 2565.0, 2197.0 / 4104.0, -0.2, 0.0];
        for (x, s) in b4.iter().zip(spec) {
            assert!((x - s).abs() < 1e-15, "{x} vs {s}");
        }
    }

    /// Global error of the propagated solution with fixed steps on [0, T].
    fn fixed_global_error<S: OdeSystem>(sys: &S, y0: f64, tend: f64, nsteps: usize) -> f64 {
        let mut rk = Rkf45::new(Rkf45Options::default());
        let h = tend / nsteps as f64;
        let mut y = [y0];
        let mut err = [0.0];
        for i in 0..nsteps {
            rk.step_fixed(sys, i as f64 * h, h, &mut y, &mut err);
        }
        y[0]
    }

    #[test]
    fn fifth_order_global_convergence() {
        let (y0, tend) = (1.0, 4.0);
        let exact = forced_exact(y0, tend);
        let ns = [8usize, 16, 32, 64];
        let errs: Vec<f64> = ns
            .iter()
            .map(|&n| (fixed_global_error(&Forced, y0, tend, n) - exact).abs())
            .collect();
        for w in errs.windows(2) {
            let p = order(w[0], w[1]);
            eprintln!("forced: err {:.3e} -> {:.3e}, order {p:.3}", w[0], w[1]);
            assert!((4.6..=5.4).contains(&p), "observed order {p}");
        }

        // Nonlinear autonomous problem.
        let (y0, tend) = (0.1, 2.0);
        let exact = logistic_exact(y0, tend);
        let ns = [16usize, 32, 64, 128];
        let errs: Vec<f64> = ns
            .iter()
            .map(|&n| (fixed_global_error(&Logistic, y0, tend, n) - exact).abs())
            .collect();
        for w in errs.windows(2) {
            let p = order(w[0], w[1]);
            eprintln!("logistic: err {:.3e} -> {:.3e}, order {p:.3}", w[0], w[1]);
            assert!((4.6..=5.4).contains(&p), "observed order {p}");
        }
    }

    #[test]
    fn error_estimate_scales_like_h5() {
        // One step from t = 0 for a sequence of halved h: the embedded estimate is the local error
        // of the 4th-order solution, O(h^5); it must also agree with the true local error of the
        // 4th-order solution to leading order.
        let mut rk = Rkf45::new(Rkf45Options::default());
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

    fn run_inertial(tol_x: f64, tol_u: f64, h_initial: f64, nfull: usize) -> (f64, f64, StepStats) {
        let mut rk = Integrator::Rkf45(Rkf45::new(Rkf45Options {
            h_initial,
            ..Default::default()
        }));
        run_inertial_with(&mut rk, tol_x, tol_u, nfull)
    }

    #[test]
    fn exact_inertial_solution_is_right() {
        // Sanity check of the test's own exact solution against a very tight integration.
        let sys = Inertial::new();
        let s = sys.exact([0.0, 0.0, 0.1, 0.0], 2.0 * std::f64::consts::PI / sys.f);
        // After one inertial period the velocity is back to u0 * e^{-kT}.
        let decay = (-sys.k * 2.0 * std::f64::consts::PI / sys.f).exp();
        assert!((s[2] - 0.1 * decay).abs() < 1e-12 && s[3].abs() < 1e-12);
        let (ex, eu, _) = run_inertial(1e-6, 1e-12, 600.0, 12);
        assert!(ex < 1e-4 && eu < 1e-10, "{ex} {eu}");
    }

    #[test]
    fn tolerance_controls_error() {
        let (tx, tu) = (25.0, 1e-4);
        let (ex, eu, st) = run_inertial(tx, tu, 600.0, 12);
        let (mn, md, mx) = st.min_median_max().unwrap();
        eprintln!(
            "loose: x err {ex:.3e} m (tol {tx}), u err {eu:.3e} m/s (tol {tu}); \
             acc {} rej {} evals {}; h min/med/max {mn:.0}/{md:.0}/{mx:.0}",
            st.accepted, st.rejected, st.rhs_evals
        );
        // Final global error after 12 full steps within 10x the per-step tolerance.
        assert!(ex <= 10.0 * tx && eu <= 10.0 * tu);

        let (ex2, eu2, st2) = run_inertial(tx * 1e-3, tu * 1e-3, 600.0, 12);
        eprintln!(
            "tight: x err {ex2:.3e} m, u err {eu2:.3e} m/s; acc {} rej {}",
            st2.accepted, st2.rejected
        );
        assert!(ex2 <= 10.0 * tx * 1e-3 && eu2 <= 10.0 * tu * 1e-3);
        assert!(ex2 < ex && eu2 < eu, "tightening tol must reduce the error");
        assert!(st2.accepted > st.accepted);
    }

    /// The PI controller meets the same tolerances on the inertial oscillation, and on a stiff
    /// relaxation (where stability, not accuracy, bounds the step) it rejects fewer steps than
    /// the elementary controller's accept–reject cycle.
    #[test]
    fn pi_control_meets_the_tolerances_and_damps_rejections_when_stiff() {
        let mut rk = Integrator::Rkf45(Rkf45::new(Rkf45Options {
            control: StepControl::Pi,
            ..Default::default()
        }));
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
            let mut rk = Rkf45::new(Rkf45Options {
                control,
                h_initial: 1.0,
                ..Default::default()
            });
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

    #[test]
    fn huge_initial_step_is_rejected_and_recovers() {
        let (tx, tu) = (1.0, 1e-5);
        let (ex, eu, st) = run_inertial(tx, tu, 1e5, 1);
        eprintln!(
            "h0=1e5: rejected {}, accepted {}, errs {ex:.3e} {eu:.3e}",
            st.rejected, st.accepted
        );
        assert!(st.rejected > 0);
        assert!(ex <= 10.0 * tx && eu <= 10.0 * tu);

        // Fast decay from a 600 s first step.
        let mut rk = Rkf45::new(Rkf45Options {
            h_min: 1e-6,
            ..Default::default()
        });
        let mut stats = StepStats::default();
        let mut y = [1.0];
        rk.integrate(&mut Decay(50.0), 0.0, 0.2, &mut y, &[1e-9], &mut stats)
            .unwrap();
        let exact = (-10.0f64).exp();
        eprintln!(
            "decay: rejected {}, accepted {}, err {:.3e}",
            stats.rejected,
            stats.accepted,
            (y[0] - exact).abs()
        );
        assert!(stats.rejected > 0);
        assert!((y[0] - exact).abs() < 1e-8);
        assert_eq!(
            stats.rhs_evals,
            6 * stats.accepted + 5 * stats.rejected,
            "k1 is reused after a rejection"
        );
    }

    #[test]
    fn h_min_guard() {
        let mut rk = Rkf45::new(Rkf45Options {
            h_min: 1.0,
            ..Default::default()
        });
        let mut stats = StepStats::default();
        let mut y = [1.0];
        let r = rk.integrate(&mut Decay(1e6), 0.0, 3600.0, &mut y, &[1e-6], &mut stats);
        let e = r.unwrap_err();
        eprintln!("{e}");
        assert!(
            matches!(e, IntegrateError::StepSizeUnderflow { t, h, h_min, .. }
                if t == 0.0 && h < 1.0 && h_min == 1.0),
            "{e:?}"
        );
        assert_eq!(y, [1.0], "state untouched when no step was accepted");
    }

    #[test]
    fn max_substeps_guard() {
        let mut rk = Rkf45::new(Rkf45Options {
            h_initial: 1.0,
            h_min: 1e-3,
            max_substeps: 5,
            ..Default::default()
        });
        let mut stats = StepStats::default();
        let mut y = [1.0];
        let r = rk.integrate(&mut Decay(1.0), 0.0, 100.0, &mut y, &[1e-12], &mut stats);
        let e = r.unwrap_err();
        eprintln!("{e}");
        assert!(
            matches!(e, IntegrateError::TooManySubsteps { max: 5, t, tout, .. }
                if t > 0.0 && t < 100.0 && tout == 100.0),
            "{e:?}"
        );
        assert_eq!(stats.accepted + stats.rejected, 5);
    }

    #[test]
    fn non_finite_guard() {
        let mut rk = Rkf45::new(Rkf45Options::default());
        let mut stats = StepStats::default();
        let mut y = [1.0];
        let e = rk
            .integrate(&mut Blowup, 0.0, 3600.0, &mut y, &[1e-6], &mut stats)
            .unwrap_err();
        eprintln!("{e}");
        assert!(matches!(e, IntegrateError::NonFinite { .. }), "{e:?}");
        assert!(y[0].is_finite());

        // A transient NaN region far from t is survived by shrinking h.
        let mut rk = Rkf45::new(Rkf45Options::default());
        let mut y = [0.0];
        rk.integrate(&mut Spike, 0.0, 100.0, &mut y, &[1e-6], &mut stats)
            .unwrap();
        assert!((y[0] - 100.0).abs() < 1e-9);
    }

    #[test]
    fn callback_error_aborts() {
        let mut rk = Rkf45::new(Rkf45Options {
            h_initial: 10.0,
            ..Default::default()
        });
        let mut stats = StepStats::default();
        let e = rk
            .integrate(&mut Stop(0), 0.0, 1e4, &mut [0.0], &[1.0], &mut stats)
            .unwrap_err();
        assert!(
            matches!(&e, IntegrateError::Callback { message, .. } if message.contains("domain"))
        );
    }

    #[test]
    fn input_validation() {
        let mut rk = Rkf45::new(Rkf45Options::default());
        let mut st = StepStats::default();
        let e = rk.integrate(&mut Decay(1.0), 0.0, 1.0, &mut [1.0, 2.0], &[1.0], &mut st);
        assert!(matches!(e, Err(IntegrateError::DimensionMismatch { .. })));
        let e = rk.integrate(&mut Decay(1.0), 0.0, 1.0, &mut [1.0], &[0.0], &mut st);
        assert!(matches!(
            e,
            Err(IntegrateError::InvalidTolerance { index: 0, .. })
        ));
        let e = rk.integrate(&mut Decay(1.0), 1.0, 0.0, &mut [1.0], &[1.0], &mut st);
        assert!(matches!(e, Err(IntegrateError::InvalidInterval { .. })));
        let mut y = [1.0];
        rk.integrate(&mut Decay(1.0), 5.0, 5.0, &mut y, &[1.0], &mut st)
            .unwrap();
        assert_eq!((y, st.rhs_evals), ([1.0], 0));
    }

    #[test]
    fn hits_tout_exactly_without_slivers() {
        let mut sys = Inertial::new();
        let s0 = [0.0, 0.0, 0.1, 0.0];
        let mut y = s0;
        let tol = [25.0, 25.0, 1e-4, 1e-4];
        let mut rk = Rkf45::new(Rkf45Options::default());
        let mut total = StepStats::default();
        // Awkward output interval (not a multiple of anything), several calls.
        let full = 1000.3;
        let mut t0 = 0.0;
        for i in 1..=40 {
            let tout = i as f64 * full;
            let mut stats = StepStats::default();
            sys.log.clear();
            rk.integrate(&mut sys, t0, tout, &mut y, &tol, &mut stats)
                .unwrap();
            let remaining = tout - t0;
            // Steps are contiguous, start at t0 and end at tout.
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
        let (mn, md, mx) = total.min_median_max().unwrap();
        eprintln!(
            "tout test: {} accepted, {} rejected, h min/med/max {mn:.1}/{md:.1}/{mx:.1}",
            total.accepted, total.rejected
        );
        assert_eq!(total.accepted as usize, total.substeps.len());

        // A long interval with tiny steps: the last two steps are balanced by the look-ahead.
        let mut rk = Rkf45::new(Rkf45Options {
            h_initial: 0.3,
            h_min: 1e-6,
            ..Default::default()
        });
        let mut stats = StepStats::default();
        let mut y = [1.0];
        rk.integrate(&mut Forced, 0.0, 7.0, &mut y, &[1e-10], &mut stats)
            .unwrap();
        let n = stats.substeps.len();
        let (last, prev) = (stats.substeps[n - 1], stats.substeps[n - 2]);
        assert!(last >= 0.3 * prev, "last {last} prev {prev}");
        let sum: f64 = stats.substeps.iter().sum();
        assert!((sum - 7.0).abs() < 1e-12);
        assert!((y[0] - forced_exact(1.0, 7.0)).abs() < 1e-8);
    }

    #[test]
    fn buffers_follow_system_size() {
        let mut rk = Rkf45::new(Rkf45Options::default());
        let mut st = StepStats::default();
        for (i, n) in [3usize, 7, 2, 0, 5].into_iter().enumerate() {
            let mut y = vec![1.0; n];
            let tol = vec![1e-8; n];
            let t0 = i as f64 * 3600.0;
            rk.integrate(&mut Many(n), t0, t0 + 3600.0, &mut y, &tol, &mut st)
                .unwrap();
            for v in &y {
                assert!((v - (-0.36f64).exp()).abs() < 1e-7);
            }
        }
        let mut other = StepStats::default();
        other.merge(&st);
        other.merge(&st);
        assert_eq!(other.accepted, 2 * st.accepted);
        assert_eq!(other.substeps.len(), 2 * st.substeps.len());
    }
}
