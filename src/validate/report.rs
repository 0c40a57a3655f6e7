//! The validation outputs of a run directory: `validation.json`, `validation.md` and the
//! figures, and the headline table printed at the end of `cargo run --release`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;

use super::figures::{BuoyMap, DailySeries, SpeedScatter};
use super::stats::Stats;
use super::{Matched, Validation};
use crate::io::{write_atomic, write_json};
use crate::plot::{Geography, render_to_file};

/// The paper's numbers (docs/model.md §10): 1993–97 run, and 1998 (Table 2 standard case).
pub struct PaperNumbers {
    /// Label.
    pub label: &'static str,
    /// N.
    pub n: Option<usize>,
    /// R.
    pub r: Option<f64>,
    /// RMSD, m/s.
    pub rmsd_ms: Option<f64>,
    /// Speed bias, m/s.
    pub speed_bias_ms: Option<f64>,
    /// Speed bias as a fraction of the mean buoy speed.
    pub speed_bias_frac: Option<f64>,
    /// Angle bias, degrees.
    pub angle_bias_deg: Option<f64>,
    /// Median binned R².
    pub r2_median_binned: Option<f64>,
}

/// Lindsay & Stern (2004) §3: the 1993–97 run and the 1998 standard case.
pub const PAPER: [PaperNumbers; 2] = [
    PaperNumbers {
        label: "paper 1993–97",
        n: Some(42_553),
        r: Some(0.76),
        rmsd_ms: Some(0.072),
        speed_bias_ms: Some(0.009),
        speed_bias_frac: None,
        angle_bias_deg: Some(8.0),
        r2_median_binned: Some(0.68),
    },
    PaperNumbers {
        label: "paper 1998",
        n: None,
        r: Some(0.798),
        rmsd_ms: Some(0.062),
        speed_bias_ms: None,
        speed_bias_frac: Some(0.021),
        angle_bias_deg: Some(2.9),
        r2_median_binned: Some(0.637),
    },
];

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

fn row(label: &str, s: &Stats) -> String {
    format!(
        "| {label} | {} | {:.3} | {:.3} | {:.3} | {:+.3} | {:+.1} % | {:+.1} | {:.2} | {} ({}) |",
        s.n,
        s.r,
        s.r2,
        s.rmsd_ms,
        s.speed_bias_ms,
        100.0 * s.speed_bias_frac,
        s.angle_bias_deg,
        s.scale,
        opt(s.r2_median_binned, 3),
        s.bins
    )
}

const HEADER: &str = "| | N | R | R² | RMSD (m/s) | speed bias (m/s) | speed bias | angle bias (°) | A | median binned R² (bins) |\n|---|---|---|---|---|---|---|---|---|---|";

/// The headline table: model, baselines, paper.
pub fn headline(v: &Validation) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "{HEADER}");
    let _ = writeln!(t, "{}", row("**model**", &v.model.all));
    for (name, label) in [
        ("unassimilated", "same model, no assimilation"),
        ("free_drift", "free drift"),
        ("wind_single_fit", "wind, one linear fit"),
        ("wind_binned_fit", "wind, fit per bin and month"),
    ] {
        if let Some(s) = v.baselines.get(name) {
            let _ = writeln!(t, "{}", row(label, &s.all));
        }
    }
    for p in &PAPER {
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} | {} | – | {} |",
            p.label,
            p.n.map_or("–".into(), |n| n.to_string()),
            opt(p.r, 3),
            opt(p.r.map(|r| r * r), 3),
            opt(p.rmsd_ms, 3),
            p.speed_bias_ms.map_or("–".into(), |b| format!("{b:+.3}")),
            p.speed_bias_frac
                .map_or("–".into(), |b| format!("{:+.1} %", 100.0 * b)),
            p.angle_bias_deg.map_or("–".into(), |b| format!("{b:+.1}")),
            opt(p.r2_median_binned, 3),
        );
    }
    t
}

/// The readable report.
pub fn markdown(v: &Validation, scenario: &str) -> String {
    let mut m = String::new();
    let c = &v.counts;
    let _ = writeln!(m, "# Buoy validation: {scenario}\n");
    let _ = writeln!(
        m,
        "Run `{}` against the buoys of `{}`. Daily buoy velocities come from 00 UTC positions a day apart \
(displacement in true metres over 86 400 s, at the mid-point). Model daily-mean velocities are \
interpolated to the buoy mid-points by SPH (eq 2, L = {:.0} km, {} nearest cells, un-normalised). \
Statistics follow docs/model.md §10: RMSD (eq 14), the complex fit U_model = A e^{{iθ}} U_buoy + D (eq 15) with \
its R², the speed bias, and the median R² over {:.0}-km × 1-month bins with at least {} buoy-days.\n",
        v.run_dir,
        v.buoys,
        v.options.length_m / 1e3,
        v.options.neighbours,
        v.options.bin_m / 1e3,
        v.options.min_per_bin
    );
    let _ = writeln!(m, "**Buoys scored:** {}.\n", v.scored_buoys.note);
    let _ = writeln!(m, "## Overall\n\n{}", headline(v));
    let _ = writeln!(
        m,
        "θ > 0: the model turns counter-clockwise of the buoys. A: magnitude scaling of the fit. \
The wind baselines are the Thomas (1999) linear model U_buoy = c·U_wind + D, fitted once over \
all buoy-days, or separately in each bin (in-sample, bins with fewer than {} buoy-days left \
out). Free drift is the same run with the internal stress off (`physics.rheology = \"free-drift\"`).\n",
        v.options.min_per_bin
    );
    if let Some(f) = &v.wind_fit {
        let _ = writeln!(
            m,
            "The single wind fit: |c| = {:.4} (ice speed as a fraction of the wind speed), arg c = {:+.1}° \
(ice direction relative to the wind, > 0 counter-clockwise), D = ({:+.4}, {:+.4}) m/s.\n",
            f.scale(),
            f.angle_deg(),
            f.d[0],
            f.d[1]
        );
    }
    let _ = writeln!(m, "## Seasons\n");
    let seasons: Vec<String> = v
        .season_months
        .iter()
        .map(|(n, [a, b])| format!("{n} = months {a}–{b}"))
        .collect();
    let _ = writeln!(
        m,
        "Seasons: {}. The paper does not define its seasons; its 1993–97 split (N = 28 239 winter, \
14 314 summer) is 8 months to 4. Paper 1993–97, winter/summer: speed bias +0.018/−0.009 m/s, \
RMSD 0.072/0.071 m/s, R 0.775/0.767.\n",
        seasons.join(", ")
    );
    let _ = writeln!(m, "{HEADER}");
    for (name, s) in &v.model.seasons {
        let _ = writeln!(m, "{}", row(&format!("model, {name}"), s));
        for (b, label) in [
            ("free_drift", "free drift"),
            ("wind_single_fit", "wind, one fit"),
        ] {
            if let Some(s) = v.baselines.get(b).and_then(|x| x.seasons.get(name)) {
                let _ = writeln!(m, "{}", row(&format!("{label}, {name}"), s));
            }
        }
    }
    if !v.model.months.is_empty() {
        let _ = writeln!(m, "\n## Months\n");
        let _ = writeln!(
            m,
            "By the month of the buoy-days' mid-points. RMSD of the free drift and of the single \
wind fit (fitted once over all months) on their own pairs of the month.\n"
        );
        let _ = writeln!(
            m,
            "| month | N | R | RMSD (m/s) | speed bias | angle bias (°) | free drift: speed bias | free drift: RMSD | wind fit: RMSD |\n|---|---|---|---|---|---|---|---|---|"
        );
        let month_of = |b: &str, name: &str| v.baselines.get(b).and_then(|x| x.months.get(name));
        for (name, s) in &v.model.months {
            let fd = month_of("free_drift", name);
            let wf = month_of("wind_single_fit", name);
            let _ = writeln!(
                m,
                "| {name} | {} | {:.3} | {:.3} | {:+.1} % | {:+.1} | {} | {} | {} |",
                s.n,
                s.r,
                s.rmsd_ms,
                100.0 * s.speed_bias_frac,
                s.angle_bias_deg,
                fd.map_or("–".into(), |f| format!(
                    "{:+.1} %",
                    100.0 * f.speed_bias_frac
                )),
                fd.map_or("–".into(), |f| format!("{:.3}", f.rmsd_ms)),
                wf.map_or("–".into(), |f| format!("{:.3}", f.rmsd_ms)),
            );
        }
    }
    let _ = writeln!(m, "\n## Buoy-days\n");
    let _ = writeln!(
        m,
        "- {} buoys; {} buoy-days from 00 UTC records a day apart.\n\
- Left out: {} of stationary (landfast) buoys, {} of buoys on land, {} faster than {:.1} m/s \
(bad fixes), {} outside the run's days, {} farther than L = {:.0} km from every cell.\n\
- Used: **{}**.\n",
        c.buoys,
        c.days,
        c.stationary,
        c.on_land,
        c.too_fast,
        v.options.max_buoy_speed_ms,
        c.outside_run,
        c.far_from_cells,
        v.options.length_m / 1e3,
        c.used
    );
    let _ = writeln!(
        m,
        "## Figures\n\n![speed scatter](validation_speed.png)\n\n![daily series](validation_daily.png)\n\n![buoys used](validation_buoys.png)\n"
    );
    m
}

/// Write `validation.json`, `validation.md` and the three figures into `dir`.
pub fn write(
    dir: &Path,
    v: &Validation,
    matched: &[Matched],
    scenario: &str,
    geography: Option<&Geography>,
) -> Result<()> {
    write_json(&dir.join("validation.json"), &serde_json::to_value(v)?)?;
    write_atomic(&dir.join("validation.md"), markdown(v, scenario).as_bytes())?;
    render_to_file(
        &dir.join("validation_speed.png"),
        (800, 800),
        false,
        &SpeedScatter {
            matched,
            title: format!("{scenario}: daily speed, N = {}", matched.len()),
        },
    )?;
    render_to_file(
        &dir.join("validation_daily.png"),
        (1100, 1100),
        false,
        &DailySeries {
            rows: &v.daily,
            title: format!("{scenario}: daily values (dots) and 30-day moving average (line)"),
        },
    )?;
    render_to_file(
        &dir.join("validation_buoys.png"),
        (1000, 1040),
        false,
        &BuoyMap {
            matched,
            geography,
            title: format!("{scenario}: buoy mid-points used ({})", matched.len()),
        },
    )?;
    Ok(())
}
