//! The `sphice` command line: a thin layer over the library.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use sphice::config::DAY_S;
use sphice::geo::coastline::Coastline;
use sphice::io::write_atomic;
use sphice::scenario;
use sphice::simulation::checkpoint::Checkpoint;
use sphice::simulation::{Callback, RunFrom, RunOptions, Simulation, run_to_dir_with};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Parser)]
#[command(
    name = "sphice",
    version,
    about = "Lagrangian SPH sea-ice model (after Lindsay & Stern 2004)"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario (a TOML file, or a built-in name: arctic-2024, free-drift, box, mehlmann).
    Run {
        /// Scenario file or built-in name (not with --restart).
        #[arg(required_unless_present = "restart")]
        scenario: Option<String>,
        /// Output directory (default: out/SCENARIO-NAME).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a configuration key by its dotted path, e.g. --set physics.cg=0.0018.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Run only this many days from the start.
        #[arg(long)]
        days: Option<f64>,
        /// Write a restart file every this much model time (e.g. 30d, 12h); the last two are
        /// kept in the output directory.
        #[arg(long, value_name = "DURATION")]
        checkpoint_every: Option<String>,
        /// Continue a run from a restart file (checkpoint-d*.bin); the output directory
        /// defaults to the file's.
        #[arg(long, value_name = "FILE", conflicts_with_all = ["scenario", "set", "days"])]
        restart: Option<PathBuf>,
        /// Assimilate buoy drift: IABP files or directories, a prepared file, or
        /// builtin:iabp-2024h1. Nudges velocities (assimilate.mode = velocity) unless
        /// --set assimilate.mode=position.
        #[arg(long, value_name = "PATH", num_args = 1..)]
        assimilate: Vec<String>,
        /// Withhold this fraction of the buoys (by id) from the assimilation, for validation.
        #[arg(long, value_name = "FRACTION", requires = "assimilate")]
        withhold: Option<f64>,
        /// Seed of the split of the buoys into assimilated and withheld.
        #[arg(long, requires = "withhold")]
        seed: Option<u64>,
    },
    /// Run a parameter sweep (e.g. sweeps/paper-tables.toml): every variant in parallel,
    /// validated against the buoys; writes DIR/sweep.csv and DIR/sweep.md. Resumes: variants
    /// already done (same configuration) are not run again.
    Sweep {
        /// The sweep file.
        file: PathBuf,
        /// Output directory (default: out/sweep-NAME).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The budget of a run so far, from one of its checkpoints: writes budget.csv (default:
    /// beside the checkpoint, budget-dDDDD.D.csv) and prints the year-by-year table (cells,
    /// winter maximum and summer minimum ice area, mean thickness, export).
    Budget {
        /// A checkpoint file (checkpoint-d*.bin).
        checkpoint: PathBuf,
        /// Where to write the CSV.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Time the fixed performance case: 30 days of arctic-2024 (sub-steps, rhs evaluations, ns
    /// per cell per rhs evaluation, wall seconds per model-year), and the rhs cost per cell on
    /// box lattices of 676 to 40 000 cells. Prints a table and writes bench.json.
    Bench {
        /// Model days of the Arctic case.
        #[arg(long, default_value_t = 30.0)]
        days: f64,
        /// The case to time: a built-in name or a TOML file (e.g.
        /// scenarios/arctic-2024-fast.toml, the ROS2 integrator).
        #[arg(long, default_value = scenario::DEFAULT)]
        scenario: String,
        /// Skip the synthetic lattices.
        #[arg(long)]
        no_lattices: bool,
        /// Where to write the JSON summary.
        #[arg(long, default_value = "out/bench.json")]
        out: PathBuf,
    },
    /// Draw a picture of a run directory.
    Plot {
        #[command(subcommand)]
        what: Plot,
    },
    /// Derive the small committed data assets from raw data.
    Prep {
        #[command(subcommand)]
        what: Prep,
    },
    /// Score a run against drifting buoys (SPEC §10): writes validation.json, validation.md and
    /// figures into the run directory. Runs the free-drift baseline into RUN_DIR/free-drift
    /// unless it is there already, given with --free-drift, or turned off.
    Validate {
        /// A run directory (config.toml, trajectories.nc).
        run_dir: PathBuf,
        /// Buoys: raw IABP Level-1 CSV files or directories, or one prepared file (default: the
        /// run's own forcing.buoys).
        #[arg(long, num_args = 1..)]
        buoys: Vec<PathBuf>,
        /// A free-drift run of the same configuration to use as the baseline.
        #[arg(long, conflicts_with = "no_free_drift")]
        free_drift: Option<PathBuf>,
        /// Skip the free-drift baseline.
        #[arg(long)]
        no_free_drift: bool,
        /// For an assimilated run: the same configuration without assimilation, as the
        /// baseline (default: run it into RUN_DIR/unassimilated).
        #[arg(long)]
        unassimilated: Option<PathBuf>,
        /// Score only the buoys this fraction of a split withholds (default: the run's own
        /// split, when it assimilated buoys).
        #[arg(long, value_name = "FRACTION")]
        withhold: Option<f64>,
        /// Seed of that split.
        #[arg(long, requires = "withhold", default_value_t = 0)]
        seed: u64,
    },
    /// Interpolate a run's u, v, h and A to a regular EPSG:3413 grid (SPH eq 2) and write a
    /// CF-1.8 NetCDF file (default RUN_DIR/grid.nc).
    Grid {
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
    },
    /// How far the same cells of two runs of one scenario drift apart (e.g. two integrators,
    /// tolerances or parameter values): mean, RMS and largest separation at each output time,
    /// by cell id. Prints a table and writes a CSV (default RUN_B/compare.csv).
    Compare {
        /// The reference run directory (its trajectories.nc).
        run_a: PathBuf,
        /// The other run directory.
        run_b: PathBuf,
        /// Output CSV.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print a scenario's resolved configuration (every default filled in).
    Config {
        /// Scenario file or built-in name.
        scenario: String,
        /// Override a configuration key by its dotted path.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

#[derive(Subcommand)]
enum Plot {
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
    /// A filled map of a gridded field (u, v, speed, h, a) at one output time.
    Field {
        /// A run directory.
        dir: PathBuf,
        /// The field: u, v, speed, h or a.
        #[arg(long, default_value = "h")]
        var: String,
        /// Time (ISO date or datetime; the nearest output is drawn; default the start).
        #[arg(long)]
        time: Option<String>,
        /// Grid spacing: 25km, 50000, ...
        #[arg(long, default_value = "25km")]
        spacing: String,
        /// Output image (default DIR/field_VAR_TIME.png).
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

#[derive(Subcommand)]
enum Prep {
    /// Coastline asset from an ESRI shapefile of land polygons or coast lines (country borders
    /// are dissolved), clipped to the north.
    Coastline {
        /// The shapefile (.shp, with its .shx and .dbf beside it).
        shapefile: PathBuf,
        /// Output GeoJSON.
        #[arg(long, default_value = "assets/coastline_ne110m.geojson")]
        out: PathBuf,
        /// Southern limit, degrees north.
        #[arg(long, default_value_t = 55.0)]
        lat_min: f64,
    },
    /// Ocean-current asset: annual-mean geostrophic surface currents relative to 500 dbar from
    /// the Levitus temperature and salinity climatology (NetCDF-3 TEMP, SALT), on a plane grid.
    Currents {
        /// The Levitus NetCDF file.
        file: PathBuf,
        /// Output plane-grid CSV.
        #[arg(long, default_value = "assets/levitus_currents_50km.csv")]
        out: PathBuf,
        /// Grid spacing, m.
        #[arg(long, default_value_t = 50e3)]
        spacing: f64,
    },
    /// Initial-thickness asset: an ICESat thickness climatology (NetCDF-3, `HI` on a lat/lon
    /// grid) resampled onto a plane grid.
    Icesat {
        /// The ICESat NetCDF file.
        file: PathBuf,
        /// Output plane-grid CSV.
        #[arg(long, default_value = "assets/icesat_fm_50km.csv")]
        out: PathBuf,
        /// Grid spacing, m.
        #[arg(long, default_value_t = 50e3)]
        spacing: f64,
    },
    /// 12-hourly buoy records from raw IABP Level-1 CSV files (directories or files): rows
    /// validated, drops counted by reason, positions resampled to 00 and 12 UTC, stationary and
    /// on-land buoys flagged.
    Iabp {
        /// Raw IABP files or directories of them.
        #[arg(required = true)]
        raw: Vec<PathBuf>,
        /// Output CSV.
        #[arg(long, default_value = "assets/iabp_2024h1.csv")]
        out: PathBuf,
    },
}

fn prep(what: Prep) -> Result<()> {
    match what {
        Prep::Coastline {
            shapefile,
            out,
            lat_min,
        } => {
            let full = Coastline::from_shapefile(&shapefile)?;
            let c = full.clip_north(lat_min);
            let text = serde_json::to_string(&c.to_geojson())?;
            if let Some(d) = out.parent() {
                std::fs::create_dir_all(d)?;
            }
            write_atomic(&out, text.as_bytes())?;
            eprintln!(
                "[sphice] {}: {} land rings, {} coast lines, {} vertices north of {lat_min}°N -> {} ({} bytes)",
                shapefile.display(),
                c.land.len(),
                c.lines.len(),
                c.n_vertices(),
                out.display(),
                text.len()
            );
            Ok(())
        }
        Prep::Currents { file, out, spacing } => {
            let (grid, report) = sphice::forcing::currents::levitus_currents(&file, spacing)?;
            grid.write(&out)?;
            eprintln!("{report}\n[sphice] wrote {}", out.display());
            Ok(())
        }
        Prep::Icesat { file, out, spacing } => {
            let g = sphice::io::icesat::icesat_to_plane(&file, spacing, 3500e3)?;
            g.write(&out)?;
            let ice = g.values[0]
                .iter()
                .filter(|v| v.is_some_and(|h| h > 0.0))
                .count();
            eprintln!(
                "[sphice] {}: {} × {} nodes at {} km, {ice} with ice -> {}",
                file.display(),
                g.nx,
                g.ny,
                spacing / 1e3,
                out.display()
            );
            Ok(())
        }
        Prep::Iabp { raw, out } => {
            if let Some(d) = out.parent() {
                std::fs::create_dir_all(d)?;
            }
            let summary = sphice::io::iabp::prep_iabp(&raw, &out)?;
            eprintln!("{summary}");
            Ok(())
        }
    }
}

/// Progress: a bar on a terminal, plain log lines otherwise.
struct Progress {
    bar: Option<ProgressBar>,
    total: usize,
    last_log: std::time::Instant,
}

impl Progress {
    /// Count `done` full steps as already made (a restarted run).
    fn skip(&mut self, done: usize) {
        if let Some(b) = &self.bar {
            b.set_position(done as u64);
        }
    }

    fn new(total: usize) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::new(total as u64);
            b.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {pos}/{len} full steps  {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b
        });
        Progress {
            bar,
            total,
            last_log: std::time::Instant::now(),
        }
    }
}

impl Callback for Progress {
    fn call(&mut self, sim: &Simulation) -> Result<()> {
        let done = sim.steps.len();
        let last = sim.steps.last();
        let msg = format!(
            "day {:.1}  cells {}  sub-steps {} (last step {})",
            sim.t / DAY_S,
            sim.cells.len(),
            sim.stats.accepted,
            last.map_or(0, |s| s.accepted)
        );
        match &self.bar {
            Some(b) => {
                b.set_position(done as u64);
                b.set_message(msg);
                if done == self.total {
                    b.finish();
                }
            }
            None => {
                if done == 0 || done == self.total || self.last_log.elapsed().as_secs_f64() > 5.0 {
                    eprintln!("[sphice] full step {done}/{}: {msg}", self.total);
                    self.last_log = std::time::Instant::now();
                }
            }
        }
        Ok(())
    }
}

fn budget(file: &Path, out: Option<PathBuf>) -> Result<()> {
    let ck = Checkpoint::read(file)?;
    let sim = Simulation::from_checkpoint(&ck)?;
    let out =
        out.unwrap_or_else(|| file.with_file_name(format!("budget-d{:06.1}.csv", ck.t / DAY_S)));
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

fn sweep(file: &Path, out: Option<PathBuf>) -> Result<()> {
    let f = sphice::sweep::SweepFile::load(file)?;
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(format!("sweep-{}", f.sweep.name)));
    let n = f.variants()?.len();
    eprintln!(
        "[sphice] sweep `{}`: {n} variants on {} threads, output in {}",
        f.sweep.name,
        rayon::current_num_threads(),
        out.display()
    );
    let dir = file.parent().unwrap_or(Path::new("."));
    let s = sphice::sweep::run(&f, dir, &out, &|m| eprintln!("[sphice] {m}"))?;
    let failed = s.results.iter().filter(|r| r.status != "ok").count();
    eprintln!(
        "[sphice] sweep done: {} variants ({} run now, {failed} failed), {:.0} s; {} and {}",
        s.results.len(),
        s.ran,
        s.wall_s,
        out.join("sweep.csv").display(),
        out.join("sweep.md").display()
    );
    Ok(())
}

fn bench(scenario: &str, days: f64, lattices: bool, out: &Path) -> Result<()> {
    let total = (days * DAY_S / 43200.0).ceil() as usize;
    let mut progress = Progress::new(total);
    let b = sphice::bench::run(scenario, days, lattices, &mut |sim| {
        progress.call(sim).ok();
    })?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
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

/// A flag set by SIGINT or SIGTERM: the run finishes its full step, saves a checkpoint and
/// stops. A second signal aborts at once.
fn stop_on_signal() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            eprintln!("\n[sphice] second interrupt: aborting without a checkpoint");
            std::process::exit(130);
        }
        eprintln!(
            "\n[sphice] interrupt: finishing the current full step, then saving a checkpoint (interrupt again to abort)"
        );
    })
    .context("cannot install the SIGINT/SIGTERM handler")?;
    Ok(flag)
}

/// The `--set` overrides of `--assimilate PATH… [--withhold F] [--seed S]`, before the user's
/// own (which win).
fn assimilate_overrides(paths: &[String], withhold: Option<f64>, seed: Option<u64>) -> Vec<String> {
    if paths.is_empty() {
        return vec![];
    }
    let quoted = toml::Value::String(paths.join(";")).to_string();
    let mut set = vec![
        "assimilate.mode=\"velocity\"".to_string(),
        format!("assimilate.buoys={quoted}"),
    ];
    if let Some(f) = withhold {
        set.push(format!("assimilate.withhold_fraction={f:?}"));
    }
    if let Some(s) = seed {
        set.push(format!("assimilate.seed={s}"));
    }
    set
}

fn run(
    scenario_spec: &str,
    out: Option<PathBuf>,
    set: Vec<String>,
    days: Option<f64>,
    opts: &RunOptions,
) -> Result<PathBuf> {
    let mut cfg = scenario::load(scenario_spec, &set)?;
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(&cfg.scenario.name));
    if let Some(d) = days {
        cfg.set_days(d)?;
    }
    run_from(RunFrom::Start(cfg), &out, opts)?;
    Ok(out)
}

fn run_from(from: RunFrom, out: &Path, opts: &RunOptions) -> Result<()> {
    let (cfg, done) = match &from {
        RunFrom::Start(cfg) => (cfg.clone(), 0),
        RunFrom::Checkpoint(ck) => {
            let sim = Simulation::from_checkpoint(ck)?;
            (sim.cfg.clone(), sim.steps.len())
        }
    };
    let total = Simulation::new(cfg.clone())?.n_full_steps();
    let history = std::env::args().collect::<Vec<_>>().join(" ");
    eprintln!(
        "[sphice] scenario `{}`: {} to {}, output in {}",
        cfg.scenario.name,
        cfg.time.start,
        cfg.time.end,
        out.display()
    );
    let mut progress = Progress::new(total);
    progress.skip(done);
    let s = run_to_dir_with(from, out, &history, &mut [&mut progress], opts)?;
    eprintln!(
        "[sphice] done: {:.2} model days, {} sub-steps ({} rejected), {} rhs evaluations, {:.2} s wall; outputs in {}",
        s.model_days,
        s.substeps_accepted,
        s.substeps_rejected,
        s.rhs_evaluations,
        s.wall_seconds,
        out.display()
    );
    Ok(())
}

/// A date option as a file-name tag: `2024-01-01T06:00` → `2024-01-01T0600`, none → `start`.
fn date_tag(when: Option<&str>) -> String {
    when.unwrap_or("start").replace(':', "")
}

/// The default image path `DIR/STEM.png` (or `.svg`).
fn image_in(dir: &std::path::Path, stem: &str, svg: bool) -> PathBuf {
    dir.join(format!("{stem}.{}", if svg { "svg" } else { "png" }))
}

/// Run `cfg` into `dir` unless a complete run of the same configuration is there already.
fn companion(cfg: &sphice::config::Config, dir: &Path, what: &str) -> Result<()> {
    let same = sphice::config::Config::load(&dir.join("config.toml"), &[]).is_ok_and(|c| &c == cfg)
        && std::fs::read_to_string(dir.join("run.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|j| j["status"] == "complete");
    if same {
        eprintln!("[sphice] {what} baseline: reusing {}", dir.display());
        return Ok(());
    }
    eprintln!(
        "[sphice] {what} baseline: running it into {}",
        dir.display()
    );
    run_from(RunFrom::Start(cfg.clone()), dir, &RunOptions::default())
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

/// Validate a run directory, running its free-drift companion (and, for an assimilated run,
/// its unassimilated companion) first when needed.
fn validate(
    run_dir: &std::path::Path,
    buoys: &[PathBuf],
    free_drift: Option<PathBuf>,
    no_free_drift: bool,
    unassimilated: Option<PathBuf>,
    withheld: Option<(f64, u64)>,
) -> Result<()> {
    let cfg = sphice::config::Config::load(&run_dir.join("config.toml"), &[])
        .with_context(|| format!("{} is not a run directory", run_dir.display()))?;
    let fd_dir = if no_free_drift {
        None
    } else if let Some(d) = free_drift {
        Some(d)
    } else {
        let dir = run_dir.join("free-drift");
        companion(
            &sphice::validate::free_drift_config(&cfg),
            &dir,
            "free-drift (same configuration, internal stress off)",
        )?;
        Some(dir)
    };
    let ua_dir = if cfg.assimilate.mode == sphice::config::AssimilateMode::None {
        None
    } else if let Some(d) = unassimilated {
        Some(d)
    } else {
        let mut c = cfg.clone();
        c.assimilate = Default::default();
        let dir = run_dir.join("unassimilated");
        companion(
            &c,
            &dir,
            "unassimilated (same configuration, no assimilation)",
        )?;
        Some(dir)
    };
    let buoys = (!buoys.is_empty()).then_some(buoys);
    let extras = sphice::validate::Extras {
        free_drift: fd_dir.as_deref(),
        unassimilated: ua_dir.as_deref(),
        withheld,
    };
    let v = sphice::validate::validate_dir_with(
        run_dir,
        buoys,
        &extras,
        &sphice::validate::Options::default(),
    )?;
    eprintln!(
        "[sphice] validation against {} buoy-days ({}), {}:\n{}",
        v.counts.used,
        v.buoys,
        v.scored_buoys.note,
        sphice::validate::report::headline(&v)
    );
    eprintln!(
        "[sphice] wrote validation.json, validation.md and validation_*.png in {}",
        run_dir.display()
    );
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    // The whole command runs on a worker of the thread pool (RAYON_NUM_THREADS, default one
    // per core): with one thread the parallel loops then run inline, without a hand-over to
    // the pool and back at every loop (futex wake-ups: ~4 % of a one-thread Arctic run).
    let result = match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool.install(|| command(cli)),
        Err(e) => Err(anyhow::anyhow!("cannot start the thread pool: {e}")),
    };
    if let Err(e) = result {
        if let Some(i) = e.downcast_ref::<sphice::simulation::Interrupted>() {
            eprintln!("[sphice] {i}");
            std::process::exit(130);
        }
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// Carry out the parsed command.
fn command(cli: Cli) -> Result<()> {
    match cli.command {
        Some(Command::Run {
            scenario,
            out,
            set,
            days,
            checkpoint_every,
            restart,
            assimilate,
            withhold,
            seed,
        }) => (|| {
            let opts = RunOptions {
                checkpoint_every_s: checkpoint_every
                    .as_deref()
                    .map(sphice::simulation::checkpoint::parse_duration)
                    .transpose()
                    .context("--checkpoint-every")?,
                stop: Some(stop_on_signal()?),
            };
            match restart {
                Some(file) => {
                    let ck = Checkpoint::read(&file)?;
                    let out = out.unwrap_or_else(|| {
                        file.parent().map_or(PathBuf::from("."), Path::to_path_buf)
                    });
                    eprintln!(
                        "[sphice] restarting from {} at model day {:.1}",
                        file.display(),
                        ck.t / DAY_S
                    );
                    run_from(RunFrom::Checkpoint(Box::new(ck)), &out, &opts)
                }
                None => {
                    let mut all = assimilate_overrides(&assimilate, withhold, seed);
                    all.extend(set);
                    run(
                        scenario.as_deref().unwrap_or_default(),
                        out,
                        all,
                        days,
                        &opts,
                    )
                    .map(|_| ())
                }
            }
        })(),
        Some(Command::Validate {
            run_dir,
            buoys,
            free_drift,
            no_free_drift,
            unassimilated,
            withhold,
            seed,
        }) => validate(
            &run_dir,
            &buoys,
            free_drift,
            no_free_drift,
            unassimilated,
            withhold.map(|f| (f, seed)),
        ),
        Some(Command::Prep { what }) => prep(what),
        Some(Command::Compare { run_a, run_b, out }) => compare(&run_a, &run_b, out),
        Some(Command::Grid {
            run_dir,
            spacing,
            length,
            every,
            daily,
            out,
        }) => (|| {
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
        })(),
        Some(Command::Plot {
            what:
                Plot::Trajectories {
                    dir,
                    from,
                    days,
                    animate: true,
                    out,
                    ..
                },
        }) => {
            let out = out.unwrap_or_else(|| dir.join("animation"));
            sphice::plot::maps::animate_trajectories(&dir, from.as_deref(), days, &out)
                .map(|n| eprintln!("[sphice] wrote {n} frames in {}", out.display()))
        }
        Some(Command::Plot {
            what:
                Plot::Trajectories {
                    dir,
                    from,
                    days,
                    grid_mean,
                    out,
                    svg,
                    ..
                },
        }) => {
            let stem = format!(
                "trajectories_{}_{days}d{}",
                date_tag(from.as_deref()),
                if grid_mean { "_mean" } else { "" }
            );
            let out = out.unwrap_or_else(|| image_in(&dir, &stem, svg));
            sphice::plot::maps::plot_trajectories(&dir, from.as_deref(), days, grid_mean, &out, svg)
                .map(|()| eprintln!("[sphice] wrote {}", out.display()))
        }
        Some(Command::Plot {
            what:
                Plot::Origins {
                    dir,
                    time,
                    out,
                    svg,
                },
        }) => {
            let stem = format!("origins_{}", date_tag(time.as_deref()));
            let out = out.unwrap_or_else(|| image_in(&dir, &stem, svg));
            sphice::plot::maps::plot_origins(&dir, time.as_deref(), &out, svg)
                .map(|()| eprintln!("[sphice] wrote {}", out.display()))
        }
        Some(Command::Plot {
            what:
                Plot::Field {
                    dir,
                    var,
                    time,
                    spacing,
                    out,
                    svg,
                },
        }) => (|| {
            let spacing = sphice::grid::parse_length(&spacing)?;
            let stem = format!("field_{var}_{}", date_tag(time.as_deref()));
            let out = out.unwrap_or_else(|| image_in(&dir, &stem, svg));
            sphice::plot::maps::plot_field(&dir, &var, time.as_deref(), spacing, &out, svg)?;
            eprintln!("[sphice] wrote {}", out.display());
            Ok(())
        })(),
        Some(Command::Plot {
            what: Plot::Domain { dir, out, svg },
        }) => {
            let out = out.unwrap_or_else(|| image_in(&dir, "domain", svg));
            let opts = sphice::plot::DomainPlot {
                svg,
                ..Default::default()
            };
            sphice::plot::plot_domain(&dir, &out, &opts).map(|()| {
                eprintln!("[sphice] wrote {}", out.display());
            })
        }
        Some(Command::Bench {
            days,
            scenario,
            no_lattices,
            out,
        }) => bench(&scenario, days, !no_lattices, &out),
        Some(Command::Sweep { file, out }) => sweep(&file, out),
        Some(Command::Budget { checkpoint, out }) => budget(&checkpoint, out),
        Some(Command::Config { scenario, set }) => scenario::load(&scenario, &set)
            .and_then(|c| c.to_toml())
            .map(|t| print!("{t}")),
        None => {
            eprintln!(
                "[sphice] no command given: running the default scenario `{}` (see `sphice --help`)",
                scenario::DEFAULT
            );
            run(
                scenario::DEFAULT,
                None,
                vec![],
                None,
                &RunOptions {
                    stop: stop_on_signal().ok(),
                    ..Default::default()
                },
            )
            .and_then(|dir| validate(&dir, &[], None, false, None, None))
        }
    }
}
