//! # sphice
//!
//! A Lagrangian sea-ice model of the Arctic Ocean after Lindsay & Stern (2004, J. Phys. Oceanogr.
//! 34, "A new Lagrangian model of Arctic sea ice"): moving ice cells whose strain rates come from
//! Smoothed Particle Hydrodynamics sums over their neighbours and whose internal stress comes from
//! a viscous-plastic rheology with an elliptical yield curve.
//!
//! Modules from the bottom up; each imports only modules before it (tests aside):
//!
//! [`base`] → [`geo`] → [`sph`] → [`rheology`] → [`cells`] → [`io`] → [`forcing`] → [`thermo`] →
//! [`integrate`] → [`assimilate`] → [`config`] → [`dynamics`] → [`scenario`] → [`simulation`] →
//! [`grid`] → [`validate`] → [`plot`] → [`sweep`] → [`bench`](mod@bench).
//!
//! [`base`] imports nothing from the crate. Each module below [`config`] owns its options and,
//! where one module reads a whole section, that section's schema (`[sph]` in [`sph`], `[cells]`
//! in [`cells`], …); it takes sections or numbers, never a [`config::Config`], which gathers the
//! sections and re-exports them. The sections several modules read (time, physics, grid, ice,
//! output, watchdog, tracing, scenario) are files of [`config`]. Known exceptions, being
//! removed: [`io::iabp`] reads the built-in buoys through [`forcing::load_buoys`], and
//! [`simulation`], [`grid`], [`validate`] and [`plot`] still import one another.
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

/// [`base::numeric`] at its former path, which the integrators still use.
pub use base::numeric;

/// The crate version, recorded in every output.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
