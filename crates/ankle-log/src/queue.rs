//! A bounded single-producer single-consumer ring of `Copy` records.
//!
//! The producer (the 1 kHz loop) never blocks, never allocates and takes no lock: `push` is one
//! acquire load, one slot write and one release store; when the ring is full the record is handed
//! back and the caller counts it as dropped. The consumer (the writer thread) pops in order.
//! Capacity is rounded up to a power of two.

use std::cell::UnsafeCell;
use std::mem::MaybeUninit;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Ring<T> {
    slots: Box<[UnsafeCell<MaybeUninit<T>>]>,
    mask: usize,
    /// Next slot the consumer reads (written by the consumer only).
    head: AtomicUsize,
    /// Next slot the producer writes (written by the producer only).
    tail: AtomicUsize,
}

// SAFETY: a slot is written only by the single producer while it is outside [head, tail) and read
// only by the single consumer while inside; the release store of `tail` (resp. `head`) publishes
// the write (resp. frees the slot) to the other side's acquire load. `T: Copy` has no drop.
unsafe impl<T: Copy + Send> Sync for Ring<T> {}
unsafe impl<T: Copy + Send> Send for Ring<T> {}

/// The producing end (exactly one).
pub struct Producer<T> {
    ring: Arc<Ring<T>>,
}

/// The consuming end (exactly one).
pub struct Consumer<T> {
    ring: Arc<Ring<T>>,
}

impl<T> std::fmt::Debug for Producer<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Producer").field("capacity", &(self.ring.mask + 1)).finish()
    }
}
impl<T> std::fmt::Debug for Consumer<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Consumer").field("capacity", &(self.ring.mask + 1)).finish()
    }
}

/// A ring of at least `capacity` (≥ 2) records, split into its two ends.
pub fn channel<T: Copy + Send>(capacity: usize) -> (Producer<T>, Consumer<T>) {
    let cap = capacity.max(2).next_power_of_two();
    let slots = (0..cap).map(|_| UnsafeCell::new(MaybeUninit::uninit())).collect();
    let ring = Arc::new(Ring {
        slots,
        mask: cap - 1,
        head: AtomicUsize::new(0),
        tail: AtomicUsize::new(0),
    });
    (Producer { ring: ring.clone() }, Consumer { ring })
}

impl<T: Copy + Send> Producer<T> {
    /// Appends `v`, or returns it when the ring is full. Wait-free.
    #[inline]
    pub fn push(&mut self, v: T) -> Result<(), T> {
        let r = &*self.ring;
        let tail = r.tail.load(Ordering::Relaxed);
        let head = r.head.load(Ordering::Acquire);
        if tail.wrapping_sub(head) > r.mask {
            return Err(v);
        }
        // SAFETY: the slot is outside [head, tail), so the consumer does not touch it.
        unsafe { (*r.slots[tail & r.mask].get()).write(v) };
        r.tail.store(tail.wrapping_add(1), Ordering::Release);
        Ok(())
    }

    /// Capacity of the ring.
    pub fn capacity(&self) -> usize {
        self.ring.mask + 1
    }
}

impl<T: Copy + Send> Consumer<T> {
    /// Removes the oldest record.
    #[inline]
    pub fn pop(&mut self) -> Option<T> {
        let r = &*self.ring;
        let head = r.head.load(Ordering::Relaxed);
        let tail = r.tail.load(Ordering::Acquire);
        if head == tail {
            return None;
        }
        // SAFETY: the slot is inside [head, tail): written and published by the producer.
        let v = unsafe { (*r.slots[head & r.mask].get()).assume_init_read() };
        r.head.store(head.wrapping_add(1), Ordering::Release);
        Some(v)
    }

    /// Records waiting.
    pub fn len(&self) -> usize {
        let r = &*self.ring;
        r.tail.load(Ordering::Acquire).wrapping_sub(r.head.load(Ordering::Acquire))
    }

    /// True when no record waits.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_ring_hands_the_record_back_and_order_is_kept() {
        let (mut p, mut c) = channel::<u64>(4);
        for i in 0..4 {
            p.push(i).unwrap();
        }
        assert_eq!(p.push(99), Err(99));
        assert_eq!(c.pop(), Some(0));
        p.push(4).unwrap();
        let got: Vec<u64> = std::iter::from_fn(|| c.pop()).collect();
        assert_eq!(got, vec![1, 2, 3, 4]);
        assert!(c.is_empty());
    }

    #[test]
    fn two_threads_pass_every_record_in_order_or_count_it_dropped() {
        let (mut p, mut c) = channel::<[u64; 8]>(64);
        let n = 200_000u64;
        let prod = std::thread::spawn(move || {
            let mut dropped = 0u64;
            for i in 0..n {
                if p.push([i; 8]).is_err() {
                    dropped += 1;
                }
            }
            dropped
        });
        let mut last = None;
        let mut got = 0u64;
        loop {
            if let Some(v) = c.pop() {
                assert!(v.iter().all(|&x| x == v[0]), "torn record {v:?}");
                if let Some(l) = last {
                    assert!(v[0] > l, "out of order");
                }
                last = Some(v[0]);
                got += 1;
            } else if prod.is_finished() && c.is_empty() {
                break;
            }
        }
        let dropped = prod.join().unwrap();
        assert_eq!(got + dropped, n);
    }
}
