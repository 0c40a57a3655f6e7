//! Daily means of a run's trajectories: for every 00 UTC output with one a day later, each
//! cell's displacement over the day and its mid-day position and ice (what validation and the
//! daily grids read).

use std::collections::{BTreeMap, HashMap};

use chrono::{NaiveDateTime, Timelike};

use super::trajectories::Trajectories;
use crate::base::time::DAY_S;

/// The model cells over one day: daily-mean velocity (displacement over the day / 86 400 s) at
/// the mid-day position.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelDay {
    /// Mid-day positions, m.
    pub xy: Vec<[f64; 2]>,
    /// Daily-mean velocities, m/s.
    pub vel: Vec<[f64; 2]>,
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
