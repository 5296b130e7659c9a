//! YUV4MPEG2 (`.y4m`) video, the container every camera reaches through ffmpeg or GStreamer
//! (SPEC §12 "Video"), through the `y4m` crate: a reader of the luma plane (mono, 4:2:0,
//! 4:2:2, 4:4:4; 10- and 12-bit samples are reduced to 8 bits) and a writer of grey frames.
//!
//! Generic over `std::io::Read` / `Write`: the caller opens the file, the FIFO or stdin. A
//! stream that ends inside a frame is an error naming the frame, never a silent end.

use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use super::frame::GreyFrame;

/// Largest frame the reader accepts (all planes), bytes: 256 MiB (an 8K 4:4:4 16-bit frame
/// is 199 MB).
pub const MAX_FRAME_BYTES: usize = 256 * 1024 * 1024;

/// A video stream that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VideoError {
    /// No bytes at all.
    #[error(
        "empty input: expected a YUV4MPEG2 stream (e.g. `ffmpeg -i in.mp4 -f yuv4mpegpipe -pix_fmt gray -`)"
    )]
    Empty,
    /// The stream header is not YUV4MPEG2 or cannot be parsed.
    #[error("not a YUV4MPEG2 stream: {detail} (expected a header `YUV4MPEG2 W.. H.. F..:.. C..`)")]
    Header {
        /// What is wrong.
        detail: String,
    },
    /// A colour space the reader does not take.
    #[error(
        "unsupported colour space in the YUV4MPEG2 header (`{found}`): use mono, 420, 422 or 444 \
         (e.g. `-pix_fmt gray`)"
    )]
    Colorspace {
        /// The header's `C` parameter as found.
        found: String,
    },
    /// The header's frame rate is zero or malformed.
    #[error("YUV4MPEG2 header: frame rate F{num}:{den} is not a positive rate")]
    FrameRate {
        /// Numerator.
        num: usize,
        /// Denominator.
        den: usize,
    },
    /// A frame larger than [`MAX_FRAME_BYTES`].
    #[error(
        "YUV4MPEG2 header: a {width} × {height} frame is larger than the {MAX_FRAME_BYTES}-byte limit"
    )]
    TooLarge {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
    },
    /// A frame header that is not `FRAME`.
    #[error("frame {frame}: malformed frame header (expected `FRAME`)")]
    FrameHeader {
        /// Frame index (0-based).
        frame: u64,
    },
    /// The stream ends inside a frame.
    #[error(
        "frame {frame}: the stream ends inside the frame ({bytes} of {expected} bytes after its \
         header): truncated input"
    )]
    Truncated {
        /// Frame index (0-based).
        frame: u64,
        /// Bytes of that frame that were there (header included).
        bytes: u64,
        /// Bytes a frame's data has.
        expected: usize,
    },
    /// A read or write failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// Counts the bytes the decoder consumed, to tell a clean end from a truncated frame.
struct Counting<R> {
    inner: R,
    count: Arc<AtomicU64>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

/// Reads the luma plane of each frame of a YUV4MPEG2 stream.
pub struct Y4mReader<R: Read> {
    decoder: y4m::Decoder<Counting<std::io::Chain<std::io::Cursor<Vec<u8>>, R>>>,
    count: Arc<AtomicU64>,
    consumed: u64,
    frames: u64,
    width: usize,
    height: usize,
    fps_num: usize,
    fps_den: usize,
    bit_depth: usize,
    frame_bytes: usize,
    luma: Vec<u8>,
}

/// The longest stream header read, bytes (the `y4m` crate's limit).
const MAX_HEADER_BYTES: usize = 1024;

/// The colour spaces read (the `C` parameter; absent means 420).
const COLORSPACES: [&str; 14] = [
    "mono", "mono12", "420", "420p10", "420p12", "420jpeg", "420paldv", "420mpeg2", "422",
    "422p10", "422p12", "444", "444p10", "444p12",
];

/// The stream header's first line, read a byte at a time (so nothing after it is consumed).
fn read_header_line<R: Read>(reader: &mut R) -> Result<Vec<u8>, VideoError> {
    let mut header = Vec::new();
    let mut byte = [0u8];
    while header.len() < MAX_HEADER_BYTES {
        match reader.read(&mut byte) {
            Ok(0) => break,
            Ok(_) => {
                header.push(byte[0]);
                if byte[0] == b'\n' {
                    break;
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(VideoError::Io(e)),
        }
    }
    Ok(header)
}

impl<R: Read> Y4mReader<R> {
    /// Reads the stream header. Wrap a file or stdin in a `BufReader`: headers are read a
    /// byte at a time.
    pub fn new(mut reader: R) -> Result<Self, VideoError> {
        let header = read_header_line(&mut reader)?;
        if header.is_empty() {
            return Err(VideoError::Empty);
        }
        if !header.starts_with(b"YUV4MPEG2 ") {
            let shown: String = String::from_utf8_lossy(&header[..header.len().min(16)])
                .chars()
                .map(|c| if c.is_control() { '.' } else { c })
                .collect();
            return Err(VideoError::Header {
                detail: format!("it starts with {shown:?}"),
            });
        }
        if header.last() != Some(&b'\n') {
            return Err(VideoError::Header {
                detail: format!(
                    "the header line does not end (the stream ends inside it, or it is longer \
                     than {MAX_HEADER_BYTES} bytes)"
                ),
            });
        }
        let text = String::from_utf8_lossy(&header[10..header.len() - 1]).into_owned();
        let param = |tag: char| {
            text.split(' ')
                .find_map(|p| p.strip_prefix(tag))
                .map(str::to_owned)
        };
        let colorspace = param('C').unwrap_or_else(|| "420".to_owned());
        if !COLORSPACES.contains(&colorspace.as_str()) {
            return Err(VideoError::Colorspace { found: colorspace });
        }
        let count = Arc::new(AtomicU64::new(0));
        let counting = Counting {
            inner: std::io::Cursor::new(header).chain(reader),
            count: count.clone(),
        };
        let limits = y4m::Limits {
            bytes: MAX_FRAME_BYTES,
        };
        let decoder = match y4m::Decoder::new_with_limits(counting, limits) {
            Ok(d) => d,
            Err(y4m::Error::OutOfMemory) => {
                let dim = |tag| param(tag).and_then(|v| v.parse().ok()).unwrap_or(0);
                return Err(VideoError::TooLarge {
                    width: dim('W'),
                    height: dim('H'),
                });
            }
            Err(y4m::Error::IoError(e)) => return Err(VideoError::Io(e)),
            Err(e) => {
                return Err(VideoError::Header {
                    detail: format!("{e} in `YUV4MPEG2 {text}`"),
                });
            }
        };
        let rate = decoder.get_framerate();
        if rate.num == 0 || rate.den == 0 {
            return Err(VideoError::FrameRate {
                num: rate.num,
                den: rate.den,
            });
        }
        let (width, height) = (decoder.get_width(), decoder.get_height());
        let bit_depth = decoder.get_bit_depth();
        let bytes = decoder.get_bytes_per_sample();
        let luma_bytes = width * height * bytes;
        let chroma = match colorspace.as_str() {
            "mono" | "mono12" => 0,
            c if c.starts_with("420") => 2 * width.div_ceil(2) * height.div_ceil(2) * bytes,
            c if c.starts_with("422") => 2 * width.div_ceil(2) * height * bytes,
            _ => 2 * luma_bytes,
        };
        let consumed = count.load(Ordering::Relaxed);
        Ok(Self {
            decoder,
            count,
            consumed,
            frames: 0,
            width,
            height,
            fps_num: rate.num,
            fps_den: rate.den,
            bit_depth,
            frame_bytes: luma_bytes + chroma,
            luma: vec![0; width * height],
        })
    }

    /// Frame width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The stream's frame rate, frames per second (`F` of the header).
    pub fn fps(&self) -> f64 {
        self.fps_num as f64 / self.fps_den as f64
    }

    /// The frame rate as the header gives it, (numerator, denominator).
    pub fn fps_ratio(&self) -> (usize, usize) {
        (self.fps_num, self.fps_den)
    }

    /// Frames read so far.
    pub fn frames_read(&self) -> u64 {
        self.frames
    }

    /// Bytes of one frame's planes (its `FRAME` header not counted).
    pub fn frame_bytes(&self) -> usize {
        self.frame_bytes
    }

    /// Bytes consumed so far (stream header and whole frames).
    pub fn bytes_read(&self) -> u64 {
        self.consumed
    }

    /// The next frame's luma plane (8 bits), or `None` at the clean end of the stream.
    pub fn next_frame(&mut self) -> Result<Option<GreyFrame<'_>>, VideoError> {
        let frame_index = self.frames;
        match self.decoder.read_frame() {
            Ok(frame) => {
                let y = frame.get_y_plane();
                if self.bit_depth <= 8 {
                    self.luma.copy_from_slice(&y[..self.width * self.height]);
                } else {
                    let shift = self.bit_depth - 8;
                    for (dst, src) in self.luma.iter_mut().zip(y.chunks_exact(2)) {
                        let v = u16::from_le_bytes([src[0], src[1]]) >> shift;
                        *dst = v.min(255) as u8;
                    }
                }
            }
            Err(y4m::Error::EOF) => {
                let now = self.count.load(Ordering::Relaxed);
                return if now == self.consumed {
                    Ok(None)
                } else {
                    Err(VideoError::Truncated {
                        frame: frame_index,
                        bytes: now - self.consumed,
                        expected: self.frame_bytes,
                    })
                };
            }
            Err(y4m::Error::IoError(e)) => return Err(VideoError::Io(e)),
            Err(_) => return Err(VideoError::FrameHeader { frame: frame_index }),
        }
        self.consumed = self.count.load(Ordering::Relaxed);
        self.frames += 1;
        GreyFrame::new(&self.luma, self.width, self.height, self.width)
            .map(Some)
            .map_err(|e| VideoError::Header {
                detail: e.to_string(),
            })
    }
}

/// Writes grey frames as a YUV4MPEG2 stream (`C mono`).
pub struct Y4mWriter<W: Write> {
    encoder: y4m::Encoder<W>,
    width: usize,
    height: usize,
    packed: Vec<u8>,
}

impl<W: Write> Y4mWriter<W> {
    /// Writes the header of a `width × height` mono stream at `fps_num/fps_den` frames per
    /// second.
    pub fn new(
        writer: W,
        width: usize,
        height: usize,
        fps_num: usize,
        fps_den: usize,
    ) -> Result<Self, VideoError> {
        if width == 0 || height == 0 {
            return Err(VideoError::Header {
                detail: format!("cannot write an empty {width} × {height} frame"),
            });
        }
        if fps_num == 0 || fps_den == 0 {
            return Err(VideoError::FrameRate {
                num: fps_num,
                den: fps_den,
            });
        }
        let encoder = y4m::encode(width, height, y4m::Ratio::new(fps_num, fps_den))
            .with_colorspace(y4m::Colorspace::Cmono)
            .write_header(writer)
            .map_err(|e| match e {
                y4m::Error::IoError(e) => VideoError::Io(e),
                other => VideoError::Header {
                    detail: other.to_string(),
                },
            })?;
        Ok(Self {
            encoder,
            width,
            height,
            packed: Vec::new(),
        })
    }

    /// Appends one frame (its size must be the stream's).
    pub fn write(&mut self, frame: &GreyFrame<'_>) -> Result<(), VideoError> {
        if frame.width() != self.width || frame.height() != self.height {
            return Err(VideoError::Header {
                detail: format!(
                    "a {} × {} frame in a {} × {} stream",
                    frame.width(),
                    frame.height(),
                    self.width,
                    self.height
                ),
            });
        }
        self.packed.clear();
        for v in 0..self.height {
            self.packed.extend_from_slice(frame.row(v));
        }
        let f = y4m::Frame::new([&self.packed, &[], &[]], None);
        self.encoder.write_frame(&f).map_err(|e| match e {
            y4m::Error::IoError(e) => VideoError::Io(e),
            other => VideoError::Header {
                detail: other.to_string(),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stream(frames: usize) -> Vec<u8> {
        let mut out = Vec::new();
        let mut w = Y4mWriter::new(&mut out, 4, 3, 30, 1).unwrap();
        for n in 0..frames {
            let data: Vec<u8> = (0..12).map(|i| (i + 10 * n) as u8).collect();
            w.write(&GreyFrame::new(&data, 4, 3, 4).unwrap()).unwrap();
        }
        drop(w);
        out
    }

    #[test]
    fn round_trip_and_clean_end() {
        let bytes = stream(3);
        let mut r = Y4mReader::new(bytes.as_slice()).unwrap();
        assert_eq!((r.width(), r.height(), r.fps()), (4, 3, 30.0));
        for n in 0..3u8 {
            let f = r.next_frame().unwrap().unwrap();
            assert_eq!(f.at(1, 2), 9 + 10 * n);
        }
        assert!(r.next_frame().unwrap().is_none());
        assert_eq!(r.frames_read(), 3);
    }

    #[test]
    fn truncated_and_malformed_streams_are_errors() {
        let bytes = stream(2);
        let cut = &bytes[..bytes.len() - 5];
        let mut r = Y4mReader::new(cut).unwrap();
        assert!(r.next_frame().unwrap().is_some());
        let e = r.next_frame().unwrap_err();
        assert!(matches!(e, VideoError::Truncated { frame: 1, .. }), "{e}");
        // Cut inside the second frame's header.
        let header_end = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
        let frame_len = 6 + 12;
        let cut = &bytes[..header_end + frame_len + 3];
        let mut r = Y4mReader::new(cut).unwrap();
        r.next_frame().unwrap();
        assert!(matches!(r.next_frame(), Err(VideoError::Truncated { .. })));
        // Garbage instead of FRAME.
        let mut bad = bytes[..header_end].to_vec();
        bad.extend_from_slice(b"FRAMX\n");
        bad.extend_from_slice(&[0; 12]);
        let mut r = Y4mReader::new(bad.as_slice()).unwrap();
        assert!(matches!(
            r.next_frame(),
            Err(VideoError::FrameHeader { frame: 0 })
        ));
        assert!(matches!(Y4mReader::new(&b""[..]), Err(VideoError::Empty)));
        assert!(matches!(
            Y4mReader::new(&b"P5\n4 3\n255\n"[..]),
            Err(VideoError::Header { .. })
        ));
        assert!(matches!(
            Y4mReader::new(&b"YUV4MPEG2 W4 H3 F0:1 Cmono\n"[..]),
            Err(VideoError::FrameRate { .. })
        ));
        assert!(matches!(
            Y4mReader::new(&b"YUV4MPEG2 W4 H3 F30:1 C411\n"[..]),
            Err(VideoError::Colorspace { .. })
        ));
    }

    #[test]
    fn luma_of_420_and_high_bit_depth() {
        // 4:2:0 4×2: 8 luma bytes then 2 + 2 chroma.
        let mut s = b"YUV4MPEG2 W4 H2 F25:1 C420jpeg\nFRAME\n".to_vec();
        s.extend_from_slice(&[1, 2, 3, 4, 5, 6, 7, 8, 100, 100, 200, 200]);
        let mut r = Y4mReader::new(s.as_slice()).unwrap();
        let f = r.next_frame().unwrap().unwrap();
        assert_eq!((f.at(0, 0), f.at(3, 1)), (1, 8));
        assert!(r.next_frame().unwrap().is_none());
        // mono12: 16-bit little-endian samples, reduced to 8 bits.
        let mut s = b"YUV4MPEG2 W2 H1 F25:1 Cmono12\nFRAME\n".to_vec();
        s.extend_from_slice(&4095u16.to_le_bytes());
        s.extend_from_slice(&2048u16.to_le_bytes());
        let mut r = Y4mReader::new(s.as_slice()).unwrap();
        let f = r.next_frame().unwrap().unwrap();
        assert_eq!((f.at(0, 0), f.at(1, 0)), (255, 128));
    }
}
