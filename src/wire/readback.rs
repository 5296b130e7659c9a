//! Readback: the far end echoes the output codes it applied (CANopen TPDO2 mapped to 0x6411
//! sub 1..3, see [`crate::wire::canopen::startup_sdos`]), and the controller compares each
//! echo with what it sent. Pure: fed the codes sent, the codes echoed and times.
//!
//! Frames are in flight between the two ends, so an echo is matched against the recent
//! history of sent codes, not the last one: it must equal (within
//! [`READBACK_TOLERANCE_CODES`] on every channel) one of the code sets sent since the last
//! matched echo. A match drops the older entries (echoes come in the order the frames were
//! sent; a lost frame's entry goes with them). An echo matching none of them — a frame
//! corrupted on its way, a module applying something else — is a
//! [`ReadbackTrip::Mismatch`]; codes sent and never echoed for the timeout are a
//! [`ReadbackTrip::Lost`].

/// Sent code sets kept for matching (far more than the frames a link keeps in flight).
pub const READBACK_HISTORY: usize = 256;
/// Largest difference between an echoed and a sent code that still matches, per channel.
pub const READBACK_TOLERANCE_CODES: i32 = 1;

/// Why the readback no longer confirms what was sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadbackTrip {
    /// The echoed codes match no recently sent code set.
    Mismatch {
        /// The codes the far end says it applied.
        echoed: [i32; 3],
        /// The sent code set closest to them, if any was pending.
        nearest: Option<[i32; 3]>,
    },
    /// Codes were sent and nothing was echoed for the timeout.
    Lost {
        /// Age of the oldest unconfirmed code set, ms.
        since_ms: u64,
    },
}

/// Compares echoed codes with the history of sent ones.
#[derive(Debug, Clone)]
pub struct ReadbackMonitor {
    /// Ring of (codes, send time ns), oldest at `head`.
    ring: Box<[([i32; 3], u64); READBACK_HISTORY]>,
    head: usize,
    len: usize,
    /// Index (from `head`) of the first entry not yet confirmed by an echo.
    unconfirmed: usize,
    timeout_ns: u64,
}

fn distance(a: [i32; 3], b: [i32; 3]) -> i64 {
    (0..3)
        .map(|i| (i64::from(a[i]) - i64::from(b[i])).abs())
        .max()
        .unwrap_or(0)
}

impl ReadbackMonitor {
    /// An empty history; codes may stay unechoed for `timeout_ms`.
    pub fn new(timeout_ms: u32) -> Self {
        Self {
            ring: Box::new([([0; 3], 0); READBACK_HISTORY]),
            head: 0,
            len: 0,
            unconfirmed: 0,
            timeout_ns: u64::from(timeout_ms) * 1_000_000,
        }
    }

    /// Forgets every sent code set (start-up, recovery).
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
        self.unconfirmed = 0;
    }

    /// Code sets sent and not yet dropped by a later match.
    pub fn pending(&self) -> usize {
        self.len
    }

    fn at(&self, i: usize) -> ([i32; 3], u64) {
        self.ring[(self.head + i) % READBACK_HISTORY]
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.len);
        self.head = (self.head + n) % READBACK_HISTORY;
        self.len -= n;
        self.unconfirmed = self.unconfirmed.saturating_sub(n);
    }

    /// Records codes put on the wire at `now_ns`. A full history forgets its oldest entry.
    pub fn on_sent(&mut self, codes: [i32; 3], now_ns: u64) {
        if self.len == READBACK_HISTORY {
            self.drop_front(1);
        }
        let i = (self.head + self.len) % READBACK_HISTORY;
        self.ring[i] = (codes, now_ns);
        self.len += 1;
    }

    /// An echo of applied codes. Matches it against the code sets not yet confirmed, oldest
    /// first, and drops the entries before the match; an echo of the code set confirmed
    /// last (a repeated echo) matches too and changes nothing.
    ///
    /// # Errors
    /// [`ReadbackTrip::Mismatch`] when no entry is within [`READBACK_TOLERANCE_CODES`].
    pub fn on_echo(&mut self, echoed: [i32; 3]) -> Result<(), ReadbackTrip> {
        let tol = i64::from(READBACK_TOLERANCE_CODES);
        let first = self.unconfirmed.min(self.len);
        let mut nearest: Option<([i32; 3], i64)> = None;
        for i in (first..self.len).chain(0..first) {
            let (sent, _) = self.at(i);
            let d = distance(sent, echoed);
            if d <= tol {
                if i >= first {
                    // Keep the matched entry: the same code set may be echoed again.
                    self.drop_front(i);
                    self.unconfirmed = 1;
                }
                return Ok(());
            }
            if nearest.is_none_or(|(_, best)| d < best) {
                nearest = Some((sent, d));
            }
        }
        Err(ReadbackTrip::Mismatch {
            echoed,
            nearest: nearest.map(|(c, _)| c),
        })
    }

    /// Checks at `now_ns` that the oldest unconfirmed code set is not older than the
    /// timeout.
    pub fn poll(&self, now_ns: u64) -> Option<ReadbackTrip> {
        if self.unconfirmed >= self.len {
            return None;
        }
        let (_, sent_ns) = self.at(self.unconfirmed);
        let age = now_ns.saturating_sub(sent_ns);
        (age > self.timeout_ns).then_some(ReadbackTrip::Lost {
            since_ms: age / 1_000_000,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn echoes_in_flight_match_the_history() {
        let mut m = ReadbackMonitor::new(300);
        for (i, c) in [[10, 20, 30], [15, 25, 35], [20, 30, 40]]
            .iter()
            .enumerate()
        {
            m.on_sent(*c, i as u64 * MS);
        }
        // The first echo is of the oldest frame; off by one code is tolerated.
        assert_eq!(m.on_echo([10, 21, 30]), Ok(()));
        // Echoed again: still fine.
        assert_eq!(m.on_echo([10, 20, 30]), Ok(()));
        // A lost frame (15..) is skipped.
        assert_eq!(m.on_echo([20, 30, 40]), Ok(()));
        assert_eq!(m.pending(), 1);
        // An echo of an entry already dropped no longer matches.
        assert_eq!(
            m.on_echo([10, 20, 30]),
            Err(ReadbackTrip::Mismatch {
                echoed: [10, 20, 30],
                nearest: Some([20, 30, 40])
            })
        );
    }

    #[test]
    fn a_steady_output_keeps_the_history_short() {
        // Codes that differ by one code or not at all, each echoed: every echo confirms its
        // own entry, so nothing stays unconfirmed.
        let mut m = ReadbackMonitor::new(300);
        for i in 0..1000u64 {
            let c = [(i / 3) as i32; 3];
            m.on_sent(c, i * MS);
            assert_eq!(m.on_echo(c), Ok(()));
            assert_eq!(m.pending(), 1);
            assert_eq!(m.poll(i * MS + 299 * MS), None);
        }
    }

    #[test]
    fn beyond_one_code_is_a_mismatch() {
        let mut m = ReadbackMonitor::new(300);
        m.on_sent([100, 100, 100], 0);
        assert!(matches!(
            m.on_echo([100, 102, 100]),
            Err(ReadbackTrip::Mismatch { .. })
        ));
        // With nothing pending, any echo is a mismatch.
        m.clear();
        assert_eq!(
            m.on_echo([0; 3]),
            Err(ReadbackTrip::Mismatch {
                echoed: [0; 3],
                nearest: None
            })
        );
    }

    #[test]
    fn unechoed_codes_time_out() {
        let mut m = ReadbackMonitor::new(300);
        assert_eq!(m.poll(10_000 * MS), None, "nothing sent");
        m.on_sent([1; 3], 0);
        m.on_sent([2; 3], 100 * MS);
        assert_eq!(m.poll(300 * MS), None);
        assert_eq!(m.poll(301 * MS), Some(ReadbackTrip::Lost { since_ms: 301 }));
        assert_eq!(m.on_echo([1; 3]), Ok(()));
        // Now the second one counts.
        assert_eq!(m.poll(399 * MS), None);
        assert!(m.poll(401 * MS).is_some());
        assert_eq!(m.on_echo([2; 3]), Ok(()));
        assert_eq!(m.poll(10_000 * MS), None);
    }

    #[test]
    fn a_full_history_forgets_its_oldest() {
        let mut m = ReadbackMonitor::new(300);
        for i in 0..READBACK_HISTORY as i32 + 10 {
            m.on_sent([i * 10; 3], 0);
        }
        assert_eq!(m.pending(), READBACK_HISTORY);
        assert!(m.on_echo([0; 3]).is_err());
        assert_eq!(m.on_echo([100; 3]), Ok(()));
    }
}
