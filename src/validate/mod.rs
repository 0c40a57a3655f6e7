//! Validation against drifting buoys (Lindsay & Stern 2004 §3a, docs/model.md §10): daily buoy
//! velocities from 00 UTC positions, daily-mean model velocities SPH-interpolated to the buoy
//! mid-points, the statistics of [`stats`], seasons, and the baselines that give the model's
//! skill a meaning: the wind itself through the Thomas (1999) linear model, and free drift.

pub mod compare;
pub mod figures;
pub mod matching;
pub mod report;
pub mod ridging;
pub mod scores;
pub mod stats;

use anyhow::{Result, bail};

use crate::geo::Projection;
pub use crate::io::daily::{ModelDay, model_days};
use crate::io::trajectories::Trajectories;
pub use matching::*;
pub use scores::*;

/// The free-drift companion of a run: the same configuration with the internal stress off.
pub fn free_drift_config(cfg: &crate::config::Config) -> crate::config::Config {
    let mut c = cfg.clone();
    c.physics.rheology = crate::config::RheologyKind::FreeDrift;
    c.scenario.name = format!("{}-free-drift", cfg.scenario.name);
    c
}

/// Companion runs and the buoy subset of [`validate_dir_with`].
#[derive(Debug, Clone, Copy, Default)]
pub struct Extras<'a> {
    /// A free-drift run of the same configuration (baseline `free_drift`).
    pub free_drift: Option<&'a std::path::Path>,
    /// The same configuration without assimilation (baseline `unassimilated`), matched to the
    /// same buoy-days as the run.
    pub unassimilated: Option<&'a std::path::Path>,
    /// Score only the buoys this split (fraction, seed) withholds. Default: the run's own
    /// split when it assimilated buoys.
    pub withheld: Option<(f64, u64)>,
}

/// Validate the run in `dir` against `buoys` (raw IABP files or a prepared file; default the
/// run's own `forcing.buoys`), with the free-drift run in `free_drift_dir` as a baseline, and
/// write `validation.json`, `validation.md` and the figures into `dir`.
pub fn validate_dir(
    dir: &std::path::Path,
    buoys: Option<&[std::path::PathBuf]>,
    free_drift_dir: Option<&std::path::Path>,
    opts: &Options,
) -> Result<Validation> {
    let extras = Extras {
        free_drift: free_drift_dir,
        ..Default::default()
    };
    validate_dir_with(dir, buoys, &extras, opts)
}

/// [`validate_dir`] with companion runs and a buoy subset. A run that assimilated buoys is
/// scored only on the buoys its split withheld; when it withheld none, the report says that
/// the scores are not independent.
pub fn validate_dir_with(
    dir: &std::path::Path,
    buoys: Option<&[std::path::PathBuf]>,
    extras: &Extras,
    opts: &Options,
) -> Result<Validation> {
    use anyhow::Context;
    let cfg = crate::config::Config::read(&dir.join("config.toml"), &[])
        .with_context(|| format!("{} is not a run directory", dir.display()))?;
    let opts = &opts.for_spacing(cfg.grid.dx_m);
    let traj = Trajectories::read(&dir.join("trajectories.nc"))?;
    let (records, source) = match buoys {
        Some(paths) => (
            crate::io::iabp::read_records(paths)?,
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" "),
        ),
        None => (
            crate::io::iabp::read_records_of_key(&cfg.forcing.buoys, "forcing.buoys")?,
            cfg.forcing.buoys.clone(),
        ),
    };
    let a = &cfg.assimilate;
    let assimilated = a.mode != crate::config::AssimilateMode::None;
    let split = match extras.withheld {
        Some((f, seed)) => Some(crate::assimilate::Split::of(&records, f, seed)),
        None if assimilated
            && (a.withhold_fraction > 0.0
                || a.withheld_ids.as_ref().is_some_and(|w| !w.is_empty())) =>
        {
            Some(crate::assimilate::Split::for_config(a, &records))
        }
        None => None,
    };
    let (records, scored) = match split {
        Some(split) => {
            let (kept, scored) = withheld_records(records, &split);
            (kept, Some(scored))
        }
        None if assimilated => (
            records,
            Some(ScoredBuoys::all(
                "scored on all buoys, which the run assimilated: NOT an independent score (run with --withhold)",
            )),
        ),
        // validate's own: all buoys
        None => (records, None),
    };
    let proj = Projection::from_section(&cfg.geo);
    let wind = crate::forcing::from_section(
        &cfg.forcing_setting(),
        &cfg.wind,
        crate::forcing::Role::Wind,
    )
    .context("the run's wind, for the wind baseline")?;
    let read = |d: &std::path::Path, what: &str| {
        Trajectories::read(&d.join("trajectories.nc")).with_context(|| format!("the {what} run"))
    };
    let fd = extras
        .free_drift
        .map(|d| read(d, "free-drift"))
        .transpose()?;
    let (mut v, matched) = validate(&traj, &records, &proj, wind.as_ref(), fd.as_ref(), opts)?;
    if let Some(d) = extras.unassimilated {
        let ua = read(d, "unassimilated")?;
        let buoy_days: Vec<BuoyDay> = matched.iter().map(|m| m.buoy.clone()).collect();
        let mut c = BuoyCounts::default();
        let m = match_days(&buoy_days, &model_days(&ua), opts, &mut c);
        // the same cells and days give the same buoy-days, give or take one at the edge of
        // the pack; anything else is another run
        if 10 * m.len() < 9 * buoy_days.len() {
            bail!(
                "the unassimilated run {} matches {} of the run's {} buoy-days: it is not a companion of the same cells and days",
                d.display(),
                m.len(),
                buoy_days.len()
            );
        }
        if let Some(s) = score(&model_pairs(&m), opts) {
            v.baselines.insert("unassimilated".to_string(), s);
        }
    }
    v.run_dir = dir.display().to_string();
    v.buoys = source;
    if let Some(scored) = scored {
        v.scored_buoys = scored;
    }
    let geo_path = dir.join("domain.geojson");
    let geography = if geo_path.exists() {
        Some(crate::plot::inputs::read_domain_geojson(&geo_path)?)
    } else {
        None
    };
    report::write(dir, &v, &matched, &cfg.scenario.name, geography.as_ref())?;
    Ok(v)
}

#[cfg(test)]
mod tests;
