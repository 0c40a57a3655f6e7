//! Input limits: every reader checks a file's size before it reads it into memory,
//! and a NetCDF variable's value count before it reads the variable, so a hostile or broken
//! file gives an error naming the limit instead of exhausting memory.

use std::path::Path;

use anyhow::{Context, Result, bail};

/// Largest text input read whole (CSV tables, buoy files, GeoJSON), bytes: 512 MiB.
pub const MAX_TEXT_BYTES: u64 = 512 << 20;
/// Largest configuration file, bytes: 4 MiB.
pub const MAX_CONFIG_BYTES: u64 = 4 << 20;
/// Largest NetCDF input file, bytes: 16 GiB (variables are read slice by slice).
pub const MAX_NETCDF_BYTES: u64 = 16 << 30;
/// Largest number of values of one NetCDF variable read at once: 2²⁸ (2 GiB of f64).
pub const MAX_VARIABLE_VALUES: u64 = 1 << 28;
/// Largest shapefile (.shp), bytes: 1 GiB.
pub const MAX_SHAPEFILE_BYTES: u64 = 1 << 30;

/// The size of `path`, or an error when it is over `limit` (`what` names the input and
/// `key` the limit's constant, so the message says which limit was hit).
pub fn check_size(path: &Path, limit: u64, what: &str, key: &str) -> Result<u64> {
    let len = std::fs::metadata(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?
        .len();
    if len > limit {
        bail!(
            "{what} {}: {len} bytes is over the input limit {key} = {limit} bytes",
            path.display()
        );
    }
    Ok(len)
}

/// The size of a NetCDF input under [`MAX_NETCDF_BYTES`]; `what` names it in errors.
pub fn check_netcdf_size(path: &Path, what: &str) -> Result<u64> {
    check_size(path, MAX_NETCDF_BYTES, what, "MAX_NETCDF_BYTES")
}

/// The size of a shapefile under [`MAX_SHAPEFILE_BYTES`].
pub fn check_shapefile_size(path: &Path, what: &str) -> Result<u64> {
    check_size(path, MAX_SHAPEFILE_BYTES, what, "MAX_SHAPEFILE_BYTES")
}

/// Read a text file of at most `limit` bytes.
pub fn read_text(path: &Path, limit: u64, what: &str, key: &str) -> Result<String> {
    check_size(path, limit, what, key)?;
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read {what} {}", path.display()))?;
    String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "{what} {}: not UTF-8 text (invalid byte at offset {})",
            path.display(),
            e.utf8_error().valid_up_to()
        )
    })
}

/// Read a configuration-sized text file (scenario, sweep, resolved config) under
/// [`MAX_CONFIG_BYTES`]; `what` names it in errors.
pub fn read_config_text(path: &Path, what: &str) -> Result<String> {
    read_text(path, MAX_CONFIG_BYTES, what, "MAX_CONFIG_BYTES")
}

/// Read a text input (CSV, GeoJSON) under [`MAX_TEXT_BYTES`].
pub fn read_text_input(path: &Path, what: &str) -> Result<String> {
    read_text(path, MAX_TEXT_BYTES, what, "MAX_TEXT_BYTES")
}

/// An error when a variable of `shape` would hold more than [`MAX_VARIABLE_VALUES`].
pub fn check_values(shape: &[u64], what: &str) -> Result<()> {
    let n = shape
        .iter()
        .try_fold(1u64, |a, &d| a.checked_mul(d))
        .unwrap_or(u64::MAX);
    if n > MAX_VARIABLE_VALUES {
        bail!(
            "{what}: shape {shape:?} holds {n} values, over the input limit MAX_VARIABLE_VALUES = {MAX_VARIABLE_VALUES}"
        );
    }
    Ok(())
}
