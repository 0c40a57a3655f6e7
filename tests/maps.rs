//! Every map type renders to a non-blank picture with the coastline in it: trajectories
//! (Fig. 4), trajectories with mean-velocity arrows (Fig. 5), a gridded field, the domain, and
//! the validation map of buoys.

mod common;

use std::path::Path;

use common::{clean, config, run_into, scratch};

/// The first frame of a PNG file: its header and its bytes.
fn decode(path: &Path) -> (png::OutputInfo, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info, buf)
}

/// Width, height, pixel variance (over RGB) and whether the coastline colour occurs.
fn inspect(path: &Path) -> (u32, u32, f64, bool) {
    let (info, buf) = decode(path);
    let channels = info.color_type.samples();
    let px: Vec<&[u8]> = buf.chunks(channels).collect();
    let vals: Vec<f64> = px
        .iter()
        .flat_map(|p| p[..3].iter().map(|&c| c as f64))
        .collect();
    let mean = vals.iter().sum::<f64>() / vals.len() as f64;
    let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vals.len() as f64;
    let coast = px.iter().any(|p| p[..3] == [120, 95, 60]);
    (info.width, info.height, var, coast)
}

#[test]
fn every_map_type_renders_with_its_coastline() {
    let dir = scratch("maps");
    run_into(config("arctic-2024", &[], 2.0), &dir);
    let maps = sphice::plot::maps::plot_trajectories;
    let tracks = dir.join("tracks.png");
    maps(&dir, Some("2024-01-01"), 2.0, false, &tracks, false).unwrap();
    let mean = dir.join("tracks_mean.png");
    maps(&dir, None, 2.0, true, &mean, false).unwrap();
    let field = dir.join("field.png");
    sphice::plot::maps::plot_field(&dir, "h", Some("2024-01-02"), 50e3, false, &field, false)
        .unwrap();
    // one day's deformation of the daily-mean velocity
    let shear = dir.join("shear.png");
    sphice::plot::maps::plot_field(&dir, "shear", Some("2024-01-01"), 50e3, true, &shear, false)
        .unwrap();
    sphice::validate::validate_dir(&dir, None, None, &Default::default()).unwrap();
    for (f, size) in [
        (tracks.clone(), (1000, 1040)),
        (mean.clone(), (1000, 1040)),
        (field, (1100, 1000)),
        (shear, (1100, 1000)),
        (dir.join("domain.png"), (0, 0)),
        (dir.join("validation_buoys.png"), (1000, 1040)),
    ] {
        let (w, h, var, coast) = inspect(&f);
        if size != (0, 0) {
            assert_eq!((w, h), size, "{}", f.display());
        }
        assert!(var > 100.0, "{} looks blank: variance {var}", f.display());
        assert!(coast, "{} has no coastline colour", f.display());
    }
    // the arrows add red to the track map
    let red = |p: &Path| {
        let (info, buf) = decode(p);
        buf.chunks(info.color_type.samples())
            .filter(|p| p[..3] == [200, 30, 30])
            .count()
    };
    assert_eq!(red(&tracks), 0);
    assert!(red(&mean) > 500, "no arrows drawn");
    // the animation writes one frame per output time after the first
    let frames = dir.join("anim");
    let n = sphice::plot::maps::animate_trajectories(&dir, None, 2.0, &frames).unwrap();
    assert_eq!(n, 4);
    let (_, _, var, coast) = inspect(&frames.join("frame_0004.png"));
    assert!(var > 100.0 && coast);
    // a period outside the run is an error, not an empty picture
    let e = maps(&dir, Some("2025-01-01"), 5.0, false, &tracks, false).unwrap_err();
    assert!(format!("{e:#}").contains("output time"), "{e:#}");
    clean(&dir);
}
