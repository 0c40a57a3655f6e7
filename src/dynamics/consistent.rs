//! The consistent scheme (`sph.scheme = "consistent"`, docs/model.md §13): the cells and the
//! boundary particles on land form one particle set for [`ConsistentOperator`]; every particle
//! gets the viscous-plastic stress of its own strain rate, and each cell the operator's exact
//! negative adjoint of those stresses as its force, so the stress conserves momentum and only
//! dissipates. The same strain rates give the divergence of continuity.
//!
//! The boundary particles sit on a square lattice of spacing Δx/2 on land, to a depth of the
//! kernel's support plus one spacing behind the coast; each carries the Shepard mean of the h
//! and A of the cells within its support, and a velocity set by [`WallKind`]: zero (no-slip) or
//! the tangential part of the cells' Shepard mean velocity there (free-slip). Either is linear
//! in the cells' velocities, and the force on a cell includes the chain rule through it, so the
//! stress power identity Σ_cells u·f = −Σ_all V σ:ε̇ holds for the whole set.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::cells::Cells;
use crate::geo::Basin;
use crate::rheology::{Rheology, StrainRate};
use crate::sph::{ConsistentOperator, Kernel, NearestPoint, SymTensor, WallKind, Wendland};

/// The consistent scheme's fixed parts: kernel, wall rule and boundary particles.
pub struct Consistent {
    kernel: Wendland,
    wall: WallKind,
    /// Boundary particle positions, m.
    bx: Vec<f64>,
    by: Vec<f64>,
    /// The ocean-pointing unit normal of the coast nearest each boundary particle.
    normal: Vec<[f64; 2]>,
    /// Volume (area) of a boundary particle, m².
    bvol: f64,
    tree: Option<ImmutableKdTree<f64, 2>>,
}

/// The boundary particles in reach of the cells over one full step (indices, ascending).
#[derive(Debug, Clone, Default)]
pub struct Frame {
    active: Vec<u32>,
}

/// The strain rates of the cells, the stress force on them and the stress power of one
/// evaluation.
#[derive(Debug, Clone, Default)]
pub struct Evaluated {
    /// ε̇ per cell, 1/s.
    pub strain: Vec<SymTensor>,
    /// The stress force per cell, N (divide by the cell area for N/m²); empty when only the
    /// strain rates were asked for.
    pub force: Vec<[f64; 2]>,
    /// Σ V σ:ε̇ over all particles, W (≥ 0 for a dissipative law): the rate of rheological
    /// dissipation; 0 when only the strain rates were asked for.
    pub dissipation_w: f64,
}

impl Consistent {
    /// The scheme for a basin: Wendland support `support` (m), lattice origin (`x0`, `y0`) of
    /// the cells (m) and their spacing `dx` (m), wall rule `wall`.
    pub fn new(support: f64, wall: WallKind, basin: &Basin, origin: [f64; 2], dx: f64) -> Self {
        let b = 0.5 * dx;
        let (bx, by, normal) = boundary_lattice(basin, origin, dx, b, support + b);
        let tree = (!bx.is_empty()).then(|| {
            let e: Vec<[f64; 2]> = bx.iter().zip(&by).map(|(&x, &y)| [x, y]).collect();
            ImmutableKdTree::new_from_slice(&e).expect("fewer than 2^32 points")
        });
        Consistent {
            kernel: Wendland::new(support),
            wall,
            bx,
            by,
            normal,
            bvol: b * b,
            tree,
        }
    }

    /// Number of boundary particles.
    pub fn n_boundary(&self) -> usize {
        self.bx.len()
    }

    /// Boundary particle positions, m.
    pub fn boundary(&self) -> (&[f64], &[f64]) {
        (&self.bx, &self.by)
    }

    /// The kernel's support radius, m.
    pub fn support(&self) -> f64 {
        self.kernel.support()
    }

    /// The boundary particles within 2.5 supports of a cell at (`x`, `y`): those whose strain
    /// rate or correction a cell can feel while it moves up to half a support in the step.
    pub fn frame(&self, x: &[f64], y: &[f64]) -> Frame {
        let Some(tree) = &self.tree else {
            return Frame::default();
        };
        let r = 2.5 * self.kernel.support();
        let mut on = vec![false; self.bx.len()];
        let found: Vec<Vec<u32>> = x
            .par_iter()
            .zip(y)
            .map(|(&x, &y)| {
                tree.query(&[x, y])
                    .within::<SquaredEuclidean<f64>>(r * r)
                    .execute()
                    .into_iter()
                    .map(|n| n.item as u32)
                    .collect()
            })
            .collect();
        for k in found.into_iter().flatten() {
            on[k as usize] = true;
        }
        Frame {
            active: (0..on.len() as u32).filter(|&k| on[k as usize]).collect(),
        }
    }

    /// The strain rates of the cells at positions and velocities `state` (x, y, u, v per cell)
    /// with the h, A and areas of `cells`, and, with `force`, the stress force of `rheology`
    /// on each cell. `drift` (empty, or one per cell) is added to the cells' velocities in the
    /// strain rates only (the assimilation's drift correction moves the cells too).
    pub fn evaluate(
        &self,
        frame: &Frame,
        rheology: &dyn Rheology,
        cells: &Cells,
        state: &[f64],
        drift: &[[f64; 2]],
        force: bool,
    ) -> Evaluated {
        let n = cells.len();
        let nb = frame.active.len();
        let mut x = Vec::with_capacity(n + nb);
        let mut y = Vec::with_capacity(n + nb);
        let mut u = Vec::with_capacity(n + nb);
        let mut v = Vec::with_capacity(n + nb);
        for i in 0..n {
            let d = drift.get(i).copied().unwrap_or([0.0; 2]);
            x.push(state[4 * i]);
            y.push(state[4 * i + 1]);
            u.push(state[4 * i + 2] + d[0]);
            v.push(state[4 * i + 3] + d[1]);
        }
        for &k in &frame.active {
            x.push(self.bx[k as usize]);
            y.push(self.by[k as usize]);
        }
        let mut vol = cells.area.clone();
        vol.resize(n + nb, self.bvol);
        let op = ConsistentOperator::new(&self.kernel, self.kernel.support(), &x, &y, &vol);
        // each boundary particle's Shepard weights sum, its h, A and mean cell velocity
        let kern = &self.kernel;
        let mean: Vec<[f64; 5]> = (n..n + nb)
            .into_par_iter()
            .map(|p| {
                let mut s = [0.0; 5];
                for &j in op.neighbours(p) {
                    let j = j as usize;
                    if j >= n {
                        break; // ascending: the rest are boundary particles
                    }
                    let (dx, dy) = (x[p] - x[j], y[p] - y[j]);
                    let w = vol[j] * kern.w(dx * dx + dy * dy);
                    s[0] += w;
                    s[1] += w * cells.h[j];
                    s[2] += w * cells.conc[j];
                    s[3] += w * u[j];
                    s[4] += w * v[j];
                }
                s
            })
            .collect();
        let mut h = cells.h.clone();
        let mut a = cells.conc.clone();
        for (q, s) in mean.iter().enumerate() {
            let (hq, aq, uq, vq) = if s[0] > 0.0 {
                (s[1] / s[0], s[2] / s[0], s[3] / s[0], s[4] / s[0])
            } else {
                (0.0, 0.0, 0.0, 0.0)
            };
            h.push(hq);
            a.push(aq);
            match self.wall {
                WallKind::NoSlip => {
                    u.push(0.0);
                    v.push(0.0);
                }
                WallKind::FreeSlip => {
                    let t = self.tangent(frame.active[q]);
                    let ut = uq * t[0] + vq * t[1];
                    u.push(ut * t[0]);
                    v.push(ut * t[1]);
                }
            }
        }
        let strain = op.strain_rates(&u, &v);
        if !force {
            return Evaluated {
                strain: strain[..n].to_vec(),
                ..Default::default()
            };
        }
        let stress: Vec<SymTensor> = strain
            .par_iter()
            .zip(h.par_iter().zip(&a))
            .map(|(e, (&h, &a))| {
                let s = rheology.stress(
                    StrainRate {
                        xx: e.xx,
                        yy: e.yy,
                        xy: e.xy,
                    },
                    h,
                    a.clamp(0.0, 1.0),
                );
                SymTensor {
                    xx: s.xx,
                    yy: s.yy,
                    xy: s.xy,
                }
            })
            .collect();
        let dissipation_w = stress
            .iter()
            .zip(&strain)
            .zip(&vol)
            .map(|((s, e), v)| v * s.ddot(*e))
            .sum::<f64>();
        let mut f = op.forces(&stress);
        if self.wall == WallKind::FreeSlip && nb > 0 {
            // the chain rule through u_b = T_b Σ_k w_bk u_k / Σ_k w_bk
            let extra: Vec<[f64; 2]> = (0..n)
                .into_par_iter()
                .map(|k| {
                    let mut g = [0.0; 2];
                    for &p in op.neighbours(k) {
                        let p = p as usize;
                        if p < n {
                            continue;
                        }
                        let q = p - n;
                        let (dx, dy) = (x[p] - x[k], y[p] - y[k]);
                        let w = vol[k] * kern.w(dx * dx + dy * dy) / mean[q][0];
                        let t = self.tangent(frame.active[q]);
                        let ft = f[p][0] * t[0] + f[p][1] * t[1];
                        g[0] += w * ft * t[0];
                        g[1] += w * ft * t[1];
                    }
                    g
                })
                .collect();
            for (fk, g) in f.iter_mut().zip(extra) {
                fk[0] += g[0];
                fk[1] += g[1];
            }
        }
        f.truncate(n);
        Evaluated {
            strain: strain[..n].to_vec(),
            force: f,
            dissipation_w,
        }
    }

    /// The unit tangent of the coast at boundary particle `k`.
    fn tangent(&self, k: u32) -> [f64; 2] {
        let n = self.normal[k as usize];
        [-n[1], n[0]]
    }
}

/// The boundary particles of a basin: the nodes of the square lattice of spacing `b`, offset
/// half a spacing from the cells' lattice (origin `origin`, spacing `dx`) so a straight coast
/// through cell edges falls midway between nodes, that lie behind the coast
/// ([`Basin::is_behind_wall`]) within `depth` of a coastal point; with the normal of that
/// nearest coastal point. Positions are in lattice order (rows of y, then x), so the set does
/// not depend on the coast's point order.
fn boundary_lattice(
    basin: &Basin,
    origin: [f64; 2],
    dx: f64,
    b: f64,
    depth: f64,
) -> (Vec<f64>, Vec<f64>, Vec<[f64; 2]>) {
    let nc = basin.n_coast();
    if nc == 0 {
        return (vec![], vec![], vec![]);
    }
    let coast: Vec<[f64; 2]> = basin
        .coast_x
        .iter()
        .zip(&basin.coast_y)
        .map(|(&x, &y)| [x, y])
        .collect();
    let nearest = NearestPoint::new(&basin.coast_x, &basin.coast_y);
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for c in &coast {
        for d in 0..2 {
            lo[d] = lo[d].min(c[d] - depth);
            hi[d] = hi[d].max(c[d] + depth);
        }
    }
    // nodes at origin − dx/2 + (i + ½) b
    let base = [
        origin[0] - 0.5 * dx + 0.5 * b,
        origin[1] - 0.5 * dx + 0.5 * b,
    ];
    let range = |d: usize| {
        let i0 = ((lo[d] - base[d]) / b).floor() as i64;
        let i1 = ((hi[d] - base[d]) / b).ceil() as i64;
        i0..=i1
    };
    let rows: Vec<i64> = range(1).collect();
    let nodes: Vec<Vec<([f64; 2], [f64; 2])>> = rows
        .par_iter()
        .map(|&j| {
            let yj = base[1] + j as f64 * b;
            range(0)
                .filter_map(|i| {
                    let xi = base[0] + i as f64 * b;
                    let (k, r2) = nearest.nearest(xi, yj)?;
                    if r2 > depth * depth || !basin.is_behind_wall(xi, yj) {
                        return None;
                    }
                    Some(([xi, yj], basin.coast_normal[k]))
                })
                .collect()
        })
        .collect();
    let mut x = vec![];
    let mut y = vec![];
    let mut normal = vec![];
    for (p, n) in nodes.into_iter().flatten() {
        x.push(p[0]);
        y.push(p[1]);
        normal.push(n);
    }
    (x, y, normal)
}
