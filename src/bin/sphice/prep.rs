//! `sphice prep`: derive the small committed data assets (coastline, ocean currents, initial
//! thickness, 12-hourly buoy records) from raw data.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use sphice::geo::coastline::Coastline;
use sphice::io::write_atomic;

#[derive(Subcommand)]
pub enum Prep {
    /// Coastline asset from an ESRI shapefile of land polygons or coast lines (country borders
    /// are dissolved), clipped to the north.
    Coastline {
        /// The shapefile (.shp, with its .shx and .dbf beside it).
        shapefile: PathBuf,
        /// Output GeoJSON.
        #[arg(long, default_value = "assets/coastline_ne110m.geojson")]
        out: PathBuf,
        /// Southern limit, degrees north.
        #[arg(long, default_value_t = 55.0)]
        lat_min: f64,
    },
    /// Ocean-current asset: annual-mean geostrophic surface currents relative to 500 dbar from
    /// the Levitus temperature and salinity climatology (NetCDF-3 TEMP, SALT), on a plane grid.
    Currents {
        /// The Levitus NetCDF file.
        file: PathBuf,
        /// Output plane-grid CSV.
        #[arg(long, default_value = "assets/levitus_currents_50km.csv")]
        out: PathBuf,
        /// Grid spacing, m.
        #[arg(long, default_value_t = 50e3)]
        spacing: f64,
    },
    /// Initial-thickness asset: an ICESat thickness climatology (NetCDF-3, `HI` on a lat/lon
    /// grid) resampled onto a plane grid.
    Icesat {
        /// The ICESat NetCDF file.
        file: PathBuf,
        /// Output plane-grid CSV.
        #[arg(long, default_value = "assets/icesat_fm_50km.csv")]
        out: PathBuf,
        /// Grid spacing, m.
        #[arg(long, default_value_t = 50e3)]
        spacing: f64,
    },
    /// 12-hourly buoy records from raw IABP Level-1 CSV files (directories or files): rows
    /// validated, drops counted by reason, positions resampled to 00 and 12 UTC, stationary and
    /// on-land buoys flagged.
    Iabp {
        /// Raw IABP files or directories of them.
        #[arg(required = true)]
        raw: Vec<PathBuf>,
        /// Output CSV.
        #[arg(long, default_value = "assets/iabp_2024h1.csv")]
        out: PathBuf,
    },
}

/// `sphice prep WHAT`: write the asset and say what is in it.
pub fn prep(what: Prep) -> Result<()> {
    match what {
        Prep::Coastline {
            shapefile,
            out,
            lat_min,
        } => {
            let full = Coastline::from_shapefile(&shapefile)?;
            let c = full.clip_north(lat_min);
            let text = serde_json::to_string(&c.to_geojson())?;
            if let Some(d) = out.parent() {
                std::fs::create_dir_all(d)?;
            }
            write_atomic(&out, text.as_bytes())?;
            eprintln!(
                "[sphice] {}: {} land rings, {} coast lines, {} vertices north of {lat_min}°N -> {} ({} bytes)",
                shapefile.display(),
                c.land.len(),
                c.lines.len(),
                c.n_vertices(),
                out.display(),
                text.len()
            );
            Ok(())
        }
        Prep::Currents { file, out, spacing } => {
            let (grid, report) = sphice::forcing::currents::levitus_currents(&file, spacing)?;
            grid.write(&out)?;
            eprintln!("{report}\n[sphice] wrote {}", out.display());
            Ok(())
        }
        Prep::Icesat { file, out, spacing } => {
            let g = sphice::io::icesat::icesat_to_plane(&file, spacing, 3500e3)?;
            g.write(&out)?;
            let ice = g.values[0]
                .iter()
                .filter(|v| v.is_some_and(|h| h > 0.0))
                .count();
            eprintln!(
                "[sphice] {}: {} × {} nodes at {} km, {ice} with ice -> {}",
                file.display(),
                g.nx,
                g.ny,
                spacing / 1e3,
                out.display()
            );
            Ok(())
        }
        Prep::Iabp { raw, out } => {
            if let Some(d) = out.parent() {
                std::fs::create_dir_all(d)?;
            }
            let summary = sphice::io::iabp::prep_iabp(&raw, &out)?;
            eprintln!("{summary}");
            Ok(())
        }
    }
}
