//! One encoded line in a fixed buffer, and the hex fields of a frame line (both directions).

use std::fmt;

use super::SlcanError;
use crate::wire::canopen::CanFrame;

/// One encoded SLCAN line (or a lone BEL), in a fixed buffer.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct SlcanLine {
    buf: [u8; 32],
    len: u8,
}

impl SlcanLine {
    pub(super) fn new() -> Self {
        Self {
            buf: [0; 32],
            len: 0,
        }
    }

    pub(super) fn push(&mut self, b: u8) {
        // Every encoder writes at most 26 bytes; the guard only keeps this total.
        if let Some(slot) = self.buf.get_mut(self.len as usize) {
            *slot = b;
            self.len += 1;
        }
    }

    pub(super) fn push_hex(&mut self, value: u32, digits: u32) {
        for i in (0..digits).rev() {
            let nibble = ((value >> (4 * i)) & 0xF) as usize;
            self.push(b"0123456789ABCDEF"[nibble]);
        }
    }

    pub(super) fn push_frame(&mut self, letter: u8, frame: &CanFrame) {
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
fn hex_value(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'A'..=b'F' => Some(b - b'A' + 10),
        b'a'..=b'f' => Some(b - b'a' + 10),
        _ => None,
    }
}

/// Parses `digits` hex characters of `line` starting at `start` (bounds already checked).
pub(super) fn parse_hex(line: &[u8], start: usize, digits: usize) -> Result<u32, SlcanError> {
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
pub(super) fn decode_frame_line(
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
