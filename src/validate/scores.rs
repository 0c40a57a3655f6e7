//! Scoring the matched buoy-days: the statistics of [`super::stats`] for the model and the
//! wind baselines (Thomas 1999's linear model, one fit and one per bin and month), the daily
//! series, the scored buoy subset, and [`validate`], which puts them together.

use std::collections::BTreeMap;

use anyhow::{Result, bail};
use chrono::NaiveDateTime;
use serde::Serialize;

use super::matching::{
    BuoyCounts, Matched, Options, SEASONS, buoy_days, daily_wind, in_season, match_days, pair,
};
use super::stats::{self, C, Fit, Pair, Stats, complex_fit};
use crate::config::DAY_S;
use crate::forcing::VectorField;
use crate::geo::Projection;
use crate::io::daily::{ModelDay, model_days};
use crate::io::iabp::BuoyRecord;
use crate::io::trajectories::Trajectories;

/// Statistics overall and per season.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scored {
    /// Overall.
    #[serde(flatten)]
    pub all: Stats,
    /// Per season (only seasons with at least 3 pairs).
    pub seasons: BTreeMap<String, Stats>,
    /// Per month of the mid-points, "YYYY-MM" (only months with at least 3 pairs).
    pub months: BTreeMap<String, Stats>,
}

/// Score pairs overall, per season and per month.
pub fn score(pairs: &[Pair], opts: &Options) -> Option<Scored> {
    let all = stats::stats(pairs, opts.bin_m, opts.min_per_bin)?;
    let mut seasons = BTreeMap::new();
    for (name, months) in SEASONS {
        let sub: Vec<Pair> = pairs
            .iter()
            .filter(|p| in_season((p.month.rem_euclid(12) + 1) as u32, months))
            .copied()
            .collect();
        if let Some(s) = stats::stats(&sub, opts.bin_m, opts.min_per_bin) {
            seasons.insert(name.to_string(), s);
        }
    }
    let mut by_month: BTreeMap<i32, Vec<Pair>> = BTreeMap::new();
    for p in pairs {
        by_month.entry(p.month).or_default().push(*p);
    }
    let months = by_month
        .into_iter()
        .filter_map(|(key, sub)| {
            let s = stats::stats(&sub, opts.bin_m, opts.min_per_bin)?;
            let name = format!("{:04}-{:02}", key.div_euclid(12), key.rem_euclid(12) + 1);
            Some((name, s))
        })
        .collect();
    Some(Scored {
        all,
        seasons,
        months,
    })
}

/// The model's pairs.
pub fn model_pairs(matched: &[Matched]) -> Vec<Pair> {
    matched.iter().map(|m| pair(m, m.model)).collect()
}

/// The Thomas (1999) linear model: buoy velocity = c·wind + D, one fit over all pairs.
pub fn wind_single_fit(matched: &[Matched], wind: &[C]) -> Option<(Fit, Vec<Pair>)> {
    let z: Vec<C> = matched.iter().map(|m| m.buoy.vel).collect();
    let fit = complex_fit(wind, &z)?;
    let pairs = matched
        .iter()
        .zip(wind)
        .map(|(m, g)| pair(m, fit.predict(*g)))
        .collect();
    Some((fit, pairs))
}

/// The Thomas (1999) linear model fitted separately in each 160-km × 1-month bin with at least
/// `min_per_bin` pairs; pairs in smaller bins are left out.
pub fn wind_binned_fit(matched: &[Matched], wind: &[C], opts: &Options) -> Vec<Pair> {
    let mut groups: BTreeMap<(i64, i64, i32), Vec<usize>> = BTreeMap::new();
    for (k, m) in matched.iter().enumerate() {
        groups
            .entry(stats::bin_of(&pair(m, [0.0; 2]), opts.bin_m))
            .or_default()
            .push(k);
    }
    let mut out = vec![];
    for idx in groups.values() {
        if idx.len() < opts.min_per_bin {
            continue;
        }
        let g: Vec<C> = idx.iter().map(|&k| wind[k]).collect();
        let z: Vec<C> = idx.iter().map(|&k| matched[k].buoy.vel).collect();
        if let Some(fit) = complex_fit(&g, &z) {
            out.extend(idx.iter().map(|&k| pair(&matched[k], fit.predict(wind[k]))));
        }
    }
    out
}

/// One day of the time series (the paper's Fig. 7).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DailyRow {
    /// 00 UTC of the day.
    pub day: String,
    /// Days since the run start.
    pub day_of_run: f64,
    /// Pairs.
    pub n: usize,
    /// Speed bias, m/s (NaN → null without pairs).
    pub speed_bias_ms: Option<f64>,
    /// RMSD, m/s.
    pub rmsd_ms: Option<f64>,
    /// Mean model thickness over all cells, m.
    pub mean_h_m: f64,
}

/// The daily time series of N, speed bias, RMSD and mean model thickness.
pub fn daily_series(
    matched: &[Matched],
    days: &BTreeMap<NaiveDateTime, ModelDay>,
    start: NaiveDateTime,
) -> Vec<DailyRow> {
    let mut by_day: BTreeMap<NaiveDateTime, Vec<Pair>> = BTreeMap::new();
    for m in matched {
        by_day.entry(m.buoy.t0).or_default().push(pair(m, m.model));
    }
    days.iter()
        .map(|(t, d)| {
            let ps = by_day.get(t).map(Vec::as_slice).unwrap_or(&[]);
            let n = ps.len();
            let (bias, rmsd) = if n == 0 {
                (None, None)
            } else {
                (Some(stats::speed_bias(ps)), Some(stats::rmsd(ps)))
            };
            DailyRow {
                day: crate::config::format_time(*t),
                day_of_run: (*t - start).num_seconds() as f64 / DAY_S,
                n,
                speed_bias_ms: bias,
                rmsd_ms: rmsd,
                mean_h_m: if d.h.is_empty() {
                    0.0
                } else {
                    d.h.iter().sum::<f64>() / d.h.len() as f64
                },
            }
        })
        .collect()
}

/// Everything `validation.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct Validation {
    /// The model's scores.
    #[serde(flatten)]
    pub model: Scored,
    /// Baselines: `wind_single_fit`, `wind_binned_fit`, `free_drift` (when run).
    pub baselines: BTreeMap<String, Scored>,
    /// The single Thomas fit: buoy = c·wind + D.
    pub wind_fit: Option<Fit>,
    /// What was left out.
    pub counts: BuoyCounts,
    /// Free-drift run's counts, when scored.
    pub free_drift_counts: Option<BuoyCounts>,
    /// Settings.
    pub options: Options,
    /// Season definitions, months [from, to].
    pub season_months: BTreeMap<String, [u32; 2]>,
    /// The run directory and the buoy source.
    pub run_dir: String,
    /// The buoy input.
    pub buoys: String,
    /// Daily time series.
    pub daily: Vec<DailyRow>,
    /// Which buoys were scored: all, or only those an assimilation split withheld.
    pub scored_buoys: ScoredBuoys,
}

/// Which buoys a validation scored: every buoy, or only the buoys the split of an
/// assimilated run (or of `sphice validate --withhold`) withheld, so that no run scores itself
/// on what it assimilated.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ScoredBuoys {
    /// `all` or `withheld`.
    pub set: String,
    /// The split's withheld fraction (0: none).
    pub withhold_fraction: f64,
    /// The split's seed.
    pub seed: u64,
    /// Ids of the buoys scored when only the withheld ones are.
    pub withheld_ids: Vec<String>,
    /// Buoys left out of the scores because the run assimilated them.
    pub assimilated_left_out: usize,
    /// A sentence for the report.
    pub note: String,
}

impl ScoredBuoys {
    /// Every buoy scored, with `note` for the report.
    pub fn all(note: &str) -> ScoredBuoys {
        ScoredBuoys {
            set: "all".into(),
            note: note.into(),
            ..Default::default()
        }
    }
}

/// Keep only the records of the buoys `split` withholds; the [`ScoredBuoys`] says what was
/// kept.
pub fn withheld_records(
    records: Vec<BuoyRecord>,
    split: &crate::assimilate::Split,
) -> (Vec<BuoyRecord>, ScoredBuoys) {
    let (fraction, seed) = (split.fraction, split.seed);
    let kept: Vec<BuoyRecord> = records
        .into_iter()
        .filter(|r| split.is_withheld(&r.id))
        .collect();
    let note = format!(
        "scored on the {} buoys withheld from the assimilation (fraction {fraction}, seed {seed}); {} assimilated buoys left out",
        split.withheld.len(),
        split.assimilated.len()
    );
    (
        kept,
        ScoredBuoys {
            set: "withheld".into(),
            withhold_fraction: fraction,
            seed,
            assimilated_left_out: split.assimilated.len(),
            withheld_ids: split.withheld.clone(),
            note,
        },
    )
}

/// Validate a run: its trajectories, the buoy records, the wind field that drove it and,
/// optionally, a free-drift companion run's trajectories.
pub fn validate(
    traj: &Trajectories,
    records: &[BuoyRecord],
    proj: &Projection,
    wind: &dyn VectorField,
    free_drift: Option<&Trajectories>,
    opts: &Options,
) -> Result<(Validation, Vec<Matched>)> {
    let mut counts = BuoyCounts::default();
    let buoys = buoy_days(records, proj, opts, &mut counts);
    // the free-drift run is matched to the same buoy-days, from the same counts
    let buoy_counts = counts.clone();
    let days = model_days(traj);
    if days.is_empty() {
        bail!(
            "the run has no whole day from 00 UTC to 00 UTC (snapshots every {} s from {})",
            traj.times_s
                .get(1)
                .map(|t| t - traj.times_s[0])
                .unwrap_or(0.0),
            crate::config::format_time(traj.start)
        );
    }
    let matched = match_days(&buoys, &days, opts, &mut counts);
    let Some(model) = score(&model_pairs(&matched), opts) else {
        bail!(
            "fewer than 3 buoy-days match the run ({} buoy-days formed, {} outside the run's days, {} far from the cells)",
            counts.days,
            counts.outside_run,
            counts.far_from_cells
        );
    };
    let winds: Vec<C> = matched
        .iter()
        .map(|m| daily_wind(wind, traj.start, &m.buoy))
        .collect();
    let mut baselines = BTreeMap::new();
    let mut wind_fit = None;
    if let Some((fit, pairs)) = wind_single_fit(&matched, &winds) {
        wind_fit = Some(fit);
        if let Some(s) = score(&pairs, opts) {
            baselines.insert("wind_single_fit".to_string(), s);
        }
    }
    if let Some(s) = score(&wind_binned_fit(&matched, &winds, opts), opts) {
        baselines.insert("wind_binned_fit".to_string(), s);
    }
    let mut free_drift_counts = None;
    if let Some(fd) = free_drift {
        let mut c = buoy_counts;
        let m = match_days(&buoys, &model_days(fd), opts, &mut c);
        if let Some(s) = score(&model_pairs(&m), opts) {
            baselines.insert("free_drift".to_string(), s);
        }
        free_drift_counts = Some(c);
    }
    let daily = daily_series(&matched, &days, traj.start);
    Ok((
        Validation {
            model,
            baselines,
            wind_fit,
            counts,
            free_drift_counts,
            options: *opts,
            season_months: SEASONS.iter().map(|(n, m)| (n.to_string(), *m)).collect(),
            run_dir: String::new(),
            buoys: String::new(),
            daily,
            scored_buoys: ScoredBuoys::all("scored on all buoys"),
        },
        matched,
    ))
}
