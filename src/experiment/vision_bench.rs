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

use rayon::prelude::*;
use serde::Serialize;

use crate::sense::camera::render::{self, Lighting, Scene};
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

    /// Renders every frame after `adjust` changed its scene (frames in parallel on the
    /// rayon pool).
    pub fn render_with(
        &self,
        adjust: impl Fn(&mut Scene) + Sync,
    ) -> Result<Vec<Vec<u8>>, render::RenderError> {
        (0..self.frames)
            .into_par_iter()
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

/// One estimator setting of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SettingRow {
    /// A short name (`cells 24, rays 180`).
    pub name: String,
    /// Cells across the disk's radius.
    pub cells_per_radius: f64,
    /// Rays of the outline.
    pub rim_rays: usize,
    /// Whether this is the estimator's default.
    pub default: bool,
    /// The worst case's RMS φ error, degrees.
    pub phi_rms_worst_deg: f64,
    /// RMS φ error over every frame of every case, degrees.
    pub phi_rms_all_deg: f64,
    /// Largest |φ error| over every frame, degrees.
    pub phi_max_deg: f64,
    /// Largest relative k error.
    pub k_max_rel: f64,
    /// Frames without φ.
    pub unreadable: usize,
    /// Mean estimator time per frame over every frame, ms (one thread).
    pub ms_per_frame: f64,
}

/// One lighting of the sensitivity table (default estimator).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LightingRow {
    /// The light (`ring 4 cm`, `lamp 2 cm beside`).
    pub light: String,
    /// The worst case's RMS φ error, degrees.
    pub phi_rms_worst_deg: f64,
    /// Largest |φ error|, degrees.
    pub phi_max_deg: f64,
    /// Largest relative k error.
    pub k_max_rel: f64,
    /// Frames without φ.
    pub unreadable: usize,
}

/// The bench's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VisionBench {
    /// Frames per case (a half-turn).
    pub frames_per_case: usize,
    /// Accuracy against speed, one row per setting.
    pub settings: Vec<SettingRow>,
    /// Every case with the default setting.
    pub cases: Vec<CaseResult>,
    /// The light's position against accuracy on the concave side at 0.5 m and 0.8 m and the
    /// convex side at 0.8 m (disk filling 90 %).
    pub lighting: Vec<LightingRow>,
    /// Seconds spent rendering.
    pub render_s: f64,
}

/// The settings of the table: the bin size and the outline's rays, one at a time around the
/// default.
pub fn standard_settings() -> Vec<(String, EstimatorSettings)> {
    let d = EstimatorSettings::default();
    let mut out = Vec::new();
    for cells in [12.0, 16.0, 24.0, 32.0, 40.0] {
        out.push((
            format!("cells {cells}, rays {}", d.rim_rays),
            EstimatorSettings {
                cells_per_radius: cells,
                ..d
            },
        ));
    }
    for rays in [90, 360] {
        out.push((
            format!("cells {}, rays {rays}", d.cells_per_radius),
            EstimatorSettings {
                rim_rays: rays,
                ..d
            },
        ));
    }
    out
}

fn pooled(results: &[CaseResult]) -> (f64, f64, f64, f64, usize, f64) {
    let (mut ss, mut n, mut max, mut k, mut unread, mut ms, mut frames) =
        (0.0, 0usize, 0.0f64, 0.0f64, 0usize, 0.0, 0usize);
    let mut worst = 0.0f64;
    for r in results {
        let read = r.frames - r.unreadable;
        ss += r.phi_rms_deg * r.phi_rms_deg * read as f64;
        n += read;
        max = max.max(r.phi_max_deg);
        k = k.max(r.k_max_rel);
        unread += r.unreadable;
        ms += r.ms_per_frame * r.frames as f64;
        frames += r.frames;
        worst = worst.max(r.phi_rms_deg);
    }
    (
        worst,
        (ss / n.max(1) as f64).sqrt(),
        max,
        k,
        unread,
        ms / frames.max(1) as f64,
    )
}

/// Renders the cases and runs every setting over them, then the lighting rows.
pub fn run_bench(
    cases: &[VisionCase],
    settings: &[(String, EstimatorSettings)],
) -> Result<VisionBench, String> {
    let t0 = Instant::now();
    let rendered: Vec<Vec<Vec<u8>>> = cases
        .iter()
        .map(|c| c.render().map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    let mut render_s = t0.elapsed().as_secs_f64();
    let default = EstimatorSettings::default();
    let mut rows = Vec::new();
    let mut default_cases = Vec::new();
    for (name, s) in settings {
        let results: Vec<CaseResult> = cases
            .iter()
            .zip(&rendered)
            .map(|(c, f)| evaluate(c, f, *s))
            .collect::<Result<_, _>>()?;
        let (worst, all, max, k, unread, ms) = pooled(&results);
        rows.push(SettingRow {
            name: name.clone(),
            cells_per_radius: s.cells_per_radius,
            rim_rays: s.rim_rays,
            default: *s == default,
            phi_rms_worst_deg: worst,
            phi_rms_all_deg: all,
            phi_max_deg: max,
            k_max_rel: k,
            unreadable: unread,
            ms_per_frame: ms,
        });
        if *s == default {
            default_cases = results;
        }
    }
    if default_cases.is_empty() {
        default_cases = cases
            .iter()
            .zip(&rendered)
            .map(|(c, f)| evaluate(c, f, default))
            .collect::<Result<_, _>>()?;
    }
    let frames = cases.first().map_or(12, |c| c.frames);
    let light_cases = [
        VisionCase::new(Side::Concave, 0.5, 0.9, PAPER_K_PER_M, frames),
        VisionCase::new(Side::Concave, 0.8, 0.9, PAPER_K_PER_M, frames),
        VisionCase::new(Side::Convex, 0.8, 0.9, PAPER_K_PER_M, frames),
    ];
    let mut lighting = Vec::new();
    let lights: Vec<(String, Lighting)> =
        std::iter::once(("ring 4 cm (default)".to_owned(), Lighting::default()))
            .chain([0.0, 0.01, 0.02, 0.04].into_iter().map(|d| {
                (
                    format!("lamp {:.0} cm beside", d * 100.0),
                    Lighting::lamp_beside_camera([d * 0.8, d * 0.6]),
                )
            }))
            .collect();
    for (name, light) in lights {
        let t1 = Instant::now();
        let mut results = Vec::new();
        for c in &light_cases {
            let f = c
                .render_with(|s| s.lighting = light)
                .map_err(|e| e.to_string())?;
            results.push(evaluate(c, &f, default)?);
        }
        render_s += t1.elapsed().as_secs_f64();
        let (worst, _, max, k, unread, _) = pooled(&results);
        lighting.push(LightingRow {
            light: name,
            phi_rms_worst_deg: worst,
            phi_max_deg: max,
            k_max_rel: k,
            unreadable: unread,
        });
    }
    Ok(VisionBench {
        frames_per_case: frames,
        settings: rows,
        cases: default_cases,
        lighting,
        render_s,
    })
}

/// The figure: the worst case's RMS φ error against the estimator's time, one point per
/// setting, as SVG.
pub fn figure(bench: &VisionBench) -> Result<String, String> {
    use plotters::prelude::*;
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (800, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let xs = bench.settings.iter().map(|r| r.ms_per_frame);
        let ys = bench.settings.iter().map(|r| r.phi_rms_worst_deg);
        let x1 = xs.fold(0.0f64, f64::max) * 1.2 + 0.1;
        let y1 = ys.fold(0.1f64, f64::max) * 1.2;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "bench vision: worst-case RMS phi error against estimator time",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x1, 0.0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("estimator time per frame [ms]")
            .y_desc("worst case RMS phi error [deg]")
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, 0.1), (x1, 0.1)],
                RED.mix(0.6).stroke_width(1),
            ))
            .map_err(|e| e.to_string())?
            .label("target 0.1 deg")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        for r in &bench.settings {
            let color = if r.default { BLUE } else { BLACK };
            chart
                .draw_series(std::iter::once(Circle::new(
                    (r.ms_per_frame, r.phi_rms_worst_deg),
                    4,
                    color.filled(),
                )))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    r.name.clone(),
                    (r.ms_per_frame, r.phi_rms_worst_deg),
                    ("sans-serif", 12),
                )))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cases_cover_both_sides_distances_and_fills() {
        let cases = standard_cases(4);
        assert!(cases.iter().any(|c| c.geometry.side == Side::Convex));
        let d: Vec<f64> = cases.iter().map(|c| c.geometry.distance_m).collect();
        assert!(d.contains(&0.5) && d.contains(&2.0));
        for c in &cases {
            let fill = 2.0 * c.geometry.flat_radius_px() / 480.0;
            assert!((0.39..=0.91).contains(&fill), "{}", c.name);
            assert!((0..4).all(|n| (0.7..=1.3).contains(&c.gain_of(n))));
        }
        // Gains change from frame to frame.
        let c = &cases[0];
        assert!((c.gain_of(0) - c.gain_of(1)).abs() > 0.1);
        assert!((axis_error_rad(PI - 0.01, 0.01) + 0.02).abs() < 1e-12);
    }
}
