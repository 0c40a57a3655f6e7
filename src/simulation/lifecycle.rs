//! The cell lifecycle of a full step (docs/model.md §9): export through open boundaries,
//! removal of ice-free cells, merging of close pairs, creation in freezing open water, and the
//! Voronoi area reset.

use super::{Export, Simulation};
use crate::sph::Gaussian;

impl Simulation {
    /// Remove the cells that have left the domain polygon, booking their ice as export through
    /// the nearest open boundary (docs/model.md §9). Neighbour lists are rebuilt when any cell goes.
    pub fn remove_exported(&mut self) {
        let basin = &self.dynamics.basin;
        if basin.polygon.is_empty() {
            return;
        }
        let c = &self.cells;
        let keep: Vec<bool> = (0..c.len())
            .map(|i| basin.contains(c.x[i], c.y[i]))
            .collect();
        if keep.iter().all(|&k| k) {
            return;
        }
        for i in (0..c.len()).filter(|&i| !keep[i]) {
            let (x, y) = (c.x[i], c.y[i]);
            let dist = |o: &crate::geo::OpenEdge| {
                let (ex, ey) = (o.b[0] - o.a[0], o.b[1] - o.a[1]);
                let s =
                    (((x - o.a[0]) * ex + (y - o.a[1]) * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
                (x - o.a[0] - s * ex).hypot(y - o.a[1] - s * ey)
            };
            let name = basin
                .open
                .iter()
                .min_by(|a, b| dist(a).total_cmp(&dist(b)))
                .map_or("closed boundary (lost)".to_string(), |o| o.name.clone());
            let e = match self.export.iter_mut().position(|e| e.name == name) {
                Some(k) => &mut self.export[k],
                None => {
                    self.export.push(Export {
                        name,
                        cells: 0,
                        ice_area_m2: 0.0,
                        volume_m3: 0.0,
                    });
                    self.export.last_mut().expect("just pushed")
                }
            };
            e.cells += 1;
            e.ice_area_m2 += c.area[i] * c.conc[i];
            e.volume_m3 += c.area[i] * c.h[i];
        }
        self.drop_cells(&keep);
    }

    /// Remove the cells that have lost their ice: h ≤ `cells.remove_h_m` or A ≤
    /// `cells.remove_a` (docs/model.md §9). What ice they still held is booked in `melted`.
    pub fn remove_ice_free(&mut self) {
        let (hm, am) = (self.cfg.cells.remove_h_m, self.cfg.cells.remove_a);
        let c = &self.cells;
        let keep: Vec<bool> = (0..c.len())
            .map(|i| c.h[i] > hm && c.conc[i] > am)
            .collect();
        if keep.iter().all(|&k| k) {
            return;
        }
        for i in (0..c.len()).filter(|&i| !keep[i]) {
            self.melted.cells += 1;
            self.melted.ice_area_m2 += c.area[i] * c.conc[i];
            self.melted.volume_m3 += c.area[i] * c.h[i];
        }
        self.drop_cells(&keep);
    }

    /// Merge the pairs of cells closer than `domain.merge_distance_m` (docs/model.md §9,
    /// [`crate::cells::merge_close`]), when `cells.merge` is on.
    pub fn merge_close(&mut self) {
        if !self.cfg.cells.merge {
            return;
        }
        let dist = self.cfg.domain.merge_distance_m.expect("resolved");
        let (merged, keep) =
            crate::cells::merge_close(&mut self.cells, dist, self.cfg.cells.merge_rule);
        if !merged.is_empty() {
            self.merges += merged.len();
            self.drop_cells(&keep);
        }
    }

    /// Make new cells (docs/model.md §9) where open water freezes: at the initial lattice sites farther
    /// than `cells.create_distance_m` from every cell and coastal point, when the
    /// thermodynamics' open-water growth f(0) is positive. A new cell has h = `cells.h_new_m`,
    /// A = `cells.a_new`, area Δx², and the Shepard SPH velocity of the cells around it.
    pub fn create_cells(&mut self) {
        if !self.cfg.cells.create {
            return;
        }
        let Some(f0) = self.dynamics.thermo.open_water_growth(self.t) else {
            return;
        };
        if f0 <= 0.0 || self.sites.is_empty() {
            return;
        }
        let dist = self.cfg.cells.create_distance_m.expect("resolved");
        let basin = &self.dynamics.basin;
        let (mut gx, mut gy) = (self.cells.x.clone(), self.cells.y.clone());
        gx.extend_from_slice(&basin.coast_x);
        gy.extend_from_slice(&basin.coast_y);
        let near = crate::sph::NearestPoint::new(&gx, &gy);
        let new: Vec<[f64; 2]> = self
            .sites
            .iter()
            .filter(|p| {
                near.nearest(p[0], p[1])
                    .is_none_or(|(_, r2)| r2 > dist * dist)
            })
            .copied()
            .collect();
        if new.is_empty() {
            return;
        }
        let made = self.created.cells;
        let l = self.cfg.sph.length_scale_m.expect("resolved");
        let kern = Gaussian::new(self.cfg.sph.kernel, l);
        let dx = self.cfg.grid.dx_m;
        let (h, a) = (self.cfg.cells.h_new_m, self.cfg.cells.a_new);
        let max_density = self.cfg.cells.create_max_density;
        let coast_a = self.cfg.domain.coast_area_m2.expect("resolved");
        let kw = |p: [f64; 2], x: f64, y: f64| {
            let r2 = (x - p[0]).powi(2) + (y - p[1]).powi(2);
            (r2 < 9.0 * l * l).then(|| crate::sph::Kernel::w(&kern, r2))
        };
        // the SPH number density of cells (each counted as Δx²) and coastal points (as their
        // area) at each site, before any new cell: about 1 on the initial lattice, so a gap in
        // a pack of the initial density scores high and a cleared or thinned region low
        let c = &self.cells;
        let density = |p: [f64; 2]| {
            let cells: f64 = (0..c.len())
                .filter_map(|j| kw(p, c.x[j], c.y[j]).map(|w| dx * dx * w))
                .sum();
            let coast: f64 = (basin.coast_x.iter().zip(&basin.coast_y))
                .filter_map(|(&x, &y)| kw(p, x, y).map(|w| coast_a * w))
                .sum();
            cells + coast
        };
        let new: Vec<[f64; 2]> = new
            .into_iter()
            .filter(|&p| density(p) <= max_density)
            .collect();
        for p in new {
            // Shepard-normalised SPH velocity of the cells within 3L
            let c = &self.cells;
            let (mut su, mut sv, mut sw) = (0.0, 0.0, 0.0);
            for j in 0..c.len() {
                if let Some(w) = kw(p, c.x[j], c.y[j]) {
                    let w = c.area[j] * w;
                    (su, sv, sw) = (su + w * c.u[j], sv + w * c.v[j], sw + w);
                }
            }
            let (u, v) = if sw > 0.0 {
                (su / sw, sv / sw)
            } else {
                (0.0, 0.0)
            };
            self.cells.push(crate::cells::NewCell {
                x: p[0],
                y: p[1],
                u,
                v,
                conc: a,
                h,
                area: dx * dx,
            });
            let last = self.cells.len() - 1;
            self.cells.origin[last] = crate::cells::Origin {
                time_s: self.t,
                xy: p,
                mix: crate::cells::tag(&self.regions, p[0], p[1]),
            };
            self.created.cells += 1;
            self.created.ice_area_m2 += dx * dx * a;
            self.created.volume_m3 += dx * dx * h;
        }
        if self.created.cells > made {
            self.rebuild_neighbours();
        }
    }

    /// Voronoi areas of all generators, the cells then the coastal points (docs/model.md §8.5): each
    /// polygon clipped to the domain polygon and capped at 2Δx².
    pub fn voronoi_areas(&self) -> Vec<f64> {
        let b = &self.dynamics.basin;
        let mut pts: Vec<[f64; 2]> = (0..self.cells.len())
            .map(|i| [self.cells.x[i], self.cells.y[i]])
            .collect();
        pts.extend((0..b.n_coast()).map(|k| [b.coast_x[k], b.coast_y[k]]));
        let dx = self.cfg.grid.dx_m;
        crate::cells::voronoi::voronoi_areas(&pts, &b.polygon, 2.0 * dx * dx)
    }

    /// Reset the cell areas to their Voronoi areas when `cells.areas` asks for it, rescaling h
    /// and A for `voronoi-conserving`.
    pub fn reset_areas(&mut self) {
        use crate::config::AreaUpdate;
        let mode = self.cfg.cells.areas;
        if mode == AreaUpdate::Divergence || self.cells.is_empty() {
            return;
        }
        let areas = self.voronoi_areas();
        let c = &mut self.cells;
        for (i, &a) in areas.iter().take(c.len()).enumerate() {
            if a <= 0.0 {
                continue;
            }
            if mode == AreaUpdate::VoronoiConserving {
                let r = c.area[i] / a;
                c.h[i] *= r;
                c.conc[i] = (c.conc[i] * r).min(1.0);
            }
            c.area[i] = a;
        }
    }

    /// Drop the cells with `keep[i]` false and rebuild the neighbour lists.
    pub(super) fn drop_cells(&mut self, keep: &[bool]) {
        self.cells.retain(keep);
        self.rebuild_neighbours();
    }

    /// Number of cells on land (they crossed the coastline; should stay 0).
    pub fn cells_on_land(&self) -> usize {
        let c = &self.cells;
        (0..c.len())
            .filter(|&i| self.dynamics.basin.is_land(c.x[i], c.y[i]))
            .count()
    }

    /// Number of cells outside the domain polygon.
    pub fn cells_outside(&self) -> usize {
        let c = &self.cells;
        (0..c.len())
            .filter(|&i| !self.dynamics.basin.contains(c.x[i], c.y[i]))
            .count()
    }
}
