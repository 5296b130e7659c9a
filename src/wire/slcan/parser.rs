//! The streaming parsers: a bounded line splitter shared by the host side
//! ([`SlcanParser`]) and the adapter side ([`SlcanCommandParser`]).

use std::collections::VecDeque;

use super::{BELL, MAX_LINE, SlcanCommand, SlcanError, SlcanReply};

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

/// Every event of `bytes` fed at once (tests).
#[cfg(test)]
pub(super) fn events(bytes: &[u8]) -> Vec<SlcanEvent> {
    let mut p = SlcanParser::new();
    p.push(bytes);
    p.by_ref().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::CanFrame;
    use crate::wire::slcan::SlcanBitrate;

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
}
