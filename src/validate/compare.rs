//! Two runs of one scenario compared cell by cell (`sphice compare`): at every output time they
//! share, how far apart the cells with the same id lie (mean, RMS, largest), in the rows and
//! the CSV (`compare.csv`) the command writes. The distances themselves are
//! [`separation`]'s.

use std::path::Path;

use anyhow::{Context, Result};
use chrono::NaiveDateTime;

use crate::io::trajectories::{Trajectories, separation};
use crate::io::write_atomic;

/// The header line of `compare.csv`, one column per field of [`Row`].
pub const CSV_HEADER: &str = "time,days,cells,mean_km,rms_km,max_km,max_id\n";

/// How far the same cells of two runs lie apart at one output time: a row of `compare.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// The output time (UTC).
    pub time: NaiveDateTime,
    /// The output time, days since the runs' start.
    pub days: f64,
    /// Cells present in both runs at this time.
    pub cells: usize,
    /// Mean distance between a cell in one run and the same cell in the other, km.
    pub mean_km: f64,
    /// Root-mean-square distance, km.
    pub rms_km: f64,
    /// Largest distance, km.
    pub max_km: f64,
    /// Id of the cell farthest apart (the first such in run a's order; 0 when `cells` is 0).
    pub max_id: u64,
}

/// The rows of two runs' trajectories, one per output time both hold. Fails unless the runs
/// start at the same time and share their output times (see [`separation`]).
pub fn compare(a: &Trajectories, b: &Trajectories) -> Result<Vec<Row>> {
    Ok(separation(a, b)?
        .iter()
        .map(|s| Row {
            time: a.start + chrono::Duration::milliseconds((s.t_s * 1000.0).round() as i64),
            days: s.t_s / 86400.0,
            cells: s.n,
            mean_km: s.mean_m / 1e3,
            rms_km: s.rms_m / 1e3,
            max_km: s.max_m / 1e3,
            max_id: s.max_id,
        })
        .collect())
}

/// [`compare`] of the `trajectories.nc` of two run directories; the errors name the run.
pub fn compare_dirs(run_a: &Path, run_b: &Path) -> Result<Vec<Row>> {
    let read = |d: &Path| {
        let f = d.join("trajectories.nc");
        Trajectories::read(&f).with_context(|| format!("run {}", d.display()))
    };
    let (a, b) = (read(run_a)?, read(run_b)?);
    compare(&a, &b)
        .with_context(|| format!("comparing {} with {}", run_a.display(), run_b.display()))
}

/// The rows as `compare.csv`: [`CSV_HEADER`], then one line per row (time to the second, days
/// to 3 decimals, distances in km to 4).
pub fn to_csv(rows: &[Row]) -> String {
    let mut csv = String::from(CSV_HEADER);
    for r in rows {
        csv += &format!(
            "{},{:.3},{},{:.4},{:.4},{:.4},{}\n",
            r.time.format("%Y-%m-%dT%H:%M:%S"),
            r.days,
            r.cells,
            r.mean_km,
            r.rms_km,
            r.max_km,
            r.max_id
        );
    }
    csv
}

/// Write [`to_csv`] of the rows to `path` (atomically).
pub fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    write_atomic(path, to_csv(rows).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_dir;
    use crate::io::trajectories::{Snapshot, TrajectoryMeta, TrajectoryWriter};

    /// Write a run of the cells `ids` at positions `xy(k, id)` (m) at the half-daily times
    /// `k = 0, 1, 2` into `dir/trajectories.nc`.
    fn write_run(dir: &Path, ids: &[u64], xy: impl Fn(usize, u64) -> [f64; 2]) {
        let mut w = TrajectoryWriter::new(TrajectoryMeta {
            title: "compare test".into(),
            start_iso: "2024-01-01T00:00:00".into(),
            source: "sphice test".into(),
            history: "cargo test".into(),
            ..Default::default()
        });
        for k in 0..3 {
            let p: Vec<[f64; 2]> = ids.iter().map(|&id| xy(k, id)).collect();
            let same = |v: f64| vec![v; ids.len()];
            w.push(Snapshot {
                time_s: k as f64 * 43200.0,
                ids: ids.to_vec(),
                x: p.iter().map(|p| p[0]).collect(),
                y: p.iter().map(|p| p[1]).collect(),
                lat: same(85.0),
                lon: same(0.0),
                u: same(0.0),
                v: same(0.0),
                h: same(1.0),
                a: same(1.0),
                area: same(1e10),
                origin: vec![],
            })
            .unwrap();
        }
        w.write(&dir.join("trajectories.nc")).unwrap();
    }

    /// Run b holds run a's four cells (in another order) moved by known offsets: none at the
    /// start, (6, 8) km = 10 km each at 12 h, and at 24 h (3, 4) km = 5 km for cells 1 and 2,
    /// (9, 12) km = 15 km for cells 3 and 4. So the rows are, by hand: 0 / 0 / 0 km; 10 / 10
    /// / 10 km; mean (5 + 5 + 15 + 15) / 4 = 10 km, RMS √((25 + 25 + 225 + 225) / 4) = √125 km,
    /// largest 15 km at cell 3 (the first of the two in run a).
    #[test]
    fn known_offsets_give_known_distances_and_csv() {
        let (da, db) = (test_dir("compare-a"), test_dir("compare-b"));
        let home = |id: u64| [100e3 * id as f64, -50e3 * id as f64];
        let offset = |k: usize, id: u64| match (k, id) {
            (0, _) => [0.0, 0.0],
            (1, _) => [6e3, 8e3],
            (_, 1 | 2) => [3e3, 4e3],
            _ => [9e3, 12e3],
        };
        write_run(&da, &[1, 2, 3, 4], |_, id| home(id));
        write_run(&db, &[4, 2, 3, 1], |k, id| {
            let (p, d) = (home(id), offset(k, id));
            [p[0] + d[0], p[1] + d[1]]
        });
        let rows = compare_dirs(&da, &db).unwrap();
        assert_eq!(rows.len(), 3);
        let km = |r: &Row| [r.mean_km, r.rms_km, r.max_km];
        let close =
            |got: [f64; 3], want: [f64; 3]| got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-9);
        assert!(close(km(&rows[0]), [0.0, 0.0, 0.0]), "{:?}", rows[0]);
        assert!(close(km(&rows[1]), [10.0, 10.0, 10.0]), "{:?}", rows[1]);
        assert!(
            close(km(&rows[2]), [10.0, 125f64.sqrt(), 15.0]),
            "{:?}",
            rows[2]
        );
        assert_eq!(rows.iter().map(|r| r.cells).collect::<Vec<_>>(), [4, 4, 4]);
        assert_eq!(rows[2].max_id, 3);
        assert_eq!(rows[1].days, 0.5);
        assert_eq!(
            to_csv(&rows),
            "time,days,cells,mean_km,rms_km,max_km,max_id\n\
             2024-01-01T00:00:00,0.000,4,0.0000,0.0000,0.0000,1\n\
             2024-01-01T12:00:00,0.500,4,10.0000,10.0000,10.0000,1\n\
             2024-01-02T00:00:00,1.000,4,10.0000,11.1803,15.0000,3\n"
        );
        // a directory without a run is named
        let e = compare_dirs(&da, &da.join("nothing")).unwrap_err();
        assert!(format!("{e:#}").contains("nothing"), "{e:#}");
        std::fs::remove_dir_all(&da).ok();
        std::fs::remove_dir_all(&db).ok();
    }
}
