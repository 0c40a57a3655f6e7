//! Resampling a buoy track to every 00 and 12 UTC it covers, linearly in time and in the
//! EPSG:3413 plane.

use chrono::{DateTime, NaiveDateTime};

use super::raw::{BuoyFix, BuoyTrack};
use super::record::BuoyRecord;
use crate::geo::{Ellipsoid, Projection};

/// Default largest gap between the fixes bracketing a resampling time, h.
pub const DEFAULT_MAX_GAP_H: f64 = 3.0;

/// Seconds between resampling times (12 h).
const STEP_S: i64 = 12 * 3600;

fn unix(t: NaiveDateTime) -> i64 {
    t.and_utc().timestamp()
}

fn from_unix(s: i64) -> Option<NaiveDateTime> {
    DateTime::from_timestamp(s, 0).map(|d| d.naive_utc())
}

fn lerp(a: f64, b: f64, w: f64) -> f64 {
    a + (b - a) * w
}

fn lerp_opt(a: Option<f64>, b: Option<f64>, w: f64) -> Option<f64> {
    Some(lerp(a?, b?, w))
}

fn record_of(track: &BuoyTrack, time: NaiveDateTime, f: &BuoyFix) -> BuoyRecord {
    BuoyRecord {
        id: track.id.clone(),
        time,
        lat: f.lat,
        lon: f.lon,
        bp: f.bp,
        ibp: f.ibp,
        iwind_e: f.iwind_e,
        iwind_n: f.iwind_n,
        ita_2m: f.ita_2m,
        iice_c: f.iice_c,
        stationary: track.stationary,
        on_land: track.on_land,
    }
}

/// Resamples a track to every 00 and 12 UTC between its first and last fix (see the module
/// docs). A time gets a record when a fix falls exactly on it, or when the fixes bracketing it
/// are at most `max_gap_h` hours apart; the record carries the track's flags.
pub fn resample_12h(track: &BuoyTrack, max_gap_h: f64) -> Vec<BuoyRecord> {
    let fixes = &track.fixes;
    let (Some(first), Some(last)) = (fixes.first(), fixes.last()) else {
        return Vec::new();
    };
    let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
    let max_gap_s = max_gap_h * 3600.0;
    let (t_first, t_last) = (unix(first.time), unix(last.time));
    let mut target = t_first.div_euclid(STEP_S) * STEP_S;
    if target < t_first {
        target += STEP_S;
    }
    let mut out = Vec::new();
    let mut i = 0; // fixes[i].time <= target
    while target <= t_last {
        while i + 1 < fixes.len() && unix(fixes[i + 1].time) <= target {
            i += 1;
        }
        let Some(time) = from_unix(target) else {
            break;
        };
        let a = &fixes[i];
        let ta = unix(a.time);
        if ta == target {
            out.push(record_of(track, time, a));
        } else if let Some(b) = fixes.get(i + 1) {
            let tb = unix(b.time);
            if (tb - ta) as f64 <= max_gap_s {
                let w = (target - ta) as f64 / (tb - ta) as f64;
                let (xa, ya) = proj.to_xy(a.lat, a.lon);
                let (xb, yb) = proj.to_xy(b.lat, b.lon);
                let (lat, lon) = proj.to_latlon(lerp(xa, xb, w), lerp(ya, yb, w));
                out.push(BuoyRecord {
                    id: track.id.clone(),
                    time,
                    lat,
                    lon,
                    bp: lerp_opt(a.bp, b.bp, w),
                    ibp: lerp(a.ibp, b.ibp, w),
                    iwind_e: lerp_opt(a.iwind_e, b.iwind_e, w),
                    iwind_n: lerp_opt(a.iwind_n, b.iwind_n, w),
                    ita_2m: lerp_opt(a.ita_2m, b.ita_2m, w),
                    iice_c: lerp_opt(a.iice_c, b.iice_c, w),
                    stationary: track.stationary,
                    on_land: track.on_land,
                });
            }
        }
        target += STEP_S;
    }
    out
}
