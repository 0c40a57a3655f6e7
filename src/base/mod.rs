//! The bottom of the crate: helpers that import nothing from it. Range checks of configuration
//! values ([`check`]), input size limits ([`limits`]), rings and polygons of the plane
//! ([`ring`]), model time ([`time`]) and small numerical helpers ([`numeric`]).

pub mod check;
pub mod limits;
pub mod numeric;
pub mod ring;
pub mod time;
