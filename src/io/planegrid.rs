//! Plane-grid assets: small CSV files of fields on a regular grid of the model plane, written by
//! the `sphice prep` commands (ICESat thickness, Levitus currents) and read by the scenarios.
//!
//! Format: comment lines `# key: value` (at least `source`, `units` and
//! `grid: x0 y0 dx nx ny`, metres), then a header `x,y,NAME...`, then one row per node in
//! row-major order (x fastest), an empty field for a missing value.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};

use super::write_atomic;

/// Fields on a regular grid of the plane.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneGrid {
    /// x of node (0, 0), m.
    pub x0: f64,
    /// y of node (0, 0), m.
    pub y0: f64,
    /// Spacing, m.
    pub dx: f64,
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Field names.
    pub names: Vec<String>,
    /// Values [field][j * nx + i]; None where missing.
    pub values: Vec<Vec<Option<f64>>>,
    /// Metadata (`source`, `units`, …), in order.
    pub meta: Vec<(String, String)>,
}

impl PlaneGrid {
    /// An empty (all-missing) grid.
    pub fn new(x0: f64, y0: f64, dx: f64, nx: usize, ny: usize, names: &[&str]) -> Self {
        PlaneGrid {
            x0,
            y0,
            dx,
            nx,
            ny,
            names: names.iter().map(|s| s.to_string()).collect(),
            values: vec![vec![None; nx * ny]; names.len()],
            meta: vec![],
        }
    }

    /// Position of node (i, j), m.
    pub fn node(&self, i: usize, j: usize) -> (f64, f64) {
        (self.x0 + i as f64 * self.dx, self.y0 + j as f64 * self.dx)
    }

    /// Index of a field by name.
    pub fn field(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Bilinear interpolation of field `f` at (x, y); None outside the grid or where a corner
    /// is missing.
    pub fn bilinear(&self, f: usize, x: f64, y: f64) -> Option<f64> {
        let fx = (x - self.x0) / self.dx;
        let fy = (y - self.y0) / self.dx;
        if !(fx >= 0.0 && fy >= 0.0 && fx <= (self.nx - 1) as f64 && fy <= (self.ny - 1) as f64) {
            return None;
        }
        let (i, j) = (
            (fx as usize).min(self.nx - 2),
            (fy as usize).min(self.ny - 2),
        );
        let (sx, sy) = (fx - i as f64, fy - j as f64);
        let v = &self.values[f];
        let at = |i: usize, j: usize| v[j * self.nx + i];
        let (a, b, c, d) = (at(i, j)?, at(i + 1, j)?, at(i, j + 1)?, at(i + 1, j + 1)?);
        Some((1.0 - sy) * ((1.0 - sx) * a + sx * b) + sy * ((1.0 - sx) * c + sx * d))
    }

    /// The CSV text.
    pub fn to_csv(&self) -> String {
        let mut s = String::new();
        for (k, v) in &self.meta {
            let _ = writeln!(s, "# {k}: {v}");
        }
        let _ = writeln!(
            s,
            "# grid: {} {} {} {} {}",
            self.x0, self.y0, self.dx, self.nx, self.ny
        );
        let _ = writeln!(s, "x,y,{}", self.names.join(","));
        for j in 0..self.ny {
            for i in 0..self.nx {
                let (x, y) = self.node(i, j);
                let _ = write!(s, "{x:.0},{y:.0}");
                for f in &self.values {
                    match f[j * self.nx + i] {
                        Some(v) => {
                            let _ = write!(s, ",{v:.4}");
                        }
                        None => s.push(','),
                    }
                }
                s.push('\n');
            }
        }
        s
    }

    /// Write the CSV atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_csv().as_bytes())
    }

    /// Parse the CSV text; `what` names the file in errors (with line numbers).
    pub fn parse(text: &str, what: &str) -> Result<PlaneGrid> {
        let mut meta = vec![];
        let mut grid: Option<(f64, f64, f64, usize, usize)> = None;
        let mut names: Option<Vec<String>> = None;
        let mut rows: Vec<(usize, &str)> = vec![];
        for (n, line) in text.lines().enumerate() {
            let ln = n + 1;
            if let Some(c) = line.strip_prefix('#') {
                let Some((k, v)) = c.split_once(':') else {
                    bail!("{what} line {ln}: a comment must be `# key: value`");
                };
                let (k, v) = (k.trim(), v.trim());
                if k == "grid" {
                    let p: Vec<&str> = v.split_whitespace().collect();
                    let parsed = (p.len() == 5)
                        .then(|| {
                            Some((
                                p[0].parse().ok()?,
                                p[1].parse().ok()?,
                                p[2].parse().ok()?,
                                p[3].parse().ok()?,
                                p[4].parse().ok()?,
                            ))
                        })
                        .flatten();
                    let Some(g) = parsed else {
                        bail!("{what} line {ln}: expected `# grid: x0 y0 dx nx ny`, got `{line}`");
                    };
                    grid = Some(g);
                } else {
                    meta.push((k.to_string(), v.to_string()));
                }
            } else if names.is_none() {
                let h: Vec<&str> = line.split(',').collect();
                if h.len() < 3 || h[0] != "x" || h[1] != "y" {
                    bail!("{what} line {ln}: expected a header `x,y,NAME...`, got `{line}`");
                }
                names = Some(h[2..].iter().map(|s| s.to_string()).collect());
            } else if !line.trim().is_empty() {
                rows.push((ln, line));
            }
        }
        let Some((x0, y0, dx, nx, ny)) = grid else {
            bail!("{what}: no `# grid: x0 y0 dx nx ny` line");
        };
        let Some(names) = names else {
            bail!("{what}: no header line `x,y,NAME...`");
        };
        if nx < 2 || ny < 2 || !(dx.is_finite() && dx > 0.0) {
            bail!("{what}: the grid needs nx, ny ≥ 2 and dx > 0");
        }
        if rows.len() != nx * ny {
            bail!(
                "{what}: {} data rows, expected nx × ny = {}",
                rows.len(),
                nx * ny
            );
        }
        let mut g = PlaneGrid::new(x0, y0, dx, nx, ny, &[]);
        g.names = names;
        g.values = vec![Vec::with_capacity(nx * ny); g.names.len()];
        g.meta = meta;
        for (ln, line) in rows {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != g.names.len() + 2 {
                bail!(
                    "{what} line {ln}: {} fields, expected {}",
                    f.len(),
                    g.names.len() + 2
                );
            }
            for (k, v) in f[2..].iter().enumerate() {
                let v = v.trim();
                let val = if v.is_empty() {
                    None
                } else {
                    let x: f64 = v
                        .parse()
                        .with_context(|| format!("{what} line {ln}: `{v}` is not a number"))?;
                    if !x.is_finite() {
                        bail!("{what} line {ln}: `{v}` is not a finite number");
                    }
                    Some(x)
                };
                g.values[k].push(val);
            }
        }
        Ok(g)
    }

    /// Read a CSV file.
    pub fn read(path: &Path) -> Result<PlaneGrid> {
        let text = crate::base::limits::read_text_input(path, "plane-grid CSV")?;
        Self::parse(&text, &path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roundtrip_and_bilinear() {
        let mut g = PlaneGrid::new(0.0, 0.0, 10.0, 3, 2, &["h"]);
        g.meta.push(("source".into(), "test".into()));
        for j in 0..2 {
            for i in 0..3 {
                g.values[0][j * 3 + i] = Some(i as f64 + 10.0 * j as f64);
            }
        }
        g.values[0][5] = None;
        let back = PlaneGrid::parse(&g.to_csv(), "t").unwrap();
        assert_eq!(back, g);
        assert!((g.bilinear(0, 5.0, 5.0).unwrap() - 5.5).abs() < 1e-12);
        assert_eq!(g.bilinear(0, 15.0, 5.0), None, "a missing corner");
        assert_eq!(g.bilinear(0, -1.0, 0.0), None, "outside");
    }

    #[test]
    fn errors_name_the_line() {
        let e = PlaneGrid::parse(
            "# grid: 0 0 10 2 2\nx,y,h\n0,0,1\n10,0,abc\n0,10,1\n10,10,1\n",
            "f.csv",
        )
        .unwrap_err();
        assert!(format!("{e:#}").contains("f.csv line 4"), "{e:#}");
        let e = PlaneGrid::parse("x,y,h\n", "f.csv").unwrap_err();
        assert!(format!("{e:#}").contains("grid"));
    }
}
