//! Time stepping of the cell ODE system (docs/model.md §8.1).
//!
//! This module owns what every integrator shares: the [`Stepper`] trait (one trial step of
//! size h from (t, y): the candidate state and its error ratio), the one adaptive loop
//! [`Adaptive`] that advances the state of all cells from one output time to the next ("full
//! step") with its own internal sub-steps, and the step-size controllers ([`StepControl`]: the
//! elementary one and Gustafsson's PI one, with the constants each stepper's [`ControlLaw`]
//! sets). The driver also owns the guards (h_min, the sub-step limit, non-finite values, exact
//! arrival at `tout` without slivers), the [`OdeSystem::accepted`] callback, the
//! [`StepStats`] counting and the [`ControllerState`] a checkpoint saves.
//!
//! The steppers hold only their stages: [`rkf45`] the paper's Runge–Kutta–Fehlberg 4(5),
//! [`rkc`] a second-order Runge–Kutta–Chebyshev alternative for stiff (viscous-regime)
//! configurations, [`ros2`] a second-order Rosenbrock–W alternative that treats each cell's
//! water drag implicitly. [`Integrator`] is the run's choice among the three.

use thiserror::Error;

mod implicit;
mod kinds;
pub use implicit::{Implicit, ImplicitFailure, ImplicitReport};
pub use kinds::{
    ImplicitLinearisation, ImplicitMotion, ImplicitPreconditioner, IntegratorKind, Ros2Jacobian,
};

#[cfg(test)]
mod contract_tests;
pub mod rkc;
pub mod rkf45;
pub mod ros2;
#[cfg(test)]
mod test_systems;

pub use rkc::{Rkc, RkcOptions};
pub use rkf45::Rkf45;
pub use ros2::Ros2;

/// The integrator of a run: the paper's RKF45, RKC2 for viscous stiffness, or ROS2 for the
/// cell-local (drag) stiffness, each in the [`Adaptive`] driver.
#[derive(Debug, Clone)]
pub enum Integrator {
    /// Runge–Kutta–Fehlberg 4(5) (the paper's choice).
    Rkf45(Adaptive<Rkf45>),
    /// Second-order Runge–Kutta–Chebyshev.
    Rkc(Adaptive<Rkc>),
    /// Second-order Rosenbrock–W with the cell-local velocity blocks implicit.
    Ros2(Adaptive<Ros2>),
    /// Backward Euler in the velocities by the system's own solve ([`Implicit`]).
    Implicit(Implicit),
}

/// `$body` with `$d` bound to the [`Adaptive`] driver inside an [`Integrator`].
macro_rules! with_driver {
    ($self:expr, $d:ident => $body:expr) => {
        match $self {
            Integrator::Rkf45($d) => $body,
            Integrator::Rkc($d) => $body,
            Integrator::Ros2($d) => $body,
            Integrator::Implicit(_) => unreachable!("the implicit driver has no controller"),
        }
    };
}

impl Integrator {
    /// The integrator `kind` with the driver options `opts` (RKC with its default stages and
    /// damping).
    pub fn new(kind: IntegratorKind, opts: StepOptions) -> Self {
        match kind {
            IntegratorKind::Rkf45 => Integrator::Rkf45(Adaptive::new(Rkf45::new(), opts)),
            IntegratorKind::Rkc => {
                Integrator::Rkc(Adaptive::new(Rkc::new(RkcOptions::default()), opts))
            }
            IntegratorKind::Ros2 => Integrator::Ros2(Adaptive::new(Ros2::new(), opts)),
            IntegratorKind::Implicit => Integrator::Implicit(Implicit {
                step_s: opts.h_initial,
                h_min: opts.h_min,
                max_substeps: opts.max_substeps,
            }),
        }
    }

    /// Advance `y` from `t0` to `tout` (see [`Adaptive::integrate`]).
    pub fn integrate<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t0: f64,
        tout: f64,
        y: &mut [f64],
        tol: &[f64],
        stats: &mut StepStats,
    ) -> Result<(), IntegrateError> {
        if let Integrator::Implicit(d) = self {
            return d.integrate(sys, t0, tout, y, stats);
        }
        with_driver!(self, d => d.integrate(sys, t0, tout, y, tol, stats))
    }

    /// The driver's memory between calls (see [`Adaptive::state`]; the implicit driver has
    /// none beyond its fixed step).
    pub fn state(&self) -> ControllerState {
        if let Integrator::Implicit(d) = self {
            return ControllerState {
                h: d.step_s,
                e_prev: 1.0,
                stepper: vec![],
            };
        }
        with_driver!(self, d => d.state())
    }

    /// Restore [`Integrator::state`] (see [`Adaptive::set_state`]).
    pub fn set_state(&mut self, s: &ControllerState) {
        if let Integrator::Implicit(_) = self {
            return;
        }
        with_driver!(self, d => d.set_state(s))
    }
}

/// One trial step of an integration method: the stages that turn (t, y) and a step size h into
/// a candidate state and its error estimate. [`Adaptive`] drives it: per step attempt it calls
/// [`Stepper::start`] (only when the step starts from a new state), [`Stepper::limit`],
/// [`Stepper::attempt`], then [`Stepper::accepted`] (after copying [`Stepper::candidate`]) or
/// [`Stepper::rejected`].
pub trait Stepper {
    /// The constants of the step-size controller for this stepper's error estimate.
    fn law(&self) -> ControlLaw;

    /// Size the work buffers for a system of `n` components.
    fn resize(&mut self, n: usize);

    /// Called at the start of every [`Adaptive::integrate`] call that takes a step (the system
    /// may have changed since the last one). Default: nothing.
    fn begin(&mut self) {}

    /// Evaluate what the stages need at the start (t, y) of a step, e.g. F(t, y); returns the
    /// number of F evaluations. Not called again after a rejection (t and y are unchanged, so
    /// it stays valid); called again after every accepted step, since
    /// [`OdeSystem::accepted`] may change the system.
    fn start<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, y: &[f64]) -> u64;

    /// The step size to try from (t, y) given the controller's proposal `h` (before the
    /// driver's look-ahead to `tout`), and the F evaluations it took. Default: `h`, none.
    fn limit<S: OdeSystem + ?Sized>(
        &mut self,
        _sys: &S,
        _t: f64,
        _y: &[f64],
        _tol: &[f64],
        h: f64,
    ) -> (f64, u64) {
        (h, 0)
    }

    /// Try one step of size `h` from (t, y): leave the candidate in [`Stepper::candidate`]
    /// and report its error ratio max_j |err_j| / tol_j (see [`Trial::of`]), or `None` if
    /// no candidate can be formed (the driver then rejects with a non-finite ratio).
    fn attempt<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &S,
        t: f64,
        h: f64,
        y: &[f64],
        tol: &[f64],
    ) -> Option<Trial>;

    /// The candidate state of the last [`Stepper::attempt`].
    fn candidate(&self) -> &[f64];

    /// The last attempt was accepted. Default: nothing.
    fn accepted(&mut self) {}

    /// The last attempt was rejected. Default: nothing.
    fn rejected(&mut self) {}

    /// The stepper's own memory between calls that a restart needs to continue bit for bit
    /// (default: none).
    fn memory(&self) -> Vec<f64> {
        Vec::new()
    }

    /// Restore [`Stepper::memory`].
    fn restore(&mut self, _memory: &[f64]) {}
}

/// The outcome of one [`Stepper::attempt`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trial {
    /// Error ratio E = max_j |err_j| / tol_j (∞ if anything was not finite).
    pub e_ratio: f64,
    /// The component with the largest ratio (or the first non-finite one).
    pub worst: usize,
    /// Whether every error and candidate component was finite.
    pub finite: bool,
    /// F evaluations the attempt took.
    pub evals: u64,
}

impl Trial {
    /// The trial of candidate `stage` whose component j has the error estimate `err(j)`, after
    /// `evals` evaluations: the error ratio E = max_j |err(j)| / tol_j, its worst component,
    /// and whether every error and candidate component is finite (if not, E = ∞ and the first
    /// bad component).
    pub fn of(tol: &[f64], stage: &[f64], evals: u64, err: impl Fn(usize) -> f64) -> Trial {
        let (mut e_ratio, mut worst) = (0.0f64, 0);
        for (j, &tol_j) in tol.iter().enumerate() {
            let e = err(j);
            if !e.is_finite() || !stage[j].is_finite() {
                return Trial {
                    e_ratio: f64::INFINITY,
                    worst: j,
                    finite: false,
                    evals,
                };
            }
            let r = e.abs() / tol_j;
            if r > e_ratio {
                e_ratio = r;
                worst = j;
            }
        }
        Trial {
            e_ratio,
            worst,
            finite: true,
            evals,
        }
    }
}

/// Options of the [`Adaptive`] driver, whatever the stepper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOptions {
    /// First proposed step size, seconds (default 600).
    pub h_initial: f64,
    /// Smallest step size a rejection may reduce the step to, seconds (default 1). A stepper
    /// whose [`Stepper::limit`] caps the step for stability (RKC) may go below it.
    pub h_min: f64,
    /// Maximum number of step attempts (accepted + rejected) per call of
    /// [`Adaptive::integrate`] (default 20000).
    pub max_substeps: usize,
    /// How the next step size follows from the error ratios (default: elementary).
    pub control: StepControl,
}

impl Default for StepOptions {
    fn default() -> Self {
        Self {
            h_initial: 600.0,
            h_min: 1.0,
            max_substeps: 20000,
            control: StepControl::Elementary,
        }
    }
}

/// Options of [`Rkf45`] in the driver (the driver's own).
pub type Rkf45Options = StepOptions;
/// Options of [`Ros2`] in the driver (the driver's own).
pub type Ros2Options = StepOptions;

/// Step-size controller of the [`Adaptive`] driver. Every stepper accepts a step only when
/// every component's error is within its tolerance (E ≤ 1); the controllers differ only in the
/// next step they propose. The exponents below are for an error estimate of order k (local
/// error ∝ hᵏ): k = 5 for RKF45, 3 for RKC, 2 for ROS2 (see each stepper's [`ControlLaw`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StepControl {
    /// h ← σ E^{−1/k} h, within the stepper's bounds (the classic controller, e.g. Press et
    /// al.; for RKF45 σ = 0.9 within [0.1, 5]).
    #[default]
    Elementary,
    /// The proportional-integral controller of Gustafsson (1991; Hairer & Wanner II §IV.2):
    /// after an accepted step h ← 0.9 E^{−0.7/k} E_prev^{0.4/k} h, within [0.2, 5], where
    /// E_prev is the previous accepted step's ratio. Where stability limits the step, it damps
    /// the accept–reject cycle of the elementary controller. Rejections act as the elementary.
    /// For steppers that offer it (RKF45 and ROS2; RKC falls back to the elementary one).
    Pi,
}

/// How a [`ControlLaw`] evaluates E^{−1/k}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Root {
    /// σ · E^{−p} with p = 1/k.
    Pow(f64),
    /// σ / √E (k = 2).
    Sqrt,
}

/// One side of the elementary law: the factor σ E^{−1/k} within `bounds` on one side of the
/// error ratio `ratio`, and the fixed factor `fixed` on the other (at E = 0 after an accepted
/// step, at E = ∞ after a rejected one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Branch {
    /// Bounds [lo, hi] of σ E^{−1/k} (±∞ where the law needs none).
    pub bounds: [f64; 2],
    /// Accepted steps use the law above this ratio, rejected ones below it.
    pub ratio: f64,
    /// The factor beyond `ratio`.
    pub fixed: f64,
}

/// A stepper's constants of the step-size controller: the elementary law s = σ E^{−1/k} after
/// accepted and rejected steps, and the PI exponents (see [`StepControl`]). The fields keep
/// each stepper's own piecewise form exactly, so its step sizes are those it always took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlLaw {
    /// Safety factor σ.
    pub safety: f64,
    /// How E^{−1/k} is evaluated.
    pub root: Root,
    /// After an accepted step (E ≤ 1).
    pub grow: Branch,
    /// After a rejected step (E > 1, ∞ if not finite).
    pub shrink: Branch,
    /// Gustafsson's exponents [ki, kp] = [0.7/k, 0.4/k] of [`StepControl::Pi`], if offered.
    pub pi: Option<[f64; 2]>,
}

impl ControlLaw {
    /// σ E^{−1/k} within `bounds`.
    fn scale(&self, e: f64, [lo, hi]: [f64; 2]) -> f64 {
        match self.root {
            Root::Pow(p) => self.safety * e.powf(-p),
            Root::Sqrt => self.safety / e.sqrt(),
        }
        .clamp(lo, hi)
    }

    /// The elementary factor after an accepted step with ratio `e` ≤ 1.
    pub fn grow(&self, e: f64) -> f64 {
        let b = self.grow;
        if e > b.ratio {
            self.scale(e, b.bounds)
        } else {
            b.fixed
        }
    }

    /// The factor after a rejected step with ratio `e` > 1 (∞ if not finite).
    pub fn shrink(&self, e: f64) -> f64 {
        let b = self.shrink;
        if e < b.ratio {
            self.scale(e, b.bounds)
        } else {
            b.fixed
        }
    }

    /// The factor after an accepted step with ratio `e` under `control`, where `e_prev` is the
    /// previous accepted step's.
    pub fn accept(&self, control: StepControl, e: f64, e_prev: f64) -> f64 {
        match (control, self.pi) {
            (StepControl::Pi, Some([ki, kp])) => pi_factor(e, e_prev, ki, kp),
            _ => self.grow(e),
        }
    }
}

/// The PI controller's factor s of the next step h ← s h after an accepted step with error
/// ratio `e`, where `e_prev` is the previous accepted step's: s = 0.9 e^{−ki} e_prev^{kp}, within
/// [0.2, 5]. For an error estimate of order k (local error ∝ h^k) Gustafsson's exponents are
/// ki = 0.7/k and kp = 0.4/k.
fn pi_factor(e: f64, e_prev: f64, ki: f64, kp: f64) -> f64 {
    (0.9 * e.max(1e-10).powf(-ki) * e_prev.powf(kp)).clamp(0.2, 5.0)
}

/// The memory of an [`Adaptive`] driver between calls, for checkpoints: restoring it into a
/// fresh driver of the same stepper and options continues the run bit for bit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControllerState {
    /// The proposed next step size, s.
    pub h: f64,
    /// The last accepted step's error ratio (for [`StepControl::Pi`]).
    pub e_prev: f64,
    /// The stepper's own memory ([`Stepper::memory`]; RKC's dominant spectral direction).
    pub stepper: Vec<f64>,
}

/// The adaptive step loop around a [`Stepper`], with per-component absolute tolerances.
///
/// The driver keeps the proposed step size and the controller's memory between calls; the
/// stepper owns the stage buffers, so the loop does not allocate (apart from recording sub-step
/// sizes in [`StepStats`]).
#[derive(Debug, Clone)]
pub struct Adaptive<T> {
    stepper: T,
    opts: StepOptions,
    h: f64,
    /// Error ratio of the last accepted step (for [`StepControl::Pi`]).
    e_prev: f64,
}

impl<T: Stepper> Adaptive<T> {
    /// A driver of `stepper`; the first proposed step is `opts.h_initial`.
    pub fn new(stepper: T, opts: StepOptions) -> Self {
        Self {
            stepper,
            opts,
            h: opts.h_initial,
            e_prev: 1.0,
        }
    }

    /// The options this driver was created with.
    pub fn options(&self) -> &StepOptions {
        &self.opts
    }

    /// The stepper.
    pub fn stepper(&self) -> &T {
        &self.stepper
    }

    /// The stepper, mutably (e.g. for its fixed steps).
    pub fn stepper_mut(&mut self) -> &mut T {
        &mut self.stepper
    }

    /// Current proposed step size.
    pub fn h(&self) -> f64 {
        self.h
    }

    /// Override the current proposed step size (e.g. after a restart).
    pub fn set_h(&mut self, h: f64) {
        self.h = h;
    }

    /// The memory between calls: the proposed step size, the last accepted step's error ratio
    /// and the stepper's own (for checkpoints).
    pub fn state(&self) -> ControllerState {
        ControllerState {
            h: self.h,
            e_prev: self.e_prev,
            stepper: self.stepper.memory(),
        }
    }

    /// Restore [`Adaptive::state`].
    pub fn set_state(&mut self, s: &ControllerState) {
        self.h = s.h;
        self.e_prev = s.e_prev;
        self.stepper.restore(&s.stepper);
    }

    /// Advance y from t0 to tout, calling `sys.accepted` after each accepted sub-step.
    /// Accumulates into stats (`rhs_evals` counts every evaluation of F, the stepper's
    /// auxiliary ones included).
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
        let st = &mut self.stepper;
        st.resize(n);
        st.begin();
        let law = st.law();
        let (h_min, max) = (self.opts.h_min, self.opts.max_substeps);
        let mut t = t0;
        let mut attempts = 0usize;
        // The stepper's start-of-step values are valid (reusable after a rejection, since y
        // and t are unchanged).
        let mut started = false;
        let mut rejected_since_accept = false;

        loop {
            if attempts >= max {
                return Err(IntegrateError::TooManySubsteps {
                    t,
                    tout,
                    h: self.h,
                    max,
                });
            }
            attempts += 1;

            if !started {
                stats.rhs_evals += st.start(sys, t, y);
                started = true;
            }
            let (h_prop, evals) = st.limit(sys, t, y, tol, self.h);
            stats.rhs_evals += evals;
            let (h, last) = plan_step(h_prop, tout - t);

            // any non-finite derivative, error or new state forces E = inf
            let (e_ratio, worst, finite) = match st.attempt(sys, t, h, y, tol) {
                Some(trial) => {
                    stats.rhs_evals += trial.evals;
                    stats.count_limiting(sys.component_class(trial.worst), 1);
                    (trial.e_ratio, trial.worst, trial.finite)
                }
                None => (f64::INFINITY, 0, false),
            };

            if e_ratio <= 1.0 {
                // Accept.
                y.copy_from_slice(st.candidate());
                let t_start = t;
                t = if last { tout } else { t + h };
                stats.accepted += 1;
                stats.substeps.push(h);

                let mut s = law.accept(self.opts.control, e_ratio, self.e_prev);
                self.e_prev = e_ratio.max(1e-4);
                if rejected_since_accept {
                    s = s.min(1.0);
                }
                self.h = s * h;
                rejected_since_accept = false;
                // `accepted` may change the system: the next step starts afresh.
                started = false;
                st.accepted();

                notify_accepted(sys, t_start, h, y)?;
                if last {
                    return Ok(());
                }
            } else {
                // Reject.
                stats.rejected += 1;
                rejected_since_accept = true;
                st.rejected();
                let h_new = law.shrink(e_ratio) * h;
                if h_new < h_min {
                    return Err(underflow(finite, t, h_new, h_min, e_ratio, worst));
                }
                self.h = h_new;
            }
        }
    }
}

/// Validate the arguments of [`Adaptive::integrate`]: lengths, tolerances, interval
/// and the current step size.
fn check_inputs(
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
fn plan_step(h: f64, remaining: f64) -> (f64, bool) {
    if h >= remaining {
        (remaining, true)
    } else if 2.0 * h > remaining {
        (0.5 * remaining, false)
    } else {
        (h, false)
    }
}

/// The failure of a rejected step whose next size `h_new` fell below `h_min`.
fn underflow(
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
fn notify_accepted<S: OdeSystem + ?Sized>(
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

    /// Take one implicit step of size `dt` from (t, y) in place (see [`Implicit`]), or `None`
    /// when the system has no implicit solve (the default).
    fn implicit_step(
        &mut self,
        _t: f64,
        _dt: f64,
        _y: &mut [f64],
    ) -> Option<Result<ImplicitReport, ImplicitFailure>> {
        None
    }

    /// The class of component `j` for [`StepStats::limiting`] (default: all 0); the cell system
    /// tells positions (0) from velocities (1).
    fn component_class(&self, _j: usize) -> usize {
        0
    }
}

/// Step statistics accumulated over one or more calls of [`Adaptive::integrate`].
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
    /// Outer (Picard) iterations of the implicit solve.
    #[serde(default)]
    pub outer_iterations: u64,
    /// Linear-solver iterations of the implicit solve.
    #[serde(default)]
    pub linear_iterations: u64,
    /// Picard updates of the implicit solve halved because they raised the residual.
    #[serde(default)]
    pub backtracks: u64,
    /// Numeric factorisations of the implicit solve's assembled operator.
    #[serde(default)]
    pub factorisations: u64,
    /// The largest final residual of an accepted implicit step (relative).
    #[serde(default)]
    pub worst_residual: f64,
}

impl StepStats {
    /// Count one implicit solve; the residual of an `accepted` one enters `worst_residual`.
    pub fn count_implicit(&mut self, r: &ImplicitReport, accepted: bool) {
        self.outer_iterations += r.outer;
        self.linear_iterations += r.linear;
        self.backtracks += r.backtracks;
        self.factorisations += r.factorisations;
        self.rhs_evals += r.applications;
        if accepted {
            self.worst_residual = self.worst_residual.max(r.residual);
        }
    }

    /// Minimum, median and maximum accepted sub-step size, or `None` if no step was accepted.
    pub fn min_median_max(&self) -> Option<(f64, f64, f64)> {
        if self.substeps.is_empty() {
            return None;
        }
        let mut s = self.substeps.clone();
        let median = crate::base::numeric::median(&mut s)?;
        Some((s[0], median, s[s.len() - 1]))
    }

    /// Add the counts and sub-step sizes of `other` to `self`.
    pub fn merge(&mut self, other: &StepStats) {
        self.accepted += other.accepted;
        self.rejected += other.rejected;
        self.rhs_evals += other.rhs_evals;
        self.substeps.extend_from_slice(&other.substeps);
        self.outer_iterations += other.outer_iterations;
        self.linear_iterations += other.linear_iterations;
        self.backtracks += other.backtracks;
        self.factorisations += other.factorisations;
        self.worst_residual = self.worst_residual.max(other.worst_residual);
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

/// Failure of [`Adaptive::integrate`].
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
    /// An implicit step did not converge even at the smallest step size.
    #[error("the implicit solve did not converge at t = {t} s with h = {h:.3e} s: {message}")]
    Implicit {
        /// Start of the failing step.
        t: f64,
        /// The last step size tried.
        h: f64,
        /// The solve's own report (cell, residual).
        message: String,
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
