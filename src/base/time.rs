//! Model time: the length of a model day and the ISO 8601 text form of times (UTC, no zone),
//! as the configuration's `time.start`/`time.end` and every output write them.

use anyhow::{Result, bail};
use chrono::NaiveDateTime;

/// Seconds in a model day.
pub const DAY_S: f64 = 86_400.0;

/// Parse an ISO date (`2024-01-01`) or datetime (`2024-01-01T06:00:00`, optional `Z`).
pub fn parse_time(s: &str) -> Result<NaiveDateTime> {
    let t = s.trim().trim_end_matches('Z');
    if let Ok(d) = chrono::NaiveDate::parse_from_str(t, "%Y-%m-%d") {
        return Ok(d.and_hms_opt(0, 0, 0).expect("midnight exists"));
    }
    for fmt in ["%Y-%m-%dT%H:%M:%S", "%Y-%m-%dT%H:%M", "%Y-%m-%d %H:%M:%S"] {
        if let Ok(dt) = NaiveDateTime::parse_from_str(t, fmt) {
            return Ok(dt);
        }
    }
    bail!("`{s}` is not an ISO date (YYYY-MM-DD) or datetime (YYYY-MM-DDTHH:MM:SS)")
}

/// Format a time as ISO 8601 without time zone (UTC implied).
pub fn format_time(t: NaiveDateTime) -> String {
    t.format("%Y-%m-%dT%H:%M:%S").to_string()
}
