//! Lawicel SLCAN (ASCII CAN over a serial line) codec, for both ends: the controller's
//! `slcan` backend talks to a USB–CAN adapter, and `hil-sim` plays that adapter on a
//! pseudo-terminal.
//!
//! Pure: no I/O. Encoders write into a fixed [`SlcanLine`] (no allocation). The streaming
//! parsers ([`SlcanParser`] for what an adapter sends, [`SlcanCommandParser`] for what a
//! host sends) accept arbitrary chunks, keep at most [`MAX_LINE`] bytes of a line, report
//! malformed lines as errors and resynchronise at the next `\r`; they never panic.
//!
//! # Subset
//!
//! Host → adapter: `Sn\r` bitrate (`S0`..`S8` = 10k, 20k, 50k, 100k, 125k, 250k, 500k,
//! 800k, 1M), `O\r` open, `L\r` open listen-only, `C\r` close, `tIIILDD..\r` transmit a
//! standard frame, `F\r` status flags, `V\r` version, `N\r` serial number, `Z0\r`/`Z1\r`
//! timestamps off/on. Extended (`T`) and remote (`r`, `R`) frames are not supported.
//!
//! Adapter → host: `\r` ack, BEL (0x07) error, `z\r` (`Z\r`) transmit acknowledged,
//! `tIIILDD..[TTTT]\r` a received frame (optional 16-bit millisecond timestamp when enabled),
//! `Fxx\r` status, `Vhhss\r` version, `Nxxxx\r` serial number. Hex is written uppercase
//! and read in either case.

use std::collections::VecDeque;
use std::fmt;

use crate::wire::canopen::CanFrame;

/// Longest line (without its `\r`) the parsers keep; longer lines are errors.
pub const MAX_LINE: usize = 32;

/// The BEL byte an adapter answers with on error.
pub const BELL: u8 = 0x07;

/// Errors of the SLCAN codec.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
#[non_exhaustive]
pub enum SlcanError {
    /// A bitrate that has no `Sn` command.
    #[error(
        "unsupported SLCAN bitrate {0} bit/s (supported: 10k, 20k, 50k, 100k, 125k, 250k, 500k, 800k, 1M)"
    )]
    UnsupportedBitrate(u32),
    /// An `Sn` command with `n` outside `0`..`8`.
    #[error("unknown SLCAN bitrate code {0:?}")]
    UnknownBitrateCode(char),
    /// A character that should be a hex digit.
    #[error("bad hex digit {byte:#04x} at column {column}")]
    BadHex {
        /// Column in the line (0 = command letter).
        column: u8,
        /// The offending byte.
        byte: u8,
    },
    /// The length character of a frame is not a digit.
    #[error("bad length digit {0:#04x}")]
    BadLengthDigit(u8),
    /// A frame length digit above 8.
    #[error("frame length {0} exceeds 8")]
    LengthTooLong(u8),
    /// The number of hex characters after the length digit does not match it.
    #[error("frame data has {got} hex characters, expected {expected}")]
    WrongDataLength {
        /// Hex characters the length digit asks for (twice the length; plus 4 with a
        /// timestamp).
        expected: u8,
        /// Hex characters present.
        got: u8,
    },
    /// A line too short for its command.
    #[error("line for {command:?} too short ({got} characters)")]
    TooShort {
        /// Command letter.
        command: char,
        /// Characters in the line.
        got: u8,
    },
    /// Characters after a command that takes none (or fewer).
    #[error("unexpected characters after {0:?}")]
    TrailingCharacters(char),
    /// An identifier above 0x7FF.
    #[error("identifier {0:#x} exceeds 11 bits")]
    IdOutOfRange(u16),
    /// A command letter this codec does not know.
    #[error("unknown SLCAN command {0:#04x}")]
    UnknownCommand(u8),
    /// A command this codec knows but does not support (extended or remote frames).
    #[error("unsupported SLCAN command {0:?} (extended and remote frames are not supported)")]
    Unsupported(char),
    /// A line longer than [`MAX_LINE`]; the parser skips to the next `\r`.
    #[error("line longer than {MAX_LINE} characters; skipped to the next carriage return")]
    LineTooLong,
    /// A partial line cut short by a BEL.
    #[error("partial line interrupted by BEL")]
    IncompleteLine,
}

/// The SLCAN bitrates (`S0`..`S8`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SlcanBitrate {
    /// `S0`: 10 kbit/s.
    K10,
    /// `S1`: 20 kbit/s.
    K20,
    /// `S2`: 50 kbit/s.
    K50,
    /// `S3`: 100 kbit/s.
    K100,
    /// `S4`: 125 kbit/s.
    K125,
    /// `S5`: 250 kbit/s.
    K250,
    /// `S6`: 500 kbit/s.
    K500,
    /// `S7`: 800 kbit/s.
    K800,
    /// `S8`: 1 Mbit/s.
    M1,
}

const BITRATES: [(SlcanBitrate, u32); 9] = [
    (SlcanBitrate::K10, 10_000),
    (SlcanBitrate::K20, 20_000),
    (SlcanBitrate::K50, 50_000),
    (SlcanBitrate::K100, 100_000),
    (SlcanBitrate::K125, 125_000),
    (SlcanBitrate::K250, 250_000),
    (SlcanBitrate::K500, 500_000),
    (SlcanBitrate::K800, 800_000),
    (SlcanBitrate::M1, 1_000_000),
];

impl SlcanBitrate {
    /// The bitrate for `bps` bit/s.
    ///
    /// # Errors
    /// [`SlcanError::UnsupportedBitrate`] naming `bps` if no `Sn` command sets it.
    pub fn from_bps(bps: u32) -> Result<Self, SlcanError> {
        BITRATES
            .iter()
            .find(|(_, b)| *b == bps)
            .map(|(r, _)| *r)
            .ok_or(SlcanError::UnsupportedBitrate(bps))
    }

    /// Bits per second.
    pub fn bps(self) -> u32 {
        BITRATES[self.code() as usize].1
    }

    /// The digit `n` of `Sn` (0..=8).
    pub fn code(self) -> u8 {
        BITRATES
            .iter()
            .position(|(r, _)| *r == self)
            .unwrap_or_default() as u8
    }

    /// The bitrate for the digit `n` of `Sn`, if 0..=8.
    pub fn from_code(code: u8) -> Option<Self> {
        BITRATES.get(code as usize).map(|(r, _)| *r)
    }
}

/// One encoded SLCAN line (or a lone BEL), in a fixed buffer.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct SlcanLine {
    buf: [u8; 32],
    len: u8,
}

impl SlcanLine {
    fn new() -> Self {
        Self {
            buf: [0; 32],
            len: 0,
        }
    }

    fn push(&mut self, b: u8) {
        // Every encoder writes at most 26 bytes; the guard only keeps this total.
        if let Some(slot) = self.buf.get_mut(self.len as usize) {
            *slot = b;
            self.len += 1;
        }
    }

    fn push_hex(&mut self, value: u32, digits: u32) {
        for i in (0..digits).rev() {
            let nibble = ((value >> (4 * i)) & 0xF) as usize;
            self.push(b"0123456789ABCDEF"[nibble]);
        }
    }

    fn push_frame(&mut self, letter: u8, frame: &CanFrame) {
        self.push(letter);
        self.push_hex(u32::from(frame.id()), 3);
        self.push(b'0' + frame.len());
        for b in frame.data() {
            self.push_hex(u32::from(*b), 2);
        }
    }

    /// The bytes to write to the serial line.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len as usize]
    }
}

impl fmt::Debug for SlcanLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "SlcanLine({:?})",
            self.as_bytes().escape_ascii().to_string()
        )
    }
}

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

fn hex_value(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'A'..=b'F' => Some(b - b'A' + 10),
        b'a'..=b'f' => Some(b - b'a' + 10),
        _ => None,
    }
}

/// Parses `digits` hex characters of `line` starting at `start` (bounds already checked).
fn parse_hex(line: &[u8], start: usize, digits: usize) -> Result<u32, SlcanError> {
    let mut v = 0u32;
    for (i, &b) in line.iter().enumerate().skip(start).take(digits) {
        let d = hex_value(b).ok_or(SlcanError::BadHex {
            column: i as u8,
            byte: b,
        })?;
        v = (v << 4) | u32::from(d);
    }
    Ok(v)
}

/// `tIIIL` + data (+ optional 4-digit timestamp when `allow_timestamp`).
fn decode_frame_line(
    line: &[u8],
    allow_timestamp: bool,
) -> Result<(CanFrame, Option<u16>), SlcanError> {
    if line.len() < 5 {
        return Err(SlcanError::TooShort {
            command: 't',
            got: line.len() as u8,
        });
    }
    let id = parse_hex(line, 1, 3)? as u16;
    if id > 0x7FF {
        return Err(SlcanError::IdOutOfRange(id));
    }
    let l = line[4];
    let len = match hex_value(l) {
        Some(n) if n <= 8 => n,
        Some(n) => return Err(SlcanError::LengthTooLong(n)),
        None => return Err(SlcanError::BadLengthDigit(l)),
    };
    let rest = line.len() - 5;
    let need = 2 * usize::from(len);
    let timestamp = if rest == need {
        false
    } else if allow_timestamp && rest == need + 4 {
        true
    } else {
        return Err(SlcanError::WrongDataLength {
            expected: need as u8,
            got: rest.min(255) as u8,
        });
    };
    let mut data = [0u8; 8];
    for (i, byte) in data.iter_mut().enumerate().take(usize::from(len)) {
        *byte = parse_hex(line, 5 + 2 * i, 2)? as u8;
    }
    let ts = if timestamp {
        Some(parse_hex(line, 5 + need, 4)? as u16)
    } else {
        None
    };
    let frame =
        CanFrame::new(id, &data[..usize::from(len)]).map_err(|_| SlcanError::IdOutOfRange(id))?;
    Ok((frame, ts))
}

/// What the line splitter found.
enum Piece {
    /// A complete line of this many bytes is in `line`.
    Line(usize),
    /// A lone BEL (host side only).
    Bell,
    /// An error to report.
    Error(SlcanError),
}

/// Bounded line splitter shared by both parsers.
#[derive(Debug, Clone)]
struct LineSplitter {
    input: VecDeque<u8>,
    line: [u8; MAX_LINE],
    len: usize,
    discarding: bool,
    pending_bell: bool,
    bell_is_reply: bool,
}

impl LineSplitter {
    fn new(bell_is_reply: bool) -> Self {
        Self {
            input: VecDeque::new(),
            line: [0; MAX_LINE],
            len: 0,
            discarding: false,
            pending_bell: false,
            bell_is_reply,
        }
    }

    fn next_piece(&mut self) -> Option<Piece> {
        if self.pending_bell {
            self.pending_bell = false;
            return Some(Piece::Bell);
        }
        while let Some(b) = self.input.pop_front() {
            match b {
                b'\r' => {
                    if self.discarding {
                        self.discarding = false;
                        continue;
                    }
                    let n = self.len;
                    self.len = 0;
                    return Some(Piece::Line(n));
                }
                BELL if self.bell_is_reply => {
                    let partial = self.len > 0 && !self.discarding;
                    self.discarding = false;
                    self.len = 0;
                    if partial {
                        self.pending_bell = true;
                        return Some(Piece::Error(SlcanError::IncompleteLine));
                    }
                    return Some(Piece::Bell);
                }
                // Tolerate CR LF line ends: a line feed that starts a line is ignored.
                b'\n' if self.len == 0 => {}
                _ if self.discarding => {}
                _ => {
                    if self.len == MAX_LINE {
                        self.discarding = true;
                        self.len = 0;
                        return Some(Piece::Error(SlcanError::LineTooLong));
                    }
                    self.line[self.len] = b;
                    self.len += 1;
                }
            }
        }
        None
    }
}

/// An event from [`SlcanParser`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SlcanEvent {
    /// A well-formed reply.
    Reply(SlcanReply),
    /// A malformed line (already skipped).
    Error(SlcanError),
}

/// Streaming parser of what an adapter sends (the controller's side).
///
/// Feed any chunks with [`push`](Self::push), then drain [`next_event`](Self::next_event).
/// Feeding byte by byte gives the same events as feeding everything at once.
#[derive(Debug, Clone)]
pub struct SlcanParser {
    split: LineSplitter,
}

impl Default for SlcanParser {
    fn default() -> Self {
        Self::new()
    }
}

impl SlcanParser {
    /// An empty parser.
    pub fn new() -> Self {
        Self {
            split: LineSplitter::new(true),
        }
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.split.input.extend(bytes);
    }

    /// The next event, or `None` when more bytes are needed.
    pub fn next_event(&mut self) -> Option<SlcanEvent> {
        Some(match self.split.next_piece()? {
            Piece::Line(n) => match SlcanReply::decode_line(&self.split.line[..n]) {
                Ok(r) => SlcanEvent::Reply(r),
                Err(e) => SlcanEvent::Error(e),
            },
            Piece::Bell => SlcanEvent::Reply(SlcanReply::Bell),
            Piece::Error(e) => SlcanEvent::Error(e),
        })
    }

    /// Bytes held: unread input plus the partial line.
    pub fn buffered(&self) -> usize {
        self.split.input.len() + self.split.len
    }
}

impl Iterator for SlcanParser {
    type Item = SlcanEvent;
    fn next(&mut self) -> Option<SlcanEvent> {
        self.next_event()
    }
}

/// Streaming parser of what a host sends (the adapter's side, i.e. `hil-sim`).
///
/// Each item is a command to execute and answer with [`SlcanReply::Ack`] (or
/// [`SlcanReply::TransmitAck`]), or an error to answer with [`SlcanReply::Bell`].
#[derive(Debug, Clone)]
pub struct SlcanCommandParser {
    split: LineSplitter,
}

impl Default for SlcanCommandParser {
    fn default() -> Self {
        Self::new()
    }
}

impl SlcanCommandParser {
    /// An empty parser.
    pub fn new() -> Self {
        Self {
            split: LineSplitter::new(false),
        }
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.split.input.extend(bytes);
    }

    /// The next command or error, or `None` when more bytes are needed.
    pub fn next_command(&mut self) -> Option<Result<SlcanCommand, SlcanError>> {
        Some(match self.split.next_piece()? {
            Piece::Line(n) => SlcanCommand::decode(&self.split.line[..n]),
            Piece::Bell => Err(SlcanError::UnknownCommand(BELL)),
            Piece::Error(e) => Err(e),
        })
    }
}

impl Iterator for SlcanCommandParser {
    type Item = Result<SlcanCommand, SlcanError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_command()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn events(bytes: &[u8]) -> Vec<SlcanEvent> {
        let mut p = SlcanParser::new();
        p.push(bytes);
        p.by_ref().collect()
    }

    #[test]
    fn bitrates() {
        let all = [
            10_000, 20_000, 50_000, 100_000, 125_000, 250_000, 500_000, 800_000, 1_000_000,
        ];
        for (i, bps) in all.into_iter().enumerate() {
            let r = SlcanBitrate::from_bps(bps).unwrap();
            assert_eq!(r.bps(), bps);
            assert_eq!(r.code() as usize, i);
            let line = SlcanCommand::SetBitrate(r).encode();
            assert_eq!(line.as_bytes(), format!("S{i}\r").as_bytes());
        }
        let e = SlcanBitrate::from_bps(83_333).unwrap_err();
        assert_eq!(e, SlcanError::UnsupportedBitrate(83_333));
        assert!(e.to_string().contains("83333"));
        assert_eq!(
            SlcanCommand::decode(b"S9"),
            Err(SlcanError::UnknownBitrateCode('9'))
        );
    }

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

    #[test]
    fn parser_replies() {
        let f = CanFrame::new(0x185, &[1, 2, 3, 4, 5, 6]).unwrap();
        let ev =
            events(b"\r\x07z\rZ\rt1856010203040506\rt18560102030405061234\rF0A\rV1013\rNBEEF\r");
        assert_eq!(
            ev,
            vec![
                SlcanEvent::Reply(SlcanReply::Ack),
                SlcanEvent::Reply(SlcanReply::Bell),
                SlcanEvent::Reply(SlcanReply::TransmitAck),
                SlcanEvent::Reply(SlcanReply::TransmitAckExtended),
                SlcanEvent::Reply(SlcanReply::Frame {
                    frame: f,
                    timestamp_ms: None
                }),
                SlcanEvent::Reply(SlcanReply::Frame {
                    frame: f,
                    timestamp_ms: Some(0x1234)
                }),
                SlcanEvent::Reply(SlcanReply::Status(0x0A)),
                SlcanEvent::Reply(SlcanReply::Version {
                    hardware: 0x10,
                    software: 0x13
                }),
                SlcanEvent::Reply(SlcanReply::SerialNumber(0xBEEF)),
            ]
        );
    }

    #[test]
    fn parser_errors_and_resync() {
        let mut long = vec![b't'; 100];
        long.extend_from_slice(b"\rt0800\r");
        assert_eq!(
            events(&long),
            vec![
                SlcanEvent::Error(SlcanError::LineTooLong),
                SlcanEvent::Reply(SlcanReply::Frame {
                    frame: CanFrame::new(0x80, &[]).unwrap(),
                    timestamp_ms: None
                })
            ]
        );
        assert_eq!(
            events(b"t12\x07\r"),
            vec![
                SlcanEvent::Error(SlcanError::IncompleteLine),
                SlcanEvent::Reply(SlcanReply::Bell),
                SlcanEvent::Reply(SlcanReply::Ack),
            ]
        );
        assert_eq!(
            events(b"?\rF1\r\r\n"),
            vec![
                SlcanEvent::Error(SlcanError::UnknownCommand(b'?')),
                SlcanEvent::Error(SlcanError::TooShort {
                    command: 'F',
                    got: 2
                }),
                SlcanEvent::Reply(SlcanReply::Ack),
            ]
        );
        // A line of exactly MAX_LINE characters is decoded (as an error), not overlong.
        let mut exact = vec![b'F'; MAX_LINE];
        exact.push(b'\r');
        assert_eq!(
            events(&exact),
            vec![SlcanEvent::Error(SlcanError::TrailingCharacters('F'))]
        );
    }

    #[test]
    fn command_parser_streams() {
        let mut p = SlcanCommandParser::new();
        p.push(b"S6\rO");
        assert_eq!(
            p.next_command(),
            Some(Ok(SlcanCommand::SetBitrate(SlcanBitrate::K500)))
        );
        assert_eq!(p.next_command(), None);
        p.push(b"\rZ1\rt7011");
        assert_eq!(p.next_command(), Some(Ok(SlcanCommand::Open)));
        assert_eq!(p.next_command(), Some(Ok(SlcanCommand::Timestamps(true))));
        assert_eq!(p.next_command(), None);
        p.push(b"05\r\x07\r");
        assert_eq!(
            p.next_command(),
            Some(Ok(SlcanCommand::Transmit(
                CanFrame::new(0x701, &[0x05]).unwrap()
            )))
        );
        assert_eq!(
            p.next_command(),
            Some(Err(SlcanError::UnknownCommand(BELL)))
        );
        assert_eq!(p.next_command(), None);
    }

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
