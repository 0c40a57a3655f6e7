//! Validation against drifting buoys (Lindsay & Stern 2004 §3a, SPEC §10): daily buoy
//! velocities from 00 UTC positions, daily-mean model velocities SPH-interpolated to the buoy
//! mid-points, the statistics of [`stats`], seasons, and the baselines that give the model's
//! skill a meaning: the wind itself through the Thomas (1999) linear model, and free drift.

pub mod report;
pub mod stats;

use std::collections::{BTreeMap, HashMap};

use anyhow::{Result, bail};
use chrono::{Datelike, NaiveDateTime, Timelike};
use serde::Serialize;

use crate::config::{DAY_S, KernelKind};
use crate::forcing::VectorField;
use crate::geo::Projection;
use crate::io::iabp::BuoyRecord;
use crate::io::trajectories::Trajectories;
use crate::sph::{Gaussian, Kernel};
use stats::{C, Fit, Pair, Stats, complex_fit};

/// Settings of the validation (SPEC §10 defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Options {
    /// SPH length scale of the interpolation to the buoys, m (100 km).
    pub length_m: f64,
    /// Model cells in the interpolation (20 at the paper's 100-km spacing; see
    /// [`Options::for_spacing`]).
    pub neighbours: usize,
    /// Bin size of the binned statistics, m (160 km).
    pub bin_m: f64,
    /// Fewest pairs for a bin to enter the medians (10).
    pub min_per_bin: usize,
    /// Daily buoy speeds above this are bad fixes, m/s (1.0).
    pub max_buoy_speed_ms: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            length_m: 100e3,
            neighbours: 20,
            bin_m: 160e3,
            min_per_bin: 10,
            max_buoy_speed_ms: 1.0,
        }
    }
}

impl Options {
    /// The options for a run at cell spacing `dx_m`. SPEC §10's 20 nearest cells are those of
    /// the paper's 100-km lattice: they reach 2.5L, where the kernel's weight has fallen to
    /// e^−6. At a finer spacing the same 20 cells reach only 2.5Δx, and the un-normalised sum
    /// loses the rest of the kernel (at 25 km it returned 0.33 of a uniform flow, and the
    /// 25-km run scored a −56 % speed bias). So the count grows as (100 km/Δx)², never
    /// below the configured one; at 100 km it is unchanged.
    pub fn for_spacing(self, dx_m: f64) -> Options {
        let scaled = (self.neighbours as f64 * (REFERENCE_SPACING_M / dx_m).powi(2)).round();
        Options {
            neighbours: self.neighbours.max(scaled as usize),
            ..self
        }
    }
}

/// The cell spacing SPEC §10's interpolation was written for (the paper's 100 km), m.
pub const REFERENCE_SPACING_M: f64 = 100e3;

/// The seasons of the report: winter October–May, summer June–September. The paper gives no
/// definition; its 1993–97 split, N = 28 239 winter to 14 314 summer, is 8 months to 4.
pub const SEASONS: [(&str, [u32; 2]); 2] = [("winter", [10, 5]), ("summer", [6, 9])];

/// Whether month `m` (1–12) lies in the season [from, to] (wrapping over the year end).
pub fn in_season(m: u32, [from, to]: [u32; 2]) -> bool {
    if from <= to {
        (from..=to).contains(&m)
    } else {
        m >= from || m <= to
    }
}

/// One buoy-day: the daily velocity from two 00 UTC positions.
#[derive(Debug, Clone, PartialEq)]
pub struct BuoyDay {
    /// Buoy id.
    pub id: String,
    /// 00 UTC of the first day.
    pub t0: NaiveDateTime,
    /// Plane position of the mid-point, m.
    pub xy: [f64; 2],
    /// Velocity in plane axes, true m/s.
    pub vel: C,
}

impl BuoyDay {
    /// The month key of the mid-point (year·12 + month − 1).
    pub fn month(&self) -> i32 {
        let t = self.t0 + chrono::Duration::hours(12);
        t.year() * 12 + t.month0() as i32
    }
}

/// What was left out of the buoy-days, and why.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct BuoyCounts {
    /// Buoys read.
    pub buoys: usize,
    /// Buoy-days formed from two 00 UTC records.
    pub days: usize,
    /// Buoy-days of buoys flagged stationary (landfast), left out.
    pub stationary: usize,
    /// Buoy-days of buoys flagged on land, left out.
    pub on_land: usize,
    /// Buoy-days faster than `max_buoy_speed_ms`, left out as bad fixes.
    pub too_fast: usize,
    /// Buoy-days outside the run's days.
    pub outside_run: usize,
    /// Buoy-days farther than one L from every model cell.
    pub far_from_cells: usize,
    /// Buoy-days used.
    pub used: usize,
}

/// Daily buoy velocities: from each pair of 00 UTC records a day apart, the displacement in
/// the plane divided by the map factor at the mid-point (true metres) over 86 400 s.
pub fn buoy_days(
    records: &[BuoyRecord],
    proj: &Projection,
    opts: &Options,
    counts: &mut BuoyCounts,
) -> Vec<BuoyDay> {
    let mut by_id: BTreeMap<&str, Vec<&BuoyRecord>> = BTreeMap::new();
    for r in records {
        by_id.entry(&r.id).or_default().push(r);
    }
    counts.buoys = by_id.len();
    let mut out = vec![];
    for (id, recs) in by_id {
        let at: HashMap<NaiveDateTime, &BuoyRecord> = recs.iter().map(|r| (r.time, *r)).collect();
        let mut times: Vec<NaiveDateTime> = at
            .keys()
            .copied()
            .filter(|t| t.hour() == 0 && t.minute() == 0)
            .collect();
        times.sort_unstable();
        for t0 in times {
            let Some(b) = at.get(&(t0 + chrono::Duration::days(1))) else {
                continue;
            };
            let a = at[&t0];
            counts.days += 1;
            if a.stationary {
                counts.stationary += 1;
                continue;
            }
            if a.on_land {
                counts.on_land += 1;
                continue;
            }
            let (xa, ya) = proj.to_xy(a.lat, a.lon);
            let (xb, yb) = proj.to_xy(b.lat, b.lon);
            let mid = [(xa + xb) / 2.0, (ya + yb) / 2.0];
            let k = proj.scale_factor(mid[0], mid[1]);
            let vel = [(xb - xa) / k / DAY_S, (yb - ya) / k / DAY_S];
            if vel[0].hypot(vel[1]) > opts.max_buoy_speed_ms {
                counts.too_fast += 1;
                continue;
            }
            out.push(BuoyDay {
                id: id.to_string(),
                t0,
                xy: mid,
                vel,
            });
        }
    }
    out
}

/// The model cells over one day: daily-mean velocity (displacement over the day / 86 400 s) at
/// the mid-day position.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelDay {
    /// Mid-day positions, m.
    pub xy: Vec<[f64; 2]>,
    /// Daily-mean velocities, m/s.
    pub vel: Vec<C>,
    /// Areas at mid-day, m².
    pub area: Vec<f64>,
    /// Mean thickness at mid-day, m.
    pub h: Vec<f64>,
    /// Compactness at mid-day.
    pub a: Vec<f64>,
}

/// Model days keyed by their 00 UTC start: every snapshot at 00 UTC with one a day later.
/// The mid-day position is the 12 UTC snapshot's, or the mid-point of the day's ends.
pub fn model_days(t: &Trajectories) -> BTreeMap<NaiveDateTime, ModelDay> {
    let index: HashMap<i64, usize> = t
        .times_s
        .iter()
        .enumerate()
        .map(|(k, s)| (s.round() as i64, k))
        .collect();
    let mut out = BTreeMap::new();
    for (k0, &s0) in t.times_s.iter().enumerate() {
        let when = t.time(k0);
        if when.hour() != 0 || when.minute() != 0 || when.second() != 0 {
            continue;
        }
        let Some(&k1) = index.get(&((s0 + DAY_S).round() as i64)) else {
            continue;
        };
        let km = index.get(&((s0 + DAY_S / 2.0).round() as i64)).copied();
        let mut day = ModelDay::default();
        for r in 0..t.ids.len() {
            let (a, b) = (t.at(r, k0), t.at(r, k1));
            if !(t.x[a].is_finite() && t.x[b].is_finite()) {
                continue;
            }
            let m = km.map(|k| t.at(r, k)).filter(|&m| t.x[m].is_finite());
            let (xy, area, h, conc) = match m {
                Some(m) => ([t.x[m], t.y[m]], t.area[m], t.h[m], t.a[m]),
                None => (
                    [(t.x[a] + t.x[b]) / 2.0, (t.y[a] + t.y[b]) / 2.0],
                    (t.area[a] + t.area[b]) / 2.0,
                    (t.h[a] + t.h[b]) / 2.0,
                    (t.a[a] + t.a[b]) / 2.0,
                ),
            };
            day.xy.push(xy);
            day.vel
                .push([(t.x[b] - t.x[a]) / DAY_S, (t.y[b] - t.y[a]) / DAY_S]);
            day.area.push(area);
            day.h.push(h);
            day.a.push(conc);
        }
        out.insert(when, day);
    }
    out
}

/// SPH interpolation (eq 2, un-normalised) of the day's velocities to `p` from its `n` nearest
/// cells; `None` when the nearest is farther than L.
pub fn interpolate(day: &ModelDay, p: [f64; 2], kernel: &Gaussian, n: usize) -> Option<C> {
    let l = kernel.length();
    let mut d: Vec<(f64, usize)> = day
        .xy
        .iter()
        .enumerate()
        .map(|(j, q)| ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2), j))
        .collect();
    let n = n.min(d.len());
    if n == 0 {
        return None;
    }
    d.select_nth_unstable_by(n - 1, |a, b| a.0.total_cmp(&b.0));
    let near = &d[..n];
    let closest = near.iter().map(|e| e.0).fold(f64::MAX, f64::min);
    if closest > l * l {
        return None;
    }
    let mut u = [0.0, 0.0];
    for &(r2, j) in near {
        let w = day.area[j] * kernel.w(r2);
        u[0] += w * day.vel[j][0];
        u[1] += w * day.vel[j][1];
    }
    Some(u)
}

/// A buoy-day matched with the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Matched {
    /// The buoy-day.
    pub buoy: BuoyDay,
    /// The model's daily-mean velocity at the mid-point, m/s.
    pub model: C,
}

/// Match buoy-days with a run's model days.
pub fn match_days(
    buoys: &[BuoyDay],
    days: &BTreeMap<NaiveDateTime, ModelDay>,
    opts: &Options,
    counts: &mut BuoyCounts,
) -> Vec<Matched> {
    let kernel = Gaussian::new(KernelKind::Gaussian, opts.length_m);
    let mut out = vec![];
    for b in buoys {
        let Some(day) = days.get(&b.t0) else {
            counts.outside_run += 1;
            continue;
        };
        match interpolate(day, b.xy, &kernel, opts.neighbours) {
            Some(model) => out.push(Matched {
                buoy: b.clone(),
                model,
            }),
            None => counts.far_from_cells += 1,
        }
    }
    counts.used = out.len();
    out
}

/// The daily-mean wind at a buoy mid-point: (W(t₀) + 2W(t₀ + 12 h) + W(t₀ + 24 h))/4.
pub fn daily_wind(wind: &dyn VectorField, start: NaiveDateTime, b: &BuoyDay) -> C {
    let s = (b.t0 - start).num_milliseconds() as f64 / 1000.0;
    let w = |dt: f64| wind.at(s + dt, b.xy[0], b.xy[1]);
    let (a, m, e) = (w(0.0), w(DAY_S / 2.0), w(DAY_S));
    [
        (a[0] + 2.0 * m[0] + e[0]) / 4.0,
        (a[1] + 2.0 * m[1] + e[1]) / 4.0,
    ]
}

fn pair(m: &Matched, w: C) -> Pair {
    Pair {
        buoy: m.buoy.vel,
        model: w,
        xy: m.buoy.xy,
        month: m.buoy.month(),
    }
}

/// Statistics overall and per season.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scored {
    /// Overall.
    #[serde(flatten)]
    pub all: Stats,
    /// Per season (only seasons with at least 3 pairs).
    pub seasons: BTreeMap<String, Stats>,
}

/// Score pairs overall and per season.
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
    Some(Scored { all, seasons })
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

/// Which buoys a validation scored (issue 11): every buoy, or only the buoys the split of an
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
    let cfg = crate::config::Config::load(&dir.join("config.toml"), &[])
        .with_context(|| format!("{} is not a run directory", dir.display()))?;
    let opts = &opts.for_spacing(cfg.grid.dx_m);
    let traj = Trajectories::read(&dir.join("trajectories.nc"))?;
    let (records, source) = match buoys {
        Some(paths) => (
            crate::io::iabp::load_records(paths)?,
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" "),
        ),
        None => (
            crate::forcing::load_buoys(&cfg.forcing.buoys)?,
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
mod tests {
    use super::*;

    use crate::geo::Ellipsoid;

    fn rec(id: &str, t: NaiveDateTime, lat: f64, lon: f64) -> BuoyRecord {
        BuoyRecord::fix(id, t, lat, lon)
    }

    fn day(d: u32, h: u32) -> NaiveDateTime {
        chrono::NaiveDate::from_ymd_opt(2024, 1, d)
            .unwrap()
            .and_hms_opt(h, 0, 0)
            .unwrap()
    }

    #[test]
    fn buoy_velocity_is_the_true_distance_per_day() {
        // 85.0°N → 85.5°N along 0°E in a day: the meridian arc on WGS84,
        // M(φ) = a(1 − e²)/(1 − e² sin²φ)^{3/2}, over 0.5°
        let e = Ellipsoid::WGS84;
        let phi = 85.25f64.to_radians();
        let m = e.a * (1.0 - e.e * e.e) / (1.0 - (e.e * phi.sin()).powi(2)).powf(1.5);
        let want = m * 0.5f64.to_radians() / DAY_S;
        let proj = Projection::polar_stereographic(e);
        let records = [
            rec("a", day(1, 0), 85.0, 0.0),
            rec("a", day(1, 12), 85.25, 0.0),
            rec("a", day(2, 0), 85.5, 0.0),
            // a buoy with one 00 UTC record only gives no day
            rec("b", day(1, 0), 80.0, 30.0),
            rec("b", day(1, 12), 80.1, 30.0),
        ];
        let mut c = BuoyCounts::default();
        let days = buoy_days(&records, &proj, &Options::default(), &mut c);
        assert_eq!((c.buoys, c.days, days.len()), (2, 1, 1));
        let v = days[0].vel;
        let speed = v[0].hypot(v[1]);
        // the chord in the conformal plane over the map factor at the mid-point: second order
        assert!(
            (speed / want - 1.0).abs() < 2e-5,
            "{speed} m/s against the arc's {want} m/s"
        );
        // northward along 0°E is the plane's +y... rotated: 0°E is 45° east of the central
        // meridian (−45°), and north points to the pole, so the direction is (−sin 45°, cos 45°)
        let dir = proj.en_to_xy(0.0, 0.0, 1.0);
        assert!((v[0] / speed - dir.0).abs() < 1e-3 && (v[1] / speed - dir.1).abs() < 1e-3);
        // flagged and implausible buoys are counted, not used
        let mut fast = records[..3].to_vec();
        fast[2].lat = 89.0;
        let mut still = records[..3].to_vec();
        for r in &mut still {
            r.stationary = true;
        }
        let mut c = BuoyCounts::default();
        assert!(buoy_days(&fast, &proj, &Options::default(), &mut c).is_empty());
        assert_eq!(c.too_fast, 1);
        let mut c = BuoyCounts::default();
        assert!(buoy_days(&still, &proj, &Options::default(), &mut c).is_empty());
        assert_eq!(c.stationary, 1);
    }

    #[test]
    fn a_model_moving_with_the_buoys_scores_perfectly() {
        // cells on a 100-km lattice around the pole drift uniformly, at a velocity that turns
        // from day to day (plane metres per second); buoys among them drift so their true
        // velocity is the same. The interpolation gain is uniform on the lattice, so R² = 1,
        // θ = 0 and A is the gain.
        let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
        let n_days = 6;
        let vel = |d: usize| {
            let a = 1.1 * d as f64;
            [0.05 * a.cos() + 0.01, 0.08 * a.sin()]
        };
        // plane offset of the lattice at time s
        let offset = |s: f64| {
            let mut o = [0.0, 0.0];
            for d in 0..n_days {
                let dt = (s - d as f64 * DAY_S).clamp(0.0, DAY_S);
                o[0] += vel(d)[0] * dt;
                o[1] += vel(d)[1] * dt;
            }
            o
        };
        let times_s: Vec<f64> = (0..=2 * n_days).map(|k| k as f64 * DAY_S / 2.0).collect();
        let mut t = Trajectories::empty(day(1, 0), times_s.clone());
        for i in -8..=8 {
            for j in -8..=8 {
                t.ids.push(t.ids.len() as u64);
                for &s in &times_s {
                    let o = offset(s);
                    t.x.push(i as f64 * 100e3 + o[0]);
                    t.y.push(j as f64 * 100e3 + o[1]);
                    t.u.push(0.0);
                    t.v.push(0.0);
                    t.h.push(2.0);
                    t.a.push(1.0);
                    t.area.push(1e10);
                }
            }
        }
        let mut records = vec![];
        for (b, start) in [[120e3, -340e3], [-260e3, 30e3], [410e3, 150e3], [0.0, 0.0]]
            .iter()
            .enumerate()
        {
            let mut p = *start;
            for d in 0..=n_days {
                let (lat, lon) = proj.to_latlon(p[0], p[1]);
                records.push(rec(&format!("b{b}"), day(1 + d as u32, 0), lat, lon));
                // a true displacement of v·1 day is k·v·1 day on the map
                let v = vel(d);
                let k = proj.scale_factor(p[0] + v[0] * DAY_S / 2.0, p[1] + v[1] * DAY_S / 2.0);
                p = [p[0] + k * v[0] * DAY_S, p[1] + k * v[1] * DAY_S];
            }
        }
        let wind = crate::forcing::Uniform([10.0, 0.0]);
        let (v, matched) = validate(&t, &records, &proj, &wind, None, &Options::default()).unwrap();
        assert_eq!(matched.len(), 4 * n_days);
        let s = &v.model.all;
        for m in &matched {
            let d = (m.buoy.t0 - day(1, 0)).num_days() as usize;
            let (b, w) = (m.buoy.vel, m.model);
            // the buoy velocity is the true one to the chord's second-order error
            assert!((b[0] - vel(d)[0]).abs() < 1e-5 && (b[1] - vel(d)[1]).abs() < 1e-5);
            // the model is the lattice velocity times the gain
            assert!((w[0] - s.scale * b[0]).abs() < 1e-3 * 0.06, "{w:?} {b:?}");
        }
        assert!((s.scale - 1.0).abs() < 0.01, "gain {}", s.scale);
        assert!(s.angle_bias_deg.abs() < 0.05, "θ = {}", s.angle_bias_deg);
        assert!(s.r2 > 0.9999, "R² = {}", s.r2);
        assert!(s.rmsd_ms < 0.001, "RMSD {}", s.rmsd_ms);
        assert_eq!(v.daily.len(), n_days);
        assert!(
            v.daily
                .iter()
                .all(|r| r.n == 4 && (r.mean_h_m - 2.0).abs() < 1e-12)
        );
        // a steady, uniform wind has no variance to regress on: no wind baseline, no panic
        assert!(!v.baselines.contains_key("wind_single_fit"));
    }

    #[test]
    fn seasons_wrap_over_the_year_end() {
        let winter = SEASONS[0].1;
        let summer = SEASONS[1].1;
        let w: Vec<u32> = (1..=12).filter(|&m| in_season(m, winter)).collect();
        let s: Vec<u32> = (1..=12).filter(|&m| in_season(m, summer)).collect();
        assert_eq!(w, [1, 2, 3, 4, 5, 10, 11, 12]);
        assert_eq!(s, [6, 7, 8, 9]);
    }

    /// A day of (2n + 1)² cells at spacing `dx` around the origin, all moving at (0.1, −0.05).
    fn uniform_flow_lattice(n: i32, dx: f64) -> ModelDay {
        let mut day = ModelDay::default();
        for i in -n..=n {
            for j in -n..=n {
                day.xy.push([i as f64 * dx, j as f64 * dx]);
                day.vel.push([0.1, -0.05]);
                day.area.push(dx * dx);
                day.h.push(2.0);
                day.a.push(1.0);
            }
        }
        day
    }

    #[test]
    fn interpolation_of_a_uniform_lattice_flow_has_unit_gain() {
        // cells on a 100-km lattice all moving at (0.1, −0.05): the un-normalised SPH sum at
        // L = 100 km returns the flow to the kernel's lattice gain (0.99+)
        let day = uniform_flow_lattice(10, 100e3);
        let k = Gaussian::new(KernelKind::Gaussian, 100e3);
        let u = interpolate(&day, [30e3, -45e3], &k, 20).unwrap();
        assert!((u[0] / 0.1 - 1.0).abs() < 0.01, "gain {}", u[0] / 0.1);
        assert!((u[1] / -0.05 - u[0] / 0.1).abs() < 1e-12);
        // farther than L from every cell: excluded
        assert!(interpolate(&day, [1200e3, 0.0], &k, 20).is_none());
    }

    /// The 25-km Arctic run (issue 9) scored a −56 % speed bias: its 20 nearest cells covered
    /// a third of the 100-km kernel. With the count scaled to the spacing the gain is the
    /// 100-km lattice's again.
    #[test]
    fn regression_the_interpolation_to_the_buoys_lost_most_of_its_kernel_at_25_km() {
        let day = uniform_flow_lattice(40, 25e3);
        let opts = Options::default();
        let k = Gaussian::new(KernelKind::Gaussian, opts.length_m);
        let p = [30e3, -45e3];
        let gain = |n: usize| interpolate(&day, p, &k, n).unwrap()[0] / 0.1;
        assert!(gain(opts.neighbours) < 0.4, "{}", gain(opts.neighbours));
        let fine = opts.for_spacing(25e3);
        assert_eq!(fine.neighbours, 320);
        assert!(
            (gain(fine.neighbours) - 1.0).abs() < 0.01,
            "{}",
            gain(fine.neighbours)
        );
        assert_eq!(opts.for_spacing(100e3), opts);
        assert_eq!(opts.for_spacing(300e3), opts);
    }
}
