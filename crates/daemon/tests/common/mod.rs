//! Helpers shared by the process tests (`processes.rs`, `recorder.rs`, `control.rs`): the
//! freshly built binaries, child-process handling, and the "third process" that subscribes to
//! the daemon's command and status services over iceoryx2.
//!
//! Each test binary compiles this module on its own and uses part of it, hence the
//! `dead_code` allowance.
#![allow(dead_code)]

use ankle_msgs::{CommandFrame, StatusFrame, services};
use ankled::transport;
use std::process::Child;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

pub const ANKLED: &str = env!("CARGO_BIN_EXE_ankled");
pub const SIM: &str = env!("CARGO_BIN_EXE_ankle-sim");

/// One process rig at a time within a test binary: the 2-core machine cannot host several
/// 1 kHz process pairs at once without the scheduling stalls dominating.
static SERIAL: Mutex<()> = Mutex::new(());

/// Takes the one-rig-at-a-time lock (a failed test does not poison it for the others).
pub fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Starts `bin` with stdin and stdout closed and stderr piped (read it with [`stderr_of`]).
pub fn spawn(bin: &str, args: &[&str]) -> Child {
    ankled::walk::spawn(bin, args).unwrap_or_else(|e| panic!("cannot start {bin}: {e}"))
}

pub use ankled::walk::signal as kill;

/// Waits up to `within` for `c` to exit and returns its exit code; SIGKILLs it and returns
/// `None` when it does not exit in time.
pub fn wait_exit(c: &mut Child, within: Duration) -> Option<i32> {
    let t0 = Instant::now();
    while t0.elapsed() < within {
        if let Some(s) = c.try_wait().unwrap() {
            return s.code();
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    kill(c, libc::SIGKILL);
    let _ = c.wait();
    None
}

/// Everything the child wrote to its (piped) stderr; call after it has exited.
pub fn stderr_of(c: &mut Child) -> String {
    let mut s = String::new();
    if let Some(mut e) = c.stderr.take() {
        let _ = std::io::Read::read_to_string(&mut e, &mut s);
    }
    s
}

/// The third process: subscribed to `command` and `status`.
pub struct Listener {
    _node: iceoryx2::node::Node<transport::Svc>,
    st: iceoryx2::port::subscriber::Subscriber<transport::Svc, StatusFrame, ()>,
    cmd: iceoryx2::port::subscriber::Subscriber<transport::Svc, CommandFrame, ()>,
    pub status: Vec<StatusFrame>,
    pub commands: Vec<CommandFrame>,
}

impl Listener {
    pub fn new(inst: &str) -> Self {
        let node = transport::node(&format!("listener_{inst}")).unwrap();
        let st = transport::subscriber::<StatusFrame>(&node, inst, services::STATUS).unwrap();
        let cmd = transport::subscriber::<CommandFrame>(&node, inst, services::COMMAND).unwrap();
        Self { _node: node, st, cmd, status: vec![], commands: vec![] }
    }

    /// Takes every frame waiting in the subscribers' buffers.
    pub fn poll(&mut self) {
        transport::drain(&self.st, |f| self.status.push(*f));
        transport::drain(&self.cmd, |f| self.commands.push(*f));
    }

    /// Polls every 2 ms for `d`.
    pub fn poll_for(&mut self, d: Duration) {
        let t0 = Instant::now();
        while t0.elapsed() < d {
            self.poll();
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Polls while waiting for `c` to exit (so no frame is lost to a full buffer).
    pub fn wait_exit(&mut self, c: &mut Child, within: Duration) -> Option<i32> {
        let t0 = Instant::now();
        while t0.elapsed() < within {
            self.poll();
            if let Some(s) = c.try_wait().unwrap() {
                self.poll();
                return s.code();
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        kill(c, libc::SIGKILL);
        let _ = c.wait();
        None
    }

    /// Polls until `pred` holds for the newest status, or panics after `limit`.
    pub fn until(&mut self, limit: Duration, what: &str, pred: impl Fn(&StatusFrame) -> bool) {
        let t0 = Instant::now();
        loop {
            self.poll();
            if self.status.last().is_some_and(&pred) {
                return;
            }
            assert!(
                t0.elapsed() < limit,
                "timed out waiting for {what}; last status {:?}",
                self.status.last()
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}
