//! Reading and validating the raw IABP Level-1 files: one CSV per buoy (see the module docs of
//! [`crate::io::iabp`] for the rules), the rows dropped per reason, directories and file lists.

use std::collections::HashMap;
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use chrono::{Datelike, NaiveDate, NaiveDateTime, TimeDelta};
use rayon::prelude::*;

/// The exact header of a raw IABP Level-1 buoy file.
pub const RAW_HEADER: &str = "BuoyID,Year,Hour,Min,DOY,POS_DOY,Lat,Lon,BP,Ts,Ta,iIceC,iBP,iTs,\
                              iTa_2m,iWindE_0Layer,iWindN_0Layer";

/// The missing-value marker of the raw files.
pub const MISSING: f64 = -999.0;

/// Plausible buoy sea-level pressure, hPa: BP outside this range is treated as missing.
pub const BP_RANGE: (f64, f64) = (940.0, 1080.0);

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
    /// Files whose buoy was already read from another file, and merged into it in time.
    pub merged_files: usize,
    /// Fixes dropped in those merges as repeats (the same time and position in two files).
    pub repeats: usize,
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
        )?;
        if self.merged_files > 0 {
            writeln!(
                f,
                "({} files continue a buoy of another file, merged in time; {} repeated fixes dropped)",
                self.merged_files, self.repeats
            )?;
        }
        Ok(())
    }
}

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

/// Longitude in [−180, 180).
pub(super) fn normalize_lon(lon: f64) -> f64 {
    let l = (lon + 180.0).rem_euclid(360.0) - 180.0;
    if l >= 180.0 { l - 360.0 } else { l }
}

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
/// in name order), in parallel. The first malformed file (in input order) is the error. A buoy
/// in several files (two periods of the same programme, or overlapping downloads) is merged in
/// time: a fix at the same time and position as one already read is a repeat, dropped and
/// counted (`DropReport::repeats`); two different positions at one time are an error that
/// names both files and the time.
pub fn read_buoys(inputs: &[PathBuf]) -> Result<(Vec<BuoyTrack>, DropReport)> {
    let files = expand_inputs(inputs)?;
    let results: Vec<Result<BuoyTrack>> = files.par_iter().map(|p| read_buoy_file(p)).collect();
    let mut tracks: Vec<BuoyTrack> = Vec::with_capacity(results.len());
    // per track, the file each fix came from (for a conflict's message)
    let mut origins: Vec<Vec<usize>> = Vec::with_capacity(results.len());
    let mut report = DropReport::default();
    let mut seen: HashMap<String, usize> = HashMap::new();
    for (file, r) in results.into_iter().enumerate() {
        let track = r?;
        let name = track
            .source
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| track.source.display().to_string());
        report.push(name, track.counts);
        match seen.get(&track.id) {
            Some(&k) => {
                let repeats = merge_track(&mut tracks[k], &mut origins[k], track, file, &files)?;
                report.repeats += repeats;
                report.merged_files += 1;
            }
            None => {
                seen.insert(track.id.clone(), tracks.len());
                origins.push(vec![file; track.fixes.len()]);
                tracks.push(track);
            }
        }
    }
    Ok((tracks, report))
}

/// Merges `b`, read from `files[file]`, into `a` (the same buoy, its fixes from the files
/// `origin`) in time; the number of repeated fixes dropped.
fn merge_track(
    a: &mut BuoyTrack,
    origin: &mut Vec<usize>,
    b: BuoyTrack,
    file: usize,
    files: &[PathBuf],
) -> Result<usize> {
    let fa = std::mem::take(&mut a.fixes);
    let oa = std::mem::take(origin);
    let n = fa.len() + b.fixes.len();
    let (mut fixes, mut from) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut repeats = 0;
    let mut ia = fa.into_iter().zip(oa).peekable();
    let mut ib = b.fixes.into_iter().peekable();
    loop {
        let take_a = match (ia.peek(), ib.peek()) {
            (None, None) => break,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (Some((x, o)), Some(y)) if x.time == y.time => {
                if x.lat != y.lat || x.lon != y.lon {
                    bail!(
                        "buoy id {} has two positions at {} UTC: ({}°N, {}°E) in {} and ({}°N, {}°E) in {}",
                        a.id,
                        x.time.format("%Y-%m-%d %H:%M:%S"),
                        x.lat,
                        x.lon,
                        files[*o].display(),
                        y.lat,
                        y.lon,
                        files[file].display()
                    );
                }
                repeats += 1;
                ib.next();
                true
            }
            (Some((x, _)), Some(y)) => x.time < y.time,
        };
        if take_a {
            let (x, o) = ia.next().expect("peeked");
            fixes.push(x);
            from.push(o);
        } else {
            fixes.push(ib.next().expect("peeked"));
            from.push(file);
        }
    }
    a.fixes = fixes;
    *origin = from;
    a.counts.add(&b.counts);
    a.counts.rows_kept -= repeats;
    Ok(repeats)
}
