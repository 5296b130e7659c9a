//! `precess bench vision`: the camera estimator's accuracy against its speed, on frames of
//! the scene rendered by [`crate::sense::camera::render`] at known φ and k.
//!
//! A *case* is one camera set-up (side, distance, how much of the image height the disk
//! fills, curvature) swept over a half-turn of φ, every frame with its own illumination gain
//! (±30 %), blur, vignetting, noise and the light offset from the camera. Each estimator
//! setting runs over every case's frames: φ error (RMS and max, degrees, mod π), relative k
//! error, unreadable frames and the estimator's mean time per frame (one core).

use std::f64::consts::PI;
use std::time::Instant;

use serde::Serialize;

use crate::sense::camera::render::{self, Scene};
use crate::sense::camera::{CameraGeometry, Estimator, EstimatorSettings, GreyFrame, Side};

/// The paper's disk radius L, m.
pub const PAPER_RADIUS_M: f64 = 0.1225;
/// The paper's curvature with the MFCs, k = k̄P (1 + ν) = 3.28 · 1.329, 1/m.
pub const PAPER_K_PER_M: f64 = 3.28 * 1.329;

/// One camera set-up swept over a half-turn.
#[derive(Debug, Clone, PartialEq)]
pub struct VisionCase {
    /// A short name (`concave 0.8 m 90 %`).
    pub name: String,
    /// The camera.
    pub geometry: CameraGeometry,
    /// The curvature of every frame, 1/m.
    pub k_per_m: f64,
    /// Frames over the half-turn.
    pub frames: usize,
    /// Gaussian noise σ, grey levels.
    pub noise_grey: f64,
    /// Blur σ, pixels.
    pub blur_px: f64,
    /// Seed of the noise and the gains.
    pub seed: u64,
}

/// A 640 × 480 camera at `distance_m` whose flat disk fills `fill` of the image height.
pub fn camera(side: Side, distance_m: f64, fill: f64) -> CameraGeometry {
    let (w, h) = (640u32, 480u32);
    CameraGeometry {
        width_px: w,
        height_px: h,
        focal_px: fill * f64::from(h) / 2.0 * distance_m / PAPER_RADIUS_M,
        distance_m,
        side,
        principal_point_px: CameraGeometry::image_centre_px(w, h),
        phi_offset_rad: 0.0,
        mirror: false,
        radius_m: PAPER_RADIUS_M,
    }
}

impl VisionCase {
    /// A case with the worst allowed degradations of the list: noise σ 3, blur 1 px.
    pub fn new(side: Side, distance_m: f64, fill: f64, k_per_m: f64, frames: usize) -> Self {
        Self {
            name: format!(
                "{} {distance_m} m {:.0} % k {k_per_m:.2}",
                side.as_str(),
                fill * 100.0
            ),
            geometry: camera(side, distance_m, fill),
            k_per_m,
            frames,
            noise_grey: 3.0,
            blur_px: 1.0,
            seed: 17,
        }
    }

    /// The true φ of frame `n`: a half-turn from an angle that is not a multiple of the
    /// patches' 30°.
    pub fn phi_of(&self, n: usize) -> f64 {
        0.0123 + PI * n as f64 / self.frames as f64
    }

    /// The exposure gain of frame `n`, in [0.7, 1.3], changing from frame to frame.
    pub fn gain_of(&self, n: usize) -> f64 {
        // A low-discrepancy sequence: every frame differs from the last by a large step.
        let x = ((n as f64 + 1.0 + self.seed as f64) * 0.618_033_988_749_895).fract();
        0.7 + 0.6 * x
    }

    /// The scene of frame `n`.
    pub fn scene(&self, n: usize) -> Scene {
        let mut s = Scene::new(self.geometry, self.k_per_m, self.phi_of(n));
        s.degradations.gain = self.gain_of(n);
        s.degradations.noise_grey = self.noise_grey;
        s.degradations.blur_px = self.blur_px;
        s.degradations.vignetting = 0.3;
        s.degradations.seed = self.seed.wrapping_mul(1000).wrapping_add(n as u64);
        s
    }

    /// Renders every frame.
    pub fn render(&self) -> Result<Vec<Vec<u8>>, render::RenderError> {
        self.render_with(|_| {})
    }

    /// Renders every frame after `adjust` changed its scene.
    pub fn render_with(
        &self,
        adjust: impl Fn(&mut Scene),
    ) -> Result<Vec<Vec<u8>>, render::RenderError> {
        (0..self.frames)
            .map(|n| {
                let mut s = self.scene(n);
                adjust(&mut s);
                render::render(&s)
            })
            .collect()
    }
}

/// The cases of the bench: both sides, 0.5–2 m, the disk filling 40 % and 90 % of the image
/// height, the paper's k (and a flatter and a more curved shell at 0.8 m).
pub fn standard_cases(frames: usize) -> Vec<VisionCase> {
    let mut cases = Vec::new();
    for side in [Side::Concave, Side::Convex] {
        for (d, fill) in [
            (0.5, 0.9),
            (0.8, 0.9),
            (0.8, 0.4),
            (1.2, 0.6),
            (2.0, 0.9),
            (2.0, 0.4),
        ] {
            cases.push(VisionCase::new(side, d, fill, PAPER_K_PER_M, frames));
        }
        for k in [3.5, 5.5] {
            cases.push(VisionCase::new(side, 0.8, 0.7, k, frames));
        }
    }
    cases
}

/// Errors of one setting on one case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseResult {
    /// The case's name.
    pub case: String,
    /// Frames.
    pub frames: usize,
    /// Frames without φ.
    pub unreadable: usize,
    /// RMS φ error over the read frames, degrees (mod π).
    pub phi_rms_deg: f64,
    /// Largest |φ error|, degrees.
    pub phi_max_deg: f64,
    /// Largest |k error| / k.
    pub k_max_rel: f64,
    /// Mean estimator time per frame, ms.
    pub ms_per_frame: f64,
}

/// The φ error mod π, in (−π/2, π/2].
pub fn axis_error_rad(estimate: f64, truth: f64) -> f64 {
    let d = (estimate - truth).rem_euclid(PI);
    if d > PI / 2.0 { d - PI } else { d }
}

/// Runs `settings` over the rendered `frames` of `case`.
pub fn evaluate(
    case: &VisionCase,
    frames: &[Vec<u8>],
    settings: EstimatorSettings,
) -> Result<CaseResult, String> {
    let g = case.geometry;
    let mut est = Estimator::new(g, settings).map_err(|e| e.to_string())?;
    let (w, h) = (g.width_px as usize, g.height_px as usize);
    let mut errs = Vec::new();
    let mut k_max_rel: f64 = 0.0;
    let mut unreadable = 0;
    let mut seconds = 0.0;
    for (n, data) in frames.iter().enumerate() {
        let frame = GreyFrame::new(data, w, h, w).map_err(|e| e.to_string())?;
        let t0 = Instant::now();
        let e = est.estimate(&frame).map_err(|e| e.to_string())?;
        seconds += t0.elapsed().as_secs_f64();
        match (e.phi_rad, e.k_per_m) {
            (Some(phi), Some(k)) => {
                errs.push(axis_error_rad(phi, case.phi_of(n)).to_degrees());
                k_max_rel = k_max_rel.max((k / case.k_per_m - 1.0).abs());
            }
            _ => unreadable += 1,
        }
    }
    let n = errs.len().max(1) as f64;
    Ok(CaseResult {
        case: case.name.clone(),
        frames: frames.len(),
        unreadable,
        phi_rms_deg: (errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        phi_max_deg: errs.iter().fold(0.0f64, |m, e| m.max(e.abs())),
        k_max_rel,
        ms_per_frame: seconds * 1e3 / frames.len().max(1) as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[ignore = "exploration: prints the accuracy table (cargo test --lib vision_explore -- --ignored --nocapture)"]
    fn vision_explore() {
        let frames: usize = std::env::var("VISION_FRAMES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(12);
        let light: f64 = std::env::var("VISION_LIGHT")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1.0);
        let spec: f64 = std::env::var("VISION_SPEC")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1.0);
        let only: Option<usize> = std::env::var("VISION_CASE")
            .ok()
            .and_then(|s| s.parse().ok());
        for (ci, case) in standard_cases(frames).into_iter().enumerate() {
            if only.is_some_and(|o| o != ci) {
                continue;
            }
            let t0 = Instant::now();
            let rendered = case
                .render_with(|s| {
                    s.lighting.light_offset_m = s.lighting.light_offset_m.map(|x| x * light);
                    s.lighting.specular_grey *= spec;
                })
                .unwrap();
            if only.is_some() {
                let g = case.geometry;
                let mut est = Estimator::new(g, EstimatorSettings::default()).unwrap();
                for (n, data) in rendered.iter().enumerate() {
                    let f = GreyFrame::new(data, 640, 480, 640).unwrap();
                    let e = est.estimate(&f).unwrap();
                    println!(
                        "  phi {:7.3}° err {:+7.3}° k {:?} q {:.3} sigma {:.4}° c {:?}",
                        case.phi_of(n).to_degrees(),
                        e.phi_rad
                            .map(|p| axis_error_rad(p, case.phi_of(n)).to_degrees())
                            .unwrap_or(f64::NAN),
                        e.k_per_m,
                        e.quality,
                        e.phi_sigma_rad.to_degrees(),
                        e.centre_px
                    );
                }
            }
            let render_s = t0.elapsed().as_secs_f64();
            let r = evaluate(&case, &rendered, EstimatorSettings::default()).unwrap();
            println!(
                "{:32} unread {:2} rms {:7.3}° max {:7.3}° k {:6.2}% {:6.3} ms  (render {:.2} s)",
                r.case,
                r.unreadable,
                r.phi_rms_deg,
                r.phi_max_deg,
                100.0 * r.k_max_rel,
                r.ms_per_frame,
                render_s / frames as f64
            );
        }
    }
}

#[cfg(test)]
mod pictures {
    use super::*;

    #[test]
    #[ignore = "exploration: writes PGM pictures to /tmp"]
    fn vision_pictures() {
        for (name, side, d, fill) in [
            ("cc08", Side::Concave, 0.8, 0.9),
            ("cv08", Side::Convex, 0.8, 0.9),
            ("cc05", Side::Concave, 0.5, 0.4),
        ] {
            let case = VisionCase::new(side, d, fill, PAPER_K_PER_M, 8);
            let img = render::render(&case.scene(1)).unwrap();
            let mut out = format!("P5\n640 480\n255\n").into_bytes();
            out.extend_from_slice(&img);
            std::fs::write(format!("/tmp/vis_{name}.pgm"), out).unwrap();
        }
    }
}
