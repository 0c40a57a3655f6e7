//! Validation figures: model against buoy speed, the daily time series of the paper's Fig. 7,
//! and the map of buoy positions used (Fig. 6).

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DailyRow, Matched};
use crate::plot::{
    FONT, Figure, Geography, MapFrame, draw_err, draw_geography, km, series_panel, titled_panels,
};

/// Scatter of daily model speed against buoy speed with the 1:1 line.
pub struct SpeedScatter<'a> {
    /// The matched buoy-days.
    pub matched: &'a [Matched],
    /// Title.
    pub title: String,
}

fn speed(c: [f64; 2]) -> f64 {
    c[0].hypot(c[1])
}

impl Figure for SpeedScatter<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        root.fill(&WHITE).map_err(draw_err)?;
        let max = self
            .matched
            .iter()
            .map(|m| speed(m.model).max(speed(m.buoy.vel)))
            .fold(0.1f64, f64::max)
            .min(1.0);
        let top = (max * 10.0).ceil() / 10.0;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..top, 0.0..top)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("buoy speed (m/s)")
            .y_desc("model speed (m/s)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(draw_err)?;
        chart
            .draw_series(self.matched.iter().map(|m| {
                Circle::new(
                    (speed(m.buoy.vel), speed(m.model)),
                    2,
                    RGBColor(30, 90, 180).mix(0.35).filled(),
                )
            }))
            .map_err(draw_err)?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, 0.0), (top, top)],
                BLACK.stroke_width(1),
            ))
            .map_err(draw_err)?
            .label("1:1")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 15))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(draw_err)?;
        Ok(())
    }
}

/// Centred moving average of `window` days over the days that have a value.
pub fn moving_average(v: &[Option<f64>], window: usize) -> Vec<Option<f64>> {
    let h = window / 2;
    (0..v.len())
        .map(|i| {
            let lo = i.saturating_sub(h);
            let hi = (i + h + 1).min(v.len());
            let vals: Vec<f64> = v[lo..hi].iter().flatten().copied().collect();
            (!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64)
        })
        .collect()
}

/// The daily time series of N, speed bias, RMSD and mean model thickness, each with a 30-day
/// moving average (the paper's Fig. 7).
pub struct DailySeries<'a> {
    /// Rows, one per day.
    pub rows: &'a [DailyRow],
    /// Title.
    pub title: String,
}

impl Figure for DailySeries<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let panels = titled_panels(root, &self.title, 4)?;
        let day: Vec<f64> = self.rows.iter().map(|r| r.day_of_run).collect();
        let series: [(&str, Vec<Option<f64>>); 4] = [
            (
                "N (buoy-days)",
                self.rows.iter().map(|r| Some(r.n as f64)).collect(),
            ),
            (
                "speed bias (m/s)",
                self.rows.iter().map(|r| r.speed_bias_ms).collect(),
            ),
            ("RMSD (m/s)", self.rows.iter().map(|r| r.rmsd_ms).collect()),
            (
                "mean model h (m)",
                self.rows.iter().map(|r| Some(r.mean_h_m)).collect(),
            ),
        ];
        let x1 = day.last().copied().unwrap_or(1.0).max(1.0) + 1.0;
        for (k, (area, (name, vals))) in panels.iter().zip(&series).enumerate() {
            let finite: Vec<f64> = vals.iter().flatten().copied().collect();
            let (mut lo, mut hi) = finite
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
            if finite.is_empty() {
                (lo, hi) = (0.0, 1.0);
            }
            if k != 1 {
                lo = lo.min(0.0);
            }
            let pad = 0.05 * (hi - lo).max(1e-6);
            let mut chart = series_panel(
                area,
                0.0..x1,
                (lo - pad)..(hi + pad),
                name,
                (k == 3).then_some("days since the run start"),
            )?;
            if k == 1 {
                chart
                    .draw_series(LineSeries::new([(0.0, 0.0), (x1, 0.0)], BLACK))
                    .map_err(draw_err)?;
            }
            chart
                .draw_series(day.iter().zip(vals).filter_map(|(d, v)| {
                    v.map(|v| Circle::new((*d, v), 2, BLUE.mix(0.4).filled()))
                }))
                .map_err(draw_err)?;
            let avg = moving_average(vals, 30);
            chart
                .draw_series(LineSeries::new(
                    day.iter().zip(&avg).filter_map(|(d, v)| v.map(|v| (*d, v))),
                    RED.stroke_width(2),
                ))
                .map_err(draw_err)?;
        }
        Ok(())
    }
}

/// The buoy mid-points used, coloured by month, over the run's geography (Fig. 6).
pub struct BuoyMap<'a> {
    /// The matched buoy-days.
    pub matched: &'a [Matched],
    /// The run's geography, when it has one.
    pub geography: Option<&'a Geography>,
    /// Title.
    pub title: String,
}

/// Month colours (12, by month of year).
const MONTH_COLOURS: [RGBColor; 12] = [
    RGBColor(49, 54, 149),
    RGBColor(69, 117, 180),
    RGBColor(116, 173, 209),
    RGBColor(171, 217, 233),
    RGBColor(102, 189, 99),
    RGBColor(26, 152, 80),
    RGBColor(254, 224, 144),
    RGBColor(253, 174, 97),
    RGBColor(244, 109, 67),
    RGBColor(215, 48, 39),
    RGBColor(165, 0, 38),
    RGBColor(110, 60, 150),
];

const MONTHS: [&str; 12] = [
    "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
];

impl Figure for BuoyMap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        root.fill(&WHITE).map_err(draw_err)?;
        let (head, body) = root.split_vertically(40);
        head.draw_text(&self.title, &(FONT, 22).into_font().color(&BLACK), (15, 10))
            .map_err(draw_err)?;
        let extent = match self.geography {
            Some(g) => g.domain_extent(),
            None => crate::plot::inputs::extent(
                self.matched.iter().map(|m| (m.buoy.xy[0], m.buoy.xy[1])),
            ),
        };
        let frame = MapFrame::new(extent, 0.03, 14.0);
        let mut chart = frame.build(&body)?;
        if let Some(g) = self.geography {
            draw_geography(&mut chart, g, 1.0, false)?;
        }
        let mut seen = [false; 12];
        for m in self.matched {
            let month = (m.buoy.month().rem_euclid(12)) as usize;
            seen[month] = true;
        }
        for (month, colour) in MONTH_COLOURS.iter().enumerate() {
            if !seen[month] {
                continue;
            }
            let c = *colour;
            chart
                .draw_series(
                    self.matched
                        .iter()
                        .filter(|m| m.buoy.month().rem_euclid(12) as usize == month)
                        .map(move |m| Circle::new(km((m.buoy.xy[0], m.buoy.xy[1])), 2, c.filled())),
                )
                .map_err(draw_err)?
                .label(MONTHS[month])
                .legend(move |(x, y)| Circle::new((x + 8, y), 4, c.filled()));
        }
        crate::plot::draw_legend(&mut chart)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_skips_missing_days() {
        let v = [Some(1.0), None, Some(3.0), Some(5.0)];
        let a = moving_average(&v, 3);
        assert_eq!(a, [Some(1.0), Some(2.0), Some(4.0), Some(4.0)]);
    }
}
