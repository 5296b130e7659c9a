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
//!
//! Files: `bitrate` (the `Sn` table), `line` (the fixed line buffer and hex fields),
//! `command` (host → adapter), `reply` (adapter → host), `parser` (the streaming parsers).

mod bitrate;
mod command;
mod line;
mod parser;
mod reply;

pub use bitrate::SlcanBitrate;
pub use command::SlcanCommand;
pub use line::SlcanLine;
pub use parser::{SlcanCommandParser, SlcanEvent, SlcanParser};
pub use reply::SlcanReply;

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
