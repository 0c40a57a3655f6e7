//! Rings and polygons of the model plane: the even–odd point-in-ring test, the self-crossing
//! check of a closed polygon, and the clipping of a polyline to a polygon. Vertices are `[x, y]`
//! pairs in any one unit; a ring's first vertex may or may not be repeated at its end.

use anyhow::{Result, bail};

/// Even–odd point-in-polygon test of (x, y) against a ring (first vertex not repeated, or
/// repeated: both work).
pub fn in_ring(ring: &[[f64; 2]], x: f64, y: f64) -> bool {
    let n = ring.len();
    if n < 3 {
        return false;
    }
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (xi, yi) = (ring[i][0], ring[i][1]);
        let (xj, yj) = (ring[j][0], ring[j][1]);
        if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Parameter along p→q of the crossings with segment a→b (strictly inside p→q).
fn crossing(p: [f64; 2], q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> Option<(f64, f64)> {
    let r = [q[0] - p[0], q[1] - p[1]];
    let s = [b[0] - a[0], b[1] - a[1]];
    let den = r[0] * s[1] - r[1] * s[0];
    if den == 0.0 {
        return None;
    }
    let ap = [a[0] - p[0], a[1] - p[1]];
    let t = (ap[0] * s[1] - ap[1] * s[0]) / den;
    let u = (ap[0] * r[1] - ap[1] * r[0]) / den;
    (t > 0.0 && t < 1.0 && (0.0..=1.0).contains(&u)).then_some((t, u))
}

/// Check that a closed polygon does not cross itself; the error names the two edges.
pub fn check_simple(poly: &[[f64; 2]]) -> Result<()> {
    let n = poly.len();
    for i in 0..n {
        for j in i + 1..n {
            if j == i + 1 || (i == 0 && j == n - 1) {
                continue; // adjacent edges share a vertex
            }
            let (p, q) = (poly[i], poly[(i + 1) % n]);
            let (a, b) = (poly[j], poly[(j + 1) % n]);
            if crossing(p, q, a, b).is_some_and(|(_, u)| u > 0.0 && u < 1.0) {
                bail!(
                    "the domain polygon crosses itself: edge {i} (vertex {i} to {}) crosses edge {j} (vertex {j} to {})",
                    (i + 1) % n,
                    (j + 1) % n
                );
            }
        }
    }
    Ok(())
}

/// The pieces of a polyline that lie inside a polygon.
pub fn clip_to_polygon(line: &[[f64; 2]], poly: &[[f64; 2]]) -> Vec<Vec<[f64; 2]>> {
    let n = poly.len();
    let mut out = vec![];
    let mut cur: Vec<[f64; 2]> = vec![];
    for w in line.windows(2) {
        let (p, q) = (w[0], w[1]);
        let mut ts: Vec<f64> = (0..n)
            .filter_map(|i| crossing(p, q, poly[i], poly[(i + 1) % n]).map(|(t, _)| t))
            .collect();
        ts.sort_by(f64::total_cmp);
        let mut bounds = vec![0.0];
        bounds.extend(ts);
        bounds.push(1.0);
        let at = |t: f64| [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
        for b in bounds.windows(2) {
            let mid = at(0.5 * (b[0] + b[1]));
            if in_ring(poly, mid[0], mid[1]) {
                if cur.is_empty() {
                    cur.push(at(b[0]));
                }
                cur.push(at(b[1]));
            } else if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
        }
    }
    if cur.len() >= 2 {
        out.push(cur);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn self_crossing_polygon_is_named() {
        let bow = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]];
        let e = check_simple(&bow).unwrap_err();
        assert!(format!("{e}").contains("crosses itself"), "{e}");
        check_simple(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).unwrap();
    }
}
