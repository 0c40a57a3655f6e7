//! Scenarios: the built-in scenario files and the construction of a run's initial state (cells on
//! the initial lattice, basin, forcing, rheology and thermodynamics) from a resolved
//! configuration.

use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::cells::{Cells, NewCell};
use crate::config::DomainKind;
use crate::config::{Config, IceInit};
use crate::dynamics::Dynamics;
use crate::forcing::{self, Role};
use crate::geo::{Basin, Projection, domain};
use crate::sph::NearestPoint;

/// Built-in scenarios: (name, TOML text). They need no external data.
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "free-drift",
        include_str!("../../scenarios/free-drift.toml"),
    ),
    ("box", include_str!("../../scenarios/box.toml")),
    ("mehlmann", include_str!("../../scenarios/mehlmann.toml")),
    (
        "arctic-2024",
        include_str!("../../scenarios/arctic-2024.toml"),
    ),
    (
        "arctic-2024-paper",
        include_str!("../../scenarios/arctic-2024-paper.toml"),
    ),
];

/// The scenario `cargo run --release` runs when no command is given.
pub const DEFAULT: &str = "arctic-2024";

/// The TOML text of a built-in scenario.
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// Load a scenario from a file path, or by built-in name when no such file exists.
pub fn read(spec: &str, overrides: &[String]) -> Result<Config> {
    read_in(spec, Path::new("."), overrides)
}

/// [`read`] with a relative `spec` tried against `dir` first (a sweep file's base).
pub fn read_in(spec: &str, dir: &Path, overrides: &[String]) -> Result<Config> {
    let (table, origin) = read_table(spec, dir, 0)?;
    Config::from_table(table, overrides).map_err(|e| e.context(format!("in {origin}")))
}

/// How deep `scenario.base` chains may go (a guard against cycles).
const MAX_BASE_DEPTH: usize = 8;

/// The TOML table of a scenario (a path, tried relative to `dir`, or a built-in name) with its
/// `scenario.base` chain merged underneath, and a description of where it came from.
fn read_table(spec: &str, dir: &Path, depth: usize) -> Result<(toml::Table, String)> {
    let candidate = dir.join(spec);
    let (text, origin, here) = if candidate.exists() {
        let text = crate::base::limits::read_config_text(&candidate, "config file")?;
        let parent = candidate.parent().unwrap_or(Path::new(".")).to_path_buf();
        (text, format!("config file {}", candidate.display()), parent)
    } else if let Some(text) = builtin(spec) {
        (
            text.to_string(),
            format!("built-in scenario `{spec}`"),
            dir.to_path_buf(),
        )
    } else {
        let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        bail!(
            "scenario `{spec}`: no such file, and not a built-in scenario (built-in: {})",
            names.join(", ")
        )
    };
    let table: toml::Table = text
        .parse()
        .with_context(|| format!("TOML syntax error in {origin}"))?;
    let base = table
        .get("scenario")
        .and_then(|s| s.get("base"))
        .map(|b| {
            b.as_str().map(str::to_string).with_context(|| {
                format!("config key `scenario.base` in {origin}: expected a string")
            })
        })
        .transpose()?
        .filter(|b| !b.is_empty());
    let Some(base) = base else {
        return Ok((table, origin));
    };
    if depth >= MAX_BASE_DEPTH {
        bail!("`scenario.base` in {origin}: more than {MAX_BASE_DEPTH} levels of bases (a cycle?)");
    }
    let (mut merged, _) = read_table(&base, &here, depth + 1)
        .with_context(|| format!("the base `{base}` of {origin}"))?;
    crate::config::merge_tables(&mut merged, table);
    Ok((merged, origin))
}

/// The `box` scenario on an `n` × `n` lattice at its 40-km spacing, the basin grown to fit
/// (n · 40 km square): the synthetic cases of the benchmarks and of `sphice bench`'s scaling.
pub fn box_lattice(n: usize, days: f64) -> Result<Config> {
    let base = read("box", &[])?;
    let side = n as f64 * base.grid.dx_m;
    let mut cfg = read(
        "box",
        &[
            format!("grid.nx={n}"),
            format!("grid.ny={n}"),
            format!("domain.xmax_m={side:.1}"),
            format!("domain.ymax_m={side:.1}"),
        ],
    )?;
    cfg.scenario.name = format!("box-{n}x{n}");
    cfg.set_days(days)?;
    Ok(cfg)
}

/// Everything a run starts from.
pub struct Initial {
    /// The ice cells.
    pub cells: Cells,
    /// Basin, forcing, rheology and thermodynamics, assembled.
    pub dynamics: Dynamics,
}

/// The basin (domain, coastline, coastal points) of a resolved configuration.
pub fn basin(cfg: &Config) -> Result<Basin> {
    if cfg.domain.kind == DomainKind::Region {
        domain::build_region(&cfg.domain, &Projection::from_section(&cfg.geo))
    } else {
        Ok(Basin::from_section(&cfg.domain))
    }
}

/// Build the initial state of a resolved configuration.
pub fn build(cfg: &Config) -> Result<Initial> {
    let basin = basin(cfg)?;
    let thickness = match &cfg.ice {
        IceInit::Gridded { file, .. } => Some(crate::io::icesat::read_thickness(file)?),
        _ => None,
    };
    let g = &cfg.grid;
    let d = &cfg.domain;
    let compactness = initial_compactness(cfg)?;
    let regions = tracing_regions(cfg);
    let mut cells = Cells::default();
    for (n, [x, y]) in lattice_sites(cfg, &basin) {
        let (h, conc) = match &cfg.ice {
            IceInit::Uniform { h_m, a } => (*h_m, *a),
            IceInit::Box2001 {
                thickness_m,
                a_floor,
            } => {
                let frac = (x - d.xmin_m) / (d.xmax_m - d.xmin_m);
                let a = frac.clamp(*a_floor, 1.0);
                (thickness_m * a, a)
            }
            IceInit::Mehlmann2021 => {
                let (xr, yr) = (x - d.xmin_m, y - d.ymin_m);
                (0.3 + 0.005 * ((6e-5 * xr).sin() + (3e-5 * yr).sin()), 1.0)
            }
            IceInit::Gridded {
                fallback_h_m, a, ..
            } => {
                let g = thickness.as_ref().expect("loaded above");
                let h_ice = crate::io::icesat::thickness_at(g, x, y, *fallback_h_m).0;
                match &compactness {
                    Some(c) => {
                        let conc = c[n].unwrap_or(*a).clamp(0.0, 1.0);
                        (conc * h_ice, conc)
                    }
                    None => (h_ice, *a),
                }
            }
        };
        cells.push(NewCell {
            x,
            y,
            u: 0.0,
            v: 0.0,
            conc,
            h,
            area: g.dx_m * g.dx_m,
        });
        let last = cells.len() - 1;
        cells.origin[last].mix = crate::cells::tag(&regions, x, y);
    }
    if cells.is_empty() {
        bail!("the initial lattice (grid.*) has no cell inside the domain (domain.*)");
    }
    let dynamics = Dynamics::new(
        cfg,
        cfg.physics.rheology_law(),
        forcing::from_section(&cfg.forcing_setting(), &cfg.wind, Role::Wind)?,
        forcing::from_section(&cfg.forcing_setting(), &cfg.ocean, Role::Ocean)?,
        crate::thermo::from_section(&cfg.thermo, &cfg.forcing_setting())?,
        basin,
    );
    Ok(Initial { cells, dynamics })
}

/// Whether the lattice node (x, y) can hold a cell: in open ocean and, in a region domain, at
/// least `min_coast` from every coastal point.
fn is_site(
    basin: &Basin,
    coast: &NearestPoint,
    region: bool,
    min_coast: f64,
    x: f64,
    y: f64,
) -> bool {
    basin.is_ocean(x, y)
        && !(region
            && coast
                .nearest(x, y)
                .is_some_and(|(_, r2)| r2 < min_coast * min_coast))
}

/// The nodes of the initial lattice that can hold a cell, as (flat index j·nx + i, position):
/// the initial cells' sites, and the candidate sites of new cells (docs/model.md §9).
pub fn lattice_sites(cfg: &Config, basin: &Basin) -> Vec<(usize, [f64; 2])> {
    let coast = NearestPoint::new(&basin.coast_x, &basin.coast_y);
    let region = cfg.domain.kind == DomainKind::Region;
    let min_coast = cfg.domain.min_coast_distance_m.expect("resolved");
    let g = &cfg.grid;
    let mut out = vec![];
    for j in 0..g.ny {
        for i in 0..g.nx {
            let (x, y) = (g.x0_m + i as f64 * g.dx_m, g.y0_m + j as f64 * g.dx_m);
            if is_site(basin, &coast, region, min_coast, x, y) {
                out.push((j * g.nx + i, [x, y]));
            }
        }
    }
    out
}

/// The tracing regions of a configuration, projected to the plane.
pub fn tracing_regions(cfg: &Config) -> Vec<Vec<[f64; 2]>> {
    let proj = Projection::from_section(&cfg.geo);
    cfg.tracing
        .regions
        .iter()
        .map(|r| proj.lonlat_to_xy(&r.lonlat))
        .collect()
}

/// The initial compactness at every lattice node from `ice.a_file`, `None` where it has none.
fn initial_compactness(cfg: &Config) -> Result<Option<Vec<Option<f64>>>> {
    let IceInit::Gridded {
        a_file: Some(file),
        a_var,
        ..
    } = &cfg.ice
    else {
        return Ok(None);
    };
    let g = &cfg.grid;
    let xy: Vec<[f64; 2]> = (0..g.ny)
        .flat_map(|j| (0..g.nx).map(move |i| (i, j)))
        .map(|(i, j)| [g.x0_m + i as f64 * g.dx_m, g.y0_m + j as f64 * g.dx_m])
        .collect();
    let var = a_var.as_deref().unwrap_or("siconc");
    let a = forcing::latlon::fraction_at(
        &Projection::from_section(&cfg.geo),
        file,
        var,
        &Default::default(),
        cfg.start(),
        &xy,
    )
    .with_context(|| format!("config key `ice.a_file` = {file}"))?;
    Ok(Some(a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_scenarios_parse_and_build() {
        for (name, _) in BUILTIN {
            let cfg = read(name, &[]).unwrap();
            let init = build(&cfg).unwrap();
            assert!(!init.cells.is_empty(), "{name}");
        }
    }

    #[test]
    fn box_scenario_is_hunke_2001() {
        let cfg = read("box", &[]).unwrap();
        let init = build(&cfg).unwrap();
        assert_eq!(init.cells.len(), 32 * 32);
        // h = 2 A, A linear in x from the west wall
        for i in 0..init.cells.len() {
            let c = &init.cells;
            assert!((c.h[i] - 2.0 * c.conc[i]).abs() < 1e-12);
            let frac = c.x[i] / 1280e3;
            assert!((c.conc[i] - frac.max(0.01)).abs() < 1e-12);
        }
    }

    /// `scenario.base`: the base's keys, overridden table by table; a wind of another kind
    /// replaces the base's wind whole; a chain that loops is refused by name.
    #[test]
    fn a_scenario_starts_from_its_base() {
        let dir = std::env::temp_dir().join(format!("sphice-base-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let child = dir.join("child.toml");
        std::fs::write(
            &child,
            "[scenario]\nname = \"child\"\nbase = \"free-drift\"\n[physics]\ncg = 0.002\n\
             [wind]\nkind = \"zero\"\n",
        )
        .unwrap();
        let c = read(child.to_str().unwrap(), &[]).unwrap();
        let base = read("free-drift", &[]).unwrap();
        assert_eq!(c.physics.cg, 0.002);
        assert_eq!(c.wind, crate::config::VectorFieldConfig::Zero);
        assert_eq!((c.grid.nx, c.ice.clone()), (base.grid.nx, base.ice.clone()));
        assert_eq!(c.physics.cw, base.physics.cw);
        assert_eq!(c.scenario.base, "free-drift");
        // a grandchild by relative path, with --set on top
        std::fs::write(
            dir.join("grandchild.toml"),
            "[scenario]\nbase = \"child.toml\"\n[physics]\ncw = 0.01\n",
        )
        .unwrap();
        let g = read(
            dir.join("grandchild.toml").to_str().unwrap(),
            &["physics.cg=0.003".into()],
        )
        .unwrap();
        assert_eq!((g.physics.cg, g.physics.cw), (0.003, 0.01));
        assert_eq!(g.wind, crate::config::VectorFieldConfig::Zero);
        std::fs::write(&child, "[scenario]\nbase = \"child.toml\"\n").unwrap();
        let e = format!("{:#}", read(child.to_str().unwrap(), &[]).unwrap_err());
        assert!(e.contains("levels of bases"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The ten-year FNOC scenario is arctic-2024's basin with its own time, wind, thermo and
    /// areas (the configuration only; the run needs the FNOC file).
    #[test]
    fn the_fnoc_scenario_is_the_arctic_basin_with_fnoc_winds() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/arctic-fnoc-1982-1992.toml"
        );
        let c = read(path, &[]).unwrap();
        let a = read("arctic-2024", &[]).unwrap();
        assert_eq!(c.domain, a.domain);
        assert_eq!(c.tracing, a.tracing);
        assert!(matches!(
            c.wind,
            crate::config::VectorFieldConfig::Netcdf { .. }
        ));
        assert_eq!(c.thermo.sources, crate::config::ThermoSources::GrowthTable);
        assert_eq!(c.cells.areas, crate::config::AreaUpdate::VoronoiConserving);
        assert_eq!(
            (c.time.start.as_str(), c.time.end.as_str()),
            ("1982-01-17", "1992-01-17")
        );
    }

    /// The paper's Arctic scenario is arctic-2024 with `sph.scheme = "lindsay-stern"` and
    /// `thermo.sources = "none"` and nothing else, that scheme's own defaults resolved.
    #[test]
    fn the_paper_scenario_is_arctic_2024_under_the_paper_scheme() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/");
        let mut c = read("arctic-2024-paper", &[]).unwrap();
        assert_eq!(
            c,
            read(&format!("{dir}arctic-2024-paper.toml"), &[]).unwrap()
        );
        let a = read(
            "arctic-2024",
            &[
                "sph.scheme=\"lindsay-stern\"".into(),
                "thermo.sources=\"none\"".into(),
            ],
        )
        .unwrap();
        assert_eq!(
            read("arctic-2024", &[]).unwrap().thermo.sources,
            crate::config::ThermoSources::AirTemperature
        );
        assert_eq!(c.sph.scheme, crate::config::Scheme::LindsayStern);
        assert_eq!(c.time.integrator(), crate::config::IntegratorKind::Rkf45);
        assert_eq!(c.physics.p_star(), 5000.0);
        c.scenario = a.scenario.clone();
        assert_eq!(c, a);
    }

    /// The fast Arctic scenario differs from the paper's only in its name, integrator and
    /// tolerances.
    #[test]
    fn the_fast_scenario_is_the_paper_one_with_ros2_at_a_loose_tolerance() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/");
        let mut c = read(&format!("{dir}arctic-2024-fast.toml"), &[]).unwrap();
        let a = read("arctic-2024-paper", &[]).unwrap();
        assert_eq!(c.time.integrator(), crate::config::IntegratorKind::Ros2);
        assert_eq!(c.time.tol_velocity_ms, 0.1);
        assert_eq!(c.time.tol_position_m, 200.0);
        c.time.integrator = a.time.integrator;
        c.time.tol_velocity_ms = a.time.tol_velocity_ms;
        c.time.tol_position_m = a.time.tol_position_m;
        c.scenario = a.scenario.clone();
        assert_eq!(c, a);
    }

    /// The 25-km scenario is the fast one at 25 km with ROS2's stress blocks and the
    /// conserving Voronoi areas, and nothing else (the paper's parent stress reference).
    #[test]
    fn the_25_km_scenario_is_the_fast_one_with_these_overrides() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/");
        let mut c = read(&format!("{dir}arctic-2024-25km.toml"), &[]).unwrap();
        let sets = [
            "grid.nx=241",
            "grid.ny=241",
            "grid.dx_m=25000.0",
            "time.ros2_jacobian=\"drag-and-stress\"",
            "cells.areas=\"voronoi-conserving\"",
        ];
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let f = read(&format!("{dir}arctic-2024-fast.toml"), &sets).unwrap();
        assert_eq!(c.grid.dx_m, 25_000.0);
        assert_eq!(c.cells.areas, crate::config::AreaUpdate::VoronoiConserving);
        assert_eq!(c.sph.stress_ref, crate::config::StressRefKind::Parent);
        c.scenario = f.scenario.clone();
        assert_eq!(c, f);
    }

    #[test]
    fn unknown_scenario_lists_builtins() {
        let e = read("no-such-scenario", &[]).err().unwrap();
        assert!(format!("{e:#}").contains("free-drift"));
    }
}
