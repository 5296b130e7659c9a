//! One grey frame: a borrowed luma plane with its size and row stride.

/// A frame that does not describe a readable buffer, or does not match the camera.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// A zero width or height.
    #[error("frame: empty ({width} × {height} pixels)")]
    Empty {
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
    },
    /// Rows shorter than the width.
    #[error("frame: stride {stride} is below the width {width}")]
    Stride {
        /// Row stride, bytes.
        stride: usize,
        /// Width, pixels.
        width: usize,
    },
    /// The buffer cannot hold the frame.
    #[error("frame: {len} bytes cannot hold {height} rows of stride {stride} (need {need})")]
    Short {
        /// Buffer length, bytes.
        len: usize,
        /// Rows.
        height: usize,
        /// Row stride.
        stride: usize,
        /// Bytes needed.
        need: usize,
    },
    /// The frame's size is not the camera's.
    #[error(
        "frame: {width} × {height} pixels, but the camera ([camera] width_px × height_px) is \
         {camera_width} × {camera_height}"
    )]
    SizeMismatch {
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
        /// The camera's width.
        camera_width: u32,
        /// The camera's height.
        camera_height: u32,
    },
}

/// An 8-bit grey (luma) frame, row-major: pixel (u, v) is `data[v * stride + u]`.
#[derive(Debug, Clone, Copy)]
pub struct GreyFrame<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> GreyFrame<'a> {
    /// Checks that `data` holds `height` rows of `stride ≥ width` bytes (the last row may
    /// be just `width` long).
    pub fn new(
        data: &'a [u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, FrameError> {
        if width == 0 || height == 0 {
            return Err(FrameError::Empty { width, height });
        }
        if stride < width {
            return Err(FrameError::Stride { stride, width });
        }
        let need = stride
            .checked_mul(height - 1)
            .and_then(|n| n.checked_add(width))
            .unwrap_or(usize::MAX);
        if data.len() < need {
            return Err(FrameError::Short {
                len: data.len(),
                height,
                stride,
                need,
            });
        }
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row stride, bytes.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Row `v` (`width` bytes). Panics if `v ≥ height`.
    pub fn row(&self, v: usize) -> &'a [u8] {
        &self.data[v * self.stride..v * self.stride + self.width]
    }

    /// Pixel (u, v). Panics outside the frame.
    pub fn at(&self, u: usize, v: usize) -> u8 {
        self.data[v * self.stride + u]
    }

    /// Bilinear interpolation at (u, v) (pixel centres at integers); `None` unless
    /// 0 ≤ u ≤ width − 1 and 0 ≤ v ≤ height − 1.
    pub fn bilinear(&self, u: f64, v: f64) -> Option<f64> {
        if !(u >= 0.0 && v >= 0.0) {
            return None;
        }
        let (w1, h1) = ((self.width - 1) as f64, (self.height - 1) as f64);
        if u > w1 || v > h1 {
            return None;
        }
        let (i, j) = (
            (u as usize).min(self.width.saturating_sub(2)),
            (v as usize).min(self.height.saturating_sub(2)),
        );
        let (fu, fv) = (u - i as f64, v - j as f64);
        let at = |i: usize, j: usize| f64::from(self.data[j * self.stride + i]);
        if self.width == 1 || self.height == 1 {
            return Some(at(u.round() as usize, v.round() as usize));
        }
        let top = at(i, j) * (1.0 - fu) + at(i + 1, j) * fu;
        let bottom = at(i, j + 1) * (1.0 - fu) + at(i + 1, j + 1) * fu;
        Some(top * (1.0 - fv) + bottom * fv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_the_buffer() {
        let buf = vec![0u8; 10 * 3 + 8];
        assert!(GreyFrame::new(&buf, 8, 4, 10).is_ok());
        assert!(matches!(
            GreyFrame::new(&buf, 8, 5, 10),
            Err(FrameError::Short { need: 48, .. })
        ));
        assert!(matches!(
            GreyFrame::new(&buf, 11, 2, 10),
            Err(FrameError::Stride { .. })
        ));
        assert!(matches!(
            GreyFrame::new(&buf, 0, 2, 10),
            Err(FrameError::Empty { .. })
        ));
        assert!(GreyFrame::new(&buf, usize::MAX, 3, usize::MAX).is_err());
    }

    #[test]
    fn bilinear_interpolates_and_refuses_outside() {
        let buf = [0u8, 10, 20, 30];
        let f = GreyFrame::new(&buf, 2, 2, 2).unwrap();
        assert_eq!(f.bilinear(0.5, 0.5), Some(15.0));
        assert_eq!(f.bilinear(1.0, 1.0), Some(30.0));
        assert_eq!(f.bilinear(1.01, 0.0), None);
        assert_eq!(f.bilinear(f64::NAN, 0.0), None);
    }
}
