//! `sphice sweep`: run a sweep file's variants in parallel and validate them.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub struct SweepArgs {
    /// The sweep file.
    file: PathBuf,
    /// Output directory (default: out/sweep-NAME).
    #[arg(long)]
    out: Option<PathBuf>,
}

impl SweepArgs {
    /// `sphice sweep FILE`: run what is not done yet, then say where the tables are.
    pub fn execute(self) -> Result<()> {
        let file = &self.file;
        let f = sphice::sweep::SweepFile::read(file)?;
        let out = self
            .out
            .unwrap_or_else(|| PathBuf::from("out").join(format!("sweep-{}", f.sweep.name)));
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
}
