//! Cell areas from a Voronoi tessellation of all generators, ice cells and coastal points
//! (docs/model.md §8.5), with the `spade` Delaunay triangulation. Each polygon is clipped to the domain
//! polygon; areas are capped at 2Δx² where no domain bounds them.

use spade::{DelaunayTriangulation, Point2, Triangulation};

/// Signed area of a polygon (shoelace), m²; positive counter-clockwise.
pub fn signed_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

/// Sutherland–Hodgman: the part of `subject` (any simple polygon) inside the convex polygon
/// `clip` (counter-clockwise). The result may carry zero-width bridges where the subject is
/// not convex, but its area is the area of the intersection.
pub fn clip_to_convex(subject: &[[f64; 2]], clip: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = subject.to_vec();
    let n = clip.len();
    for k in 0..n {
        if out.is_empty() {
            break;
        }
        let (a, b) = (clip[k], clip[(k + 1) % n]);
        let side = |p: [f64; 2]| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
        let input = std::mem::take(&mut out);
        let m = input.len();
        for i in 0..m {
            let (p, q) = (input[i], input[(i + 1) % m]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
    }
    out
}

/// Voronoi polygon areas of the generators `pts`, clipped to `domain` (a simple polygon; empty:
/// no clip) and capped at `cap`. Returns one area per generator, m².
pub fn voronoi_areas(pts: &[[f64; 2]], domain: &[[f64; 2]], cap: f64) -> Vec<f64> {
    let n = pts.len();
    if n == 0 {
        return vec![];
    }
    // four far generators close every real polygon
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pts.iter().chain(domain) {
        (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
    }
    let span = (x1 - x0).max(y1 - y0).max(1.0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut tri: DelaunayTriangulation<Point2<f64>> = DelaunayTriangulation::new();
    let mut handle = Vec::with_capacity(n);
    for p in pts {
        handle.push(tri.insert(Point2::new(p[0], p[1])).ok());
    }
    for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let _ = tri.insert(Point2::new(cx + 10.0 * span * sx, cy + 10.0 * span * sy));
    }
    // the domain, counter-clockwise
    let mut dom = domain.to_vec();
    if signed_area(&dom) < 0.0 {
        dom.reverse();
    }
    // a generator inserted twice shares one polygon: count it once
    let mut seen = std::collections::HashSet::new();
    handle
        .iter()
        .map(|h| {
            let Some(h) = h else { return 0.0 };
            if !seen.insert(h.index()) {
                return 0.0;
            }
            let face = tri.vertex(*h).as_voronoi_face();
            let mut poly: Vec<[f64; 2]> = vec![];
            for e in face.adjacent_edges() {
                match e.from().position() {
                    Some(p) => poly.push([p.x, p.y]),
                    None => return cap,
                }
            }
            if signed_area(&poly) < 0.0 {
                poly.reverse();
            }
            let area = if dom.len() >= 3 {
                signed_area(&clip_to_convex(&dom, &poly)).abs()
            } else {
                signed_area(&poly).abs()
            };
            area.min(cap)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regular_lattice_tiles_its_box() {
        // 20 × 20 generators at 100 km, cell-centred in a 2000 km box
        let mut pts = vec![];
        for i in 0..20 {
            for j in 0..20 {
                pts.push([50e3 + i as f64 * 100e3, 50e3 + j as f64 * 100e3]);
            }
        }
        let domain = [[0.0, 0.0], [2000e3, 0.0], [2000e3, 2000e3], [0.0, 2000e3]];
        let a = voronoi_areas(&pts, &domain, 2e10);
        for (k, v) in a.iter().enumerate() {
            assert!((v / 1e10 - 1.0).abs() < 1e-9, "cell {k}: {v}");
        }
        let sum: f64 = a.iter().sum();
        assert!((sum / 4e12 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn clipping_a_non_convex_domain_keeps_the_intersection_area() {
        // an L-shaped domain and a square clip window over its corner
        let l = [
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ];
        let win = [[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]];
        let c = clip_to_convex(&l, &win);
        assert!((signed_area(&c).abs() - 0.75).abs() < 1e-12);
        assert!((signed_area(&l) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn unbounded_or_huge_polygons_are_capped() {
        let pts = [[0.0, 0.0], [100e3, 0.0], [0.0, 100e3]];
        let a = voronoi_areas(&pts, &[], 2e10);
        assert!(a.iter().all(|&v| v == 2e10), "{a:?}");
    }
}
