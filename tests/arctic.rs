//! The Arctic geography of the `arctic-2024` scenario: the initial cells, the coastal points
//! and a cell pushed onshore. Uses only the committed coastline asset.

use sphice::scenario;
use sphice::simulation::Simulation;

const SCENARIO: &str = "scenarios/arctic-2024.toml";

/// The scenario's initial state.
fn initial() -> Simulation {
    Simulation::new(scenario::read(SCENARIO, &[]).unwrap()).unwrap()
}

#[test]
fn initial_cells_are_in_open_ocean_north_of_65n() {
    let sim = initial();
    let (c, b, p) = (&sim.cells, &sim.dynamics.basin, &sim.dynamics.projection);
    eprintln!(
        "arctic-2024: {} cells, {} coastal points",
        c.len(),
        b.n_coast()
    );
    assert!((550..=800).contains(&c.len()), "{} cells", c.len());
    for i in 0..c.len() {
        let (x, y) = (c.x[i], c.y[i]);
        assert!(
            b.is_ocean(x, y),
            "cell {} at ({x}, {y}) is not in the ocean",
            c.id[i]
        );
        let (lat, _) = p.to_latlon(x, y);
        assert!(lat > 65.0, "cell {} at {lat}°N", c.id[i]);
        let near = (0..b.n_coast())
            .map(|k| (b.coast_x[k] - x).hypot(b.coast_y[k] - y))
            .fold(f64::MAX, f64::min);
        assert!(
            near >= 20e3,
            "cell {} is {near} m from a coastal point",
            c.id[i]
        );
    }
}

#[test]
fn consecutive_coastal_points_are_25_km_apart() {
    let sim = initial();
    let b = &sim.dynamics.basin;
    let mut pairs = 0;
    for i in 0..b.n_coast() {
        let j = b.coast_next[i];
        if j == u32::MAX {
            continue;
        }
        let d = (b.coast_x[i] - b.coast_x[j as usize]).hypot(b.coast_y[i] - b.coast_y[j as usize]);
        assert!(
            (20e3..=30e3).contains(&d),
            "coastal points {i} and {j} are {d} m apart"
        );
        pairs += 1;
    }
    assert!(pairs > b.n_coast() / 2, "only {pairs} linked pairs");
    // the ocean-pointing normals are unit vectors
    for n in &b.coast_normal {
        assert!((n[0].hypot(n[1]) - 1.0).abs() < 1e-9);
    }
}

/// Regression: a lattice point exactly on the antimeridian (x = −y), where Natural Earth cuts
/// Chukotka into two polygons, was counted as ocean by the even–odd rule (both rings claimed it),
/// so a cell was seeded on land 80 km from the coast.
#[test]
fn lattice_point_on_the_antimeridian_cut_is_land() {
    let sim = initial();
    let b = &sim.dynamics.basin;
    assert!(b.is_land(-1_700e3, 1_700e3));
    assert!(
        !sim.cells
            .x
            .iter()
            .zip(&sim.cells.y)
            .any(|(&x, &y)| x == -1_700e3 && y == 1_700e3)
    );
}

/// Distance from (x, y) to the nearest segment of the basin's coast lines, m.
fn distance_to_coastline(b: &sphice::geo::Basin, x: f64, y: f64) -> f64 {
    let mut best = f64::MAX;
    for l in &b.coastline {
        for w in l.windows(2) {
            let (ax, ay, ex, ey) = (w[0][0], w[0][1], w[1][0] - w[0][0], w[1][1] - w[0][1]);
            let l2 = ex * ex + ey * ey;
            let s = if l2 > 0.0 {
                (((x - ax) * ex + (y - ay) * ey) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            best = best.min((x - ax - s * ex).hypot(y - ay - s * ey));
        }
    }
    best
}

/// Ten days of a 10 m/s wind towards Alaska and the Canadian Archipelago (free drift would be
/// 0.16 m/s onshore): the coastal force and the coastal points stop the ice at the coast and turn
/// some of it back, and no cell crosses the coast.
#[test]
fn onshore_wind_never_puts_ice_on_land() {
    let over = [
        "wind={ kind = \"uniform\", u_ms = -10.0, v_ms = 0.0 }".to_string(),
        "time.end=2024-01-11".into(),
    ];
    let cfg = scenario::read(SCENARIO, &over).unwrap();
    let mut sim = Simulation::new(cfg).unwrap();
    let coast_distance = |sim: &Simulation, i: usize| {
        let b = &sim.dynamics.basin;
        (0..b.n_coast())
            .map(|k| (b.coast_x[k] - sim.cells.x[i]).hypot(b.coast_y[k] - sim.cells.y[i]))
            .fold(f64::MAX, f64::min)
    };
    let mut closest = f64::MAX;
    let mut turned_back = 0;
    let mut deepest: f64 = 0.0;
    while !sim.finished() {
        sim.full_step().unwrap();
        // A cell "on land" by the 1:110m land mask must still be within the coast's
        // discretisation: the coastal points are 25 km apart and their chords cut across capes
        // of the true coastline by a few km. Deeper inland means the ice crossed the coast.
        for i in 0..sim.cells.len() {
            let (x, y) = (sim.cells.x[i], sim.cells.y[i]);
            if sim.dynamics.basin.is_land(x, y) {
                let d = distance_to_coastline(&sim.dynamics.basin, x, y);
                deepest = deepest.max(d);
                assert!(
                    d < 10e3,
                    "cell {} is {d} m inland at day {}",
                    sim.cells.id[i],
                    sim.t / 86_400.0
                );
            }
        }
        for i in 0..sim.cells.len() {
            let d = coast_distance(&sim, i);
            closest = closest.min(d);
            if d < 30e3 && sim.cells.u[i] > 0.0 {
                turned_back += 1;
            }
        }
    }
    // the cells that ended at the windward coast (x < −1500 km, within 30 km of a coastal point)
    let at_coast: Vec<usize> = (0..sim.cells.len())
        .filter(|&i| sim.cells.x[i] < -1_500e3 && coast_distance(&sim, i) < 30e3)
        .collect();
    let mean_onshore =
        at_coast.iter().map(|&i| -sim.cells.u[i]).sum::<f64>() / at_coast.len() as f64;
    eprintln!(
        "{} cells at the windward coast, mean onshore speed {mean_onshore:.4} m/s; closest approach {:.1} km; {turned_back} cell-steps moving back offshore; deepest inside the 1:110m land mask {:.1} km",
        at_coast.len(),
        closest / 1e3,
        deepest / 1e3
    );
    assert!(at_coast.len() >= 5);
    assert!(
        mean_onshore < 0.05,
        "mean onshore speed {mean_onshore} m/s at the coast"
    );
    assert!(turned_back > 0, "no cell was turned back");
    assert!(
        closest > 2.5e3,
        "a cell came within {closest} m of a coastal point"
    );
}

fn region_error(region: &str) -> String {
    let over = [
        format!("domain.region_lonlat={region}"),
        "domain.open_boundaries=[]".to_string(),
    ];
    let cfg = scenario::read(SCENARIO, &over).unwrap();
    match Simulation::new(cfg) {
        Ok(_) => panic!("region {region} was accepted"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn a_self_crossing_domain_is_a_clear_error() {
    let msg = region_error("[[0.0, 80.0], [90.0, 80.0], [0.0, 85.0], [90.0, 85.0]]");
    assert!(
        msg.contains("crosses itself") && msg.contains("region_lonlat"),
        "{msg}"
    );
}

#[test]
fn an_empty_domain_is_a_clear_error() {
    // a small square in the middle of the Greenland ice sheet: no ocean, no coast
    let msg = region_error("[[-45.0, 72.0], [-40.0, 72.0], [-40.0, 74.0], [-45.0, 74.0]]");
    assert!(msg.contains("no coast") || msg.contains("no cell"), "{msg}");
}

#[test]
fn a_missing_coastline_file_is_named() {
    let over = ["domain.coastline=/nonexistent/coast.shp".to_string()];
    let cfg = scenario::read(SCENARIO, &over).unwrap();
    let msg = format!("{:#}", Simulation::new(cfg).err().unwrap());
    assert!(msg.contains("/nonexistent/coast.shp"), "{msg}");
}

/// The thin-plate SLP analysis of three days of buoy pressures (a committed fixture) gives
/// geostrophic winds that, turned by the scenario's 30°, correlate with the buoys' reanalysis
/// 10-m winds at a complex vector correlation of at least 0.85.
#[test]
fn analysed_geostrophic_wind_matches_the_buoy_winds() {
    use sphice::forcing::slp;
    let path = std::path::Path::new("tests/fixtures/iabp/prepared_2024-01-10_3days.csv");
    let records = sphice::io::iabp::read_prepared(path).unwrap();
    let cfg = scenario::read(
        SCENARIO,
        &["time.start=2024-01-10".into(), "time.end=2024-01-13".into()],
    )
    .unwrap();
    let proj = sphice::geo::Projection::from_section(&cfg.geo);
    let analysis = slp::SlpAnalysis {
        source: slp::PressureSource::Reanalysis,
        smoothing: 1e-3,
        min_buoys: 10,
        max_gap_s: 1.5 * 86_400.0,
        rho_air: cfg.physics.rho_air,
    };
    let grid = sphice::forcing::slp_grid(&cfg.forcing_setting(), 100e3);
    let field = slp::geostrophic_from_buoys(
        &records,
        &proj,
        cfg.start(),
        cfg.duration_s(),
        grid,
        &analysis,
    )
    .unwrap();
    let (r, n) = slp::wind_correlation_at_buoys(
        &records,
        &field,
        &proj,
        cfg.start(),
        cfg.physics.wind_turning_deg,
    );
    eprintln!("geostrophic vs iWind at the buoys, 10-13 Jan 2024: |R| = {r:.3} over {n} records");
    assert!(n > 500, "{n} records");
    assert!(r >= 0.85, "|R| = {r}");
}

/// Forcing that does not cover the run is a clear error.
#[test]
fn a_run_outside_the_buoy_coverage_is_a_clear_error() {
    let over = [
        "time.start=2025-01-01".to_string(),
        "time.end=2025-01-05".into(),
        "wind={ kind = \"iabp-slp\" }".into(),
    ];
    let cfg = scenario::read(SCENARIO, &over).unwrap();
    let msg = format!("{:#}", Simulation::new(cfg).err().unwrap());
    // it names the dates the buoys cover and the dates the run needs
    assert!(
        msg.contains("do not cover the run: they cover 2024-01-01 00:00 UTC to 2024-06-30")
            && msg.contains("the run needs 2025-01-01 00:00 UTC to 2025-01-05 00:00 UTC"),
        "{msg}"
    );
    // so is a run that begins inside them and ends after them
    let over = [
        "time.start=2024-06-20".to_string(),
        "time.end=2024-07-10".into(),
    ];
    let cfg = scenario::read(SCENARIO, &over).unwrap();
    let msg = format!("{:#}", Simulation::new(cfg).err().unwrap());
    assert!(
        msg.contains("they cover 2024-01-01 00:00 UTC to 2024-06-30")
            && msg.contains("needs 2024-06-20 00:00 UTC to 2024-07-10 00:00 UTC"),
        "{msg}"
    );
}
