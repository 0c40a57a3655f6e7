//! CF-1.8 discrete-sampling-geometry trajectory output.
//!
//! [`TrajectoryWriter`] collects [`Snapshot`]s during a run and writes them as
//! one NetCDF-3 file using the CF "multidimensional array representation of
//! trajectories" (CF-1.8 appendix H.4.1): one row per cell id along the
//! `trajectory` dimension, one column per snapshot along `time`, and
//! `_FillValue` wherever a cell does not exist at that time.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail, ensure};
use netcdf3::{DataSet, InvalidDataSet, NC_FILL_F64, Version, WriteError};

use super::write_atomic_with;

/// One output record: the state of all existing cells at one time.
///
/// All vectors are indexed by cell and must have the same length as `ids`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Snapshot {
    /// Time of the snapshot in seconds since the run start.
    pub time_s: f64,
    /// Cell ids (stable across snapshots; cells may appear and disappear).
    pub ids: Vec<u64>,
    /// Cell x position in the model plane, m.
    pub x: Vec<f64>,
    /// Cell y position in the model plane, m.
    pub y: Vec<f64>,
    /// Cell latitude, degrees north.
    pub lat: Vec<f64>,
    /// Cell longitude, degrees east.
    pub lon: Vec<f64>,
    /// Ice velocity along the plane x axis, m/s.
    pub u: Vec<f64>,
    /// Ice velocity along the plane y axis, m/s.
    pub v: Vec<f64>,
    /// Mean ice thickness (volume per unit area), m.
    pub h: Vec<f64>,
    /// Ice compactness (area fraction), 0..1.
    pub a: Vec<f64>,
    /// Cell area, m^2.
    pub area: Vec<f64>,
    /// Origin of each cell (source-region tracing); empty when not traced.
    pub origin: Vec<crate::cells::Origin>,
}

/// Global metadata of a trajectory file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrajectoryMeta {
    /// `title` global attribute (e.g. the scenario name).
    pub title: String,
    /// Run start in ISO 8601 (e.g. `"2024-01-01T00:00:00"`, a trailing `Z` or
    /// UTC offset is accepted and converted to UTC); used for the time units
    /// `"seconds since 2024-01-01 00:00:00"`.
    pub start_iso: String,
    /// `source` global attribute (e.g. `"sphice 0.1.0"`).
    pub source: String,
    /// `history` global attribute (e.g. the command line).
    pub history: String,
    /// Extra global string attributes (e.g. `institution`, `references`).
    /// Names must not repeat the ones written by the writer itself.
    pub extra: Vec<(String, String)>,
    /// Names of the tracing regions (then "elsewhere"); empty: no origin variables.
    pub regions: Vec<String>,
}

/// Collects snapshots during a run and writes them as one NetCDF file.
#[derive(Debug, Clone)]
pub struct TrajectoryWriter {
    meta: TrajectoryMeta,
    snapshots: Vec<Snapshot>,
}

/// Description of one per-cell data variable of the file.
struct VarSpec {
    name: &'static str,
    units: &'static str,
    long_name: &'static str,
    standard_name: Option<&'static str>,
    /// Whether the variable gets `coordinates = "time lat lon"` (the
    /// auxiliary coordinates `lat`/`lon` themselves do not).
    with_coordinates: bool,
    get: fn(&Snapshot) -> &[f64],
}

const DATA_VARS: &[VarSpec] = &[
    VarSpec {
        name: "x",
        units: "m",
        long_name: "x position in model plane",
        standard_name: Some("projection_x_coordinate"),
        with_coordinates: true,
        get: |s| &s.x,
    },
    VarSpec {
        name: "y",
        units: "m",
        long_name: "y position in model plane",
        standard_name: Some("projection_y_coordinate"),
        with_coordinates: true,
        get: |s| &s.y,
    },
    VarSpec {
        name: "lat",
        units: "degrees_north",
        long_name: "latitude",
        standard_name: Some("latitude"),
        with_coordinates: false,
        get: |s| &s.lat,
    },
    VarSpec {
        name: "lon",
        units: "degrees_east",
        long_name: "longitude",
        standard_name: Some("longitude"),
        with_coordinates: false,
        get: |s| &s.lon,
    },
    VarSpec {
        name: "u",
        units: "m s-1",
        long_name: "ice velocity x component (plane axes)",
        standard_name: Some("sea_ice_x_velocity"),
        with_coordinates: true,
        get: |s| &s.u,
    },
    VarSpec {
        name: "v",
        units: "m s-1",
        long_name: "ice velocity y component (plane axes)",
        standard_name: Some("sea_ice_y_velocity"),
        with_coordinates: true,
        get: |s| &s.v,
    },
    VarSpec {
        name: "h",
        units: "m",
        long_name: "mean ice thickness (volume per unit area)",
        standard_name: Some("sea_ice_thickness"),
        with_coordinates: true,
        get: |s| &s.h,
    },
    VarSpec {
        name: "a",
        units: "1",
        long_name: "ice compactness",
        standard_name: Some("sea_ice_area_fraction"),
        with_coordinates: true,
        get: |s| &s.a,
    },
    VarSpec {
        name: "area",
        units: "m2",
        long_name: "cell area",
        standard_name: Some("cell_area"),
        with_coordinates: true,
        get: |s| &s.area,
    },
];

/// Largest integer that an f64 represents exactly (2^53).
const MAX_EXACT_F64_INT: u64 = 1 << 53;

/// Converts a netcdf3 write error (which implements neither `Display` nor
/// `std::error::Error`) into an anyhow error.
fn nc_err(err: WriteError) -> anyhow::Error {
    anyhow!("NetCDF write error: {err:?}")
}

/// Converts a netcdf3 data-set definition error (which is not `Send`) into
/// an anyhow error.
fn ds_err(err: InvalidDataSet) -> anyhow::Error {
    anyhow!("invalid NetCDF definition: {err}")
}

/// Converts an ISO 8601 start time into the CF reference time string
/// `YYYY-MM-DD hh:mm:ss[.fff]` (UTC).
fn cf_reference_time(start_iso: &str) -> Result<String> {
    use chrono::{DateTime, NaiveDate, NaiveDateTime};
    let s = start_iso.trim();
    let naive = if let Ok(dt) = DateTime::parse_from_rfc3339(s) {
        dt.naive_utc()
    } else if let Ok(dt) = NaiveDateTime::parse_from_str(s, "%Y-%m-%dT%H:%M:%S%.f") {
        dt
    } else if let Ok(dt) = NaiveDateTime::parse_from_str(s, "%Y-%m-%d %H:%M:%S%.f") {
        dt
    } else if let Ok(dt) = NaiveDateTime::parse_from_str(s, "%Y-%m-%dT%H:%M") {
        dt
    } else if let Ok(d) = NaiveDate::parse_from_str(s, "%Y-%m-%d") {
        d.and_hms_opt(0, 0, 0).expect("midnight is valid")
    } else {
        bail!(
            "run start time {start_iso:?} is not ISO 8601 (expected e.g. \"2024-01-01T00:00:00\")"
        );
    };
    Ok(naive.format("%Y-%m-%d %H:%M:%S%.f").to_string())
}

impl TrajectoryWriter {
    /// Creates an empty writer with the given global metadata.
    pub fn new(meta: TrajectoryMeta) -> Self {
        Self {
            meta,
            snapshots: Vec::new(),
        }
    }

    /// The global metadata.
    pub fn meta(&self) -> &TrajectoryMeta {
        &self.meta
    }

    /// Appends one snapshot.
    ///
    /// # Errors
    /// Fails (and keeps the writer unchanged) if the per-cell vectors do not
    /// all have the length of `ids`, if `time_s` is not finite or not
    /// strictly greater than the previous snapshot's time, if an id repeats
    /// within the snapshot, or if any value is NaN or infinite (the message
    /// names the variable, the time index and the cell id).
    pub fn push(&mut self, snap: Snapshot) -> Result<()> {
        let t_index = self.snapshots.len();
        let n = snap.ids.len();
        for spec in DATA_VARS {
            let len = (spec.get)(&snap).len();
            ensure!(
                len == n,
                "snapshot {t_index} (t = {} s): `{}` has {len} values but there are {n} ids",
                snap.time_s,
                spec.name
            );
        }
        ensure!(
            snap.time_s.is_finite(),
            "snapshot {t_index}: time {} s is not finite",
            snap.time_s
        );
        if let Some(prev) = self.snapshots.last() {
            ensure!(
                snap.time_s > prev.time_s,
                "snapshot {t_index}: time {} s is not after the previous snapshot time {} s \
                 (times must be strictly increasing)",
                snap.time_s,
                prev.time_s
            );
        }
        let mut seen = HashSet::with_capacity(n);
        for &id in &snap.ids {
            ensure!(
                seen.insert(id),
                "snapshot {t_index} (t = {} s): cell id {id} appears more than once",
                snap.time_s
            );
        }
        for spec in DATA_VARS {
            let values = (spec.get)(&snap);
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                bail!(
                    "snapshot {t_index} (t = {} s): `{}` is {} for cell id {}",
                    snap.time_s,
                    spec.name,
                    values[i],
                    snap.ids[i]
                );
            }
        }
        self.snapshots.push(snap);
        Ok(())
    }

    /// Number of snapshots collected so far.
    pub fn len(&self) -> usize {
        self.snapshots.len()
    }

    /// Whether no snapshot has been collected yet.
    pub fn is_empty(&self) -> bool {
        self.snapshots.is_empty()
    }

    /// Distinct ids over all snapshots, ordered by first appearance and, among
    /// ids first appearing in the same snapshot, by id.
    fn trajectory_ids(&self) -> Vec<u64> {
        let mut seen = HashSet::new();
        let mut order = Vec::new();
        for snap in &self.snapshots {
            let start = order.len();
            order.extend(snap.ids.iter().copied().filter(|id| seen.insert(*id)));
            order[start..].sort_unstable();
        }
        order
    }

    /// Writes all collected snapshots to `path` as a CF-1.8 trajectory file
    /// (NetCDF-3 classic, or 64-bit offset if the data are too large),
    /// atomically (see [`write_atomic_with`]).
    ///
    /// # Errors
    /// Fails if there is no snapshot or no cell at all (NetCDF-3 fixed
    /// dimensions cannot be empty), if a cell id does not fit in an `f64`
    /// exactly (> 2^53), if `start_iso` cannot be parsed, if an extra global
    /// attribute name is invalid or duplicated, or on I/O errors.
    pub fn write(&self, path: &Path) -> Result<()> {
        self.write_inner(path)
            .with_context(|| format!("cannot write trajectory file {}", path.display()))
    }

    fn write_inner(&self, path: &Path) -> Result<()> {
        ensure!(!self.snapshots.is_empty(), "no snapshots to write");
        let ids = self.trajectory_ids();
        ensure!(!ids.is_empty(), "no cells in any snapshot");
        let n_traj = ids.len();
        let n_time = self.snapshots.len();
        let ref_time = cf_reference_time(&self.meta.start_iso)?;

        // Row of each id; flat index of (row, t) is row * n_time + t.
        let row: HashMap<u64, usize> = ids.iter().enumerate().map(|(r, &id)| (id, r)).collect();

        let ids_fit_i32 = ids.iter().all(|&id| id <= i32::MAX as u64);
        if !ids_fit_i32 && let Some(&id) = ids.iter().find(|&&id| id > MAX_EXACT_F64_INT) {
            bail!("cell id {id} is too large to store exactly (maximum 2^53)");
        }

        let ds = self.build_data_set(n_traj, n_time, &ref_time, ids_fit_i32)?;

        let times: Vec<f64> = self.snapshots.iter().map(|s| s.time_s).collect();
        let columns: Vec<Vec<f64>> = DATA_VARS
            .iter()
            .map(|spec| {
                let mut data = vec![NC_FILL_F64; n_traj * n_time];
                for (t, snap) in self.snapshots.iter().enumerate() {
                    for (id, &value) in snap.ids.iter().zip((spec.get)(snap)) {
                        data[row[id] * n_time + t] = value;
                    }
                }
                data
            })
            .collect();

        let origins = self.origin_columns(&ids, &row, n_time)?;
        write_atomic_with(path, |tmp| {
            let (mut writer, mut buf) = super::netcdf3_writer(tmp)?;
            match writer.set_def(&ds, Version::Classic, 0) {
                Ok(()) => {}
                Err(WriteError::ClassicVersionNotPossible) => {
                    drop(writer);
                    (writer, buf) = super::netcdf3_writer(tmp)?;
                    writer
                        .set_def(&ds, Version::Offset64Bit, 0)
                        .map_err(nc_err)?;
                }
                Err(e) => return Err(nc_err(e)),
            }
            writer.write_var_f64("time", &times).map_err(nc_err)?;
            if ids_fit_i32 {
                let v: Vec<i32> = ids.iter().map(|&id| id as i32).collect();
                writer.write_var_i32("trajectory", &v).map_err(nc_err)?;
            } else {
                let v: Vec<f64> = ids.iter().map(|&id| id as f64).collect();
                writer.write_var_f64("trajectory", &v).map_err(nc_err)?;
            }
            if let Some(o) = &origins {
                writer
                    .write_var_u8("region_name", &o.names)
                    .map_err(nc_err)?;
                writer
                    .write_var_f32("origin_fraction", &o.fraction)
                    .map_err(nc_err)?;
                writer
                    .write_var_f64("origin_time", &o.time)
                    .map_err(nc_err)?;
                writer.write_var_f64("origin_x", &o.x).map_err(nc_err)?;
                writer.write_var_f64("origin_y", &o.y).map_err(nc_err)?;
            }
            for (spec, data) in DATA_VARS.iter().zip(&columns) {
                writer
                    .write_var_f64(spec.name, data)
                    .map_err(nc_err)
                    .with_context(|| format!("writing variable `{}`", spec.name))?;
            }
            writer.close().map_err(nc_err)?;
            buf.finish()
        })
    }

    /// The origin variables' data, when regions are traced.
    fn origin_columns(
        &self,
        ids: &[u64],
        row: &HashMap<u64, usize>,
        n_time: usize,
    ) -> Result<Option<OriginColumns>> {
        let regions = &self.meta.regions;
        if regions.is_empty() {
            return Ok(None);
        }
        let n_region = regions.len() + 1;
        let strlen = regions
            .iter()
            .map(String::len)
            .max()
            .unwrap_or(1)
            .max("elsewhere".len());
        let mut names = vec![0u8; n_region * strlen];
        for (k, n) in regions
            .iter()
            .map(String::as_str)
            .chain(["elsewhere"])
            .enumerate()
        {
            names[k * strlen..k * strlen + n.len()].copy_from_slice(n.as_bytes());
        }
        let n_traj = ids.len();
        let mut o = OriginColumns {
            names,
            fraction: vec![netcdf3::NC_FILL_F32; n_traj * n_time * n_region],
            time: vec![NC_FILL_F64; n_traj],
            x: vec![NC_FILL_F64; n_traj],
            y: vec![NC_FILL_F64; n_traj],
        };
        for (t, snap) in self.snapshots.iter().enumerate() {
            ensure!(
                snap.origin.len() == snap.ids.len(),
                "snapshot {t} has {} origins for {} cells",
                snap.origin.len(),
                snap.ids.len()
            );
            for (id, org) in snap.ids.iter().zip(&snap.origin) {
                let r = row[id];
                ensure!(
                    org.mix.len() == n_region,
                    "cell {id} has {} origin fractions, expected {n_region}",
                    org.mix.len()
                );
                for (k, f) in org.mix.iter().enumerate() {
                    o.fraction[(r * n_time + t) * n_region + k] = *f as f32;
                }
                o.time[r] = org.time_s;
                o.x[r] = org.xy[0];
                o.y[r] = org.xy[1];
            }
        }
        Ok(Some(o))
    }

    /// Builds the NetCDF header: dimensions, variables and attributes.
    fn build_data_set(
        &self,
        n_traj: usize,
        n_time: usize,
        ref_time: &str,
        ids_fit_i32: bool,
    ) -> Result<DataSet> {
        let meta = &self.meta;
        let mut ds = DataSet::new();
        ds.add_fixed_dim("trajectory", n_traj).map_err(ds_err)?;
        ds.add_fixed_dim("time", n_time).map_err(ds_err)?;

        ds.add_global_attr_string("Conventions", "CF-1.8")
            .map_err(ds_err)?;
        ds.add_global_attr_string("featureType", "trajectory")
            .map_err(ds_err)?;
        ds.add_global_attr_string("title", &meta.title)
            .map_err(ds_err)?;
        ds.add_global_attr_string("source", &meta.source)
            .map_err(ds_err)?;
        ds.add_global_attr_string("history", &meta.history)
            .map_err(ds_err)?;
        for (name, value) in &meta.extra {
            ds.add_global_attr_string(name, value)
                .map_err(ds_err)
                .with_context(|| format!("extra global attribute {name:?}"))?;
        }

        ds.add_var_f64("time", &["time"]).map_err(ds_err)?;
        ds.add_var_attr_string("time", "standard_name", "time")
            .map_err(ds_err)?;
        ds.add_var_attr_string("time", "long_name", "time")
            .map_err(ds_err)?;
        ds.add_var_attr_string("time", "units", format!("seconds since {ref_time}"))
            .map_err(ds_err)?;
        ds.add_var_attr_string("time", "calendar", "standard")
            .map_err(ds_err)?;
        ds.add_var_attr_string("time", "axis", "T")
            .map_err(ds_err)?;

        if ids_fit_i32 {
            ds.add_var_i32("trajectory", &["trajectory"])
                .map_err(ds_err)?;
        } else {
            ds.add_var_f64("trajectory", &["trajectory"])
                .map_err(ds_err)?;
        }
        ds.add_var_attr_string("trajectory", "cf_role", "trajectory_id")
            .map_err(ds_err)?;
        ds.add_var_attr_string("trajectory", "long_name", "cell id")
            .map_err(ds_err)?;
        ds.add_var_attr_string("trajectory", "units", "1")
            .map_err(ds_err)?;

        if !meta.regions.is_empty() {
            let n_region = meta.regions.len() + 1;
            let strlen = meta
                .regions
                .iter()
                .map(String::len)
                .max()
                .unwrap_or(1)
                .max("elsewhere".len());
            ds.add_fixed_dim("region", n_region).map_err(ds_err)?;
            ds.add_fixed_dim("name_strlen", strlen).map_err(ds_err)?;
            ds.add_var_u8("region_name", &["region", "name_strlen"])
                .map_err(ds_err)?;
            ds.add_var_attr_string("region_name", "long_name", "source region")
                .map_err(ds_err)?;
            ds.add_var_f32("origin_fraction", &["trajectory", "time", "region"])
                .map_err(ds_err)?;
            ds.add_var_attr_f32("origin_fraction", "_FillValue", vec![netcdf3::NC_FILL_F32])
                .map_err(ds_err)?;
            ds.add_var_attr_string(
                "origin_fraction",
                "long_name",
                "fraction of the cell's ice area from each source region",
            )
            .map_err(ds_err)?;
            ds.add_var_attr_string("origin_fraction", "units", "1")
                .map_err(ds_err)?;
            for (name, units, long) in [
                (
                    "origin_time",
                    "s",
                    "time the cell was made, s since the run start",
                ),
                ("origin_x", "m", "x where the cell was made"),
                ("origin_y", "m", "y where the cell was made"),
            ] {
                ds.add_var_f64(name, &["trajectory"]).map_err(ds_err)?;
                ds.add_var_attr_string(name, "units", units)
                    .map_err(ds_err)?;
                ds.add_var_attr_string(name, "long_name", long)
                    .map_err(ds_err)?;
            }
        }
        for spec in DATA_VARS {
            ds.add_var_f64(spec.name, &["trajectory", "time"])
                .map_err(ds_err)?;
            ds.add_var_attr_f64(spec.name, "_FillValue", vec![NC_FILL_F64])
                .map_err(ds_err)?;
            ds.add_var_attr_string(spec.name, "units", spec.units)
                .map_err(ds_err)?;
            ds.add_var_attr_string(spec.name, "long_name", spec.long_name)
                .map_err(ds_err)?;
            if let Some(sn) = spec.standard_name {
                ds.add_var_attr_string(spec.name, "standard_name", sn)
                    .map_err(ds_err)?;
            }
            if spec.with_coordinates {
                ds.add_var_attr_string(spec.name, "coordinates", "time lat lon")
                    .map_err(ds_err)?;
            }
        }
        Ok(ds)
    }
}

/// Data of the origin variables.
struct OriginColumns {
    names: Vec<u8>,
    fraction: Vec<f32>,
    time: Vec<f64>,
    x: Vec<f64>,
    y: Vec<f64>,
}

/// A trajectory file read back: every variable as [trajectory][time], NaN where a cell does
/// not exist.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectories {
    /// Run start (the epoch of `time`).
    pub start: chrono::NaiveDateTime,
    /// Snapshot times, s since the start.
    pub times_s: Vec<f64>,
    /// Cell ids, one per trajectory.
    pub ids: Vec<u64>,
    /// Plane x, m.
    pub x: Vec<f64>,
    /// Plane y, m.
    pub y: Vec<f64>,
    /// Velocity along x, m/s.
    pub u: Vec<f64>,
    /// Velocity along y, m/s.
    pub v: Vec<f64>,
    /// Mean thickness, m.
    pub h: Vec<f64>,
    /// Compactness.
    pub a: Vec<f64>,
    /// Cell area, m².
    pub area: Vec<f64>,
    /// Tracing regions (then "elsewhere"); empty when not traced.
    pub regions: Vec<String>,
    /// Origin fractions [trajectory][time][region], NaN where a cell does not exist.
    pub origin_fraction: Vec<f64>,
}

impl Trajectories {
    /// No cells yet, at the given times (s since `start`).
    pub fn empty(start: chrono::NaiveDateTime, times_s: Vec<f64>) -> Trajectories {
        Trajectories {
            start,
            times_s,
            ids: vec![],
            x: vec![],
            y: vec![],
            u: vec![],
            v: vec![],
            h: vec![],
            a: vec![],
            area: vec![],
            regions: vec![],
            origin_fraction: vec![],
        }
    }

    /// Read `trajectories.nc` as written by [`TrajectoryWriter`].
    pub fn read(path: &Path) -> Result<Trajectories> {
        let here = path.display();
        crate::base::limits::check_netcdf_size(path, "trajectory file")?;
        let f = netcdf_reader::NcFile::open(path)
            .map_err(|e| anyhow!("{here}: cannot open as NetCDF: {e}"))?;
        let var = |name: &str| -> Result<Vec<f64>> {
            let v = f
                .read_variable_masked(name)
                .map_err(|e| anyhow!("{here}: variable `{name}`: {e}"))?;
            Ok(v.iter().copied().collect())
        };
        let units = f
            .variable("time")
            .ok()
            .and_then(|v| v.attribute("units"))
            .and_then(|a| a.value.as_string())
            .ok_or_else(|| anyhow!("{here}: `time` has no units"))?;
        let (scale, start) = super::netcdf::parse_cf_time_units(&units)
            .with_context(|| format!("{here}: `time`"))?;
        let times_s: Vec<f64> = var("time")?.iter().map(|t| t * scale).collect();
        if let Some(bad) = times_s.iter().find(|t| !(t.is_finite() && t.abs() < 3e11)) {
            bail!("{here}: `time` holds {bad} s, not a time within 10 000 years of the start");
        }
        let ids: Vec<u64> = var("trajectory")?.iter().map(|&i| i as u64).collect();
        let t = Trajectories {
            start,
            times_s,
            ids,
            x: var("x")?,
            y: var("y")?,
            u: var("u")?,
            v: var("v")?,
            h: var("h")?,
            a: var("a")?,
            area: var("area")?,
            regions: vec![],
            origin_fraction: vec![],
        };
        let mut t = t;
        if f.variable("origin_fraction").is_ok() {
            let names = f
                .read_variable_as_strings("region_name")
                .map_err(|e| anyhow!("{here}: variable `region_name`: {e}"))?;
            t.regions = names
                .iter()
                .map(|n| n.trim_end_matches('\0').to_string())
                .collect();
            t.origin_fraction = var("origin_fraction")?;
            let n = t.ids.len() * t.times_s.len();
            ensure!(
                t.origin_fraction.len() == n * t.regions.len(),
                "{here}: `origin_fraction` has {} values, expected {} × {}",
                t.origin_fraction.len(),
                n,
                t.regions.len()
            );
        }
        let n = t.ids.len() * t.times_s.len();
        for (name, v) in [
            ("x", &t.x),
            ("y", &t.y),
            ("h", &t.h),
            ("a", &t.a),
            ("area", &t.area),
        ] {
            ensure!(
                v.len() == n,
                "{here}: `{name}` has {} values, expected {} trajectories × {} times",
                v.len(),
                t.ids.len(),
                t.times_s.len()
            );
        }
        Ok(t)
    }

    /// Origin fractions of (trajectory r, time k), one per region.
    pub fn mix(&self, r: usize, k: usize) -> &[f64] {
        let n = self.regions.len();
        let i = self.at(r, k) * n;
        &self.origin_fraction[i..i + n]
    }

    /// The date of output time `k`.
    pub fn time(&self, k: usize) -> chrono::NaiveDateTime {
        self.start + chrono::Duration::milliseconds((self.times_s[k] * 1000.0).round() as i64)
    }

    /// Flat index of (trajectory r, time k).
    pub fn at(&self, r: usize, k: usize) -> usize {
        r * self.times_s.len() + k
    }
}

/// How far the same cells (by id) of two runs lie apart at one output time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Separation {
    /// Time, s since the runs' start.
    pub t_s: f64,
    /// Cells present in both runs.
    pub n: usize,
    /// Mean distance, m.
    pub mean_m: f64,
    /// Root-mean-square distance, m.
    pub rms_m: f64,
    /// Largest distance, m.
    pub max_m: f64,
    /// Id of the cell farthest apart (0 when `n` is 0).
    pub max_id: u64,
}

/// The plane distance between the positions of each cell id that both runs hold, at every
/// output time they share (the same start and times, to the millisecond, are required: runs of
/// one configuration with different integrators, tolerances or thread counts).
pub fn separation(a: &Trajectories, b: &Trajectories) -> Result<Vec<Separation>> {
    ensure!(
        a.start == b.start,
        "the runs start at different times ({} and {})",
        a.start,
        b.start
    );
    let nt = a.times_s.len().min(b.times_s.len());
    if let Some(k) = (0..nt).find(|&k| (a.times_s[k] - b.times_s[k]).abs() > 1e-3) {
        bail!(
            "output time {k} differs: {} s against {} s after the start",
            a.times_s[k],
            b.times_s[k]
        );
    }
    let index: std::collections::HashMap<u64, usize> =
        b.ids.iter().enumerate().map(|(r, &id)| (id, r)).collect();
    let pairs: Vec<(usize, usize)> = a
        .ids
        .iter()
        .enumerate()
        .filter_map(|(r, id)| index.get(id).map(|&q| (r, q)))
        .collect();
    Ok((0..nt)
        .map(|k| {
            let mut s = Separation {
                t_s: a.times_s[k],
                n: 0,
                mean_m: 0.0,
                rms_m: 0.0,
                max_m: 0.0,
                max_id: 0,
            };
            for &(r, q) in &pairs {
                let (i, j) = (a.at(r, k), b.at(q, k));
                let d = (a.x[i] - b.x[j]).hypot(a.y[i] - b.y[j]);
                if !d.is_finite() {
                    continue; // the cell does not exist at this time in one of the runs
                }
                s.n += 1;
                s.mean_m += d;
                s.rms_m += d * d;
                if d > s.max_m || s.n == 1 {
                    s.max_m = d;
                    s.max_id = a.ids[r];
                }
            }
            if s.n > 0 {
                s.mean_m /= s.n as f64;
                s.rms_m = (s.rms_m / s.n as f64).sqrt();
            }
            s
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_dir;
    use netcdf3::{DataType, FileReader};

    /// Two runs of three cells at two times; run b's cell 2 is 3-4-5 km off at the second
    /// time, cell 3 only in a, and cell 1 gone from b at the first time.
    #[test]
    fn separation_matches_cells_by_id_and_skips_missing_ones() {
        let start = chrono::NaiveDate::from_ymd_opt(2024, 1, 1)
            .unwrap()
            .and_hms_opt(0, 0, 0)
            .unwrap();
        let mk = |ids: Vec<u64>, x: Vec<f64>, y: Vec<f64>| Trajectories {
            ids,
            x,
            y,
            ..Trajectories::empty(start, vec![0.0, 43200.0])
        };
        // [trajectory][time]
        let a = mk(
            vec![1, 2, 3],
            vec![0.0, 10.0, 5.0, 5.0, 9.0, 9.0],
            vec![0.0, 0.0, 0.0, 0.0, 9.0, 9.0],
        );
        let b = mk(
            vec![2, 1],
            vec![5.0, 3005.0, f64::NAN, 10.0],
            vec![0.0, 4000.0, f64::NAN, 0.0],
        );
        let s = separation(&a, &b).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].n, s[0].max_m), (1, 0.0));
        assert_eq!((s[1].n, s[1].max_m, s[1].max_id), (2, 5000.0, 2));
        assert_eq!(s[1].mean_m, 2500.0);
        assert!((s[1].rms_m - 5000.0 / 2f64.sqrt()).abs() < 1e-9);
        // different output times are an error that says which
        let c = Trajectories {
            times_s: vec![0.0, 86400.0],
            ..b.clone()
        };
        let e = separation(&a, &c).unwrap_err().to_string();
        assert!(e.contains("output time 1"), "{e}");
    }

    /// Snapshot whose values are derived from (id, time) so they can be checked
    /// after reading back: var k of cell id at time t = 1000 k + 10 id + t.
    fn snap(time_s: f64, ids: &[u64]) -> Snapshot {
        let val = |k: f64| -> Vec<f64> {
            ids.iter()
                .map(|&id| 1000.0 * k + 10.0 * id as f64 + time_s)
                .collect()
        };
        Snapshot {
            time_s,
            ids: ids.to_vec(),
            x: val(0.0),
            y: val(1.0),
            lat: val(2.0),
            lon: val(3.0),
            u: val(4.0),
            v: val(5.0),
            h: val(6.0),
            a: val(7.0),
            area: val(8.0),
            origin: vec![],
        }
    }

    fn meta() -> TrajectoryMeta {
        TrajectoryMeta {
            title: "unit test".into(),
            start_iso: "2024-01-01T00:00:00".into(),
            source: "sphice test".into(),
            history: "cargo test".into(),
            extra: vec![("institution".into(), "nowhere".into())],
            regions: vec![],
        }
    }

    fn err_msg(r: Result<()>) -> String {
        format!("{:#}", r.expect_err("expected an error"))
    }

    #[test]
    fn write_and_read_back() {
        let dir = test_dir("traj");
        let path = dir.join("traj.nc");
        let mut w = TrajectoryWriter::new(meta());
        assert!(w.is_empty());
        // Cell 3 disappears after t=0; cell 9 appears at t=3600; 5 listed first
        // at t=0 but must be sorted after 2 within that first snapshot.
        w.push(snap(0.0, &[5, 2, 3])).unwrap();
        w.push(snap(3600.0, &[2, 9, 5])).unwrap();
        w.push(snap(7200.0, &[9, 2])).unwrap();
        assert_eq!(w.len(), 3);
        w.write(&path).unwrap();
        // No temp file left behind.
        let names: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert_eq!(names.len(), 1);

        let mut r = FileReader::open(&path).unwrap();
        let ds = r.data_set();
        assert_eq!(ds.dim_size("trajectory"), Some(4));
        assert_eq!(ds.dim_size("time"), Some(3));
        assert_eq!(
            ds.get_global_attr_as_string("Conventions").as_deref(),
            Some("CF-1.8")
        );
        assert_eq!(
            ds.get_global_attr_as_string("featureType").as_deref(),
            Some("trajectory")
        );
        assert_eq!(
            ds.get_global_attr_as_string("title").as_deref(),
            Some("unit test")
        );
        assert_eq!(
            ds.get_global_attr_as_string("institution").as_deref(),
            Some("nowhere")
        );
        assert_eq!(
            ds.get_var_attr_as_string("time", "units").as_deref(),
            Some("seconds since 2024-01-01 00:00:00")
        );
        assert_eq!(
            ds.get_var_attr_as_string("trajectory", "cf_role")
                .as_deref(),
            Some("trajectory_id")
        );
        assert_eq!(ds.var_data_type("trajectory"), Some(DataType::I32));
        for spec in DATA_VARS {
            assert_eq!(
                ds.get_var(spec.name).unwrap().dim_names(),
                vec!["trajectory".to_string(), "time".to_string()]
            );
            assert_eq!(
                ds.get_var_attr_f64(spec.name, "_FillValue"),
                Some(&[NC_FILL_F64][..])
            );
            assert!(ds.get_var_attr_as_string(spec.name, "units").is_some());
            assert!(ds.get_var_attr_as_string(spec.name, "long_name").is_some());
        }
        assert_eq!(
            ds.get_var_attr_as_string("x", "coordinates").as_deref(),
            Some("time lat lon")
        );
        assert_eq!(
            ds.get_var_attr_as_string("a", "standard_name").as_deref(),
            Some("sea_ice_area_fraction")
        );

        assert_eq!(r.read_var_f64("time").unwrap(), vec![0.0, 3600.0, 7200.0]);
        let ids = r.read_var_i32("trajectory").unwrap();
        assert_eq!(ids, vec![2, 3, 5, 9]);
        let times = [0.0, 3600.0, 7200.0];
        let present: [[bool; 3]; 4] = [
            [true, true, true],   // 2
            [true, false, false], // 3
            [true, true, false],  // 5
            [false, true, true],  // 9
        ];
        for (k, spec) in DATA_VARS.iter().enumerate() {
            let data = r.read_var_f64(spec.name).unwrap();
            assert_eq!(data.len(), 12);
            for (row, &id) in ids.iter().enumerate() {
                for (t, &time) in times.iter().enumerate() {
                    let got = data[row * 3 + t];
                    if present[row][t] {
                        let want = 1000.0 * k as f64 + 10.0 * id as f64 + time;
                        assert_eq!(got, want, "{} id {id} t {t}", spec.name);
                    } else {
                        assert_eq!(got, NC_FILL_F64, "{} id {id} t {t}", spec.name);
                    }
                }
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn rejects_mismatched_lengths() {
        let mut w = TrajectoryWriter::new(meta());
        let mut s = snap(0.0, &[1, 2]);
        s.h.pop();
        let msg = err_msg(w.push(s));
        assert!(
            msg.contains("`h` has 1 values but there are 2 ids"),
            "{msg}"
        );
        assert!(w.is_empty());
    }

    #[test]
    fn rejects_non_increasing_time() {
        let mut w = TrajectoryWriter::new(meta());
        w.push(snap(10.0, &[1])).unwrap();
        let msg = err_msg(w.push(snap(10.0, &[1])));
        assert!(msg.contains("strictly increasing"), "{msg}");
        let msg = err_msg(w.push(snap(5.0, &[1])));
        assert!(msg.contains("strictly increasing"), "{msg}");
        let msg = err_msg(w.push(snap(f64::NAN, &[1])));
        assert!(msg.contains("not finite"), "{msg}");
        assert_eq!(w.len(), 1);
    }

    #[test]
    fn rejects_nan_and_inf() {
        let mut w = TrajectoryWriter::new(meta());
        w.push(snap(0.0, &[1, 2])).unwrap();
        let mut s = snap(60.0, &[1, 7]);
        s.u[1] = f64::NAN;
        let msg = err_msg(w.push(s));
        assert!(msg.contains("snapshot 1"), "{msg}");
        assert!(msg.contains("`u`"), "{msg}");
        assert!(msg.contains("cell id 7"), "{msg}");
        let mut s = snap(60.0, &[1, 7]);
        s.area[0] = f64::INFINITY;
        let msg = err_msg(w.push(s));
        assert!(msg.contains("`area` is inf for cell id 1"), "{msg}");
        assert_eq!(w.len(), 1);
    }

    #[test]
    fn rejects_duplicate_ids() {
        let mut w = TrajectoryWriter::new(meta());
        let msg = err_msg(w.push(snap(0.0, &[4, 1, 4])));
        assert!(msg.contains("cell id 4 appears more than once"), "{msg}");
    }

    #[test]
    fn large_ids_use_f64() {
        let dir = test_dir("traj-big");
        let path = dir.join("big.nc");
        let big = i32::MAX as u64 + 10;
        let mut w = TrajectoryWriter::new(meta());
        w.push(snap(0.0, &[big, 1])).unwrap();
        w.write(&path).unwrap();
        let mut r = FileReader::open(&path).unwrap();
        assert_eq!(r.read_var_f64("trajectory").unwrap(), vec![1.0, big as f64]);

        let mut w = TrajectoryWriter::new(meta());
        w.push(snap(0.0, &[(1 << 53) + 1])).unwrap();
        let msg = err_msg(w.write(&dir.join("huge.nc")));
        assert!(msg.contains("too large"), "{msg}");
        assert!(!dir.join("huge.nc").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_errors_leave_no_file() {
        let dir = test_dir("traj-err");
        let path = dir.join("bad.nc");
        let msg = err_msg(TrajectoryWriter::new(meta()).write(&path));
        assert!(msg.contains("no snapshots"), "{msg}");
        assert!(msg.contains("bad.nc"), "{msg}");

        let mut m = meta();
        m.extra.push(("title".into(), "again".into()));
        let mut w = TrajectoryWriter::new(m);
        w.push(snap(0.0, &[1])).unwrap();
        let msg = err_msg(w.write(&path));
        assert!(msg.contains("extra global attribute \"title\""), "{msg}");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reference_time_parsing() {
        let f = |s: &str| cf_reference_time(s).unwrap();
        assert_eq!(f("2024-01-01T00:00:00"), "2024-01-01 00:00:00");
        assert_eq!(f("2024-03-05T06:07:08Z"), "2024-03-05 06:07:08");
        assert_eq!(f("2024-03-05T06:07:08+02:00"), "2024-03-05 04:07:08");
        assert_eq!(f("2024-03-05 06:07:08.5"), "2024-03-05 06:07:08.500");
        assert_eq!(f("2024-03-05"), "2024-03-05 00:00:00");
        assert!(cf_reference_time("yesterday").is_err());
    }
}
