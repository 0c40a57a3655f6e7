//! The user-facing [`Simulation`]: the full-step sequence of SPEC §8.4 (neighbour rebuild,
//! RKF45 integration, smoothing, outputs), callbacks run after every full step, and
//! [`run_to_dir`], which runs a configuration and writes `config.toml`, `trajectories.nc` and
//! `run.json` into an output directory.

pub mod checkpoint;

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde_json::json;

use crate::cells::Cells;
use crate::config::IceSmoothing;
use crate::config::{Config, format_time};
use crate::dynamics::{CellSystem, Dynamics, shepard_at};
use crate::geo::domain;
use crate::integrate::{IntegrateError, Integrator, OdeSystem, StepOptions, StepStats};
use crate::io::trajectories::{Snapshot, TrajectoryMeta, TrajectoryWriter};
use crate::io::{write_atomic, write_json};
use crate::scenario;
use crate::sph::{Gaussian, Include, Kernel, NeighbourLists, Points, interpolate};

/// Sub-step counts of one full step.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FullStepInfo {
    /// Time at the end of the full step, s since start.
    pub t_end: f64,
    /// Accepted sub-steps.
    pub accepted: u64,
    /// Rejected sub-steps.
    pub rejected: u64,
    /// Cells at the end of the full step, after smoothing and export.
    pub cells: usize,
    /// Cumulative export through each open boundary at the end of the step: (ice area m²,
    /// volume m³), in the order of `Simulation::export`.
    pub export: Vec<(f64, f64)>,
    /// The step's own volume budget (`worst_step_residual` is this step's residual).
    pub budget: VolumeBudget,
    /// Ice area Σ a·A at the end of the step, m².
    pub ice_area_m2: f64,
    /// Ice volume Σ a·h at the end of the step, m³.
    pub volume_m3: f64,
    /// Cell area Σ a at the end of the step, m².
    pub cell_area_m2: f64,
    /// Cells created, merged away (one per merged pair) and removed as ice-free in this step.
    pub created: usize,
    /// See `created`.
    pub merged: usize,
    /// See `created`.
    pub melted: usize,
}

/// The ice volume budget of a run, m³: every change of Σ a·h by its process. The sources, the
/// h ≥ 0 clip, export, melt removal and creation are counted where they happen; smoothing,
/// merging and the area reset are measured as the change across their step.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VolumeBudget {
    /// Thermodynamic sources Σ a·S_h·δt.
    pub sources_m3: f64,
    /// Volume added by clipping h at 0 (melt beyond the ice there was).
    pub clipping_m3: f64,
    /// Change by the h smoothing (Shepard: not exactly conserving).
    pub smoothing_m3: f64,
    /// Export through open boundaries (negative).
    pub export_m3: f64,
    /// Ice-free cells removed (negative).
    pub melted_m3: f64,
    /// Change by merging (0 for the conserving rule).
    pub merging_m3: f64,
    /// New cells.
    pub created_m3: f64,
    /// Change by the Voronoi area reset (0 for the conserving reset).
    pub area_reset_m3: f64,
    /// Largest relative mismatch, over the full steps, between the volume change of the
    /// integration (or of the creation step) and its counted terms.
    pub worst_step_residual: f64,
}

impl VolumeBudget {
    /// Add another budget's terms; the residual is the larger of the two.
    pub fn add(&mut self, o: &VolumeBudget) {
        self.sources_m3 += o.sources_m3;
        self.clipping_m3 += o.clipping_m3;
        self.smoothing_m3 += o.smoothing_m3;
        self.export_m3 += o.export_m3;
        self.melted_m3 += o.melted_m3;
        self.merging_m3 += o.merging_m3;
        self.created_m3 += o.created_m3;
        self.area_reset_m3 += o.area_reset_m3;
        self.worst_step_residual = self.worst_step_residual.max(o.worst_step_residual);
    }

    /// The sum of all terms: the volume change they account for, m³.
    pub fn total_m3(&self) -> f64 {
        self.sources_m3
            + self.clipping_m3
            + self.smoothing_m3
            + self.export_m3
            + self.melted_m3
            + self.merging_m3
            + self.created_m3
            + self.area_reset_m3
    }
}

/// Ice that left the domain through one open boundary.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Export {
    /// Boundary name.
    pub name: String,
    /// Cells removed.
    pub cells: usize,
    /// Ice area Σ a·A, m².
    pub ice_area_m2: f64,
    /// Ice volume Σ a·h, m³.
    pub volume_m3: f64,
}

/// [`IceSmoothing::Conserving`] of the cells' h and A: every pair (i, j) of cells in either's
/// neighbour list exchanges a_i a_j W_ij (f_j − f_i)/max(D_i, D_j) of a·f, with D_i = a_i W(0)
/// + Σ a_j W_ij over the pairs of i. Jacobi: from the fields before smoothing.
pub fn conserving_smooth(
    kern: &Gaussian,
    nl: &NeighbourLists,
    pts: &Points,
) -> (Vec<f64>, Vec<f64>) {
    let n = pts.n_cells;
    let mut pairs: Vec<(u32, u32)> = (0..n)
        .flat_map(|i| {
            nl.of(i).iter().filter_map(move |&j| {
                let (a, b) = (i as u32, j);
                ((b as usize) < n && a != b).then(|| (a.min(b), a.max(b)))
            })
        })
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    let w: Vec<f64> = pairs
        .iter()
        .map(|&(i, j)| {
            let (i, j) = (i as usize, j as usize);
            let (dx, dy) = (pts.x[i] - pts.x[j], pts.y[i] - pts.y[j]);
            kern.w(dx * dx + dy * dy)
        })
        .collect();
    let mut d: Vec<f64> = (0..n).map(|i| pts.area[i] * kern.w(0.0)).collect();
    for (&(i, j), &wij) in pairs.iter().zip(&w) {
        d[i as usize] += pts.area[j as usize] * wij;
        d[j as usize] += pts.area[i as usize] * wij;
    }
    let mut vol_h: Vec<f64> = (0..n).map(|i| pts.area[i] * pts.h[i]).collect();
    let mut vol_a: Vec<f64> = (0..n).map(|i| pts.area[i] * pts.conc[i]).collect();
    for (&(i, j), &wij) in pairs.iter().zip(&w) {
        let (i, j) = (i as usize, j as usize);
        let s = pts.area[i] * pts.area[j] * wij / d[i].max(d[j]);
        let fh = s * (pts.h[j] - pts.h[i]);
        let fa = s * (pts.conc[j] - pts.conc[i]);
        vol_h[i] += fh;
        vol_h[j] -= fh;
        vol_a[i] += fa;
        vol_a[j] -= fa;
    }
    (
        (0..n).map(|i| vol_h[i] / pts.area[i]).collect(),
        (0..n).map(|i| vol_a[i] / pts.area[i]).collect(),
    )
}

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
    pub fn new(mut cfg: Config) -> Result<Simulation> {
        let init = scenario::build(&cfg)?;
        let assimilation = crate::assimilate::Assimilation::from_config(&cfg)?;
        if let Some(a) = &assimilation {
            // the resolved configuration records the split
            cfg.assimilate.withheld_ids = Some(a.split.withheld.clone());
        }
        let t = &cfg.time;
        let rk = Integrator::new(
            t.integrator,
            StepOptions {
                h_initial: t.initial_substep_s,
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
        (self.duration / self.cfg.time.full_step_s - 1e-9).ceil() as usize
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

    /// One full step (SPEC §8.4): rebuild neighbours at the start of a day, integrate over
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
        let integrated = {
            let mut sys = CellSystem::new(
                &self.dynamics,
                &mut self.cells,
                &self.neighbours,
                &mut sources,
            );
            sys.nudge = &self.nudge;
            self.rk
                .integrate(
                    &mut sys,
                    t0,
                    t0 + dt,
                    &mut self.y,
                    &self.tol,
                    &mut step_stats,
                )
                .map_err(|e| {
                    let at = match &e {
                        IntegrateError::StepSizeUnderflow { component, .. } => {
                            let i = component / 4;
                            let what = ["x", "y", "u", "v"][component % 4];
                            format!("; the worst error is in {what} of {}", self.cell_report(t0, i))
                        }
                        _ => String::new(),
                    };
                    anyhow::Error::new(e).context(format!(
                        "the {:?} integrator failed in the full step starting at {} s (day {:.2}){at}",
                        self.cfg.time.integrator,
                        t0,
                        t0 / crate::config::DAY_S
                    ))
                })
        };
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

    /// A diagnostic of cell `i` at time `t` (s since the start) in its present state: id,
    /// position, velocity, ice, every momentum term (N/m²) and its nearest neighbours.
    pub fn cell_report(&self, t: f64, i: usize) -> String {
        let mut y = vec![];
        self.cells.pack(&mut y);
        let mut pts = Points::default();
        self.dynamics.points(&self.cells, &y, &mut pts);
        let c = &self.cells;
        let (lat, lon) = self.dynamics.projection.to_latlon(c.x[i], c.y[i]);
        let when = crate::config::format_time(
            self.cfg.start() + chrono::Duration::milliseconds((t * 1e3).round() as i64),
        );
        let nb = self.neighbours.of(i);
        let tm = (!nb.is_empty()).then(|| self.dynamics.terms(t, i, nb, &pts));
        let v = |f: [f64; 2]| format!("({:.3e}, {:.3e})", f[0], f[1]);
        let forces = tm.map_or("no neighbour list".into(), |tm| {
            let m = self.cfg.physics.rho_ice * c.h[i].max(self.cfg.physics.h_min_m);
            let coriolis = [tm.f * c.v[i] * m, -tm.f * c.u[i] * m];
            let nudge = self.nudge.get(i).copied().unwrap_or_default();
            let a = nudge.acceleration([c.u[i], c.v[i]]);
            let nudging = [m * a[0], m * a[1]];
            let terms = [
                ("air", tm.air),
                ("water", tm.water),
                ("stress divergence", tm.stress_div),
                ("coast", tm.coast),
                ("Coriolis", coriolis),
                ("nudging", nudging),
            ];
            let largest = terms
                .iter()
                .max_by(|a, b| a.1[0].hypot(a.1[1]).total_cmp(&b.1[0].hypot(b.1[1])))
                .map_or("", |t| t.0);
            let assim = if self.assimilation.is_some() {
                format!(
                    ", nudging {} (assimilation; drift correction {} m/s)",
                    v(nudging),
                    v(nudge.drift)
                )
            } else {
                String::new()
            };
            format!(
                "forces (N/m²): air {}, water {}, stress divergence {}, coast {}, Coriolis {}{assim}; largest term: {largest}",
                v(tm.air),
                v(tm.water),
                v(tm.stress_div),
                v(tm.coast),
                v(coriolis)
            )
        });
        let near: Vec<String> = nb
            .iter()
            .skip(1)
            .take(6)
            .map(|&k| {
                let k = k as usize;
                let d = (pts.x[k] - pts.x[i]).hypot(pts.y[k] - pts.y[i]) / 1e3;
                if k < pts.n_cells {
                    format!("cell {} at {d:.1} km (h {:.2} m)", c.id[k], pts.h[k])
                } else {
                    format!("coastal point at {d:.1} km")
                }
            })
            .collect();
        format!(
            "cell {} at {when} (day {:.2}): ({:.0} m, {:.0} m) = {lat:.2}°N {lon:.2}°E, u = ({:.3}, {:.3}) m/s, h = {:.3} m, A = {:.3}, area = {:.0} km²; {forces}; nearest: {}",
            c.id[i],
            t / crate::config::DAY_S,
            c.x[i],
            c.y[i],
            c.u[i],
            c.v[i],
            c.h[i],
            c.conc[i],
            c.area[i] / 1e6,
            near.join(", ")
        )
    }

    /// The watchdog (issue 10): after a full step, fail with a [`Simulation::cell_report`] of
    /// the culprit on a non-finite value, a cell faster than `watchdog.max_speed_ms`, or an
    /// accepted sub-step in the step shorter than `watchdog.min_substep_s`.
    pub fn watchdog(&self) -> Result<()> {
        let w = &self.cfg.watchdog;
        let c = &self.cells;
        for i in 0..c.len() {
            let vals = [c.x[i], c.y[i], c.u[i], c.v[i], c.h[i], c.conc[i], c.area[i]];
            if let Some(k) = vals.iter().position(|v| !v.is_finite()) {
                let name = ["x", "y", "u", "v", "h", "A", "area"][k];
                bail!(
                    "watchdog: {name} is not finite; {}",
                    self.cell_report(self.t, i)
                );
            }
        }
        let fastest =
            (0..c.len()).max_by(|&a, &b| c.u[a].hypot(c.v[a]).total_cmp(&c.u[b].hypot(c.v[b])));
        if let Some(i) = fastest {
            let speed = c.u[i].hypot(c.v[i]);
            if speed > w.max_speed_ms {
                bail!(
                    "watchdog: speed {speed:.3} m/s is above watchdog.max_speed_ms = {}; {}",
                    w.max_speed_ms,
                    self.cell_report(self.t, i)
                );
            }
        }
        let min_sub = w.min_substep_s.expect("resolved");
        let last = self.steps.last().map_or(0, |s| s.accepted as usize);
        let sub = &self.stats.substeps;
        let shortest = sub[sub.len().saturating_sub(last)..]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if shortest < min_sub {
            let at = fastest.map_or(String::new(), |i| {
                format!("; the fastest cell is {}", self.cell_report(self.t, i))
            });
            bail!(
                "watchdog: an accepted sub-step of {shortest:.3e} s in the full step to day {:.2} is below watchdog.min_substep_s = {min_sub} s{at}",
                self.t / crate::config::DAY_S
            );
        }
        Ok(())
    }

    /// Remove the cells that have left the domain polygon, booking their ice as export through
    /// the nearest open boundary (SPEC §9). Neighbour lists are rebuilt when any cell goes.
    pub fn remove_exported(&mut self) {
        let basin = &self.dynamics.basin;
        if basin.polygon.is_empty() {
            return;
        }
        let c = &self.cells;
        let keep: Vec<bool> = (0..c.len())
            .map(|i| basin.contains(c.x[i], c.y[i]))
            .collect();
        if keep.iter().all(|&k| k) {
            return;
        }
        for i in (0..c.len()).filter(|&i| !keep[i]) {
            let (x, y) = (c.x[i], c.y[i]);
            let dist = |o: &crate::geo::OpenEdge| {
                let (ex, ey) = (o.b[0] - o.a[0], o.b[1] - o.a[1]);
                let s =
                    (((x - o.a[0]) * ex + (y - o.a[1]) * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
                (x - o.a[0] - s * ex).hypot(y - o.a[1] - s * ey)
            };
            let name = basin
                .open
                .iter()
                .min_by(|a, b| dist(a).total_cmp(&dist(b)))
                .map_or("closed boundary (lost)".to_string(), |o| o.name.clone());
            let e = match self.export.iter_mut().position(|e| e.name == name) {
                Some(k) => &mut self.export[k],
                None => {
                    self.export.push(Export {
                        name,
                        cells: 0,
                        ice_area_m2: 0.0,
                        volume_m3: 0.0,
                    });
                    self.export.last_mut().expect("just pushed")
                }
            };
            e.cells += 1;
            e.ice_area_m2 += c.area[i] * c.conc[i];
            e.volume_m3 += c.area[i] * c.h[i];
        }
        self.drop_cells(&keep);
    }

    /// Remove the cells that have lost their ice: h ≤ `cells.remove_h_m` or A ≤
    /// `cells.remove_a` (SPEC §9). What ice they still held is booked in `melted`.
    pub fn remove_ice_free(&mut self) {
        let (hm, am) = (self.cfg.cells.remove_h_m, self.cfg.cells.remove_a);
        let c = &self.cells;
        let keep: Vec<bool> = (0..c.len())
            .map(|i| c.h[i] > hm && c.conc[i] > am)
            .collect();
        if keep.iter().all(|&k| k) {
            return;
        }
        for i in (0..c.len()).filter(|&i| !keep[i]) {
            self.melted.cells += 1;
            self.melted.ice_area_m2 += c.area[i] * c.conc[i];
            self.melted.volume_m3 += c.area[i] * c.h[i];
        }
        self.drop_cells(&keep);
    }

    /// Merge the pairs of cells closer than `domain.merge_distance_m` (SPEC §9,
    /// [`crate::cells::merge_close`]), when `cells.merge` is on.
    pub fn merge_close(&mut self) {
        if !self.cfg.cells.merge {
            return;
        }
        let dist = self.cfg.domain.merge_distance_m.expect("resolved");
        let (merged, keep) =
            crate::cells::merge_close(&mut self.cells, dist, self.cfg.cells.merge_rule);
        if !merged.is_empty() {
            self.merges += merged.len();
            self.drop_cells(&keep);
        }
    }

    /// Make new cells (SPEC §9) where open water freezes: at the initial lattice sites farther
    /// than `cells.create_distance_m` from every cell and coastal point, when the
    /// thermodynamics' open-water growth f(0) is positive. A new cell has h = `cells.h_new_m`,
    /// A = `cells.a_new`, area Δx², and the Shepard SPH velocity of the cells around it.
    pub fn create_cells(&mut self) {
        if !self.cfg.cells.create {
            return;
        }
        let Some(f0) = self.dynamics.thermo.open_water_growth(self.t) else {
            return;
        };
        if f0 <= 0.0 || self.sites.is_empty() {
            return;
        }
        let dist = self.cfg.cells.create_distance_m.expect("resolved");
        let basin = &self.dynamics.basin;
        let (mut gx, mut gy) = (self.cells.x.clone(), self.cells.y.clone());
        gx.extend_from_slice(&basin.coast_x);
        gy.extend_from_slice(&basin.coast_y);
        let near = crate::sph::NearestPoint::new(&gx, &gy);
        let new: Vec<[f64; 2]> = self
            .sites
            .iter()
            .filter(|p| {
                near.nearest(p[0], p[1])
                    .is_none_or(|(_, r2)| r2 > dist * dist)
            })
            .copied()
            .collect();
        if new.is_empty() {
            return;
        }
        let made = self.created.cells;
        let l = self.cfg.sph.length_scale_m.expect("resolved");
        let kern = Gaussian::new(self.cfg.sph.kernel, l);
        let dx = self.cfg.grid.dx_m;
        let (h, a) = (self.cfg.cells.h_new_m, self.cfg.cells.a_new);
        let max_density = self.cfg.cells.create_max_density;
        let coast_a = self.cfg.domain.coast_area_m2.expect("resolved");
        let kw = |p: [f64; 2], x: f64, y: f64| {
            let r2 = (x - p[0]).powi(2) + (y - p[1]).powi(2);
            (r2 < 9.0 * l * l).then(|| crate::sph::Kernel::w(&kern, r2))
        };
        // the SPH number density of cells (each counted as Δx²) and coastal points (as their
        // area) at each site, before any new cell: about 1 on the initial lattice, so a gap in
        // a pack of the initial density scores high and a cleared or thinned region low
        let c = &self.cells;
        let density = |p: [f64; 2]| {
            let cells: f64 = (0..c.len())
                .filter_map(|j| kw(p, c.x[j], c.y[j]).map(|w| dx * dx * w))
                .sum();
            let coast: f64 = (basin.coast_x.iter().zip(&basin.coast_y))
                .filter_map(|(&x, &y)| kw(p, x, y).map(|w| coast_a * w))
                .sum();
            cells + coast
        };
        let new: Vec<[f64; 2]> = new
            .into_iter()
            .filter(|&p| density(p) <= max_density)
            .collect();
        for p in new {
            // Shepard-normalised SPH velocity of the cells within 3L
            let c = &self.cells;
            let (mut su, mut sv, mut sw) = (0.0, 0.0, 0.0);
            for j in 0..c.len() {
                if let Some(w) = kw(p, c.x[j], c.y[j]) {
                    let w = c.area[j] * w;
                    (su, sv, sw) = (su + w * c.u[j], sv + w * c.v[j], sw + w);
                }
            }
            let (u, v) = if sw > 0.0 {
                (su / sw, sv / sw)
            } else {
                (0.0, 0.0)
            };
            self.cells.push(crate::cells::NewCell {
                x: p[0],
                y: p[1],
                u,
                v,
                conc: a,
                h,
                area: dx * dx,
            });
            let last = self.cells.len() - 1;
            self.cells.origin[last] = crate::cells::Origin {
                time_s: self.t,
                xy: p,
                mix: crate::cells::tag(&self.regions, p[0], p[1]),
            };
            self.created.cells += 1;
            self.created.ice_area_m2 += dx * dx * a;
            self.created.volume_m3 += dx * dx * h;
        }
        if self.created.cells > made {
            self.rebuild_neighbours();
        }
    }

    /// Voronoi areas of all generators, the cells then the coastal points (SPEC §8.5): each
    /// polygon clipped to the domain polygon and capped at 2Δx².
    pub fn voronoi_areas(&self) -> Vec<f64> {
        let b = &self.dynamics.basin;
        let mut pts: Vec<[f64; 2]> = (0..self.cells.len())
            .map(|i| [self.cells.x[i], self.cells.y[i]])
            .collect();
        pts.extend((0..b.n_coast()).map(|k| [b.coast_x[k], b.coast_y[k]]));
        let dx = self.cfg.grid.dx_m;
        crate::cells::voronoi::voronoi_areas(&pts, &b.polygon, 2.0 * dx * dx)
    }

    /// Reset the cell areas to their Voronoi areas when `cells.areas` asks for it, rescaling h
    /// and A for `voronoi-conserving`.
    pub fn reset_areas(&mut self) {
        use crate::config::AreaUpdate;
        let mode = self.cfg.cells.areas;
        if mode == AreaUpdate::Divergence || self.cells.is_empty() {
            return;
        }
        let areas = self.voronoi_areas();
        let c = &mut self.cells;
        for (i, &a) in areas.iter().take(c.len()).enumerate() {
            if a <= 0.0 {
                continue;
            }
            if mode == AreaUpdate::VoronoiConserving {
                let r = c.area[i] / a;
                c.h[i] *= r;
                c.conc[i] = (c.conc[i] * r).min(1.0);
            }
            c.area[i] = a;
        }
    }

    /// Drop the cells with `keep[i]` false and rebuild the neighbour lists.
    fn drop_cells(&mut self, keep: &[bool]) {
        self.cells.retain(keep);
        self.rebuild_neighbours();
    }

    /// Number of cells on land (they crossed the coastline; should stay 0).
    pub fn cells_on_land(&self) -> usize {
        let c = &self.cells;
        (0..c.len())
            .filter(|&i| self.dynamics.basin.is_land(c.x[i], c.y[i]))
            .count()
    }

    /// Velocity smoothing (L_smth, coastal points included, eq 2) and h, A smoothing (L_smth,
    /// Shepard-normalised, coastal points excluded), all from the pre-smoothing fields.
    pub fn smooth(&mut self) {
        let sph = &self.cfg.sph;
        if !(sph.smooth_velocity || sph.smooth_ice) {
            return;
        }
        let pts = self.points();
        let kern = Gaussian::new(sph.kernel, self.cfg.smoothing_length());
        let nl = &self.neighbours;
        let shepard = sph.shepard;
        let rule = sph.ice_smoothing;
        let new: Vec<[f64; 4]> = (0..self.cells.len())
            .into_par_iter()
            .map(|i| {
                let nb = nl.of(i);
                let q = [pts.x[i], pts.y[i]];
                let vel = |f: &[f64]| {
                    let (s, w) = interpolate(&kern, q, nb, &pts, f, Include::All);
                    if shepard && w > 0.0 { s / w } else { s }
                };
                let ice = |f: &[f64]| match rule {
                    IceSmoothing::Shepard => shepard_at(&kern, i, nb, &pts, f, Include::CellsOnly),
                    IceSmoothing::Literal => {
                        interpolate(&kern, q, nb, &pts, f, Include::CellsOnly).0
                    }
                    IceSmoothing::Conserving => f[i],
                };
                [vel(&pts.u), vel(&pts.v), ice(&pts.h), ice(&pts.conc)]
            })
            .collect();
        let conserving = (sph.smooth_ice && rule == IceSmoothing::Conserving)
            .then(|| conserving_smooth(&kern, nl, &pts));
        for (i, s) in new.into_iter().enumerate() {
            if sph.smooth_velocity {
                self.cells.u[i] = s[0];
                self.cells.v[i] = s[1];
            }
            if sph.smooth_ice {
                let (h, a) = match &conserving {
                    Some((h, a)) => (h[i], a[i]),
                    None => (s[2], s[3]),
                };
                self.cells.h[i] = h;
                self.cells.conc[i] = a.clamp(0.0, 1.0);
            }
        }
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

    /// Number of cells outside the domain polygon.
    pub fn cells_outside(&self) -> usize {
        let c = &self.cells;
        (0..c.len())
            .filter(|&i| !self.dynamics.basin.contains(c.x[i], c.y[i]))
            .count()
    }
}

/// Collects a trajectory record after every full step.
pub struct TrajectoryOutput {
    /// The writer.
    pub writer: TrajectoryWriter,
}

impl Callback for TrajectoryOutput {
    fn call(&mut self, sim: &Simulation) -> Result<()> {
        self.writer.push(sim.snapshot())
    }
}

/// Cumulative export through each open boundary after every full step: day, then per
/// boundary the ice area (km²) and volume (km³).
fn export_series(sim: &Simulation) -> serde_json::Value {
    let mut per = serde_json::Map::new();
    for (k, e) in sim.export.iter().enumerate() {
        let get = |f: fn(&(f64, f64)) -> f64| -> Vec<f64> {
            sim.steps
                .iter()
                .map(|s| s.export.get(k).map_or(0.0, f))
                .collect()
        };
        per.insert(
            e.name.clone(),
            json!({
                "ice_area_km2": get(|p| p.0 / 1e6),
                "volume_km3": get(|p| p.1 / 1e9),
            }),
        );
    }
    json!({
        "day": sim.steps.iter().map(|s| s.t_end / crate::config::DAY_S).collect::<Vec<_>>(),
        "boundaries": per,
    })
}

/// The per-full-step budget table `budget.csv` (issue 5): one row per full step with the ice
/// area, volume and mean thickness (volume / cell area) at its end, the cells created, merged
/// and removed as ice-free in it, the ice area and volume exported through each open boundary
/// in it, and every term of its volume change. `closure` is ΔV minus the sum of the terms,
/// relative to V; `residual` is the step's check of its counted terms against the changes
/// they caused (see [`VolumeBudget::worst_step_residual`]).
pub fn budget_csv(sim: &Simulation, volume_start: f64) -> String {
    use std::fmt::Write;
    let mut s = String::from(
        "day,time,cells,cell_area_km2,ice_area_km2,volume_km3,mean_thickness_m,created,merged,melted",
    );
    for e in &sim.export {
        let n = e.name.replace(' ', "_");
        write!(s, ",export_area_km2_{n},export_volume_km3_{n}").unwrap();
    }
    s.push_str(
        ",growth_km3,clipping_km3,smoothing_km3,export_km3,melted_km3,merging_km3,created_km3,area_reset_km3,closure,residual\n",
    );
    let start = sim.cfg.start();
    let (mut v_prev, mut e_prev) = (volume_start, vec![(0.0, 0.0); sim.export.len()]);
    for st in &sim.steps {
        let b = &st.budget;
        let when = start + chrono::Duration::milliseconds((st.t_end * 1e3).round() as i64);
        write!(
            s,
            "{:.2},{},{},{:.3},{:.3},{:.6},{:.4},{},{},{}",
            st.t_end / crate::config::DAY_S,
            crate::config::format_time(when),
            st.cells,
            st.cell_area_m2 / 1e6,
            st.ice_area_m2 / 1e6,
            st.volume_m3 / 1e9,
            st.volume_m3 / st.cell_area_m2.max(1.0),
            st.created,
            st.merged,
            st.melted
        )
        .unwrap();
        for (k, e) in st.export.iter().enumerate() {
            let p = e_prev.get(k).copied().unwrap_or((0.0, 0.0));
            write!(s, ",{:.3},{:.6}", (e.0 - p.0) / 1e6, (e.1 - p.1) / 1e9).unwrap();
        }
        e_prev.clone_from(&st.export);
        let closure = (st.volume_m3 - v_prev - b.total_m3()) / v_prev.max(1.0);
        v_prev = st.volume_m3;
        let km3 = |v: f64| v / 1e9;
        writeln!(
            s,
            ",{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.2e},{:.2e}",
            km3(b.sources_m3),
            km3(b.clipping_m3),
            km3(b.smoothing_m3),
            km3(b.export_m3),
            km3(b.melted_m3),
            km3(b.merging_m3),
            km3(b.created_m3),
            km3(b.area_reset_m3),
            closure,
            b.worst_step_residual
        )
        .unwrap();
    }
    s
}

/// Model year by model year (365.25-day spans from the start; the last may be partial): the
/// range of the cell count, the ice area (winter maximum, summer minimum), the mean thickness
/// (volume / cell area), and the ice area and volume exported through each open boundary.
pub fn yearly(sim: &Simulation) -> serde_json::Value {
    let year_s = 365.25 * crate::config::DAY_S;
    let mut out = vec![];
    let mut k0 = 0;
    let mut prev_export = vec![(0.0, 0.0); sim.export.len()];
    while k0 < sim.steps.len() {
        let y = (sim.steps[k0].t_end / year_s - 1e-9).floor();
        let k1 = sim.steps[k0..]
            .iter()
            .position(|s| (s.t_end / year_s - 1e-9).floor() > y)
            .map_or(sim.steps.len(), |p| k0 + p);
        let span = &sim.steps[k0..k1];
        let range = |f: &dyn Fn(&FullStepInfo) -> f64| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            let (mut tlo, mut thi) = (0.0, 0.0);
            for s in span {
                let v = f(s);
                if v < lo {
                    (lo, tlo) = (v, s.t_end);
                }
                if v > hi {
                    (hi, thi) = (v, s.t_end);
                }
            }
            let day = |t: f64| t / crate::config::DAY_S;
            json!({"min": lo, "min_day": day(tlo), "max": hi, "max_day": day(thi)})
        };
        let last = &span[span.len() - 1];
        let mut export = serde_json::Map::new();
        for (b, e) in sim.export.iter().enumerate() {
            let now = last.export.get(b).copied().unwrap_or((0.0, 0.0));
            export.insert(
                e.name.clone(),
                json!({
                    "ice_area_km2": (now.0 - prev_export[b].0) / 1e6,
                    "volume_km3": (now.1 - prev_export[b].1) / 1e9,
                }),
            );
            prev_export[b] = now;
        }
        out.push(json!({
            "year": y as i64 + 1,
            "to_day": last.t_end / crate::config::DAY_S,
            "cells": range(&|s| s.cells as f64),
            "ice_area_km2": range(&|s| s.ice_area_m2 / 1e6),
            "volume_km3": range(&|s| s.volume_m3 / 1e9),
            "mean_thickness_m": range(&|s| s.volume_m3 / s.cell_area_m2.max(1.0)),
            "export": export,
        }));
        k0 = k1;
    }
    serde_json::Value::Array(out)
}

/// Summary of a finished run (the content of `run.json`).
pub fn summary(
    sim: &Simulation,
    wall_s: f64,
    cells_start: usize,
    volume_start: f64,
) -> serde_json::Value {
    let (mn, md, mx) = sim.stats.min_median_max().unwrap_or((0.0, 0.0, 0.0));
    let mut per: Vec<u64> = sim.steps.iter().map(|s| s.accepted).collect();
    per.sort_unstable();
    let per_stats = if per.is_empty() {
        json!(null)
    } else {
        json!({"min": per[0], "median": per[per.len() / 2], "max": per[per.len() - 1]})
    };
    json!({
        "scenario": sim.cfg.scenario.name,
        "model_days": sim.t / crate::config::DAY_S,
        "full_steps": sim.steps.len(),
        "substeps_accepted": sim.stats.accepted,
        "substeps_rejected": sim.stats.rejected,
        "rhs_evaluations": sim.stats.rhs_evals,
        "substep_s": {"min": mn, "median": md, "max": mx},
        "accepted_substeps_per_full_step": per_stats,
        "step_limited_by": crate::dynamics::COMPONENT_CLASSES
            .iter()
            .enumerate()
            .map(|(c, name)| (name.to_string(), json!(sim.stats.limiting.get(c).copied().unwrap_or(0))))
            .collect::<serde_json::Map<_, _>>(),
        "cells_start": cells_start,
        "cells_end": sim.cells.len(),
        "export_series": export_series(sim),
        "years": yearly(sim),
        "cell_count": {
            "day": sim.steps.iter().map(|s| s.t_end / crate::config::DAY_S).collect::<Vec<_>>(),
            "cells": sim.steps.iter().map(|s| s.cells).collect::<Vec<_>>(),
        },
        "cells_outside_domain_end": sim.cells_outside(),
        "cells_on_land_end": sim.cells_on_land(),
        "export": sim.export,
        "melted": sim.melted,
        "merges": sim.merges,
        "volume_budget": sim.budget,
        "created": sim.created,
        "ice_volume_start_m3": volume_start,
        "ice_volume_end_m3": sim.cells.volume(),
        "wall_seconds": wall_s,
        "threads": rayon::current_num_threads(),
        "sphice_version": crate::VERSION,
        "assimilation": sim.assimilation.as_ref().map(|a| a.summary()),
    })
}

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
    /// Write a checkpoint into the output directory every this many model seconds (the last
    /// two are kept).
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

/// Run a configuration and write `config.toml`, `trajectories.nc`, `budget.csv` and `run.json`
/// into `out`. `history` is recorded in the NetCDF file (the command line). Returns the run
/// summary.
pub fn run_to_dir(
    cfg: Config,
    out: &Path,
    history: &str,
    callbacks: &mut [&mut dyn Callback],
) -> Result<serde_json::Value> {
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
) -> Result<serde_json::Value> {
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
    write_atomic(&out.join("config.toml"), sim.cfg.to_toml()?.as_bytes())?;
    let split_path = out.join("assimilation.json");
    match &sim.assimilation {
        Some(a) => write_json(&split_path, &serde_json::to_value(&a.split)?)?,
        None if split_path.exists() => std::fs::remove_file(&split_path)
            .with_context(|| format!("cannot remove {}", split_path.display()))?,
        None => {}
    }
    let basin = &sim.dynamics.basin;
    if basin.n_coast() > 0 {
        let proj = &sim.dynamics.projection;
        write_atomic(
            &out.join("coast.csv"),
            domain::coast_csv(basin, proj).as_bytes(),
        )?;
        let gj = domain::domain_geojson(basin, proj, &sim.cfg.domain.coastline);
        write_atomic(&out.join("domain.geojson"), gj.to_string().as_bytes())?;
    }
    let meta = TrajectoryMeta {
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
    };
    let mut traj = TrajectoryOutput {
        writer: TrajectoryWriter::new(meta),
    };
    let write_traj = sim.cfg.output.trajectories;
    let crash_meta = traj.writer.meta().clone();
    let mut interrupted: Option<std::path::PathBuf> = None;
    let outcome = {
        let mut all: Vec<&mut dyn Callback> = Vec::with_capacity(callbacks.len() + 1);
        if write_traj {
            all.push(&mut traj);
        }
        for c in callbacks.iter_mut() {
            all.push(&mut **c);
        }
        let every = opts.checkpoint_every_s;
        let next = |t: f64, dt: f64| ((t / dt + 1e-9).floor() + 1.0) * dt;
        let mut next_ck = every.map(|dt| next(sim.t, dt));
        sim.run_with(&mut all, &mut |sim| {
            if sim.finished() {
                return Ok(false);
            }
            if let (Some(dt), Some(due)) = (every, next_ck)
                && sim.t >= due - 1e-6
            {
                let path = out.join(checkpoint::Checkpoint::file_name(sim.t));
                sim.checkpoint(cells_start, volume_start)?.write(&path)?;
                checkpoint::prune(out, 2)?;
                next_ck = Some(next(sim.t, dt));
            }
            let stop = opts
                .stop
                .as_ref()
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst));
            if stop {
                let path = out.join(checkpoint::Checkpoint::file_name(sim.t));
                sim.checkpoint(cells_start, volume_start)?.write(&path)?;
                interrupted = Some(path);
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
    if write_traj {
        traj.writer.write(&out.join("trajectories.nc"))?;
    }
    // budget.csv and run.json, with the run's status
    let write_summary = |sim: &Simulation, status: &str, resume: Option<String>| {
        let mut s = summary(sim, wall.elapsed().as_secs_f64(), cells_start, volume_start);
        s["status"] = json!(status);
        if let Some(r) = resume {
            s["resume"] = json!(r);
        }
        write_atomic(
            &out.join("budget.csv"),
            budget_csv(sim, volume_start).as_bytes(),
        )?;
        write_json(&out.join("run.json"), &s)?;
        anyhow::Ok(s)
    };
    if let Some(checkpoint) = interrupted {
        write_summary(
            &sim,
            "interrupted",
            Some(format!("sphice run --restart {}", checkpoint.display())),
        )?;
        return Err(Interrupted {
            day: sim.t / crate::config::DAY_S,
            checkpoint,
            out: out.to_path_buf(),
        }
        .into());
    }
    if let Some(spacing) = sim.cfg.output.grid_spacing_m {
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
        )?;
    }
    let s = write_summary(&sim, "complete", None)?;
    if sim.dynamics.basin.n_coast() > 0 && write_traj {
        crate::plot::plot_domain(
            out,
            &out.join("domain.png"),
            &crate::plot::DomainPlot::default(),
        )?;
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sphice bench` and `cargo bench` timed the rhs of a simulation that had not stepped:
    /// its neighbour lists were empty, so the SPH sums, most of the cost, were left out (the
    /// 25-km Arctic case measured 440 ns per cell against 2–4 µs in the run). The rhs of a
    /// new simulation now equals the one with its lists built.
    #[test]
    fn regression_the_rhs_of_a_new_simulation_had_no_neighbour_sums() {
        let cfg = crate::scenario::box_lattice(8, 0.5).unwrap();
        let (mut fresh, mut built) = (
            Simulation::new(cfg.clone()).unwrap(),
            Simulation::new(cfg).unwrap(),
        );
        built.rebuild_neighbours();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        fresh.evaluate_rhs(&mut a);
        built.evaluate_rhs(&mut b);
        assert_eq!(a, b);
        assert_eq!(fresh.neighbours().len(), fresh.cells.len());
        assert!(fresh.neighbours().of(0).len() > 1);
        // the edge cells feel the stress of the pack's free edge (P_r = P): the sums matter
        assert!(b.chunks(4).any(|d| d[2] != 0.0 || d[3] != 0.0));
    }

    /// A 25-km Arctic run (issue 9) failed inside a full step with a cell's area at infinity,
    /// and its crash state could not be written: the accepted sub-steps had already advanced
    /// h, A and area in place. A failed full step now leaves the cells as they were at its
    /// start.
    #[test]
    fn regression_a_failed_full_step_left_its_cells_half_advanced() {
        let cfg = crate::scenario::load(
            "free-drift",
            &[
                "thermo.sources=\"growth-table\"".into(),
                "time.start=\"2001-01-01\"".into(),
                "time.end=\"2001-01-05\"".into(),
                "time.max_substeps=3".into(),
            ],
        )
        .unwrap();
        let mut sim = Simulation::new(cfg).unwrap();
        let before = sim.cells.clone();
        let e = sim.full_step().unwrap_err();
        assert!(
            format!("{e:#}").contains("failed in the full step"),
            "{e:#}"
        );
        assert!(sim.cells == before, "a failed full step changed the cells");
        assert_eq!(sim.t, 0.0);
    }

    /// Removal at the thresholds of SPEC §9: h ≤ 1e-3 m or A ≤ 1e-3 goes, its remaining ice is
    /// booked as melted, and the rest of the pack (ids, state, origins) is untouched.
    #[test]
    fn ice_free_cells_are_removed_and_booked() {
        let cfg = crate::scenario::load("free-drift", &[]).unwrap();
        let mut sim = Simulation::new(cfg).unwrap();
        let n = sim.cells.len();
        sim.cells.h[3] = 1e-3; // at the threshold: removed
        sim.cells.conc[7] = 5e-4;
        sim.cells.h[8] = 1.1e-3; // just above: kept
        let (area3, area7, h7) = (sim.cells.area[3], sim.cells.area[7], sim.cells.h[7]);
        let v_before = sim.cells.volume();
        let id9 = sim.cells.id[9];
        sim.remove_ice_free();
        assert_eq!(sim.cells.len(), n - 2);
        assert_eq!(sim.cells.origin.len(), n - 2);
        assert!(!sim.cells.id.contains(&3) && !sim.cells.id.contains(&7));
        assert_eq!(sim.cells.id[7], id9, "order kept");
        assert_eq!(sim.melted.cells, 2);
        let melted_v = area3 * 1e-3 + area7 * h7;
        assert!((sim.melted.volume_m3 - melted_v).abs() < 1e-6 * melted_v);
        assert!((v_before - sim.cells.volume() - melted_v).abs() < 1e-9 * v_before);
        // nothing more to remove
        sim.remove_ice_free();
        assert_eq!(sim.melted.cells, 2);
    }

    /// SPEC §8.5 on the Hunke box: interior cells of the regular lattice have Δx², and the
    /// polygons of cells and coastal points tile the closed box exactly.
    #[test]
    fn voronoi_areas_are_the_lattice_spacing_and_tile_the_box() {
        let cfg = crate::scenario::load("box", &[]).unwrap();
        let sim = Simulation::new(cfg).unwrap();
        let a = sim.voronoi_areas();
        let n = sim.cells.len();
        let dx = sim.cfg.grid.dx_m;
        let d = &sim.cfg.domain;
        let (w, h) = (d.xmax_m - d.xmin_m, d.ymax_m - d.ymin_m);
        let sum: f64 = a.iter().sum();
        assert!(
            (sum / (w * h) - 1.0).abs() < 1e-9,
            "sum {sum} against {}",
            w * h
        );
        let mut interior = 0;
        for (i, area) in a.iter().enumerate().take(n) {
            let (x, y) = (sim.cells.x[i], sim.cells.y[i]);
            if x > d.xmin_m + 2.0 * dx
                && x < d.xmax_m - 2.0 * dx
                && y > d.ymin_m + 2.0 * dx
                && y < d.ymax_m - 2.0 * dx
            {
                assert!((area / (dx * dx) - 1.0).abs() < 1e-9, "cell {i}: {area}");
                interior += 1;
            }
        }
        assert!(interior > 500);
    }

    /// The conserving reset keeps volume and ice area while it moves area between cells.
    #[test]
    fn the_conserving_voronoi_reset_keeps_volume() {
        let cfg =
            crate::scenario::load("box", &["cells.areas=\"voronoi-conserving\"".into()]).unwrap();
        let mut sim = Simulation::new(cfg).unwrap();
        // perturb the lattice so the polygons differ from the initial areas
        for i in 0..sim.cells.len() {
            sim.cells.x[i] += 7e3 * ((i * 7919) % 13) as f64 / 13.0 - 3.5e3;
            // next to the walls the coastal points' polygons take up to 44 % of a cell's area:
            // (more with the perturbation): A ≤ 0.4 stays below 1 after rescaling, so no ice area
            // is ridged away
            sim.cells.conc[i] = sim.cells.conc[i].min(0.4);
        }
        let (v0, i0) = (sim.cells.volume(), sim.cells.ice_area());
        sim.reset_areas();
        assert!((sim.cells.volume() / v0 - 1.0).abs() < 1e-12);
        assert!(
            (sim.cells.ice_area() / i0 - 1.0).abs() < 1e-12,
            "{} {}",
            sim.cells.ice_area(),
            i0
        );
        assert!(
            sim.cells
                .area
                .iter()
                .any(|&a| (a / 1.6e9 - 1.0).abs() > 1e-3)
        );
    }

    fn cleared_free_drift(month: &str) -> (Simulation, Vec<[f64; 2]>) {
        let cfg = crate::scenario::load(
            "free-drift",
            &[
                "thermo.sources=\"growth-table\"".into(),
                format!("time.start=\"2001-{month}-01\""),
                format!("time.end=\"2001-{month}-05\""),
            ],
        )
        .unwrap();
        let mut sim = Simulation::new(cfg).unwrap();
        for i in 0..sim.cells.len() {
            sim.cells.u[i] = 0.1;
            sim.cells.v[i] = -0.02;
        }
        // clear a 3 × 3 block in the middle of the 30 × 30 lattice
        let (cx, cy) = (sim.cells.x[15 * 30 + 15], sim.cells.y[15 * 30 + 15]);
        let dx = sim.cfg.grid.dx_m;
        let hole = |x: f64, y: f64| (x - cx).abs() < 1.5 * dx && (y - cy).abs() < 1.5 * dx;
        let c = &sim.cells;
        let cleared: Vec<[f64; 2]> = (0..c.len())
            .filter(|&i| hole(c.x[i], c.y[i]))
            .map(|i| [c.x[i], c.y[i]])
            .collect();
        let keep: Vec<bool> = (0..c.len()).map(|i| !hole(c.x[i], c.y[i])).collect();
        sim.drop_cells(&keep);
        (sim, cleared)
    }

    /// SPEC §9: new cells appear at the lattice sites of a cleared region when open water
    /// freezes (January), with h = 0.1 m, A = 1 and the velocity of the ice around them; none
    /// appear in July, when open water melts.
    #[test]
    fn new_cells_form_in_a_cleared_region_when_open_water_freezes() {
        let (mut sim, cleared) = cleared_free_drift("01");
        assert_eq!(cleared.len(), 9);
        let n = sim.cells.len();
        let v0 = sim.cells.volume();
        sim.create_cells();
        assert_eq!(sim.cells.len(), n + 9);
        assert_eq!(sim.created.cells, 9);
        for k in n..n + 9 {
            let p = [sim.cells.x[k], sim.cells.y[k]];
            assert!(cleared.contains(&p), "new cell at {p:?}");
            assert_eq!((sim.cells.h[k], sim.cells.conc[k]), (0.1, 1.0));
            assert!((sim.cells.u[k] - 0.1).abs() < 1e-12 && (sim.cells.v[k] + 0.02).abs() < 1e-12);
            assert_eq!(sim.cells.id[k], 900 + (k - n) as u64, "fresh ids");
        }
        let added = sim.cells.volume() - v0;
        assert!((added - sim.created.volume_m3).abs() < 1e-6 * added);
        // the sites are now occupied: nothing more forms
        sim.create_cells();
        assert_eq!(sim.created.cells, 9);
        let (mut summer, _) = cleared_free_drift("07");
        summer.create_cells();
        assert_eq!(summer.created.cells, 0);
    }

    /// A gap in a pack of the initial density: one cell of the lattice pushed 0.8Δx aside
    /// leaves its site more than 0.75Δx from every cell, but the cells are as dense as ever
    /// (SPH number density ≈ 0.97), so no cell forms; SPEC §9's distance rule alone
    /// (`create_max_density` ≥ 1.1) makes one. Such gaps drove the creation run-away of the
    /// two-year FNOC run (697 → 1039 cells).
    #[test]
    fn no_new_cell_in_a_gap_of_a_compact_pack() {
        let gap = |max_a: f64| {
            let cfg = crate::scenario::load(
                "free-drift",
                &[
                    "thermo.sources=\"growth-table\"".into(),
                    "time.start=\"2001-01-01\"".into(),
                    "time.end=\"2001-01-05\"".into(),
                    format!("cells.create_max_density={max_a}"),
                ],
            )
            .unwrap();
            let mut sim = Simulation::new(cfg).unwrap();
            let dx = sim.cfg.grid.dx_m;
            let k = 15 * 30 + 15;
            sim.cells.x[k] += 0.8 * dx;
            sim.cells.y[k] += 0.1 * dx;
            sim.create_cells();
            sim.created.cells
        };
        assert_eq!(gap(0.9), 0);
        assert_eq!(gap(1.1), 1);
    }

    /// `yearly`: two model years of made-up steps give each year's ranges (with the days they
    /// fall on) and the year's own export, not the running total.
    #[test]
    fn yearly_ranges_and_export_per_year() {
        let (mut sim, _) = cleared_free_drift("01");
        sim.export = vec![Export {
            name: "Fram Strait".into(),
            cells: 0,
            ice_area_m2: 0.0,
            volume_m3: 0.0,
        }];
        let year = 365.25 * crate::config::DAY_S;
        sim.steps = (1..=4)
            .map(|k| {
                let t_end = k as f64 * 0.5 * year;
                FullStepInfo {
                    t_end,
                    accepted: 1,
                    rejected: 0,
                    cells: 100 + k,
                    export: vec![(k as f64 * 1e9, k as f64 * 2e9)],
                    budget: VolumeBudget::default(),
                    // winter maximum in the first half of each year
                    ice_area_m2: if k % 2 == 1 { 7e12 } else { 5e12 },
                    volume_m3: 1e13,
                    cell_area_m2: 5e12,
                    created: 0,
                    merged: 0,
                    melted: 0,
                }
            })
            .collect();
        let y = yearly(&sim);
        let y = y.as_array().unwrap();
        assert_eq!(y.len(), 2);
        assert_eq!(y[1]["year"], 2);
        assert_eq!(y[1]["cells"]["min"], 103.0);
        assert_eq!(y[1]["ice_area_km2"]["max"], 7e6);
        assert_eq!(y[1]["ice_area_km2"]["min"], 5e6);
        assert_eq!(y[1]["mean_thickness_m"]["max"], 2.0);
        // the cumulative export went 2e9 → 4e9 m² in year 2: 2000 km² that year
        assert_eq!(y[1]["export"]["Fram Strait"]["ice_area_km2"], 2000.0);
        assert_eq!(y[0]["export"]["Fram Strait"]["volume_km3"], 4.0);
    }

    /// The volume budget closes: every full step's change of Σ a·h is its counted terms
    /// (sources, clip, export, melt, creation) to 1e-9, and the totals add up over the run.
    /// The finding of the ten-year FNOC run (issue 5): Shepard smoothing of h moves volume when
    /// cell area and thickness are correlated, because its weighted mean leans toward the large
    /// cells' values. On a lattice whose areas grow as the thickness falls it takes 4 % of
    /// the volume in one smoothing; the conserving rule keeps Σ a h and
    /// Σ a A to rounding, keeps every value between its neighbours' extremes, leaves a uniform
    /// field alone, and still smooths.
    #[test]
    fn conserving_ice_smoothing_keeps_volume_where_shepard_makes_it() {
        let run = |rule: IceSmoothing, uniform: bool| {
            let mut cfg = crate::scenario::load("free-drift", &[]).unwrap();
            cfg.sph.ice_smoothing = rule;
            cfg.sph.smooth_velocity = false;
            let mut sim = Simulation::new(cfg).unwrap();
            let c = &mut sim.cells;
            for i in 0..c.len() {
                let q = (0.37 * i as f64).sin();
                if !uniform {
                    c.h[i] = 2.0 + 1.5 * q;
                    c.conc[i] = 0.8 + 0.15 * q;
                    // thin ice in large cells
                    c.area[i] = 1e10 * (1.0 - 0.4 * q);
                }
            }
            sim.rebuild_neighbours();
            let before = (sim.cells.clone(), sim.cells.volume(), sim.cells.ice_area());
            sim.smooth();
            (before, sim)
        };
        let ((_, v0, _), shepard) = run(IceSmoothing::Shepard, false);
        let gain = shepard.cells.volume() / v0 - 1.0;
        assert!(
            gain < -0.01,
            "Shepard smoothing changed the volume by {gain:e}"
        );
        let ((c0, v0, a0), cons) = run(IceSmoothing::Conserving, false);
        let c = &cons.cells;
        assert!(
            (c.volume() / v0 - 1.0).abs() < 1e-12,
            "{}",
            c.volume() / v0 - 1.0
        );
        assert!((c.ice_area() / a0 - 1.0).abs() < 1e-12);
        let nl = cons.neighbours();
        let var = |h: &[f64]| {
            let m = h.iter().sum::<f64>() / h.len() as f64;
            h.iter().map(|x| (x - m).powi(2)).sum::<f64>()
        };
        assert!(var(&c.h) < 0.5 * var(&c0.h), "it smooths");
        for i in 0..c.len() {
            // within the extremes of the cell and everything it exchanges with
            let near: Vec<usize> = (0..c.len())
                .filter(|&j| {
                    j == i || nl.of(i).contains(&(j as u32)) || nl.of(j).contains(&(i as u32))
                })
                .collect();
            let lo = near.iter().map(|&j| c0.h[j]).fold(f64::MAX, f64::min);
            let hi = near.iter().map(|&j| c0.h[j]).fold(f64::MIN, f64::max);
            assert!(
                (lo - 1e-12..=hi + 1e-12).contains(&c.h[i]),
                "cell {i}: {} not in [{lo}, {hi}]",
                c.h[i]
            );
        }
        let ((c0, _, _), same) = run(IceSmoothing::Conserving, true);
        assert_eq!(same.cells.h, c0.h);
        assert_eq!(same.cells.conc, c0.conc);
    }

    #[test]
    fn the_volume_budget_closes_every_step() {
        let (mut sim, _) = cleared_free_drift("01");
        let v0 = sim.cells.volume();
        for _ in 0..4 {
            sim.full_step().unwrap();
        }
        let b = &sim.budget;
        assert!(
            b.worst_step_residual < 1e-9,
            "residual {}",
            b.worst_step_residual
        );
        assert!(b.sources_m3 > 0.0, "January growth: {}", b.sources_m3);
        assert!(b.created_m3 > 0.0, "the cleared block refills");
        let total = b.total_m3();
        // budget.csv: one row per full step, each closing to 1e-9, the rows adding up
        let csv = budget_csv(&sim, v0);
        let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 5);
        let col = |name: &str| rows[0].iter().position(|c| *c == name).unwrap();
        let num = |r: &[&str], name: &str| r[col(name)].parse::<f64>().unwrap();
        let mut created = 0.0;
        for r in &rows[1..] {
            assert!(num(r, "closure").abs() < 1e-9, "{r:?}");
            assert!(num(r, "residual") < 1e-9, "{r:?}");
            created += num(r, "created");
        }
        assert_eq!(created, sim.created.cells as f64);
        let v_end = num(&rows[4], "volume_km3") * 1e9;
        assert!((v_end / sim.cells.volume() - 1.0).abs() < 1e-9);
        let change = sim.cells.volume() - v0;
        assert!(
            (change - total).abs() < 1e-9 * v0,
            "change {change} against the terms {total}: {b:?}"
        );
        assert!(
            b.merging_m3.abs() < 1e-9 * v0,
            "conserving merges: {}",
            b.merging_m3
        );
    }
}
