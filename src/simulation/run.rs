//! Running a configuration into a directory: [`run_to_dir`] and [`run_to_dir_with`] (from a
//! configuration or a checkpoint, with checkpoints every so often and a clean stop on
//! request), which drive the [`Outputs`] and, when a run fails, save its last good state to
//! `crash-state.nc`.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};

use super::output::{Outputs, RunEnd, trajectory_meta};
use super::summary::{RunSummary, Status};
use super::{Callback, Simulation, checkpoint};
use crate::config::Config;
use crate::io::trajectories::TrajectoryWriter;

/// Where a run starts: a configuration's initial state, or a checkpoint.
#[allow(clippy::large_enum_variant)] // made once per run
pub enum RunFrom {
    /// A fresh run of a resolved configuration.
    Start(Config),
    /// Continue from a restart file.
    Checkpoint(Box<checkpoint::Checkpoint>),
}

/// Options of [`run_to_dir_with`].
#[derive(Debug, Default, Clone)]
pub struct RunOptions {
    /// Write a checkpoint into the output directory every this many model seconds, and one of
    /// the final state (the last two are kept).
    pub checkpoint_every_s: Option<f64>,
    /// When set (by a SIGINT/SIGTERM handler), the run finishes its full step, writes a
    /// checkpoint and valid outputs, and returns [`Interrupted`].
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// A run stopped on request; its state is in `checkpoint`.
#[derive(Debug, thiserror::Error)]
#[error(
    "interrupted at model day {day:.1}: the state is saved in {}; the outputs so far are in {}. Resume with: sphice run --restart {}",
    checkpoint.display(),
    out.display(),
    checkpoint.display()
)]
pub struct Interrupted {
    /// Model day reached.
    pub day: f64,
    /// The checkpoint written.
    pub checkpoint: std::path::PathBuf,
    /// The output directory.
    pub out: std::path::PathBuf,
}

/// Run a configuration and write its [`Outputs::standard`] into `out`. `history` is recorded
/// in the NetCDF file (the command line). Returns the run summary.
pub fn run_to_dir(
    cfg: Config,
    out: &Path,
    history: &str,
    callbacks: &mut [&mut dyn Callback],
) -> Result<RunSummary> {
    run_to_dir_with(
        RunFrom::Start(cfg),
        out,
        history,
        callbacks,
        &RunOptions::default(),
    )
}

/// [`run_to_dir`] from a configuration or a checkpoint, with checkpoints and interruption.
///
/// A stale `run.json` and `crash-state.nc` are removed first, so a failed run leaves neither
/// looking current. When the integrator or the [`Simulation::watchdog`] stops the run, the state
/// at the end of the last good full step goes to `crash-state.nc` (one record in the
/// trajectories layout, with the diagnostic as the global attribute `diagnostic`) and the error
/// is returned. A restarted run's `trajectories.nc` starts at the checkpoint's time; its
/// `run.json` and `budget.csv` cover the whole run.
pub fn run_to_dir_with(
    from: RunFrom,
    out: &Path,
    history: &str,
    callbacks: &mut [&mut dyn Callback],
    opts: &RunOptions,
) -> Result<RunSummary> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create output directory {}", out.display()))?;
    for stale in ["run.json", "crash-state.nc"] {
        let p = out.join(stale);
        if p.exists() {
            std::fs::remove_file(&p).with_context(|| format!("cannot remove {}", p.display()))?;
        }
    }
    let wall = Instant::now();
    let (mut sim, start) = match from {
        RunFrom::Start(cfg) => {
            let sim = Simulation::new(cfg)?;
            let start = (sim.cells.len(), sim.cells.volume());
            (sim, start)
        }
        RunFrom::Checkpoint(ck) => (
            Simulation::from_checkpoint(&ck)?,
            (ck.cells_start, ck.volume_start),
        ),
    };
    let (cells_start, volume_start) = start;
    let crash_meta = trajectory_meta(&sim, history);
    let mut outputs = Outputs::standard(&sim, crash_meta.clone());
    outputs.start(&sim, out)?;
    let mut interrupted: Option<std::path::PathBuf> = None;
    let outcome = {
        let mut all: Vec<&mut dyn Callback> = Vec::with_capacity(callbacks.len() + 1);
        all.push(&mut outputs);
        for c in callbacks.iter_mut() {
            all.push(&mut **c);
        }
        let every = opts.checkpoint_every_s;
        let next = |t: f64, dt: f64| ((t / dt + 1e-9).floor() + 1.0) * dt;
        let mut next_ck = every.map(|dt| next(sim.t, dt));
        // a checkpoint of the present state, its path
        let save = |sim: &Simulation| -> Result<std::path::PathBuf> {
            let path = out.join(checkpoint::Checkpoint::file_name(sim.t));
            let mut ck = sim.checkpoint(cells_start, volume_start)?;
            ck.checkpoint_every_s = every;
            ck.write(&path)?;
            Ok(path)
        };
        sim.run_with(&mut all, &mut |sim| {
            if sim.finished() {
                // the final state too, so a finished run can be continued or forecast from
                if every.is_some() {
                    save(sim)?;
                    checkpoint::prune(out, 2)?;
                }
                return Ok(false);
            }
            if let (Some(dt), Some(due)) = (every, next_ck)
                && sim.t >= due - 1e-6
            {
                save(sim)?;
                checkpoint::prune(out, 2)?;
                next_ck = Some(next(sim.t, dt));
            }
            let stop = opts
                .stop
                .as_ref()
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst));
            if stop {
                interrupted = Some(save(sim)?);
            }
            Ok(stop)
        })
    };
    if let Err(e) = outcome {
        let mut meta = crash_meta;
        meta.title = format!("sphice crash state: {}", sim.cfg.scenario.name);
        meta.extra.push(("diagnostic".into(), format!("{e:#}")));
        let mut w = TrajectoryWriter::new(meta);
        let path = out.join("crash-state.nc");
        let saved = w.push(sim.snapshot()).and_then(|_| w.write(&path));
        return Err(match saved {
            Ok(()) => e.context(format!(
                "the run stopped at model day {:.2}; the state after the last good full step is in {}",
                sim.t / crate::config::DAY_S,
                path.display()
            )),
            Err(w) => e.context(format!("(and writing {} failed: {w:#})", path.display())),
        });
    }
    let (status, resume) = match &interrupted {
        Some(ck) => (
            Status::Interrupted,
            Some(format!("sphice run --restart {}", ck.display())),
        ),
        None => (Status::Complete, None),
    };
    let summary = RunSummary::of(
        &sim,
        status,
        resume,
        wall.elapsed().as_secs_f64(),
        cells_start,
        volume_start,
    );
    let end = RunEnd {
        status,
        summary: &summary,
        volume_start,
    };
    outputs.finish(&sim, out, &end)?;
    if let Some(checkpoint) = interrupted {
        return Err(Interrupted {
            day: sim.t / crate::config::DAY_S,
            checkpoint,
            out: out.to_path_buf(),
        }
        .into());
    }
    Ok(summary)
}
