//! Geography of the model plane: the map projection (idealised plane or NSIDC north polar
//! stereographic, docs/model.md §7.1), latitudes for the Coriolis parameter, and the basin (the domain
//! polygon and its fixed coastal points, docs/model.md §1.2).

use crate::base::ring::in_ring;

pub mod coastline;
pub mod domain;
mod options;
pub mod projection;

pub use options::{
    CoastDistanceKind, CoriolisKind, DomainConfig, DomainKind, EllipsoidKind, GeoConfig,
    OpenBoundary, ProjectionKind,
};
pub use projection::{Ellipsoid, OMEGA, Projection};

/// Coriolis parameter f = 2Ω sin φ, 1/s.
pub fn coriolis(lat_deg: f64) -> f64 {
    2.0 * OMEGA * lat_deg.to_radians().sin()
}

/// An open edge of the domain: ice that crosses it leaves the model.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenEdge {
    /// Name, e.g. "Fram Strait".
    pub name: String,
    /// End points in the plane, m.
    pub a: [f64; 2],
    /// End points in the plane, m.
    pub b: [f64; 2],
}

/// The basin: the domain polygon the cells must stay in, the land, and the fixed coastal points.
#[derive(Debug, Clone, Default)]
pub struct Basin {
    /// Closed polygon of the domain boundary (empty = unbounded), m. Last vertex ≠ first.
    pub polygon: Vec<[f64; 2]>,
    /// Land rings in the plane (even–odd rule), m; empty when the domain polygon is the coast.
    pub land: Vec<Vec<[f64; 2]>>,
    /// Bounding boxes [xmin, xmax, ymin, ymax] of the land rings.
    pub land_bbox: Vec<[f64; 4]>,
    /// Coastal point x, m.
    pub coast_x: Vec<f64>,
    /// Coastal point y, m.
    pub coast_y: Vec<f64>,
    /// For the polyline coastal distance: index of the next point along the same coast line,
    /// or `u32::MAX` at a line's end.
    pub coast_next: Vec<u32>,
    /// Unit normal at each coastal point, pointing into the ocean.
    pub coast_normal: Vec<[f64; 2]>,
    /// Open boundaries.
    pub open: Vec<OpenEdge>,
    /// Coast lines in the plane (for pictures), m.
    pub coastline: Vec<Vec<[f64; 2]>>,
}

impl Basin {
    /// Build the basin of a box `[domain]` section (region domains are built by
    /// [`domain::build_region`]).
    pub fn from_section(d: &DomainConfig) -> Basin {
        match d.kind {
            DomainKind::None | DomainKind::Region => Basin::default(),
            DomainKind::Box => {
                let polygon = vec![
                    [d.xmin_m, d.ymin_m],
                    [d.xmax_m, d.ymin_m],
                    [d.xmax_m, d.ymax_m],
                    [d.xmin_m, d.ymax_m],
                ];
                Basin::closed_polygon(polygon, d.coast_spacing_m.expect("resolved"))
            }
        }
    }

    /// A basin closed by the polygon, lined with coastal points at about `spacing` along every
    /// edge, vertices included.
    pub fn closed_polygon(polygon: Vec<[f64; 2]>, spacing: f64) -> Basin {
        let mut b = Basin {
            polygon: polygon.clone(),
            ..Default::default()
        };
        let n = polygon.len();
        for i in 0..n {
            let p = polygon[i];
            let q = polygon[(i + 1) % n];
            let len = (q[0] - p[0]).hypot(q[1] - p[1]);
            let k = (len / spacing).round().max(1.0) as usize;
            for j in 0..k {
                let s = j as f64 / k as f64;
                b.coast_x.push(p[0] + s * (q[0] - p[0]));
                b.coast_y.push(p[1] + s * (q[1] - p[1]));
            }
        }
        let m = b.coast_x.len() as u32;
        b.coast_next = (0..m).map(|i| (i + 1) % m).collect();
        b.coastline = vec![polygon.iter().chain(polygon.first()).copied().collect()];
        b.set_normals(spacing);
        b
    }

    /// Number of coastal points.
    pub fn n_coast(&self) -> usize {
        self.coast_x.len()
    }

    /// Whether (x, y) lies inside the domain polygon (always true when unbounded).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.polygon.is_empty() || in_ring(&self.polygon, x, y)
    }

    /// Whether (x, y) is on land.
    ///
    /// The point is nudged by a fraction of a millimetre first: lattice points can sit exactly on
    /// an edge two land rings share (the antimeridian cut of a polygon lies on the plane's
    /// x = −y diagonal), where the even–odd rule would count both rings or neither.
    pub fn is_land(&self, x: f64, y: f64) -> bool {
        let (x, y) = (x + 3.14159e-4, y + 2.71828e-4);
        let mut inside = false;
        for (r, b) in self.land.iter().zip(&self.land_bbox) {
            if x >= b[0] && x <= b[1] && y >= b[2] && y <= b[3] && in_ring(r, x, y) {
                inside = !inside;
            }
        }
        inside
    }

    /// Whether (x, y) is behind the coast: on land, or outside a domain polygon that has no open
    /// boundaries (a closed box). Outside a region with open boundaries is not "behind the
    /// coast": ice there has left through an open boundary and is removed as export.
    pub fn is_behind_wall(&self, x: f64, y: f64) -> bool {
        self.is_land(x, y) || (self.open.is_empty() && !self.contains(x, y))
    }

    /// Whether (x, y) is open ocean of the domain: inside the polygon and not on land.
    pub fn is_ocean(&self, x: f64, y: f64) -> bool {
        self.contains(x, y) && !self.is_land(x, y)
    }

    /// The coastal points as (x, y), m.
    pub fn coast_points(&self) -> Vec<[f64; 2]> {
        self.coast_x
            .iter()
            .zip(&self.coast_y)
            .map(|(&x, &y)| [x, y])
            .collect()
    }

    /// The previous point along each coastal point's line (`u32::MAX`: none), the inverse of
    /// `coast_next`.
    pub fn coast_prev(&self) -> Vec<u32> {
        let mut prev = vec![u32::MAX; self.n_coast()];
        for (i, &nx) in self.coast_next.iter().enumerate() {
            if nx != u32::MAX {
                prev[nx as usize] = i as u32;
            }
        }
        prev
    }

    /// Compute the ocean-pointing unit normal of every coastal point from the directions to its
    /// neighbours along the coast, choosing the side that is ocean a short step away.
    pub fn set_normals(&mut self, spacing: f64) {
        let n = self.n_coast();
        let prev = self.coast_prev();
        let p = |i: u32| [self.coast_x[i as usize], self.coast_y[i as usize]];
        let mut normals = Vec::with_capacity(n);
        for (i, &pv) in prev.iter().enumerate() {
            let here = p(i as u32);
            let a = if pv != u32::MAX { p(pv) } else { here };
            let b = if self.coast_next[i] != u32::MAX {
                p(self.coast_next[i])
            } else {
                here
            };
            let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
            let t = tx.hypot(ty);
            // how many of five steps of `step` from here along `c` land in the ocean
            let score = |c: &[f64; 2], step: f64| {
                (1..=5)
                    .filter(|k| {
                        let s = *k as f64 * step;
                        self.is_ocean(here[0] + s * c[0], here[1] + s * c[1])
                    })
                    .count()
            };
            let best = if t == 0.0 {
                // an isolated point: the direction, of eight, with the most ocean
                (0..8)
                    .map(|k| {
                        let a = k as f64 * std::f64::consts::FRAC_PI_4;
                        [a.cos(), a.sin()]
                    })
                    .max_by_key(|c| score(c, 0.5 * spacing))
                    .expect("eight directions")
            } else {
                let cand = [[-ty / t, tx / t], [ty / t, -tx / t]];
                let step = 0.2 * spacing;
                let ocean =
                    cand.map(|c| self.is_ocean(here[0] + step * c[0], here[1] + step * c[1]));
                match ocean {
                    [true, false] => cand[0],
                    [false, true] => cand[1],
                    // both or neither (a thin spit, or a point off the domain): the side with
                    // more ocean further out
                    _ if score(&cand[0], spacing) >= score(&cand[1], spacing) => cand[0],
                    _ => cand[1],
                }
            };
            normals.push(best);
        }
        self.coast_normal = normals;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_basin_points_and_inside() {
        let b = Basin::closed_polygon(
            vec![[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]],
            25.0,
        );
        assert_eq!(b.n_coast(), 16);
        assert!(b.contains(50.0, 50.0));
        assert!(!b.contains(150.0, 50.0));
        assert!(!b.contains(50.0, -1.0));
        // normals point into the box
        let k = (0..b.n_coast())
            .find(|&i| b.coast_x[i] == 50.0 && b.coast_y[i] == 0.0)
            .unwrap();
        assert_eq!(b.coast_normal[k], [0.0, 1.0]);
        let k = (0..b.n_coast())
            .find(|&i| b.coast_x[i] == 100.0 && b.coast_y[i] == 50.0)
            .unwrap();
        assert!((b.coast_normal[k][0] + 1.0).abs() < 1e-12);
    }
}
