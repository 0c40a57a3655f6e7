//! Smoothed Particle Hydrodynamics operators (docs/model.md §2): kernels behind the [`Kernel`] trait,
//! k-nearest-neighbour lists over ice cells and coastal points, and the interpolation (eq 2) and
//! difference-form gradient (eqs 4–5) sums.
//!
//! The sums run over a [`Points`] set (all generators: ice cells first, then coastal points) and a
//! neighbour list of indices into it.

use std::num::NonZero;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

pub mod consistent;
mod options;
pub mod voronoi;
pub mod wendland;

pub use consistent::{
    ConsistentOperator, Evaluation, HourglassPairs, MIN_EIGENVALUE, SymTensor, isotropic_viscous,
};
pub use options::{
    AdvectKind, GradientKind, IceSmoothing, KernelKind, Scheme, SphConfig, StressInterpolation,
    StressRefKind, WallContact, WallKind,
};
pub use voronoi::VoronoiOperator;
pub use wendland::Wendland;

/// The fewest particles a parallel task of the consistent and Voronoi operators takes: their
/// per-particle sums cost about a microsecond, and splitting a few hundred of them into single
/// tasks spent more time in rayon's scheduling than in the sums. Each particle's result is its
/// own, so the split does not change a bit.
pub(crate) const PAR_MIN_LEN: usize = 64;

/// A radially symmetric SPH kernel of unit area.
pub trait Kernel: Sync + Send {
    /// W at squared distance `r2`, 1/m².
    fn w(&self, r2: f64) -> f64;
    /// (W, g) at squared distance `r2`, where ∇_p W(|r_p − r_k|) = g · (r_p − r_k).
    fn w_grad(&self, r2: f64) -> (f64, f64);
    /// The length scale L, m.
    fn length(&self) -> f64;
    /// (W, g) at the four points r + (d, 0), r − (d, 0), r + (0, d), r − (0, d) around a point
    /// at offset r = (dx, dy) from the generator (the four-point stress stencil).
    fn w_grad_cross(&self, dx: f64, dy: f64, d: f64) -> [(f64, f64); 4] {
        [
            self.w_grad((dx + d) * (dx + d) + dy * dy),
            self.w_grad((dx - d) * (dx - d) + dy * dy),
            self.w_grad(dx * dx + (dy + d) * (dy + d)),
            self.w_grad(dx * dx + (dy - d) * (dy - d)),
        ]
    }
}

/// The Gaussian kernel W = c/π · exp(−c r²): c = 1/L² (Monaghan/PySPH, the default) or
/// c = 1/(2L²) (L as standard deviation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian {
    c: f64,
    norm: f64,
    l: f64,
}

impl Gaussian {
    /// Gaussian kernel of length scale `l` in the given convention.
    pub fn new(kind: KernelKind, l: f64) -> Self {
        let c = match kind {
            KernelKind::Gaussian => 1.0 / (l * l),
            KernelKind::GaussianStd => 0.5 / (l * l),
        };
        Gaussian {
            c,
            norm: c / std::f64::consts::PI,
            l,
        }
    }
}

impl Gaussian {
    /// exp(2c d s) for a coordinate `s` of a generator: with these per-point factors the
    /// four-point stencil's exp(∓2c d Δx) of a pair is a quotient of two of them, so
    /// [`Gaussian::w_grad_cross_factored`] needs one exponential per pair instead of three.
    /// `None` where the factor would leave the comfortable range of f64 (|2c d s| > 300).
    #[inline]
    pub fn stencil_factor(&self, d: f64, s: f64) -> Option<f64> {
        let arg = 2.0 * self.c * d * s;
        (arg.abs() <= 300.0).then(|| arg.exp())
    }

    /// [`Kernel::w_grad_cross`] with fx = exp(−2c d dx) and fy = exp(−2c d dy) given (from
    /// [`Gaussian::stencil_factor`]s): the same values to a few ulp. Also returns the common
    /// factor W(r)·exp(−c d²) of the four points: times [`Gaussian::centre_factor`] it is the
    /// kernel at the pair's own offset, for free.
    #[inline]
    pub fn w_grad_cross_factored(
        &self,
        dx: f64,
        dy: f64,
        d: f64,
        fx: f64,
        fy: f64,
    ) -> ([(f64, f64); 4], f64) {
        let base = self.norm * (-self.c * (dx * dx + dy * dy + d * d)).exp();
        let g = -2.0 * self.c;
        let w = [base * fx, base / fx, base * fy, base / fy];
        (
            [
                (w[0], g * w[0]),
                (w[1], g * w[1]),
                (w[2], g * w[2]),
                (w[3], g * w[3]),
            ],
            base,
        )
    }

    /// exp(c d²): W(r) = base · this, for the `base` of [`Gaussian::w_grad_cross_factored`].
    pub fn centre_factor(&self, d: f64) -> f64 {
        (self.c * d * d).exp()
    }
}

impl Kernel for Gaussian {
    #[inline]
    fn w(&self, r2: f64) -> f64 {
        self.norm * (-self.c * r2).exp()
    }
    #[inline]
    fn w_grad(&self, r2: f64) -> (f64, f64) {
        let w = self.w(r2);
        (w, -2.0 * self.c * w)
    }
    fn length(&self) -> f64 {
        self.l
    }
    /// The Gaussian factorises: exp(−c|r ± d e_x|²) = exp(−c r²) exp(−c d²) exp(∓2c d x), so the
    /// four points cost three exponentials instead of four.
    #[inline]
    fn w_grad_cross(&self, dx: f64, dy: f64, d: f64) -> [(f64, f64); 4] {
        let base = self.norm * (-self.c * (dx * dx + dy * dy + d * d)).exp();
        let ex = (-2.0 * self.c * d * dx).exp();
        let ey = (-2.0 * self.c * d * dy).exp();
        let g = -2.0 * self.c;
        let w = [base * ex, base / ex, base * ey, base / ey];
        [
            (w[0], g * w[0]),
            (w[1], g * w[1]),
            (w[2], g * w[2]),
            (w[3], g * w[3]),
        ]
    }
}

/// Positions, areas and carried fields of every SPH generator: ice cells, then coastal points.
#[derive(Debug, Clone, Default)]
pub struct Points {
    /// x, m.
    pub x: Vec<f64>,
    /// y, m.
    pub y: Vec<f64>,
    /// Area a_k, m².
    pub area: Vec<f64>,
    /// Velocity x component, m/s.
    pub u: Vec<f64>,
    /// Velocity y component, m/s.
    pub v: Vec<f64>,
    /// Mean thickness, m.
    pub h: Vec<f64>,
    /// Compactness.
    pub conc: Vec<f64>,
    /// Number of ice cells (indices below this are cells, at or above are coastal points).
    pub n_cells: usize,
    /// Per generator, the stress stencil's [`Gaussian::stencil_factor`] of x and of y; empty
    /// when not computed (then every pair takes its own exponentials).
    pub stencil: Vec<[f64; 2]>,
}

impl Points {
    /// Number of generators.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// Whether there are no generators.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// Per-cell neighbour lists: the cell itself first, then its `k` nearest generators.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NeighbourLists {
    stride: usize,
    idx: Vec<u32>,
}

impl NeighbourLists {
    /// Lists for the first `n_cells` points of (`x`, `y`) among all points (cells and coastal
    /// points): each cell, then its `k` nearest other points, nearest first.
    pub fn build(x: &[f64], y: &[f64], n_cells: usize, k: usize) -> Self {
        let total = x.len();
        let k = k.min(total.saturating_sub(1));
        let stride = k + 1;
        if n_cells == 0 {
            return NeighbourLists {
                stride,
                idx: vec![],
            };
        }
        let entries: Vec<[f64; 2]> = x.iter().zip(y).map(|(&a, &b)| [a, b]).collect();
        let tree: ImmutableKdTree<f64, 2> =
            ImmutableKdTree::new_from_slice(&entries).expect("fewer than 2^32 points");
        let mut idx = Vec::with_capacity(n_cells * stride);
        for (i, p) in entries.iter().enumerate().take(n_cells) {
            idx.push(i as u32);
            if k == 0 {
                continue;
            }
            let found = tree
                .query(p)
                .nearest_n::<SquaredEuclidean<f64>>(NonZero::new(k + 1).expect("k+1 > 0"))
                .execute();
            let mut taken = 0;
            for r in found {
                if r.item as usize != i && taken < k {
                    idx.push(r.item);
                    taken += 1;
                }
            }
            debug_assert_eq!(taken, k);
        }
        NeighbourLists { stride, idx }
    }

    /// The list of cell `i` (itself first).
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.idx[i * self.stride..(i + 1) * self.stride]
    }

    /// Number of cells with lists.
    pub fn len(&self) -> usize {
        self.idx.len().checked_div(self.stride).unwrap_or(0)
    }

    /// Whether there are no lists.
    pub fn is_empty(&self) -> bool {
        self.idx.is_empty()
    }
}

/// Nearest-point look-up among a fixed set of points (the coastal points).
pub struct NearestPoint {
    tree: Option<ImmutableKdTree<f64, 2>>,
}

impl NearestPoint {
    /// Index the points.
    pub fn new(x: &[f64], y: &[f64]) -> Self {
        if x.is_empty() {
            return NearestPoint { tree: None };
        }
        let entries: Vec<[f64; 2]> = x.iter().zip(y).map(|(&a, &b)| [a, b]).collect();
        NearestPoint {
            tree: Some(ImmutableKdTree::new_from_slice(&entries).expect("fewer than 2^32 points")),
        }
    }

    /// Index and squared distance of the nearest point, if any.
    pub fn nearest(&self, x: f64, y: f64) -> Option<(usize, f64)> {
        let t = self.tree.as_ref()?;
        let r = t
            .query(&[x, y])
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        Some((r.item as usize, r.distance))
    }
}

/// Which generators of a neighbour list a sum uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Include {
    /// Ice cells and coastal points.
    All,
    /// Ice cells only.
    CellsOnly,
}

#[inline]
fn included(k: usize, pts: &Points, inc: Include) -> bool {
    inc == Include::All || k < pts.n_cells
}

/// Interpolation sum at `p` (eq 2): returns (Σ f_k a_k W, Σ a_k W).
pub fn interpolate<K: Kernel>(
    kern: &K,
    p: [f64; 2],
    nbrs: &[u32],
    pts: &Points,
    f: &[f64],
    inc: Include,
) -> (f64, f64) {
    let (mut s, mut ws) = (0.0, 0.0);
    for &k in nbrs {
        let k = k as usize;
        if !included(k, pts, inc) {
            continue;
        }
        let dx = p[0] - pts.x[k];
        let dy = p[1] - pts.y[k];
        let wa = pts.area[k] * kern.w(dx * dx + dy * dy);
        s += f[k] * wa;
        ws += wa;
    }
    (s, ws)
}

/// Difference-form gradient sum at `p` (eqs 4–5): Σ a_k (f_k − f_ref) ∇_p W(|p − r_k|).
pub fn gradient<K: Kernel>(
    kern: &K,
    p: [f64; 2],
    nbrs: &[u32],
    pts: &Points,
    f: &[f64],
    f_ref: f64,
) -> [f64; 2] {
    let mut g = [0.0; 2];
    for &k in nbrs {
        let k = k as usize;
        let dx = p[0] - pts.x[k];
        let dy = p[1] - pts.y[k];
        let (_, gr) = kern.w_grad(dx * dx + dy * dy);
        let c = pts.area[k] * (f[k] - f_ref) * gr;
        g[0] += c * dx;
        g[1] += c * dy;
    }
    g
}

/// The gradient-correction matrix M_ij = Σ_k a_k ∇_i W (r_k − p)_j, whose inverse maps the
/// difference-form sum of a linear field onto its exact gradient (docs/model.md §2.3 option).
pub fn correction_matrix<K: Kernel>(kern: &K, p: [f64; 2], nbrs: &[u32], pts: &Points) -> [f64; 4] {
    let mut m = [0.0; 4];
    for &k in nbrs {
        let k = k as usize;
        let dx = p[0] - pts.x[k];
        let dy = p[1] - pts.y[k];
        let (_, gr) = kern.w_grad(dx * dx + dy * dy);
        let c = pts.area[k] * gr;
        // ∇W = c (p − r_k); (r_k − p) = −(dx, dy)
        m[0] -= c * dx * dx;
        m[1] -= c * dx * dy;
        m[2] -= c * dy * dx;
        m[3] -= c * dy * dy;
    }
    m
}

/// Solve M g' = g for the corrected gradient; returns `g` unchanged if M is singular.
pub fn apply_correction(m: [f64; 4], g: [f64; 2]) -> [f64; 2] {
    let det = m[0] * m[3] - m[1] * m[2];
    if det.abs() < 1e-12 * (m[0] * m[3]).abs().max(1e-300) {
        return g;
    }
    [
        (m[3] * g[0] - m[1] * g[1]) / det,
        (-m[2] * g[0] + m[0] * g[1]) / det,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The factored four-point stencil (one exponential per pair, two per-point factors)
    /// gives the direct stencil's values to rounding, across the Arctic plane.
    #[test]
    fn factored_stencil_matches_the_direct_one() {
        let k = Gaussian::new(KernelKind::Gaussian, 150e3);
        let d = 25e3;
        let mut worst: f64 = 0.0;
        for n in 0..2000 {
            let (xi, yi) = (-3.5e6 + 3.3e3 * n as f64, 3.1e6 - 2.9e3 * n as f64);
            let (xk, yk) = (
                xi + 97e3 * (n as f64 * 0.37).sin(),
                yi - 130e3 * (n as f64 * 0.11).cos(),
            );
            let f = |s: f64| k.stencil_factor(d, s).unwrap();
            let (fx, fy) = (f(xk) / f(xi), f(yk) / f(yi));
            let a = k.w_grad_cross(xi - xk, yi - yk, d);
            let (b, base) = k.w_grad_cross_factored(xi - xk, yi - yk, d, fx, fy);
            for (p, q) in a.iter().zip(&b) {
                worst = worst
                    .max((p.0 / q.0 - 1.0).abs())
                    .max((p.1 / q.1 - 1.0).abs());
            }
            // the pair's own kernel value from the common factor
            let r2 = (xi - xk).powi(2) + (yi - yk).powi(2);
            worst = worst.max((base * k.centre_factor(d) / k.w(r2) - 1.0).abs());
        }
        assert!(worst < 1e-13, "{worst:e}");
        assert!(k.stencil_factor(d, 1e12).is_none());
    }

    fn lattice(n: usize, dx: f64) -> Points {
        let mut p = Points::default();
        for j in 0..n {
            for i in 0..n {
                p.x.push(i as f64 * dx);
                p.y.push(j as f64 * dx);
                p.area.push(dx * dx);
            }
        }
        p.n_cells = p.x.len();
        p
    }

    /// ∫∫ W dA = 1, by a fine midpoint quadrature out to 8L, for both conventions.
    #[test]
    fn kernel_integrates_to_one() {
        for kind in [KernelKind::Gaussian, KernelKind::GaussianStd] {
            let l = 150e3;
            let k = Gaussian::new(kind, l);
            let n = 800;
            let h = 16.0 * l / n as f64;
            let mut s = 0.0;
            for j in 0..n {
                for i in 0..n {
                    let x = -8.0 * l + (i as f64 + 0.5) * h;
                    let y = -8.0 * l + (j as f64 + 0.5) * h;
                    s += k.w(x * x + y * y) * h * h;
                }
            }
            assert!((s - 1.0).abs() < 1e-9, "{kind:?}: {s}");
        }
    }

    /// The analytic gradient of W matches a centred difference of W.
    #[test]
    fn kernel_gradient_matches_finite_difference() {
        let k = Gaussian::new(KernelKind::Gaussian, 100e3);
        let (x, y, e) = (70e3, -40e3, 1.0);
        let (_, g) = k.w_grad(x * x + y * y);
        let fd = (k.w((x + e) * (x + e) + y * y) - k.w((x - e) * (x - e) + y * y)) / (2.0 * e);
        assert!((g * x - fd).abs() < 1e-9 * fd.abs(), "{} vs {fd}", g * x);
    }

    /// On a dense lattice (L = 4Δx, 800 neighbours, out to 4L), the difference-form gradient of
    /// a linear field recovers the true gradient to 1e-4 (the Gaussian tail beyond 4L is
    /// 17e⁻¹⁶ ≈ 2e-6); with 20 neighbours at L = 1.5Δx it has the
    /// truncation gain 0.81 of docs/model.md §2.5, and gradient correction restores it exactly.
    #[test]
    fn gradient_of_linear_field() {
        let dx = 10e3;
        let pts = lattice(61, dx);
        let (gx, gy) = (3e-6, -2e-6);
        let f: Vec<f64> = pts
            .x
            .iter()
            .zip(&pts.y)
            .map(|(x, y)| gx * x + gy * y)
            .collect();
        let centre = 30 * 61 + 30;
        let p = [pts.x[centre], pts.y[centre]];
        // dense
        let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, 800);
        let k = Gaussian::new(KernelKind::Gaussian, 4.0 * dx);
        let g = gradient(&k, p, nl.of(centre), &pts, &f, f[centre]);
        assert!((g[0] - gx).abs() < 1e-4 * gx.abs(), "{g:?}");
        assert!((g[1] - gy).abs() < 1e-4 * gy.abs(), "{g:?}");
        // the paper's 20 neighbours at L = 1.5 Δx
        let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, 20);
        let k = Gaussian::new(KernelKind::Gaussian, 1.5 * dx);
        let g = gradient(&k, p, nl.of(centre), &pts, &f, f[centre]);
        assert!((g[0] / gx - 0.81).abs() < 0.01, "gain {}", g[0] / gx);
        let m = correction_matrix(&k, p, nl.of(centre), &pts);
        let gc = apply_correction(m, g);
        assert!((gc[0] - gx).abs() < 1e-9 * gx.abs() && (gc[1] - gy).abs() < 1e-9 * gy.abs());
    }

    /// Interpolation weights of the 20-neighbour lattice sum: 1.00 at L = Δx, 0.955 at 1.5Δx.
    #[test]
    fn interpolation_gain_matches_spec() {
        let dx = 100e3;
        let pts = lattice(11, dx);
        let c = 5 * 11 + 5;
        let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, 20);
        let ones = vec![1.0; pts.len()];
        for (l, want) in [(1.0, 0.9995), (1.5, 0.955)] {
            let k = Gaussian::new(KernelKind::Gaussian, l * dx);
            let (s, _) = interpolate(
                &k,
                [pts.x[c], pts.y[c]],
                nl.of(c),
                &pts,
                &ones,
                Include::All,
            );
            assert!((s - want).abs() < 1e-3, "L={l}Δx: {s}");
        }
    }

    /// The factorised Gaussian stencil equals four direct evaluations.
    #[test]
    fn gaussian_cross_stencil_matches_direct_evaluation() {
        let k = Gaussian::new(KernelKind::Gaussian, 150e3);
        let (dx, dy, d) = (123e3, -77e3, 25e3);
        let fast = k.w_grad_cross(dx, dy, d);
        let direct = [
            k.w_grad((dx + d).powi(2) + dy * dy),
            k.w_grad((dx - d).powi(2) + dy * dy),
            k.w_grad(dx * dx + (dy + d).powi(2)),
            k.w_grad(dx * dx + (dy - d).powi(2)),
        ];
        for (a, b) in fast.iter().zip(direct) {
            assert!((a.0 - b.0).abs() < 1e-14 * b.0 && (a.1 - b.1).abs() < 1e-14 * b.1.abs());
        }
    }

    #[test]
    fn neighbour_list_is_self_then_nearest() {
        let pts = lattice(5, 1.0);
        let nl = NeighbourLists::build(&pts.x, &pts.y, pts.n_cells, 4);
        let l = nl.of(12);
        assert_eq!(l[0], 12);
        let mut rest: Vec<u32> = l[1..].to_vec();
        rest.sort();
        assert_eq!(rest, vec![7, 11, 13, 17]);
    }
}
