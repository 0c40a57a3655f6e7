//! Ctrl-C and SIGTERM: the first asks a run to stop after its full step (with a checkpoint),
//! the second aborts at once.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};

/// A flag set by SIGINT or SIGTERM: the run finishes its full step, saves a checkpoint and
/// stops. A second signal aborts at once.
pub fn stop_on_signal() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            eprintln!("\n[sphice] second interrupt: aborting without a checkpoint");
            std::process::exit(130);
        }
        eprintln!(
            "\n[sphice] interrupt: finishing the current full step, then saving a checkpoint (interrupt again to abort)"
        );
    })
    .context("cannot install the SIGINT/SIGTERM handler")?;
    Ok(flag)
}
