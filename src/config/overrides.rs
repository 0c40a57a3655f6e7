//! Overrides: `--set key=value` by dotted path, and the merging of a scenario over its base
//! scenario, both on the TOML table before it is read into a [`super::Config`].

use anyhow::{Context, Result, bail};

/// Merge `over` into `base`: tables merge key by key (recursively), except that a table whose
/// `kind` differs from the base's replaces it whole (a wind of another kind keeps none of the
/// old one's keys); every other value, arrays included, replaces the base's.
pub fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o))
                if o.get("kind").is_none_or(|kind| b.get("kind") == Some(kind)) =>
            {
                merge_tables(b, o)
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Apply one `key=value` override to a TOML table. The value is parsed as a TOML value
/// (number, boolean, string, array); a bare word that is not valid TOML is taken as a string.
pub fn apply_override(table: &mut toml::Table, spec: &str) -> Result<()> {
    let (key, raw) = spec
        .split_once('=')
        .with_context(|| format!("--set `{spec}`: expected key=value, e.g. physics.cg=0.0018"))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() {
        bail!("--set `{spec}`: empty key");
    }
    let value: toml::Value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed key v"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    for part in &parts[..parts.len() - 1] {
        let entry = cur
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry
            .as_table_mut()
            .with_context(|| format!("--set `{spec}`: `{part}` is not a table"))?;
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}
