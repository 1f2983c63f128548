//! Ctrl-C: the first one raises [`STOP`] (running work finishes what it has and writes
//! it); the second exits at once.

use std::sync::atomic::{AtomicBool, Ordering};

/// Raised by the first Ctrl-C.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the handler; `what` names the command in its messages.
pub fn install(what: &'static str, first: &'static str) {
    let _ = ctrlc::set_handler(move || {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("\n{what}: second interrupt, exiting now");
            std::process::exit(130);
        }
        eprintln!("\n{what}: interrupted; {first} (Ctrl-C again to quit now)");
    });
}
