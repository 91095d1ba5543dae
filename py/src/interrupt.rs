//! Long calls: run on a worker thread with the GIL released, stopping on Ctrl-C.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{RecvTimeoutError, channel};
use std::time::Duration;

use pyo3::prelude::*;

use crate::errors::SansError;

/// How often the waiting thread looks for a signal.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Runs `job` on its own thread while this one waits with the GIL released, checking
/// for signals every [`SIGNAL_POLL`]. On Ctrl-C it sets `stop` (which the job watches),
/// waits for the job to wind down and raises `KeyboardInterrupt`.
pub fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    stop: &Arc<AtomicBool>,
    job: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = channel();
    // The receiver crosses into `detach` closures, which need `Sync`.
    let rx = std::sync::Mutex::new(rx);
    let handle = std::thread::Builder::new()
        .name("sans-run".to_string())
        .spawn(move || {
            let _ = tx.send(job());
        })
        .map_err(|e| SansError::new_err(format!("cannot start a thread: {e}")))?;
    loop {
        match py.detach(|| rx.lock().map_or(Err(RecvTimeoutError::Disconnected), |r| r.recv_timeout(SIGNAL_POLL))) {
            Ok(value) => {
                let _ = py.detach(|| handle.join());
                return Ok(value);
            }
            Err(RecvTimeoutError::Timeout) => {
                if let Err(signal) = py.check_signals() {
                    stop.store(true, Ordering::SeqCst);
                    let _ = py.detach(|| handle.join());
                    return Err(signal);
                }
            }
            Err(RecvTimeoutError::Disconnected) => {
                let message = match py.detach(|| handle.join()) {
                    Err(payload) => sans_sweep::execute::panic_message(payload.as_ref()),
                    Ok(()) => "the worker thread ended without a result".to_string(),
                };
                return Err(SansError::new_err(format!("internal error: {message}")));
            }
        }
    }
}
