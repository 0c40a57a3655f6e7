//! The run's ledgers: what each full step did ([`FullStepInfo`]), the ice volume budget by
//! process ([`VolumeBudget`]), the export through each open boundary ([`Export`]), and the
//! tables made from them: `budget.csv` ([`budget_csv`]), the model years ([`yearly`]) and the
//! cumulative export series ([`export_series`]).

use std::collections::BTreeMap;

use serde::Serialize;

use super::Simulation;

/// The smallest and largest value over a span of full steps, with the model days they were
/// reached on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Extremes {
    /// Smallest value.
    pub min: f64,
    /// Model day of the smallest value (the first, on ties).
    pub min_day: f64,
    /// Largest value.
    pub max: f64,
    /// Model day of the largest value (the first, on ties).
    pub max_day: f64,
}

/// An ice area and volume that crossed a boundary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AreaVolume {
    /// Ice area Σ a·A, km².
    pub ice_area_km2: f64,
    /// Ice volume Σ a·h, km³.
    pub volume_km3: f64,
}

/// One model year of a run (`run.json` `years`, `sphice budget`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct YearSummary {
    /// Model year, from 1.
    pub year: i64,
    /// Model day the year's last full step ended on.
    pub to_day: f64,
    /// Range of the cell count.
    pub cells: Extremes,
    /// Range of the ice area, km² (winter maximum, summer minimum).
    pub ice_area_km2: Extremes,
    /// Range of the ice volume, km³.
    pub volume_km3: Extremes,
    /// Range of the mean thickness (volume / cell area), m.
    pub mean_thickness_m: Extremes,
    /// Ice exported in the year through each open boundary, by name.
    pub export: BTreeMap<String, AreaVolume>,
}

/// Cumulative series of one boundary's export, one value per full step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AreaVolumeSeries {
    /// Ice area, km².
    pub ice_area_km2: Vec<f64>,
    /// Ice volume, km³.
    pub volume_km3: Vec<f64>,
}

/// The cumulative export through each open boundary after every full step (`run.json`
/// `export_series`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportSeries {
    /// Model day at the end of each full step.
    pub day: Vec<f64>,
    /// Per boundary, by name.
    pub boundaries: BTreeMap<String, AreaVolumeSeries>,
}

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
    /// The step's kinetic-energy budget (implicit steps of the consistent scheme only).
    #[serde(default)]
    pub energy: Option<crate::dynamics::EnergyBudget>,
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

/// The per-full-step budget table `budget.csv`: one row per full step with the ice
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
        ",growth_km3,clipping_km3,smoothing_km3,export_km3,melted_km3,merging_km3,created_km3,area_reset_km3,closure,residual",
    );
    let energy = sim.steps.iter().any(|st| st.energy.is_some());
    if energy {
        s.push_str(",wind_work_gj,water_drag_work_gj,rheology_dissipation_gj,coast_work_gj,nudging_work_gj,kinetic_change_gj,time_stepping_dissipation_gj,energy_residual_gj");
    }
    s.push('\n');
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
        write!(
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
        if energy {
            let e = st.energy.unwrap_or_default();
            let gj = |v: f64| v / 1e9;
            write!(
                s,
                ",{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
                gj(e.wind_j),
                gj(e.water_drag_j),
                gj(e.rheology_dissipation_j),
                gj(e.coast_j),
                gj(e.nudging_j),
                gj(e.kinetic_change_j),
                gj(e.time_stepping_j),
                gj(e.residual_j)
            )
            .unwrap();
        }
        s.push('\n');
    }
    s
}

/// Model year by model year (365.25-day spans from the start; the last may be partial): the
/// range of the cell count, the ice area (winter maximum, summer minimum), the mean thickness
/// (volume / cell area), and the ice area and volume exported through each open boundary.
pub fn yearly(sim: &Simulation) -> Vec<YearSummary> {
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
            Extremes {
                min: lo,
                min_day: day(tlo),
                max: hi,
                max_day: day(thi),
            }
        };
        let last = &span[span.len() - 1];
        let mut export = BTreeMap::new();
        for (b, e) in sim.export.iter().enumerate() {
            let now = last.export.get(b).copied().unwrap_or((0.0, 0.0));
            export.insert(
                e.name.clone(),
                AreaVolume {
                    ice_area_km2: (now.0 - prev_export[b].0) / 1e6,
                    volume_km3: (now.1 - prev_export[b].1) / 1e9,
                },
            );
            prev_export[b] = now;
        }
        out.push(YearSummary {
            year: y as i64 + 1,
            to_day: last.t_end / crate::config::DAY_S,
            cells: range(&|s| s.cells as f64),
            ice_area_km2: range(&|s| s.ice_area_m2 / 1e6),
            volume_km3: range(&|s| s.volume_m3 / 1e9),
            mean_thickness_m: range(&|s| s.volume_m3 / s.cell_area_m2.max(1.0)),
            export,
        });
        k0 = k1;
    }
    out
}

/// Cumulative export through each open boundary after every full step: day, then per
/// boundary the ice area (km²) and volume (km³).
pub fn export_series(sim: &Simulation) -> ExportSeries {
    let mut boundaries = BTreeMap::new();
    for (k, e) in sim.export.iter().enumerate() {
        let get = |f: fn(&(f64, f64)) -> f64| -> Vec<f64> {
            sim.steps
                .iter()
                .map(|s| s.export.get(k).map_or(0.0, f))
                .collect()
        };
        boundaries.insert(
            e.name.clone(),
            AreaVolumeSeries {
                ice_area_km2: get(|p| p.0 / 1e6),
                volume_km3: get(|p| p.1 / 1e9),
            },
        );
    }
    ExportSeries {
        day: sim
            .steps
            .iter()
            .map(|s| s.t_end / crate::config::DAY_S)
            .collect(),
        boundaries,
    }
}
