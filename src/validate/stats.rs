//! Drift statistics of Lindsay & Stern (2004) §3a (docs/model.md §10): RMSD (eq 14), the complex
//! least-squares fit w = A e^{iθ} z + D (eq 15) with its R², the speed bias, and the median R²
//! over 160-km × 1-month bins (Thomas 1999). Vectors are complex numbers u + iv in plane axes.

use std::collections::BTreeMap;

use serde::Serialize;

/// A 2-vector as a complex number (re, im).
pub type C = [f64; 2];

fn sub(a: C, b: C) -> C {
    [a[0] - b[0], a[1] - b[1]]
}
fn mul(a: C, b: C) -> C {
    [a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]]
}
fn abs2(a: C) -> f64 {
    a[0] * a[0] + a[1] * a[1]
}

/// The complex least-squares fit w = c z + D.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fit {
    /// c = A e^{iθ}.
    pub c: C,
    /// D, m/s.
    pub d: C,
    /// Fraction of the variance of w explained by c z + D.
    pub r2: f64,
}

impl Fit {
    /// |c|.
    pub fn scale(&self) -> f64 {
        self.c[0].hypot(self.c[1])
    }
    /// arg c in degrees (> 0: w counter-clockwise of z).
    pub fn angle_deg(&self) -> f64 {
        self.c[1].atan2(self.c[0]).to_degrees()
    }
    /// The fit's prediction c z + D.
    pub fn predict(&self, z: C) -> C {
        let cz = mul(self.c, z);
        [cz[0] + self.d[0], cz[1] + self.d[1]]
    }
}

/// Fit w = c z + D by complex least squares (docs/model.md §10): c = Σ(z−z̄)*(w−w̄)/Σ|z−z̄|², D = w̄ − c z̄,
/// R² = |Σ(z−z̄)*(w−w̄)|²/(Σ|z−z̄|² Σ|w−w̄|²). `None` with fewer than 3 pairs or no variance.
pub fn complex_fit(z: &[C], w: &[C]) -> Option<Fit> {
    let n = z.len();
    if n < 3 || w.len() != n {
        return None;
    }
    let mean = |v: &[C]| {
        let s = v.iter().fold([0.0, 0.0], |a, b| [a[0] + b[0], a[1] + b[1]]);
        [s[0] / n as f64, s[1] / n as f64]
    };
    let (zm, wm) = (mean(z), mean(w));
    let (mut szw, mut szz, mut sww) = ([0.0, 0.0], 0.0, 0.0);
    for (a, b) in z.iter().zip(w) {
        let (dz, dw) = (sub(*a, zm), sub(*b, wm));
        // conj(dz)·dw
        szw[0] += dz[0] * dw[0] + dz[1] * dw[1];
        szw[1] += dz[0] * dw[1] - dz[1] * dw[0];
        szz += abs2(dz);
        sww += abs2(dw);
    }
    if szz <= 0.0 || sww <= 0.0 {
        return None;
    }
    let c = [szw[0] / szz, szw[1] / szz];
    let cz = mul(c, zm);
    Some(Fit {
        c,
        d: [wm[0] - cz[0], wm[1] - cz[1]],
        r2: abs2(szw) / (szz * sww),
    })
}

/// One model–buoy pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// Buoy velocity z, m/s.
    pub buoy: C,
    /// Model (or baseline) velocity w, m/s.
    pub model: C,
    /// Plane position of the mid-point, m.
    pub xy: [f64; 2],
    /// Calendar month of the mid-point: year·12 + month − 1.
    pub month: i32,
}

/// The statistics of a set of pairs (the keys of `validation.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats {
    /// Number of pairs.
    pub n: usize,
    /// RMSD (eq 14), m/s.
    pub rmsd_ms: f64,
    /// Vector correlation R = √R² of the unbinned fit.
    pub r: f64,
    /// R² of the unbinned fit (eq 15).
    pub r2: f64,
    /// Magnitude scaling A = |c| of the unbinned fit.
    pub scale: f64,
    /// Angle bias θ = arg c, degrees, > 0 when the model turns counter-clockwise of the buoys.
    pub angle_bias_deg: f64,
    /// Mean speed of the buoys, m/s.
    pub buoy_speed_ms: f64,
    /// Mean speed of the model, m/s.
    pub model_speed_ms: f64,
    /// Speed bias N⁻¹Σ(|w| − |z|), m/s.
    pub speed_bias_ms: f64,
    /// Speed bias as a fraction of the mean buoy speed, Σ(|w| − |z|)/Σ|z|.
    pub speed_bias_frac: f64,
    /// Median R² over the bins with enough pairs (NaN → null when there are none).
    pub r2_median_binned: Option<f64>,
    /// Median RMSD over the same bins, m/s.
    pub rmsd_median_binned_ms: Option<f64>,
    /// Bins used for the medians.
    pub bins: usize,
}

/// Bin of a pair: 160-km squares of the plane, origin at the pole, axis-aligned, × month.
pub fn bin_of(p: &Pair, size_m: f64) -> (i64, i64, i32) {
    (
        (p.xy[0] / size_m).floor() as i64,
        (p.xy[1] / size_m).floor() as i64,
        p.month,
    )
}

/// Pairs grouped by bin.
pub fn bins(pairs: &[Pair], size_m: f64) -> BTreeMap<(i64, i64, i32), Vec<Pair>> {
    let mut m: BTreeMap<_, Vec<Pair>> = BTreeMap::new();
    for p in pairs {
        m.entry(bin_of(p, size_m)).or_default().push(*p);
    }
    m
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    crate::base::numeric::median(&mut v)
}

/// RMSD of model against buoy (eq 14), m/s.
pub fn rmsd(pairs: &[Pair]) -> f64 {
    (pairs
        .iter()
        .map(|p| abs2(sub(p.model, p.buoy)))
        .sum::<f64>()
        / pairs.len() as f64)
        .sqrt()
}

/// Mean speed difference N⁻¹Σ(|w| − |z|), m/s.
pub fn speed_bias(pairs: &[Pair]) -> f64 {
    let speed = |c: C| c[0].hypot(c[1]);
    pairs
        .iter()
        .map(|p| speed(p.model) - speed(p.buoy))
        .sum::<f64>()
        / pairs.len() as f64
}

/// Statistics of `pairs`; bins of `bin_m` with at least `min_per_bin` pairs enter the medians.
/// `None` when there are fewer than 3 pairs.
pub fn stats(pairs: &[Pair], bin_m: f64, min_per_bin: usize) -> Option<Stats> {
    let n = pairs.len();
    let z: Vec<C> = pairs.iter().map(|p| p.buoy).collect();
    let w: Vec<C> = pairs.iter().map(|p| p.model).collect();
    let fit = complex_fit(&z, &w)?;
    let sz: f64 = z.iter().map(|a| a[0].hypot(a[1])).sum();
    let sw: f64 = w.iter().map(|a| a[0].hypot(a[1])).sum();
    let (mut r2s, mut rmsds) = (vec![], vec![]);
    for b in bins(pairs, bin_m).values() {
        if b.len() < min_per_bin {
            continue;
        }
        let bz: Vec<C> = b.iter().map(|p| p.buoy).collect();
        let bw: Vec<C> = b.iter().map(|p| p.model).collect();
        if let Some(f) = complex_fit(&bz, &bw) {
            r2s.push(f.r2);
            rmsds.push(rmsd(b));
        }
    }
    Some(Stats {
        n,
        rmsd_ms: rmsd(pairs),
        r: fit.r2.sqrt(),
        r2: fit.r2,
        scale: fit.scale(),
        angle_bias_deg: fit.angle_deg(),
        buoy_speed_ms: sz / n as f64,
        model_speed_ms: sw / n as f64,
        speed_bias_ms: (sw - sz) / n as f64,
        speed_bias_frac: (sw - sz) / sz,
        bins: r2s.len(),
        r2_median_binned: median(r2s),
        rmsd_median_binned_ms: median(rmsds),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random stream (xorshift), uniform in [−1, 1).
    struct Noise(u64);
    impl Noise {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    fn synthetic(n: usize, c: C, d: C, noise: f64, seed: u64) -> Vec<Pair> {
        let mut r = Noise(seed);
        (0..n)
            .map(|k| {
                let z = [0.1 * r.next(), 0.1 * r.next()];
                let cz = mul(c, z);
                let w = [
                    cz[0] + d[0] + noise * r.next(),
                    cz[1] + d[1] + noise * r.next(),
                ];
                Pair {
                    buoy: z,
                    model: w,
                    xy: [(k % 7) as f64 * 100e3, (k % 5) as f64 * 100e3],
                    month: 2024 * 12 + (k % 3) as i32,
                }
            })
            .collect()
    }

    #[test]
    fn the_fit_recovers_a_known_scaling_and_turning() {
        let c = [
            1.2 * 10f64.to_radians().cos(),
            1.2 * 10f64.to_radians().sin(),
        ];
        // noise uniform in ±0.02 on each component: variance 2·0.02²/3 against the signal
        // variance 1.44·2·0.1²/3, so R² = 14.4/(14.4 + 0.4) = 0.973
        let pairs = synthetic(20000, c, [0.0, 0.0], 0.02, 7);
        let s = stats(&pairs, 160e3, 10).unwrap();
        assert!((s.scale - 1.2).abs() < 0.01, "A = {}", s.scale);
        assert!(
            (s.angle_bias_deg - 10.0).abs() < 0.3,
            "θ = {}",
            s.angle_bias_deg
        );
        let expect = 14.4 / 14.8;
        assert!(
            (s.r2 - expect).abs() < 0.005,
            "R² = {} against {expect}",
            s.r2
        );
        // noise-free: exact
        let s = stats(&synthetic(100, c, [0.0, 0.0], 0.0, 3), 160e3, 10).unwrap();
        assert!((s.r2 - 1.0).abs() < 1e-12 && (s.scale - 1.2).abs() < 1e-12);
        assert!((s.angle_bias_deg - 10.0).abs() < 1e-10);
    }

    #[test]
    fn a_constant_offset_changes_neither_r2_nor_the_scaling() {
        let c = [0.9, -0.2];
        let a = stats(&synthetic(500, c, [0.0, 0.0], 0.03, 11), 160e3, 10).unwrap();
        let b = stats(&synthetic(500, c, [0.05, -0.08], 0.03, 11), 160e3, 10).unwrap();
        assert!((a.r2 - b.r2).abs() < 1e-12, "{} vs {}", a.r2, b.r2);
        assert!((a.scale - b.scale).abs() < 1e-12);
        assert!((a.r2_median_binned.unwrap() - b.r2_median_binned.unwrap()).abs() < 1e-12);
        // but the RMSD sees it
        assert!(b.rmsd_ms > a.rmsd_ms + 0.05);
        let fit = complex_fit(
            &synthetic(500, c, [0.05, -0.08], 0.0, 1)
                .iter()
                .map(|p| p.buoy)
                .collect::<Vec<_>>(),
            &synthetic(500, c, [0.05, -0.08], 0.0, 1)
                .iter()
                .map(|p| p.model)
                .collect::<Vec<_>>(),
        )
        .unwrap();
        assert!((fit.d[0] - 0.05).abs() < 1e-12 && (fit.d[1] + 0.08).abs() < 1e-12);
    }

    #[test]
    fn bins_with_fewer_than_ten_pairs_are_excluded() {
        // bin A: 12 perfect pairs; bin B: 9 pure-noise pairs (same month, 1000 km away)
        let mut pairs = synthetic(12, [1.0, 0.0], [0.0, 0.0], 0.0, 5);
        for p in &mut pairs {
            p.xy = [10e3, 10e3];
            p.month = 0;
        }
        let mut r = Noise(99);
        for _ in 0..9 {
            pairs.push(Pair {
                buoy: [r.next(), r.next()],
                model: [r.next(), r.next()],
                xy: [1000e3, 10e3],
                month: 0,
            });
        }
        let s = stats(&pairs, 160e3, 10).unwrap();
        assert_eq!(s.bins, 1);
        assert!((s.r2_median_binned.unwrap() - 1.0).abs() < 1e-12);
        // with a threshold of 9 both bins count and the median falls
        let s9 = stats(&pairs, 160e3, 9).unwrap();
        assert_eq!(s9.bins, 2);
        assert!(s9.r2_median_binned.unwrap() < 0.99);
        // the bins are 160 km squares from the pole: −1 m and +1 m are in different bins
        let p = |x: f64| Pair {
            buoy: [0.0; 2],
            model: [0.0; 2],
            xy: [x, 5.0],
            month: 0,
        };
        assert_ne!(bin_of(&p(-1.0), 160e3), bin_of(&p(1.0), 160e3));
        assert_eq!(bin_of(&p(1.0), 160e3), bin_of(&p(159e3), 160e3));
    }

    #[test]
    fn speed_bias_is_relative_to_the_mean_buoy_speed() {
        // the model runs 10 % fast: bias = 0.1 mean speed
        let pairs = synthetic(300, [1.1, 0.0], [0.0, 0.0], 0.0, 2);
        let s = stats(&pairs, 160e3, 10).unwrap();
        assert!((s.speed_bias_frac - 0.1).abs() < 1e-12);
        assert!((s.speed_bias_ms - 0.1 * s.buoy_speed_ms).abs() < 1e-12);
    }
}
