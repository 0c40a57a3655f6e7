//! IABP Level-1 buoy data: reading and validating the raw per-buoy CSV files, resampling the
//! tracks to 00 and 12 UTC, flagging landfast (stationary) and on-land buoys, and the compact
//! "prepared" CSV the model's validation reads (`sphice prep iabp`).
//!
//! # Raw files
//!
//! One CSV per buoy with the header [`RAW_HEADER`]. `-999` marks a missing value. Every row is
//! validated:
//!
//! * A malformed file is an error naming the file, the 1-based line and, where it applies, the
//!   column: a wrong header, an empty file, a line with the wrong number of columns (for
//!   example a truncated last line), a token that is not a finite number where a number belongs,
//!   or a buoy id that changes inside the file.
//! * A well-formed row that cannot be used is dropped and counted by reason ([`DropCounts`]):
//!   a required field (Year, DOY, Lat, Lon, iBP) missing (`-999` or empty), latitude outside
//!   [−90, 90], longitude outside [−180, 360], a Year/DOY that is not a date, or a time that is
//!   not strictly later than the previous kept row (duplicates and backward jumps; the first of
//!   a set of duplicates is kept).
//! * Optional fields (BP, Ts, Ta, iIceC, iTs, iTa_2m, iWind*) that are missing become `None`.
//!   The buoy barometer BP is also set to `None` outside [`BP_RANGE`] (the raw files carry
//!   thousands of rows with BP = 850, a fill value of some buoys; counted as `bp_implausible`).
//!
//! Time is Year + DOY (DOY 1.0 = 1 January 00:00 UTC), rounded to the nearest second; the
//! longitude is normalised to [−180, 180). POS_DOY (the time of the position fix, which lags
//! DOY by 1–3 h in about 2.5 % of the 2024 rows: the position was not refreshed) is kept in
//! [`BuoyFix::pos_time`] but not used for resampling.
//!
//! # Resampled records
//!
//! [`resample_12h`] interpolates a track linearly in time to every 00 and 12 UTC it covers,
//! position in the EPSG:3413 plane (so tracks across the antimeridian or near the pole
//! interpolate along the straight plane segment, not through lon 0), the other fields directly.
//! A record is made only where the bracketing fixes are at most `max_gap_h` apart (or a fix
//! falls exactly on the time).
//!
//! # Flags
//!
//! * `stationary` (landfast ice or a stuck GPS): among the buoy's UTC days that have fixes
//!   spanning at least 12 h, more than half have every fix within [`STILL_DAY_KM`] of the day's
//!   first fix (great-circle distance). This "maximum excursion" test does not mistake a
//!   drifting buoy that loops back within the day for a still one as easily as the net daily
//!   displacement would.
//! * `on_land`: the buoy's median position (component-wise median of its fixes in the EPSG:3413
//!   plane) lies on land by the even–odd rule over the land rings of the committed coastline
//!   (`builtin:ne110m`, which covers 55–90° N; positions south of it count as not on land).
//!
//! # Prepared file
//!
//! CSV with the header [`PREPARED_HEADER`]: time as `YYYY-MM-DDTHH:MM:SSZ`, lat/lon with 5
//! decimals (about 1 m), the ice concentration with 2, pressures (hPa), winds (m/s) and the
//! air temperature (°C) with 1 (finer than the data's accuracy: the buoy barometers report
//! whole hPa), an empty field for `None`, and the two flags as `0`/`1`. Written atomically.
//! [`prep_iabp`] writes only records at or north of [`PREPARED_LAT_MIN`] = 65° N (the model
//! domain's southern edge is Bering Strait, 65.5° N). With both choices the January–June 2024
//! file is 3.8 MB (42 012 records) instead of 4.4 MB (46 353 records, 2 decimals, no cut).

use std::collections::HashMap;
use std::fmt;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use chrono::{DateTime, Datelike, NaiveDate, NaiveDateTime, TimeDelta};
use rayon::prelude::*;

use super::write_atomic;
use crate::base::ring::in_ring;
use crate::geo::coastline::Coastline;
use crate::geo::domain::load_coastline;
use crate::geo::{Ellipsoid, Projection};

/// The exact header of a raw IABP Level-1 buoy file.
pub const RAW_HEADER: &str = "BuoyID,Year,Hour,Min,DOY,POS_DOY,Lat,Lon,BP,Ts,Ta,iIceC,iBP,iTs,\
                              iTa_2m,iWindE_0Layer,iWindN_0Layer";

/// The header of the prepared (resampled) file.
pub const PREPARED_HEADER: &str =
    "id,time,lat,lon,bp,ibp,iwind_e,iwind_n,ita_2m,iice_c,stationary,on_land";

/// The missing-value marker of the raw files.
pub const MISSING: f64 = -999.0;

/// Plausible buoy sea-level pressure, hPa: BP outside this range is treated as missing.
pub const BP_RANGE: (f64, f64) = (940.0, 1080.0);

/// A day is "still" when every fix stays within this distance of the day's first fix, km.
pub const STILL_DAY_KM: f64 = 1.0;

/// [`prep_iabp`] writes only records at or north of this latitude, degrees (the model domain
/// lies north of 65.5° N; the cut keeps the prepared file under 4 MB).
pub const PREPARED_LAT_MIN: f64 = 65.0;

/// Default largest gap between the fixes bracketing a resampling time, h.
pub const DEFAULT_MAX_GAP_H: f64 = 3.0;

/// Mean Earth radius for great-circle distances, km.
const EARTH_RADIUS_KM: f64 = 6371.0088;

/// Seconds between resampling times (12 h).
const STEP_S: i64 = 12 * 3600;

/// Format of times in the prepared file.
const TIME_FORMAT: &str = "%Y-%m-%dT%H:%M:%SZ";

/// Column indices of the raw file.
mod col {
    pub const ID: usize = 0;
    pub const YEAR: usize = 1;
    pub const HOUR: usize = 2;
    pub const MIN: usize = 3;
    pub const DOY: usize = 4;
    pub const POS_DOY: usize = 5;
    pub const LAT: usize = 6;
    pub const LON: usize = 7;
    pub const BP: usize = 8;
    pub const TS: usize = 9;
    pub const TA: usize = 10;
    pub const IICE_C: usize = 11;
    pub const IBP: usize = 12;
    pub const ITS: usize = 13;
    pub const ITA_2M: usize = 14;
    pub const IWIND_E: usize = 15;
    pub const IWIND_N: usize = 16;
    pub const COUNT: usize = 17;
}

/// One validated raw fix of a buoy.
#[derive(Debug, Clone, PartialEq)]
pub struct BuoyFix {
    /// Time of the row (Year + DOY), UTC.
    pub time: NaiveDateTime,
    /// Time of the position fix (Year + POS_DOY), UTC, when present and a valid date.
    pub pos_time: Option<NaiveDateTime>,
    /// Latitude, degrees north.
    pub lat: f64,
    /// Longitude, degrees east in [−180, 180).
    pub lon: f64,
    /// Buoy barometer, hPa.
    pub bp: Option<f64>,
    /// Buoy surface temperature, °C.
    pub ts: Option<f64>,
    /// Buoy air temperature, °C.
    pub ta: Option<f64>,
    /// Reanalysis ice concentration, 0–1.
    pub iice_c: Option<f64>,
    /// Reanalysis sea-level pressure, hPa.
    pub ibp: f64,
    /// Reanalysis surface temperature, °C.
    pub its: Option<f64>,
    /// Reanalysis 2-m air temperature, °C.
    pub ita_2m: Option<f64>,
    /// Reanalysis 10-m wind, eastward component, m/s.
    pub iwind_e: Option<f64>,
    /// Reanalysis 10-m wind, northward component, m/s.
    pub iwind_n: Option<f64>,
}

/// Counts of the rows of one file (or of all files) by what happened to them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DropCounts {
    /// Data rows read (lines after the header).
    pub rows_read: usize,
    /// Rows kept as fixes.
    pub rows_kept: usize,
    /// Dropped: a required field (Year, DOY, Lat, Lon, iBP) is `-999` or empty.
    pub missing_value: usize,
    /// Dropped: latitude outside [−90, 90].
    pub lat_out_of_range: usize,
    /// Dropped: longitude outside [−180, 360].
    pub lon_out_of_range: usize,
    /// Dropped: Year/DOY is not a date (Year not a whole number in 1900–2200, or DOY outside
    /// [1, days in year + 1)).
    pub time_out_of_range: usize,
    /// Dropped: time not strictly later than the previous kept row (duplicate or backwards).
    pub time_not_increasing: usize,
    /// Not a drop: rows whose BP was outside [`BP_RANGE`] and was set to `None`.
    pub bp_implausible: usize,
}

impl DropCounts {
    /// Rows dropped for any reason.
    pub fn dropped(&self) -> usize {
        self.missing_value
            + self.lat_out_of_range
            + self.lon_out_of_range
            + self.time_out_of_range
            + self.time_not_increasing
    }

    /// Adds `other` to `self`.
    pub fn add(&mut self, other: &DropCounts) {
        self.rows_read += other.rows_read;
        self.rows_kept += other.rows_kept;
        self.missing_value += other.missing_value;
        self.lat_out_of_range += other.lat_out_of_range;
        self.lon_out_of_range += other.lon_out_of_range;
        self.time_out_of_range += other.time_out_of_range;
        self.time_not_increasing += other.time_not_increasing;
        self.bp_implausible += other.bp_implausible;
    }

    /// Drop reasons with their counts, in table order (the `bp_implausible` field count last).
    pub fn by_reason(&self) -> [(&'static str, usize); 6] {
        [
            ("missing_value", self.missing_value),
            ("lat_out_of_range", self.lat_out_of_range),
            ("lon_out_of_range", self.lon_out_of_range),
            ("time_out_of_range", self.time_out_of_range),
            ("time_not_increasing", self.time_not_increasing),
            ("bp_implausible", self.bp_implausible),
        ]
    }
}

/// The track of one buoy: its validated fixes in strictly increasing time.
#[derive(Debug, Clone, PartialEq)]
pub struct BuoyTrack {
    /// Buoy id (the BuoyID column).
    pub id: String,
    /// File the track was read from.
    pub source: PathBuf,
    /// Fixes, strictly increasing in time.
    pub fixes: Vec<BuoyFix>,
    /// What happened to the file's rows.
    pub counts: DropCounts,
    /// Landfast / stuck buoy (see the module docs); set by [`set_flags`].
    pub stationary: bool,
    /// Median position on land (see the module docs); set by [`set_flags`].
    pub on_land: bool,
}

/// Row counts per file and in total.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DropReport {
    /// Per file: file name and its counts, in reading order.
    pub files: Vec<(String, DropCounts)>,
    /// Sum over all files.
    pub total: DropCounts,
}

impl DropReport {
    /// Adds the counts of one file.
    pub fn push(&mut self, name: String, counts: DropCounts) {
        self.total.add(&counts);
        self.files.push((name, counts));
    }
}

impl fmt::Display for DropReport {
    /// A table with one line per file that lost rows or had BP nulled, and a total line.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let heads = [
            "rows", "kept", "missing", "lat_out", "lon_out", "time_bad", "not_incr",
        ];
        let width = self
            .files
            .iter()
            .map(|(n, _)| n.len())
            .max()
            .unwrap_or(0)
            .max(5);
        write!(f, "{:<width$}", "file")?;
        for h in heads {
            write!(f, " {h:>9}")?;
        }
        writeln!(f, " {:>9}", "bp_null")?;
        let line = |f: &mut fmt::Formatter<'_>, name: &str, c: &DropCounts| -> fmt::Result {
            write!(f, "{name:<width$}")?;
            for v in [
                c.rows_read,
                c.rows_kept,
                c.missing_value,
                c.lat_out_of_range,
                c.lon_out_of_range,
                c.time_out_of_range,
                c.time_not_increasing,
                c.bp_implausible,
            ] {
                write!(f, " {v:>9}")?;
            }
            writeln!(f)
        };
        let mut clean = 0;
        for (name, c) in &self.files {
            if c.dropped() > 0 || c.bp_implausible > 0 {
                line(f, name, c)?;
            } else {
                clean += 1;
            }
        }
        if clean > 0 {
            writeln!(f, "({clean} more files without drops)")?;
        }
        line(
            f,
            &format!("total ({} files)", self.files.len()),
            &self.total,
        )
    }
}

/// One resampled record (a row of the prepared file).
#[derive(Debug, Clone, PartialEq)]
pub struct BuoyRecord {
    /// Buoy id.
    pub id: String,
    /// Time, UTC (00 or 12).
    pub time: NaiveDateTime,
    /// Latitude, degrees north.
    pub lat: f64,
    /// Longitude, degrees east in [−180, 180).
    pub lon: f64,
    /// Buoy barometer, hPa.
    pub bp: Option<f64>,
    /// Reanalysis sea-level pressure, hPa.
    pub ibp: f64,
    /// Reanalysis 10-m wind, eastward, m/s.
    pub iwind_e: Option<f64>,
    /// Reanalysis 10-m wind, northward, m/s.
    pub iwind_n: Option<f64>,
    /// Reanalysis 2-m air temperature, °C.
    pub ita_2m: Option<f64>,
    /// Reanalysis ice concentration, 0–1.
    pub iice_c: Option<f64>,
    /// The buoy's stationary flag.
    pub stationary: bool,
    /// The buoy's on-land flag.
    pub on_land: bool,
}

impl BuoyRecord {
    /// A bare position fix: no pressure (standard 1013 hPa reanalysis), wind, temperature or
    /// concentration, and no flags (synthetic buoys, tests).
    pub fn fix(id: &str, time: NaiveDateTime, lat: f64, lon: f64) -> BuoyRecord {
        BuoyRecord {
            id: id.into(),
            time,
            lat,
            lon,
            bp: None,
            ibp: 1013.0,
            iwind_e: None,
            iwind_n: None,
            ita_2m: None,
            iice_c: None,
            stationary: false,
            on_land: false,
        }
    }
}

/// Summary of [`prep_iabp`].
#[derive(Debug, Clone, PartialEq)]
pub struct PrepSummary {
    /// Buoy files read.
    pub buoys_read: usize,
    /// Row counts per file and in total.
    pub drops: DropReport,
    /// Buoys with at least one record.
    pub buoys_with_records: usize,
    /// Buoys flagged stationary.
    pub stationary_buoys: usize,
    /// Buoys flagged on land.
    pub on_land_buoys: usize,
    /// UTC days checked for stillness over all buoys (days with fixes spanning ≥ 12 h).
    pub days_checked: usize,
    /// Of those, days on which the buoy stayed within [`STILL_DAY_KM`].
    pub days_still: usize,
    /// Records made but not written: south of [`PREPARED_LAT_MIN`].
    pub records_south: usize,
    /// Records written.
    pub records_written: usize,
    /// The prepared file.
    pub out: PathBuf,
    /// Its size, bytes.
    pub file_size: u64,
}

impl fmt::Display for PrepSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = &self.drops.total;
        writeln!(f, "IABP buoys read:     {}", self.buoys_read)?;
        writeln!(f, "rows read:           {}", t.rows_read)?;
        writeln!(f, "rows kept:           {}", t.rows_kept)?;
        writeln!(f, "rows dropped:        {}", t.dropped())?;
        for (name, n) in t.by_reason() {
            let note = if name == "bp_implausible" {
                " (BP set to empty, row kept)"
            } else {
                ""
            };
            writeln!(f, "  {name:<20} {n}{note}")?;
        }
        writeln!(
            f,
            "still days:          {} of {} buoy-days checked (< {STILL_DAY_KM} km)",
            self.days_still, self.days_checked
        )?;
        writeln!(f, "stationary buoys:    {}", self.stationary_buoys)?;
        writeln!(f, "on-land buoys:       {}", self.on_land_buoys)?;
        writeln!(
            f,
            "records written:     {} (00/12 UTC, {} buoys; {} south of {PREPARED_LAT_MIN}° N left out)",
            self.records_written, self.buoys_with_records, self.records_south
        )?;
        write!(
            f,
            "prepared file:       {} ({:.2} MB)",
            self.out.display(),
            self.file_size as f64 / 1.0e6
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Time

/// UTC time of a fractional day of year: DOY 1.0 is 1 January 00:00 of `year`. Rounded to the
/// nearest second. `None` unless 1 ≤ DOY < days in the year + 1.
pub fn doy_to_time(year: i32, doy: f64) -> Option<NaiveDateTime> {
    let jan1 = NaiveDate::from_ymd_opt(year, 1, 1)?;
    let days = NaiveDate::from_ymd_opt(year, 12, 31)?.ordinal() as f64;
    if !(doy >= 1.0 && doy < days + 1.0) {
        return None;
    }
    let secs = ((doy - 1.0) * 86_400.0).round() as i64;
    jan1.and_hms_opt(0, 0, 0)?
        .checked_add_signed(TimeDelta::try_seconds(secs)?)
}

fn unix(t: NaiveDateTime) -> i64 {
    t.and_utc().timestamp()
}

fn from_unix(s: i64) -> Option<NaiveDateTime> {
    DateTime::from_timestamp(s, 0).map(|d| d.naive_utc())
}

/// Longitude in [−180, 180).
fn normalize_lon(lon: f64) -> f64 {
    let l = (lon + 180.0).rem_euclid(360.0) - 180.0;
    if l >= 180.0 { l - 360.0 } else { l }
}

// ---------------------------------------------------------------------------------------------
// Reading raw files

/// A numeric token: `Ok(None)` when empty or `-999`, `Err(())` when not a finite number.
fn number(tok: &str) -> std::result::Result<Option<f64>, ()> {
    if tok.is_empty() {
        return Ok(None);
    }
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok((v != MISSING).then_some(v)),
        _ => Err(()),
    }
}

/// Reads and validates one raw IABP buoy file (see the module docs). The flags are left
/// `false`; see [`set_flags`].
pub fn read_buoy_file(path: &Path) -> Result<BuoyTrack> {
    let text = crate::base::limits::read_text_input(path, "IABP buoy file")?;
    parse_buoy_text(&text, path)
}

fn parse_buoy_text(text: &str, path: &Path) -> Result<BuoyTrack> {
    let file = path.display();
    let names: Vec<&str> = RAW_HEADER.split(',').collect();
    // Trailing blank lines (the final newline) are not rows; blank lines inside are errors.
    let body = text.trim_end_matches(['\n', '\r', ' ', '\t']);
    let all: Vec<&str> = body.split('\n').collect();
    let n_lines = all.len();
    let header = all[0].trim_start_matches('\u{feff}').trim_end();
    if header.is_empty() {
        bail!("{file} line 1: empty file (expected the header `{RAW_HEADER}`)");
    }
    if header != RAW_HEADER {
        bail!("{file} line 1: wrong header `{header}`, expected `{RAW_HEADER}`");
    }
    let mut counts = DropCounts::default();
    let mut fixes: Vec<BuoyFix> = Vec::with_capacity(n_lines);
    let mut id: Option<String> = None;
    let mut last: Option<NaiveDateTime> = None;
    let mut toks: Vec<&str> = Vec::with_capacity(col::COUNT);
    for (i, raw) in all.iter().enumerate().skip(1) {
        let lineno = i + 1;
        let is_last = lineno == n_lines;
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        if line.trim().is_empty() {
            bail!("{file} line {lineno}: empty line");
        }
        toks.clear();
        toks.extend(line.split(',').map(str::trim));
        if toks.len() != col::COUNT {
            let hint = if toks.len() < col::COUNT && is_last {
                " (truncated last line?)"
            } else {
                ""
            };
            bail!(
                "{file} line {lineno}: expected {} columns, found {}{hint}",
                col::COUNT,
                toks.len()
            );
        }
        counts.rows_read += 1;
        let buoy = toks[col::ID];
        if buoy.is_empty() {
            bail!("{file} line {lineno}, column 1 (BuoyID): empty buoy id");
        }
        match &id {
            None => id = Some(buoy.to_string()),
            Some(prev) if prev != buoy => {
                bail!(
                    "{file} line {lineno}, column 1 (BuoyID): buoy id changes from {prev} to {buoy}"
                )
            }
            Some(_) => {}
        }
        let mut v = [None; col::COUNT];
        for c in 1..col::COUNT {
            v[c] = number(toks[c]).map_err(|()| {
                anyhow!(
                    "{file} line {lineno}, column {} ({}): not a number: `{}`",
                    c + 1,
                    names[c],
                    toks[c]
                )
            })?;
        }
        let _ = (v[col::HOUR], v[col::MIN]); // validated as numbers, not used
        let (Some(year), Some(doy), Some(lat), Some(lon), Some(ibp)) = (
            v[col::YEAR],
            v[col::DOY],
            v[col::LAT],
            v[col::LON],
            v[col::IBP],
        ) else {
            counts.missing_value += 1;
            continue;
        };
        if !(-90.0..=90.0).contains(&lat) {
            counts.lat_out_of_range += 1;
            continue;
        }
        if !(-180.0..=360.0).contains(&lon) {
            counts.lon_out_of_range += 1;
            continue;
        }
        let time = if year.fract() == 0.0 && (1900.0..=2200.0).contains(&year) {
            doy_to_time(year as i32, doy)
        } else {
            None
        };
        let Some(time) = time else {
            counts.time_out_of_range += 1;
            continue;
        };
        if last.is_some_and(|t| time <= t) {
            counts.time_not_increasing += 1;
            continue;
        }
        last = Some(time);
        let mut bp = v[col::BP];
        if bp.is_some_and(|p| !(BP_RANGE.0..=BP_RANGE.1).contains(&p)) {
            bp = None;
            counts.bp_implausible += 1;
        }
        fixes.push(BuoyFix {
            time,
            pos_time: v[col::POS_DOY].and_then(|d| doy_to_time(year as i32, d)),
            lat,
            lon: normalize_lon(lon),
            bp,
            ts: v[col::TS],
            ta: v[col::TA],
            iice_c: v[col::IICE_C],
            ibp,
            its: v[col::ITS],
            ita_2m: v[col::ITA_2M],
            iwind_e: v[col::IWIND_E],
            iwind_n: v[col::IWIND_N],
        });
    }
    counts.rows_kept = fixes.len();
    let id = match id {
        Some(id) => id,
        None => path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    };
    Ok(BuoyTrack {
        id,
        source: path.to_path_buf(),
        fixes,
        counts,
        stationary: false,
        on_land: false,
    })
}

/// The files named by `inputs`: each a file, or a directory whose `*.csv` files (sorted by
/// name) are taken.
fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        let meta = fs::metadata(input)
            .with_context(|| format!("IABP input {} does not exist", input.display()))?;
        if meta.is_dir() {
            let mut found: Vec<PathBuf> = fs::read_dir(input)
                .with_context(|| format!("cannot list directory {}", input.display()))?
                .map(|e| e.map(|e| e.path()))
                .collect::<std::io::Result<_>>()
                .with_context(|| format!("cannot list directory {}", input.display()))?;
            found.retain(|p| {
                p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"))
            });
            found.sort();
            if found.is_empty() {
                bail!(
                    "IABP input directory {} has no *.csv files",
                    input.display()
                );
            }
            files.extend(found);
        } else {
            files.push(input.clone());
        }
    }
    if files.is_empty() {
        bail!("no IABP input files given");
    }
    Ok(files)
}

/// Reads every buoy file named by `inputs` (files, or directories whose `*.csv` files are read
/// in name order), in parallel. The first malformed file (in input order) is the error; two
/// files with the same buoy id are an error too.
pub fn read_buoys(inputs: &[PathBuf]) -> Result<(Vec<BuoyTrack>, DropReport)> {
    let files = expand_inputs(inputs)?;
    let results: Vec<Result<BuoyTrack>> = files.par_iter().map(|p| read_buoy_file(p)).collect();
    let mut tracks = Vec::with_capacity(results.len());
    let mut report = DropReport::default();
    let mut seen: HashMap<String, PathBuf> = HashMap::new();
    for r in results {
        let track = r?;
        if let Some(other) = seen.insert(track.id.clone(), track.source.clone()) {
            bail!(
                "buoy id {} appears in both {} and {}",
                track.id,
                other.display(),
                track.source.display()
            );
        }
        let name = track
            .source
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| track.source.display().to_string());
        report.push(name, track.counts);
        tracks.push(track);
    }
    Ok((tracks, report))
}

// ---------------------------------------------------------------------------------------------
// Resampling

fn lerp(a: f64, b: f64, w: f64) -> f64 {
    a + (b - a) * w
}

fn lerp_opt(a: Option<f64>, b: Option<f64>, w: f64) -> Option<f64> {
    Some(lerp(a?, b?, w))
}

fn record_of(track: &BuoyTrack, time: NaiveDateTime, f: &BuoyFix) -> BuoyRecord {
    BuoyRecord {
        id: track.id.clone(),
        time,
        lat: f.lat,
        lon: f.lon,
        bp: f.bp,
        ibp: f.ibp,
        iwind_e: f.iwind_e,
        iwind_n: f.iwind_n,
        ita_2m: f.ita_2m,
        iice_c: f.iice_c,
        stationary: track.stationary,
        on_land: track.on_land,
    }
}

/// Resamples a track to every 00 and 12 UTC between its first and last fix (see the module
/// docs). A time gets a record when a fix falls exactly on it, or when the fixes bracketing it
/// are at most `max_gap_h` hours apart; the record carries the track's flags.
pub fn resample_12h(track: &BuoyTrack, max_gap_h: f64) -> Vec<BuoyRecord> {
    let fixes = &track.fixes;
    let (Some(first), Some(last)) = (fixes.first(), fixes.last()) else {
        return Vec::new();
    };
    let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
    let max_gap_s = max_gap_h * 3600.0;
    let (t_first, t_last) = (unix(first.time), unix(last.time));
    let mut target = t_first.div_euclid(STEP_S) * STEP_S;
    if target < t_first {
        target += STEP_S;
    }
    let mut out = Vec::new();
    let mut i = 0; // fixes[i].time <= target
    while target <= t_last {
        while i + 1 < fixes.len() && unix(fixes[i + 1].time) <= target {
            i += 1;
        }
        let Some(time) = from_unix(target) else {
            break;
        };
        let a = &fixes[i];
        let ta = unix(a.time);
        if ta == target {
            out.push(record_of(track, time, a));
        } else if let Some(b) = fixes.get(i + 1) {
            let tb = unix(b.time);
            if (tb - ta) as f64 <= max_gap_s {
                let w = (target - ta) as f64 / (tb - ta) as f64;
                let (xa, ya) = proj.to_xy(a.lat, a.lon);
                let (xb, yb) = proj.to_xy(b.lat, b.lon);
                let (lat, lon) = proj.to_latlon(lerp(xa, xb, w), lerp(ya, yb, w));
                out.push(BuoyRecord {
                    id: track.id.clone(),
                    time,
                    lat,
                    lon,
                    bp: lerp_opt(a.bp, b.bp, w),
                    ibp: lerp(a.ibp, b.ibp, w),
                    iwind_e: lerp_opt(a.iwind_e, b.iwind_e, w),
                    iwind_n: lerp_opt(a.iwind_n, b.iwind_n, w),
                    ita_2m: lerp_opt(a.ita_2m, b.ita_2m, w),
                    iice_c: lerp_opt(a.iice_c, b.iice_c, w),
                    stationary: track.stationary,
                    on_land: track.on_land,
                });
            }
        }
        target += STEP_S;
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Flags

/// Great-circle distance between two (lat, lon) points, km.
fn distance_km(lat1: f64, lon1: f64, lat2: f64, lon2: f64) -> f64 {
    let (p1, p2) = (lat1.to_radians(), lat2.to_radians());
    let dp = p2 - p1;
    let dl = (lon2 - lon1).to_radians();
    let h = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
    2.0 * EARTH_RADIUS_KM * h.sqrt().min(1.0).asin()
}

/// Stillness of a track: (days checked, still days). A UTC day is checked when its fixes span
/// at least 12 h, and still when every fix is within [`STILL_DAY_KM`] of the day's first fix.
pub fn still_days(track: &BuoyTrack) -> (usize, usize) {
    let (mut checked, mut still) = (0, 0);
    let fixes = &track.fixes;
    let mut start = 0;
    while start < fixes.len() {
        let day = fixes[start].time.date();
        let mut end = start + 1;
        while end < fixes.len() && fixes[end].time.date() == day {
            end += 1;
        }
        let group = &fixes[start..end];
        let span = group[group.len() - 1].time - group[0].time;
        if span >= TimeDelta::hours(12) {
            checked += 1;
            let f0 = &group[0];
            if group
                .iter()
                .all(|f| distance_km(f0.lat, f0.lon, f.lat, f.lon) < STILL_DAY_KM)
            {
                still += 1;
            }
        }
        start = end;
    }
    (checked, still)
}

/// Land polygons projected to the EPSG:3413 plane, for point-on-land tests.
#[derive(Debug, Clone)]
pub struct LandMask {
    proj: Projection,
    rings: Vec<Vec<[f64; 2]>>,
    bbox: Vec<[f64; 4]>,
}

impl LandMask {
    /// Projects the land rings of `coast` (even–odd rule over all rings).
    pub fn from_coastline(coast: &Coastline) -> LandMask {
        let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
        let rings: Vec<Vec<[f64; 2]>> = coast.land.iter().map(|r| proj.lonlat_to_xy(r)).collect();
        let bbox = rings
            .iter()
            .map(|r| {
                r.iter().fold(
                    [
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                    ],
                    |b, p| {
                        [
                            b[0].min(p[0]),
                            b[1].max(p[0]),
                            b[2].min(p[1]),
                            b[3].max(p[1]),
                        ]
                    },
                )
            })
            .collect();
        LandMask { proj, rings, bbox }
    }

    /// The committed Natural Earth 1:110m coastline (`builtin:ne110m`, 55–90° N).
    pub fn builtin() -> Result<LandMask> {
        Ok(LandMask::from_coastline(&load_coastline("builtin:ne110m")?))
    }

    /// Whether the plane point (x, y) is on land. The point is nudged by ~0.1 mm so that it
    /// never sits exactly on an edge two rings share (the antimeridian cut).
    pub fn is_land_xy(&self, x: f64, y: f64) -> bool {
        let (x, y) = (x + 1.234e-4, y + 0.987e-4);
        let mut inside = false;
        for (r, b) in self.rings.iter().zip(&self.bbox) {
            if x >= b[0] && x <= b[1] && y >= b[2] && y <= b[3] && in_ring(r, x, y) {
                inside = !inside;
            }
        }
        inside
    }

    /// Whether (lat, lon) is on land.
    pub fn is_land(&self, lat: f64, lon: f64) -> bool {
        let (x, y) = self.proj.to_xy(lat, lon);
        self.is_land_xy(x, y)
    }
}

/// Median position of a track, (lat, lon): the component-wise median of its fixes in the
/// EPSG:3413 plane, mapped back. `None` for a track without fixes.
pub fn median_position(track: &BuoyTrack) -> Option<(f64, f64)> {
    let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
    let (mut xs, mut ys): (Vec<f64>, Vec<f64>) =
        track.fixes.iter().map(|f| proj.to_xy(f.lat, f.lon)).unzip();
    let median = crate::base::numeric::median;
    Some(proj.to_latlon(median(&mut xs)?, median(&mut ys)?))
}

/// Sets the track's `stationary` and `on_land` flags (see the module docs); returns the
/// stillness counts (days checked, still days).
pub fn set_flags(track: &mut BuoyTrack, land: &LandMask) -> (usize, usize) {
    let (checked, still) = still_days(track);
    track.stationary = checked > 0 && 2 * still > checked;
    track.on_land = median_position(track).is_some_and(|(lat, lon)| land.is_land(lat, lon));
    (checked, still)
}

// ---------------------------------------------------------------------------------------------
// Prepared file

/// Appends `,` and `v` with `decimals` decimals (no `-0.0`), or just `,` for `None`.
fn push_num(s: &mut String, v: Option<f64>, decimals: usize) {
    s.push(',');
    if let Some(v) = v {
        let start = s.len();
        let _ = write!(s, "{v:.decimals$}");
        if s[start..].starts_with('-') && s[start + 1..].bytes().all(|b| b == b'0' || b == b'.') {
            s.remove(start);
        }
    }
}

/// Writes the prepared CSV (see the module docs) atomically.
pub fn write_prepared(records: &[BuoyRecord], path: &Path) -> Result<()> {
    let mut s = String::with_capacity(64 + records.len() * 96);
    s.push_str(PREPARED_HEADER);
    s.push('\n');
    for r in records {
        let _ = write!(s, "{},{}", r.id, r.time.format(TIME_FORMAT));
        push_num(&mut s, Some(r.lat), 5);
        push_num(&mut s, Some(r.lon), 5);
        push_num(&mut s, r.bp, 1);
        push_num(&mut s, Some(r.ibp), 1);
        for v in [r.iwind_e, r.iwind_n, r.ita_2m] {
            push_num(&mut s, v, 1);
        }
        push_num(&mut s, r.iice_c, 2);
        let _ = writeln!(s, ",{},{}", u8::from(r.stationary), u8::from(r.on_land));
    }
    write_atomic(path, s.as_bytes())
}

struct Prepared {
    tracks: Vec<BuoyTrack>,
    drops: DropReport,
    days: Vec<(usize, usize)>,
    records: Vec<BuoyRecord>,
    made: usize,
}

/// Read, flag and resample raw buoy files: the records `sphice prep iabp` writes.
fn prepare(inputs: &[PathBuf]) -> Result<Prepared> {
    let (mut tracks, drops) = read_buoys(inputs)?;
    let land = LandMask::builtin()?;
    let days: Vec<(usize, usize)> = tracks.par_iter_mut().map(|t| set_flags(t, &land)).collect();
    let per_buoy: Vec<Vec<BuoyRecord>> = tracks
        .par_iter()
        .map(|t| resample_12h(t, DEFAULT_MAX_GAP_H))
        .collect();
    let mut records: Vec<BuoyRecord> = per_buoy.into_iter().flatten().collect();
    let made = records.len();
    records.retain(|r| r.lat >= PREPARED_LAT_MIN);
    Ok(Prepared {
        tracks,
        drops,
        days,
        records,
        made,
    })
}

/// The 12-hourly records of raw IABP files (a directory or a list), as `sphice prep iabp`
/// makes them, with the rows dropped per reason.
pub fn records_from_raw(inputs: &[PathBuf]) -> Result<(Vec<BuoyRecord>, DropReport)> {
    let p = prepare(inputs)?;
    Ok((p.records, p.drops))
}

/// Buoy records from a prepared file (`sphice prep iabp`, or `builtin:iabp-2024h1`) or from raw
/// IABP files: a single file that starts with the prepared header is prepared.
pub fn load_records(inputs: &[PathBuf]) -> Result<Vec<BuoyRecord>> {
    if let [one] = inputs {
        if one.as_os_str() == "builtin:iabp-2024h1" {
            return crate::forcing::load_buoys("builtin:iabp-2024h1");
        }
        if one.is_file() {
            let head = fs::read_to_string(one)
                .with_context(|| format!("cannot read {}", one.display()))?;
            if head.lines().next().map(str::trim_end) == Some(PREPARED_HEADER) {
                return parse_prepared(&head, &one.display().to_string());
            }
        }
    }
    Ok(records_from_raw(inputs)?.0)
}

/// Reads a prepared CSV written by [`write_prepared`]; errors name the file, the line and the
/// column.
pub fn read_prepared(path: &Path) -> Result<Vec<BuoyRecord>> {
    let text = crate::base::limits::read_text_input(path, "prepared buoy file")?;
    parse_prepared(&text, &path.display().to_string())
}

/// Parses the text of a prepared CSV; `file` names it in errors.
pub fn parse_prepared(text: &str, file: &str) -> Result<Vec<BuoyRecord>> {
    let names: Vec<&str> = PREPARED_HEADER.split(',').collect();
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim_end() == PREPARED_HEADER => {}
        Some((_, h)) if !h.trim().is_empty() => {
            bail!("{file} line 1: wrong header `{h}`, expected `{PREPARED_HEADER}`")
        }
        _ => bail!("{file} line 1: empty file (expected the header `{PREPARED_HEADER}`)"),
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        let lineno = i + 1;
        let toks: Vec<&str> = line.trim_end().split(',').collect();
        if toks.len() != names.len() {
            bail!(
                "{file} line {lineno}: expected {} columns, found {}",
                names.len(),
                toks.len()
            );
        }
        let err = |c: usize, what: &str| {
            anyhow!(
                "{file} line {lineno}, column {} ({}): {what}: `{}`",
                c + 1,
                names[c],
                toks[c]
            )
        };
        let opt = |c: usize| -> Result<Option<f64>> {
            if toks[c].is_empty() {
                return Ok(None);
            }
            match toks[c].parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(err(c, "not a number")),
            }
        };
        let req = |c: usize| -> Result<f64> { opt(c)?.ok_or_else(|| err(c, "missing value")) };
        let flag = |c: usize| -> Result<bool> {
            match toks[c] {
                "0" => Ok(false),
                "1" => Ok(true),
                _ => Err(err(c, "expected 0 or 1")),
            }
        };
        if toks[0].is_empty() {
            return Err(err(0, "empty buoy id"));
        }
        let time = NaiveDateTime::parse_from_str(toks[1], TIME_FORMAT)
            .map_err(|_| err(1, "expected a time YYYY-MM-DDTHH:MM:SSZ"))?;
        let lat = req(2)?;
        if !(-90.0..=90.0).contains(&lat) {
            return Err(err(2, "latitude out of range"));
        }
        let lon = req(3)?;
        if !(-180.0..=180.0).contains(&lon) {
            return Err(err(3, "longitude out of range"));
        }
        out.push(BuoyRecord {
            id: toks[0].to_string(),
            time,
            lat,
            lon,
            bp: opt(4)?,
            ibp: req(5)?,
            iwind_e: opt(6)?,
            iwind_n: opt(7)?,
            ita_2m: opt(8)?,
            iice_c: opt(9)?,
            stationary: flag(10)?,
            on_land: flag(11)?,
        });
    }
    Ok(out)
}

/// Reads, validates, flags and resamples the IABP files named by `inputs` (see [`read_buoys`])
/// and writes the records north of [`PREPARED_LAT_MIN`] to the prepared file `out` (see
/// [`write_prepared`]).
pub fn prep_iabp(inputs: &[PathBuf], out: &Path) -> Result<PrepSummary> {
    let Prepared {
        tracks,
        drops,
        days,
        records,
        made,
    } = prepare(inputs)?;
    write_prepared(&records, out)?;
    let file_size = fs::metadata(out)
        .with_context(|| format!("cannot stat {}", out.display()))?
        .len();
    let mut ids: Vec<&str> = records.iter().map(|r| r.id.as_str()).collect();
    ids.dedup();
    Ok(PrepSummary {
        buoys_read: tracks.len(),
        drops,
        buoys_with_records: ids.len(),
        stationary_buoys: tracks.iter().filter(|t| t.stationary).count(),
        on_land_buoys: tracks.iter().filter(|t| t.on_land).count(),
        days_checked: days.iter().map(|d| d.0).sum(),
        days_still: days.iter().map(|d| d.1).sum(),
        records_south: made - records.len(),
        records_written: records.len(),
        out: out.to_path_buf(),
        file_size,
    })
}

#[cfg(test)]
mod tests {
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
        // the same buoy twice is an error
        let msg = format!(
            "{:#}",
            read_buoys(&[dir.clone(), dir.join("a.csv")]).unwrap_err()
        );
        assert!(msg.contains("buoy id 1 appears in both"), "{msg}");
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
}
