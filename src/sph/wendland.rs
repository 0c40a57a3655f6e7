//! The two-dimensional Wendland C2 kernel, of compact support: the kernel of the consistent
//! operator ([`super::consistent`]).
//!
//! With support radius r_s, h = r_s/2 and q = r/h,
//!
//! W(r) = (7 / (4π h²)) (1 − q/2)⁴ (1 + 2q) for q ≤ 2, and 0 beyond,
//!
//! of unit area (∫ W dA = (7/2) ∫₀² q (1 − q/2)⁴ (1 + 2q) dq = 1). Its radial derivative is
//! dW/dr = −(7/(4π h³)) 5q (1 − q/2)³, so the gradient
//! ∇_p W(|r_p − r_k|) = g (r_p − r_k) has g = (dW/dr)/r = −(35/(4π h⁴)) (1 − q/2)³, finite at
//! r = 0. W, its gradient and its second derivative vanish at the support radius.

use super::Kernel;

/// The 2-D Wendland C2 kernel of support radius r_s (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wendland {
    /// Support radius r_s, m.
    support: f64,
    /// h = r_s/2, m.
    h: f64,
    /// 7/(4π h²), 1/m².
    norm: f64,
    /// 35/(4π h⁴) = 5 norm/h², 1/m⁴.
    grad_norm: f64,
}

impl Wendland {
    /// The kernel of support radius `support` (m, positive and finite).
    pub fn new(support: f64) -> Self {
        assert!(
            support.is_finite() && support > 0.0,
            "Wendland support radius must be positive, got {support}"
        );
        let h = 0.5 * support;
        let norm = 7.0 / (4.0 * std::f64::consts::PI * h * h);
        Wendland {
            support,
            h,
            norm,
            grad_norm: 5.0 * norm / (h * h),
        }
    }

    /// The support radius r_s, m: W and ∇W are zero at and beyond it.
    pub fn support(&self) -> f64 {
        self.support
    }

    /// 1 − q/2 = 1 − r/r_s, or `None` at and beyond the support.
    #[inline]
    fn s(&self, r2: f64) -> Option<f64> {
        let s = 1.0 - r2.sqrt() / self.support;
        (s > 0.0).then_some(s)
    }
}

impl Kernel for Wendland {
    #[inline]
    fn w(&self, r2: f64) -> f64 {
        match self.s(r2) {
            Some(s) => {
                let q = r2.sqrt() / self.h;
                self.norm * s * s * s * s * (1.0 + 2.0 * q)
            }
            None => 0.0,
        }
    }

    #[inline]
    fn w_grad(&self, r2: f64) -> (f64, f64) {
        match self.s(r2) {
            Some(s) => {
                let q = r2.sqrt() / self.h;
                let s3 = s * s * s;
                (self.norm * s3 * s * (1.0 + 2.0 * q), -self.grad_norm * s3)
            }
            None => (0.0, 0.0),
        }
    }

    /// h = r_s/2, m.
    fn length(&self) -> f64 {
        self.h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫∫ W dA = 1 by a midpoint quadrature over the support's bounding square (W is C2 and
    /// vanishes with its first three derivatives at r_s, so the rule converges fast).
    #[test]
    fn wendland_integrates_to_one() {
        for rs in [1.0, 75e3] {
            let k = Wendland::new(rs);
            let n = 1000;
            let d = 2.0 * rs / n as f64;
            let mut s = 0.0;
            for j in 0..n {
                let y = -rs + (j as f64 + 0.5) * d;
                for i in 0..n {
                    let x = -rs + (i as f64 + 0.5) * d;
                    s += k.w(x * x + y * y);
                }
            }
            s *= d * d;
            assert!((s - 1.0).abs() < 1e-6, "r_s = {rs}: ∫W = {s}");
        }
    }

    /// W and ∇W are zero at and beyond r_s, positive (W) just inside it, and W(0) = 7/(4πh²).
    #[test]
    fn wendland_vanishes_at_and_beyond_the_support() {
        let rs = 30e3;
        let k = Wendland::new(rs);
        for r in [rs, rs * (1.0 + 1e-12), 1.5 * rs, 10.0 * rs] {
            assert_eq!(k.w(r * r), 0.0, "r = {r}");
            assert_eq!(k.w_grad(r * r), (0.0, 0.0), "r = {r}");
        }
        let r = rs * (1.0 - 1e-3);
        let (w, g) = k.w_grad(r * r);
        assert!(w > 0.0 && g < 0.0);
        // near the edge W ~ (1 − r/r_s)⁴: tiny
        assert!(w < 1e-11 * k.w(0.0), "{w}");
        let h = rs / 2.0;
        assert!((k.w(0.0) - 7.0 / (4.0 * std::f64::consts::PI * h * h)).abs() < 1e-15 * k.w(0.0));
        assert_eq!(k.length(), h);
        assert_eq!(k.support(), rs);
    }

    /// g·(x, y) matches centred differences of W in x and y, at points across the support.
    #[test]
    fn wendland_gradient_matches_finite_difference() {
        let rs = 40e3;
        let k = Wendland::new(rs);
        let e = 1e-3;
        for (x, y) in [
            (1e3, 0.5e3),
            (7e3, -3e3),
            (-15e3, 11e3),
            (25e3, 20e3),
            (-2e3, -38e3),
        ] {
            let (_, g) = k.w_grad(x * x + y * y);
            let w = |a: f64, b: f64| k.w(a * a + b * b);
            let fx = (w(x + e, y) - w(x - e, y)) / (2.0 * e);
            let fy = (w(x, y + e) - w(x, y - e)) / (2.0 * e);
            let scale = k.grad_norm * rs; // |∇W| scale, 1/m³
            assert!((g * x - fx).abs() < 1e-7 * scale, "x: {} vs {fx}", g * x);
            assert!((g * y - fy).abs() < 1e-7 * scale, "y: {} vs {fy}", g * y);
        }
        // at r = 0 the gradient is zero and g is the finite limit
        let (w0, g0) = k.w_grad(0.0);
        assert_eq!(w0, k.w(0.0));
        assert!((g0 + k.grad_norm).abs() < 1e-15 * k.grad_norm);
    }
}
