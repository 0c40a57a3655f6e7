//! Smoothing of the cells' velocity, thickness and compactness once per full step (the
//! paper's §2g; docs/model.md §2.4): Shepard, literal or the conserving pairwise exchange.

use rayon::prelude::*;

use super::Simulation;
use crate::config::IceSmoothing;
use crate::dynamics::shepard_at;
use crate::sph::{Gaussian, Include, Kernel, NeighbourLists, Points, interpolate};

/// [`IceSmoothing::Conserving`] of the cells' h and A: every pair (i, j) of cells in either's
/// neighbour list exchanges a_i a_j W_ij (f_j − f_i)/max(D_i, D_j) of a·f, with D_i = a_i W(0)
/// + Σ a_j W_ij over the pairs of i. Jacobi: from the fields before smoothing.
pub fn conserving_smooth(
    kern: &Gaussian,
    nl: &NeighbourLists,
    pts: &Points,
) -> (Vec<f64>, Vec<f64>) {
    let n = pts.n_cells;
    let mut pairs: Vec<(u32, u32)> = (0..n)
        .flat_map(|i| {
            nl.of(i).iter().filter_map(move |&j| {
                let (a, b) = (i as u32, j);
                ((b as usize) < n && a != b).then(|| (a.min(b), a.max(b)))
            })
        })
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    let w: Vec<f64> = pairs
        .iter()
        .map(|&(i, j)| {
            let (i, j) = (i as usize, j as usize);
            let (dx, dy) = (pts.x[i] - pts.x[j], pts.y[i] - pts.y[j]);
            kern.w(dx * dx + dy * dy)
        })
        .collect();
    let mut d: Vec<f64> = (0..n).map(|i| pts.area[i] * kern.w(0.0)).collect();
    for (&(i, j), &wij) in pairs.iter().zip(&w) {
        d[i as usize] += pts.area[j as usize] * wij;
        d[j as usize] += pts.area[i as usize] * wij;
    }
    let mut vol_h: Vec<f64> = (0..n).map(|i| pts.area[i] * pts.h[i]).collect();
    let mut vol_a: Vec<f64> = (0..n).map(|i| pts.area[i] * pts.conc[i]).collect();
    for (&(i, j), &wij) in pairs.iter().zip(&w) {
        let (i, j) = (i as usize, j as usize);
        let s = pts.area[i] * pts.area[j] * wij / d[i].max(d[j]);
        let fh = s * (pts.h[j] - pts.h[i]);
        let fa = s * (pts.conc[j] - pts.conc[i]);
        vol_h[i] += fh;
        vol_h[j] -= fh;
        vol_a[i] += fa;
        vol_a[j] -= fa;
    }
    (
        (0..n).map(|i| vol_h[i] / pts.area[i]).collect(),
        (0..n).map(|i| vol_a[i] / pts.area[i]).collect(),
    )
}

impl Simulation {
    /// Velocity smoothing (L_smth, coastal points included, eq 2) and h, A smoothing (L_smth,
    /// Shepard-normalised, coastal points excluded), all from the pre-smoothing fields.
    pub fn smooth(&mut self) {
        let sph = &self.cfg.sph;
        let (smooth_velocity, smooth_ice) = (sph.smooths_velocity(), sph.smooths_ice());
        if !(smooth_velocity || smooth_ice) {
            return;
        }
        let pts = self.points();
        let kern = Gaussian::new(sph.kernel, self.cfg.smoothing_length());
        let nl = &self.neighbours;
        let shepard = sph.shepard;
        let rule = sph.ice_smoothing;
        let new: Vec<[f64; 4]> = (0..self.cells.len())
            .into_par_iter()
            .map(|i| {
                let nb = nl.of(i);
                let q = [pts.x[i], pts.y[i]];
                let vel = |f: &[f64]| {
                    let (s, w) = interpolate(&kern, q, nb, &pts, f, Include::All);
                    if shepard && w > 0.0 { s / w } else { s }
                };
                let ice = |f: &[f64]| match rule {
                    IceSmoothing::Shepard => shepard_at(&kern, i, nb, &pts, f, Include::CellsOnly),
                    IceSmoothing::Literal => {
                        interpolate(&kern, q, nb, &pts, f, Include::CellsOnly).0
                    }
                    IceSmoothing::Conserving => f[i],
                };
                [vel(&pts.u), vel(&pts.v), ice(&pts.h), ice(&pts.conc)]
            })
            .collect();
        let conserving = (smooth_ice && rule == IceSmoothing::Conserving)
            .then(|| conserving_smooth(&kern, nl, &pts));
        for (i, s) in new.into_iter().enumerate() {
            if smooth_velocity {
                self.cells.u[i] = s[0];
                self.cells.v[i] = s[1];
            }
            if smooth_ice {
                let (h, a) = match &conserving {
                    Some((h, a)) => (h[i], a[i]),
                    None => (s[2], s[3]),
                };
                self.cells.h[i] = h;
                self.cells.conc[i] = a.clamp(0.0, 1.0);
            }
        }
    }
}
