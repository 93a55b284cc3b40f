//! SIGTERM and SIGINT: the first sets a flag that the process checks at a period boundary
//! (it then stops safely); a second one exits at once.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Exit status after a second signal.
pub const SECOND_SIGNAL_EXIT: i32 = 130;

/// Installs the handler; the flag turns true at the first signal.
pub fn install() -> Result<Arc<AtomicBool>, ctrlc::Error> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            std::process::exit(SECOND_SIGNAL_EXIT);
        }
    })?;
    Ok(flag)
}
