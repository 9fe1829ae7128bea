//! systemd's notify protocol (`sd_notify(3)`): READY=1 once the loop runs, WATCHDOG=1 only while
//! it is healthy, STATUS= lines, STOPPING=1 on the way out.
//!
//! Without `NOTIFY_SOCKET` every call is a no-op (as `sd_notify` does). The main thread calls
//! these, never the control thread.

use sd_notify::NotifyState;
use std::time::Duration;

/// The watchdog period systemd asked for (`WATCHDOG_USEC`, checked against `WATCHDOG_PID`).
pub fn watchdog_period() -> Option<Duration> {
    sd_notify::watchdog_enabled()
}

fn send(states: &[NotifyState<'_>]) {
    if let Err(e) = sd_notify::notify(states) {
        eprintln!("ankled: warning: sd_notify failed: {e}");
    }
}

/// `READY=1` and a first status line.
pub fn ready(status: &str) {
    send(&[NotifyState::Ready, NotifyState::Status(status)]);
}
/// `WATCHDOG=1`.
pub fn watchdog() {
    send(&[NotifyState::Watchdog]);
}
/// `STATUS=<line>`.
pub fn status(line: &str) {
    send(&[NotifyState::Status(line)]);
}
/// `STOPPING=1` with a last status line.
pub fn stopping(status: &str) {
    send(&[NotifyState::Stopping, NotifyState::Status(status)]);
}
