//! `sphice compare`: how far the same cells of two runs drift apart, as a table and a CSV.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use sphice::io::write_atomic;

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
    /// `sphice compare RUN_A RUN_B`.
    pub fn execute(self) -> Result<()> {
        compare(&self.run_a, &self.run_b, self.out)
    }
}

/// `sphice compare`: the separation of two runs' cells, as a table and a CSV.
fn compare(run_a: &Path, run_b: &Path, out: Option<PathBuf>) -> Result<()> {
    use sphice::io::trajectories::{Trajectories, separation};
    let read = |d: &Path| {
        let f = d.join("trajectories.nc");
        Trajectories::read(&f).with_context(|| format!("run {}", d.display()))
    };
    let (a, b) = (read(run_a)?, read(run_b)?);
    let s = separation(&a, &b)
        .with_context(|| format!("comparing {} with {}", run_a.display(), run_b.display()))?;
    let mut csv = String::from("time,days,cells,mean_km,rms_km,max_km,max_id\n");
    for r in &s {
        let time = a.start + chrono::Duration::milliseconds((r.t_s * 1000.0).round() as i64);
        csv += &format!(
            "{},{:.3},{},{:.4},{:.4},{:.4},{}\n",
            time.format("%Y-%m-%dT%H:%M:%S"),
            r.t_s / 86400.0,
            r.n,
            r.mean_m / 1e3,
            r.rms_m / 1e3,
            r.max_m / 1e3,
            r.max_id
        );
    }
    let out = out.unwrap_or_else(|| run_b.join("compare.csv"));
    write_atomic(&out, csv.as_bytes())?;
    println!("| day | cells | mean (km) | RMS (km) | largest (km), cell |");
    println!("|---|---|---|---|---|");
    let every = s.len().div_ceil(12).max(1);
    for (k, r) in s.iter().enumerate() {
        if k % every == 0 || k + 1 == s.len() {
            println!(
                "| {:.1} | {} | {:.3} | {:.3} | {:.3}, {} |",
                r.t_s / 86400.0,
                r.n,
                r.mean_m / 1e3,
                r.rms_m / 1e3,
                r.max_m / 1e3,
                r.max_id
            );
        }
    }
    eprintln!("[sphice] {} output times -> {}", s.len(), out.display());
    Ok(())
}
