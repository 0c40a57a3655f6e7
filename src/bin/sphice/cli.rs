//! The parsed command line: `sphice [COMMAND]`. Each command's flags, and their help texts,
//! live with the command in its own module; this enum only names the commands and says what
//! each does (the one-line help of `sphice --help`).

use clap::{Parser, Subcommand};

use crate::bench::BenchArgs;
use crate::budget::BudgetArgs;
use crate::compare::CompareArgs;
use crate::config::ConfigArgs;
use crate::grid::GridArgs;
use crate::plot::Plot;
use crate::prep::Prep;
use crate::run::RunArgs;
use crate::sweep::SweepArgs;
use crate::validate::{RidgingArgs, ValidateArgs};

#[derive(Parser)]
#[command(
    name = "sphice",
    version,
    about = "Lagrangian SPH sea-ice model (after Lindsay & Stern 2004)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand)]
pub enum Command {
    /// Run a scenario (a TOML file, or a built-in name: arctic-2024, free-drift, box, mehlmann).
    Run(RunArgs),
    /// Run a parameter sweep (e.g. sweeps/paper-tables.toml): every variant in parallel,
    /// validated against the buoys; writes DIR/sweep.csv and DIR/sweep.md. Resumes: variants
    /// already done (same configuration) are not run again.
    Sweep(SweepArgs),
    /// The budget of a run so far, from one of its checkpoints: writes budget.csv (default:
    /// beside the checkpoint, budget-dDDDD.D.csv) and prints the year-by-year table (cells,
    /// winter maximum and summer minimum ice area, mean thickness, export).
    Budget(BudgetArgs),
    /// Time the fixed performance case: 30 days of arctic-2024 (sub-steps, rhs evaluations, ns
    /// per cell per rhs evaluation, wall seconds per model-year), and the rhs cost per cell on
    /// box lattices of 676 to 40 000 cells. Prints a table and writes bench.json.
    Bench(BenchArgs),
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
    /// Score a run against drifting buoys (docs/validation.md): writes validation.json, validation.md and
    /// figures into the run directory. Runs the free-drift baseline into RUN_DIR/free-drift
    /// unless it is there already, given with --free-drift, or turned off.
    Validate(ValidateArgs),
    /// Score a run of the 1-D ridging case (scenarios/ridging*.toml) against its analytic steady
    /// state: prints the score and writes RUN_DIR/ridging.json.
    ValidateRidging(RidgingArgs),
    /// Interpolate a run's u, v, h and A to a regular EPSG:3413 grid (SPH eq 2) and write a
    /// CF-1.8 NetCDF file (default RUN_DIR/grid.nc).
    Grid(GridArgs),
    /// How far the same cells of two runs of one scenario drift apart (e.g. two integrators,
    /// tolerances or parameter values): mean, RMS and largest separation at each output time,
    /// by cell id. Prints a table and writes a CSV (default RUN_B/compare.csv).
    Compare(CompareArgs),
    /// Print a scenario's resolved configuration (every default filled in).
    Config(ConfigArgs),
}
