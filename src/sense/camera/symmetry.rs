//! The axis from the image's mirror symmetry.
//!
//! Seen from a camera on its axis, the bent disk is symmetric under the two reflections about
//! the lines through its centre along e(φ) and across it: the cylinder, the outline, the
//! diffuse shading, the specular highlight and the vignetting all are, whatever the lighting's
//! details, as long as the light is near the camera. Only the patches and the clamp, fixed in
//! the material frame, are not. So the axis is the mirror line β that minimises
//!
//!   J(β) = Σₚ [B(p) − B(M_β p)]² + [B(p) − B(−M_β p)]²
//!
//! over the binned image B, over the cells p whose partners are not dark (a patch or the clamp,
//! found by their grey level, dilated by one cell). J has period π/2: it gives the pair of axes,
//! not which one is the bending direction (the caller decides). A coarse scan finds the basin,
//! Gauss–Newton (the bilinear interpolant's gradient) refines it.

use std::f64::consts::FRAC_PI_2;

use super::binning::Binned;

/// A cell taking part in the fit: its position relative to the centre (cells, x right,
/// y up) and its value.
#[derive(Debug, Clone, Copy)]
pub struct Cell {
    x: f64,
    y: f64,
    value: f64,
}

/// The symmetry problem of one frame.
pub struct Symmetry<'a> {
    binned: &'a Binned,
    dark: &'a [bool],
    centre: [f64; 2],
    cells: &'a [Cell],
    max_offset: f64,
}

/// The fitted mirror line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MirrorFit {
    /// Image angle of one of the two axes, in [0, π/2), rad.
    pub beta_rad: f64,
    /// Its standard deviation from the fit, rad.
    pub sigma_rad: f64,
    /// Rms asymmetry residual, grey levels.
    pub rms_grey: f64,
    /// Residuals used.
    pub pairs: usize,
    /// Where the mirror lines cross, relative to the centre, cells (x right, y up).
    pub offset_cells: [f64; 2],
}

/// Collects the cells within `radius` cells of `centre` (cell coordinates) that are not dark.
pub fn collect_cells(
    binned: &Binned,
    dark: &[bool],
    centre: [f64; 2],
    radius: f64,
    out: &mut Vec<Cell>,
) {
    out.clear();
    let r2 = radius * radius;
    let j0 = (centre[1] - radius).floor().max(0.0) as usize;
    let j1 = ((centre[1] + radius).ceil() as usize).min(binned.ny.saturating_sub(1));
    let i0 = (centre[0] - radius).floor().max(0.0) as usize;
    let i1 = ((centre[0] + radius).ceil() as usize).min(binned.nx.saturating_sub(1));
    for j in j0..=j1 {
        for i in i0..=i1 {
            let (x, y) = (i as f64 - centre[0], centre[1] - j as f64);
            if x * x + y * y > r2 || dark[j * binned.nx + i] {
                continue;
            }
            out.push(Cell {
                x,
                y,
                value: f64::from(binned.at(i, j)),
            });
        }
    }
}

impl<'a> Symmetry<'a> {
    /// The problem on `cells` (from [`collect_cells`] with the same centre and mask).
    pub fn new(
        binned: &'a Binned,
        dark: &'a [bool],
        centre: [f64; 2],
        cells: &'a [Cell],
        max_offset: f64,
    ) -> Self {
        Self {
            binned,
            dark,
            centre,
            cells,
            max_offset,
        }
    }

    /// Whether the bilinear neighbourhood of cell coordinates (x, y) is free of dark cells.
    #[inline]
    fn clear(&self, x: f64, y: f64) -> bool {
        let (i, j) = (x as usize, y as usize);
        let nx = self.binned.nx;
        let k = j * nx + i;
        !(self.dark[k] || self.dark[k + 1] || self.dark[k + nx] || self.dark[k + nx + 1])
    }

    /// Partner of relative position (qx, qy) (x right, y up): its value and gradient in the
    /// same axes, or `None` if outside or dark.
    #[inline]
    fn partner(&self, qx: f64, qy: f64) -> Option<(f64, f64, f64)> {
        let (x, y) = (self.centre[0] + qx, self.centre[1] - qy);
        let (v, gx, gy) = self.binned.sample(x, y)?;
        if !self.clear(x, y) {
            return None;
        }
        Some((v, gx, -gy))
    }

    /// Mean squared residual at β over every `stride`-th cell, and the count.
    pub fn cost(&self, beta: f64, stride: usize) -> (f64, usize) {
        let (s2, c2) = (2.0 * beta).sin_cos();
        let mut ss = 0.0;
        let mut n = 0usize;
        for cell in self.cells.iter().step_by(stride.max(1)) {
            let (mx, my) = (cell.x * c2 + cell.y * s2, cell.x * s2 - cell.y * c2);
            for (qx, qy) in [(mx, my), (-mx, -my)] {
                if let Some((v, _, _)) = self.partner(qx, qy) {
                    let r = cell.value - v;
                    ss += r * r;
                    n += 1;
                }
            }
        }
        (if n > 0 { ss / n as f64 } else { f64::INFINITY }, n)
    }

    /// One Gauss–Newton step from (β, o) (o: the mirror lines' crossing relative to the
    /// centre, cells): (new β, new o, rms residual, the β variance factor (JᵀJ)⁻¹ᵦᵦ, count).
    fn step(&self, beta: f64, o: [f64; 2], gate: f64) -> Option<(f64, [f64; 2], f64, f64, usize)> {
        let (s2, c2) = (2.0 * beta).sin_cos();
        let mut jtj = [[0.0; 3]; 3];
        let mut jtr = [0.0; 3];
        let mut ss = 0.0;
        let mut n = 0usize;
        // q = M p + (I − M) o and q' = −M p + (I + M) o.
        let (mo_x, mo_y) = (o[0] * c2 + o[1] * s2, o[0] * s2 - o[1] * c2);
        for cell in self.cells {
            let (mx, my) = (cell.x * c2 + cell.y * s2, cell.x * s2 - cell.y * c2);
            // ∂(M v)/∂β for v = p and v = o.
            let (dpx, dpy) = (
                2.0 * (-cell.x * s2 + cell.y * c2),
                2.0 * (cell.x * c2 + cell.y * s2),
            );
            let (dox, doy) = (
                2.0 * (-o[0] * s2 + o[1] * c2),
                2.0 * (o[0] * c2 + o[1] * s2),
            );
            for sgn in [1.0, -1.0] {
                let qx = sgn * mx + o[0] - sgn * mo_x;
                let qy = sgn * my + o[1] - sgn * mo_y;
                let Some((v, gx, gy)) = self.partner(qx, qy) else {
                    continue;
                };
                let r = cell.value - v;
                if r.abs() > gate {
                    continue;
                }
                // ∂q/∂β = sgn (∂Mp/∂β − ∂Mo/∂β); ∂q/∂o = I − sgn M.
                let (qbx, qby) = (sgn * (dpx - dox), sgn * (dpy - doy));
                let jb = -(gx * qbx + gy * qby);
                let jox = -(gx * (1.0 - sgn * c2) + gy * (-sgn * s2));
                let joy = -(gx * (-sgn * s2) + gy * (1.0 + sgn * c2));
                let row = [jb, jox, joy];
                for i in 0..3 {
                    for j in 0..3 {
                        jtj[i][j] += row[i] * row[j];
                    }
                    jtr[i] -= row[i] * r;
                }
                ss += r * r;
                n += 1;
            }
        }
        let step = super::rim::solve_spd(&jtj, &jtr)?;
        let var_b = super::rim::solve_spd(&jtj, &[1.0, 0.0, 0.0])?[0];
        let rms = if n > 0 {
            (ss / n as f64).sqrt()
        } else {
            f64::INFINITY
        };
        Some((
            beta + step[0],
            [o[0] + step[1], o[1] + step[2]],
            rms,
            var_b,
            n,
        ))
    }

    /// Scans `scan` angles over [0, π/2) on a subsample, then refines the best two basins by
    /// Gauss–Newton (`iterations` steps) and keeps the lower cost.
    pub fn fit(&self, scan: usize, iterations: usize) -> Option<MirrorFit> {
        let scan = scan.max(4);
        let stride = (self.cells.len() / 1500).max(1);
        let costs: Vec<f64> = (0..scan)
            .map(|i| self.cost(FRAC_PI_2 * i as f64 / scan as f64, stride).0)
            .collect();
        // Local minima of the periodic scan, best first.
        let mut minima: Vec<usize> = (0..scan)
            .filter(|&i| {
                let (p, n) = ((i + scan - 1) % scan, (i + 1) % scan);
                costs[i] <= costs[p] && costs[i] <= costs[n]
            })
            .collect();
        minima.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]));
        let mut best: Option<(f64, MirrorFit)> = None;
        for &i in minima.iter().take(2) {
            let mut beta = FRAC_PI_2 * i as f64 / scan as f64;
            let mut o = [0.0; 2];
            let mut gate = f64::INFINITY;
            let mut last = None;
            let max_step = FRAC_PI_2 / scan as f64;
            for it in 0..iterations.max(1) {
                let Some((nb, no, rms, var_b, n)) = self.step(beta, o, gate) else {
                    break;
                };
                if n < 32 {
                    break;
                }
                beta += (nb - beta).clamp(-max_step, max_step);
                o = [
                    no[0].clamp(-self.max_offset, self.max_offset),
                    no[1].clamp(-self.max_offset, self.max_offset),
                ];
                last = Some((rms, var_b, n));
                if it == 0 {
                    gate = 5.0 * rms.max(1.0);
                }
            }
            let Some((rms, var_b, n)) = last else {
                continue;
            };
            let cost = rms;
            // Pairs are counted twice (p→q and q→p): σ² ≈ 2 σ_r² (JᵀJ)⁻¹.
            let sigma = (2.0 * rms * rms * var_b).sqrt();
            let fit = MirrorFit {
                beta_rad: beta.rem_euclid(FRAC_PI_2),
                sigma_rad: sigma,
                rms_grey: rms,
                pairs: n,
                offset_cells: o,
            };
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, fit));
            }
        }
        best.map(|(_, f)| f)
    }
}
