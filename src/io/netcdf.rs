//! Reading gridded fields on regular latitude–longitude grids from NetCDF-3 (classic, 64-bit
//! offset, CDF-5) and NetCDF-4 (HDF5) files, with the pure-Rust `netcdf-reader` crate.
//!
//! The variable's dimensions name its coordinates, as the CF conventions have it: a dimension's
//! coordinate variable is latitude when its `units` are `degrees_north`, longitude when
//! `degrees_east`, and time when they read `UNIT since DATE` (names such as `lat`, `latitude`,
//! `time` are accepted when units are missing). Values are unpacked (`scale_factor`,
//! `add_offset`), masked (`_FillValue`, `missing_value`, `valid_*`) to NaN, and converted to SI
//! units from the variable's `units` attribute. Every error names the file and the variable.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use chrono::NaiveDateTime;
use netcdf_reader::{NcFile, NcSliceInfo, NcSliceInfoElem, NcVariable};

/// What a variable measures, which fixes the units it may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Pressure, converted to Pa (`Pa`, `hPa`, `mbar`, `kPa`).
    Pressure,
    /// Speed, converted to m/s (`m s**-1`, `m/s`, `cm/s`, `knots`).
    Speed,
    /// A fraction, converted to 0–1 (`1`, `(0 - 1)`, `%`).
    Fraction,
    /// A temperature, converted to °C (`K`, `degC`, `°C`, `Celsius`).
    Temperature,
}

impl Quantity {
    fn expected(self) -> &'static str {
        match self {
            Quantity::Pressure => "Pa, hPa, mbar or kPa",
            Quantity::Speed => "m s**-1 (m/s), cm/s or knots",
            Quantity::Fraction => "1, (0 - 1) or %",
            Quantity::Temperature => "K, degC or Celsius",
        }
    }
}

/// The factor that converts a value in `units` to SI for `q` (°C for a temperature, after
/// [`offset`]), or `None` if the units are not those of `q`.
pub fn si_factor(units: &str, q: Quantity) -> Option<f64> {
    let u: String = units
        .to_lowercase()
        .chars()
        .filter(|c| !c.is_whitespace() && !matches!(c, '*' | '^' | '.' | '(' | ')'))
        .collect();
    match q {
        Quantity::Pressure => match u.as_str() {
            "pa" | "pascal" | "pascals" => Some(1.0),
            "hpa" | "mbar" | "mb" | "millibar" | "millibars" => Some(100.0),
            "kpa" => Some(1000.0),
            _ => None,
        },
        Quantity::Speed => match u.as_str() {
            "ms-1" | "m/s" | "meter/second" | "meters/second" | "metre/second"
            | "metres/second" | "metersecond-1" | "metresecond-1" | "meterspersecond" => Some(1.0),
            "cms-1" | "cm/s" => Some(0.01),
            "knot" | "knots" | "kt" | "kts" => Some(1852.0 / 3600.0),
            _ => None,
        },
        Quantity::Fraction => match u.as_str() {
            "" | "1" | "0-1" | "fraction" => Some(1.0),
            "%" | "percent" => Some(0.01),
            _ => None,
        },
        Quantity::Temperature => (offset(units, q).is_some()).then_some(1.0),
    }
}

/// What is added to a value in `units`, after [`si_factor`]: −273.15 for a temperature in
/// kelvin, 0 otherwise; `None` for a temperature in other units than K or °C.
pub fn offset(units: &str, q: Quantity) -> Option<f64> {
    if q != Quantity::Temperature {
        return Some(0.0);
    }
    match units.trim().to_lowercase().as_str() {
        "k" | "kelvin" | "kelvins" | "degk" | "deg_k" => Some(-273.15),
        "degc" | "deg_c" | "°c" | "c" | "celsius" | "degrees_celsius" | "degree_celsius" => {
            Some(0.0)
        }
        _ => None,
    }
}

/// Seconds per unit of a CF time unit.
fn time_unit_seconds(unit: &str) -> Option<f64> {
    Some(match unit.to_lowercase().as_str() {
        "s" | "sec" | "secs" | "second" | "seconds" => 1.0,
        "min" | "mins" | "minute" | "minutes" => 60.0,
        "h" | "hr" | "hrs" | "hour" | "hours" => 3600.0,
        "d" | "day" | "days" => 86400.0,
        _ => return None,
    })
}

/// Parse CF time units `UNIT since DATE[ TIME][ ZONE]` into (seconds per unit, epoch).
pub fn parse_cf_time_units(units: &str) -> Result<(f64, NaiveDateTime)> {
    let bad = || {
        anyhow!(
            "time units `{units}` are not of the CF form `UNIT since YYYY-MM-DD[ hh:mm:ss]` with UNIT seconds, minutes, hours or days"
        )
    };
    let (unit, rest) = units.split_once(" since ").ok_or_else(bad)?;
    let scale = time_unit_seconds(unit.trim()).ok_or_else(bad)?;
    let mut parts = rest.split_whitespace();
    let first = parts.next().ok_or_else(bad)?;
    // `2000-01-01T06:30:00Z`: the date and the time in one token
    let (date, time) = match first.split_once('T') {
        Some((d, t)) => (d, t),
        None => (first, parts.next().unwrap_or("0:0:0")),
    };
    let zone = parts.next();
    if let Some(z) = zone
        && !matches!(
            z,
            "Z" | "UTC" | "GMT" | "+00:00" | "+0000" | "00:00" | "0:00"
        )
    {
        bail!("time units `{units}`: only UTC epochs are supported, got zone `{z}`");
    }
    let time = time.trim_end_matches('Z');
    let d = chrono::NaiveDate::parse_from_str(date, "%Y-%m-%d").map_err(|_| bad())?;
    let mut hms = time.split(':');
    let mut field = |max: f64| -> Result<f64> {
        let v: f64 = hms.next().unwrap_or("0").parse().map_err(|_| bad())?;
        if !(0.0..max).contains(&v) {
            return Err(bad());
        }
        Ok(v)
    };
    let (h, m, s) = (field(24.0)?, field(60.0)?, field(61.0)?);
    let midnight = d.and_hms_opt(0, 0, 0).expect("midnight exists");
    let ms = ((h * 3600.0 + m * 60.0 + s) * 1000.0).round() as i64;
    Ok((scale, midnight + chrono::Duration::milliseconds(ms)))
}

/// Coordinate variable names that override the CF detection.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CoordNames {
    /// Time coordinate.
    pub time: Option<String>,
    /// Latitude coordinate.
    pub lat: Option<String>,
    /// Longitude coordinate.
    pub lon: Option<String>,
}

/// The role of one dimension of a data variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Axis {
    Time,
    Lat,
    Lon,
}

/// A NetCDF file holding variables on one regular latitude–longitude grid.
pub struct LatLonFile {
    path: PathBuf,
    file: NcFile,
    /// Record times (UTC), strictly increasing; empty when the variables have no time axis.
    pub times: Vec<NaiveDateTime>,
    /// Latitudes of the grid rows, degrees, as stored (ascending or descending).
    pub lat: Vec<f64>,
    /// Longitudes of the grid columns, degrees, as stored (increasing).
    pub lon: Vec<f64>,
    time_dim: Option<String>,
    lat_dim: String,
    lon_dim: String,
}

/// One record of a variable on the lat/lon grid, in SI units, NaN where missing.
#[derive(Debug, Clone)]
pub struct LatLonField {
    /// Latitudes of the rows, degrees.
    pub lat: Vec<f64>,
    /// Longitudes of the columns, degrees.
    pub lon: Vec<f64>,
    /// Values [row][column].
    pub values: Vec<f64>,
}

fn units_of(v: &NcVariable) -> Option<String> {
    v.attribute("units").and_then(|a| a.value.as_string())
}

impl LatLonFile {
    /// Open `path` and find the coordinates of the data variable `var`.
    pub fn open(path: &Path, var: &str, names: &CoordNames) -> Result<LatLonFile> {
        crate::base::limits::check_netcdf_size(path, "NetCDF file")?;
        let file = NcFile::open(path)
            .map_err(|e| anyhow!("{}: cannot open as NetCDF: {e}", path.display()))?;
        let here = || path.display().to_string();
        let v = Self::variable_in(&file, path, var)?.clone();
        let mut order = vec![];
        let (mut time_var, mut lat_var, mut lon_var) = (None, None, None);
        for dim in v.dimensions() {
            let name = dim.name.as_str();
            let axis = if names.time.as_deref() == Some(name) {
                Some(Axis::Time)
            } else if names.lat.as_deref() == Some(name) {
                Some(Axis::Lat)
            } else if names.lon.as_deref() == Some(name) {
                Some(Axis::Lon)
            } else {
                let units = file.variable(name).ok().and_then(units_of);
                let units = units.as_deref().unwrap_or("").trim().to_lowercase();
                let lname = name.to_lowercase();
                if units.contains(" since ") {
                    Some(Axis::Time)
                } else if matches!(
                    units.as_str(),
                    "degrees_north" | "degree_north" | "degrees_n" | "degree_n"
                ) {
                    Some(Axis::Lat)
                } else if matches!(
                    units.as_str(),
                    "degrees_east" | "degree_east" | "degrees_e" | "degree_e"
                ) {
                    Some(Axis::Lon)
                } else if matches!(lname.as_str(), "time" | "valid_time" | "t") {
                    Some(Axis::Time)
                } else if matches!(lname.as_str(), "lat" | "latitude") {
                    Some(Axis::Lat)
                } else if matches!(lname.as_str(), "lon" | "longitude") {
                    Some(Axis::Lon)
                } else if dim.size == 1 {
                    None // a singleton level or ensemble axis
                } else {
                    bail!(
                        "{}: variable `{var}` has dimension `{name}` (size {}) that is not time, latitude or longitude; name the coordinates with time_var, lat_var, lon_var",
                        here(),
                        dim.size
                    );
                }
            };
            match axis {
                Some(Axis::Time) => time_var = Some(name.to_string()),
                Some(Axis::Lat) => lat_var = Some(name.to_string()),
                Some(Axis::Lon) => lon_var = Some(name.to_string()),
                None => {}
            }
            if let Some(a) = axis {
                if order.contains(&a) {
                    bail!("{}: variable `{var}` has two {a:?} dimensions", here());
                }
                order.push(a);
            }
        }
        let (Some(lat_var), Some(lon_var)) = (lat_var, lon_var) else {
            bail!(
                "{}: variable `{var}` has dimensions {:?}; expected latitude and longitude (and time)",
                here(),
                v.dimensions().iter().map(|d| &d.name).collect::<Vec<_>>()
            );
        };
        let coord = |name: &str| -> Result<Vec<f64>> {
            if let Ok(cv) = file.variable(name) {
                let shape: Vec<u64> = cv.dimensions().iter().map(|d| d.size).collect();
                crate::base::limits::check_values(
                    &shape,
                    &format!("{}: coordinate `{name}`", here()),
                )?;
            }
            let c = file.read_variable_as_f64(name).map_err(|e| {
                anyhow!(
                    "{}: coordinate variable `{name}` cannot be read: {e}",
                    here()
                )
            })?;
            let c: Vec<f64> = c.iter().copied().collect();
            if let Some(bad) = c.iter().find(|x| !x.is_finite()) {
                bail!("{}: coordinate `{name}` holds {bad}", here());
            }
            Ok(c)
        };
        let lat = coord(&lat_var)?;
        let lon = coord(&lon_var)?;
        let monotone = |c: &[f64], up_only: bool| {
            c.windows(2).all(|w| w[1] > w[0]) || (!up_only && c.windows(2).all(|w| w[1] < w[0]))
        };
        if lat.len() < 2 || !monotone(&lat, false) {
            bail!(
                "{}: latitude `{lat_var}` must hold at least 2 strictly monotone values",
                here()
            );
        }
        if let Some(l) = lat.iter().find(|l| l.abs() > 90.0) {
            bail!("{}: latitude `{lat_var}` holds {l}, beyond ±90°", here());
        }
        if lon.len() < 2 || !monotone(&lon, true) {
            bail!(
                "{}: longitude `{lon_var}` must hold at least 2 strictly increasing values",
                here()
            );
        }
        let times = match &time_var {
            None => vec![],
            Some(tv) => {
                let t = file.variable(tv).map_err(|_| {
                    anyhow!(
                        "{}: dimension `{tv}` of `{var}` has no coordinate variable with the times",
                        here()
                    )
                })?;
                let units = units_of(t)
                    .ok_or_else(|| anyhow!("{}: time `{tv}` has no `units` attribute", here()))?;
                let cal = t
                    .attribute("calendar")
                    .and_then(|a| a.value.as_string())
                    .unwrap_or_else(|| "standard".into());
                if !matches!(
                    cal.to_lowercase().as_str(),
                    "standard" | "gregorian" | "proleptic_gregorian"
                ) {
                    bail!(
                        "{}: time `{tv}` has calendar `{cal}`; only the standard (Gregorian) calendar is supported",
                        here()
                    );
                }
                let (scale, epoch) =
                    parse_cf_time_units(&units).with_context(|| format!("{}: `{tv}`", here()))?;
                let vals = coord(tv)?;
                let times: Vec<NaiveDateTime> = vals
                    .iter()
                    .enumerate()
                    .map(|(k, v)| {
                        let ms = (v * scale * 1000.0).round();
                        (ms.abs() < 1e17)
                            .then(|| chrono::Duration::try_milliseconds(ms as i64))
                            .flatten()
                            .and_then(|d| epoch.checked_add_signed(d))
                            .with_context(|| {
                                format!(
                                    "{}: time `{tv}` value {v} at record {k} is not a representable date",
                                    here()
                                )
                            })
                    })
                    .collect::<Result<_>>()?;
                if let Some(k) = (1..times.len()).find(|&k| times[k] <= times[k - 1]) {
                    bail!(
                        "{}: time `{tv}` is not strictly increasing at record {k} ({} after {})",
                        here(),
                        crate::base::time::format_time(times[k]),
                        crate::base::time::format_time(times[k - 1])
                    );
                }
                times
            }
        };
        Ok(LatLonFile {
            path: path.to_path_buf(),
            file,
            times,
            lat,
            lon,
            time_dim: time_var,
            lat_dim: lat_var,
            lon_dim: lon_var,
        })
    }

    fn variable_in<'a>(file: &'a NcFile, path: &Path, var: &str) -> Result<&'a NcVariable> {
        file.variable(var).map_err(|_| {
            let names: Vec<String> = file
                .variables()
                .map(|vs| vs.iter().map(|v| v.name().to_string()).collect())
                .unwrap_or_default();
            anyhow!(
                "{}: no variable `{var}`; the file has {}",
                path.display(),
                names.join(", ")
            )
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of records (1 without a time axis).
    pub fn records(&self) -> usize {
        self.times.len().max(1)
    }

    /// Record `k` of variable `var`, unpacked, masked and converted to SI for `q`. The variable
    /// must lie on the same latitude and longitude dimensions as the one the file was opened for.
    pub fn read(&self, var: &str, k: usize, q: Quantity) -> Result<LatLonField> {
        let here = self.path.display();
        let v = Self::variable_in(&self.file, &self.path, var)?;
        let units = units_of(v).ok_or_else(|| {
            anyhow!(
                "{here}: variable `{var}` has no `units` attribute (expected {})",
                q.expected()
            )
        })?;
        let factor = si_factor(&units, q).ok_or_else(|| {
            anyhow!(
                "{here}: variable `{var}` has units `{units}`, expected {}",
                q.expected()
            )
        })?;
        if k >= self.records() {
            bail!(
                "{here}: record {k} of `{var}` asked for, the file has {}",
                self.records()
            );
        }
        let mut sel = vec![];
        let mut axes = vec![];
        for d in v.dimensions() {
            let all = NcSliceInfoElem::Slice {
                start: 0,
                end: d.size,
                step: 1,
            };
            if Some(&d.name) == self.time_dim.as_ref() {
                sel.push(NcSliceInfoElem::Index(k as u64));
            } else if d.name == self.lat_dim {
                sel.push(all);
                axes.push(Axis::Lat);
            } else if d.name == self.lon_dim {
                sel.push(all);
                axes.push(Axis::Lon);
            } else if d.size == 1 {
                sel.push(NcSliceInfoElem::Index(0));
            } else {
                bail!(
                    "{here}: variable `{var}` has dimension `{}` (size {}), not on the grid of dimensions {}, {}{}",
                    d.name,
                    d.size,
                    self.lat_dim,
                    self.lon_dim,
                    self.time_dim
                        .as_ref()
                        .map(|t| format!(", {t}"))
                        .unwrap_or_default()
                );
            }
        }
        if axes.len() != 2 {
            bail!(
                "{here}: variable `{var}` does not have both dimensions {} and {}",
                self.lat_dim,
                self.lon_dim
            );
        }
        let shape: Vec<u64> = v
            .dimensions()
            .iter()
            .filter(|d| Some(&d.name) != self.time_dim.as_ref())
            .map(|d| d.size)
            .collect();
        crate::base::limits::check_values(&shape, &format!("{here}: record {k} of `{var}`"))?;
        let data = self
            .file
            .read_variable_slice_unpacked_masked(var, &NcSliceInfo { selections: sel })
            .map_err(|e| anyhow!("{here}: cannot read record {k} of `{var}`: {e}"))?;
        let add = offset(&units, q).expect("the units were checked by si_factor");
        let flat: Vec<f64> = data.iter().map(|x| x * factor + add).collect();
        let values = if axes[0] == Axis::Lat {
            flat
        } else {
            let (nlat, nlon) = (self.lat.len(), self.lon.len());
            let mut t = vec![0.0; flat.len()];
            for i in 0..nlon {
                for j in 0..nlat {
                    t[j * nlon + i] = flat[i * nlat + j];
                }
            }
            t
        };
        Ok(LatLonField {
            lat: self.lat.clone(),
            lon: self.lon.clone(),
            values,
        })
    }
}

/// Bilinear weights of a point on a regular lat/lon grid: four (flat index, weight) pairs.
pub type Stencil = [(usize, f64); 4];

/// The bilinear stencil of (lat, lon) on the grid `lat` × `lon`, or `None` outside it.
/// Longitudes wrap when the grid spans the globe (its spacing closes the circle).
pub fn stencil(lat: &[f64], lon: &[f64], la: f64, lo: f64) -> Option<Stencil> {
    let (nlat, nlon) = (lat.len(), lon.len());
    // rows
    let asc = lat[1] > lat[0];
    let (lmin, lmax) = if asc {
        (lat[0], lat[nlat - 1])
    } else {
        (lat[nlat - 1], lat[0])
    };
    if !(lmin..=lmax).contains(&la) {
        return None;
    }
    let j = if asc {
        lat.partition_point(|&v| v <= la).clamp(1, nlat - 1) - 1
    } else {
        lat.partition_point(|&v| v >= la).clamp(1, nlat - 1) - 1
    };
    let sy = (la - lat[j]) / (lat[j + 1] - lat[j]);
    // columns
    let dlon = lon[1] - lon[0];
    let span = lon[nlon - 1] - lon[0] + dlon;
    let global = (span - 360.0).abs() < 1e-6 * 360.0;
    let mut x = lo;
    if global {
        x = lon[0] + (lo - lon[0]).rem_euclid(360.0);
    } else {
        // bring lo into [lon0, lon0 + 360)
        x = lon[0] + (x - lon[0]).rem_euclid(360.0);
        if x > lon[nlon - 1] {
            return None;
        }
    }
    let (i0, i1, sx) = if x >= lon[nlon - 1] {
        if !global {
            (nlon - 2, nlon - 1, 1.0)
        } else {
            (
                nlon - 1,
                0,
                (x - lon[nlon - 1]) / (lon[0] + 360.0 - lon[nlon - 1]),
            )
        }
    } else {
        let i = lon.partition_point(|&v| v <= x).clamp(1, nlon - 1) - 1;
        (i, i + 1, (x - lon[i]) / (lon[i + 1] - lon[i]))
    };
    Some([
        (j * nlon + i0, (1.0 - sy) * (1.0 - sx)),
        (j * nlon + i1, (1.0 - sy) * sx),
        ((j + 1) * nlon + i0, sy * (1.0 - sx)),
        ((j + 1) * nlon + i1, sy * sx),
    ])
}

/// Apply a stencil; NaN if a node with weight is missing.
pub fn apply(s: &Stencil, values: &[f64]) -> f64 {
    s.iter()
        .filter(|(_, w)| *w != 0.0)
        .map(|&(k, w)| w * values[k])
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cf_time_units_forms() {
        let (s, e) = parse_cf_time_units("hour since 1980-01-14 14:00:00").unwrap();
        assert_eq!(s, 3600.0);
        assert_eq!(crate::base::time::format_time(e), "1980-01-14T14:00:00");
        let (s, e) = parse_cf_time_units("days since 2024-1-1").unwrap();
        assert_eq!(s, 86400.0);
        assert_eq!(crate::base::time::format_time(e), "2024-01-01T00:00:00");
        let (_, e) = parse_cf_time_units("seconds since 1970-01-01T00:00:00Z").unwrap();
        assert_eq!(crate::base::time::format_time(e), "1970-01-01T00:00:00");
        let (_, e) = parse_cf_time_units("minutes since 2000-01-01 06:30 UTC").unwrap();
        assert_eq!(crate::base::time::format_time(e), "2000-01-01T06:30:00");
        for bad in [
            "hours",
            "fortnights since 2000-01-01",
            "hours since yesterday",
            "hours since 2000-01-01 25:00",
            "hours since 2000-01-01 00:00 +05:00",
        ] {
            assert!(parse_cf_time_units(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn unit_conversions() {
        assert_eq!(si_factor("Pa", Quantity::Pressure), Some(1.0));
        assert_eq!(si_factor("hPa", Quantity::Pressure), Some(100.0));
        assert_eq!(si_factor("mbar", Quantity::Pressure), Some(100.0));
        assert_eq!(si_factor("m s**-1", Quantity::Speed), Some(1.0));
        assert_eq!(si_factor("M/S", Quantity::Speed), Some(1.0));
        assert_eq!(si_factor("m s-1", Quantity::Speed), Some(1.0));
        assert_eq!(si_factor("cm/s", Quantity::Speed), Some(0.01));
        assert_eq!(si_factor("(0 - 1)", Quantity::Fraction), Some(1.0));
        assert_eq!(si_factor("%", Quantity::Fraction), Some(0.01));
        assert_eq!(si_factor("K", Quantity::Speed), None);
        assert_eq!(si_factor("m s**-1", Quantity::Pressure), None);
        assert_eq!(si_factor("K", Quantity::Temperature), Some(1.0));
        assert_eq!(offset("K", Quantity::Temperature), Some(-273.15));
        assert_eq!(offset("degC", Quantity::Temperature), Some(0.0));
        assert_eq!(si_factor("hPa", Quantity::Temperature), None);
        assert_eq!(offset("hPa", Quantity::Pressure), Some(0.0));
    }

    #[test]
    fn stencil_reproduces_a_bilinear_field_and_wraps_longitude() {
        // descending latitudes, a global 0..350 longitude axis
        let lat: Vec<f64> = (0..5).map(|j| 90.0 - 5.0 * j as f64).collect();
        let lon: Vec<f64> = (0..36).map(|i| 10.0 * i as f64).collect();
        let f = |la: f64, lo: f64| 2.0 * la + 0.1 * lo;
        let vals: Vec<f64> = lat
            .iter()
            .flat_map(|&la| lon.iter().map(move |&lo| f(la, lo)))
            .collect();
        let s = stencil(&lat, &lon, 77.5, 123.0).unwrap();
        assert!((apply(&s, &vals) - f(77.5, 123.0)).abs() < 1e-9);
        // −117° is 243°
        let s = stencil(&lat, &lon, 81.0, -117.0).unwrap();
        assert!((apply(&s, &vals) - f(81.0, 243.0)).abs() < 1e-9);
        // between 350° and 360°: the wrap interpolates toward column 0 (lon 0 ≡ 360)
        let s = stencil(&lat, &lon, 85.0, 355.0).unwrap();
        let expect = 0.5 * f(85.0, 350.0) + 0.5 * f(85.0, 0.0);
        assert!((apply(&s, &vals) - expect).abs() < 1e-9);
        // outside the latitude range
        assert!(stencil(&lat, &lon, 69.0, 0.0).is_none());
        // a regional grid does not wrap
        let reg: Vec<f64> = (0..10).map(|i| 10.0 * i as f64).collect();
        assert!(stencil(&lat, &reg, 80.0, 95.0).is_none());
        assert!(stencil(&lat, &reg, 80.0, 90.0).is_some());
    }
}
