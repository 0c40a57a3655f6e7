//! The `[time]` section: time span, full step, tolerances and guards of the adaptive integrators
//! (docs/model.md §8.1).

use serde::{Deserialize, Serialize};

use crate::base::time::DAY_S;
use crate::integrate::{
    ImplicitLinearisation, ImplicitMotion, ImplicitPreconditioner, IntegratorKind, Ros2Jacobian,
    StepControl,
};

/// Time span, full step, RKF45 tolerances and guards (docs/model.md §8.1).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TimeConfig {
    /// Start, ISO date or datetime (UTC), e.g. `2024-01-01` or `2024-01-01T00:00:00`.
    pub start: String,
    /// End, ISO date or datetime (UTC).
    pub end: String,
    /// Full step Δt = output interval, s (Table 1: 0.5 day).
    pub full_step_s: f64,
    /// RKF45 absolute tolerance on positions, m (Table 1: 25 m).
    pub tol_position_m: f64,
    /// RKF45 absolute tolerance on velocities, m/s (Table 1: 1e-4).
    pub tol_velocity_ms: f64,
    /// First RKF45 sub-step, s **[choice]** 600 s.
    pub initial_substep_s: f64,
    /// Smallest allowed sub-step, s **[choice]** 1 s.
    pub min_substep_s: f64,
    /// Largest number of sub-steps in one full step **[choice]** 20 000.
    pub max_substeps: usize,
    /// Neighbour lists are rebuilt at this interval, s (paper: once per day).
    pub neighbour_refresh_s: f64,
    /// Time integrator of positions and velocities; the default follows `sph.scheme`:
    /// `"rkf45"` with the paper's, `"implicit"` with the consistent one, whose viscous regime
    /// is too stiff for explicit steps.
    pub integrator: Option<IntegratorKind>,
    /// Step-size controller of RKF45 and ROS2 (`elementary`, the classic 0.9 E^{−1/k} with
    /// k = 5 for RKF45 and 2 for ROS2, or `pi`, Gustafsson's proportional-integral one).
    pub step_control: StepControl,
    /// What ROS2 treats implicitly in each cell's 2 × 2 velocity block: `drag` (the water
    /// drag and any nudging) or `drag-and-stress` (and the cell's own stress self-coupling
    /// where it damps).
    pub ros2_jacobian: Ros2Jacobian,
    /// Days to spin up before `start` (0: none). The run first runs this configuration from
    /// `start` minus these days to `start`, without outputs, and starts from its ice: cells,
    /// velocities, h, A and areas (their origins reset to the start). The forcing must cover
    /// the spin-up too.
    pub spin_up_days: f64,
    /// Largest step of `integrator = "implicit"`, s **[choice]** 10 800 (3 h: the Arctic's
    /// buoy scores move by 0.1 point of speed bias from 1-h steps, and positions by 0.4 km in
    /// 5 days).
    pub implicit_step_s: f64,
    /// How an implicit step moves the cells with its converged velocity: `trapezoidal` (the
    /// mean of the step's start and end velocities, and of their divergences) or
    /// `backward-euler` (the end's); both first order, the trapezoidal one with about half the
    /// position error **[choice]** `trapezoidal`.
    pub implicit_motion: ImplicitMotion,
    /// Most outer (Picard) iterations of an implicit step before it is retried at half the
    /// size **[choice]** 100.
    pub picard_max_iterations: usize,
    /// An implicit step has converged when the RMS momentum residual over the cells is at most
    /// this fraction of the RMS wind stress (at least 0.01 N/m²) **[choice]** 0.01 (the
    /// Arctic's buoy scores are those of 1e-3 to the last digit, at a quarter of the cost).
    pub picard_tol: f64,
    /// Each linear solve of an implicit step stops at this fraction of the outer residual
    /// **[choice]** 0.1 (solving it more exactly does not save Picard iterations).
    pub krylov_tol: f64,
    /// Most BiCGSTAB iterations per linear solve **[choice]** 1000.
    pub krylov_max_iterations: usize,
    /// The linear solves' preconditioner: `sparse-lu` (a sparse LU of the assembled operator)
    /// or `block-jacobi` (each cell's 2×2 diagonal block) **[choice]** `sparse-lu`.
    pub implicit_preconditioner: ImplicitPreconditioner,
    /// Most halvings of one Picard update that raised the residual (a backtracking line
    /// search; 0: none) **[choice]** 2 (with none the Mehlmann test's steps fail and are
    /// retried, with four the ridging test's; docs/measurements.md).
    pub picard_backtracks: usize,
    /// How many recent outer iterates Anderson acceleration combines into the next one
    /// (0: none) **[choice]** 5.
    pub anderson_depth: usize,
    /// How the outer iterations linearise the stress: `newton` (the plastic law's tangent,
    /// weighted by `newton_weight`) or `picard` (ζ, η and P_r frozen at the latest iterate)
    /// **[choice]** `newton` (fewer outer iterations than Picard's in the Mehlmann, ridging
    /// and Arctic runs, docs/measurements.md).
    pub implicit_linearisation: ImplicitLinearisation,
    /// The weight γ ∈ (0, 1] of Newton's plastic term: the tangent C(ζ, η) − γ t tᵀ (1: the
    /// exact derivative, whose full steps overshoot where the stress no longer grows with the
    /// deformation rate) **[choice]** 0.5.
    pub newton_weight: f64,
}

impl TimeConfig {
    /// The time integrator (resolved).
    pub fn integrator(&self) -> IntegratorKind {
        self.integrator.expect("resolved")
    }
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            start: "2000-01-01".into(),
            end: "2000-01-06".into(),
            full_step_s: 0.5 * DAY_S,
            tol_position_m: 25.0,
            tol_velocity_ms: 1e-4,
            initial_substep_s: 600.0,
            min_substep_s: 1.0,
            max_substeps: 20_000,
            neighbour_refresh_s: DAY_S,
            integrator: None,
            step_control: StepControl::Elementary,
            ros2_jacobian: Ros2Jacobian::Drag,
            spin_up_days: 0.0,
            implicit_step_s: 10_800.0,
            implicit_motion: ImplicitMotion::Trapezoidal,
            picard_max_iterations: 100,
            picard_tol: 1e-2,
            krylov_tol: 0.1,
            krylov_max_iterations: 1000,
            implicit_preconditioner: ImplicitPreconditioner::SparseLu,
            anderson_depth: 5,
            picard_backtracks: 2,
            implicit_linearisation: ImplicitLinearisation::Newton,
            newton_weight: 0.5,
        }
    }
}
