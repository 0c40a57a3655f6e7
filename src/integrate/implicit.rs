//! The driver of an implicit step (`time.integrator = "implicit"`): steps of at most `step_s`
//! that split each full step evenly, each solved by the system's own
//! [`OdeSystem::implicit_step`]; a step whose solve does not converge is retried at half the
//! size, never accepted, down to h_min. After a retried step the next ones start from the size
//! that converged and double with each step that converges at once, back to the even split:
//! a solve that fails costs its whole iteration budget, and going straight back to `step_s`
//! after a hard step repeated that failure step after step. The sizes restart at `step_s` with
//! every call (every full step), so a checkpoint between full steps needs no step state. As
//! with the adaptive drivers, a call that needs more than `max_substeps` attempts (converged
//! or not) stops with [`IntegrateError::TooManySubsteps`].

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
    /// Numeric factorisations of the assembled operator (`sparse-lu`).
    pub factorisations: u64,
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
    /// Most step attempts (solves) per call.
    pub max_substeps: usize,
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
        // the size to try next, below `step_s` while recovering from a retried step
        let mut next = self.step_s;
        let mut attempts = 0usize;
        while t < tout - 1e-9 {
            let left = tout - t;
            let mut h = if next < self.step_s && next < left {
                // no sliver at the end: the last two steps share what is left
                if left < 1.5 * next { 0.5 * left } else { next }
            } else {
                let n = (left / self.step_s - 1e-9).ceil().max(1.0);
                left / n
            };
            let mut retried = false;
            loop {
                if attempts >= self.max_substeps {
                    return Err(IntegrateError::TooManySubsteps {
                        t,
                        tout,
                        h,
                        max: self.max_substeps,
                    });
                }
                attempts += 1;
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
                        retried = true;
                    }
                }
            }
            sys.accepted(t, h, &trial)
                .map_err(|message| IntegrateError::Callback { t, dt: h, message })?;
            y.copy_from_slice(&trial);
            stats.accepted += 1;
            stats.substeps.push(h);
            t += h;
            next = if retried { h } else { 2.0 * h };
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y' = 0, whose implicit solve converges only for steps of at most `limit` s while
    /// t < `until`, counting its attempts.
    struct Hard {
        limit: f64,
        until: f64,
        attempts: Vec<(f64, f64, bool)>,
    }

    impl OdeSystem for Hard {
        fn len(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, _y: &[f64], d: &mut [f64]) {
            d[0] = 0.0;
        }
        fn implicit_step(
            &mut self,
            t: f64,
            dt: f64,
            _y: &mut [f64],
        ) -> Option<Result<ImplicitReport, ImplicitFailure>> {
            let ok = dt <= self.limit || t >= self.until;
            self.attempts.push((t, dt, ok));
            let report = ImplicitReport {
                outer: 100,
                ..Default::default()
            };
            Some(if ok {
                Ok(report)
            } else {
                Err(ImplicitFailure {
                    report,
                    message: "no".into(),
                })
            })
        }
    }

    /// Steps of 3600 s over a 12-h full step, the solve converging only at 900 s or less in the
    /// first two hours: the first step fails at 3600 and 1800 s and converges at 900 s; after
    /// it the sizes start from 900 s and double after each step that converges at once, so the
    /// driver probes 1800 s every other step (3 more failures) until it converges beyond 2 h,
    /// then splits the rest of the full step evenly and ends exactly at 12 h: 5 failed solves,
    /// where returning to 3600 s after every step failed twice per 900-s step (16). The next
    /// call starts at 3600 s again.
    #[test]
    fn after_a_retried_step_the_sizes_grow_back() {
        let mut sys = Hard {
            limit: 900.0,
            until: 7200.0,
            attempts: vec![],
        };
        let mut imp = Implicit {
            step_s: 3600.0,
            h_min: 1.0,
            max_substeps: 20_000,
        };
        let mut stats = StepStats::default();
        let mut y = [0.0];
        imp.integrate(&mut sys, 0.0, 43_200.0, &mut y, &mut stats)
            .unwrap();
        let failed = sys.attempts.iter().filter(|a| !a.2).count();
        assert_eq!(failed, 5, "{:?}", sys.attempts);
        assert_eq!(stats.rejected, 5);
        let mut want = vec![900.0; 8];
        want.push(1800.0);
        want.extend([3420.0; 10]);
        assert_eq!(stats.substeps, want);
        let end: f64 = stats.substeps.iter().sum();
        assert!((end - 43_200.0).abs() < 1e-9, "{end}");
        sys.attempts.clear();
        sys.until = 0.0;
        imp.integrate(&mut sys, 43_200.0, 86_400.0, &mut y, &mut stats)
            .unwrap();
        assert!(sys.attempts.iter().all(|a| a.1 == 3600.0 && a.2));
    }

    /// The attempts of one call are capped like the adaptive drivers' sub-steps: 12 h at 1-h
    /// steps needs 12 solves, so a cap of 11 stops it at t = 11 h, naming the cap; failed
    /// solves count too: where only 900-s steps converge, the two failures at 3600 and 1800 s
    /// use up a cap of 2 at t = 0.
    #[test]
    fn the_attempts_of_a_call_are_capped() {
        let run = |limit: f64, max: usize| {
            let mut sys = Hard {
                limit,
                until: f64::INFINITY,
                attempts: vec![],
            };
            let mut imp = Implicit {
                step_s: 3600.0,
                h_min: 1.0,
                max_substeps: max,
            };
            let mut y = [0.0];
            imp.integrate(&mut sys, 0.0, 43_200.0, &mut y, &mut StepStats::default())
        };
        assert!(run(3600.0, 12).is_ok());
        match run(3600.0, 11) {
            Err(IntegrateError::TooManySubsteps { t, max, .. }) => {
                assert_eq!((t, max), (11.0 * 3600.0, 11));
            }
            other => panic!("{other:?}"),
        }
        match run(900.0, 2) {
            Err(IntegrateError::TooManySubsteps { t, h, .. }) => assert_eq!((t, h), (0.0, 900.0)),
            other => panic!("{other:?}"),
        }
    }
}
