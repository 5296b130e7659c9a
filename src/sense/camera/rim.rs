//! The disk's outline: sub-pixel edge points along rays from the expected centre, a
//! harmonic fit (centre and ellipse), and the model fit of the projected rim
//! ([`CameraGeometry::project_material`]) for the curvature k, an image scale and the centre
//! at a given axis φ.

use std::f64::consts::TAU;

use super::binning::Binned;
use super::frame::GreyFrame;
use super::geometry::CameraGeometry;

/// One edge point: where the ray at image angle `beta` (from +u toward −v) leaves the disk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RimPoint {
    /// Pixel position (u, v).
    pub px: [f64; 2],
    /// Edge contrast (inside − outside level), grey levels.
    pub contrast: f64,
}

/// Measures the outline along `rays` rays from `centre` (pixels), searching radii
/// `[0.7, 1.25]·r0`. `copper` and `background` are the frame's levels; an edge whose local
/// contrast is below a third of theirs is skipped (occlusion, a cable). Points go to `out`.
pub fn measure(
    frame: &GreyFrame<'_>,
    binned: &Binned,
    centre: [f64; 2],
    r0: f64,
    levels: (f64, f64),
    rays: usize,
    out: &mut Vec<RimPoint>,
) {
    out.clear();
    let (copper, background) = levels;
    // A quarter of the way up: the rim can be half as bright as the disk's middle (the convex
    // side's shading, vignetting); the edge itself is then found at its local mid level.
    let tau = background + 0.25 * (copper - background);
    let b = binned.factor as f64;
    let step_coarse = b.max(1.0);
    for n in 0..rays {
        let beta = TAU * n as f64 / rays as f64;
        let (du, dv) = (beta.cos(), -beta.sin());
        let at = |rho: f64| frame.bilinear(centre[0] + rho * du, centre[1] + rho * dv);
        let at_cell = |rho: f64| {
            let [x, y] = binned.cell_of(centre[0] + rho * du, centre[1] + rho * dv);
            binned.value(x, y)
        };
        // Coarse: the first cell above the mid level, coming in from outside.
        let mut rho = 1.25 * r0;
        let mut coarse = None;
        while rho > 0.7 * r0 {
            match at_cell(rho) {
                Some(v) if v > tau => {
                    coarse = Some(rho);
                    break;
                }
                _ => {}
            }
            rho -= step_coarse;
        }
        let Some(rc) = coarse else {
            continue;
        };
        // Fine: the crossing of the mid level on the frame, then of the local mid level.
        let Some(cross) = crossing(
            &at,
            rc + step_coarse + 2.0,
            rc - step_coarse - 2.0,
            0.5,
            tau,
        ) else {
            continue;
        };
        let mean = |from: f64, to: f64| -> Option<f64> {
            let mut s = 0.0;
            let mut n = 0;
            let mut r = from;
            while r <= to + 1e-9 {
                s += at(r)?;
                n += 1;
                r += 1.0;
            }
            Some(s / n as f64)
        };
        let (Some(inside), Some(outside)) = (
            mean(cross - 8.0, cross - 4.0),
            mean(cross + 4.0, cross + 8.0),
        ) else {
            continue;
        };
        let contrast = inside - outside;
        if contrast < (copper - background) / 3.0 {
            continue;
        }
        let mid = 0.5 * (inside + outside);
        let Some(edge) = crossing(&at, cross + 2.5, cross - 2.5, 0.5, mid) else {
            continue;
        };
        out.push(RimPoint {
            px: [centre[0] + edge * du, centre[1] + edge * dv],
            contrast,
        });
    }
}

/// Walking from `from` down to `to` by `step`, the first radius where `f` rises above
/// `level`, linearly interpolated between the two samples around it.
fn crossing(
    f: &impl Fn(f64) -> Option<f64>,
    from: f64,
    to: f64,
    step: f64,
    level: f64,
) -> Option<f64> {
    let mut r = from;
    let mut prev = f(r)?;
    if prev > level {
        return None;
    }
    while r > to {
        let next_r = r - step;
        let next = f(next_r)?;
        if next > level {
            let t = (level - prev) / (next - prev);
            return Some(r - t * step);
        }
        prev = next;
        r = next_r;
    }
    None
}

/// The outline's low harmonics about a centre: radius ρ(β) = a0 + Σ aₙ cos nβ + bₙ sin nβ,
/// n = 1..4, fitted by least squares with one pass of outlier rejection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Harmonics {
    /// The centre the fit refers to, pixels.
    pub centre: [f64; 2],
    /// a0, a1, b1, ..., a4, b4.
    pub coeffs: [f64; 9],
    /// Robust rms residual, pixels.
    pub rms_px: f64,
    /// Points kept.
    pub used: usize,
}

impl Harmonics {
    /// The disk's centre: the first harmonic moves the reference centre, pixels.
    pub fn fitted_centre(&self) -> [f64; 2] {
        [
            self.centre[0] + self.coeffs[1],
            self.centre[1] - self.coeffs[2],
        ]
    }

    /// Mean radius a0, pixels.
    pub fn mean_radius(&self) -> f64 {
        self.coeffs[0]
    }

    /// The smallest radius of the fitted outline about its fitted centre (the even
    /// harmonics at 128 angles), pixels.
    pub fn min_radius(&self) -> f64 {
        (0..128)
            .map(|i| {
                let beta = TAU * i as f64 / 128.0;
                let c = &self.coeffs;
                c[0] + (1..=2)
                    .map(|n| {
                        let m = 2 * n;
                        let (s, co) = (m as f64 * beta).sin_cos();
                        c[2 * m - 1] * co + c[2 * m] * s
                    })
                    .sum::<f64>()
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// Solves the symmetric positive system `a x = b` by Cholesky; `None` if singular.
#[allow(clippy::needless_range_loop)] // index-wise matrix algebra reads as the textbook's
pub fn solve_spd<const N: usize>(a: &[[f64; N]; N], b: &[f64; N]) -> Option<[f64; N]> {
    let mut l = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s.is_nan() || s <= 1e-300 {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0; N];
    for i in 0..N {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0; N];
    for i in (0..N).rev() {
        let mut s = y[i];
        for k in i + 1..N {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

fn polar(p: [f64; 2], c: [f64; 2]) -> (f64, f64) {
    let (x, y) = (p[0] - c[0], c[1] - p[1]);
    (y.atan2(x), x.hypot(y))
}

/// Harmonic fit of `points`, about `centre` and then twice about the fitted centre (the
/// first harmonic is the centre's offset only to first order); `None` with fewer than 16
/// points.
pub fn harmonics(points: &[RimPoint], centre: [f64; 2]) -> Option<Harmonics> {
    let mut h = harmonics_about(points, centre)?;
    for _ in 0..2 {
        h = harmonics_about(points, h.fitted_centre())?;
    }
    Some(h)
}

fn harmonics_about(points: &[RimPoint], centre: [f64; 2]) -> Option<Harmonics> {
    if points.len() < 16 {
        return None;
    }
    let basis = |beta: f64| {
        let mut f = [0.0; 9];
        f[0] = 1.0;
        for n in 1..=4 {
            let (s, c) = (n as f64 * beta).sin_cos();
            f[2 * n - 1] = c;
            f[2 * n] = s;
        }
        f
    };
    let mut keep = vec![true; points.len()];
    let mut result = None;
    for pass in 0..2 {
        let mut ata = [[0.0; 9]; 9];
        let mut atb = [0.0; 9];
        let mut used = 0;
        for (p, &k) in points.iter().zip(&keep) {
            if !k {
                continue;
            }
            let (beta, rho) = polar(p.px, centre);
            let f = basis(beta);
            for i in 0..9 {
                for j in 0..9 {
                    ata[i][j] += f[i] * f[j];
                }
                atb[i] += f[i] * rho;
            }
            used += 1;
        }
        let coeffs = solve_spd(&ata, &atb)?;
        let residuals: Vec<f64> = points
            .iter()
            .map(|p| {
                let (beta, rho) = polar(p.px, centre);
                let f = basis(beta);
                rho - f.iter().zip(&coeffs).map(|(a, b)| a * b).sum::<f64>()
            })
            .collect();
        let mut abs: Vec<f64> = residuals
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| r.abs())
            .collect();
        abs.sort_by(f64::total_cmp);
        let mad = abs[abs.len() / 2] * 1.4826;
        let rms = (residuals
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| r * r)
            .sum::<f64>()
            / used as f64)
            .sqrt();
        result = Some(Harmonics {
            centre,
            coeffs,
            rms_px: rms,
            used,
        });
        if pass == 0 {
            let gate = (4.0 * mad).max(0.3);
            for (k, r) in keep.iter_mut().zip(&residuals) {
                *k = r.abs() <= gate;
            }
            if keep.iter().filter(|k| **k).count() < 16 {
                break;
            }
        }
    }
    result
}

/// The model rim fit: axis, curvature, scale and centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RimFit {
    /// Image angle of the bending direction e(φ), rad.
    pub beta_rad: f64,
    /// Its standard deviation (rim and prior together), rad.
    pub beta_sigma_rad: f64,
    /// Curvature k, 1/m.
    pub k_per_m: f64,
    /// Standard deviation of k from the fit, 1/m.
    pub k_sigma_per_m: f64,
    /// Image scale relative to the configured focal length and distance.
    pub scale: f64,
    /// The disk centre's image, pixels.
    pub centre: [f64; 2],
    /// Rms residual of the rim points, pixels.
    pub rms_px: f64,
    /// Points used.
    pub used: usize,
}

/// Samples of a quarter of the rim profile.
const QUARTER: usize = 96;

/// The projected rim of the cylinder of curvature k bending along the image direction t = 0
/// (camera on the axis: any other φ rotates it): radius against the image angle t relative
/// to e(φ)'s image, over a quarter turn (the profile is even and π-periodic).
struct RimProfile {
    angles: [f64; QUARTER + 1],
    radii: [f64; QUARTER + 1],
}

impl RimProfile {
    fn new(g: &CameraGeometry, k: f64) -> Option<Self> {
        let g0 = CameraGeometry {
            phi_offset_rad: 0.0,
            mirror: false,
            principal_point_px: [0.0, 0.0],
            ..*g
        };
        let mut angles = [0.0; QUARTER + 1];
        let mut radii = [0.0; QUARTER + 1];
        for (i, (a, r)) in angles.iter_mut().zip(radii.iter_mut()).enumerate() {
            let psi = std::f64::consts::FRAC_PI_2 * i as f64 / QUARTER as f64;
            let p = g0.project_material(k, 0.0, g.radius_m * psi.cos(), g.radius_m * psi.sin())?;
            let (ang, rad) = polar(p, [0.0, 0.0]);
            *a = ang;
            *r = rad;
        }
        angles[0] = 0.0;
        angles[QUARTER] = std::f64::consts::FRAC_PI_2;
        Some(Self { angles, radii })
    }

    /// Radius and its derivative in t at image angle `t` from e(φ)'s image.
    fn radius_at(&self, t: f64) -> (f64, f64) {
        let half = std::f64::consts::PI;
        let mut u = t.rem_euclid(half);
        let mut sign = 1.0;
        if u > std::f64::consts::FRAC_PI_2 {
            u = half - u;
            sign = -1.0;
        }
        let mut i = ((u / std::f64::consts::FRAC_PI_2) * QUARTER as f64) as usize;
        i = i.min(QUARTER - 1);
        while i > 0 && self.angles[i] > u {
            i -= 1;
        }
        while i < QUARTER - 1 && self.angles[i + 1] < u {
            i += 1;
        }
        let (a0, a1) = (self.angles[i], self.angles[i + 1]);
        let slope = (self.radii[i + 1] - self.radii[i]) / (a1 - a0).max(1e-15);
        (self.radii[i] + slope * (u - a0), sign * slope)
    }
}

/// A prior on the axis' image angle (from the symmetry), rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisPrior {
    /// Mean.
    pub beta_rad: f64,
    /// Standard deviation.
    pub sigma_rad: f64,
}

/// Fits the axis' image angle, k (in (0, 2/L]), the scale and the centre so that the
/// projected rim passes through `points`, with the axis held near `prior`. `k0`, `centre0`
/// start the fit.
pub fn fit_model(
    g: &CameraGeometry,
    points: &[RimPoint],
    prior: AxisPrior,
    k0: f64,
    centre0: [f64; 2],
) -> Option<RimFit> {
    if points.len() < 16 {
        return None;
    }
    let k_max = 2.0 / g.radius_m;
    let mut k = k0.clamp(0.05 * k_max, k_max);
    let mut beta = prior.beta_rad;
    let mut scale = 1.0;
    let mut c = centre0;
    let mut keep = vec![true; points.len()];
    let dk = 1e-4 * k_max;
    // The rim points' σ, from the residuals (set after the first pass).
    let mut sigma_px: f64 = 0.2;
    let mut out = None;
    for iter in 0..8 {
        let prof = RimProfile::new(g, k)?;
        let prof_k = RimProfile::new(g, k + dk)?;
        let mut ata = [[0.0; 5]; 5];
        let mut atb = [0.0; 5];
        let mut ss = 0.0;
        let mut used = 0;
        let mut residuals = Vec::with_capacity(points.len());
        let w = 1.0 / (sigma_px * sigma_px);
        for (p, &kp) in points.iter().zip(&keep) {
            let (ang, rho) = polar(p.px, c);
            let t = ang - beta;
            let (model, slope) = prof.radius_at(t);
            let r = rho - scale * model;
            residuals.push(r);
            if !kp {
                continue;
            }
            let jk = -scale * (prof_k.radius_at(t).0 - model) / dk;
            let row = [scale * slope, jk, -model, -ang.cos(), ang.sin()];
            for i in 0..5 {
                for j in 0..5 {
                    ata[i][j] += w * row[i] * row[j];
                }
                atb[i] -= w * row[i] * r;
            }
            ss += r * r;
            used += 1;
        }
        if used < 16 {
            return None;
        }
        // The prior on β.
        let wp = 1.0 / (prior.sigma_rad * prior.sigma_rad).max(1e-30);
        let rp = beta - prior.beta_rad;
        ata[0][0] += wp;
        atb[0] -= wp * rp;
        let rms = (ss / used as f64).sqrt();
        let step = solve_spd(&ata, &atb)?;
        let var = |i: usize| {
            let mut e = [0.0; 5];
            e[i] = 1.0;
            solve_spd(&ata, &e).map_or(f64::INFINITY, |col| col[i].max(0.0).sqrt())
        };
        beta += step[0].clamp(-0.05, 0.05);
        k = (k + step[1]).clamp(0.02 * k_max, k_max);
        scale += step[2];
        c[0] += step[3];
        c[1] += step[4];
        if !(scale.is_finite() && scale > 0.5 && scale < 2.0) {
            return None;
        }
        out = Some(RimFit {
            beta_rad: beta,
            beta_sigma_rad: var(0),
            k_per_m: k,
            k_sigma_per_m: var(1),
            scale,
            centre: c,
            rms_px: rms,
            used,
        });
        if iter == 1 {
            // Drop outliers and weigh the rim by its own scatter once the fit has settled.
            let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
            abs.sort_by(f64::total_cmp);
            let mad = 1.4826 * abs[abs.len() / 2];
            let gate = (4.0 * mad).max(0.25);
            for (kp, r) in keep.iter_mut().zip(&residuals) {
                *kp = r.abs() <= gate;
            }
            sigma_px = mad.max(0.01);
        }
        if iter > 1
            && step[0].abs() < 2e-6
            && step[1].abs() < 1e-5 * k_max
            && step[3].abs() < 1e-3
            && step[4].abs() < 1e-3
        {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sense::camera::geometry::Side;

    fn geometry(side: Side) -> CameraGeometry {
        CameraGeometry {
            width_px: 640,
            height_px: 480,
            focal_px: 1300.0,
            distance_m: 0.8,
            side,
            principal_point_px: [319.5, 239.5],
            phi_offset_rad: 0.4,
            mirror: true,
            radius_m: 0.1225,
        }
    }

    #[test]
    fn model_fit_recovers_k_and_centre_from_exact_rim_points() {
        for side in [Side::Concave, Side::Convex] {
            let g = geometry(side);
            let (k, phi) = (4.4, 0.9);
            // Exact rim points, shifted by (1.5, −2) px, scaled by 1.01.
            let points: Vec<RimPoint> = (0..180)
                .map(|n| {
                    let psi = TAU * n as f64 / 180.0 + 0.01;
                    let p = g
                        .project_material(k, phi, 0.1225 * psi.cos(), 0.1225 * psi.sin())
                        .unwrap();
                    let px = [
                        319.5 + 1.01 * (p[0] - 319.5) + 1.5,
                        239.5 + 1.01 * (p[1] - 239.5) - 2.0,
                    ];
                    RimPoint {
                        px,
                        contrast: 100.0,
                    }
                })
                .collect();
            let prior = AxisPrior {
                beta_rad: g.image_angle_of(phi) + 0.01,
                sigma_rad: 1.0,
            };
            let fit = fit_model(&g, &points, prior, 3.0, [319.5, 239.5]).unwrap();
            let db = (fit.beta_rad - g.image_angle_of(phi)).rem_euclid(std::f64::consts::PI);
            assert!(db.min(std::f64::consts::PI - db) < 1e-5, "{side:?} {fit:?}");
            assert!((fit.k_per_m - k).abs() < 1e-3, "{side:?} {fit:?}");
            assert!((fit.scale - 1.01).abs() < 1e-4, "{fit:?}");
            assert!((fit.centre[0] - 321.0).abs() < 1e-4 && (fit.centre[1] - 237.5).abs() < 1e-4);
            let h = harmonics(&points, [319.5, 239.5]).unwrap();
            let c = h.fitted_centre();
            assert!(
                (c[0] - 321.0).abs() < 0.01 && (c[1] - 237.5).abs() < 0.01,
                "{c:?}"
            );
        }
    }
}
