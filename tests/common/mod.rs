//! What the integration tests share (`mod common;` in each test file): scratch directories
//! under the system's temporary directory, short runs of a scenario, and reading a run's
//! outputs back.

// Each test file is its own crate and uses only some of these.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use sphice::config::Config;
use sphice::io::trajectories::Trajectories;

/// `TMP/sphice-TAG-PID`: this test process's scratch path for `tag`, neither created nor
/// emptied (for a directory that several tests of one file share).
pub fn scratch_path(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sphice-{tag}-{}", std::process::id()))
}

/// A fresh, empty scratch directory: [`scratch_path`] removed if it is there, then created.
pub fn scratch(tag: &str) -> PathBuf {
    let dir = scratch_path(tag);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Remove a scratch directory and all in it; nothing if it is not there.
pub fn clean(dir: &Path) {
    let _ = std::fs::remove_dir_all(dir);
}

/// A scenario (file or built-in name) with `--set`-style overrides, cut to its first `days`
/// days.
pub fn config(scenario: &str, set: &[&str], days: f64) -> Config {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let mut cfg = sphice::scenario::read(scenario, &set).unwrap();
    cfg.set_days(days).unwrap();
    cfg
}

/// Run `cfg` into `dir` (history "test", no callbacks); the run summary (run.json).
pub fn run_into(cfg: Config, dir: &Path) -> sphice::simulation::RunSummary {
    sphice::simulation::run_to_dir(cfg, dir, "test", &mut []).unwrap()
}

/// The `trajectories.nc` of a run directory.
pub fn trajectories(dir: &Path) -> Trajectories {
    Trajectories::read(&dir.join("trajectories.nc")).unwrap()
}

/// A JSON file (run.json, validation.json, ...).
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}
