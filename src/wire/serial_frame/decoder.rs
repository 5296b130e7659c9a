//! The streaming decoder: push any chunks, pop frames or typed errors, resynchronise.

use super::{SOF, SerialFrame, SerialFrameError, decode_frame};

/// Counters of a [`SerialFrameDecoder`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecoderStats {
    /// Valid frames decoded.
    pub frames: u64,
    /// Rejected frame candidates (each reported as an error).
    pub bad_frames: u64,
    /// Bytes skipped while looking for SOF.
    pub skipped_bytes: u64,
}

/// Streaming decoder: push any chunks, pop frames or typed errors. Never panics; feeding
/// byte by byte gives the same results as feeding everything at once.
#[derive(Debug, Clone, Default)]
pub struct SerialFrameDecoder {
    buf: Vec<u8>,
    start: usize,
    stats: DecoderStats,
}

impl SerialFrameDecoder {
    /// An empty decoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start >= self.buf.len() / 2 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next frame or error; `None` when more bytes are needed.
    pub fn next_frame(&mut self) -> Option<Result<SerialFrame, SerialFrameError>> {
        let pending = &self.buf[self.start..];
        let skip = pending
            .iter()
            .position(|&b| b == SOF)
            .unwrap_or(pending.len());
        self.start += skip;
        self.stats.skipped_bytes += skip as u64;
        if self.start == self.buf.len() {
            return None;
        }
        match decode_frame(&self.buf[self.start..]) {
            Ok((frame, used)) => {
                self.start += used;
                self.stats.frames += 1;
                Some(Ok(frame))
            }
            Err(SerialFrameError::Truncated { .. }) => None,
            Err(e) => {
                self.start += 1;
                self.stats.bad_frames += 1;
                Some(Err(e))
            }
        }
    }

    /// Call after an inter-frame gap on the line: an incomplete candidate held at the
    /// front is dropped (its SOF byte only; scanning resumes after it) and reported as
    /// [`SerialFrameError::Truncated`]. Call [`next_frame`](Self::next_frame) again
    /// afterwards: bytes after the dropped SOF may hold a complete frame.
    pub fn on_idle(&mut self) -> Option<SerialFrameError> {
        if self.start >= self.buf.len() {
            return None;
        }
        match decode_frame(&self.buf[self.start..]) {
            Err(e @ SerialFrameError::Truncated { .. }) => {
                self.start += 1;
                self.stats.bad_frames += 1;
                Some(e)
            }
            _ => None,
        }
    }

    /// Bytes held and not yet consumed.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.start
    }

    /// Counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }
}

impl Iterator for SerialFrameDecoder {
    type Item = Result<SerialFrame, SerialFrameError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::serial_frame::SerialMessage;
    use crate::wire::serial_frame::test_set as set;

    #[test]
    fn stream_resyncs_after_garbage_and_corruption() {
        let mut d = SerialFrameDecoder::new();
        let mut corrupt = set(1).encode().as_bytes().to_vec();
        corrupt[9] ^= 0x01;
        d.push(&[0x00, 0xA5, 0xA5, 0x13]);
        d.push(&corrupt);
        d.push(set(2).encode().as_bytes());
        let out: Vec<_> = d.by_ref().collect();
        assert_eq!(out.last(), Some(&Ok(set(2))));
        assert!(out[..out.len() - 1].iter().all(Result::is_err));
        let s = d.stats();
        assert_eq!(s.frames, 1);
        assert!(s.bad_frames >= 3);
        assert_eq!(d.buffered(), 0);
    }

    #[test]
    fn stray_sof_before_idle_is_dropped() {
        let mut d = SerialFrameDecoder::new();
        // A stray SOF + plausible start of a SET header, then a short ZERO frame (11 bytes in
        // all): the decoder waits for the 14 bytes of a SET until told the line went idle.
        let zero = SerialFrame {
            seq: 3,
            message: SerialMessage::Zero,
        };
        d.push(&[0xA5, 0x01, 0x01]);
        d.push(zero.encode().as_bytes());
        assert_eq!(d.next_frame(), None);
        assert!(matches!(
            d.on_idle(),
            Some(SerialFrameError::Truncated { .. })
        ));
        let out: Vec<_> = d.by_ref().collect();
        assert_eq!(out, vec![Ok(zero)]);
        assert_eq!(d.on_idle(), None);
    }
}
