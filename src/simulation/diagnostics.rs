//! Diagnostics of a run in trouble: the report of one cell's state and momentum terms, and the
//! watchdog that stops a run on non-finite values, runaway speeds or collapsing sub-steps.

use anyhow::{Result, bail};

use super::Simulation;
use crate::sph::Points;

impl Simulation {
    /// A diagnostic of cell `i` at time `t` (s since the start) in its present state: id,
    /// position, velocity, ice, every momentum term (N/m²) and its nearest neighbours.
    pub fn cell_report(&self, t: f64, i: usize) -> String {
        let mut y = vec![];
        self.cells.pack(&mut y);
        let mut pts = Points::default();
        self.dynamics.points(&self.cells, &y, &mut pts);
        let c = &self.cells;
        let (lat, lon) = self.dynamics.projection.to_latlon(c.x[i], c.y[i]);
        let when = crate::config::format_time(
            self.cfg.start() + chrono::Duration::milliseconds((t * 1e3).round() as i64),
        );
        let nb = self.neighbours.of(i);
        let tm = (!nb.is_empty()).then(|| self.dynamics.terms(t, i, nb, &pts));
        let v = |f: [f64; 2]| format!("({:.3e}, {:.3e})", f[0], f[1]);
        let forces = tm.map_or("no neighbour list".into(), |tm| {
            let m = self.cfg.physics.rho_ice * c.h[i].max(self.cfg.physics.h_min_m);
            let coriolis = [tm.f * c.v[i] * m, -tm.f * c.u[i] * m];
            let nudge = self.nudge.get(i).copied().unwrap_or_default();
            let a = nudge.acceleration([c.u[i], c.v[i]]);
            let nudging = [m * a[0], m * a[1]];
            let terms = [
                ("air", tm.air),
                ("water", tm.water),
                ("stress divergence", tm.stress_div),
                ("coast", tm.coast),
                ("Coriolis", coriolis),
                ("nudging", nudging),
            ];
            let largest = terms
                .iter()
                .max_by(|a, b| a.1[0].hypot(a.1[1]).total_cmp(&b.1[0].hypot(b.1[1])))
                .map_or("", |t| t.0);
            let assim = if self.assimilation.is_some() {
                format!(
                    ", nudging {} (assimilation; drift correction {} m/s)",
                    v(nudging),
                    v(nudge.drift)
                )
            } else {
                String::new()
            };
            format!(
                "forces (N/m²): air {}, water {}, stress divergence {}, coast {}, Coriolis {}{assim}; largest term: {largest}",
                v(tm.air),
                v(tm.water),
                v(tm.stress_div),
                v(tm.coast),
                v(coriolis)
            )
        });
        let near: Vec<String> = nb
            .iter()
            .skip(1)
            .take(6)
            .map(|&k| {
                let k = k as usize;
                let d = (pts.x[k] - pts.x[i]).hypot(pts.y[k] - pts.y[i]) / 1e3;
                if k < pts.n_cells {
                    format!("cell {} at {d:.1} km (h {:.2} m)", c.id[k], pts.h[k])
                } else {
                    format!("coastal point at {d:.1} km")
                }
            })
            .collect();
        format!(
            "cell {} at {when} (day {:.2}): ({:.0} m, {:.0} m) = {lat:.2}°N {lon:.2}°E, u = ({:.3}, {:.3}) m/s, h = {:.3} m, A = {:.3}, area = {:.0} km²; {forces}; nearest: {}",
            c.id[i],
            t / crate::config::DAY_S,
            c.x[i],
            c.y[i],
            c.u[i],
            c.v[i],
            c.h[i],
            c.conc[i],
            c.area[i] / 1e6,
            near.join(", ")
        )
    }

    /// The watchdog: after a full step, fail with a [`Simulation::cell_report`] of
    /// the culprit on a non-finite value, a cell faster than `watchdog.max_speed_ms`, or an
    /// accepted sub-step in the step shorter than `watchdog.min_substep_s`.
    pub fn watchdog(&self) -> Result<()> {
        let w = &self.cfg.watchdog;
        let c = &self.cells;
        for i in 0..c.len() {
            let vals = [c.x[i], c.y[i], c.u[i], c.v[i], c.h[i], c.conc[i], c.area[i]];
            if let Some(k) = vals.iter().position(|v| !v.is_finite()) {
                let name = ["x", "y", "u", "v", "h", "A", "area"][k];
                bail!(
                    "watchdog: {name} is not finite; {}",
                    self.cell_report(self.t, i)
                );
            }
        }
        let fastest =
            (0..c.len()).max_by(|&a, &b| c.u[a].hypot(c.v[a]).total_cmp(&c.u[b].hypot(c.v[b])));
        if let Some(i) = fastest {
            let speed = c.u[i].hypot(c.v[i]);
            if speed > w.max_speed_ms {
                bail!(
                    "watchdog: speed {speed:.3} m/s is above watchdog.max_speed_ms = {}; {}",
                    w.max_speed_ms,
                    self.cell_report(self.t, i)
                );
            }
        }
        let min_sub = w.min_substep_s.expect("resolved");
        let last = self.steps.last().map_or(0, |s| s.accepted as usize);
        let sub = &self.stats.substeps;
        let shortest = sub[sub.len().saturating_sub(last)..]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if shortest < min_sub {
            let at = fastest.map_or(String::new(), |i| {
                format!("; the fastest cell is {}", self.cell_report(self.t, i))
            });
            bail!(
                "watchdog: an accepted sub-step of {shortest:.3e} s in the full step to day {:.2} is below watchdog.min_substep_s = {min_sub} s{at}",
                self.t / crate::config::DAY_S
            );
        }
        Ok(())
    }
}
