//! The Voronoi strain-rate operator (`sph.gradient = "voronoi"`, docs/model.md §13.8): each
//! cell's velocity gradient is the boundary integral of the velocity over its Voronoi polygon
//! among all particles (cells and boundary particles), clipped to a disc of radius R around it,
//!
//!   Ā_i G_i = Σ_faces ℓ_ij [½(u_i + u_j) ⊗ n_ij + (u_j − u_i) ⊗ c_ij / r_ij] + Σ_free ℓ_f u_i ⊗ n_f,
//!
//! with n_ij = (x_j − x_i)/r_ij, c_ij the face centroid's offset from the pair's midpoint (the
//! term of Springel 2010, MNRAS 401, 791, that makes the sum exact for linear fields on any
//! polygon closed by neighbours), and the free faces (the clip's arcs, where no neighbour
//! bounds the cell) taking the cell's own velocity. So G_i = Σ_k u_k ⊗ β_ik over the cell and
//! its face neighbours. Faces with particles from `midpoint_from` on drop the centroid term.
//!
//! The force is the exact negative adjoint, f_k = −Σ_i Ā_i σ_i β_ik, so Σ_k u_k·f_k =
//! −Σ_i Ā_i σ_i:ε̇_i. Because the face terms of i and j on their shared face cancel (n_ji =
//! −n_ij, c_ji = c_ij), a uniform stress puts no force on any cell whose polygon is closed by
//! neighbours, however irregular the particles: the integration constraint that a kernel sum
//! meets only approximately (Chen et al. 2001, stabilised conforming nodal integration). Σ_k f_k
//! = 0 because each polygon closes (Σ ℓ n = 0), so the forces conserve momentum.

use rayon::prelude::*;

use super::SymTensor;
use super::consistent::add_block;

/// Sides of the polygon that stands for the clip disc.
const DISC_SIDES: usize = 32;

/// The label of a polygon edge no neighbour bounds.
const FREE: u32 = u32::MAX;

/// The Voronoi operator of `n` cells among cells and boundary particles (see the module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VoronoiOperator {
    /// Number of columns: all particles.
    cols: usize,
    /// Ā_i, the clipped polygon's area per cell, m².
    area: Vec<f64>,
    /// Whether neighbours close cell i's polygon (no free face).
    exact: Vec<bool>,
    /// Cell i's entries are `start[i]..start[i + 1]` of `col` and `coef`: the vectors β_ik of
    /// G_i = Σ_k u_k ⊗ β_ik, 1/m.
    start: Vec<usize>,
    col: Vec<u32>,
    coef: Vec<[f64; 2]>,
    /// The transpose: cell k's entries are `t_start[k]..t_start[k + 1]` of `t_row`, `t_coef`.
    t_start: Vec<usize>,
    t_row: Vec<u32>,
    t_coef: Vec<[f64; 2]>,
}

impl VoronoiOperator {
    /// The operator for the `n` cells that are the first of the particles at (`x`, `y`) (the
    /// others, boundary particles, bound the cells' polygons and lend their velocities, but
    /// have no rows). Polygons are clipped to discs of radius `radius`; `candidates(i)` lists
    /// (ascending) every particle within 2 `radius` of cell i (it may list i itself and
    /// farther particles). Faces with particles from `midpoint_from` on take the mean
    /// ½(u_i + u_k) alone, without the centroid term (no-slip walls, whose mirrored velocity
    /// field is not linear along the wall).
    pub fn new<'a, F>(
        n: usize,
        x: &[f64],
        y: &[f64],
        radius: f64,
        candidates: F,
        midpoint_from: usize,
    ) -> Self
    where
        F: Fn(usize) -> &'a [u32] + Sync,
    {
        let cols = x.len();
        let rows: Vec<Row> = (0..n)
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|i| row(i, x, y, radius, candidates(i), midpoint_from))
            .collect();
        let mut op = VoronoiOperator {
            cols,
            start: Vec::with_capacity(n + 1),
            ..Default::default()
        };
        op.start.push(0);
        for r in rows {
            op.area.push(r.area);
            op.exact.push(r.exact);
            for (k, b) in r.entries {
                op.col.push(k);
                op.coef.push(b);
            }
            op.start.push(op.col.len());
        }
        // the transpose, rows ascending within each column
        let mut count = vec![0usize; cols + 1];
        for &k in &op.col {
            count[k as usize + 1] += 1;
        }
        for k in 0..cols {
            count[k + 1] += count[k];
        }
        op.t_start = count.clone();
        op.t_row = vec![0; op.col.len()];
        op.t_coef = vec![[0.0; 2]; op.col.len()];
        for i in 0..n {
            for p in op.start[i]..op.start[i + 1] {
                let k = op.col[p] as usize;
                let q = count[k];
                count[k] += 1;
                op.t_row[q] = i as u32;
                op.t_coef[q] = op.coef[p];
            }
        }
        op
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.area.len()
    }

    /// Whether there are no cells.
    pub fn is_empty(&self) -> bool {
        self.area.is_empty()
    }

    /// Ā_i per cell, m².
    pub fn areas(&self) -> &[f64] {
        &self.area
    }

    /// Whether cell i is exact for linear fields: neighbours (cells or walls) close its
    /// polygon; a free face takes the cell's own velocity.
    pub fn is_exact(&self, i: usize) -> bool {
        self.exact[i]
    }

    /// The velocity gradients G_i as (∂u/∂x, ∂u/∂y, ∂v/∂x, ∂v/∂y), 1/s, for the cells'
    /// velocities (`u`, `v`).
    pub fn velocity_gradients(&self, u: &[f64], v: &[f64]) -> Vec<[f64; 4]> {
        assert!(
            u.len() >= self.cols && v.len() >= self.cols,
            "one velocity per column"
        );
        (0..self.len())
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|i| {
                let mut g = [0.0; 4];
                for p in self.start[i]..self.start[i + 1] {
                    let (k, b) = (self.col[p] as usize, self.coef[p]);
                    g[0] += u[k] * b[0];
                    g[1] += u[k] * b[1];
                    g[2] += v[k] * b[0];
                    g[3] += v[k] * b[1];
                }
                g
            })
            .collect()
    }

    /// The strain rates of the cells, 1/s.
    pub fn strain_rates(&self, u: &[f64], v: &[f64]) -> Vec<SymTensor> {
        self.velocity_gradients(u, v)
            .into_iter()
            .map(|g| SymTensor {
                xx: g[0],
                yy: g[3],
                xy: 0.5 * (g[1] + g[2]),
            })
            .collect()
    }

    /// The force f_k = −Σ_i Ā_i σ_i β_ik on every cell of the cells' stresses `stress` (N/m),
    /// N: the negative adjoint of [`VoronoiOperator::strain_rates`].
    pub fn forces(&self, stress: &[SymTensor]) -> Vec<[f64; 2]> {
        assert_eq!(stress.len(), self.len(), "one stress per cell");
        (0..self.cols)
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|k| {
                let mut f = [0.0; 2];
                for q in self.t_start[k]..self.t_start[k + 1] {
                    let i = self.t_row[q] as usize;
                    let t = stress[i].dot(self.t_coef[q]);
                    f[0] -= self.area[i] * t[0];
                    f[1] -= self.area[i] * t[1];
                }
                f
            })
            .collect()
    }

    /// The 2×2 diagonal blocks ∂f_k/∂u_k of the force of the cells' linear viscous stresses
    /// (per cell `(ζ_i, η_i)` in `visc`), as the symmetric negative semi-definite (xx, yy, xy),
    /// N s/m.
    pub fn viscous_diagonal(&self, visc: &[(f64, f64)]) -> Vec<SymTensor> {
        assert_eq!(visc.len(), self.len(), "one viscosity per cell");
        (0..self.cols)
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|k| {
                let mut d = SymTensor::default();
                for q in self.t_start[k]..self.t_start[k + 1] {
                    let i = self.t_row[q] as usize;
                    add_block(&mut d, self.area[i], visc[i], self.t_coef[q]);
                }
                SymTensor {
                    xx: -d.xx,
                    yy: -d.yy,
                    xy: -d.xy,
                }
            })
            .collect()
    }

    /// Cell i's row of the gradient, G_i = Σ_k u_k ⊗ β_ik: its columns k (ascending, over all
    /// particles) and the vectors β_ik, 1/m. The stress power weighs the row with Ā_i
    /// ([`VoronoiOperator::areas`]).
    pub fn row(&self, i: usize) -> (&[u32], &[[f64; 2]]) {
        let r = self.start[i]..self.start[i + 1];
        (&self.col[r.clone()], &self.coef[r])
    }

    /// Σ_i Ā_i σ_i:ε̇_i over the cells, W.
    pub fn dissipation(&self, stress: &[SymTensor], strain: &[SymTensor]) -> f64 {
        stress
            .iter()
            .zip(strain)
            .zip(&self.area)
            .map(|((s, e), a)| a * s.ddot(*e))
            .sum()
    }
}

/// One cell's part of [`VoronoiOperator::new`].
struct Row {
    area: f64,
    exact: bool,
    entries: Vec<(u32, [f64; 2])>,
}

/// Cell i's polygon area and entries (k, β_ik), k ascending: G_i = S/Ā with the module docs'
/// sums, and whether no free face bounds it.
fn row(i: usize, x: &[f64], y: &[f64], radius: f64, cand: &[u32], midpoint_from: usize) -> Row {
    let xi = [x[i], y[i]];
    let poly = clipped_cell(
        radius,
        cand.iter().filter_map(|&k| {
            let ku = k as usize;
            let d = [x[ku] - xi[0], y[ku] - xi[1]];
            let r2 = d[0] * d[0] + d[1] * d[1];
            (ku != i && r2 > 0.0 && r2 < 4.0 * radius * radius).then_some((k, d))
        }),
    );
    let m = poly.len();
    let mut area = 0.0;
    for e in 0..m {
        let (p, q) = (poly[e].0, poly[(e + 1) % m].0);
        area += 0.5 * (p[0] * q[1] - q[0] * p[1]);
    }
    // S = Σ_k u_k ⊗ s_k: the cell's own vector and one per face neighbour
    let mut own = [0.0; 2];
    let mut entries: Vec<(u32, [f64; 2])> = vec![];
    let mut free = false;
    for e in 0..m {
        let (p, label) = poly[e];
        let q = poly[(e + 1) % m].0;
        let len = (q[0] - p[0]).hypot(q[1] - p[1]);
        if len == 0.0 {
            continue;
        }
        let f = [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])];
        if label == FREE {
            let nrm = [(q[1] - p[1]) / len, -(q[0] - p[0]) / len];
            own[0] += len * nrm[0];
            own[1] += len * nrm[1];
            free = true;
            continue;
        }
        let k = label as usize;
        let d = [x[k] - xi[0], y[k] - xi[1]];
        let r = d[0].hypot(d[1]);
        let nrm = [d[0] / r, d[1] / r];
        // the face centroid's offset from the pair's midpoint, except on midpoint faces
        let c = if k >= midpoint_from {
            [0.0; 2]
        } else {
            [f[0] - 0.5 * d[0], f[1] - 0.5 * d[1]]
        };
        own[0] += len * (0.5 * nrm[0] - c[0] / r);
        own[1] += len * (0.5 * nrm[1] - c[1] / r);
        entries.push((
            label,
            [
                len * (0.5 * nrm[0] + c[0] / r),
                len * (0.5 * nrm[1] + c[1] / r),
            ],
        ));
    }
    // G = S / Ā: exact for linear fields where neighbours close the polygon (there the sum of
    // the centroid terms is symmetric and Springel's form equals Gauss's)
    let apply = |c: [f64; 2]| [c[0] / area, c[1] / area];
    let mut out: Vec<(u32, [f64; 2])> = entries.iter().map(|&(k, c)| (k, apply(c))).collect();
    out.push((i as u32, apply(own)));
    out.sort_by_key(|e| e.0);
    Row {
        area,
        exact: !free,
        entries: out,
    }
}

/// The Voronoi polygon of a generator at the origin (coordinates relative to `xi`, returned
/// relative to it too) among the generators at offsets `others` (label, offset), clipped to
/// the regular polygon of [`DISC_SIDES`] sides inscribed in the disc of radius `radius`:
/// counter-clockwise vertices, each with the label of the edge that leaves it (the neighbour
/// whose bisector it lies on, or [`FREE`]).
fn clipped_cell(
    radius: f64,
    others: impl Iterator<Item = (u32, [f64; 2])>,
) -> Vec<([f64; 2], u32)> {
    let mut poly: Vec<([f64; 2], u32)> = (0..DISC_SIDES)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / DISC_SIDES as f64;
            ([radius * a.cos(), radius * a.sin()], FREE)
        })
        .collect();
    for (label, d) in others {
        // keep x·d ≤ |d|²/2
        let h = 0.5 * (d[0] * d[0] + d[1] * d[1]);
        let side = |p: [f64; 2]| p[0] * d[0] + p[1] * d[1] - h;
        if poly.iter().all(|(p, _)| side(*p) <= 0.0) {
            continue;
        }
        let m = poly.len();
        let mut out = Vec::with_capacity(m + 1);
        for e in 0..m {
            let (p, lab) = poly[e];
            let q = poly[(e + 1) % m].0;
            let (sp, sq) = (side(p), side(q));
            if sp <= 0.0 {
                out.push((p, lab));
                if sq > 0.0 {
                    let t = sp / (sp - sq);
                    out.push(([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])], label));
                }
            } else if sq <= 0.0 {
                let t = sp / (sp - sq);
                out.push(([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])], lab));
            }
        }
        poly = out;
        if poly.len() < 3 {
            break;
        }
    }
    poly
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::numeric::test_rng as rng;

    /// Particles on a jittered 12 × 12 lattice of spacing 1 (jitter ±`jitter`), every one a row.
    fn jittered(jitter: f64, seed: &mut u64) -> (Vec<f64>, Vec<f64>) {
        let (mut x, mut y) = (vec![], vec![]);
        for i in 0..12 {
            for j in 0..12 {
                x.push(i as f64 + jitter * rng(seed));
                y.push(j as f64 + jitter * rng(seed));
            }
        }
        (x, y)
    }

    fn operator(x: &[f64], y: &[f64], radius: f64) -> VoronoiOperator {
        let all: Vec<u32> = (0..x.len() as u32).collect();
        VoronoiOperator::new(x.len(), x, y, radius, |_| &all, x.len())
    }

    #[test]
    fn linear_fields_are_exact_on_every_closed_polygon() {
        let mut seed = 7;
        let (x, y) = jittered(0.35, &mut seed);
        let op = operator(&x, &y, 1.0);
        let (a, b, c, d) = (0.3, -1.1, 0.7, 0.2);
        let u: Vec<f64> = x.iter().zip(&y).map(|(x, y)| 2.0 + a * x + b * y).collect();
        let v: Vec<f64> = x
            .iter()
            .zip(&y)
            .map(|(x, y)| -1.0 + c * x + d * y)
            .collect();
        let mut inexact = vec![];
        for (i, g) in op.velocity_gradients(&u, &v).iter().enumerate() {
            if !op.is_exact(i) {
                inexact.push(i);
                continue;
            }
            for (got, want) in g.iter().zip([a, b, c, d]) {
                assert!((got - want).abs() < 1e-12, "particle {i}: {g:?}");
            }
        }
        // only the outline's polygons reach the clip disc
        assert!(
            inexact
                .iter()
                .all(|i| i / 12 == 0 || i / 12 == 11 || i % 12 == 0 || i % 12 == 11),
            "{inexact:?}"
        );
    }

    #[test]
    fn a_uniform_stress_moves_no_closed_polygon_and_the_forces_sum_to_zero() {
        let mut seed = 11;
        let (x, y) = jittered(0.4, &mut seed);
        let op = operator(&x, &y, 1.0);
        let s = SymTensor {
            xx: -3.0,
            yy: 1.5,
            xy: 0.8,
        };
        let f = op.forces(&vec![s; x.len()]);
        let total = f.iter().fold([0.0; 2], |t, f| [t[0] + f[0], t[1] + f[1]]);
        assert!(
            total[0].abs() < 1e-12 && total[1].abs() < 1e-12,
            "{total:?}"
        );
        // the inner 8 × 8 have polygons closed by neighbours
        for i in 2..10 {
            for j in 2..10 {
                let k = 12 * i + j;
                assert!(
                    f[k][0].abs() < 1e-12 && f[k][1].abs() < 1e-12,
                    "{k}: {:?}",
                    f[k]
                );
            }
        }
        // the edge carries the traction: Σ over the boundary cells of f equals −∮σ·n, which
        // is zero for a uniform stress round the closed outline, checked above as the total
        let edge: f64 = f.iter().map(|f| f[0].abs() + f[1].abs()).sum();
        assert!(edge > 1.0, "the outline cells carry the edge traction");
    }

    #[test]
    fn the_force_is_the_negative_adjoint_of_the_strain_rate() {
        let mut seed = 3;
        let (x, y) = jittered(0.3, &mut seed);
        let op = operator(&x, &y, 1.0);
        let n = x.len();
        let u: Vec<f64> = (0..n).map(|_| rng(&mut seed) - 0.5).collect();
        let v: Vec<f64> = (0..n).map(|_| rng(&mut seed) - 0.5).collect();
        let stress: Vec<SymTensor> = (0..n)
            .map(|_| SymTensor {
                xx: rng(&mut seed) - 0.5,
                yy: rng(&mut seed) - 0.5,
                xy: rng(&mut seed) - 0.5,
            })
            .collect();
        let f = op.forces(&stress);
        let power: f64 = (0..n).map(|k| u[k] * f[k][0] + v[k] * f[k][1]).sum();
        let d = op.dissipation(&stress, &op.strain_rates(&u, &v));
        assert!(
            (power + d).abs() < 1e-12 * d.abs().max(1.0),
            "{power} vs {d}"
        );
        // and the diagonal blocks are those of the linear viscous law's force
        let visc: Vec<(f64, f64)> = (0..n).map(|_| (1.0 + rng(&mut seed), 0.5)).collect();
        let diag = op.viscous_diagonal(&visc);
        let k = 40;
        let mut e = vec![0.0; n];
        e[k] = 1.0;
        let z = vec![0.0; n];
        let fx = op.forces(
            &op.strain_rates(&e, &z)
                .iter()
                .zip(&visc)
                .map(|(e, v)| crate::sph::isotropic_viscous(*e, v.0, v.1))
                .collect::<Vec<_>>(),
        );
        assert!((fx[k][0] - diag[k].xx).abs() < 1e-12 && (fx[k][1] - diag[k].xy).abs() < 1e-12);
    }

    #[test]
    fn a_regular_lattice_tiles_the_plane_in_unit_squares() {
        let mut seed = 1;
        let (x, y) = jittered(0.0, &mut seed);
        let op = operator(&x, &y, 1.0);
        for i in 2..10 {
            for j in 2..10 {
                assert!((op.areas()[12 * i + j] - 1.0).abs() < 1e-12);
            }
        }
    }
}
