//! The 12-hourly buoy record: one row of the prepared file, what validation, forcing and
//! assimilation read.

use chrono::NaiveDateTime;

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
