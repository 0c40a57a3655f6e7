//! `sphice plot budget DIR`: the cells, ice area, volume and mean thickness of a run's
//! `budget.csv` against time, one panel each (the seasonal cycle of a multi-year run).

use std::path::Path;

use anyhow::{Context, Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, draw_err, render_to_file, series_panel, titled_panels};

/// The columns of `budget.csv` the plot draws, per full step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BudgetSeries {
    /// Model day of each row.
    pub day: Vec<f64>,
    /// The time of the first row, as written (ISO, UTC).
    pub first_time: String,
    /// Cells.
    pub cells: Vec<f64>,
    /// Ice area, km².
    pub ice_area_km2: Vec<f64>,
    /// Ice volume, km³.
    pub volume_km3: Vec<f64>,
    /// Mean thickness, m.
    pub mean_thickness_m: Vec<f64>,
}

/// The columns the plot needs, in the order of [`BudgetSeries`]'s series.
const COLUMNS: [&str; 5] = [
    "day",
    "cells",
    "ice_area_km2",
    "volume_km3",
    "mean_thickness_m",
];

/// Reads the series of `budget.csv` at `path`; errors name the file, the line and the column.
pub fn read_budget(path: &Path) -> Result<BudgetSeries> {
    let text = crate::base::limits::read_text_input(path, "budget file")?;
    parse_budget(&text).with_context(|| format!("invalid budget file {}", path.display()))
}

fn parse_budget(text: &str) -> Result<BudgetSeries> {
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        bail!("the file is empty (expected a header line starting with `day,time,cells`)");
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let column = |name: &str| {
        names
            .iter()
            .position(|n| *n == name)
            .with_context(|| format!("line 1: no column `{name}` in the header"))
    };
    let idx: Vec<usize> = COLUMNS.iter().map(|c| column(c)).collect::<Result<_>>()?;
    let time = column("time")?;
    let mut s = BudgetSeries::default();
    for (k, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != names.len() {
            bail!(
                "line {}: {} fields, expected {} as in the header",
                k + 1,
                f.len(),
                names.len()
            );
        }
        let mut v = [0.0; 5];
        for (slot, (&i, name)) in v.iter_mut().zip(idx.iter().zip(COLUMNS)) {
            *slot = f[i]
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .with_context(|| {
                    format!("line {}: `{name}` is {:?}, expected a number", k + 1, f[i])
                })?;
        }
        if s.day.is_empty() {
            s.first_time = f[time].trim().to_string();
        }
        s.day.push(v[0]);
        s.cells.push(v[1]);
        s.ice_area_km2.push(v[2]);
        s.volume_km3.push(v[3]);
        s.mean_thickness_m.push(v[4]);
    }
    if s.day.is_empty() {
        bail!("no rows after the header (a run writes one per full step)");
    }
    Ok(s)
}

/// The four panels of a budget series.
struct BudgetFigure<'a> {
    s: &'a BudgetSeries,
    title: String,
}

impl Figure for BudgetFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let panels = titled_panels(root, &self.title, 4)?;
        let s = self.s;
        let series: [(&str, Vec<f64>); 4] = [
            ("cells", s.cells.clone()),
            (
                "ice area (10⁶ km²)",
                s.ice_area_km2.iter().map(|a| a / 1e6).collect(),
            ),
            (
                "volume (10³ km³)",
                s.volume_km3.iter().map(|v| v / 1e3).collect(),
            ),
            ("mean thickness (m)", s.mean_thickness_m.clone()),
        ];
        let x0 = s.day.first().copied().unwrap_or(0.0).min(0.0);
        let x1 = s.day.last().copied().unwrap_or(1.0).max(x0 + 1.0);
        for (k, (panel, (name, vals))) in panels.iter().zip(&series).enumerate() {
            let (lo, hi) = vals
                .iter()
                .fold((0.0f64, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
            let hi = if hi > lo { hi } else { lo + 1.0 };
            let x_desc = format!("model day (day {} is {} UTC)", s.day[0], s.first_time);
            let mut chart = series_panel(
                panel,
                x0..x1,
                lo..(hi + 0.05 * (hi - lo)),
                name,
                (k == 3).then_some(x_desc.as_str()),
            )?;
            chart
                .draw_series(LineSeries::new(
                    s.day.iter().copied().zip(vals.iter().copied()),
                    BLUE.stroke_width(2),
                ))
                .map_err(draw_err)?;
        }
        Ok(())
    }
}

/// Draws the budget of the run in `dir` (its `budget.csv`) to `out` (PNG, or SVG with `svg`),
/// written atomically.
pub fn plot_budget(dir: &Path, out: &Path, svg: bool) -> Result<()> {
    let s = read_budget(&dir.join("budget.csv"))?;
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let figure = BudgetFigure {
        s: &s,
        title: format!("Ice budget of {name}: cells, ice area, volume, mean thickness"),
    };
    render_to_file(out, (1200, 1100), svg, &figure)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str =
        "day,time,cells,cell_area_km2,ice_area_km2,volume_km3,mean_thickness_m,closure";

    /// The series are read by column name, and a bad value names its line and column.
    #[test]
    fn budget_rows_are_read_by_column_and_errors_name_the_line() {
        let text = format!(
            "{HEAD}\n0.50,2024-01-01T12:00:00,697,7.0e6,6.9e6,12709.67,1.82,0\n\
             1.00,2024-01-02T00:00:00,696,7.0e6,6.8e6,12709.67,1.84,0\n"
        );
        let s = parse_budget(&text).unwrap();
        assert_eq!(s.day, [0.5, 1.0]);
        assert_eq!(s.cells, [697.0, 696.0]);
        assert_eq!(s.ice_area_km2, [6.9e6, 6.8e6]);
        assert_eq!(s.mean_thickness_m, [1.82, 1.84]);
        assert_eq!(s.first_time, "2024-01-01T12:00:00");
        let bad = format!("{HEAD}\n0.50,2024-01-01T12:00:00,697,7.0e6,NaN,1.0,1.8,0\n");
        let msg = format!("{:#}", parse_budget(&bad).unwrap_err());
        assert!(
            msg.contains("line 2") && msg.contains("ice_area_km2"),
            "{msg}"
        );
        let short = format!("{HEAD}\n0.50,2024-01-01T12:00:00,697\n");
        let msg = format!("{:#}", parse_budget(&short).unwrap_err());
        assert!(msg.contains("line 2") && msg.contains("3 fields"), "{msg}");
        let msg = format!("{:#}", parse_budget("day,cells\n").unwrap_err());
        assert!(msg.contains("no column `ice_area_km2`"), "{msg}");
        assert!(parse_budget(&format!("{HEAD}\n")).is_err());
    }
}
