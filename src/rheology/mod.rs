//! Internal ice stress: the [`Rheology`] trait and its laws. The default is the Hibler (1979)
//! viscous-plastic law with an elliptical yield curve (docs/model.md §3); [`FreeDrift`] has no stress.
//! Other laws (Mohr–Coulomb, elastic-plastic) plug in behind the same trait.

mod options;

pub use options::{PressureKind, RheologyKind};

/// Strain-rate tensor components, 1/s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StrainRate {
    /// ε̇_xx.
    pub xx: f64,
    /// ε̇_yy.
    pub yy: f64,
    /// ε̇_xy.
    pub xy: f64,
}

/// Vertically integrated stress tensor components, N/m.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stress {
    /// σ_xx.
    pub xx: f64,
    /// σ_yy.
    pub yy: f64,
    /// σ_xy.
    pub xy: f64,
}

/// A constitutive law: stress from strain rate, mean thickness h and compactness A.
pub trait Rheology: Sync + Send {
    /// σ(ε̇, h, A).
    fn stress(&self, e: StrainRate, h: f64, a: f64) -> Stress;
    /// Whether the law produces any stress (lets the dynamics skip stress points).
    fn has_stress(&self) -> bool {
        true
    }
    /// Short name for logs and metadata.
    fn name(&self) -> &'static str;
    /// The law linearised at ε̇: (ζ, η, P_r) with σ = 2η ε̇ + (ζ − η) tr(ε̇) I − P_r/2 I, which
    /// is [`Rheology::stress`] at ε̇ itself (the Picard iterate of an implicit solve); `None`
    /// for a law without stress. Default: `None`.
    fn viscosities(&self, _e: StrainRate, _h: f64, _a: f64) -> Option<Viscosities> {
        None
    }
    /// The plastic part of the law's tangent at ε̇: t = (xx, yy, xy) with the derivative
    /// dσ = 2η dε̇ + (ζ − η) tr(dε̇) I − t (t : dε̇), t : dε̇ = t_xx dε̇_xx + t_yy dε̇_yy +
    /// 2 t_xy dε̇_xy, for (ζ, η) of [`Rheology::viscosities`]; `None` where the derivative is
    /// the linearisation itself. Default: `None`.
    fn plastic_tangent(&self, _e: StrainRate, _h: f64, _a: f64) -> Option<[f64; 3]> {
        None
    }
    /// The law linearised at ε̇ with a further deformation rate `unresolved` (1/s) that the
    /// strain rates do not see, added to Δ in quadrature: a plastic law's viscosities fall
    /// with it, so a damping at these viscosities stays within the yield stress. Default: the
    /// law at ε̇ alone ([`Rheology::viscosities`]).
    fn viscosities_with(
        &self,
        e: StrainRate,
        _unresolved: f64,
        h: f64,
        a: f64,
    ) -> Option<Viscosities> {
        self.viscosities(e, h, a)
    }
}

/// The viscosities and pressure of a linearised law (see [`Rheology::viscosities`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Viscosities {
    /// Bulk viscosity ζ, kg/s.
    pub zeta: f64,
    /// Shear viscosity η, kg/s.
    pub eta: f64,
    /// Pressure P_r, N/m.
    pub pressure: f64,
}

/// No internal stress.
#[derive(Debug, Clone, Copy, Default)]
pub struct FreeDrift;

impl Rheology for FreeDrift {
    fn stress(&self, _e: StrainRate, _h: f64, _a: f64) -> Stress {
        Stress::default()
    }
    fn has_stress(&self) -> bool {
        false
    }
    fn name(&self) -> &'static str {
        "free-drift"
    }
}

/// Hibler (1979) viscous-plastic law (docs/model.md §3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViscousPlastic {
    /// P*, N/m².
    pub p_star: f64,
    /// Ellipse aspect ratio e.
    pub e: f64,
    /// Strength concentration parameter C.
    pub c: f64,
    /// ζ_max = zeta_max_factor · P, s.
    pub zeta_max_factor: f64,
    /// Δ_min, 1/s.
    pub delta_min: f64,
    /// ζ_min, kg/s (0 = none).
    pub zeta_min: f64,
    /// Pressure term.
    pub pressure: PressureKind,
}

impl ViscousPlastic {
    /// Ice strength P = P* h exp(−C(1 − A)), N/m.
    pub fn strength(&self, h: f64, a: f64) -> f64 {
        self.p_star * h.max(0.0) * (-self.c * (1.0 - a)).exp()
    }

    /// Δ = [D_D² + e⁻²(D_T² + D_S²)]^½.
    pub fn delta(&self, s: StrainRate) -> f64 {
        let dd = s.xx + s.yy;
        let dt = s.xx - s.yy;
        let ds = 2.0 * s.xy;
        (dd * dd + (dt * dt + ds * ds) / (self.e * self.e)).sqrt()
    }
}

impl Rheology for ViscousPlastic {
    fn stress(&self, s: StrainRate, h: f64, a: f64) -> Stress {
        let p = self.strength(h, a);
        if p <= 0.0 {
            return Stress::default();
        }
        let delta = self.delta(s);
        let zeta_max = self.zeta_max_factor * p;
        let zeta = (p / (2.0 * delta.max(self.delta_min)))
            .min(zeta_max)
            .max(self.zeta_min);
        let eta = zeta / (self.e * self.e);
        let pr = match self.pressure {
            PressureKind::Hibler79 => p,
            PressureKind::Replacement => (2.0 * delta * zeta).min(p),
        };
        let div = s.xx + s.yy;
        Stress {
            xx: 2.0 * eta * s.xx + (zeta - eta) * div - 0.5 * pr,
            yy: 2.0 * eta * s.yy + (zeta - eta) * div - 0.5 * pr,
            xy: 2.0 * eta * s.xy,
        }
    }
    fn name(&self) -> &'static str {
        "viscous-plastic"
    }
    fn viscosities(&self, s: StrainRate, h: f64, a: f64) -> Option<Viscosities> {
        self.viscosities_with(s, 0.0, h, a)
    }
    /// On the yield curve (Δ > Δ_min, ζ = P/2Δ between its bounds, P_r = P) the stress is
    /// σ = P/(2Δ) C₀ ε̇ − P/2 I with C₀ the law at ζ = 1, η = 1/e², and Δ² = ε̇ : C₀ ε̇, so
    /// dσ = ζ (C₀ − s sᵀ) dε̇ with s = C₀ ε̇/Δ: t = √ζ s. Its null direction is ε̇ itself
    /// (the stress does not grow with the deformation rate), and C − t tᵀ stays positive
    /// semi-definite.
    fn plastic_tangent(&self, s: StrainRate, h: f64, a: f64) -> Option<[f64; 3]> {
        let p = self.strength(h, a);
        let delta = self.delta(s);
        if p <= 0.0 || delta <= self.delta_min {
            return None;
        }
        let zeta = p / (2.0 * delta);
        if zeta >= self.zeta_max_factor * p || zeta <= self.zeta_min {
            return None;
        }
        let ie2 = 1.0 / (self.e * self.e);
        let div = s.xx + s.yy;
        let k = zeta.sqrt() / delta;
        Some([
            k * (2.0 * ie2 * s.xx + (1.0 - ie2) * div),
            k * (2.0 * ie2 * s.yy + (1.0 - ie2) * div),
            k * 2.0 * ie2 * s.xy,
        ])
    }
    fn viscosities_with(
        &self,
        s: StrainRate,
        unresolved: f64,
        h: f64,
        a: f64,
    ) -> Option<Viscosities> {
        let p = self.strength(h, a);
        if p <= 0.0 {
            return Some(Viscosities::default());
        }
        let delta = self.delta(s).hypot(unresolved);
        let zeta = (p / (2.0 * delta.max(self.delta_min)))
            .min(self.zeta_max_factor * p)
            .max(self.zeta_min);
        let pressure = match self.pressure {
            PressureKind::Hibler79 => p,
            PressureKind::Replacement => (2.0 * delta * zeta).min(p),
        };
        Some(Viscosities {
            zeta,
            eta: zeta / (self.e * self.e),
            pressure,
        })
    }
}

/// A linear viscous fluid with fixed bulk and shear viscosities and no pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearViscous {
    /// Bulk viscosity ζ, kg/s.
    pub zeta: f64,
    /// Shear viscosity η, kg/s.
    pub eta: f64,
}

impl Rheology for LinearViscous {
    fn stress(&self, s: StrainRate, _h: f64, _a: f64) -> Stress {
        let div = s.xx + s.yy;
        Stress {
            xx: 2.0 * self.eta * s.xx + (self.zeta - self.eta) * div,
            yy: 2.0 * self.eta * s.yy + (self.zeta - self.eta) * div,
            xy: 2.0 * self.eta * s.xy,
        }
    }
    fn name(&self) -> &'static str {
        "linear-viscous"
    }
    fn viscosities(&self, _e: StrainRate, _h: f64, _a: f64) -> Option<Viscosities> {
        Some(Viscosities {
            zeta: self.zeta,
            eta: self.eta,
            pressure: 0.0,
        })
    }
}

/// The law of `kind`, with the constants `vp` when it is the viscous-plastic one and `lin`
/// when it is the linear viscous one.
pub fn new(kind: RheologyKind, vp: ViscousPlastic, lin: LinearViscous) -> Box<dyn Rheology> {
    match kind {
        RheologyKind::ViscousPlastic => Box::new(vp),
        RheologyKind::FreeDrift => Box::new(FreeDrift),
        RheologyKind::LinearViscous => Box::new(lin),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::base::numeric::test_rng as rng;

    /// The elliptical yield curve in stress invariants: ((σ_I + P/2)/(P/2))² + (σ_II/(P/2e))²,
    /// with σ_I = (σ1+σ2)/2 and σ_II = (σ1−σ2)/2 (principal stresses). 1 on the curve.
    fn yield_function(s: Stress, p: f64, e: f64) -> f64 {
        let si = 0.5 * (s.xx + s.yy);
        let sii = (0.25 * (s.xx - s.yy).powi(2) + s.xy * s.xy).sqrt();
        ((si + 0.5 * p) / (0.5 * p)).powi(2) + (sii / (0.5 * p / e)).powi(2)
    }

    fn vp() -> ViscousPlastic {
        crate::config::PhysicsConfig::default().viscous_plastic()
    }

    /// The plastic tangent is the law's derivative: central differences of σ along random
    /// directions dε̇ match 2η dε̇ + (ζ − η) tr(dε̇) I − t (t : dε̇) on the yield curve, for both
    /// pressure terms; below Δ_min (the viscous regime) there is none.
    #[test]
    fn the_plastic_tangent_is_the_derivative_of_the_stress() {
        let mut seed = 3;
        for pressure in [PressureKind::Replacement, PressureKind::Hibler79] {
            let r = ViscousPlastic { pressure, ..vp() };
            let mut tested = 0;
            for _ in 0..500 {
                let mut e = || 1e-6 * rng(&mut seed);
                let s = StrainRate {
                    xx: e(),
                    yy: e(),
                    xy: e(),
                };
                let d = StrainRate {
                    xx: e(),
                    yy: e(),
                    xy: e(),
                };
                let (h, a) = (1.0 + rng(&mut seed).abs(), 0.9);
                let Some(t) = r.plastic_tangent(s, h, a) else {
                    assert!(r.delta(s) <= r.delta_min, "no tangent at {s:?}");
                    continue;
                };
                if r.delta(s) < 10.0 * r.delta_min {
                    continue;
                }
                tested += 1;
                let v = r.viscosities(s, h, a).unwrap();
                let td = t[0] * d.xx + t[1] * d.yy + 2.0 * t[2] * d.xy;
                let div = d.xx + d.yy;
                let want = [
                    2.0 * v.eta * d.xx + (v.zeta - v.eta) * div - t[0] * td,
                    2.0 * v.eta * d.yy + (v.zeta - v.eta) * div - t[1] * td,
                    2.0 * v.eta * d.xy - t[2] * td,
                ];
                // a perturbation of 1e-5 of the state: the differences' error is of its square
                let step = 1e-5 * r.delta(s) / r.delta(d);
                let at = |k: f64| {
                    r.stress(
                        StrainRate {
                            xx: s.xx + k * d.xx,
                            yy: s.yy + k * d.yy,
                            xy: s.xy + k * d.xy,
                        },
                        h,
                        a,
                    )
                };
                let (p, m) = (at(step), at(-step));
                let fd = [
                    (p.xx - m.xx) / (2.0 * step),
                    (p.yy - m.yy) / (2.0 * step),
                    (p.xy - m.xy) / (2.0 * step),
                ];
                let scale = want.iter().chain(&fd).fold(0.0f64, |m, x| m.max(x.abs()));
                for c in 0..3 {
                    assert!(
                        (fd[c] - want[c]).abs() < 1e-6 * scale,
                        "{pressure:?}: finite differences {fd:?}, tangent {want:?}"
                    );
                }
            }
            assert!(tested > 400, "{tested} plastic states");
        }
        let r = vp();
        let slow = StrainRate {
            xx: 0.5 * r.delta_min,
            yy: 0.0,
            xy: 0.0,
        };
        assert_eq!(r.plastic_tangent(slow, 1.0, 1.0), None);
    }

    #[test]
    fn plastic_stress_lies_on_the_yield_ellipse() {
        let r = vp();
        let mut seed = 42;
        for _ in 0..1000 {
            let s = StrainRate {
                xx: 1e-6 * rng(&mut seed),
                yy: 1e-6 * rng(&mut seed),
                xy: 1e-6 * rng(&mut seed),
            };
            let (h, a) = (
                1.0 + 2.0 * rng(&mut seed).abs(),
                0.8 + 0.2 * rng(&mut seed).abs(),
            );
            if r.delta(s) < 10.0 * r.delta_min {
                continue;
            }
            let p = r.strength(h, a);
            let f = yield_function(r.stress(s, h, a), p, r.e);
            assert!((f - 1.0).abs() < 1e-10, "off the ellipse: {f} for {s:?}");
        }
    }

    #[test]
    fn viscous_stress_lies_inside_the_yield_ellipse() {
        let r = vp();
        let mut seed = 7;
        for _ in 0..1000 {
            let s = StrainRate {
                xx: 5e-10 * rng(&mut seed),
                yy: 5e-10 * rng(&mut seed),
                xy: 5e-10 * rng(&mut seed),
            };
            let d = r.delta(s);
            assert!(d < r.delta_min);
            let p = r.strength(2.0, 1.0);
            let f = yield_function(r.stress(s, 2.0, 1.0), p, r.e);
            // inside, at (Δ/Δ_min)² of the way out
            assert!(f < 1.0, "{f}");
            assert!((f - (d / r.delta_min).powi(2)).abs() < 1e-9, "{f}");
        }
    }

    /// An unresolved deformation rate adds to Δ in quadrature: the VP law's viscosities with
    /// it are those of a deformation with Δ = (Δ² + Δ_u²)^½, and the linear law ignores it.
    #[test]
    fn an_unresolved_rate_adds_to_delta() {
        let r = vp();
        let lin = LinearViscous {
            zeta: 3e12,
            eta: 1e12,
        };
        let div = |d: f64| StrainRate {
            xx: 0.5 * d,
            yy: 0.5 * d,
            xy: 0.0,
        };
        for (d, extra) in [(3e-7, 4e-7), (1e-10, 5e-9), (2e-6, 0.0)] {
            let got = r.viscosities_with(div(d), extra, 2.0, 0.97).unwrap();
            let want = r.viscosities(div(d.hypot(extra)), 2.0, 0.97).unwrap();
            assert!(
                (got.zeta / want.zeta - 1.0).abs() < 1e-14,
                "{got:?} {want:?}"
            );
            assert!((got.eta / want.eta - 1.0).abs() < 1e-14, "{got:?} {want:?}");
            let l = lin.viscosities_with(div(d), extra, 2.0, 0.97).unwrap();
            assert_eq!((l.zeta, l.eta), (3e12, 1e12));
        }
        // none: the law itself
        let s = StrainRate {
            xx: 1e-7,
            yy: -3e-7,
            xy: 2e-7,
        };
        let a = r.viscosities_with(s, 0.0, 1.5, 1.0).unwrap();
        let b = r.viscosities(s, 1.5, 1.0).unwrap();
        assert_eq!((a.zeta, a.eta, a.pressure), (b.zeta, b.eta, b.pressure));
    }

    #[test]
    fn strength_is_hibler() {
        let r = vp();
        assert_eq!(r.strength(2.0, 1.0), 10_000.0);
        assert!((r.strength(1.0, 0.9) - 5000.0 * (-2.0f64).exp()).abs() < 1e-9);
    }

    #[test]
    fn replacement_pressure_gives_zero_stress_at_rest() {
        let mut r = vp();
        r.pressure = PressureKind::Replacement;
        let s = r.stress(StrainRate::default(), 2.0, 1.0);
        assert_eq!(s, Stress::default());
        let h = vp().stress(StrainRate::default(), 2.0, 1.0);
        assert_eq!(h.xx, -5000.0);
    }

    /// The linearisation an implicit solve freezes is the law itself at the strain rate it
    /// was taken at: 2η ε̇ + (ζ − η) tr ε̇ I − P_r/2 I equals `stress` to rounding, both
    /// pressures, in the plastic and the viscous regimes.
    #[test]
    fn viscosities_reproduce_the_stress_where_they_are_taken() {
        let mut seed = 11u64;
        for pressure in [PressureKind::Hibler79, PressureKind::Replacement] {
            let mut r = vp();
            r.pressure = pressure;
            for k in 0..200 {
                let scale = 10f64.powi(-(k % 5) - 6); // 1e-6 .. 1e-10 1/s, across Δ_min
                let e = StrainRate {
                    xx: scale * rng(&mut seed),
                    yy: scale * rng(&mut seed),
                    xy: scale * rng(&mut seed),
                };
                let (h, a) = (1.0 + rng(&mut seed), 0.9 + 0.1 * rng(&mut seed).abs());
                let s = r.stress(e, h, a);
                let v = r.viscosities(e, h, a).unwrap();
                let d = e.xx + e.yy;
                let lin = [
                    2.0 * v.eta * e.xx + (v.zeta - v.eta) * d - 0.5 * v.pressure,
                    2.0 * v.eta * e.yy + (v.zeta - v.eta) * d - 0.5 * v.pressure,
                    2.0 * v.eta * e.xy,
                ];
                let p = r.strength(h, a);
                for (got, want) in lin.iter().zip([s.xx, s.yy, s.xy]) {
                    assert!(
                        (got - want).abs() <= 1e-12 * p,
                        "{pressure:?} {e:?}: {got} {want}"
                    );
                }
            }
        }
        assert!(
            FreeDrift
                .viscosities(StrainRate::default(), 1.0, 1.0)
                .is_none()
        );
    }
}
