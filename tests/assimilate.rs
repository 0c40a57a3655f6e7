//! Assimilation on a synthetic twin: the truth is a free-drift run in the Hunke
//! (2001) box under its wind; the model has the same ice under a perturbed wind stress (the
//! drag coefficient × 0.6 and the stress turned 30° to the left, as a weaker wind from another
//! direction would give); the "buoys" are every fourth cell of the truth, sampled at
//! every full step. Half the buoys are assimilated; the others are withheld and score the
//! result. Also: a run never sees an observation after its model time, and never the withheld
//! buoys.

mod common;

use std::collections::HashMap;

use common::{clean, scratch};
use sphice::config::Config;
use sphice::io::iabp::BuoyRecord;
use sphice::simulation::{Callback, Simulation};

/// The 16 × 16-cell free-drift box on the polar-stereographic plane (so cells have latitudes
/// and longitudes), 3 days; the truth's wind stress, or the perturbed one.
fn twin_config(perturbed: bool, extra: &[String]) -> Config {
    let mut set = vec![
        "grid.nx=16",
        "grid.ny=16",
        "grid.dx_m=80000.0",
        "grid.x0_m=40000.0",
        "grid.y0_m=40000.0",
        "physics.rheology=\"free-drift\"",
        "geo.projection=\"polar-stereographic\"",
    ];
    if perturbed {
        set.push("physics.cg=0.00072");
        set.push("physics.wind_turning_deg=30.0");
    }
    set.extend(extra.iter().map(String::as_str));
    common::config("box", &set, 3.0)
}

/// Records every `every`-th cell (by id) as a buoy at each full step.
struct Sampler {
    every: u64,
    records: Vec<BuoyRecord>,
}

impl Callback for Sampler {
    fn call(&mut self, sim: &Simulation) -> anyhow::Result<()> {
        let when = sim.cfg.start() + chrono::Duration::seconds(sim.t.round() as i64);
        let c = &sim.cells;
        for i in 0..c.len() {
            if c.id[i].is_multiple_of(self.every) {
                let (lat, lon) = sim.dynamics.projection.to_latlon(c.x[i], c.y[i]);
                self.records.push(BuoyRecord::fix(
                    &format!("twin{:04}", c.id[i]),
                    when,
                    lat,
                    lon,
                ));
            }
        }
        Ok(())
    }
}

/// Run `cfg`, sampling buoys; the final positions by cell id.
fn run(cfg: Config, every: u64) -> (HashMap<u64, [f64; 2]>, Vec<BuoyRecord>, Simulation) {
    let mut sim = Simulation::new(cfg).unwrap();
    let mut s = Sampler {
        every,
        records: vec![],
    };
    sim.run(&mut [&mut s]).unwrap();
    let c = &sim.cells;
    let end = (0..c.len()).map(|i| (c.id[i], [c.x[i], c.y[i]])).collect();
    (end, s.records, sim)
}

fn write_buoys(dir: &std::path::Path, name: &str, records: &[BuoyRecord]) -> String {
    let p = dir.join(name);
    sphice::io::iabp::write_prepared(records, &p).unwrap();
    p.display().to_string()
}

fn assimilating(file: &str, mode: &str, extra: &[&str]) -> Vec<String> {
    let mut v = vec![
        format!("assimilate.mode=\"{mode}\""),
        format!("assimilate.buoys={}", toml::Value::String(file.into())),
        "assimilate.withhold_fraction=0.5".into(),
        "assimilate.seed=3".into(),
    ];
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

/// Mean distance between the model's and the truth's cells of the buoys in `ids`, km.
fn mean_error_km(
    model: &HashMap<u64, [f64; 2]>,
    truth: &HashMap<u64, [f64; 2]>,
    ids: &[String],
) -> f64 {
    let d: Vec<f64> = ids
        .iter()
        .map(|id| {
            let k: u64 = id.trim_start_matches("twin").parse().unwrap();
            let (m, t) = (model[&k], truth[&k]);
            (m[0] - t[0]).hypot(m[1] - t[1]) / 1e3
        })
        .collect();
    d.iter().sum::<f64>() / d.len() as f64
}

/// Both modes move the perturbed model toward the truth at the withheld buoys. Position mode,
/// fed the model's own track, leaves it where it is. Velocity mode relaxes toward the last
/// observed drift, which is up to one full step old (no observation after the model time), so
/// fed the model's own drift it pulls the model toward its own recent past: that pull must stay
/// smaller than the correction the truth's observations make.
#[test]
fn assimilation_moves_a_perturbed_twin_toward_the_truth_at_withheld_buoys() {
    let dir = scratch("twin");
    let (truth, truth_buoys, _) = run(twin_config(false, &[]), 4);
    let file = write_buoys(&dir, "truth.csv", &truth_buoys);
    let (free, own_buoys, _) = run(twin_config(true, &[]), 4);
    let own = write_buoys(&dir, "own.csv", &own_buoys);
    let l = "assimilate.length_scale_m=300000.0";
    // (mode, setting, largest error left at the withheld buoys as a fraction of the free run's)
    for (mode, setting, most) in [
        ("velocity", "assimilate.timescale_s=900.0", 0.8),
        ("position", "assimilate.window_s=43200.0", 0.5),
    ] {
        let (nudged, _, sim) = run(
            twin_config(true, &assimilating(&file, mode, &[setting, l])),
            4,
        );
        let split = &sim.assimilation.as_ref().unwrap().split;
        assert_eq!((split.withheld.len(), split.assimilated.len()), (32, 32));
        let before = mean_error_km(&free, &truth, &split.withheld);
        let after = mean_error_km(&nudged, &truth, &split.withheld);
        let at_assimilated = mean_error_km(&nudged, &truth, &split.assimilated);
        eprintln!(
            "{mode}: withheld-buoy error {before:.2} km free, {after:.2} km assimilated; assimilated buoys {at_assimilated:.2} km"
        );
        assert!(before > 10.0, "the perturbation must matter: {before} km");
        assert!(
            after < most * before,
            "{mode}: {after} km against {before} km"
        );
        assert!(
            at_assimilated < after,
            "{mode}: the assimilated buoys fit best"
        );
        // observations that equal the model
        let (same, _, _) = run(
            twin_config(true, &assimilating(&own, mode, &[setting, l])),
            4,
        );
        let moved = mean_error_km(&same, &free, &split.withheld);
        eprintln!("{mode}: observations equal to the model move it {moved:.4} km");
        match mode {
            "position" => assert!(moved < 1e-3 * before, "position: moved {moved} km"),
            _ => assert!(moved < before - after, "velocity: moved {moved} km"),
        }
    }
    clean(&dir);
}

/// The cells' state (x, y, u, v by id) at one time.
type State = Vec<(u64, [f64; 4])>;

/// The cells' state after every full step, with its time.
struct States(Vec<(f64, State)>);

impl Callback for States {
    fn call(&mut self, sim: &Simulation) -> anyhow::Result<()> {
        let c = &sim.cells;
        let s = (0..c.len())
            .map(|i| (c.id[i], [c.x[i], c.y[i], c.u[i], c.v[i]]))
            .collect();
        self.0.push((sim.t, s));
        Ok(())
    }
}

fn states(cfg: Config) -> Vec<(f64, State)> {
    let mut sim = Simulation::new(cfg).unwrap();
    let mut s = States(vec![]);
    sim.run(&mut [&mut s]).unwrap();
    s.0
}

/// Replace the positions of the records `which` picks by a point 500 km away.
fn poisoned(records: &[BuoyRecord], which: impl Fn(&BuoyRecord) -> bool) -> Vec<BuoyRecord> {
    records
        .iter()
        .map(|r| {
            let mut r = r.clone();
            if which(&r) {
                r.lat -= 4.5;
                r.lon += 40.0;
            }
            r
        })
        .collect()
}

/// Changing every fix after day 1.5 changes nothing up to day 2 (the full step that starts at
/// day 1.5 uses fixes up to day 1.5 only), bit for bit; changing the withheld buoys' fixes
/// changes nothing at all. Both changes do matter when made to what the run may use.
#[test]
fn a_run_never_uses_a_later_fix_nor_a_withheld_buoy() {
    let dir = scratch("peek");
    let (_, truth, _) = run(twin_config(false, &[]), 4);
    let start = twin_config(false, &[]).start();
    let cut = start + chrono::Duration::hours(36);
    for (mode, setting) in [
        ("velocity", "assimilate.timescale_s=3600.0"),
        ("position", "assimilate.window_s=43200.0"),
    ] {
        let cfg = |name: &str, records: &[BuoyRecord]| {
            let f = write_buoys(&dir, &format!("{mode}-{name}.csv"), records);
            twin_config(true, &assimilating(&f, mode, &[setting]))
        };
        let sim = Simulation::new(cfg("all", &truth)).unwrap();
        let split = sim.assimilation.as_ref().unwrap().split.clone();
        let base = states(cfg("all", &truth));
        let later = states(cfg("later", &poisoned(&truth, |r| r.time > cut)));
        let withheld = states(cfg(
            "withheld",
            &poisoned(&truth, |r| split.is_withheld(&r.id)),
        ));
        let assimilated = states(cfg(
            "assimilated",
            &poisoned(&truth, |r| !split.is_withheld(&r.id)),
        ));
        let day = |s: &[(f64, State)], d: f64| {
            s.iter()
                .find(|(t, _)| (t - d * 86400.0).abs() < 1.0)
                .unwrap()
                .1
                .clone()
        };
        for d in [0.5, 1.0, 1.5, 2.0] {
            assert_eq!(
                day(&base, d),
                day(&later, d),
                "{mode}: day {d} saw a later fix"
            );
        }
        assert_ne!(
            day(&base, 3.0),
            day(&later, 3.0),
            "{mode}: the later fixes matter after day 2"
        );
        assert_eq!(base, withheld, "{mode}: a withheld buoy entered the run");
        assert_ne!(base, assimilated, "{mode}: the assimilated buoys matter");
    }
    clean(&dir);
}

/// A position-mode run restarted from a checkpoint at day 1.5 (ties and counts included) ends
/// bit for bit where the straight run ends; the nudging term is in the cell diagnostics.
#[test]
fn an_assimilated_run_restarts_bit_for_bit_and_reports_its_nudge() {
    let dir = scratch("assim-ck");
    let (_, truth, _) = run(twin_config(false, &[]), 4);
    let f = write_buoys(&dir, "truth.csv", &truth);
    let cfg = twin_config(true, &assimilating(&f, "position", &[]));
    let straight = states(cfg.clone());
    let mut first = Simulation::new(cfg).unwrap();
    first
        .run_with(&mut [], &mut |s| Ok(s.t >= 1.5 * 86400.0 - 1.0))
        .unwrap();
    assert_eq!(first.t, 1.5 * 86400.0);
    let ties = first.assimilation.as_ref().unwrap().ties.len();
    assert!(ties >= 30, "{ties} ties");
    let ck = first.checkpoint(256, 0.0).unwrap();
    let path = dir.join("ck.bin");
    ck.write(&path).unwrap();
    let mut second = Simulation::from_checkpoint(
        &sphice::simulation::checkpoint::Checkpoint::read(&path).unwrap(),
    )
    .unwrap();
    assert_eq!(
        second.assimilation.as_ref().unwrap().ties,
        first.assimilation.as_ref().unwrap().ties
    );
    let mut s = States(vec![]);
    second.run(&mut [&mut s]).unwrap();
    assert_eq!(s.0.last(), straight.last());
    assert_eq!(second.assimilation.as_ref().unwrap().stats, {
        let mut full = Simulation::new(second.cfg.clone()).unwrap();
        full.run(&mut []).unwrap();
        full.assimilation.unwrap().stats
    });
    // the diagnostics name the assimilation's terms
    let report = second.cell_report(second.t, 0);
    assert!(
        report.contains("nudging") && report.contains("drift correction"),
        "{report}"
    );
    clean(&dir);
}
