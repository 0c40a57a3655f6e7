//! The integrator options of the `[time]` section: which time integrator advances the cells and
//! what ROS2 treats implicitly.

use serde::{Deserialize, Serialize};

/// The cell-local Jacobian of the ROS2 integrator (`time.ros2_jacobian`). ROS2 is a W-method:
/// second order for any Jacobian, so the choice changes the step sizes it can take, not what
/// it converges to.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Ros2Jacobian {
    /// The linearised water drag and any assimilation nudging.
    #[default]
    Drag,
    /// Also ∂(stress divergence)/∂(own velocity) of each cell
    /// ([`crate::dynamics::Dynamics::stress_self_jacobian`]), where its eigenvalues have no
    /// positive real part: the stiffness of a dissipative stress (`sph.stress_ref =
    /// "interpolated"`) at fine resolution.
    DragAndStress,
}

/// How an implicit step (`time.integrator = "implicit"`) moves the cells with its converged
/// velocity (`time.implicit_motion`, docs/model.md §13.6). The velocity is backward Euler
/// either way; this is the quadrature of the positions and of the continuity equation.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ImplicitMotion {
    /// x ← x + Δt u^{n+1}, and h, A and areas with the divergence at the step's end.
    BackwardEuler,
    /// x ← x + Δt (u^n + u^{n+1})/2, and h, A and areas with the mean of the divergences at
    /// the step's start and end. It removes the quadrature error of moving with the end
    /// velocity; the backward-Euler velocities keep it first order in Δt, with about half the
    /// position error (docs/model.md §13.6).
    #[default]
    Trapezoidal,
}

/// The preconditioner of an implicit step's linear solves (`time.implicit_preconditioner`).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ImplicitPreconditioner {
    /// Each cell's 2×2 diagonal block of the linearised momentum operator.
    BlockJacobi,
    /// A sparse LU factorisation of the assembled operator: the stress exactly, the
    /// hourglass control as its pair terms alone (docs/model.md §13.6).
    #[default]
    SparseLu,
}

/// How an implicit step's outer iterations linearise the stress (`time.implicit_linearisation`).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ImplicitLinearisation {
    /// Picard: ζ, η and P_r frozen at the latest iterate.
    Picard,
    /// Newton: the plastic cells' tangent C(ζ, η) − γ t tᵀ, which also holds ζ's fall with
    /// the deformation rate (docs/model.md §13.6).
    #[default]
    Newton,
}

/// The time integrator.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKind {
    /// Adaptive Runge–Kutta–Fehlberg 4(5), as in the paper.
    #[default]
    Rkf45,
    /// Adaptive second-order Runge–Kutta–Chebyshev: many cheap stages, stable far beyond
    /// RKF45's step where the viscous-plastic law is stiff.
    Rkc,
    /// Adaptive second-order Rosenbrock–W (ROS2) with each cell's water drag and nudging
    /// linearised and implicit: not held to RKF45's drag-stability limit.
    Ros2,
    /// Backward Euler in the velocities with the stress, water drag and Coriolis implicit,
    /// solved by Picard iterations (viscosities frozen at the latest iterate) and a
    /// preconditioned Krylov solver, in steps of `time.initial_substep_s`; needs
    /// `sph.scheme = "consistent"` (docs/model.md §13.6).
    Implicit,
}
