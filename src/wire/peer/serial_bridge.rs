//! The serial D/A bridge of `docs/serial-protocol.md`: SETs acknowledged and applied, ZERO
//! latched until a HEARTBEAT (active), a watchdog on the controller's frames, its own
//! HEARTBEAT every period.
//!
//! A tripped watchdog (and a power-on) is cleared only by a ZERO followed by a HEARTBEAT
//! (active) — the controller's start-up sequence — never by a HEARTBEAT alone: a controller
//! that resumes after a stall cannot make the bridge step from 0 V to its last command.

use super::{PeerEvent, SafeReason, clamp_codes};
use crate::wire::calibration::{Calibration, Channel};
use crate::wire::serial_frame::{AckStatus, LinkState, NackReason, SerialFrame, SerialMessage};

/// Why the serial bridge holds 0 V.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Latch {
    /// Outputs follow the SETs.
    None,
    /// Powered on (or reset), not initialised: SETs are NACKed (busy) until ZERO, HEARTBEAT.
    PowerOn,
    /// After ZERO: SETs are answered "safe" until a HEARTBEAT (active).
    Zero,
    /// The watchdog tripped: SETs are NACKed (watchdog tripped) until ZERO, HEARTBEAT.
    Watchdog,
}

/// The serial D/A bridge of `docs/serial-protocol.md`.
#[derive(Debug, Clone)]
pub struct SerialBridge {
    cal: Calibration,
    timeout_ns: u64,
    heartbeat_ns: u64,
    next_hb_ns: Option<u64>,
    producing: bool,
    last_rx_ns: Option<u64>,
    latch: Latch,
    codes: [i32; 3],
    zero: [i32; 3],
    tx_seq: u16,
}

/// The result of one frame for a [`SerialBridge`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BridgeStep {
    /// The frame to send back (ACK / NACK), sequence already assigned.
    pub reply: Option<SerialFrame>,
    /// What happened.
    pub event: Option<PeerEvent>,
}

impl SerialBridge {
    /// A bridge just powered on (0 V, not initialised), whose watchdog trips after
    /// `timeout_ms` without a valid frame (once a first frame was seen) and which sends its
    /// HEARTBEAT every `timeout_ms / 2`.
    pub fn new(cal: Calibration, timeout_ms: u32) -> Self {
        let zero = Channel::ALL.map(|ch| cal.zero_code(ch));
        let timeout_ns = u64::from(timeout_ms) * 1_000_000;
        Self {
            cal,
            timeout_ns,
            heartbeat_ns: (timeout_ns / 2).max(1_000_000),
            next_hb_ns: None,
            producing: true,
            last_rx_ns: None,
            latch: Latch::PowerOn,
            codes: zero,
            zero,
            tx_seq: 0,
        }
    }

    /// The codes currently output.
    pub fn codes(&self) -> [i32; 3] {
        self.codes
    }

    /// Whether the bridge holds 0 V (powered on, after ZERO or a watchdog trip).
    pub fn is_safe(&self) -> bool {
        self.latch != Latch::None
    }

    /// Power-on reset (fault injection): 0 V, not initialised, the watchdog idle.
    pub fn reset(&mut self) {
        let (producing, seq) = (self.producing, self.tx_seq);
        *self = Self::new(self.cal, (self.timeout_ns / 1_000_000) as u32);
        self.producing = producing;
        self.tx_seq = seq;
    }

    /// Stops or resumes the bridge's own HEARTBEAT (fault injection).
    pub fn set_producing(&mut self, on: bool) {
        self.producing = on;
    }

    /// A frame from the bridge with its own next sequence number.
    pub fn frame(&mut self, message: SerialMessage) -> SerialFrame {
        let seq = self.tx_seq;
        self.tx_seq = self.tx_seq.wrapping_add(1);
        SerialFrame { seq, message }
    }

    fn set(&mut self, seq: u16, words: [u16; 3]) -> (SerialMessage, PeerEvent) {
        let nack = |reason| SerialMessage::Nack {
            nacked_seq: seq,
            reason,
        };
        match self.latch {
            Latch::Watchdog => (nack(NackReason::WatchdogTripped), PeerEvent::Ignored),
            Latch::PowerOn => (nack(NackReason::Busy), PeerEvent::Ignored),
            Latch::Zero => (
                SerialMessage::Ack {
                    acked_seq: seq,
                    status: AckStatus::SafeState,
                },
                PeerEvent::Ignored,
            ),
            Latch::None => {
                let raw =
                    Channel::ALL.map(|ch| self.cal.channel(ch).word_to_code(words[ch.index()]));
                let (codes, clamped) = clamp_codes(&self.cal, raw);
                self.codes = codes;
                let status = if clamped {
                    AckStatus::AppliedClamped
                } else {
                    AckStatus::Applied
                };
                (
                    SerialMessage::Ack {
                        acked_seq: seq,
                        status,
                    },
                    PeerEvent::Codes {
                        seq: Some(seq),
                        codes,
                        clamped,
                    },
                )
            }
        }
    }

    /// Handles one valid frame at `now_ns`.
    pub fn on_frame(&mut self, f: &SerialFrame, now_ns: u64) -> BridgeStep {
        self.last_rx_ns = Some(now_ns);
        let (reply, event) = match f.message {
            SerialMessage::Set { words } => {
                let (r, e) = self.set(f.seq, words);
                (Some(r), Some(e))
            }
            SerialMessage::Zero => {
                self.codes = self.zero;
                self.latch = Latch::Zero;
                (
                    Some(SerialMessage::Ack {
                        acked_seq: f.seq,
                        status: AckStatus::SafeState,
                    }),
                    Some(PeerEvent::SafeState {
                        reason: SafeReason::Commanded,
                        since_last_ms: 0.0,
                    }),
                )
            }
            SerialMessage::Heartbeat {
                state: LinkState::Active,
            } if self.latch == Latch::Zero => {
                self.latch = Latch::None;
                (None, Some(PeerEvent::Recovered))
            }
            SerialMessage::Heartbeat {
                state: LinkState::Active,
            } if self.latch != Latch::None => (None, Some(PeerEvent::Ignored)),
            SerialMessage::Heartbeat { .. } => (None, None),
            _ => (None, Some(PeerEvent::Ignored)),
        };
        BridgeStep {
            reply: reply.map(|m| self.frame(m)),
            event,
        }
    }

    /// Runs the watchdog at `now_ns`.
    pub fn poll(&mut self, now_ns: u64) -> Option<PeerEvent> {
        let last = self.last_rx_ns?;
        let since = now_ns.saturating_sub(last);
        if self.latch == Latch::None && since > self.timeout_ns {
            self.latch = Latch::Watchdog;
            self.codes = self.zero;
            return Some(PeerEvent::SafeState {
                reason: SafeReason::Watchdog,
                since_last_ms: since as f64 * 1e-6,
            });
        }
        None
    }

    /// The bridge's own HEARTBEAT when due at `now_ns` (state active while the outputs
    /// follow the SETs, safe otherwise).
    pub fn heartbeat(&mut self, now_ns: u64) -> Option<SerialFrame> {
        let due = self.next_hb_ns.unwrap_or(now_ns);
        if now_ns < due {
            return None;
        }
        let next = due + self.heartbeat_ns;
        self.next_hb_ns = Some(if next <= now_ns {
            now_ns + self.heartbeat_ns
        } else {
            next
        });
        if !self.producing {
            return None;
        }
        let state = if self.is_safe() {
            LinkState::Safe
        } else {
            LinkState::Active
        };
        Some(self.frame(SerialMessage::Heartbeat { state }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::peer::test_calibration as cal;

    const MS: u64 = 1_000_000;

    fn frame(seq: u16, message: SerialMessage) -> SerialFrame {
        SerialFrame { seq, message }
    }

    fn set(seq: u16, w: [u16; 3]) -> SerialFrame {
        frame(seq, SerialMessage::Set { words: w })
    }

    const ACTIVE: SerialMessage = SerialMessage::Heartbeat {
        state: LinkState::Active,
    };

    fn started(b: &mut SerialBridge, t: u64) {
        b.on_frame(&frame(100, SerialMessage::Zero), t);
        assert_eq!(
            b.on_frame(&frame(101, ACTIVE), t).event,
            Some(PeerEvent::Recovered)
        );
    }

    #[test]
    fn power_on_nacks_until_zero_and_heartbeat() {
        let mut b = SerialBridge::new(cal(), 200);
        assert!(b.is_safe());
        let step = b.on_frame(&set(1, [10, 0, 0]), 0);
        assert_eq!(
            step.reply.unwrap().message,
            SerialMessage::Nack {
                nacked_seq: 1,
                reason: NackReason::Busy
            }
        );
        // A heartbeat alone does not initialise it.
        assert_eq!(
            b.on_frame(&frame(2, ACTIVE), 0).event,
            Some(PeerEvent::Ignored)
        );
        assert!(b.is_safe());
        started(&mut b, 0);
        assert!(!b.is_safe());
    }

    #[test]
    fn bridge_acks_sets_zero_and_watchdog() {
        let mut b = SerialBridge::new(cal(), 200);
        started(&mut b, 0);
        let step = b.on_frame(&set(1, [10, 0xFFFF, 0]), 0);
        assert_eq!(
            step.reply.unwrap().message,
            SerialMessage::Ack {
                acked_seq: 1,
                status: AckStatus::Applied
            }
        );
        assert_eq!(b.codes(), [10, -1, 0]);
        assert_eq!(b.poll(150 * MS), None);
        assert!(matches!(
            b.poll(201 * MS),
            Some(PeerEvent::SafeState {
                reason: SafeReason::Watchdog,
                ..
            })
        ));
        assert_eq!(b.codes(), [0; 3]);
        let step = b.on_frame(&set(2, [5, 5, 5]), 210 * MS);
        assert!(matches!(
            step.reply.unwrap().message,
            SerialMessage::Nack {
                nacked_seq: 2,
                reason: NackReason::WatchdogTripped
            }
        ));
        // A HEARTBEAT (active) alone does not clear the trip: the next SET is refused.
        assert_eq!(
            b.on_frame(&frame(3, ACTIVE), 220 * MS).event,
            Some(PeerEvent::Ignored)
        );
        assert!(matches!(
            b.on_frame(&set(4, [5, 5, 5]), 221 * MS)
                .reply
                .unwrap()
                .message,
            SerialMessage::Nack {
                reason: NackReason::WatchdogTripped,
                ..
            }
        ));
        assert_eq!(b.codes(), [0; 3]);
        // ZERO, then HEARTBEAT (active): the start-up sequence clears it.
        started(&mut b, 225 * MS);
        b.on_frame(&set(4, [5, 5, 5]), 230 * MS);
        assert_eq!(b.codes(), [5; 3]);
        let step = b.on_frame(&frame(5, SerialMessage::Zero), 240 * MS);
        assert_eq!(b.codes(), [0; 3]);
        assert!(matches!(
            step.reply.unwrap().message,
            SerialMessage::Ack {
                status: AckStatus::SafeState,
                ..
            }
        ));
    }

    #[test]
    fn heartbeat_every_half_timeout_with_the_state() {
        let mut b = SerialBridge::new(cal(), 200);
        let state = |f: Option<SerialFrame>| match f.map(|f| f.message) {
            Some(SerialMessage::Heartbeat { state }) => Some(state),
            _ => None,
        };
        assert_eq!(state(b.heartbeat(0)), Some(LinkState::Safe));
        assert_eq!(state(b.heartbeat(50 * MS)), None);
        started(&mut b, 60 * MS);
        assert_eq!(state(b.heartbeat(100 * MS)), Some(LinkState::Active));
        b.set_producing(false);
        assert_eq!(state(b.heartbeat(200 * MS)), None);
        b.set_producing(true);
        b.reset();
        assert!(b.is_safe());
        assert_eq!(state(b.heartbeat(300 * MS)), Some(LinkState::Safe));
    }
}
