//! Restart files: the complete model state after a full step — the resolved
//! configuration, time, cells with their origins, the neighbour lists and when they were built,
//! the integrator's step size and controller memory (whatever the integrator), the step
//! statistics and the per-step records, and every budget and lifecycle accumulator — so that a
//! restarted run reproduces the uninterrupted one bit for bit. Forcing, coast and kernels are rebuilt from the
//! configuration; they hold no state that depends on the run's history.
//!
//! The file is an 8-byte magic `SPHICECK`, a little-endian u32 format version, then the state in
//! `postcard` (serde; f64 stored as its 8 bytes, so exact). Written under a temporary name and
//! renamed.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use super::{Export, FullStepInfo, Simulation, VolumeBudget};
use crate::assimilate::{AssimilationStats, Tie};
use crate::cells::Cells;
use crate::config::{Config, DAY_S};
use crate::integrate::{ControllerState, StepStats};
use crate::sph::NeighbourLists;

const MAGIC: &[u8; 8] = b"SPHICECK";
const FORMAT_VERSION: u32 = 4;
/// Largest restart file read, bytes (a 10-year, 2 000-cell state is a few tens of MB).
pub const MAX_CHECKPOINT_BYTES: u64 = 2 << 30;

/// The state of a run after a full step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The crate version that wrote it.
    pub sphice_version: String,
    /// The resolved configuration (`config.toml`).
    pub config_toml: String,
    /// Model time, s since the start.
    pub t: f64,
    /// Cells at the start of the run (for `run.json`).
    pub cells_start: usize,
    /// Ice volume at the start of the run, m³ (for `run.json` and `budget.csv`).
    pub volume_start: f64,
    cells: Cells,
    neighbours: NeighbourLists,
    last_rebuild: Option<f64>,
    /// The integrator's step size and controller memory (version 3: with the stepper's own).
    controller: ControllerState,
    stats: StepStats,
    steps: Vec<FullStepInfo>,
    export: Vec<Export>,
    melted: Export,
    merges: usize,
    budget: VolumeBudget,
    created: Export,
    /// The assimilation's ties and counts (version 2).
    assimilation: Option<(Vec<Tie>, AssimilationStats)>,
    /// The cadence the run was writing checkpoints at, model seconds (version 4): a restart
    /// keeps it unless told otherwise.
    pub checkpoint_every_s: Option<f64>,
}

impl Simulation {
    /// The run's state now, with its start-of-run cell count and volume.
    pub fn checkpoint(&self, cells_start: usize, volume_start: f64) -> Result<Checkpoint> {
        let controller = self.rk.state();
        Ok(Checkpoint {
            sphice_version: crate::VERSION.to_string(),
            config_toml: self.cfg.to_toml()?,
            t: self.t,
            cells_start,
            volume_start,
            cells: self.cells.clone(),
            neighbours: self.neighbours.clone(),
            last_rebuild: self.last_rebuild,
            controller,
            stats: self.stats.clone(),
            steps: self.steps.clone(),
            export: self.export.clone(),
            melted: self.melted.clone(),
            merges: self.merges,
            budget: self.budget.clone(),
            created: self.created.clone(),
            assimilation: self
                .assimilation
                .as_ref()
                .map(|a| (a.ties.clone(), a.stats.clone())),
            checkpoint_every_s: None,
        })
    }

    /// Continue a run from a checkpoint.
    pub fn from_checkpoint(ck: &Checkpoint) -> Result<Simulation> {
        // the state replaces the spin-up's, so none is run
        let mut sim = Simulation::build(ck.config()?)?;
        let names = |e: &[Export]| e.iter().map(|x| x.name.clone()).collect::<Vec<_>>();
        if names(&sim.export) != names(&ck.export) {
            bail!(
                "the checkpoint's open boundaries {:?} are not the configuration's {:?}",
                names(&ck.export),
                names(&sim.export)
            );
        }
        sim.rk.set_state(&ck.controller);
        sim.t = ck.t;
        sim.cells = ck.cells.clone();
        sim.neighbours = ck.neighbours.clone();
        sim.last_rebuild = ck.last_rebuild;
        sim.stats = ck.stats.clone();
        sim.steps = ck.steps.clone();
        sim.export = ck.export.clone();
        sim.melted = ck.melted.clone();
        sim.merges = ck.merges;
        sim.budget = ck.budget.clone();
        sim.created = ck.created.clone();
        match (&mut sim.assimilation, &ck.assimilation) {
            (Some(a), Some((ties, stats))) => {
                a.ties = ties.clone();
                a.stats = stats.clone();
            }
            (None, None) => {}
            _ => bail!("the checkpoint's assimilation state does not match its configuration"),
        }
        Ok(sim)
    }
}

impl Checkpoint {
    /// The resolved configuration of the run.
    pub fn config(&self) -> Result<Config> {
        Config::from_toml_str(&self.config_toml, &[])
            .context("the configuration stored in the checkpoint")
    }

    /// The full steps the run had taken.
    pub fn full_steps_done(&self) -> usize {
        self.steps.len()
    }

    /// Write atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        bytes.extend(postcard::to_allocvec(self).context("cannot encode the checkpoint")?);
        crate::io::write_atomic(path, &bytes)
    }

    /// Read a checkpoint file, with errors that name it.
    pub fn read(path: &Path) -> Result<Checkpoint> {
        let what = || format!("checkpoint {}", path.display());
        let len = std::fs::metadata(path)
            .with_context(|| format!("cannot read {}", what()))?
            .len();
        if len > MAX_CHECKPOINT_BYTES {
            bail!(
                "{}: {len} bytes is over the {MAX_CHECKPOINT_BYTES}-byte limit for restart files",
                what()
            );
        }
        let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", what()))?;
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            bail!("{}: not a sphice checkpoint (no SPHICECK header)", what());
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != FORMAT_VERSION {
            bail!(
                "{}: format version {version}, this sphice reads version {FORMAT_VERSION}",
                what()
            );
        }
        let (ck, rest): (Checkpoint, &[u8]) = postcard::take_from_bytes(&bytes[12..])
            .map_err(|e| anyhow::anyhow!("{}: truncated or corrupt ({e})", what()))?;
        if !rest.is_empty() {
            bail!("{}: {} bytes of trailing garbage", what(), rest.len());
        }
        Ok(ck)
    }

    /// The file name of a checkpoint at model time `t`: `checkpoint-dDDDD.D.bin`.
    pub fn file_name(t: f64) -> String {
        format!("checkpoint-d{:06.1}.bin", t / DAY_S)
    }
}

/// Keep the newest `keep` checkpoint files in `dir` (by model day in the name), deleting the
/// rest.
pub fn prune(dir: &Path, keep: usize) -> Result<()> {
    let mut found: Vec<(f64, PathBuf)> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let day: f64 = name
                .strip_prefix("checkpoint-d")?
                .strip_suffix(".bin")?
                .parse()
                .ok()?;
            Some((day, e.path()))
        })
        .collect();
    found.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, p) in found.into_iter().skip(keep) {
        std::fs::remove_file(&p).with_context(|| format!("cannot remove {}", p.display()))?;
    }
    Ok(())
}

/// Parse a duration such as `30d`, `12h`, `90m` or `3600s` (a bare number is seconds) into
/// seconds.
pub fn parse_duration(s: &str) -> Result<f64> {
    let t = s.trim();
    let (num, unit) = match t.char_indices().find(|(_, c)| c.is_ascii_alphabetic()) {
        Some((k, _)) => t.split_at(k),
        None => (t, "s"),
    };
    let factor = match unit.trim() {
        "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        "d" => DAY_S,
        u => bail!("duration `{s}`: unknown unit `{u}` (use s, m, h or d, e.g. 30d)"),
    };
    let v: f64 = num
        .trim()
        .parse()
        .with_context(|| format!("duration `{s}`: expected a number and a unit, e.g. 30d"))?;
    if !(v.is_finite() && v > 0.0) {
        bail!("duration `{s}` must be positive");
    }
    Ok(v * factor)
}
