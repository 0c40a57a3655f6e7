//! `sphice bench`: time the fixed performance case and the synthetic lattices, print the table
//! and write bench.json.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use sphice::config::DAY_S;
use sphice::scenario;
use sphice::simulation::Callback;

use crate::progress::Progress;

#[derive(Args)]
pub struct BenchArgs {
    /// Model days of the Arctic case.
    #[arg(long, default_value_t = 30.0)]
    days: f64,
    /// The case to time: a built-in name or a TOML file (e.g.
    /// scenarios/arctic-2024-fast.toml, the ROS2 integrator).
    #[arg(long, default_value = scenario::DEFAULT)]
    scenario: String,
    /// Override a configuration key of the case by its dotted path, e.g.
    /// --set sph.scheme=consistent.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Skip the synthetic lattices.
    #[arg(long)]
    no_lattices: bool,
    /// Where to write the JSON summary.
    #[arg(long, default_value = "out/bench.json")]
    out: PathBuf,
}

impl BenchArgs {
    /// `sphice bench`: run the case with progress, then print and write the summary.
    pub fn execute(self) -> Result<()> {
        let (days, out) = (self.days, &self.out);
        let total = (days * DAY_S / 43200.0).ceil() as usize;
        let mut progress = Progress::new(total);
        let b = sphice::bench::run(
            &self.scenario,
            &self.set,
            days,
            !self.no_lattices,
            &mut |sim| {
                progress.call(sim).ok();
            },
        )?;
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        sphice::io::write_json(out, &b)?;
        let f = |k: &str| b[k].as_f64().unwrap_or(f64::NAN);
        println!(
            "sphice bench: {}, {}, {} threads",
            b["case"].as_str().unwrap_or(""),
            b["integrator"].as_str().unwrap_or(""),
            b["threads"]
        );
        println!(
            "  sub-steps {} accepted, {} rejected; {} rhs evaluations; {} -> {} cells",
            b["substeps_accepted"],
            b["substeps_rejected"],
            b["rhs_evaluations"],
            b["cells_start"],
            b["cells_end"]
        );
        println!(
            "  wall {:.1} s = {:.0} s per model-year; rhs {:.0} ns per cell (initial state), {:.0} ns per cell per rhs over the run",
            f("wall_seconds"),
            f("wall_seconds_per_model_year"),
            f("rhs_ns_per_cell_initial"),
            f("run_ns_per_cell_per_rhs")
        );
        for l in b["lattices"].as_array().into_iter().flatten() {
            println!(
                "  box lattice {:>6} cells: rhs {:.0} ns per cell",
                l["cells"],
                l["rhs_ns_per_cell"].as_f64().unwrap_or(f64::NAN)
            );
        }
        println!("  written to {}", out.display());
        Ok(())
    }
}
