//! `cargo bench`: the costs of the engine's parts on the standard Arctic case and on synthetic
//! box lattices of about 650, 2 600, 10 000 and 40 000 cells (26², 51², 100², 200² at 40 km):
//! one right-hand-side evaluation, the neighbour rebuild, the Voronoi tessellation and one full
//! 0.5-day step (the step only up to 10 000 cells: at 40 000 one step takes minutes), also under
//! the consistent scheme's implicit solve on the Arctic.

use divan::Bencher;
use sphice::scenario;
use sphice::simulation::Simulation;

fn main() {
    divan::main();
}

const SIDES: &[usize] = &[26, 51, 100, 200];

fn arctic() -> Simulation {
    arctic_with(&[])
}

fn arctic_with(set: &[String]) -> Simulation {
    let mut cfg = scenario::read("arctic-2024", set).expect("built in");
    cfg.set_days(0.5).expect("valid");
    Simulation::new(cfg).expect("the embedded data")
}

fn lattice(n: usize) -> Simulation {
    Simulation::new(scenario::box_lattice(n, 0.5).expect("valid")).expect("builds")
}

/// The rhs alone: the cell system (with its coastal clearances, once per full step in a run)
/// is set up once, outside the timed calls.
fn rhs(bencher: Bencher, mut sim: Simulation) {
    let mut d = Vec::new();
    let cells = sim.cells.len();
    sim.with_rhs(|rhs| {
        bencher
            .counter(divan::counter::ItemsCount::new(cells))
            .bench_local(|| rhs(&mut d));
    });
}

/// One rhs evaluation (counter: cells, so divan reports the cost per cell).
#[divan::bench(args = SIDES)]
fn rhs_lattice(bencher: Bencher, n: usize) {
    rhs(bencher, lattice(n));
}

#[divan::bench]
fn rhs_arctic(bencher: Bencher) {
    rhs(bencher, arctic());
}

/// The k-nearest neighbour lists (kiddo) of every cell among cells and coastal points.
#[divan::bench(args = SIDES)]
fn neighbours_lattice(bencher: Bencher, n: usize) {
    let mut sim = lattice(n);
    bencher.bench_local(|| sim.rebuild_neighbours());
}

#[divan::bench]
fn neighbours_arctic(bencher: Bencher) {
    let mut sim = arctic();
    bencher.bench_local(|| sim.rebuild_neighbours());
}

/// Voronoi polygons (spade) of cells and coastal points, clipped to the domain.
#[divan::bench(args = SIDES, sample_count = 10)]
fn voronoi_lattice(bencher: Bencher, n: usize) {
    let sim = lattice(n);
    bencher.bench_local(|| sim.voronoi_areas());
}

#[divan::bench(sample_count = 10)]
fn voronoi_arctic(bencher: Bencher) {
    let sim = arctic();
    bencher.bench_local(|| sim.voronoi_areas());
}

/// One full 0.5-day step from the initial state (RKF45 sub-steps, smoothing, lifecycle).
#[divan::bench(args = [26, 51, 100], sample_count = 3, sample_size = 1)]
fn full_step_lattice(bencher: Bencher, n: usize) {
    bencher
        .with_inputs(|| lattice(n))
        .bench_local_values(|mut sim| sim.full_step().expect("steps"));
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn full_step_arctic(bencher: Bencher) {
    bencher
        .with_inputs(arctic)
        .bench_local_values(|mut sim| sim.full_step().expect("steps"));
}

/// One full 0.5-day step of the Arctic under the consistent scheme (four implicit steps of 3 h,
/// each Picard iterations with the sparse-LU-preconditioned BiCGSTAB).
#[divan::bench(sample_count = 3, sample_size = 1)]
fn full_step_arctic_consistent(bencher: Bencher) {
    bencher
        .with_inputs(|| arctic_with(&["sph.scheme=\"consistent\"".to_string()]))
        .bench_local_values(|mut sim| sim.full_step().expect("steps"));
}
