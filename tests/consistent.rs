//! The consistent scheme (`sph.scheme = "consistent"`) against analytic states: steady viscous
//! channel flow between no-slip walls, and compact ice at rest against a coast under an onshore
//! wind. Both run the implicit solve on small boxes, in memory.

use sphice::config::{Config, ImplicitMotion};
use sphice::simulation::Simulation;

/// A closed box `lx` × `ly` km filled with `dx`-km cells of h = `h` m, A = 1, the consistent
/// scheme with the implicit solve, a uniform 10 m/s wind along +x, f = 0, the ocean at rest,
/// no turning angles, strain rates by `gradient` (`sph.gradient`); `extra` adds TOML lines to
/// `[physics]`.
fn boxed(lx: f64, ly: f64, dx: f64, h: f64, wall: &str, gradient: &str, extra: &str) -> Config {
    let (nx, ny) = ((lx / dx).round() as usize, (ly / dx).round() as usize);
    let toml = format!(
        r#"
[time]
start = "2000-01-01"
end = "2000-01-05"
integrator = "implicit"
[sph]
scheme = "consistent"
wall = "{wall}"
gradient = "{gradient}"
[physics]
wind_turning_deg = 0.0
water_turning_deg = 0.0
coriolis = "constant"
coriolis_f = 0.0
{extra}
[geo]
projection = "plane"
plane_lat_deg = 90.0
[grid]
nx = {nx}
ny = {ny}
dx_m = {dxm}
x0_m = {x0}
y0_m = {x0}
[domain]
kind = "box"
xmin_m = 0.0
xmax_m = {lxm}
ymin_m = 0.0
ymax_m = {lym}
[ice]
kind = "uniform"
h_m = {h}
a = 1.0
[wind]
kind = "uniform"
u_ms = 10.0
v_ms = 0.0
[ocean]
kind = "zero"
"#,
        dxm = dx * 1e3,
        x0 = 0.5 * dx * 1e3,
        lxm = lx * 1e3,
        lym = ly * 1e3,
    );
    Config::from_toml_str(&toml, &[]).unwrap()
}

/// Every cell of `sim` inside the box [0, `lx`) × [0, `ly`), m (`what` names the case).
fn assert_in_box(sim: &Simulation, lx: f64, ly: f64, what: &str) {
    let c = &sim.cells;
    for i in 0..c.len() {
        assert!(
            (0.0..lx).contains(&c.x[i]) && (0.0..ly).contains(&c.y[i]),
            "{what}: cell {} at ({}, {}) left the box",
            c.id[i],
            c.x[i],
            c.y[i]
        );
    }
}

/// Run `days` of model time in memory.
fn run(cfg: Config, days: f64) -> Simulation {
    let mut sim = Simulation::new(cfg).unwrap();
    while sim.t < days * 86400.0 - 1.0 {
        sim.full_step().unwrap();
    }
    sim
}

/// The RMS error, relative to the peak, of the along-channel speed of the cells in the middle
/// of an 800-km channel of width 200 km against steady plane Poiseuille flow: a linear
/// viscous fluid (η = 1e11 kg/s, no pressure) driven by the wind stress τ = 0.156 N/m²
/// between no-slip walls, without water drag, has η u'' = −τ, so
/// u(y) = τ y (W − y) / (2η), 7.8 mm/s at the centre. Diffusion sets the approach to it
/// on the time scale ρ h W²/(π² η) ≈ 10 h; the run lasts 4 days.
fn poiseuille_error(dx: f64, gradient: &str) -> f64 {
    let extra = "rheology = \"linear-viscous\"\nlinear_zeta = 1e11\nlinear_eta = 1e11\ncw = 0.0";
    let cfg = boxed(800.0, 200.0, dx, 1.0, "no-slip", gradient, extra);

    let tau = cfg.physics.rho_air * cfg.physics.cg * 100.0;
    assert!((tau - 0.156).abs() < 1e-12);
    let (eta, w) = (1e11, 200e3);
    let sim = run(cfg, 4.0);
    energy_closes(&sim);
    let c = &sim.cells;
    let peak = tau * w * w / (8.0 * eta);
    let (mut sum, mut n, mut cross) = (0.0, 0, 0.0f64);
    for i in 0..c.len() {
        if (300e3..500e3).contains(&c.x[i]) {
            let want = tau * c.y[i] * (w - c.y[i]) / (2.0 * eta);
            sum += (c.u[i] - want).powi(2);
            n += 1;
            cross = cross.max(c.v[i].abs());
        }
    }
    assert!(n > 0);
    // no zero-energy (2Δx) pattern: before the hourglass control it reached 75 % of the peak
    assert!(cross < 1e-2 * peak, "cross-channel speed {cross} m/s");
    (sum / n as f64).sqrt() / peak
}

/// The run's energy budget: the stress only dissipates, and the kinetic-energy change equals the
/// works less the dissipation, up to backward Euler's own ½ Σ m |Δu|² and the solver's
/// tolerance (measured: the two agree to 0.5 % in the ridging case).
fn energy_closes(sim: &Simulation) {
    let e = sim
        .steps
        .iter()
        .filter_map(|s| s.energy)
        .reduce(|mut a, b| {
            a.add(&b);
            a
        })
        .expect("implicit steps have an energy budget");
    assert!(e.rheology_dissipation_j > 0.0, "{e:?}");
    assert!(e.time_stepping_j >= 0.0, "{e:?}");
    let scale = e.wind_j.abs() + e.water_drag_j.abs() + e.rheology_dissipation_j;
    assert!(
        (e.residual_j + e.time_stepping_j).abs() <= 1e-3 * scale,
        "residual {} J against the time stepping's {} J (scale {scale} J)",
        e.residual_j,
        e.time_stepping_j
    );
}

#[test]
fn viscous_channel_flow_converges_to_poiseuille() {
    // measured: kernel 0.063 at 25 km (8 cells across), 0.0115 at 12.5 km; Voronoi 0.047,
    // 0.0094
    for gradient in ["kernel", "voronoi"] {
        let coarse = poiseuille_error(25.0, gradient);
        let fine = poiseuille_error(12.5, gradient);
        eprintln!("Poiseuille RMS error, {gradient}: {coarse:.4} at 25 km, {fine:.4} at 12.5 km");
        assert!(coarse < 0.08, "{gradient}, 25 km: {coarse}");
        assert!(fine < 0.02, "{gradient}, 12.5 km: {fine}");
        assert!(
            fine < 0.5 * coarse,
            "{gradient}: 12.5 km {fine} is not better than 25 km {coarse}"
        );
    }
}

/// A box full of compact 2-m ice at rest under a 10 m/s onshore wind: its strength
/// kP*h = 58 kN/m exceeds the wind's push over the box, τL = 39 kN/m, so the pack stays put,
/// creeping only at the viscous regime's rate (Δ_min L ≈ 5e-4 m/s at most); no cell crosses
/// the coast and volume is kept.
#[test]
fn ice_at_rest_against_a_coast_stays_at_rest() {
    let extra = "pressure = \"replacement\"\np_star = 27500.0\ncw = 0.0055\nrho_ice = 900.0";
    for (wall, gradient) in [
        ("no-slip", "kernel"),
        ("free-slip", "kernel"),
        ("no-slip", "voronoi"),
        ("free-slip", "voronoi"),
    ] {
        let cfg = boxed(250.0, 200.0, 25.0, 2.0, wall, gradient, extra);
        let v0 = 250e3 * 200e3 * 2.0;
        let sim = run(cfg, 2.0);
        let c = &sim.cells;
        let top = (0..c.len())
            .map(|i| c.u[i].hypot(c.v[i]))
            .fold(0.0, f64::max);
        assert!(top < 1e-3, "{wall} {gradient}: a cell moves at {top} m/s");
        assert_in_box(&sim, 250e3, 200e3, &format!("{wall} {gradient}"));
        let v = c.volume();
        assert!(
            (v - v0).abs() < 1e-9 * v0,
            "{wall} {gradient}: volume {v} against {v0}"
        );
    }
}

/// The analytic steady state of the ridging test (`sphice::validate::ridging`) held at rest:
/// cells laid out on the steady profile, each with the analytic stress σ_xx = −τ s (s from the
/// upwind edge; kP*h on the ramp) and σ_yy in the plastic ratio of the rheology's uniaxial
/// compression. With the Voronoi gradient the stress force per area balances the 10 m/s
/// wind's stress (0.156 N/m²) on the ramp to 1 % (to 3 % where the spacing changes at the
/// ramp's start), and pushes no cell across the channel. The column at the wall gets half (measured −0.079 N/m²): the wall takes
/// the cell's own stress, not one extrapolated to the coast; the column at the free edge
/// carries the edge's traction. The kernel sums miss by 40–120 % at the three cells within 31 km of the wall.
#[test]
fn the_analytic_ridging_state_balances_the_wind_at_rest() {
    use sphice::validate::ridging::{Channel, RidgingCase};
    let cfg = sphice::scenario::read(
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/ridging.toml"),
        &["sph.gradient=\"voronoi\"".into()],
    )
    .unwrap();
    let (dx, ny) = (cfg.grid.dx_m, cfg.grid.ny);
    let mut sim = Simulation::new(cfg).unwrap();
    let case = RidgingCase::default();
    let pack = case.steady_pack(
        &Channel {
            width_m: 200e3,
            rows: ny,
        },
        dx,
        600e3 - case.final_length_m(),
    );
    let n = pack.x.len();
    let c = &mut sim.cells;
    let origin = c.origin[0].clone();
    c.x = pack.x.clone();
    c.y = (0..n).map(|i| (i % ny) as f64 * dx + 0.5 * dx).collect();
    c.u = vec![0.0; n];
    c.v = vec![0.0; n];
    c.h = pack.h.clone();
    c.conc = pack.a.clone();
    c.area = pack.area.clone();
    c.id = (0..n as u64).collect();
    c.origin = vec![origin; n];
    let c = &sim.cells;
    let mut state = vec![0.0; 4 * n];
    for i in 0..n {
        state[4 * i] = c.x[i];
        state[4 * i + 1] = c.y[i];
    }
    let scheme = sim.dynamics.consistent.as_ref().unwrap();
    let g = scheme.geometry(&scheme.frame(&c.x, &c.y), c, &state);
    let compression = sphice::rheology::StrainRate {
        xx: -1e-6,
        yy: 0.0,
        xy: 0.0,
    };
    let plastic = sim.dynamics.rheology.stress(compression, 2.0, 1.0);
    let tau = case.tau_air();
    let edge = 600e3 - case.final_length_m();
    let mut stress = vec![sphice::sph::SymTensor::default(); g.operator().len()];
    for (s, x) in stress.iter_mut().zip(&c.x) {
        let sxx = -tau * (x - edge);
        *s = sphice::sph::SymTensor {
            xx: sxx,
            yy: sxx * plastic.yy / plastic.xx,
            xy: 0.0,
        };
    }
    let zero = vec![0.0; n];
    let f = g.cell_forces(&stress, &g.released(&zero, &zero));
    let wall_column = c.x.iter().cloned().fold(f64::MIN, f64::max);
    let edge_column = c.x.iter().cloned().fold(f64::MAX, f64::min);
    let (mut worst, mut worst_ramp): (f64, f64) = (0.0, 0.0);
    for (i, f) in f.iter().enumerate() {
        let (fx, fy) = (f[0] / c.area[i], f[1] / c.area[i]);
        assert!(
            fy.abs() < 1e-3 * tau,
            "cell {i} at ({}, {}): fy {fy}",
            c.x[i],
            c.y[i]
        );
        if c.x[i] > edge_column + 0.5 * dx && c.x[i] < wall_column - 1.0 {
            worst = worst.max((fx + tau).abs() / tau);
            // on the ramp to 1 %; up to 2 % (measured) where the spacing changes from the
            // undeformed part's 25 km to the ramp's, where the adjoint of an exact gradient
            // is exact for a linear stress only to first order
            let ramp = c.h[i] > case.h0_m + 0.05;
            if ramp {
                worst_ramp = worst_ramp.max((fx + tau).abs() / tau);
            }
            let tol = if ramp { 1e-2 } else { 3e-2 };
            assert!(
                (fx + tau).abs() < tol * tau,
                "cell {i} at ({:.0}, {:.0}), h {:.3}: fx {fx:.4} N/m², the wind {tau:.4}",
                c.x[i],
                c.y[i],
                c.h[i]
            );
        }
    }
    eprintln!("worst relative force error: {worst:.4}, on the ramp {worst_ramp:.4}");
}

/// The displacement of every cell of a 1000-km box of 100-km cells in free drift over day 2
/// under the Hunke (2001) box wind (period 4 days; f = 1.46e-4 s⁻¹, the ocean at rest): from
/// implicit steps of `step_s` moved by `motion`, or (`None`) from RKF45 at tight tolerances.
fn box_drift_day2(step: Option<(f64, ImplicitMotion)>) -> Vec<[f64; 2]> {
    let mut cfg = boxed(
        1000.0,
        1000.0,
        100.0,
        1.0,
        "free-slip",
        "voronoi",
        "rheology = \"free-drift\"",
    );
    cfg.physics.coriolis_f = 1.46e-4;
    cfg.wind = sphice::forcing::VectorFieldConfig::Box2001 { period_days: 4.0 };
    match step {
        Some((s, motion)) => {
            cfg.time.implicit_step_s = s;
            cfg.time.implicit_motion = motion;
        }
        None => {
            cfg.time.integrator = Some(sphice::config::IntegratorKind::Rkf45);
            cfg.time.tol_position_m = 1e-3;
            cfg.time.tol_velocity_ms = 1e-8;
        }
    }
    let mut sim = Simulation::new(cfg).unwrap();
    let at = |sim: &Simulation| -> Vec<[f64; 2]> {
        (0..sim.cells.len())
            .map(|i| [sim.cells.x[i], sim.cells.y[i]])
            .collect()
    };
    sim.full_step().unwrap();
    sim.full_step().unwrap();
    let x0 = at(&sim);
    sim.full_step().unwrap();
    sim.full_step().unwrap();
    at(&sim)
        .iter()
        .zip(&x0)
        .map(|(x, x0)| [x[0] - x0[0], x[1] - x0[1]])
        .collect()
}

/// The implicit step against RKF45 on free drift under a changing wind (the day-2 displacement,
/// about 11 km, of [`box_drift_day2`]): both motions converge at first order, the
/// velocities being backward Euler's (their error, Δt/2 · τ u'' with τ the drag's time scale,
/// integrates to first order in position), and the trapezoidal one is several times closer:
/// it removes the quadrature error Δt/2 · (u_end − u_start) of moving with the end velocity.
/// Measured RMS errors at 6 h, 3 h, 1.5 h: backward Euler 137, 66, 33 m; trapezoidal 40,
/// 20, 9.5 m.
#[test]
fn the_implicit_motion_converges_to_rkf45() {
    let reference = box_drift_day2(None);
    let err = |motion| -> Vec<f64> {
        [21_600.0, 10_800.0, 5_400.0]
            .iter()
            .map(|&h| {
                let d = box_drift_day2(Some((h, motion)));
                let s: f64 = d
                    .iter()
                    .zip(&reference)
                    .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
                    .sum();
                (s / d.len() as f64).sqrt()
            })
            .collect()
    };
    let (be, tr) = (
        err(ImplicitMotion::BackwardEuler),
        err(ImplicitMotion::Trapezoidal),
    );
    eprintln!("backward Euler {be:?}, trapezoidal {tr:?}");
    for e in [&be, &tr] {
        for k in 0..2 {
            let order = (e[k] / e[k + 1]).log2();
            assert!((0.9..1.3).contains(&order), "order {order} from {e:?}");
        }
    }
    for k in 0..3 {
        assert!(tr[k] < 0.4 * be[k], "trapezoidal {tr:?} against {be:?}");
    }
    // the day's displacement itself, against which these errors are small
    let mean = reference.iter().map(|d| d[0].hypot(d[1])).sum::<f64>() / reference.len() as f64;
    eprintln!("mean displacement {mean} m");
    assert!(mean > 5e3, "{mean}");
}

/// Free drift into a corner (8, 6) m/s of wind over a 250 × 200 km box of 25-km cells): cells
/// meet the walls' coastal force at its cut-off, and every implicit step converges at its first
/// size, with no cell leaving the box. Evaluated at the cells' end positions, the coastal force
/// jumped between the iterates of a cell at the cut, and this run stopped on day 1.5 at 1-s steps.
#[test]
fn free_drift_into_a_corner_converges_at_every_step() {
    let mut cfg = boxed(
        250.0,
        200.0,
        25.0,
        1.0,
        "no-slip",
        "voronoi",
        "rheology = \"free-drift\"",
    );
    cfg.wind = sphice::forcing::VectorFieldConfig::Uniform {
        u_ms: 8.0,
        v_ms: 6.0,
    };
    let sim = run(cfg, 4.0);
    assert_eq!(sim.stats.rejected, 0, "{:?}", sim.stats.substeps);
    assert_in_box(&sim, 250e3, 200e3, "free drift into a corner");
}

/// Two days of the ridging channel (compact ice pushed onto the wall, plastic flow from the
/// first step) in 1-h steps converged to `time.picard_tol` = 1e-5, with the key `set`: steps
/// short enough that none is retried, so runs that differ in the solver take the same steps.
fn tight_ridging(set: String) -> Simulation {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/ridging.toml");
    let set = [
        set,
        "time.picard_tol=1e-5".to_string(),
        "time.implicit_step_s=3600".to_string(),
    ];
    run(sphice::scenario::read(path, &set).unwrap(), 2.0)
}

/// The largest distance between the same cells of two runs, m.
fn largest_separation(a: &sphice::cells::Cells, b: &sphice::cells::Cells) -> f64 {
    assert_eq!(a.id, b.id);
    (0..a.len())
        .map(|i| (a.x[i] - b.x[i]).hypot(a.y[i] - b.y[i]))
        .fold(0.0, f64::max)
}

/// The sparse-LU preconditioner changes how the implicit steps' linear systems are solved, not
/// what they solve: two days of the ridging channel (compact ice pushed onto the wall, plastic
/// flow from the first step) in the same 1-h steps, converged to a tight `time.picard_tol`,
/// end within 1 m of the block-Jacobi run at every cell (measured: 1 mm, with the ice moved
/// 28 km), and the LU needs less than a third of the BiCGSTAB iterations (measured: 254
/// against 3 121).
#[test]
fn the_sparse_lu_preconditioner_solves_the_same_steps_in_fewer_iterations() {
    let run_with = |pre: &str| tight_ridging(format!("time.implicit_preconditioner=\"{pre}\""));
    let lu = run_with("sparse-lu");
    let jacobi = run_with("block-jacobi");
    let a = &lu.cells;
    let worst = largest_separation(a, &jacobi.cells);
    let moved = (0..a.len())
        .map(|i| (a.x[i] - a.origin[i].xy[0]).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "largest position difference {worst:.3} m (the ice moved up to {moved:.0} m); linear iterations {} (LU) and {} (Jacobi), \
         outer {} and {}",
        lu.stats.linear_iterations,
        jacobi.stats.linear_iterations,
        lu.stats.outer_iterations,
        jacobi.stats.outer_iterations
    );
    assert_eq!((lu.stats.rejected, jacobi.stats.rejected), (0, 0));
    assert_eq!(lu.stats.accepted, jacobi.stats.accepted);
    assert!(worst < 1.0, "{worst} m");
    assert!(
        3 * lu.stats.linear_iterations < jacobi.stats.linear_iterations,
        "{} against {}",
        lu.stats.linear_iterations,
        jacobi.stats.linear_iterations
    );
    assert!(lu.stats.factorisations > 0);
    // the pack did move: the case is not the trivial one of ice at rest
    assert!(moved > 1e3, "the ice moved {moved} m at most");
}

/// Newton's linearisation changes how the implicit steps converge, not what they converge to:
/// the same two days of the ridging channel as the preconditioner test, in the same 1-h steps
/// to the same tight `time.picard_tol`, end within 1 m of Picard's run at every cell
/// (measured: 0.1 mm), with fewer outer iterations (measured: 163 against 215).
#[test]
fn the_newton_linearisation_converges_to_picards_steps_in_fewer_iterations() {
    let run_with = |lin: &str| tight_ridging(format!("time.implicit_linearisation=\"{lin}\""));
    let newton = run_with("newton");
    let picard = run_with("picard");
    let worst = largest_separation(&newton.cells, &picard.cells);
    eprintln!(
        "largest position difference {worst:.4} m; outer iterations {} (Newton) and {} (Picard)",
        newton.stats.outer_iterations, picard.stats.outer_iterations
    );
    assert_eq!((newton.stats.rejected, picard.stats.rejected), (0, 0));
    assert_eq!(newton.stats.accepted, picard.stats.accepted);
    assert!(worst < 1.0, "{worst} m");
    assert!(
        newton.stats.outer_iterations < picard.stats.outer_iterations,
        "{} against {}",
        newton.stats.outer_iterations,
        picard.stats.outer_iterations
    );
}
