//! `sphice run` and the run without a command: a scenario from the start or a run from a
//! restart file, the `--set` overrides that `--assimilate` stands for, and the companion runs
//! (free-drift, unassimilated) that `sphice validate` makes when they are missing.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use sphice::config::DAY_S;
use sphice::scenario;
use sphice::simulation::checkpoint::Checkpoint;
use sphice::simulation::{RunFrom, RunOptions, run_to_dir_with};

use crate::progress::Progress;
use crate::signals::stop_on_signal;

#[derive(Args)]
pub struct RunArgs {
    /// Scenario file or built-in name (not with --restart).
    #[arg(required_unless_present = "restart")]
    scenario: Option<String>,
    /// Output directory (default: out/SCENARIO-NAME).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override a configuration key by its dotted path, e.g. --set physics.cg=0.0018.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Run only this many days from the start.
    #[arg(long)]
    days: Option<f64>,
    /// Spin up this many days before the start first and start from that ice (the key
    /// `time.spin_up_days`); the forcing must cover them.
    #[arg(long, value_name = "DAYS")]
    spin_up: Option<f64>,
    /// Write a restart file every this much model time (e.g. 30d, 12h); the last two are
    /// kept in the output directory. A restart keeps the cadence of the run it continues.
    #[arg(long, value_name = "DURATION")]
    checkpoint_every: Option<String>,
    /// Continue a run from a restart file (checkpoint-d*.bin); the output directory
    /// defaults to the file's.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["scenario", "set", "days", "spin_up"])]
    restart: Option<PathBuf>,
    /// Assimilate buoy drift: IABP files or directories, a prepared file, or
    /// builtin:iabp-2024h1. Nudges velocities (assimilate.mode = velocity) unless
    /// --set assimilate.mode=position.
    #[arg(long, value_name = "PATH", num_args = 1..)]
    assimilate: Vec<String>,
    /// Withhold this fraction of the buoys (by id) from the assimilation, for validation.
    #[arg(long, value_name = "FRACTION", requires = "assimilate")]
    withhold: Option<f64>,
    /// Seed of the split of the buoys into assimilated and withheld.
    #[arg(long, requires = "withhold")]
    seed: Option<u64>,
}

impl RunArgs {
    /// `sphice run`: from a restart file, or the scenario with its overrides.
    pub fn execute(self) -> Result<()> {
        let mut opts = RunOptions {
            checkpoint_every_s: self
                .checkpoint_every
                .as_deref()
                .map(sphice::simulation::checkpoint::parse_duration)
                .transpose()
                .context("--checkpoint-every")?,
            stop: Some(stop_on_signal()?),
        };
        match self.restart {
            Some(file) => {
                let ck = Checkpoint::read(&file)?;
                // the run's own cadence, unless told otherwise
                if opts.checkpoint_every_s.is_none() {
                    opts.checkpoint_every_s = ck.checkpoint_every_s;
                }
                if let Some(dt) = opts.checkpoint_every_s {
                    eprintln!(
                        "[sphice] restart files every {:.2} model days (--checkpoint-every)",
                        dt / DAY_S
                    );
                }
                let out = self
                    .out
                    .unwrap_or_else(|| file.parent().map_or(PathBuf::from("."), Path::to_path_buf));
                eprintln!(
                    "[sphice] restarting from {} at model day {:.1}",
                    file.display(),
                    ck.t / DAY_S
                );
                run_from(RunFrom::Checkpoint(Box::new(ck)), &out, &opts)
            }
            None => {
                let mut all = assimilate_overrides(&self.assimilate, self.withhold, self.seed);
                if let Some(d) = self.spin_up {
                    all.push(format!("time.spin_up_days={d:?}"));
                }
                all.extend(self.set);
                run(
                    self.scenario.as_deref().unwrap_or_default(),
                    self.out,
                    all,
                    self.days,
                    &opts,
                )
                .map(|_| ())
            }
        }
    }
}

/// `sphice` without a command: run the default scenario and validate it.
pub fn default_command() -> Result<()> {
    eprintln!(
        "[sphice] no command given: running the default scenario `{}` (see `sphice --help`)",
        scenario::DEFAULT
    );
    run(
        scenario::DEFAULT,
        None,
        vec![],
        None,
        &RunOptions {
            stop: stop_on_signal().ok(),
            ..Default::default()
        },
    )
    .and_then(|dir| crate::validate::validate(&dir, &[], None, false, None, None))
}

/// The `--set` overrides of `--assimilate PATH… [--withhold F] [--seed S]`, before the user's
/// own (which win).
fn assimilate_overrides(paths: &[String], withhold: Option<f64>, seed: Option<u64>) -> Vec<String> {
    if paths.is_empty() {
        return vec![];
    }
    let quoted = toml::Value::String(paths.join(";")).to_string();
    let mut set = vec![
        "assimilate.mode=\"velocity\"".to_string(),
        format!("assimilate.buoys={quoted}"),
    ];
    if let Some(f) = withhold {
        set.push(format!("assimilate.withhold_fraction={f:?}"));
    }
    if let Some(s) = seed {
        set.push(format!("assimilate.seed={s}"));
    }
    set
}

/// Run a scenario with its overrides, only its first `days` days if given, into `out`
/// (default out/SCENARIO-NAME); returns the output directory.
fn run(
    scenario_spec: &str,
    out: Option<PathBuf>,
    set: Vec<String>,
    days: Option<f64>,
    opts: &RunOptions,
) -> Result<PathBuf> {
    let mut cfg = scenario::read(scenario_spec, &set)?;
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(&cfg.scenario.name));
    if let Some(d) = days {
        cfg.set_days(d)?;
    }
    run_from(RunFrom::Start(cfg), &out, opts)?;
    Ok(out)
}

/// Run from the start or a checkpoint into `out`, with progress and a closing summary.
fn run_from(from: RunFrom, out: &Path, opts: &RunOptions) -> Result<()> {
    let (cfg, done) = match &from {
        RunFrom::Start(cfg) => (cfg.clone(), 0),
        RunFrom::Checkpoint(ck) => (ck.config()?, ck.full_steps_done()),
    };
    let total = cfg.n_full_steps();
    let history = std::env::args().collect::<Vec<_>>().join(" ");
    eprintln!(
        "[sphice] scenario `{}`: {} to {}, output in {}",
        cfg.scenario.name,
        cfg.time.start,
        cfg.time.end,
        out.display()
    );
    if let (Some(spin), 0) = (cfg.spin_up(), done) {
        eprintln!(
            "[sphice] spinning up first: {} to {} (time.spin_up_days = {}), without outputs",
            spin.time.start, spin.time.end, cfg.time.spin_up_days
        );
    }
    let mut progress = Progress::new(total);
    progress.skip(done);
    let s = run_to_dir_with(from, out, &history, &mut [&mut progress], opts)?;
    eprintln!(
        "[sphice] done: {:.2} model days, {} sub-steps ({} rejected), {} rhs evaluations, {:.2} s wall; outputs in {}",
        s.model_days,
        s.substeps_accepted,
        s.substeps_rejected,
        s.rhs_evaluations,
        s.wall_seconds,
        out.display()
    );
    Ok(())
}

/// Run `cfg` into `dir` unless a complete run of the same configuration is there already.
pub fn companion(cfg: &sphice::config::Config, dir: &Path, what: &str) -> Result<()> {
    let same = sphice::config::Config::read(&dir.join("config.toml"), &[]).is_ok_and(|c| &c == cfg)
        && std::fs::read_to_string(dir.join("run.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|j| j["status"] == "complete");
    if same {
        eprintln!("[sphice] {what} baseline: reusing {}", dir.display());
        return Ok(());
    }
    eprintln!(
        "[sphice] {what} baseline: running it into {}",
        dir.display()
    );
    run_from(RunFrom::Start(cfg.clone()), dir, &RunOptions::default())
}
