//! A bounded single-producer single-consumer queue of `Copy` records: the recorder hook.
//!
//! The control loop pushes one [`CycleRecord`] per cycle with [`Producer::push`], which never
//! blocks and never allocates: when the queue is full the record is dropped and counted. A
//! recorder thread (issue 7) drains the [`Consumer`] and writes MCAP off the loop.

use ankle_msgs::{CommandFrame, SensorFrame, StatusFrame};
use std::cell::UnsafeCell;
use std::mem::MaybeUninit;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// What the loop hands the recorder each cycle: the sensor frame it used and what it published.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CycleRecord {
    pub sensor: SensorFrame,
    pub command: CommandFrame,
    pub status: StatusFrame,
}

struct Ring<T> {
    buf: Box<[UnsafeCell<MaybeUninit<T>>]>,
    /// Next slot to write (only the producer stores it).
    head: AtomicUsize,
    /// Next slot to read (only the consumer stores it).
    tail: AtomicUsize,
    dropped: AtomicU64,
}

// SAFETY: slots are handed over between exactly one producer and one consumer through the
// acquire/release head and tail indices; a slot is never accessed by both at once.
unsafe impl<T: Copy + Send> Sync for Ring<T> {}

/// The writing end (one thread).
pub struct Producer<T> {
    ring: Arc<Ring<T>>,
}
/// The reading end (one thread).
pub struct Consumer<T> {
    ring: Arc<Ring<T>>,
}

impl<T> std::fmt::Debug for Producer<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Producer").field("capacity", &(self.ring.buf.len() - 1)).finish()
    }
}
impl<T> std::fmt::Debug for Consumer<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Consumer").field("capacity", &(self.ring.buf.len() - 1)).finish()
    }
}

/// A queue holding up to `capacity` records (≥ 1); the buffer is allocated here, once.
pub fn channel<T: Copy + Send>(capacity: usize) -> (Producer<T>, Consumer<T>) {
    let n = capacity.max(1) + 1;
    let ring = Arc::new(Ring {
        buf: (0..n).map(|_| UnsafeCell::new(MaybeUninit::uninit())).collect(),
        head: AtomicUsize::new(0),
        tail: AtomicUsize::new(0),
        dropped: AtomicU64::new(0),
    });
    (Producer { ring: ring.clone() }, Consumer { ring })
}

impl<T: Copy + Send> Producer<T> {
    /// Appends `v`; returns false (and counts a drop) if the queue is full. Never blocks.
    pub fn push(&mut self, v: &T) -> bool {
        let r = &*self.ring;
        let head = r.head.load(Ordering::Relaxed);
        let next = (head + 1) % r.buf.len();
        if next == r.tail.load(Ordering::Acquire) {
            r.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        // SAFETY: slot `head` is not visible to the consumer until the release store below.
        unsafe { (*r.buf[head].get()).write(*v) };
        r.head.store(next, Ordering::Release);
        true
    }
    /// Records dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.ring.dropped.load(Ordering::Relaxed)
    }
}

impl<T: Copy + Send> Consumer<T> {
    /// Takes the oldest record, if any.
    pub fn pop(&mut self) -> Option<T> {
        let r = &*self.ring;
        let tail = r.tail.load(Ordering::Relaxed);
        if tail == r.head.load(Ordering::Acquire) {
            return None;
        }
        // SAFETY: the producer released slot `tail` (head moved past it) and will not write it
        // again until the release store of `tail` below.
        let v = unsafe { (*r.buf[tail].get()).assume_init() };
        r.tail.store((tail + 1) % r.buf.len(), Ordering::Release);
        Some(v)
    }
    /// Records dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.ring.dropped.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_queue_drops_and_counts_without_blocking() {
        let (mut p, mut c) = channel::<u64>(3);
        assert!(p.push(&1) && p.push(&2) && p.push(&3));
        assert!(!p.push(&4));
        assert_eq!(p.dropped(), 1);
        assert_eq!((c.pop(), c.pop(), c.pop(), c.pop()), (Some(1), Some(2), Some(3), None));
        assert!(p.push(&5));
        assert_eq!(c.pop(), Some(5));
    }

    #[test]
    fn two_threads_see_every_record_in_order() {
        let (mut p, mut c) = channel::<u64>(64);
        let n = 100_000u64;
        let t = std::thread::spawn(move || {
            let mut i = 0;
            while i < n {
                if p.push(&i) {
                    i += 1;
                } else {
                    std::thread::yield_now();
                }
            }
        });
        let mut expect = 0;
        while expect < n {
            if let Some(v) = c.pop() {
                assert_eq!(v, expect);
                expect += 1;
            }
        }
        t.join().unwrap();
    }
}
