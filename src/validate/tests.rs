use chrono::NaiveDateTime;

use super::*;
use crate::config::DAY_S;
use crate::config::KernelKind;
use crate::io::iabp::BuoyRecord;
use crate::io::trajectories::Trajectories;
use crate::sph::Gaussian;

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

/// The 25-km Arctic run scored a −56 % speed bias: its 20 nearest cells covered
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

/// Monthly scores: the pairs of each month of the mid-points, keyed "YYYY-MM" across a year
/// end, their counts adding up to the whole; a month's speed bias is its own (the model twice
/// the buoys' speed in December, equal in January); a month of fewer than 3 pairs is left out.
#[test]
fn months_are_scored_on_their_own_pairs() {
    let pair = |month: i32, k: usize, gain: f64| {
        let z = [0.1 + 0.01 * k as f64, -0.05 + 0.003 * (k % 4) as f64];
        stats::Pair {
            buoy: z,
            model: [gain * z[0], gain * z[1]],
            xy: [1e5 * k as f64, 0.0],
            month,
        }
    };
    let dec = 2024 * 12 + 11;
    let mut pairs: Vec<stats::Pair> = (0..12).map(|k| pair(dec, k, 2.0)).collect();
    pairs.extend((0..8).map(|k| pair(dec + 1, k, 1.0)));
    pairs.extend((0..2).map(|k| pair(dec + 2, k, 1.0)));
    let s = score(&pairs, &Options::default()).unwrap();
    let keys: Vec<&str> = s.months.keys().map(|k| k.as_str()).collect();
    assert_eq!(keys, ["2024-12", "2025-01"]);
    assert_eq!((s.months["2024-12"].n, s.months["2025-01"].n), (12, 8));
    assert!((s.months["2024-12"].speed_bias_frac - 1.0).abs() < 1e-12);
    assert!(s.months["2025-01"].speed_bias_frac.abs() < 1e-12);
    assert_eq!(s.all.n, 22);
}
