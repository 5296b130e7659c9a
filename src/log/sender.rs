//! The producer side of the log queue: [`LogSender`], wait-free for the tick thread.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use crossbeam_queue::ArrayQueue;

use super::record::Record;

/// The log queue and its state, shared by the senders and the writer thread: the records
/// in flight, the drop count, the stop/closed/failed flags and the flush handshake.
#[derive(Debug)]
pub(crate) struct QueueState {
    /// The bounded lock-free queue tick → writer.
    pub(crate) queue: ArrayQueue<Record>,
    /// Records refused because the queue was full (or the writer had stopped).
    pub(crate) dropped: AtomicU64,
    /// Set by `LogWriter::finish`: the writer drains the queue and finishes the file.
    pub(crate) stop: AtomicBool,
    /// Set once the writer thread no longer takes records (finished or failed).
    pub(crate) closed: AtomicBool,
    /// Set when the writer thread stopped on an error.
    pub(crate) failed: AtomicBool,
    /// Flush requests issued (`LogWriter::flush`).
    pub(crate) flush_requested: AtomicU64,
    /// Flush requests served by the writer thread.
    pub(crate) flush_done: AtomicU64,
}

impl QueueState {
    pub(crate) fn new(capacity: usize) -> Self {
        Self {
            queue: ArrayQueue::new(capacity),
            dropped: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            closed: AtomicBool::new(false),
            failed: AtomicBool::new(false),
            flush_requested: AtomicU64::new(0),
            flush_done: AtomicU64::new(0),
        }
    }
}

/// Hands records to the log writer thread. Cheap to clone; `Send + Sync`.
///
/// [`send`](Self::send) is the tick path's call: one lock-free push, no allocation, no
/// system call, never a wait. A full queue drops the record and counts it; the count is
/// written to the file as a `dropped_records` event and returned by
/// [`LogWriter::finish`](super::LogWriter::finish).
#[derive(Debug, Clone)]
pub struct LogSender {
    shared: Arc<QueueState>,
}

impl LogSender {
    pub(crate) fn new(shared: Arc<QueueState>) -> Self {
        Self { shared }
    }

    /// Queues `rec` for writing. Returns `false` (and counts the record as dropped) if the
    /// queue is full or the writer has stopped. Never blocks.
    #[inline]
    pub fn send(&self, rec: Record) -> bool {
        if self.shared.closed.load(Ordering::Relaxed) {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        match self.shared.queue.push(rec) {
            Ok(()) => true,
            Err(_refused) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Queues `rec`, waiting (yielding the CPU) while the queue is full, for producers that
    /// prefer back-pressure to loss: virtual-time runs and offline tools. **Never call this
    /// from the real-time tick**: it waits. Returns `false` (counted as dropped) only if the
    /// writer has stopped.
    pub fn send_blocking(&self, rec: Record) -> bool {
        let mut rec = rec;
        let mut spins = 0u32;
        loop {
            if self.shared.closed.load(Ordering::Acquire) {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                return false;
            }
            match self.shared.queue.push(rec) {
                Ok(()) => return true,
                Err(back) => {
                    rec = back;
                    spins += 1;
                    if spins < 64 {
                        std::thread::yield_now();
                    } else {
                        std::thread::sleep(Duration::from_micros(100));
                    }
                }
            }
        }
    }

    /// Records dropped so far (queue full, or sent after the writer stopped).
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Whether the writer thread stopped on an error (the run should stop: nothing more
    /// reaches the file). [`LogWriter::finish`](super::LogWriter::finish) returns the cause.
    pub fn writer_failed(&self) -> bool {
        self.shared.failed.load(Ordering::Relaxed)
    }

    /// For a watchdog, when the producer thread is stuck: asks the writer thread to finish
    /// the file now (what is queued is written first, then the summary section) and waits up
    /// to `timeout` for it. Returns whether the file was closed in time. Blocks: never the
    /// tick's call.
    pub fn finish_now(&self, timeout: Duration) -> bool {
        self.shared.stop.store(true, Ordering::Release);
        let t0 = std::time::Instant::now();
        while !self.shared.closed.load(Ordering::Acquire) {
            if t0.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        true
    }

    /// Capacity of the queue, in records.
    pub fn capacity(&self) -> usize {
        self.shared.queue.capacity()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::messages::LoopTiming;
    use std::time::Instant;

    fn timing(tick: u64) -> Record {
        Record::loop_timing(
            tick,
            LoopTiming {
                tick,
                lateness_ns: 0,
                work_ns: 0,
                overruns: 0,
            },
        )
    }

    #[test]
    fn full_queue_drops_and_counts_without_blocking() {
        let shared = Arc::new(QueueState::new(4));
        let sender = LogSender::new(shared.clone());
        let other = sender.clone();
        let start = Instant::now();
        let accepted: Vec<bool> = (0..10).map(|i| sender.send(timing(i))).collect();
        assert!(start.elapsed() < Duration::from_millis(100));
        assert_eq!(
            accepted,
            [
                true, true, true, true, false, false, false, false, false, false
            ]
        );
        assert_eq!(sender.dropped(), 6);
        assert_eq!(other.dropped(), 6, "clones share the counter");
        assert_eq!(shared.queue.len(), 4);
        // The first four are kept, in order.
        for i in 0..4 {
            assert_eq!(shared.queue.pop().map(|r| r.log_time_ns()), Some(i));
        }
    }

    #[test]
    fn sender_is_shareable_across_threads() {
        fn check<T: Send + Sync + Clone + 'static>() {}
        check::<LogSender>();
    }

    #[test]
    fn send_after_close_is_counted() {
        let shared = Arc::new(QueueState::new(4));
        let sender = LogSender::new(shared.clone());
        shared.closed.store(true, Ordering::Release);
        assert!(!sender.send(timing(0)));
        assert!(!sender.send_blocking(timing(1)));
        assert_eq!(sender.dropped(), 2);
        assert!(shared.queue.is_empty());
    }
}
