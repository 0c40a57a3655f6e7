//! `sphice plot`: the pictures of a run directory (trajectories and their animation, origins,
//! gridded fields, the budget, the domain) and their default file names.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Subcommand;

#[derive(Subcommand)]
pub enum Plot {
    /// Every cell's track over a period, with a dot at its end (the paper's Fig. 4); with
    /// --grid-mean, the period's mean velocity on a 150-km grid as arrows (Fig. 5).
    Trajectories {
        /// A run directory.
        dir: PathBuf,
        /// Start of the period (ISO date or datetime; default the run start).
        #[arg(long)]
        from: Option<String>,
        /// Length of the period, days.
        #[arg(long, default_value_t = 10.0)]
        days: f64,
        /// Overlay the mean velocity on a regular grid as arrows.
        #[arg(long)]
        grid_mean: bool,
        /// Write a numbered PNG sequence (one frame per output time) into DIR/animation/ or
        /// --out, for talks.
        #[arg(long, conflicts_with = "grid_mean")]
        animate: bool,
        /// Output image (default DIR/trajectories_FROM_Nd.png).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write SVG instead of PNG.
        #[arg(long)]
        svg: bool,
    },
    /// Where the ice of each source region (scenario [[tracing.regions]]) is at one time.
    Origins {
        /// A run directory.
        dir: PathBuf,
        /// Time (ISO date or datetime; the nearest output is drawn; default the start).
        #[arg(long)]
        time: Option<String>,
        /// Output image (default DIR/origins_TIME.png).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write SVG instead of PNG.
        #[arg(long)]
        svg: bool,
    },
    /// A filled map of a gridded field (u, v, speed, h, a, div, shear) at one output time, or
    /// of one day's mean with --daily.
    Field {
        /// A run directory.
        dir: PathBuf,
        /// The field: u, v, speed, h, a, or the deformation of the gridded velocity, per day: div
        /// (divergence) or shear (maximum shear rate).
        #[arg(long, default_value = "h")]
        var: String,
        /// Time (ISO date or datetime; the nearest output is drawn; default the start).
        #[arg(long)]
        time: Option<String>,
        /// Grid spacing: 25km, 50000, ...
        #[arg(long, default_value = "25km")]
        spacing: String,
        /// The day's mean nearest --time: daily-mean velocity (displacement over the day),
        /// mid-day h and A, as `sphice grid --daily` grids them.
        #[arg(long)]
        daily: bool,
        /// Output image (default DIR/field_VAR_TIME.png).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write SVG instead of PNG.
        #[arg(long)]
        svg: bool,
    },
    /// The run's cells, ice area, volume and mean thickness against time, from its budget.csv
    /// (the seasonal cycle of a long run).
    Budget {
        /// A run directory (with budget.csv).
        dir: PathBuf,
        /// Output image (default DIR/budget.png, or .svg with --svg).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write SVG instead of PNG.
        #[arg(long)]
        svg: bool,
    },
    /// The geography of a run: coastline, domain, open boundaries, coastal points, cells, and
    /// one cell's neighbours with the circle of radius L (Fig. 3 of the paper).
    Domain {
        /// A run directory (with coast.csv, domain.geojson, trajectories.nc, config.toml).
        dir: PathBuf,
        /// Output image (default DIR/domain.png, or .svg with --svg).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write SVG instead of PNG.
        #[arg(long)]
        svg: bool,
    },
}

/// `sphice plot WHAT`: draw it and say where it went.
pub fn plot(what: Plot) -> Result<()> {
    match what {
        Plot::Trajectories {
            dir,
            from,
            days,
            animate: true,
            out,
            ..
        } => {
            let out = out.unwrap_or_else(|| dir.join("animation"));
            sphice::plot::maps::animate_trajectories(&dir, from.as_deref(), days, &out)
                .map(|n| eprintln!("[sphice] wrote {n} frames in {}", out.display()))
        }
        Plot::Trajectories {
            dir,
            from,
            days,
            grid_mean,
            out,
            svg,
            ..
        } => {
            let stem = format!(
                "trajectories_{}_{days}d{}",
                date_tag(from.as_deref()),
                if grid_mean { "_mean" } else { "" }
            );
            let out = out.unwrap_or_else(|| image_in(&dir, &stem, svg));
            sphice::plot::maps::plot_trajectories(&dir, from.as_deref(), days, grid_mean, &out, svg)
                .map(|()| eprintln!("[sphice] wrote {}", out.display()))
        }
        Plot::Origins {
            dir,
            time,
            out,
            svg,
        } => {
            let stem = format!("origins_{}", date_tag(time.as_deref()));
            let out = out.unwrap_or_else(|| image_in(&dir, &stem, svg));
            sphice::plot::maps::plot_origins(&dir, time.as_deref(), &out, svg)
                .map(|()| eprintln!("[sphice] wrote {}", out.display()))
        }
        Plot::Field {
            dir,
            var,
            time,
            spacing,
            daily,
            out,
            svg,
        } => {
            let spacing = sphice::grid::parse_length(&spacing)?;
            let daily_tag = if daily { "daily_" } else { "" };
            let stem = format!("field_{daily_tag}{var}_{}", date_tag(time.as_deref()));
            let out = out.unwrap_or_else(|| image_in(&dir, &stem, svg));
            sphice::plot::maps::plot_field(&dir, &var, time.as_deref(), spacing, daily, &out, svg)?;
            eprintln!("[sphice] wrote {}", out.display());
            Ok(())
        }
        Plot::Budget { dir, out, svg } => {
            let out = out.unwrap_or_else(|| image_in(&dir, "budget", svg));
            sphice::plot::budget::plot_budget(&dir, &out, svg)
                .map(|()| eprintln!("[sphice] wrote {}", out.display()))
        }
        Plot::Domain { dir, out, svg } => {
            let out = out.unwrap_or_else(|| image_in(&dir, "domain", svg));
            let opts = sphice::plot::DomainPlot {
                svg,
                ..Default::default()
            };
            sphice::plot::plot_domain(&dir, &out, &opts).map(|()| {
                eprintln!("[sphice] wrote {}", out.display());
            })
        }
    }
}

/// A date option as a file-name tag: `2024-01-01T06:00` → `2024-01-01T0600`, none → `start`.
fn date_tag(when: Option<&str>) -> String {
    when.unwrap_or("start").replace(':', "")
}

/// The default image path `DIR/STEM.png` (or `.svg`).
fn image_in(dir: &Path, stem: &str, svg: bool) -> PathBuf {
    dir.join(format!("{stem}.{}", if svg { "svg" } else { "png" }))
}
