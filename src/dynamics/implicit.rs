//! The implicit step of the consistent scheme (`time.integrator = "implicit"`, docs/model.md
//! §13.6): backward Euler in the velocities, with the internal stress, the water drag, the
//! Coriolis term and any nudging at the new velocity, the stress on the particle geometry of
//! the step's start, the wind, ocean and Coriolis terms where the cells get to. Outer
//! iterations, accelerated by Anderson mixing, linearise the stress at the latest iterate
//! (Newton's plastic tangent, or Picard's frozen ζ, η and P_r) and the drag by Newton;
//! each linear system is solved matrix-free by BiCGSTAB, preconditioned
//! by a sparse LU of the assembled operator ([`super::BlockMatrix`], `time.implicit_preconditioner`)
//! or by the cells' 2×2 diagonal blocks. The cells then move with the converged velocity
//! (or its mean with the start's, `time.implicit_motion`), and h, A and areas follow from the
//! divergence of the same operator ([`CellSystem`]'s `accepted`).

use faer::MatMut;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{Argsort, Pair, SparseColMat, SymbolicSparseColMat};

use super::{CellSystem, EnergyBudget, Geometry, MomentumParams, drag_matrix, water_stress};
use crate::integrate::{
    ImplicitFailure, ImplicitLinearisation, ImplicitMotion, ImplicitPreconditioner, ImplicitReport,
};
use crate::rheology::Viscosities;
use crate::sph::{SymTensor, isotropic_viscous};

/// The implicit solve's settings (the `[time]` keys `picard_*` and `krylov_*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImplicitSettings {
    /// Most outer (Picard) iterations of a step before it is retried at half the size.
    pub picard_max: usize,
    /// The step has converged when the RMS momentum residual over the cells is at most this
    /// fraction of the RMS wind stress (at least 0.01 N/m²).
    pub picard_tol: f64,
    /// Each linear solve stops when its residual is this fraction of the outer residual.
    pub krylov_tol: f64,
    /// Most BiCGSTAB iterations per linear solve.
    pub krylov_max: usize,
    /// How the converged velocity moves the cells.
    pub motion: ImplicitMotion,
    /// The Picard iterates Anderson acceleration mixes (0: plain Picard).
    pub anderson_depth: usize,
    /// The linear solves' preconditioner.
    pub preconditioner: ImplicitPreconditioner,
    /// Most halvings of one Picard update that raised the residual.
    pub backtracks: usize,
    /// Picard's linearisation or Newton's.
    pub linearisation: ImplicitLinearisation,
    /// Newton's weight γ on the plastic tangent's t tᵀ.
    pub newton_weight: f64,
}

/// The per-cell constants of one step.
struct CellConst {
    /// ρ h, kg/m², and ρ h/Δt.
    m: f64,
    m_dt: f64,
    /// The air stress, the coastal force and the nudge's pull m·rate·target, N/m².
    air: [f64; 2],
    coast: [f64; 2],
    pull: [f64; 2],
    /// Nudging rate × m, kg/m²/s.
    nudge: f64,
    /// The ocean's velocity, m/s, and the factor on the water stress (`physics.drag_area`).
    uw: [f64; 2],
    drag_weight: f64,
    /// Coriolis parameter, 1/s.
    f: f64,
    /// Velocity at the step's start.
    u0: [f64; 2],
}

impl CellConst {
    /// The forces that do not depend on the velocity: air stress, coastal force and the
    /// nudge's pull, N/m².
    fn push(&self) -> [f64; 2] {
        [
            self.air[0] + self.coast[0] + self.pull[0],
            self.air[1] + self.coast[1] + self.pull[1],
        ]
    }

    /// The water stress on the cell at velocity `u`, N/m², and its −∂/∂u, both on the area
    /// `physics.drag_area` puts it on.
    fn water(&self, p: &MomentumParams, u: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        let w = self.drag_weight;
        let tw = water_stress(p, self.uw, u);
        (
            [w * tw[0], w * tw[1]],
            drag_matrix(p, self.uw, u, w * p.water_drag),
        )
    }
}

/// t (t : ε̇) for Newton's plastic tangent t at strain rate `e`: the stress the tangent
/// takes away from the iterate's viscous law.
fn tangent_stress(t: &[f64; 3], e: &SymTensor) -> SymTensor {
    let te = t[0] * e.xx + t[1] * e.yy + 2.0 * t[2] * e.xy;
    SymTensor {
        xx: t[0] * te,
        yy: t[1] * te,
        xy: t[2] * te,
    }
}

/// The linearisation at one iterate.
struct Linear<'a> {
    g: &'a Geometry,
    cells: &'a [CellConst],
    /// The law linearised at the iterate, per particle; the hourglass control's viscosities
    /// there and its coefficient.
    vs: Vec<Viscosities>,
    hg: Option<crate::sph::HourglassPairs>,
    /// Newton's plastic tangents t per cell (empty: Picard's linearisation).
    tangent: &'a [[f64; 3]],
    /// −∂τ_w/∂u at the iterate per cell, kg/m²/s: the water drag's Newton linearisation.
    drag: Vec<[[f64; 2]; 2]>,
    /// The boundary particles the ice leaves, frozen at the iterate.
    released: Vec<bool>,
    /// Right-hand side per cell, N/m².
    b: Vec<[f64; 2]>,
    /// The preconditioner.
    pre: Preconditioner<'a>,
}

/// An approximate inverse of a [`Linear`]'s operator.
enum Preconditioner<'a> {
    /// Inverse diagonal blocks per cell.
    Blocks(Vec<[[f64; 2]; 2]>),
    /// The LU factors of the assembled operator (see [`Pattern`]), perhaps of an earlier
    /// iterate of the step.
    Lu(&'a Lu<usize, f64>),
}

/// A linear solve that needed more BiCGSTAB iterations than this refactorises the assembled
/// operator at the next Picard iterate; until then the factors of an earlier iterate serve.
const REFACTOR_AFTER: u64 = 3;

/// The sparsity of the assembled operator of one step and its symbolic LU: the geometry and
/// the wall's contact are those of the step's start, so every Picard iteration has the same
/// pattern and refactorises the values only.
struct Pattern {
    matrix: SymbolicSparseColMat<usize>,
    order: Argsort<usize>,
    lu: SymbolicLu<usize>,
}

/// The scalar entries (row, column, value) of the assembled operator D + K/V: the cells'
/// 2×2 blocks `diag` of inertia, drag, nudging and Coriolis, and the stress matrix `k` per
/// area `vol`; in a fixed order, so the pattern of one step's iterations is the same.
fn entries(
    k: &super::BlockMatrix,
    diag: &[[[f64; 2]; 2]],
    vol: &[f64],
) -> Vec<(usize, usize, f64)> {
    let mut out = Vec::new();
    let mut block = |i: usize, j: usize, b: &[[f64; 2]; 2], scale: f64| {
        for (r, row) in b.iter().enumerate() {
            for (c, x) in row.iter().enumerate() {
                out.push((2 * i + r, 2 * j + c, x * scale));
            }
        }
    };
    for (i, row) in k.rows.iter().enumerate() {
        for (j, b) in row {
            block(i, *j as usize, b, 1.0 / vol[i]);
        }
        block(i, i, &diag[i], 1.0);
    }
    out
}

/// The inverses of the cells' 2×2 diagonal blocks of the linearised operator: inertia,
/// nudging, the drag's linearisation `drag` and Coriolis, and the own-velocity coupling of the
/// viscous stresses with the per-particle (ζ, η) of `visc` and of the hourglass control (its
/// viscosities and coefficient, if on).
fn jacobi_blocks(
    g: &Geometry,
    cells: &[CellConst],
    drag: &[[[f64; 2]; 2]],
    visc: &[(f64, f64)],
    hourglass: Option<(&[Viscosities], f64)>,
) -> Vec<[[f64; 2]; 2]> {
    let n = cells.len();
    let diag = g.viscous_diagonal(visc);
    let hdiag = match hourglass {
        Some((vs, c)) => g.hourglass_diagonal(vs, c),
        None => vec![0.0; n],
    };
    let vol = g.cell_volumes();
    (0..n)
        .map(|i| {
            let (k, j) = (&cells[i], &drag[i]);
            let dg = k.m_dt + k.nudge + hdiag[i] / vol[i];
            let blk = [
                [
                    dg + j[0][0] - diag[i].xx / vol[i],
                    j[0][1] - k.m * k.f - diag[i].xy / vol[i],
                ],
                [
                    j[1][0] + k.m * k.f - diag[i].xy / vol[i],
                    dg + j[1][1] - diag[i].yy / vol[i],
                ],
            ];
            let det = blk[0][0] * blk[1][1] - blk[0][1] * blk[1][0];
            [
                [blk[1][1] / det, -blk[0][1] / det],
                [-blk[1][0] / det, blk[0][0] / det],
            ]
        })
        .collect()
}

impl Pattern {
    fn new(n: usize, e: &[(usize, usize, f64)]) -> Option<Self> {
        let idx: Vec<Pair<usize, usize>> =
            e.iter().map(|&(row, col, _)| Pair { row, col }).collect();
        let (matrix, order) =
            SymbolicSparseColMat::try_new_from_indices(2 * n, 2 * n, &idx).ok()?;
        let lu = SymbolicLu::try_new(matrix.as_ref()).ok()?;
        Some(Pattern { matrix, order, lu })
    }

    /// The LU factors of the entries `e` (of this pattern), or `None` if singular.
    fn factorise(&self, e: &[(usize, usize, f64)]) -> Option<Lu<usize, f64>> {
        let vals: Vec<f64> = e.iter().map(|x| x.2).collect();
        let m = SparseColMat::new_from_argsort(self.matrix.clone(), &self.order, &vals).ok()?;
        Lu::try_new_with_symbolic(self.lu.clone(), m.as_ref()).ok()
    }
}

impl Linear<'_> {
    /// A w: the linearised momentum operator, N/m² per cell.
    fn apply(&self, w: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let (u, v) = components(w);
        let strain = self.g.strain_rates_with(&u, &v, &self.released);
        let mut stress: Vec<SymTensor> = strain
            .iter()
            .zip(&self.vs)
            .map(|(e, v)| isotropic_viscous(*e, v.zeta, v.eta))
            .collect();
        for (s, (t, e)) in stress.iter_mut().zip(self.tangent.iter().zip(&strain)) {
            let d = tangent_stress(t, e);
            s.xx -= d.xx;
            s.yy -= d.yy;
            s.xy -= d.xy;
        }
        let mut f = self.g.cell_forces(&stress, &self.released);
        if let Some(hp) = &self.hg {
            for (f, h) in f
                .iter_mut()
                .zip(self.g.hourglass_forces_at(hp, &u, &v, &self.released))
            {
                f[0] += h[0];
                f[1] += h[1];
            }
        }
        let vol = self.g.cell_volumes();
        w.iter()
            .enumerate()
            .map(|(i, w)| {
                let k = &self.cells[i];
                let d = &self.drag[i];
                let diag = k.m_dt + k.nudge;
                [
                    diag * w[0] + d[0][0] * w[0] + d[0][1] * w[1]
                        - k.m * k.f * w[1]
                        - f[i][0] / vol[i],
                    diag * w[1] + d[1][0] * w[0] + d[1][1] * w[1] + k.m * k.f * w[0]
                        - f[i][1] / vol[i],
                ]
            })
            .collect()
    }

    fn precondition(&self, r: &[[f64; 2]]) -> Vec<[f64; 2]> {
        match &self.pre {
            Preconditioner::Blocks(pre) => r
                .iter()
                .zip(pre)
                .map(|(r, p)| {
                    [
                        p[0][0] * r[0] + p[0][1] * r[1],
                        p[1][0] * r[0] + p[1][1] * r[1],
                    ]
                })
                .collect(),
            Preconditioner::Lu(lu) => {
                let mut x: Vec<f64> = r.iter().flatten().copied().collect();
                let n = x.len();
                lu.solve_in_place(MatMut::from_column_major_slice_mut(&mut x, n, 1));
                x.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
            }
        }
    }
}

fn components(w: &[[f64; 2]]) -> (Vec<f64>, Vec<f64>) {
    w.iter().map(|w| (w[0], w[1])).unzip()
}

fn dot(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| a[0] * b[0] + a[1] * b[1])
        .sum()
}

fn rms(a: &[[f64; 2]]) -> f64 {
    (dot(a, a) / a.len().max(1) as f64).sqrt()
}

/// a + k b.
fn axpy(a: &[[f64; 2]], k: f64, b: &[[f64; 2]]) -> Vec<[f64; 2]> {
    a.iter()
        .zip(b)
        .map(|(a, b)| [a[0] + k * b[0], a[1] + k * b[1]])
        .collect()
}

/// Right-preconditioned BiCGSTAB for A x = b from `x`, until the RMS residual is at most
/// `tol`; returns the iterations and operator applications.
fn bicgstab(lin: &Linear, x: &mut Vec<[f64; 2]>, tol: f64, max: usize) -> (u64, u64) {
    let mut r = axpy(&lin.b, -1.0, &lin.apply(x));
    let mut apps = 1;
    if rms(&r) <= tol {
        return (0, apps);
    }
    let r_hat = r.clone();
    let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    let n = x.len();
    let mut v = vec![[0.0; 2]; n];
    let mut p = vec![[0.0; 2]; n];
    for it in 1..=max as u64 {
        let rho_new = dot(&r_hat, &r);
        if rho_new == 0.0 || !rho_new.is_finite() {
            return (it, apps);
        }
        let beta = (rho_new / rho) * (alpha / omega);
        rho = rho_new;
        p = r
            .iter()
            .zip(p.iter().zip(&v))
            .map(|(r, (p, v))| {
                [
                    r[0] + beta * (p[0] - omega * v[0]),
                    r[1] + beta * (p[1] - omega * v[1]),
                ]
            })
            .collect();
        let p_hat = lin.precondition(&p);
        v = lin.apply(&p_hat);
        apps += 1;
        alpha = rho / dot(&r_hat, &v);
        let s = axpy(&r, -alpha, &v);
        if rms(&s) <= tol {
            *x = axpy(x, alpha, &p_hat);
            return (it, apps);
        }
        let s_hat = lin.precondition(&s);
        let t = lin.apply(&s_hat);
        apps += 1;
        omega = dot(&t, &s) / dot(&t, &t);
        *x = axpy(&axpy(x, alpha, &p_hat), omega, &s_hat);
        r = axpy(&s, -omega, &t);
        if rms(&r) <= tol || omega == 0.0 || !omega.is_finite() {
            return (it, apps);
        }
    }
    (max as u64, apps)
}

/// A velocity per cell, m/s (or a force per area, N/m²).
type Field = Vec<[f64; 2]>;

/// Anderson acceleration (type II, Walker & Ni 2011) of the fixed-point map u ↦ P(u), one
/// Picard update: from the last `depth` differences of the updates f = P(u) − u and of P(u),
/// the next iterate is P(u_k) − ΔP γ with γ = argmin ‖f_k − ΔF γ‖₂, the combination of the
/// recent updates that best cancels the current one. It needs no derivatives, so the solve
/// stays Picard's; the least-squares problem is solved by its normal equations with a small
/// ridge, which is all a handful of columns needs.
struct Anderson {
    depth: usize,
    /// The previous f and P(u).
    prev: Option<(Field, Field)>,
    /// Columns of ΔF and ΔP, oldest first.
    df: Vec<Field>,
    dp: Vec<Field>,
}

impl Anderson {
    fn new(depth: usize) -> Self {
        Anderson {
            depth,
            prev: None,
            df: vec![],
            dp: vec![],
        }
    }

    /// Forget the history (after a backtrack: the iterates no longer follow the map).
    fn reset(&mut self) {
        self.prev = None;
        self.df.clear();
        self.dp.clear();
    }

    /// The next iterate from iterate `u` and its Picard update `p` = P(u).
    fn next(&mut self, u: &[[f64; 2]], p: Field) -> Field {
        if self.depth == 0 {
            return p;
        }
        let f = axpy(&p, -1.0, u);
        if let Some((f0, p0)) = self.prev.take() {
            self.df.push(axpy(&f, -1.0, &f0));
            self.dp.push(axpy(&p, -1.0, &p0));
            if self.df.len() > self.depth {
                self.df.remove(0);
                self.dp.remove(0);
            }
        }
        self.prev = Some((f.clone(), p.clone()));
        let m = self.df.len();
        if m == 0 {
            return p;
        }
        // normal equations (ΔFᵀΔF + λ I) γ = ΔFᵀ f, λ a relative ridge
        let mut a: Vec<Vec<f64>> = (self.df.iter())
            .map(|x| self.df.iter().map(|y| dot(x, y)).collect())
            .collect();
        let b: Vec<f64> = self.df.iter().map(|x| dot(x, &f)).collect();
        let scale = (0..m).map(|i| a[i][i]).fold(0.0, f64::max);
        if !(scale > 0.0 && scale.is_finite()) {
            return p;
        }
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += 1e-10 * scale;
        }
        let Some(gamma) = solve_spd(&a, &b) else {
            return p;
        };
        let mut next = p;
        for (g, col) in gamma.iter().zip(&self.dp) {
            for (x, d) in next.iter_mut().zip(col) {
                x[0] -= g * d[0];
                x[1] -= g * d[1];
            }
        }
        next
    }
}

/// The solution of the small symmetric positive definite system `a` x = `b` by Cholesky, or
/// `None` if it is not positive definite.
fn solve_spd(a: &[Vec<f64>], b: &[f64]) -> Option<Vec<f64>> {
    let m = b.len();
    let mut l = vec![vec![0.0; m]; m];
    for i in 0..m {
        for j in 0..=i {
            let s = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s.is_nan() || s <= 0.0 {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut z = vec![0.0; m];
    for i in 0..m {
        z[i] = (b[i] - (0..i).map(|k| l[i][k] * z[k]).sum::<f64>()) / l[i][i];
    }
    let mut x = vec![0.0; m];
    for i in (0..m).rev() {
        x[i] = (z[i] - (i + 1..m).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
    }
    Some(x)
}

impl CellSystem<'_> {
    /// The energy budget of a converged step to the cells' velocities `u`, with the wall's
    /// contact `released` of the step.
    fn step_energy(
        &self,
        g: &Geometry,
        cells: &[CellConst],
        u: &[[f64; 2]],
        released: &[bool],
        dt: f64,
    ) -> EnergyBudget {
        let d = self.dynamics;
        let p = &d.params;
        let (uu, vv) = components(u);
        let mut e = EnergyBudget::default();
        let rheology = d.rheology.as_ref();
        if rheology.has_stress() {
            let strain = g.strain_rates_with(&uu, &vv, released);
            let stress = g.stresses(rheology, &strain);
            e.rheology_dissipation_j = g.dissipation(&stress, &strain) * dt;
            let hg = d.consistent.as_ref().map_or(0.0, |c| c.hourglass());
            if hg > 0.0 {
                let visc = g.hourglass_viscosities(rheology, &strain, &uu, &vv, released);
                let (_, phi) = g.hourglass_forces(&uu, &vv, released, &visc, hg);
                e.rheology_dissipation_j += 2.0 * phi * dt;
            }
        }
        let vol = g.cell_volumes();
        for (i, k) in cells.iter().enumerate() {
            let (ui, v) = (u[i], vol[i] * dt);
            let dot = |f: [f64; 2]| v * (f[0] * ui[0] + f[1] * ui[1]);
            e.wind_j += dot(k.air);
            e.coast_j += dot(k.coast);
            e.nudging_j += dot([k.pull[0] - k.nudge * ui[0], k.pull[1] - k.nudge * ui[1]]);
            e.water_drag_j += dot(k.water(p, ui).0);
            let mass = k.m * vol[i];
            let du = [ui[0] - k.u0[0], ui[1] - k.u0[1]];
            e.kinetic_change_j += 0.5
                * mass
                * (ui[0] * ui[0] + ui[1] * ui[1] - k.u0[0] * k.u0[0] - k.u0[1] * k.u0[1]);
            e.time_stepping_j += 0.5 * mass * (du[0] * du[0] + du[1] * du[1]);
        }
        e.residual_j = e.kinetic_change_j
            - (e.wind_j + e.water_drag_j + e.coast_j + e.nudging_j - e.rheology_dissipation_j);
        e
    }

    /// One implicit step of size `dt` from (t, `y`), in place (see the module docs).
    pub fn solve_implicit(
        &mut self,
        t: f64,
        dt: f64,
        y: &mut [f64],
    ) -> Result<ImplicitReport, ImplicitFailure> {
        let d = self.dynamics;
        let settings = d.implicit;
        let frame = self.frame.as_ref().expect("the consistent scheme");
        let scheme = d.consistent.as_ref().expect("the consistent scheme");
        let g = scheme.geometry(frame, self.cells, y);
        let p = &d.params;
        let n = self.cells.len();
        let t1 = t + dt;
        let drift = |i: usize| self.nudge.get(i).map_or([0.0; 2], |nu| nu.drift);
        // the velocity that moves cell i for the step's end velocity w: w itself, or its mean
        // with the start's
        let moving = |i: usize, w: [f64; 2]| {
            let (s, dr) = (&y[4 * i..4 * i + 4], drift(i));
            match settings.motion {
                ImplicitMotion::BackwardEuler => [w[0] + dr[0], w[1] + dr[1]],
                ImplicitMotion::Trapezoidal => {
                    [0.5 * (w[0] + s[2]) + dr[0], 0.5 * (w[1] + s[3]) + dr[1]]
                }
            }
        };
        // the coastal force at the step's start: it stops penetration and is cut off at
        // `physics.coast_force_rcut_m`, so at the end positions it would jump between iterates
        // of a cell at the cut, and no step, however small, would converge
        let coast: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                if self.near_coast(i, y) {
                    d.coast_force(y[4 * i], y[4 * i + 1])
                } else {
                    [0.0; 2]
                }
            })
            .collect();
        // the wind, ocean and Coriolis terms at t + Δt where the cells get to with the end
        // velocities `u`: at the step's start positions instead, the cells would feel the wind
        // of where they were, a first-order error in Δt whatever the quadrature of the motion
        let consts = |u: &[[f64; 2]]| -> Vec<CellConst> {
            let mut end = y.to_vec();
            for (i, w) in u.iter().enumerate() {
                let m = moving(i, *w);
                end[4 * i] += dt * m[0];
                end[4 * i + 1] += dt * m[1];
            }
            (0..n)
                .map(|i| {
                    let s = &y[4 * i..4 * i + 4];
                    let at = [end[4 * i], end[4 * i + 1]];
                    let m = p.rho_ice * self.cells.h[i].max(p.h_min);
                    let a = self.cells.conc[i];
                    let tm = d.forcing_terms(t1, at, [s[2], s[3]], [self.cells.h[i], a], false);
                    let (nudge, target) = match self.nudge.get(i) {
                        Some(nu) => (m * nu.rate, nu.target),
                        None => (0.0, [0.0; 2]),
                    };
                    CellConst {
                        m,
                        m_dt: m / dt,
                        air: tm.air,
                        coast: coast[i],
                        pull: [nudge * target[0], nudge * target[1]],
                        nudge,
                        uw: d.ocean.at(t1, at[0], at[1]),
                        drag_weight: p.water_weight(self.cells.h[i], a),
                        f: tm.f,
                        u0: [s[2], s[3]],
                    }
                })
                .collect()
        };
        let start: Vec<[f64; 2]> = (0..n).map(|i| [y[4 * i + 2], y[4 * i + 3]]).collect();
        let mut cells = consts(&start);
        let wind_rms = (cells
            .iter()
            .map(|c| {
                let f = c.push();
                f[0] * f[0] + f[1] * f[1]
            })
            .sum::<f64>()
            / n.max(1) as f64)
            .sqrt();
        let reference = wind_rms.max(0.01);
        let mut u = start;
        // the wall's contact (held or released) is decided at the step's start: switching it
        // between iterates would keep the iteration from converging
        let released = {
            let (u0, v0) = components(&u);
            g.released(&u0, &v0)
        };
        let mut report = ImplicitReport::default();
        let rheology = d.rheology.as_ref();
        // the last iterate a solve started from, and its residual: a Picard update that raises
        // the residual is halved back toward it (a backtracking line search along the update)
        let mut last: Option<(Vec<[f64; 2]>, f64)> = None;
        let mut backtracks = 0;
        let newton = settings.linearisation == ImplicitLinearisation::Newton;
        let mut anderson = Anderson::new(settings.anderson_depth);
        let mut moved = false;
        let mut pattern: Option<Pattern> = None;
        let mut factors: Option<Lu<usize, f64>> = None;
        let mut last_linear = 0;
        loop {
            if moved {
                cells = consts(&u);
            }
            moved = true;
            // linearise at u
            let (uu, vv) = components(&u);
            let strain = g.strain_rates_with(&uu, &vv, &released);
            let vs: Vec<Viscosities> = if rheology.has_stress() {
                g.viscosities(rheology, &strain)
            } else {
                vec![Viscosities::default(); strain.len()]
            };
            let pressure: Vec<SymTensor> = vs
                .iter()
                .map(|v| SymTensor {
                    xx: -0.5 * v.pressure,
                    yy: -0.5 * v.pressure,
                    xy: 0.0,
                })
                .collect();
            let mut fp = g.cell_forces(&pressure, &released);
            let tangent = if newton && rheology.has_stress() {
                // the weight γ on t tᵀ, as √γ on t
                let w = settings.newton_weight.sqrt();
                let mut t = g.plastic_tangents(rheology, &strain);
                for t in &mut t {
                    *t = t.map(|x| w * x);
                }
                t
            } else {
                vec![]
            };
            if !tangent.is_empty() {
                // Newton's right-hand side b + N uᵏ: N w, the tangent's part of the operator,
                // is the force of the stresses t (t : ε̇(w)) per area
                let mut st = vec![SymTensor::default(); strain.len()];
                for (s, (t, e)) in st.iter_mut().zip(tangent.iter().zip(&strain)) {
                    *s = tangent_stress(t, e);
                }
                for (f, x) in fp.iter_mut().zip(g.cell_forces(&st, &released)) {
                    f[0] += x[0];
                    f[1] += x[1];
                }
            }
            let visc: Vec<(f64, f64)> = vs.iter().map(|v| (v.zeta, v.eta)).collect();
            // the hourglass control, where there is a stress to damp
            let hg = if rheology.has_stress() {
                scheme.hourglass()
            } else {
                0.0
            };
            let hg_vs = if hg > 0.0 {
                g.hourglass_viscosities(rheology, &strain, &uu, &vv, &released)
            } else {
                vec![]
            };
            let hourglass = (hg > 0.0).then_some((&hg_vs[..], hg));
            let vol = g.cell_volumes();
            let mut drag = Vec::with_capacity(n);
            let mut b = Vec::with_capacity(n);
            // inertia, nudging, drag and Coriolis per cell: the assembled operator's diagonal
            let mut local = Vec::with_capacity(n);
            for i in 0..n {
                let k = &cells[i];
                // τ_w(u) ≈ τ_w(uᵏ) − J (u − uᵏ), J = −∂τ_w/∂u
                let (tw, j) = k.water(p, u[i]);
                let ju = [
                    j[0][0] * u[i][0] + j[0][1] * u[i][1],
                    j[1][0] * u[i][0] + j[1][1] * u[i][1],
                ];
                drag.push(j);
                let push = k.push();
                b.push([
                    k.m_dt * k.u0[0] + push[0] + tw[0] + ju[0] + fp[i][0] / vol[i],
                    k.m_dt * k.u0[1] + push[1] + tw[1] + ju[1] + fp[i][1] / vol[i],
                ]);
                let d0 = k.m_dt + k.nudge;
                local.push([
                    [d0 + j[0][0], j[0][1] - k.m * k.f],
                    [j[1][0] + k.m * k.f, d0 + j[1][1]],
                ]);
            }
            // the preconditioner is made below, once the iterate is neither halved nor final
            let mut lin = Linear {
                g: &g,
                cells: &cells,
                vs,
                hg: hourglass.map(|(vs, c)| g.hourglass_pairs(vs, c)),
                tangent: &tangent,
                drag,
                released: released.clone(),
                b,
                pre: Preconditioner::Blocks(vec![]),
            };
            let res = axpy(&lin.b, -1.0, &lin.apply(&u));
            report.applications += 1;
            let r = rms(&res) / reference;
            report.residual = r;
            if !r.is_finite() {
                return Err(ImplicitFailure {
                    report,
                    message: format!(
                        "non-finite momentum residual after {} outer iterations",
                        report.outer
                    ),
                });
            }
            if let Some((prev, r_prev)) = &last
                && r > *r_prev
                && backtracks < settings.backtracks
            {
                backtracks += 1;
                report.backtracks += 1;
                anderson.reset();
                for (ui, pi) in u.iter_mut().zip(prev) {
                    ui[0] = 0.5 * (ui[0] + pi[0]);
                    ui[1] = 0.5 * (ui[1] + pi[1]);
                }
                continue;
            }
            backtracks = 0;
            // at least one solve: a state near its steady one has a small residual at the start
            // velocity, and accepting it unchanged would stall the approach
            if r <= settings.picard_tol && report.outer > 0 {
                break;
            }
            if report.outer as usize >= settings.picard_max {
                let (worst, _) = res.iter().enumerate().fold((0, -1.0), |(k, m), (i, r)| {
                    let a = r[0].hypot(r[1]);
                    if a > m { (i, a) } else { (k, m) }
                });
                return Err(ImplicitFailure {
                    report,
                    message: format!(
                        "{} outer iterations left an RMS momentum residual of {:.3e} of the wind stress ({:.3e} N/m²), the largest {:.3e} N/m² at cell {} ({:.0} m, {:.0} m)",
                        report.outer,
                        r,
                        reference,
                        res[worst][0].hypot(res[worst][1]),
                        self.cells.id[worst],
                        y[4 * worst],
                        y[4 * worst + 1]
                    ),
                });
            }
            if settings.preconditioner == ImplicitPreconditioner::SparseLu
                && (factors.is_none() || last_linear > REFACTOR_AFTER)
            {
                let t = (!tangent.is_empty()).then_some(&tangent[..]);
                let k = g.stress_matrix(&visc, &released, hourglass, t);
                let e = entries(&k, &local, vol);
                if pattern.is_none() {
                    pattern = Pattern::new(n, &e);
                }
                // a singular assembly keeps the blocks
                factors = pattern.as_ref().and_then(|p| p.factorise(&e));
                report.factorisations += 1;
            }
            // the blocks only where there are no factors (block Jacobi, or a singular assembly)
            lin.pre = match &factors {
                Some(lu) => Preconditioner::Lu(lu),
                None => {
                    Preconditioner::Blocks(jacobi_blocks(&g, &cells, &lin.drag, &visc, hourglass))
                }
            };
            last = Some((u.clone(), r));
            let tol = settings.krylov_tol * r * reference;
            let mut p = u.clone();
            let (its, apps) = bicgstab(&lin, &mut p, tol, settings.krylov_max);
            last_linear = its;
            u = anderson.next(&u, p);
            report.outer += 1;
            report.linear += its;
            report.applications += apps;
        }
        let e = self.step_energy(&g, &cells, &u, &released, dt);
        self.energy.get_or_insert_with(Default::default).add(&e);
        // the trapezoidal continuity equation averages the start's divergence with the end's
        let start_divergence = (settings.motion == ImplicitMotion::Trapezoidal).then(|| {
            let (u0, v0): (Vec<f64>, Vec<f64>) = cells
                .iter()
                .enumerate()
                .map(|(i, c)| (c.u0[0] + drift(i)[0], c.u0[1] + drift(i)[1]))
                .unzip();
            let e = g.strain_rates_with(&u0, &v0, &g.released(&u0, &v0));
            e[..n].iter().map(|e| e.xx + e.yy).collect()
        });
        let motion: Vec<[f64; 2]> = (0..n).map(|i| moving(i, u[i])).collect();
        self.start_divergence = start_divergence;
        for (i, w) in motion.iter().enumerate() {
            y[4 * i] += dt * w[0];
            y[4 * i + 1] += dt * w[1];
            y[4 * i + 2] = u[i][0];
            y[4 * i + 3] = u[i][1];
        }
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The linear contraction u ↦ M u + c on three cells, M with eigenvalues from 0.5 to 0.95
    /// (a slow Picard iteration), and its fixed point.
    fn contraction() -> (impl Fn(&[[f64; 2]]) -> Field, Field) {
        let lambda = [0.5, 0.6, 0.7, 0.8, 0.9, 0.95];
        // M = Q diag(λ) Qᵀ with Q a rotation in each (k, k + 3) plane, so M is not diagonal
        let (cs, sn) = (0.8, 0.6);
        let apply = move |x: &[f64; 6]| -> [f64; 6] {
            let mut z = [0.0; 6];
            for k in 0..3 {
                z[k] = cs * x[k] + sn * x[k + 3];
                z[k + 3] = -sn * x[k] + cs * x[k + 3];
            }
            for (z, l) in z.iter_mut().zip(lambda) {
                *z *= l;
            }
            let mut y = [0.0; 6];
            for k in 0..3 {
                y[k] = cs * z[k] - sn * z[k + 3];
                y[k + 3] = sn * z[k] + cs * z[k + 3];
            }
            y
        };
        let c = [1.0, -2.0, 0.5, 3.0, -1.0, 2.0];
        let map = move |u: &[[f64; 2]]| -> Field {
            let x = [u[0][0], u[0][1], u[1][0], u[1][1], u[2][0], u[2][1]];
            let y = apply(&x);
            (0..3)
                .map(|i| [y[2 * i] + c[2 * i], y[2 * i + 1] + c[2 * i + 1]])
                .collect()
        };
        // the fixed point by many plain iterations
        let mut u: Field = vec![[0.0; 2]; 3];
        for _ in 0..2000 {
            u = map(&u);
        }
        (map, u)
    }

    fn distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
        rms(&axpy(a, -1.0, b))
    }

    /// On a linear map Anderson acceleration with a depth of the dimension is a Krylov method
    /// (Walker & Ni 2011): it reaches the fixed point in about as many iterations as there are
    /// unknowns, where the plain iteration, contracting by 0.95 at worst, is still far off.
    #[test]
    fn anderson_reaches_a_linear_fixed_point_in_a_few_iterations() {
        let (map, fixed) = contraction();
        let mut plain: Field = vec![[0.0; 2]; 3];
        let mut accelerated = plain.clone();
        let mut aa = Anderson::new(6);
        for _ in 0..10 {
            plain = map(&plain);
            let p = map(&accelerated);
            accelerated = aa.next(&accelerated, p);
        }
        let scale = rms(&fixed);
        assert!(distance(&accelerated, &fixed) < 1e-8 * scale);
        assert!(distance(&plain, &fixed) > 0.1 * scale);
        // depth 0 is the plain iteration
        let mut none = Anderson::new(0);
        let u = vec![[1.0, 2.0]; 3];
        assert_eq!(none.next(&u, map(&u)), map(&u));
    }

    #[test]
    fn cholesky_solves_a_small_spd_system() {
        let a = vec![
            vec![4.0, 2.0, 0.4],
            vec![2.0, 5.0, 1.0],
            vec![0.4, 1.0, 3.0],
        ];
        let x = [1.0, -2.0, 0.5];
        let b: Vec<f64> = a
            .iter()
            .map(|r| r.iter().zip(&x).map(|(a, x)| a * x).sum())
            .collect();
        let got = solve_spd(&a, &b).unwrap();
        for (g, x) in got.iter().zip(x) {
            assert!((g - x).abs() < 1e-14, "{got:?}");
        }
        assert!(solve_spd(&[vec![1.0, 2.0], vec![2.0, 1.0]], &[1.0, 1.0]).is_none());
    }
}
