//! `sphice plot domain DIR`: the geography of a run.

use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::inputs::{
    FirstRecord, Geography, SphSettings, Xy, extent, read_coast_csv, read_domain_geojson,
    read_first_record, read_sph_settings,
};
use super::{FONT, Figure, MapChart, MapFrame, draw_err, draw_geography, km, render_to_file};

/// Options of a domain plot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DomainPlot {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Write SVG instead of PNG.
    pub svg: bool,
}

impl Default for DomainPlot {
    fn default() -> Self {
        Self {
            width: 1400,
            height: 1400,
            svg: false,
        }
    }
}

/// Draws the geography of the run in `dir` to `out` (PNG, or SVG with
/// `opts.svg`): coastline, domain outline, open boundaries, coastal points
/// and the cells of the first output record, with one cell's neighbours and
/// the circle of radius L around it (cf. Lindsay & Stern 2004, Fig. 3).
///
/// Reads `coast.csv`, `domain.geojson`, `trajectories.nc` and `config.toml`
/// from `dir`; the image is written atomically.
///
/// # Errors
/// Fails if one of the files is missing or malformed (the message names the
/// file), if the first record has no cell, or on drawing and I/O errors.
pub fn plot_domain(dir: &Path, out: &Path, opts: &DomainPlot) -> Result<()> {
    let figure = DomainFigure::read(dir)?;
    render_to_file(out, (opts.width, opts.height), opts.svg, &figure)
}

/// A neighbour of the marked cell.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Neighbour {
    /// Index into the cells of the first record.
    Cell(usize),
    /// Index into the coastal points.
    Coast(usize),
}

/// Everything drawn by the domain plot.
struct DomainFigure {
    geo: Geography,
    coast: Vec<Xy>,
    cells: FirstRecord,
    sph: SphSettings,
    /// Index of the marked cell in `cells`.
    marked: usize,
    neighbours: Vec<Neighbour>,
    scenario: String,
    date: String,
}

/// Index of the cell nearest the centroid of all cells (lowest index on ties).
fn central_cell(xy: &[Xy]) -> Option<usize> {
    let n = xy.len() as f64;
    let (sx, sy) = xy.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let c = (sx / n, sy / n);
    let d2 = |p: &Xy| (p.0 - c.0).powi(2) + (p.1 - c.1).powi(2);
    (0..xy.len()).min_by(|&i, &j| d2(&xy[i]).total_cmp(&d2(&xy[j])))
}

/// The `k` nearest neighbours of cell `i` among the other cells and the
/// coastal points (brute force; ties go to cells, then lower indices).
fn nearest_neighbours(cells: &[Xy], coast: &[Xy], i: usize, k: usize) -> Vec<Neighbour> {
    let p = cells[i];
    let d2 = |q: &Xy| (q.0 - p.0).powi(2) + (q.1 - p.1).powi(2);
    let mut all: Vec<(f64, Neighbour)> = cells
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != i)
        .map(|(j, q)| (d2(q), Neighbour::Cell(j)))
        .chain(
            coast
                .iter()
                .enumerate()
                .map(|(j, q)| (d2(q), Neighbour::Coast(j))),
        )
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    all.into_iter().take(k).map(|(_, n)| n).collect()
}

/// The other cells within `radius` of cell `i`, nearest first (the consistent scheme's
/// neighbours: its boundary particles lie on land, not at the coastal points).
fn cells_within(cells: &[Xy], i: usize, radius: f64) -> Vec<Neighbour> {
    let p = cells[i];
    let d2 = |q: &Xy| (q.0 - p.0).powi(2) + (q.1 - p.1).powi(2);
    let mut all: Vec<(f64, Neighbour)> = cells
        .iter()
        .enumerate()
        .filter(|&(j, q)| j != i && d2(q) <= radius * radius)
        .map(|(j, q)| (d2(q), Neighbour::Cell(j)))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    all.into_iter().map(|(_, n)| n).collect()
}

/// `"YYYY-MM-DD HH:MM UTC"` of `time_s` seconds after the reference time of
/// CF units `"seconds since ..."`, or `None` if the units cannot be parsed.
fn record_date(units: Option<&str>, time_s: f64) -> Option<String> {
    use chrono::{NaiveDate, NaiveDateTime, TimeDelta};
    let reference = units?.trim().strip_prefix("seconds since")?.trim();
    let reference = reference.trim_end_matches('Z').trim_end_matches(" UTC");
    let start = NaiveDateTime::parse_from_str(reference, "%Y-%m-%d %H:%M:%S%.f")
        .or_else(|_| NaiveDateTime::parse_from_str(reference, "%Y-%m-%dT%H:%M:%S%.f"))
        .ok()
        .or_else(|| {
            NaiveDate::parse_from_str(reference, "%Y-%m-%d")
                .ok()
                .and_then(|d| d.and_hms_opt(0, 0, 0))
        })?;
    let t =
        start.checked_add_signed(TimeDelta::try_milliseconds((time_s * 1e3).round() as i64)?)?;
    Some(t.format("%Y-%m-%d %H:%M UTC").to_string())
}

impl DomainFigure {
    fn read(dir: &Path) -> Result<Self> {
        let coast = read_coast_csv(&dir.join("coast.csv"))?;
        let geo = read_domain_geojson(&dir.join("domain.geojson"))?;
        let traj_path = dir.join("trajectories.nc");
        let cells = read_first_record(&traj_path)?;
        let sph = read_sph_settings(&dir.join("config.toml"))?;
        let marked = central_cell(&cells.xy);
        let Some(marked) = marked else {
            anyhow::bail!(
                "the first record of {} has no cell to draw",
                traj_path.display()
            );
        };
        let neighbours = if sph.consistent {
            cells_within(&cells.xy, marked, sph.support_m)
        } else {
            nearest_neighbours(&cells.xy, &coast, marked, sph.neighbours)
        };
        let scenario = cells
            .scenario
            .clone()
            .or_else(|| cells.title.clone())
            .filter(|s| !s.trim().is_empty())
            .unwrap_or_else(|| {
                dir.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "unnamed".into())
            });
        let date = record_date(cells.time_units.as_deref(), cells.time_s)
            .unwrap_or_else(|| format!("t = {} s", cells.time_s));
        Ok(Self {
            geo,
            coast,
            cells,
            sph,
            marked,
            neighbours,
            scenario,
            date,
        })
    }

    fn neighbour_xy(&self, n: Neighbour) -> Xy {
        match n {
            Neighbour::Cell(j) => self.cells.xy[j],
            Neighbour::Coast(j) => self.coast[j],
        }
    }

    /// Half-width (m) of the zoom window around the marked cell.
    fn zoom_half_width(&self) -> f64 {
        let p = self.cells.xy[self.marked];
        let far = self
            .neighbours
            .iter()
            .map(|&n| {
                let q = self.neighbour_xy(n);
                (q.0 - p.0).hypot(q.1 - p.1)
            })
            .fold(0.0, f64::max);
        1.2 * far.max(self.sph.radius_m())
    }

    /// Draws the points, the marked cell, its neighbours and the circle of
    /// radius L on a map chart (legend entries with `legend`).
    fn draw_points<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut MapChart<'a, DB>,
        s: f64,
        legend: bool,
    ) -> Result<()> {
        let (xr, yr) = super::view_km(chart);
        let visible = |p: &(f64, f64)| xr.contains(&p.0) && yr.contains(&p.1);
        let px = |v: f64| ((v * s).round() as i32).max(1);
        let lw = |v: f64| ((v * s).round() as u32).max(1);

        let coast_colour = RGBColor(150, 90, 30);
        let r_coast = px(3.0);
        let anno = chart
            .draw_series(
                self.coast
                    .iter()
                    .copied()
                    .map(km)
                    .filter(visible)
                    .map(|p| TriangleMarker::new(p, r_coast + 1, coast_colour.filled())),
            )
            .map_err(draw_err)?;
        if legend {
            anno.label(format!("Coastal points ({})", self.coast.len()))
                .legend(move |c| TriangleMarker::new(c, r_coast + 2, coast_colour.filled()));
        }

        let cell_colour = RGBColor(45, 110, 180);
        let r_cell = px(2.6);
        let anno = chart
            .draw_series(
                self.cells
                    .xy
                    .iter()
                    .copied()
                    .map(km)
                    .filter(visible)
                    .map(|p| Circle::new(p, r_cell, cell_colour.filled())),
            )
            .map_err(draw_err)?;
        if legend {
            anno.label(format!("Cells at {} ({})", self.date, self.cells.xy.len()))
                .legend(move |c| Circle::new(c, r_cell + 1, cell_colour.filled()));
        }

        let red = RGBColor(215, 25, 40);
        let centre = km(self.cells.xy[self.marked]);
        // Spokes to the neighbours.
        let spokes: Vec<_> = self
            .neighbours
            .iter()
            .map(|&n| km(self.neighbour_xy(n)))
            .filter(visible)
            .map(|q| PathElement::new(vec![centre, q], red.mix(0.45).stroke_width(lw(1.2))))
            .collect();
        if visible(&centre) {
            chart.draw_series(spokes).map_err(draw_err)?;
        }

        // Circle of radius L (r_s), clipped like any polyline.
        let radius = self.sph.radius_m();
        let ring: Vec<Xy> = (0..=240)
            .map(|i| {
                let a = f64::from(i) / 240.0 * std::f64::consts::TAU;
                (
                    self.cells.xy[self.marked].0 + radius * a.cos(),
                    self.cells.xy[self.marked].1 + radius * a.sin(),
                )
            })
            .collect();
        let ring_km: Vec<(f64, f64)> = ring.iter().copied().map(km).collect();
        let circle_style = red.stroke_width(lw(2.2));
        let mut first = legend;
        for piece in super::clip_polyline(&ring_km, &(xr.clone(), yr.clone())) {
            let anno = chart
                .draw_series(DashedLineSeries::new(piece, px(9.0), px(6.0), circle_style))
                .map_err(draw_err)?;
            if first {
                first = false;
                anno.label(if self.sph.consistent {
                    format!("The kernel's support, r_s = {} km", fmt_km(radius / 1e3))
                } else {
                    format!("Circle of radius L = {} km", fmt_km(radius / 1e3))
                })
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x - 12, y), (x + 12, y)], circle_style)
                });
            }
        }

        let r_nb = px(6.5);
        let nb_style = red.stroke_width(lw(2.2));
        let anno = chart
            .draw_series(
                self.neighbours
                    .iter()
                    .map(|&n| km(self.neighbour_xy(n)))
                    .filter(visible)
                    .map(|p| Circle::new(p, r_nb, nb_style)),
            )
            .map_err(draw_err)?;
        if legend {
            anno.label(if self.sph.consistent {
                format!("Its {} neighbours within r_s", self.neighbours.len())
            } else {
                format!(
                    "Its {} nearest neighbours (cells and coast)",
                    self.neighbours.len()
                )
            })
            .legend(move |c| Circle::new(c, r_nb, nb_style));
        }

        let r_mark = px(7.5);
        let ring_w = lw(1.5);
        let id = self.cells.ids[self.marked];
        let anno = chart
            .draw_series(visible(&centre).then(|| {
                EmptyElement::at(centre)
                    + Circle::new((0, 0), r_mark, red.filled())
                    + Circle::new((0, 0), r_mark, BLACK.stroke_width(lw(1.5)))
            }))
            .map_err(draw_err)?;
        if legend {
            anno.label(format!("Marked cell (id {id})"))
                .legend(move |c| {
                    EmptyElement::at(c)
                        + Circle::new((0, 0), r_mark, red.filled())
                        + Circle::new((0, 0), r_mark, BLACK.stroke_width(ring_w))
                });
        }
        Ok(())
    }
}

/// The vertices of a polyline with `n - 1` points inserted in each segment.
fn densify(line: &[Xy], n: usize) -> impl Iterator<Item = Xy> + '_ {
    line.windows(2).flat_map(move |seg| {
        (0..n).map(move |k| {
            let t = k as f64 / n as f64;
            (
                seg[0].0 + t * (seg[1].0 - seg[0].0),
                seg[0].1 + t * (seg[1].1 - seg[0].1),
            )
        })
    })
}

/// `120` or `37.5`: km without trailing zeros.
fn fmt_km(v: f64) -> String {
    let s = format!("{v:.1}");
    s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
}

/// Colour of the subtitle.
const SUBTITLE_GREY: RGBColor = RGBColor(70, 70, 70);

/// Map corners, in the order tried for the inset and the legend.
const CORNERS: [SeriesLabelPosition; 4] = [
    SeriesLabelPosition::UpperRight,
    SeriesLabelPosition::UpperLeft,
    SeriesLabelPosition::LowerRight,
    SeriesLabelPosition::LowerLeft,
];

/// Whether `corner` is on the right / at the top.
fn corner_sides(corner: &SeriesLabelPosition) -> (bool, bool) {
    match corner {
        SeriesLabelPosition::UpperRight => (true, true),
        SeriesLabelPosition::UpperLeft => (false, true),
        SeriesLabelPosition::LowerRight => (true, false),
        _ => (false, false),
    }
}

impl Figure for DomainFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (w, h) = root.dim_in_pixel();
        let s = f64::from(w.min(h)) / 1400.0;
        root.fill(&WHITE).map_err(draw_err)?;

        // Title band.
        let band = (100.0 * s).round() as u32;
        let (top, body) = root.split_vertically(band);
        let centre = |size: f64, colour: &'static RGBColor| {
            TextStyle::from((FONT, size).into_font())
                .color(colour)
                .pos(Pos::new(HPos::Center, VPos::Top))
        };
        let title = format!("Domain of scenario “{}”, {}", self.scenario, self.date);
        top.draw_text(
            &title,
            &centre(36.0 * s, &BLACK),
            ((w / 2) as i32, (22.0 * s) as i32),
        )
        .map_err(draw_err)?;
        let stencil = if self.sph.consistent {
            format!("Wendland C2, r_s = {} km", fmt_km(self.sph.support_m / 1e3))
        } else {
            format!(
                "L = {} km, {} neighbours",
                fmt_km(self.sph.length_scale_m / 1e3),
                self.sph.neighbours
            )
        };
        let subtitle = format!(
            "{} cells, {} coastal points · EPSG:3413 polar stereographic plane · {stencil}",
            self.cells.xy.len(),
            self.coast.len(),
        );
        top.draw_text(
            &subtitle,
            &centre(21.0 * s, &SUBTITLE_GREY),
            ((w / 2) as i32, (66.0 * s) as i32),
        )
        .map_err(draw_err)?;

        // Main map.
        let all = self
            .geo
            .domain
            .iter()
            .chain(&self.cells.xy)
            .chain(&self.coast)
            .copied();
        let frame = MapFrame::new(extent(all), 0.03, 19.0 * s);
        let mut chart = frame.build(&body)?;
        let (xr, yr) = super::view_km(&chart);

        // Corner crowding: points in a corner box of 38 % of each side.
        let crowding = |corner: &SeriesLabelPosition| {
            let (right, top) = corner_sides(corner);
            let fx = 0.38 * (xr.end - xr.start);
            let fy = 0.38 * (yr.end - yr.start);
            let inside = |p: &(f64, f64)| {
                let okx = if right {
                    p.0 > xr.end - fx
                } else {
                    p.0 < xr.start + fx
                };
                let oky = if top {
                    p.1 > yr.end - fy
                } else {
                    p.1 < yr.start + fy
                };
                okx && oky
            };
            let cells = self.cells.xy.iter().copied().map(km).filter(inside).count();
            let coast = self.coast.iter().copied().map(km).filter(inside).count();
            // Never hide the marked cell or an open boundary.
            let near = inside(&km(self.cells.xy[self.marked]));
            let open = self
                .geo
                .open_boundaries
                .iter()
                .flat_map(|(_, line)| densify(line, 20))
                .map(km)
                .filter(inside)
                .count();
            cells + coast + 10_000 * open + if near { 1_000_000 } else { 0 }
        };
        let mut corners: Vec<(usize, usize)> = CORNERS
            .iter()
            .enumerate()
            .map(|(i, c)| (crowding(c), i))
            .collect();
        corners.sort();

        let zoom = self.zoom_half_width();
        let want_inset = zoom < 0.12 * (xr.end - xr.start).min(yr.end - yr.start) * 1e3;
        let (inset_corner, legend_corner) = if want_inset {
            (Some(corners[0].1), corners[1].1)
        } else {
            (None, corners[0].1)
        };

        draw_geography(&mut chart, &self.geo, s, true)?;
        self.draw_points(&mut chart, s, true)?;
        let c = self.cells.xy[self.marked];
        if want_inset {
            let sq = vec![
                km((c.0 - zoom, c.1 - zoom)),
                km((c.0 + zoom, c.1 - zoom)),
                km((c.0 + zoom, c.1 + zoom)),
                km((c.0 - zoom, c.1 + zoom)),
                km((c.0 - zoom, c.1 - zoom)),
            ];
            chart
                .draw_series(std::iter::once(PathElement::new(
                    sq,
                    RGBColor(60, 60, 60).stroke_width(((1.5 * s).round() as u32).max(1)),
                )))
                .map_err(draw_err)?;
        }
        chart
            .configure_series_labels()
            .position(CORNERS[legend_corner].clone())
            .margin((14.0 * s) as u32)
            .legend_area_size((40.0 * s) as u32)
            .label_font((FONT, 19.0 * s).into_font())
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(90, 90, 90))
            .draw()
            .map_err(draw_err)?;

        if let Some(corner) = inset_corner {
            let (px, py) = chart.plotting_area().get_pixel_range();
            let side = (0.36 * f64::from((px.end - px.start).min(py.end - py.start))) as i32;
            let gap = (14.0 * s) as i32;
            let (right, top) = corner_sides(&CORNERS[corner]);
            let x0 = if right {
                px.end - gap - side
            } else {
                px.start + gap
            };
            let y0 = if top {
                py.start + gap
            } else {
                py.end - gap - side
            };
            let area = root.clone().shrink((x0, y0), (side, side));
            area.fill(&WHITE).map_err(draw_err)?;
            area.draw(&Rectangle::new(
                [(0, 0), (side - 1, side - 1)],
                RGBColor(60, 60, 60).stroke_width(((1.5 * s).round() as u32).max(1)),
            ))
            .map_err(draw_err)?;
            let mut inset = MapFrame::new(
                (c.0 - zoom, c.0 + zoom, c.1 - zoom, c.1 + zoom),
                0.0,
                14.0 * s,
            );
            inset.axis_titles = false;
            let mut zoomed = inset.build(&area)?;
            draw_geography(&mut zoomed, &self.geo, s, false)?;
            self.draw_points(&mut zoomed, s * 1.2, false)?;
            area.draw_text(
                "Zoom on the marked cell",
                &TextStyle::from((FONT, 15.0 * s).into_font()).color(&RGBColor(60, 60, 60)),
                ((6.0 * s) as i32, (4.0 * s) as i32),
            )
            .map_err(draw_err)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a square lattice of spacing Δx the support r_s = 2.5Δx holds the 20 nodes with
    /// i² + j² ≤ 6.25 (the 4 at Δx, 4 at √2Δx, 4 at 2Δx, 8 at √5Δx), nearest first; the paper's
    /// k nearest neighbours take coastal points nearer than a cell.
    #[test]
    fn the_neighbourhoods_of_each_scheme() {
        let dx = 100e3;
        let cells: Vec<Xy> = (0..81)
            .map(|k| (f64::from(k % 9) * dx, f64::from(k / 9) * dx))
            .collect();
        let centre = 40;
        let nb = cells_within(&cells, centre, 2.5 * dx);
        assert_eq!(nb.len(), 20);
        let dist = |n: &Neighbour| match *n {
            Neighbour::Cell(j) => {
                (cells[j].0 - cells[centre].0).hypot(cells[j].1 - cells[centre].1) / dx
            }
            Neighbour::Coast(_) => unreachable!(),
        };
        let d: Vec<f64> = nb.iter().map(dist).collect();
        assert!(d.windows(2).all(|w| w[0] <= w[1]));
        assert!(
            (d[0] - 1.0).abs() < 1e-12 && (d[19] - 5f64.sqrt()).abs() < 1e-12,
            "{d:?}"
        );
        let coast = [(cells[centre].0 + 0.5 * dx, cells[centre].1)];
        let paper = nearest_neighbours(&cells, &coast, centre, 5);
        assert_eq!(paper[0], Neighbour::Coast(0));
        assert_eq!(paper.len(), 5);
    }
}
