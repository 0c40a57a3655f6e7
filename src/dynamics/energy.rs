//! The kinetic-energy budget of the consistent scheme's implicit steps (docs/model.md §13.7):
//! the work of each force on the ice, the rheology's dissipation and the change of kinetic
//! energy, J, summed over steps.

use serde::{Deserialize, Serialize};

/// Energy terms over some steps, J. With backward Euler the kinetic-energy change is the sum of
/// the works less ½ Σ m |uⁿ⁺¹ − uⁿ|² (the time step's own dissipation), so the residual is
/// that, plus what the solver's tolerance leaves.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyBudget {
    /// Work of the air stress, Σ V τ_a·u Δt.
    pub wind_j: f64,
    /// Work of the water stress, Σ V τ_w·u Δt (negative over an ocean at rest).
    pub water_drag_j: f64,
    /// Energy dissipated by the internal stress and the hourglass control, Σ V σ:ε̇ Δt + 2ΦΔt
    /// (never negative).
    pub rheology_dissipation_j: f64,
    /// Work of the coastal penetration force.
    pub coast_j: f64,
    /// Work of the assimilation's nudging.
    pub nudging_j: f64,
    /// Change of the kinetic energy Σ ½ ρ h V |u|².
    pub kinetic_change_j: f64,
    /// kinetic change − (wind + water + coast + nudging − dissipation).
    pub residual_j: f64,
    /// The time stepping's own dissipation, ½ Σ ρ h V |uⁿ⁺¹ − uⁿ|² (the part of the residual
    /// backward Euler explains).
    pub time_stepping_j: f64,
}

impl EnergyBudget {
    /// Add another budget's terms.
    pub fn add(&mut self, o: &EnergyBudget) {
        self.wind_j += o.wind_j;
        self.water_drag_j += o.water_drag_j;
        self.rheology_dissipation_j += o.rheology_dissipation_j;
        self.coast_j += o.coast_j;
        self.nudging_j += o.nudging_j;
        self.kinetic_change_j += o.kinetic_change_j;
        self.residual_j += o.residual_j;
        self.time_stepping_j += o.time_stepping_j;
    }
}
