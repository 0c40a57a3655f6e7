//! The Eulerian view of a run: SPH interpolation (eq 2) of the cells' u, v, h and A onto a
//! regular grid of the EPSG:3413 plane at each output time, and its CF-1.8 NetCDF file.
//!
//! The interpolation is Shepard-normalised, Σ a_j f_j W / Σ a_j W over the `neighbours` nearest
//! cells at length L, so a uniform field comes back exactly and a linear one to the asymmetry
//! of the neighbour set. A node gets a mask: ice-covered ocean, land, outside the domain, or
//! ocean farther than L from every cell (no ice there). Masked nodes hold the fill value.

use std::num::NonZero;
use std::path::Path;

use anyhow::{Context, Result, anyhow, ensure};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use netcdf3::{DataSet, Version};
use rayon::prelude::*;

use crate::config::{Config, KernelKind, format_time};
use crate::forcing::slp::GridSpec;
use crate::geo::{Basin, Projection};
use crate::io::trajectories::Trajectories;
use crate::io::write_atomic_with;
use crate::sph::{Gaussian, Kernel};

/// Mask values of the grid nodes.
pub mod mask {
    /// Ocean with cells within L: the fields hold values.
    pub const ICE: u8 = 0;
    /// Land.
    pub const LAND: u8 = 1;
    /// Outside the model domain.
    pub const OUTSIDE: u8 = 2;
    /// Ocean inside the domain, but farther than L from every cell.
    pub const NO_CELLS: u8 = 3;
}

/// Fill value of the gridded fields.
pub const FILL: f32 = -9999.0;

/// A regular grid of `spacing` whose nodes are multiples of the spacing (so grids of different
/// runs line up), covering `bbox` = (xmin, xmax, ymin, ymax).
pub fn aligned_grid(bbox: (f64, f64, f64, f64), spacing: f64) -> GridSpec {
    let (x0, x1, y0, y1) = bbox;
    let (i0, i1) = ((x0 / spacing).floor(), (x1 / spacing).ceil());
    let (j0, j1) = ((y0 / spacing).floor(), (y1 / spacing).ceil());
    GridSpec {
        x0: i0 * spacing,
        y0: j0 * spacing,
        dx: spacing,
        nx: (i1 - i0) as usize + 1,
        ny: (j1 - j0) as usize + 1,
    }
}

/// The cells of one output time, with the fields to interpolate.
pub struct Snapshot<'a> {
    /// Positions, m.
    pub xy: &'a [[f64; 2]],
    /// Areas, m².
    pub area: &'a [f64],
    /// Fields, one value per cell each.
    pub fields: &'a [&'a [f64]],
}

/// Shepard-normalised SPH interpolation of each field to every node with `needed[n]`; `None`
/// where the nearest cell is farther than L.
pub fn interpolate_nodes(
    grid: &GridSpec,
    needed: &[bool],
    snap: &Snapshot,
    length: f64,
    neighbours: usize,
) -> Vec<Option<Vec<f64>>> {
    let n_nodes = grid.nx * grid.ny;
    if snap.xy.is_empty() {
        return vec![None; n_nodes];
    }
    let tree: ImmutableKdTree<f64, 2> =
        ImmutableKdTree::new_from_slice(snap.xy).expect("fewer than 2^32 cells");
    let kern = Gaussian::new(KernelKind::Gaussian, length);
    let k = NonZero::new(neighbours.clamp(1, snap.xy.len())).expect("at least one");
    (0..n_nodes)
        .into_par_iter()
        .map(|n| {
            if !needed[n] {
                return None;
            }
            let p = [
                grid.x0 + (n % grid.nx) as f64 * grid.dx,
                grid.y0 + (n / grid.nx) as f64 * grid.dx,
            ];
            let found = tree
                .query(&p)
                .nearest_n::<SquaredEuclidean<f64>>(k)
                .execute();
            if found.first().is_none_or(|r| r.distance > length * length) {
                return None;
            }
            let mut sums = vec![0.0; snap.fields.len()];
            let mut ws = 0.0;
            for r in &found {
                let j = r.item as usize;
                let w = snap.area[j] * kern.w(r.distance);
                ws += w;
                for (s, f) in sums.iter_mut().zip(snap.fields) {
                    *s += w * f[j];
                }
            }
            (ws > 0.0).then(|| sums.iter().map(|s| s / ws).collect())
        })
        .collect()
}

/// The gridded fields of a run.
pub struct GridFields {
    /// The grid.
    pub grid: GridSpec,
    /// Run start.
    pub start: chrono::NaiveDateTime,
    /// Times, s since the start.
    pub times_s: Vec<f64>,
    /// Node mask ([`mask`]), per time [time][y][x].
    pub mask: Vec<u8>,
    /// Static mask: land and outside, [y][x].
    pub static_mask: Vec<u8>,
    /// u, v, h, a per time [time][y][x], NaN where masked.
    pub values: [Vec<f64>; 4],
    /// SPH length used, m.
    pub length_m: f64,
    /// Daily fields ([`grid_daily`]): divergence and maximum shear rate of the daily-mean
    /// velocity per time [time][y][x], 1/s, NaN where a centred difference lacks a node.
    pub deformation: Option<[Vec<f64>; 2]>,
}

/// Parse a length such as `25km`, `25 km`, `500m` or `25000` (metres).
pub fn parse_length(s: &str) -> Result<f64> {
    let t = s.trim().to_lowercase();
    let (num, scale) = if let Some(n) = t.strip_suffix("km") {
        (n, 1000.0)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 1.0)
    } else {
        (t.as_str(), 1.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| anyhow!("`{s}` is not a length (e.g. 25km, 500m, 25000)"))?;
    ensure!(
        v.is_finite() && v > 0.0,
        "the length `{s}` must be positive"
    );
    Ok(v * scale)
}

/// A run directory's configuration, basin and trajectories.
fn read_run(dir: &Path) -> Result<(Config, Basin, Trajectories)> {
    let cfg = Config::read(&dir.join("config.toml"), &[])
        .with_context(|| format!("{} is not a run directory", dir.display()))?;
    let basin = crate::scenario::basin(&cfg)?;
    let traj = Trajectories::read(&dir.join("trajectories.nc"))?;
    Ok((cfg, basin, traj))
}

/// Grid the run in `dir` and write `out` (default `dir/grid.nc`); returns the fields.
pub fn grid_dir(
    dir: &Path,
    spacing: f64,
    length: Option<f64>,
    every: usize,
    out: Option<&Path>,
) -> Result<GridFields> {
    let (cfg, basin, traj) = read_run(dir)?;
    let times: Vec<usize> = (0..traj.times_s.len()).step_by(every.max(1)).collect();
    let g = grid_run(&cfg, &basin, &traj, spacing, length, &times)?;
    let proj = Projection::from_section(&cfg.geo);
    let path = out.map_or_else(|| dir.join("grid.nc"), Path::to_path_buf);
    write_grid_nc(
        &path,
        &g,
        &proj,
        &format!(
            "sphice run {} on a {} km grid",
            cfg.scenario.name,
            spacing / 1e3
        ),
    )?;
    Ok(g)
}

/// Names, units and long names of the gridded variables.
pub const VARS: [(&str, &str, &str, Option<&str>); 4] = [
    ("u", "m s-1", "ice velocity x component (plane axes)", None),
    ("v", "m s-1", "ice velocity y component (plane axes)", None),
    (
        "h",
        "m",
        "mean ice thickness (volume per unit area)",
        Some("sea_ice_thickness"),
    ),
    ("a", "1", "ice compactness", Some("sea_ice_area_fraction")),
];

/// The deformation variables of the daily grid ([`grid_daily`]).
pub const DAILY_VARS: [(&str, &str, &str, Option<&str>); 2] = [
    (
        "div",
        "s-1",
        "divergence of the daily-mean ice velocity (centred differences on the grid)",
        Some("divergence_of_sea_ice_velocity"),
    ),
    (
        "shear",
        "s-1",
        "maximum shear rate of the daily-mean ice velocity, sqrt((ux - vy)^2 + (uy + vx)^2)",
        None,
    ),
];

/// Interpolate a run's trajectories to a grid of `spacing` over its domain at the output times
/// `times` (indices into the trajectory times).
pub fn grid_run(
    cfg: &Config,
    basin: &Basin,
    traj: &Trajectories,
    spacing: f64,
    length: Option<f64>,
    times: &[usize],
) -> Result<GridFields> {
    ensure!(spacing > 0.0, "the grid spacing must be positive");
    let length = length.unwrap_or(cfg.sph.length_scale_m.unwrap_or(1.5 * cfg.grid.dx_m));
    let bbox = basin_bbox(basin, cfg);
    let grid = aligned_grid(bbox, spacing);
    let n_nodes = grid.nx * grid.ny;
    ensure!(
        n_nodes <= 50_000_000,
        "a {spacing} m grid over the domain has {n_nodes} nodes (limit 5e7)"
    );
    let static_mask: Vec<u8> = (0..n_nodes)
        .into_par_iter()
        .map(|n| {
            let (x, y) = (
                grid.x0 + (n % grid.nx) as f64 * grid.dx,
                grid.y0 + (n / grid.nx) as f64 * grid.dx,
            );
            if !basin.contains(x, y) {
                mask::OUTSIDE
            } else if basin.is_land(x, y) {
                mask::LAND
            } else {
                mask::ICE
            }
        })
        .collect();
    let needed: Vec<bool> = static_mask.iter().map(|&m| m == mask::ICE).collect();
    let mut out = GridFields {
        grid,
        start: traj.start,
        times_s: vec![],
        mask: vec![],
        static_mask: static_mask.clone(),
        values: Default::default(),
        length_m: length,
        deformation: None,
    };
    let total = n_nodes * times.len();
    out.mask.reserve_exact(total);
    for v in out.values.iter_mut() {
        v.reserve_exact(total);
    }
    for &k in times {
        ensure!(
            k < traj.times_s.len(),
            "output time {k} asked for; the run has {}",
            traj.times_s.len()
        );
        let (mut xy, mut area) = (vec![], vec![]);
        let mut fields: [Vec<f64>; 4] = Default::default();
        for r in 0..traj.ids.len() {
            let i = traj.at(r, k);
            if !(traj.x[i].is_finite() && traj.y[i].is_finite()) {
                continue;
            }
            xy.push([traj.x[i], traj.y[i]]);
            area.push(traj.area[i]);
            for (f, src) in fields.iter_mut().zip([&traj.u, &traj.v, &traj.h, &traj.a]) {
                f.push(src[i]);
            }
        }
        let refs: Vec<&[f64]> = fields.iter().map(Vec::as_slice).collect();
        let snap = Snapshot {
            xy: &xy,
            area: &area,
            fields: &refs,
        };
        out.push_time(traj.times_s[k], &needed, &snap, cfg.sph.neighbours);
    }
    Ok(out)
}

impl GridFields {
    /// Interpolate one snapshot of cells (fields u, v, h, a) to the nodes and append it as the
    /// time `t` (s since the start).
    fn push_time(&mut self, t: f64, needed: &[bool], snap: &Snapshot, neighbours: usize) {
        let nodes = interpolate_nodes(&self.grid, needed, snap, self.length_m, neighbours);
        self.times_s.push(t);
        for (n, node) in nodes.iter().enumerate() {
            match node {
                Some(v) => {
                    self.mask.push(mask::ICE);
                    for (dst, val) in self.values.iter_mut().zip(v) {
                        dst.push(*val);
                    }
                }
                None => {
                    self.mask.push(if self.static_mask[n] == mask::ICE {
                        mask::NO_CELLS
                    } else {
                        self.static_mask[n]
                    });
                    for dst in self.values.iter_mut() {
                        dst.push(f64::NAN);
                    }
                }
            }
        }
    }
}

/// Divergence and maximum shear rate, 1/s, of the velocity (u, v) on `grid` (one time, [y][x]):
/// centred differences, NaN where a neighbour node has no value.
/// D = ∂u/∂x + ∂v/∂y; shear = √((∂u/∂x − ∂v/∂y)² + (∂u/∂y + ∂v/∂x)²).
pub fn deformation(grid: &GridSpec, u: &[f64], v: &[f64]) -> [Vec<f64>; 2] {
    let (nx, ny) = (grid.nx, grid.ny);
    let mut div = vec![f64::NAN; nx * ny];
    let mut shear = vec![f64::NAN; nx * ny];
    let h2 = 2.0 * grid.dx;
    for j in 1..ny.saturating_sub(1) {
        for i in 1..nx.saturating_sub(1) {
            let n = j * nx + i;
            let (e, w, no, s) = (n + 1, n - 1, n + nx, n - nx);
            if [e, w, no, s]
                .iter()
                .any(|&k| !(u[k].is_finite() && v[k].is_finite()))
            {
                continue;
            }
            let ux = (u[e] - u[w]) / h2;
            let uy = (u[no] - u[s]) / h2;
            let vx = (v[e] - v[w]) / h2;
            let vy = (v[no] - v[s]) / h2;
            div[n] = ux + vy;
            shear[n] = (ux - vy).hypot(uy + vx);
        }
    }
    [div, shear]
}

/// Daily fields of a run (`sphice grid --daily`): for each day from 00 UTC to 00 UTC in the
/// trajectories, the cells' daily-mean velocity (displacement over the day / 86 400 s) and
/// their mid-day h and A at the mid-day positions (as validation uses them), interpolated to
/// the grid, with the divergence and maximum shear rate of the gridded daily velocity. Times
/// are the days' middles.
pub fn grid_daily(
    cfg: &Config,
    basin: &Basin,
    traj: &Trajectories,
    spacing: f64,
    length: Option<f64>,
) -> Result<GridFields> {
    let mut out = grid_run(cfg, basin, traj, spacing, length, &[])?;
    let days = crate::io::daily::model_days(traj);
    ensure!(
        !days.is_empty(),
        "the run has no whole day from 00 UTC to 00 UTC: no daily fields"
    );
    let needed: Vec<bool> = out.static_mask.iter().map(|&m| m == mask::ICE).collect();
    let nn = out.grid.nx * out.grid.ny;
    // derivatives need a neighbour set that is not truncated inside the kernel: every cell
    // within 4L (on the initial lattice's density), where the Gaussian is down to e^-16
    let reach = 4.0 * out.length_m / cfg.grid.dx_m;
    let neighbours = cfg
        .sph
        .neighbours
        .max((std::f64::consts::PI * reach * reach).ceil() as usize);
    let mut def: [Vec<f64>; 2] = Default::default();
    for (t0, day) in &days {
        let (u, v): (Vec<f64>, Vec<f64>) = day.vel.iter().map(|c| (c[0], c[1])).unzip();
        let fields: [&[f64]; 4] = [&u, &v, &day.h, &day.a];
        let snap = Snapshot {
            xy: &day.xy,
            area: &day.area,
            fields: &fields,
        };
        let mid = (*t0 - traj.start).num_milliseconds() as f64 / 1e3 + crate::config::DAY_S / 2.0;
        out.push_time(mid, &needed, &snap, neighbours);
        let k = out.times_s.len() - 1;
        let [d, s] = deformation(
            &out.grid,
            &out.values[0][k * nn..(k + 1) * nn],
            &out.values[1][k * nn..(k + 1) * nn],
        );
        def[0].extend(d);
        def[1].extend(s);
    }
    out.deformation = Some(def);
    Ok(out)
}

/// Grid the run in `dir` by day ([`grid_daily`]) and write `out` (default
/// `dir/grid_daily.nc`).
pub fn grid_daily_dir(
    dir: &Path,
    spacing: f64,
    length: Option<f64>,
    out: Option<&Path>,
) -> Result<GridFields> {
    let (cfg, basin, traj) = read_run(dir)?;
    let g = grid_daily(&cfg, &basin, &traj, spacing, length)?;
    let proj = Projection::from_section(&cfg.geo);
    let path = out.map_or_else(|| dir.join("grid_daily.nc"), Path::to_path_buf);
    write_grid_nc(
        &path,
        &g,
        &proj,
        &format!(
            "sphice run {}: daily-mean velocity and deformation on a {} km grid",
            cfg.scenario.name,
            spacing / 1e3
        ),
    )?;
    Ok(g)
}

fn basin_bbox(basin: &Basin, cfg: &Config) -> (f64, f64, f64, f64) {
    let poly = &basin.polygon;
    if poly.len() >= 3 {
        poly.iter().fold(
            (f64::MAX, f64::MIN, f64::MAX, f64::MIN),
            |(a, b, c, d), p| (a.min(p[0]), b.max(p[0]), c.min(p[1]), d.max(p[1])),
        )
    } else {
        let g = &cfg.grid;
        let (x1, y1) = (
            g.x0_m + (g.nx.max(1) - 1) as f64 * g.dx_m,
            g.y0_m + (g.ny.max(1) - 1) as f64 * g.dx_m,
        );
        (g.x0_m, x1, g.y0_m, y1)
    }
}

fn nc_err(e: impl std::fmt::Debug) -> anyhow::Error {
    anyhow!("NetCDF: {e:?}")
}

/// Write `grid.nc`: CF-1.8, dimensions (time, y, x), a `polar_stereographic` grid mapping with
/// the EPSG:3413 parameters, x/y projection coordinates, 2-D lat/lon and the mask.
pub fn write_grid_nc(path: &Path, g: &GridFields, proj: &Projection, title: &str) -> Result<()> {
    let ell = proj
        .ellipsoid()
        .ok_or_else(|| anyhow!("gridded output needs the polar-stereographic projection"))?;
    let (nx, ny, nt) = (g.grid.nx, g.grid.ny, g.times_s.len());
    let mut ds = DataSet::new();
    ds.add_fixed_dim("time", nt).map_err(nc_err)?;
    ds.add_fixed_dim("y", ny).map_err(nc_err)?;
    ds.add_fixed_dim("x", nx).map_err(nc_err)?;
    ds.add_global_attr_string("Conventions", "CF-1.8")
        .map_err(nc_err)?;
    ds.add_global_attr_string("title", title).map_err(nc_err)?;
    ds.add_global_attr_string("source", format!("sphice {}", crate::VERSION))
        .map_err(nc_err)?;
    ds.add_global_attr_string(
        "comment",
        format!(
            "Shepard-normalised SPH interpolation (Lindsay & Stern 2004 eq 2) of the cells, L = {} m",
            g.length_m
        ),
    )
    .map_err(nc_err)?;
    let s = |ds: &mut DataSet, v: &str, a: &str, val: &str| {
        ds.add_var_attr_string(v, a, val).map_err(nc_err)
    };
    ds.add_var_f64("time", &["time"]).map_err(nc_err)?;
    s(&mut ds, "time", "standard_name", "time")?;
    s(
        &mut ds,
        "time",
        "units",
        &format!("seconds since {}", format_time(g.start).replace('T', " ")),
    )?;
    s(&mut ds, "time", "calendar", "standard")?;
    s(&mut ds, "time", "axis", "T")?;
    for (name, std, axis) in [
        ("x", "projection_x_coordinate", "X"),
        ("y", "projection_y_coordinate", "Y"),
    ] {
        ds.add_var_f64(name, &[name]).map_err(nc_err)?;
        s(&mut ds, name, "standard_name", std)?;
        s(&mut ds, name, "units", "m")?;
        s(&mut ds, name, "axis", axis)?;
    }
    ds.add_var_i32::<&str>("polar_stereographic", &[])
        .map_err(nc_err)?;
    let gm = "polar_stereographic";
    s(&mut ds, gm, "grid_mapping_name", "polar_stereographic")?;
    let f = 1.0 / (1.0 - (1.0 - ell.e * ell.e).sqrt());
    for (a, v) in [
        ("straight_vertical_longitude_from_pole", -45.0),
        ("standard_parallel", 70.0),
        ("latitude_of_projection_origin", 90.0),
        ("false_easting", 0.0),
        ("false_northing", 0.0),
        ("semi_major_axis", ell.a),
        ("inverse_flattening", f),
    ] {
        ds.add_var_attr_f64(gm, a, vec![v]).map_err(nc_err)?;
    }
    if ell == crate::geo::Ellipsoid::WGS84 {
        s(&mut ds, gm, "crs_wkt", EPSG3413_WKT)?;
        s(&mut ds, gm, "spatial_ref", EPSG3413_WKT)?;
        s(&mut ds, gm, "epsg_code", "EPSG:3413")?;
    }
    for (name, std, units) in [
        ("lat", "latitude", "degrees_north"),
        ("lon", "longitude", "degrees_east"),
    ] {
        ds.add_var_f64(name, &["y", "x"]).map_err(nc_err)?;
        s(&mut ds, name, "standard_name", std)?;
        s(&mut ds, name, "units", units)?;
    }
    ds.add_var_i8("mask", &["time", "y", "x"]).map_err(nc_err)?;
    s(&mut ds, "mask", "long_name", "node mask")?;
    ds.add_var_attr_i8("mask", "flag_values", vec![0, 1, 2, 3])
        .map_err(nc_err)?;
    s(
        &mut ds,
        "mask",
        "flag_meanings",
        "ice land outside_domain no_cells_within_L",
    )?;
    s(&mut ds, "mask", "grid_mapping", gm)?;
    s(&mut ds, "mask", "coordinates", "lat lon")?;
    let daily = g.deformation.is_some();
    let extra = if daily { &DAILY_VARS[..] } else { &[] };
    for (k, &(name, units, long, std)) in VARS.iter().chain(extra).enumerate() {
        ds.add_var_f32(name, &["time", "y", "x"]).map_err(nc_err)?;
        s(&mut ds, name, "units", units)?;
        let long = if daily && k < 2 {
            format!("daily-mean {long}, from the cells' displacement over the day")
        } else {
            long.to_string()
        };
        s(&mut ds, name, "long_name", &long)?;
        if let Some(st) = std {
            s(&mut ds, name, "standard_name", st)?;
        }
        if daily {
            s(
                &mut ds,
                name,
                "cell_methods",
                "time: mean (interval: 1 day)",
            )?;
        }
        s(&mut ds, name, "grid_mapping", gm)?;
        s(&mut ds, name, "coordinates", "lat lon")?;
        ds.add_var_attr_f32(name, "_FillValue", vec![FILL])
            .map_err(nc_err)?;
    }
    let xs: Vec<f64> = (0..nx).map(|i| g.grid.x0 + i as f64 * g.grid.dx).collect();
    let ys: Vec<f64> = (0..ny).map(|j| g.grid.y0 + j as f64 * g.grid.dx).collect();
    let (mut lat, mut lon) = (Vec::with_capacity(nx * ny), Vec::with_capacity(nx * ny));
    for y in &ys {
        for x in &xs {
            let (a, b) = proj.to_latlon(*x, *y);
            lat.push(a);
            lon.push(b);
        }
    }
    write_atomic_with(path, |tmp| {
        let (mut w, mut buf) = crate::io::netcdf3_writer(tmp)?;
        if w.set_def(&ds, Version::Classic, 0).is_err() {
            drop(w);
            (w, buf) = crate::io::netcdf3_writer(tmp)?;
            w.set_def(&ds, Version::Offset64Bit, 0).map_err(nc_err)?;
        }
        w.write_var_f64("time", &g.times_s).map_err(nc_err)?;
        w.write_var_f64("x", &xs).map_err(nc_err)?;
        w.write_var_f64("y", &ys).map_err(nc_err)?;
        w.write_var_i32("polar_stereographic", &[0])
            .map_err(nc_err)?;
        w.write_var_f64("lat", &lat).map_err(nc_err)?;
        w.write_var_f64("lon", &lon).map_err(nc_err)?;
        let m: Vec<i8> = g.mask.iter().map(|&v| v as i8).collect();
        w.write_var_i8("mask", &m).map_err(nc_err)?;
        let fields = g.values.iter().chain(g.deformation.iter().flatten());
        for ((name, ..), vals) in VARS.iter().chain(extra).zip(fields) {
            let v: Vec<f32> = vals
                .iter()
                .map(|x| if x.is_finite() { *x as f32 } else { FILL })
                .collect();
            w.write_var_f32(name, &v)
                .map_err(nc_err)
                .with_context(|| format!("writing `{name}`"))?;
        }
        w.close().map_err(nc_err)?;
        buf.finish()
    })
}

/// OGC WKT of EPSG:3413 (WGS 84 / NSIDC Sea Ice Polar Stereographic North).
pub const EPSG3413_WKT: &str = r#"PROJCS["WGS 84 / NSIDC Sea Ice Polar Stereographic North",GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563,AUTHORITY["EPSG","7030"]],AUTHORITY["EPSG","6326"]],PRIMEM["Greenwich",0,AUTHORITY["EPSG","8901"]],UNIT["degree",0.0174532925199433,AUTHORITY["EPSG","9122"]],AUTHORITY["EPSG","4326"]],PROJECTION["Polar_Stereographic"],PARAMETER["latitude_of_origin",70],PARAMETER["central_meridian",-45],PARAMETER["false_easting",0],PARAMETER["false_northing",0],UNIT["metre",1,AUTHORITY["EPSG","9001"]],AXIS["Easting",SOUTH],AXIS["Northing",SOUTH],AUTHORITY["EPSG","3413"]]"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_parse_with_units() {
        assert_eq!(parse_length("25km").unwrap(), 25e3);
        assert_eq!(parse_length("25 km").unwrap(), 25e3);
        assert_eq!(parse_length("500m").unwrap(), 500.0);
        assert_eq!(parse_length("25000").unwrap(), 25e3);
        assert!(parse_length("-5km").is_err() && parse_length("far").is_err());
    }

    #[test]
    fn aligned_grids_line_up_on_multiples_of_the_spacing() {
        let g = aligned_grid((-1010e3, 990e3, 5e3, 260e3), 25e3);
        assert_eq!((g.x0, g.y0), (-1025e3, 0.0));
        assert_eq!((g.nx, g.ny), (82, 12));
    }

    #[test]
    fn a_linear_field_carried_by_cells_is_recovered_on_the_grid() {
        // cells on a 100-km lattice carry f = 3 + 2e-6 x − 1e-6 y; the grid is 25 km
        let mut xy = vec![];
        for i in -15..=15 {
            for j in -15..=15 {
                xy.push([i as f64 * 100e3, j as f64 * 100e3]);
            }
        }
        let f: Vec<f64> = xy.iter().map(|p| 3.0 + 2e-6 * p[0] - 1e-6 * p[1]).collect();
        let area = vec![1e10; xy.len()];
        let grid = aligned_grid((-1000e3, 1000e3, -1000e3, 1000e3), 25e3);
        let needed = vec![true; grid.nx * grid.ny];
        let fields = [f.as_slice()];
        let snap = Snapshot {
            xy: &xy,
            area: &area,
            fields: &fields,
        };
        let out = interpolate_nodes(&grid, &needed, &snap, 150e3, 20);
        let mut worst: f64 = 0.0;
        for (n, v) in out.iter().enumerate() {
            let (x, y) = (
                grid.x0 + (n % grid.nx) as f64 * grid.dx,
                grid.y0 + (n / grid.nx) as f64 * grid.dx,
            );
            let want = 3.0 + 2e-6 * x - 1e-6 * y;
            worst = worst.max((v.as_ref().unwrap()[0] - want).abs());
        }
        // the field spans 3 ± 3 over the grid; the nearest-20 set is not centred on a node
        // between cells, which biases a Shepard sum by a fraction of the gradient × spacing
        assert!(worst < 0.02, "worst error {worst}");
        // far from every cell: no value
        let far = aligned_grid((3000e3, 3100e3, 0.0, 100e3), 50e3);
        let out = interpolate_nodes(&far, &vec![true; far.nx * far.ny], &snap, 150e3, 20);
        assert!(out.iter().all(Option::is_none));
    }

    /// Cells on a 100-km lattice drift for a day in a linear velocity field U(x) = U₀ + A x.
    /// Their daily-mean velocity is U(x₀), at the mid-day position m = x₀ + U(x₀)·½day, so as a
    /// function of m its gradient is G = A (I + ½day·A)⁻¹ exactly. The daily grid recovers the
    /// divergence G₁₁ + G₂₂ and the shear √((G₁₁ − G₂₂)² + (G₁₂ + G₂₁)²) in the interior.
    #[test]
    fn daily_deformation_of_a_linear_drift_is_the_velocity_gradient() {
        let a = [[2e-7, 3e-7], [-1e-7, -0.5e-7]];
        let u0 = [0.1, -0.05];
        let half = crate::config::DAY_S / 2.0;
        let vel = |p: [f64; 2]| {
            [
                u0[0] + a[0][0] * p[0] + a[0][1] * p[1],
                u0[1] + a[1][0] * p[0] + a[1][1] * p[1],
            ]
        };
        let start = chrono::NaiveDate::from_ymd_opt(2024, 1, 1)
            .unwrap()
            .and_hms_opt(0, 0, 0)
            .unwrap();
        let mut t = Trajectories::empty(start, vec![0.0, half, 2.0 * half]);
        for i in -20..=20 {
            for j in -20..=20 {
                let p0 = [i as f64 * 100e3, j as f64 * 100e3];
                let w = vel(p0);
                t.ids.push(t.ids.len() as u64);
                for &s in &t.times_s.clone() {
                    t.x.push(p0[0] + w[0] * s);
                    t.y.push(p0[1] + w[1] * s);
                    t.u.push(w[0]);
                    t.v.push(w[1]);
                    t.h.push(2.0);
                    t.a.push(1.0);
                    t.area.push(1e10);
                }
            }
        }
        let mut cfg = Config::from_toml_str("", &[]).unwrap();
        cfg.grid.dx_m = 100e3;
        cfg.grid.nx = 41;
        cfg.grid.ny = 41;
        cfg.grid.x0_m = -2000e3;
        cfg.grid.y0_m = -2000e3;
        let basin = crate::scenario::basin(&cfg).unwrap();
        let g = grid_daily(&cfg, &basin, &t, 25e3, Some(150e3)).unwrap();
        assert_eq!(g.times_s, [half]);
        // G = A (I + ½day A)⁻¹
        let m = [
            [1.0 + half * a[0][0], half * a[0][1]],
            [half * a[1][0], 1.0 + half * a[1][1]],
        ];
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let inv = [
            [m[1][1] / det, -m[0][1] / det],
            [-m[1][0] / det, m[0][0] / det],
        ];
        let gm = |r: usize, c: usize| a[r][0] * inv[0][c] + a[r][1] * inv[1][c];
        let div = gm(0, 0) + gm(1, 1);
        let shear = (gm(0, 0) - gm(1, 1)).hypot(gm(0, 1) + gm(1, 0));
        let [d, s] = g.deformation.as_ref().unwrap();
        let (mut worst_d, mut worst_s, mut n) = (0.0f64, 0.0f64, 0);
        for (k, (dv, sv)) in d.iter().zip(s).enumerate() {
            let (x, y) = (
                g.grid.x0 + (k % g.grid.nx) as f64 * g.grid.dx,
                g.grid.y0 + (k / g.grid.nx) as f64 * g.grid.dx,
            );
            if x.abs().max(y.abs()) < 1000e3 {
                worst_d = worst_d.max((dv - div).abs() / div.abs());
                worst_s = worst_s.max((sv - shear).abs() / shear);
                n += 1;
            }
        }
        assert!(n > 5000, "{n} interior nodes");
        eprintln!("worst relative error: divergence {worst_d:.2e}, shear {worst_s:.2e}");
        assert!(
            worst_d < 1e-3 && worst_s < 1e-3,
            "divergence {worst_d}, shear {worst_s}"
        );
        // a missing neighbour node gives no value, not a one-sided guess
        let mut u = vec![1.0; 9];
        u[1] = f64::NAN;
        let [d, s] = deformation(&aligned_grid((0.0, 2.0, 0.0, 2.0), 1.0), &u, &[0.0; 9]);
        assert!(d[4].is_nan() && s[4].is_nan());
    }
}
