//! Output writers and file helpers.
//!
//! Everything written to disk goes through [`write_atomic`] or
//! [`write_atomic_with`], so a crash or an error never leaves a truncated
//! output file behind: data goes to a hidden temporary sibling first, is
//! fsynced, and is then renamed over the target.

pub mod daily;
pub mod iabp;
pub mod icesat;
pub mod netcdf;
pub mod planegrid;
pub mod trajectories;

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};

/// Temporary sibling of `path` used while writing: `.{file_name}.{pid}.tmp`
/// in the same directory (so the final rename stays on one file system).
fn temp_sibling(path: &Path) -> Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| anyhow!("output path {} has no file name", path.display()))?;
    let tmp_name = format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id());
    Ok(path.with_file_name(tmp_name))
}

/// Best-effort fsync of the directory containing `path`, so the rename itself
/// is durable. Failures are ignored (not all platforms allow opening a
/// directory for syncing).
fn sync_parent_dir(path: &Path) {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if let Ok(dir) = File::open(parent) {
        let _ = dir.sync_all();
    }
}

/// Writes `bytes` to `path` atomically.
///
/// The data is written to a temporary sibling file (`.{file_name}.{pid}.tmp`
/// in the same directory), fsynced, and renamed over `path`. On error the
/// temporary file is removed and `path` is left untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |tmp| {
        let mut file = File::create(tmp)
            .with_context(|| format!("cannot create temporary file {}", tmp.display()))?;
        file.write_all(bytes)
            .with_context(|| format!("cannot write temporary file {}", tmp.display()))?;
        Ok(())
    })
}

/// Atomically produces `path` with a writer that needs a file path.
///
/// Calls `f` with the path of a temporary sibling file; `f` must create and
/// fill that file. On success the temporary file is fsynced and renamed over
/// `path`. If `f` (or the fsync / rename) fails, the temporary file is
/// removed and `path` is left untouched.
pub fn write_atomic_with(path: &Path, f: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = temp_sibling(path)?;
    let result = (|| -> Result<()> {
        f(&tmp)?;
        let file = File::options()
            .write(true)
            .open(&tmp)
            .with_context(|| format!("cannot reopen temporary file {}", tmp.display()))?;
        file.sync_all()
            .with_context(|| format!("cannot fsync temporary file {}", tmp.display()))?;
        drop(file);
        fs::rename(&tmp, path)
            .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))?;
        Ok(())
    })();
    match result {
        Ok(()) => {
            sync_parent_dir(path);
            Ok(())
        }
        Err(err) => {
            let _ = fs::remove_file(&tmp);
            Err(err.context(format!("failed to write {}", path.display())))
        }
    }
}

/// A buffered file shared between a `netcdf3::FileWriter` (which writes value by value, one
/// system call each when unbuffered) and its owner, who flushes it and sees the error.
#[derive(Clone)]
pub struct SharedBuf(std::sync::Arc<std::sync::Mutex<std::io::BufWriter<File>>>);

impl SharedBuf {
    /// Create (truncate) `path` with a 1 MiB buffer.
    pub fn create(path: &Path) -> Result<SharedBuf> {
        let f = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        Ok(SharedBuf(std::sync::Arc::new(std::sync::Mutex::new(
            std::io::BufWriter::with_capacity(1 << 20, f),
        ))))
    }

    /// Flush the buffer, reporting any write error.
    pub fn finish(&self) -> Result<()> {
        self.0
            .lock()
            .map_err(|_| anyhow!("output buffer poisoned"))?
            .flush()
            .context("cannot flush the output file")
    }
}

impl Write for SharedBuf {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0
            .lock()
            .map_err(|_| std::io::Error::other("output buffer poisoned"))?
            .write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0
            .lock()
            .map_err(|_| std::io::Error::other("output buffer poisoned"))?
            .flush()
    }
}

impl std::io::Seek for SharedBuf {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0
            .lock()
            .map_err(|_| std::io::Error::other("output buffer poisoned"))?
            .seek(pos)
    }
}

/// A NetCDF-3 writer on a buffered `path`, and the buffer to [`SharedBuf::finish`] after
/// `close`.
pub fn netcdf3_writer<'a>(path: &Path) -> Result<(netcdf3::FileWriter<'a>, SharedBuf)> {
    let buf = SharedBuf::create(path)?;
    let w = netcdf3::FileWriter::open_seek_write(&path.to_string_lossy(), Box::new(buf.clone()))
        .map_err(|e| anyhow!("cannot open {} for NetCDF writing: {e:?}", path.display()))?;
    Ok((w, buf))
}

/// Writes `value` as pretty-printed JSON (with a trailing newline) to `path`,
/// atomically (see [`write_atomic`]).
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value)
        .with_context(|| format!("cannot serialise JSON for {}", path.display()))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// Test helper: a fresh, empty, unique scratch directory under the system
/// temporary directory.
#[cfg(test)]
pub(crate) fn test_dir(tag: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!(
        "sphice-io-test-{}-{}-{}",
        tag,
        std::process::id(),
        n
    ));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("create test dir");
    dir
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn write_atomic_writes_and_overwrites() {
        let dir = test_dir("atomic-ok");
        let path = dir.join("out.txt");
        write_atomic(&path, b"first").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"first");
        write_atomic(&path, b"second").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"second");
        assert_eq!(entries(&dir), vec!["out.txt".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_atomic_with_failure_leaves_nothing() {
        let dir = test_dir("atomic-fail");
        let path = dir.join("out.nc");
        let err = write_atomic_with(&path, |tmp| {
            fs::write(tmp, b"partial")?;
            Err(anyhow!("writer exploded"))
        })
        .unwrap_err();
        let msg = format!("{err:#}");
        assert!(msg.contains("out.nc"), "{msg}");
        assert!(msg.contains("writer exploded"), "{msg}");
        assert!(!path.exists());
        assert!(entries(&dir).is_empty(), "{:?}", entries(&dir));
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_atomic_with_failure_keeps_old_target() {
        let dir = test_dir("atomic-keep");
        let path = dir.join("out.nc");
        fs::write(&path, b"old").unwrap();
        assert!(write_atomic_with(&path, |_| Err(anyhow!("nope"))).is_err());
        assert_eq!(fs::read(&path).unwrap(), b"old");
        assert_eq!(entries(&dir), vec!["out.nc".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_atomic_error_names_path() {
        let dir = test_dir("atomic-missing");
        let path = dir.join("no-such-dir").join("out.txt");
        let msg = format!("{:#}", write_atomic(&path, b"x").unwrap_err());
        assert!(msg.contains("no-such-dir"), "{msg}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_json_is_pretty() {
        let dir = test_dir("json");
        let path = dir.join("summary.json");
        write_json(&path, &serde_json::json!({"a": 1, "b": [1, 2]})).unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert!(text.contains("\n  \"a\": 1"), "{text}");
        let back: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back["b"][1], 2);
        fs::remove_dir_all(&dir).unwrap();
    }
}
