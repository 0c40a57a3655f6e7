//! The user-facing [`Simulation`]: the full-step sequence of docs/model.md §8.4 (neighbour
//! rebuild, integration, smoothing, the cell lifecycle), and the callbacks run after every full
//! step. Its parts, one job a file:
//!
//! * [`smoothing`]: the once-per-full-step smoothing of velocity, h and A;
//! * [`lifecycle`]: export, removal, merging, creation and the area reset;
//! * [`diagnostics`]: the cell report and the watchdog;
//! * [`budget`]: the per-step ledgers, `budget.csv` and the model years;
//! * [`summary`]: the typed run summary, `run.json`;
//! * [`output`]: the writers of a run's files, registered as [`Outputs`];
//! * [`run`]: [`run_to_dir`], which runs a configuration into a directory;
//! * [`checkpoint`]: restart files.

pub mod budget;
pub mod checkpoint;
pub mod diagnostics;
pub mod lifecycle;
pub mod output;
pub mod run;
pub mod smoothing;
pub mod summary;
#[cfg(test)]
mod tests;

use anyhow::{Context, Result};

pub use budget::{Export, FullStepInfo, VolumeBudget, budget_csv, yearly};
pub use output::{Outputs, RunEnd, Writer};
pub use run::{Interrupted, RunFrom, RunOptions, run_to_dir, run_to_dir_with};
pub use smoothing::conserving_smooth;
pub use summary::{RunSummary, Status};

use crate::cells::Cells;
use crate::config::Config;
use crate::dynamics::{CellSystem, Dynamics};
use crate::integrate::{IntegrateError, Integrator, OdeSystem, StepOptions, StepStats};
use crate::io::trajectories::Snapshot;
use crate::scenario;
use crate::sph::{NeighbourLists, Points};

/// A model run in progress.
pub struct Simulation {
    /// The resolved configuration.
    pub cfg: Config,
    /// Forcing, rheology and constants.
    pub dynamics: Dynamics,
    /// The ice cells.
    pub cells: Cells,
    /// Time, s since the start.
    pub t: f64,
    /// Sub-step statistics over the whole run.
    pub stats: StepStats,
    /// Sub-step counts per full step.
    pub steps: Vec<FullStepInfo>,
    /// Ice exported through each open boundary so far.
    pub export: Vec<Export>,
    /// Cells removed because they lost their ice (melt), with their remaining ice.
    pub melted: Export,
    /// Pairs of cells merged so far.
    pub merges: usize,
    /// The ice volume budget so far.
    pub budget: VolumeBudget,
    /// New cells made where open water froze, with their ice.
    pub created: Export,
    /// The assimilation of buoy drift, when configured.
    pub assimilation: Option<crate::assimilate::Assimilation>,
    /// The assimilation's nudges of the last full step, per cell (empty: none).
    pub nudge: Vec<crate::assimilate::Nudge>,
    /// Candidate sites of new cells (the initial lattice's open-ocean nodes).
    sites: Vec<[f64; 2]>,
    /// The tracing regions in the plane, for new cells' tags.
    regions: Vec<Vec<[f64; 2]>>,
    neighbours: NeighbourLists,
    last_rebuild: Option<f64>,
    rk: Integrator,
    y: Vec<f64>,
    tol: Vec<f64>,
    duration: f64,
}

/// Something run after every full step (outputs, progress, diagnostics).
pub trait Callback {
    /// Called with the simulation after each full step, and once before the first.
    fn call(&mut self, sim: &Simulation) -> Result<()>;
}

impl Simulation {
    /// Build the initial state of a resolved configuration.
    pub fn new(cfg: Config) -> Result<Simulation> {
        let spin = cfg.spin_up();
        let mut sim = Self::build(cfg)?;
        if let Some(spin_cfg) = spin {
            let what = format!(
                "the spin-up of `time.spin_up_days` = {} (from {})",
                sim.cfg.time.spin_up_days, spin_cfg.time.start
            );
            let mut spun = Self::build(spin_cfg).with_context(|| what.clone())?;
            while !spun.finished() {
                spun.full_step()
                    .and_then(|_| spun.watchdog())
                    .with_context(|| what.clone())?;
            }
            sim.start_from(spun.cells);
        }
        Ok(sim)
    }

    /// Start from the ice of `cells` (another run's state, such as a spin-up's end) instead of
    /// the configured initial ice: their positions, velocities, h, A, areas and ids, their
    /// origins reset to here and now.
    fn start_from(&mut self, mut cells: Cells) {
        for i in 0..cells.len() {
            cells.origin[i] = crate::cells::Origin {
                time_s: self.t,
                xy: [cells.x[i], cells.y[i]],
                mix: crate::cells::tag(&self.regions, cells.x[i], cells.y[i]),
            };
        }
        self.cells = cells;
        self.neighbours = NeighbourLists::default();
        self.last_rebuild = None;
    }

    /// The simulation of a configuration at its start, without its spin-up.
    fn build(mut cfg: Config) -> Result<Simulation> {
        let init = scenario::build(&cfg)?;
        let assimilation = crate::assimilate::Assimilation::from_section(
            &cfg.assimilate,
            &crate::geo::Projection::from_section(&cfg.geo),
            cfg.start(),
        )?;
        if let Some(a) = &assimilation {
            // the resolved configuration records the split
            cfg.assimilate.withheld_ids = Some(a.split.withheld.clone());
        }
        let t = &cfg.time;
        let rk = Integrator::new(
            t.integrator(),
            StepOptions {
                h_initial: if t.integrator() == crate::config::IntegratorKind::Implicit {
                    t.implicit_step_s
                } else {
                    t.initial_substep_s
                },
                h_min: t.min_substep_s,
                max_substeps: t.max_substeps,
                control: t.step_control,
            },
        );
        let duration = cfg.duration_s();
        let sites = crate::scenario::lattice_sites(&cfg, &init.dynamics.basin)
            .into_iter()
            .map(|(_, xy)| xy)
            .collect();
        let regions = crate::scenario::tracing_regions(&cfg);
        let mut export: Vec<Export> = vec![];
        for o in &init.dynamics.basin.open {
            if !export.iter().any(|e| e.name == o.name) {
                export.push(Export {
                    name: o.name.clone(),
                    cells: 0,
                    ice_area_m2: 0.0,
                    volume_m3: 0.0,
                });
            }
        }
        Ok(Simulation {
            cfg,
            dynamics: init.dynamics,
            cells: init.cells,
            t: 0.0,
            stats: StepStats::default(),
            steps: vec![],
            export,
            melted: Export {
                name: "melted (ice-free cells removed)".into(),
                cells: 0,
                ice_area_m2: 0.0,
                volume_m3: 0.0,
            },
            merges: 0,
            budget: VolumeBudget::default(),
            created: Export {
                name: "created (new cells in freezing open water)".into(),
                cells: 0,
                ice_area_m2: 0.0,
                volume_m3: 0.0,
            },
            assimilation,
            nudge: vec![],
            sites,
            regions,
            neighbours: NeighbourLists::default(),
            last_rebuild: None,
            rk,
            y: vec![],
            tol: vec![],
            duration,
        })
    }

    /// Run length, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Whether the run has reached its end.
    pub fn finished(&self) -> bool {
        self.t >= self.duration - 1e-6
    }

    /// Number of full steps in the run.
    pub fn n_full_steps(&self) -> usize {
        self.cfg.n_full_steps()
    }

    /// The current generator set (cells at their present state, then coastal points).
    pub fn points(&self) -> Points {
        let mut y = vec![];
        self.cells.pack(&mut y);
        let mut pts = Points::default();
        self.dynamics.points(&self.cells, &y, &mut pts);
        pts
    }

    /// One right-hand-side evaluation of the cell system at the present state and time, into
    /// `dydt` (x, y, u, v derivatives per cell), as a sub-step of the integrator makes it
    /// (for benchmarks and diagnostics; the state is not changed, but a simulation that has
    /// not stepped yet gets its neighbour lists, as its first full step would build them).
    pub fn evaluate_rhs(&mut self, dydt: &mut Vec<f64>) {
        self.with_rhs(|rhs| rhs(dydt));
    }

    /// Hand `f` an evaluator of the right-hand side at the present state and time (as
    /// [`Simulation::evaluate_rhs`]), with the cell system set up once: its coastal clearances,
    /// which a run computes once per full step, are then not part of each evaluation, so
    /// repeated calls time the rhs alone (benchmarks). Without neighbour lists yet (a new
    /// simulation) they are built first: the SPH sums are most of the rhs's cost.
    pub fn with_rhs<R>(&mut self, f: impl FnOnce(&mut dyn FnMut(&mut Vec<f64>)) -> R) -> R {
        if self.last_rebuild.is_none() {
            self.rebuild_neighbours();
        }
        self.cells.pack(&mut self.y);
        let mut sources = [0.0; 2];
        let n = self.cells.len();
        let y = &self.y;
        let mut sys = CellSystem::new(
            &self.dynamics,
            &mut self.cells,
            &self.neighbours,
            &mut sources,
        );
        if self.nudge.len() == n {
            sys.nudge = &self.nudge;
        }
        f(&mut |dydt: &mut Vec<f64>| {
            dydt.resize(y.len(), 0.0);
            sys.rhs(self.t, y, dydt);
        })
    }

    /// Rebuild the neighbour lists from the present positions.
    pub fn rebuild_neighbours(&mut self) {
        let pts = self.points();
        self.neighbours =
            NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, self.cfg.sph.neighbours);
        self.last_rebuild = Some(self.t);
    }

    /// The neighbour lists in use.
    pub fn neighbours(&self) -> &NeighbourLists {
        &self.neighbours
    }

    /// One full step (docs/model.md §8.4): rebuild neighbours at the start of a day, integrate over
    /// Δt (shorter at the end of the run), smooth.
    pub fn full_step(&mut self) -> Result<()> {
        let refresh = self.cfg.time.neighbour_refresh_s;
        if self
            .last_rebuild
            .is_none_or(|t0| self.t - t0 >= refresh - 1e-6)
        {
            self.rebuild_neighbours();
        }
        let dt = self.cfg.time.full_step_s.min(self.duration - self.t);
        let n = self.cells.len();
        self.cells.pack(&mut self.y);
        self.tol.clear();
        for _ in 0..n {
            self.tol.extend_from_slice(&[
                self.cfg.time.tol_position_m,
                self.cfg.time.tol_position_m,
                self.cfg.time.tol_velocity_ms,
                self.cfg.time.tol_velocity_ms,
            ]);
        }
        let mut step_stats = StepStats::default();
        let t0 = self.t;
        let v0 = self.cells.volume();
        let mut sources = [0.0; 2];
        self.nudge = match &mut self.assimilation {
            Some(a) => a.nudges(t0, &self.cells),
            None => vec![],
        };
        let taper = self.cfg.assimilate.coast_taper_m;
        if taper > 0.0 {
            for (i, n) in self.nudge.iter_mut().enumerate() {
                if n.drift != [0.0, 0.0] {
                    let d = self
                        .dynamics
                        .coast_point_distance(self.cells.x[i], self.cells.y[i]);
                    let k = (d / taper).min(1.0);
                    n.drift = [k * n.drift[0], k * n.drift[1]];
                }
            }
        }
        // The accepted sub-steps advance h, A and area in place: a failed step puts the cells
        // back, so the crash state is the last good full step's (and finite).
        let before = self.cells.clone();
        let (integrated, energy) = {
            let mut sys = CellSystem::new(
                &self.dynamics,
                &mut self.cells,
                &self.neighbours,
                &mut sources,
            );
            sys.nudge = &self.nudge;
            let r = self.rk.integrate(
                &mut sys,
                t0,
                t0 + dt,
                &mut self.y,
                &self.tol,
                &mut step_stats,
            );
            (r, sys.energy)
        };
        let integrated = integrated.map_err(|e| {
            let at = match &e {
                IntegrateError::StepSizeUnderflow { component, .. } => {
                    let i = component / 4;
                    let what = ["x", "y", "u", "v"][component % 4];
                    format!(
                        "; the worst error is in {what} of {}",
                        self.cell_report(t0, i)
                    )
                }
                _ => String::new(),
            };
            anyhow::Error::new(e).context(format!(
                "the {:?} integrator failed in the full step starting at {} s (day {:.2}){at}",
                self.cfg.time.integrator(),
                t0,
                t0 / crate::config::DAY_S
            ))
        });
        if let Err(e) = integrated {
            self.cells = before;
            return Err(e);
        }
        self.cells.unpack(&self.y);
        self.t = t0 + dt;
        self.stats.merge(&step_stats);
        let vol = |s: &Simulation| s.cells.volume();
        let exported = |s: &Simulation| s.export.iter().map(|e| e.volume_m3).sum::<f64>();
        let v1 = vol(self);
        self.smooth();
        let v2 = vol(self);
        let e0 = exported(self);
        self.remove_exported();
        let (v3, de) = (vol(self), exported(self) - e0);
        let (m0, mc0) = (self.melted.volume_m3, self.melted.cells);
        self.remove_ice_free();
        let (v4, dm) = (vol(self), self.melted.volume_m3 - m0);
        let merges0 = self.merges;
        self.merge_close();
        let v5 = vol(self);
        let (c0, cc0) = (self.created.volume_m3, self.created.cells);
        self.create_cells();
        let (v6, dc) = (vol(self), self.created.volume_m3 - c0);
        self.reset_areas();
        let v7 = vol(self);
        // the counted terms against the change each step made
        let checks = [
            (v1 - v0) - sources[0] - sources[1],
            (v3 - v2) + de,
            (v4 - v3) + dm,
            (v6 - v5) - dc,
        ];
        let worst = checks.iter().fold(0.0f64, |m, c| m.max(c.abs())) / v0.max(1.0);
        let step_budget = VolumeBudget {
            sources_m3: sources[0],
            clipping_m3: sources[1],
            smoothing_m3: v2 - v1,
            export_m3: -de,
            melted_m3: -dm,
            merging_m3: v5 - v4,
            created_m3: dc,
            area_reset_m3: v7 - v6,
            worst_step_residual: worst,
        };
        self.budget.add(&step_budget);
        self.steps.push(FullStepInfo {
            energy,
            budget: step_budget,
            ice_area_m2: self.cells.ice_area(),
            volume_m3: v7,
            cell_area_m2: self.cells.area.iter().sum(),
            created: self.created.cells - cc0,
            merged: self.merges - merges0,
            melted: self.melted.cells - mc0,
            t_end: self.t,
            accepted: step_stats.accepted,
            rejected: step_stats.rejected,
            cells: self.cells.len(),
            export: self
                .export
                .iter()
                .map(|e| (e.ice_area_m2, e.volume_m3))
                .collect(),
        });
        Ok(())
    }

    /// Run to the end, calling every callback before the first step and after each full step.
    pub fn run(&mut self, callbacks: &mut [&mut dyn Callback]) -> Result<()> {
        self.run_with(callbacks, &mut |_| Ok(false))
    }

    /// [`Simulation::run`], with `after` called after each full step's watchdog and
    /// callbacks: it may stop the run early by returning `true`.
    pub fn run_with(
        &mut self,
        callbacks: &mut [&mut dyn Callback],
        after: &mut dyn FnMut(&Simulation) -> Result<bool>,
    ) -> Result<()> {
        for c in callbacks.iter_mut() {
            c.call(self)?;
        }
        while !self.finished() {
            self.full_step()?;
            self.watchdog()?;
            for c in callbacks.iter_mut() {
                c.call(self)?;
            }
            if after(self)? {
                break;
            }
        }
        Ok(())
    }

    /// The present state as an output record.
    pub fn snapshot(&self) -> Snapshot {
        let c = &self.cells;
        let (lat, lon): (Vec<f64>, Vec<f64>) = (0..c.len())
            .map(|i| self.dynamics.projection.to_latlon(c.x[i], c.y[i]))
            .unzip();
        Snapshot {
            time_s: self.t,
            ids: c.id.clone(),
            x: c.x.clone(),
            y: c.y.clone(),
            lat,
            lon,
            u: c.u.clone(),
            v: c.v.clone(),
            h: c.h.clone(),
            a: c.conc.clone(),
            area: c.area.clone(),
            origin: if self.cfg.tracing.regions.is_empty() {
                vec![]
            } else {
                c.origin.clone()
            },
        }
    }
}
