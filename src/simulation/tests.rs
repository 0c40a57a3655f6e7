use super::*;
use crate::config::IceSmoothing;

/// `sphice bench` and `cargo bench` timed the rhs of a simulation that had not stepped:
/// its neighbour lists were empty, so the SPH sums, most of the cost, were left out (the
/// 25-km Arctic case measured 440 ns per cell against 2–4 µs in the run). The rhs of a
/// new simulation now equals the one with its lists built.
#[test]
fn regression_the_rhs_of_a_new_simulation_had_no_neighbour_sums() {
    let cfg = crate::scenario::box_lattice(8, 0.5).unwrap();
    let (mut fresh, mut built) = (
        Simulation::new(cfg.clone()).unwrap(),
        Simulation::new(cfg).unwrap(),
    );
    built.rebuild_neighbours();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    fresh.evaluate_rhs(&mut a);
    built.evaluate_rhs(&mut b);
    assert_eq!(a, b);
    assert_eq!(fresh.neighbours().len(), fresh.cells.len());
    assert!(fresh.neighbours().of(0).len() > 1);
    // the edge cells feel the stress of the pack's free edge (P_r = P): the sums matter
    assert!(b.chunks(4).any(|d| d[2] != 0.0 || d[3] != 0.0));
}

/// A 25-km Arctic run failed inside a full step with a cell's area at infinity,
/// and its crash state could not be written: the accepted sub-steps had already advanced
/// h, A and area in place. A failed full step now leaves the cells as they were at its
/// start.
#[test]
fn regression_a_failed_full_step_left_its_cells_half_advanced() {
    let cfg = crate::scenario::read(
        "free-drift",
        &[
            "thermo.sources=\"growth-table\"".into(),
            "time.start=\"2001-01-01\"".into(),
            "time.end=\"2001-01-05\"".into(),
            "time.max_substeps=3".into(),
        ],
    )
    .unwrap();
    let mut sim = Simulation::new(cfg).unwrap();
    let before = sim.cells.clone();
    let e = sim.full_step().unwrap_err();
    assert!(
        format!("{e:#}").contains("failed in the full step"),
        "{e:#}"
    );
    assert!(sim.cells == before, "a failed full step changed the cells");
    assert_eq!(sim.t, 0.0);
}

/// Removal at the thresholds of docs/model.md §9: h ≤ 1e-3 m or A ≤ 1e-3 goes, its remaining ice is
/// booked as melted, and the rest of the pack (ids, state, origins) is untouched.
#[test]
fn ice_free_cells_are_removed_and_booked() {
    let cfg = crate::scenario::read("free-drift", &[]).unwrap();
    let mut sim = Simulation::new(cfg).unwrap();
    let n = sim.cells.len();
    sim.cells.h[3] = 1e-3; // at the threshold: removed
    sim.cells.conc[7] = 5e-4;
    sim.cells.h[8] = 1.1e-3; // just above: kept
    let (area3, area7, h7) = (sim.cells.area[3], sim.cells.area[7], sim.cells.h[7]);
    let v_before = sim.cells.volume();
    let id9 = sim.cells.id[9];
    sim.remove_ice_free();
    assert_eq!(sim.cells.len(), n - 2);
    assert_eq!(sim.cells.origin.len(), n - 2);
    assert!(!sim.cells.id.contains(&3) && !sim.cells.id.contains(&7));
    assert_eq!(sim.cells.id[7], id9, "order kept");
    assert_eq!(sim.melted.cells, 2);
    let melted_v = area3 * 1e-3 + area7 * h7;
    assert!((sim.melted.volume_m3 - melted_v).abs() < 1e-6 * melted_v);
    assert!((v_before - sim.cells.volume() - melted_v).abs() < 1e-9 * v_before);
    // nothing more to remove
    sim.remove_ice_free();
    assert_eq!(sim.melted.cells, 2);
}

/// docs/model.md §8.5 on the Hunke box: interior cells of the regular lattice have Δx², and the
/// polygons of cells and coastal points tile the closed box exactly.
#[test]
fn voronoi_areas_are_the_lattice_spacing_and_tile_the_box() {
    let cfg = crate::scenario::read("box", &[]).unwrap();
    let sim = Simulation::new(cfg).unwrap();
    let a = sim.voronoi_areas();
    let n = sim.cells.len();
    let dx = sim.cfg.grid.dx_m;
    let d = &sim.cfg.domain;
    let (w, h) = (d.xmax_m - d.xmin_m, d.ymax_m - d.ymin_m);
    let sum: f64 = a.iter().sum();
    assert!(
        (sum / (w * h) - 1.0).abs() < 1e-9,
        "sum {sum} against {}",
        w * h
    );
    let mut interior = 0;
    for (i, area) in a.iter().enumerate().take(n) {
        let (x, y) = (sim.cells.x[i], sim.cells.y[i]);
        if x > d.xmin_m + 2.0 * dx
            && x < d.xmax_m - 2.0 * dx
            && y > d.ymin_m + 2.0 * dx
            && y < d.ymax_m - 2.0 * dx
        {
            assert!((area / (dx * dx) - 1.0).abs() < 1e-9, "cell {i}: {area}");
            interior += 1;
        }
    }
    assert!(interior > 500);
}

/// The conserving reset keeps volume and ice area while it moves area between cells.
#[test]
fn the_conserving_voronoi_reset_keeps_volume() {
    let cfg = crate::scenario::read("box", &["cells.areas=\"voronoi-conserving\"".into()]).unwrap();
    let mut sim = Simulation::new(cfg).unwrap();
    // perturb the lattice so the polygons differ from the initial areas
    for i in 0..sim.cells.len() {
        sim.cells.x[i] += 7e3 * ((i * 7919) % 13) as f64 / 13.0 - 3.5e3;
        // next to the walls the coastal points' polygons take up to 44 % of a cell's area:
        // (more with the perturbation): A ≤ 0.4 stays below 1 after rescaling, so no ice area
        // is ridged away
        sim.cells.conc[i] = sim.cells.conc[i].min(0.4);
    }
    let (v0, i0) = (sim.cells.volume(), sim.cells.ice_area());
    sim.reset_areas();
    assert!((sim.cells.volume() / v0 - 1.0).abs() < 1e-12);
    assert!(
        (sim.cells.ice_area() / i0 - 1.0).abs() < 1e-12,
        "{} {}",
        sim.cells.ice_area(),
        i0
    );
    assert!(
        sim.cells
            .area
            .iter()
            .any(|&a| (a / 1.6e9 - 1.0).abs() > 1e-3)
    );
}

fn cleared_free_drift(month: &str) -> (Simulation, Vec<[f64; 2]>) {
    let cfg = crate::scenario::read(
        "free-drift",
        &[
            "thermo.sources=\"growth-table\"".into(),
            format!("time.start=\"2001-{month}-01\""),
            format!("time.end=\"2001-{month}-05\""),
        ],
    )
    .unwrap();
    let mut sim = Simulation::new(cfg).unwrap();
    for i in 0..sim.cells.len() {
        sim.cells.u[i] = 0.1;
        sim.cells.v[i] = -0.02;
    }
    // clear a 3 × 3 block in the middle of the 30 × 30 lattice
    let (cx, cy) = (sim.cells.x[15 * 30 + 15], sim.cells.y[15 * 30 + 15]);
    let dx = sim.cfg.grid.dx_m;
    let hole = |x: f64, y: f64| (x - cx).abs() < 1.5 * dx && (y - cy).abs() < 1.5 * dx;
    let c = &sim.cells;
    let cleared: Vec<[f64; 2]> = (0..c.len())
        .filter(|&i| hole(c.x[i], c.y[i]))
        .map(|i| [c.x[i], c.y[i]])
        .collect();
    let keep: Vec<bool> = (0..c.len()).map(|i| !hole(c.x[i], c.y[i])).collect();
    sim.drop_cells(&keep);
    (sim, cleared)
}

/// docs/model.md §9: new cells appear at the lattice sites of a cleared region when open water
/// freezes (January), with h = 0.1 m, A = 1 and the velocity of the ice around them; none
/// appear in July, when open water melts.
#[test]
fn new_cells_form_in_a_cleared_region_when_open_water_freezes() {
    let (mut sim, cleared) = cleared_free_drift("01");
    assert_eq!(cleared.len(), 9);
    let n = sim.cells.len();
    let v0 = sim.cells.volume();
    sim.create_cells();
    assert_eq!(sim.cells.len(), n + 9);
    assert_eq!(sim.created.cells, 9);
    for k in n..n + 9 {
        let p = [sim.cells.x[k], sim.cells.y[k]];
        assert!(cleared.contains(&p), "new cell at {p:?}");
        assert_eq!((sim.cells.h[k], sim.cells.conc[k]), (0.1, 1.0));
        assert!((sim.cells.u[k] - 0.1).abs() < 1e-12 && (sim.cells.v[k] + 0.02).abs() < 1e-12);
        assert_eq!(sim.cells.id[k], 900 + (k - n) as u64, "fresh ids");
    }
    let added = sim.cells.volume() - v0;
    assert!((added - sim.created.volume_m3).abs() < 1e-6 * added);
    // the sites are now occupied: nothing more forms
    sim.create_cells();
    assert_eq!(sim.created.cells, 9);
    let (mut summer, _) = cleared_free_drift("07");
    summer.create_cells();
    assert_eq!(summer.created.cells, 0);
}

/// A gap in a pack of the initial density: one cell of the lattice pushed 0.8Δx aside
/// leaves its site more than 0.75Δx from every cell, but the cells are as dense as ever
/// (SPH number density ≈ 0.97), so no cell forms; docs/model.md §9's distance rule alone
/// (`create_max_density` ≥ 1.1) makes one. Such gaps drove the creation run-away of the
/// two-year FNOC run (697 → 1039 cells).
#[test]
fn no_new_cell_in_a_gap_of_a_compact_pack() {
    let gap = |max_a: f64| {
        let cfg = crate::scenario::read(
            "free-drift",
            &[
                "thermo.sources=\"growth-table\"".into(),
                "time.start=\"2001-01-01\"".into(),
                "time.end=\"2001-01-05\"".into(),
                format!("cells.create_max_density={max_a}"),
            ],
        )
        .unwrap();
        let mut sim = Simulation::new(cfg).unwrap();
        let dx = sim.cfg.grid.dx_m;
        let k = 15 * 30 + 15;
        sim.cells.x[k] += 0.8 * dx;
        sim.cells.y[k] += 0.1 * dx;
        sim.create_cells();
        sim.created.cells
    };
    assert_eq!(gap(0.9), 0);
    assert_eq!(gap(1.1), 1);
}

/// `yearly`: two model years of made-up steps give each year's ranges (with the days they
/// fall on) and the year's own export, not the running total.
#[test]
fn yearly_ranges_and_export_per_year() {
    let (mut sim, _) = cleared_free_drift("01");
    sim.export = vec![Export {
        name: "Fram Strait".into(),
        cells: 0,
        ice_area_m2: 0.0,
        volume_m3: 0.0,
    }];
    let year = 365.25 * crate::config::DAY_S;
    sim.steps = (1..=4)
        .map(|k| {
            let t_end = k as f64 * 0.5 * year;
            FullStepInfo {
                t_end,
                accepted: 1,
                rejected: 0,
                cells: 100 + k,
                export: vec![(k as f64 * 1e9, k as f64 * 2e9)],
                budget: VolumeBudget::default(),
                // winter maximum in the first half of each year
                ice_area_m2: if k % 2 == 1 { 7e12 } else { 5e12 },
                volume_m3: 1e13,
                cell_area_m2: 5e12,
                created: 0,
                merged: 0,
                melted: 0,
                energy: None,
            }
        })
        .collect();
    let y = yearly(&sim);
    assert_eq!(y.len(), 2);
    assert_eq!(y[1].year, 2);
    assert_eq!(y[1].cells.min, 103.0);
    assert_eq!(y[1].ice_area_km2.max, 7e6);
    assert_eq!(y[1].ice_area_km2.min, 5e6);
    assert_eq!(y[1].mean_thickness_m.max, 2.0);
    // the cumulative export went 2e9 → 4e9 m² in year 2: 2000 km² that year
    assert_eq!(y[1].export["Fram Strait"].ice_area_km2, 2000.0);
    assert_eq!(y[0].export["Fram Strait"].volume_km3, 4.0);
    // run.json keeps the key names
    let v = serde_json::to_value(&y).unwrap();
    assert_eq!(v[1]["cells"]["min"], 103.0);
    assert_eq!(v[1]["export"]["Fram Strait"]["ice_area_km2"], 2000.0);
}

/// The volume budget closes: every full step's change of Σ a·h is its counted terms
/// (sources, clip, export, melt, creation) to 1e-9, and the totals add up over the run.
/// The finding of the ten-year FNOC run: Shepard smoothing of h moves volume when
/// cell area and thickness are correlated, because its weighted mean leans toward the large
/// cells' values. On a lattice whose areas grow as the thickness falls it takes 4 % of
/// the volume in one smoothing; the conserving rule keeps Σ a h and
/// Σ a A to rounding, keeps every value between its neighbours' extremes, leaves a uniform
/// field alone, and still smooths.
#[test]
fn conserving_ice_smoothing_keeps_volume_where_shepard_makes_it() {
    let run = |rule: IceSmoothing, uniform: bool| {
        // the paper's scheme smooths h and A; the consistent one does not
        let mut cfg =
            crate::scenario::read("free-drift", &["sph.scheme=\"lindsay-stern\"".into()]).unwrap();
        cfg.sph.ice_smoothing = rule;
        cfg.sph.smooth_velocity = Some(false);
        let mut sim = Simulation::new(cfg).unwrap();
        let c = &mut sim.cells;
        for i in 0..c.len() {
            let q = (0.37 * i as f64).sin();
            if !uniform {
                c.h[i] = 2.0 + 1.5 * q;
                c.conc[i] = 0.8 + 0.15 * q;
                // thin ice in large cells
                c.area[i] = 1e10 * (1.0 - 0.4 * q);
            }
        }
        sim.rebuild_neighbours();
        let before = (sim.cells.clone(), sim.cells.volume(), sim.cells.ice_area());
        sim.smooth();
        (before, sim)
    };
    let ((_, v0, _), shepard) = run(IceSmoothing::Shepard, false);
    let gain = shepard.cells.volume() / v0 - 1.0;
    assert!(
        gain < -0.01,
        "Shepard smoothing changed the volume by {gain:e}"
    );
    let ((c0, v0, a0), cons) = run(IceSmoothing::Conserving, false);
    let c = &cons.cells;
    assert!(
        (c.volume() / v0 - 1.0).abs() < 1e-12,
        "{}",
        c.volume() / v0 - 1.0
    );
    assert!((c.ice_area() / a0 - 1.0).abs() < 1e-12);
    let nl = cons.neighbours();
    let var = |h: &[f64]| {
        let m = h.iter().sum::<f64>() / h.len() as f64;
        h.iter().map(|x| (x - m).powi(2)).sum::<f64>()
    };
    assert!(var(&c.h) < 0.5 * var(&c0.h), "it smooths");
    for i in 0..c.len() {
        // within the extremes of the cell and everything it exchanges with
        let near: Vec<usize> = (0..c.len())
            .filter(|&j| j == i || nl.of(i).contains(&(j as u32)) || nl.of(j).contains(&(i as u32)))
            .collect();
        let lo = near.iter().map(|&j| c0.h[j]).fold(f64::MAX, f64::min);
        let hi = near.iter().map(|&j| c0.h[j]).fold(f64::MIN, f64::max);
        assert!(
            (lo - 1e-12..=hi + 1e-12).contains(&c.h[i]),
            "cell {i}: {} not in [{lo}, {hi}]",
            c.h[i]
        );
    }
    let ((c0, _, _), same) = run(IceSmoothing::Conserving, true);
    assert_eq!(same.cells.h, c0.h);
    assert_eq!(same.cells.conc, c0.conc);
}

#[test]
fn the_volume_budget_closes_every_step() {
    let (mut sim, _) = cleared_free_drift("01");
    let v0 = sim.cells.volume();
    for _ in 0..4 {
        sim.full_step().unwrap();
    }
    let b = &sim.budget;
    assert!(
        b.worst_step_residual < 1e-9,
        "residual {}",
        b.worst_step_residual
    );
    assert!(b.sources_m3 > 0.0, "January growth: {}", b.sources_m3);
    assert!(b.created_m3 > 0.0, "the cleared block refills");
    let total = b.total_m3();
    // budget.csv: one row per full step, each closing to 1e-9, the rows adding up
    let csv = budget_csv(&sim, v0);
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 5);
    let col = |name: &str| rows[0].iter().position(|c| *c == name).unwrap();
    let num = |r: &[&str], name: &str| r[col(name)].parse::<f64>().unwrap();
    let mut created = 0.0;
    for r in &rows[1..] {
        assert!(num(r, "closure").abs() < 1e-9, "{r:?}");
        assert!(num(r, "residual") < 1e-9, "{r:?}");
        created += num(r, "created");
    }
    assert_eq!(created, sim.created.cells as f64);
    let v_end = num(&rows[4], "volume_km3") * 1e9;
    assert!((v_end / sim.cells.volume() - 1.0).abs() < 1e-9);
    let change = sim.cells.volume() - v0;
    assert!(
        (change - total).abs() < 1e-9 * v0,
        "change {change} against the terms {total}: {b:?}"
    );
    assert!(
        b.merging_m3.abs() < 1e-9 * v0,
        "conserving merges: {}",
        b.merging_m3
    );
}
