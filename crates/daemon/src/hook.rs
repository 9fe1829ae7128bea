//! The recorder hook: what the control loop hands a flight recorder each cycle.
//!
//! The loop calls [`CycleSink::push`] once per cycle with the sensor frame it used and the
//! command and status it published. An implementation must not block, lock or allocate (e.g. a
//! bounded wait-free SPSC ring such as `ankle_log::queue`, dropping and counting when full); the
//! writing happens on another thread.

use ankle_msgs::{CommandFrame, SensorFrame, StatusFrame};

/// One control cycle's frames (fixed size, `Copy`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CycleRecord {
    pub sensor: SensorFrame,
    pub command: CommandFrame,
    pub status: StatusFrame,
}

/// A non-blocking consumer of cycle records, called on the real-time thread.
pub trait CycleSink: Send + std::fmt::Debug {
    /// Takes one record; returns false if it had to drop it.
    fn push(&mut self, rec: &CycleRecord) -> bool;
    /// Records dropped so far.
    fn dropped(&self) -> u64;
}
