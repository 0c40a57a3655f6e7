//! The gridded (lat/lon NetCDF) forcing reader against independent truths: values and decoded
//! times read by netCDF4-python (netcdf-c/HDF5) from the ERA5 sample and the FNOC monthly winds
//! (`tests/fixtures/netcdf/reference.csv`, `tools/make_netcdf_fixtures.py`), the Pa/hPa
//! conversion, a uniform plane wind across the pole, and the errors of bad files.

mod common;

use std::path::{Path, PathBuf};

use netcdf3::{DataSet, FileWriter, Version};
use sphice::config::Config;
use sphice::forcing::{self, Role, VectorField};
use sphice::geo::Projection;
use sphice::io::netcdf::{CoordNames, LatLonFile, Quantity};

const FIX: &str = "tests/fixtures/netcdf";

struct Ref {
    file: String,
    var: String,
    k: usize,
    time: String,
    lat: f64,
    lon: f64,
    value: f64,
}

fn references() -> Vec<Ref> {
    let text = std::fs::read_to_string(format!("{FIX}/reference.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Ref {
                file: f[0].into(),
                var: f[1].into(),
                k: f[2].parse().unwrap(),
                time: f[3].into(),
                lat: f[4].parse().unwrap(),
                lon: f[5].parse().unwrap(),
                value: f[6].parse().unwrap(),
            }
        })
        .collect()
}

/// Compare every reference value of `label` with what the reader gets from `path`. Returns the
/// number compared.
fn check_against_reference(label: &str, path: &Path) -> usize {
    let mut n = 0;
    for r in references().iter().filter(|r| r.file == label) {
        let f = LatLonFile::open(path, &r.var, &CoordNames::default()).unwrap();
        assert_eq!(
            sphice::config::format_time(f.times[r.k]),
            r.time,
            "{label} {} record {}: decoded time",
            r.var,
            r.k
        );
        let (q, to_si) = match r.var.as_str() {
            "msl" => (Quantity::Pressure, 1.0),
            "msl_hpa" => (Quantity::Pressure, 100.0),
            _ => (Quantity::Speed, 1.0),
        };
        let field = f.read(&r.var, r.k, q).unwrap();
        let j = field.lat.iter().position(|&l| l == r.lat).unwrap();
        let i = field.lon.iter().position(|&l| l == r.lon).unwrap();
        let got = field.values[j * field.lon.len() + i];
        let want = r.value * to_si;
        assert!(
            (got - want).abs() <= 1e-6 * want.abs().max(1.0),
            "{label} {} record {} at {}N {}E: {got} against {want} from netCDF4-python",
            r.var,
            r.k,
            r.lat,
            r.lon
        );
        n += 1;
    }
    n
}

#[test]
fn era5_netcdf4_values_and_times_match_netcdf4_python() {
    let n = check_against_reference("era5", Path::new(&format!("{FIX}/era5_subset.nc")));
    assert_eq!(n, 20);
}

#[test]
fn fnoc_netcdf3_values_and_times_match_netcdf4_python() {
    let n = check_against_reference("fnoc", Path::new(&format!("{FIX}/fnoc_subset.nc")));
    assert_eq!(n, 10);
}

#[test]
fn raw_era5_and_fnoc_files_match_netcdf4_python() {
    let era5 = Path::new("../shared/data/era5-sample/era5_1deg_20260325-31_N50.nc");
    let fnoc = Path::new("../shared/data/fnoc-winds/monthly_navy_winds.cdf");
    if !era5.exists() || !fnoc.exists() {
        eprintln!("skipped: ../shared/data (the raw ERA5 sample and FNOC winds) is absent");
        return;
    }
    // the fixtures keep the raw files' record indices, latitudes and longitudes; msl_hpa exists
    // only in the fixture
    let mut n = 0;
    for r in references().iter().filter(|r| r.var != "msl_hpa") {
        let path = if r.file == "era5" { era5 } else { fnoc };
        let f = LatLonFile::open(path, &r.var, &CoordNames::default()).unwrap();
        assert_eq!(sphice::config::format_time(f.times[r.k]), r.time);
        let q = if r.var == "msl" {
            Quantity::Pressure
        } else {
            Quantity::Speed
        };
        let field = f.read(&r.var, r.k, q).unwrap();
        let j = field.lat.iter().position(|&l| l == r.lat).unwrap();
        let i = field.lon.iter().position(|&l| l == r.lon).unwrap();
        assert_eq!(field.values[j * field.lon.len() + i], r.value, "{}", r.var);
        n += 1;
    }
    let f = LatLonFile::open(fnoc, "UWND", &CoordNames::default()).unwrap();
    assert_eq!(f.times.len(), 132);
    assert_eq!(
        sphice::config::format_time(*f.times.last().unwrap()),
        "1992-12-17T03:30:00" // netCDF4.num2date of the last TIME
    );
    assert_eq!(n, 25);
}

/// A polar box, 1000 km around the pole (north of about 81°N, inside the ERA5 fixture).
fn polar_config(wind: &str, start: &str, end: &str) -> anyhow::Result<Config> {
    let toml = format!(
        r#"
[scenario]
name = "netcdf-test"
[time]
start = "{start}"
end = "{end}"
[geo]
projection = "polar-stereographic"
[grid]
nx = 11
ny = 11
dx_m = 100000.0
x0_m = -500000.0
y0_m = -500000.0
[domain]
kind = "box"
xmin_m = -1000000.0
xmax_m = 1000000.0
ymin_m = -1000000.0
ymax_m = 1000000.0
[wind]
{wind}
"#
    );
    Config::from_toml_str(&toml, &[])
}

fn wind_field(wind: &str) -> anyhow::Result<Box<dyn VectorField>> {
    let cfg = polar_config(wind, "2026-03-25", "2026-03-25T06:00:00")?;
    forcing::from_section(&cfg.forcing_setting(), &cfg.wind, Role::Wind)
}

#[test]
fn pressure_in_hpa_and_pa_give_the_same_geostrophic_wind() {
    let file = format!("{FIX}/era5_subset.nc");
    let f = LatLonFile::open(Path::new(&file), "msl", &CoordNames::default()).unwrap();
    let pa = f.read("msl", 0, Quantity::Pressure).unwrap();
    let hpa = f.read("msl_hpa", 0, Quantity::Pressure).unwrap();
    // msl_hpa is msl/100 packed as int16 with scale_factor 0.01 hPa: 100·hPa is Pa to 0.5 Pa
    let worst = pa
        .values
        .iter()
        .zip(&hpa.values)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst <= 0.5 + 1e-3,
        "100·msl_hpa differs from msl by {worst} Pa"
    );
    let mean = pa.values.iter().sum::<f64>() / pa.values.len() as f64;
    assert!((95e3..106e3).contains(&mean), "mean SLP {mean} Pa");

    let a = wind_field(&format!(
        "kind = \"netcdf\"\nfile = \"{file}\"\nslp_var = \"msl\""
    ))
    .unwrap();
    let b = wind_field(&format!(
        "kind = \"netcdf\"\nfile = \"{file}\"\nslp_var = \"msl_hpa\""
    ))
    .unwrap();
    let (mut diff, mut speed, mut n) = (0.0f64, 0.0, 0);
    for i in -9..=9 {
        for j in -9..=9 {
            let (x, y) = (i as f64 * 100e3, j as f64 * 100e3);
            let (u, v) = (a.at(3600.0, x, y), b.at(3600.0, x, y));
            diff = diff.max((u[0] - v[0]).hypot(u[1] - v[1]));
            speed += u[0].hypot(u[1]);
            n += 1;
        }
    }
    let speed = speed / n as f64;
    // geostrophic winds of a few to 20 m/s; the 1 Pa packing step gives ~ 1 Pa/100 km/(ρ f) ≈ 0.05
    assert!(
        (2.0..25.0).contains(&speed),
        "mean geostrophic speed {speed} m/s"
    );
    assert!(diff < 0.1, "Pa and hPa winds differ by {diff} m/s");
}

#[test]
fn era5_geostrophic_and_10m_winds_agree_near_the_pole() {
    let file = format!("{FIX}/era5_subset.nc");
    let g = wind_field(&format!(
        "kind = \"netcdf\"\nfile = \"{file}\"\nslp_var = \"msl\""
    ))
    .unwrap();
    let s = wind_field(&format!("kind = \"netcdf\"\nfile = \"{file}\"")).unwrap();
    let (mut zg, mut zs) = (vec![], vec![]);
    for i in -9..=9 {
        for j in -9..=9 {
            let (x, y) = (i as f64 * 100e3, j as f64 * 100e3);
            zg.push(g.at(0.0, x, y));
            zs.push(s.at(0.0, x, y));
        }
    }
    let r = sphice::forcing::slp::vector_correlation(&zg, &zs);
    let ratio = zs.iter().map(|z| z[0].hypot(z[1])).sum::<f64>()
        / zg.iter().map(|z| z[0].hypot(z[1])).sum::<f64>();
    eprintln!("ERA5 25 Mar 2026 00 UTC north of 81°N: |R| = {r:.3}, |U10|/|Ug| = {ratio:.2}");
    // the 10-m wind is the geostrophic wind slowed and turned by the boundary layer
    assert!(r > 0.8, "10-m and geostrophic winds correlate at {r}");
    assert!((0.4..1.1).contains(&ratio), "speed ratio {ratio}");
}

/// A file in the scratch directory that this file's tests share (so never emptied).
fn temp_path(name: &str) -> PathBuf {
    let dir = common::scratch_path("netcdf");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The 1° × 5° grid north of 70°N of the test files: a data set with its `time`, `lat` and `lon`
/// variables (time in `time_units`, if any), and the latitudes and longitudes.
fn latlon_grid(times_h: &[f64], time_units: Option<&str>) -> (DataSet, Vec<f64>, Vec<f64>) {
    let lat: Vec<f64> = (0..21).map(|j| 70.0 + j as f64).collect();
    let lon: Vec<f64> = (0..72).map(|i| -180.0 + 5.0 * i as f64).collect();
    let mut ds = DataSet::new();
    ds.set_unlimited_dim("time", times_h.len()).unwrap();
    ds.add_fixed_dim("lat", lat.len()).unwrap();
    ds.add_fixed_dim("lon", lon.len()).unwrap();
    ds.add_var_f64("time", &["time"]).unwrap();
    if let Some(u) = time_units {
        ds.add_var_attr_string("time", "units", u).unwrap();
    }
    ds.add_var_f64("lat", &["lat"]).unwrap();
    ds.add_var_attr_string("lat", "units", "degrees_north")
        .unwrap();
    ds.add_var_f64("lon", &["lon"]).unwrap();
    ds.add_var_attr_string("lon", "units", "degrees_east")
        .unwrap();
    (ds, lat, lon)
}

/// A writer of `ds` at `path` with the grid's coordinates written.
fn open_latlon<'a>(
    path: &Path,
    ds: &'a DataSet,
    times_h: &[f64],
    lat: &[f64],
    lon: &[f64],
) -> FileWriter<'a> {
    let mut w = FileWriter::open(path).unwrap();
    w.set_def(ds, Version::Classic, 0).unwrap();
    w.write_var_f64("time", times_h).unwrap();
    w.write_var_f64("lat", lat).unwrap();
    w.write_var_f64("lon", lon).unwrap();
    w
}

/// A NetCDF-3 file with (time, lat, lon) variables `u`, `v` filled by `f(lat, lon) -> (u, v)`.
fn write_latlon(
    path: &Path,
    times_h: &[f64],
    time_units: Option<&str>,
    wind_units: &str,
    f: impl Fn(f64, f64) -> (f64, f64),
) {
    let (mut ds, lat, lon) = latlon_grid(times_h, time_units);
    for v in ["u", "v"] {
        ds.add_var_f32(v, &["time", "lat", "lon"]).unwrap();
        ds.add_var_attr_string(v, "units", wind_units).unwrap();
    }
    let (mut u, mut v) = (vec![], vec![]);
    for _ in times_h {
        for &la in &lat {
            for &lo in &lon {
                let (a, b) = f(la, lo);
                u.push(a as f32);
                v.push(b as f32);
            }
        }
    }
    let mut w = open_latlon(path, &ds, times_h, &lat, &lon);
    w.write_var_f32("u", &u).unwrap();
    w.write_var_f32("v", &v).unwrap();
    w.close().unwrap();
}

fn uv_wind(path: &Path) -> String {
    format!(
        "kind = \"netcdf\"\nfile = \"{}\"\nu_var = \"u\"\nv_var = \"v\"",
        path.display()
    )
}

#[test]
fn a_uniform_plane_wind_survives_the_pole() {
    // (5, −3) m/s in plane axes everywhere, stored as east/north components
    let proj = Projection::polar_stereographic(sphice::geo::projection::Ellipsoid::WGS84);
    let path = temp_path("uniform.nc");
    write_latlon(
        &path,
        &[0.0, 24.0],
        Some("hours since 2026-03-25 00:00:00"),
        "m/s",
        |_la, lo| proj.xy_to_en(lo, 5.0, -3.0),
    );
    let w = wind_field(&uv_wind(&path)).unwrap();
    for (x, y) in [(0.0, 0.0), (1.0, -1.0), (-950e3, 950e3), (400e3, -20e3)] {
        let [u, v] = w.at(7200.0, x, y);
        assert!(
            (u - 5.0).abs() < 1e-5 && (v + 3.0).abs() < 1e-5,
            "({u}, {v}) at ({x}, {y})"
        );
    }
}

#[test]
fn surface_winds_carry_their_own_drag_and_turning() {
    let path = temp_path("drag.nc");
    write_latlon(
        &path,
        &[0.0, 24.0],
        Some("hours since 2026-03-25"),
        "m s-1",
        |_, _| (1.0, 0.0),
    );
    let cfg = polar_config(&uv_wind(&path), "2026-03-25", "2026-03-25T12:00:00").unwrap();
    assert_eq!(
        cfg.wind_stress(),
        (
            sphice::config::NETCDF_WIND_DRAG,
            sphice::config::NETCDF_WIND_TURNING_DEG
        )
    );
    let set = format!("{}\ndrag = 1.5e-3\nturning_deg = 0.0", uv_wind(&path));
    let cfg = polar_config(&set, "2026-03-25", "2026-03-25T12:00:00").unwrap();
    assert_eq!(cfg.wind_stress(), (1.5e-3, 0.0));
    // the resolved configuration records the defaults it filled
    let cfg = polar_config(&uv_wind(&path), "2026-03-25", "2026-03-25T12:00:00").unwrap();
    let text = toml::to_string(&cfg).unwrap();
    assert!(text.contains("drag = 0.0017"), "{text}");
    // a geostrophic (SLP) wind keeps physics.cg; drag there is an error
    let slp = format!(
        "kind = \"netcdf\"\nfile = \"{FIX}/era5_subset.nc\"\nslp_var = \"msl\"\ndrag = 1e-3"
    );
    let e = polar_config(&slp, "2026-03-25", "2026-03-25T06:00:00").unwrap_err();
    assert!(format!("{e:#}").contains("physics.cg"), "{e:#}");
}

fn err_of(wind: &str, start: &str, end: &str) -> String {
    let cfg = polar_config(wind, start, end).unwrap();
    match forcing::from_section(&cfg.forcing_setting(), &cfg.wind, Role::Wind) {
        Ok(_) => panic!("expected an error for {wind}"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn netcdf_without_the_named_variable_is_an_error_naming_it() {
    let e = err_of(
        &format!("kind = \"netcdf\"\nfile = \"{FIX}/era5_subset.nc\"\nslp_var = \"sp\""),
        "2026-03-25",
        "2026-03-25T06:00:00",
    );
    assert!(
        e.contains("era5_subset.nc") && e.contains("no variable `sp`") && e.contains("msl"),
        "{e}"
    );
    let e = err_of(
        &format!(
            "kind = \"netcdf\"\nfile = \"{FIX}/fnoc_subset.nc\"\nu_var = \"UWND\"\nv_var = \"V\""
        ),
        "1982-01-20",
        "1982-02-01",
    );
    assert!(e.contains("no variable `V`"), "{e}");
}

#[test]
fn a_run_outside_the_forcing_coverage_is_an_error() {
    let e = err_of(
        &format!("kind = \"netcdf\"\nfile = \"{FIX}/era5_subset.nc\"\nslp_var = \"msl\""),
        "2026-03-25",
        "2026-03-26",
    );
    assert!(
        e.contains("covers 2026-03-25T00:00:00 to 2026-03-25T07:00:00")
            && e.contains("2026-03-26T00:00:00"),
        "{e}"
    );
    // FNOC monthly means are centred mid-month: a run from 1 January 1982 starts before them
    let e = err_of(
        &format!(
            "kind = \"netcdf\"\nfile = \"{FIX}/fnoc_subset.nc\"\nu_var = \"UWND\"\nv_var = \"VWND\""
        ),
        "1982-01-01",
        "1982-02-01",
    );
    assert!(e.contains("covers 1982-01-16T20:00:00"), "{e}");
}

#[test]
fn fnoc_monthly_winds_drive_a_polar_box() {
    let cfg = polar_config(
        &format!(
            "kind = \"netcdf\"\nfile = \"{FIX}/fnoc_subset.nc\"\nu_var = \"UWND\"\nv_var = \"VWND\""
        ),
        "1982-01-20",
        "1982-03-01",
    )
    .unwrap();
    let w = forcing::from_section(&cfg.forcing_setting(), &cfg.wind, Role::Wind).unwrap();
    // monthly-mean winds are a few m/s at most
    let mut max = 0.0f64;
    for i in -9..=9 {
        for j in -9..=9 {
            let [u, v] = w.at(10.0 * 86400.0, i as f64 * 100e3, j as f64 * 100e3);
            assert!(u.is_finite() && v.is_finite());
            max = max.max(u.hypot(v));
        }
    }
    assert!((0.5..15.0).contains(&max), "largest FNOC wind {max} m/s");
}

#[test]
fn bad_netcdf_files_are_errors_naming_the_file() {
    let wind = |p: &Path| uv_wind(p);
    let run = ("2026-03-25", "2026-03-25T12:00:00");
    // not NetCDF at all
    let p = temp_path("not.nc");
    std::fs::write(&p, "id,time\n1,2\n").unwrap();
    let e = err_of(&wind(&p), run.0, run.1);
    assert!(
        e.contains("not.nc") && e.contains("cannot open as NetCDF"),
        "{e}"
    );
    // a truncated file
    let good = temp_path("good.nc");
    write_latlon(
        &good,
        &[0.0, 24.0],
        Some("hours since 2026-03-25"),
        "m/s",
        |_, _| (1.0, 1.0),
    );
    let bytes = std::fs::read(&good).unwrap();
    let p = temp_path("truncated.nc");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let e = err_of(&wind(&p), run.0, run.1);
    assert!(e.contains("truncated.nc"), "{e}");
    // time without units
    let p = temp_path("no_time_units.nc");
    write_latlon(&p, &[0.0, 24.0], None, "m/s", |_, _| (1.0, 1.0));
    let e = err_of(&wind(&p), run.0, run.1);
    assert!(e.contains("no `units`") && e.contains("time"), "{e}");
    // wind in kelvin
    let p = temp_path("kelvin.nc");
    write_latlon(
        &p,
        &[0.0, 24.0],
        Some("hours since 2026-03-25"),
        "K",
        |_, _| (1.0, 1.0),
    );
    let e = err_of(&wind(&p), run.0, run.1);
    assert!(e.contains("units `K`") && e.contains("`u`"), "{e}");
    // times out of order
    let p = temp_path("backwards.nc");
    write_latlon(
        &p,
        &[24.0, 0.0],
        Some("hours since 2026-03-25"),
        "m/s",
        |_, _| (1.0, 1.0),
    );
    let e = err_of(&wind(&p), run.0, run.1);
    assert!(e.contains("not strictly increasing"), "{e}");
    // a missing value inside the domain
    let p = temp_path("hole.nc");
    write_latlon(
        &p,
        &[0.0, 24.0],
        Some("hours since 2026-03-25"),
        "m/s",
        |la, lo| {
            if la == 85.0 && lo == 0.0 {
                (f64::NAN, 0.0)
            } else {
                (1.0, 1.0)
            }
        },
    );
    let e = err_of(&wind(&p), run.0, run.1);
    assert!(
        e.contains("hole.nc") && e.contains("has no value at") && e.contains("inside the domain"),
        "{e}"
    );
}

/// Cells on a 500-km lattice over a ±2600 km polar box, initial ice from ICESat and, optionally,
/// compactness from the synthetic lat/lon fixture.
fn polar_ice(a_file: Option<&str>) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut ice = "kind = \"gridded\"\nfile = \"builtin:icesat-fm\"\nfallback_h_m = 2.5\na = 0.9\n"
        .to_string();
    if let Some(f) = a_file {
        ice += f;
    }
    let toml = format!(
        r#"
[scenario]
name = "siconc-test"
[time]
start = "2024-01-01"
end = "2024-01-02"
[geo]
projection = "polar-stereographic"
[grid]
nx = 11
ny = 11
dx_m = 500000.0
x0_m = -2500000.0
y0_m = -2500000.0
[domain]
kind = "box"
xmin_m = -2600000.0
xmax_m = 2600000.0
ymin_m = -2600000.0
ymax_m = 2600000.0
[ice]
{ice}
"#
    );
    let cfg = Config::from_toml_str(&toml, &[]).unwrap();
    let proj = Projection::from_section(&cfg.geo);
    let c = sphice::scenario::build(&cfg).unwrap().cells;
    let lat = (0..c.len())
        .map(|i| proj.to_latlon(c.x[i], c.y[i]).0)
        .collect();
    (lat, c.conc.clone(), c.h.clone())
}

#[test]
fn initial_compactness_from_a_lat_lon_field() {
    let (lat, a1, h1) = polar_ice(None);
    assert!(a1.iter().all(|&a| a == 0.9));
    for var in ["siconc", "ci_percent"] {
        let (_, a, h) = polar_ice(Some(&format!(
            "a_file = \"{FIX}/siconc_synthetic.nc\"\na_var = \"{var}\"\n"
        )));
        let (mut inside, mut fallback) = (0, 0);
        for i in 0..lat.len() {
            // the fixture is A = 0.5 + 0.02 (lat − 80) north of 72°N, missing south of it
            let want = if lat[i] >= 72.0 {
                inside += 1;
                0.5 + 0.02 * (lat[i] - 80.0)
            } else {
                fallback += 1;
                0.9
            };
            assert!(
                (a[i] - want).abs() < 1e-6,
                "{var}: A = {} at {}°N, expected {want}",
                a[i],
                lat[i]
            );
            // the ice's own thickness is kept: h = A·h_ice (h1 was built with A = 0.9 and h_ice)
            assert!((h[i] - a[i] * h1[i]).abs() < 1e-12, "{var}: h = {}", h[i]);
        }
        assert!(
            inside > 20 && fallback > 20,
            "{inside} inside, {fallback} fallback"
        );
    }
}

/// A NetCDF-3 file with one (time, lat, lon) variable `var` in `units`, filled by `f(lat)`,
/// two records six hours apart from 25 March 2026.
fn write_scalar(path: &Path, var: &str, units: &str, f: impl Fn(f64) -> f64) {
    let times_h = [0.0, 6.0];
    let (mut ds, lat, lon) = latlon_grid(&times_h, Some("hours since 2026-03-25 00:00:00"));
    ds.add_var_f64(var, &["time", "lat", "lon"]).unwrap();
    ds.add_var_attr_string(var, "units", units).unwrap();
    let mut vals = vec![];
    for _ in times_h {
        for &la in &lat {
            for _ in &lon {
                vals.push(f(la));
            }
        }
    }
    let mut w = open_latlon(path, &ds, &times_h, &lat, &lon);
    w.write_var_f64(var, &vals).unwrap();
    w.close().unwrap();
}

/// `thermo.air_temperature = { kind = "netcdf" }`: a 2-m temperature in K or °C reaches the
/// growth law in °C where the cells are; other units are an error naming the variable.
#[test]
fn the_air_temperature_comes_from_a_netcdf_field_in_kelvin_or_celsius() {
    // −40 °C at 70°N warming by 1 K per degree of latitude: −20 °C at the pole
    let t_c = |lat: f64| -40.0 + (lat - 70.0);
    let k = temp_path("t2m_kelvin.nc");
    write_scalar(&k, "t2m", "K", |la| t_c(la) + 273.15);
    let c = temp_path("t2m_celsius.nc");
    write_scalar(&c, "tas", "degC", t_c);
    let field = |source: &str| {
        let mut cfg = polar_config("kind = \"zero\"", "2026-03-25", "2026-03-25T06:00:00")?;
        cfg.thermo.air_temperature = toml::from_str(source)?;
        forcing::air_temperature(&cfg.forcing_setting(), &cfg.thermo.air_temperature)
    };
    let fk = field(&format!("kind = \"netcdf\"\nfile = \"{}\"", k.display())).unwrap();
    let fc = field(&format!(
        "kind = \"netcdf\"\nfile = \"{}\"\nvar = \"tas\"",
        c.display()
    ))
    .unwrap();
    let proj = Projection::polar_stereographic(sphice::geo::projection::Ellipsoid::WGS84);
    for &(x, y) in &[(0.0, 0.0), (900e3, 0.0), (-400e3, 700e3), (300e3, -850e3)] {
        let (lat, _) = proj.to_latlon(x, y);
        let want = t_c(lat);
        for (f, what) in [(&fk, "K"), (&fc, "°C")] {
            let got = f.at(3600.0, x, y);
            // linear in latitude, bilinear on the 50-km plane grid: within a few hundredths
            assert!(
                (got[0] - want).abs() < 0.03 && got[1] == 0.0,
                "{what} at ({x}, {y}), {lat:.2}°N: {got:?} against {want}"
            );
        }
    }
    let bad = temp_path("t2m_hpa.nc");
    write_scalar(&bad, "t2m", "hPa", |_| 1000.0);
    let e = format!(
        "{:#}",
        field(&format!("kind = \"netcdf\"\nfile = \"{}\"", bad.display()))
            .err()
            .expect("hPa is not a temperature")
    );
    assert!(
        e.contains("`t2m`") && e.contains("units `hPa`") && e.contains("K, degC"),
        "{e}"
    );
}
