//! Maps of a run: every cell's track over a period with a dot at its end (the paper's Fig. 4),
//! optionally with the period's mean velocity on a regular grid as arrows (Fig. 5), and filled
//! maps of a gridded field with a colour bar.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{FONT, Figure, Geography, MapFrame, draw_err, draw_geography, km};
use crate::forcing::slp::GridSpec;
use crate::grid::mask;

/// One cell's track: plane positions, m.
pub type Track = Vec<(f64, f64)>;

/// A mean-velocity arrow: grid node and velocity, m and m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrow {
    /// Node, m.
    pub at: (f64, f64),
    /// Velocity, m/s.
    pub vel: (f64, f64),
}

/// Tracks of the cells over a period (Fig. 4), with optional mean-velocity arrows (Fig. 5).
pub struct TrackMap<'a> {
    /// The tracks.
    pub tracks: &'a [Track],
    /// Mean-velocity arrows, empty for none.
    pub arrows: &'a [Arrow],
    /// Grid spacing of the arrows, m (sets their scale).
    pub arrow_spacing: f64,
    /// Geography.
    pub geography: Option<&'a Geography>,
    /// Title.
    pub title: String,
}

fn title_area<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (head, body) = root.split_vertically(40);
    head.draw_text(title, &(FONT, 22).into_font().color(&BLACK), (15, 10))
        .map_err(draw_err)?;
    Ok(body)
}

fn frame_of(geography: Option<&Geography>, pts: impl Iterator<Item = (f64, f64)>) -> MapFrame {
    let extent = match geography {
        Some(g) if g.domain.len() >= 3 => g.domain_extent(),
        _ => super::inputs::extent(pts),
    };
    MapFrame::new(extent, 0.03, 14.0)
}

impl Figure for TrackMap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let body = title_area(root, &self.title)?;
        let frame = frame_of(
            self.geography,
            self.tracks.iter().flat_map(|t| t.iter().copied()),
        );
        let mut chart = frame.build(&body)?;
        if let Some(g) = self.geography {
            draw_geography(&mut chart, g, 1.0, false)?;
        }
        let track_colour = RGBColor(30, 90, 180);
        for t in self.tracks {
            if t.len() >= 2 {
                chart
                    .draw_series(LineSeries::new(
                        t.iter().map(|p| km(*p)),
                        track_colour.stroke_width(1),
                    ))
                    .map_err(draw_err)?;
            }
        }
        chart
            .draw_series(
                self.tracks
                    .iter()
                    .filter_map(|t| t.last())
                    .map(|p| Circle::new(km(*p), 2, BLACK.filled())),
            )
            .map_err(draw_err)?;
        if !self.arrows.is_empty() {
            // the fastest arrow spans 1.5 grid spacings
            let vmax = self
                .arrows
                .iter()
                .map(|a| a.vel.0.hypot(a.vel.1))
                .fold(1e-6, f64::max);
            let scale = 1.5 * self.arrow_spacing / vmax; // m per (m/s)
            let red = RGBColor(200, 30, 30);
            for a in self.arrows {
                let (x0, y0) = a.at;
                let (x1, y1) = (x0 + scale * a.vel.0, y0 + scale * a.vel.1);
                let (dx, dy) = (x1 - x0, y1 - y0);
                let len = dx.hypot(dy);
                if len < 1.0 {
                    continue;
                }
                let (ux, uy) = (dx / len, dy / len);
                let head = 0.3 * len;
                let left = (x1 - head * (ux - 0.5 * uy), y1 - head * (uy + 0.5 * ux));
                let right = (x1 - head * (ux + 0.5 * uy), y1 - head * (uy - 0.5 * ux));
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![
                            km((x0, y0)),
                            km((x1, y1)),
                            km(left),
                            km((x1, y1)),
                            km(right),
                        ],
                        red.stroke_width(2),
                    )))
                    .map_err(draw_err)?;
            }
            let label = format!(
                "mean velocity: an arrow of {:.0} km is {:.3} m/s",
                1.5 * self.arrow_spacing / 1e3,
                vmax
            );
            body.draw_text(
                &label,
                &(FONT, 15).into_font().color(&red),
                (90, body.dim_in_pixel().1 as i32 - 22),
            )
            .map_err(draw_err)?;
        }
        Ok(())
    }
}

/// A filled map of one gridded field at one time, with a colour bar.
pub struct FieldMap<'a> {
    /// The grid.
    pub grid: GridSpec,
    /// Values [y][x] (NaN where masked).
    pub values: &'a [f64],
    /// Mask [y][x] ([`crate::grid::mask`]).
    pub mask: &'a [u8],
    /// Colour-bar label, with units.
    pub label: String,
    /// Geography.
    pub geography: Option<&'a Geography>,
    /// Title.
    pub title: String,
}

/// A perceptually ordered colour map (viridis, 9 stops), t in [0, 1].
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let f = t * (STOPS.len() - 1) as f64;
    let i = (f.floor() as usize).min(STOPS.len() - 2);
    let s = f - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + s * (q as f64 - p as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

impl Figure for FieldMap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let body = title_area(root, &self.title)?;
        let (map_area, bar_area) = body.split_horizontally(body.dim_in_pixel().0 - 150);
        let g = self.grid;
        let x1 = g.x0 + (g.nx - 1) as f64 * g.dx;
        let y1 = g.y0 + (g.ny - 1) as f64 * g.dx;
        let frame = match self.geography {
            Some(geo) if geo.domain.len() >= 3 => MapFrame::new(geo.domain_extent(), 0.03, 14.0),
            _ => MapFrame::new((g.x0, x1, g.y0, y1), 0.03, 14.0),
        };
        let mut chart = frame.build(&map_area)?;
        let finite: Vec<f64> = self
            .values
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        let lo = finite.iter().copied().fold(f64::MAX, f64::min);
        let hi = finite.iter().copied().fold(f64::MIN, f64::max);
        let (lo, hi) = if finite.is_empty() {
            (0.0, 1.0)
        } else if hi - lo < 1e-12 {
            (lo - 0.5, hi + 0.5)
        } else {
            (lo, hi)
        };
        let half = g.dx / 2.0;
        chart
            .draw_series((0..g.nx * g.ny).filter_map(|n| {
                let (x, y) = (
                    g.x0 + (n % g.nx) as f64 * g.dx,
                    g.y0 + (n / g.nx) as f64 * g.dx,
                );
                let colour = match self.mask[n] {
                    mask::ICE if self.values[n].is_finite() => {
                        viridis((self.values[n] - lo) / (hi - lo))
                    }
                    mask::LAND => RGBColor(200, 190, 170),
                    mask::NO_CELLS => RGBColor(205, 225, 245),
                    _ => return None,
                };
                Some(Rectangle::new(
                    [km((x - half, y - half)), km((x + half, y + half))],
                    colour.filled(),
                ))
            }))
            .map_err(draw_err)?;
        if let Some(geo) = self.geography {
            draw_geography(&mut chart, geo, 1.0, false)?;
        }
        // colour bar
        let mut bar = ChartBuilder::on(&bar_area)
            .margin_top(20)
            .margin_bottom(60)
            .margin_right(10)
            .y_label_area_size(95)
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(draw_err)?;
        bar.configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .y_desc(self.label.as_str())
            .y_label_formatter(&|v| format!("{v:.3}"))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .draw()
            .map_err(draw_err)?;
        let steps = 100;
        bar.draw_series((0..steps).map(|k| {
            let a = lo + (hi - lo) * k as f64 / steps as f64;
            let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                viridis((k as f64 + 0.5) / steps as f64).filled(),
            )
        }))
        .map_err(draw_err)?;
        Ok(())
    }
}

/// The geography of a run directory (`domain.geojson`), if it has one.
pub fn run_geography(dir: &std::path::Path) -> Result<Option<Geography>> {
    let p = dir.join("domain.geojson");
    if p.exists() {
        Ok(Some(super::inputs::read_domain_geojson(&p)?))
    } else {
        Ok(None)
    }
}

fn read_run(
    dir: &std::path::Path,
) -> Result<(
    crate::config::Config,
    crate::io::trajectories::Trajectories,
    Option<Geography>,
)> {
    use anyhow::Context;
    let cfg = crate::config::Config::read(&dir.join("config.toml"), &[])
        .with_context(|| format!("{} is not a run directory", dir.display()))?;
    let traj = crate::io::trajectories::Trajectories::read(&dir.join("trajectories.nc"))?;
    // an idealised plane has no place on the globe: its domain.geojson holds every point at
    // the plane's nominal latitude and longitude, so the maps frame the cells instead
    let geo = match cfg.geo.projection {
        crate::geo::ProjectionKind::Plane => None,
        crate::geo::ProjectionKind::PolarStereographic => run_geography(dir)?,
    };
    Ok((cfg, traj, geo))
}

/// Seconds since the run start of `when`, or the start.
fn secs_of(traj: &crate::io::trajectories::Trajectories, when: Option<&str>) -> Result<f64> {
    match when {
        None => Ok(traj.times_s.first().copied().unwrap_or(0.0)),
        Some(s) => {
            let t = crate::config::parse_time(s)?;
            Ok((t - traj.start).num_milliseconds() as f64 / 1000.0)
        }
    }
}

/// The output times from `from` (default the start) over `days`: at least two.
fn period_outputs(
    traj: &crate::io::trajectories::Trajectories,
    from: Option<&str>,
    days: f64,
) -> Result<Vec<usize>> {
    anyhow::ensure!(days > 0.0, "--days must be positive");
    let t0 = secs_of(traj, from)?;
    let t1 = t0 + days * crate::config::DAY_S;
    let ks: Vec<usize> = (0..traj.times_s.len())
        .filter(|&k| traj.times_s[k] >= t0 - 1.0 && traj.times_s[k] <= t1 + 1.0)
        .collect();
    anyhow::ensure!(
        ks.len() >= 2,
        "the run has {} output time(s) between {} and {} days after its start ({} outputs over {:.1} days)",
        ks.len(),
        t0 / crate::config::DAY_S,
        t1 / crate::config::DAY_S,
        traj.times_s.len(),
        traj.times_s.last().copied().unwrap_or(0.0) / crate::config::DAY_S
    );
    Ok(ks)
}

/// Every cell's positions at the output times `ks` (cells absent throughout are left out).
fn tracks_at(traj: &crate::io::trajectories::Trajectories, ks: &[usize]) -> Vec<Track> {
    (0..traj.ids.len())
        .map(|r| {
            ks.iter()
                .map(|&k| traj.at(r, k))
                .filter(|&i| traj.x[i].is_finite())
                .map(|i| (traj.x[i], traj.y[i]))
                .collect::<Track>()
        })
        .filter(|t| !t.is_empty())
        .collect()
}

/// The output time nearest `when` (default the first).
fn nearest_output(
    traj: &crate::io::trajectories::Trajectories,
    when: Option<&str>,
) -> Result<usize> {
    nearest(&traj.times_s, secs_of(traj, when)?)
        .ok_or_else(|| anyhow::anyhow!("the run has no output times"))
}

/// The index of the time in `times` nearest `t`, or `None` if there is none.
fn nearest(times: &[f64], t: f64) -> Option<usize> {
    (0..times.len()).min_by(|&a, &b| (times[a] - t).abs().total_cmp(&(times[b] - t).abs()))
}

/// `sphice plot trajectories`: every cell's track from `from` (default the start) over `days`,
/// with the period's mean velocity on a 150-km grid as arrows when `grid_mean` (Fig. 5).
pub fn plot_trajectories(
    dir: &std::path::Path,
    from: Option<&str>,
    days: f64,
    grid_mean: bool,
    out: &std::path::Path,
    svg: bool,
) -> Result<()> {
    let (cfg, traj, geo) = read_run(dir)?;
    let ks = period_outputs(&traj, from, days)?;
    let (ka, kb) = (ks[0], *ks.last().expect("two or more"));
    let tracks = tracks_at(&traj, &ks);
    let (mut mid, mut vel) = (vec![], vec![]);
    let mut area = vec![];
    for r in 0..traj.ids.len() {
        let (a, b) = (traj.at(r, ka), traj.at(r, kb));
        if traj.x[a].is_finite() && traj.x[b].is_finite() {
            let dt = traj.times_s[kb] - traj.times_s[ka];
            mid.push([(traj.x[a] + traj.x[b]) / 2.0, (traj.y[a] + traj.y[b]) / 2.0]);
            vel.push([(traj.x[b] - traj.x[a]) / dt, (traj.y[b] - traj.y[a]) / dt]);
            area.push(traj.area[a]);
        }
    }
    let spacing = 150e3;
    let mut arrows = vec![];
    if grid_mean {
        let basin = crate::scenario::basin(&cfg)?;
        let poly = &basin.polygon;
        let bbox = super::inputs::extent(poly.iter().map(|p| (p[0], p[1])));
        let bbox = if poly.len() >= 3 {
            bbox
        } else {
            super::inputs::extent(mid.iter().map(|p| (p[0], p[1])))
        };
        let grid = crate::grid::aligned_grid(bbox, spacing);
        let needed: Vec<bool> = (0..grid.nx * grid.ny)
            .map(|n| {
                let (x, y) = (
                    grid.x0 + (n % grid.nx) as f64 * grid.dx,
                    grid.y0 + (n / grid.nx) as f64 * grid.dx,
                );
                basin.contains(x, y) && !basin.is_land(x, y)
            })
            .collect();
        let u: Vec<f64> = vel.iter().map(|v| v[0]).collect();
        let v: Vec<f64> = vel.iter().map(|v| v[1]).collect();
        let fields = [u.as_slice(), v.as_slice()];
        let snap = crate::grid::Snapshot {
            xy: &mid,
            area: &area,
            fields: &fields,
        };
        let length = cfg.sph.length_scale_m.unwrap_or(1.5 * cfg.grid.dx_m);
        for (n, node) in crate::grid::interpolate_nodes(&grid, &needed, &snap, length, 20)
            .iter()
            .enumerate()
        {
            if let Some(val) = node {
                arrows.push(Arrow {
                    at: (
                        grid.x0 + (n % grid.nx) as f64 * grid.dx,
                        grid.y0 + (n / grid.nx) as f64 * grid.dx,
                    ),
                    vel: (val[0], val[1]),
                });
            }
        }
    }
    let when = |k: usize| crate::config::format_time(traj.time(k))[..10].to_string();
    let title = format!(
        "{}: {} cell tracks, {} to {} ({} days){}",
        cfg.scenario.name,
        tracks.len(),
        when(ka),
        when(kb),
        ((traj.times_s[kb] - traj.times_s[ka]) / crate::config::DAY_S).round(),
        if grid_mean {
            ", mean velocity on a 150-km grid"
        } else {
            ""
        }
    );
    super::render_to_file(
        out,
        (1000, 1040),
        svg,
        &TrackMap {
            tracks: &tracks,
            arrows: &arrows,
            arrow_spacing: spacing,
            geography: geo.as_ref(),
            title,
        },
    )
}

/// `sphice plot field`: a filled map of `var` (u, v, speed, h, a, or the divergence `div` and
/// maximum shear rate `shear` of the gridded velocity, per day) gridded at `spacing`: at the
/// output time nearest `time` (default the start), or with `daily` of the day whose middle is
/// nearest (the daily-mean velocity of `sphice grid --daily`, mid-day h and A).
pub fn plot_field(
    dir: &std::path::Path,
    var: &str,
    time: Option<&str>,
    spacing: f64,
    daily: bool,
    out: &std::path::Path,
    svg: bool,
) -> Result<()> {
    use anyhow::bail;
    let (cfg, traj, geo) = read_run(dir)?;
    let basin = crate::scenario::basin(&cfg)?;
    let (g, k, when) = if daily {
        let g = crate::grid::grid_daily(&cfg, &basin, &traj, spacing, None)?;
        let k = nearest(&g.times_s, secs_of(&traj, time)?)
            .ok_or_else(|| anyhow::anyhow!("the run has no whole day"))?;
        let day = traj.start + chrono::Duration::milliseconds((g.times_s[k] * 1e3) as i64);
        (g, k, format!("the day of {}", day.format("%Y-%m-%d")))
    } else {
        let k = nearest_output(&traj, time)?;
        let g = crate::grid::grid_run(&cfg, &basin, &traj, spacing, None, &[k])?;
        (g, 0, crate::config::format_time(traj.time(k)))
    };
    let nn = g.grid.nx * g.grid.ny;
    let at = |f: &[f64]| f[k * nn..(k + 1) * nn].to_vec();
    let (u, v) = (at(&g.values[0]), at(&g.values[1]));
    let (values, label): (Vec<f64>, &str) = match var {
        "u" => (u, "u (m/s, plane x)"),
        "v" => (v, "v (m/s, plane y)"),
        "speed" => (
            u.iter().zip(&v).map(|(a, b)| a.hypot(*b)).collect(),
            "ice speed (m/s)",
        ),
        "h" => (at(&g.values[2]), "mean thickness h (m)"),
        "a" => (at(&g.values[3]), "compactness A"),
        "div" | "shear" => {
            let [d, s] = crate::grid::deformation(&g.grid, &u, &v);
            let per_day = |f: Vec<f64>| f.iter().map(|x| x * crate::config::DAY_S).collect();
            if var == "div" {
                (per_day(d), "divergence (1/day)")
            } else {
                (per_day(s), "maximum shear rate (1/day)")
            }
        }
        other => bail!("unknown field `{other}`: expected u, v, speed, h, a, div or shear"),
    };
    let label = if daily {
        format!("daily-mean {label}")
    } else {
        label.to_string()
    };
    super::render_to_file(
        out,
        (1100, 1000),
        svg,
        &FieldMap {
            grid: g.grid,
            values: &values,
            mask: &g.mask[k * nn..(k + 1) * nn],
            label: label.clone(),
            geography: geo.as_ref(),
            title: format!(
                "{}: {label} at {when}, {} km grid",
                cfg.scenario.name,
                spacing / 1e3
            ),
        },
    )
}

/// Where the ice of each source region is at one time: every cell coloured by the region that
/// contributes most of its ice.
pub struct OriginMap<'a> {
    /// Cell positions, m.
    pub xy: &'a [(f64, f64)],
    /// Dominant region of each cell, and its fraction.
    pub dominant: &'a [(usize, f64)],
    /// Region names ("elsewhere" last).
    pub regions: &'a [String],
    /// Geography.
    pub geography: Option<&'a Geography>,
    /// Title.
    pub title: String,
}

/// Colours of the source regions ("elsewhere" is grey).
pub const REGION_COLOURS: [RGBColor; 8] = [
    RGBColor(228, 26, 28),
    RGBColor(55, 126, 184),
    RGBColor(77, 175, 74),
    RGBColor(152, 78, 163),
    RGBColor(255, 127, 0),
    RGBColor(166, 86, 40),
    RGBColor(247, 129, 191),
    RGBColor(0, 170, 170),
];

fn region_colour(k: usize, n: usize) -> RGBColor {
    if k + 1 == n {
        RGBColor(150, 150, 150)
    } else {
        REGION_COLOURS[k % REGION_COLOURS.len()]
    }
}

impl Figure for OriginMap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let body = title_area(root, &self.title)?;
        let frame = frame_of(self.geography, self.xy.iter().copied());
        let mut chart = frame.build(&body)?;
        if let Some(g) = self.geography {
            draw_geography(&mut chart, g, 1.0, false)?;
        }
        let n = self.regions.len();
        for (k, name) in self.regions.iter().enumerate() {
            let c = region_colour(k, n);
            let count = self.dominant.iter().filter(|d| d.0 == k).count();
            chart
                .draw_series(
                    self.xy
                        .iter()
                        .zip(self.dominant)
                        .filter(|(_, d)| d.0 == k)
                        .map(move |(p, d)| Circle::new(km(*p), 5, c.mix(0.3 + 0.7 * d.1).filled())),
                )
                .map_err(draw_err)?
                .label(format!("{name} ({count})"))
                .legend(move |(x, y)| Circle::new((x + 8, y), 5, c.filled()));
        }
        super::draw_legend(&mut chart)
    }
}

/// `sphice plot trajectories --animate`: a numbered PNG sequence `frame_0001.png`, … in
/// `out_dir`, one frame per output time from `from` over `days`, each with the tracks so far.
/// Returns the number of frames. (Join them with e.g. `ffmpeg -i frame_%04d.png anim.gif`.)
pub fn animate_trajectories(
    dir: &std::path::Path,
    from: Option<&str>,
    days: f64,
    out_dir: &std::path::Path,
) -> Result<usize> {
    use anyhow::Context;
    let (cfg, traj, geo) = read_run(dir)?;
    let ks = period_outputs(&traj, from, days)?;
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    for (f, e) in (1..ks.len()).enumerate() {
        let tracks = tracks_at(&traj, &ks[..=e]);
        let date = crate::config::format_time(traj.time(ks[e]));
        super::render_to_file(
            &out_dir.join(format!("frame_{:04}.png", f + 1)),
            (1000, 1040),
            false,
            &TrackMap {
                tracks: &tracks,
                arrows: &[],
                arrow_spacing: 150e3,
                geography: geo.as_ref(),
                title: format!("{}: cell tracks to {date}", cfg.scenario.name),
            },
        )?;
    }
    Ok(ks.len() - 1)
}

/// `sphice plot origins`: the cells at the output time nearest `time`, coloured by the source
/// region of most of their ice (fainter where the mix is less pure).
pub fn plot_origins(
    dir: &std::path::Path,
    time: Option<&str>,
    out: &std::path::Path,
    svg: bool,
) -> Result<()> {
    use anyhow::bail;
    let (cfg, traj, geo) = read_run(dir)?;
    if traj.regions.is_empty() {
        bail!(
            "{}: the run traced no source regions (set [[tracing.regions]] in the scenario)",
            dir.display()
        );
    }
    let k = nearest_output(&traj, time)?;
    let (mut xy, mut dominant) = (vec![], vec![]);
    for r in 0..traj.ids.len() {
        let i = traj.at(r, k);
        if !traj.x[i].is_finite() {
            continue;
        }
        let mix = traj.mix(r, k);
        let (best, frac) =
            mix.iter().enumerate().fold(
                (0, f64::MIN),
                |acc, (j, &f)| if f > acc.1 { (j, f) } else { acc },
            );
        xy.push((traj.x[i], traj.y[i]));
        dominant.push((best, frac.clamp(0.0, 1.0)));
    }
    let date = crate::config::format_time(traj.time(k));
    super::render_to_file(
        out,
        (1000, 1040),
        svg,
        &OriginMap {
            xy: &xy,
            dominant: &dominant,
            regions: &traj.regions,
            geography: geo.as_ref(),
            title: format!("{}: source region of the ice at {date}", cfg.scenario.name),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_runs_from_purple_to_yellow() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(f64::NAN), RGBColor(68, 1, 84));
        assert_eq!(viridis(2.0), RGBColor(253, 231, 37));
    }
}
