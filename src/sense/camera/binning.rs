//! The frame averaged over b × b cells in a region of interest around the disk: the smooth
//! shading keeps all its information at the cell scale, and every later step reads a few
//! thousand cells instead of a few hundred thousand pixels.

use super::frame::GreyFrame;

/// Pixels at or above this grey level count as saturated.
pub const SATURATED_GREY: u8 = 254;

/// A binned region of a frame. Cell (i, j) averages the pixels `u0 + i·b .. u0 + (i+1)·b`,
/// `v0 + j·b .. v0 + (j+1)·b`; its centre is at pixel `(u0 + i·b + (b−1)/2, v0 + ...)`.
#[derive(Debug, Clone, Default)]
pub struct Binned {
    /// The bin factor b.
    pub factor: usize,
    /// The region's first pixel (u0, v0).
    pub origin: [usize; 2],
    /// Cells across.
    pub nx: usize,
    /// Cells down.
    pub ny: usize,
    /// Cell means, row-major.
    pub values: Vec<f32>,
    /// Pixels of the region at or above [`SATURATED_GREY`].
    pub saturated: usize,
    /// Pixels in the region.
    pub pixels: usize,
    pub(crate) acc: Vec<u32>,
}

impl Binned {
    /// Bins the region `[u0, u1) × [v0, v1)` of `frame` (clipped to whole cells) by `factor`.
    pub fn compute(&mut self, frame: &GreyFrame<'_>, region: [usize; 4], factor: usize) {
        let [u0, v0, u1, v1] = region;
        let b = factor.max(1);
        self.factor = b;
        self.origin = [u0, v0];
        self.nx = u1.saturating_sub(u0) / b;
        self.ny = v1.saturating_sub(v0) / b;
        self.values.clear();
        self.values.resize(self.nx * self.ny, 0.0);
        let width = self.nx * b;
        self.acc.clear();
        self.acc.resize(width, 0);
        let mut saturated = 0u32;
        self.pixels = self.nx * self.ny * b * b;
        let inv = 1.0 / (b * b) as f32;
        for j in 0..self.ny {
            // Column sums over the cell's rows (vectorises), then b-wide sums.
            self.acc.iter_mut().for_each(|a| *a = 0);
            for dv in 0..b {
                let row = &frame.row(v0 + j * b + dv)[u0..u0 + width];
                for (a, &p) in self.acc.iter_mut().zip(row) {
                    *a += u32::from(p);
                    saturated += u32::from(p >= SATURATED_GREY);
                }
            }
            for (dst, chunk) in self.values[j * self.nx..(j + 1) * self.nx]
                .iter_mut()
                .zip(self.acc.chunks_exact(b))
            {
                *dst = chunk.iter().sum::<u32>() as f32 * inv;
            }
        }
        self.saturated = saturated as usize;
    }

    /// Cell (i, j)'s mean. Panics outside the grid.
    pub fn at(&self, i: usize, j: usize) -> f32 {
        self.values[j * self.nx + i]
    }

    /// Continuous cell coordinates of pixel position (u, v).
    pub fn cell_of(&self, u: f64, v: f64) -> [f64; 2] {
        let b = self.factor as f64;
        let half = (b - 1.0) / 2.0;
        [
            (u - self.origin[0] as f64 - half) / b,
            (v - self.origin[1] as f64 - half) / b,
        ]
    }

    /// Bilinear interpolation at cell coordinates (x, y) with its gradient (∂/∂x, ∂/∂y);
    /// `None` outside the grid's cell centres.
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> Option<(f64, f64, f64)> {
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let (i, j) = (x as usize, y as usize);
        if i + 1 >= self.nx || j + 1 >= self.ny {
            return None;
        }
        let (fx, fy) = (x - i as f64, y - j as f64);
        let k = j * self.nx + i;
        let b00 = f64::from(self.values[k]);
        let b10 = f64::from(self.values[k + 1]);
        let b01 = f64::from(self.values[k + self.nx]);
        let b11 = f64::from(self.values[k + self.nx + 1]);
        let top = b00 + (b10 - b00) * fx;
        let bottom = b01 + (b11 - b01) * fx;
        let value = top + (bottom - top) * fy;
        let gx = (b10 - b00) * (1.0 - fy) + (b11 - b01) * fy;
        let gy = bottom - top;
        Some((value, gx, gy))
    }

    /// Bilinear value at cell coordinates (x, y), `None` outside.
    #[inline]
    pub fn value(&self, x: f64, y: f64) -> Option<f64> {
        self.sample(x, y).map(|s| s.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_average_whole_cells_and_interpolate() {
        let (w, h) = (10usize, 6usize);
        let data: Vec<u8> = (0..w * h).map(|i| ((i % w) * 10) as u8).collect();
        let f = GreyFrame::new(&data, w, h, w).unwrap();
        let mut b = Binned::default();
        b.compute(&f, [1, 0, 10, 6], 2);
        assert_eq!((b.nx, b.ny), (4, 3));
        // Cell 0 covers u = 1, 2: mean 15.
        assert_eq!(b.at(0, 0), 15.0);
        assert_eq!(b.cell_of(1.5, 0.5), [0.0, 0.0]);
        let (v, gx, gy) = b.sample(0.5, 0.5).unwrap();
        assert!((v - 25.0).abs() < 1e-9 && (gx - 20.0).abs() < 1e-9 && gy.abs() < 1e-9);
        assert!(b.sample(3.0, 0.0).is_none());
    }
}
