//! What a host sends to an adapter.

use super::line::decode_frame_line;
use super::{SlcanBitrate, SlcanError, SlcanLine};
use crate::wire::canopen::CanFrame;

/// What a host sends to an adapter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SlcanCommand {
    /// `Sn`: set the bitrate (channel closed).
    SetBitrate(SlcanBitrate),
    /// `O`: open the channel.
    Open,
    /// `L`: open the channel listen-only.
    ListenOnly,
    /// `C`: close the channel.
    Close,
    /// `tIIILDD..`: transmit a standard frame.
    Transmit(CanFrame),
    /// `F`: read the status flags.
    Status,
    /// `V`: read the version.
    Version,
    /// `N`: read the serial number.
    SerialNumber,
    /// `Z0` / `Z1`: timestamps in received frames off / on.
    Timestamps(bool),
}

impl SlcanCommand {
    /// The line to send, `\r` included.
    pub fn encode(&self) -> SlcanLine {
        let mut l = SlcanLine::new();
        match self {
            SlcanCommand::SetBitrate(r) => {
                l.push(b'S');
                l.push(b'0' + r.code());
            }
            SlcanCommand::Open => l.push(b'O'),
            SlcanCommand::ListenOnly => l.push(b'L'),
            SlcanCommand::Close => l.push(b'C'),
            SlcanCommand::Transmit(f) => l.push_frame(b't', f),
            SlcanCommand::Status => l.push(b'F'),
            SlcanCommand::Version => l.push(b'V'),
            SlcanCommand::SerialNumber => l.push(b'N'),
            SlcanCommand::Timestamps(on) => {
                l.push(b'Z');
                l.push(if *on { b'1' } else { b'0' });
            }
        }
        l.push(b'\r');
        l
    }

    /// Decodes one command line (without its `\r`).
    ///
    /// # Errors
    /// A [`SlcanError`] describing what is malformed; the adapter answers BEL.
    pub fn decode(line: &[u8]) -> Result<Self, SlcanError> {
        let Some(&c) = line.first() else {
            return Err(SlcanError::TooShort {
                command: '\r',
                got: 0,
            });
        };
        let bare = |cmd: SlcanCommand| {
            if line.len() == 1 {
                Ok(cmd)
            } else {
                Err(SlcanError::TrailingCharacters(c as char))
            }
        };
        match c {
            b'S' => {
                let d = *line.get(1).ok_or(SlcanError::TooShort {
                    command: 'S',
                    got: 1,
                })?;
                if line.len() > 2 {
                    return Err(SlcanError::TrailingCharacters('S'));
                }
                d.checked_sub(b'0')
                    .and_then(SlcanBitrate::from_code)
                    .map(SlcanCommand::SetBitrate)
                    .ok_or(SlcanError::UnknownBitrateCode(d as char))
            }
            b'O' => bare(SlcanCommand::Open),
            b'L' => bare(SlcanCommand::ListenOnly),
            b'C' => bare(SlcanCommand::Close),
            b'F' => bare(SlcanCommand::Status),
            b'V' => bare(SlcanCommand::Version),
            b'N' => bare(SlcanCommand::SerialNumber),
            b'Z' => match line.get(1..) {
                Some(b"0") => Ok(SlcanCommand::Timestamps(false)),
                Some(b"1") => Ok(SlcanCommand::Timestamps(true)),
                Some([]) | None => Err(SlcanError::TooShort {
                    command: 'Z',
                    got: 1,
                }),
                Some(_) => Err(SlcanError::TrailingCharacters('Z')),
            },
            b't' => decode_frame_line(line, false).map(|(f, _)| SlcanCommand::Transmit(f)),
            b'T' | b'r' | b'R' => Err(SlcanError::Unsupported(c as char)),
            other => Err(SlcanError::UnknownCommand(other)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_encodings() {
        assert_eq!(SlcanCommand::Open.encode().as_bytes(), b"O\r");
        assert_eq!(SlcanCommand::Close.encode().as_bytes(), b"C\r");
        assert_eq!(SlcanCommand::Status.encode().as_bytes(), b"F\r");
        let f = CanFrame::new(0x301, &[0x01, 0x00, 0xFF, 0xFF, 0xab, 0x12]).unwrap();
        assert_eq!(
            SlcanCommand::Transmit(f).encode().as_bytes(),
            b"t30160100FFFFAB12\r"
        );
        let empty = CanFrame::new(0x080, &[]).unwrap();
        assert_eq!(
            SlcanCommand::Transmit(empty).encode().as_bytes(),
            b"t0800\r"
        );
        assert_eq!(
            SlcanCommand::decode(b"t30160100ffffab12"),
            Ok(SlcanCommand::Transmit(f))
        );
    }

    #[test]
    fn command_errors() {
        assert_eq!(
            SlcanCommand::decode(b"t12"),
            Err(SlcanError::TooShort {
                command: 't',
                got: 3
            })
        );
        assert_eq!(
            SlcanCommand::decode(b"t1239"),
            Err(SlcanError::LengthTooLong(9))
        );
        assert_eq!(
            SlcanCommand::decode(b"t123x"),
            Err(SlcanError::BadLengthDigit(b'x'))
        );
        assert_eq!(
            SlcanCommand::decode(b"t1231AAB"),
            Err(SlcanError::WrongDataLength {
                expected: 2,
                got: 3
            })
        );
        assert_eq!(
            SlcanCommand::decode(b"t12G0"),
            Err(SlcanError::BadHex {
                column: 3,
                byte: b'G'
            })
        );
        assert_eq!(
            SlcanCommand::decode(b"t8000"),
            Err(SlcanError::IdOutOfRange(0x800))
        );
        // A timestamp is never valid from the host.
        assert!(matches!(
            SlcanCommand::decode(b"t12300000"),
            Err(SlcanError::WrongDataLength { .. })
        ));
        assert_eq!(
            SlcanCommand::decode(b"O1"),
            Err(SlcanError::TrailingCharacters('O'))
        );
        assert_eq!(
            SlcanCommand::decode(b"X"),
            Err(SlcanError::UnknownCommand(b'X'))
        );
        assert_eq!(
            SlcanCommand::decode(b"T123456780"),
            Err(SlcanError::Unsupported('T'))
        );
    }
}
