//! The pair of axes from the image's mirror symmetry.
//!
//! Seen from a camera on its axis and lit from near it, the bent disk is symmetric under the
//! reflections about the two lines through its centre along e(φ) and across it: the cylinder,
//! the diffuse shading, the specular highlight and the vignetting all are, whatever the
//! surface's reflectance. The patches and the clamp, fixed in the material frame, are not:
//! they are masked (dark cells, dilated).
//!
//! The binned image is sampled once on rings about the disk's centre. On each ring the grey
//! level is modelled as a function of the image angle ψ with the two mirror symmetries about
//! β, `a₀ + Σₘ aₘ cos 2m(ψ − β)` (m = 1..[`HARMONICS`]), plus free first and third
//! harmonics that absorb what a light not exactly at the camera adds (a shifted highlight).
//! For a given β the model is linear in the coefficients: the least-squares cost of each ring
//! follows from its Gram matrix in the β-free basis (cos 2mψ, sin 2mψ, ...), built once.
//! So β is scanned and refined (successive parabolas) at the cost of small matrix algebra,
//! and its standard deviation comes from the cost's curvature. The cost has period π/2: the
//! symmetry gives the pair of axes, not which one is the bending direction.

use std::f64::consts::{FRAC_PI_2, TAU};

use super::binning::Binned;

/// Even harmonics of the symmetric model (cos 2mψ, m = 1..HARMONICS).
pub const HARMONICS: usize = 8;
/// The β-free basis: 1, (cos 2mψ, sin 2mψ) for each m, cos ψ, sin ψ, cos 3ψ, sin 3ψ.
const FULL: usize = 1 + 2 * HARMONICS + 4;
/// The symmetric model's coefficients: a₀, aₘ, and the four nuisance terms.
const REDUCED: usize = 1 + HARMONICS + 4;

/// One ring's sufficient statistics.
#[derive(Debug, Clone)]
struct Ring {
    gram: [[f64; FULL]; FULL],
    proj: [f64; FULL],
    yy: f64,
    samples: usize,
    /// Even harmonics this ring resolves (its circumference over 8 cells, at most
    /// [`HARMONICS`]); the higher ones are left out of its model.
    harmonics: usize,
}

/// The fitted pair of axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MirrorFit {
    /// Image angle of one of the two axes, in [0, π/2), rad.
    pub beta_rad: f64,
    /// Its standard deviation from the cost's curvature, rad.
    pub sigma_rad: f64,
    /// Rms model residual, grey levels.
    pub rms_grey: f64,
    /// Samples used.
    pub samples: usize,
    /// How much the symmetric model explains beyond a structureless ring: the cost at the
    /// worst β over the cost at the best, minus one (≈ 0: no anisotropy to measure).
    pub contrast: f64,
}

/// The rings of one frame.
#[derive(Debug, Clone, Default)]
pub struct RingModel {
    rings: Vec<Ring>,
}

/// The β-free basis at ψ (harmonics by the angle-addition recurrence: one `sin_cos`).
#[inline]
fn basis(psi: f64) -> [f64; FULL] {
    let mut f = [0.0; FULL];
    f[0] = 1.0;
    let (s1, c1) = psi.sin_cos();
    let (s2, c2) = (2.0 * s1 * c1, c1 * c1 - s1 * s1);
    let (mut s, mut c) = (s2, c2);
    for m in 1..=HARMONICS {
        f[2 * m - 1] = c;
        f[2 * m] = s;
        (s, c) = (s * c2 + c * s2, c * c2 - s * s2);
    }
    let (s3, c3) = (s2 * c1 + c2 * s1, c2 * c1 - s2 * s1);
    f[FULL - 4] = c1;
    f[FULL - 3] = s1;
    f[FULL - 2] = c3;
    f[FULL - 1] = s3;
    f
}

impl RingModel {
    /// Samples `binned` on rings about `centre` (cell coordinates) from `r_in` to `r_out`
    /// cells, one ring per cell of radius and one sample per cell of arc; a sample whose
    /// bilinear neighbourhood touches a `dark` cell is left out, and so is a ring with less
    /// than half of its samples.
    pub fn sample(
        &mut self,
        binned: &Binned,
        dark: &[bool],
        centre: [f64; 2],
        r_in: f64,
        r_out: f64,
    ) {
        self.rings.clear();
        let nx = binned.nx;
        let mut r = r_in.max(1.0);
        while r <= r_out {
            let n = ((TAU * r).round() as usize).max(16);
            let mut ring = Ring {
                gram: [[0.0; FULL]; FULL],
                proj: [0.0; FULL],
                yy: 0.0,
                samples: 0,
                harmonics: ((TAU * r / 8.0) as usize).clamp(1, HARMONICS),
            };
            let step = TAU / n as f64;
            let start = 0.5 * (r as usize % 2) as f64 * step;
            for i in 0..n {
                let psi = start + step * i as f64;
                let f = basis(psi);
                // f[FULL − 4], f[FULL − 3] are cos ψ, sin ψ.
                let (x, y) = (centre[0] + r * f[FULL - 4], centre[1] - r * f[FULL - 3]);
                let Some(v) = binned.value(x, y) else {
                    continue;
                };
                let k = y as usize * nx + x as usize;
                if dark[k] || dark[k + 1] || dark[k + nx] || dark[k + nx + 1] {
                    continue;
                }
                for a in 0..FULL {
                    for b in a..FULL {
                        ring.gram[a][b] += f[a] * f[b];
                    }
                    ring.proj[a] += f[a] * v;
                }
                ring.yy += v * v;
                ring.samples += 1;
            }
            // At least four samples per coefficient of its model.
            ring.harmonics = ring.harmonics.min((ring.samples / 4).saturating_sub(5));
            if ring.samples * 2 >= n && ring.harmonics >= 1 {
                for a in 0..FULL {
                    for b in 0..a {
                        ring.gram[a][b] = ring.gram[b][a];
                    }
                }
                self.rings.push(ring);
            }
            r += 1.0;
        }
    }

    /// Samples in the rings kept.
    pub fn samples(&self) -> usize {
        self.rings.iter().map(|r| r.samples).sum()
    }

    /// The least-squares cost of the symmetric model about β, summed over the rings.
    #[allow(clippy::needless_range_loop)] // index-wise matrix algebra
    pub fn cost(&self, beta: f64) -> f64 {
        // Column j of T maps reduced coefficient j into the full basis: a₀, then aₘ →
        // (cos 2mβ, sin 2mβ) on (cos 2mψ, sin 2mψ), then the four nuisance terms.
        let mut cs = [(0.0, 0.0); HARMONICS + 1];
        for (m, c) in cs.iter_mut().enumerate().skip(1) {
            let (s, co) = (2.0 * m as f64 * beta).sin_cos();
            *c = (co, s);
        }
        let mut total = 0.0;
        for ring in &self.rings {
            let h = ring.harmonics;
            let dim = 1 + h + 4;
            let mut cols = [[(0usize, 0.0f64); 2]; REDUCED];
            cols[0] = [(0, 1.0), (0, 0.0)];
            for m in 1..=h {
                cols[m] = [(2 * m - 1, cs[m].0), (2 * m, cs[m].1)];
            }
            for n in 0..4 {
                cols[1 + h + n] = [(FULL - 4 + n, 1.0), (0, 0.0)];
            }
            let mut a = [[0.0; REDUCED]; REDUCED];
            let mut b = [0.0; REDUCED];
            for i in 0..dim {
                for &(p, tp) in &cols[i] {
                    if tp == 0.0 {
                        continue;
                    }
                    b[i] += tp * ring.proj[p];
                    for j in i..dim {
                        for &(q, tq) in &cols[j] {
                            if tq != 0.0 {
                                a[i][j] += tp * ring.gram[p][q] * tq;
                            }
                        }
                    }
                }
            }
            for i in 0..dim {
                for j in 0..i {
                    a[i][j] = a[j][i];
                }
            }
            // Unused dimensions: identity (their right-hand side is zero).
            for (i, row) in a.iter_mut().enumerate().skip(dim) {
                row[i] = 1.0;
            }
            let cost = match super::rim::solve_spd(&a, &b) {
                Some(z) => ring.yy - z.iter().zip(&b).map(|(z, b)| z * b).sum::<f64>(),
                None => ring.yy,
            };
            total += cost.max(0.0);
        }
        total
    }

    /// Scans `scan` angles over [0, π/2), then refines the best by Brent's method within
    /// its neighbours down to `tolerance_rad`; `None` without rings.
    pub fn fit(&self, scan: usize, tolerance_rad: f64) -> Option<MirrorFit> {
        if self.rings.is_empty() {
            return None;
        }
        let scan = scan.max(4);
        let step = FRAC_PI_2 / scan as f64;
        let costs: Vec<f64> = (0..scan).map(|i| self.cost(step * i as f64)).collect();
        let (best_i, _) = costs.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
        let worst = costs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let centre = step * best_i as f64;
        let (beta, c_best) = brent(
            |b| self.cost(b),
            centre - step,
            centre,
            centre + step,
            costs[best_i],
            tolerance_rad,
        );
        // Curvature over ±0.2° (a few times the precision of a good frame).
        let h = 0.2f64.to_radians();
        let curvature = (self.cost(beta + h) - 2.0 * c_best + self.cost(beta - h)) / (h * h);
        let n = self.samples();
        let params: usize = self.rings.iter().map(|r| 1 + r.harmonics + 4).sum();
        let dof = n.saturating_sub(params + 1).max(1);
        let var_res = c_best / dof as f64;
        // σ² = 2 σ_res² / J''(β).
        let sigma = if curvature > 0.0 {
            (2.0 * var_res / curvature).sqrt()
        } else {
            f64::INFINITY
        };
        Some(MirrorFit {
            beta_rad: beta.rem_euclid(FRAC_PI_2),
            sigma_rad: sigma,
            rms_grey: var_res.sqrt(),
            samples: n,
            contrast: worst / c_best.max(1e-12) - 1.0,
        })
    }
}

/// Brent's minimisation of `f` in [a, c] from the bracket point b (f(b) = fb), to `tol`.
/// Returns (x, f(x)).
fn brent(f: impl Fn(f64) -> f64, a: f64, b: f64, c: f64, fb: f64, tol: f64) -> (f64, f64) {
    const GOLD: f64 = 0.381_966_011_250_105;
    let (mut lo, mut hi) = (a.min(c), a.max(c));
    let (mut x, mut w, mut v) = (b, b, b);
    let (mut fx, mut fw, mut fv) = (fb, fb, fb);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let tol1 = tol + 1e-12 * x.abs();
        let tol2 = 2.0 * tol1;
        if (x - mid).abs() <= tol2 - 0.5 * (hi - lo) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            // Parabola through x, w, v.
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let e_old = e;
            if p.abs() < (0.5 * q * e_old).abs() && p > q * (lo - x) && p < q * (hi - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - lo < tol2 || hi - u < tol2 {
                    d = if mid >= x { tol1 } else { -tol1 };
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= mid { lo - x } else { hi - x };
            d = GOLD * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = f(u);
        if fu <= fx {
            if u >= x {
                lo = x;
            } else {
                hi = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                lo = u;
            } else {
                hi = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brent_finds_a_minimum_in_the_bracket() {
        let (x, fx) = brent(|x| (x - 0.3).powi(2) + 1.0, 0.0, 0.1, 1.0, 1.04, 1e-9);
        assert!((x - 0.3).abs() < 1e-7 && (fx - 1.0).abs() < 1e-12);
        let (x, _) = brent(|x| (x * 3.0).cos(), 0.5, 1.0, 1.5, 3.0f64.cos(), 1e-9);
        assert!((x - std::f64::consts::PI / 3.0).abs() < 1e-7);
    }

    #[test]
    fn ring_model_finds_the_axes_of_a_symmetric_pattern_with_holes() {
        // An anisotropic pattern about β = 0.3, with a masked wedge and a shifted-highlight
        // term (first harmonic), on a 64 × 64 grid.
        let beta = 0.3f64;
        let (nx, ny) = (64usize, 64usize);
        let c = [31.5, 31.5];
        let mut b = Binned {
            factor: 1,
            origin: [0, 0],
            nx,
            ny,
            values: vec![0.0; nx * ny],
            ..Binned::default()
        };
        let mut dark = vec![false; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = (i as f64 - c[0], c[1] - j as f64);
                let psi = y.atan2(x);
                let r = x.hypot(y);
                let v = 100.0
                    + 0.3 * r * (2.0 * (psi - beta)).cos()
                    + 2.0 * (psi - beta).cos().powi(4)
                    + 0.05 * r * psi.cos();
                b.values[j * nx + i] = v as f32;
                dark[j * nx + i] = (0.5..0.9).contains(&psi) && r > 10.0;
            }
        }
        let mut m = RingModel::default();
        m.sample(&b, &dark, c, 4.0, 28.0);
        let fit = m.fit(12, 1e-6).unwrap();
        assert!(fit.sigma_rad.is_finite());
        let err = (fit.beta_rad - beta).abs();
        assert!(err < 2e-3, "{fit:?}");
        assert!(fit.contrast > 1.0);
    }
}
