//! The estimator: one grey frame and the camera geometry → the axis φ (mod π), the
//! curvature k and a quality figure. Pure: no I/O, no clock; buffers are kept between frames
//! so that a stream allocates only on its first frame.
//!
//! Steps (docs/sensors.md gives the reasons):
//! 1. bin the region around the disk to about `cells_per_radius` cells across its radius;
//! 2. levels: copper (a high percentile inside the disk) and background (a ring outside);
//!    a frame too dark, saturated, without contrast or with too little copper is unreadable;
//! 3. the outline: sub-pixel edges on `rim_rays` rays, a harmonic fit for the centre;
//! 4. the pair of axes from the image's mirror symmetry (module `symmetry`), patches and
//!    clamp masked by their grey level;
//! 5. for each of the two axes, the model rim (`embed_point_m` + pinhole) fitted for k, an
//!    image scale and the centre; the bending direction is the axis whose hypothesis the
//!    shading confirms (module `shading`) — from the convex side the outline alone decides;
//! 6. φ in the material frame (`phi_offset_rad`, `mirror`), k, and the quality.

use std::f64::consts::{FRAC_PI_2, PI};

use super::binning::Binned;
use super::frame::{FrameError, GreyFrame};
use super::geometry::{CameraGeometry, GeometryError};
use super::rim::{self, RimPoint};
use super::shading;
use super::symmetry::RingModel;

/// The estimator's settings (the speed–accuracy trade-off `precess bench vision` measures).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSettings {
    /// Cells across the disk's radius after binning (sets the bin factor), in [8, 200].
    pub cells_per_radius: f64,
    /// Rays on which the outline is measured, in [32, 4096].
    pub rim_rays: usize,
    /// Angles of the symmetry's coarse scan over [0, π/2), in [4, 180].
    pub scan_angles: usize,
    /// Gauss–Newton steps of the symmetry fit, in [1, 50].
    pub symmetry_iterations: usize,
    /// Material sample points of the shading test, rings × sectors.
    pub shading_samples: [usize; 2],
    /// How far around a dark patch or the clamp the copper is not used for the symmetry,
    /// pixels, in [0, 64] (blur reaches 3 px, H.264 ringing further).
    pub mask_margin_px: f64,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        Self {
            cells_per_radius: 24.0,
            rim_rays: 180,
            scan_angles: 8,
            symmetry_iterations: 8,
            shading_samples: [10, 48],
            mask_margin_px: 4.0,
        }
    }
}

/// Why a frame gave no φ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Unreadable {
    /// The frame is too dark to show copper.
    Dark,
    /// Too much of the disk is saturated.
    Saturated,
    /// No bright disk against a dark background where the geometry puts it.
    NoShell,
    /// Too little of the disk is copper (something covers it), or its outline is broken.
    Occluded,
    /// The fits did not converge or disagree with the geometry.
    NoFit,
    /// The axis is not determined (an image without the needed contrast).
    Ambiguous,
}

impl Unreadable {
    /// A short name, as in the JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Unreadable::Dark => "dark",
            Unreadable::Saturated => "saturated",
            Unreadable::NoShell => "no_shell",
            Unreadable::Occluded => "occluded",
            Unreadable::NoFit => "no_fit",
            Unreadable::Ambiguous => "ambiguous",
        }
    }
}

/// One frame's estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The bending direction φ in the material frame, in [0, π); `None` when unreadable.
    pub phi_rad: Option<f64>,
    /// The curvature k, 1/m; `None` when unreadable.
    pub k_per_m: Option<f64>,
    /// Quality in [0, 1]: 0 exactly when unreadable.
    pub quality: f64,
    /// Why the frame is unreadable.
    pub unreadable: Option<Unreadable>,
    /// Standard deviation of φ from the symmetry fit, rad (∞ when unreadable).
    pub phi_sigma_rad: f64,
    /// The disk centre's image, pixels (NaN when not found).
    pub centre_px: [f64; 2],
}

impl Estimate {
    fn unreadable(why: Unreadable) -> Self {
        Self {
            phi_rad: None,
            k_per_m: None,
            quality: 0.0,
            unreadable: Some(why),
            phi_sigma_rad: f64::INFINITY,
            centre_px: [f64::NAN; 2],
        }
    }
}

/// Settings out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("estimator settings: {field} = {value}: must lie in {range}")]
pub struct SettingsError {
    /// The setting.
    pub field: &'static str,
    /// Its value.
    pub value: String,
    /// The accepted range.
    pub range: &'static str,
}

/// The estimator of one camera (buffers reused from frame to frame).
#[derive(Debug, Clone)]
pub struct Estimator {
    geometry: CameraGeometry,
    settings: EstimatorSettings,
    binned: Binned,
    dark: Vec<bool>,
    dark_tmp: Vec<bool>,
    rim: Vec<RimPoint>,
    levels: Vec<f32>,
    rings: RingModel,
}

/// The rim residuals of the two axes differ by at least this factor: the outline decides.
const RIM_DECIDES: f64 = 1.5;
/// The shading test's shares differ by at least this fraction of the larger: it decides.
const SHADING_DECIDES: f64 = 0.1;
/// The symmetry's σ floor against the outline, rad (0.03°).
const SYMMETRY_FLOOR_RAD: f64 = 0.03 * PI / 180.0;
/// Copper must be at least this grey level.
const MIN_COPPER_GREY: f64 = 25.0;
/// Largest share of saturated pixels in the region around the disk.
const MAX_SATURATED_SHARE: f64 = 0.2;
/// Smallest share of the rays with an edge on the fitted outline.
const MIN_RIM_SHARE: f64 = 0.85;
/// Largest rms distance of the edges from the fitted outline, pixels (a clean rim: 0.05–0.2,
/// after H.264 about 0.1).
const MAX_RIM_RMS_PX: f64 = 0.75;
/// Smallest share of bright cells in the disk's annulus 0.25–0.85 L (patches and clamp
/// cover about 20 %).
const MIN_COPPER_SHARE: f64 = 0.6;

impl Estimator {
    /// An estimator for `geometry` (validated) with `settings`.
    pub fn new(
        geometry: CameraGeometry,
        settings: EstimatorSettings,
    ) -> Result<Self, EstimatorError> {
        geometry.validate()?;
        let s = &settings;
        let bad = |field, value: String, range| {
            Err(EstimatorError::Settings(SettingsError {
                field,
                value,
                range,
            }))
        };
        if !(s.cells_per_radius.is_finite() && (8.0..=200.0).contains(&s.cells_per_radius)) {
            return bad(
                "cells_per_radius",
                s.cells_per_radius.to_string(),
                "[8, 200]",
            );
        }
        if !(32..=4096).contains(&s.rim_rays) {
            return bad("rim_rays", s.rim_rays.to_string(), "[32, 4096]");
        }
        if !(4..=180).contains(&s.scan_angles) {
            return bad("scan_angles", s.scan_angles.to_string(), "[4, 180]");
        }
        if !(1..=50).contains(&s.symmetry_iterations) {
            return bad(
                "symmetry_iterations",
                s.symmetry_iterations.to_string(),
                "[1, 50]",
            );
        }
        if !(s.mask_margin_px.is_finite() && (0.0..=64.0).contains(&s.mask_margin_px)) {
            return bad("mask_margin_px", s.mask_margin_px.to_string(), "[0, 64]");
        }
        let [r, q] = s.shading_samples;
        if !((2..=100).contains(&r) && (8..=720).contains(&q)) {
            return bad(
                "shading_samples",
                format!("{r} × {q}"),
                "[2, 100] rings × [8, 720] sectors",
            );
        }
        Ok(Self {
            geometry,
            settings,
            binned: Binned::default(),
            dark: Vec::new(),
            dark_tmp: Vec::new(),
            rim: Vec::new(),
            levels: Vec::new(),
            rings: RingModel::default(),
        })
    }

    /// The camera geometry.
    pub fn geometry(&self) -> &CameraGeometry {
        &self.geometry
    }

    /// The settings.
    pub fn settings(&self) -> &EstimatorSettings {
        &self.settings
    }

    /// The bin factor used for this camera's frames.
    pub fn bin_factor(&self) -> usize {
        (self.geometry.flat_radius_px() / self.settings.cells_per_radius)
            .round()
            .clamp(1.0, 32.0) as usize
    }

    /// Estimates φ, k and the quality from `frame`. An error only for a frame whose size is
    /// not the camera's; an unreadable picture is an `Ok` estimate with quality 0.
    pub fn estimate(&mut self, frame: &GreyFrame<'_>) -> Result<Estimate, FrameError> {
        let g = self.geometry;
        if frame.width() != g.width_px as usize || frame.height() != g.height_px as usize {
            return Err(FrameError::SizeMismatch {
                width: frame.width(),
                height: frame.height(),
                camera_width: g.width_px,
                camera_height: g.height_px,
            });
        }
        Ok(self
            .estimate_checked(frame)
            .unwrap_or_else(Estimate::unreadable))
    }

    /// Copper (the 70th percentile between 0.25 and 0.85 of the radius) and background (a
    /// ring outside) levels of the binned region, and the checks on them.
    fn levels(&mut self, r0: f64) -> Result<(f64, f64), Unreadable> {
        let pp = self.geometry.principal_point_px;
        let bn = &self.binned;
        let b = bn.factor;
        let centre_cell = bn.cell_of(pp[0], pp[1]);
        let r0_cells = r0 / b as f64;
        self.levels.clear();
        let mut background = Vec::new();
        for j in 0..bn.ny {
            for i in 0..bn.nx {
                let (x, y) = (i as f64 - centre_cell[0], j as f64 - centre_cell[1]);
                let rr = (x * x + y * y).sqrt() / r0_cells;
                if (0.25..0.85).contains(&rr) {
                    self.levels.push(bn.at(i, j));
                } else if (1.2..1.35).contains(&rr) {
                    background.push(bn.at(i, j));
                }
            }
        }
        if self.levels.len() < 64 {
            return Err(Unreadable::NoShell);
        }
        self.levels.sort_by(f32::total_cmp);
        let copper = f64::from(self.levels[self.levels.len() * 7 / 10]);
        let bg = if background.len() >= 16 {
            background.sort_by(f32::total_cmp);
            f64::from(background[background.len() / 2])
        } else {
            // The disk fills the image: no background ring; take the darkest tenth.
            f64::from(self.levels[self.levels.len() / 10]).min(copper * 0.3)
        };
        if bn.saturated as f64 > MAX_SATURATED_SHARE * bn.pixels as f64 {
            return Err(Unreadable::Saturated);
        }
        if copper < MIN_COPPER_GREY {
            return Err(Unreadable::Dark);
        }
        if copper - bg < 0.35 * copper || copper - bg < 15.0 {
            return Err(Unreadable::NoShell);
        }
        let tau = bg + 0.5 * (copper - bg);
        let bright = self.levels.iter().filter(|&&v| f64::from(v) > tau).count();
        if (bright as f64) < MIN_COPPER_SHARE * self.levels.len() as f64 {
            return Err(Unreadable::Occluded);
        }
        Ok((copper, bg))
    }

    /// Marks the dark cells within `inner` cells of `c_cell` (patches, clamp) and dilates
    /// them by `mask_margin_px`.
    fn mask_dark(&mut self, c_cell: [f64; 2], inner: f64, copper: f64, bg: f64) {
        let bn = &self.binned;
        let b = bn.factor;
        let (nx, ny) = (bn.nx, bn.ny);
        self.dark_tmp.clear();
        self.dark_tmp.resize(nx * ny, false);
        let dark_level = bg + 0.45 * (copper - bg);
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = (i as f64 - c_cell[0], j as f64 - c_cell[1]);
                if x * x + y * y < inner * inner && f64::from(bn.at(i, j)) < dark_level {
                    self.dark_tmp[j * nx + i] = true;
                }
            }
        }
        self.dark.clear();
        self.dark.resize(nx * ny, false);
        // Dilated by `mask_margin_px`: a blurred edge reaches 3σ ≤ 3 px into the copper, a
        // compressed one rings further.
        let grow = (self.settings.mask_margin_px / b as f64).ceil().max(1.0) as usize;
        for j in 0..ny {
            for i in 0..nx {
                if !self.dark_tmp[j * nx + i] {
                    continue;
                }
                for dj in j.saturating_sub(grow)..=(j + grow).min(ny - 1) {
                    for di in i.saturating_sub(grow)..=(i + grow).min(nx - 1) {
                        self.dark[dj * nx + di] = true;
                    }
                }
            }
        }
    }

    fn estimate_checked(&mut self, frame: &GreyFrame<'_>) -> Result<Estimate, Unreadable> {
        let g = self.geometry;
        let r0 = g.flat_radius_px();
        let pp = g.principal_point_px;
        let b = self.bin_factor();
        // 1. Bin the disk's region (the outline lies within [0.9, 1.1] r0 for |k|L ≤ 2 at the
        //    distances a rig uses; the levels read a ring out to 1.35 r0).
        let reach = 1.4 * r0 + 2.0 * b as f64;
        let clip = |c: f64, n: u32| (c.max(0.0) as usize).min(n as usize);
        let region = [
            clip(pp[0] - reach, g.width_px),
            clip(pp[1] - reach, g.height_px),
            clip(pp[0] + reach + 1.0, g.width_px),
            clip(pp[1] + reach + 1.0, g.height_px),
        ];
        self.binned.compute(frame, region, b);
        let bn = &self.binned;
        if bn.nx < 8 || bn.ny < 8 {
            return Err(Unreadable::NoShell);
        }
        // 2. Levels.
        let (copper, bg) = self.levels(r0)?;
        let bn = &self.binned;
        // 3. Outline.
        rim::measure(
            frame,
            bn,
            pp,
            r0,
            (copper, bg),
            self.settings.rim_rays,
            &mut self.rim,
        );
        if (self.rim.len() as f64) < MIN_RIM_SHARE * self.settings.rim_rays as f64 {
            return Err(if self.rim.len() < self.settings.rim_rays / 4 {
                Unreadable::NoShell
            } else {
                Unreadable::Occluded
            });
        }
        let harm = rim::harmonics(&self.rim, pp).ok_or(Unreadable::NoFit)?;
        // An outline of about the expected size (the harmonics up to the fourth follow an
        // ellipse of the convex side at 0.5 m to 1–2 %; the model fit below is the fine test).
        let rays = self.settings.rim_rays as f64;
        if harm.rms_px > (0.02 * r0).max(1.5) || (harm.mean_radius() / r0 - 1.0).abs() > 0.15 {
            return Err(Unreadable::Occluded);
        }
        let centre = harm.fitted_centre();
        // 4. Dark cells inside the disk (patches, clamp), dilated.
        let c_cell = self.binned.cell_of(centre[0], centre[1]);
        let inner = (harm.min_radius() - 3.0) / b as f64 - 1.0;
        self.mask_dark(c_cell, inner, copper, bg);
        let bn = &self.binned;
        // 5. The pair of axes, from the rings between the clamp and the outline (its sharp
        //    edge is the rim fit's business).
        let r_in = (0.15 * harm.mean_radius() / b as f64).max(2.0);
        self.rings.sample(bn, &self.dark, c_cell, r_in, inner);
        let mirror = self
            .rings
            .fit(self.settings.scan_angles, 1e-5)
            .ok_or(Unreadable::NoFit)?;
        // 6. Which axis bends: the model rim for each (axis held near the symmetry's, within
        //    its σ), then the shading.
        let k_guess = 0.5 / g.radius_m;
        // The symmetry's σ counts the noise only: its model (even harmonics per ring on a
        // binned grid) has a bias that matters where the anisotropy is weak, so its weight
        // against the outline is halved and floored.
        let sigma_sym = (2.0 * mirror.sigma_rad).hypot(SYMMETRY_FLOOR_RAD).min(0.05);
        let mut hyps = Vec::with_capacity(2);
        for beta in [mirror.beta_rad, mirror.beta_rad + FRAC_PI_2] {
            let prior = rim::AxisPrior {
                beta_rad: beta,
                sigma_rad: sigma_sym,
            };
            let Some(fit) = rim::fit_model(&g, &self.rim, prior, k_guess, centre) else {
                continue;
            };
            let phi = g.material_angle_of(fit.beta_rad);
            let [rings, sectors] = self.settings.shading_samples;
            let share = shading::within_bin_share(
                &g,
                bn,
                &self.dark,
                fit.k_per_m,
                phi,
                fit.scale,
                fit.centre,
                rings,
                sectors,
            );
            hyps.push((phi, fit, share));
        }
        let (phi, fit, _) = choose(&hyps)?;
        // A whole outline: nearly every ray has its edge on the model's rim (an object over
        // the rim leaves edges off it).
        if fit.rms_px > MAX_RIM_RMS_PX || (fit.used as f64) < MIN_RIM_SHARE * rays {
            return Err(Unreadable::Occluded);
        }
        // 7. Quality: the axis' precision against 0.1°, the outline's share and residual.
        let sigma_ref = 0.1f64.to_radians();
        let q_phi = 1.0 / (1.0 + (fit.beta_sigma_rad / sigma_ref).powi(2));
        let q_rim = (self.rim.len() as f64 / self.settings.rim_rays as f64).min(1.0)
            / (1.0 + (fit.rms_px / 0.5).powi(2));
        let quality = (q_phi * q_rim).clamp(1e-6, 1.0);
        Ok(Estimate {
            phi_rad: Some(phi.rem_euclid(PI)),
            k_per_m: Some(fit.k_per_m),
            quality,
            unreadable: None,
            phi_sigma_rad: fit.beta_sigma_rad,
            centre_px: fit.centre,
        })
    }
}

/// One hypothesis: the material φ, its rim fit, its shading test's share.
type Hypothesis = (f64, rim::RimFit, Option<f64>);

/// Which of the two axes bends: the outline when one axis cannot explain it, else the
/// shading test; neither decisive → ambiguous.
fn choose(hyps: &[Hypothesis]) -> Result<Hypothesis, Unreadable> {
    Ok(match hyps {
        [] => return Err(Unreadable::NoFit),
        [only] => *only,
        [a, b] => {
            // The outline decides when one axis cannot explain it (from the convex side
            // the outline is always shorter along e(φ); from the concave side it can be
            // longer by at most 3L²/8d²): the other's k hits its bounds and fits badly.
            let rim_ratio = a.1.rms_px.max(1e-6) / b.1.rms_px.max(1e-6);
            if !(1.0 / RIM_DECIDES..=RIM_DECIDES).contains(&rim_ratio) {
                if rim_ratio < 1.0 { *a } else { *b }
            } else {
                // Else the shading: the right axis explains the grey levels by the
                // normal's angle alone.
                match (a.2, b.2) {
                    (Some(sa), Some(sb)) => {
                        if (sa - sb).abs() < SHADING_DECIDES * sa.max(sb) {
                            return Err(Unreadable::Ambiguous);
                        }
                        if sa < sb { *a } else { *b }
                    }
                    _ => return Err(Unreadable::Ambiguous),
                }
            }
        }
        _ => unreachable!("two hypotheses at most"),
    })
}

/// An estimator that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimatorError {
    /// The camera geometry is invalid.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// A setting out of range.
    #[error(transparent)]
    Settings(#[from] SettingsError),
}

/// Unwraps a stream of axis estimates known mod π into a continuous φ: each new value is
/// moved by a multiple of π to the one nearest the previous output.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AxisUnwrapper {
    last: Option<f64>,
}

impl AxisUnwrapper {
    /// A fresh unwrapper (the first value is taken as it is).
    pub fn new() -> Self {
        Self::default()
    }

    /// The unwrapped value of `phi_mod_pi` (any representative); non-finite input returns
    /// `None` and leaves the state alone.
    pub fn push(&mut self, phi_mod_pi: f64) -> Option<f64> {
        if !phi_mod_pi.is_finite() {
            return None;
        }
        let out = match self.last {
            None => phi_mod_pi,
            Some(prev) => phi_mod_pi + PI * ((prev - phi_mod_pi) / PI).round(),
        };
        self.last = Some(out);
        Some(out)
    }

    /// The last unwrapped value.
    pub fn last(&self) -> Option<f64> {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwrapper_follows_the_axis_across_pi() {
        let mut u = AxisUnwrapper::new();
        let mut truth = 3.0;
        assert_eq!(u.push(truth), Some(3.0));
        for _ in 0..100 {
            truth += 0.05;
            let got = u.push(truth.rem_euclid(PI)).unwrap();
            assert!((got - truth).abs() < 1e-9);
        }
        assert_eq!(u.push(f64::NAN), None);
        assert!((u.last().unwrap() - truth).abs() < 1e-9);
    }
}
