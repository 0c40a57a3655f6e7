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
use crate::rheology::{Rheology, StrainRate, Viscosities};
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
        let b = dx;
        let (bx, by, normal) = boundary_lattice(basin, origin, dx, b, support);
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

    /// The particle set of the cells at positions `state` (x, y, u, v per cell) with the h, A
    /// and areas of `cells`, and the boundary particles of `frame`.
    pub fn geometry(&self, frame: &Frame, cells: &Cells, state: &[f64]) -> Geometry {
        let n = cells.len();
        let nb = frame.active.len();
        let mut x = Vec::with_capacity(n + nb);
        let mut y = Vec::with_capacity(n + nb);
        for i in 0..n {
            x.push(state[4 * i]);
            y.push(state[4 * i + 1]);
        }
        let mut tangent = Vec::with_capacity(nb);
        for &k in &frame.active {
            x.push(self.bx[k as usize]);
            y.push(self.by[k as usize]);
            let nk = self.normal[k as usize];
            tangent.push([-nk[1], nk[0]]);
        }
        let mut vol = cells.area.clone();
        vol.resize(n + nb, self.bvol);
        let op = ConsistentOperator::new(&self.kernel, self.kernel.support(), &x, &y, &vol);
        // each boundary particle's Shepard weights over the cells in its support
        let kern = &self.kernel;
        let weights: Vec<Vec<(u32, f64)>> = (n..n + nb)
            .into_par_iter()
            .map(|p| {
                let mut w: Vec<(u32, f64)> = op
                    .neighbours(p)
                    .iter()
                    .take_while(|&&j| (j as usize) < n) // ascending: cells first
                    .map(|&j| {
                        let ju = j as usize;
                        let (dx, dy) = (x[p] - x[ju], y[p] - y[ju]);
                        (j, vol[ju] * kern.w(dx * dx + dy * dy))
                    })
                    .collect();
                let sum: f64 = w.iter().map(|e| e.1).sum();
                if sum > 0.0 {
                    for e in &mut w {
                        e.1 /= sum;
                    }
                } else {
                    w.clear();
                }
                w
            })
            .collect();
        let mut h = cells.h.clone();
        let mut a = cells.conc.clone();
        for w in &weights {
            h.push(w.iter().map(|&(j, w)| w * cells.h[j as usize]).sum());
            a.push(w.iter().map(|&(j, w)| w * cells.conc[j as usize]).sum());
        }
        Geometry {
            n,
            wall: self.wall,
            op,
            vol,
            h,
            a,
            weights,
            tangent,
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
        let g = self.geometry(frame, cells, state);
        let n = cells.len();
        let (mut u, mut v) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let d = drift.get(i).copied().unwrap_or([0.0; 2]);
            u.push(state[4 * i + 2] + d[0]);
            v.push(state[4 * i + 3] + d[1]);
        }
        let released = g.released(&u, &v);
        let strain = g.strain_rates_with(&u, &v, &released);
        if !force {
            return Evaluated {
                strain: strain[..n].to_vec(),
                ..Default::default()
            };
        }
        let stress = g.stresses(rheology, &strain);
        Evaluated {
            dissipation_w: g.dissipation(&stress, &strain),
            force: g.cell_forces(&stress, &released),
            strain: strain[..n].to_vec(),
        }
    }
}

/// The cells and boundary particles of one evaluation: the operator on their positions, and
/// what the boundary particles take from the cells (h, A, and the velocity by [`WallKind`]).
pub struct Geometry {
    /// Number of cells (the first particles).
    n: usize,
    wall: WallKind,
    op: ConsistentOperator,
    /// Volumes, h and A of all particles.
    vol: Vec<f64>,
    h: Vec<f64>,
    a: Vec<f64>,
    /// Per boundary particle, its normalised Shepard weights over the cells (empty: none).
    weights: Vec<Vec<(u32, f64)>>,
    /// Per boundary particle, the unit tangent of the coast.
    tangent: Vec<[f64; 2]>,
}

impl Geometry {
    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.n
    }

    /// The operator over cells and boundary particles.
    pub fn operator(&self) -> &ConsistentOperator {
        &self.op
    }

    /// Which boundary particles the ice is leaving at the cells' velocities (`u`, `v`): those
    /// whose Shepard mean cell velocity points away from the land. The wall holds ice that
    /// presses on it but has no tensile strength, so there it follows the ice's normal motion.
    pub fn released(&self, u: &[f64], v: &[f64]) -> Vec<bool> {
        self.weights
            .iter()
            .zip(&self.tangent)
            .map(|(w, t)| {
                let (su, sv) = mean(w, u, v);
                // the ocean-pointing normal is (t_y, −t_x)
                su * t[1] - sv * t[0] > 0.0
            })
            .collect()
    }

    /// Velocities of all particles from the cells' (`u`, `v`): the boundary particles' are
    /// Q_b ū_b, ū_b their Shepard mean cell velocity and Q_b = r n nᵀ (no-slip) or
    /// t tᵀ + r n nᵀ (free-slip), r = 1 where `released` (see [`Geometry::released`]), else 0:
    /// linear in the cells' velocities for a fixed `released`.
    pub fn velocities(&self, u: &[f64], v: &[f64], released: &[bool]) -> (Vec<f64>, Vec<f64>) {
        let (mut uu, mut vv) = (u.to_vec(), v.to_vec());
        for (q, w) in self.weights.iter().enumerate() {
            let m = mean(w, u, v);
            let b = self.wall_map(q, released[q], [m.0, m.1]);
            uu.push(b[0]);
            vv.push(b[1]);
        }
        (uu, vv)
    }

    /// Q_b x for boundary particle `q` (symmetric, see [`Geometry::velocities`]).
    fn wall_map(&self, q: usize, released: bool, x: [f64; 2]) -> [f64; 2] {
        let t = self.tangent[q];
        let nrm = [t[1], -t[0]];
        let mut out = [0.0; 2];
        if self.wall == WallKind::FreeSlip {
            let a = x[0] * t[0] + x[1] * t[1];
            out = [a * t[0], a * t[1]];
        }
        if released {
            let a = x[0] * nrm[0] + x[1] * nrm[1];
            out[0] += a * nrm[0];
            out[1] += a * nrm[1];
        }
        out
    }

    /// Strain rates of all particles for the cells' velocities (`u`, `v`), 1/s, with the
    /// boundary particles released where the ice leaves them at these velocities.
    pub fn strain_rates(&self, u: &[f64], v: &[f64]) -> Vec<SymTensor> {
        self.strain_rates_with(u, v, &self.released(u, v))
    }

    /// [`Geometry::strain_rates`] with a given release set.
    pub fn strain_rates_with(&self, u: &[f64], v: &[f64], released: &[bool]) -> Vec<SymTensor> {
        let (uu, vv) = self.velocities(u, v, released);
        self.op.strain_rates(&uu, &vv)
    }

    /// The stress of `rheology` at every particle's strain rate, h and A, N/m.
    pub fn stresses(&self, rheology: &dyn Rheology, strain: &[SymTensor]) -> Vec<SymTensor> {
        strain
            .par_iter()
            .zip(self.h.par_iter().zip(&self.a))
            .map(|(e, (&h, &a))| {
                let s = rheology.stress(strain_rate(e), h, a.clamp(0.0, 1.0));
                SymTensor {
                    xx: s.xx,
                    yy: s.yy,
                    xy: s.xy,
                }
            })
            .collect()
    }

    /// The law linearised at every particle's strain rate (see [`Rheology::viscosities`]).
    pub fn viscosities(&self, rheology: &dyn Rheology, strain: &[SymTensor]) -> Vec<Viscosities> {
        strain
            .par_iter()
            .zip(self.h.par_iter().zip(&self.a))
            .map(|(e, (&h, &a))| {
                rheology
                    .viscosities(strain_rate(e), h, a.clamp(0.0, 1.0))
                    .unwrap_or_default()
            })
            .collect()
    }

    /// Σ V σ:ε̇ over all particles, W.
    pub fn dissipation(&self, stress: &[SymTensor], strain: &[SymTensor]) -> f64 {
        stress
            .iter()
            .zip(strain)
            .zip(&self.vol)
            .map(|((s, e), v)| v * s.ddot(*e))
            .sum()
    }

    /// The force of the particles' stresses on each cell, N: the operator's force and the
    /// chain rule through the boundary particles' velocities, u_b = Q_b Σ_k w_bk u_k putting
    /// w_bk Q_b f_b on cell k (`released` as in [`Geometry::velocities`]).
    pub fn cell_forces(&self, stress: &[SymTensor], released: &[bool]) -> Vec<[f64; 2]> {
        let mut f = self.op.forces(stress);
        let n = self.n;
        for (q, w) in self.weights.iter().enumerate() {
            let fb = self.wall_map(q, released[q], f[n + q]);
            if fb == [0.0; 2] {
                continue;
            }
            for &(j, w) in w {
                let fj = &mut f[j as usize];
                fj[0] += w * fb[0];
                fj[1] += w * fb[1];
            }
        }
        f.truncate(n);
        f
    }

    /// The cells' volumes (areas), m².
    pub fn cell_volumes(&self) -> &[f64] {
        &self.vol[..self.n]
    }
}

/// The Shepard mean Σ w (u, v) of normalised weights `w`.
fn mean(w: &[(u32, f64)], u: &[f64], v: &[f64]) -> (f64, f64) {
    w.iter().fold((0.0, 0.0), |(su, sv), &(j, w)| {
        (su + w * u[j as usize], sv + w * v[j as usize])
    })
}

fn strain_rate(e: &SymTensor) -> StrainRate {
    StrainRate {
        xx: e.xx,
        yy: e.yy,
        xy: e.xy,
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
