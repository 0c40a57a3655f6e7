//! The pipeline of `sphice prep iabp`: read, flag and resample raw files, then write the prepared
//! file and summarise what was kept and dropped.

use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

use super::flags::{LandMask, STILL_DAY_KM, set_flags};
use super::prepared::write_prepared;
use super::raw::{BuoyTrack, DropReport, read_buoys};
use super::record::BuoyRecord;
use super::resample::{DEFAULT_MAX_GAP_H, resample_12h};
use anyhow::{Context, Result};
use rayon::prelude::*;

/// [`prep_iabp`] writes only records at or north of this latitude, degrees (the model domain
/// lies north of 65.5° N; the cut keeps the prepared file under 4 MB).
pub const PREPARED_LAT_MIN: f64 = 65.0;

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
pub fn read_raw_records(inputs: &[PathBuf]) -> Result<(Vec<BuoyRecord>, DropReport)> {
    let p = prepare(inputs)?;
    Ok((p.records, p.drops))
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
