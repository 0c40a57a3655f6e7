//! The `[thermo]` section: the divergence update of h, A and area and the thermodynamic
//! sources (docs/model.md §6).

use anyhow::Result;
use serde::{Deserialize, Serialize};

pub use crate::forcing::AirTemperatureSource;

use crate::base::check::positive;

/// Time discretisation of the divergence terms of eqs (10)–(11) (docs/model.md §6 **[choice]**).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DivergenceUpdate {
    /// Exact over the sub-step with D frozen: h, A ← ·e^{−Dδt}, a ← a e^{Dδt}. Conserves a·h
    /// and a·A to rounding (this project's default).
    #[default]
    Exponential,
    /// The plain forward Euler for h and A (h ← h(1 − Dδt)) with a ← a e^{Dδt}; loses
    /// O((Dδt)²) of volume per sub-step.
    Euler,
}

/// Settings of the ice-state update between RKF45 sub-steps and of the thermodynamics.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ThermoConfig {
    /// Time discretisation of −hD, −AD and aD.
    pub divergence_update: DivergenceUpdate,
    /// Thermodynamic sources S_h, S_A (eqs 12–13).
    pub sources: ThermoSources,
    /// Growth-rate table f(h, month), cm/day: `builtin:placeholder` (docs/model.md §6.2, not the
    /// Thorndike et al. 1975 values) or a CSV of the same layout.
    pub growth_table: String,
    /// Hibler's lead-closing thickness h_lead of eq 13, m (0.5).
    pub h_lead_m: f64,
    /// Between months the table is a step function (`step`, default) or linear between
    /// mid-month values (`linear`).
    pub month_interpolation: MonthInterpolation,
    /// Where `sources = "air-temperature"` gets its 2-m air temperature: `{ kind = "buoys" }`
    /// (default) or `{ kind = "netcdf", file = "...", var = "t2m" }`.
    pub air_temperature: AirTemperatureSource,
}

impl Default for ThermoConfig {
    fn default() -> Self {
        Self {
            divergence_update: DivergenceUpdate::default(),
            sources: ThermoSources::default(),
            growth_table: "builtin:placeholder".into(),
            h_lead_m: 0.5,
            month_interpolation: MonthInterpolation::default(),
            air_temperature: AirTemperatureSource::default(),
        }
    }
}

/// Which thermodynamic sources drive h and A.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThermoSources {
    /// None: h and A change only by divergence (the default until the cell lifecycle, which
    /// removes melted cells and makes new ones, is in place).
    #[default]
    None,
    /// Hibler (1979) sources from the growth-rate table `growth_table` (the paper's choice).
    GrowthTable,
    /// Hibler sources from a zero-layer conduction law driven by the 2-m air temperature of
    /// `air_temperature` (by default the buoys' `iTa_2m` of `forcing.buoys`, analysed every
    /// 12 h), with docs/model.md §6.2's constants and monthly melt.
    AirTemperature,
}

/// How the monthly growth table is read between months.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MonthInterpolation {
    /// The calendar month's column (docs/model.md §6.2 [choice]).
    #[default]
    Step,
    /// Linear between mid-month values.
    Linear,
}

impl ThermoConfig {
    /// Check the ranges; errors name the key.
    pub fn check(&self) -> Result<()> {
        positive("thermo.h_lead_m", self.h_lead_m)
    }
}
