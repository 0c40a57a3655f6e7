//! The stress operator of a [`Geometry`] as a sparse matrix over the cells, for the implicit
//! solve's preconditioner: the force of linear viscous stresses, f = −K u, assembled from the
//! gradient's rows (exactly, with the boundary particles' ghost velocities folded into the
//! cells'), plus the hourglass control without its gradient terms (a graph Laplacian with the
//! pair coefficients 2κ_ij, which it equals for the 2Δx mode and exceeds for smooth fields).

use rayon::prelude::*;

use super::Geometry;
use crate::rheology::Viscosities;

/// A 2×2 block, row-major.
pub type Block = [[f64; 2]; 2];

/// A block-sparse matrix over the cells: per row its (column, 2×2 block), columns ascending
/// and each once.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BlockMatrix {
    /// The rows.
    pub rows: Vec<Vec<(u32, Block)>>,
}

impl BlockMatrix {
    /// K w, per cell.
    pub fn apply(&self, w: &[[f64; 2]]) -> Vec<[f64; 2]> {
        self.rows
            .par_iter()
            .with_min_len(crate::sph::PAR_MIN_LEN)
            .map(|row| {
                let mut out = [0.0; 2];
                for (k, b) in row {
                    let x = w[*k as usize];
                    out[0] += b[0][0] * x[0] + b[0][1] * x[1];
                    out[1] += b[1][0] * x[0] + b[1][1] * x[1];
                }
                out
            })
            .collect()
    }
}

/// The strain rate (xx, yy, xy) of a unit velocity along each axis at a particle, 3×2.
type StrainRow = [[f64; 2]; 3];

/// The strain-rate coefficients of the velocity T u (T a 2×2 map) entering the gradient
/// through c: G = (T u) ⊗ c, ε̇ = sym G.
fn strain_row(c: [f64; 2], t: Block) -> StrainRow {
    let mut s = [[0.0; 2]; 3];
    for g in 0..2 {
        s[0][g] = t[0][g] * c[0];
        s[1][g] = t[1][g] * c[1];
        s[2][g] = 0.5 * (t[0][g] * c[1] + t[1][g] * c[0]);
    }
    s
}

const IDENTITY: Block = [[1.0, 0.0], [0.0, 1.0]];

/// Merge entries with equal columns (sorted by column first, order otherwise kept).
fn merge<T: Copy>(mut v: Vec<(u32, T)>, add: impl Fn(&mut T, T)) -> Vec<(u32, T)> {
    v.sort_by_key(|e| e.0);
    let mut out: Vec<(u32, T)> = Vec::with_capacity(v.len());
    for (k, x) in v {
        match out.last_mut() {
            Some((j, y)) if *j == k => add(y, x),
            _ => out.push((k, x)),
        }
    }
    out
}

impl Geometry {
    /// The 2×2 map from the cell velocities to particle `p`'s: the identity for a cell, and
    /// for a boundary particle its ghost velocity's (see [`Geometry::velocities`], or the
    /// Voronoi walls' R_w u_owner), as (cell, map) terms.
    fn ghost_terms(&self, p: usize, released: &[bool]) -> Vec<(u32, Block)> {
        let n = self.n;
        if p < n {
            return vec![(p as u32, IDENTITY)];
        }
        let q = p - n;
        if let Some((input, _)) = &self.vor {
            return vec![(input.owner[q], self.reflection(q, released))];
        }
        let col = |e: [f64; 2]| self.wall_map(q, released[q], e);
        let (cx, cy) = (col([1.0, 0.0]), col([0.0, 1.0]));
        let qm = [[cx[0], cy[0]], [cx[1], cy[1]]];
        self.weights[q]
            .iter()
            .map(|&(k, w)| (k, qm.map(|r| r.map(|x| w * x))))
            .collect()
    }

    /// Cell i's strain-rate row over the cells, (cell, 3×2), and its weight in the stress
    /// power (Ā_i or V_i).
    fn cell_strain_row(&self, i: usize, released: &[bool]) -> (Vec<(u32, StrainRow)>, f64) {
        let (entries, weight): (Vec<(u32, [f64; 2])>, f64) = match &self.vor {
            Some((_, vor)) => {
                let (cols, coef) = vor.row(i);
                (
                    cols.iter().copied().zip(coef.iter().copied()).collect(),
                    vor.areas()[i],
                )
            }
            None => (self.op.gradient_row(i), self.op.volumes()[i]),
        };
        let mut terms = Vec::with_capacity(entries.len());
        for (p, c) in entries {
            for (k, t) in self.ghost_terms(p as usize, released) {
                terms.push((k, strain_row(c, t)));
            }
        }
        let add = |a: &mut StrainRow, b: StrainRow| {
            for r in 0..3 {
                for g in 0..2 {
                    a[r][g] += b[r][g];
                }
            }
        };
        (merge(terms, add), weight)
    }

    /// K with f = −K u the force on the cells of the isotropic linear viscous stresses with
    /// the per-particle (ζ, η) of `visc` (exact: f is [`Geometry::cell_forces`] of those
    /// stresses at [`Geometry::strain_rates_with`]), plus, with `hourglass` = (the cells'
    /// viscosities, c), the hourglass control's pair terms 2κ_ij (u_i − u_j) without the
    /// gradient corrections; symmetric positive semi-definite, N s/m per cell. With
    /// `tangent`, the cells' stresses are those of the tangent law C(ζ, η) − t tᵀ instead
    /// (t per cell, [`crate::rheology::Rheology::plastic_tangent`]).
    pub fn stress_matrix(
        &self,
        visc: &[(f64, f64)],
        released: &[bool],
        hourglass: Option<(&[Viscosities], f64)>,
        tangent: Option<&[[f64; 3]]>,
    ) -> BlockMatrix {
        let n = self.n;
        let rows: Vec<(Vec<(u32, StrainRow)>, f64)> = (0..n)
            .into_par_iter()
            .with_min_len(crate::sph::PAR_MIN_LEN)
            .map(|i| self.cell_strain_row(i, released))
            .collect();
        // where each cell appears: (row i, position in it), rows ascending
        let mut appears: Vec<Vec<(u32, u32)>> = vec![vec![]; n];
        for (i, (row, _)) in rows.iter().enumerate() {
            for (p, (k, _)) in row.iter().enumerate() {
                appears[*k as usize].push((i as u32, p as u32));
            }
        }
        let eta: Option<Vec<f64>> = hourglass.map(|(v, _)| self.shear(v));
        let out: Vec<Vec<(u32, Block)>> = (0..n)
            .into_par_iter()
            .with_min_len(crate::sph::PAR_MIN_LEN)
            .map(|k| {
                let mut terms: Vec<(u32, Block)> = vec![];
                for &(i, p) in &appears[k] {
                    let (row, w) = &rows[i as usize];
                    let (zeta, eta) = visc[i as usize];
                    // w D C, D = diag(1, 1, 2) the metric of (xx, yy, xy) in σ:ε̇
                    let mut dc = [
                        [zeta + eta, zeta - eta, 0.0],
                        [zeta - eta, zeta + eta, 0.0],
                        [0.0, 0.0, 4.0 * eta],
                    ];
                    // − D t tᵀ D... as (D t)(D t)ᵀ with D t = (t_xx, t_yy, 2 t_xy)
                    if let Some(t) = tangent.and_then(|t| t.get(i as usize)) {
                        let dt = [t[0], t[1], 2.0 * t[2]];
                        for (r, row) in dc.iter_mut().enumerate() {
                            for (c, x) in row.iter_mut().enumerate() {
                                *x -= dt[r] * dt[c];
                            }
                        }
                    }
                    let dc = dc.map(|r| r.map(|x| w * x));
                    let sk = row[p as usize].1;
                    // Sₖᵀ (w D C), 2×3
                    let mut left = [[0.0; 3]; 2];
                    for a in 0..2 {
                        for b in 0..3 {
                            left[a][b] = (0..3).map(|r| sk[r][a] * dc[r][b]).sum();
                        }
                    }
                    for (l, sl) in row {
                        let mut blk = [[0.0; 2]; 2];
                        for a in 0..2 {
                            for g in 0..2 {
                                blk[a][g] = (0..3).map(|b| left[a][b] * sl[b][g]).sum();
                            }
                        }
                        terms.push((*l, blk));
                    }
                }
                if let (Some(eta), Some((_, c))) = (&eta, hourglass) {
                    for (j, g) in self.op.hourglass_pairs(k, n) {
                        let d = 2.0 * self.op.kappa(eta, c, k, j, g);
                        terms.push((k as u32, [[d, 0.0], [0.0, d]]));
                        terms.push((j as u32, [[-d, 0.0], [0.0, -d]]));
                    }
                }
                merge(terms, |a: &mut Block, b: Block| {
                    for r in 0..2 {
                        for g in 0..2 {
                            a[r][g] += b[r][g];
                        }
                    }
                })
            })
            .collect();
        BlockMatrix { rows: out }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{WALLS_AND_GRADIENTS, geometry_of, pack, random_velocities};
    use crate::base::numeric::test_rng as rng;
    use crate::sph::{SymTensor, isotropic_viscous};

    /// The assembled K reproduces the matrix-free force of linear viscous stresses, and of
    /// Newton's tangent law, to rounding, on jittered packs in a box with walls holding and
    /// releasing the ice, for both wall rules and both gradients; and it is symmetric.
    #[test]
    fn the_assembled_stress_matrix_is_the_operator() {
        let mut seed = 11u64;
        for (wall, grad) in WALLS_AND_GRADIENTS {
            let init = pack(wall, grad, &mut seed);
            let g = geometry_of(&init);
            let n = init.cells.len();
            let np = g.vol.len();
            // the boundary particles hold no stress (Geometry::stresses)
            let visc: Vec<(f64, f64)> = (0..np)
                .map(|p| {
                    let z = 1e12 * (1.5 + rng(&mut seed));
                    if p < n { (z, 0.25 * z) } else { (0.0, 0.0) }
                })
                .collect();
            // Newton's plastic tangents t, |t|² up to ζ/2 (C − t tᵀ stays positive)
            let tangent: Vec<[f64; 3]> = (0..n)
                .map(|i| {
                    let s = (0.5 * visc[i].0).sqrt() / 3f64.sqrt();
                    [s * rng(&mut seed), s * rng(&mut seed), s * rng(&mut seed)]
                })
                .collect();
            let mut released_some = false;
            for case in 0..6 {
                let (u, v) = random_velocities(n, case, &mut seed);
                let released = g.released(&u, &v);
                released_some |= released.iter().any(|&r| r);
                let strain = g.strain_rates_with(&u, &v, &released);
                // the odd cases with the tangent law σ = C ε̇ − t (t : ε̇)
                let newton = case % 2 == 1;
                let stress: Vec<SymTensor> = strain
                    .iter()
                    .zip(&visc)
                    .enumerate()
                    .map(|(p, (e, (z, h)))| {
                        let mut s = isotropic_viscous(*e, *z, *h);
                        if let (true, Some(t)) = (newton, tangent.get(p)) {
                            let te = t[0] * e.xx + t[1] * e.yy + 2.0 * t[2] * e.xy;
                            s.xx -= t[0] * te;
                            s.yy -= t[1] * te;
                            s.xy -= t[2] * te;
                        }
                        s
                    })
                    .collect();
                let f = g.cell_forces(&stress, &released);
                let k = g.stress_matrix(&visc, &released, None, newton.then_some(&tangent[..]));
                let w: Vec<[f64; 2]> = u.iter().zip(&v).map(|(a, b)| [*a, *b]).collect();
                let ku = k.apply(&w);
                let scale = f.iter().map(|f| f[0].hypot(f[1])).fold(0.0, f64::max);
                assert!(scale > 0.0);
                for (a, b) in f.iter().zip(&ku) {
                    for c in 0..2 {
                        assert!(
                            (a[c] + b[c]).abs() < 1e-9 * scale,
                            "{wall:?} {grad:?}: f = {a:?}, −K u = {:?}",
                            [-b[0], -b[1]]
                        );
                    }
                }
                // symmetric
                for (i, row) in k.rows.iter().enumerate() {
                    for (j, b) in row {
                        let t = k.rows[*j as usize]
                            .iter()
                            .find(|(c, _)| *c as usize == i)
                            .expect("a symmetric pattern")
                            .1;
                        let big = b.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
                        for r in 0..2 {
                            for c in 0..2 {
                                assert!((b[r][c] - t[c][r]).abs() <= 1e-12 * big.max(1e-300));
                            }
                        }
                    }
                }
            }
            assert!(released_some, "{wall:?} {grad:?}: no wall released the ice");
        }
    }
}
