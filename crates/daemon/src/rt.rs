//! Real-time plumbing for the control thread: monotonic clock, absolute-deadline sleep,
//! SCHED_FIFO, mlockall, CPU affinity, stack pre-faulting, and SIGTERM counting.
//!
//! Every request that the system refuses is reported as a warning and a degraded-mode bit
//! ([`ankle_msgs::degraded`]), never as a failure: the controller still runs, with worse timing,
//! and says so in every status frame.

use ankle_msgs::degraded;
use std::sync::atomic::{AtomicU32, Ordering};

/// `CLOCK_MONOTONIC` now, ns. Shared by every process on the machine.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid out-pointer; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until the absolute `CLOCK_MONOTONIC` time `deadline_ns` (restarting on EINTR).
/// Returns at once if the deadline has passed.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remain pointer may be null with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// What was asked of the system for the control thread.
#[derive(Debug, Clone, Copy)]
pub struct RtRequest {
    /// SCHED_FIFO priority, 0 = none.
    pub fifo_priority: i32,
    /// Lock all memory (process-wide).
    pub mlockall: bool,
    /// CPU to pin the calling thread to, -1 = none.
    pub cpu: i32,
}

/// The outcome: degraded bits and one warning per refusal.
#[derive(Debug, Clone, Default)]
pub struct RtOutcome {
    pub degraded_bits: u32,
    pub warnings: Vec<String>,
}

/// Locks the process's memory (call once, before the threads start).
pub fn lock_memory(out: &mut RtOutcome) {
    // SAFETY: plain syscall with constant flags.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc != 0 {
        let e = std::io::Error::last_os_error();
        out.degraded_bits |= degraded::NO_MLOCKALL;
        out.warnings.push(format!(
            "mlockall refused ({e}): page faults may add latency; raise LimitMEMLOCK (the systemd \
             unit sets infinity) — running in degraded mode NO_MLOCKALL"
        ));
    }
}

/// Applies SCHED_FIFO and the affinity to the **calling** thread, and pre-faults its stack.
pub fn make_current_thread_realtime(req: &RtRequest, out: &mut RtOutcome) {
    if req.cpu >= 0 {
        // SAFETY: cpu_set_t is plain data; CPU_SET writes within it for cpu < CPU_SETSIZE.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(req.cpu as usize, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc != 0 {
            let e = std::io::Error::last_os_error();
            out.degraded_bits |= degraded::NO_AFFINITY;
            out.warnings.push(format!(
                "CPU affinity to CPU {} refused ({e}) — degraded mode NO_AFFINITY",
                req.cpu
            ));
        }
    }
    if req.fifo_priority > 0 {
        let param = libc::sched_param { sched_priority: req.fifo_priority };
        // SAFETY: valid param for the calling thread.
        let rc =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc != 0 {
            let e = std::io::Error::from_raw_os_error(rc);
            out.degraded_bits |= degraded::NO_SCHED_FIFO;
            out.warnings.push(format!(
                "SCHED_FIFO priority {} refused ({e}): the loop runs SCHED_OTHER with higher \
                 lateness; grant CAP_SYS_NICE or LimitRTPRIO — degraded mode NO_SCHED_FIFO",
                req.fifo_priority
            ));
        }
    }
    if out.degraded_bits & degraded::NO_SCHED_FIFO != 0 || req.fifo_priority == 0 {
        // SCHED_OTHER: the default 50 µs timer slack dominates the wake-up lateness.
        // SAFETY: plain prctl.
        unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
    }
    prefault_stack();
}

#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; 256 * 1024];
    for i in (0..buf.len()).step_by(4096) {
        // SAFETY: in bounds; volatile so the touch is not optimised away.
        unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
    }
    std::hint::black_box(&buf);
}

/// SIGTERM/SIGINT received so far (incremented by the signal handler).
pub static TERMINATE_COUNT: AtomicU32 = AtomicU32::new(0);

extern "C" fn on_terminate(_sig: libc::c_int) {
    TERMINATE_COUNT.fetch_add(1, Ordering::SeqCst);
}

/// Installs the SIGTERM and SIGINT handler (async-signal-safe: one atomic add).
pub fn install_terminate_handler() -> std::io::Result<()> {
    for sig in [libc::SIGTERM, libc::SIGINT] {
        // SAFETY: a zeroed sigaction with a valid handler and an empty mask.
        let rc = unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_terminate as *const () as usize;
            sa.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut())
        };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// Number of termination signals received.
pub fn terminate_count() -> u32 {
    TERMINATE_COUNT.load(Ordering::SeqCst)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_sleep_does_not_return_early() {
        let t0 = now_ns();
        for k in 1..=20u64 {
            sleep_until_ns(t0 + k * 1_000_000);
            assert!(now_ns() >= t0 + k * 1_000_000);
        }
    }

    #[test]
    fn refused_fifo_sets_the_degraded_bit_with_a_warning_or_succeeds() {
        let mut out = RtOutcome::default();
        let h = std::thread::spawn(move || {
            make_current_thread_realtime(
                &RtRequest { fifo_priority: 10, mlockall: false, cpu: -1 },
                &mut out,
            );
            out
        });
        let out = h.join().unwrap();
        // Either granted (root / CAP_SYS_NICE) with no warning, or refused with bit and warning.
        assert_eq!(out.degraded_bits & degraded::NO_SCHED_FIFO != 0, !out.warnings.is_empty());
    }
}
