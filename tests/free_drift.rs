//! The free-drift scenario against the analytic steady state of its own momentum equation.

use sphice::config::Config;
use sphice::geo::coriolis;
use sphice::scenario;
use sphice::simulation::Simulation;

/// Steady free drift in complex form, U = u + iv:
/// 0 = −i f ρ_i h U + ρ_a C_g |U_g| e^{iα} U_g + ρ_w C_w |−U| e^{iβ} (−U).
/// With U = s e^{iφ}: s |ρ_w C_w s e^{iβ} + i f ρ_i h| = |τ_a| (monotone in s, solved by
/// bisection to 1e-13 m/s), then φ = arg τ_a − arg(ρ_w C_w s e^{iβ} + i f ρ_i h).
fn analytic(cfg: &Config, ug: [f64; 2], f: f64, h: f64) -> (f64, f64) {
    let p = &cfg.physics;
    let (a, b) = (
        p.wind_turning_deg.to_radians(),
        p.water_turning_deg.to_radians(),
    );
    let tau = p.rho_air * p.cg * ug[0].hypot(ug[1]);
    let (tx, ty) = (
        tau * (ug[0] * a.cos() - ug[1] * a.sin()),
        tau * (ug[0] * a.sin() + ug[1] * a.cos()),
    );
    let k = p.rho_water * p.cw;
    let m = f * p.rho_ice * h;
    let g = |s: f64| s * (k * s * b.cos()).hypot(k * s * b.sin() + m) - tx.hypot(ty);
    let (mut lo, mut hi) = (0.0, 10.0);
    while hi - lo > 1e-13 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    let s = 0.5 * (lo + hi);
    let phi = ty.atan2(tx) - (k * s * b.sin() + m).atan2(k * s * b.cos());
    (s, phi)
}

#[test]
fn analytic_solution_satisfies_the_balance_to_1e9() {
    let cfg = scenario::read("free-drift", &[]).unwrap();
    let f = coriolis(80.0);
    let (s, phi) = analytic(&cfg, [10.0, 0.0], f, 1.0);
    let (u, v) = (s * phi.cos(), s * phi.sin());
    let p = &cfg.physics;
    let t = p.rho_air * p.cg * 10.0;
    let (a, b) = (
        p.wind_turning_deg.to_radians(),
        p.water_turning_deg.to_radians(),
    );
    let w = p.rho_water * p.cw * s;
    let rx = f * p.rho_ice * v + t * 10.0 * a.cos() + w * (-u * b.cos() + v * b.sin());
    let ry = -f * p.rho_ice * u + t * 10.0 * a.sin() + w * (-u * b.sin() - v * b.cos());
    assert!(rx.abs() < 1e-9 && ry.abs() < 1e-9, "residual {rx} {ry}");
}

/// The largest relative speed error and direction error (°) of the central 4 × 4 cells after
/// the free-drift scenario's run with the given overrides, against the analytic state of
/// thickness `h` m.
fn central_error(set: &[String], h: f64) -> (f64, f64) {
    central_error_against(set, set, h)
}

/// [`central_error`] of the run with `set` against the analytic state of the configuration
/// with `analytic_set`.
fn central_error_against(set: &[String], analytic_set: &[String], h: f64) -> (f64, f64) {
    let cfg = scenario::read("free-drift", set).unwrap();
    let f = coriolis(cfg.geo.plane_lat_deg);
    let reference = scenario::read("free-drift", analytic_set).unwrap();
    let (s, phi) = analytic(&reference, [10.0, 0.0], f, h);
    let mut sim = Simulation::new(cfg).unwrap();
    sim.run(&mut []).unwrap();
    // central 4 × 4 cells of the 30 × 30 patch, by initial id (ids are row-major)
    let mut worst = (0.0f64, 0.0f64);
    for j in 13..17 {
        for i in 13..17 {
            let id = (j * 30 + i) as u64;
            let k = sim.cells.id.iter().position(|&c| c == id).unwrap();
            let (u, v) = (sim.cells.u[k], sim.cells.v[k]);
            let ds = (u.hypot(v) - s).abs() / s;
            let dphi = (v.atan2(u) - phi).to_degrees().abs();
            worst = (worst.0.max(ds), worst.1.max(dphi));
        }
    }
    eprintln!(
        "{set:?}: analytic {s:.6} m/s at {:.4}°; worst central error {:.4} % in speed, {:.2e}° in \
         direction; {} rhs evaluations",
        phi.to_degrees(),
        100.0 * worst.0,
        worst.1,
        sim.stats.rhs_evals
    );
    worst
}

/// The default (the consistent scheme's implicit solve) and the paper's scheme (RKF45, with
/// its velocity smoothing, whose 20-neighbour gain is 0.9995) both reach the analytic state.
#[test]
fn free_drift_scenario_reaches_the_analytic_steady_state() {
    for set in [vec![], vec!["sph.scheme=\"lindsay-stern\"".to_string()]] {
        let worst = central_error(&set, 1.0);
        assert!(
            worst.0 < 0.005,
            "{set:?}: speed error {} %",
            100.0 * worst.0
        );
        assert!(worst.1 < 0.5, "{set:?}: direction error {}°", worst.1);
    }
}

/// The ROS2 integrator at the loose velocity tolerance it is run with (1e-2 m/s) reaches the
/// same steady state: its implicit drag leaves a steady state of F fixed.
#[test]
fn ros2_at_a_loose_tolerance_reaches_the_analytic_steady_state() {
    let worst = central_error(
        &[
            "time.integrator=\"ros2\"".into(),
            "time.tol_velocity_ms=0.01".into(),
        ],
        1.0,
    );
    assert!(worst.0 < 0.005, "speed error {} %", 100.0 * worst.0);
    assert!(worst.1 < 0.5, "direction error {}°", worst.1);
}

/// `physics.drag_area = "ice"` puts the air and water stresses on the ice-covered fraction A of
/// a cell: 0 = −i f ρ_i h U + A (τ_a + τ_w), the free drift of ice h/A thick. At A = 0.5 and
/// h = 1 m the pack drifts as 2-m ice does; with `"cell"` (the paper's) as 1-m ice.
#[test]
fn drag_on_the_ice_fraction_drifts_as_the_ice_thickness() {
    let set = |area: &str| {
        vec![
            "ice.a=0.5".to_string(),
            format!("physics.drag_area=\"{area}\""),
        ]
    };
    for (area, h) in [("ice", 2.0), ("cell", 1.0)] {
        let worst = central_error(&set(area), h);
        assert!(worst.0 < 0.005, "{area}: speed error {} %", 100.0 * worst.0);
        assert!(worst.1 < 0.5, "{area}: direction error {}°", worst.1);
    }
}

/// `physics.water_drag_law = "thickness"`: C_w (1 + h/h_ref)/2. Ice 3 m thick with h_ref = 1 m
/// drifts as under the constant law with twice C_w; at h = h_ref the law is the constant one.
#[test]
fn the_thickness_drag_law_drifts_as_its_drag_coefficient() {
    let cfg = scenario::read("free-drift", &[]).unwrap();
    let cw = cfg.physics.cw;
    let law = |h: f64, h_ref: f64| {
        vec![
            format!("ice.h_m={h:?}"),
            "physics.water_drag_law=\"thickness\"".to_string(),
            format!("physics.water_drag_h_ref_m={h_ref:?}"),
        ]
    };
    for (h, h_ref, factor) in [(3.0, 1.0, 2.0), (1.0, 1.0, 1.0)] {
        let constant = vec![
            format!("ice.h_m={h:?}"),
            format!("physics.cw={:?}", factor * cw),
        ];
        let worst = central_error_against(&law(h, h_ref), &constant, h);
        assert!(worst.0 < 0.005, "h {h}: speed error {} %", 100.0 * worst.0);
        assert!(worst.1 < 0.5, "h {h}: direction error {}°", worst.1);
    }
    // and against the constant law's own C_w it is off, by about 1 − 1/√2 in speed
    let worst = central_error_against(&law(3.0, 1.0), &["ice.h_m=3.0".to_string()], 3.0);
    assert!(worst.0 > 0.1, "speed error {} %", 100.0 * worst.0);
}
