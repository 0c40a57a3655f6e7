//! The consistent, dissipative SPH operator pair: corrected strain rates and the stress force
//! that is their exact negative adjoint, and the hourglass control of its zero-energy modes.
//! It is the core of `sph.scheme = "consistent"` (docs/model.md §13; the cells and boundary
//! particles are put together in `dynamics`), beside the paper's sums (§2.3 and the four-point
//! stress scheme of §4.1).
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

/// A per-particle tensor the force sums apply to a vector: a symmetric [`SymTensor`] or a
/// general (xx, xy, yx, yy).
trait Tensor: Sync {
    fn apply(&self, g: [f64; 2]) -> [f64; 2];
}

impl Tensor for SymTensor {
    #[inline]
    fn apply(&self, g: [f64; 2]) -> [f64; 2] {
        self.dot(g)
    }
}

impl Tensor for [f64; 4] {
    #[inline]
    fn apply(&self, g: [f64; 2]) -> [f64; 2] {
        [
            self[0] * g[0] + self[1] * g[1],
            self[2] * g[0] + self[3] * g[1],
        ]
    }
}

/// The symmetric part of a full gradient (∂u/∂x, ∂u/∂y, ∂v/∂x, ∂v/∂y): the strain rate.
fn sym(g: [f64; 4]) -> SymTensor {
    SymTensor {
        xx: g[0],
        yy: g[3],
        xy: 0.5 * (g[1] + g[2]),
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
    /// g_ij = (dW/dr)/r per pair (negative inside the support), 1/m⁴: ∇W_ij = g_ij (x_i − x_j).
    gs: Vec<f64>,
    /// L_i as the symmetric (xx, yy, xy).
    corr: Vec<SymTensor>,
    /// L_i ∇W_ij and L_j ∇W_ij per pair (the corrected gradients every sum takes).
    gl: Vec<[f64; 2]>,
    gr: Vec<[f64; 2]>,
    /// Whether L_i = M_i⁻¹ (else the identity).
    corrected: Vec<bool>,
}

/// The hourglass control's pairs of the first `mobile` particles at fixed viscosities
/// ([`ConsistentOperator::hourglass_pairs_at`]): per particle, its partners j with the offset
/// r_ij = x_j − x_i and the coefficient κ_ij, (j, [r_x, r_y, κ]).
#[derive(Debug, Clone, Default)]
pub struct HourglassPairs {
    start: Vec<usize>,
    pairs: Vec<(u32, [f64; 3])>,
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
        let per: Vec<Row> = (0..n)
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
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
                let pairs: Vec<(u32, [f64; 2], f64)> = js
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
                        (j, [g * dx, g * dy], g)
                    })
                    .collect();
                let (l, ok) = invert_guarded(m);
                Row { pairs, l, ok }
            })
            .collect();
        let mut op = ConsistentOperator {
            vol: vol.to_vec(),
            start: Vec::with_capacity(n + 1),
            nbr: Vec::new(),
            dw: Vec::new(),
            gs: Vec::new(),
            corr: Vec::with_capacity(n),
            corrected: Vec::with_capacity(n),
            gl: Vec::new(),
            gr: Vec::new(),
        };
        op.start.push(0);
        for Row { pairs, l, ok } in per {
            for (j, d, g) in pairs {
                op.nbr.push(j);
                op.dw.push(d);
                op.gs.push(g);
            }
            op.start.push(op.nbr.len());
            op.corr.push(l);
            op.corrected.push(ok);
        }
        let (gl, gr) = (0..n)
            .flat_map(|i| (op.start[i]..op.start[i + 1]).map(move |p| (i, p)))
            .map(|(i, p)| {
                let d = op.dw[p];
                (op.corr[i].dot(d), op.corr[op.nbr[p] as usize].dot(d))
            })
            .unzip();
        op.gl = gl;
        op.gr = gr;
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
            .with_min_len(super::PAR_MIN_LEN)
            .map(|i| sym(self.pair_sums::<SymTensor>(i, Some((u, v)), None).0))
            .collect()
    }

    /// The forces f_k of the per-particle stresses `stress`, N/m (the negative adjoint of
    /// [`ConsistentOperator::strain_rates`]).
    pub fn forces(&self, stress: &[SymTensor]) -> Vec<[f64; 2]> {
        self.check_len(stress.len());
        (0..self.len())
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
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
            .with_min_len(super::PAR_MIN_LEN)
            .map(|i| {
                let (g, f) = self.pair_sums(i, Some((u, v)), Some(stress));
                (sym(g), f)
            })
            .unzip();
        Evaluation { strain, force }
    }

    /// The 2×2 diagonal blocks ∂f_k/∂u_k of the force of the linear viscous stresses
    /// σ_i = 2η_i ε̇_i + (ζ_i − η_i) tr(ε̇_i) I, per particle `(ζ_i, η_i)` in `visc`, as the
    /// symmetric negative semi-definite (xx, yy, xy), N s/m: the Jacobi part of an implicit
    /// solve's matrix. f = −K u with K_kl = Σ_i V_i ∂ε̇_i/∂u_k : C_i ∂ε̇_i/∂u_l, and ε̇_i depends
    /// on u_k through c = V_k g_ik for a neighbour i of k and c = −Σ_j V_j g_kj for i = k.
    pub fn viscous_diagonal(&self, visc: &[(f64, f64)]) -> Vec<SymTensor> {
        self.check_len(visc.len());
        (0..self.len())
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|k| {
                let vk = self.vol[k];
                let mut own = [0.0; 2];
                let mut d = SymTensor::default();
                for p in self.start[k]..self.start[k + 1] {
                    let i = self.nbr[p] as usize;
                    let gk = self.gl[p];
                    own[0] -= self.vol[i] * gk[0];
                    own[1] -= self.vol[i] * gk[1];
                    // g_ik = L_i ∇W_ik = −L_i ∇W_ki
                    let gi = self.gr[p];
                    add_block(&mut d, self.vol[i], visc[i], [-vk * gi[0], -vk * gi[1]]);
                }
                add_block(&mut d, vk, visc[k], own);
                SymTensor {
                    xx: -d.xx,
                    yy: -d.yy,
                    xy: -d.xy,
                }
            })
            .collect()
    }

    /// Particle i's row of the gradient in the form G_i = Σ_k u_k ⊗ c_ik: (j, V_j g_ij) for
    /// every neighbour j, in order, then (i, −Σ_j V_j g_ij). The stress power weighs the row
    /// with V_i.
    pub fn gradient_row(&self, i: usize) -> Vec<(u32, [f64; 2])> {
        let mut own = [0.0; 2];
        let mut row: Vec<(u32, [f64; 2])> = (self.start[i]..self.start[i + 1])
            .map(|p| {
                let j = self.nbr[p];
                let c = self.gl[p];
                let vj = self.vol[j as usize];
                own[0] -= vj * c[0];
                own[1] -= vj * c[1];
                (j, [vj * c[0], vj * c[1]])
            })
            .collect();
        row.push((i as u32, own));
        row
    }

    /// The hourglass control's pairs of particle i among the first `mobile`: (j, g_ij) for
    /// the neighbours j < `mobile` inside the support (their κ_ij is
    /// [`ConsistentOperator::kappa`]).
    pub fn hourglass_pairs(&self, i: usize, mobile: usize) -> impl Iterator<Item = (usize, f64)> {
        (self.start[i]..self.start[i + 1])
            .map(|p| (self.nbr[p] as usize, self.gs[p]))
            .filter(move |&(j, g)| j < mobile && g != 0.0)
    }

    /// The hourglass control's pair coefficient κ_ij = c (η_i + η_j)/2 V_i V_j |g_ij|, kg/s,
    /// for the per-particle viscosities `eta` and the pair's g_ij = `g` (≤ 0).
    pub fn kappa(&self, eta: &[f64], c: f64, i: usize, j: usize, g: f64) -> f64 {
        c * 0.5 * (eta[i] + eta[j]) * self.vol[i] * self.vol[j] * (-g)
    }

    /// V_i, m².
    pub fn volumes(&self) -> &[f64] {
        &self.vol
    }

    /// The full velocity gradients G_i = Σ_j V_j (u_j − u_i) ⊗ g_ij as (∂u/∂x, ∂u/∂y, ∂v/∂x,
    /// ∂v/∂y), 1/s.
    pub fn velocity_gradients(&self, u: &[f64], v: &[f64]) -> Vec<[f64; 4]> {
        self.check_len(u.len());
        self.check_len(v.len());
        (0..self.len())
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|i| self.pair_sums::<SymTensor>(i, Some((u, v)), None).0)
            .collect()
    }

    /// The hourglass (zero-energy-mode) control: the forces and the rate Φ of the dissipation
    /// Φ = ½ Σ_i Σ_{j∈N(i)} κ_ij |e_ij|², summed over ordered pairs of the first `mobile`
    /// particles, with e_ij = u_j − u_i − ½ (G_i + G_j)(x_j − x_i) the part of a pair's velocity
    /// difference the gradients do not explain, κ_ij = c (η_i + η_j)/2 V_i V_j |g_ij| (kg/s)
    /// for per-particle viscosities `eta` (kg/s). e vanishes for every quadratic field where
    /// the gradients are exact for it (symmetric neighbourhoods) and for every linear field,
    /// so the control leaves smooth flow alone, while the 2Δx mode, whose gradients vanish,
    /// is damped at the rate of the viscosity. The forces are f = −∂Φ/∂u exactly (through G
    /// too, by [`ConsistentOperator::forces_general`]), so Σ u·f = −2Φ ≤ 0 and they sum to
    /// zero.
    pub fn hourglass(
        &self,
        u: &[f64],
        v: &[f64],
        eta: &[f64],
        c: f64,
        mobile: usize,
    ) -> (Vec<[f64; 2]>, f64) {
        self.hourglass_with(&self.hourglass_pairs_at(eta, c, mobile), u, v)
    }

    /// The hourglass control's pairs at fixed viscosities `eta` and coefficient `c`
    /// ([`ConsistentOperator::hourglass`] as a linear map of the velocities, for an implicit
    /// solve's repeated applications): each pair's partner, offset r_ij and κ_ij, gathered
    /// once.
    pub fn hourglass_pairs_at(&self, eta: &[f64], c: f64, mobile: usize) -> HourglassPairs {
        self.check_len(eta.len());
        let mut hp = HourglassPairs {
            start: Vec::with_capacity(mobile.min(self.len()) + 1),
            pairs: Vec::new(),
        };
        hp.start.push(0);
        for i in 0..mobile.min(self.len()) {
            for p in self.start[i]..self.start[i + 1] {
                let j = self.nbr[p] as usize;
                let g = self.gs[p];
                if j >= mobile || g == 0.0 {
                    continue;
                }
                let r = [-self.dw[p][0] / g, -self.dw[p][1] / g];
                hp.pairs
                    .push((j as u32, [r[0], r[1], self.kappa(eta, c, i, j, g)]));
            }
            hp.start.push(hp.pairs.len());
        }
        hp
    }

    /// The forces of [`ConsistentOperator::hourglass`] with the pairs `hp` (of the same
    /// viscosities, coefficient and `mobile`), to the bit.
    pub fn hourglass_forces_at(&self, hp: &HourglassPairs, u: &[f64], v: &[f64]) -> Vec<[f64; 2]> {
        self.hourglass_with(hp, u, v).0
    }

    /// The hourglass control's forces and dissipation Φ with the pairs `hp`.
    fn hourglass_with(&self, hp: &HourglassPairs, u: &[f64], v: &[f64]) -> (Vec<[f64; 2]>, f64) {
        let grad = self.velocity_gradients(u, v);
        let mobile = hp.start.len() - 1;
        // per particle: the direct force Σ_j 2 κ e_ij, S_i = −Σ_j κ e_ij ⊗ r_ij and Φ_i
        let per: Vec<([f64; 2], [f64; 4], f64)> = (0..self.len())
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|i| {
                let (mut f, mut sm, mut phi) = ([0.0; 2], [0.0; 4], 0.0);
                if i >= mobile {
                    return (f, sm, phi);
                }
                let gi = grad[i];
                for &(j, [r0, r1, k]) in &hp.pairs[hp.start[i]..hp.start[i + 1]] {
                    let j = j as usize;
                    let gj = grad[j];
                    let e = [
                        u[j] - u[i] - 0.5 * ((gi[0] + gj[0]) * r0 + (gi[1] + gj[1]) * r1),
                        v[j] - v[i] - 0.5 * ((gi[2] + gj[2]) * r0 + (gi[3] + gj[3]) * r1),
                    ];
                    f[0] += 2.0 * k * e[0];
                    f[1] += 2.0 * k * e[1];
                    sm[0] -= k * e[0] * r0;
                    sm[1] -= k * e[0] * r1;
                    sm[2] -= k * e[1] * r0;
                    sm[3] -= k * e[1] * r1;
                    phi += 0.5 * k * (e[0] * e[0] + e[1] * e[1]);
                }
                (f, sm, phi)
            })
            .collect();
        let stress: Vec<[f64; 4]> = per
            .iter()
            .zip(&self.vol)
            .map(|((_, s, _), &vi)| s.map(|x| x / vi))
            .collect();
        let chain = self.forces_general(&stress);
        let phi = per.iter().map(|p| p.2).sum();
        let f = per
            .iter()
            .zip(chain)
            .map(|((d, _, _), c)| [d[0] + c[0], d[1] + c[1]])
            .collect();
        (f, phi)
    }

    /// The hourglass error of pair `p` (i, j) of the first `mobile` particles, with the
    /// velocity gradients `grad`: (j, e_ij, r_ij = x_j − x_i, g_ij), or `None` beyond `mobile`
    /// or at the support's edge (g = 0, so κ = 0).
    fn pair_error(
        &self,
        grad: &[[f64; 4]],
        u: &[f64],
        v: &[f64],
        i: usize,
        p: usize,
        mobile: usize,
    ) -> Option<(usize, [f64; 2], [f64; 2], f64)> {
        let j = self.nbr[p] as usize;
        let g = self.gs[p];
        if j >= mobile || g == 0.0 {
            return None;
        }
        // r = x_j − x_i = −∇W_ij / g
        let r = [-self.dw[p][0] / g, -self.dw[p][1] / g];
        let (gi, gj) = (grad[i], grad[j]);
        let e = [
            u[j] - u[i] - 0.5 * ((gi[0] + gj[0]) * r[0] + (gi[1] + gj[1]) * r[1]),
            v[j] - v[i] - 0.5 * ((gi[2] + gj[2]) * r[0] + (gi[3] + gj[3]) * r[1]),
        ];
        Some((j, e, r, g))
    }

    /// The deformation rate the gradients do not resolve, per particle of the first `mobile`
    /// (zero beyond), 1/s: Δ_hg,i = [Σ_j V_j |g_ij| |e_ij|² / Σ_j V_j |g_ij| |r_ij|²]^½ with the
    /// hourglass errors e_ij of [`ConsistentOperator::hourglass`]. The 2Δx mode of amplitude U
    /// has Δ_hg ≈ 2U/Δx; linear fields have none.
    pub fn hourglass_rates(&self, u: &[f64], v: &[f64], mobile: usize) -> Vec<f64> {
        self.check_len(u.len());
        self.check_len(v.len());
        let grad = self.velocity_gradients(u, v);
        (0..self.len())
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|i| {
                if i >= mobile {
                    return 0.0;
                }
                let (mut num, mut den) = (0.0, 0.0);
                for p in self.start[i]..self.start[i + 1] {
                    if let Some((j, e, r, g)) = self.pair_error(&grad, u, v, i, p, mobile) {
                        let w = self.vol[j] * (-g);
                        num += w * (e[0] * e[0] + e[1] * e[1]);
                        den += w * (r[0] * r[0] + r[1] * r[1]);
                    }
                }
                if den > 0.0 { (num / den).sqrt() } else { 0.0 }
            })
            .collect()
    }

    /// 2 Σ_j κ_kj per particle (kg/s): the direct part of −∂f_k/∂u_k of
    /// [`ConsistentOperator::hourglass`], for an implicit solve's preconditioner.
    pub fn hourglass_diagonal(&self, eta: &[f64], c: f64, mobile: usize) -> Vec<f64> {
        self.check_len(eta.len());
        (0..self.len())
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|i| {
                if i >= mobile {
                    return 0.0;
                }
                self.hourglass_pairs(i, mobile)
                    .map(|(j, g)| 2.0 * self.kappa(eta, c, i, j, g))
                    .sum()
            })
            .collect()
    }

    /// The forces f_k = V_k Σ_j V_j (σ_k L_k + σ_j L_j) ∇W_kj of general (not necessarily
    /// symmetric) per-particle tensors σ = (xx, xy, yx, yy): the negative derivative of
    /// Σ_i V_i σ_i : G_i in the velocities.
    pub fn forces_general(&self, stress: &[[f64; 4]]) -> Vec<[f64; 2]> {
        self.check_len(stress.len());
        (0..self.len())
            .into_par_iter()
            .with_min_len(super::PAR_MIN_LEN)
            .map(|i| self.pair_sums(i, None, Some(stress)).1)
            .collect()
    }

    fn check_len(&self, n: usize) {
        assert_eq!(
            n,
            self.len(),
            "a field's length differs from the particles'"
        );
    }

    /// The full velocity gradient G_i (if velocities are given) and f_i (if stresses are),
    /// over i's pairs in order.
    #[inline]
    fn pair_sums<T: Tensor>(
        &self,
        i: usize,
        vel: Option<(&[f64], &[f64])>,
        stress: Option<&[T]>,
    ) -> ([f64; 4], [f64; 2]) {
        let mut grad = [0.0; 4]; // G_xx, G_xy, G_yx, G_yy
        let mut f = [0.0; 2];
        for p in self.start[i]..self.start[i + 1] {
            let j = self.nbr[p] as usize;
            let vj = self.vol[j];
            let gij = self.gl[p];
            if let Some((u, v)) = vel {
                let (du, dv) = (vj * (u[j] - u[i]), vj * (v[j] - v[i]));
                grad[0] += du * gij[0];
                grad[1] += du * gij[1];
                grad[2] += dv * gij[0];
                grad[3] += dv * gij[1];
            }
            if let Some(s) = stress {
                // σ_i L_i ∇W_ij + σ_j L_j ∇W_ij = σ_i g_ij − σ_j g_ji
                let a = s[i].apply(gij);
                let b = s[j].apply(self.gr[p]);
                f[0] += vj * (a[0] + b[0]);
                f[1] += vj * (a[1] + b[1]);
            }
        }
        let vi = self.vol[i];
        (grad, [vi * f[0], vi * f[1]])
    }
}

/// The isotropic linear viscous stress σ = 2η ε̇ + (ζ − η) tr(ε̇) I of strain rate `e`, bulk
/// viscosity `zeta` and shear viscosity `eta`.
pub fn isotropic_viscous(e: SymTensor, zeta: f64, eta: f64) -> SymTensor {
    let tr = e.xx + e.yy;
    SymTensor {
        xx: 2.0 * eta * e.xx + (zeta - eta) * tr,
        yy: 2.0 * eta * e.yy + (zeta - eta) * tr,
        xy: 2.0 * eta * e.xy,
    }
}

/// Add V E_α : C E_β to `d` (as xx, yy, xy for α, β ∈ {x, y}), where E_x = sym(e_x ⊗ c) and
/// E_y = sym(e_y ⊗ c) are the strain rates of unit velocities through coefficient `c`, and C
/// the isotropic law (ζ, η).
pub(crate) fn add_block(d: &mut SymTensor, vol: f64, (zeta, eta): (f64, f64), c: [f64; 2]) {
    let law = |e: SymTensor| isotropic_viscous(e, zeta, eta);
    let ex = SymTensor {
        xx: c[0],
        yy: 0.0,
        xy: 0.5 * c[1],
    };
    let ey = SymTensor {
        xx: 0.0,
        yy: c[1],
        xy: 0.5 * c[0],
    };
    d.xx += vol * ex.ddot(law(ex));
    d.yy += vol * ey.ddot(law(ey));
    d.xy += vol * ex.ddot(law(ey));
}

/// One particle's part of [`ConsistentOperator::new`]: its pairs (neighbour, ∇W_ij), L_i and
/// whether L_i is corrected.
struct Row {
    pairs: Vec<(u32, [f64; 2], f64)>,
    l: SymTensor,
    ok: bool,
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
    use crate::rheology::{PressureKind, Rheology, StrainRate, ViscousPlastic};
    use crate::sph::Wendland;

    /// Seeded uniform numbers (SplitMix64 steps), so the tests need no crate.
    struct Rng(u64);

    impl Rng {
        /// A number in [lo, hi).
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            let unit = ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * unit
        }
    }

    /// Lattice spacing Δx, m, and the support radius r_s = 3Δx (about 28 neighbours inside).
    const DX: f64 = 25e3;
    const RS: f64 = 3.0 * DX;

    /// Particles of one test: positions, volumes.
    struct Cloud {
        x: Vec<f64>,
        y: Vec<f64>,
        vol: Vec<f64>,
    }

    impl Cloud {
        /// An n×n lattice of spacing Δx in the Arctic plane (origin at (−2000, 1500) km),
        /// every point moved by up to ±0.3Δx in x and y, areas 0.5–1.5 Δx².
        fn jittered(n: usize, rng: &mut Rng) -> Cloud {
            let mut c = Cloud {
                x: vec![],
                y: vec![],
                vol: vec![],
            };
            for j in 0..n {
                for i in 0..n {
                    c.x.push(-2.0e6 + DX * (i as f64 + rng.range(-0.3, 0.3)));
                    c.y.push(1.5e6 + DX * (j as f64 + rng.range(-0.3, 0.3)));
                    c.vol.push(DX * DX * rng.range(0.5, 1.5));
                }
            }
            c
        }

        /// Three particles far from the lattice whose M_i is singular: one isolated (at the
        /// origin) and a pair a Δx apart (neighbours on one line only).
        fn push_fallbacks(&mut self) {
            for (x, y) in [(0.0, 0.0), (1.0e6, 0.0), (1.0e6 + DX, 0.0)] {
                self.x.push(x);
                self.y.push(y);
                self.vol.push(DX * DX);
            }
        }

        fn op(&self) -> ConsistentOperator {
            ConsistentOperator::new(&Wendland::new(RS), RS, &self.x, &self.y, &self.vol)
        }

        fn len(&self) -> usize {
            self.x.len()
        }
    }

    fn random_stress(n: usize, scale: f64, rng: &mut Rng) -> Vec<SymTensor> {
        (0..n)
            .map(|_| SymTensor {
                xx: scale * rng.range(-1.0, 1.0),
                yy: scale * rng.range(-1.0, 1.0),
                xy: scale * rng.range(-1.0, 1.0),
            })
            .collect()
    }

    /// Random velocity components (u, v), each in ±`scale`.
    fn random_velocity(n: usize, scale: f64, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
        let mut field = || (0..n).map(|_| scale * rng.range(-1.0, 1.0)).collect();
        (field(), field())
    }

    /// Σ_k u_k · f_k, and Σ_i V_i σ_i : ε̇_i with Σ_i |V_i σ_i : ε̇_i| (its scale).
    fn powers(
        u: &[f64],
        v: &[f64],
        vol: &[f64],
        s: &[SymTensor],
        ev: &Evaluation,
    ) -> (f64, f64, f64) {
        let uf: f64 = (0..u.len())
            .map(|k| u[k] * ev.force[k][0] + v[k] * ev.force[k][1])
            .sum();
        let terms: Vec<f64> = (0..u.len())
            .map(|i| vol[i] * s[i].ddot(ev.strain[i]))
            .collect();
        (uf, terms.iter().sum(), terms.iter().map(|t| t.abs()).sum())
    }

    /// u = a + B x on a jittered 20×20 lattice: ε̇_i = sym B to 1e-10 relative at every
    /// corrected particle, edges and corners included (measured worst 2e-14). Every lattice
    /// particle is corrected; an isolated particle and a collinear pair far off fall back to
    /// the uncorrected gradient. The neighbour lists are every particle within r_s (checked by
    /// brute force).
    #[test]
    fn linear_velocity_gives_exact_strain_rates() {
        let mut rng = Rng(11);
        let mut c = Cloud::jittered(20, &mut rng);
        let n_lattice = c.len();
        c.push_fallbacks();
        let op = c.op();
        let (a, b) = ([0.1, -0.05], [[3e-7, -2e-7], [5e-7, -4e-7]]);
        let u: Vec<f64> = (0..c.len())
            .map(|i| a[0] + b[0][0] * c.x[i] + b[0][1] * c.y[i])
            .collect();
        let v: Vec<f64> = (0..c.len())
            .map(|i| a[1] + b[1][0] * c.x[i] + b[1][1] * c.y[i])
            .collect();
        let want = SymTensor {
            xx: b[0][0],
            yy: b[1][1],
            xy: 0.5 * (b[0][1] + b[1][0]),
        };
        let norm = want.ddot(want).sqrt();
        let e = op.strain_rates(&u, &v);
        let mut worst: f64 = 0.0;
        for (i, ei) in e.iter().enumerate() {
            assert_eq!(op.is_corrected(i), i < n_lattice, "particle {i}");
            // the radius query against brute force
            let brute: Vec<u32> = (0..c.len())
                .filter(|&j| {
                    j != i && (c.x[i] - c.x[j]).powi(2) + (c.y[i] - c.y[j]).powi(2) <= RS * RS
                })
                .map(|j| j as u32)
                .collect();
            assert_eq!(op.neighbours(i), &brute[..], "particle {i}");
            if op.is_corrected(i) {
                let d = SymTensor {
                    xx: ei.xx - want.xx,
                    yy: ei.yy - want.yy,
                    xy: ei.xy - want.xy,
                };
                worst = worst.max(d.ddot(d).sqrt() / norm);
            }
        }
        eprintln!("linear strain rates: worst relative error {worst:.1e}");
        assert!(worst <= 1e-10, "{worst:e}");
        // the isolated particle has no neighbours and no strain rate
        assert!(op.neighbours(n_lattice).is_empty());
        assert_eq!(e[n_lattice], SymTensor::default());
    }

    /// Σ_k f_k = 0 to 1e-12 of Σ_k |f_k| for random u and random symmetric σ, on three clouds
    /// (with the uncorrected fall-back particles in); the total torque about the centroid
    /// vanishes to 1e-12 of Σ |x_k − x̄||f_k| where every particle is corrected (rigid
    /// rotation has ε̇ = 0 exactly, so its power, the torque, is zero).
    #[test]
    fn forces_conserve_momentum_and_angular_momentum() {
        let mut rng = Rng(5);
        for (case, extras) in [(0, true), (1, false), (2, false)] {
            let mut c = Cloud::jittered(15 + 3 * case, &mut rng);
            if extras {
                c.push_fallbacks();
            }
            let op = c.op();
            let n = c.len();
            let s = random_stress(n, 2e4, &mut rng);
            let (u, v) = random_velocity(n, 0.2, &mut rng);
            let f = op.evaluate(&u, &v, &s).force;
            let (sx, sy) = f
                .iter()
                .fold((0.0, 0.0), |(a, b), fk| (a + fk[0], b + fk[1]));
            let mag: f64 = f.iter().map(|fk| fk[0].hypot(fk[1])).sum();
            let rel = sx.hypot(sy) / mag;
            eprintln!("case {case}: |Σf| / Σ|f| = {rel:.1e}");
            assert!(rel <= 1e-12, "case {case}: {rel:e}");
            if !extras {
                let xm = c.x.iter().sum::<f64>() / n as f64;
                let ym = c.y.iter().sum::<f64>() / n as f64;
                let (mut torque, mut tmag) = (0.0, 0.0);
                for (k, fk) in f.iter().enumerate() {
                    let (rx, ry) = (c.x[k] - xm, c.y[k] - ym);
                    torque += rx * fk[1] - ry * fk[0];
                    tmag += rx.hypot(ry) * fk[0].hypot(fk[1]);
                }
                eprintln!(
                    "case {case}: |torque| / Σ|r||f| = {:.1e}",
                    torque.abs() / tmag
                );
                assert!(torque.abs() <= 1e-12 * tmag, "case {case}: {torque:e}");
            }
        }
    }

    /// Σ_k u_k · f_k = −Σ_i V_i σ_i : ε̇_i for random u and σ, to 1e-12 of Σ_i |V_i σ_i : ε̇_i|,
    /// on ten clouds (fall-back particles included); and `strain_rates` and `forces` alone give
    /// `evaluate`'s numbers bit for bit.
    #[test]
    fn force_is_the_negative_adjoint_of_the_strain_rate() {
        let mut rng = Rng(23);
        let mut worst: f64 = 0.0;
        for case in 0..10 {
            let mut c = Cloud::jittered(12, &mut rng);
            c.push_fallbacks();
            let op = c.op();
            let n = c.len();
            let s = random_stress(n, 3e4, &mut rng);
            let (u, v) = random_velocity(n, 0.3, &mut rng);
            let ev = op.evaluate(&u, &v, &s);
            assert_eq!(ev.strain, op.strain_rates(&u, &v));
            assert_eq!(ev.force, op.forces(&s));
            let (uf, p, scale) = powers(&u, &v, &c.vol, &s, &ev);
            let rel = (uf + p).abs() / scale;
            assert!(
                rel <= 1e-12,
                "case {case}: Σu·f = {uf:e}, P = {p:e}, rel {rel:e}"
            );
            worst = worst.max(rel);
        }
        eprintln!("adjointness: worst |Σu·f + P| / Σ|Vσ:ε̇| = {worst:.1e}");
    }

    /// Physics defaults with the given pressure term.
    fn vp(pressure: PressureKind) -> ViscousPlastic {
        ViscousPlastic {
            pressure,
            ..crate::config::PhysicsConfig::default().viscous_plastic()
        }
    }

    fn vp_stresses(law: &ViscousPlastic, e: &[SymTensor], h: &[f64], a: &[f64]) -> Vec<SymTensor> {
        e.iter()
            .zip(h.iter().zip(a))
            .map(|(e, (&h, &a))| {
                let s = law.stress(
                    StrainRate {
                        xx: e.xx,
                        yy: e.yy,
                        xy: e.xy,
                    },
                    h,
                    a,
                );
                SymTensor {
                    xx: s.xx,
                    yy: s.yy,
                    xy: s.xy,
                }
            })
            .collect()
    }

    /// With the viscous-plastic law and the replacement pressure (the crate's
    /// `PressureKind::Replacement`, P_r = min(2Δζ, P), which is P Δ/max(Δ, Δ_min) where ζ is
    /// not capped: the crate offers this form, not P Δ/(Δ + Δ_min)), σ : ε̇ = ζΔ² − P_r D/2 ≥ ζΔ(Δ − |D|) ≥ 0
    /// at every particle, so the stress power Σ_k u_k · f_k = −Σ V σ : ε̇ is ≤ 0. Checked on 200
    /// random cases: a jittered 10×10 cloud whose first row is fixed (u = 0, stress from the
    /// same law at its own ε̇), h in 0.2–4 m and A in 0.5–1 at random per particle, and random
    /// velocities of 10⁻⁷–10⁻¹ m/s (strain rates from well inside the viscous regime, Δ < Δ_min,
    /// to fully plastic). The power is ≤ 1e-12 of Σ |V σ : ε̇| in every case.
    ///
    /// The paper's `hibler79` pressure (P_r = P) is not dissipative in the viscous regime:
    /// there ζ = P/(2Δ_min) and σ : ε̇ = (P/2)(Δ²/Δ_min − D), negative for a slow divergence
    /// (0 < D = Δ < Δ_min), where the constant pressure pushes the free edges of the pack
    /// outward and does work; see the next test.
    #[test]
    fn viscous_plastic_with_replacement_pressure_only_dissipates() {
        let law = vp(PressureKind::Replacement);
        let mut rng = Rng(2004);
        let mut worst = f64::NEG_INFINITY;
        let mut min_local = f64::INFINITY;
        let mut regimes = [0usize; 2]; // viscous, plastic particles
        for case in 0..200 {
            let c = Cloud::jittered(10, &mut rng);
            let op = c.op();
            let n = c.len();
            let h: Vec<f64> = (0..n).map(|_| rng.range(0.2, 4.0)).collect();
            let a: Vec<f64> = (0..n).map(|_| rng.range(0.5, 1.0)).collect();
            let speed = 10f64.powf(rng.range(-7.0, -1.0));
            let (mut u, mut v) = random_velocity(n, speed, &mut rng);
            for k in 0..10 {
                u[k] = 0.0;
                v[k] = 0.0;
            }
            let e = op.strain_rates(&u, &v);
            let s = vp_stresses(&law, &e, &h, &a);
            for i in 0..n {
                let d = s[i].ddot(e[i]);
                let norm = s[i].ddot(s[i]).sqrt() * e[i].ddot(e[i]).sqrt();
                assert!(d >= -1e-12 * norm, "case {case}, particle {i}: σ:ε̇ = {d:e}");
                if norm > 0.0 {
                    min_local = min_local.min(d / norm);
                }
                let delta = law.delta(StrainRate {
                    xx: e[i].xx,
                    yy: e[i].yy,
                    xy: e[i].xy,
                });
                regimes[usize::from(delta >= law.delta_min)] += 1;
            }
            let ev = op.evaluate(&u, &v, &s);
            let (uf, _, scale) = powers(&u, &v, &c.vol, &s, &ev);
            assert!(scale > 0.0);
            worst = worst.max(uf / scale);
            assert!(
                uf <= 1e-12 * scale,
                "case {case}: power {uf:e}, scale {scale:e}"
            );
        }
        eprintln!(
            "replacement pressure: largest power / scale {worst:.2e}, smallest σ:ε̇/(|σ||ε̇|) \
             {min_local:.2e}, viscous/plastic particles {regimes:?}"
        );
        assert!(regimes[0] > 1000 && regimes[1] > 1000, "{regimes:?}");
    }

    /// A slow uniform divergence u = (D/2)(x − x̄), D = Δ_min/2, of a compact pack (h = 2 m,
    /// A = 1) on a jittered 12×12 cloud: every ε̇_i is (D/2) I, so with `hibler79` each
    /// particle has σ : ε̇ = (P/2) D (D/Δ_min − 1) < 0 and the stress power is
    /// Σ_i V_i (P/2) D (1 − D/Δ_min) > 0 (energy gained, matched to 1e-9); with the
    /// replacement pressure it is zero to rounding.
    #[test]
    fn hibler79_pressure_gains_energy_in_a_slow_divergence() {
        let mut rng = Rng(79);
        let c = Cloud::jittered(12, &mut rng);
        let op = c.op();
        let n = c.len();
        let xm = c.x.iter().sum::<f64>() / n as f64;
        let ym = c.y.iter().sum::<f64>() / n as f64;
        let hib = vp(PressureKind::Hibler79);
        let d = 0.5 * hib.delta_min;
        let u: Vec<f64> = c.x.iter().map(|x| 0.5 * d * (x - xm)).collect();
        let v: Vec<f64> = c.y.iter().map(|y| 0.5 * d * (y - ym)).collect();
        let (h, a) = (vec![2.0; n], vec![1.0; n]);
        let e = op.strain_rates(&u, &v);
        let p = hib.strength(2.0, 1.0);
        let want: f64 = c
            .vol
            .iter()
            .map(|vi| vi * 0.5 * p * d * (1.0 - d / hib.delta_min))
            .sum();
        let s = vp_stresses(&hib, &e, &h, &a);
        let (uf, _, _) = powers(&u, &v, &c.vol, &s, &op.evaluate(&u, &v, &s));
        eprintln!("hibler79: power {uf:.6e} W, predicted {want:.6e} W");
        assert!(
            uf > 0.0 && (uf - want).abs() <= 1e-9 * want,
            "{uf:e} vs {want:e}"
        );
        let s = vp_stresses(&vp(PressureKind::Replacement), &e, &h, &a);
        let (uf, _, _) = powers(&u, &v, &c.vol, &s, &op.evaluate(&u, &v, &s));
        assert!(uf.abs() <= 1e-9 * want, "replacement: {uf:e}");
    }

    /// Built and evaluated in a 1-thread and a 2-thread rayon pool, a 60×60 cloud gives the same
    /// neighbour lists, corrections, strain rates and forces, bit for bit.
    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let mut rng = Rng(3);
        let c = Cloud::jittered(60, &mut rng);
        let n = c.len();
        let s = random_stress(n, 1e4, &mut rng);
        let (u, v) = random_velocity(n, 0.1, &mut rng);
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    let op = c.op();
                    let ev = op.evaluate(&u, &v, &s);
                    (op, ev)
                })
        };
        let (op1, ev1) = run(1);
        let (op2, ev2) = run(2);
        assert_eq!(op1, op2);
        let bits = |ev: &Evaluation| -> Vec<u64> {
            ev.strain
                .iter()
                .flat_map(|e| [e.xx, e.yy, e.xy])
                .chain(ev.force.iter().flat_map(|f| *f))
                .map(f64::to_bits)
                .collect()
        };
        assert_eq!(bits(&ev1), bits(&ev2));
    }

    /// The Jacobi blocks of an implicit solve are the derivative of the force: against the
    /// force of the linear viscous stress of a unit velocity at each particle alone, on a
    /// jittered cloud with fallback particles and random viscosities.
    #[test]
    fn viscous_diagonal_is_the_derivative_of_the_force() {
        let mut rng = Rng(23);
        let mut c = Cloud::jittered(9, &mut rng);
        c.push_fallbacks();
        let op = c.op();
        let n = c.len();
        let visc: Vec<(f64, f64)> = (0..n)
            .map(|_| {
                let z = 1e12 * rng.range(0.1, 10.0);
                (z, z / rng.range(1.0, 4.0))
            })
            .collect();
        let law = |e: &SymTensor, (z, eta): (f64, f64)| isotropic_viscous(*e, z, eta);
        let diag = op.viscous_diagonal(&visc);
        let mut largest: f64 = 0.0;
        for k in 0..n {
            for axis in 0..2 {
                let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
                if axis == 0 {
                    u[k] = 1.0
                } else {
                    v[k] = 1.0
                }
                let e = op.strain_rates(&u, &v);
                let st: Vec<SymTensor> = e.iter().zip(&visc).map(|(e, &w)| law(e, w)).collect();
                let f = op.forces(&st)[k];
                let d = diag[k];
                let want = if axis == 0 {
                    [d.xx, d.xy]
                } else {
                    [d.xy, d.yy]
                };
                let scale = d.xx.abs() + d.yy.abs();
                largest = largest.max(scale);
                for r in 0..2 {
                    assert!(
                        (f[r] - want[r]).abs() <= 1e-10 * scale,
                        "particle {k} axis {axis}: {} against {}",
                        f[r],
                        want[r]
                    );
                }
                // dissipative: a particle's own motion is resisted
                assert!(if axis == 0 { d.xx } else { d.yy } <= 0.0);
            }
        }
        assert!(largest > 0.0);
    }

    /// The hourglass control is exactly dissipative (Σ u·f = −2Φ), conserves momentum, leaves
    /// linear fields alone everywhere and quadratic fields in the interior of a lattice, and
    /// damps the 2Δx mode that has no strain rate; its gathered pairs give its forces to the
    /// bit.
    #[test]
    fn hourglass_control_damps_only_what_the_gradients_miss() {
        let mut rng = Rng(31);
        let c = Cloud::jittered(10, &mut rng);
        let op = c.op();
        let n = c.len();
        let eta: Vec<f64> = (0..n).map(|_| 1e11 * rng.range(0.5, 2.0)).collect();
        for case in 0..20 {
            let (u, v) = random_velocity(n, 0.1, &mut rng);
            let mobile = if case % 2 == 0 { n } else { n - 15 };
            let (f, phi) = op.hourglass(&u, &v, &eta, 1.0, mobile);
            // the same forces, to the bit, from the pairs gathered at these viscosities
            let hp = op.hourglass_pairs_at(&eta, 1.0, mobile);
            assert!(op.hourglass_forces_at(&hp, &u, &v) == f, "case {case}");
            let power: f64 = (0..n).map(|i| u[i] * f[i][0] + v[i] * f[i][1]).sum();
            let scale: f64 = (0..n)
                .map(|i| (u[i] * f[i][0]).abs() + (v[i] * f[i][1]).abs())
                .sum();
            assert!(phi > 0.0);
            assert!(
                (power + 2.0 * phi).abs() <= 1e-10 * scale,
                "case {case}: {power} {phi}"
            );
            let (sx, sy) = f.iter().fold((0.0, 0.0), |(a, b), f| (a + f[0], b + f[1]));
            let fmax = f.iter().map(|f| f[0].hypot(f[1])).fold(0.0, f64::max);
            assert!(
                sx.abs().max(sy.abs()) <= 1e-12 * fmax * n as f64,
                "momentum {sx} {sy}"
            );
        }
        // a linear field: no force anywhere (the jittered cloud, edges included)
        let u: Vec<f64> = (0..n)
            .map(|i| 0.1 + 3e-7 * c.x[i] - 1e-7 * c.y[i])
            .collect();
        let v: Vec<f64> = (0..n)
            .map(|i| -0.2 + 2e-7 * c.x[i] + 4e-7 * c.y[i])
            .collect();
        let (_, phi_linear) = op.hourglass(&u, &v, &eta, 1.0, n);
        // the 2Δx mode on a regular lattice: gradients zero in the interior, Φ large
        let mut reg = Rng(0);
        let mut lat = Cloud::jittered(24, &mut reg);
        for j in 0..24 {
            for i in 0..24 {
                lat.x[j * 24 + i] = -2.0e6 + DX * i as f64;
                lat.y[j * 24 + i] = 1.5e6 + DX * j as f64;
                lat.vol[j * 24 + i] = DX * DX;
            }
        }
        let lop = lat.op();
        let m = lat.len();
        let ones = vec![1e11; m];
        let zig: Vec<f64> = (0..m)
            .map(|k| if (k % 24) % 2 == 0 { 0.01 } else { -0.01 })
            .collect();
        let zero = vec![0.0; m];
        let (_, phi_zig) = lop.hourglass(&zig, &zero, &ones, 1.0, m);
        // a quadratic field: only the edges contribute, where the gradients are not exact; a
        // force reaches 3 supports (9Δx) from the pairs it comes from
        let quad: Vec<f64> = (0..m)
            .map(|k| 1e-12 * (lat.y[k] - 1.5e6 - 11.5 * DX).powi(2))
            .collect();
        let (fq, _) = lop.hourglass(&quad, &zero, &ones, 1.0, m);
        let inner = (10..14).flat_map(|j| (10..14).map(move |i| j * 24 + i));
        let worst_inner = inner.map(|k| fq[k][0].hypot(fq[k][1])).fold(0.0, f64::max);
        let (_, phi_quad) = lop.hourglass(&quad, &zero, &ones, 1.0, m);
        assert!(
            phi_linear < 1e-20 * phi_zig,
            "linear {phi_linear}, zigzag {phi_zig}"
        );
        assert!(
            phi_quad < 1e-3 * phi_zig,
            "quadratic {phi_quad}, zigzag {phi_zig}"
        );
        let (fz, _) = lop.hourglass(&zig, &zero, &ones, 1.0, m);
        let zig_inner = fz[12 * 24 + 12][0].abs();
        assert!(
            worst_inner < 1e-9 * zig_inner,
            "quadratic {worst_inner}, zigzag {zig_inner}"
        );
        // and the zigzag's force opposes it: it is damped
        assert!(fz[12 * 24 + 12][0] * zig[12 * 24 + 12] < 0.0);
    }

    /// With the viscosities of a plastic law at the unresolved deformation rate
    /// ([`ConsistentOperator::hourglass_rates`], [`Rheology::viscosities_with`]), the control
    /// resists the 2Δx mode as the law resists a deformation: with a force that does not grow
    /// with the mode's amplitude (ten times the amplitude, the same force to 1e-9), where the
    /// viscosity of the resolved strain rates (zero for the mode: the viscous regime's
    /// ζ = P/2Δ_min) gives ten times the force. The rate scales with the mode and vanishes for
    /// linear fields.
    #[test]
    fn hourglass_control_at_the_unresolved_rate_is_plastic() {
        let n = 24;
        let mut lat = Cloud::jittered(n, &mut Rng(0));
        for j in 0..n {
            for i in 0..n {
                lat.x[j * n + i] = -2.0e6 + DX * i as f64;
                lat.y[j * n + i] = 1.5e6 + DX * j as f64;
                lat.vol[j * n + i] = DX * DX;
            }
        }
        let op = lat.op();
        let m = lat.len();
        let vp = ViscousPlastic {
            p_star: 27_500.0,
            e: 2.0,
            c: 20.0,
            zeta_max_factor: 2.5e8,
            delta_min: 2e-9,
            zeta_min: 0.0,
            pressure: PressureKind::Replacement,
        };
        let centre = 12 * n + 12;
        let zero = vec![0.0; m];
        let push = |amp: f64| -> ([f64; 2], [f64; 2], f64) {
            let zig: Vec<f64> = (0..m)
                .map(|k| if (k % n) % 2 == 0 { amp } else { -amp })
                .collect();
            let strain = op.strain_rates(&zig, &zero);
            let rates = op.hourglass_rates(&zig, &zero, m);
            let visc = |d: &dyn Fn(usize) -> f64| -> Vec<f64> {
                (0..m)
                    .map(|k| {
                        let e = strain[k];
                        let s = StrainRate {
                            xx: e.xx,
                            yy: e.yy,
                            xy: e.xy,
                        };
                        vp.viscosities_with(s, d(k), 1.0, 1.0).unwrap().eta
                    })
                    .collect()
            };
            let plastic = visc(&|k| rates[k]);
            let resolved = visc(&|_| 0.0);
            let (fp, _) = op.hourglass(&zig, &zero, &plastic, 1.0, m);
            let (fr, _) = op.hourglass(&zig, &zero, &resolved, 1.0, m);
            (fp[centre], fr[centre], rates[centre])
        };
        let (p1, r1, d1) = push(0.01);
        let (p10, r10, d10) = push(0.1);
        assert!(p1[0] * 0.01 < 0.0, "the mode is damped: {p1:?}");
        assert!(
            (p10[0] / p1[0] - 1.0).abs() < 1e-9,
            "{p10:?} against {p1:?}"
        );
        assert!(
            (r10[0] / r1[0] - 10.0).abs() < 1e-9,
            "{r10:?} against {r1:?}"
        );
        assert!((d10 / d1 - 10.0).abs() < 1e-9, "{d10} against {d1}");
        // the mode's rate is of order 2U/Δx, well inside the plastic regime
        assert!(d1 > 0.1 * 0.02 / DX && d1 < 0.02 / DX, "{d1}");
        let lin: Vec<f64> = (0..m).map(|k| 0.1 + 3e-7 * lat.x[k]).collect();
        let rl = op.hourglass_rates(&lin, &zero, m);
        assert!(rl[centre] < 1e-9 * d1, "{}", rl[centre]);
    }
}
