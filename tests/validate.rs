//! `validate_dir` on a short arctic-2024 run: the output contract of validation.json (the keys
//! the issue names, overall, per season and per baseline), the report and the figures, and
//! the free-drift baseline's independence from the model run.

mod common;

use common::{clean, config, json, run_into, scratch};
use sphice::validate::{Options, free_drift_config, validate_dir};

const KEYS: [&str; 8] = [
    "n",
    "rmsd_ms",
    "r",
    "r2",
    "angle_bias_deg",
    "speed_bias_ms",
    "speed_bias_frac",
    "r2_median_binned",
];

#[test]
fn validation_writes_the_promised_keys_report_and_figures() {
    let dir = scratch("validate");
    let cfg = config("arctic-2024", &[], 3.0);
    run_into(cfg.clone(), &dir);
    let fd = dir.join("free-drift");
    run_into(free_drift_config(&cfg), &fd);
    let v = validate_dir(&dir, None, Some(&fd), &Options::default()).unwrap();
    // three whole days, about 80 buoy-days each (January 2024)
    assert!((150..400).contains(&v.counts.used), "{:?}", v.counts);
    let j = json(&dir.join("validation.json"));
    for k in KEYS {
        assert!(j.get(k).is_some(), "validation.json lacks `{k}`");
        assert!(
            j["seasons"]["winter"].get(k).is_some(),
            "seasons.winter lacks `{k}`"
        );
        for b in ["wind_single_fit", "wind_binned_fit", "free_drift"] {
            assert!(
                j["baselines"][b].get(k).is_some(),
                "baselines.{b} lacks `{k}`"
            );
        }
    }
    assert_eq!(j["n"].as_u64().unwrap() as usize, v.counts.used);
    // January only: no summer
    assert!(j["seasons"].get("summer").is_none());
    // the stress changes the drift: the free-drift baseline is not the model
    assert_ne!(j["rmsd_ms"], j["baselines"]["free_drift"]["rmsd_ms"]);
    let md = std::fs::read_to_string(dir.join("validation.md")).unwrap();
    assert!(md.contains("paper 1993–97") && md.contains("free drift"));
    for f in [
        "validation_speed.png",
        "validation_daily.png",
        "validation_buoys.png",
    ] {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{f} is not a PNG");
    }
    clean(&dir);
}

#[test]
fn a_directory_without_a_run_is_a_clear_error() {
    let dir = scratch("validate-empty");
    let e = validate_dir(&dir, None, None, &Options::default()).unwrap_err();
    let msg = format!("{e:#}");
    assert!(msg.contains("is not a run directory"), "{msg}");
    clean(&dir);
}
