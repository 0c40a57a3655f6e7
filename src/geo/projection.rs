//! Map projections of the model plane: an idealised plane with a nominal latitude and longitude,
//! and the NSIDC north polar stereographic projection (EPSG:3413, docs/model.md §7.1).
//!
//! The polar-stereographic projection follows Snyder (1987, eqs 15-9, 21-34): true scale at
//! φ_c = 70° N, the −45° meridian down the y axis. It works on any [`Ellipsoid`]: WGS84 (the
//! default, as EPSG:3413), the Hughes 1980 ellipsoid of the older NSIDC SSM/I grids, or a sphere
//! (e = 0, where the formulas reduce exactly to ρ = R(1 + sin φ_c) tan(π/4 − φ/2)).

use super::{EllipsoidKind, GeoConfig, ProjectionKind};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

/// Earth's rotation rate Ω, 1/s.
pub const OMEGA: f64 = 7.2921e-5;

/// An ellipsoid (or, with e = 0, a sphere) for the polar-stereographic projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipsoid {
    /// Semi-major axis (the radius of a sphere), m.
    pub a: f64,
    /// First eccentricity (0 for a sphere).
    pub e: f64,
}

impl Ellipsoid {
    /// WGS84, as EPSG:3413: a = 6378137 m, e = √(2f − f²) with f = 1/298.257223563
    /// (docs/model.md §7.1 quotes e = 0.0818191908).
    pub const WGS84: Ellipsoid = Ellipsoid {
        a: 6_378_137.0,
        e: 0.081_819_190_842_621_49,
    };

    /// The Hughes 1980 ellipsoid of the older NSIDC SSM/I polar-stereographic grids:
    /// a = 6378273 m, e = 0.081816153.
    pub const HUGHES1980: Ellipsoid = Ellipsoid {
        a: 6_378_273.0,
        e: 0.081_816_153,
    };

    /// The mean-radius sphere, R = 6371 km.
    pub const SPHERE: Ellipsoid = Ellipsoid::sphere(6_371_000.0);

    /// A sphere of the given radius, m.
    pub const fn sphere(radius: f64) -> Ellipsoid {
        Ellipsoid { a: radius, e: 0.0 }
    }

    /// Whether this is a sphere (e = 0).
    pub fn is_sphere(&self) -> bool {
        self.e == 0.0
    }
}

/// Map from the model plane (x, y in m) to the globe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// An idealised plane: every point has the nominal latitude and longitude.
    Plane {
        /// Nominal latitude, degrees north.
        lat_deg: f64,
        /// Nominal longitude, degrees east.
        lon_deg: f64,
    },
    /// North polar stereographic, true scale at 70°N, −45° meridian down the y axis (EPSG:3413
    /// with [`Ellipsoid::WGS84`]).
    PolarStereographic(Ellipsoid),
}

/// Latitude of true scale φ_c, rad.
const PHI_C: f64 = 70.0 * std::f64::consts::PI / 180.0;

/// Longitude offset δ: θ = λ + δ is the angle of the meridian from the −y axis.
const DELTA_DEG: f64 = 45.0;

/// Snyder's t(φ) = tan(π/4 − φ/2) / [(1 − e sinφ)/(1 + e sinφ)]^{e/2}.
fn ps_t(phi: f64, e: f64) -> f64 {
    let s = phi.sin();
    (FRAC_PI_4 - phi / 2.0).tan() / ((1.0 - e * s) / (1.0 + e * s)).powf(e / 2.0)
}

/// Snyder's m(φ) = cos φ / √(1 − e² sin²φ).
fn ps_m(phi: f64, e: f64) -> f64 {
    let s = phi.sin();
    phi.cos() / (1.0 - e * e * s * s).sqrt()
}

/// t(φ)/m(φ), written without the 0/0 at the pole: tan(π/4 − φ/2)/cos φ = 1/(1 + sin φ), so
/// t/m = √(1 − e² sin²φ) / [(1 + sin φ) ((1 − e sinφ)/(1 + e sinφ))^{e/2}].
fn ps_t_over_m(phi: f64, e: f64) -> f64 {
    let s = phi.sin();
    (1.0 - e * e * s * s).sqrt() / ((1.0 + s) * ((1.0 - e * s) / (1.0 + e * s)).powf(e / 2.0))
}

/// Maximum number of fixed-point iterations of the inverse latitude.
const MAX_ITER: usize = 20;

/// Latitude φ (rad) with t(φ) = t: Snyder's series in the conformal latitude χ as the first
/// guess, refined by φ ← π/2 − 2 atan(t [(1 − e sinφ)/(1 + e sinφ)]^{e/2}) until |Δφ| < 1e-15.
fn ps_phi_of_t(t: f64, e: f64) -> f64 {
    let chi = FRAC_PI_2 - 2.0 * t.atan();
    if e == 0.0 {
        return chi;
    }
    let (e2, e4, e6) = (e * e, e.powi(4), e.powi(6));
    let mut phi = chi
        + (e2 / 2.0 + 5.0 * e4 / 24.0 + e6 / 12.0) * (2.0 * chi).sin()
        + (7.0 * e4 / 48.0 + 29.0 * e6 / 240.0) * (4.0 * chi).sin()
        + (7.0 * e6 / 120.0) * (6.0 * chi).sin();
    for _ in 0..MAX_ITER {
        let s = phi.sin();
        let next = FRAC_PI_2 - 2.0 * (t * ((1.0 - e * s) / (1.0 + e * s)).powf(e / 2.0)).atan();
        let d = next - phi;
        phi = next;
        if d.abs() < 1e-15 {
            break;
        }
    }
    phi
}

/// The Coriolis parameter f = 2Ω sin φ over the plane of a [`Projection`], tabulated once.
///
/// In the polar-stereographic plane φ depends only on s = x² + y², smoothly (sin φ is an analytic
/// function of s through the pole). The table holds sin φ at uniform steps of s out to
/// [`CoriolisTable::RHO_MAX_M`] and interpolates with the four-point Lagrange cubic; the
/// interpolation error is below 1e-15 relative (tested), against the exact inverse projection's
/// series, iterations, `atan` and `pow` at every call. Beyond the table it is exact.
#[derive(Debug, Clone)]
pub struct CoriolisTable {
    projection: Projection,
    ds: f64,
    sin_lat: Vec<f64>,
}

impl CoriolisTable {
    /// Radius of the tabulated disc, m (φ ≈ 25° N on WGS84).
    pub const RHO_MAX_M: f64 = 7.0e6;
    /// Number of intervals in s.
    const N: usize = 8192;

    /// Tabulate f for `projection` (nothing to tabulate for the idealised plane).
    pub fn new(projection: Projection) -> Self {
        let (ds, sin_lat) = match projection {
            Projection::Plane { .. } => (0.0, vec![]),
            Projection::PolarStereographic(_) => {
                let ds = Self::RHO_MAX_M * Self::RHO_MAX_M / Self::N as f64;
                let nodes = (0..=Self::N + 2).map(|k| {
                    // node k sits at s = (k − 1) ds: one node before s = 0 (mirrored, since sin φ
                    // is a function of s = ρ² that continues smoothly to s < 0) and two past
                    let s = (k as f64 - 1.0) * ds;
                    let rho = s.abs().sqrt();
                    projection.latitude(rho, 0.0).to_radians().sin()
                });
                let mut v: Vec<f64> = nodes.collect();
                // sin φ(s) for s < 0 is the analytic continuation, not the mirror image:
                // extrapolate the node at −ds from the first four non-negative nodes instead
                v[0] = 4.0 * v[1] - 6.0 * v[2] + 4.0 * v[3] - v[4];
                (ds, v)
            }
        };
        CoriolisTable {
            projection,
            ds,
            sin_lat,
        }
    }

    /// f = 2Ω sin φ at the plane point (x, y), 1/s.
    #[inline]
    pub fn f(&self, x: f64, y: f64) -> f64 {
        2.0 * OMEGA * self.sin_latitude(x, y)
    }

    /// sin φ at the plane point (x, y).
    #[inline]
    pub fn sin_latitude(&self, x: f64, y: f64) -> f64 {
        if self.sin_lat.is_empty() {
            return self.projection.latitude(x, y).to_radians().sin();
        }
        let q = (x * x + y * y) / self.ds;
        let k = q.floor();
        if k.is_nan() || k >= Self::N as f64 {
            return self.projection.latitude(x, y).to_radians().sin();
        }
        // nodes j−1, j, j+1, j+2 at s = k−1 … k+2 (table index = s/ds + 1)
        let j = k as usize + 1;
        let t = q - k;
        let f = &self.sin_lat[j - 1..j + 3];
        let (tm1, tp1, tm2) = (t + 1.0, t - 1.0, t - 2.0);
        (-t * tp1 * tm2 * f[0] + 3.0 * tm1 * tp1 * tm2 * f[1] - 3.0 * tm1 * t * tm2 * f[2]
            + tm1 * t * tp1 * f[3])
            / 6.0
    }
}

impl Projection {
    /// The projection a `[geo]` section asks for (polar stereographic on WGS84).
    pub fn from_section(geo: &GeoConfig) -> Projection {
        match geo.projection {
            ProjectionKind::Plane => Projection::Plane {
                lat_deg: geo.plane_lat_deg,
                lon_deg: geo.plane_lon_deg,
            },
            ProjectionKind::PolarStereographic => {
                Projection::polar_stereographic(match geo.ellipsoid {
                    EllipsoidKind::Wgs84 => Ellipsoid::WGS84,
                    EllipsoidKind::Hughes1980 => Ellipsoid::HUGHES1980,
                    EllipsoidKind::Sphere => Ellipsoid::SPHERE,
                })
            }
        }
    }

    /// The north polar stereographic projection (φ_c = 70° N, central meridian −45°) on `ell`.
    pub const fn polar_stereographic(ell: Ellipsoid) -> Projection {
        Projection::PolarStereographic(ell)
    }

    /// The ellipsoid of a polar-stereographic projection; `None` for the idealised plane.
    pub fn ellipsoid(&self) -> Option<Ellipsoid> {
        match *self {
            Projection::Plane { .. } => None,
            Projection::PolarStereographic(ell) => Some(ell),
        }
    }

    /// (lat, lon) in degrees of the plane point (x, y); lon in [−180, 180). The latitude is
    /// exact to the last bits (Snyder's series refined by fixed-point iteration).
    pub fn to_latlon(&self, x: f64, y: f64) -> (f64, f64) {
        match *self {
            Projection::Plane { lat_deg, lon_deg } => (lat_deg, lon_deg),
            Projection::PolarStereographic(ell) => {
                let e = ell.e;
                let rho = x.hypot(y);
                let t = rho * ps_t(PHI_C, e) / (ell.a * ps_m(PHI_C, e));
                let phi = ps_phi_of_t(t, e);
                let mut lon = x.atan2(-y).to_degrees() - DELTA_DEG;
                if lon < -180.0 {
                    lon += 360.0;
                }
                if lon >= 180.0 {
                    lon -= 360.0;
                }
                (phi.to_degrees(), lon)
            }
        }
    }

    /// Plane coordinates (x, y) in m of (lat, lon) in degrees (polar stereographic only; the
    /// idealised plane has no inverse and returns the origin).
    pub fn to_xy(&self, lat_deg: f64, lon_deg: f64) -> (f64, f64) {
        match *self {
            Projection::Plane { .. } => (0.0, 0.0),
            Projection::PolarStereographic(ell) => {
                let phi = lat_deg.to_radians();
                let rho = ell.a * ps_m(PHI_C, ell.e) * ps_t(phi, ell.e) / ps_t(PHI_C, ell.e);
                let th = (lon_deg + DELTA_DEG).to_radians();
                (rho * th.sin(), -rho * th.cos())
            }
        }
    }

    /// Plane points of a list of [lon, lat] vertices (degrees), as the configuration writes
    /// polygons.
    pub fn lonlat_to_xy(&self, pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
        pts.iter()
            .map(|p| {
                let (x, y) = self.to_xy(p[1], p[0]);
                [x, y]
            })
            .collect()
    }

    /// Latitude in degrees of (x, y).
    pub fn latitude(&self, x: f64, y: f64) -> f64 {
        self.to_latlon(x, y).0
    }

    /// Map scale factor k at latitude `lat_deg` (map length / true length; the projection is
    /// conformal, so it is the same in every direction): k = ρ/(a m(φ)), 1 at 70° N; on a
    /// sphere k = (1 + sin φ_c)/(1 + sin φ). The idealised plane has k = 1.
    pub fn scale_factor_at_lat(&self, lat_deg: f64) -> f64 {
        match *self {
            Projection::Plane { .. } => 1.0,
            Projection::PolarStereographic(ell) => {
                // k = [a m_c t/t_c]/(a m) = (m_c/t_c)(t/m); t/m is regular at the pole.
                let phi = lat_deg.to_radians();
                ps_t_over_m(phi, ell.e) / ps_t_over_m(PHI_C, ell.e)
            }
        }
    }

    /// Map scale factor k at the plane point (x, y); see [`Projection::scale_factor_at_lat`].
    pub fn scale_factor(&self, x: f64, y: f64) -> f64 {
        match *self {
            Projection::Plane { .. } => 1.0,
            Projection::PolarStereographic(_) => self.scale_factor_at_lat(self.latitude(x, y)),
        }
    }

    /// Rotate a vector from (east, north) components at longitude `lon_deg` to map-axis
    /// components (u, v), docs/model.md §7.1: with θ = λ + 45°, u = u_e cos θ − v_n sin θ,
    /// v = u_e sin θ + v_n cos θ. Lengths are unchanged (no map factor). The idealised plane's
    /// axes are east and north: identity.
    pub fn en_to_xy(&self, lon_deg: f64, u_east: f64, v_north: f64) -> (f64, f64) {
        match *self {
            Projection::Plane { .. } => (u_east, v_north),
            Projection::PolarStereographic(_) => {
                let (s, c) = (lon_deg + DELTA_DEG).to_radians().sin_cos();
                (u_east * c - v_north * s, u_east * s + v_north * c)
            }
        }
    }

    /// Inverse of [`Projection::en_to_xy`]: map-axis components (u, v) at longitude `lon_deg`
    /// to (east, north) components: u_e = u cos θ + v sin θ, v_n = −u sin θ + v cos θ.
    pub fn xy_to_en(&self, lon_deg: f64, u: f64, v: f64) -> (f64, f64) {
        match *self {
            Projection::Plane { .. } => (u, v),
            Projection::PolarStereographic(_) => {
                let (s, c) = (lon_deg + DELTA_DEG).to_radians().sin_cos();
                (u * c + v * s, -u * s + v * c)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    /// The tabulated Coriolis parameter against the exact inverse projection, from the pole
    /// to 25° N, on the three ellipsoids, with the table's edge and beyond.
    #[test]
    fn coriolis_table_matches_the_exact_latitude() {
        for ell in [Ellipsoid::WGS84, Ellipsoid::HUGHES1980, Ellipsoid::SPHERE] {
            let p = Projection::polar_stereographic(ell);
            let table = CoriolisTable::new(p);
            let mut worst: f64 = 0.0;
            for k in 0..20_000 {
                let r = k as f64 * 0.3517e3 * 1.0003;
                let th = k as f64 * 0.7;
                let (x, y) = (r * th.cos(), r * th.sin());
                let exact = p.latitude(x, y).to_radians().sin();
                worst = worst.max((table.sin_latitude(x, y) - exact).abs());
            }
            assert!(worst < 2e-15, "{ell:?}: {worst:e}");
            let far = CoriolisTable::RHO_MAX_M * 1.01;
            assert_eq!(
                table.f(far, 0.0),
                2.0 * OMEGA * p.latitude(far, 0.0).to_radians().sin()
            );
        }
        let plane = Projection::Plane {
            lat_deg: 80.0,
            lon_deg: 0.0,
        };
        let f = CoriolisTable::new(plane).f(1e6, 2e6);
        assert!((f - 2.0 * OMEGA * 80f64.to_radians().sin()).abs() < 1e-20);
    }

    use super::*;

    /// pyproj/PROJ reference for EPSG:3413 (tools/make_projection_fixture.py).
    const REFERENCE: &str = include_str!("../../tests/fixtures/epsg3413_reference.csv");

    /// Rows (lat, lon, x, y, k) of the reference.
    fn reference() -> Vec<[f64; 5]> {
        let mut lines = REFERENCE.lines();
        assert_eq!(lines.next(), Some("lat,lon,x,y,k"));
        let rows: Vec<[f64; 5]> = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|s| s.trim().parse().unwrap()).collect();
                [v[0], v[1], v[2], v[3], v[4]]
            })
            .collect();
        assert!(rows.len() > 500);
        rows
    }

    /// Difference of two longitudes in degrees, wrapped to [−180, 180).
    fn dlon(a: f64, b: f64) -> f64 {
        (a - b + 540.0).rem_euclid(360.0) - 180.0
    }

    const WGS: Projection = Projection::polar_stereographic(Ellipsoid::WGS84);

    #[test]
    fn polar_stereographic_roundtrip_and_axes() {
        for ell in [Ellipsoid::WGS84, Ellipsoid::HUGHES1980, Ellipsoid::SPHERE] {
            let p = Projection::polar_stereographic(ell);
            // The −45° meridian points down the y axis; 45°E points along +x.
            let (x, y) = p.to_xy(80.0, -45.0);
            assert!(x.abs() < 1e-6 && y < 0.0);
            let (x, y) = p.to_xy(80.0, 45.0);
            assert!(x > 0.0 && y.abs() < 1e-6);
            let mut worst: f64 = 0.0;
            let mut lat = 30.0;
            while lat <= 90.0 {
                for lon in [-179.9, -170.0, -45.0, 0.0, 0.1, 44.9, 100.0, 135.0, 179.0] {
                    let (x, y) = p.to_xy(lat, lon);
                    let (la, lo) = p.to_latlon(x, y);
                    let (x2, y2) = p.to_xy(la, lo);
                    worst = worst.max((x2 - x).hypot(y2 - y));
                    assert!((la - lat).abs() < 1e-12, "{ell:?} {lat} {lon}: {la}");
                    if lat < 90.0 {
                        assert!(dlon(lo, lon).abs() < 1e-10, "{ell:?} {lat} {lon}: {lo}");
                    }
                }
                lat += 0.25;
            }
            // exact inverse: µm-level round trip everywhere 30–90° N
            assert!(worst < 1e-6, "{ell:?}: round trip {worst} m");
            eprintln!("{ell:?}: max round trip 30–90° N = {worst:.3e} m");
        }
    }

    #[test]
    fn forward_matches_pyproj_epsg3413() {
        let mut worst: f64 = 0.0;
        for [lat, lon, xr, yr, _] in reference() {
            let (x, y) = WGS.to_xy(lat, lon);
            let err = (x - xr).abs().max((y - yr).abs());
            assert!(err < 1e-3, "{lat} {lon}: ({x}, {y}) vs ({xr}, {yr})");
            worst = worst.max(err);
        }
        eprintln!("forward vs pyproj: max |Δx|,|Δy| = {worst:.3e} m");
    }

    #[test]
    fn inverse_matches_pyproj_epsg3413() {
        let (mut wlat, mut wlon, mut wxy, mut wdeg): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
        for [lat, lon, xr, yr, _] in reference() {
            let (la, lo) = WGS.to_latlon(xr, yr);
            let rho = xr.hypot(yr);
            wlat = wlat.max((la - lat).abs());
            assert!((la - lat).abs() < 1e-8, "{lat} {lon}: lat {la}");
            if rho > 1.0 {
                // longitude is undefined at the pole; compare it as an arc ρ Δλ (≤ 0.1 mm),
                // and in degrees away from the pole (the fixture's µm rounding limits it there)
                let arc = rho * dlon(lo, lon).to_radians().abs();
                wlon = wlon.max(arc);
                assert!(arc < 1e-4, "{lat} {lon}: lon {lo}");
                if rho > 100e3 {
                    wdeg = wdeg.max(dlon(lo, lon).abs());
                    assert!(dlon(lo, lon).abs() < 1e-8, "{lat} {lon}: lon {lo}");
                }
            }
            let (x2, y2) = WGS.to_xy(la, lo);
            let err = (x2 - xr).hypot(y2 - yr);
            wxy = wxy.max(err);
            assert!(err < 1e-6, "{lat} {lon}: round trip {err} m");
        }
        eprintln!(
            "inverse vs pyproj: max |Δlat| = {wlat:.3e}°, max ρ|Δλ| = {wlon:.3e} m, \
             max round trip = {wxy:.3e} m, \
             max |Δλ| (ρ > 100 km) = {wdeg:.3e}°"
        );
    }

    #[test]
    fn scale_factor_matches_pyproj() {
        assert!((WGS.scale_factor_at_lat(70.0) - 1.0).abs() < 1e-15);
        let mut worst: f64 = 0.0;
        for [lat, lon, xr, yr, kr] in reference() {
            let k = WGS.scale_factor_at_lat(lat);
            worst = worst.max((k - kr).abs());
            assert!((k - kr).abs() < 1e-9, "{lat} {lon}: k {k} vs {kr}");
            assert!((WGS.scale_factor(xr, yr) - k).abs() < 1e-12);
        }
        eprintln!("scale factor vs pyproj: max |Δk| = {worst:.3e}");
        // k = ρ/(a m(φ)) from the forward projection, away from the pole
        let ell = Ellipsoid::WGS84;
        for lat in [30.0, 50.0, 65.0, 70.0, 80.0, 89.0] {
            let (x, y) = WGS.to_xy(lat, 10.0);
            let k = x.hypot(y) / (ell.a * ps_m(f64::to_radians(lat), ell.e));
            assert!((WGS.scale_factor_at_lat(lat) - k).abs() < 1e-13, "{lat}");
        }
        // the plane has no distortion
        let plane = Projection::Plane {
            lat_deg: 80.0,
            lon_deg: 0.0,
        };
        assert_eq!(plane.scale_factor(1e6, -2e6), 1.0);
        assert_eq!(plane.scale_factor_at_lat(60.0), 1.0);
    }

    /// Unit tangent of the forward map at (lat, lon) along latitude (`dlat`) or longitude.
    fn tangent(p: &Projection, lat: f64, lon: f64, along_lat: bool) -> (f64, f64) {
        let h = 1e-4;
        let ((x1, y1), (x2, y2)) = if along_lat {
            (p.to_xy(lat - h, lon), p.to_xy(lat + h, lon))
        } else {
            (p.to_xy(lat, lon - h), p.to_xy(lat, lon + h))
        };
        let (dx, dy) = (x2 - x1, y2 - y1);
        let n = dx.hypot(dy);
        (dx / n, dy / n)
    }

    #[test]
    fn vector_rotation_against_finite_differences() {
        for ell in [Ellipsoid::WGS84, Ellipsoid::HUGHES1980, Ellipsoid::SPHERE] {
            let p = Projection::polar_stereographic(ell);
            for lat in [35.0, 60.0, 75.0, 89.0] {
                for lon in [-180.0, -135.0, -45.0, -44.9, 0.0, 0.1, 45.0, 90.0, 170.0] {
                    let (nx, ny) = p.en_to_xy(lon, 0.0, 1.0);
                    let (ex, ey) = p.en_to_xy(lon, 1.0, 0.0);
                    // north points to the pole: along −(x, y)/ρ
                    let (x, y) = p.to_xy(lat, lon);
                    let rho = x.hypot(y);
                    assert!((nx + x / rho).abs() < 1e-12 && (ny + y / rho).abs() < 1e-12);
                    // east ⊥ north, north counter-clockwise from east (right-handed, k up)
                    assert!((ex * nx + ey * ny).abs() < 1e-15);
                    assert!((ex * ny - ey * nx - 1.0).abs() < 1e-15);
                    // independent check: tangents of the meridian and the parallel
                    let (tnx, tny) = tangent(&p, lat, lon, true);
                    let (tex, tey) = tangent(&p, lat, lon, false);
                    assert!((nx - tnx).hypot(ny - tny) < 1e-9, "{lat} {lon} north");
                    assert!((ex - tex).hypot(ey - tey) < 1e-9, "{lat} {lon} east");
                    // an arbitrary vector keeps its length and rotates back
                    let (u, v) = p.en_to_xy(lon, 3.0, -2.0);
                    assert!((u.hypot(v) - 13f64.sqrt()).abs() < 1e-14);
                    let (ue, vn) = p.xy_to_en(lon, u, v);
                    assert!((ue - 3.0).abs() < 1e-14 && (vn + 2.0).abs() < 1e-14);
                }
            }
        }
        let plane = Projection::Plane {
            lat_deg: 80.0,
            lon_deg: 0.0,
        };
        assert_eq!(plane.en_to_xy(30.0, 1.5, -0.5), (1.5, -0.5));
        assert_eq!(plane.xy_to_en(30.0, 1.5, -0.5), (1.5, -0.5));
    }

    #[test]
    fn sphere_reduces_to_the_spherical_formulas() {
        let r = 6_371_000.0;
        let p = Projection::polar_stereographic(Ellipsoid::sphere(r));
        assert!(Ellipsoid::sphere(r).is_sphere() && !Ellipsoid::WGS84.is_sphere());
        let sc = PHI_C.sin();
        for lat in [30.0, 45.0, 60.0, 70.0, 80.0, 89.99, 90.0] {
            let phi = f64::to_radians(lat);
            let rho = r * (1.0 + sc) * (FRAC_PI_4 - phi / 2.0).tan();
            let (x, y) = p.to_xy(lat, 20.0);
            assert!((x.hypot(y) - rho).abs() < 1e-7, "{lat}");
            let k = (1.0 + sc) / (1.0 + phi.sin());
            assert!((p.scale_factor_at_lat(lat) - k).abs() < 1e-14, "{lat}");
        }
        // docs/model.md §7.1: k = 0.970 at the pole, 1.0 at 70°, 1.039 at 60°
        assert!((p.scale_factor_at_lat(90.0) - 0.9698).abs() < 1e-4);
        assert!((p.scale_factor_at_lat(70.0) - 1.0).abs() < 1e-15);
        assert!((p.scale_factor_at_lat(60.0) - 1.0395).abs() < 1e-4);
    }

    #[test]
    fn hughes_and_sphere_match_pyproj() {
        // pyproj 3.7.2 / PROJ 9.5.1, +proj=stere +lat_0=90 +lat_ts=70 +lon_0=-45 with
        // +a=6378273 +es=0.081816153² (Hughes 1980) or +R=6371000 (sphere): lat, lon, x, y, k.
        let hughes = [
            [
                35.0,
                -120.0,
                -6224081.712177,
                -1667737.668403,
                1.2319275027940,
            ],
            [60.0, 10.0, 2722231.073441, -1906126.718372, 1.0394280800871],
            [75.0, -45.0, 0.0, -1633913.954120, 0.9866642814278],
            [85.0, 160.0, -229049.851741, 491198.992200, 0.9717069613094],
        ];
        let sphere = [
            [
                35.0,
                -120.0,
                -6213852.965911,
                -1664996.884102,
                1.2326650145491,
            ],
            [60.0, 10.0, 2712423.451277, -1899259.347401, 1.0394781426138],
            [75.0, -45.0, 0.0, -1626932.823737, 0.9866560553123],
            [85.0, 160.0, -228024.697707, 489000.542281, 0.9716951070303],
        ];
        for (ell, rows) in [(Ellipsoid::HUGHES1980, hughes), (Ellipsoid::SPHERE, sphere)] {
            let p = Projection::polar_stereographic(ell);
            for [lat, lon, xr, yr, kr] in rows {
                let (x, y) = p.to_xy(lat, lon);
                assert!(
                    (x - xr).abs() < 1e-3 && (y - yr).abs() < 1e-3,
                    "{ell:?} {lat} {lon}"
                );
                let (la, lo) = p.to_latlon(xr, yr);
                assert!((la - lat).abs() < 1e-8 && dlon(lo, lon).abs() < 1e-8);
                assert!(
                    (p.scale_factor_at_lat(lat) - kr).abs() < 1e-9,
                    "{ell:?} {lat}"
                );
            }
        }
    }

    #[test]
    fn from_section_and_plane() {
        let mut cfg = crate::config::Config::default();
        let plane = Projection::from_section(&cfg.geo);
        assert_eq!(plane.ellipsoid(), None);
        assert_eq!(plane.to_latlon(1e5, 2e5), (80.0, 0.0));
        cfg.geo.projection = ProjectionKind::PolarStereographic;
        let p = Projection::from_section(&cfg.geo);
        assert_eq!(p, WGS);
        assert_eq!(p.ellipsoid(), Some(Ellipsoid::WGS84));
    }
}
