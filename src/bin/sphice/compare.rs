//! `sphice compare`: the arguments, and the table it prints; the comparison itself and
//! compare.csv are the library's [`sphice::validate::compare`].

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use sphice::validate::compare::{compare_dirs, write_csv};

#[derive(Args)]
pub struct CompareArgs {
    /// The reference run directory (its trajectories.nc).
    run_a: PathBuf,
    /// The other run directory.
    run_b: PathBuf,
    /// Output CSV.
    #[arg(long)]
    out: Option<PathBuf>,
}

impl CompareArgs {
    /// `sphice compare RUN_A RUN_B`: write the CSV, print at most about a dozen of its rows.
    pub fn execute(self) -> Result<()> {
        let rows = compare_dirs(&self.run_a, &self.run_b)?;
        let out = self.out.unwrap_or_else(|| self.run_b.join("compare.csv"));
        write_csv(&out, &rows)?;
        println!("| day | cells | mean (km) | RMS (km) | largest (km), cell |");
        println!("|---|---|---|---|---|");
        let every = rows.len().div_ceil(12).max(1);
        for (k, r) in rows.iter().enumerate() {
            if k % every == 0 || k + 1 == rows.len() {
                println!(
                    "| {:.1} | {} | {:.3} | {:.3} | {:.3}, {} |",
                    r.days, r.cells, r.mean_km, r.rms_km, r.max_km, r.max_id
                );
            }
        }
        eprintln!("[sphice] {} output times -> {}", rows.len(), out.display());
        Ok(())
    }
}
