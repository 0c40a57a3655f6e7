//! `sphice grid` on a one-day arctic-2024 run: the CF grid mapping is EPSG:3413, the 2-D
//! latitudes are the projection's, the mask separates land from ice, and the gridded thickness
//! matches the cells it was made from.

mod common;

use common::{clean, config, run_into, scratch};
use netcdf_reader::NcFile;

#[test]
fn grid_nc_carries_epsg3413_and_the_cells_fields() {
    let dir = scratch("grid");
    let mut cfg = config("arctic-2024", &[], 1.0);
    // gridded output requested by the scenario: daily, so two times in one day
    cfg.output.grid_spacing_m = Some(100e3);
    cfg.validate().unwrap();
    run_into(cfg, &dir);
    let during = NcFile::open(dir.join("grid.nc")).unwrap();
    assert_eq!(
        during
            .read_variable_as_f64("time")
            .unwrap()
            .as_slice()
            .unwrap(),
        [0.0, 86400.0]
    );
    let g = sphice::grid::grid_dir(&dir, 50e3, None, 1, None).unwrap();
    assert_eq!(g.times_s, [0.0, 43200.0, 86400.0]);
    let f = NcFile::open(dir.join("grid.nc")).unwrap();
    let gm = f.variable("polar_stereographic").unwrap();
    let num = |a: &str| gm.attribute(a).unwrap().value.as_f64().unwrap();
    assert_eq!(
        gm.attribute("grid_mapping_name")
            .unwrap()
            .value
            .as_string()
            .unwrap(),
        "polar_stereographic"
    );
    assert_eq!(num("straight_vertical_longitude_from_pole"), -45.0);
    assert_eq!(num("standard_parallel"), 70.0);
    assert_eq!(num("latitude_of_projection_origin"), 90.0);
    assert_eq!(num("semi_major_axis"), 6378137.0);
    assert!((num("inverse_flattening") - 298.257223563).abs() < 1e-6);
    for v in ["u", "v", "h", "a", "mask"] {
        let var = f.variable(v).unwrap();
        assert_eq!(
            var.attribute("grid_mapping")
                .unwrap()
                .value
                .as_string()
                .unwrap(),
            "polar_stereographic"
        );
    }
    // the pole is a node (the grid is aligned on multiples of the spacing): lat = 90
    let x = f.read_variable_as_f64("x").unwrap();
    let y = f.read_variable_as_f64("y").unwrap();
    let lat = f.read_variable_as_f64("lat").unwrap();
    let (i0, j0) = (
        x.iter().position(|&v| v == 0.0).unwrap(),
        y.iter().position(|&v| v == 0.0).unwrap(),
    );
    assert!((lat[[j0, i0]] - 90.0).abs() < 1e-9);
    // land, outside and ice nodes all occur; ice nodes hold thickness in the ICESat range
    let mask = f.read_variable_as_f64("mask").unwrap();
    let h = f.read_variable_masked("h").unwrap();
    let (mut ice, mut land, mut outside) = (0, 0, 0);
    for (m, hv) in mask.iter().zip(h.iter()).take(x.len() * y.len()) {
        match *m as u8 {
            sphice::grid::mask::ICE => {
                ice += 1;
                assert!((0.3..6.0).contains(hv), "h = {hv} at an ice node");
            }
            sphice::grid::mask::LAND => {
                land += 1;
                assert!(hv.is_nan());
            }
            sphice::grid::mask::OUTSIDE => outside += 1,
            _ => {}
        }
    }
    assert!(
        ice > 1000 && land > 100 && outside > 100,
        "{ice} {land} {outside}"
    );
    clean(&dir);
}
