//! SIGINT/SIGTERM for every long command: the first signal sets a flag that the command
//! polls (a run stops like a trip; identify, sweep, compare, report and tf stop between
//! their units of work and exit 130 without writing under the requested name); a second
//! signal exits at once with 130.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Install the handlers and return the flag (`None` if the platform refuses).
pub fn install() -> Option<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Registered first, so it sees the flag as it was before this signal: a second
        // signal terminates the process.
        signal_hook::flag::register_conditional_shutdown(sig, 130, flag.clone()).ok()?;
        signal_hook::flag::register(sig, flag.clone()).ok()?;
    }
    Some(flag)
}

/// Whether a signal arrived.
pub fn raised(flag: &Option<Arc<AtomicBool>>) -> bool {
    flag.as_ref().is_some_and(|f| f.load(Ordering::SeqCst))
}

/// An `Interrupted` error (exit 130) if a signal arrived, naming what was stopped.
pub fn check(flag: &Option<Arc<AtomicBool>>, what: &str) -> Result<(), super::exit::Interrupted> {
    if raised(flag) {
        Err(super::exit::Interrupted(format!(
            "interrupted by a signal {what}; nothing was written under the requested name"
        )))
    } else {
        Ok(())
    }
}
