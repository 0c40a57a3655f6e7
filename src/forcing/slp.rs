//! Geostrophic wind from buoy pressures (docs/model.md §7.2; Lindsay & Stern 2004 §2h): every 12 h the
//! sea-level pressure at the buoys is analysed onto a polar-stereographic grid by a thin-plate
//! spline, as the IABP SLP product is made, and the geostrophic wind follows from its gradient
//! with f and the map factor at each node. The result is a [`GriddedField`], interpolated
//! bilinearly in space and linearly in time.

use anyhow::{Result, bail};
use chrono::NaiveDateTime;
use rayon::prelude::*;

use super::VectorField;
use crate::geo::{Projection, coriolis};
use crate::io::iabp::BuoyRecord;

/// Length unit of the spline's internal coordinates, m (conditioning).
const SCALE: f64 = 1e6;

/// φ(r) = r² ln r, the thin-plate kernel (0 at r = 0).
fn tps_kernel(r2: f64) -> f64 {
    if r2 > 0.0 { 0.5 * r2 * r2.ln() } else { 0.0 }
}

/// A 2-D thin-plate smoothing spline f(x) = Σ w_i φ(|x − x_i|) + a0 + a1 x + a2 y.
#[derive(Debug, Clone)]
pub struct ThinPlate {
    pts: Vec<[f64; 2]>,
    w: Vec<f64>,
    a: [f64; 3],
    mean: f64,
}

/// Solve A x = b in place by Gaussian elimination with partial pivoting; None if singular.
fn solve(mut a: Vec<f64>, mut b: Vec<f64>, n: usize) -> Option<Vec<f64>> {
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i * n + c].abs().total_cmp(&a[j * n + c].abs()))?;
        if a[p * n + c].abs() < 1e-300 {
            return None;
        }
        if p != c {
            for k in 0..n {
                a.swap(c * n + k, p * n + k);
            }
            b.swap(c, p);
        }
        for r in c + 1..n {
            let f = a[r * n + c] / a[c * n + c];
            if f != 0.0 {
                for k in c..n {
                    a[r * n + k] -= f * a[c * n + k];
                }
                b[r] -= f * b[c];
            }
        }
    }
    for c in (0..n).rev() {
        let mut s = b[c];
        for k in c + 1..n {
            s -= a[c * n + k] * b[k];
        }
        b[c] = s / a[c * n + c];
    }
    Some(b)
}

impl ThinPlate {
    /// Fit values at points (m) with smoothing λ (0 interpolates; > 0 smooths and tolerates
    /// coincident points).
    pub fn fit(pts: &[[f64; 2]], vals: &[f64], smoothing: f64) -> Result<ThinPlate> {
        let n = pts.len();
        if n < 3 || vals.len() != n {
            bail!("a thin-plate spline needs at least 3 points with values, got {n}");
        }
        let p: Vec<[f64; 2]> = pts.iter().map(|q| [q[0] / SCALE, q[1] / SCALE]).collect();
        let mean = vals.iter().sum::<f64>() / n as f64;
        let m = n + 3;
        let mut a = vec![0.0; m * m];
        let mut b = vec![0.0; m];
        for i in 0..n {
            for j in 0..n {
                let (dx, dy) = (p[i][0] - p[j][0], p[i][1] - p[j][1]);
                a[i * m + j] = tps_kernel(dx * dx + dy * dy);
            }
            a[i * m + i] += smoothing;
            for (k, v) in [1.0, p[i][0], p[i][1]].into_iter().enumerate() {
                a[i * m + n + k] = v;
                a[(n + k) * m + i] = v;
            }
            b[i] = vals[i] - mean;
        }
        let Some(x) = solve(a, b, m) else {
            bail!(
                "the thin-plate system of {n} points is singular (coincident points? use smoothing > 0)"
            );
        };
        Ok(ThinPlate {
            pts: p,
            w: x[..n].to_vec(),
            a: [x[n], x[n + 1], x[n + 2]],
            mean,
        })
    }

    /// Value at (x, y), m.
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        let (x, y) = (x / SCALE, y / SCALE);
        let mut s = self.mean + self.a[0] + self.a[1] * x + self.a[2] * y;
        for (p, w) in self.pts.iter().zip(&self.w) {
            let (dx, dy) = (x - p[0], y - p[1]);
            s += w * tps_kernel(dx * dx + dy * dy);
        }
        s
    }
}

/// A regular grid in the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// x of node (0, 0), m.
    pub x0: f64,
    /// y of node (0, 0), m.
    pub y0: f64,
    /// Spacing, m.
    pub dx: f64,
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
}

/// A vector field on a regular grid at a sequence of times.
#[derive(Debug, Clone)]
pub struct GriddedField {
    /// The grid.
    pub grid: GridSpec,
    /// Times of the records, s since the run start, increasing.
    pub times: Vec<f64>,
    /// Values [time][j][i], m/s.
    pub data: Vec<[f64; 2]>,
}

impl GriddedField {
    fn bilinear(&self, k: usize, x: f64, y: f64) -> [f64; 2] {
        let g = &self.grid;
        let fx = ((x - g.x0) / g.dx).clamp(0.0, (g.nx - 1) as f64);
        let fy = ((y - g.y0) / g.dx).clamp(0.0, (g.ny - 1) as f64);
        let (i, j) = ((fx as usize).min(g.nx - 2), (fy as usize).min(g.ny - 2));
        let (sx, sy) = (fx - i as f64, fy - j as f64);
        let at = |i: usize, j: usize| self.data[(k * g.ny + j) * g.nx + i];
        let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
        let mut out = [0.0; 2];
        for m in 0..2 {
            out[m] =
                (1.0 - sy) * ((1.0 - sx) * a[m] + sx * b[m]) + sy * ((1.0 - sx) * c[m] + sx * d[m]);
        }
        out
    }
}

impl VectorField for GriddedField {
    fn at(&self, t: f64, x: f64, y: f64) -> [f64; 2] {
        let n = self.times.len();
        if n == 1 {
            return self.bilinear(0, x, y);
        }
        let k = self.times.partition_point(|&s| s <= t).clamp(1, n - 1);
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let (a, b) = (self.bilinear(k - 1, x, y), self.bilinear(k, x, y));
        [(1.0 - s) * a[0] + s * b[0], (1.0 - s) * a[1] + s * b[1]]
    }
    fn is_steady(&self) -> bool {
        self.times.len() == 1
    }
}

/// Which buoy pressure is analysed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressureSource {
    /// `iBP`, the reanalysis SLP at the buoy (default).
    Reanalysis,
    /// `BP`, the buoy barometer, where valid.
    Barometer,
}

/// Settings of the SLP analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlpAnalysis {
    /// Pressure source.
    pub source: PressureSource,
    /// Spline smoothing λ.
    pub smoothing: f64,
    /// Fewest buoys for an analysis time; times with fewer are skipped.
    pub min_buoys: usize,
    /// Largest allowed gap between consecutive analyses, s.
    pub max_gap_s: f64,
    /// Air density, kg/m³.
    pub rho_air: f64,
}

/// Analysed pressure (Pa) at the nodes of `grid` from (x, y, p) samples.
pub fn analyse_pressure(
    samples: &[([f64; 2], f64)],
    grid: &GridSpec,
    smoothing: f64,
) -> Result<Vec<f64>> {
    let pts: Vec<[f64; 2]> = samples.iter().map(|s| s.0).collect();
    let vals: Vec<f64> = samples.iter().map(|s| s.1).collect();
    let tps = ThinPlate::fit(&pts, &vals, smoothing)?;
    let mut p = Vec::with_capacity(grid.nx * grid.ny);
    for j in 0..grid.ny {
        for i in 0..grid.nx {
            p.push(tps.eval(grid.x0 + i as f64 * grid.dx, grid.y0 + j as f64 * grid.dx));
        }
    }
    Ok(p)
}

/// Geostrophic wind (m/s, plane axes) from pressure (Pa) on a grid:
/// U_g = k × ∇p / (ρ_a f), gradients in true distance (map factor k), f at each node.
/// Centred differences inside, one-sided at the edges. The map factor and f of every node are
/// computed once, for a sequence of pressure fields on the same grid.
#[derive(Debug, Clone)]
pub struct Geostrophic {
    grid: GridSpec,
    rho_air: f64,
    /// Map factor k at each node.
    k: Vec<f64>,
    /// f at each node, 1/s.
    f: Vec<f64>,
}

impl Geostrophic {
    /// The operator on `grid` of the projection `proj`, with air density `rho_air` (kg/m³).
    pub fn new(grid: &GridSpec, proj: &Projection, rho_air: f64) -> Self {
        let (mut k, mut f) = (Vec::new(), Vec::new());
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let (x, y) = (grid.x0 + i as f64 * grid.dx, grid.y0 + j as f64 * grid.dx);
                k.push(proj.scale_factor(x, y));
                f.push(coriolis(proj.latitude(x, y)));
            }
        }
        Geostrophic {
            grid: *grid,
            rho_air,
            k,
            f,
        }
    }

    /// The geostrophic wind of pressure `p` (Pa, row-major on the grid).
    pub fn apply(&self, p: &[f64]) -> Vec<[f64; 2]> {
        let (grid, rho_air) = (&self.grid, self.rho_air);
        let (nx, ny) = (grid.nx, grid.ny);
        let at = |i: usize, j: usize| p[j * nx + i];
        let mut out = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let (i0, i1) = (i.saturating_sub(1), (i + 1).min(nx - 1));
                let (j0, j1) = (j.saturating_sub(1), (j + 1).min(ny - 1));
                let (k, f) = (self.k[j * nx + i], self.f[j * nx + i]);
                let dpdx = k * (at(i1, j) - at(i0, j)) / ((i1 - i0) as f64 * grid.dx);
                let dpdy = k * (at(i, j1) - at(i, j0)) / ((j1 - j0) as f64 * grid.dx);
                out.push([-dpdy / (rho_air * f), dpdx / (rho_air * f)]);
            }
        }
        out
    }
}

/// The geostrophic-wind field from 12-hourly buoy records, covering [`start`, `start + duration`].
pub fn geostrophic_from_buoys(
    records: &[BuoyRecord],
    proj: &Projection,
    start: NaiveDateTime,
    duration_s: f64,
    grid: GridSpec,
    a: &SlpAnalysis,
) -> Result<GriddedField> {
    let source = a.source;
    let op = Geostrophic::new(&grid, proj, a.rho_air);
    analysed_from_buoys(
        records,
        proj,
        start,
        duration_s,
        grid,
        a,
        "buoy pressures",
        |r| {
            let hpa = match source {
                PressureSource::Reanalysis => Some(r.ibp),
                PressureSource::Barometer => r.bp,
            }?;
            Some(100.0 * hpa)
        },
        |p| op.apply(p),
    )
}

/// The 2-m air temperature (°C, first component) from the buoys' `iTa_2m`, analysed by the
/// thin-plate spline every 12 h like the pressure.
pub fn air_temperature_from_buoys(
    records: &[BuoyRecord],
    proj: &Projection,
    start: NaiveDateTime,
    duration_s: f64,
    grid: GridSpec,
    a: &SlpAnalysis,
) -> Result<GriddedField> {
    analysed_from_buoys(
        records,
        proj,
        start,
        duration_s,
        grid,
        a,
        "buoy air temperatures",
        |r| r.ita_2m,
        |t| t.iter().map(|&v| [v, 0.0]).collect(),
    )
}

/// A field from a thin-plate analysis of `value` of the buoy records at each record time,
/// turned into node vectors by `post`; checked to cover the run without long gaps.
#[allow(clippy::too_many_arguments)]
fn analysed_from_buoys(
    records: &[BuoyRecord],
    proj: &Projection,
    start: NaiveDateTime,
    duration_s: f64,
    grid: GridSpec,
    a: &SlpAnalysis,
    what: &str,
    value: impl Fn(&BuoyRecord) -> Option<f64>,
    post: impl Fn(&[f64]) -> Vec<[f64; 2]> + Sync,
) -> Result<GriddedField> {
    let mut times: Vec<NaiveDateTime> = records.iter().map(|r| r.time).collect();
    times.sort_unstable();
    times.dedup();
    let secs = |t: NaiveDateTime| (t - start).num_milliseconds() as f64 / 1000.0;
    let mut field = GriddedField {
        grid,
        times: vec![],
        data: vec![],
    };
    let mut inputs = Vec::new();
    for t in times {
        let s = secs(t);
        if s < -a.max_gap_s || s > duration_s + a.max_gap_s {
            continue;
        }
        let samples: Vec<([f64; 2], f64)> = records
            .iter()
            .filter(|r| r.time == t)
            .filter_map(|r| {
                let v = value(r)?;
                let (x, y) = proj.to_xy(r.lat, r.lon);
                Some(([x, y], v))
            })
            .collect();
        if samples.len() >= a.min_buoys {
            inputs.push((s, samples));
        }
    }
    // the analyses are independent: in parallel, collected (and any error reported) in time
    // order
    let analysed: Vec<Result<Vec<[f64; 2]>>> = inputs
        .par_iter()
        .map(|(_, samples)| Ok(post(&analyse_pressure(samples, &grid, a.smoothing)?)))
        .collect();
    for ((s, _), nodes) in inputs.iter().zip(analysed) {
        field.times.push(*s);
        field.data.extend(nodes?);
    }
    let date = |s: f64| {
        let t = start + chrono::TimeDelta::milliseconds((s * 1000.0).round() as i64);
        t.format("%Y-%m-%d %H:%M UTC").to_string()
    };
    let needs = format!("the run needs {} to {}", date(0.0), date(duration_s));
    let first = field.times.first().copied();
    let last = field.times.last().copied();
    let covered = matches!((first, last),
        (Some(f), Some(l)) if f <= 0.0 && l >= duration_s && field.times.len() >= 2);
    if !covered {
        // what the records cover at all, to say which dates a run could have
        let mut per_time = std::collections::BTreeMap::new();
        for r in records.iter().filter(|r| value(r).is_some()) {
            *per_time.entry(r.time).or_insert(0usize) += 1;
        }
        let mut usable = per_time
            .iter()
            .filter(|&(_, &k)| k >= a.min_buoys)
            .map(|(t, _)| secs(*t));
        let span = match (usable.next(), usable.next_back()) {
            (Some(f), Some(l)) => format!("they cover {} to {}", date(f), date(l)),
            (Some(f), None) => format!("they cover {} only", date(f)),
            _ => "they cover no time".to_string(),
        };
        bail!(
            "the {what} do not cover the run: {span} with at least {} buoys per analysis, and {needs} (set time.start and time.end inside their dates, or give forcing.buoys records that cover the run)",
            a.min_buoys
        )
    }
    for w in field.times.windows(2) {
        if w[1] - w[0] > a.max_gap_s {
            bail!(
                "the analyses of the {what} have a gap of {:.1} h, from {} to {} (at most {:.1} h allowed)",
                (w[1] - w[0]) / 3600.0,
                date(w[0]),
                date(w[1]),
                a.max_gap_s / 3600.0
            );
        }
    }
    Ok(field)
}

/// Complex vector correlation |R| of two sets of vectors (means removed):
/// |Σ (z − z̄)* (w − w̄)| / √(Σ|z − z̄|² Σ|w − w̄|²) (docs/model.md §10).
pub fn vector_correlation(z: &[[f64; 2]], w: &[[f64; 2]]) -> f64 {
    let n = z.len() as f64;
    let mean = |v: &[[f64; 2]]| {
        let s = v.iter().fold([0.0, 0.0], |a, b| [a[0] + b[0], a[1] + b[1]]);
        [s[0] / n, s[1] / n]
    };
    let (mz, mw) = (mean(z), mean(w));
    let (mut re, mut im, mut zz, mut ww) = (0.0, 0.0, 0.0, 0.0);
    for (a, b) in z.iter().zip(w) {
        let (a, b) = ([a[0] - mz[0], a[1] - mz[1]], [b[0] - mw[0], b[1] - mw[1]]);
        // conj(a) * b
        re += a[0] * b[0] + a[1] * b[1];
        im += a[0] * b[1] - a[1] * b[0];
        zz += a[0] * a[0] + a[1] * a[1];
        ww += b[0] * b[0] + b[1] * b[1];
    }
    re.hypot(im) / (zz * ww).sqrt()
}

/// The analysed geostrophic wind at the buoys, turned counter-clockwise by `turning_deg`,
/// against the buoys' reanalysis 10-m wind (`iWind`): the complex vector correlation over all
/// records with a wind, and their number.
pub fn wind_correlation_at_buoys(
    records: &[BuoyRecord],
    field: &GriddedField,
    proj: &Projection,
    start: NaiveDateTime,
    turning_deg: f64,
) -> (f64, usize) {
    let (s, c) = turning_deg.to_radians().sin_cos();
    let (mut z, mut w) = (vec![], vec![]);
    let (t0, t1) = (field.times[0], field.times[field.times.len() - 1]);
    for r in records {
        let (Some(ue), Some(vn)) = (r.iwind_e, r.iwind_n) else {
            continue;
        };
        let t = (r.time - start).num_milliseconds() as f64 / 1000.0;
        if t < t0 || t > t1 {
            continue;
        }
        let (x, y) = proj.to_xy(r.lat, r.lon);
        let g = field.at(t, x, y);
        w.push([c * g[0] - s * g[1], s * g[0] + c * g[1]]);
        let (u, v) = proj.en_to_xy(r.lon, ue, vn);
        z.push([u, v]);
    }
    (vector_correlation(&z, &w), z.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Ellipsoid;

    /// A thin-plate spline reproduces a linear function exactly and interpolates its data.
    #[test]
    fn thin_plate_reproduces_linear_fields_and_interpolates() {
        let pts: Vec<[f64; 2]> = (0..30)
            .map(|k| {
                let a = k as f64 * 2.399;
                [1e6 * a.cos() * (1.0 + 0.03 * k as f64), 1e6 * a.sin()]
            })
            .collect();
        let lin: Vec<f64> = pts
            .iter()
            .map(|p| 101_000.0 + 2e-3 * p[0] - 1e-3 * p[1])
            .collect();
        let t = ThinPlate::fit(&pts, &lin, 0.0).unwrap();
        let v = t.eval(3e5, -2e5);
        assert!((v - (101_000.0 + 600.0 + 200.0)).abs() < 1e-6, "{v}");
        let wavy: Vec<f64> = pts.iter().map(|p| (p[0] / 7e5).sin() * 500.0).collect();
        let t = ThinPlate::fit(&pts, &wavy, 0.0).unwrap();
        for (p, v) in pts.iter().zip(&wavy) {
            assert!((t.eval(p[0], p[1]) - v).abs() < 1e-6);
        }
    }

    /// A uniform pressure gradient of 1 hPa per 100 km at 80°N gives the textbook geostrophic
    /// speed |∇p| / (ρ_a f), perpendicular to the gradient with low pressure on the left.
    #[test]
    fn geostrophic_wind_of_a_uniform_gradient() {
        let proj = Projection::polar_stereographic(Ellipsoid::WGS84);
        let (x, y) = proj.to_xy(80.0, -45.0);
        let grid = GridSpec {
            x0: x - 100e3,
            y0: y - 100e3,
            dx: 100e3,
            nx: 3,
            ny: 3,
        };
        let k = proj.scale_factor(x, y);
        // p increases with x (plane) by 100 Pa per 100 km of true distance
        let p: Vec<f64> = (0..9)
            .map(|n| 100_000.0 + (n % 3) as f64 * 100.0 / k)
            .collect();
        let u = Geostrophic::new(&grid, &proj, 1.3).apply(&p)[4];
        let f = coriolis(proj.latitude(x, y));
        let want = 1e-3 / (1.3 * f);
        assert!(
            u[0].abs() < 1e-9 && (u[1] - want).abs() < 1e-9 * want,
            "{u:?} vs {want}"
        );
        assert!((want - 5.356).abs() < 0.001, "{want}");
    }

    #[test]
    fn gridded_field_interpolates_in_space_and_time() {
        let g = GridSpec {
            x0: 0.0,
            y0: 0.0,
            dx: 10.0,
            nx: 2,
            ny: 2,
        };
        let f = GriddedField {
            grid: g,
            times: vec![0.0, 100.0],
            data: vec![
                [0.0, 0.0],
                [1.0, 0.0],
                [0.0, 1.0],
                [1.0, 1.0],
                [2.0, 0.0],
                [3.0, 0.0],
                [2.0, 1.0],
                [3.0, 1.0],
            ],
        };
        let v = f.at(50.0, 5.0, 2.5);
        assert!(
            (v[0] - 1.5).abs() < 1e-12 && (v[1] - 0.25).abs() < 1e-12,
            "{v:?}"
        );
        assert!(!f.is_steady());
        // one record: the same at every time, and so steady
        let one = GriddedField {
            times: vec![0.0],
            data: f.data[..4].to_vec(),
            ..f
        };
        assert!(one.is_steady());
        assert_eq!(one.at(0.0, 5.0, 2.5), one.at(1e6, 5.0, 2.5));
    }

    #[test]
    fn vector_correlation_is_rotation_invariant_and_one_for_scaled_copies() {
        let z = [[1.0, 0.0], [0.0, 2.0], [-1.0, 0.5], [0.3, -1.0]];
        let (c, s) = (0.4f64.cos(), 0.4f64.sin());
        let w: Vec<[f64; 2]> = z
            .iter()
            .map(|v| [2.0 * (c * v[0] - s * v[1]), 2.0 * (s * v[0] + c * v[1])])
            .collect();
        assert!((vector_correlation(&z, &w) - 1.0).abs() < 1e-12);
    }
}
