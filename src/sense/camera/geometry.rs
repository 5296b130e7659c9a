//! The camera scene's geometry as the estimator sees it (SPEC §12 "Camera scene"): a pinhole
//! camera on the shell's axis, `distance_m` from the clamped centre, looking at the disk of
//! radius L bent isometrically into the cylinder `k e(φ)⊗e(φ)`
//! ([`crate::model::geometry::embed_point_m`]).
//!
//! Frames and conventions:
//! - the *material frame* (x1, x2) is the flat disk's; the third axis w is the transverse
//!   displacement of `embed_point_m` (the rim of a k > 0 cylinder has w > 0);
//! - the camera sees the face `side`: `concave` means the camera is on the w > 0 side (the
//!   rim rises toward it), `convex` on the w < 0 side. The depth of a point seen from the
//!   camera is `distance_m − σ·w` with σ = +1 (concave) or −1 (convex);
//! - *image coordinates* (u, v) are pixels, u to the right, v down, the pixel centre of the
//!   top-left pixel at (0, 0); *image angles* are measured from +u toward −v (counter-clockwise
//!   on the screen);
//! - a material direction at angle ψ appears at the image angle `s·(ψ − phi_offset_rad)`, with
//!   s = −1 when `mirror`, else +1. So with `phi_offset_rad = 0` and no mirror, image +u is
//!   x1 and image −v is x2 (SPEC §12), and in general the shell's φ is
//!   `phi_offset_rad + s·φ_image`. The lateral mapping is the same for both sides; a camera
//!   that looks at the convex face from below sees the material frame mirrored, which is
//!   what `mirror = true` is for (`precess identify camera` finds it).

use crate::model::geometry::embed_point_m;

/// Which face of the shell the camera sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The camera is on the side the rim rises toward (w > 0 for k > 0).
    #[default]
    Concave,
    /// The camera is on the other side.
    Convex,
}

impl Side {
    /// σ: +1 for the concave side, −1 for the convex side (depth = distance − σ·w).
    pub fn sign(self) -> f64 {
        match self {
            Side::Concave => 1.0,
            Side::Convex => -1.0,
        }
    }

    /// The config spelling, `concave` or `convex`.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Concave => "concave",
            Side::Convex => "convex",
        }
    }
}

/// A camera geometry that cannot be used: the field and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("camera geometry: {field} = {value}: {reason}")]
pub struct GeometryError {
    /// The field (the `[camera]` key, or `radius_m` for the shell's radius).
    pub field: &'static str,
    /// The bad value, as text.
    pub value: String,
    /// The rule it breaks.
    pub reason: &'static str,
}

/// Smallest and largest image side accepted, pixels.
pub const IMAGE_SIDE_RANGE_PX: (u32, u32) = (16, 8192);

/// The camera and the disk (SPEC §12 `[camera]` plus `[shell] radius_m`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraGeometry {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Pinhole focal length, pixels.
    pub focal_px: f64,
    /// Camera centre to the shell's clamped centre, along the optical axis, m.
    pub distance_m: f64,
    /// The face the camera sees.
    pub side: Side,
    /// Where the clamped centre appears, pixels (u, v).
    pub principal_point_px: [f64; 2],
    /// The material angle of image +u (see the module doc), rad.
    pub phi_offset_rad: f64,
    /// The image shows the material frame mirrored.
    pub mirror: bool,
    /// The disk's radius L, m.
    pub radius_m: f64,
}

impl CameraGeometry {
    /// The default principal point of a `width × height` image: its centre,
    /// `((w − 1)/2, (h − 1)/2)`.
    pub fn image_centre_px(width_px: u32, height_px: u32) -> [f64; 2] {
        [
            (f64::from(width_px) - 1.0) / 2.0,
            (f64::from(height_px) - 1.0) / 2.0,
        ]
    }

    /// Checks every field (containment, so NaN fails): image sides in [16, 8192] px, focal
    /// length in (0, 10⁶] px, radius in (0, 10] m, the camera beyond the highest point a
    /// bent disk can reach (distance > L, at most 1000 m), the principal point inside the
    /// image, a finite offset.
    pub fn validate(&self) -> Result<(), GeometryError> {
        let (lo, hi) = IMAGE_SIDE_RANGE_PX;
        let fail = |field, value: String, reason| {
            Err(GeometryError {
                field,
                value,
                reason,
            })
        };
        if !(lo..=hi).contains(&self.width_px) {
            return fail(
                "width_px",
                self.width_px.to_string(),
                "must lie in [16, 8192] pixels",
            );
        }
        if !(lo..=hi).contains(&self.height_px) {
            return fail(
                "height_px",
                self.height_px.to_string(),
                "must lie in [16, 8192] pixels",
            );
        }
        if !(self.focal_px.is_finite() && self.focal_px > 0.0 && self.focal_px <= 1.0e6) {
            return fail(
                "focal_px",
                self.focal_px.to_string(),
                "must lie in (0, 1e6] pixels",
            );
        }
        if !(self.radius_m.is_finite() && self.radius_m > 0.0 && self.radius_m <= 10.0) {
            return fail(
                "radius_m",
                self.radius_m.to_string(),
                "must lie in (0, 10] m",
            );
        }
        if !(self.distance_m.is_finite()
            && self.distance_m > self.radius_m
            && self.distance_m <= 1000.0)
        {
            return fail(
                "distance_m",
                self.distance_m.to_string(),
                "must be finite, above the shell's radius (the rim of a bent disk rises by up \
                 to 0.7 L toward the camera) and at most 1000 m",
            );
        }
        let [cu, cv] = self.principal_point_px;
        let (w, h) = (f64::from(self.width_px), f64::from(self.height_px));
        if !(cu.is_finite() && (0.0..=w - 1.0).contains(&cu)) {
            return fail(
                "principal_point_px[0]",
                cu.to_string(),
                "must lie inside the image, in [0, width_px − 1]",
            );
        }
        if !(cv.is_finite() && (0.0..=h - 1.0).contains(&cv)) {
            return fail(
                "principal_point_px[1]",
                cv.to_string(),
                "must lie inside the image, in [0, height_px − 1]",
            );
        }
        if !(self.phi_offset_rad.is_finite() && self.phi_offset_rad.abs() <= 1.0e3) {
            return fail(
                "phi_offset_rad",
                self.phi_offset_rad.to_string(),
                "must be finite, |x| ≤ 1000 rad",
            );
        }
        Ok(())
    }

    /// s: −1 when mirrored, else +1.
    pub fn mirror_sign(&self) -> f64 {
        if self.mirror { -1.0 } else { 1.0 }
    }

    /// The radius of the flat disk's image, pixels: `f·L/d`. It is also exactly the image
    /// radius of the bent disk's rim in the direction of the cylinder's axis (there w = 0).
    pub fn flat_radius_px(&self) -> f64 {
        self.focal_px * self.radius_m / self.distance_m
    }

    /// The image angle at which the material angle `phi_rad` appears.
    pub fn image_angle_of(&self, phi_rad: f64) -> f64 {
        self.mirror_sign() * (phi_rad - self.phi_offset_rad)
    }

    /// The material angle shown at the image angle `image_rad` (inverse of
    /// [`image_angle_of`](Self::image_angle_of)).
    pub fn material_angle_of(&self, image_rad: f64) -> f64 {
        self.phi_offset_rad + self.mirror_sign() * image_rad
    }

    /// The image position (u, v) of the point at material-frame lateral position (x1, x2) and
    /// transverse displacement w, pixels; `None` at or behind the camera's plane.
    pub fn project(&self, x1_m: f64, x2_m: f64, w_m: f64) -> Option<[f64; 2]> {
        let depth = self.distance_m - self.side.sign() * w_m;
        if depth.is_nan() || depth <= 1e-9 {
            return None;
        }
        let (s, c) = self.phi_offset_rad.sin_cos();
        // Rotate the material frame by −offset, then mirror the second axis.
        let a = x1_m * c + x2_m * s;
        let b = self.mirror_sign() * (-x1_m * s + x2_m * c);
        let scale = self.focal_px / depth;
        Some([
            self.principal_point_px[0] + scale * a,
            self.principal_point_px[1] - scale * b,
        ])
    }

    /// The image position of the material point (x1, x2) of the disk bent into the cylinder
    /// (k, φ), pixels.
    pub fn project_material(
        &self,
        k_per_m: f64,
        phi_rad: f64,
        x1_m: f64,
        x2_m: f64,
    ) -> Option<[f64; 2]> {
        let [x, y, w] = embed_point_m(k_per_m, phi_rad, x1_m, x2_m);
        self.project(x, y, w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> CameraGeometry {
        CameraGeometry {
            width_px: 640,
            height_px: 480,
            focal_px: 1300.0,
            distance_m: 0.8,
            side: Side::Concave,
            principal_point_px: [319.5, 239.5],
            phi_offset_rad: 0.0,
            mirror: false,
            radius_m: 0.1225,
        }
    }

    #[test]
    fn axes_follow_the_spec_convention() {
        let g = paper();
        // x1 to the right (+u), x2 up (−v), at the flat disk's scale f/d.
        let p = g.project(0.1, 0.0, 0.0).unwrap();
        assert!((p[0] - (319.5 + 1300.0 * 0.1 / 0.8)).abs() < 1e-9 && p[1] == 239.5);
        let q = g.project(0.0, 0.1, 0.0).unwrap();
        assert!(q[0] == 319.5 && (q[1] - (239.5 - 162.5)).abs() < 1e-9);
        // A point raised toward the camera (concave side) is magnified; seen from the
        // convex side, pushed away.
        let up = g.project(0.1, 0.0, 0.02).unwrap();
        assert!((up[0] - (319.5 + 1300.0 * 0.1 / 0.78)).abs() < 1e-9);
        let convex = CameraGeometry {
            side: Side::Convex,
            ..g
        };
        let down = convex.project(0.1, 0.0, 0.02).unwrap();
        assert!((down[0] - (319.5 + 1300.0 * 0.1 / 0.82)).abs() < 1e-9);
    }

    #[test]
    fn offset_and_mirror_map_angles_both_ways() {
        for mirror in [false, true] {
            let g = CameraGeometry {
                phi_offset_rad: 0.3,
                mirror,
                ..paper()
            };
            for psi in [-1.0f64, 0.0, 0.4, 2.0] {
                let p = g.project(0.1 * psi.cos(), 0.1 * psi.sin(), 0.0).unwrap();
                let img = (-(p[1] - 239.5)).atan2(p[0] - 319.5);
                let want = g.image_angle_of(psi);
                let d = (img - want).rem_euclid(std::f64::consts::TAU);
                assert!(d.min(std::f64::consts::TAU - d) < 1e-12, "{mirror} {psi}");
                let back = g.material_angle_of(img) - psi;
                let b = back.rem_euclid(std::f64::consts::TAU);
                assert!(b.min(std::f64::consts::TAU - b) < 1e-12);
            }
        }
    }

    #[test]
    fn concave_outline_is_nearly_circular_at_the_papers_distance() {
        // NOTES, third stage: kL ≈ 0.53, foreshortening sin kL/kL ≈ 0.954 nearly cancelled by
        // the raised rim's magnification: ≈ 0.7 % from the concave side, ≈ 8 % convex.
        let g = paper();
        let k = 3.28 * 1.329;
        let r = |g: &CameraGeometry, psi: f64| {
            let p = g
                .project_material(k, 0.0, 0.1225 * psi.cos(), 0.1225 * psi.sin())
                .unwrap();
            (p[0] - 319.5).hypot(p[1] - 239.5)
        };
        let ell = |g: &CameraGeometry| 1.0 - r(g, 0.0) / r(g, std::f64::consts::FRAC_PI_2);
        let concave = ell(&g);
        let convex = ell(&CameraGeometry {
            side: Side::Convex,
            ..g
        });
        assert!((0.004..0.010).contains(&concave), "{concave}");
        assert!((0.06..0.10).contains(&convex), "{convex}");
        // Across the axis the rim stays at w = 0: exactly f L / d.
        assert!((r(&g, std::f64::consts::FRAC_PI_2) - g.flat_radius_px()).abs() < 1e-9);
    }

    #[test]
    fn validation_names_the_field() {
        let bad = CameraGeometry {
            distance_m: 0.1,
            ..paper()
        };
        assert_eq!(bad.validate().unwrap_err().field, "distance_m");
        let bad = CameraGeometry {
            focal_px: f64::NAN,
            ..paper()
        };
        assert_eq!(bad.validate().unwrap_err().field, "focal_px");
        let bad = CameraGeometry {
            principal_point_px: [700.0, 10.0],
            ..paper()
        };
        assert_eq!(bad.validate().unwrap_err().field, "principal_point_px[0]");
        assert!(paper().validate().is_ok());
    }
}
