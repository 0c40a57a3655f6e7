//! `sphice grid`: a run's cells interpolated to a regular EPSG:3413 grid, written as CF NetCDF.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub struct GridArgs {
    /// A run directory (config.toml, trajectories.nc).
    run_dir: PathBuf,
    /// Grid spacing: 25km, 500m, 25000 (m).
    #[arg(long, default_value = "25km")]
    spacing: String,
    /// SPH length scale (default the run's sph.length_scale_m).
    #[arg(long)]
    length: Option<String>,
    /// Grid every N-th output time (default 1: all).
    #[arg(long, default_value_t = 1, conflicts_with = "daily")]
    every: usize,
    /// Daily fields instead: the daily-mean velocity of each 00-00 UTC day, h and A at
    /// mid-day, and the divergence and shear of the daily velocity (default output
    /// RUN_DIR/grid_daily.nc).
    #[arg(long)]
    daily: bool,
    /// Output file.
    #[arg(long)]
    out: Option<PathBuf>,
}

impl GridArgs {
    /// `sphice grid RUN_DIR`: grid it and say what was written.
    pub fn execute(self) -> Result<()> {
        let GridArgs {
            run_dir,
            spacing,
            length,
            every,
            daily,
            out,
        } = self;
        let spacing = sphice::grid::parse_length(&spacing)?;
        let length = length.map(|l| sphice::grid::parse_length(&l)).transpose()?;
        let t0 = std::time::Instant::now();
        let (g, default) = if daily {
            let g = sphice::grid::grid_daily_dir(&run_dir, spacing, length, out.as_deref())?;
            (g, "grid_daily.nc")
        } else {
            let g = sphice::grid::grid_dir(&run_dir, spacing, length, every, out.as_deref())?;
            (g, "grid.nc")
        };
        eprintln!(
            "[sphice] gridded {} {}times on {} × {} nodes at {} km (L = {} km) in {:.1} s -> {}",
            g.times_s.len(),
            if daily { "daily " } else { "" },
            g.grid.nx,
            g.grid.ny,
            spacing / 1e3,
            g.length_m / 1e3,
            t0.elapsed().as_secs_f64(),
            out.unwrap_or_else(|| run_dir.join(default)).display()
        );
        Ok(())
    }
}
