//! The ice cells: their state (position, velocity, compactness, mean thickness, area, id) as
//! structure-of-arrays, and the bookkeeping of the cell lifecycle (creation ids; removal, merging
//! and creation rules arrive with the thermodynamics).

mod options;
pub mod voronoi;

pub use options::{AreaUpdate, CellsConfig, MergeRule};

/// All moving ice cells.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Cells {
    /// Stable cell ids.
    pub id: Vec<u64>,
    /// x, m (model plane).
    pub x: Vec<f64>,
    /// y, m.
    pub y: Vec<f64>,
    /// Velocity x component, m/s.
    pub u: Vec<f64>,
    /// Velocity y component, m/s.
    pub v: Vec<f64>,
    /// Compactness A, 0–1.
    pub conc: Vec<f64>,
    /// Mean thickness h (volume per unit cell area), m.
    pub h: Vec<f64>,
    /// Cell area a, m².
    pub area: Vec<f64>,
    /// Where each cell's ice came from (source-region tracing).
    pub origin: Vec<Origin>,
    /// The id the next new cell gets.
    pub next_id: u64,
}

/// The origin of a cell's ice: when and where the cell was made, and the area fractions of its
/// ice by source region (the configured regions in order, then "elsewhere"; empty when no
/// regions are configured).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Origin {
    /// Creation time, s since the run start.
    pub time_s: f64,
    /// Creation position, m.
    pub xy: [f64; 2],
    /// Area fractions by region, summing to 1.
    pub mix: Vec<f64>,
}

/// Merge every pair of cells closer than `dist`, closest pairs first, each cell at most once
/// (docs/model.md §9). The merged cell keeps the id and origin time/position of the partner with more
/// ice volume, and takes the ice-area-weighted origin mix. Returns the (kept, gone) id pairs
/// and the keep flags; the caller drops the gone cells ([`Cells::retain`]).
pub fn merge_close(cells: &mut Cells, dist: f64, rule: MergeRule) -> (Vec<(u64, u64)>, Vec<bool>) {
    let n = cells.len();
    let mut pairs: Vec<(f64, usize, usize)> = vec![];
    // a uniform grid of buckets of size `dist` keeps this O(n)
    let mut buckets: std::collections::HashMap<(i64, i64), Vec<usize>> =
        std::collections::HashMap::new();
    let key = |x: f64, y: f64| ((x / dist).floor() as i64, (y / dist).floor() as i64);
    for i in 0..n {
        buckets
            .entry(key(cells.x[i], cells.y[i]))
            .or_default()
            .push(i);
    }
    for i in 0..n {
        let (bx, by) = key(cells.x[i], cells.y[i]);
        for dx in -1..=1 {
            for dy in -1..=1 {
                if let Some(b) = buckets.get(&(bx + dx, by + dy)) {
                    for &j in b {
                        if j > i {
                            let r = (cells.x[i] - cells.x[j]).hypot(cells.y[i] - cells.y[j]);
                            if r < dist {
                                pairs.push((r, i, j));
                            }
                        }
                    }
                }
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut used = vec![false; n];
    let mut keep = vec![true; n];
    let mut merged = vec![];
    for (_, i, j) in pairs {
        if used[i] || used[j] {
            continue;
        }
        used[i] = true;
        used[j] = true;
        // the survivor is the partner with more ice volume (ties: the lower index)
        let (k, g) = if cells.area[j] * cells.h[j] > cells.area[i] * cells.h[i] {
            (j, i)
        } else {
            (i, j)
        };
        let (ak, ag) = (cells.area[k], cells.area[g]);
        let a = ak + ag;
        let (vk, vg) = (ak * cells.h[k], ag * cells.h[g]);
        let avg = |p: f64, q: f64, wp: f64, wq: f64| {
            if wp + wq > 0.0 {
                (wp * p + wq * q) / (wp + wq)
            } else {
                0.5 * (p + q)
            }
        };
        let mix = merge_mix(
            (&cells.origin[k].mix, ak * cells.conc[k]),
            (&cells.origin[g].mix, ag * cells.conc[g]),
        );
        match rule {
            MergeRule::Conserving => {
                cells.x[k] = avg(cells.x[k], cells.x[g], ak, ag);
                cells.y[k] = avg(cells.y[k], cells.y[g], ak, ag);
                cells.u[k] = avg(cells.u[k], cells.u[g], vk, vg);
                cells.v[k] = avg(cells.v[k], cells.v[g], vk, vg);
                cells.h[k] = (vk + vg) / a;
                cells.conc[k] = (ak * cells.conc[k] + ag * cells.conc[g]) / a;
            }
            MergeRule::Mean => {
                for f in [
                    &mut cells.x,
                    &mut cells.y,
                    &mut cells.u,
                    &mut cells.v,
                    &mut cells.h,
                    &mut cells.conc,
                ] {
                    f[k] = 0.5 * (f[k] + f[g]);
                }
            }
        }
        cells.conc[k] = cells.conc[k].clamp(0.0, 1.0);
        cells.area[k] = a;
        cells.origin[k].mix = mix;
        keep[g] = false;
        merged.push((cells.id[k], cells.id[g]));
    }
    (merged, keep)
}

/// The origin mix of two cells merged: their region fractions weighted by ice area a·A.
pub fn merge_mix(a: (&[f64], f64), b: (&[f64], f64)) -> Vec<f64> {
    let (wa, wb) = (a.1.max(0.0), b.1.max(0.0));
    let total = wa + wb;
    a.0.iter()
        .zip(b.0)
        .map(|(x, y)| {
            if total > 0.0 {
                (wa * x + wb * y) / total
            } else {
                0.5 * (x + y)
            }
        })
        .collect()
}

/// The one-hot mix of a cell made at plane point (x, y) among `regions` (plane polygons);
/// the first region containing it wins, else "elsewhere". Empty without regions.
pub fn tag(regions: &[Vec<[f64; 2]>], x: f64, y: f64) -> Vec<f64> {
    if regions.is_empty() {
        return vec![];
    }
    let mut mix = vec![0.0; regions.len() + 1];
    let k = regions
        .iter()
        .position(|r| crate::base::ring::in_ring(r, x, y))
        .unwrap_or(regions.len());
    mix[k] = 1.0;
    mix
}

/// Initial values of one cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewCell {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Velocity, m/s.
    pub u: f64,
    /// Velocity, m/s.
    pub v: f64,
    /// Compactness.
    pub conc: f64,
    /// Mean thickness, m.
    pub h: f64,
    /// Area, m².
    pub area: f64,
}

impl Cells {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no cells.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Add a cell with a fresh id; returns the id.
    pub fn push(&mut self, c: NewCell) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        self.id.push(id);
        self.x.push(c.x);
        self.y.push(c.y);
        self.u.push(c.u);
        self.v.push(c.v);
        self.conc.push(c.conc);
        self.h.push(c.h);
        self.area.push(c.area);
        self.origin.push(Origin {
            time_s: 0.0,
            xy: [c.x, c.y],
            mix: vec![],
        });
        id
    }

    /// Total ice volume Σ a·h, m³.
    pub fn volume(&self) -> f64 {
        self.area.iter().zip(&self.h).map(|(a, h)| a * h).sum()
    }

    /// Total ice-covered area Σ a·A, m².
    pub fn ice_area(&self) -> f64 {
        self.area.iter().zip(&self.conc).map(|(a, c)| a * c).sum()
    }

    /// Keep the cells for which `keep[i]` is true, in order.
    pub fn retain(&mut self, keep: &[bool]) {
        fn filt(v: &mut Vec<f64>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| *k.next().expect("one flag per cell"));
        }
        let mut k = keep.iter();
        self.id.retain(|_| *k.next().expect("one flag per cell"));
        let mut k = keep.iter();
        self.origin
            .retain(|_| *k.next().expect("one flag per cell"));
        for v in [
            &mut self.x,
            &mut self.y,
            &mut self.u,
            &mut self.v,
            &mut self.conc,
            &mut self.h,
            &mut self.area,
        ] {
            filt(v, keep);
        }
    }

    /// Pack (x, y, u, v) of every cell into the integrator's state vector.
    pub fn pack(&self, y: &mut Vec<f64>) {
        y.clear();
        for i in 0..self.len() {
            y.extend_from_slice(&[self.x[i], self.y[i], self.u[i], self.v[i]]);
        }
    }

    /// Unpack (x, y, u, v) from the integrator's state vector.
    pub fn unpack(&mut self, y: &[f64]) {
        for i in 0..self.len() {
            self.x[i] = y[4 * i];
            self.y[i] = y[4 * i + 1];
            self.u[i] = y[4 * i + 2];
            self.v[i] = y[4 * i + 3];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_unique_and_pack_roundtrips() {
        let mut c = Cells::default();
        for k in 0..3 {
            c.push(NewCell {
                x: k as f64,
                y: 2.0 * k as f64,
                u: 0.1,
                v: -0.1,
                conc: 1.0,
                h: 2.0,
                area: 10.0,
            });
        }
        assert_eq!(c.id, vec![0, 1, 2]);
        assert_eq!(c.volume(), 60.0);
        let mut y = vec![];
        c.pack(&mut y);
        let mut d = c.clone();
        d.x = vec![0.0; 3];
        d.unpack(&y);
        assert_eq!(c, d);
    }

    #[test]
    fn a_merge_of_two_tags_is_the_ice_area_weighted_mix() {
        // 3 parts of Laptev ice (area·A = 3e10) with 1 part of Beaufort ice (1e10)
        let laptev = [1.0, 0.0, 0.0];
        let beaufort = [0.0, 1.0, 0.0];
        let m = merge_mix((&laptev, 3e10), (&beaufort, 1e10));
        assert_eq!(m, vec![0.75, 0.25, 0.0]);
        // merging again keeps the budget: 0.75·4 + 0·4 Laptev parts over 8
        let n = merge_mix((&m, 4e10), (&[0.0, 0.0, 1.0], 4e10));
        assert_eq!(n, vec![0.375, 0.125, 0.5]);
        assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }

    fn cell(x: f64, area: f64, h: f64, conc: f64, u: f64) -> NewCell {
        NewCell {
            x,
            y: 0.0,
            u,
            v: -u,
            conc,
            h,
            area,
        }
    }

    #[test]
    fn merging_conserves_area_volume_ice_area_and_momentum() {
        let mut c = Cells::default();
        // a close pair (30 km), a third cell 35 km from the second, a far one
        c.push(cell(0.0, 1e10, 2.0, 0.9, 0.1));
        c.push(cell(30e3, 0.6e10, 1.0, 0.5, -0.05));
        c.push(cell(65e3, 1e10, 3.0, 1.0, 0.2));
        c.push(cell(500e3, 1e10, 1.0, 1.0, 0.0));
        for (k, m) in [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]
            .iter()
            .enumerate()
        {
            c.origin[k].mix = m.to_vec();
        }
        let sums = |c: &Cells| {
            let mut s = [0.0; 6];
            for i in 0..c.len() {
                let (a, h) = (c.area[i], c.h[i]);
                s[0] += a;
                s[1] += a * h;
                s[2] += a * c.conc[i];
                s[3] += a * h * c.u[i];
                s[4] += a * h * c.v[i];
                s[5] += a * c.conc[i] * c.origin[i].mix[0];
            }
            s
        };
        let before = sums(&c);
        let (merged, keep) = merge_close(&mut c, 40e3, MergeRule::Conserving);
        c.retain(&keep);
        // the closest pair (0 and 1, 30 km) goes first; 2 is 35 km from 1 but 1 is taken
        assert_eq!(merged, vec![(0, 1)]);
        assert_eq!(c.len(), 3);
        let after = sums(&c);
        for (k, (a, b)) in before.iter().zip(&after).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                "budget {k}: {a} -> {b}"
            );
        }
        // area-weighted position
        assert!((c.x[0] - 0.6e10 * 30e3 / 1.6e10).abs() < 1e-6);
        // the mix is weighted by ice area a·A: 0.9e10 of region 0 against 0.3e10 of region 1
        assert!((c.origin[0].mix[0] - 0.75).abs() < 1e-12);
        // the survivors are now more than 40 km apart: nothing more merges
        assert!(
            merge_close(&mut c, 40e3, MergeRule::Conserving)
                .0
                .is_empty()
        );
    }

    #[test]
    fn the_literal_mean_merge_does_not_conserve_volume_of_unequal_cells() {
        let mut c = Cells::default();
        c.push(cell(0.0, 1e10, 2.0, 1.0, 0.0));
        c.push(cell(10e3, 0.5e10, 1.0, 1.0, 0.0));
        let v0 = c.volume();
        let (_, keep) = merge_close(&mut c, 40e3, MergeRule::Mean);
        c.retain(&keep);
        assert_eq!(c.h[0], 1.5);
        assert!((c.volume() - v0).abs() > 0.01 * v0);
    }

    #[test]
    fn tags_go_to_the_first_region_containing_the_cell() {
        let sq = |x0: f64| vec![[x0, 0.0], [x0 + 1.0, 0.0], [x0 + 1.0, 1.0], [x0, 1.0]];
        let regions = [sq(0.0), sq(0.5), sq(5.0)];
        assert_eq!(tag(&regions, 0.7, 0.5), vec![1.0, 0.0, 0.0, 0.0]);
        assert_eq!(tag(&regions, 1.2, 0.5), vec![0.0, 1.0, 0.0, 0.0]);
        assert_eq!(tag(&regions, 9.0, 0.5), vec![0.0, 0.0, 0.0, 1.0]);
        assert!(tag(&[], 0.0, 0.0).is_empty());
    }
}
