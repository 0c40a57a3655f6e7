//! The consistent scheme (`sph.scheme = "consistent"`, docs/model.md §13): the cells and the
//! boundary particles on land form one particle set for [`ConsistentOperator`]; every cell
//! gets the viscous-plastic stress of its own strain rate, and each cell the operator's exact
//! negative adjoint of those stresses as its force, so the stress conserves momentum and only
//! dissipates. The same strain rates give the divergence of continuity.
//!
//! The boundary particles sit on a square lattice of spacing Δx on land, to a depth of the
//! kernel's support behind the coast; each carries the velocity of a linear fit to the cells
//! at its mirror image, reflected by [`WallKind`] and by the contact (held or released). It is
//! linear in the cells' velocities, and the force on a cell includes the chain rule through
//! it, so the stress power identity Σ_cells u·f = −Σ V σ:ε̇ holds for the whole set.
//!
//! With `sph.gradient = "voronoi"` the cells' strain rates are those of [`VoronoiOperator`]
//! instead, over the cells and their mirror images across the coast (the walls); the boundary
//! lattice then serves the hourglass control only.

mod matrix;

pub use matrix::BlockMatrix;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::cells::Cells;
use crate::geo::Basin;
use crate::rheology::{Rheology, StrainRate, Viscosities};
use crate::sph::{
    ConsistentOperator, GradientKind, Kernel, NearestPoint, SymTensor, VoronoiOperator,
    WallContact, WallKind, Wendland,
};

/// A cell touches a Voronoi wall when its image is at most this many times its spacing away
/// (docs/model.md §13.8): a lattice against the coast has 1, and the 5 % keep a pack at rest
/// against it touching it.
const CONTACT: f64 = 1.05;

/// The consistent scheme's fixed parts: kernel, wall rule and boundary particles.
pub struct Consistent {
    kernel: Wendland,
    /// The hourglass control's coefficient (`sph.hourglass`).
    hourglass: f64,
    wall: WallKind,
    /// The strain-rate operator at the cells, and the Voronoi polygons' clip radius (half the
    /// support, so every particle that can bound a polygon is a kernel neighbour), m.
    gradient: GradientKind,
    clip: f64,
    /// When a cell touches a coast (Voronoi walls).
    contact: WallContact,
    /// Boundary particle positions, m.
    bx: Vec<f64>,
    by: Vec<f64>,
    /// The ocean-pointing unit normal of the coast nearest each boundary particle.
    normal: Vec<[f64; 2]>,
    /// Each boundary particle's mirror image across the coast, m.
    mirror: Vec<[f64; 2]>,
    /// Whether each boundary particle lies off a corner (its image the point reflection).
    corner: Vec<bool>,
    /// Volume (area) of a boundary particle, m².
    bvol: f64,
    tree: Option<ImmutableKdTree<f64, 2>>,
    /// The coast's points and, per point, the next and previous point along its line
    /// (`u32::MAX`: none), and a search tree over the points (the Voronoi walls).
    coast: Vec<[f64; 2]>,
    next: Vec<u32>,
    prev: Vec<u32>,
    coast_tree: Option<ImmutableKdTree<f64, 2>>,
    /// The longest coast segment, m.
    longest: f64,
}

/// The boundary particles in reach of the cells over one full step (indices, ascending).
#[derive(Debug, Clone, Default)]
pub struct Frame {
    active: Vec<u32>,
}

/// The strain rates of the cells and the stress force on them of one evaluation.
#[derive(Debug, Clone, Default)]
pub struct Evaluated {
    /// ε̇ per cell, 1/s.
    pub strain: Vec<SymTensor>,
    /// The stress force per cell, N (divide by the cell area for N/m²); empty when only the
    /// strain rates were asked for.
    pub force: Vec<[f64; 2]>,
}

impl Consistent {
    /// The same scheme with the Voronoi walls' contact rule `contact`.
    pub fn with_contact(mut self, contact: WallContact) -> Self {
        self.contact = contact;
        self
    }

    /// The scheme for a basin: Wendland support `support` (m), lattice origin (`x0`, `y0`) of
    /// the cells (m) and their spacing `dx` (m), wall rule `wall`.
    pub fn new(
        support: f64,
        hourglass: f64,
        wall: WallKind,
        gradient: GradientKind,
        basin: &Basin,
        origin: [f64; 2],
        dx: f64,
    ) -> Self {
        let b = dx;
        let nodes = boundary_lattice(basin, origin, dx, b, support);
        let bx: Vec<f64> = nodes.iter().map(|n| n.at[0]).collect();
        let by: Vec<f64> = nodes.iter().map(|n| n.at[1]).collect();
        let normal = nodes.iter().map(|n| n.normal).collect();
        let mirror = nodes.iter().map(|n| n.mirror).collect();
        let corner = nodes.iter().map(|n| n.corner).collect();
        let tree = (!bx.is_empty()).then(|| {
            let e: Vec<[f64; 2]> = bx.iter().zip(&by).map(|(&x, &y)| [x, y]).collect();
            ImmutableKdTree::new_from_slice(&e).expect("fewer than 2^32 points")
        });
        let coast = basin.coast_points();
        let next = basin.coast_next.clone();
        let prev = basin.coast_prev();
        let mut longest: f64 = 0.0;
        for (i, &j) in next.iter().enumerate() {
            if j != u32::MAX {
                let (a, b) = (coast[i], coast[j as usize]);
                longest = longest.max((b[0] - a[0]).hypot(b[1] - a[1]));
            }
        }
        let coast_tree = (!coast.is_empty())
            .then(|| ImmutableKdTree::new_from_slice(&coast).expect("fewer than 2^32 points"));
        Consistent {
            coast,
            next,
            prev,
            coast_tree,
            longest,
            kernel: Wendland::new(support),
            hourglass,
            wall,
            gradient,
            contact: WallContact::default(),
            clip: 0.5 * support,
            bx,
            by,
            normal,
            mirror,
            corner,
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

    /// The hourglass control's coefficient.
    pub fn hourglass(&self) -> f64 {
        self.hourglass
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
                    .map(|n| n.item)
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
        let corner: Vec<bool> = frame
            .active
            .iter()
            .map(|&k| self.corner[k as usize])
            .collect();
        for &k in &frame.active {
            x.push(self.bx[k as usize]);
            y.push(self.by[k as usize]);
            let nk = self.normal[k as usize];
            tangent.push([-nk[1], nk[0]]);
        }
        let mut vol = cells.area.clone();
        vol.resize(n + nb, self.bvol);
        let op = ConsistentOperator::new(&self.kernel, self.kernel.support(), &x, &y, &vol);
        // each boundary particle's Shepard weights over the cells within a support of its
        // mirror image
        let kern = &self.kernel;
        let r2 = self.kernel.support().powi(2);
        let tree: Option<ImmutableKdTree<f64, 2>> = (n > 0).then(|| {
            let e: Vec<[f64; 2]> = x[..n].iter().zip(&y[..n]).map(|(&a, &b)| [a, b]).collect();
            ImmutableKdTree::new_from_slice(&e).expect("fewer than 2^32 points")
        });
        let weights: Vec<Vec<(u32, f64)>> = frame
            .active
            .par_iter()
            .map(|&k| {
                let Some(tree) = &tree else {
                    return vec![];
                };
                let m = self.mirror[k as usize];
                let mut found: Vec<u32> = tree
                    .query(&m)
                    .within::<SquaredEuclidean<f64>>(r2)
                    .execute()
                    .into_iter()
                    .map(|r| r.item)
                    .collect();
                found.sort_unstable();
                let w: Vec<(u32, f64, [f64; 2])> = found
                    .into_iter()
                    .map(|j| {
                        let ju = j as usize;
                        let d = [x[ju] - m[0], y[ju] - m[1]];
                        (j, vol[ju] * kern.w(d[0] * d[0] + d[1] * d[1]), d)
                    })
                    .collect();
                linear_weights(&w)
            })
            .collect();
        let h = cells.h.clone();
        let a = cells.conc.clone();
        let vor = (self.gradient == GradientKind::Voronoi).then(|| {
            let input = self.voronoi_input(&x, &y, n, &cells.area, &op);
            // no-slip walls: the face takes ½(u_i + u_w), zero where the wall holds
            let midpoint_from = match self.wall {
                WallKind::NoSlip => n,
                WallKind::FreeSlip => input.x.len(),
            };
            let vor = VoronoiOperator::new(
                n,
                &input.x,
                &input.y,
                input.clip,
                |i| &input.candidates[i],
                midpoint_from,
            );
            (input, vor)
        });
        Geometry {
            n,
            wall: self.wall,
            op,
            vor,
            vol,
            h,
            a,
            weights,
            tangent,
            corner,
        }
    }

    /// The Voronoi walls of the cells at (`x`, `y`) (the first `n` of the particles): each
    /// cell's mirror image across every coast segment it touches whose nearest point to the
    /// cell lies inside the segment, and its point reflection through every coast point it
    /// touches that is nearest point of neither segment there (a corner); and, per cell, the
    /// cells and walls that can bound its polygon. A cell touches a wall at distance d along
    /// the normal ν when its image is not much farther than its spacing:
    /// 2d ≤ [`CONTACT`] · max(√a_i, min_j (x_j − x_i)·ν) over the kernel neighbours within 60°
    /// of ν (the clip radius without any), so a cell meets a coast about when its ice does, and
    /// leaves it when the ice does.
    fn voronoi_input(
        &self,
        x: &[f64],
        y: &[f64],
        n: usize,
        area: &[f64],
        op: &ConsistentOperator,
    ) -> VoronoiInput {
        let r = self.clip;
        let walls: Vec<Vec<Wall>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let Some(tree) = &self.coast_tree else {
                    return vec![];
                };
                let p = [x[i], y[i]];
                let reach = r + self.longest;
                let mut near: Vec<u32> = tree
                    .query(&p)
                    .within::<SquaredEuclidean<f64>>(reach * reach)
                    .execute()
                    .into_iter()
                    .map(|n| n.item)
                    .collect();
                near.sort_unstable();
                let mut out = vec![];
                // the spacing behind cell i seen from a wall along the unit normal ν
                let behind = |nu: [f64; 2]| -> f64 {
                    op.neighbours(i)
                        .iter()
                        .map(|&j| j as usize)
                        .filter(|&j| j < n && j != i)
                        .filter_map(|j| {
                            let d = [x[j] - p[0], y[j] - p[1]];
                            let q = d[0] * nu[0] + d[1] * nu[1];
                            (q > 0.0 && 2.0 * q >= d[0].hypot(d[1])).then_some(q)
                        })
                        .fold(r, f64::min)
                        .max(area[i].sqrt())
                };
                let touches = |dist: f64, nu: [f64; 2]| match self.contact {
                    WallContact::Clip => true,
                    WallContact::Spacing => 2.0 * dist <= CONTACT * behind(nu),
                };
                // the foot of p on the segment from point a to next[a]: (t, foot)
                let foot = |a: usize| -> Option<(f64, [f64; 2])> {
                    let b = self.next[a];
                    if b == u32::MAX {
                        return None;
                    }
                    let (a, b) = (self.coast[a], self.coast[b as usize]);
                    let d = [b[0] - a[0], b[1] - a[1]];
                    let l2 = d[0] * d[0] + d[1] * d[1];
                    if l2 == 0.0 {
                        return None;
                    }
                    let t = ((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2;
                    Some((t, [a[0] + t * d[0], a[1] + t * d[1]]))
                };
                for &a in &near {
                    let a = a as usize;
                    if let Some((t, f)) = foot(a)
                        && (0.0..=1.0).contains(&t)
                    {
                        let d = [p[0] - f[0], p[1] - f[1]];
                        let dist = d[0].hypot(d[1]);
                        let nu = [d[0] / dist, d[1] / dist];
                        if dist > 0.0 && dist < r && touches(dist, nu) {
                            out.push(Wall {
                                at: [f[0] - d[0], f[1] - d[1]],
                                normal: nu,
                                corner: false,
                            });
                        }
                    }
                    // a corner: p beyond the ends of both segments at this point
                    let c = self.coast[a];
                    let d = [p[0] - c[0], p[1] - c[1]];
                    let dist = d[0].hypot(d[1]);
                    if dist == 0.0 || dist >= r {
                        continue;
                    }
                    let after = foot(a).is_none_or(|(t, _)| t < 0.0);
                    let before = {
                        let q = self.prev[a];
                        q == u32::MAX || foot(q as usize).is_none_or(|(t, _)| t > 1.0)
                    };
                    let nu = [d[0] / dist, d[1] / dist];
                    if after && before && touches(dist, nu) {
                        out.push(Wall {
                            at: [c[0] - d[0], c[1] - d[1]],
                            normal: nu,
                            corner: true,
                        });
                    }
                }
                out
            })
            .collect();
        let mut px = x[..n].to_vec();
        let mut py = y[..n].to_vec();
        let mut owner = vec![];
        let mut normal = vec![];
        let mut corner = vec![];
        let mut first = Vec::with_capacity(n + 1);
        for (i, w) in walls.iter().enumerate() {
            first.push(owner.len());
            for w in w {
                px.push(w.at[0]);
                py.push(w.at[1]);
                owner.push(i as u32);
                normal.push(w.normal);
                corner.push(w.corner);
            }
        }
        first.push(owner.len());
        // the candidates of cell i: its kernel neighbours among the cells, and the walls of
        // those cells and of its own (a wall within 2R of i belongs to a cell within 3R)
        let candidates: Vec<Vec<u32>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut c: Vec<u32> = vec![];
                let own = std::iter::once(i as u32);
                for j in op
                    .neighbours(i)
                    .iter()
                    .copied()
                    .filter(|&j| (j as usize) < n)
                    .chain(own)
                {
                    let j = j as usize;
                    if j != i {
                        c.push(j as u32);
                    }
                    c.extend((first[j]..first[j + 1]).map(|w| (n + w) as u32));
                }
                c.sort_unstable();
                c
            })
            .collect();
        VoronoiInput {
            x: px,
            y: py,
            clip: r,
            owner,
            normal,
            corner,
            candidates,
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
        let visc = if self.hourglass > 0.0 {
            g.hourglass_viscosities(rheology, &strain, &u, &v, &released)
        } else {
            vec![]
        };
        let force = g.stress_forces(&stress, &u, &v, &released, &visc, self.hourglass);
        Evaluated {
            force,
            strain: strain[..n].to_vec(),
        }
    }
}

/// What the Voronoi operator of a [`Geometry`] is built from: the cells and their walls.
struct VoronoiInput {
    /// The cells' positions, then the walls', m.
    x: Vec<f64>,
    y: Vec<f64>,
    clip: f64,
    /// Per wall, the cell it mirrors, the coast's unit normal toward that cell, and whether it
    /// is a corner's point reflection.
    owner: Vec<u32>,
    normal: Vec<[f64; 2]>,
    corner: Vec<bool>,
    /// Per cell, the particles that can bound its polygon (ascending).
    candidates: Vec<Vec<u32>>,
}

/// A Voronoi wall of one cell: its mirror image across a coast segment (or point reflection
/// through a corner), with the coast's unit normal toward the cell.
struct Wall {
    at: [f64; 2],
    normal: [f64; 2],
    corner: bool,
}

/// The cells and boundary particles of one evaluation: the operator on their positions, and
/// what the boundary particles take from the cells (h, A, and the velocity by [`WallKind`]).
pub struct Geometry {
    /// Number of cells (the first particles).
    n: usize,
    wall: WallKind,
    op: ConsistentOperator,
    /// The Voronoi strain rates at the cells, when `sph.gradient = "voronoi"` (else the
    /// kernel operator's).
    vor: Option<(VoronoiInput, VoronoiOperator)>,
    /// Volumes of all particles; h and A of the cells.
    vol: Vec<f64>,
    h: Vec<f64>,
    a: Vec<f64>,
    /// Per boundary particle, its linear interpolation weights over the cells at its mirror image
    /// (empty: none).
    weights: Vec<Vec<(u32, f64)>>,
    /// Per boundary particle, the unit tangent of the coast.
    tangent: Vec<[f64; 2]>,
    /// Per boundary particle, whether it lies off a corner.
    corner: Vec<bool>,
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
    /// whose mirror image's Shepard mean cell velocity points away from the land. The wall holds ice that
    /// presses on it but has no tensile strength, so there it follows the ice's normal motion.
    pub fn released(&self, u: &[f64], v: &[f64]) -> Vec<bool> {
        let mut out: Vec<bool> = self
            .weights
            .iter()
            .zip(&self.tangent)
            .map(|(w, t)| {
                let (su, sv) = mean(w, u, v);
                // the ocean-pointing normal is (t_y, −t_x)
                su * t[1] - sv * t[0] > 0.0
            })
            .collect();
        // then the Voronoi walls, which always hold: ice leaving the coast diverges at the
        // wall face, where the plastic law gives it no resistance, and a release rule made
        // the side walls of the ridging channel flicker between held and released (their
        // rows flowed toward them at 0.08 m/s and the pack opened)
        if let Some((vor, _)) = &self.vor {
            out.extend(std::iter::repeat_n(false, vor.owner.len()));
        }
        out
    }

    /// Velocities of all particles from the cells' (`u`, `v`): the boundary particles' are
    /// Q_b ū_b, ū_b the Shepard mean cell velocity at their mirror image across the coast and
    /// Q_b = s_t t tᵀ + s_n n nᵀ, with s_t = −1 (no-slip) or +1 (free-slip) and s_n = −1 where
    /// the wall holds the ice, +1 where it is `released` (see [`Geometry::released`]): the odd
    /// or even continuation of the ice's velocity, linear in the cells' velocities for a fixed
    /// `released`.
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

    /// Q_b x for boundary particle `q` (symmetric, see [`Geometry::velocities`]); off a
    /// corner Q_b = s_n I.
    fn wall_map(&self, q: usize, released: bool, x: [f64; 2]) -> [f64; 2] {
        let t = self.tangent[q];
        let nrm = [t[1], -t[0]];
        let st = match self.wall {
            WallKind::NoSlip => -1.0,
            WallKind::FreeSlip => 1.0,
        };
        let sn = if released { 1.0 } else { -1.0 };
        if self.corner[q] {
            // the point reflection off a corner: both walls hold (or release) the ice
            return [sn * x[0], sn * x[1]];
        }
        let a = st * (x[0] * t[0] + x[1] * t[1]);
        let b = sn * (x[0] * nrm[0] + x[1] * nrm[1]);
        [a * t[0] + b * nrm[0], a * t[1] + b * nrm[1]]
    }

    /// Strain rates of all particles for the cells' velocities (`u`, `v`), 1/s, with the
    /// boundary particles released where the ice leaves them at these velocities.
    pub fn strain_rates(&self, u: &[f64], v: &[f64]) -> Vec<SymTensor> {
        self.strain_rates_with(u, v, &self.released(u, v))
    }

    /// [`Geometry::strain_rates`] with a given release set.
    pub fn strain_rates_with(&self, u: &[f64], v: &[f64], released: &[bool]) -> Vec<SymTensor> {
        if let Some(vor) = self.voronoi() {
            let (uu, vv) = self.wall_velocities(u, v, released);
            let mut e = vor.strain_rates(&uu, &vv);
            e.resize(self.vol.len(), SymTensor::default());
            return e;
        }
        let (uu, vv) = self.velocities(u, v, released);
        self.op.strain_rates(&uu, &vv)
    }

    /// The Voronoi operator (None: the kernel operator's strain rates).
    fn voronoi(&self) -> Option<&VoronoiOperator> {
        self.vor.as_ref().map(|(_, op)| op)
    }

    /// The stress of `rheology` at every cell's strain rate, h and A, N/m, and zero at the
    /// boundary particles: they lend the cells their velocities (ghost values) but hold no
    /// stress of their own, so the stress power counts the ice's deformation only (a
    /// boundary particle's own σ:ε̇ would count the ice next to the wall twice).
    pub fn stresses(&self, rheology: &dyn Rheology, strain: &[SymTensor]) -> Vec<SymTensor> {
        let mut out: Vec<SymTensor> = strain[..self.n]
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
            .collect();
        out.resize(strain.len(), SymTensor::default());
        out
    }

    /// The law linearised at every cell's strain rate (see [`Rheology::viscosities`]), zero
    /// at the boundary particles (see [`Geometry::stresses`]).
    pub fn viscosities(&self, rheology: &dyn Rheology, strain: &[SymTensor]) -> Vec<Viscosities> {
        self.viscosities_with(rheology, strain, None)
    }

    /// [`Rheology::plastic_tangent`] at every cell's strain rate, h and A (zero where the law
    /// has none).
    pub fn plastic_tangents(&self, rheology: &dyn Rheology, strain: &[SymTensor]) -> Vec<[f64; 3]> {
        strain[..self.n]
            .par_iter()
            .zip(self.h.par_iter().zip(&self.a))
            .map(|(e, (&h, &a))| {
                rheology
                    .plastic_tangent(strain_rate(e), h, a.clamp(0.0, 1.0))
                    .unwrap_or_default()
            })
            .collect()
    }

    /// [`Rheology::viscosities_with`] at every cell, with its `unresolved` rate (none: zero,
    /// the law at ε̇ alone), and zero at the boundary particles.
    fn viscosities_with(
        &self,
        rheology: &dyn Rheology,
        strain: &[SymTensor],
        unresolved: Option<&[f64]>,
    ) -> Vec<Viscosities> {
        let mut out: Vec<Viscosities> = strain[..self.n]
            .par_iter()
            .enumerate()
            .zip(self.h.par_iter().zip(&self.a))
            .map(|((i, e), (&h, &a))| {
                let d = unresolved.map_or(0.0, |r| r[i]);
                rheology
                    .viscosities_with(strain_rate(e), d, h, a.clamp(0.0, 1.0))
                    .unwrap_or_default()
            })
            .collect();
        out.resize(strain.len(), Viscosities::default());
        out
    }

    /// The viscosities of the hourglass control (§13.3) at the cells' velocities (`u`, `v`)
    /// and their strain rates `strain`: the law linearised with each cell's unresolved
    /// deformation rate ([`ConsistentOperator::hourglass_rates`]) added to its Δ, so under a
    /// plastic law the control's stress stays within the yield stress instead of growing with
    /// the viscous regime's ζ_max (see [`Rheology::viscosities_with`]); zero at the boundary
    /// particles.
    pub fn hourglass_viscosities(
        &self,
        rheology: &dyn Rheology,
        strain: &[SymTensor],
        u: &[f64],
        v: &[f64],
        released: &[bool],
    ) -> Vec<Viscosities> {
        let (uu, vv) = self.velocities(u, v, released);
        let rates = self.op.hourglass_rates(&uu, &vv, self.n);
        self.viscosities_with(rheology, strain, Some(&rates))
    }

    /// Σ V σ:ε̇ over all particles (over the cells' Voronoi polygons Ā σ:ε̇), W.
    pub fn dissipation(&self, stress: &[SymTensor], strain: &[SymTensor]) -> f64 {
        if let Some(vor) = self.voronoi() {
            return vor.dissipation(&stress[..self.n], &strain[..self.n]);
        }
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
        if let Some(vor) = self.voronoi() {
            let mut f = vor.forces(&stress[..self.n]);
            // the walls' forces to their cells, through u_w = R_w u_owner (R symmetric)
            let input = &self.vor.as_ref().expect("a Voronoi input").0;
            for q in 0..input.owner.len() {
                let r = self.reflection(q, released);
                let fw = f[self.n + q];
                let o = input.owner[q] as usize;
                f[o][0] += r[0][0] * fw[0] + r[0][1] * fw[1];
                f[o][1] += r[1][0] * fw[0] + r[1][1] * fw[1];
            }
            f.truncate(self.n);
            return f;
        }
        self.gather(self.op.forces(stress), released)
    }

    /// The reflection R_w = s_t t tᵀ + s_n n nᵀ of Voronoi wall `q` (off a corner s_n I), s as in
    /// [`Geometry::velocities`].
    fn reflection(&self, q: usize, released: &[bool]) -> [[f64; 2]; 2] {
        let input = &self.vor.as_ref().expect("a Voronoi input").0;
        let nb = self.tangent.len();
        let sn = if released[nb + q] { 1.0 } else { -1.0 };
        if input.corner[q] {
            return [[sn, 0.0], [0.0, sn]];
        }
        let st = match self.wall {
            WallKind::NoSlip => -1.0,
            WallKind::FreeSlip => 1.0,
        };
        let nr = input.normal[q];
        let t = [-nr[1], nr[0]];
        let mut r = [[0.0; 2]; 2];
        for a in 0..2 {
            for b in 0..2 {
                r[a][b] = st * t[a] * t[b] + sn * nr[a] * nr[b];
            }
        }
        r
    }

    /// The cells' velocities followed by the Voronoi walls' R_w u_owner.
    fn wall_velocities(&self, u: &[f64], v: &[f64], released: &[bool]) -> (Vec<f64>, Vec<f64>) {
        let (mut uu, mut vv) = (u[..self.n].to_vec(), v[..self.n].to_vec());
        if let Some((input, _)) = &self.vor {
            for q in 0..input.owner.len() {
                let r = self.reflection(q, released);
                let o = input.owner[q] as usize;
                uu.push(r[0][0] * u[o] + r[0][1] * v[o]);
                vv.push(r[1][0] * u[o] + r[1][1] * v[o]);
            }
        }
        (uu, vv)
    }

    /// The cells' diagonal blocks of the force of linear viscous stresses with the per-particle
    /// `(ζ, η)` of `visc` (see [`ConsistentOperator::viscous_diagonal`]; without the chain rule
    /// through the boundary particles), N s/m.
    pub fn viscous_diagonal(&self, visc: &[(f64, f64)]) -> Vec<SymTensor> {
        let mut d = match self.voronoi() {
            Some(vor) => vor.viscous_diagonal(&visc[..self.n]),
            None => self.op.viscous_diagonal(visc),
        };
        d.truncate(self.n);
        d
    }

    /// The force on each cell of the stresses `stress` (see [`Geometry::cell_forces`]) and of
    /// the hourglass control with coefficient `c` and the cells' shear viscosities in `visc`
    /// (unread when `c` = 0), for the cells' velocities (`u`, `v`), N.
    pub fn stress_forces(
        &self,
        stress: &[SymTensor],
        u: &[f64],
        v: &[f64],
        released: &[bool],
        visc: &[Viscosities],
        c: f64,
    ) -> Vec<[f64; 2]> {
        let mut f = self.cell_forces(stress, released);
        if c > 0.0 {
            let (fh, _) = self.hourglass_forces(u, v, released, visc, c);
            for (f, h) in f.iter_mut().zip(fh) {
                f[0] += h[0];
                f[1] += h[1];
            }
        }
        f
    }

    /// The hourglass control's force on each cell, N, and its dissipation Φ, W
    /// ([`ConsistentOperator::hourglass`] over the cells' pairs, with the boundary particles'
    /// ghost velocities in the gradients): for the cells' velocities (`u`, `v`), the cells'
    /// shear viscosities η in `visc` and coefficient `c`.
    pub fn hourglass_forces(
        &self,
        u: &[f64],
        v: &[f64],
        released: &[bool],
        visc: &[Viscosities],
        c: f64,
    ) -> (Vec<[f64; 2]>, f64) {
        if c == 0.0 {
            return (vec![[0.0; 2]; self.n], 0.0);
        }
        let (uu, vv) = self.velocities(u, v, released);
        let (f, phi) = self.op.hourglass(&uu, &vv, &self.shear(visc), c, self.n);
        (self.gather(f, released), phi)
    }

    /// The hourglass control's pairs at the cells' shear viscosities in `visc` and coefficient
    /// `c`, for [`Geometry::hourglass_forces_at`].
    pub fn hourglass_pairs(&self, visc: &[Viscosities], c: f64) -> crate::sph::HourglassPairs {
        self.op.hourglass_pairs_at(&self.shear(visc), c, self.n)
    }

    /// The forces of [`Geometry::hourglass_forces`] with the pairs `hp` of its viscosities and
    /// coefficient, to the bit, for repeated applications at fixed viscosities.
    pub fn hourglass_forces_at(
        &self,
        hp: &crate::sph::HourglassPairs,
        u: &[f64],
        v: &[f64],
        released: &[bool],
    ) -> Vec<[f64; 2]> {
        let (uu, vv) = self.velocities(u, v, released);
        self.gather(self.op.hourglass_forces_at(hp, &uu, &vv), released)
    }

    /// 2 Σ_j κ_kj per cell (kg/s), the hourglass control's own-velocity coupling, for the
    /// cells' shear viscosities in `visc`.
    pub fn hourglass_diagonal(&self, visc: &[Viscosities], c: f64) -> Vec<f64> {
        let mut d = self.op.hourglass_diagonal(&self.shear(visc), c, self.n);
        d.truncate(self.n);
        d
    }

    /// η of the cells in `visc`, and zero at the boundary particles.
    fn shear(&self, visc: &[Viscosities]) -> Vec<f64> {
        let mut e: Vec<f64> = visc[..self.n].iter().map(|v| v.eta).collect();
        e.resize(self.vol.len(), 0.0);
        e
    }

    /// The forces on the cells of forces `f` on all particles: the boundary particles' carried
    /// to the cells through u_b = Q_b Σ_k w_bk u_k (w_bk Q_b f_b on cell k).
    fn gather(&self, mut f: Vec<[f64; 2]>, released: &[bool]) -> Vec<[f64; 2]> {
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

/// The weights w'_j with Σ w'_j f_j the value at the centre of the weighted linear least-squares
/// fit f ≈ a + b·d to samples at offsets d_j from it with weights w_j (`(j, w_j, d_j)`):
/// w'_j = w_j (1 − m₁ᵀ M₂⁻¹ d_j) / (S₀ − m₁ᵀ M₂⁻¹ m₁), S₀ = Σ w, m₁ = Σ w d, M₂ = Σ w d dᵀ.
/// They reproduce linear fields exactly; with M₂ near singular (too few or collinear samples)
/// the Shepard weights w_j/S₀ instead; none without samples.
fn linear_weights(w: &[(u32, f64, [f64; 2])]) -> Vec<(u32, f64)> {
    let s0: f64 = w.iter().map(|e| e.1).sum();
    if s0 <= 0.0 {
        return vec![];
    }
    let (mut m1, mut m2) = ([0.0; 2], [0.0; 3]);
    for &(_, wj, d) in w {
        m1[0] += wj * d[0];
        m1[1] += wj * d[1];
        m2[0] += wj * d[0] * d[0];
        m2[1] += wj * d[0] * d[1];
        m2[2] += wj * d[1] * d[1];
    }
    let det = m2[0] * m2[2] - m2[1] * m2[1];
    let tr = m2[0] + m2[2];
    let shepard = || w.iter().map(|&(j, wj, _)| (j, wj / s0)).collect();
    if det.is_nan() || det <= 1e-6 * tr * tr {
        return shepard();
    }
    // c = M₂⁻¹ m₁
    let c = [
        (m2[2] * m1[0] - m2[1] * m1[1]) / det,
        (m2[0] * m1[1] - m2[1] * m1[0]) / det,
    ];
    let denom = s0 - (m1[0] * c[0] + m1[1] * c[1]);
    if denom.is_nan() || denom <= 1e-6 * s0 {
        return shepard();
    }
    w.iter()
        .map(|&(j, wj, d)| (j, wj * (1.0 - (c[0] * d[0] + c[1] * d[1])) / denom))
        .collect()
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

/// A boundary particle: its position, the ocean-pointing normal of the coast nearest it, its
/// mirror image across the coast (m), and whether it lies off a corner of the coast (its
/// nearest coast point a vertex for both segments there), where the image is the point
/// reflection through the vertex.
struct Node {
    at: [f64; 2],
    normal: [f64; 2],
    mirror: [f64; 2],
    corner: bool,
}

/// The [`Node`] at `p`, whose nearest coastal point is `k` (`prev` the previous point along
/// each coast line): the image across the nearer of the two coast segments at `k`, with that
/// segment's normal, or through `k` itself off a corner.
fn image(basin: &Basin, prev: &[u32], k: usize, p: [f64; 2]) -> Node {
    let c = [basin.coast_x[k], basin.coast_y[k]];
    let vertex_normal = basin.coast_normal[k];
    let mut best: Option<(f64, [f64; 2])> = None; // (distance, segment normal)
    for (a, b) in [(prev[k], k as u32), (k as u32, basin.coast_next[k])] {
        if a == u32::MAX || b == u32::MAX {
            continue;
        }
        let (a, b) = (a as usize, b as usize);
        let (ax, ay) = (basin.coast_x[a], basin.coast_y[a]);
        let (ex, ey) = (basin.coast_x[b] - ax, basin.coast_y[b] - ay);
        let l2 = ex * ex + ey * ey;
        if l2 == 0.0 {
            continue;
        }
        let s = ((p[0] - ax) * ex + (p[1] - ay) * ey) / l2;
        if !(0.0..=1.0).contains(&s) {
            continue; // the node is beyond this segment's end
        }
        let (qx, qy) = (p[0] - (ax + s * ex), p[1] - (ay + s * ey));
        let d = qx.hypot(qy);
        let l = l2.sqrt();
        let mut n = [-ey / l, ex / l];
        if n[0] * vertex_normal[0] + n[1] * vertex_normal[1] < 0.0 {
            n = [-n[0], -n[1]];
        }
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, n));
        }
    }
    match best {
        Some((_, n)) => {
            // across the segment's line
            let depth = (c[0] - p[0]) * n[0] + (c[1] - p[1]) * n[1];
            Node {
                at: p,
                normal: n,
                mirror: [p[0] + 2.0 * depth * n[0], p[1] + 2.0 * depth * n[1]],
                corner: false,
            }
        }
        None => Node {
            at: p,
            normal: vertex_normal,
            mirror: [2.0 * c[0] - p[0], 2.0 * c[1] - p[1]],
            corner: true,
        },
    }
}

/// The boundary particles of a basin: the nodes of the square lattice of spacing `b`, offset
/// half a spacing from the cells' lattice (origin `origin`, spacing `dx`) so a straight coast
/// through cell edges falls midway between nodes, that lie behind the coast
/// ([`Basin::is_behind_wall`]) within `depth` of a coastal point; with the normal of that
/// nearest coastal point. Positions are in lattice order (rows of y, then x), so the set does
/// not depend on the coast's point order.
fn boundary_lattice(basin: &Basin, origin: [f64; 2], dx: f64, b: f64, depth: f64) -> Vec<Node> {
    let nc = basin.n_coast();
    if nc == 0 {
        return vec![];
    }
    let coast = basin.coast_points();
    let nearest = NearestPoint::new(&basin.coast_x, &basin.coast_y);
    let prev = basin.coast_prev();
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
    let nodes: Vec<Vec<Node>> = rows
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
                    Some(image(basin, &prev, k, [xi, yj]))
                })
                .collect()
        })
        .collect();
    nodes.into_iter().flatten().collect()
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::config::{Config, Scheme};

    use crate::base::numeric::test_rng as rng;

    /// A closed 300 × 200 km box of 25-km cells on a lattice, compact ice at P* = 27.5 kPa with
    /// the replacement pressure and no wind, under the consistent scheme with wall rule
    /// `wall`, gradient `gradient` and contact `contact`.
    fn boxed(
        wall: WallKind,
        gradient: GradientKind,
        contact: WallContact,
    ) -> crate::scenario::Initial {
        let toml = r#"
[grid]
nx = 12
ny = 8
dx_m = 25000.0
x0_m = 12500.0
y0_m = 12500.0
[domain]
kind = "box"
xmin_m = 0.0
xmax_m = 300000.0
ymin_m = 0.0
ymax_m = 200000.0
[physics]
pressure = "replacement"
p_star = 27500.0
[wind]
kind = "zero"
"#;
        let mut cfg = Config::from_toml_str(toml, &["sph.scheme=\"consistent\"".into()]).unwrap();
        cfg.sph.wall = wall;
        cfg.sph.gradient = Some(gradient);
        cfg.sph.wall_contact = Some(contact);
        assert_eq!(cfg.sph.scheme, Scheme::Consistent);
        crate::scenario::build(&cfg).unwrap()
    }

    /// [`boxed`] with every cell moved by up to ±0.3Δx and the `"clip"` contact: every cell
    /// within the clip radius touches (the jittered pack's cells stand up to 0.8Δx off the
    /// walls, where the spacing rule lets go of them).
    pub(super) fn pack(
        wall: WallKind,
        gradient: GradientKind,
        seed: &mut u64,
    ) -> crate::scenario::Initial {
        let mut init = boxed(wall, gradient, WallContact::Clip);
        let c = &mut init.cells;
        for i in 0..c.len() {
            c.x[i] += 7500.0 * rng(seed);
            c.y[i] += 7500.0 * rng(seed);
            c.h[i] = 1.5 + rng(seed);
            c.conc[i] = 0.9 + 0.1 * rng(seed).abs();
            c.area[i] *= 1.0 + 0.4 * rng(seed);
        }
        init
    }

    /// The wall rules and gradients the tests on jittered packs run over.
    pub(super) const WALLS_AND_GRADIENTS: [(WallKind, GradientKind); 4] = [
        (WallKind::NoSlip, GradientKind::Kernel),
        (WallKind::FreeSlip, GradientKind::Kernel),
        (WallKind::NoSlip, GradientKind::Voronoi),
        (WallKind::FreeSlip, GradientKind::Voronoi),
    ];

    /// The geometry of `init`'s cells where they stand, with some boundary particles.
    pub(super) fn geometry_of(init: &crate::scenario::Initial) -> Geometry {
        let scheme = init.dynamics.consistent.as_ref().unwrap();
        let frame = scheme.frame(&init.cells.x, &init.cells.y);
        assert!(!frame.active.is_empty());
        let mut y = vec![];
        init.cells.pack(&mut y);
        scheme.geometry(&frame, &init.cells, &y)
    }

    /// Random cell velocities up to 0.3 m/s for test case `case`: the even cases with a mean
    /// drift toward +x (so that walls release the ice).
    pub(super) fn random_velocities(n: usize, case: usize, seed: &mut u64) -> (Vec<f64>, Vec<f64>) {
        let bias = if case.is_multiple_of(2) { 0.2 } else { 0.0 };
        let u: Vec<f64> = (0..n).map(|_| bias + 0.1 * rng(seed)).collect();
        let v: Vec<f64> = (0..n).map(|_| 0.1 * rng(seed)).collect();
        (u, v)
    }

    /// The stress of the viscous-plastic law (replacement pressure) only takes energy out of
    /// the cells, next to the walls too: over random velocity fields on a jittered pack in a
    /// box, Σ_cells u·f = −Σ_all V σ:ε̇ to rounding, and that dissipation is never negative, for
    /// both wall rules and for walls holding or releasing the ice.
    #[test]
    fn the_stress_with_walls_only_dissipates() {
        let mut seed = 5u64;
        for (wall, grad) in WALLS_AND_GRADIENTS {
            let init = pack(wall, grad, &mut seed);
            let d = &init.dynamics;
            let g = geometry_of(&init);
            let n = init.cells.len();
            let mut released_some = false;
            for case in 0..50 {
                let (u, v) = random_velocities(n, case, &mut seed);
                let released = g.released(&u, &v);
                released_some |= released.iter().any(|&r| r);
                let strain = g.strain_rates_with(&u, &v, &released);
                let stress = g.stresses(d.rheology.as_ref(), &strain);
                let diss = g.dissipation(&stress, &strain);
                let f = g.cell_forces(&stress, &released);
                let power: f64 = (0..n).map(|i| u[i] * f[i][0] + v[i] * f[i][1]).sum();
                let scale: f64 = f
                    .iter()
                    .zip(&u)
                    .zip(&v)
                    .map(|((f, u), v)| (u * f[0]).abs() + (v * f[1]).abs())
                    .sum();
                assert!(
                    diss >= 0.0,
                    "{wall:?} {grad:?} case {case}: dissipation {diss}"
                );
                assert!(
                    (power + diss).abs() <= 1e-10 * scale,
                    "{wall:?} {grad:?} case {case}: power {power} W, dissipation {diss} W"
                );
            }
            assert!(released_some, "{wall:?}: no case released the wall");
        }
    }

    /// The force per area on each cell of `init` (N/m²) of the uniform isotropic stress −p I at
    /// rest.
    fn uniform_pressure_forces(init: &crate::scenario::Initial, p: f64) -> Vec<[f64; 2]> {
        let scheme = init.dynamics.consistent.as_ref().unwrap();
        let frame = scheme.frame(&init.cells.x, &init.cells.y);
        let mut y = vec![];
        init.cells.pack(&mut y);
        let g = scheme.geometry(&frame, &init.cells, &y);
        let n = init.cells.len();
        let zero = vec![0.0; n];
        let released = g.released(&zero, &zero);
        let mut stress = vec![SymTensor::default(); g.operator().len()];
        for s in &mut stress[..n] {
            *s = SymTensor {
                xx: -p,
                yy: -p,
                xy: 0.0,
            };
        }
        g.cell_forces(&stress, &released)
            .iter()
            .zip(&init.cells.area)
            .map(|(f, a)| [f[0] / a, f[1] / a])
            .collect()
    }

    /// The Voronoi gradient meets the integration constraint next to the walls: a uniform
    /// isotropic stress (the pressure of compact 2-m ice) puts no force on any cell of a
    /// jittered pack filling a closed box, for both wall rules, while the kernel sums leave
    /// forces of the order of the wind's stress on the cells by the walls.
    #[test]
    fn a_uniform_pressure_moves_no_cell_of_a_boxed_pack() {
        let mut seed = 21u64;
        let p = 2.0 * 27_500.0;
        for wall in [WallKind::NoSlip, WallKind::FreeSlip] {
            let mut worst = [0.0f64; 2];
            for (k, grad) in [GradientKind::Kernel, GradientKind::Voronoi]
                .into_iter()
                .enumerate()
            {
                let init = pack(wall, grad, &mut seed);
                for f in uniform_pressure_forces(&init, p) {
                    worst[k] = worst[k].max(f[0].hypot(f[1]));
                }
            }
            // N/m²: the 10 m/s wind's stress is 0.156
            assert!(
                worst[1] < 1e-12 * p / 25e3,
                "{wall:?} Voronoi: {:e}",
                worst[1]
            );
            assert!(worst[0] > 0.01, "{wall:?} kernel: {:e}", worst[0]);
        }
    }

    /// `sph.wall_contact = "spacing"` holds a pack whose ice reaches the walls: the cells next
    /// to the walls at half a spacing from them with areas Δx², the others jittered by up to
    /// 30 % of the spacing with areas 0.6–1.4 Δx². A uniform pressure moves no cell. A wall
    /// cell moved 7.5 km off its wall (its image 40 km away, its spacing 25 km) has open water
    /// in front of it and lets go: the pressure pushes it toward the wall, into that water.
    #[test]
    fn the_spacing_contact_holds_a_pack_that_reaches_the_walls() {
        let mut seed = 33u64;
        let p = 2.0 * 27_500.0;
        for wall in [WallKind::NoSlip, WallKind::FreeSlip] {
            let mut init = boxed(wall, GradientKind::Voronoi, WallContact::Spacing);
            let c = &mut init.cells;
            let at_wall =
                |x: f64, y: f64| !(25e3..=275e3).contains(&x) || !(25e3..=175e3).contains(&y);
            let mut moved = None;
            for i in 0..c.len() {
                c.h[i] = 1.5 + rng(&mut seed);
                c.conc[i] = 0.9 + 0.1 * rng(&mut seed).abs();
                if at_wall(c.x[i], c.y[i]) {
                    if c.x[i] < 25e3 && (c.y[i] - 87_500.0).abs() < 1.0 {
                        moved = Some(i);
                    }
                    continue;
                }
                c.x[i] += 7500.0 * rng(&mut seed);
                c.y[i] += 7500.0 * rng(&mut seed);
                c.area[i] *= 1.0 + 0.4 * rng(&mut seed);
            }
            let moved = moved.expect("a cell at (12.5, 87.5) km");
            let held = uniform_pressure_forces(&init, p);
            let worst = held.iter().map(|f| f[0].hypot(f[1])).fold(0.0, f64::max);
            assert!(worst < 1e-12 * p / 25e3, "{wall:?}: {worst:e} N/m²");
            init.cells.x[moved] += 7500.0;
            let f = uniform_pressure_forces(&init, p)[moved];
            // N/m²: P/Δx = 2.2, the 10 m/s wind's stress 0.156
            assert!(f[0] < -0.1 * p / 25e3, "{wall:?}: {f:?}");
        }
    }

    /// Strain rates of a linear velocity field are exact at every cell next to the walls when
    /// the boundary particles carry the same field (the correction makes the operator
    /// first-order consistent whatever the neighbourhood).
    #[test]
    fn linear_fields_are_exact_next_to_the_walls() {
        let mut seed = 9u64;
        let init = pack(WallKind::NoSlip, GradientKind::Kernel, &mut seed);
        let scheme = init.dynamics.consistent.as_ref().unwrap();
        let frame = scheme.frame(&init.cells.x, &init.cells.y);
        let mut y = vec![];
        init.cells.pack(&mut y);
        let g = scheme.geometry(&frame, &init.cells, &y);
        let op = g.operator();
        let (mut xs, mut ys) = (init.cells.x.clone(), init.cells.y.clone());
        for &k in &frame.active {
            xs.push(scheme.bx[k as usize]);
            ys.push(scheme.by[k as usize]);
        }
        let grad = [[3e-7, -1e-7], [2e-7, 5e-8]];
        let u: Vec<f64> = xs
            .iter()
            .zip(&ys)
            .map(|(x, y)| 0.1 + grad[0][0] * x + grad[0][1] * y)
            .collect();
        let v: Vec<f64> = xs
            .iter()
            .zip(&ys)
            .map(|(x, y)| -0.05 + grad[1][0] * x + grad[1][1] * y)
            .collect();
        let e = op.strain_rates(&u, &v);
        for (i, e) in e.iter().enumerate().take(init.cells.len()) {
            assert!(op.is_corrected(i));
            let want = [grad[0][0], grad[1][1], 0.5 * (grad[0][1] + grad[1][0])];
            for (got, want) in [e.xx, e.yy, e.xy].iter().zip(want) {
                assert!(
                    (got - want).abs() < 1e-12 * 3e-7,
                    "cell {i}: {got} against {want}"
                );
            }
        }
    }

    /// The boundary particles lie behind the walls, within the support of the coast, on the
    /// cells' lattice shifted half a spacing, and the straight walls fall midway between them.
    #[test]
    fn boundary_particles_line_the_box_behind_its_walls() {
        let mut seed = 1u64;
        let init = pack(WallKind::NoSlip, GradientKind::Kernel, &mut seed);
        let scheme = init.dynamics.consistent.as_ref().unwrap();
        let (bx, by) = scheme.boundary();
        assert!(!bx.is_empty());
        let basin = &init.dynamics.basin;
        for (&x, &y) in bx.iter().zip(by) {
            assert!(basin.is_behind_wall(x, y), "({x}, {y}) is in the box");
            // nodes at −12.5 km, −37.5 km, ... and 312.5 km, ...: off the walls by (k + ½)Δx
            let off = |c: f64| ((c / 25e3) - (c / 25e3).floor() - 0.5).abs();
            assert!(
                off(x) < 1e-9 && off(y) < 1e-9,
                "({x}, {y}) is off the lattice"
            );
            let depth = (-x).max(x - 300e3).max(-y).max(y - 200e3);
            assert!(
                depth > 0.0 && depth <= scheme.support(),
                "({x}, {y}) at depth {depth}"
            );
        }
    }
}
