//! Coastlines: reading ESRI shapefiles of land polygons or coast lines, dissolving the interior
//! borders between adjacent land polygons, clipping to the high latitudes, and the small GeoJSON
//! asset the project commits (`sphice prep coastline`).
//!
//! Coordinates are (lon, lat) in degrees, lon in [−180, 180].

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

/// Land outline and land polygons, in (lon, lat) degrees.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Coastline {
    /// Coast lines: the outline of the land, as polylines (closed rings repeat their first
    /// vertex at the end).
    pub lines: Vec<Vec<[f64; 2]>>,
    /// Land polygons as closed rings (first vertex repeated at the end), for land/ocean tests by
    /// the even–odd rule. Empty when the source has only lines.
    pub land: Vec<Vec<[f64; 2]>>,
    /// Where the data came from.
    pub source: String,
}

type Key = (i64, i64);

/// Key of a vertex for matching: coordinates rounded to 1e-7° (1 cm), with lon = −180 folded
/// onto 180. The rounding absorbs the last-bit differences between the two sides of a polygon
/// split at the antimeridian (Natural Earth's Chukotka).
fn key(p: [f64; 2]) -> Key {
    let lon = if p[0] == -180.0 { 180.0 } else { p[0] };
    ((lon * 1e7).round() as i64, (p[1] * 1e7).round() as i64)
}

/// Dissolve the rings of adjacent polygons: every edge that two rings share (the interior border
/// between two countries) is removed, and so is every edge along the antimeridian (the cut of
/// polygons split at ±180°, which is not coast). The remaining edges are chained into lines;
/// lines that do not close are returned open.
pub fn dissolve(rings: &[Vec<[f64; 2]>]) -> Vec<Vec<[f64; 2]>> {
    // count undirected edges
    let mut count: HashMap<(Key, Key), u32> = HashMap::new();
    let undirected = |a: Key, b: Key| if a <= b { (a, b) } else { (b, a) };
    for r in rings {
        for w in r.windows(2) {
            let (a, b) = (key(w[0]), key(w[1]));
            if a != b {
                *count.entry(undirected(a, b)).or_default() += 1;
            }
        }
    }
    // keep directed edges that are not shared, indexed by start vertex (in input order)
    let mut edges: Vec<([f64; 2], [f64; 2])> = vec![];
    for r in rings {
        for w in r.windows(2) {
            let (a, b) = (key(w[0]), key(w[1]));
            let on_antimeridian = w[0][0].abs() == 180.0 && w[1][0].abs() == 180.0;
            if a != b && !on_antimeridian && count[&undirected(a, b)] == 1 {
                edges.push((w[0], w[1]));
            }
        }
    }
    let mut by_start: HashMap<Key, Vec<usize>> = HashMap::new();
    for (i, e) in edges.iter().enumerate() {
        by_start.entry(key(e.0)).or_default().push(i);
    }
    let mut used = vec![false; edges.len()];
    let mut out = vec![];
    for first in 0..edges.len() {
        if used[first] {
            continue;
        }
        used[first] = true;
        let mut line = vec![edges[first].0, edges[first].1];
        let start = key(edges[first].0);
        loop {
            let end = key(*line.last().expect("non-empty"));
            if end == start {
                break;
            }
            let next = by_start
                .get(&end)
                .and_then(|v| v.iter().copied().find(|&j| !used[j]));
            match next {
                Some(j) => {
                    used[j] = true;
                    line.push(edges[j].1);
                }
                None => break,
            }
        }
        out.push(line);
    }
    join_lines(out)
}

/// Join open lines end to start where their end vertices match (by [`key`]): a chain that was
/// started in its middle, or lines that meet across the antimeridian. Closed lines are kept.
fn join_lines(mut lines: Vec<Vec<[f64; 2]>>) -> Vec<Vec<[f64; 2]>> {
    loop {
        let mut joined = false;
        'outer: for a in 0..lines.len() {
            let (fa, la) = (key(lines[a][0]), key(*lines[a].last().expect("non-empty")));
            if fa == la {
                continue;
            }
            for b in 0..lines.len() {
                if a == b || key(lines[b][0]) != la {
                    continue;
                }
                let fb = key(lines[b][0]);
                if fb == key(*lines[b].last().expect("non-empty")) {
                    continue;
                }
                let tail = lines.remove(b);
                let a = if b < a { a - 1 } else { a };
                lines[a].extend_from_slice(&tail[1..]);
                joined = true;
                break 'outer;
            }
        }
        if !joined {
            // a ring that closes across the antimeridian ends at −180 where it began at 180
            for l in &mut lines {
                if l.len() > 2 && key(l[0]) == key(l[l.len() - 1]) {
                    let first = l[0];
                    *l.last_mut().expect("non-empty") = first;
                }
            }
            return lines;
        }
    }
}

impl Coastline {
    /// Read an ESRI shapefile of land polygons (the coast is their dissolved outline) or of
    /// coast lines (polylines; no land polygons then).
    pub fn from_shapefile(path: &Path) -> Result<Coastline> {
        if !path.exists() {
            bail!("coastline shapefile {} does not exist", path.display());
        }
        crate::base::limits::check_shapefile_size(path, "coastline shapefile")?;
        let shapes = shapefile::read_shapes(path)
            .with_context(|| format!("cannot read coastline shapefile {}", path.display()))?;
        let mut rings: Vec<Vec<[f64; 2]>> = vec![];
        let mut lines: Vec<Vec<[f64; 2]>> = vec![];
        let pt = |x: f64, y: f64| -> Result<[f64; 2]> {
            // rounding noise at the antimeridian (180.00000000000006 in Natural Earth)
            let x = if (x.abs() - 180.0).abs() < 1e-9 {
                180f64.copysign(x)
            } else {
                x
            };
            if !(x.is_finite()
                && y.is_finite()
                && (-180.0..=180.0).contains(&x)
                && (-90.0..=90.0).contains(&y))
            {
                bail!(
                    "coastline shapefile {}: vertex ({x}, {y}) is not a longitude/latitude in degrees (the file must be in geographic WGS84 coordinates)",
                    path.display()
                );
            }
            Ok([x, y])
        };
        for (n, s) in shapes.into_iter().enumerate() {
            match s {
                shapefile::Shape::Polygon(p) => {
                    for r in p.rings() {
                        let v: Result<Vec<_>> = r.points().iter().map(|q| pt(q.x, q.y)).collect();
                        rings.push(v?);
                    }
                }
                shapefile::Shape::Polyline(p) => {
                    for part in p.parts() {
                        let v: Result<Vec<_>> = part.iter().map(|q| pt(q.x, q.y)).collect();
                        lines.push(v?);
                    }
                }
                shapefile::Shape::NullShape => {}
                other => bail!(
                    "coastline shapefile {}: shape {n} is a {}, expected polygons (land) or polylines (coast lines)",
                    path.display(),
                    other.shapetype()
                ),
            }
        }
        if rings.is_empty() && lines.is_empty() {
            bail!(
                "coastline shapefile {} contains no polygons or polylines",
                path.display()
            );
        }
        lines.extend(dissolve(&rings));
        let name = path
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        Ok(Coastline {
            lines,
            // the original rings: they tile the land without overlap, so the even–odd rule over
            // all of them is the land mask (and they stay closed across the antimeridian)
            land: rings
                .into_iter()
                .filter(|r| r.len() > 3 && r[0] == r[r.len() - 1])
                .collect(),
            source: name,
        })
    }

    /// Keep what lies north of `lat_min`: land rings are clipped to the half-plane lat ≥ lat_min
    /// (Sutherland–Hodgman in lon/lat; the cut runs along the parallel), coast lines are split
    /// where they cross it.
    pub fn clip_north(&self, lat_min: f64) -> Coastline {
        let cross = |a: [f64; 2], b: [f64; 2]| {
            let s = (lat_min - a[1]) / (b[1] - a[1]);
            [a[0] + s * (b[0] - a[0]), lat_min]
        };
        let mut land = vec![];
        for r in &self.land {
            let mut out: Vec<[f64; 2]> = vec![];
            for w in r.windows(2) {
                let (a, b) = (w[0], w[1]);
                let (ia, ib) = (a[1] >= lat_min, b[1] >= lat_min);
                if ia {
                    out.push(a);
                }
                if ia != ib {
                    out.push(cross(a, b));
                }
            }
            if out.len() >= 3 {
                out.push(out[0]);
                land.push(out);
            }
        }
        let mut lines = vec![];
        for l in &self.lines {
            let mut cur: Vec<[f64; 2]> = vec![];
            for (i, &p) in l.iter().enumerate() {
                let inside = p[1] >= lat_min;
                if i > 0 {
                    let q = l[i - 1];
                    if (q[1] >= lat_min) != inside {
                        cur.push(cross(q, p));
                        if !inside {
                            lines.push(std::mem::take(&mut cur));
                        }
                    }
                }
                if inside {
                    cur.push(p);
                }
            }
            if cur.len() >= 2 {
                lines.push(cur);
            }
        }
        lines.retain(|l| l.len() >= 2);
        Coastline {
            lines,
            land,
            source: format!("{}, north of {lat_min}°N", self.source),
        }
    }

    /// Number of vertices over all lines and rings.
    pub fn n_vertices(&self) -> usize {
        self.lines.iter().map(Vec::len).sum::<usize>()
            + self.land.iter().map(Vec::len).sum::<usize>()
    }

    /// The GeoJSON asset: a FeatureCollection with a `coastline` MultiLineString and a `land`
    /// MultiPolygon, each with `properties.source`.
    pub fn to_geojson(&self) -> Value {
        let r6 = |p: &[f64; 2]| json!([(p[0] * 1e6).round() / 1e6, (p[1] * 1e6).round() / 1e6]);
        let lines: Vec<Value> = self
            .lines
            .iter()
            .map(|l| Value::Array(l.iter().map(r6).collect()))
            .collect();
        let land: Vec<Value> = self
            .land
            .iter()
            .map(|r| json!([Value::Array(r.iter().map(r6).collect())]))
            .collect();
        json!({
            "type": "FeatureCollection",
            "features": [
                {"type": "Feature", "properties": {"role": "coastline", "source": self.source},
                 "geometry": {"type": "MultiLineString", "coordinates": lines}},
                {"type": "Feature", "properties": {"role": "land", "source": self.source},
                 "geometry": {"type": "MultiPolygon", "coordinates": land}},
            ]
        })
    }

    /// Read the GeoJSON asset written by [`Coastline::to_geojson`].
    pub fn from_geojson(text: &str, what: &str) -> Result<Coastline> {
        let v: Value =
            serde_json::from_str(text).with_context(|| format!("{what}: not valid JSON"))?;
        let feats = v["features"].as_array().with_context(|| {
            format!("{what}: expected a GeoJSON FeatureCollection with `features`")
        })?;
        let mut c = Coastline::default();
        let coords = |v: &Value| -> Result<Vec<[f64; 2]>> {
            v.as_array()
                .with_context(|| format!("{what}: expected an array of [lon, lat] positions"))?
                .iter()
                .map(|p| match (p[0].as_f64(), p[1].as_f64()) {
                    (Some(x), Some(y))
                        if (-180.0..=180.0).contains(&x) && (-90.0..=90.0).contains(&y) =>
                    {
                        Ok([x, y])
                    }
                    _ => bail!("{what}: position {p} is not [lon, lat] in degrees"),
                })
                .collect()
        };
        for f in feats {
            let role = f["properties"]["role"].as_str().unwrap_or("");
            if let Some(s) = f["properties"]["source"].as_str() {
                c.source = s.to_string();
            }
            let g = &f["geometry"];
            match (role, g["type"].as_str()) {
                ("coastline", Some("MultiLineString")) => {
                    for l in g["coordinates"].as_array().into_iter().flatten() {
                        c.lines.push(coords(l)?);
                    }
                }
                ("land", Some("MultiPolygon")) => {
                    for p in g["coordinates"].as_array().into_iter().flatten() {
                        for r in p.as_array().into_iter().flatten() {
                            c.land.push(coords(r)?);
                        }
                    }
                }
                _ => {}
            }
        }
        if c.lines.is_empty() {
            bail!("{what}: no `coastline` MultiLineString feature");
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit squares sharing an edge dissolve into one 2 × 1 outline: the shared border
    /// disappears.
    #[test]
    fn shared_borders_dissolve() {
        let a = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]];
        let b = vec![[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 0.0]];
        let d = dissolve(&[a, b]);
        assert_eq!(d.len(), 1);
        let r = &d[0];
        assert_eq!(r.first(), r.last());
        assert_eq!(r.len(), 7, "{r:?}");
        assert!(
            !r.windows(2).any(|w| w[0][0] == 1.0 && w[1][0] == 1.0),
            "border kept: {r:?}"
        );
    }

    /// The western half (170°E–180°) of a box split at the antimeridian.
    fn west_of_antimeridian() -> Vec<[f64; 2]> {
        vec![
            [170.0, 60.0],
            [180.0, 60.0],
            [180.0, 70.0],
            [170.0, 70.0],
            [170.0, 60.0],
        ]
    }

    /// Polygons split at the antimeridian join up, and the cut is not coast, even where the two
    /// sides carry different vertices along it.
    #[test]
    fn antimeridian_split_dissolves() {
        let a = west_of_antimeridian();
        let b = vec![
            [-180.0, 60.0],
            [-170.0, 60.0],
            [-170.0, 70.0],
            [-180.0, 70.0],
            [-180.0, 65.0],
            [-180.0, 60.0],
        ];
        let d = dissolve(&[a, b]);
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(
            !d[0]
                .windows(2)
                .any(|w| w[0][0].abs() == 180.0 && w[1][0].abs() == 180.0)
        );
    }

    /// Regression: Natural Earth's two Chukotka polygons meet the antimeridian at latitudes that
    /// differ in the last bit, so the coast line broke there and left a gap between coastal
    /// points that a cell slipped through (it then sat on a coastal point at 1 m/s until RKF45
    /// gave up at day 51 of the arctic-2024 run).
    #[test]
    fn coast_lines_join_across_the_antimeridian_despite_last_bit_differences() {
        let a = west_of_antimeridian();
        let b = vec![
            [-180.0, 60.000000000000014],
            [-170.0, 60.0],
            [-170.0, 70.0],
            [-180.0, 69.99999999999999],
            [-180.0, 60.000000000000014],
        ];
        let d = dissolve(&[a, b]);
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].first(), d[0].last(), "the joined ring is closed");
    }

    #[test]
    fn clip_keeps_the_north() {
        let c = Coastline {
            lines: vec![vec![[0.0, 50.0], [0.0, 60.0], [10.0, 60.0], [10.0, 50.0]]],
            land: vec![vec![
                [0.0, 50.0],
                [10.0, 50.0],
                [10.0, 60.0],
                [0.0, 60.0],
                [0.0, 50.0],
            ]],
            source: "test".into(),
        };
        let k = c.clip_north(55.0);
        assert_eq!(k.lines.len(), 1);
        assert_eq!(
            k.lines[0],
            vec![[0.0, 55.0], [0.0, 60.0], [10.0, 60.0], [10.0, 55.0]]
        );
        assert!(k.land[0].iter().all(|p| p[1] >= 55.0));
        let back = Coastline::from_geojson(&k.to_geojson().to_string(), "test").unwrap();
        assert_eq!(back.lines, k.lines);
        assert_eq!(back.land, k.land);
    }

    #[test]
    fn missing_and_corrupt_shapefiles_are_clear_errors() {
        let e = Coastline::from_shapefile(Path::new("/nonexistent/land.shp")).unwrap_err();
        assert!(format!("{e:#}").contains("/nonexistent/land.shp"));
        let dir = std::env::temp_dir().join(format!("sphice-shp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.shp");
        std::fs::write(&p, b"this is not a shapefile at all, just text").unwrap();
        let e = Coastline::from_shapefile(&p).unwrap_err();
        assert!(format!("{e:#}").contains("bad.shp"), "{e:#}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
