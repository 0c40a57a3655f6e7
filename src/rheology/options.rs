//! The rheology's options of the `[physics]` section: the law and the pressure term of the
//! viscous-plastic stress (docs/model.md §3).

use serde::{Deserialize, Serialize};

/// The rheology law (internal stress).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RheologyKind {
    /// Hibler (1979) viscous-plastic law, elliptical yield curve (paper default).
    #[default]
    ViscousPlastic,
    /// No internal stress: free drift.
    FreeDrift,
    /// A linear viscous fluid σ = 2η ε̇ + (ζ − η) tr(ε̇) I with fixed ζ and η
    /// (`physics.linear_zeta`, `physics.linear_eta`) and no pressure: the law of the analytic
    /// viscous tests.
    LinearViscous,
}

/// Pressure term of the VP stress (docs/model.md §3, **[choice]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PressureKind {
    /// P_r = P (Hibler 1979): a force at rest where P varies.
    #[default]
    Hibler79,
    /// Replacement pressure P_r = 2Δζ: zero stress at zero strain rate.
    Replacement,
}
