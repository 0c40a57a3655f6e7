use std::fs;
use std::path::{Path, PathBuf};

use chrono::{NaiveDate, NaiveDateTime, TimeDelta};

use super::flags::distance_km;
use super::raw::normalize_lon;
use super::*;
use crate::io::test_dir;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/iabp")
        .join(name)
}

fn t(y: i32, m: u32, d: u32, h: u32, min: u32) -> NaiveDateTime {
    NaiveDate::from_ymd_opt(y, m, d)
        .unwrap()
        .and_hms_opt(h, min, 0)
        .unwrap()
}

fn err_of(path: &Path) -> String {
    format!("{:#}", read_buoy_file(path).unwrap_err())
}

fn fix(time: NaiveDateTime, lat: f64, lon: f64) -> BuoyFix {
    BuoyFix {
        time,
        pos_time: Some(time),
        lat,
        lon,
        bp: None,
        ts: None,
        ta: None,
        iice_c: None,
        ibp: 1000.0,
        its: None,
        ita_2m: None,
        iwind_e: None,
        iwind_n: None,
    }
}

fn track(id: &str, fixes: Vec<BuoyFix>) -> BuoyTrack {
    BuoyTrack {
        id: id.into(),
        source: PathBuf::from(format!("{id}.csv")),
        fixes,
        counts: DropCounts::default(),
        stationary: false,
        on_land: false,
    }
}

const H: &str = RAW_HEADER;
/// A well-formed raw row with the given buoy id, DOY, lat, lon and iBP tokens.
fn row(id: &str, doy: &str, lat: &str, lon: &str, ibp: &str) -> String {
    format!(
        "{id},2024,0,0,{doy},{doy},{lat},{lon},1010,-20.00,-21.00,0.90,{ibp},-19.00,-22.00,1.00,2.00"
    )
}

#[test]
fn doy_conversion() {
    assert_eq!(doy_to_time(2024, 1.0), Some(t(2024, 1, 1, 0, 0)));
    assert_eq!(doy_to_time(2024, 1.5), Some(t(2024, 1, 1, 12, 0)));
    assert_eq!(doy_to_time(2024, 60.0), Some(t(2024, 2, 29, 0, 0)));
    assert_eq!(doy_to_time(2023, 60.0), Some(t(2023, 3, 1, 0, 0)));
    assert_eq!(doy_to_time(2024, 366.75), Some(t(2024, 12, 31, 18, 0)));
    // 4-decimal DOY (8.64 s resolution) rounds to the nearest second
    assert_eq!(doy_to_time(2024, 11.479167), Some(t(2024, 1, 11, 11, 30)));
    assert_eq!(doy_to_time(2024, 0.99), None);
    assert_eq!(doy_to_time(2024, 367.0), None);
    assert_eq!(doy_to_time(2023, 366.0), None);
}

#[test]
fn lon_normalisation() {
    assert_eq!(normalize_lon(200.0), -160.0);
    assert_eq!(normalize_lon(180.0), -180.0);
    assert_eq!(normalize_lon(360.0), 0.0);
    assert_eq!(normalize_lon(-180.0), -180.0);
    assert_eq!(normalize_lon(-140.5), -140.5);
    assert!((normalize_lon(359.9) + 0.1).abs() < 1e-12);
}

#[test]
fn reads_valid_fixture() {
    let tr = read_buoy_file(&fixture("valid.csv")).unwrap();
    assert_eq!(tr.id, "900001");
    let c = tr.counts;
    assert_eq!(c.rows_read, 19);
    assert_eq!(c.time_not_increasing, 1, "duplicate 03:00 row");
    assert_eq!(c.lat_out_of_range, 1, "Lat 91 row");
    assert_eq!(c.bp_implausible, 1, "BP 850 row");
    assert_eq!(
        c.missing_value + c.lon_out_of_range + c.time_out_of_range,
        0
    );
    assert_eq!(c.rows_kept, 17);
    assert_eq!(tr.fixes.len(), 17);
    let f0 = &tr.fixes[0];
    assert_eq!(f0.time, t(2024, 1, 10, 22, 30));
    assert_eq!((f0.lat, f0.lon), (80.0, -160.0));
    assert_eq!(f0.bp, Some(1010.0));
    // the duplicate keeps the first row (lat 80.02, BP 1012)
    assert_eq!(tr.fixes[2].time, t(2024, 1, 11, 3, 0));
    assert_eq!((tr.fixes[2].lat, tr.fixes[2].bp), (80.02, Some(1012.0)));
    // the -999 BP / Ts row: fields None, row kept
    let f = &tr.fixes[5];
    assert_eq!(f.time, t(2024, 1, 11, 11, 30));
    assert_eq!((f.bp, f.ts, f.ta), (None, None, Some(-21.5)));
    assert!(tr.fixes.windows(2).all(|w| w[0].time < w[1].time));
    assert!(tr.fixes.iter().all(|f| (-180.0..180.0).contains(&f.lon)));
}

#[test]
fn wrong_header_names_file_line_and_expected_header() {
    let msg = err_of(&fixture("bad_header.csv"));
    assert!(msg.contains("bad_header.csv"), "{msg}");
    assert!(msg.contains("line 1"), "{msg}");
    assert!(msg.contains(RAW_HEADER), "{msg}");
}

#[test]
fn truncated_last_line_names_file_and_line() {
    let msg = err_of(&fixture("truncated.csv"));
    assert!(msg.contains("truncated.csv"), "{msg}");
    assert!(msg.contains("line 4"), "{msg}");
    assert!(msg.contains("expected 17 columns, found 12"), "{msg}");
}

#[test]
fn non_numeric_token_names_file_line_and_column() {
    let msg = err_of(&fixture("non_numeric.csv"));
    assert!(msg.contains("non_numeric.csv"), "{msg}");
    assert!(msg.contains("line 4"), "{msg}");
    assert!(msg.contains("column 7 (Lat)"), "{msg}");
    assert!(msg.contains("8O.02000"), "{msg}");
}

#[test]
fn other_malformed_files_are_errors() {
    let dir = test_dir("iabp-malformed");
    let r1 = row("7", "1.0", "80", "10", "1000");
    let r2 = row("7", "1.5", "80", "10", "1000");
    let cases: [(&str, String, &str); 6] = [
        ("empty.csv", String::new(), "line 1: empty file"),
        ("blank.csv", "\n\n".into(), "line 1: empty file"),
        (
            "nan.csv",
            format!("{H}\n{r1}\n{}\n", row("7", "1.5", "nan", "10", "1000")),
            "line 3, column 7 (Lat)",
        ),
        (
            "gap.csv",
            format!("{H}\n{r1}\n\n{r2}\n"),
            "line 3: empty line",
        ),
        (
            "ids.csv",
            format!("{H}\n{r1}\n{}\n", row("8", "1.5", "80", "10", "1000")),
            "line 3, column 1 (BuoyID)",
        ),
        (
            "long.csv",
            format!("{H}\n{r1},5\n"),
            "line 2: expected 17 columns, found 18",
        ),
    ];
    for (name, text, want) in cases {
        let p = dir.join(name);
        fs::write(&p, text).unwrap();
        let msg = err_of(&p);
        assert!(msg.contains(name) && msg.contains(want), "{name}: {msg}");
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn drop_reasons_are_counted() {
    let dir = test_dir("iabp-drops");
    let p = dir.join("9.csv");
    let rows = [
        row("9", "1.0", "80", "359.9", "1000"),  // kept, lon -0.1
        row("9", "1.1", "80", "10", "-999"),     // iBP missing
        row("9", "1.1", "", "10", "1000"),       // Lat empty
        row("9", "1.1", "-90.5", "10", "1000"),  // lat < -90
        row("9", "1.1", "80", "360.5", "1000"),  // lon > 360
        row("9", "1.1", "80", "-180.5", "1000"), // lon < -180
        row("9", "0.5", "80", "10", "1000"),     // DOY < 1
        row("9", "1.2", "80", "180", "1000"),    // kept, lon -180
        row("9", "1.1", "80", "10", "1000"),     // backwards
        row("9", "1.2", "80", "10", "1000"),     // duplicate
        row("9", "1.3", "-999", "10", "1000"),   // Lat -999
    ];
    // CRLF line endings and no final newline are accepted
    fs::write(&p, format!("{H}\r\n{}", rows.join("\r\n"))).unwrap();
    let tr = read_buoy_file(&p).unwrap();
    let c = tr.counts;
    assert_eq!(c.rows_read, 11);
    assert_eq!(c.rows_kept, 2);
    assert_eq!(c.missing_value, 3);
    assert_eq!(c.lat_out_of_range, 1);
    assert_eq!(c.lon_out_of_range, 2);
    assert_eq!(c.time_out_of_range, 1);
    assert_eq!(c.time_not_increasing, 2);
    assert_eq!(c.dropped(), 9);
    assert!((tr.fixes[0].lon + 0.1).abs() < 1e-12);
    assert_eq!(tr.fixes[1].lon, -180.0);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn read_buoys_from_directory_and_files() {
    let dir = test_dir("iabp-dir");
    let r = |id: &str| {
        format!(
            "{H}\n{}\n{}\n",
            row(id, "1.0", "80", "10", "1000"),
            row(id, "1.5", "91", "10", "1000")
        )
    };
    fs::write(dir.join("b.csv"), r("2")).unwrap();
    fs::write(dir.join("a.csv"), r("1")).unwrap();
    fs::write(dir.join("notes.txt"), "not a buoy").unwrap();
    let (tracks, rep) = read_buoys(&[dir.clone(), fixture("valid.csv")]).unwrap();
    let ids: Vec<&str> = tracks.iter().map(|t| t.id.as_str()).collect();
    assert_eq!(ids, ["1", "2", "900001"]);
    assert_eq!(rep.files.len(), 3);
    assert_eq!(rep.files[0].0, "a.csv");
    assert_eq!(rep.total.rows_read, 2 + 2 + 19);
    assert_eq!(rep.total.lat_out_of_range, 1 + 1 + 1);
    let table = rep.to_string();
    assert!(
        table.contains("lat_out") && table.contains("total (3 files)"),
        "{table}"
    );
    // the same file twice: the same buoy, every fix a repeat
    let (twice, rep) = read_buoys(&[dir.clone(), dir.join("a.csv")]).unwrap();
    assert_eq!(twice.len(), 2);
    assert_eq!(twice[0].fixes, tracks[0].fixes);
    assert_eq!((rep.merged_files, rep.repeats), (1, 1));
    // a malformed file in a directory is an error naming it, never skipped
    fs::copy(fixture("truncated.csv"), dir.join("c.csv")).unwrap();
    let msg = format!("{:#}", read_buoys(std::slice::from_ref(&dir)).unwrap_err());
    assert!(msg.contains("c.csv") && msg.contains("line 4"), "{msg}");
    // a missing input and an empty directory are errors
    assert!(read_buoys(&[dir.join("nope")]).is_err());
    let empty = dir.join("empty");
    fs::create_dir(&empty).unwrap();
    let msg = format!("{:#}", read_buoys(&[empty]).unwrap_err());
    assert!(msg.contains("no *.csv"), "{msg}");
    fs::remove_dir_all(&dir).unwrap();
}

/// Great-circle distance in metres (tolerance of the plane interpolation against linear
/// lat/lon interpolation over a few km: well under a metre).
fn dist_m(a: (f64, f64), b: (f64, f64)) -> f64 {
    distance_km(a.0, a.1, b.0, b.1) * 1000.0
}

#[test]
fn resampling_matches_hand_interpolation() {
    let tr = read_buoy_file(&fixture("valid.csv")).unwrap();
    let recs = resample_12h(&tr, DEFAULT_MAX_GAP_H);
    let times: Vec<NaiveDateTime> = recs.iter().map(|r| r.time).collect();
    // Jan 10 12:00 is before the first fix, Jan 12 00:00 falls in the 5-h gap
    // (21:30–02:30), Jan 13 00:00 is after the last fix.
    assert_eq!(
        times,
        [
            t(2024, 1, 11, 0, 0),
            t(2024, 1, 11, 12, 0),
            t(2024, 1, 12, 12, 0)
        ]
    );
    let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-9;
    // Jan 11 00:00: halfway between 22:30 and 01:30
    let r = &recs[0];
    assert!(
        dist_m((r.lat, r.lon), (80.005, 200.01 - 360.0)) < 1.0,
        "{r:?}"
    );
    assert!(close(r.bp, 1011.0) && (r.ibp - 1013.0).abs() < 1e-9);
    assert!(close(r.iwind_e, 2.0) && close(r.iwind_n, 0.0));
    assert!(close(r.ita_2m, -21.0) && close(r.iice_c, 0.91));
    // Jan 11 12:00: a quarter of the way from 11:30 (BP missing) to 13:30
    let r = &recs[1];
    assert!(
        dist_m((r.lat, r.lon), (80.11, 200.11 - 360.0)) < 1.0,
        "{r:?}"
    );
    assert_eq!(r.bp, None);
    assert!((r.ibp - 1011.0).abs() < 1e-9);
    assert!(close(r.iwind_e, 3.0) && close(r.iwind_n, 3.0));
    assert!(close(r.ita_2m, -19.0) && close(r.iice_c, 0.96));
    // Jan 12 12:00: a fix falls exactly on it
    let r = &recs[2];
    assert_eq!(
        (r.lat, r.lon, r.bp, r.ibp),
        (80.3, -159.0, Some(1005.0), 1005.5)
    );
    assert_eq!(
        (r.iwind_e, r.iwind_n, r.ita_2m, r.iice_c),
        (Some(-1.0), Some(2.0), Some(-23.5), Some(0.98))
    );
    assert!(
        recs.iter()
            .all(|r| r.id == "900001" && !r.stationary && !r.on_land)
    );
    // a 6-h limit bridges the 5-h gap: 2.5 h of 5 h from (80.20, 200.20) to (80.25, 200.50).
    // Over these 8 km the straight plane segment and linear lat/lon differ by about
    // w(1-w)·Δlon·Δρ/ρ = 0.25 · 0.3° · 5.6 km / 1090 km ≈ 4e-4° of longitude (7 m).
    let recs6 = resample_12h(&tr, 6.0);
    assert_eq!(recs6.len(), 4);
    let r = &recs6[2];
    assert_eq!(r.time, t(2024, 1, 12, 0, 0));
    assert!(
        dist_m((r.lat, r.lon), (80.225, 200.35 - 360.0)) < 15.0,
        "{r:?}"
    );
}

#[test]
fn resampling_across_the_antimeridian() {
    let tr = track(
        "am",
        vec![
            fix(t(2024, 3, 1, 11, 0), 85.0, 179.9),
            fix(t(2024, 3, 1, 13, 0), 85.0, -179.9),
        ],
    );
    let recs = resample_12h(&tr, 3.0);
    assert_eq!(recs.len(), 1);
    let r = &recs[0];
    assert_eq!(r.time, t(2024, 3, 1, 12, 0));
    assert!((-180.0..180.0).contains(&r.lon));
    // the fixes are 1.9 km apart; the chord midpoint is within a metre of (85, 180)
    assert!(dist_m((r.lat, r.lon), (85.0, 180.0)) < 1.0, "{r:?}");
    assert!(resample_12h(&track("none", vec![]), 3.0).is_empty());
}

#[test]
fn stationary_and_on_land_flags() {
    let land = LandMask::builtin().unwrap();
    // four days of hourly fixes jittering by ~10 m
    let still: Vec<BuoyFix> = (0..96)
        .map(|h| {
            let time = t(2024, 2, 1, 0, 0) + TimeDelta::hours(h);
            fix(time, 75.0 + 1e-4 * (h % 2) as f64, -40.0)
        })
        .collect();
    // drifting 0.1° of latitude (11 km) per day
    let drift: Vec<BuoyFix> = (0..96)
        .map(|h| {
            let time = t(2024, 2, 1, 0, 0) + TimeDelta::hours(h);
            fix(time, 88.0 + 0.1 * h as f64 / 24.0, 0.0)
        })
        .collect();
    let mut a = track("greenland", still);
    let mut b = track("pole", drift);
    assert_eq!(set_flags(&mut a, &land), (4, 4));
    assert_eq!(set_flags(&mut b, &land), (4, 0));
    assert!(a.stationary && a.on_land, "inland Greenland, not moving");
    assert!(!b.stationary && !b.on_land, "drifting near the pole");
    let recs = resample_12h(&a, 3.0);
    assert!(recs.iter().all(|r| r.stationary && r.on_land));
    // a few known places
    assert!(land.is_land(70.0, 100.0), "Siberia");
    assert!(land.is_land(78.5, 16.0), "Svalbard");
    assert!(!land.is_land(75.0, -150.0), "Beaufort Sea");
    assert!(!land.is_land(85.0, 180.0), "on the antimeridian");
    assert!(!land.is_land(90.0, 0.0), "North Pole");
    // a track with only short days is not checked, so not stationary
    let mut c = track("short", vec![fix(t(2024, 2, 1, 0, 0), 80.0, 0.0)]);
    assert_eq!(set_flags(&mut c, &land), (0, 0));
    assert!(!c.stationary);
}

#[test]
fn prepared_round_trip_and_errors() {
    let dir = test_dir("iabp-prepared");
    let path = dir.join("iabp.csv");
    let recs = vec![
        BuoyRecord {
            id: "300234066031190".into(),
            time: t(2024, 1, 1, 0, 0),
            lat: 73.4866,
            lon: -88.4726,
            bp: Some(1011.0),
            ibp: 1011.3,
            iwind_e: Some(-4.2),
            iwind_n: Some(-7.7),
            ita_2m: Some(-17.9),
            iice_c: Some(0.43),
            stationary: false,
            on_land: true,
        },
        BuoyRecord {
            id: "7".into(),
            time: t(2024, 2, 29, 12, 0),
            lat: 89.99999,
            lon: -180.0,
            bp: None,
            ibp: 998.0,
            iwind_e: None,
            iwind_n: None,
            ita_2m: None,
            iice_c: None,
            stationary: true,
            on_land: false,
        },
    ];
    write_prepared(&recs, &path).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], PREPARED_HEADER);
    assert_eq!(
        lines[1],
        "300234066031190,2024-01-01T00:00:00Z,73.48660,-88.47260,1011.0,1011.3,-4.2,-7.7,-17.9,0.43,0,1"
    );
    assert_eq!(
        lines[2],
        "7,2024-02-29T12:00:00Z,89.99999,-180.00000,,998.0,,,,,1,0"
    );
    assert_eq!(read_prepared(&path).unwrap(), recs);
    // values are rounded on writing, and never written as -0.0
    let raw = BuoyRecord {
        id: "8".into(),
        lat: 80.123456789,
        lon: -0.000001,
        bp: Some(1012.96),
        iwind_e: Some(-0.04),
        iice_c: Some(0.987),
        ..recs[1].clone()
    };
    write_prepared(std::slice::from_ref(&raw), &path).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert_eq!(
        text.lines().nth(1).unwrap(),
        "8,2024-02-29T12:00:00Z,80.12346,0.00000,1013.0,998.0,0.0,,,0.99,1,0"
    );
    // errors name the file, the line and the column
    let bad = dir.join("bad.csv");
    let cases = [
        (
            format!(
                "{}\n{}\n{}\n",
                lines[0],
                lines[1],
                lines[2].replace("T12", "X12")
            ),
            "line 3, column 2 (time)",
        ),
        (
            format!("{}\n{}\n", lines[0], lines[1].replace(",1011.3,", ",,")),
            "line 2, column 6 (ibp): missing",
        ),
        (
            format!("{}\n{}\n", lines[0], lines[1].replace(",0,1", ",0,yes")),
            "line 2, column 12 (on_land)",
        ),
        (
            format!("{}\n{},\n", lines[0], lines[1]),
            "line 2: expected 12 columns, found 13",
        ),
        ("id,when\n".to_string(), "line 1: wrong header"),
        (String::new(), "line 1: empty file"),
    ];
    for (text, want) in cases {
        fs::write(&bad, text).unwrap();
        let msg = format!("{:#}", read_prepared(&bad).unwrap_err());
        assert!(
            msg.contains("bad.csv") && msg.contains(want),
            "{want}: {msg}"
        );
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn prep_of_fixture() {
    let dir = test_dir("iabp-prep");
    let out = dir.join("iabp.csv");
    let s = prep_iabp(&[fixture("valid.csv")], &out).unwrap();
    assert_eq!(
        (s.buoys_read, s.records_written, s.buoys_with_records),
        (1, 3, 1)
    );
    assert_eq!(s.drops.total.rows_read, 19);
    assert_eq!(s.file_size, fs::metadata(&out).unwrap().len());
    assert_eq!(read_prepared(&out).unwrap().len(), 3);
    let text = s.to_string();
    assert!(text.contains("lat_out_of_range     1"), "{text}");
    fs::remove_dir_all(&dir).unwrap();
}

/// The real IABP 2024 January–June files, when present. Independent truth from `awk`:
/// 1 012 847 data rows in 211 files, 913 with Lat > 90 (all 119.715).
#[test]
fn real_iabp_2024_h1() {
    let data = Path::new("/work/shared/data/iabp-2024-h1");
    if !data.is_dir() {
        eprintln!("skipping real_iabp_2024_h1: {} is absent", data.display());
        return;
    }
    let dir = test_dir("iabp-real");
    let out = dir.join("iabp_2024h1.csv");
    let start = std::time::Instant::now();
    let s = prep_iabp(&[data.to_path_buf()], &out).unwrap();
    let secs = start.elapsed().as_secs_f64();
    println!("{}\n\n{s}\nwall time {secs:.2} s", s.drops);
    let tot = &s.drops.total;
    assert_eq!(s.buoys_read, 211);
    assert_eq!(tot.rows_read, 1_012_847);
    assert_eq!(tot.lat_out_of_range, 913);
    assert_eq!(tot.rows_kept + tot.dropped(), tot.rows_read);
    assert!(s.records_written > 10_000, "{}", s.records_written);
    assert!(s.file_size < 4_000_000, "{} bytes", s.file_size);
    let back = read_prepared(&out).unwrap();
    assert_eq!(back.len(), s.records_written);
    assert!(
        back.iter()
            .all(|r| r.time.format("%M:%S").to_string() == "00:00")
    );
    fs::remove_dir_all(&dir).unwrap();
}

/// One buoy over two files, January–February and February–March, overlapping by two rows:
/// read together they are one track with every fix once, in time, the repeats counted; the
/// same time at another position in the second file is an error naming both files and the time.
#[test]
fn a_buoy_in_two_files_is_merged_in_time() {
    let dir = test_dir("iabp-merge");
    let doys = ["10.0", "20.0", "35.0", "40.0", "50.0", "70.0"];
    let rows: Vec<String> = doys
        .iter()
        .enumerate()
        .map(|(k, d)| row("7", d, &format!("{}", 80.0 + 0.1 * k as f64), "10", "1000"))
        .collect();
    fs::write(dir.join("whole.csv"), format!("{H}\n{}\n", rows.join("\n"))).unwrap();
    // the later period first, to show the merge is by time and not by file order
    fs::write(
        dir.join("b.csv"),
        format!("{H}\n{}\n", rows[2..].join("\n")),
    )
    .unwrap();
    fs::write(
        dir.join("a.csv"),
        format!("{H}\n{}\n", rows[..4].join("\n")),
    )
    .unwrap();
    let (whole, _) = read_buoys(&[dir.join("whole.csv")]).unwrap();
    let (merged, rep) = read_buoys(&[dir.join("b.csv"), dir.join("a.csv")]).unwrap();
    assert_eq!(merged.len(), 1);
    assert_eq!(merged[0].fixes, whole[0].fixes);
    assert_eq!((rep.merged_files, rep.repeats), (1, 2));
    assert_eq!(merged[0].counts.rows_kept, 6);
    assert!(
        rep.to_string().contains("2 repeated fixes dropped"),
        "{rep}"
    );
    // a true conflict: day 35 at another latitude
    let mut bad = rows[..4].to_vec();
    bad[2] = row("7", "35.0", "81.5", "10", "1000");
    fs::write(dir.join("a.csv"), format!("{H}\n{}\n", bad.join("\n"))).unwrap();
    let msg = format!(
        "{:#}",
        read_buoys(&[dir.join("b.csv"), dir.join("a.csv")]).unwrap_err()
    );
    assert!(
        msg.contains("buoy id 7 has two positions at 2024-02-04 00:00:00 UTC")
            && msg.contains("b.csv")
            && msg.contains("a.csv"),
        "{msg}"
    );
    fs::remove_dir_all(&dir).unwrap();
}
