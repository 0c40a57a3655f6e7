//! The `sphice` command line: a thin layer over the library. `main` parses the arguments
//! ([`cli`]), runs the command on the thread pool and turns an error into the exit code (130
//! for an interrupted run, 1 otherwise); each command lives in its own module.

mod bench;
mod budget;
mod cli;
mod compare;
mod config;
mod grid;
mod plot;
mod prep;
mod progress;
mod run;
mod signals;
mod sweep;
mod validate;

use anyhow::Result;
use clap::Parser;

use cli::{Cli, Command};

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
        Some(Command::Run(args)) => args.execute(),
        Some(Command::Validate(args)) => args.execute(),
        Some(Command::ValidateRidging(args)) => args.execute(),
        Some(Command::Prep { what }) => prep::prep(what),
        Some(Command::Compare(args)) => args.execute(),
        Some(Command::Grid(args)) => args.execute(),
        Some(Command::Plot { what }) => plot::plot(what),
        Some(Command::Bench(args)) => args.execute(),
        Some(Command::Sweep(args)) => args.execute(),
        Some(Command::Budget(args)) => args.execute(),
        Some(Command::Config(args)) => args.execute(),
        None => run::default_command(),
    }
}
