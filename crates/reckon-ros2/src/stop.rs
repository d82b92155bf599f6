//! Ctrl-C: SIGINT or SIGTERM sets a process-wide flag that the live loops check every
//! iteration, so they finish their output files and leave the graph cleanly.

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Installs the handler (once) and returns the flag it sets.
pub fn flag() -> Result<Arc<AtomicBool>, String> {
    if let Some(f) = FLAG.get() {
        return Ok(f.clone());
    }
    let f = Arc::new(AtomicBool::new(false));
    let g = f.clone();
    ctrlc::set_handler(move || g.store(true, Ordering::SeqCst))
        .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))?;
    let _ = FLAG.set(f.clone());
    Ok(FLAG.get().cloned().unwrap_or(f))
}

/// Whether Ctrl-C was pressed (false before [`flag`] was called).
pub fn requested() -> bool {
    FLAG.get().is_some_and(|f| f.load(Ordering::SeqCst))
}
