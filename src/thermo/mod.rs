//! Ice thickness, compactness and area between RKF45 sub-steps (eqs 10–11) and the thermodynamic
//! sources behind the [`Thermodynamics`] trait (eqs 12–13): [`NoSources`], and [`Hibler`] with a
//! [`GrowthTable`] f(h, month) (the paper's choice; the committed table is docs/model.md §6.2's
//! placeholder, replaceable by the Thorndike et al. 1975 values).

use anyhow::{Context, Result, bail, ensure};
use chrono::{Datelike, NaiveDateTime};

mod options;

pub use options::{
    AirTemperatureSource, DivergenceUpdate, MonthInterpolation, ThermoConfig, ThermoSources,
};

/// The committed placeholder growth table (docs/model.md §6.2), cm/day.
pub const BUILTIN_GROWTH_TABLE: &str = include_str!("../../assets/growth_table_placeholder.csv");

/// A thermodynamic growth-rate table f(h, month): thickness nodes × 12 months, m/s.
#[derive(Debug, Clone, PartialEq)]
pub struct GrowthTable {
    /// Thickness nodes, m, ascending from 0.
    pub h: Vec<f64>,
    /// Rates [node][month], m/s.
    pub rate: Vec<[f64; 12]>,
}

impl GrowthTable {
    /// Parse the CSV layout of `assets/growth_table_placeholder.csv` (`#` comments, a header,
    /// then h_m and 12 monthly rates in cm/day per row); `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<GrowthTable> {
        let mut rows = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        match rows.next() {
            Some((_, h)) if h.split(',').count() == 13 => {}
            Some((i, h)) => bail!(
                "{file} line {}: header `{h}` must have 13 columns (h_m, jan..dec)",
                i + 1
            ),
            None => bail!("{file}: no header and no rows"),
        }
        let (mut hs, mut rate) = (vec![], vec![]);
        for (i, line) in rows {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            ensure!(
                f.len() == 13,
                "{file} line {}: expected 13 columns (h_m and 12 months), found {}",
                i + 1,
                f.len()
            );
            let num = |k: usize| -> Result<f64> {
                let v: f64 = f[k].parse().with_context(|| {
                    format!(
                        "{file} line {} column {}: `{}` is not a number",
                        i + 1,
                        k + 1,
                        f[k]
                    )
                })?;
                ensure!(v.is_finite(), "{file} line {}: non-finite value", i + 1);
                Ok(v)
            };
            let h = num(0)?;
            ensure!(
                hs.last().is_none_or(|&p| h > p) && h >= 0.0,
                "{file} line {}: thickness {h} must be non-negative and above the row before",
                i + 1
            );
            let mut r = [0.0; 12];
            for (m, slot) in r.iter_mut().enumerate() {
                *slot = num(m + 1)? / 100.0 / 86400.0;
            }
            hs.push(h);
            rate.push(r);
        }
        ensure!(
            hs.len() >= 2,
            "{file}: at least two thickness rows are needed"
        );
        ensure!(
            hs[0] == 0.0,
            "{file}: the first row must be h = 0 (open water)"
        );
        Ok(GrowthTable { h: hs, rate })
    }

    /// The table a configuration names.
    pub fn read(spec: &str) -> Result<GrowthTable> {
        if spec == "builtin:placeholder" {
            return Self::parse(BUILTIN_GROWTH_TABLE, spec);
        }
        let text =
            crate::base::limits::read_text_input(std::path::Path::new(spec), "growth table")?;
        Self::parse(&text, spec)
    }

    /// f(h) in month `m` (0–11), m/s: linear between nodes, constant beyond the last.
    pub fn rate_in_month(&self, h: f64, m: usize) -> f64 {
        let n = self.h.len();
        if h >= self.h[n - 1] {
            return self.rate[n - 1][m];
        }
        let h = h.max(0.0);
        let k = self.h.partition_point(|&v| v <= h).clamp(1, n - 1);
        let s = (h - self.h[k - 1]) / (self.h[k] - self.h[k - 1]);
        (1.0 - s) * self.rate[k - 1][m] + s * self.rate[k][m]
    }
}

/// Hibler (1979) thermodynamic sources from a growth table (eqs 12–13):
/// S_h = f(h/A) A + f(0)(1 − A), S_A = max[f(0)(1 − A)/h_lead, 0] + min[A S_h/(2h), 0].
#[derive(Debug, Clone)]
pub struct Hibler {
    /// The growth table.
    pub table: GrowthTable,
    /// h_lead, m.
    pub h_lead: f64,
    /// Run start (t = 0).
    pub start: NaiveDateTime,
    /// Reading of the table between months.
    pub months: MonthInterpolation,
}

impl Hibler {
    /// f(h) at time `t` (s since the start), m/s.
    pub fn rate(&self, h: f64, t: f64) -> f64 {
        let when = self.start + chrono::Duration::milliseconds((t * 1000.0) as i64);
        let m = when.month0() as usize;
        match self.months {
            MonthInterpolation::Step => self.table.rate_in_month(h, m),
            MonthInterpolation::Linear => {
                // position within the month relative to its middle
                let days = days_in_month(when.year(), when.month()) as f64;
                let frac = (when.day0() as f64 + when.num_seconds_from_midnight_f64() / 86400.0)
                    / days
                    - 0.5;
                let other = if frac >= 0.0 {
                    (m + 1) % 12
                } else {
                    (m + 11) % 12
                };
                let w = frac.abs();
                (1.0 - w) * self.table.rate_in_month(h, m) + w * self.table.rate_in_month(h, other)
            }
        }
    }
}

trait SecondsFromMidnight {
    fn num_seconds_from_midnight_f64(&self) -> f64;
}

impl SecondsFromMidnight for NaiveDateTime {
    fn num_seconds_from_midnight_f64(&self) -> f64 {
        use chrono::Timelike;
        self.num_seconds_from_midnight() as f64
    }
}

fn days_in_month(y: i32, m: u32) -> u32 {
    let first = chrono::NaiveDate::from_ymd_opt(y, m, 1).expect("valid month");
    let next = if m == 12 {
        chrono::NaiveDate::from_ymd_opt(y + 1, 1, 1)
    } else {
        chrono::NaiveDate::from_ymd_opt(y, m + 1, 1)
    }
    .expect("valid month");
    (next - first).num_days() as u32
}

/// Hibler's eqs 12–13 for a growth rate f(h_ice): (S_h, S_A).
pub fn hibler_sources(f: impl Fn(f64) -> f64, h: f64, a: f64, h_lead: f64) -> (f64, f64) {
    let a_eff = a.max(1e-3);
    let f0 = f(0.0);
    let s_h = f(h / a_eff) * a + f0 * (1.0 - a);
    let grow = (f0 * (1.0 - a) / h_lead).max(0.0);
    let melt = if h > 0.0 {
        (a * s_h / (2.0 * h)).min(0.0)
    } else {
        0.0
    };
    (s_h, grow + melt)
}

impl Thermodynamics for Hibler {
    fn sources(&self, t: f64, _x: f64, _y: f64, h: f64, a: f64) -> (f64, f64) {
        hibler_sources(|hh| self.rate(hh, t), h, a, self.h_lead)
    }
    fn name(&self) -> &'static str {
        "growth-table"
    }
    fn open_water_growth(&self, t: f64) -> Option<f64> {
        Some(self.rate(0.0, t))
    }
}

/// The zero-layer (Semtner 1976 type) growth law driven by the air temperature, the paper's
/// stated next step: f(h) = [k (T_f − T_a)⁺/(h + k/C_a) − F_w]/(ρ_i L_f) − M(month), with the
/// constants and the monthly melt M of docs/model.md §6.2 (so a uniform T_a equal to the monthly
/// surface temperature reproduces the placeholder table). T_a comes from a field, e.g. the
/// buoys' `iTa_2m` analysed every 12 h. Sources then follow Hibler's eqs 12–13.
pub struct AirTemperature {
    /// Air temperature, °C, as the first component of a field of (t, x, y).
    pub air: Box<dyn crate::forcing::VectorField>,
    /// h_lead, m.
    pub h_lead: f64,
    /// Run start.
    pub start: NaiveDateTime,
}

/// Constants of the zero-layer law (docs/model.md §6.2).
pub mod zero_layer {
    /// ρ_i L_f, J/m³.
    pub const RHO_LF: f64 = 910.0 * 3.34e5;
    /// Effective conductivity of ice and snow, W/(m K).
    pub const K_EFF: f64 = 1.3;
    /// Surface exchange coefficient, W/(m² K).
    pub const C_A: f64 = 15.0;
    /// Freezing temperature of sea water, °C.
    pub const T_F: f64 = -1.8;
    /// Ocean heat flux, W/m².
    pub const F_W: f64 = 2.0;
    /// Melt of ice (h > 0) by month, cm/day.
    pub const MELT_ICE: [f64; 12] = [
        0.0, 0.0, 0.0, 0.0, 0.05, 0.35, 0.7, 0.35, 0.05, 0.0, 0.0, 0.0,
    ];
    /// Melt of open water (h = 0) by month, cm/day.
    pub const MELT_WATER: [f64; 12] = [0.0, 0.0, 0.0, 0.0, 1.0, 4.0, 4.0, 2.0, 0.5, 0.0, 0.0, 0.0];
}

/// The zero-layer growth rate of ice `h` thick under air temperature `t_air` (°C) in month
/// `m` (0–11), m/s.
pub fn zero_layer_rate(h: f64, t_air: f64, m: usize) -> f64 {
    use zero_layer::*;
    let conduction = K_EFF * (T_F - t_air).max(0.0) / (h.max(0.0) + K_EFF / C_A);
    let melt = if h > 0.0 { MELT_ICE[m] } else { MELT_WATER[m] };
    (conduction - F_W) / RHO_LF - melt / 100.0 / 86400.0
}

impl Thermodynamics for AirTemperature {
    fn sources(&self, t: f64, x: f64, y: f64, h: f64, a: f64) -> (f64, f64) {
        let t_air = self.air.at(t, x, y)[0];
        let m =
            (self.start + chrono::Duration::milliseconds((t * 1000.0) as i64)).month0() as usize;
        hibler_sources(|hh| zero_layer_rate(hh, t_air, m), h, a, self.h_lead)
    }
    fn name(&self) -> &'static str {
        "air-temperature"
    }
    fn open_water_growth(&self, t: f64) -> Option<f64> {
        // freezing somewhere: judged at the field's cold pole would need positions; use the
        // basin mean over a coarse sample of the field instead
        let m =
            (self.start + chrono::Duration::milliseconds((t * 1000.0) as i64)).month0() as usize;
        let mut sum = 0.0;
        let mut n = 0;
        for i in -3..=3 {
            for j in -3..=3 {
                sum += self.air.at(t, i as f64 * 500e3, j as f64 * 500e3)[0];
                n += 1;
            }
        }
        Some(zero_layer_rate(0.0, sum / n as f64, m))
    }
}

/// The thermodynamics a `[thermo]` section asks for, over the run `run`.
pub fn from_section(
    t: &ThermoConfig,
    run: &crate::forcing::Setting,
) -> Result<Box<dyn Thermodynamics>> {
    Ok(match t.sources {
        ThermoSources::None => Box::new(NoSources),
        ThermoSources::GrowthTable => Box::new(Hibler {
            table: GrowthTable::read(&t.growth_table)
                .context("config key `thermo.growth_table`")?,
            h_lead: t.h_lead_m,
            start: run.start,
            months: t.month_interpolation,
        }),
        ThermoSources::AirTemperature => Box::new(AirTemperature {
            air: crate::forcing::air_temperature(run, &t.air_temperature)
                .with_context(|| match t.air_temperature {
                    AirTemperatureSource::Buoys => "the air temperature of `thermo.sources = \"air-temperature\"` (with forcing other than the buoys', set `thermo.air_temperature = { kind = \"netcdf\", file = \"...\", var = \"t2m\" }`, or `thermo.sources = \"growth-table\"`)",
                    AirTemperatureSource::Netcdf { .. } => "the air temperature of `thermo.sources = \"air-temperature\"`",
                })?,
            h_lead: t.h_lead_m,
            start: run.start,
        }),
    })
}

/// Thermodynamic source terms S_h (m/s) and S_A (1/s) of a cell.
pub trait Thermodynamics: Sync + Send {
    /// (S_h, S_A) at time `t` (s since start) and plane position (x, y) for mean thickness `h`
    /// and compactness `a`.
    fn sources(&self, t: f64, x: f64, y: f64, h: f64, a: f64) -> (f64, f64);
    /// Short name for logs and metadata.
    fn name(&self) -> &'static str;
    /// The open-water growth rate f(0) at `t`, m/s, when the law has one (new cells form where
    /// it is positive).
    fn open_water_growth(&self, _t: f64) -> Option<f64> {
        None
    }
}

/// No growth or melt: h and A change only by divergence.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoSources;

impl Thermodynamics for NoSources {
    fn sources(&self, _t: f64, _x: f64, _y: f64, _h: f64, _a: f64) -> (f64, f64) {
        (0.0, 0.0)
    }
    fn name(&self) -> &'static str {
        "none"
    }
}

/// Advance (h, A, a) of one cell over an accepted sub-step `dt` with divergence `d` (1/s) and
/// sources (S_h, S_A).
///
/// With [`DivergenceUpdate::Exponential`] (the default) the divergence terms are integrated
/// exactly over the step with D frozen
/// (h ← h e^{−Dδt}, A ← A e^{−Dδt}, a ← a e^{Dδt}), so that the volume a·h and ice area a·A
/// are conserved to rounding while cells only move (docs/model.md §6 **[choice]**: plain forward Euler
/// would lose O((Dδt)²) of volume each step). Sources are added by forward Euler. Then
/// A is clipped to [0, 1] (convergence beyond A = 1 is ridging: h keeps the volume), h ≥ 0, and
/// A = 0 where h = 0.
pub fn advance_ice(
    h: &mut f64,
    a: &mut f64,
    area: &mut f64,
    d: f64,
    dt: f64,
    s: (f64, f64),
    scheme: DivergenceUpdate,
) {
    let g = match scheme {
        DivergenceUpdate::Exponential => (-d * dt).exp(),
        DivergenceUpdate::Euler => 1.0 - d * dt,
    };
    *h = *h * g + s.0 * dt;
    *a = *a * g + s.1 * dt;
    *area *= (d * dt).exp();
    if *h <= 0.0 {
        *h = 0.0;
        *a = 0.0;
    }
    *a = a.clamp(0.0, 1.0);
}

#[cfg(test)]
mod tests {
    use super::*;
    const EXP: DivergenceUpdate = DivergenceUpdate::Exponential;

    #[test]
    fn divergence_conserves_volume_and_ridging_clips_compactness() {
        let (mut h, mut a, mut area) = (2.0, 0.9, 1e10);
        let v0 = h * area;
        // convergence D < 0: area shrinks, h and A grow until A hits 1
        for _ in 0..100 {
            advance_ice(&mut h, &mut a, &mut area, -1e-5, 600.0, (0.0, 0.0), EXP);
        }
        assert!((h * area - v0).abs() < 1e-12 * v0);
        assert_eq!(a, 1.0);
        assert!((h - 2.0 * (0.6f64).exp()).abs() < 1e-12);
    }

    /// The plain forward Euler loses (Dδt)²-order volume per step; the exponential does not.
    #[test]
    fn euler_update_loses_volume_at_second_order() {
        let (d, dt) = (2e-6, 500.0);
        let (mut h, mut a, mut area) = (2.0, 0.5, 1.0);
        advance_ice(
            &mut h,
            &mut a,
            &mut area,
            d,
            dt,
            (0.0, 0.0),
            DivergenceUpdate::Euler,
        );
        let x = d * dt;
        let want = 2.0 * (1.0 - x) * x.exp();
        assert!((h * area - want).abs() < 1e-15);
        assert!(((h * area - 2.0) / 2.0 + x * x / 2.0).abs() < x.powi(3));
    }

    fn table() -> GrowthTable {
        GrowthTable::parse(BUILTIN_GROWTH_TABLE, "builtin").unwrap()
    }

    /// Hibler sources on the placeholder table, from 1 January 2001, monthly steps.
    fn hibler() -> Hibler {
        Hibler {
            table: table(),
            h_lead: 0.5,
            start: chrono::NaiveDate::from_ymd_opt(2001, 1, 1)
                .unwrap()
                .and_hms_opt(0, 0, 0)
                .unwrap(),
            months: MonthInterpolation::Step,
        }
    }

    #[test]
    fn the_placeholder_table_reads_as_spec_6_2() {
        let t = table();
        let cm_day = |v: f64| v * 100.0 * 86400.0;
        assert_eq!(t.h.len(), 11);
        assert!((cm_day(t.rate_in_month(0.0, 0)) - 12.82).abs() < 1e-9);
        assert!((cm_day(t.rate_in_month(3.0, 6)) + 0.76).abs() < 1e-9);
        // linear between nodes, constant beyond 6 m
        let mid = cm_day(t.rate_in_month(1.25, 0));
        assert!((mid - 0.5 * (0.97 + 0.65)).abs() < 1e-9);
        assert_eq!(t.rate_in_month(9.0, 1), t.rate_in_month(6.0, 1));
    }

    #[test]
    fn bad_growth_tables_name_the_line() {
        let e = GrowthTable::parse("h_m,jan\n0,1\n", "t.csv").unwrap_err();
        assert!(format!("{e:#}").contains("t.csv line 1"), "{e:#}");
        let head = "h_m,a,b,c,d,e,f,g,h,i,j,k,l\n";
        let e = GrowthTable::parse(
            &format!("{head}0,1,1,1,1,1,1,1,1,1,1,1,x\n1,1,1,1,1,1,1,1,1,1,1,1,1\n"),
            "t.csv",
        )
        .unwrap_err();
        assert!(format!("{e:#}").contains("line 2 column 13"), "{e:#}");
        let e = GrowthTable::parse(
            &format!("{head}1,1,1,1,1,1,1,1,1,1,1,1,1\n0,1,1,1,1,1,1,1,1,1,1,1,1\n"),
            "t.csv",
        )
        .unwrap_err();
        assert!(format!("{e:#}").contains("above the row before"), "{e:#}");
    }

    /// 40 years of one column from h = 0.5 m with 6-hourly steps: (mean, min, max) of h over the
    /// last year, and the last A. With `hold_compact`, A stays 1 and dh/dt = f(h, month);
    /// otherwise the full Hibler sources act on A too.
    fn column(hold_compact: bool) -> (f64, f64, f64, f64) {
        let th = hibler();
        let (mut h, mut a, mut area) = (0.5, 1.0, 1e10);
        let dt = 21600.0;
        let steps = (40.0 * 365.0 * 86400.0 / dt) as usize;
        let per_year = (365.0 * 86400.0 / dt) as usize;
        let (mut lo, mut hi, mut sum, mut n) = (f64::MAX, f64::MIN, 0.0, 0);
        for k in 0..steps {
            let t = k as f64 * dt;
            let s = if hold_compact {
                (th.rate(h, t), 0.0)
            } else {
                th.sources(t, 0.0, 0.0, h, a)
            };
            advance_ice(&mut h, &mut a, &mut area, 0.0, dt, s, EXP);
            if k >= steps - per_year {
                (lo, hi, sum, n) = (lo.min(h), hi.max(h), sum + h, n + 1);
            }
        }
        (sum / n as f64, lo, hi, a)
    }

    /// docs/model.md §6.2's sanity check: a compact (A = 1) column under the placeholder table
    /// equilibrates at about 3.3 m, with an annual range of 3.05–3.55 m.
    #[test]
    fn a_single_column_reaches_the_equilibrium_thickness() {
        let (mean, lo, hi, _) = column(true);
        eprintln!("compact column: mean {mean:.3} m, range {lo:.3}–{hi:.3} m");
        assert!((mean - 3.3).abs() < 0.1, "mean {mean}");
        assert!(
            (lo - 3.05).abs() < 0.1 && (hi - 3.55).abs() < 0.1,
            "{lo}–{hi}"
        );
        // with the full Hibler sources, summer melt opens leads (S_A < 0), so less ice
        // survives: the mean equilibrium is thinner
        let (mean_h, lo_h, hi_h, a_end) = column(false);
        eprintln!(
            "Hibler column: mean {mean_h:.3} m, range {lo_h:.3}–{hi_h:.3} m, A on 1 Jan {a_end:.4}"
        );
        assert!(mean_h < mean && mean_h > 2.5, "Hibler mean {mean_h}");
    }

    #[test]
    fn open_water_freezes_and_closes_leads() {
        let th = hibler();
        // January, half open water: S_h = f(h/A)A + f(0)(1 − A); S_A = f(0)(1 − A)/h_lead
        let (sh, sa) = th.sources(0.0, 0.0, 0.0, 0.5, 0.5);
        let f0 = th.rate(0.0, 0.0);
        let f1 = th.rate(1.0, 0.0);
        assert!((sh - (0.5 * f1 + 0.5 * f0)).abs() < 1e-18);
        assert!((sa - f0 * 0.5 / 0.5).abs() < 1e-18);
        // July melt: S_A carries the melt term A S_h/(2h) < 0
        let july = 190.0 * 86400.0;
        let (sh, sa) = th.sources(july, 0.0, 0.0, 1.0, 1.0);
        assert!(sh < 0.0);
        assert!((sa - sh / 2.0).abs() < 1e-18);
    }

    /// The zero-layer law under the monthly surface temperatures of docs/model.md §6.2 is the placeholder table
    /// (which was computed from it): every node and month to the table's 0.01 cm/day.
    #[test]
    fn the_zero_layer_law_reproduces_the_placeholder_table() {
        const T_S: [f64; 12] = [
            -32.0, -33.0, -32.0, -24.0, -10.0, -1.8, -1.8, -1.8, -9.0, -20.0, -27.0, -30.0,
        ];
        let t = table();
        for (k, &h) in t.h.iter().enumerate() {
            for (m, &ts) in T_S.iter().enumerate() {
                let got = zero_layer_rate(h, ts, m) * 100.0 * 86400.0;
                let want = t.rate[k][m] * 100.0 * 86400.0;
                assert!(
                    (got - want).abs() < 0.006,
                    "h {h} month {m}: {got} vs {want}"
                );
            }
        }
        // warmer air, slower growth
        assert!(zero_layer_rate(1.0, -10.0, 0) < zero_layer_rate(1.0, -30.0, 0));
    }

    /// January air at the −32 °C of docs/model.md §6.2 gives the growth-table sources, through the same eqs 12–13.
    #[test]
    fn air_temperature_sources_match_the_table_in_a_uniform_field() {
        let table_law = hibler();
        let air = AirTemperature {
            air: Box::new(crate::forcing::Uniform([-32.0, 0.0])),
            h_lead: 0.5,
            start: table_law.start,
        };
        // at the table's nodes of h/A (between them the table is linear, the law is not)
        for (h, a) in [(2.0, 1.0), (0.35, 0.7), (0.05, 0.2)] {
            let (sh, sa) = air.sources(86400.0, 1e5, -2e5, h, a);
            let (th, ta) = table_law.sources(86400.0, 0.0, 0.0, h, a);
            // the table is rounded to 0.01 cm/day
            let tol = 0.03 / 100.0 / 86400.0;
            assert!((sh - th).abs() < tol, "h {h} A {a}: S_h {sh} vs {th}");
            assert!((sa - ta).abs() < tol / 0.5, "S_A {sa} vs {ta}");
        }
        assert!(air.open_water_growth(0.0).unwrap() > 0.0);
    }

    #[test]
    fn melt_cannot_make_negative_ice() {
        let (mut h, mut a, mut area) = (0.01, 0.5, 1e10);
        advance_ice(&mut h, &mut a, &mut area, 0.0, 3600.0, (-1e-5, 0.0), EXP);
        assert_eq!((h, a), (0.0, 0.0));
    }
}
