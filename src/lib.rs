//! # sphice
//!
//! A Lagrangian sea-ice model of the Arctic Ocean after Lindsay & Stern (2004, J. Phys. Oceanogr.
//! 34, "A new Lagrangian model of Arctic sea ice"): moving ice cells whose strain rates come from
//! Smoothed Particle Hydrodynamics sums over their neighbours and whose internal stress comes from
//! a viscous-plastic rheology with an elliptical yield curve.
//!
//! ## Layers
//!
//! The modules from the bottom up; each uses only the modules listed before it (tests aside),
//! and `tests/layering.rs` fails on an import that breaks the order:
//!
//! 1. [`base`]: input limits, ring tests, range checks, times, medians; nothing from the crate.
//! 2. [`geo`]: projection, coastline, domain and coastal points (`[geo]`, `[domain]`).
//! 3. [`sph`]: kernels, neighbour lists, interpolation, gradients and the consistent operator
//!    pair (`[sph]`).
//! 4. [`rheology`]: the viscous-plastic law and free drift.
//! 5. [`cells`]: the cell arrays, merging, tracing tags, Voronoi areas (`[cells]`).
//! 6. [`io`]: file formats: NetCDF, IABP buoys, ICESat, plane grids, trajectories.
//! 7. [`forcing`]: winds, currents and air temperature (`[wind]`, `[ocean]`, `[forcing]`).
//! 8. [`thermo`]: thickness and compactness sources (`[thermo]`).
//! 9. [`integrate`]: the adaptive driver and its steppers.
//! 10. [`assimilate`]: nudging toward buoy drift (`[assimilate]`).
//! 11. [`config`]: the whole configuration: reading, base scenarios, overrides, defaults, checks.
//! 12. [`dynamics`]: the momentum balance of every cell.
//! 13. [`scenario`]: built-in scenarios and the initial state of a configuration.
//! 14. [`grid`]: cells interpolated to regular grids (`grid.nc`, `grid_daily.nc`).
//! 15. [`plot`]: maps of a run.
//! 16. [`simulation`]: the full step, the lifecycle, outputs as writers, the run summary.
//! 17. [`validate`]: scores against buoys, with its figures and the comparison of two runs.
//! 18. [`sweep`]: parameter sweeps.
//! 19. [`bench`](mod@bench): the fixed performance case.
//!
//! Each module below [`config`] owns its options and, where one module reads a whole section,
//! that section's schema; it takes sections or numbers, never a [`config::Config`], which gathers
//! the sections and re-exports them. The sections several modules read (time, physics, grid,
//! ice, output, watchdog, tracing, scenario) are files of [`config`].
//!
//! ## Verbs
//!
//! `read` takes a file (or a built-in name such as `builtin:iabp-2024h1`) and returns its
//! content, `parse` takes text, `open` keeps a file open for reading parts of it, `write` writes
//! a file atomically; `from_config` takes a whole configuration and `new` or `from_section` the
//! sections or numbers a piece needs.
#![warn(missing_docs)]

pub mod assimilate;
pub mod base;
pub mod bench;
pub mod cells;
pub mod config;
pub mod dynamics;
pub mod forcing;
pub mod geo;
pub mod grid;
pub mod integrate;
pub mod io;
pub mod plot;
pub mod rheology;
pub mod scenario;
pub mod simulation;
pub mod sph;
pub mod sweep;
pub mod thermo;
pub mod validate;

/// The crate version, recorded in every output.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
