//! The outputs of a run, as writers registered with it: each is told when the run starts,
//! after every full step, and when it ends, and writes its own files (each atomically, under a
//! temporary name renamed when complete). [`Outputs::standard`] registers the files of
//! `sphice run`: `config.toml`, `assimilation.json`, `coast.csv` and `domain.geojson`,
//! `trajectories.nc`, `grid.nc`, `budget.csv`, `run.json` and `domain.png`.

use std::path::Path;

use anyhow::{Context, Result};

use super::summary::{RunSummary, Status};
use super::{Callback, Simulation, budget_csv};
use crate::config::format_time;
use crate::geo::domain;
use crate::io::trajectories::{TrajectoryMeta, TrajectoryWriter};
use crate::io::{write_atomic, write_json};

/// How a run ended, as its writers are told.
pub struct RunEnd<'a> {
    /// Complete or interrupted.
    pub status: Status,
    /// The run summary (`run.json`).
    pub summary: &'a RunSummary,
    /// Ice volume at the start of the run, m³ (for `budget.csv`).
    pub volume_start: f64,
}

/// One output of a run.
pub trait Writer {
    /// Before the first full step: files that do not change during the run.
    fn start(&mut self, _sim: &Simulation, _out: &Path) -> Result<()> {
        Ok(())
    }
    /// After every full step, and once before the first.
    fn step(&mut self, _sim: &Simulation) -> Result<()> {
        Ok(())
    }
    /// When the run has ended (complete or interrupted; a failed run writes nothing here).
    fn finish(&mut self, _sim: &Simulation, _out: &Path, _end: &RunEnd) -> Result<()> {
        Ok(())
    }
}

/// The writers of a run, told in the order they were added.
#[derive(Default)]
pub struct Outputs {
    writers: Vec<Box<dyn Writer>>,
}

impl Outputs {
    /// The outputs of `sphice run` for `sim`, with `meta` the global attributes of its
    /// `trajectories.nc` ([`trajectory_meta`]).
    pub fn standard(sim: &Simulation, meta: TrajectoryMeta) -> Outputs {
        let mut o = Outputs::default();
        o.add(Box::new(ConfigFile));
        o.add(Box::new(AssimilationSplit));
        o.add(Box::new(DomainFiles));
        if sim.cfg.output.trajectories {
            o.add(Box::new(Trajectories::new(meta)));
        }
        if let Some(spacing) = sim.cfg.output.grid_spacing_m {
            o.add(Box::new(Grid { spacing }));
        }
        o.add(Box::new(Budget));
        o.add(Box::new(Summary));
        if sim.cfg.output.trajectories {
            o.add(Box::new(DomainPicture));
        }
        o
    }

    /// Register another writer, told after those already registered.
    pub fn add(&mut self, w: Box<dyn Writer>) {
        self.writers.push(w);
    }

    /// Tell every writer that the run starts.
    pub fn start(&mut self, sim: &Simulation, out: &Path) -> Result<()> {
        self.writers.iter_mut().try_for_each(|w| w.start(sim, out))
    }

    /// Tell every writer that the run has ended.
    pub fn finish(&mut self, sim: &Simulation, out: &Path, end: &RunEnd) -> Result<()> {
        self.writers
            .iter_mut()
            .try_for_each(|w| w.finish(sim, out, end))
    }
}

impl Callback for Outputs {
    fn call(&mut self, sim: &Simulation) -> Result<()> {
        self.writers.iter_mut().try_for_each(|w| w.step(sim))
    }
}

/// The global attributes of a run's `trajectories.nc` (and of its `crash-state.nc`).
pub fn trajectory_meta(sim: &Simulation, history: &str) -> TrajectoryMeta {
    TrajectoryMeta {
        title: format!("sphice run: {}", sim.cfg.scenario.name),
        start_iso: format_time(sim.cfg.start()),
        source: format!("sphice {}", crate::VERSION),
        history: history.to_string(),
        extra: vec![
            ("scenario".into(), sim.cfg.scenario.name.clone()),
            ("scenario_description".into(), sim.cfg.scenario.description.clone()),
            (
                "references".into(),
                "Lindsay, R. W. and H. L. Stern, 2004: A new Lagrangian model of Arctic sea ice. J. Phys. Oceanogr., 34, 272-283.".into(),
            ),
        ],
        regions: sim.cfg.tracing.regions.iter().map(|r| r.name.clone()).collect(),
    }
}

/// `config.toml`: the resolved configuration, every default filled in.
pub struct ConfigFile;

impl Writer for ConfigFile {
    fn start(&mut self, sim: &Simulation, out: &Path) -> Result<()> {
        write_atomic(&out.join("config.toml"), sim.cfg.to_toml()?.as_bytes())
    }
}

/// `assimilation.json`: the split of the buoys into assimilated and withheld (a stale one is
/// removed from a run that assimilates nothing).
pub struct AssimilationSplit;

impl Writer for AssimilationSplit {
    fn start(&mut self, sim: &Simulation, out: &Path) -> Result<()> {
        let path = out.join("assimilation.json");
        match &sim.assimilation {
            Some(a) => write_json(&path, &serde_json::to_value(&a.split)?),
            None if path.exists() => std::fs::remove_file(&path)
                .with_context(|| format!("cannot remove {}", path.display())),
            None => Ok(()),
        }
    }
}

/// `coast.csv` and `domain.geojson`, for runs with a coast.
pub struct DomainFiles;

impl Writer for DomainFiles {
    fn start(&mut self, sim: &Simulation, out: &Path) -> Result<()> {
        let basin = &sim.dynamics.basin;
        if basin.n_coast() == 0 {
            return Ok(());
        }
        let proj = &sim.dynamics.projection;
        write_atomic(
            &out.join("coast.csv"),
            domain::coast_csv(basin, proj).as_bytes(),
        )?;
        let gj = domain::domain_geojson(basin, proj, &sim.cfg.domain.coastline);
        write_atomic(&out.join("domain.geojson"), gj.to_string().as_bytes())
    }
}

/// `trajectories.nc`: a record after every full step, written when the run ends.
pub struct Trajectories {
    /// The records so far.
    pub writer: TrajectoryWriter,
}

impl Trajectories {
    /// An empty record set with these global attributes.
    pub fn new(meta: TrajectoryMeta) -> Trajectories {
        Trajectories {
            writer: TrajectoryWriter::new(meta),
        }
    }
}

impl Writer for Trajectories {
    fn step(&mut self, sim: &Simulation) -> Result<()> {
        self.writer.push(sim.snapshot())
    }
    fn finish(&mut self, _sim: &Simulation, out: &Path, _end: &RunEnd) -> Result<()> {
        self.writer.write(&out.join("trajectories.nc"))
    }
}

/// `grid.nc` (`output.grid_spacing_m`): u, v, h and A on a regular grid every
/// `output.grid_interval_s`, from the written `trajectories.nc`, for a complete run.
pub struct Grid {
    /// Grid spacing, m.
    pub spacing: f64,
}

impl Writer for Grid {
    fn finish(&mut self, sim: &Simulation, out: &Path, end: &RunEnd) -> Result<()> {
        let spacing = self.spacing;
        if end.status != Status::Complete {
            return Ok(());
        }
        let t = crate::io::trajectories::Trajectories::read(&out.join("trajectories.nc"))?;
        let every = (sim.cfg.output.grid_interval_s / sim.cfg.time.full_step_s).round() as usize;
        let times: Vec<usize> = (0..t.times_s.len()).step_by(every.max(1)).collect();
        let g = crate::grid::grid_run(&sim.cfg, &sim.dynamics.basin, &t, spacing, None, &times)?;
        crate::grid::write_grid_nc(
            &out.join("grid.nc"),
            &g,
            &sim.dynamics.projection,
            &format!(
                "sphice run {} on a {} km grid",
                sim.cfg.scenario.name,
                spacing / 1e3
            ),
        )
    }
}

/// `budget.csv`: the per-full-step ice budget.
pub struct Budget;

impl Writer for Budget {
    fn finish(&mut self, sim: &Simulation, out: &Path, end: &RunEnd) -> Result<()> {
        write_atomic(
            &out.join("budget.csv"),
            budget_csv(sim, end.volume_start).as_bytes(),
        )
    }
}

/// `run.json`: the run summary.
pub struct Summary;

impl Writer for Summary {
    fn finish(&mut self, _sim: &Simulation, out: &Path, end: &RunEnd) -> Result<()> {
        write_json(&out.join("run.json"), &end.summary.to_json())
    }
}

/// `domain.png`: the map of the run's geography, for a complete run with a coast.
pub struct DomainPicture;

impl Writer for DomainPicture {
    fn finish(&mut self, sim: &Simulation, out: &Path, end: &RunEnd) -> Result<()> {
        if end.status != Status::Complete || sim.dynamics.basin.n_coast() == 0 {
            return Ok(());
        }
        crate::plot::plot_domain(
            out,
            &out.join("domain.png"),
            &crate::plot::DomainPlot::default(),
        )
    }
}
