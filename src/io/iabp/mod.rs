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
//!
//! # Layout
//!
//! [`raw`] reads and validates the raw files, [`resample`] makes the 12-hourly records,
//! [`flags`] sets the stationary and on-land flags, [`prepared`] writes and reads the prepared
//! file, [`prep`] is the pipeline of `sphice prep iabp`, and this file holds the record type and
//! the one loader every part of the model reads buoys with, [`read_records`].

use std::path::PathBuf;

use anyhow::{Context, Result};

pub mod flags;
pub mod prep;
pub mod prepared;
pub mod raw;
pub mod record;
pub mod resample;
#[cfg(test)]
mod tests;

pub use flags::{LandMask, STILL_DAY_KM, median_position, set_flags, still_days};
pub use prep::{PREPARED_LAT_MIN, PrepSummary, prep_iabp, read_raw_records};
pub use prepared::{PREPARED_HEADER, parse_prepared, read_prepared, write_prepared};
pub use raw::{
    BP_RANGE, BuoyFix, BuoyTrack, DropCounts, DropReport, MISSING, RAW_HEADER, doy_to_time,
    read_buoy_file, read_buoys,
};
pub use record::BuoyRecord;
pub use resample::{DEFAULT_MAX_GAP_H, resample_12h};

/// The name of the committed records of January–June 2024 in a configuration or on the
/// command line.
pub const BUILTIN_IABP_2024H1_NAME: &str = "builtin:iabp-2024h1";

/// The committed 12-hourly records of January–June 2024 (`sphice prep iabp`), a prepared file.
pub const BUILTIN_IABP_2024H1: &str = include_str!("../../../assets/iabp_2024h1.csv");

/// Buoy records from any source, the one loader of the model: `builtin:iabp-2024h1` (the
/// committed records), a prepared file (`sphice prep iabp`: a single file that starts with
/// [`PREPARED_HEADER`]), or raw IABP files and directories, which are read, flagged and
/// resampled as `sphice prep iabp` does ([`read_raw_records`]).
pub fn read_records(inputs: &[PathBuf]) -> Result<Vec<BuoyRecord>> {
    if let [one] = inputs {
        if one.as_os_str() == BUILTIN_IABP_2024H1_NAME {
            return parse_prepared(BUILTIN_IABP_2024H1, BUILTIN_IABP_2024H1_NAME);
        }
        if one.is_file() {
            let text = crate::base::limits::read_text_input(one, "buoy file")?;
            if text.lines().next().map(str::trim_end) == Some(PREPARED_HEADER) {
                return parse_prepared(&text, &one.display().to_string());
            }
        }
    }
    Ok(read_raw_records(inputs)?.0)
}

/// The records a configuration key names ([`read_records`] of its `;`-separated paths, or
/// `builtin:iabp-2024h1`); errors name the key and its value.
pub fn read_records_of_key(spec: &str, key: &str) -> Result<Vec<BuoyRecord>> {
    let paths: Vec<PathBuf> = spec
        .split(';')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(PathBuf::from)
        .collect();
    anyhow::ensure!(
        !paths.is_empty(),
        "config key `{key}` is empty: give builtin:iabp-2024h1, a prepared buoy file or IABP files"
    );
    read_records(&paths).with_context(|| format!("config key `{key}` = {spec}"))
}
