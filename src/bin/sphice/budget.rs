//! `sphice budget`: the budget of a run so far from one of its checkpoints, as budget.csv and a
//! year-by-year table. (The table still reads the library's yearly summary as JSON by key.)

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use sphice::config::DAY_S;
use sphice::io::write_atomic;
use sphice::simulation::Simulation;
use sphice::simulation::checkpoint::Checkpoint;

#[derive(Args)]
pub struct BudgetArgs {
    /// A checkpoint file (checkpoint-d*.bin).
    checkpoint: PathBuf,
    /// Where to write the CSV.
    #[arg(long)]
    out: Option<PathBuf>,
}

impl BudgetArgs {
    /// `sphice budget CHECKPOINT`: write the CSV and print the table.
    pub fn execute(self) -> Result<()> {
        let file = &self.checkpoint;
        let ck = Checkpoint::read(file)?;
        let sim = Simulation::from_checkpoint(&ck)?;
        let out = self
            .out
            .unwrap_or_else(|| file.with_file_name(format!("budget-d{:06.1}.csv", ck.t / DAY_S)));
        write_atomic(
            &out,
            sphice::simulation::budget_csv(&sim, ck.volume_start).as_bytes(),
        )?;
        let years = sphice::simulation::yearly(&sim);
        println!(
            "{} at model day {:.1}: {} cells; {}",
            sim.cfg.scenario.name,
            ck.t / DAY_S,
            sim.cells.len(),
            out.display()
        );
        println!(
            "year | to day | cells min-max | ice area max / min (10^6 km²) | mean h min-max (m) | export (10^3 km²)"
        );
        for y in &years {
            let export: Vec<String> = y
                .export
                .iter()
                .map(|(name, e)| format!("{name} {:.0}", e.ice_area_km2 / 1e3))
                .collect();
            println!(
                "{:>4} | {:>6.1} | {:.0}-{:.0} | {:.2} / {:.2} | {:.2}-{:.2} | {}",
                y.year,
                y.to_day,
                y.cells.min,
                y.cells.max,
                y.ice_area_km2.max / 1e6,
                y.ice_area_km2.min / 1e6,
                y.mean_thickness_m.min,
                y.mean_thickness_m.max,
                export.join(", ")
            );
        }
        Ok(())
    }
}
