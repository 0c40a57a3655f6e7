//! Reliability: a restarted run reproduces the straight run bit for bit; SIGINT
//! saves a checkpoint and the resumed run ends where the straight one does; the watchdog names
//! the runaway cell and its force.

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::json;
use sphice::io::trajectories::Trajectories;
use sphice::scenario;
use sphice::simulation::checkpoint::Checkpoint;
use sphice::simulation::{RunFrom, RunOptions, run_to_dir, run_to_dir_with};

fn dir(name: &str) -> PathBuf {
    common::scratch(&format!("restart-{name}"))
}

/// Every value of every cell at every time of `b` is the same f64 in `a`.
fn assert_same_records(a: &Trajectories, b: &Trajectories) -> usize {
    let ka: HashMap<u64, usize> = a.ids.iter().enumerate().map(|(r, &id)| (id, r)).collect();
    let mut compared = 0;
    for (kb, &t) in b.times_s.iter().enumerate() {
        let k = a
            .times_s
            .iter()
            .position(|&s| s == t)
            .unwrap_or_else(|| panic!("time {t} s is not in the straight run"));
        for (rb, id) in b.ids.iter().enumerate() {
            let (ib, ia) = (b.at(rb, kb), a.at(ka[id], k));
            for (name, va, vb) in [
                ("x", &a.x, &b.x),
                ("y", &a.y, &b.y),
                ("u", &a.u, &b.u),
                ("v", &a.v, &b.v),
                ("h", &a.h, &b.h),
                ("a", &a.a, &b.a),
                ("area", &a.area, &b.area),
            ] {
                let (p, q) = (va[ia], vb[ib]);
                assert!(
                    p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan()),
                    "cell {id} {name} at {t} s: straight {p:e}, restarted {q:e}"
                );
            }
            compared += 1;
        }
    }
    compared
}

/// `days` straight (writing a checkpoint halfway), then the second half from that checkpoint:
/// the same trajectories, bit for bit, and the same budget and counts.
fn assert_a_restart_reproduces_the_straight_run(
    mut cfg: sphice::config::Config,
    days: f64,
    name: &str,
) {
    cfg.set_days(days).unwrap();
    let half = 0.5 * days * 86_400.0;
    let (a, b) = (
        dir(&format!("{name}-straight")),
        dir(&format!("{name}-restarted")),
    );
    let opts = RunOptions {
        checkpoint_every_s: Some(half),
        ..Default::default()
    };
    run_to_dir_with(RunFrom::Start(cfg), &a, "test", &mut [], &opts).unwrap();
    let ck_path = a.join(Checkpoint::file_name(half));
    let ck = Checkpoint::read(&ck_path).unwrap();
    assert_eq!(ck.t, half);
    // the finished run also leaves its final state, to be continued from
    let end = Checkpoint::read(&a.join(Checkpoint::file_name(2.0 * half))).unwrap();
    assert_eq!(end.t, 2.0 * half);
    run_to_dir_with(
        RunFrom::Checkpoint(Box::new(ck)),
        &b,
        "test",
        &mut [],
        &RunOptions::default(),
    )
    .unwrap();
    let (ta, tb) = (
        Trajectories::read(&a.join("trajectories.nc")).unwrap(),
        Trajectories::read(&b.join("trajectories.nc")).unwrap(),
    );
    let outputs = (days + 1.0) as usize;
    assert_eq!(tb.times_s.len(), outputs, "the second half, half-daily");
    let n = assert_same_records(&ta, &tb);
    assert!(n > outputs * 600, "{n} records compared");
    let (ja, jb) = (json(&a.join("run.json")), json(&b.join("run.json")));
    for key in [
        "substeps_accepted",
        "substeps_rejected",
        "rhs_evaluations",
        "cells_end",
        "merges",
        "created",
        "export",
        "volume_budget",
        "ice_volume_end_m3",
        "cell_count",
    ] {
        assert_eq!(ja[key], jb[key], "run.json `{key}`");
    }
    assert_eq!(
        std::fs::read_to_string(a.join("budget.csv")).unwrap(),
        std::fs::read_to_string(b.join("budget.csv")).unwrap()
    );
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

/// 8 days straight (writing a checkpoint at day 4), then 4 days from that checkpoint: the same
/// trajectories, bit for bit, and the same budget and counts. With the growth table and the
/// conserving Voronoi reset, so growth, creation (17 cells in 8 days) and the area reset all
/// take part, under the default scheme and its implicit solve.
#[test]
fn a_restart_reproduces_the_straight_run_bit_for_bit() {
    let cfg = scenario::read(
        "arctic-2024",
        &[
            "thermo.sources=\"growth-table\"".into(),
            "cells.areas=\"voronoi-conserving\"".into(),
        ],
    )
    .unwrap();
    assert_a_restart_reproduces_the_straight_run(cfg, 8.0, "implicit");
}

/// The same with RKC, whose checkpoint also holds the spectral direction that warm-starts its
/// next spectral-radius estimate: 4 days, restarted at day 2.
#[test]
fn an_rkc_restart_reproduces_the_straight_run_bit_for_bit() {
    // RKC is explicit: it runs the paper's scheme (the consistent one's viscous regime is too
    // stiff for it)
    let cfg = scenario::read(
        "arctic-2024",
        &[
            "sph.scheme=\"lindsay-stern\"".into(),
            "time.integrator=\"rkc\"".into(),
        ],
    )
    .unwrap();
    assert_a_restart_reproduces_the_straight_run(cfg, 4.0, "rkc");
}

/// SIGINT to a running `sphice run`: it finishes the full step, writes a checkpoint and valid
/// outputs, exits 130 naming the resume command; `sphice run --restart` then ends in the same
/// final state as an uninterrupted run.
#[test]
fn sigint_saves_a_checkpoint_and_the_resumed_run_ends_in_the_same_state() {
    let exe = env!("CARGO_BIN_EXE_sphice");
    let (a, b) = (dir("sigint-straight"), dir("sigint"));
    let args = |out: &Path| {
        vec![
            "run".to_string(),
            "arctic-2024".into(),
            "--days".into(),
            "12".into(),
            "--checkpoint-every".into(),
            "1d".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let child = Command::new(exe)
        .args(args(&b))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // wait for the first daily checkpoint, then interrupt
    let t0 = Instant::now();
    while !b.join(Checkpoint::file_name(86_400.0)).exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint");
        std::thread::sleep(Duration::from_millis(20));
    }
    // the shell's built-in kill: no procps needed
    let kill = Command::new("sh")
        .args(["-c", &format!("kill -INT {}", child.id())])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("sphice run --restart"), "{err}");
    let run = json(&b.join("run.json"));
    assert_eq!(run["status"], "interrupted");
    let day = run["model_days"].as_f64().unwrap();
    assert!(day < 12.0, "stopped early: day {day}");
    let ck = b.join(Checkpoint::file_name(day * 86_400.0));
    assert!(ck.exists(), "{}", ck.display());
    // the interrupted run's outputs are valid files
    let partial = Trajectories::read(&b.join("trajectories.nc")).unwrap();
    assert_eq!(*partial.times_s.last().unwrap(), day * 86_400.0);
    let resumed = Command::new(exe)
        .args(["run", "--restart", &ck.display().to_string()])
        .output()
        .unwrap();
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_eq!(json(&b.join("run.json"))["status"], "complete");
    // the resumed run kept the daily restart files of the run it continued, the final one too
    for d in [11.0, 12.0] {
        let ck = b.join(Checkpoint::file_name(d * 86_400.0));
        assert!(ck.exists(), "{}", ck.display());
    }
    let mut cfg = scenario::read("arctic-2024", &[]).unwrap();
    cfg.set_days(12.0).unwrap();
    run_to_dir(cfg, &a, "test", &mut []).unwrap();
    let (ta, tb) = (
        Trajectories::read(&a.join("trajectories.nc")).unwrap(),
        Trajectories::read(&b.join("trajectories.nc")).unwrap(),
    );
    assert_eq!(*tb.times_s.last().unwrap(), 12.0 * 86_400.0);
    assert!(assert_same_records(&ta, &tb) > 0);
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

/// A 400 m/s wind: within the first full step the free-drift patch passes 2 m/s. The run stops
/// with a diagnostic that names the cell, its position and the air stress as the largest term,
/// writes `crash-state.nc`, and leaves no `run.json`.
#[test]
fn the_watchdog_names_the_runaway_cell_and_its_force() {
    let mut cfg = scenario::read("free-drift", &["wind.u_ms=400.0".into()]).unwrap();
    cfg.set_days(2.0).unwrap();
    let d = dir("watchdog");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("run.json"), "{\"status\": \"complete\"}").unwrap();
    let e = run_to_dir(cfg, &d, "test", &mut []).unwrap_err();
    let msg = format!("{e:#}");
    assert!(msg.contains("watchdog: speed"), "{msg}");
    assert!(msg.contains("above watchdog.max_speed_ms = 2"), "{msg}");
    assert!(msg.contains("cell ") && msg.contains("°N"), "{msg}");
    assert!(msg.contains("largest term: air"), "{msg}");
    assert!(msg.contains("crash-state.nc"), "{msg}");
    assert!(
        !d.join("run.json").exists(),
        "a stale run.json must not survive"
    );
    let crash = Trajectories::read(&d.join("crash-state.nc")).unwrap();
    assert_eq!(crash.times_s.len(), 1);
    assert_eq!(crash.ids.len(), 900);
    std::fs::remove_dir_all(&d).ok();
}

/// `time.spin_up_days`: a run from 2 January spun up from 1 January starts from the ice the
/// straight run from 1 January has on 2 January, and ends in the same state bit for bit (the
/// forcing is dated, the implicit steps keep no state between full steps, and the neighbours
/// are rebuilt on the same days); only the origins restart. A spin-up outside the forcing is
/// an error that names it.
#[test]
fn a_spun_up_run_starts_from_the_spin_up_state() {
    use sphice::simulation::Simulation;
    let run = |set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let mut sim = Simulation::new(scenario::read("arctic-2024", &set).unwrap()).unwrap();
        while !sim.finished() {
            sim.full_step().unwrap();
        }
        sim.cells
    };
    let straight = run(&["time.end=\"2024-01-03\""]);
    let spun = run(&[
        "time.start=\"2024-01-02\"",
        "time.end=\"2024-01-03\"",
        "time.spin_up_days=1.0",
    ]);
    assert_eq!(straight.len(), spun.len());
    assert_eq!(straight.id, spun.id);
    for (a, b) in [
        (&straight.x, &spun.x),
        (&straight.y, &spun.y),
        (&straight.u, &spun.u),
        (&straight.h, &spun.h),
        (&straight.conc, &spun.conc),
        (&straight.area, &spun.area),
    ] {
        assert_eq!(a, b);
    }
    // the start: the spin-up's end, moved off the lattice, with origins reset to it
    let start = Simulation::new(
        scenario::read(
            "arctic-2024",
            &[
                "time.start=\"2024-01-02\"".into(),
                "time.end=\"2024-01-03\"".into(),
                "time.spin_up_days=1.0".into(),
            ],
        )
        .unwrap(),
    )
    .unwrap();
    let fresh = Simulation::new(
        scenario::read("arctic-2024", &["time.start=\"2024-01-02\"".into()]).unwrap(),
    )
    .unwrap();
    assert_ne!(start.cells.x, fresh.cells.x);
    assert!(start.cells.u.iter().any(|&u| u != 0.0));
    for i in 0..start.cells.len() {
        assert_eq!(start.cells.origin[i].time_s, 0.0);
        assert_eq!(
            start.cells.origin[i].xy,
            [start.cells.x[i], start.cells.y[i]]
        );
    }
    let e =
        Simulation::new(scenario::read("arctic-2024", &["time.spin_up_days=3.0".into()]).unwrap())
            .err()
            .expect("the buoys start on 1 January");
    let msg = format!("{e:#}");
    assert!(
        msg.contains("spin-up of `time.spin_up_days` = 3") && msg.contains("2023-12-29"),
        "{msg}"
    );
}
