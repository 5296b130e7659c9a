//! What an adapter sends to a host.

use super::line::{decode_frame_line, parse_hex};
use super::{BELL, SlcanError, SlcanLine};
use crate::wire::canopen::CanFrame;

/// What an adapter sends to a host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SlcanReply {
    /// `\r`: command accepted.
    Ack,
    /// BEL (0x07): command refused.
    Bell,
    /// `z\r`: standard frame transmitted (some adapters answer `t` with this, not `\r`).
    TransmitAck,
    /// `Z\r`: extended frame transmitted (accepted from adapters, never requested here).
    TransmitAckExtended,
    /// `tIIILDD..[TTTT]\r`: a frame received from the bus.
    Frame {
        /// The frame.
        frame: CanFrame,
        /// Adapter timestamp in ms (0..=0xEA5F), present when timestamps are on.
        timestamp_ms: Option<u16>,
    },
    /// `Fxx\r`: status flags.
    Status(u8),
    /// `Vhhss\r`: hardware and software version (two hex digits each).
    Version {
        /// Hardware version byte.
        hardware: u8,
        /// Software version byte.
        software: u8,
    },
    /// `Nxxxx\r`: serial number (four hex digits).
    SerialNumber(u16),
}

impl SlcanReply {
    /// The bytes the adapter writes (`\r` included, or the lone BEL).
    pub fn encode(&self) -> SlcanLine {
        let mut l = SlcanLine::new();
        match self {
            SlcanReply::Ack => {}
            SlcanReply::Bell => {
                l.push(BELL);
                return l;
            }
            SlcanReply::TransmitAck => l.push(b'z'),
            SlcanReply::TransmitAckExtended => l.push(b'Z'),
            SlcanReply::Frame {
                frame,
                timestamp_ms,
            } => {
                l.push_frame(b't', frame);
                if let Some(ts) = timestamp_ms {
                    l.push_hex(u32::from(*ts), 4);
                }
            }
            SlcanReply::Status(s) => {
                l.push(b'F');
                l.push_hex(u32::from(*s), 2);
            }
            SlcanReply::Version { hardware, software } => {
                l.push(b'V');
                l.push_hex(u32::from(*hardware), 2);
                l.push_hex(u32::from(*software), 2);
            }
            SlcanReply::SerialNumber(n) => {
                l.push(b'N');
                l.push_hex(u32::from(*n), 4);
            }
        }
        l.push(b'\r');
        l
    }

    /// Decodes one reply line (without its `\r`; an empty line is [`SlcanReply::Ack`]).
    ///
    /// # Errors
    /// A [`SlcanError`] describing what is malformed.
    pub fn decode_line(line: &[u8]) -> Result<Self, SlcanError> {
        let Some(&c) = line.first() else {
            return Ok(SlcanReply::Ack);
        };
        let hex_field = |digits: usize| -> Result<u32, SlcanError> {
            if line.len() < 1 + digits {
                return Err(SlcanError::TooShort {
                    command: c as char,
                    got: line.len() as u8,
                });
            }
            if line.len() > 1 + digits {
                return Err(SlcanError::TrailingCharacters(c as char));
            }
            parse_hex(line, 1, digits)
        };
        match c {
            b'z' | b'Z' => {
                if line.len() != 1 {
                    return Err(SlcanError::TrailingCharacters(c as char));
                }
                Ok(if c == b'z' {
                    SlcanReply::TransmitAck
                } else {
                    SlcanReply::TransmitAckExtended
                })
            }
            b't' => decode_frame_line(line, true).map(|(frame, timestamp_ms)| SlcanReply::Frame {
                frame,
                timestamp_ms,
            }),
            b'F' => hex_field(2).map(|v| SlcanReply::Status(v as u8)),
            b'V' => hex_field(4).map(|v| SlcanReply::Version {
                hardware: (v >> 8) as u8,
                software: v as u8,
            }),
            b'N' => hex_field(4).map(|v| SlcanReply::SerialNumber(v as u16)),
            b'T' | b'r' | b'R' => Err(SlcanError::Unsupported(c as char)),
            other => Err(SlcanError::UnknownCommand(other)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::slcan::SlcanEvent;
    use crate::wire::slcan::parser::events;

    #[test]
    fn reply_encodings() {
        assert_eq!(SlcanReply::Ack.encode().as_bytes(), b"\r");
        assert_eq!(SlcanReply::Bell.encode().as_bytes(), b"\x07");
        assert_eq!(SlcanReply::TransmitAck.encode().as_bytes(), b"z\r");
        assert_eq!(SlcanReply::Status(0xA5).encode().as_bytes(), b"FA5\r");
        let f = CanFrame::new(0x7FF, &[0xFF; 8]).unwrap();
        let r = SlcanReply::Frame {
            frame: f,
            timestamp_ms: Some(0xEA5F),
        };
        assert_eq!(
            r.encode().as_bytes(),
            b"t7FF8FFFFFFFFFFFFFFFFEA5F\r".as_slice()
        );
        assert_eq!(events(r.encode().as_bytes()), vec![SlcanEvent::Reply(r)]);
    }
}
