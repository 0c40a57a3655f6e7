//! The prepared file: the compact CSV of 12-hourly records that `sphice prep iabp` writes and the
//! model reads.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Result, anyhow, bail};
use chrono::NaiveDateTime;

use super::record::BuoyRecord;
use crate::io::write_atomic;

/// The header of the prepared (resampled) file.
pub const PREPARED_HEADER: &str =
    "id,time,lat,lon,bp,ibp,iwind_e,iwind_n,ita_2m,iice_c,stationary,on_land";

/// Format of times in the prepared file.
const TIME_FORMAT: &str = "%Y-%m-%dT%H:%M:%SZ";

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
