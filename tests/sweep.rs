//! `sphice sweep`: four variants of 10 Arctic days run in parallel and land as four
//! CSV rows; the drag coefficient moves the speed bias the way it must; a bad variant fails
//! alone; a second invocation finds everything done and runs nothing.

mod common;

use common::{clean, scratch};
use sphice::sweep::{SweepFile, run};

#[test]
fn a_four_variant_sweep_runs_in_parallel_and_resumes_without_work() {
    let dir = scratch("sweep");
    let file = dir.join("cg.toml");
    std::fs::write(
        &file,
        r#"
[sweep]
name = "cg"
base = "arctic-2024"
days = 10
paper_standard = [0.021, 2.9, 0.062, 0.637]

[[vary]]
table = "3"
label = "C_g"
key = "physics.cg"
values = [0.0009, 0.0015, -1.0]
"#,
    )
    .unwrap();
    let f = SweepFile::read(&file).unwrap();
    let out = dir.join("out");
    let s = run(&f, &dir, &out, &|_| {}).unwrap();
    assert_eq!(s.ran, 4);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "{csv}");
    let st: Vec<&str> = s.results.iter().map(|r| r.status.as_str()).collect();
    assert_eq!(st, ["ok", "ok", "ok", "failed"]);
    let err = s.results[3].error.as_deref().unwrap();
    assert!(err.contains("physics.cg"), "{err}");
    // the air drag sets the speed: C_g 0.0009 < 0.0012 (standard) < 0.0015
    let bias: Vec<f64> = s.results[..3]
        .iter()
        .map(|r| r.speed_bias.unwrap())
        .collect();
    assert!(bias[1] < bias[0] && bias[0] < bias[2], "{bias:?}");
    for r in &s.results[..3] {
        assert!(r.n.unwrap() > 500 && r.substeps.unwrap() > 0, "{r:?}");
    }
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(md.contains("## Table 3") && md.contains("[0.021]") && md.contains("Failed variants"));
    // resuming finds every variant done
    let again = run(&f, &dir, &out, &|_| {}).unwrap();
    assert_eq!(again.ran, 0);
    assert!(
        again.results == s.results,
        "the resumed results differ from the first run's"
    );
    assert_eq!(std::fs::read_to_string(out.join("sweep.csv")).unwrap(), csv);
    clean(&dir);
}

/// The shipped sweep file parses into the paper's 17 rows, the standard case first.
#[test]
fn the_paper_tables_sweep_has_the_papers_rows() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/paper-tables.toml");
    let f = SweepFile::read(std::path::Path::new(path)).unwrap();
    let v = f.variants().unwrap();
    assert_eq!(v.len(), 17);
    assert_eq!(v[0].parameter, "standard case");
    assert_eq!(v[0].paper, Some([0.021, 2.9, 0.062, 0.637]));
    assert!(
        v.iter()
            .skip(1)
            .all(|x| x.paper.is_some() && x.table.is_some())
    );
    let none = v.iter().find(|x| x.value == "none").unwrap();
    assert_eq!(none.set, ["sph.smooth_velocity=false"]);
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps");
    for x in &v {
        let c = f.config(x, std::path::Path::new(dir)).unwrap();
        assert_eq!(c.sph.scheme, sphice::config::Scheme::LindsayStern);
    }
}
