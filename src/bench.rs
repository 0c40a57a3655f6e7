//! The fixed performance case of `sphice bench`: a 30-day run of the standard Arctic
//! case timed end to end, the cost of one right-hand-side evaluation per cell on its initial
//! state, and the same per-cell cost on synthetic box lattices of about 650 to 40 000 cells.
//! `cargo bench` (benches/engine.rs) times the parts one by one.

use std::time::Instant;

use anyhow::Result;
use serde_json::json;

use crate::config::DAY_S;
use crate::scenario;
use crate::simulation::Simulation;

/// Sides of the synthetic lattices (26² ≈ 650 … 200² = 40 000 cells).
pub const LATTICE_SIDES: [usize; 4] = [26, 51, 100, 200];

/// Median wall time of one rhs evaluation of `sim` over `n` evaluations, in ns per cell.
pub fn rhs_ns_per_cell(sim: &mut Simulation, n: usize) -> f64 {
    median_ns_per_cell(rhs_seconds(sim, n), sim.cells.len())
}

/// Wall times of `n` rhs evaluations of `sim` (after one to warm the buffers), seconds.
fn rhs_seconds(sim: &mut Simulation, n: usize) -> Vec<f64> {
    let mut d = Vec::new();
    sim.with_rhs(|rhs| {
        rhs(&mut d); // warm the buffers
        (0..n.max(1))
            .map(|_| {
                let t = Instant::now();
                rhs(&mut d);
                t.elapsed().as_secs_f64()
            })
            .collect()
    })
}

fn median_ns_per_cell(mut times: Vec<f64>, cells: usize) -> f64 {
    times.sort_by(f64::total_cmp);
    times[times.len() / 2] * 1e9 / cells.max(1) as f64
}

/// Rounds over the lattices in [`lattice_rhs_ns_per_cell`]: each lattice's evaluations are
/// spread over the whole measurement, so a drift of the machine's speed (this VM's drifts
/// 2–3× within minutes) does not land on one lattice.
const LATTICE_ROUNDS: usize = 8;

/// The median rhs cost in ns per cell of each box lattice of [`LATTICE_SIDES`], with the
/// lattices' evaluations interleaved in [`LATTICE_ROUNDS`] rounds.
pub fn lattice_rhs_ns_per_cell() -> Result<Vec<(usize, f64)>> {
    let mut sims = LATTICE_SIDES
        .iter()
        .map(|&n| Simulation::new(scenario::box_lattice(n, 0.5)?))
        .collect::<Result<Vec<_>>>()?;
    let mut samples = vec![Vec::new(); sims.len()];
    for _ in 0..LATTICE_ROUNDS {
        for (sim, out) in sims.iter_mut().zip(&mut samples) {
            let reps = (2_000_000 / sim.cells.len() / LATTICE_ROUNDS).clamp(2, 25);
            out.extend(rhs_seconds(sim, reps));
        }
    }
    Ok(sims
        .iter()
        .zip(samples)
        .map(|(sim, t)| (sim.cells.len(), median_ns_per_cell(t, sim.cells.len())))
        .collect())
}

/// Run the benchmark: `days` of `case` (a scenario name or file; `sphice bench` uses
/// `arctic-2024`) with the `--set` overrides `set`, from its start, then the rhs costs (and the
/// lattices' when `lattices`).
/// `progress` is told each finished full step.
pub fn run(
    case: &str,
    set: &[String],
    days: f64,
    lattices: bool,
    progress: &mut dyn FnMut(&Simulation),
) -> Result<serde_json::Value> {
    let mut cfg = scenario::read(case, set)?;
    cfg.set_days(days)?;
    let mut sim = Simulation::new(cfg.clone())?;
    let rhs_arctic = rhs_ns_per_cell(&mut sim, 200);
    let cells_start = sim.cells.len();
    let wall = Instant::now();
    let mut cell_steps = 0usize;
    sim.run_with(&mut [], &mut |sim| {
        cell_steps += sim.cells.len();
        progress(sim);
        Ok(false)
    })?;
    let wall_s = wall.elapsed().as_secs_f64();
    let mean_cells = cell_steps as f64 / sim.steps.len().max(1) as f64;
    let rhs = sim.stats.rhs_evals as f64;
    let mut scaling = vec![];
    if lattices {
        for (cells, ns) in lattice_rhs_ns_per_cell()? {
            scaling.push(json!({ "cells": cells, "rhs_ns_per_cell": ns }));
        }
    }
    Ok(json!({
        "case": format!("{} from {}, {days} days", cfg.scenario.name, cfg.time.start),
        "integrator": match cfg.time.integrator() {
            crate::config::IntegratorKind::Implicit => format!(
                "Implicit, steps of {} s, Picard to {} of the wind stress",
                cfg.time.implicit_step_s, cfg.time.picard_tol
            ),
            k => format!(
                "{k:?}, tolerances {} m/s and {} m",
                cfg.time.tol_velocity_ms, cfg.time.tol_position_m
            ),
        },
        "model_days": sim.t / DAY_S,
        "cells_start": cells_start,
        "cells_end": sim.cells.len(),
        "substeps_accepted": sim.stats.accepted,
        "substeps_rejected": sim.stats.rejected,
        "rhs_evaluations": sim.stats.rhs_evals,
        "wall_seconds": wall_s,
        "wall_seconds_per_model_year": wall_s * 365.25 * DAY_S / sim.t.max(1.0),
        "rhs_ns_per_cell_initial": rhs_arctic,
        "run_ns_per_cell_per_rhs": wall_s * 1e9 / (rhs * mean_cells).max(1.0),
        "lattices": scaling,
        "threads": rayon::current_num_threads(),
        "sphice_version": crate::VERSION,
    }))
}
