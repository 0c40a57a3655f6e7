//! Region domains on the polar-stereographic plane: a region drawn in lon/lat, bounded by a real
//! coastline, with open boundaries (docs/model.md §1.2, §7.1; Lindsay & Stern 2004 §2a). This module
//! builds the [`Basin`]: the region polygon, the land mask, the coastal points (every
//! `coast_spacing` along the coastline inside the region and along the closed region edges that
//! cross water, never along open edges) and the outputs that describe it (`coast.csv`,
//! `domain.geojson`).

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

use super::DomainConfig;
use super::coastline::Coastline;
use super::{Basin, OpenEdge, Projection};
use crate::base::ring::{check_simple, clip_to_polygon};

/// The committed Natural Earth 1:110m coastline north of 55°N (`sphice prep coastline`).
pub const BUILTIN_NE110M: &str = include_str!("../../assets/coastline_ne110m.geojson");

/// Load a coastline by its configuration name: `builtin:ne110m`, a `.geojson` asset, or a
/// shapefile.
pub fn read_coastline(spec: &str) -> Result<Coastline> {
    if spec == "builtin:ne110m" {
        return Coastline::from_geojson(BUILTIN_NE110M, "built-in coastline builtin:ne110m");
    }
    let path = Path::new(spec);
    if spec.ends_with(".shp") {
        return Coastline::from_shapefile(path);
    }
    let text = crate::base::limits::read_text_input(path, "coastline GeoJSON")
        .context("config key `domain.coastline`")?;
    Coastline::from_geojson(&text, spec)
}

/// Points along a polyline whose consecutive straight-line (chord) distances are exactly
/// `spacing`, like walking a pair of dividers along the coast from its start. The end of the line
/// is added when the last gap is at least 0.8 `spacing`, and otherwise left uncovered (less than
/// one spacing). For a closed line the flag says whether the last point also lies within
/// 0.8–1.2 `spacing` of the first, so the ring can be closed.
fn resample(line: &[[f64; 2]], spacing: f64) -> (Vec<[f64; 2]>, bool) {
    let dist = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]).hypot(b[1] - a[1]);
    let mut pts = vec![line[0]];
    let mut cur = line[0];
    let mut i = 0; // current segment: line[i] → line[i + 1]
    let mut from = line[0]; // where on segment i the search starts
    while i + 1 < line.len() {
        let (a, b) = (from, line[i + 1]);
        if dist(cur, b) < spacing {
            i += 1;
            if i + 1 < line.len() {
                from = line[i];
            }
            continue;
        }
        // first point q = a + t(b − a), t ∈ [0, 1], with |q − cur| = spacing
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let (fx, fy) = (a[0] - cur[0], a[1] - cur[1]);
        let qa = dx * dx + dy * dy;
        let qb = 2.0 * (fx * dx + fy * dy);
        let qc = fx * fx + fy * fy - spacing * spacing;
        let disc = (qb * qb - 4.0 * qa * qc).max(0.0).sqrt();
        let t = ((-qb + disc) / (2.0 * qa)).clamp(0.0, 1.0);
        let q = [a[0] + t * dx, a[1] + t * dy];
        pts.push(q);
        cur = q;
        from = q;
    }
    let end = line[line.len() - 1];
    let closed = line.len() > 2 && line[0] == end;
    if closed {
        let gap = dist(cur, line[0]);
        return (pts, (0.8 * spacing..=1.2 * spacing).contains(&gap));
    }
    if dist(cur, end) >= 0.8 * spacing {
        pts.push(end);
    }
    (pts, false)
}

/// Points around a closed ring, every ≈`spacing` (chord), the spacing adjusted within ±15 % so
/// that the last point is also about one spacing from the first: the ring is closed.
fn resample_ring(ring: &[[f64; 2]], spacing: f64) -> Vec<[f64; 2]> {
    let mut best: Option<(f64, Vec<[f64; 2]>)> = None;
    for k in 0..=60 {
        let s = spacing * (0.85 + 0.005 * k as f64);
        let (mut pts, _) = resample(ring, s);
        let gap = |p: &Vec<[f64; 2]>| {
            let l = p[p.len() - 1];
            (l[0] - ring[0][0]).hypot(l[1] - ring[0][1])
        };
        if pts.len() > 2 && gap(&pts) < 0.5 * s {
            pts.pop();
        }
        let misfit = (gap(&pts) / s - 1.0).abs();
        if best.as_ref().is_none_or(|(m, _)| misfit < *m) {
            best = Some((misfit, pts));
        }
    }
    best.expect("at least one trial").1
}

/// Build the basin of a region domain.
pub fn build_region(d: &DomainConfig, proj: &Projection) -> Result<Basin> {
    let spacing = d.coast_spacing_m.expect("resolved");
    let coast = read_coastline(&d.coastline)?;
    let polygon = proj.lonlat_to_xy(&d.region_lonlat);
    check_simple(&polygon).context("config key `domain.region_lonlat`")?;
    let (mut bx0, mut bx1, mut by0, mut by1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &polygon {
        bx0 = bx0.min(p[0]);
        bx1 = bx1.max(p[0]);
        by0 = by0.min(p[1]);
        by1 = by1.max(p[1]);
    }
    let mut basin = Basin {
        polygon: polygon.clone(),
        ..Default::default()
    };
    // land rings near the region, projected
    let margin = 500e3;
    for r in &coast.land {
        let ring = proj.lonlat_to_xy(r);
        let mut b = [f64::MAX, f64::MIN, f64::MAX, f64::MIN];
        for p in &ring {
            b = [
                b[0].min(p[0]),
                b[1].max(p[0]),
                b[2].min(p[1]),
                b[3].max(p[1]),
            ];
        }
        if b[1] < bx0 - margin || b[0] > bx1 + margin || b[3] < by0 - margin || b[2] > by1 + margin
        {
            continue;
        }
        basin.land.push(ring);
        basin.land_bbox.push(b);
    }
    // coastal lines: the coastline inside the region, then the closed region edges over water
    let mut pieces: Vec<Vec<[f64; 2]>> = vec![];
    for l in &coast.lines {
        let line = proj.lonlat_to_xy(l);
        basin.coastline.push(line.clone());
        pieces.extend(clip_to_polygon(&line, &polygon));
    }
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if let Some(o) = d.open_boundaries.iter().find(|o| o.edge == i) {
            basin.open.push(OpenEdge {
                name: o.name.clone(),
                a,
                b,
            });
            continue;
        }
        // split the edge into its water parts, sampled finely
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let k = (len / (0.1 * spacing)).ceil().max(1.0) as usize;
        let mut cur: Vec<[f64; 2]> = vec![];
        for j in 0..=k {
            let s = j as f64 / k as f64;
            let p = [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
            if !basin.is_land(p[0], p[1]) {
                cur.push(p);
            } else if cur.len() >= 2 {
                pieces.push(std::mem::take(&mut cur));
            } else {
                cur.clear();
            }
        }
        if cur.len() >= 2 {
            pieces.push(cur);
        }
    }
    // resample and link consecutive points of each piece; drop points that nearly coincide
    // with an earlier one (where a coast line meets a closed edge)
    for piece in &pieces {
        let closed = piece.len() > 3 && piece.first() == piece.last();
        let pts = if closed {
            resample_ring(piece, spacing)
        } else {
            resample(piece, spacing).0
        };
        let first = basin.coast_x.len();
        let mut last: Option<usize> = None;
        for p in pts {
            let near = (0..basin.coast_x.len())
                .any(|k| (basin.coast_x[k] - p[0]).hypot(basin.coast_y[k] - p[1]) < 0.5 * spacing);
            if near {
                last = None;
                continue;
            }
            let idx = basin.coast_x.len();
            basin.coast_x.push(p[0]);
            basin.coast_y.push(p[1]);
            basin.coast_next.push(u32::MAX);
            if let Some(l) = last {
                basin.coast_next[l] = idx as u32;
            }
            last = Some(idx);
        }
        if let Some(l) = last.filter(|_| closed && basin.coast_x.len() > first + 2) {
            basin.coast_next[l] = first as u32;
        }
    }
    if basin.n_coast() == 0 {
        bail!(
            "the domain region has no coast: check `domain.region_lonlat` and `domain.coastline`"
        );
    }
    basin.set_normals(spacing);
    Ok(basin)
}

/// `coast.csv`: x, y, lat, lon of every coastal point.
pub fn coast_csv(basin: &Basin, proj: &Projection) -> String {
    let mut s = String::from("x,y,lat,lon\n");
    for i in 0..basin.n_coast() {
        let (lat, lon) = proj.to_latlon(basin.coast_x[i], basin.coast_y[i]);
        s.push_str(&format!(
            "{:.1},{:.1},{lat:.6},{lon:.6}\n",
            basin.coast_x[i], basin.coast_y[i]
        ));
    }
    s
}

/// `domain.geojson`: the domain polygon (role `domain`), its open boundaries (role
/// `open_boundary`) and the coastline (role `coastline`), in lon/lat.
pub fn domain_geojson(basin: &Basin, proj: &Projection, source: &str) -> Value {
    let ll = |p: &[f64; 2]| {
        let (lat, lon) = proj.to_latlon(p[0], p[1]);
        json!([(lon * 1e6).round() / 1e6, (lat * 1e6).round() / 1e6])
    };
    let mut ring: Vec<Value> = basin.polygon.iter().map(ll).collect();
    if let Some(f) = basin.polygon.first() {
        ring.push(ll(f));
    }
    let mut features = vec![json!({
        "type": "Feature",
        "properties": {"role": "domain", "coastline_source": source},
        "geometry": {"type": "Polygon", "coordinates": [ring]}
    })];
    for o in &basin.open {
        features.push(json!({
            "type": "Feature",
            "properties": {"role": "open_boundary", "name": o.name},
            "geometry": {"type": "LineString", "coordinates": [ll(&o.a), ll(&o.b)]}
        }));
    }
    let lines: Vec<Value> = basin
        .coastline
        .iter()
        .map(|l| Value::Array(l.iter().map(ll).collect()))
        .collect();
    features.push(json!({
        "type": "Feature",
        "properties": {"role": "coastline", "source": source},
        "geometry": {"type": "MultiLineString", "coordinates": lines}
    }));
    json!({"type": "FeatureCollection", "features": features})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_and_resampling() {
        let sq = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        let pieces = clip_to_polygon(&[[-5.0, 5.0], [15.0, 5.0]], &sq);
        assert_eq!(pieces, vec![vec![[0.0, 5.0], [10.0, 5.0]]]);
        // chord distances exactly the spacing, around the corner too
        let (pts, _) = resample(&[[0.0, 0.0], [10.0, 0.0], [10.0, 3.0]], 2.5);
        assert_eq!(pts.len(), 6, "{pts:?}");
        for w in pts.windows(2) {
            let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            assert!((d - 2.5).abs() < 1e-9, "{d}");
        }
        // the end is added only when the last gap is at least 0.8 spacing
        let (pts, _) = resample(&[[0.0, 0.0], [3.6, 0.0]], 2.5);
        assert_eq!(pts.len(), 2);
        assert!((pts[1][0] - 2.5).abs() < 1e-12);
        let (pts, _) = resample(&[[0.0, 0.0], [4.6, 0.0]], 2.5);
        assert_eq!(pts.len(), 3);
        assert_eq!(pts[2], [4.6, 0.0]);
        // rings close: the square of side 10 at spacing 2.5 exactly, the one of side 11 within
        // ±20 % everywhere, the closing link included
        let ring = |s: f64| [[0.0, 0.0], [s, 0.0], [s, s], [0.0, s], [0.0, 0.0]];
        assert_eq!(resample_ring(&ring(10.0), 2.5).len(), 16);
        let pts = resample_ring(&ring(11.0), 2.5);
        let mut closed = pts.clone();
        closed.push(pts[0]);
        for w in closed.windows(2) {
            let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            assert!((2.0..=3.0).contains(&d), "{d}");
        }
    }
}
