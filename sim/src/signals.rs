//! SIGINT (Ctrl-C) and SIGTERM (what batch schedulers such as Slurm and
//! Kubernetes send to stop a job) both end a run at its next step, its
//! recording closed with the outcome `interrupted`. The first signal is
//! remembered so that the exit code says which came, as a shell reports a
//! process killed by it: 128 + its number (130 for SIGINT, 143 for SIGTERM).

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;

/// The first signal received, 0 before any.
static RECEIVED: AtomicI32 = AtomicI32::new(0);

/// The signals that stop a run.
const STOPPING: [libc::c_int; 2] = [libc::SIGINT, libc::SIGTERM];

/// Sets `stop` on SIGINT or SIGTERM. Install it before starting threads
/// (signal-hook-registry's advice); a run's own threads come later.
pub fn install(stop: &Arc<AtomicBool>) -> std::io::Result<()> {
    for signal in STOPPING {
        let stop = stop.clone();
        // SAFETY: the action only stores into atomics, which is
        // async-signal-safe (no allocation, no lock, no I/O).
        unsafe {
            signal_hook_registry::register(signal, move || {
                let _ = RECEIVED.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
                stop.store(true, Ordering::SeqCst);
            })?;
        }
    }
    Ok(())
}

/// The first stopping signal this process received.
pub fn received() -> Option<libc::c_int> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The exit code of a run stopped by a signal: 128 + its number, and 130
/// (SIGINT's) when the stop came otherwise (a library caller's flag).
pub fn exit_code() -> u8 {
    code_of(received())
}

fn code_of(signal: Option<libc::c_int>) -> u8 {
    let n = signal.unwrap_or(libc::SIGINT);
    u8::try_from(128 + n).unwrap_or(130)
}

/// " by SIGTERM" or " by SIGINT" for messages, empty without a signal.
pub fn by() -> &'static str {
    match received() {
        Some(libc::SIGINT) => " by SIGINT",
        Some(libc::SIGTERM) => " by SIGTERM",
        _ => "",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_are_the_shells() {
        assert_eq!(code_of(Some(libc::SIGINT)), 130);
        assert_eq!(code_of(Some(libc::SIGTERM)), 143);
        assert_eq!(code_of(None), 130);
    }
}
