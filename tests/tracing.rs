//! Source-region tracing on the arctic-2024 scenario: a cell made in a tagged region carries
//! that tag, unchanged, through the run and into trajectories.nc, and `plot origins` maps it.

mod common;

use common::{clean, config, run_into, scratch, trajectories};
use sphice::base::ring::in_ring;
use sphice::geo::Projection;

#[test]
fn a_cell_keeps_the_tag_of_its_region_of_origin() {
    let dir = scratch("tracing");
    let cfg = config("arctic-2024", &[], 3.0);
    let regions = cfg.tracing.regions.clone();
    assert!(regions.len() >= 5);
    run_into(cfg.clone(), &dir);
    let t = trajectories(&dir);
    let mut names: Vec<String> = regions.iter().map(|r| r.name.clone()).collect();
    names.push("elsewhere".into());
    assert_eq!(t.regions, names);
    // the region polygons, projected here independently of the model's tagging
    let proj = Projection::from_section(&cfg.geo);
    let rings: Vec<Vec<[f64; 2]>> = regions
        .iter()
        .map(|r| {
            r.lonlat
                .iter()
                .map(|p| {
                    let (x, y) = proj.to_xy(p[1], p[0]);
                    [x, y]
                })
                .collect()
        })
        .collect();
    let laptev = names.iter().position(|n| n == "Laptev").unwrap();
    let (mut in_laptev, mut checked) = (0, 0);
    let last = t.times_s.len() - 1;
    for r in 0..t.ids.len() {
        let i0 = t.at(r, 0);
        if !t.x[i0].is_finite() {
            continue;
        }
        let home = rings
            .iter()
            .position(|ring| in_ring(ring, t.x[i0], t.y[i0]))
            .unwrap_or(names.len() - 1);
        let start = t.mix(r, 0).to_vec();
        let mut want = vec![0.0; names.len()];
        want[home] = 1.0;
        assert_eq!(start, want, "cell {} tagged {start:?}", t.ids[r]);
        if home == laptev {
            in_laptev += 1;
        }
        // the tag travels unchanged with the cell
        for k in 1..=last {
            if t.x[t.at(r, k)].is_finite() {
                assert_eq!(
                    t.mix(r, k),
                    start.as_slice(),
                    "cell {} at time {k}",
                    t.ids[r]
                );
                checked += 1;
            }
        }
    }
    assert!(in_laptev > 20, "{in_laptev} Laptev cells");
    assert!(checked > 3000);
    // the map of origins renders
    let png = dir.join("origins.png");
    sphice::plot::maps::plot_origins(&dir, Some("2024-01-04"), &png, false).unwrap();
    assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
    clean(&dir);
}
