//! The progress of a run: a bar on a terminal, a plain log line every few seconds otherwise.

use std::io::IsTerminal;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use sphice::config::DAY_S;
use sphice::simulation::{Callback, Simulation};

/// Progress: a bar on a terminal, plain log lines otherwise.
pub struct Progress {
    bar: Option<ProgressBar>,
    total: usize,
    last_log: std::time::Instant,
}

impl Progress {
    /// Count `done` full steps as already made (a restarted run).
    pub fn skip(&mut self, done: usize) {
        if let Some(b) = &self.bar {
            b.set_position(done as u64);
        }
    }

    /// Progress through `total` full steps.
    pub fn new(total: usize) -> Self {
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
