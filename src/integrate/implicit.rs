//! The driver of an implicit step (`time.integrator = "implicit"`): fixed steps of at most
//! `step_s` that split each full step evenly, each solved by the system's own
//! [`OdeSystem::implicit_step`]; a step whose solve does not converge is retried at half the
//! size, never accepted, down to h_min.

use super::{IntegrateError, OdeSystem, StepStats};

/// What one implicit step's solve reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImplicitReport {
    /// Outer (Picard) iterations.
    pub outer: u64,
    /// Linear-solver iterations, summed over the outer ones.
    pub linear: u64,
    /// Operator applications (each about one right-hand-side evaluation).
    pub applications: u64,
    /// The final nonlinear residual relative to its reference.
    pub residual: f64,
    /// Picard updates halved because they raised the residual.
    pub backtracks: u64,
}

/// Why an implicit step's solve failed.
#[derive(Debug, Clone, PartialEq)]
pub struct ImplicitFailure {
    /// What the solve did before it gave up.
    pub report: ImplicitReport,
    /// Where and why, for the error message.
    pub message: String,
}

/// The implicit step loop.
#[derive(Debug, Clone)]
pub struct Implicit {
    /// Largest step, s.
    pub step_s: f64,
    /// Smallest step before the driver gives up, s.
    pub h_min: f64,
}

impl Implicit {
    /// Advance `y` from `t0` to `tout`.
    pub fn integrate<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t0: f64,
        tout: f64,
        y: &mut [f64],
        stats: &mut StepStats,
    ) -> Result<(), IntegrateError> {
        if !(t0.is_finite() && tout.is_finite() && t0 <= tout) {
            return Err(IntegrateError::InvalidInterval { t0, tout });
        }
        let mut t = t0;
        let mut trial = y.to_vec();
        while t < tout - 1e-9 {
            let left = tout - t;
            let n = (left / self.step_s - 1e-9).ceil().max(1.0);
            let mut h = left / n;
            loop {
                trial.copy_from_slice(y);
                match sys.implicit_step(t, h, &mut trial) {
                    None => {
                        return Err(IntegrateError::Implicit {
                            t,
                            h,
                            message: "this system has no implicit solve (it needs sph.scheme = \"consistent\")".into(),
                        });
                    }
                    Some(Ok(r)) => {
                        stats.count_implicit(&r, true);
                        break;
                    }
                    Some(Err(f)) => {
                        stats.count_implicit(&f.report, false);
                        stats.rejected += 1;
                        if 0.5 * h < self.h_min {
                            return Err(IntegrateError::Implicit {
                                t,
                                h,
                                message: f.message,
                            });
                        }
                        h *= 0.5;
                    }
                }
            }
            sys.accepted(t, h, &trial)
                .map_err(|message| IntegrateError::Callback { t, dt: h, message })?;
            y.copy_from_slice(&trial);
            stats.accepted += 1;
            stats.substeps.push(h);
            t += h;
        }
        Ok(())
    }
}
