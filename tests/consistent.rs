//! The consistent scheme (`sph.scheme = "consistent"`) against analytic states: steady viscous
//! channel flow between no-slip walls, and compact ice at rest against a coast under an onshore
//! wind. Both run the implicit solve on small boxes, in memory.

use sphice::config::Config;
use sphice::simulation::Simulation;

/// A closed box `lx` × `ly` km filled with `dx`-km cells of h = `h` m, A = 1, the consistent
/// scheme with the implicit solve, a uniform 10 m/s wind along +x, f = 0, the ocean at rest,
/// no turning angles; `extra` adds TOML lines to `[physics]`.
fn boxed(lx: f64, ly: f64, dx: f64, h: f64, wall: &str, extra: &str) -> Config {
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
fn poiseuille_error(dx: f64) -> f64 {
    let extra = "rheology = \"linear-viscous\"\nlinear_zeta = 1e11\nlinear_eta = 1e11\ncw = 0.0";
    let cfg = boxed(800.0, 200.0, dx, 1.0, "no-slip", extra);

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
    let coarse = poiseuille_error(25.0);
    let fine = poiseuille_error(12.5);
    eprintln!("Poiseuille RMS error: {coarse:.4} at 25 km, {fine:.4} at 12.5 km");
    // measured: 0.063 at 25 km (8 cells across), 0.0115 at 12.5 km
    assert!(coarse < 0.08, "25 km: {coarse}");
    assert!(fine < 0.02, "12.5 km: {fine}");
    assert!(
        fine < 0.5 * coarse,
        "12.5 km {fine} is not better than 25 km {coarse}"
    );
}

/// A box full of compact 2-m ice at rest under a 10 m/s onshore wind: its strength
/// kP*h = 58 kN/m exceeds the wind's push over the box, τL = 39 kN/m, so the pack stays put,
/// creeping only at the viscous regime's rate (Δ_min L ≈ 5e-4 m/s at most); no cell crosses
/// the coast and volume is kept.
#[test]
fn ice_at_rest_against_a_coast_stays_at_rest() {
    let extra = "pressure = \"replacement\"\np_star = 27500.0\ncw = 0.0055\nrho_ice = 900.0";
    for wall in ["no-slip", "free-slip"] {
        let cfg = boxed(250.0, 200.0, 25.0, 2.0, wall, extra);
        let v0 = 250e3 * 200e3 * 2.0;
        let sim = run(cfg, 2.0);
        let c = &sim.cells;
        let top = (0..c.len())
            .map(|i| c.u[i].hypot(c.v[i]))
            .fold(0.0, f64::max);
        assert!(top < 1e-3, "{wall}: a cell moves at {top} m/s");
        for i in 0..c.len() {
            assert!(
                (0.0..250e3).contains(&c.x[i]) && (0.0..200e3).contains(&c.y[i]),
                "{wall}: cell {} at ({}, {}) left the box",
                c.id[i],
                c.x[i],
                c.y[i]
            );
        }
        let v = c.volume();
        assert!(
            (v - v0).abs() < 1e-9 * v0,
            "{wall}: volume {v} against {v0}"
        );
    }
}
