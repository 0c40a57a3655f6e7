//! ODE systems with known behaviour, shared by the integrator tests.

use std::cell::Cell;

use super::{Adaptive, OdeSystem, StepStats, Stepper};

/// Run the inertial oscillation from (0, 0, 0.1, 0) over 0.5 day in `nfull` equal full steps
/// with the given integrator; returns the largest final error of positions and of velocities
/// against the exact solution, and the step statistics.
pub fn run_inertial_with<T: Stepper>(
    rk: &mut Adaptive<T>,
    tol_x: f64,
    tol_u: f64,
    nfull: usize,
) -> (f64, f64, StepStats) {
    let mut sys = Inertial::new();
    let s0 = [0.0, 0.0, 0.1, 0.0];
    let mut y = s0;
    let tol = [tol_x, tol_x, tol_u, tol_u];
    let mut stats = StepStats::default();
    let full = 43200.0 / nfull as f64;
    for i in 0..nfull {
        let (t0, t1) = (i as f64 * full, (i + 1) as f64 * full);
        rk.integrate(&mut sys, t0, t1, &mut y, &tol, &mut stats)
            .unwrap();
    }
    let ex = sys.exact(s0, 43200.0);
    let ex_err = (y[0] - ex[0]).abs().max((y[1] - ex[1]).abs());
    let eu_err = (y[2] - ex[2]).abs().max((y[3] - ex[3]).abs());
    (ex_err, eu_err, stats)
}

/// `n` equal steps of `st` from (0, y0) to `tend` through its [`Stepper`] hooks, without error
/// control; the final state.
pub fn fixed_steps<T: Stepper>(
    st: &mut T,
    sys: &dyn OdeSystem,
    y0: &[f64],
    tend: f64,
    n: usize,
) -> Vec<f64> {
    let h = tend / n as f64;
    let (mut y, tol) = (y0.to_vec(), vec![1.0; y0.len()]);
    st.resize(y.len());
    st.begin();
    for i in 0..n {
        let t = i as f64 * h;
        st.start(sys, t, &y);
        assert_eq!(st.limit(sys, t, &y, &tol, h).0, h, "no stability cap here");
        st.attempt(sys, t, h, &y, &tol).unwrap();
        y.copy_from_slice(st.candidate());
        st.accepted();
    }
    y
}

/// The exact solution of [`Forced`] from y(0) = y0.
pub fn forced_exact(y0: f64, t: f64) -> f64 {
    (y0 + 0.5) * (-t).exp() + 0.5 * (t.sin() - t.cos())
}

/// y' = -y + sin t; exact y = (y0 + 1/2) e^{-t} + (sin t - cos t)/2.
pub struct Forced;
impl OdeSystem for Forced {
    fn len(&self) -> usize {
        1
    }
    fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = -y[0] + t.sin();
    }
}

/// y' = -lambda y.
pub struct Decay(pub f64);
impl OdeSystem for Decay {
    fn len(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = -self.0 * y[0];
    }
}

/// Damped inertial oscillation: state (x, y, u, v).
pub struct Inertial {
    pub f: f64,
    pub k: f64,
    /// (t, dt) of every accepted step.
    pub log: Vec<(f64, f64)>,
}
impl Inertial {
    pub fn new() -> Self {
        Self {
            f: 1.4e-4,
            k: 1e-5,
            log: Vec::new(),
        }
    }
    /// Exact state at time t from (x0, y0, u0, v0) at t = 0.
    pub fn exact(&self, s0: [f64; 4], t: f64) -> [f64; 4] {
        // w = u + i v obeys w' = -(k + i f) w; z = x + i y obeys z' = w.
        let (a, b) = (-self.k, -self.f); // lambda = a + i b
        let ea = (a * t).exp();
        let (er, ei) = (ea * (b * t).cos(), ea * (b * t).sin()); // e^{lambda t}
        let (u0, v0) = (s0[2], s0[3]);
        let (u, v) = (u0 * er - v0 * ei, u0 * ei + v0 * er);
        // z = z0 + w0 (e^{lambda t} - 1) / lambda
        let (nr, ni) = (er - 1.0, ei);
        let den = a * a + b * b;
        let (qr, qi) = ((nr * a + ni * b) / den, (ni * a - nr * b) / den);
        let (x, y) = (s0[0] + u0 * qr - v0 * qi, s0[1] + u0 * qi + v0 * qr);
        [x, y, u, v]
    }
}
impl OdeSystem for Inertial {
    fn len(&self) -> usize {
        4
    }
    fn rhs(&self, _t: f64, s: &[f64], d: &mut [f64]) {
        let (u, v) = (s[2], s[3]);
        d[0] = u;
        d[1] = v;
        d[2] = self.f * v - self.k * u;
        d[3] = -self.f * u - self.k * v;
    }
    fn accepted(&mut self, t: f64, dt: f64, _y: &[f64]) -> Result<(), String> {
        self.log.push((t, dt));
        Ok(())
    }
}

pub struct Blowup;
impl OdeSystem for Blowup {
    fn len(&self) -> usize {
        1
    }
    fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = if t > 10.0 { f64::NAN } else { -y[0] * 1e-3 };
    }
}

pub struct Spike;
impl OdeSystem for Spike {
    fn len(&self) -> usize {
        1
    }
    fn rhs(&self, t: f64, _y: &[f64], d: &mut [f64]) {
        d[0] = if t > 500.0 { f64::INFINITY } else { 1.0 };
    }
}

pub struct Stop(pub usize);
impl OdeSystem for Stop {
    fn len(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, _y: &[f64], d: &mut [f64]) {
        d[0] = 1.0;
    }
    fn accepted(&mut self, _t: f64, _dt: f64, _y: &[f64]) -> Result<(), String> {
        self.0 += 1;
        if self.0 == 2 {
            Err("cell left the domain".into())
        } else {
            Ok(())
        }
    }
}

pub struct Many(pub usize);
impl OdeSystem for Many {
    fn len(&self) -> usize {
        self.0
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        for (d, y) in d.iter_mut().zip(y) {
            *d = -1e-4 * y;
        }
    }
}

/// Logistic y' = y (1 - y); exact y = 1 / (1 + (1/y0 - 1) e^{-t}).
pub struct Logistic;
impl OdeSystem for Logistic {
    fn len(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = y[0] * (1.0 - y[0]);
    }
}

/// The exact solution of [`Logistic`] from y(0) = y0.
pub fn logistic_exact(y0: f64, t: f64) -> f64 {
    1.0 / (1.0 + (1.0 / y0 - 1.0) * (-t).exp())
}

/// The observed order of convergence between two errors a step halving apart.
pub fn order(e_coarse: f64, e_fine: f64) -> f64 {
    (e_coarse / e_fine).log2()
}

/// Non-finite derivatives everywhere.
pub struct Nan;
impl OdeSystem for Nan {
    fn len(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, _y: &[f64], d: &mut [f64]) {
        d.fill(f64::NAN);
    }
}

/// y' = a, where a is frozen during a step and set to the number of accepted steps by the
/// callback; counts its evaluations.
pub struct Frozen {
    pub a: f64,
    /// (a, dt) of every accepted step.
    pub log: Vec<(f64, f64)>,
    pub evals: Cell<u64>,
}
impl OdeSystem for Frozen {
    fn len(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, _y: &[f64], d: &mut [f64]) {
        self.evals.set(self.evals.get() + 1);
        d[0] = self.a;
    }
    fn accepted(&mut self, _t: f64, dt: f64, _y: &[f64]) -> Result<(), String> {
        self.log.push((self.a, dt));
        self.a += 1.0;
        Ok(())
    }
}

/// The inertial oscillation with positions (class 0) told from velocities (class 1).
pub struct Classed(pub Inertial);
impl OdeSystem for Classed {
    fn len(&self) -> usize {
        4
    }
    fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
        self.0.rhs(t, y, d)
    }
    fn component_class(&self, j: usize) -> usize {
        usize::from(j >= 2)
    }
}
