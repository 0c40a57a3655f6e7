//! Matching the model to the buoys: the validation's settings, daily buoy velocities from the
//! 00 UTC positions, the SPH interpolation of the daily-mean model velocities to the buoys'
//! mid-day positions, and the daily wind at each buoy-day.

use std::collections::{BTreeMap, HashMap};

use chrono::{Datelike, NaiveDateTime, Timelike};
use serde::Serialize;

use super::stats::{C, Pair};
use crate::config::{DAY_S, KernelKind};
use crate::forcing::VectorField;
use crate::geo::Projection;
use crate::io::daily::ModelDay;
use crate::io::iabp::BuoyRecord;
use crate::sph::{Gaussian, Kernel};

/// Settings of the validation (docs/model.md §10 defaults).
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
    /// The options for a run at cell spacing `dx_m`. docs/model.md §10's 20 nearest cells are those of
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

/// The cell spacing docs/model.md §10's interpolation was written for (the paper's 100 km), m.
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

pub(super) fn pair(m: &Matched, w: C) -> Pair {
    Pair {
        buoy: m.buoy.vel,
        model: w,
        xy: m.buoy.xy,
        month: m.buoy.month(),
    }
}
