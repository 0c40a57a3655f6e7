//! Assimilation of buoy drift (Lindsay & Stern 2004 §4b): the buoys' fixes as
//! observations in model time, the split of the buoys by id into assimilated and withheld sets,
//! and the per-cell nudges the momentum and position equations take during a full step.
//!
//! **Observations.** A buoy's fixes (12-hourly records of `sphice prep iabp`, without the
//! stationary and on-land ones) in the model plane. At model time t only fixes at or before t
//! exist: the velocity observation of a buoy is its plane displacement between its last two
//! fixes over their time difference, placed at the last fix carried forward to t with that
//! velocity. An observation is used when the last fix is at most `max_age_s` old, the two
//! fixes at most `max_interval_s` apart, and the speed at most `max_speed_ms`. The nudges are
//! computed at the start of each full step from the observations at that time and held over
//! the step, so no observation from after the model time enters, and the right-hand side stays
//! smooth for the RKF45 controller.
//!
//! **Weights.** An observation at p acts on a cell at x with w = exp(−|x − p|²/L²) (the
//! Gaussian SPH kernel's shape, 1 at the observation, cut at 3L), L = `length_scale_m`.
//!
//! **Velocity mode** (Newtonian nudging). Each cell relaxes toward the weighted mean of the
//! observed velocities, ū = Σ w v / Σ w, at the rate min(Σ w, 1)/τ, τ = `timescale_s`:
//! du/dt += min(Σw, 1)(ū − u)/τ, a force ρ_i h min(Σw, 1)(ū − u)/τ per unit area that the cell
//! diagnostics report. Where the observations equal the model the term is zero; but an
//! observation is up to one full step old, so in a changing flow it pulls the model toward its
//! recent past.
//!
//! **Position mode** (the "integral measure of displacement"). At its first usable fix a buoy
//! is tied to the nearest cell. The misfit of the tie, e = (p_b(t) − p_b(t₀)) − (X(t) − X(t₀)),
//! the buoy's displacement since the tie minus the cell's, is removed over the window N =
//! `window_s`: a drift e/N (capped at `max_speed_ms`) is added to dx/dt of the tied cell and,
//! with the weights around the tied cell, of its neighbours (Σ w e/N / max(Σ w, 1) where ties
//! overlap). The correction is kinematic: the cells' momentum is untouched, the tracks move, and their areas, h and A
//! follow the corrected motion; within `coast_taper_m` of the coast the drift fades to zero
//! (the coast holds cells off through their momentum, which a drift would overpower). A tie
//! whose cell is merged or exported, or whose buoy stops reporting, is dropped; the buoy is
//! tied afresh at its next usable fix.
//!
//! **Split.** The buoys' ids are ranked by a hash of the id and the seed ([`unit_hash`]); the
//! round(`withhold_fraction` · n) first are withheld. The run records the withheld ids in its
//! `config.toml` (`assimilate.withheld_ids`) and `assimilation.json`, and validation scores
//! exactly those; a configuration that lists `withheld_ids` itself uses that list.

use std::collections::{BTreeSet, HashMap};

use anyhow::Result;
use chrono::NaiveDateTime;
use serde::{Deserialize, Serialize};

use crate::cells::Cells;
mod options;

use crate::geo::Projection;
use crate::io::iabp::BuoyRecord;
pub use options::{AssimilateConfig, AssimilateMode};

/// A number in [0, 1) from a buoy id and a seed: FNV-1a over the id's bytes, then the
/// SplitMix64 finaliser with the seed.
pub fn unit_hash(id: &str, seed: u64) -> f64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in id.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    let mut z = h ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// The split of a set of buoys into assimilated and withheld ones.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Split {
    /// `assimilate.withhold_fraction`.
    pub fraction: f64,
    /// `assimilate.seed`.
    pub seed: u64,
    /// Ids assimilated, sorted.
    pub assimilated: Vec<String>,
    /// Ids withheld, sorted.
    pub withheld: Vec<String>,
}

impl Split {
    /// Split the distinct ids of `records`: the round(`fraction` · n) ids of smallest
    /// [`unit_hash`] with `seed` are withheld.
    pub fn of(records: &[BuoyRecord], fraction: f64, seed: u64) -> Split {
        let ids: BTreeSet<&str> = records.iter().map(|r| r.id.as_str()).collect();
        let mut ranked: Vec<(f64, &str)> =
            ids.iter().map(|id| (unit_hash(id, seed), *id)).collect();
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(b.1)));
        let k = ((fraction * ranked.len() as f64).round() as usize).min(ranked.len());
        let withheld: BTreeSet<&str> = ranked[..k].iter().map(|e| e.1).collect();
        Split {
            fraction,
            seed,
            assimilated: ids
                .iter()
                .filter(|id| !withheld.contains(*id))
                .map(|s| s.to_string())
                .collect(),
            withheld: withheld.into_iter().map(String::from).collect(),
        }
    }

    /// The split that withholds exactly `withheld` (a recorded split) among the ids of
    /// `records`.
    pub fn with_withheld(
        records: &[BuoyRecord],
        fraction: f64,
        seed: u64,
        withheld: &[String],
    ) -> Split {
        let mut w: Vec<String> = withheld.to_vec();
        w.sort();
        w.dedup();
        let ids: BTreeSet<&str> = records.iter().map(|r| r.id.as_str()).collect();
        Split {
            fraction,
            seed,
            assimilated: ids
                .into_iter()
                .filter(|id| w.binary_search_by(|x| x.as_str().cmp(id)).is_err())
                .map(String::from)
                .collect(),
            withheld: w,
        }
    }

    /// The split a configuration records (`assimilate.withheld_ids`), or makes from its
    /// fraction and seed.
    pub fn for_config(a: &AssimilateConfig, records: &[BuoyRecord]) -> Split {
        match &a.withheld_ids {
            Some(ids) => Self::with_withheld(records, a.withhold_fraction, a.seed, ids),
            None => Self::of(records, a.withhold_fraction, a.seed),
        }
    }

    /// Whether buoy `id` is withheld.
    pub fn is_withheld(&self, id: &str) -> bool {
        self.withheld
            .binary_search_by(|x| x.as_str().cmp(id))
            .is_ok()
    }
}

/// One buoy's usable fixes in model time (s since the run start) and plane position (m).
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Buoy id.
    pub id: String,
    /// Fix times, s since the run start, increasing.
    pub t: Vec<f64>,
    /// Fix positions in the model plane, m.
    pub xy: Vec<[f64; 2]>,
}

/// A velocity observation at a model time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityObs {
    /// Index of the buoy's track.
    pub buoy: usize,
    /// Time of the last fix, s since the start (≤ the model time).
    pub t_fix: f64,
    /// The last fix carried forward to the model time, m.
    pub xy: [f64; 2],
    /// Plane displacement between the last two fixes over their time difference, m/s.
    pub vel: [f64; 2],
}

/// Limits on the observations (from [`AssimilateConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObsLimits {
    /// Oldest usable last fix, s.
    pub max_age_s: f64,
    /// Longest interval between the two fixes of a velocity, s.
    pub max_interval_s: f64,
    /// Fastest believable buoy, m/s.
    pub max_speed_ms: f64,
}

impl ObsLimits {
    /// From the configuration.
    pub fn of(c: &AssimilateConfig) -> ObsLimits {
        ObsLimits {
            max_age_s: c.max_age_s,
            max_interval_s: c.max_interval_s,
            max_speed_ms: c.max_speed_ms,
        }
    }
}

/// The fixes of the assimilated buoys.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observations {
    /// One track per buoy, sorted by id.
    pub tracks: Vec<Track>,
}

impl Observations {
    /// The tracks of the buoys `keep` accepts, without stationary or on-land fixes, in the
    /// plane of `proj`, with times relative to `start`. Fixes with a repeated time keep the
    /// first. A fix that would make the buoy faster than `lim.max_speed_ms` since its last kept
    /// fix (less than `lim.max_interval_s` before) is a bad fix and dropped: the decision uses
    /// earlier fixes only.
    pub fn new(
        records: &[BuoyRecord],
        proj: &Projection,
        start: NaiveDateTime,
        keep: impl Fn(&str) -> bool,
        lim: &ObsLimits,
    ) -> Observations {
        let mut by_id: std::collections::BTreeMap<&str, Vec<&BuoyRecord>> = Default::default();
        for r in records {
            if !r.stationary && !r.on_land && keep(&r.id) {
                by_id.entry(&r.id).or_default().push(r);
            }
        }
        let tracks = by_id
            .into_iter()
            .map(|(id, mut recs)| {
                recs.sort_by_key(|r| r.time);
                recs.dedup_by_key(|r| r.time);
                let (mut t, mut xy): (Vec<f64>, Vec<[f64; 2]>) = (vec![], vec![]);
                for r in recs {
                    let s = (r.time - start).num_milliseconds() as f64 / 1e3;
                    let (x, y) = proj.to_xy(r.lat, r.lon);
                    if let (Some(&s0), Some(p0)) = (t.last(), xy.last()) {
                        let dt: f64 = s - s0;
                        let speed = (x - p0[0]).hypot(y - p0[1]) / dt;
                        if dt <= lim.max_interval_s && speed > lim.max_speed_ms {
                            continue;
                        }
                    }
                    t.push(s);
                    xy.push([x, y]);
                }
                Track {
                    id: id.to_string(),
                    t,
                    xy,
                }
            })
            .collect();
        Observations { tracks }
    }

    /// Index of buoy `b`'s last fix at or before `t`.
    fn last_fix(&self, b: usize, t: f64) -> Option<usize> {
        self.tracks[b].t.partition_point(|&s| s <= t).checked_sub(1)
    }

    /// Buoy `b`'s velocity over its last two fixes at or before `t`, if usable.
    fn velocity(&self, b: usize, k: usize, lim: &ObsLimits) -> Option<[f64; 2]> {
        let tr = &self.tracks[b];
        let j = k.checked_sub(1)?;
        let dt = tr.t[k] - tr.t[j];
        if !(dt > 0.0 && dt <= lim.max_interval_s) {
            return None;
        }
        let v = [
            (tr.xy[k][0] - tr.xy[j][0]) / dt,
            (tr.xy[k][1] - tr.xy[j][1]) / dt,
        ];
        (v[0].hypot(v[1]) <= lim.max_speed_ms).then_some(v)
    }

    /// The velocity observation of every buoy at model time `t`, from fixes at or before `t`.
    pub fn velocities_at(&self, t: f64, lim: &ObsLimits) -> Vec<VelocityObs> {
        (0..self.tracks.len())
            .filter_map(|b| {
                let k = self.last_fix(b, t)?;
                let tr = &self.tracks[b];
                if t - tr.t[k] > lim.max_age_s {
                    return None;
                }
                let vel = self.velocity(b, k, lim)?;
                let age = t - tr.t[k];
                Some(VelocityObs {
                    buoy: b,
                    t_fix: tr.t[k],
                    xy: [tr.xy[k][0] + vel[0] * age, tr.xy[k][1] + vel[1] * age],
                    vel,
                })
            })
            .collect()
    }

    /// Buoy `b`'s position at model time `t` from fixes at or before `t`: the last fix (at most
    /// `max_age_s` old) carried forward with the last usable velocity.
    pub fn position_at(&self, b: usize, t: f64, lim: &ObsLimits) -> Option<[f64; 2]> {
        let k = self.last_fix(b, t)?;
        let tr = &self.tracks[b];
        let age = t - tr.t[k];
        if age > lim.max_age_s {
            return None;
        }
        let p = tr.xy[k];
        if age == 0.0 {
            return Some(p);
        }
        let v = self.velocity(b, k, lim).unwrap_or([0.0, 0.0]);
        Some([p[0] + v[0] * age, p[1] + v[1] * age])
    }
}

/// What the assimilation adds to one cell's equations during a full step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Nudge {
    /// Relaxation rate of the velocity, 1/s.
    pub rate: f64,
    /// Velocity the cell relaxes toward, m/s.
    pub target: [f64; 2],
    /// Drift added to dx/dt, m/s.
    pub drift: [f64; 2],
}

impl Nudge {
    /// The acceleration of a cell with velocity `u`, m/s².
    pub fn acceleration(&self, u: [f64; 2]) -> [f64; 2] {
        [
            self.rate * (self.target[0] - u[0]),
            self.rate * (self.target[1] - u[1]),
        ]
    }
}

/// The weight exp(−r²/L²) of an observation at squared distance `r2`, zero beyond 3L.
pub fn weight(r2: f64, l: f64) -> f64 {
    let q = r2 / (l * l);
    if q > 9.0 { 0.0 } else { (-q).exp() }
}

/// Velocity nudges of cells at (`x`, `y`) toward the observations `obs`, length `l`,
/// relaxation time `tau`.
pub fn velocity_nudges(x: &[f64], y: &[f64], obs: &[VelocityObs], l: f64, tau: f64) -> Vec<Nudge> {
    x.iter()
        .zip(y)
        .map(|(&xi, &yi)| {
            let (mut s, mut su, mut sv) = (0.0, 0.0, 0.0);
            for o in obs {
                let w = weight((xi - o.xy[0]).powi(2) + (yi - o.xy[1]).powi(2), l);
                s += w;
                su += w * o.vel[0];
                sv += w * o.vel[1];
            }
            if s > 0.0 {
                Nudge {
                    rate: s.min(1.0) / tau,
                    target: [su / s, sv / s],
                    drift: [0.0, 0.0],
                }
            } else {
                Nudge::default()
            }
        })
        .collect()
}

/// Drift corrections of cells at (`x`, `y`) from corrections `d` centred at `p`: Σ w d /
/// max(Σ w, 1).
pub fn drift_field(x: &[f64], y: &[f64], sources: &[([f64; 2], [f64; 2])], l: f64) -> Vec<Nudge> {
    x.iter()
        .zip(y)
        .map(|(&xi, &yi)| {
            let (mut s, mut dx, mut dy) = (0.0, 0.0, 0.0);
            for (p, d) in sources {
                let w = weight((xi - p[0]).powi(2) + (yi - p[1]).powi(2), l);
                s += w;
                dx += w * d[0];
                dy += w * d[1];
            }
            let n = s.max(1.0);
            Nudge {
                drift: [dx / n, dy / n],
                ..Default::default()
            }
        })
        .collect()
}

/// A buoy tied to a cell (position mode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tie {
    /// Buoy id.
    pub buoy: String,
    /// Cell id.
    pub cell: u64,
    /// Time of the tie, s since the start.
    pub t0: f64,
    /// The buoy's position at the tie, m.
    pub buoy_xy0: [f64; 2],
    /// The cell's position at the tie, m.
    pub cell_xy0: [f64; 2],
}

/// Counts of a run's assimilation, for `run.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AssimilationStats {
    /// Full steps with at least one observation.
    pub steps_with_obs: u64,
    /// Observations used, summed over full steps (velocity mode), or tied buoys corrected
    /// (position mode).
    pub observations: u64,
    /// Ties made (position mode).
    pub ties_made: u64,
    /// Σ |misfit| over the corrections (position mode), m.
    pub misfit_sum_m: f64,
    /// Σ |ū − u| over the observations' nearest cells (velocity mode), m/s.
    pub innovation_sum_ms: f64,
}

/// The assimilation of a run: its observations, split, ties and counts.
#[derive(Debug, Clone)]
pub struct Assimilation {
    /// The configuration.
    pub cfg: AssimilateConfig,
    /// The assimilated buoys' fixes.
    pub obs: Observations,
    /// Which buoys are assimilated and which withheld.
    pub split: Split,
    /// Position mode: the current ties (checkpointed).
    pub ties: Vec<Tie>,
    /// Counts (checkpointed).
    pub stats: AssimilationStats,
}

impl Assimilation {
    /// The assimilation an `[assimilate]` section asks for (`None` for mode `none`), with its
    /// buoys read, in the plane of `proj` for a run starting at `start`.
    pub fn from_section(
        a: &AssimilateConfig,
        proj: &Projection,
        start: NaiveDateTime,
    ) -> Result<Option<Assimilation>> {
        if a.mode == AssimilateMode::None {
            return Ok(None);
        }
        let records = crate::io::iabp::read_records_of_key(&a.buoys, "assimilate.buoys")?;
        Ok(Some(Self::from_records(a, proj, start, &records)))
    }

    /// As [`Assimilation::from_section`], from buoy records already read.
    pub fn from_records(
        a: &AssimilateConfig,
        proj: &Projection,
        start: NaiveDateTime,
        records: &[BuoyRecord],
    ) -> Assimilation {
        let split = Split::for_config(a, records);
        let obs = Observations::new(
            records,
            proj,
            start,
            |id| !split.is_withheld(id),
            &ObsLimits::of(a),
        );
        Assimilation {
            cfg: a.clone(),
            obs,
            split,
            ties: vec![],
            stats: AssimilationStats::default(),
        }
    }

    /// The nudges of `cells` over the full step starting at model time `t`, from the
    /// observations at `t` (position mode: ties made or dropped here).
    pub fn nudges(&mut self, t: f64, cells: &Cells) -> Vec<Nudge> {
        let lim = ObsLimits::of(&self.cfg);
        let l = self.cfg.length_scale_m;
        match self.cfg.mode {
            AssimilateMode::None => vec![],
            AssimilateMode::Velocity => {
                let obs = self.obs.velocities_at(t, &lim);
                if obs.is_empty() {
                    return vec![];
                }
                let n = velocity_nudges(&cells.x, &cells.y, &obs, l, self.cfg.timescale_s);
                self.stats.steps_with_obs += 1;
                self.stats.observations += obs.len() as u64;
                for o in &obs {
                    if let Some(i) = nearest(cells, o.xy) {
                        let d = [n[i].target[0] - cells.u[i], n[i].target[1] - cells.v[i]];
                        self.stats.innovation_sum_ms += d[0].hypot(d[1]);
                    }
                }
                n
            }
            AssimilateMode::Position => {
                let sources = self.position_sources(t, cells, &lim);
                if sources.is_empty() {
                    return vec![];
                }
                self.stats.steps_with_obs += 1;
                drift_field(&cells.x, &cells.y, &sources, l)
            }
        }
    }

    /// Position mode: update the ties at `t` and return each tied cell's position and drift
    /// correction e/N.
    fn position_sources(
        &mut self,
        t: f64,
        cells: &Cells,
        lim: &ObsLimits,
    ) -> Vec<([f64; 2], [f64; 2])> {
        let index: HashMap<u64, usize> = cells
            .id
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, i))
            .collect();
        let by_buoy: HashMap<String, Tie> = std::mem::take(&mut self.ties)
            .into_iter()
            .map(|tie| (tie.buoy.clone(), tie))
            .collect();
        let mut sources = vec![];
        for b in 0..self.obs.tracks.len() {
            let Some(p) = self.obs.position_at(b, t, lim) else {
                continue;
            };
            let id = &self.obs.tracks[b].id;
            let kept = by_buoy
                .get(id)
                .and_then(|tie| index.get(&tie.cell).map(|&i| (tie.clone(), i)));
            let (tie, i) = match kept {
                Some(k) => k,
                None => {
                    let Some(i) = nearest(cells, p) else { continue };
                    self.stats.ties_made += 1;
                    (
                        Tie {
                            buoy: id.clone(),
                            cell: cells.id[i],
                            t0: t,
                            buoy_xy0: p,
                            cell_xy0: [cells.x[i], cells.y[i]],
                        },
                        i,
                    )
                }
            };
            let xi = [cells.x[i], cells.y[i]];
            let e = [
                (p[0] - tie.buoy_xy0[0]) - (xi[0] - tie.cell_xy0[0]),
                (p[1] - tie.buoy_xy0[1]) - (xi[1] - tie.cell_xy0[1]),
            ];
            self.stats.observations += 1;
            self.stats.misfit_sum_m += e[0].hypot(e[1]);
            // the correction e/N, no faster than a believable buoy
            let w = self.cfg.window_s;
            let k = (lim.max_speed_ms * w / e[0].hypot(e[1])).min(1.0);
            sources.push((xi, [k * e[0] / w, k * e[1] / w]));
            self.ties.push(tie);
        }
        sources
    }

    /// The run's summary for `run.json`.
    pub fn summary(&self) -> serde_json::Value {
        let s = &self.stats;
        serde_json::json!({
            "mode": self.cfg.mode,
            "buoys_assimilated": self.split.assimilated.len(),
            "buoys_withheld": self.split.withheld.len(),
            "withhold_fraction": self.split.fraction,
            "seed": self.split.seed,
            "steps_with_observations": s.steps_with_obs,
            "observations_used": s.observations,
            "ties_made": s.ties_made,
            "mean_position_misfit_m": (s.misfit_sum_m / s.observations.max(1) as f64),
            "mean_velocity_innovation_ms": (s.innovation_sum_ms / s.observations.max(1) as f64),
        })
    }
}

/// The cell nearest `p`.
fn nearest(cells: &Cells, p: [f64; 2]) -> Option<usize> {
    (0..cells.len()).min_by(|&a, &b| {
        let d = |i: usize| (cells.x[i] - p[0]).powi(2) + (cells.y[i] - p[1]).powi(2);
        d(a).total_cmp(&d(b))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Ellipsoid;

    fn rec(id: &str, hours: i64, lat: f64, lon: f64) -> BuoyRecord {
        let t0 = chrono::NaiveDate::from_ymd_opt(2024, 1, 1)
            .unwrap()
            .and_hms_opt(0, 0, 0)
            .unwrap();
        BuoyRecord::fix(id, t0 + chrono::Duration::hours(hours), lat, lon)
    }

    fn start() -> NaiveDateTime {
        rec("x", 0, 0.0, 0.0).time
    }

    fn limits() -> ObsLimits {
        ObsLimits::of(&AssimilateConfig::default())
    }

    #[test]
    fn the_split_withholds_the_fraction_by_id_and_is_reproducible() {
        let records: Vec<BuoyRecord> = (0..101)
            .flat_map(|k| {
                [
                    rec(&format!("3000{k:03}"), 0, 85.0, 0.0),
                    rec(&format!("3000{k:03}"), 12, 85.0, 0.1),
                ]
            })
            .collect();
        let s = Split::of(&records, 0.5, 7);
        assert_eq!((s.withheld.len(), s.assimilated.len()), (51, 50));
        assert_eq!(s, Split::of(&records, 0.5, 7));
        let other = Split::of(&records, 0.5, 8);
        assert_ne!(s.withheld, other.withheld);
        // the two sets partition the ids
        let mut all: Vec<String> = s.withheld.iter().chain(&s.assimilated).cloned().collect();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), 101);
        assert!(s.withheld.iter().all(|id| s.is_withheld(id)));
        assert!(s.assimilated.iter().all(|id| !s.is_withheld(id)));
        // a recorded split is reproduced exactly, whatever the fraction says
        let again = Split::with_withheld(&records, 0.5, 7, &s.withheld);
        assert_eq!(again, s);
        assert!(Split::of(&records, 0.0, 7).withheld.is_empty());
    }

    /// A fix exactly at the model time is used, one a second later is not, and nothing the
    /// records say after the model time changes the observations.
    #[test]
    fn no_observation_after_the_model_time_is_used() {
        let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
        let past = vec![
            rec("a", 0, 85.0, 0.0),
            rec("a", 12, 85.1, 0.0),
            rec("a", 24, 85.2, 0.0),
        ];
        let obs = Observations::new(&past, &proj, start(), |_| true, &limits());
        let t = 24.0 * 3600.0;
        let at = obs.velocities_at(t, &limits());
        assert_eq!(at.len(), 1);
        assert_eq!(at[0].t_fix, t);
        // one second before the fix, the observation is the previous interval's
        let before = obs.velocities_at(t - 1.0, &limits());
        assert_eq!(before[0].t_fix, 12.0 * 3600.0);
        // plausible future fixes (a minute after t, and 12 h later) change nothing at t
        let mut future = past.clone();
        let mut almost = rec("a", 24, 85.2, 0.0001);
        almost.time += chrono::Duration::seconds(60);
        future.push(almost);
        future.push(rec("a", 36, 85.25, 2.0));
        let with_future = Observations::new(&future, &proj, start(), |_| true, &limits());
        assert_eq!(
            with_future.tracks[0].t.len(),
            5,
            "the future fixes are good fixes"
        );
        assert_eq!(with_future.velocities_at(t, &limits()), at);
        assert_eq!(
            with_future.position_at(0, t, &limits()),
            obs.position_at(0, t, &limits())
        );
        // and they are there: a minute later the first is used
        assert_ne!(with_future.velocities_at(t + 60.0, &limits()), at);
        // a jump of 1000 km is a bad fix, dropped
        let mut bad = past.clone();
        bad.push(rec("a", 36, 75.0, 90.0));
        let o = Observations::new(&bad, &proj, start(), |_| true, &limits());
        assert_eq!(o.tracks[0].t.len(), 3);
        // before the second fix there is no velocity, and an old fix is not used
        assert!(obs.velocities_at(6.0 * 3600.0, &limits()).is_empty());
        assert!(obs.velocities_at(t + 86_401.0, &limits()).is_empty());
    }

    #[test]
    fn a_velocity_observation_is_the_displacement_over_the_interval() {
        let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
        let (xa, ya) = (100e3, -200e3);
        let (xb, yb) = (xa + 8640.0, ya - 4320.0); // (0.2, −0.1) m/s over 12 h
        let ll = |x: f64, y: f64| proj.to_latlon(x, y);
        let (la, oa) = ll(xa, ya);
        let (lb, ob) = ll(xb, yb);
        let obs = Observations::new(
            &[rec("a", 0, la, oa), rec("a", 12, lb, ob)],
            &proj,
            start(),
            |_| true,
            &limits(),
        );
        let t = 18.0 * 3600.0;
        let o = obs.velocities_at(t, &limits())[0];
        assert!(
            (o.vel[0] - 0.2).abs() < 1e-9 && (o.vel[1] + 0.1).abs() < 1e-9,
            "{:?}",
            o.vel
        );
        // carried forward 6 h at that velocity
        assert!((o.xy[0] - (xb + 0.2 * 21600.0)).abs() < 1e-4);
        assert!((o.xy[1] - (yb - 0.1 * 21600.0)).abs() < 1e-4);
        let p = obs.position_at(0, t, &limits()).unwrap();
        assert!((p[0] - o.xy[0]).abs() < 1e-9 && (p[1] - o.xy[1]).abs() < 1e-9);
        // a buoy faster than max_speed_ms gives no velocity
        let slow = ObsLimits {
            max_speed_ms: 0.1,
            ..limits()
        };
        assert!(obs.velocities_at(t, &slow).is_empty());
    }

    /// At an observation the cell relaxes at 1/τ toward it; between two observations toward
    /// their weighted mean; far away not at all; and where the observed velocity equals the
    /// cell's the acceleration is zero.
    #[test]
    fn velocity_nudges_weigh_the_observations() {
        let l = 100e3;
        let tau = 3600.0;
        let o = |x: f64, v: [f64; 2]| VelocityObs {
            buoy: 0,
            t_fix: 0.0,
            xy: [x, 0.0],
            vel: v,
        };
        let obs = [o(0.0, [0.2, 0.0]), o(200e3, [0.0, 0.1])];
        let n = velocity_nudges(&[0.0, 100e3, 5000e3], &[0.0, 0.0, 0.0], &obs, l, tau);
        let w = (-4.0f64).exp();
        assert!((n[0].rate - 1.0 / tau).abs() < 1e-15);
        assert!((n[0].target[0] - 0.2 / (1.0 + w)).abs() < 1e-12);
        // half way: equal weights e^{-1} each, Σw = 2/e < 1
        let e1 = (-1.0f64).exp();
        assert!((n[1].rate - 2.0 * e1 / tau).abs() < 1e-15);
        assert!((n[1].target[0] - 0.1).abs() < 1e-12 && (n[1].target[1] - 0.05).abs() < 1e-12);
        assert_eq!(n[2], Nudge::default());
        assert_eq!(n[1].acceleration(n[1].target), [0.0, 0.0]);
        let a = n[0].acceleration([0.0, 0.0]);
        assert!((a[0] - n[0].target[0] / tau).abs() < 1e-18);
    }
}
