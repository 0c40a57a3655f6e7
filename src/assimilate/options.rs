//! The `[assimilate]` section: what the assimilation of buoy drift does and its parameters.

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

use crate::base::check::{nonneg, positive};

/// What the assimilation of buoy drift ([`crate::assimilate`]) does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AssimilateMode {
    /// No assimilation (the paper's model).
    #[default]
    None,
    /// Newtonian nudging of cell velocities toward the buoys' latest observed drift.
    Velocity,
    /// Each buoy is tied to a cell, whose track (and, by SPH weights, its neighbours') is
    /// pulled toward the buoy's observed track.
    Position,
}

/// Assimilation of buoy drift: the observations, their weights, the relaxation and
/// the split of the buoys into assimilated and withheld sets.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AssimilateConfig {
    /// `none`, `velocity` or `position`.
    pub mode: AssimilateMode,
    /// The buoys: `builtin:iabp-2024h1`, a prepared CSV (`sphice prep iabp`), or raw IABP
    /// files/directories separated by `;` (`sphice run --assimilate PATH` sets it).
    pub buoys: String,
    /// Length scale of the SPH weights exp(−r²/L²) that spread an observation to cells, m
    /// **[choice]** 100 km.
    pub length_scale_m: f64,
    /// Relaxation time of the velocity nudging, s **[choice]** 1 h: the water drag relaxes a
    /// cell's velocity in about 0.5–2 h, so a nudge much slower than that barely moves it
    /// (1 day changed the January RMSD at withheld buoys by < 1 %).
    pub timescale_s: f64,
    /// Position mode: the track misfit is removed over this window, s **[choice]** 12 h, one full
    /// step, so each step's misfit is removed in the next (at least `time.full_step_s`: the
    /// misfit is measured once per full step, and a shorter window over-corrects).
    pub window_s: f64,
    /// An observation whose latest fix is older than this (at the model time) is not used, s.
    pub max_age_s: f64,
    /// Two fixes farther apart than this give no velocity, s.
    pub max_interval_s: f64,
    /// A buoy velocity above this is a bad fix and not used, m/s.
    pub max_speed_ms: f64,
    /// Position mode: the drift correction fades linearly to zero toward the coast over this
    /// distance from the nearest coastal point, m **[choice]** 50 km (2 L_coast). The coast
    /// holds cells off by a force on their momentum, which a kinematic drift into it would
    /// overpower (the first Jan–Jun run at L = 300 km pinned a cell 1 km off the coast).
    pub coast_taper_m: f64,
    /// Fraction of the buoys (by id) withheld from the assimilation, for cross-validation.
    pub withhold_fraction: f64,
    /// Seed of the split by id.
    pub seed: u64,
    /// The withheld buoys: filled in at the start of an assimilated run from the fraction and
    /// the seed, or given to choose the split by hand.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub withheld_ids: Option<Vec<String>>,
}

impl Default for AssimilateConfig {
    fn default() -> Self {
        Self {
            mode: AssimilateMode::None,
            buoys: "builtin:iabp-2024h1".into(),
            length_scale_m: 100e3,
            timescale_s: 3600.0,
            window_s: 43200.0,
            max_age_s: 86400.0,
            max_interval_s: 86400.0,
            max_speed_ms: 1.0,
            coast_taper_m: 50e3,
            withhold_fraction: 0.0,
            seed: 0,
            withheld_ids: None,
        }
    }
}

impl AssimilateConfig {
    /// Check the ranges, and that a position-mode window is at least the full step
    /// `full_step_s`; errors name the key.
    pub fn check(&self, full_step_s: f64) -> Result<()> {
        positive("assimilate.length_scale_m", self.length_scale_m)?;
        positive("assimilate.timescale_s", self.timescale_s)?;
        positive("assimilate.window_s", self.window_s)?;
        positive("assimilate.max_age_s", self.max_age_s)?;
        positive("assimilate.max_interval_s", self.max_interval_s)?;
        positive("assimilate.max_speed_ms", self.max_speed_ms)?;
        nonneg("assimilate.coast_taper_m", self.coast_taper_m)?;
        if self.mode == AssimilateMode::Position && self.window_s < full_step_s {
            bail!(
                "config key `assimilate.window_s` = {} s is shorter than the full step `time.full_step_s` = {} s: \
             the misfit, measured once per full step, would be over-corrected and grow (use at least one full step)",
                self.window_s,
                full_step_s
            );
        }
        if !(0.0..1.0).contains(&self.withhold_fraction) {
            bail!(
                "config key `assimilate.withhold_fraction` must be in [0, 1), got {}",
                self.withhold_fraction
            );
        }
        Ok(())
    }
}
