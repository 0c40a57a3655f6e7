//! `sphice validate`: score a run against drifting buoys, running its free-drift companion
//! (and, for an assimilated run, its unassimilated companion) first when needed; and
//! `sphice validate-ridging`: score a ridging run against its analytic steady state.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

use crate::run::companion;

#[derive(Args)]
pub struct ValidateArgs {
    /// A run directory (config.toml, trajectories.nc).
    run_dir: PathBuf,
    /// Buoys: raw IABP Level-1 CSV files or directories, or one prepared file (default: the
    /// run's own forcing.buoys).
    #[arg(long, num_args = 1..)]
    buoys: Vec<PathBuf>,
    /// A free-drift run of the same configuration to use as the baseline.
    #[arg(long, conflicts_with = "no_free_drift")]
    free_drift: Option<PathBuf>,
    /// Skip the free-drift baseline.
    #[arg(long)]
    no_free_drift: bool,
    /// For an assimilated run: the same configuration without assimilation, as the
    /// baseline (default: run it into RUN_DIR/unassimilated).
    #[arg(long)]
    unassimilated: Option<PathBuf>,
    /// Score only the buoys this fraction of a split withholds (default: the run's own
    /// split, when it assimilated buoys).
    #[arg(long, value_name = "FRACTION")]
    withhold: Option<f64>,
    /// Seed of that split.
    #[arg(long, requires = "withhold", default_value_t = 0)]
    seed: u64,
}

impl ValidateArgs {
    /// `sphice validate RUN_DIR`.
    pub fn execute(self) -> Result<()> {
        validate(
            &self.run_dir,
            &self.buoys,
            self.free_drift,
            self.no_free_drift,
            self.unassimilated,
            self.withhold.map(|f| (f, self.seed)),
        )
    }
}

/// Validate a run directory, running its free-drift companion (and, for an assimilated run,
/// its unassimilated companion) first when needed.
pub fn validate(
    run_dir: &Path,
    buoys: &[PathBuf],
    free_drift: Option<PathBuf>,
    no_free_drift: bool,
    unassimilated: Option<PathBuf>,
    withheld: Option<(f64, u64)>,
) -> Result<()> {
    let cfg = sphice::config::Config::read(&run_dir.join("config.toml"), &[])
        .with_context(|| format!("{} is not a run directory", run_dir.display()))?;
    let fd_dir = if no_free_drift {
        None
    } else if let Some(d) = free_drift {
        Some(d)
    } else {
        let dir = run_dir.join("free-drift");
        companion(
            &sphice::validate::free_drift_config(&cfg),
            &dir,
            "free-drift (same configuration, internal stress off)",
        )?;
        Some(dir)
    };
    let ua_dir = if cfg.assimilate.mode == sphice::config::AssimilateMode::None {
        None
    } else if let Some(d) = unassimilated {
        Some(d)
    } else {
        let mut c = cfg.clone();
        c.assimilate = Default::default();
        let dir = run_dir.join("unassimilated");
        companion(
            &c,
            &dir,
            "unassimilated (same configuration, no assimilation)",
        )?;
        Some(dir)
    };
    let buoys = (!buoys.is_empty()).then_some(buoys);
    let extras = sphice::validate::Extras {
        free_drift: fd_dir.as_deref(),
        unassimilated: ua_dir.as_deref(),
        withheld,
    };
    let v = sphice::validate::validate_dir_with(
        run_dir,
        buoys,
        &extras,
        &sphice::validate::Options::default(),
    )?;
    eprintln!(
        "[sphice] validation against {} buoy-days ({}), {}:\n{}",
        v.counts.used,
        v.buoys,
        v.scored_buoys.note,
        sphice::validate::report::headline(&v)
    );
    eprintln!(
        "[sphice] wrote validation.json, validation.md and validation_*.png in {}",
        run_dir.display()
    );
    Ok(())
}

#[derive(Args)]
pub struct RidgingArgs {
    /// A run directory of a ridging scenario (config.toml, trajectories.nc).
    run_dir: PathBuf,
}

impl RidgingArgs {
    /// `sphice validate-ridging RUN_DIR`.
    pub fn execute(self) -> Result<()> {
        use sphice::validate::ridging::{RidgingCase, score_trajectories};
        let dir = &self.run_dir;
        let cfg = sphice::config::Config::read(&dir.join("config.toml"), &[])
            .with_context(|| format!("{} is not a run directory", dir.display()))?;
        let (case, channel) = RidgingCase::from_config(&cfg)
            .with_context(|| format!("{}/config.toml", dir.display()))?;
        // a run the watchdog stopped leaves only its last good state, scored against the
        // case's initial volume
        let crash = dir.join("crash-state.nc");
        let crashed = crash.exists();
        let path = if crashed {
            crash
        } else {
            dir.join("trajectories.nc")
        };
        let t = sphice::io::trajectories::Trajectories::read(&path)?;
        let v0 = crashed.then(|| case.initial_volume_m3(&channel));
        let s = score_trajectories(&case, &channel, &t, v0)
            .with_context(|| format!("scoring {}", path.display()))?;
        let json = serde_json::to_string_pretty(&s)?;
        sphice::io::write_atomic(&dir.join("ridging.json"), json.as_bytes())?;
        eprintln!(
            "[sphice] ridging at day {:.1} against the analytic steady state (undeformed {:.1} km, length {:.1} km, {:.3} m at the wall):",
            t.times_s.last().copied().unwrap_or(0.0) / 86_400.0,
            case.undeformed_length_m() / 1e3,
            case.final_length_m() / 1e3,
            case.wall_thickness_m()
        );
        println!("{json}");
        eprintln!("[sphice] wrote {}", dir.join("ridging.json").display());
        Ok(())
    }
}
