//! The consistent, dissipative SPH operator pair: corrected strain rates and the stress force
//! that is their exact negative adjoint. It is the core of a future `sph.scheme = "consistent"`
//! beside the paper's sums (§2.3 and the four-point stress scheme of §4.1); nothing in the model
//! uses it yet.
//!
//! # The operator
//!
//! Particles i have positions x_i and volumes V_i (cell areas, m²). The neighbours N(i) of i are
//! every other particle within the kernel's support radius r_s (a radius query, so j ∈ N(i)
//! exactly when i ∈ N(j)); ∇W_ij = ∇_{x_i} W(|x_i − x_j|), so ∇W_ji = −∇W_ij.
//!
//! - **Corrected gradients** (Bonet & Lok 1999): g_ij = L_i ∇W_ij with L_i = M_i⁻¹,
//!   M_i = Σ_j V_j ∇W_ij ⊗ (x_j − x_i). Then Σ_j V_j (f_j − f_i) g_ij = ∇f for every linear f.
//!   M_i = −Σ_j V_j g(r_ij) r_ij ⊗ r_ij (g < 0) is symmetric, positive semi-definite,
//!   dimensionless, and close to the identity in a full neighbourhood (about I/2 at a straight
//!   edge of the set). **Guard:** where its smaller eigenvalue is below [`MIN_EIGENVALUE`] (too
//!   few neighbours, or all nearly on one line) the particle keeps the uncorrected gradient,
//!   L_i = I; [`ConsistentOperator::is_corrected`] tells which. Such a particle's strain rates
//!   are not exact for linear fields; everything below still holds for it.
//! - **Strain rate**: ε̇_i(u) = sym G_i, G_i = Σ_j V_j (u_j − u_i) ⊗ g_ij, i.e.
//!   G_i,αβ = Σ_j V_j (u_j − u_i)_α g_ij,β ≈ ∂u_α/∂x_β.
//! - **Stress force**, the negative adjoint of ε̇. With symmetric stresses σ_i, take the stress
//!   power P(u) = Σ_i V_i σ_i : ε̇_i(u) = Σ_i V_i Σ_j V_j (u_j − u_i) · (σ_i g_ij), linear in u.
//!   Its derivative in u_k collects the terms with i = k and those with j = k:
//!
//!   ∂P/∂u_k = −Σ_j V_k V_j σ_k g_kj + Σ_i V_i V_k σ_i g_ik,
//!
//!   so f_k = −∂P/∂u_k = Σ_j V_k V_j (σ_k g_kj − σ_j g_jk) = V_k Σ_j V_j (σ_k L_k + σ_j L_j) ∇W_kj,
//!   using g_jk = −L_j ∇W_kj. The pair (k, j) puts V_k V_j (σ_k L_k + σ_j L_j) ∇W_kj on k and
//!   its negative on j, so Σ_k f_k = 0 (momentum); and since P is linear in u,
//!   Σ_k u_k · f_k = −P(u) = −Σ_i V_i σ_i : ε̇_i, whatever the σ_i. A law with σ : ε̇ ≥ 0 at
//!   every particle therefore only dissipates. Where every particle is corrected, a rigid
//!   rotation has ε̇ = 0 exactly, so P = 0 for it and the total torque Σ_k x_k × f_k vanishes
//!   too (angular momentum).
//!
//! f_k is a force (N, with σ in N/m); f_k / V_k is the stress divergence per unit area.
//!
//! # Fixed particles
//!
//! Coastal or boundary points with u = 0 enter as ordinary particles: the caller puts them in
//! the set with their own volume (the area each stands for), u = 0, and a stress. Their force
//! is the reaction on the boundary and is not applied to anything; the forces on the mobile
//! particles still sum with it to zero. Because u = 0 there, Σ_mobile u_k · f_k = −P(u) still
//! holds, and P includes the fixed particles' own V σ : ε̇ (their strain rate sees the ice next
//! to them). The operator stays dissipative when their stress comes from a dissipative law at
//! their own ε̇ (e.g. the viscous-plastic law with their h and A); a stress set otherwise (a
//! constant pressure, say) can feed energy in.
//!
//! # Evaluation
//!
//! [`ConsistentOperator::new`] finds the neighbours (a k-d tree radius query) and the L_i;
//! [`ConsistentOperator::strain_rates`], [`ConsistentOperator::forces`] and
//! [`ConsistentOperator::evaluate`] (both in one pass) then run in parallel over particles, each
//! summing over its own neighbour list in index order, so the results do not depend on the
//! number of threads, bit for bit.
//!
//! # What remains for `sph.scheme = "consistent"`
//!
//! Wiring into the dynamics (strain rates, the rheology at each particle, f_k / (V_k ρ h_k) in
//! the momentum balance, neighbour lists with a skin between rebuilds); the coastal points as
//! fixed particles with their h and A; a continuity choice for h and A consistent with the same
//! gradients; and a ridging test that the pack converges, thickens and stops without gaining
//! energy.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::Kernel;

/// The smallest eigenvalue of M_i (dimensionless, ≈ 1 in a full neighbourhood) with which a
/// particle's gradient is corrected; below it L_i = I (see the module docs).
pub const MIN_EIGENVALUE: f64 = 1e-2;

/// A symmetric 2×2 tensor (a strain rate in 1/s or a stress in N/m); its components map
/// one-to-one onto the rheology's strain rates and stresses.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SymTensor {
    /// xx component.
    pub xx: f64,
    /// yy component.
    pub yy: f64,
    /// xy (= yx) component.
    pub xy: f64,
}

impl SymTensor {
    /// The double contraction a : b = a_xx b_xx + a_yy b_yy + 2 a_xy b_xy.
    #[inline]
    pub fn ddot(self, b: SymTensor) -> f64 {
        self.xx * b.xx + self.yy * b.yy + 2.0 * self.xy * b.xy
    }

    /// The tensor times a vector.
    #[inline]
    pub fn dot(self, v: [f64; 2]) -> [f64; 2] {
        [
            self.xx * v[0] + self.xy * v[1],
            self.xy * v[0] + self.yy * v[1],
        ]
    }
}

/// Strain rates and forces of one [`ConsistentOperator::evaluate`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Evaluation {
    /// ε̇_i per particle, 1/s.
    pub strain: Vec<SymTensor>,
    /// f_k per particle, N (with σ in N/m); f_k / V_k is the stress divergence, N/m².
    pub force: Vec<[f64; 2]>,
}

/// The consistent operator pair on a fixed set of particles (see the module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConsistentOperator {
    /// V_i, m².
    vol: Vec<f64>,
    /// Particle i's pairs are `start[i]..start[i + 1]` of `nbr` and `dw`.
    start: Vec<usize>,
    /// Neighbour indices, ascending per particle.
    nbr: Vec<u32>,
    /// ∇W_ij = ∇_{x_i} W(|x_i − x_j|) per pair, 1/m³.
    dw: Vec<[f64; 2]>,
    /// L_i as the symmetric (xx, yy, xy).
    corr: Vec<SymTensor>,
    /// Whether L_i = M_i⁻¹ (else the identity).
    corrected: Vec<bool>,
}

impl ConsistentOperator {
    /// The operator for particles at (`x`, `y`) with volumes `vol`, neighbours within `radius`
    /// of each other under kernel `kern` (a [`super::Wendland`] with `radius` its support, so
    /// the kernel vanishes at the cut).
    pub fn new<K: Kernel>(kern: &K, radius: f64, x: &[f64], y: &[f64], vol: &[f64]) -> Self {
        let n = x.len();
        assert!(
            y.len() == n && vol.len() == n,
            "x, y and vol differ in length"
        );
        if n == 0 {
            return ConsistentOperator {
                start: vec![0],
                ..Default::default()
            };
        }
        let entries: Vec<[f64; 2]> = x.iter().zip(y).map(|(&a, &b)| [a, b]).collect();
        let tree: ImmutableKdTree<f64, 2> =
            ImmutableKdTree::new_from_slice(&entries).expect("fewer than 2^32 points");
        let r2max = radius * radius;
        let per: Vec<(Vec<(u32, [f64; 2])>, SymTensor, bool)> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut js: Vec<u32> = tree
                    .query(&entries[i])
                    .within::<SquaredEuclidean<f64>>(r2max)
                    .execute()
                    .into_iter()
                    .map(|r| r.item)
                    .filter(|&j| j as usize != i)
                    .collect();
                js.sort_unstable();
                let mut m = SymTensor::default();
                let pairs: Vec<(u32, [f64; 2])> = js
                    .into_iter()
                    .map(|j| {
                        let ju = j as usize;
                        let (dx, dy) = (x[i] - x[ju], y[i] - y[ju]);
                        let (_, g) = kern.w_grad(dx * dx + dy * dy);
                        // M += V_j ∇W ⊗ (x_j − x_i) = −V_j g r ⊗ r, r = x_i − x_j
                        let c = -vol[ju] * g;
                        m.xx += c * dx * dx;
                        m.yy += c * dy * dy;
                        m.xy += c * dx * dy;
                        (j, [g * dx, g * dy])
                    })
                    .collect();
                let (l, ok) = invert_guarded(m);
                (pairs, l, ok)
            })
            .collect();
        let mut op = ConsistentOperator {
            vol: vol.to_vec(),
            start: Vec::with_capacity(n + 1),
            nbr: Vec::new(),
            dw: Vec::new(),
            corr: Vec::with_capacity(n),
            corrected: Vec::with_capacity(n),
        };
        op.start.push(0);
        for (pairs, l, ok) in per {
            for (j, d) in pairs {
                op.nbr.push(j);
                op.dw.push(d);
            }
            op.start.push(op.nbr.len());
            op.corr.push(l);
            op.corrected.push(ok);
        }
        op
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.vol.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.vol.is_empty()
    }

    /// The neighbours of particle `i`, ascending (itself excluded).
    pub fn neighbours(&self, i: usize) -> &[u32] {
        &self.nbr[self.start[i]..self.start[i + 1]]
    }

    /// Whether particle `i` has the corrected gradient (else the uncorrected one: too few or
    /// nearly collinear neighbours).
    pub fn is_corrected(&self, i: usize) -> bool {
        self.corrected[i]
    }

    /// The strain rates ε̇_i of the velocity (`u`, `v`), m/s.
    pub fn strain_rates(&self, u: &[f64], v: &[f64]) -> Vec<SymTensor> {
        self.check_len(u.len());
        self.check_len(v.len());
        (0..self.len())
            .into_par_iter()
            .map(|i| self.pair_sums(i, Some((u, v)), None).0)
            .collect()
    }

    /// The forces f_k of the per-particle stresses `stress`, N/m (the negative adjoint of
    /// [`ConsistentOperator::strain_rates`]).
    pub fn forces(&self, stress: &[SymTensor]) -> Vec<[f64; 2]> {
        self.check_len(stress.len());
        (0..self.len())
            .into_par_iter()
            .map(|i| self.pair_sums(i, None, Some(stress)).1)
            .collect()
    }

    /// The strain rates of (`u`, `v`) and the forces of `stress`, in one pass over the pairs.
    pub fn evaluate(&self, u: &[f64], v: &[f64], stress: &[SymTensor]) -> Evaluation {
        self.check_len(u.len());
        self.check_len(v.len());
        self.check_len(stress.len());
        let (strain, force) = (0..self.len())
            .into_par_iter()
            .map(|i| self.pair_sums(i, Some((u, v)), Some(stress)))
            .unzip();
        Evaluation { strain, force }
    }

    fn check_len(&self, n: usize) {
        assert_eq!(
            n,
            self.len(),
            "a field's length differs from the particles'"
        );
    }

    /// ε̇_i (if velocities are given) and f_i (if stresses are), over i's pairs in order.
    #[inline]
    fn pair_sums(
        &self,
        i: usize,
        vel: Option<(&[f64], &[f64])>,
        stress: Option<&[SymTensor]>,
    ) -> (SymTensor, [f64; 2]) {
        let li = self.corr[i];
        let mut grad = [0.0; 4]; // G_xx, G_xy, G_yx, G_yy
        let mut f = [0.0; 2];
        for p in self.start[i]..self.start[i + 1] {
            let j = self.nbr[p] as usize;
            let dw = self.dw[p];
            let vj = self.vol[j];
            let gij = li.dot(dw);
            if let Some((u, v)) = vel {
                let (du, dv) = (vj * (u[j] - u[i]), vj * (v[j] - v[i]));
                grad[0] += du * gij[0];
                grad[1] += du * gij[1];
                grad[2] += dv * gij[0];
                grad[3] += dv * gij[1];
            }
            if let Some(s) = stress {
                // σ_i L_i ∇W_ij + σ_j L_j ∇W_ij = σ_i g_ij − σ_j g_ji
                let a = s[i].dot(gij);
                let b = s[j].dot(self.corr[j].dot(dw));
                f[0] += vj * (a[0] + b[0]);
                f[1] += vj * (a[1] + b[1]);
            }
        }
        let vi = self.vol[i];
        (
            SymTensor {
                xx: grad[0],
                yy: grad[3],
                xy: 0.5 * (grad[1] + grad[2]),
            },
            [vi * f[0], vi * f[1]],
        )
    }
}

/// M⁻¹ of a symmetric positive semi-definite M, or the identity (and `false`) where M's smaller
/// eigenvalue is below [`MIN_EIGENVALUE`].
fn invert_guarded(m: SymTensor) -> (SymTensor, bool) {
    let half_tr = 0.5 * (m.xx + m.yy);
    let rad = (0.25 * (m.xx - m.yy).powi(2) + m.xy * m.xy).sqrt();
    let lmin = half_tr - rad;
    let det = m.xx * m.yy - m.xy * m.xy;
    if lmin.is_nan() || lmin < MIN_EIGENVALUE || det <= 0.0 {
        return (
            SymTensor {
                xx: 1.0,
                yy: 1.0,
                xy: 0.0,
            },
            false,
        );
    }
    (
        SymTensor {
            xx: m.yy / det,
            yy: m.xx / det,
            xy: -m.xy / det,
        },
        true,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::Wendland;
}
