//! Parameter sweeps (the paper's Tables 2 and 3, docs/model.md §11): a sweep file names a base
//! scenario, the parameters to vary and the buoys to score against; every variant runs (in
//! parallel across the cores), is validated, and lands as a row of `sweep.csv` and a line of
//! the `sweep.md` tables, beside the paper's published values when the file gives them.
//!
//! A variant's directory holds its run, its `validation.json` and a `result.json`. A variant
//! whose `result.json` is there, for the same resolved configuration, is not run again, so an
//! interrupted sweep resumes where it stopped; a variant that fails is recorded as failed with
//! its error and does not stop the others.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::io::write_atomic;

/// A sweep file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// What to start from and how to combine the parameters.
    pub sweep: SweepSettings,
    /// The parameters to vary.
    #[serde(default)]
    pub vary: Vec<Vary>,
}

/// `[sweep]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepSettings {
    /// Name, used in titles.
    #[serde(default = "default_name")]
    pub name: String,
    /// The base scenario: a built-in name or a path (relative to the sweep file).
    pub base: String,
    /// `one-at-a-time` (the standard case, then each value of each parameter alone) or
    /// `product` (every combination).
    #[serde(default)]
    pub mode: SweepMode,
    /// Run length, days from the base's start (default: the base's own).
    #[serde(default)]
    pub days: Option<f64>,
    /// Overrides applied to every variant (`key=value`, as `--set`).
    #[serde(default)]
    pub set: Vec<String>,
    /// Buoys to score against: raw IABP files or directories, or one prepared file (default:
    /// the base's `forcing.buoys`).
    #[serde(default)]
    pub buoys: Vec<PathBuf>,
    /// The paper's scores of its standard case: [speed bias, angle bias °, RMSD m/s, median R²].
    #[serde(default)]
    pub paper_standard: Option<[f64; 4]>,
}

fn default_name() -> String {
    "sweep".into()
}

/// How variants are formed.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum SweepMode {
    /// The standard case, then one parameter changed at a time.
    #[default]
    OneAtATime,
    /// Every combination of the values (no separate standard case).
    Product,
}

/// `[[vary]]`: one parameter and its values.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Vary {
    /// The dotted configuration key (for scalar values).
    #[serde(default)]
    pub key: String,
    /// Label in the tables (default: the key).
    #[serde(default)]
    pub label: Option<String>,
    /// Which table of the report the rows go to (e.g. "2", "3").
    #[serde(default)]
    pub table: Option<String>,
    /// The standard value, as shown in the table.
    #[serde(default)]
    pub standard: Option<String>,
    /// Values: a TOML scalar is `key = value`; a table `{ label = "none", set = ["k=v", …] }`
    /// applies its overrides.
    pub values: Vec<toml::Value>,
    /// Shown value = value × display_scale (e.g. 1e-3 for m → km).
    #[serde(default)]
    pub display_scale: Option<f64>,
    /// The paper's scores per value: [speed bias, angle bias °, RMSD m/s, median R²].
    #[serde(default)]
    pub paper: Vec<[f64; 4]>,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Directory name under `DIR/variants`.
    pub id: String,
    /// Which parameter (label) and value, or "standard case".
    pub parameter: String,
    /// The value as shown.
    pub value: String,
    /// Table of the report.
    pub table: Option<String>,
    /// The paper's scores for this variant.
    pub paper: Option<[f64; 4]>,
    /// The overrides on top of the base and `sweep.set`.
    pub set: Vec<String>,
}

/// A variant's result (`result.json`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct VariantResult {
    /// Variant id.
    pub id: String,
    /// `ok` or `failed`.
    pub status: String,
    /// The error of a failed variant.
    pub error: Option<String>,
    /// Speed bias as a fraction of the buoys' mean speed.
    pub speed_bias: Option<f64>,
    /// Angle bias, degrees.
    pub angle_bias_deg: Option<f64>,
    /// RMSD of the daily velocity, m/s.
    pub rmsd_ms: Option<f64>,
    /// Median R² over the spatial bins.
    pub median_r2: Option<f64>,
    /// Correlation R of the vector velocities.
    pub r: Option<f64>,
    /// Buoy-days scored.
    pub n: Option<usize>,
    /// Wall seconds of the run and validation.
    pub wall_s: f64,
    /// Accepted and rejected sub-steps and rhs evaluations.
    pub substeps: Option<u64>,
    /// Rejected sub-steps.
    pub rejected: Option<u64>,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: Option<u64>,
    /// The resolved configuration the variant ran (resumption compares it).
    pub config_toml: String,
}

impl SweepFile {
    /// Read and check a sweep file.
    pub fn read(path: &Path) -> Result<SweepFile> {
        let text = crate::base::limits::read_config_text(path, "sweep file")?;
        let f: SweepFile = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("sweep file {}: {e}", path.display()))?;
        for v in &f.vary {
            if !v.paper.is_empty() && v.paper.len() != v.values.len() {
                bail!(
                    "sweep file {}: `vary` {}: {} paper rows for {} values",
                    path.display(),
                    v.key,
                    v.paper.len(),
                    v.values.len()
                );
            }
        }
        Ok(f)
    }

    /// The variants, in order (the standard case first in one-at-a-time mode).
    pub fn variants(&self) -> Result<Vec<Variant>> {
        let mut singles: Vec<Vec<Variant>> = vec![];
        for v in &self.vary {
            let label = v.label.clone().unwrap_or_else(|| v.key.clone());
            let mut list = vec![];
            for (k, val) in v.values.iter().enumerate() {
                let (shown, set) = match val {
                    toml::Value::Table(t) => {
                        let shown = t
                            .get("label")
                            .and_then(|l| l.as_str())
                            .unwrap_or("custom")
                            .to_string();
                        let set = t
                            .get("set")
                            .and_then(|s| s.as_array())
                            .map(|a| {
                                a.iter()
                                    .filter_map(|x| x.as_str().map(str::to_string))
                                    .collect()
                            })
                            .unwrap_or_default();
                        (shown, set)
                    }
                    scalar => {
                        if v.key.is_empty() {
                            bail!("`vary` `{label}`: a scalar value needs a `key`");
                        }
                        let shown = match (
                            scalar.as_float().or(scalar.as_integer().map(|i| i as f64)),
                            v.display_scale,
                        ) {
                            (Some(x), Some(s)) => format!("{}", x * s),
                            _ => scalar.to_string().trim_matches('"').to_string(),
                        };
                        (shown, vec![format!("{}={}", v.key, scalar)])
                    }
                };
                list.push(Variant {
                    id: String::new(),
                    parameter: label.clone(),
                    value: shown,
                    table: v.table.clone(),
                    paper: v.paper.get(k).copied(),
                    set,
                });
            }
            singles.push(list);
        }
        let mut out = vec![];
        match self.sweep.mode {
            SweepMode::OneAtATime => {
                out.push(Variant {
                    id: String::new(),
                    parameter: "standard case".into(),
                    value: "—".into(),
                    table: None,
                    paper: self.sweep.paper_standard,
                    set: vec![],
                });
                out.extend(singles.into_iter().flatten());
            }
            SweepMode::Product => {
                let mut combos: Vec<Variant> = vec![Variant {
                    id: String::new(),
                    parameter: String::new(),
                    value: String::new(),
                    table: None,
                    paper: None,
                    set: vec![],
                }];
                for list in singles {
                    let mut next = vec![];
                    for c in &combos {
                        for v in &list {
                            let join = |a: &str, b: &str| {
                                if a.is_empty() {
                                    b.to_string()
                                } else {
                                    format!("{a}; {b}")
                                }
                            };
                            next.push(Variant {
                                id: String::new(),
                                parameter: join(&c.parameter, &v.parameter),
                                value: join(&c.value, &v.value),
                                table: None,
                                paper: None,
                                set: [c.set.clone(), v.set.clone()].concat(),
                            });
                        }
                    }
                    combos = next;
                }
                out = combos;
            }
        }
        for (k, v) in out.iter_mut().enumerate() {
            let slug: String = format!("{} {}", v.parameter, v.value)
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '.' {
                        c
                    } else {
                        '-'
                    }
                })
                .collect::<String>()
                .split('-')
                .filter(|s| !s.is_empty())
                .collect::<Vec<_>>()
                .join("-");
            v.id = format!("v{k:02}-{}", slug.chars().take(40).collect::<String>());
        }
        Ok(out)
    }

    /// The resolved configuration of a variant (`sweep_dir` resolves a relative base).
    pub fn config(&self, v: &Variant, sweep_dir: &Path) -> Result<Config> {
        let set: Vec<String> = [self.sweep.set.clone(), v.set.clone()].concat();
        let mut cfg = crate::scenario::read_in(&self.sweep.base, sweep_dir, &set)
            .with_context(|| format!("variant {} ({} = {})", v.id, v.parameter, v.value))?;
        if let Some(d) = self.sweep.days {
            cfg.set_days(d)?;
        }
        Ok(cfg)
    }
}

/// What a sweep did.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSummary {
    /// Every variant's result, in order.
    pub results: Vec<VariantResult>,
    /// Variants run now (the rest were found done).
    pub ran: usize,
    /// Wall seconds of this invocation.
    pub wall_s: f64,
}

/// Run (or resume) a sweep into `out`: `out/variants/ID/` per variant, then `out/sweep.csv`
/// and `out/sweep.md`. `file_dir` resolves relative paths of the sweep file.
pub fn run(
    file: &SweepFile,
    file_dir: &Path,
    out: &Path,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<SweepSummary> {
    let t0 = Instant::now();
    let variants = file.variants()?;
    std::fs::create_dir_all(out.join("variants"))
        .with_context(|| format!("cannot create {}", out.display()))?;
    let buoys: Vec<PathBuf> = file
        .sweep
        .buoys
        .iter()
        .map(|b| {
            if b.is_absolute() {
                b.clone()
            } else {
                file_dir.join(b)
            }
        })
        .collect();
    let configs: Vec<Result<Config>> = variants.iter().map(|v| file.config(v, file_dir)).collect();
    let done: Vec<Option<VariantResult>> = variants
        .iter()
        .zip(&configs)
        .map(|(v, c)| {
            let dir = out.join("variants").join(&v.id);
            let r: VariantResult =
                serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).ok()?)
                    .ok()?;
            // the same resolved configuration (or the same configuration error: "")
            let key = c
                .as_ref()
                .ok()
                .and_then(|c| c.to_toml().ok())
                .unwrap_or_default();
            (key == r.config_toml).then_some(r)
        })
        .collect();
    let ran = done.iter().filter(|d| d.is_none()).count();
    let results: Vec<VariantResult> = variants
        .par_iter()
        .zip(configs.into_par_iter())
        .zip(done.into_par_iter())
        .map(|((v, cfg), done)| {
            if let Some(r) = done {
                progress(&format!("{}: done before, skipped", v.id));
                return r;
            }
            let dir = out.join("variants").join(&v.id);
            let t = Instant::now();
            let config_toml = cfg
                .as_ref()
                .ok()
                .and_then(|c| c.to_toml().ok())
                .unwrap_or_default();
            let outcome = cfg.and_then(|cfg| run_variant(cfg, &dir, &buoys));
            let r = match outcome {
                Ok((val, run)) => VariantResult {
                    id: v.id.clone(),
                    status: "ok".into(),
                    error: None,
                    speed_bias: Some(val.model.all.speed_bias_frac),
                    angle_bias_deg: Some(val.model.all.angle_bias_deg),
                    rmsd_ms: Some(val.model.all.rmsd_ms),
                    median_r2: val.model.all.r2_median_binned,
                    r: Some(val.model.all.r),
                    n: Some(val.model.all.n),
                    wall_s: t.elapsed().as_secs_f64(),
                    substeps: Some(run.substeps_accepted),
                    rejected: Some(run.substeps_rejected),
                    rhs_evaluations: Some(run.rhs_evaluations),
                    config_toml,
                },
                Err(e) => VariantResult {
                    id: v.id.clone(),
                    status: "failed".into(),
                    error: Some(format!("{e:#}")),
                    speed_bias: None,
                    angle_bias_deg: None,
                    rmsd_ms: None,
                    median_r2: None,
                    r: None,
                    n: None,
                    wall_s: t.elapsed().as_secs_f64(),
                    substeps: None,
                    rejected: None,
                    rhs_evaluations: None,
                    config_toml,
                },
            };
            let _ = std::fs::create_dir_all(&dir);
            if let Ok(j) = serde_json::to_string_pretty(&r) {
                let _ = write_atomic(&dir.join("result.json"), j.as_bytes());
            }
            progress(&format!("{}: {} in {:.0} s", v.id, r.status, r.wall_s));
            r
        })
        .collect();
    write_atomic(&out.join("sweep.csv"), csv(&variants, &results).as_bytes())?;
    write_atomic(
        &out.join("sweep.md"),
        markdown(
            &file.sweep.name,
            &variants,
            &results,
            t0.elapsed().as_secs_f64(),
        )
        .as_bytes(),
    )?;
    Ok(SweepSummary {
        results,
        ran,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Run and validate one variant (no free-drift baseline).
fn run_variant(
    cfg: Config,
    dir: &Path,
    buoys: &[PathBuf],
) -> Result<(crate::validate::Validation, crate::simulation::RunSummary)> {
    let run = crate::simulation::run_to_dir(cfg, dir, "sphice sweep", &mut [])?;
    let b = (!buoys.is_empty()).then_some(buoys);
    let v = crate::validate::validate_dir(dir, b, None, &crate::validate::Options::default())?;
    Ok((v, run))
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or(String::new(), |v| format!("{v:.digits$}"))
}

/// `sweep.csv`: one row per variant.
pub fn csv(variants: &[Variant], results: &[VariantResult]) -> String {
    let mut s = String::from(
        "id,parameter,value,set,status,speed_bias,angle_bias_deg,rmsd_ms,median_r2,r,n,wall_s,substeps,rejected,rhs_evaluations,paper_speed_bias,paper_angle_bias_deg,paper_rmsd_ms,paper_median_r2,error\n",
    );
    let q = |t: &str| format!("\"{}\"", t.replace('"', "'"));
    for (v, r) in variants.iter().zip(results) {
        let p = |k: usize| v.paper.map_or(String::new(), |p| format!("{}", p[k]));
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{:.1},{},{},{},{},{},{},{},{}\n",
            v.id,
            q(&v.parameter),
            q(&v.value),
            q(&v.set.join("; ")),
            r.status,
            opt(r.speed_bias, 4),
            opt(r.angle_bias_deg, 2),
            opt(r.rmsd_ms, 4),
            opt(r.median_r2, 3),
            opt(r.r, 3),
            r.n.map_or(String::new(), |n| n.to_string()),
            r.wall_s,
            r.substeps.map_or(String::new(), |n| n.to_string()),
            r.rejected.map_or(String::new(), |n| n.to_string()),
            r.rhs_evaluations.map_or(String::new(), |n| n.to_string()),
            p(0),
            p(1),
            p(2),
            p(3),
            q(r.error.as_deref().unwrap_or(""))
        ));
    }
    s
}

/// `sweep.md`: the variants as tables laid out like the paper's Tables 2 and 3 (one per
/// `table`, the standard case on top of each), ours beside the paper's.
pub fn markdown(
    name: &str,
    variants: &[Variant],
    results: &[VariantResult],
    wall_s: f64,
) -> String {
    let mut tables: Vec<Option<String>> = vec![];
    for v in variants {
        if v.table.is_some() && !tables.contains(&v.table) {
            tables.push(v.table.clone());
        }
    }
    if tables.is_empty() {
        tables.push(None);
    }
    let std_row = variants.iter().position(|v| v.parameter == "standard case");
    let mut s = format!(
        "# Sweep `{name}`\n\n{} variants, {:.0} s of wall time in this invocation. Speed bias is a fraction of the buoys' mean speed; \
         angle bias in degrees (positive: model to the left of the buoys); RMSD of the daily velocity in m/s; median R² over the spatial bins. \
         Paper values (Lindsay & Stern 2004, Tables 2-3, docs/model.md §11) in brackets.\n",
        variants.len(),
        wall_s
    );
    for t in tables {
        s.push_str(&format!(
            "\n## {}\n\n| parameter | value | speed bias | angle bias (°) | RMSD (m/s) | median R² | sub-steps | wall (s) |\n|---|---|---|---|---|---|---|---|\n",
            t.as_ref().map_or("Variants".to_string(), |t| format!("Table {t}"))
        ));
        let rows = std_row.into_iter().chain(
            (0..variants.len())
                .filter(|&k| Some(k) != std_row && (t.is_none() || variants[k].table == t)),
        );
        for k in rows {
            let (v, r) = (&variants[k], &results[k]);
            let cell = |ours: Option<f64>, d: usize, paper: Option<f64>| match (ours, paper) {
                (Some(o), Some(p)) => format!("{o:.d$} [{p:.d$}]"),
                (Some(o), None) => format!("{o:.d$}"),
                (None, _) => r.status.clone(),
            };
            let p = |i: usize| v.paper.map(|p| p[i]);
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {:.0} |\n",
                v.parameter,
                v.value,
                cell(r.speed_bias, 3, p(0)),
                cell(r.angle_bias_deg, 1, p(1)),
                cell(r.rmsd_ms, 3, p(2)),
                cell(r.median_r2, 3, p(3)),
                r.substeps.map_or(String::new(), |n| n.to_string()),
                r.wall_s
            ));
        }
    }
    let failed: Vec<&VariantResult> = results.iter().filter(|r| r.status != "ok").collect();
    if !failed.is_empty() {
        s.push_str("\n## Failed variants\n\n");
        for r in failed {
            s.push_str(&format!(
                "- `{}`: {}\n",
                r.id,
                r.error.as_deref().unwrap_or("")
            ));
        }
    }
    s
}
