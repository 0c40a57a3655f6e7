//! Plots of a run: PNG (or SVG) maps in the model plane.
//!
//! Everything here is pure Rust: [`plotters`] draws on its own bitmap or SVG
//! back end and text is rendered with a bundled DejaVu Sans font (see
//! `assets/fonts/LICENSE-DejaVu.txt`), so no system font library is needed.
//!
//! * [`plot_domain`] draws the geography of a run (`sphice plot domain DIR`).
//! * [`budget::plot_budget`] draws a run's cells, ice area, volume and thickness in time.
//! * [`MapFrame`] is the shared map layer: a chart in km with equal aspect
//!   ratio over a given extent, plus [`draw_geography`] for the coastline,
//!   domain outline and open boundaries.

pub mod budget;
mod domain;
pub mod inputs;
pub mod maps;

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow, ensure};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

pub use domain::{DomainPlot, plot_domain};
pub use inputs::Geography;

/// The bundled DejaVu Sans font (Bitstream Vera licence).
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Font family name under which the bundled font is registered; plotters'
/// default text styles use this name too.
pub const FONT: &str = "sans-serif";

/// Registers the bundled font with plotters (once per process).
pub fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    ensure!(ok, "the bundled font DejaVuSans.ttf could not be loaded");
    Ok(())
}

/// EPSG:3413 (WGS 84 / NSIDC Sea Ice Polar Stereographic North, true scale
/// at 70°N, central meridian 45°W): longitude and latitude in degrees to
/// plane x, y in metres.
fn lonlat_to_xy(lon: f64, lat: f64) -> (f64, f64) {
    crate::geo::Projection::polar_stereographic(crate::geo::Ellipsoid::WGS84).to_xy(lat, lon)
}

/// Converts a plotters drawing error (whose error types are neither `Send`
/// nor `'static` in general) into an anyhow error.
pub fn draw_err(err: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("drawing failed: {err}")
}

/// A chart whose coordinates are plane kilometres.
pub type MapChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Plane metres to chart kilometres.
pub fn km((x, y): (f64, f64)) -> (f64, f64) {
    (x / 1000.0, y / 1000.0)
}

/// A map panel in the model plane: axes in km with equal aspect ratio.
///
/// The extent is widened along one axis so that one km is the same number of
/// pixels along x and y.
#[derive(Debug, Clone, PartialEq)]
pub struct MapFrame {
    /// Extent to show `(xmin, xmax, ymin, ymax)`, m.
    pub extent_m: (f64, f64, f64, f64),
    /// Tick-label font size, px (axis titles are 15 % larger).
    pub font_px: f64,
    /// Whether to write the axis titles `x (km)` and `y (km)`.
    pub axis_titles: bool,
}

impl MapFrame {
    /// A frame over `extent_m` widened by `pad` (fraction of the larger side)
    /// on every side; a degenerate extent becomes a 100 km square.
    pub fn new(extent_m: (f64, f64, f64, f64), pad: f64, font_px: f64) -> Self {
        let (mut x0, mut x1, mut y0, mut y1) = extent_m;
        if !(x0.is_finite() && x1.is_finite() && y0.is_finite() && y1.is_finite()) {
            (x0, x1, y0, y1) = (-5e4, 5e4, -5e4, 5e4);
        }
        let side = (x1 - x0).max(y1 - y0).max(1e5);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let hx = ((x1 - x0).max(1e-6 * side) / 2.0) + pad * side;
        let hy = ((y1 - y0).max(1e-6 * side) / 2.0) + pad * side;
        Self {
            extent_m: (cx - hx, cx + hx, cy - hy, cy + hy),
            font_px,
            axis_titles: true,
        }
    }

    /// Builds the chart on `area` (kilometre coordinates, equal aspect),
    /// draws the mesh and returns the chart.
    pub fn build<'a, DB: DrawingBackend>(
        &self,
        area: &'a DrawingArea<DB, Shift>,
    ) -> Result<MapChart<'a, DB>> {
        let (x0, x1, y0, y1) = self.extent_m;
        let (x0, x1, y0, y1) = (x0 / 1e3, x1 / 1e3, y0 / 1e3, y1 / 1e3);
        let f = self.font_px;
        let title_px = if self.axis_titles { 1.6 * f } else { 0.0 };
        let builder = || {
            let mut b = ChartBuilder::on(area);
            b.margin((0.9 * f) as u32)
                .margin_right((1.6 * f) as u32)
                .x_label_area_size((1.6 * f + title_px) as u32)
                .y_label_area_size((3.6 * f + title_px) as u32);
            b
        };
        // Build once to measure the plotting area, then widen the ranges.
        let probe = builder()
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(draw_err)?;
        let (w, h) = probe.plotting_area().dim_in_pixel();
        drop(probe);
        let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
        let km_per_px = ((x1 - x0) / w).max((y1 - y0) / h);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let xr = (cx - km_per_px * w / 2.0)..(cx + km_per_px * w / 2.0);
        let yr = (cy - km_per_px * h / 2.0)..(cy + km_per_px * h / 2.0);
        let mut chart = builder().build_cartesian_2d(xr, yr).map_err(draw_err)?;

        let label = (FONT, f).into_font().color(&RGBColor(40, 40, 40));
        let title = (FONT, 1.15 * f).into_font().color(&BLACK);
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .axis_style(RGBColor(60, 60, 60))
            .label_style(label)
            .axis_desc_style(title)
            .x_labels(8)
            .y_labels(8)
            .max_light_lines(4)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"));
        if self.axis_titles {
            mesh.x_desc("x (km)").y_desc("y (km)");
        }
        mesh.draw().map_err(draw_err)?;
        Ok(chart)
    }
}

/// The visible kilometre rectangle of a map chart.
pub fn view_km<DB: DrawingBackend>(chart: &MapChart<'_, DB>) -> (Range<f64>, Range<f64>) {
    (chart.x_range(), chart.y_range())
}

/// Splits a polyline (km) into the pieces inside the rectangle `view`
/// (plotters does not clip to the plotting area).
pub fn clip_polyline(
    points: &[(f64, f64)],
    view: &(Range<f64>, Range<f64>),
) -> Vec<Vec<(f64, f64)>> {
    let (xr, yr) = view;
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for seg in points.windows(2) {
        let (p, q) = (seg[0], seg[1]);
        // Liang–Barsky clipping of p + t (q - p), t in [0, 1].
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut inside = true;
        for (den, num) in [
            (-dx, p.0 - xr.start),
            (dx, xr.end - p.0),
            (-dy, p.1 - yr.start),
            (dy, yr.end - p.1),
        ] {
            if den == 0.0 {
                if num < 0.0 {
                    inside = false;
                }
            } else {
                let t = num / den;
                if den < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
            }
        }
        if !inside || t0 > t1 {
            if current.len() > 1 {
                pieces.push(std::mem::take(&mut current));
            }
            current.clear();
            continue;
        }
        let a = (p.0 + t0 * dx, p.1 + t0 * dy);
        let b = (p.0 + t1 * dx, p.1 + t1 * dy);
        if current.last() != Some(&a) {
            if current.len() > 1 {
                pieces.push(std::mem::take(&mut current));
            }
            current.clear();
            current.push(a);
        }
        current.push(b);
        if t1 < 1.0 {
            pieces.push(std::mem::take(&mut current));
        }
    }
    if current.len() > 1 {
        pieces.push(current);
    }
    pieces
}

/// Draws a polyline given in plane metres, clipped to the chart; labels the
/// first drawn piece for the legend if `label` is given.
pub fn draw_polyline<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    points_m: &[(f64, f64)],
    style: ShapeStyle,
    label: Option<&str>,
) -> Result<()> {
    let pts: Vec<(f64, f64)> = points_m.iter().copied().map(km).collect();
    let view = view_km(chart);
    let mut label = label;
    for piece in clip_polyline(&pts, &view) {
        let anno = chart
            .draw_series(std::iter::once(PathElement::new(piece, style)))
            .map_err(draw_err)?;
        if let Some(text) = label.take() {
            let w = style.stroke_width;
            anno.label(text).legend(move |(x, y)| {
                PathElement::new(vec![(x - 12, y), (x + 12, y)], style.stroke_width(w))
            });
        }
    }
    Ok(())
}

/// Colours of open boundaries, in feature order.
pub const OPEN_BOUNDARY_COLOURS: [RGBColor; 4] = [
    RGBColor(230, 120, 0),
    RGBColor(170, 0, 170),
    RGBColor(0, 150, 110),
    RGBColor(200, 170, 0),
];

/// Draws the coastline, the domain outline and the open boundaries; with
/// `legend`, gives them legend entries. `scale` multiplies line widths.
pub fn draw_geography<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    geo: &Geography,
    scale: f64,
    legend: bool,
) -> Result<()> {
    let lw = |w: f64| ((w * scale).round() as u32).max(1);
    let coast_style = RGBColor(120, 95, 60).stroke_width(lw(2.0));
    for (i, line) in geo.coastline.iter().enumerate() {
        let label = (legend && i == 0).then_some("Coastline");
        draw_polyline(chart, line, coast_style, label)?;
    }
    let domain_style = BLACK.stroke_width(lw(1.5));
    draw_polyline(
        chart,
        &geo.domain,
        domain_style,
        legend.then_some("Domain boundary"),
    )?;
    // one colour and one legend entry per boundary name (a boundary may span several edges)
    let mut names: Vec<&str> = vec![];
    for (name, line) in &geo.open_boundaries {
        let first = !names.contains(&name.as_str());
        if first {
            names.push(name);
        }
        let i = names.iter().position(|n| n == name).expect("just added");
        let colour = OPEN_BOUNDARY_COLOURS[i % OPEN_BOUNDARY_COLOURS.len()];
        let label = format!("Open boundary: {name}");
        draw_polyline(
            chart,
            line,
            colour.stroke_width(lw(5.0)),
            (legend && first).then_some(label.as_str()),
        )?;
    }
    Ok(())
}

/// The series legend of a map, upper right, on a faint white box.
pub fn draw_legend<'a, DB: DrawingBackend + 'a>(chart: &mut MapChart<'a, DB>) -> Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(draw_err)
}

/// A figure that can be drawn on any plotters back end.
pub trait Figure {
    /// Draws the whole figure on `root` (already sized; not yet filled).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// A figure of `n` stacked panels under a title: `root` filled white, the title drawn, the
/// panel areas returned top to bottom.
pub fn titled_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    n: usize,
) -> Result<Vec<DrawingArea<DB, Shift>>> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (head, body) = root.split_vertically(40);
    head.draw_text(title, &(FONT, 22).into_font().color(&BLACK), (15, 10))
        .map_err(draw_err)?;
    Ok(body.split_evenly((n, 1)))
}

/// A time-series panel on `area` over `x` × `y` with its mesh drawn: the y axis described by
/// `y_desc`, the x axis by `x_desc` (the bottom panel's; `None` leaves it bare).
pub fn series_panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    x: Range<f64>,
    y: Range<f64>,
    y_desc: &str,
    x_desc: Option<&str>,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(if x_desc.is_some() { 35 } else { 20 })
        .y_label_area_size(70)
        .build_cartesian_2d(x, y)
        .map_err(draw_err)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(y_desc)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .y_labels(5);
    if let Some(d) = x_desc {
        mesh.x_desc(d);
    }
    mesh.draw().map_err(draw_err)?;
    Ok(chart)
}

/// Renders `figure` as a PNG (or SVG with `svg`) of `size` pixels and writes
/// it to `out` atomically (temporary sibling, then rename).
pub fn render_to_file(out: &Path, size: (u32, u32), svg: bool, figure: &impl Figure) -> Result<()> {
    ensure!(
        size.0 >= 200 && size.1 >= 200 && size.0 <= 20_000 && size.1 <= 20_000,
        "image size {}x{} px is out of range (200 to 20000 px per side)",
        size.0,
        size.1
    );
    ensure_font()?;
    crate::io::write_atomic_with(out, |tmp| {
        if svg {
            let root = SVGBackend::new(tmp, size).into_drawing_area();
            figure.draw(&root)?;
            return root.present().map_err(draw_err);
        }
        // The PNG encoder picks the format from the file extension: render
        // to `<tmp>.png`, then move that onto `tmp`.
        let mut name = tmp.as_os_str().to_owned();
        name.push(".png");
        let staged = PathBuf::from(name);
        let result = (|| -> Result<()> {
            let root = BitMapBackend::new(&staged, size).into_drawing_area();
            figure.draw(&root)?;
            root.present().map_err(draw_err)?;
            drop(root);
            std::fs::rename(&staged, tmp)
                .with_context(|| format!("cannot rename {} to {}", staged.display(), tmp.display()))
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&staged);
        }
        result
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_dir;
    use netcdf3::{DataSet, FileWriter, NC_FILL_F64, Version};
    use std::fmt::Write as _;
    use std::fs;

    /// Writes a synthetic run directory: a circular domain at 75°N with the
    /// Fram Strait open between 20°W and 10°E, a coastline ring at 74.5°N,
    /// coastal points on the closed part of the boundary and a square grid of
    /// cells of spacing `dx_m` (two records; cell 0 is missing in the first).
    pub(crate) fn synthetic_run(tag: &str, dx_m: f64) -> PathBuf {
        let dir = test_dir(tag);
        let open = |lon: f64| (-20.0..=10.0).contains(&lon);
        let ring = |lat: f64, step: f64| -> Vec<(f64, f64)> {
            (0..=(360.0 / step) as usize)
                .map(|i| (-180.0 + i as f64 * step, lat))
                .collect()
        };
        let pos = |pts: &[(f64, f64)]| {
            let items: Vec<String> = pts.iter().map(|(lo, la)| format!("[{lo}, {la}]")).collect();
            format!("[{}]", items.join(", "))
        };
        let domain = ring(75.0, 5.0);
        let fram: Vec<(f64, f64)> = (0..=6)
            .map(|i| (-20.0 + 5.0 * f64::from(i), 75.0))
            .collect();
        let coast_a: Vec<(f64, f64)> = (0..=66)
            .map(|i| (10.0 + 5.0 * f64::from(i), 74.5))
            .collect();
        let coast_b: Vec<(f64, f64)> = (0..=40)
            .map(|i| (-40.0 + f64::from(i), 60.0 + 0.5 * f64::from(i)))
            .collect();
        let geojson = format!(
            r#"{{"type": "FeatureCollection", "features": [
  {{"type": "Feature", "properties": {{"role": "domain"}},
    "geometry": {{"type": "Polygon", "coordinates": [{}]}}}},
  {{"type": "Feature", "properties": {{"role": "open_boundary", "name": "Fram Strait"}},
    "geometry": {{"type": "LineString", "coordinates": {}}}}},
  {{"type": "Feature", "properties": {{"role": "coastline"}},
    "geometry": {{"type": "MultiLineString", "coordinates": [{}, {}]}}}}
]}}"#,
            pos(&domain),
            pos(&fram),
            pos(&coast_a),
            pos(&coast_b)
        );
        fs::write(dir.join("domain.geojson"), geojson).unwrap();

        // Coastal points every 1° of longitude on the closed boundary.
        let mut csv = String::from("x,y,lat,lon\n");
        let mut n_coast = 0;
        for i in 0..360 {
            let lon = -180.0 + f64::from(i);
            if !open(lon) {
                let (x, y) = lonlat_to_xy(lon, 75.0);
                writeln!(csv, "{x},{y},75,{lon}").unwrap();
                n_coast += 1;
            }
        }
        assert!(n_coast > 300);
        fs::write(dir.join("coast.csv"), csv).unwrap();

        let l = 2.2 * dx_m;
        fs::write(
            dir.join("config.toml"),
            format!(
                "[run]\nscenario = \"{tag}\"\n\n[sph]\nlength_scale_m = {l:.1}\nneighbours = 20\n"
            ),
        )
        .unwrap();

        // Cells on a square grid inside the domain, slightly off the pole.
        let radius = lonlat_to_xy(0.0, 75.0).0.hypot(lonlat_to_xy(0.0, 75.0).1) - 0.5 * dx_m;
        let mut xy = Vec::new();
        let n = (radius / dx_m) as i32;
        for i in -n..=n {
            for j in -n..=n {
                let (x, y) = (
                    f64::from(i) * dx_m + 0.3 * dx_m,
                    f64::from(j) * dx_m + 0.2 * dx_m,
                );
                if x.hypot(y) < radius {
                    xy.push((x, y));
                }
            }
        }
        let n_traj = xy.len();
        let n_time = 2;
        let mut xs = vec![NC_FILL_F64; n_traj * n_time];
        let mut ys = vec![NC_FILL_F64; n_traj * n_time];
        for (r, &(x, y)) in xy.iter().enumerate() {
            for t in 0..n_time {
                if r == 0 && t == 0 {
                    continue; // cell 0 appears only in the second record
                }
                xs[r * n_time + t] = x + 1000.0 * t as f64;
                ys[r * n_time + t] = y;
            }
        }
        let mut ds = DataSet::new();
        ds.add_fixed_dim("trajectory", n_traj).unwrap();
        ds.add_fixed_dim("time", n_time).unwrap();
        ds.add_global_attr_string("title", format!("sphice {tag}"))
            .unwrap();
        ds.add_global_attr_string("scenario", tag).unwrap();
        ds.add_var_f64("time", &["time"]).unwrap();
        ds.add_var_attr_string("time", "units", "seconds since 2024-03-01 00:00:00")
            .unwrap();
        ds.add_var_i32("trajectory", &["trajectory"]).unwrap();
        for v in ["x", "y"] {
            ds.add_var_f64(v, &["trajectory", "time"]).unwrap();
            ds.add_var_attr_f64(v, "_FillValue", vec![NC_FILL_F64])
                .unwrap();
        }
        let mut w = FileWriter::open(dir.join("trajectories.nc")).unwrap();
        w.set_def(&ds, Version::Classic, 0).unwrap();
        w.write_var_f64("time", &[0.0, 3600.0]).unwrap();
        let ids: Vec<i32> = (0..n_traj as i32).map(|i| 100 + i).collect();
        w.write_var_i32("trajectory", &ids).unwrap();
        w.write_var_f64("x", &xs).unwrap();
        w.write_var_f64("y", &ys).unwrap();
        w.close().unwrap();
        dir
    }

    /// Width and height from the IHDR chunk of a PNG.
    fn png_size(bytes: &[u8]) -> (u32, u32) {
        assert!(bytes.len() > 24, "PNG too short");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "no PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR", "first chunk is not IHDR");
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        (be(&bytes[16..20]), be(&bytes[20..24]))
    }

    #[test]
    fn projection_matches_epsg_3413() {
        // The pole is the origin; 45°W points along -y; true scale at 70°N.
        let (x, y) = lonlat_to_xy(0.0, 90.0);
        assert!(x.abs() < 1e-6 && y.abs() < 1e-6);
        let (x, y) = lonlat_to_xy(-45.0, 70.0);
        assert!(x.abs() < 1e-6 && y < 0.0, "{x} {y}");
        // pyproj (PROJ) EPSG:4326 → EPSG:3413 references, to 1 mm.
        for (lon, lat, xr, yr) in [
            (0.0, 60.0, 2_349_829.162, -2_349_829.162),
            (-150.0, 75.0, -1_578_206.404, 422_879.131),
            (100.0, 85.5, 279_740.999, 399_511.550),
        ] {
            let (x, y) = lonlat_to_xy(lon, lat);
            assert!(
                (x - xr).abs() < 1e-3 && (y - yr).abs() < 1e-3,
                "{lon} {lat}: {x} {y}"
            );
        }
    }

    #[test]
    fn clip_polyline_cuts_at_the_view() {
        let view = (0.0..10.0, 0.0..10.0);
        let pieces = clip_polyline(&[(-5.0, 5.0), (5.0, 5.0), (5.0, 15.0), (20.0, 15.0)], &view);
        assert_eq!(pieces, vec![vec![(0.0, 5.0), (5.0, 5.0), (5.0, 10.0)]]);
        let pieces = clip_polyline(&[(2.0, 2.0), (12.0, 2.0), (12.0, 4.0), (2.0, 4.0)], &view);
        assert_eq!(pieces.len(), 2);
        assert!(clip_polyline(&[(20.0, 20.0), (30.0, 30.0)], &view).is_empty());
    }

    #[test]
    fn plot_domain_writes_png_of_requested_size() {
        let dir = synthetic_run("domain-png", 150e3);
        let out = dir.join("domain.png");
        let opts = DomainPlot {
            width: 900,
            height: 700,
            svg: false,
        };
        plot_domain(&dir, &out, &opts).unwrap();
        let bytes = fs::read(&out).unwrap();
        assert_eq!(png_size(&bytes), (900, 700));
        // Only the output is left behind, no temporary file.
        let names: Vec<String> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(names.is_empty(), "{names:?}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn plot_domain_writes_svg() {
        let dir = synthetic_run("domain-svg", 200e3);
        let out = dir.join("domain.svg");
        let opts = DomainPlot {
            width: 800,
            height: 800,
            svg: true,
        };
        plot_domain(&dir, &out, &opts).unwrap();
        let text = fs::read_to_string(&out).unwrap();
        assert!(text.contains("<svg"), "{}", &text[..text.len().min(200)]);
        assert!(text.contains("Fram Strait"));
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_coast_csv_is_named() {
        let dir = synthetic_run("domain-nocoast", 200e3);
        fs::remove_file(dir.join("coast.csv")).unwrap();
        let out = dir.join("domain.png");
        let err = plot_domain(&dir, &out, &DomainPlot::default()).unwrap_err();
        let msg = format!("{err:#}");
        assert!(msg.contains("coast.csv"), "{msg}");
        assert!(!out.exists());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn malformed_inputs_name_the_file_and_expectation() {
        let dir = synthetic_run("domain-bad", 200e3);
        fs::write(
            dir.join("domain.geojson"),
            r#"{"type": "FeatureCollection", "features": []}"#,
        )
        .unwrap();
        let msg = format!(
            "{:#}",
            plot_domain(&dir, &dir.join("a.png"), &DomainPlot::default()).unwrap_err()
        );
        assert!(
            msg.contains("domain.geojson") && msg.contains("role = \"domain\""),
            "{msg}"
        );
        fs::write(dir.join("config.toml"), "[sph]\nneighbours = 20\n").unwrap();
        let msg = format!(
            "{:#}",
            inputs::read_sph_settings(&dir.join("config.toml")).unwrap_err()
        );
        assert!(
            msg.contains("config.toml") && msg.contains("length_scale_m"),
            "{msg}"
        );
        fs::write(dir.join("coast.csv"), "x,y,lat,lon\n1,2,3\n").unwrap();
        let msg = format!(
            "{:#}",
            inputs::read_coast_csv(&dir.join("coast.csv")).unwrap_err()
        );
        assert!(msg.contains("coast.csv") && msg.contains("line 2"), "{msg}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn first_record_skips_fill_values() {
        let dir = synthetic_run("domain-first", 200e3);
        let rec = inputs::read_first_record(&dir.join("trajectories.nc")).unwrap();
        assert_eq!(rec.scenario.as_deref(), Some("domain-first"));
        assert_eq!(rec.time_s, 0.0);
        assert!(
            !rec.ids.contains(&100),
            "cell 0 (id 100) is not in the first record"
        );
        assert_eq!(rec.ids[0], 101);
        assert_eq!(rec.ids.len(), rec.xy.len());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reads_trajectory_writer_output() {
        use crate::io::trajectories::{Snapshot, TrajectoryMeta, TrajectoryWriter};
        let dir = test_dir("plot-trajwriter");
        let snap = |t: f64, ids: &[u64]| {
            let v = |f: f64| ids.iter().map(|&i| f * i as f64).collect::<Vec<_>>();
            Snapshot {
                time_s: t,
                ids: ids.to_vec(),
                x: v(1000.0),
                y: v(-500.0),
                lat: v(0.0),
                lon: v(0.0),
                u: v(0.0),
                v: v(0.0),
                h: v(1.0),
                a: v(0.0),
                area: v(1.0),
                origin: vec![],
            }
        };
        let mut w = TrajectoryWriter::new(TrajectoryMeta {
            title: "sphice box".into(),
            start_iso: "2024-01-15T06:00:00Z".into(),
            extra: vec![("scenario".into(), "box".into())],
            ..TrajectoryMeta::default()
        });
        w.push(snap(0.0, &[3, 5])).unwrap();
        w.push(snap(600.0, &[3, 5, 7])).unwrap();
        let path = dir.join("trajectories.nc");
        w.write(&path).unwrap();
        let rec = inputs::read_first_record(&path).unwrap();
        assert_eq!(rec.ids, vec![3, 5]);
        assert_eq!(rec.xy, vec![(3000.0, -1500.0), (5000.0, -2500.0)]);
        assert_eq!(rec.scenario.as_deref(), Some("box"));
        assert_eq!(rec.title.as_deref(), Some("sphice box"));
        assert!(
            rec.time_units
                .unwrap()
                .starts_with("seconds since 2024-01-15 06:00:00")
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    /// Renders a sample to `$SPHICE_PLOT_SAMPLE` for looking at it.
    #[test]
    #[ignore = "writes a sample image for inspection"]
    fn render_sample() {
        let out = PathBuf::from(std::env::var("SPHICE_PLOT_SAMPLE").unwrap());
        let dx: f64 = std::env::var("SPHICE_PLOT_DX").map_or(60e3, |v| v.parse().unwrap());
        let dir = synthetic_run("arctic-sample", dx);
        plot_domain(&dir, &out, &DomainPlot::default()).unwrap();
        fs::remove_dir_all(&dir).unwrap();
    }
}
