//! The run summary, `run.json`: a typed record of what a run did (steps, cells, ice, export,
//! the volume budget, cost), serialised by serde.

use std::collections::BTreeMap;

use serde::Serialize;

use super::budget::{ExportSeries, VolumeBudget, YearSummary, export_series, yearly};
use super::{Export, Simulation};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// It reached `time.end`.
    Complete,
    /// It was stopped on request (Ctrl-C, SIGTERM) and wrote a checkpoint.
    Interrupted,
}

/// Smallest, median and largest of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MinMedianMax<T> {
    /// Smallest.
    pub min: T,
    /// Median.
    pub median: T,
    /// Largest.
    pub max: T,
}

/// The cell count after every full step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellCount {
    /// Model day at the end of each full step.
    pub day: Vec<f64>,
    /// Cells then.
    pub cells: Vec<usize>,
}

/// The implicit solve's counts over a run (`run.json` key `implicit`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ImplicitSummary {
    /// Outer (Picard) iterations, rejected steps included.
    pub outer_iterations: u64,
    /// Linear-solver (BiCGSTAB) iterations.
    pub linear_iterations: u64,
    /// Picard updates halved because they raised the residual.
    pub backtracks: u64,
    /// Sparse LU factorisations of the assembled operator (`time.implicit_preconditioner =
    /// "sparse-lu"`).
    pub factorisations: u64,
    /// The largest final residual of a step, relative to the RMS wind stress.
    pub worst_residual: f64,
}

/// The content of `run.json`. Its keys are written in alphabetical order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// How the run ended.
    pub status: Status,
    /// The command that resumes an interrupted run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resume: Option<String>,
    /// Model days run.
    pub model_days: f64,
    /// Full steps taken.
    pub full_steps: usize,
    /// Accepted sub-steps.
    pub substeps_accepted: u64,
    /// Rejected step attempts.
    pub substeps_rejected: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Accepted sub-step sizes, s (zeros when none was taken).
    pub substep_s: MinMedianMax<f64>,
    /// Accepted sub-steps per full step (`null` before the first full step).
    pub accepted_substeps_per_full_step: Option<MinMedianMax<u64>>,
    /// Step attempts whose error ratio each tolerance class set (position, velocity), counted
    /// since the start or the last restart.
    pub step_limited_by: BTreeMap<String, u64>,
    /// Cells at the start.
    pub cells_start: usize,
    /// Cells at the end.
    pub cells_end: usize,
    /// The cumulative export series.
    pub export_series: ExportSeries,
    /// Model year by model year.
    pub years: Vec<YearSummary>,
    /// The cell count after every full step.
    pub cell_count: CellCount,
    /// Cells outside the domain polygon at the end.
    pub cells_outside_domain_end: usize,
    /// Cells on land at the end.
    pub cells_on_land_end: usize,
    /// Ice exported through each open boundary.
    pub export: Vec<Export>,
    /// Ice-free cells removed, with their remaining ice.
    pub melted: Export,
    /// Pairs of cells merged.
    pub merges: usize,
    /// The ice volume budget.
    pub volume_budget: VolumeBudget,
    /// The implicit solve's outer (Picard) and linear (BiCGSTAB) iterations and the largest
    /// final residual of an accepted step, relative to the wind stress (absent without it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub implicit: Option<ImplicitSummary>,
    /// The kinetic-energy budget of the implicit steps, J (absent without any).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy_budget: Option<crate::dynamics::EnergyBudget>,
    /// New cells made in freezing open water, with their ice.
    pub created: Export,
    /// Ice volume at the start, m³.
    pub ice_volume_start_m3: f64,
    /// Ice volume at the end, m³.
    pub ice_volume_end_m3: f64,
    /// Wall-clock seconds from the start of the run to the end of its last full step (the
    /// output files of the end are not counted).
    pub wall_seconds: f64,
    /// Threads of the rayon pool.
    pub threads: usize,
    /// The process's peak resident memory so far, MB (`VmHWM` of /proc/self/status; absent
    /// where the system has no such file).
    pub peak_memory_mb: Option<f64>,
    /// The crate version.
    pub sphice_version: String,
    /// The assimilation's counts, when the run assimilated buoys.
    pub assimilation: Option<serde_json::Value>,
}

impl RunSummary {
    /// The summary of `sim` as it stands, which started with `cells_start` cells and
    /// `volume_start` m³ of ice and has run `wall_s` seconds.
    pub fn of(
        sim: &Simulation,
        status: Status,
        resume: Option<String>,
        wall_s: f64,
        cells_start: usize,
        volume_start: f64,
    ) -> RunSummary {
        let (mn, md, mx) = sim.stats.min_median_max().unwrap_or((0.0, 0.0, 0.0));
        let mut per: Vec<u64> = sim.steps.iter().map(|s| s.accepted).collect();
        per.sort_unstable();
        let accepted_substeps_per_full_step = (!per.is_empty()).then(|| MinMedianMax {
            min: per[0],
            median: per[per.len() / 2],
            max: per[per.len() - 1],
        });
        let days: Vec<f64> = sim
            .steps
            .iter()
            .map(|s| s.t_end / crate::config::DAY_S)
            .collect();
        RunSummary {
            scenario: sim.cfg.scenario.name.clone(),
            status,
            resume,
            model_days: sim.t / crate::config::DAY_S,
            full_steps: sim.steps.len(),
            substeps_accepted: sim.stats.accepted,
            substeps_rejected: sim.stats.rejected,
            rhs_evaluations: sim.stats.rhs_evals,
            substep_s: MinMedianMax {
                min: mn,
                median: md,
                max: mx,
            },
            accepted_substeps_per_full_step,
            step_limited_by: crate::dynamics::COMPONENT_CLASSES
                .iter()
                .enumerate()
                .map(|(c, name)| {
                    let n = sim.stats.limiting.get(c).copied().unwrap_or(0);
                    (name.to_string(), n)
                })
                .collect(),
            cells_start,
            cells_end: sim.cells.len(),
            export_series: export_series(sim),
            years: yearly(sim),
            cell_count: CellCount {
                day: days,
                cells: sim.steps.iter().map(|s| s.cells).collect(),
            },
            cells_outside_domain_end: sim.cells_outside(),
            cells_on_land_end: sim.cells_on_land(),
            export: sim.export.clone(),
            melted: sim.melted.clone(),
            merges: sim.merges,
            volume_budget: sim.budget.clone(),
            implicit: (sim.stats.outer_iterations > 0).then_some(ImplicitSummary {
                outer_iterations: sim.stats.outer_iterations,
                linear_iterations: sim.stats.linear_iterations,
                backtracks: sim.stats.backtracks,
                factorisations: sim.stats.factorisations,
                worst_residual: sim.stats.worst_residual,
            }),
            energy_budget: sim
                .steps
                .iter()
                .filter_map(|s| s.energy)
                .reduce(|mut a, b| {
                    a.add(&b);
                    a
                }),
            created: sim.created.clone(),
            ice_volume_start_m3: volume_start,
            ice_volume_end_m3: sim.cells.volume(),
            wall_seconds: wall_s,
            threads: rayon::current_num_threads(),
            peak_memory_mb: peak_memory_mb(),
            sphice_version: crate::VERSION.to_string(),
            assimilation: sim.assimilation.as_ref().map(|a| a.summary()),
        }
    }

    /// As JSON, keys in alphabetical order.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("a run summary serialises")
    }
}

/// The peak resident set of this process, MB, from the `VmHWM:` line of /proc/self/status
/// (Linux), or `None`.
fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    parse_vm_hwm(&status)
}

/// The `VmHWM:` value of a /proc status text, kB, as MB.
fn parse_vm_hwm(status: &str) -> Option<f64> {
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

#[cfg(test)]
mod tests {
    /// The peak memory is read from the `VmHWM:` line, in kB, and is absent without one.
    #[test]
    fn the_peak_memory_is_the_high_water_mark_in_mb() {
        let status = "Name:\tsphice\nVmPeak:\t  900000 kB\nVmHWM:\t  524288 kB\nVmRSS:\t 1000 kB\n";
        assert_eq!(super::parse_vm_hwm(status), Some(512.0));
        assert_eq!(super::parse_vm_hwm("VmRSS:\t 1000 kB\n"), None);
        // on Linux the running test has one
        if std::path::Path::new("/proc/self/status").exists() {
            assert!(super::peak_memory_mb().is_some_and(|m| m > 1.0));
        }
    }
}
