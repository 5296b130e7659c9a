//! Which of the two mirror axes is the bending direction: the shading test.
//!
//! With the light near the camera, the radiance of a point of the copper depends on the
//! angle α between its normal and the direction to the camera (diffuse and specular alike,
//! whatever the BRDF), and on its distance r to the light (1/r²). For a hypothesis (k, φ) the
//! model geometry gives α and r at every material point; if the hypothesis is right, the
//! grey levels corrected by r² are a function of α alone. The test samples the disk on a
//! polar grid of material points, bins them by cos α and returns the share of the variance
//! that is *within* the bins (the correlation ratio's complement): small for the right axis,
//! large for the wrong one, which predicts iso-α curves rotated by 90°.

use super::binning::Binned;
use super::geometry::CameraGeometry;
use crate::model::geometry::embed_point_m;

/// Bins of cos α.
const BINS: usize = 16;

/// The within-bin share of the variance of the r²-corrected grey levels for the hypothesis
/// (k, φ) at image scale `scale` and centre `centre` (pixels); `None` with too few samples.
#[allow(clippy::too_many_arguments)]
pub fn within_bin_share(
    g: &CameraGeometry,
    binned: &Binned,
    dark: &[bool],
    k: f64,
    phi: f64,
    scale: f64,
    centre: [f64; 2],
    rings: usize,
    sectors: usize,
) -> Option<f64> {
    let sigma = g.side.sign();
    let d = g.distance_m;
    let (sp, cp) = phi.sin_cos();
    let pp = g.principal_point_px;
    let mut samples: Vec<(f64, f64)> = Vec::with_capacity(rings * sectors);
    for i in 0..rings {
        let rho = g.radius_m * (0.2 + 0.72 * (i as f64 + 0.5) / rings as f64);
        for j in 0..sectors {
            let psi = std::f64::consts::TAU * (j as f64 + 0.5 * (i % 2) as f64) / sectors as f64;
            let (x1, x2) = (rho * psi.cos(), rho * psi.sin());
            let [px, py, pw] = embed_point_m(k, phi, x1, x2);
            let Some(img) = g.project(px, py, pw) else {
                continue;
            };
            let u = centre[0] + scale * (img[0] - pp[0]);
            let v = centre[1] + scale * (img[1] - pp[1]);
            let [cx, cy] = binned.cell_of(u, v);
            let Some(value) = binned.value(cx, cy) else {
                continue;
            };
            let (ci, cj) = (cx as usize, cy as usize);
            let nx = binned.nx;
            let kk = cj * nx + ci;
            if dark[kk] || dark[kk + 1] || dark[kk + nx] || dark[kk + nx + 1] {
                continue;
            }
            let theta = k * (x1 * cp + x2 * sp);
            let (st, ct) = theta.sin_cos();
            let n = [-sigma * st * cp, -sigma * st * sp, ct];
            let to_eye = [-px, -py, d - sigma * pw];
            let r2 = to_eye[0] * to_eye[0] + to_eye[1] * to_eye[1] + to_eye[2] * to_eye[2];
            let cos_alpha = (n[0] * to_eye[0] + n[1] * to_eye[1] + n[2] * to_eye[2]) / r2.sqrt();
            samples.push((cos_alpha, value * r2 / (d * d)));
        }
    }
    if samples.len() < 4 * BINS {
        return None;
    }
    let (lo, hi) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
            (lo.min(s.0), hi.max(s.0))
        });
    let width = ((hi - lo) / BINS as f64).max(1e-12);
    let mut n = [0usize; BINS];
    let mut sum = [0.0; BINS];
    let mut sum2 = [0.0; BINS];
    for &(c, v) in &samples {
        let b = (((c - lo) / width) as usize).min(BINS - 1);
        n[b] += 1;
        sum[b] += v;
        sum2[b] += v * v;
    }
    let total_n: usize = n.iter().sum();
    let total_sum: f64 = sum.iter().sum();
    let total_ss = sum2.iter().sum::<f64>() - total_sum * total_sum / total_n as f64;
    let within: f64 = (0..BINS)
        .filter(|&b| n[b] > 0)
        .map(|b| sum2[b] - sum[b] * sum[b] / n[b] as f64)
        .sum();
    (total_ss > 0.0).then(|| within / total_ss)
}
