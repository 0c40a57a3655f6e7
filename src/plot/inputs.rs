//! Readers of the run-directory files that the plots need.
//!
//! Every error names the file and what was expected in it.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail, ensure};
use netcdf3::{DataVector, FileReader, NC_FILL_F64};
use serde_json::Value;

use super::lonlat_to_xy;

/// A point of the model plane, m.
pub type Xy = (f64, f64);

/// Geography of a run, projected to the model plane (m).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Geography {
    /// Exterior ring of the model domain (closed).
    pub domain: Vec<Xy>,
    /// Open boundaries: name and polyline.
    pub open_boundaries: Vec<(String, Vec<Xy>)>,
    /// Land outline polylines (may extend beyond the domain).
    pub coastline: Vec<Vec<Xy>>,
}

impl Geography {
    /// Bounding box `(xmin, xmax, ymin, ymax)` of the domain ring, m.
    pub fn domain_extent(&self) -> (f64, f64, f64, f64) {
        extent(self.domain.iter().copied())
    }
}

/// Bounding box `(xmin, xmax, ymin, ymax)` of points (all infinite if empty).
pub fn extent(points: impl IntoIterator<Item = Xy>) -> (f64, f64, f64, f64) {
    points.into_iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(x0, x1, y0, y1), (x, y)| (x0.min(x), x1.max(x), y0.min(y), y1.max(y)),
    )
}

/// Reads `coast.csv` (header `x,y,lat,lon`): the plane positions of the
/// coastal points, m.
pub fn read_coast_csv(path: &Path) -> Result<Vec<Xy>> {
    let text = crate::base::limits::read_text_input(path, "coastal points file")?;
    parse_coast_csv(&text)
        .with_context(|| format!("invalid coastal points file {}", path.display()))
}

fn parse_coast_csv(text: &str) -> Result<Vec<Xy>> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines
        .next()
        .ok_or_else(|| anyhow!("file is empty (expected the header `x,y,lat,lon`)"))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| {
        names.iter().position(|n| *n == name).ok_or_else(|| {
            anyhow!("header {header:?} has no `{name}` column (expected `x,y,lat,lon`)")
        })
    };
    let (ix, iy) = (col("x")?, col("y")?);
    let mut points = Vec::new();
    for (i, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        ensure!(
            fields.len() == names.len(),
            "line {}: {} fields, expected {} like the header",
            i + 1,
            fields.len(),
            names.len()
        );
        let num = |k: usize, name: &str| -> Result<f64> {
            let v: f64 = fields[k].parse().map_err(|_| {
                anyhow!("line {}: `{name}` = {:?} is not a number", i + 1, fields[k])
            })?;
            ensure!(v.is_finite(), "line {}: `{name}` is not finite", i + 1);
            Ok(v)
        };
        points.push((num(ix, "x")?, num(iy, "y")?));
    }
    Ok(points)
}

/// Reads `domain.geojson` (lon/lat, degrees) and projects it to the plane.
pub fn read_domain_geojson(path: &Path) -> Result<Geography> {
    let text = crate::base::limits::read_text_input(path, "domain file")?;
    parse_domain_geojson(&text).with_context(|| format!("invalid domain file {}", path.display()))
}

/// Projects one GeoJSON position array `[lon, lat, ...]`.
fn position(v: &Value) -> Result<Xy> {
    let a = v
        .as_array()
        .filter(|a| a.len() >= 2)
        .ok_or_else(|| anyhow!("expected a position [lon, lat], found {v}"))?;
    let lon = a[0]
        .as_f64()
        .ok_or_else(|| anyhow!("longitude {} is not a number", a[0]))?;
    let lat = a[1]
        .as_f64()
        .ok_or_else(|| anyhow!("latitude {} is not a number", a[1]))?;
    ensure!(
        lon.is_finite() && (-90.0..=90.0).contains(&lat),
        "position [{lon}, {lat}] is not a valid [lon, lat]"
    );
    Ok(lonlat_to_xy(lon, lat))
}

/// Projects a GeoJSON array of positions.
fn line(v: &Value) -> Result<Vec<Xy>> {
    v.as_array()
        .ok_or_else(|| anyhow!("expected an array of positions"))?
        .iter()
        .map(position)
        .collect()
}

/// Projects a GeoJSON array of arrays of positions.
fn lines(v: &Value) -> Result<Vec<Vec<Xy>>> {
    v.as_array()
        .ok_or_else(|| anyhow!("expected an array of position arrays"))?
        .iter()
        .map(line)
        .collect()
}

fn parse_domain_geojson(text: &str) -> Result<Geography> {
    let root: Value = serde_json::from_str(text).context("not valid JSON")?;
    ensure!(
        root.get("type").and_then(Value::as_str) == Some("FeatureCollection"),
        "expected a GeoJSON FeatureCollection at the top level"
    );
    let features = root
        .get("features")
        .and_then(Value::as_array)
        .ok_or_else(|| anyhow!("FeatureCollection has no `features` array"))?;
    let mut geo = Geography::default();
    let mut n_domain = 0;
    for (i, feature) in features.iter().enumerate() {
        let props = feature.get("properties");
        let role = props.and_then(|p| p.get("role")).and_then(Value::as_str);
        let geometry = feature.get("geometry");
        let gtype = geometry.and_then(|g| g.get("type")).and_then(Value::as_str);
        let coords = geometry.and_then(|g| g.get("coordinates"));
        let ctx = || {
            format!(
                "feature {i} (role {:?}, geometry {:?})",
                role.unwrap_or(""),
                gtype.unwrap_or("")
            )
        };
        let Some(role) = role else { continue };
        let coords = || coords.ok_or_else(|| anyhow!("geometry has no `coordinates`"));
        match (role, gtype) {
            ("domain", Some("Polygon")) => {
                let mut rings = lines(coords().with_context(ctx)?).with_context(ctx)?;
                ensure!(
                    !rings.is_empty() && rings[0].len() >= 3,
                    "{}: polygon needs an exterior ring of at least 3 positions",
                    ctx()
                );
                geo.domain = rings.swap_remove(0);
                if geo.domain.first() != geo.domain.last() {
                    geo.domain.push(geo.domain[0]);
                }
                n_domain += 1;
            }
            ("domain", _) => bail!("{}: the domain must be a Polygon", ctx()),
            ("open_boundary", Some("LineString")) => {
                let name = props
                    .and_then(|p| p.get("name"))
                    .and_then(Value::as_str)
                    .unwrap_or("open boundary")
                    .to_string();
                geo.open_boundaries
                    .push((name, line(coords().with_context(ctx)?).with_context(ctx)?));
            }
            ("open_boundary", _) => bail!("{}: an open boundary must be a LineString", ctx()),
            ("coastline", Some("LineString")) => {
                geo.coastline
                    .push(line(coords().with_context(ctx)?).with_context(ctx)?);
            }
            ("coastline", Some("MultiLineString")) => {
                geo.coastline
                    .extend(lines(coords().with_context(ctx)?).with_context(ctx)?);
            }
            ("coastline", _) => bail!(
                "{}: a coastline must be a LineString or MultiLineString",
                ctx()
            ),
            _ => {}
        }
    }
    ensure!(
        n_domain == 1,
        "expected exactly one Polygon feature with properties.role = \"domain\", found {n_domain}"
    );
    Ok(geo)
}

/// The first record of `trajectories.nc`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FirstRecord {
    /// Ids of the cells existing at the first time.
    pub ids: Vec<u64>,
    /// Their plane positions, m.
    pub xy: Vec<Xy>,
    /// Time of the record in seconds since the run start.
    pub time_s: f64,
    /// Units of `time` (`"seconds since YYYY-MM-DD HH:MM:SS"`), if present.
    pub time_units: Option<String>,
    /// Global `title` attribute, if present.
    pub title: Option<String>,
    /// Global `scenario` attribute, if present.
    pub scenario: Option<String>,
}

/// Reads the cells of the first record of a trajectory file.
pub fn read_first_record(path: &Path) -> Result<FirstRecord> {
    read_first_record_inner(path)
        .with_context(|| format!("cannot read trajectory file {}", path.display()))
}

fn read_first_record_inner(path: &Path) -> Result<FirstRecord> {
    // netcdf3 errors are not all `Send`: turn them into text.
    let mut reader = FileReader::open(path).map_err(|e| anyhow!("not a NetCDF-3 file: {e}"))?;
    let ds = reader.data_set();
    let n_time = ds
        .dim_size("time")
        .ok_or_else(|| anyhow!("no `time` dimension"))?;
    ensure!(n_time > 0, "the `time` dimension is empty");
    let dims = |var: &str| -> Result<Vec<String>> {
        Ok(ds
            .get_var(var)
            .ok_or_else(|| anyhow!("no variable `{var}` (expected {var}(trajectory, time))"))?
            .dim_names())
    };
    let xdims = dims("x")?;
    ensure!(
        xdims == ["trajectory", "time"] && dims("y")? == xdims,
        "expected variables x(trajectory, time) and y(trajectory, time), found x{xdims:?}"
    );
    let n_traj = ds.dim_size("trajectory").unwrap_or(0);
    let fill = |var: &str| {
        ds.get_var_attr_f64(var, "_FillValue")
            .and_then(|v| v.first().copied())
            .unwrap_or(NC_FILL_F64)
    };
    let (fill_x, fill_y) = (fill("x"), fill("y"));
    let time_units = ds.get_var_attr_as_string("time", "units");
    let title = ds.get_global_attr_as_string("title");
    let scenario = ds.get_global_attr_as_string("scenario");
    let has_ids = ds.get_var("trajectory").is_some();

    let read_f64 = |reader: &mut FileReader, var: &str| {
        reader
            .read_var_f64(var)
            .map_err(|e| anyhow!("cannot read variable `{var}` as f64: {e}"))
    };
    let x = read_f64(&mut reader, "x")?;
    let y = read_f64(&mut reader, "y")?;
    let time_s = read_f64(&mut reader, "time")?
        .first()
        .copied()
        .unwrap_or(0.0);
    let ids: Vec<u64> = if has_ids {
        match reader
            .read_var("trajectory")
            .map_err(|e| anyhow!("cannot read variable `trajectory`: {e}"))?
        {
            DataVector::I32(v) => v.into_iter().map(|i| i as u64).collect(),
            DataVector::F64(v) => v.into_iter().map(|i| i as u64).collect(),
            _ => (0..n_traj as u64).collect(),
        }
    } else {
        (0..n_traj as u64).collect()
    };
    ensure!(
        x.len() == n_traj * n_time && y.len() == n_traj * n_time && ids.len() == n_traj,
        "variable sizes do not match the dimensions ({n_traj} trajectories, {n_time} times)"
    );
    let valid = |v: f64, fill: f64| v.is_finite() && v != fill && v.abs() < 1e30;
    let mut rec = FirstRecord {
        time_s,
        time_units,
        title,
        scenario,
        ..FirstRecord::default()
    };
    for (r, &id) in ids.iter().enumerate() {
        let (xv, yv) = (x[r * n_time], y[r * n_time]);
        if valid(xv, fill_x) && valid(yv, fill_y) {
            rec.ids.push(id);
            rec.xy.push((xv, yv));
        }
    }
    Ok(rec)
}

/// SPH settings read from the resolved `config.toml`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphSettings {
    /// `sph.scheme` is `"consistent"` (a config without the key is of the paper's scheme).
    pub consistent: bool,
    /// `sph.length_scale_m`: smoothing length L of the paper's scheme, m.
    pub length_scale_m: f64,
    /// `sph.support_m`: the consistent scheme's kernel support r_s, m (L where absent).
    pub support_m: f64,
    /// `sph.neighbours`: number of neighbours of a cell under the paper's scheme.
    pub neighbours: usize,
}

impl SphSettings {
    /// The radius of a cell's neighbourhood: r_s under the consistent scheme, L under the
    /// paper's.
    pub fn radius_m(&self) -> f64 {
        if self.consistent {
            self.support_m
        } else {
            self.length_scale_m
        }
    }
}

/// Reads `sph.scheme`, `sph.length_scale_m`, `sph.support_m` and `sph.neighbours` from a
/// resolved config.
pub fn read_sph_settings(path: &Path) -> Result<SphSettings> {
    let text = crate::base::limits::read_config_text(path, "config file")?;
    parse_sph_settings(&text).with_context(|| format!("invalid config file {}", path.display()))
}

fn parse_sph_settings(text: &str) -> Result<SphSettings> {
    let table: toml::Table = text.parse().context("not valid TOML")?;
    let sph = table
        .get("sph")
        .and_then(toml::Value::as_table)
        .ok_or_else(|| anyhow!("no [sph] table"))?;
    let length = |key: &str| -> Result<Option<f64>> {
        let v = match sph.get(key) {
            Some(toml::Value::Float(v)) => *v,
            Some(toml::Value::Integer(v)) => *v as f64,
            Some(v) => bail!("sph.{key} = {v} is not a number"),
            None => return Ok(None),
        };
        ensure!(v.is_finite() && v > 0.0, "sph.{key} = {v} must be positive");
        Ok(Some(v))
    };
    let length_scale_m = length("length_scale_m")?
        .ok_or_else(|| anyhow!("no sph.length_scale_m (expected the resolved config of a run)"))?;
    let support_m = length("support_m")?.unwrap_or(length_scale_m);
    let neighbours = match sph.get("neighbours") {
        Some(toml::Value::Integer(v)) if *v > 0 => *v as usize,
        Some(v) => bail!("sph.neighbours = {v} is not a positive integer"),
        None => bail!("no sph.neighbours (expected the resolved config of a run)"),
    };
    let consistent = match sph.get("scheme") {
        Some(toml::Value::String(s)) if s == "consistent" => true,
        Some(toml::Value::String(s)) if s == "lindsay-stern" => false,
        Some(v) => bail!("sph.scheme = {v} is not \"consistent\" or \"lindsay-stern\""),
        None => false,
    };
    Ok(SphSettings {
        consistent,
        length_scale_m,
        support_m,
        neighbours,
    })
}
