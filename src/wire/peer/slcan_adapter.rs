//! The Lawicel SLCAN adapter `hil-sim` plays in front of its CANopen module: host command
//! lines in, replies out, and the frames the host transmits handed on to the bus.

use crate::wire::canopen::CanFrame;
use crate::wire::slcan::{SlcanCommand, SlcanCommandParser, SlcanReply};

/// Hardware and software version the adapter reports (`V1010`).
pub const ADAPTER_VERSION: (u8, u8) = (0x10, 0x10);
/// Serial number the adapter reports (`N4853`).
pub const ADAPTER_SERIAL: u16 = 0x4853;

/// What the adapter does with one command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdapterStep {
    /// The answer to write back (`\r`, BEL, `z\r`, a status, ...).
    pub reply: SlcanReply,
    /// A frame the host transmitted on the open channel: it goes on the bus after the
    /// reply.
    pub frame: Option<CanFrame>,
    /// The line was malformed (answered with BEL; count it).
    pub malformed: bool,
}

/// An SLCAN adapter: closed at first; `O`/`L` open the channel, `C` closes it, `Sn` only
/// while closed; `t` frames are accepted only while open; anything else is answered BEL.
#[derive(Debug, Clone, Default)]
pub struct SlcanAdapter {
    parser: SlcanCommandParser,
    open: bool,
}

impl SlcanAdapter {
    /// A closed adapter with nothing received.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether the channel is open.
    pub fn is_open(&self) -> bool {
        self.open
    }

    /// Appends bytes received from the host.
    pub fn push(&mut self, bytes: &[u8]) {
        self.parser.push(bytes);
    }

    /// Executes the next complete command line, or `None` when more bytes are needed.
    pub fn next_step(&mut self) -> Option<AdapterStep> {
        let step = |reply| AdapterStep {
            reply,
            frame: None,
            malformed: false,
        };
        Some(match self.parser.next_command()? {
            Ok(SlcanCommand::Open) | Ok(SlcanCommand::ListenOnly) if !self.open => {
                self.open = true;
                step(SlcanReply::Ack)
            }
            Ok(SlcanCommand::Close) if self.open => {
                self.open = false;
                step(SlcanReply::Ack)
            }
            Ok(SlcanCommand::SetBitrate(_)) if !self.open => step(SlcanReply::Ack),
            Ok(SlcanCommand::Timestamps(_)) => step(SlcanReply::Ack),
            Ok(SlcanCommand::Status) => step(SlcanReply::Status(0)),
            Ok(SlcanCommand::Version) => step(SlcanReply::Version {
                hardware: ADAPTER_VERSION.0,
                software: ADAPTER_VERSION.1,
            }),
            Ok(SlcanCommand::SerialNumber) => step(SlcanReply::SerialNumber(ADAPTER_SERIAL)),
            Ok(SlcanCommand::Transmit(f)) if self.open => AdapterStep {
                reply: SlcanReply::TransmitAck,
                frame: Some(f),
                malformed: false,
            },
            Ok(_) => step(SlcanReply::Bell),
            Err(_) => AdapterStep {
                reply: SlcanReply::Bell,
                frame: None,
                malformed: true,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steps(a: &mut SlcanAdapter, bytes: &[u8]) -> Vec<AdapterStep> {
        a.push(bytes);
        std::iter::from_fn(|| a.next_step()).collect()
    }

    #[test]
    fn opens_transmits_and_closes() {
        let mut a = SlcanAdapter::new();
        let f = CanFrame::new(0x701, &[0x05]).unwrap();
        // Closed: a frame is refused (not malformed), the bitrate accepted.
        let s = steps(&mut a, b"t701105\rS6\rO\r");
        let replies: Vec<_> = s.iter().map(|s| s.reply).collect();
        assert_eq!(
            replies,
            [SlcanReply::Bell, SlcanReply::Ack, SlcanReply::Ack]
        );
        assert!(s.iter().all(|s| s.frame.is_none() && !s.malformed));
        assert!(a.is_open());
        let s = steps(&mut a, b"t7011");
        assert!(s.is_empty());
        let s = steps(&mut a, b"05\rS6\rO\rC\r");
        assert_eq!(
            s[0],
            AdapterStep {
                reply: SlcanReply::TransmitAck,
                frame: Some(f),
                malformed: false
            }
        );
        // Open: no bitrate change, no second open; close works.
        assert_eq!(s[1].reply, SlcanReply::Bell);
        assert_eq!(s[2].reply, SlcanReply::Bell);
        assert_eq!(s[3].reply, SlcanReply::Ack);
        assert!(!a.is_open());
    }

    #[test]
    fn queries_and_malformed_lines() {
        let mut a = SlcanAdapter::new();
        let s = steps(&mut a, b"F\rV\rN\rZ1\rX\r");
        assert_eq!(s[0].reply, SlcanReply::Status(0));
        assert_eq!(
            s[1].reply,
            SlcanReply::Version {
                hardware: 0x10,
                software: 0x10
            }
        );
        assert_eq!(s[2].reply, SlcanReply::SerialNumber(0x4853));
        assert_eq!(s[3].reply, SlcanReply::Ack);
        assert_eq!(
            s[4],
            AdapterStep {
                reply: SlcanReply::Bell,
                frame: None,
                malformed: true
            }
        );
    }
}
