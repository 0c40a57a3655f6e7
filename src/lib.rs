//! # sphice
//!
//! A Lagrangian sea-ice model of the Arctic Ocean after Lindsay & Stern (2004, J. Phys. Oceanogr.
//! 34, "A new Lagrangian model of Arctic sea ice"): moving ice cells whose strain rates come from
//! Smoothed Particle Hydrodynamics sums over their neighbours and whose internal stress comes from
//! a viscous-plastic rheology with an elliptical yield curve.
//!
//! Modules in dependency order: [`config`] → [`geo`] → [`sph`] → [`rheology`] → [`forcing`] →
//! [`thermo`] → [`cells`] → [`dynamics`] → [`integrate`] → [`scenario`] → [`io`] →
//! [`simulation`] (with [`assimilate`] nudging it toward buoys), with [`bench`] timing the whole.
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

pub use base::numeric;

/// The crate version, recorded in every output.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
