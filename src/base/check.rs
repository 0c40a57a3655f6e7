//! Range checks of configuration values: each error names the key and what was expected, in the
//! words every section's check uses.

use anyhow::{Result, bail};

/// An error unless `v` is a finite number above zero.
pub fn positive(key: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        bail!("config key `{key}` must be a positive number, got {v}");
    }
    Ok(())
}

/// An error unless `v` is a finite number of at least zero.
pub fn nonneg(key: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v >= 0.0) {
        bail!("config key `{key}` must be a non-negative number, got {v}");
    }
    Ok(())
}

/// [`positive`] for a value filled in by the resolution (an unresolved `None` fails as NaN).
pub fn resolved(key: &str, v: Option<f64>) -> Result<()> {
    positive(key, v.unwrap_or(f64::NAN))
}
