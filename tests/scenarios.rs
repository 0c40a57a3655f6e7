//! The idealised basin scenarios end to end: they run to completion with finite values, every
//! cell stays inside the basin, ice volume is conserved while cells only move, and a run writes
//! its outputs and is reproducible.

mod common;

use common::{clean, config, run_into, scratch};
use sphice::forcing::DragArea;
use sphice::scenario;
use sphice::simulation::Simulation;

fn assert_finite_and_inside(sim: &Simulation) {
    let c = &sim.cells;
    for i in 0..c.len() {
        for (name, v) in [
            ("x", c.x[i]),
            ("y", c.y[i]),
            ("u", c.u[i]),
            ("v", c.v[i]),
            ("h", c.h[i]),
            ("a", c.conc[i]),
            ("area", c.area[i]),
        ] {
            assert!(v.is_finite(), "cell {}: {name} = {v}", c.id[i]);
        }
        assert!((0.0..=1.0).contains(&c.conc[i]) && c.h[i] >= 0.0);
    }
    assert_eq!(sim.cells_outside(), 0, "cells left the basin");
}

#[test]
fn box_runs_to_completion_inside_the_basin() {
    let cfg = scenario::read("box", &[]).unwrap();
    let mut sim = Simulation::new(cfg).unwrap();
    sim.run(&mut []).unwrap();
    assert!((sim.t - 3.0 * 86_400.0).abs() < 1e-6);
    assert_finite_and_inside(&sim);
    // the ice moved: the wind and ocean do work
    let speed: f64 = sim
        .cells
        .u
        .iter()
        .zip(&sim.cells.v)
        .map(|(u, v)| u.hypot(*v))
        .sum::<f64>()
        / sim.cells.len() as f64;
    assert!(speed > 0.01, "mean speed {speed}");
}

/// Without smoothing of h and A (the only step that redistributes ice), Σ a·h is conserved to
/// rounding through a day of convergent, divergent and shearing box flow.
#[test]
fn ice_volume_is_conserved_while_cells_only_move() {
    let cfg = scenario::read("box", &["sph.smooth_ice=false".into()]).unwrap();
    let mut sim = Simulation::new(cfg).unwrap();
    let v0 = sim.cells.volume();
    let area0: f64 = sim.cells.area.iter().sum();
    sim.full_step().unwrap();
    sim.full_step().unwrap();
    let v1 = sim.cells.volume();
    let area1: f64 = sim.cells.area.iter().sum();
    eprintln!(
        "volume change {:.3e} (relative), area change {:.3e}",
        (v1 - v0) / v0,
        (area1 - area0) / area0
    );
    assert!(((v1 - v0) / v0).abs() < 1e-12, "volume {v0} -> {v1}");
    // the cells did deform, so conservation is not trivial
    assert!(((area1 - area0) / area0).abs() > 1e-6);
}

#[test]
fn a_run_writes_its_outputs_and_is_reproducible() {
    let dir = scratch("test-run");
    let cfg = config("free-drift", &[], 1.0);
    let s1 = run_into(cfg.clone(), &dir.join("a"));
    // the written configuration reproduces the run exactly
    let again = sphice::config::Config::read(&dir.join("a/config.toml"), &[]).unwrap();
    assert_eq!(again, cfg);
    let s2 = run_into(again, &dir.join("b"));
    assert_eq!(s1.substeps_accepted, s2.substeps_accepted);
    // the cell count per full step: two half days, no cell lost on the open f-plane
    assert_eq!(s1.cell_count.day, [0.5, 1.0]);
    assert_eq!(s1.cell_count.cells, [900, 900]);
    // the export series has one entry per full step (no open boundary here)
    assert_eq!(s1.export_series.day, [0.5, 1.0]);
    let a = std::fs::read(dir.join("a/trajectories.nc")).unwrap();
    let b = std::fs::read(dir.join("b/trajectories.nc")).unwrap();
    assert!(a == b, "same configuration, different trajectories");
    for f in ["config.toml", "trajectories.nc", "run.json"] {
        assert!(dir.join("a").join(f).exists(), "{f} missing");
    }
    // no temporary files left behind
    for e in std::fs::read_dir(dir.join("a")).unwrap() {
        let n = e.unwrap().file_name().into_string().unwrap();
        assert!(!n.ends_with(".tmp"), "left {n}");
    }
    clean(&dir);
}

/// The same configuration gives bit-identical numbers on 1 and 2 threads, with RKF45 and with
/// ROS2 (whose Jacobian blocks and forcing tendency are parallel too).
#[test]
fn results_do_not_depend_on_the_thread_count() {
    let run = |threads: usize, set: &[String]| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let cfg = scenario::read("box", set).unwrap();
            let mut sim = Simulation::new(cfg).unwrap();
            sim.full_step().unwrap();
            sim.cells
        })
    };
    assert!(run(1, &[]) == run(2, &[]));
    // (at its working tolerance: at the paper's 1e-4 m/s its first-order error estimate
    // holds the box's thin, accelerating cells to sub-second steps)
    let ros2 = [
        "time.integrator=\"ros2\"".to_string(),
        "time.tol_velocity_ms=0.01".to_string(),
    ];
    assert!(run(1, &ros2) == run(2, &ros2));
    // the consistent scheme's implicit solve (ghost particles, hourglass control, BiCGSTAB)
    let consistent = [
        "sph.scheme=\"consistent\"".to_string(),
        "time.integrator=\"implicit\"".to_string(),
        "physics.pressure=\"replacement\"".to_string(),
    ];
    assert!(run(1, &consistent) == run(2, &consistent));
}

/// The Mehlmann et al. (2021) benchmark: the first 0.02 day (the stiff start from rest) runs with
/// finite values and every cell inside the box. The full 2-day run takes about 20 minutes on
/// 2 cores and is measured with `sphice run mehlmann` instead (docs/measurements.md).
#[test]
fn mehlmann_start_runs_inside_the_basin() {
    let cfg = config("mehlmann", &[], 0.02);
    let mut sim = Simulation::new(cfg).unwrap();
    let v0 = sim.cells.volume();
    sim.run(&mut []).unwrap();
    assert_finite_and_inside(&sim);
    assert!(sim.stats.accepted > 0);
    // h smoothing redistributes a little volume; nothing is lost wholesale
    assert!((sim.cells.volume() / v0 - 1.0).abs() < 1e-2);
}

/// `scenarios/ridging.toml` resolves to the case of `sphice::validate::ridging`: compact 1-m ice
/// over x ∈ [0, 500 km] of a 600-km box, the wind along +x onto the downwind wall, f = 0, no
/// ocean, no turning, the replacement pressure, and the default case's constants.
#[test]
fn ridging_scenario_is_the_analytic_case() {
    use sphice::config::{CoriolisKind, IceInit, PressureKind, VectorFieldConfig};
    use sphice::validate::ridging::{Channel, Pack, RidgingCase, score};
    let cfg = scenario::read(
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/ridging.toml"),
        &[],
    )
    .unwrap();
    let case = RidgingCase::default();
    let p = &cfg.physics;
    assert_eq!(
        (p.p_star(), p.ellipse_e, p.strength_c, p.delta_min),
        (case.p_star, case.ellipse_e, case.strength_c, case.delta_min)
    );
    assert_eq!(
        (p.rho_ice, p.rho_air, p.cg, p.cw),
        (case.rho_ice, case.rho_air, case.drag_air, case.drag_water)
    );
    assert_eq!((p.wind_turning_deg, p.water_turning_deg), (0.0, 0.0));
    assert_eq!((p.coriolis, p.coriolis_f), (CoriolisKind::Constant, 0.0));
    assert_eq!(p.pressure, Some(PressureKind::Replacement));
    assert_eq!(
        cfg.wind,
        VectorFieldConfig::Uniform {
            u_ms: case.wind_ms,
            v_ms: 0.0
        }
    );
    assert_eq!(cfg.ocean, VectorFieldConfig::Zero);
    assert_eq!(
        cfg.ice,
        IceInit::Uniform {
            h_m: case.h0_m,
            a: case.a0
        }
    );
    let d = cfg.domain.clone();
    assert_eq!((d.xmin_m, d.xmax_m), (0.0, case.box_length_m));
    let channel = Channel::scenario();
    assert_eq!(d.ymax_m - d.ymin_m, channel.width_m);
    assert_eq!(cfg.grid.ny, channel.rows);

    // the initial pack: 500 km of undeformed ice from the upwind wall, at rest
    let sim = Simulation::new(cfg).unwrap();
    let c = &sim.cells;
    let pack = Pack {
        x: c.x.clone(),
        h: c.h.clone(),
        a: c.conc.clone(),
        area: c.area.clone(),
        u: c.u.clone(),
        v: c.v.clone(),
    };
    let s = score(&case, &channel, &pack, case.initial_volume_m3(&channel)).unwrap();
    assert_eq!(c.len(), 20 * 8);
    assert!(s.upwind_edge_m.abs() < 1e-6, "{}", s.upwind_edge_m);
    assert!((s.length_from_area_m - case.length_m).abs() < 1e-6);
    assert!((s.length_from_positions_m - case.length_m).abs() < 1e-6);
    assert!(s.volume_change_rel.abs() < 1e-12);
    assert_eq!(s.max_speed_ms, 0.0);
    // the wind blows onto the wall 100 km downwind of the ice
    assert!(d.xmax_m > s.upwind_edge_m + s.length_from_positions_m);
}

/// `scenarios/ridging-paper.toml` is the same case under the paper's scheme: its resolved
/// configuration differs from `ridging.toml`'s only in the scheme's keys.
#[test]
fn ridging_paper_differs_only_in_the_scheme() {
    let read = |f: &str| {
        scenario::read(
            &format!("{}/scenarios/{f}", env!("CARGO_MANIFEST_DIR")),
            &[],
        )
        .unwrap()
    };
    let (mut paper, consistent) = (read("ridging-paper.toml"), read("ridging.toml"));
    assert_eq!(consistent.sph.scheme, sphice::config::Scheme::Consistent);
    assert_eq!(paper.sph.scheme, sphice::config::Scheme::LindsayStern);
    assert_eq!(
        (consistent.time.integrator(), paper.time.integrator()),
        (
            sphice::config::IntegratorKind::Implicit,
            sphice::config::IntegratorKind::Rkf45
        )
    );
    paper.scenario = consistent.scenario.clone();
    paper.sph = consistent.sph.clone();
    paper.time = consistent.time.clone();
    // the coastal force's reach follows the scheme (a penetration force only)
    paper.physics.coast_force_rcut_m = consistent.physics.coast_force_rcut_m;
    // and so does the area the drag acts on
    assert_eq!(
        (paper.physics.drag_area, consistent.physics.drag_area),
        (Some(DragArea::Cell), Some(DragArea::Ice))
    );
    paper.physics.drag_area = consistent.physics.drag_area;
    assert_eq!(paper, consistent);
}

/// `sphice validate-ridging` on a day of `scenarios/ridging.toml`: it scores the
/// run against the analytic case its configuration sets up and writes `ridging.json`; the
/// volume is kept to rounding (the ice has not reached the wall yet, so the score itself is
/// not the steady state's); a run of another case is refused by name.
#[test]
fn validate_ridging_scores_a_ridging_run() {
    let cfg = config(
        &format!("{}/scenarios/ridging.toml", env!("CARGO_MANIFEST_DIR")),
        &[],
        1.0,
    );
    let dir = scratch("validate-ridging");
    run_into(cfg, &dir);
    let exe = env!("CARGO_BIN_EXE_sphice");
    let out = std::process::Command::new(exe)
        .args(["validate-ridging", &dir.display().to_string()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("undeformed 186.7 km, length 389.7 km"),
        "{err}"
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("ridging.json")).unwrap()).unwrap();
    assert!(
        j["volume_change_rel"].as_f64().unwrap().abs() < 1e-12,
        "{j}"
    );
    // 160 cells, none lost; still drifting at about free drift's 0.166 m/s
    assert_eq!(
        j["ramp_cells"].as_u64().unwrap()
            + j["undeformed_cells"].as_u64().unwrap()
            + j["beyond_cells"].as_u64().unwrap(),
        160
    );
    assert!(j["max_speed_ms"].as_f64().unwrap() > 0.1, "{j}");
    clean(&dir);
    let free = config("free-drift", &[], 0.5);
    let dir = scratch("validate-ridging-free");
    run_into(free, &dir);
    let out = std::process::Command::new(exe)
        .args(["validate-ridging", &dir.display().to_string()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("a ridging run needs `domain.kind = \"box\"`"),
        "{err}"
    );
    clean(&dir);
}
