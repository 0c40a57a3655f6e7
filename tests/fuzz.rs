//! Fuzzed inputs: mutated buoy files, configurations, NetCDF files, GeoJSON and
//! shapefile coastlines, growth tables, plane grids and checkpoints must give an `Ok` or an
//! error, never a panic or a hang. A deterministic mutator (byte flips, insertions, deletions,
//! duplications, truncations and "interesting" tokens such as -999, nan, 1e309, huge integers)
//! works on the committed fixtures.
//!
//! `cargo test --release --test fuzz` runs 200 cases per target; `SPHICE_FUZZ_CASES=N` runs N
//! (docs/measurements.md reports a longer run). A failing case prints its target and
//! seed, so it can be replayed and checked in below as a regression test.

mod common;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{clean, scratch};
use sphice::config::Config;
use sphice::geo::coastline::Coastline;
use sphice::io::netcdf::{CoordNames, LatLonFile, Quantity};

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const TOKENS: &[&str] = &[
    "-999",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e309",
    "-1e308",
    "99999999999999999999",
    "0",
    "-0",
    ",",
    "\n",
    "\r\n",
    "\"",
    "[",
    "]",
    "{",
    "}",
    "=",
    ".",
    "-",
    "999.0",
    "90.0001",
    "\0",
    "\u{feff}",
    "[[",
    "kind",
    "4294967296",
    "-2147483649",
    "true",
];

/// Mutate `input` with 1–8 random edits; `hot` bytes at the start are targeted half the time
/// (a binary header).
fn mutate(rng: &mut Rng, input: &[u8], hot: usize) -> Vec<u8> {
    let mut b = input.to_vec();
    for _ in 0..1 + rng.below(8) {
        let len = b.len().max(1);
        let pos = if hot > 0 && rng.below(2) == 0 {
            rng.below(hot.min(len))
        } else {
            rng.below(len)
        };
        match rng.below(7) {
            0 if !b.is_empty() => {
                let p = pos.min(b.len() - 1);
                b[p] ^= 1 << rng.below(8);
            }
            1 if !b.is_empty() => {
                let p = pos.min(b.len() - 1);
                b[p] = rng.next() as u8;
            }
            2 => {
                let t = TOKENS[rng.below(TOKENS.len())].as_bytes();
                let p = pos.min(b.len());
                b.splice(p..p, t.iter().copied());
            }
            3 if !b.is_empty() => {
                let p = pos.min(b.len() - 1);
                let end = (p + 1 + rng.below(64)).min(b.len());
                b.drain(p..end);
            }
            4 if !b.is_empty() => {
                let p = pos.min(b.len() - 1);
                let end = (p + 1 + rng.below(256)).min(b.len());
                let chunk: Vec<u8> = b[p..end].to_vec();
                b.splice(p..p, chunk);
            }
            5 => b.truncate(pos),
            _ => {
                // overwrite 4 bytes with a big-endian extreme (sizes, counts, offsets)
                let v: u32 = [0, 1, 0x7fff_ffff, 0xffff_ffff, 0x8000_0000][rng.below(5)];
                for (k, byte) in v.to_be_bytes().iter().enumerate() {
                    if let Some(x) = b.get_mut(pos + k) {
                        *x = *byte;
                    }
                }
            }
        }
    }
    b
}

/// The mutated input of case `seed`.
fn case(seed: u64, input: &[u8], hot: usize) -> Vec<u8> {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ (seed + 1).wrapping_mul(0x1000_0000_01b3));
    mutate(&mut rng, input, hot)
}

fn cases() -> usize {
    std::env::var("SPHICE_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200)
}

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(rel)
}

/// Run `target` on `n` mutations of `seed_input`, written to a file with extension `ext`;
/// fail on the first panic or on a case slower than 10 s.
fn fuzz(name: &str, seed_input: &[u8], hot: usize, ext: &str, target: impl Fn(&Path)) {
    let dir = scratch(&format!("fuzz-{name}"));
    let path = dir.join(format!("case.{ext}"));
    let n = cases();
    let t0 = Instant::now();
    for seed in 0..n as u64 {
        let data = case(seed, seed_input, hot);
        std::fs::write(&path, &data).unwrap();
        let start = Instant::now();
        let r = catch_unwind(AssertUnwindSafe(|| target(&path)));
        assert!(r.is_ok(), "{name}: seed {seed} panicked");
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{name}: seed {seed} took {:?}",
            start.elapsed()
        );
    }
    eprintln!(
        "fuzz {name}: {n} cases in {:.1} s, no panic",
        t0.elapsed().as_secs_f64()
    );
    clean(&dir);
}

#[test]
fn iabp_raw_files() {
    let input = std::fs::read(fixture("iabp/valid.csv")).unwrap();
    fuzz("iabp-raw", &input, 0, "csv", |p| {
        let _ = sphice::io::iabp::read_buoy_file(p);
        let _ = sphice::io::iabp::read_raw_records(&[p.to_path_buf()]);
    });
}

#[test]
fn iabp_prepared_files() {
    let full = std::fs::read_to_string(fixture("iabp/prepared_2024-01-10_3days.csv")).unwrap();
    let head: String = full.lines().take(40).collect::<Vec<_>>().join("\n");
    fuzz("iabp-prepared", head.as_bytes(), 0, "csv", |p| {
        let _ = sphice::io::iabp::read_prepared(p);
    });
}

#[test]
fn configurations() {
    for (name, text) in sphice::scenario::BUILTIN {
        fuzz(&format!("toml-{name}"), text.as_bytes(), 0, "toml", |p| {
            if let Ok(cfg) = Config::read(p, &[]) {
                let _ = cfg.to_toml();
            }
        });
    }
}

#[test]
fn netcdf_files() {
    for (file, var) in [
        ("netcdf/era5_subset.nc", "u10"),
        ("netcdf/fnoc_subset.nc", "UWND"),
        ("netcdf/siconc_synthetic.nc", "siconc"),
    ] {
        let input = std::fs::read(fixture(file)).unwrap();
        fuzz(file, &input, 4096, "nc", |p| {
            if let Ok(f) = LatLonFile::open(p, var, &CoordNames::default()) {
                let q = if var == "siconc" {
                    Quantity::Fraction
                } else {
                    Quantity::Speed
                };
                for k in 0..f.records().min(2) {
                    let _ = f.read(var, k, q);
                }
            }
        });
    }
}

#[test]
fn geojson_coastlines() {
    let text = r#"{"type": "FeatureCollection", "features": [
      {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon",
       "coordinates": [[[-10.0, 70.0], [10.0, 70.0], [10.0, 75.0], [-10.0, 75.0], [-10.0, 70.0]]]}},
      {"type": "Feature", "properties": {}, "geometry": {"type": "LineString",
       "coordinates": [[20.0, 80.0], [30.0, 81.0], [40.0, 80.5]]}}]}"#;
    fuzz("geojson", text.as_bytes(), 0, "geojson", |p| {
        if let Ok(t) = std::fs::read_to_string(p) {
            let _ = Coastline::from_geojson(&t, "fuzz");
        }
    });
}

/// A minimal ESRI shapefile (.shp) with one polygon ring, by the 1998 ESRI white paper.
fn tiny_shapefile() -> Vec<u8> {
    let ring = [
        [-10.0f64, 70.0],
        [10.0, 70.0],
        [10.0, 75.0],
        [-10.0, 75.0],
        [-10.0, 70.0],
    ];
    let mut content = vec![];
    content.extend(5i32.to_le_bytes()); // polygon
    for v in [-10.0f64, 70.0, 10.0, 75.0] {
        content.extend(v.to_le_bytes());
    }
    content.extend(1i32.to_le_bytes()); // parts
    content.extend((ring.len() as i32).to_le_bytes());
    content.extend(0i32.to_le_bytes());
    for p in ring {
        content.extend(p[0].to_le_bytes());
        content.extend(p[1].to_le_bytes());
    }
    let mut rec = vec![];
    rec.extend(1i32.to_be_bytes());
    rec.extend(((content.len() / 2) as i32).to_be_bytes());
    rec.extend(content);
    let mut h = vec![];
    h.extend(9994i32.to_be_bytes());
    h.extend([0u8; 20]);
    h.extend((((100 + rec.len()) / 2) as i32).to_be_bytes());
    h.extend(1000i32.to_le_bytes());
    h.extend(5i32.to_le_bytes());
    for v in [-10.0f64, 70.0, 10.0, 75.0, 0.0, 0.0, 0.0, 0.0] {
        h.extend(v.to_le_bytes());
    }
    h.extend(rec);
    h
}

#[test]
fn shapefile_coastlines() {
    let shp = tiny_shapefile();
    let dir = scratch("shp");
    let p = dir.join("tiny.shp");
    std::fs::write(&p, &shp).unwrap();
    let c = Coastline::from_shapefile(&p).expect("the unmutated file reads");
    assert!(!format!("{c:?}").is_empty());
    clean(&dir);
    fuzz("shapefile", &shp, 100, "shp", |p| {
        let _ = Coastline::from_shapefile(p);
    });
}

#[test]
fn growth_tables_and_plane_grids() {
    let table = "h_m,jan,feb,mar,apr,may,jun,jul,aug,sep,oct,nov,dec\n\
                 0.0,1.0,1.0,1.0,0.5,0.0,-1.0,-1.5,-1.0,0.0,0.5,1.0,1.0\n\
                 1.0,0.5,0.5,0.5,0.2,0.0,-0.8,-1.2,-0.8,0.0,0.2,0.5,0.5\n";
    fuzz("growth-table", table.as_bytes(), 0, "csv", |p| {
        if let Ok(t) = std::fs::read_to_string(p) {
            let _ = sphice::thermo::GrowthTable::parse(&t, "fuzz");
        }
    });
    let grid = "x,y,u,v\n0,0,0.1,0.0\n100000,0,0.1,0.0\n0,100000,0.1,0.0\n100000,100000,0.1,0.0\n";
    fuzz("plane-grid", grid.as_bytes(), 0, "csv", |p| {
        let _ = sphice::io::planegrid::PlaneGrid::read(p);
    });
}

#[test]
fn checkpoints() {
    use sphice::simulation::Simulation;
    use sphice::simulation::checkpoint::Checkpoint;
    let cfg = common::config("free-drift", &["grid.nx=4", "grid.ny=4"], 0.5);
    let mut sim = Simulation::new(cfg).unwrap();
    sim.full_step().unwrap();
    let dir = scratch("ck");
    let p = dir.join("ck.bin");
    sim.checkpoint(16, 1.0).unwrap().write(&p).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    assert!(Checkpoint::read(&p).is_ok());
    clean(&dir);
    fuzz("checkpoint", &bytes, 64, "bin", |p| {
        if let Ok(ck) = Checkpoint::read(p) {
            let _ = Simulation::from_checkpoint(&ck);
        }
    });
}

/// Found by this fuzzer (fnoc_subset.nc, seed 20): a mutated `time` value far beyond chrono's
/// range made `epoch + Duration` panic in `LatLonFile::open`. Now an error names the value.
#[test]
fn regression_netcdf_time_beyond_the_calendar_is_an_error() {
    let input = std::fs::read(fixture("netcdf/fnoc_subset.nc")).unwrap();
    let dir = scratch("fuzz-reg");
    let p = dir.join("seed20.nc");
    std::fs::write(&p, case(20, &input, 4096)).unwrap();
    let r = catch_unwind(|| LatLonFile::open(&p, "UWND", &CoordNames::default()).map(|_| ()));
    let e = r
        .expect("no panic")
        .expect_err("a time beyond the calendar");
    assert!(
        format!("{e:#}").contains("not a representable date"),
        "{e:#}"
    );
    clean(&dir);
}
