//! The serial D/A bridge of `docs/serial-protocol.md`: SETs acknowledged and applied, ZERO
//! latched until a HEARTBEAT (active), a watchdog on the controller's frames.

use super::{PeerEvent, SafeReason, clamp_codes};
use crate::wire::calibration::{Calibration, Channel};
use crate::wire::serial_frame::{AckStatus, LinkState, NackReason, SerialFrame, SerialMessage};

/// Why the serial bridge holds 0 V.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Latch {
    None,
    Zero,
    Watchdog,
}

/// The serial D/A bridge of `docs/serial-protocol.md`.
#[derive(Debug, Clone)]
pub struct SerialBridge {
    cal: Calibration,
    timeout_ns: u64,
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
    /// A bridge outputting the 0 V codes, whose watchdog trips after `timeout_ms` without a
    /// valid frame (once a first frame was seen).
    pub fn new(cal: Calibration, timeout_ms: u32) -> Self {
        let zero = Channel::ALL.map(|ch| cal.zero_code(ch));
        Self {
            cal,
            timeout_ns: u64::from(timeout_ms) * 1_000_000,
            last_rx_ns: None,
            latch: Latch::None,
            codes: zero,
            zero,
            tx_seq: 0,
        }
    }

    /// The codes currently output.
    pub fn codes(&self) -> [i32; 3] {
        self.codes
    }

    /// Whether the bridge holds 0 V (after ZERO or a watchdog trip).
    pub fn is_safe(&self) -> bool {
        self.latch != Latch::None
    }

    /// A frame from the bridge with its own next sequence number.
    pub fn frame(&mut self, message: SerialMessage) -> SerialFrame {
        let seq = self.tx_seq;
        self.tx_seq = self.tx_seq.wrapping_add(1);
        SerialFrame { seq, message }
    }

    /// Handles one valid frame at `now_ns`.
    pub fn on_frame(&mut self, f: &SerialFrame, now_ns: u64) -> BridgeStep {
        self.last_rx_ns = Some(now_ns);
        let (reply, event) = match f.message {
            SerialMessage::Set { words } => match self.latch {
                Latch::Watchdog => (
                    Some(SerialMessage::Nack {
                        nacked_seq: f.seq,
                        reason: NackReason::WatchdogTripped,
                    }),
                    Some(PeerEvent::Ignored),
                ),
                Latch::Zero => (
                    Some(SerialMessage::Ack {
                        acked_seq: f.seq,
                        status: AckStatus::SafeState,
                    }),
                    Some(PeerEvent::Ignored),
                ),
                Latch::None => {
                    let raw =
                        Channel::ALL.map(|ch| self.cal.channel(ch).word_to_code(words[ch.index()]));
                    let (codes, clamped) = clamp_codes(&self.cal, raw);
                    self.codes = codes;
                    (
                        Some(SerialMessage::Ack {
                            acked_seq: f.seq,
                            status: if clamped {
                                AckStatus::AppliedClamped
                            } else {
                                AckStatus::Applied
                            },
                        }),
                        Some(PeerEvent::Codes {
                            seq: Some(f.seq),
                            codes,
                            clamped,
                        }),
                    )
                }
            },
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
            } if self.latch != Latch::None => {
                self.latch = Latch::None;
                (None, Some(PeerEvent::Recovered))
            }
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::peer::test_calibration as cal;

    const MS: u64 = 1_000_000;

    #[test]
    fn bridge_acks_sets_zero_and_watchdog() {
        let mut b = SerialBridge::new(cal(), 200);
        let set = |seq, w: [u16; 3]| SerialFrame {
            seq,
            message: SerialMessage::Set { words: w },
        };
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
        let hb = SerialFrame {
            seq: 3,
            message: SerialMessage::Heartbeat {
                state: LinkState::Active,
            },
        };
        assert_eq!(b.on_frame(&hb, 220 * MS).event, Some(PeerEvent::Recovered));
        b.on_frame(&set(4, [5, 5, 5]), 230 * MS);
        assert_eq!(b.codes(), [5; 3]);
        let step = b.on_frame(
            &SerialFrame {
                seq: 5,
                message: SerialMessage::Zero,
            },
            240 * MS,
        );
        assert_eq!(b.codes(), [0; 3]);
        assert!(matches!(
            step.reply.unwrap().message,
            SerialMessage::Ack {
                status: AckStatus::SafeState,
                ..
            }
        ));
    }
}
