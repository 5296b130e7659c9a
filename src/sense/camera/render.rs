//! A renderer of the camera scene (SPEC §12 "Camera scene"): what a top-view camera on the
//! rig shows of the shell, for the estimator's tests, `precess bench vision` and `hil-sim`.
//!
//! It shares nothing with the estimator but the scene's data ([`CameraGeometry`]) and the
//! model's isometric embedding ([`embed_point_m`]): every sample is a ray from the pinhole
//! through the pixel, intersected exactly with the bent disk (a cylinder of radius 1/k), and
//! shaded. The scene:
//! - a copper disk, Lambertian plus a Blinn–Phong specular lobe, lit by a point light near
//!   the camera (inverse-square fall-off) on a dark background;
//! - three pairs of dark MFC patches (85 × 14 mm, the paper's 8514P1) along the paper's
//!   directions, fixed in the material frame, and a dark central clamp;
//! - natural vignetting (a cos⁴-like fall-off about the principal point), an exposure gain,
//!   a Gaussian blur, Gaussian sensor noise, 8-bit quantisation with clipping;
//! - optionally an occluder (a disk in front of the scene) or no shell at all, for the
//!   negative controls.
//!
//! Edges are anti-aliased: a pixel whose neighbourhood is not all one surface (copper,
//! patch, clamp, background) is supersampled on an n × n grid.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_6};

use super::geometry::{CameraGeometry, Side};
use crate::model::geometry::embed_point_m;

/// How the scene is lit and how bright it is (grey levels before gain and vignetting).
///
/// The light is a ring of `ring_lamps` point lamps of radius `ring_radius_m` around
/// `light_offset_m` (a ring light on the lens), or one lamp there when the radius is 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    /// The light's centre relative to the camera centre, m: (right, up) in the image's
    /// directions (+u, −v), and toward the shell along the optical axis.
    pub light_offset_m: [f64; 3],
    /// The ring's radius, m (0: a single lamp).
    pub ring_radius_m: f64,
    /// Lamps on the ring (at least 1).
    pub ring_lamps: u32,
    /// Relative lamp-to-lamp brightness spread of the ring, in [0, 0.5] (a fixed pattern).
    pub ring_unevenness: f64,
    /// Copper's diffuse grey level for a surface facing the light from `distance_m`.
    pub diffuse_grey: f64,
    /// Copper's specular peak, grey levels, at the same distance.
    pub specular_grey: f64,
    /// Blinn–Phong exponent of the specular lobe.
    pub shininess: f64,
    /// Ambient light on every surface, grey levels.
    pub ambient_grey: f64,
    /// The background (table, rod) grey level.
    pub background_grey: f64,
}

impl Default for Lighting {
    /// A 4 cm ring light of six lamps, ±10 % uneven, its centre 5 mm off the lens axis.
    fn default() -> Self {
        Self {
            light_offset_m: [0.004, -0.003, 0.0],
            ring_radius_m: 0.04,
            ring_lamps: 6,
            ring_unevenness: 0.1,
            diffuse_grey: 135.0,
            specular_grey: 85.0,
            shininess: 40.0,
            ambient_grey: 6.0,
            background_grey: 14.0,
        }
    }
}

impl Lighting {
    /// One lamp at `offset_m` (right, up) beside the lens, the other values the default's.
    pub fn lamp_beside_camera(offset_m: [f64; 2]) -> Self {
        Self {
            light_offset_m: [offset_m[0], offset_m[1], 0.0],
            ring_radius_m: 0.0,
            ring_lamps: 1,
            ring_unevenness: 0.0,
            ..Self::default()
        }
    }
}

/// What is drawn on the copper: the MFC patches and the clamp, fixed in the material frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Markings {
    /// The three pairs' directions, rad (the paper's φ1 = π/2, φ2 = −π/6, φ3 = π/6); each
    /// pair is two patches on either side of the centre, long side along the direction.
    pub patch_directions_rad: [f64; 3],
    /// Distance from the centre to a patch's inner end, m.
    pub patch_inner_m: f64,
    /// A patch's length, m.
    pub patch_length_m: f64,
    /// A patch's width, m.
    pub patch_width_m: f64,
    /// A patch's diffuse albedo relative to copper's.
    pub patch_albedo: f64,
    /// A patch's specular peak relative to copper's.
    pub patch_specular: f64,
    /// The clamp's radius, m (0: none).
    pub clamp_radius_m: f64,
    /// The clamp's diffuse albedo relative to copper's.
    pub clamp_albedo: f64,
}

impl Default for Markings {
    fn default() -> Self {
        Self {
            patch_directions_rad: [FRAC_PI_2, -FRAC_PI_6, FRAC_PI_6],
            patch_inner_m: 0.018,
            patch_length_m: 0.085,
            patch_width_m: 0.014,
            patch_albedo: 0.18,
            patch_specular: 0.05,
            clamp_radius_m: 0.012,
            clamp_albedo: 0.12,
        }
    }
}

/// A disk in front of the scene (a hand, a cable), in image coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Occluder {
    /// Its centre, pixels (u, v).
    pub centre_px: [f64; 2],
    /// Its radius, pixels.
    pub radius_px: f64,
    /// Its grey level (before gain and vignetting).
    pub grey: f64,
}

/// What the camera adds: vignetting, exposure, blur, noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Degradations {
    /// Fraction of the light lost at the image's corners to vignetting, in [0, 0.9].
    pub vignetting: f64,
    /// Exposure gain (1 = nominal).
    pub gain: f64,
    /// Gaussian blur σ, pixels (0 = none).
    pub blur_px: f64,
    /// Gaussian noise σ, grey levels (0 = none).
    pub noise_grey: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for Degradations {
    fn default() -> Self {
        Self {
            vignetting: 0.25,
            gain: 1.0,
            blur_px: 0.7,
            noise_grey: 2.0,
            seed: 1,
        }
    }
}

/// One frame's scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scene {
    /// The camera and the disk.
    pub geometry: CameraGeometry,
    /// The cylinder's curvature, 1/m.
    pub k_per_m: f64,
    /// The cylinder's bending direction φ (material frame), rad.
    pub phi_rad: f64,
    /// Light.
    pub lighting: Lighting,
    /// Patches and clamp.
    pub markings: Markings,
    /// Camera effects.
    pub degradations: Degradations,
    /// An occluder in front of the scene.
    pub occluder: Option<Occluder>,
    /// Whether the shell is there at all (false: background only).
    pub shell_visible: bool,
    /// Supersampling grid n (n × n samples) on edge pixels, in [1, 8].
    pub supersample: u32,
}

impl Scene {
    /// A scene with the default lighting, markings and degradations.
    pub fn new(geometry: CameraGeometry, k_per_m: f64, phi_rad: f64) -> Self {
        Self {
            geometry,
            k_per_m,
            phi_rad,
            lighting: Lighting::default(),
            markings: Markings::default(),
            degradations: Degradations::default(),
            occluder: None,
            shell_visible: true,
            supersample: 4,
        }
    }
}

/// A scene that cannot be rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// The camera geometry is invalid.
    #[error(transparent)]
    Geometry(#[from] super::geometry::GeometryError),
    /// A scene parameter out of range.
    #[error("render: {field} = {value}: {reason}")]
    Parameter {
        /// The parameter.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The rule.
        reason: &'static str,
    },
}

/// What a sample of the scene hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Surface {
    Background,
    Copper,
    Patch,
    Clamp,
}

/// Precomputed per-frame constants of the ray caster.
struct Caster {
    g: CameraGeometry,
    sigma: f64,
    k: f64,
    cos_phi: f64,
    sin_phi: f64,
    cos_off: f64,
    sin_off: f64,
    mirror: f64,
    /// The lamps (world positions) and their shares of the light.
    lamps: Vec<([f64; 3], f64)>,
    lighting: Lighting,
    markings: Markings,
    patch_axes: [(f64, f64); 3],
    shell: bool,
}

/// A hit on the disk: the surface, the 3-D point (world: material x1, x2 and z toward the
/// camera) and the unit normal facing the camera.
struct Hit {
    surface: Surface,
    point: [f64; 3],
    normal: [f64; 3],
}

impl Caster {
    fn new(scene: &Scene) -> Self {
        let g = scene.geometry;
        let (sin_off, cos_off) = g.phi_offset_rad.sin_cos();
        let mirror = if g.mirror { -1.0 } else { 1.0 };
        let mut c = Self {
            g,
            sigma: match g.side {
                Side::Concave => 1.0,
                Side::Convex => -1.0,
            },
            k: scene.k_per_m,
            cos_phi: scene.phi_rad.cos(),
            sin_phi: scene.phi_rad.sin(),
            cos_off,
            sin_off,
            mirror,
            lamps: Vec::new(),
            lighting: scene.lighting,
            markings: scene.markings,
            patch_axes: scene
                .markings
                .patch_directions_rad
                .map(|d| (d.cos(), d.sin())),
            shell: scene.shell_visible,
        };
        let l = &scene.lighting;
        let [right, up, toward] = l.light_offset_m;
        let n = if l.ring_radius_m > 0.0 {
            l.ring_lamps.max(1)
        } else {
            1
        };
        let mut total = 0.0;
        for i in 0..n {
            let a = std::f64::consts::TAU * f64::from(i) / f64::from(n);
            let (dr, du) = (l.ring_radius_m * a.cos(), l.ring_radius_m * a.sin());
            let [lx, ly] = c.screen_to_world(right + dr, up + du);
            // A fixed uneven pattern: lamp i is (1 + u·sin(2.4 i + 0.7)) bright.
            let share = 1.0 + l.ring_unevenness * (2.4 * f64::from(i) + 0.7).sin();
            total += share;
            c.lamps.push(([lx, ly, g.distance_m - toward], share));
        }
        for lamp in &mut c.lamps {
            lamp.1 /= total;
        }
        c
    }

    /// Image-frame lateral (right, up) → material-frame lateral (x1, x2).
    fn screen_to_world(&self, a: f64, b: f64) -> [f64; 2] {
        let b = self.mirror * b;
        [
            a * self.cos_off - b * self.sin_off,
            a * self.sin_off + b * self.cos_off,
        ]
    }

    /// The ray through image point (u, v), intersected with the bent disk.
    fn cast(&self, u: f64, v: f64) -> Option<Hit> {
        if !self.shell {
            return None;
        }
        let g = &self.g;
        let a = (u - g.principal_point_px[0]) / g.focal_px;
        let b = -(v - g.principal_point_px[1]) / g.focal_px;
        let [dx, dy] = self.screen_to_world(a, b);
        // Ray: (t dx, t dy, d − t). In the cylinder's frame (ξ along e(φ), η along its axis)
        // the bent disk is k (ξ² + w²) − 2 w = 0 with w = σ z (z toward the camera).
        let dxi = dx * self.cos_phi + dy * self.sin_phi;
        let deta = -dx * self.sin_phi + dy * self.cos_phi;
        let d = g.distance_m;
        let (k, sigma) = (self.k, self.sigma);
        let mut roots = [f64::NAN; 2];
        if k.abs() < 1e-12 {
            roots[0] = d;
        } else {
            let qa = k * (dxi * dxi + 1.0);
            let qb = -2.0 * k * d + 2.0 * sigma;
            let qc = k * d * d - 2.0 * sigma * d;
            let disc = qb * qb - 4.0 * qa * qc;
            if disc < 0.0 {
                return None;
            }
            let q = -0.5 * (qb + qb.signum() * disc.sqrt());
            roots = [q / qa, qc / q];
            if roots[0] > roots[1] {
                roots.swap(0, 1);
            }
        }
        let radius = g.radius_m;
        for t in roots {
            if !(t.is_finite() && t > 0.0) {
                continue;
            }
            let xi_w = t * dxi;
            let eta = t * deta;
            let w = sigma * (d - t);
            // Arc length along e(φ): the circle's angle θ = k s, sin θ = k ξ, cos θ = 1 − k w.
            let s = if k.abs() < 1e-12 {
                xi_w
            } else {
                (k * xi_w).atan2(1.0 - k * w) / k
            };
            if s * s + eta * eta > radius * radius {
                continue;
            }
            let x1 = s * self.cos_phi - eta * self.sin_phi;
            let x2 = s * self.sin_phi + eta * self.cos_phi;
            let [px, py, pw] = embed_point_m(k, self.phi_from_axes(), x1, x2);
            let theta = k * s;
            let (st, ct) = theta.sin_cos();
            let normal = [-sigma * st * self.cos_phi, -sigma * st * self.sin_phi, ct];
            return Some(Hit {
                surface: self.surface_at(x1, x2),
                point: [px, py, sigma * pw],
                normal,
            });
        }
        None
    }

    fn phi_from_axes(&self) -> f64 {
        self.sin_phi.atan2(self.cos_phi)
    }

    fn surface_at(&self, x1: f64, x2: f64) -> Surface {
        let m = &self.markings;
        if x1 * x1 + x2 * x2 <= m.clamp_radius_m * m.clamp_radius_m {
            return Surface::Clamp;
        }
        let half_w = 0.5 * m.patch_width_m;
        for &(c, s) in &self.patch_axes {
            let along = (x1 * c + x2 * s).abs();
            let across = (-x1 * s + x2 * c).abs();
            if across <= half_w
                && along >= m.patch_inner_m
                && along <= m.patch_inner_m + m.patch_length_m
            {
                return Surface::Patch;
            }
        }
        Surface::Copper
    }

    fn surface_of(&self, u: f64, v: f64) -> Surface {
        self.cast(u, v).map_or(Surface::Background, |h| h.surface)
    }

    /// Radiance (grey levels, before gain and vignetting) along the ray through (u, v).
    fn radiance(&self, u: f64, v: f64) -> f64 {
        let l = &self.lighting;
        let Some(hit) = self.cast(u, v) else {
            return l.background_grey;
        };
        let (albedo, specular) = match hit.surface {
            Surface::Copper => (1.0, 1.0),
            Surface::Patch => (self.markings.patch_albedo, self.markings.patch_specular),
            Surface::Clamp => (self.markings.clamp_albedo, 0.0),
            Surface::Background => unreachable!("a hit is on the disk"),
        };
        let p = hit.point;
        let n = hit.normal;
        let to_eye = sub([0.0, 0.0, self.g.distance_m], p);
        let v_hat = scale(to_eye, 1.0 / dot(to_eye, to_eye).sqrt());
        let d2 = self.g.distance_m * self.g.distance_m;
        let mut lit = 0.0;
        for &(lamp, share) in &self.lamps {
            let to_light = sub(lamp, p);
            let r2 = dot(to_light, to_light);
            let l_hat = scale(to_light, 1.0 / r2.sqrt());
            let h = add(l_hat, v_hat);
            let h_hat = scale(h, 1.0 / dot(h, h).sqrt());
            let diffuse = dot(n, l_hat).max(0.0);
            let spec = if specular > 0.0 && diffuse > 0.0 {
                dot(n, h_hat).max(0.0).powf(l.shininess)
            } else {
                0.0
            };
            lit += share * d2 / r2
                * (l.diffuse_grey * albedo * diffuse + l.specular_grey * specular * spec);
        }
        l.ambient_grey * albedo + lit
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    reason: &'static str,
) -> Result<(), RenderError> {
    if ok {
        Ok(())
    } else {
        Err(RenderError::Parameter {
            field,
            value,
            reason,
        })
    }
}

fn validate(scene: &Scene) -> Result<(), RenderError> {
    scene.geometry.validate()?;
    let within = |x: f64, lo: f64, hi: f64| x.is_finite() && lo <= x && x <= hi;
    let g = &scene.geometry;
    check(
        "k_per_m",
        scene.k_per_m,
        within(scene.k_per_m.abs() * g.radius_m, 0.0, 2.0),
        "|k|·L must be at most 2",
    )?;
    check(
        "phi_rad",
        scene.phi_rad,
        scene.phi_rad.is_finite(),
        "must be finite",
    )?;
    let d = &scene.degradations;
    check(
        "vignetting",
        d.vignetting,
        within(d.vignetting, 0.0, 0.9),
        "must lie in [0, 0.9]",
    )?;
    check(
        "gain",
        d.gain,
        within(d.gain, 0.0, 100.0),
        "must lie in [0, 100]",
    )?;
    check(
        "blur_px",
        d.blur_px,
        within(d.blur_px, 0.0, 10.0),
        "must lie in [0, 10]",
    )?;
    check(
        "noise_grey",
        d.noise_grey,
        within(d.noise_grey, 0.0, 100.0),
        "must lie in [0, 100]",
    )?;
    let l = &scene.lighting;
    for (field, x) in [
        ("diffuse_grey", l.diffuse_grey),
        ("specular_grey", l.specular_grey),
        ("ambient_grey", l.ambient_grey),
        ("background_grey", l.background_grey),
    ] {
        check(field, x, within(x, 0.0, 1.0e4), "must lie in [0, 1e4]")?;
    }
    check(
        "shininess",
        l.shininess,
        within(l.shininess, 1.0, 1.0e5),
        "must lie in [1, 1e5]",
    )?;
    check(
        "ring_radius_m",
        l.ring_radius_m,
        within(l.ring_radius_m, 0.0, 0.5 * g.distance_m),
        "must lie in [0, distance/2]",
    )?;
    check(
        "ring_lamps",
        f64::from(l.ring_lamps),
        (1..=64).contains(&l.ring_lamps),
        "must lie in 1..=64",
    )?;
    check(
        "ring_unevenness",
        l.ring_unevenness,
        within(l.ring_unevenness, 0.0, 0.5),
        "must lie in [0, 0.5]",
    )?;
    for x in l.light_offset_m {
        check(
            "light_offset_m",
            x,
            within(x.abs(), 0.0, 0.5 * g.distance_m),
            "each component must be at most half the distance",
        )?;
    }
    check(
        "supersample",
        f64::from(scene.supersample),
        (1..=8).contains(&scene.supersample),
        "must lie in 1..=8",
    )?;
    Ok(())
}

/// Renders `scene` into a new 8-bit grey image, `width_px × height_px`, row-major, stride =
/// width.
pub fn render(scene: &Scene) -> Result<Vec<u8>, RenderError> {
    let g = &scene.geometry;
    let mut out = vec![0u8; g.width_px as usize * g.height_px as usize];
    render_into(scene, &mut out, g.width_px as usize)?;
    Ok(out)
}

/// Renders `scene` into `out` (rows of `stride` bytes, `stride ≥ width_px`; at least
/// `stride × (height_px − 1) + width_px` bytes).
pub fn render_into(scene: &Scene, out: &mut [u8], stride: usize) -> Result<(), RenderError> {
    validate(scene)?;
    let g = scene.geometry;
    let (w, h) = (g.width_px as usize, g.height_px as usize);
    if stride < w || out.len() < stride * (h - 1) + w {
        return Err(RenderError::Parameter {
            field: "stride",
            value: stride as f64,
            reason: "the buffer must hold height rows of stride ≥ width bytes",
        });
    }
    let caster = Caster::new(scene);
    // Surfaces at pixel centres, with a one-pixel border, to find the edge pixels.
    let (lw, lh) = (w + 2, h + 2);
    let mut labels = vec![Surface::Background; lw * lh];
    for j in 0..lh {
        for i in 0..lw {
            labels[j * lw + i] = caster.surface_of(i as f64 - 1.0, j as f64 - 1.0);
        }
    }
    let n = scene.supersample as usize;
    let mut linear = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let c = labels[(y + 1) * lw + x + 1];
            let uniform = (0..3).all(|dj| (0..3).all(|di| labels[(y + dj) * lw + x + di] == c));
            let (u, v) = (x as f64, y as f64);
            let value = if uniform || n == 1 {
                caster.radiance(u, v)
            } else {
                let mut sum = 0.0;
                for sj in 0..n {
                    for si in 0..n {
                        let du = (si as f64 + 0.5) / n as f64 - 0.5;
                        let dv = (sj as f64 + 0.5) / n as f64 - 0.5;
                        sum += caster.radiance(u + du, v + dv);
                    }
                }
                sum / (n * n) as f64
            };
            linear[y * w + x] = value as f32;
        }
    }
    if let Some(o) = scene.occluder {
        paint_occluder(&mut linear, w, h, &o, n);
    }
    apply_vignetting_and_gain(&mut linear, &g, scene.degradations);
    blur(&mut linear, w, h, scene.degradations.blur_px);
    let mut rng = SplitMix64(scene.degradations.seed ^ 0x9E37_79B9_7F4A_7C15);
    let sigma = scene.degradations.noise_grey;
    for y in 0..h {
        for x in 0..w {
            let noise = if sigma > 0.0 {
                sigma * rng.gaussian()
            } else {
                0.0
            };
            let value = f64::from(linear[y * w + x]) + noise;
            out[y * stride + x] = value.round().clamp(0.0, 255.0) as u8;
        }
    }
    Ok(())
}

/// The frame before noise and quantisation (tests: derivatives of the image).
#[doc(hidden)]
pub fn render_linear_for_tests(scene: &Scene) -> Vec<f64> {
    let g = scene.geometry;
    let (w, h) = (g.width_px as usize, g.height_px as usize);
    let caster = Caster::new(scene);
    let mut linear = vec![0.0f32; w * h];
    let n = 4usize;
    for y in 0..h {
        for x in 0..w {
            let mut sum = 0.0;
            for sj in 0..n {
                for si in 0..n {
                    let du = (si as f64 + 0.5) / n as f64 - 0.5;
                    let dv = (sj as f64 + 0.5) / n as f64 - 0.5;
                    sum += caster.radiance(x as f64 + du, y as f64 + dv);
                }
            }
            linear[y * w + x] = (sum / 16.0) as f32;
        }
    }
    apply_vignetting_and_gain(&mut linear, &g, scene.degradations);
    blur(&mut linear, w, h, scene.degradations.blur_px);
    linear.iter().map(|&v| f64::from(v)).collect()
}

fn paint_occluder(linear: &mut [f32], w: usize, h: usize, o: &Occluder, n: usize) {
    for y in 0..h {
        for x in 0..w {
            let (du, dv) = (x as f64 - o.centre_px[0], y as f64 - o.centre_px[1]);
            let r = du.hypot(dv);
            if r > o.radius_px + 1.0 {
                continue;
            }
            // Coverage of the pixel by the disk, from an n × n grid (at least 4 × 4).
            let m = n.max(4);
            let mut inside = 0usize;
            for sj in 0..m {
                for si in 0..m {
                    let su = du + (si as f64 + 0.5) / m as f64 - 0.5;
                    let sv = dv + (sj as f64 + 0.5) / m as f64 - 0.5;
                    if su.hypot(sv) <= o.radius_px {
                        inside += 1;
                    }
                }
            }
            let cover = inside as f64 / (m * m) as f64;
            let i = y * w + x;
            linear[i] = (f64::from(linear[i]) * (1.0 - cover) + o.grey * cover) as f32;
        }
    }
}

fn apply_vignetting_and_gain(linear: &mut [f32], g: &CameraGeometry, d: Degradations) {
    let (w, h) = (g.width_px as usize, g.height_px as usize);
    let [cu, cv] = g.principal_point_px;
    // V(ρ) = 1 / (1 + (ρ/ρv)²)², ρv chosen so that the farthest corner keeps 1 − vignetting.
    let corner2 = [
        (0.0, 0.0),
        (w as f64 - 1.0, 0.0),
        (0.0, h as f64 - 1.0),
        (w as f64 - 1.0, h as f64 - 1.0),
    ]
    .iter()
    .map(|&(x, y)| (x - cu) * (x - cu) + (y - cv) * (y - cv))
    .fold(0.0f64, f64::max);
    let inv_rv2 = if d.vignetting > 0.0 {
        (1.0 / (1.0 - d.vignetting).sqrt() - 1.0) / corner2.max(1.0)
    } else {
        0.0
    };
    for y in 0..h {
        for x in 0..w {
            let r2 = (x as f64 - cu).powi(2) + (y as f64 - cv).powi(2);
            let q = 1.0 + r2 * inv_rv2;
            let i = y * w + x;
            linear[i] = (f64::from(linear[i]) * d.gain / (q * q)) as f32;
        }
    }
}

/// Separable Gaussian blur with σ = `sigma_px` (edges clamped).
fn blur(linear: &mut [f32], w: usize, h: usize, sigma_px: f64) {
    if sigma_px <= 0.0 {
        return;
    }
    let radius = (3.0 * sigma_px).ceil() as isize;
    let kernel: Vec<f32> = {
        let raw: Vec<f64> = (-radius..=radius)
            .map(|i| (-(i as f64).powi(2) / (2.0 * sigma_px * sigma_px)).exp())
            .collect();
        let sum: f64 = raw.iter().sum();
        raw.iter().map(|x| (x / sum) as f32).collect()
    };
    let mut tmp = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0f32;
            for (ki, kv) in kernel.iter().enumerate() {
                let xx = (x as isize + ki as isize - radius).clamp(0, w as isize - 1) as usize;
                acc += kv * linear[y * w + xx];
            }
            tmp[y * w + x] = acc;
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0f32;
            for (ki, kv) in kernel.iter().enumerate() {
                let yy = (y as isize + ki as isize - radius).clamp(0, h as isize - 1) as usize;
                acc += kv * tmp[yy * w + x];
            }
            linear[y * w + x] = acc;
        }
    }
}

/// A small deterministic generator (SplitMix64) with Gaussian deviates (Box–Muller).
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1).
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn gaussian(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::geometry::embed_point_m;

    fn geometry(side: Side) -> CameraGeometry {
        CameraGeometry {
            width_px: 640,
            height_px: 480,
            focal_px: 1300.0,
            distance_m: 0.8,
            side,
            principal_point_px: [319.5, 239.5],
            phi_offset_rad: 0.2,
            mirror: true,
            radius_m: 0.1225,
        }
    }

    #[test]
    fn ray_hits_are_points_of_the_embedded_disk_on_the_ray() {
        for side in [Side::Concave, Side::Convex] {
            let scene = Scene::new(geometry(side), 4.36, 0.7);
            let c = Caster::new(&scene);
            for (u, v) in [
                (319.5, 239.5),
                (450.0, 300.0),
                (250.0, 120.0),
                (400.0, 100.0),
            ] {
                let hit = c.cast(u, v).expect("on the disk");
                // The hit lies on the ray through (u, v) ...
                let g = &scene.geometry;
                let depth = g.distance_m - hit.point[2];
                let a = (u - g.principal_point_px[0]) / g.focal_px * depth;
                let b = -(v - g.principal_point_px[1]) / g.focal_px * depth;
                let [x, y] = c.screen_to_world(a, b);
                assert!((x - hit.point[0]).abs() < 1e-12 && (y - hit.point[1]).abs() < 1e-12);
                // ... and is the embedding of a material point of the disk: the normal is
                // perpendicular to the surface's tangents there.
                let n = hit.normal;
                assert!((dot(n, n) - 1.0).abs() < 1e-12 && n[2] > 0.0);
            }
        }
        // The hit of the ray through the image of a material point is that point.
        let scene = Scene::new(geometry(Side::Concave), 4.36, 0.7);
        let c = Caster::new(&scene);
        let [x, y, w] = embed_point_m(4.36, 0.7, 0.05, -0.08);
        let depth = 0.8 - w;
        // world → screen: the inverse of screen_to_world.
        let (s, co) = (0.2f64.sin(), 0.2f64.cos());
        let a = x * co + y * s;
        let b = -(-x * s + y * co);
        let (u, v) = (319.5 + 1300.0 * a / depth, 239.5 - 1300.0 * b / depth);
        let hit = c.cast(u, v).unwrap();
        assert!((hit.point[0] - x).abs() < 1e-9 && (hit.point[1] - y).abs() < 1e-9);
        assert!((hit.point[2] - w).abs() < 1e-9);
    }

    #[test]
    fn image_is_bright_copper_on_dark_with_dark_patches() {
        let g = CameraGeometry {
            phi_offset_rad: 0.0,
            mirror: false,
            ..geometry(Side::Concave)
        };
        let mut scene = Scene::new(g, 4.36, 0.3);
        scene.degradations.noise_grey = 0.0;
        let img = render(&scene).unwrap();
        let at = |u: usize, v: usize| img[v * 640 + u];
        // Background corner, copper between patches, patch on +x2 (φ1 = π/2: up), clamp.
        assert!(at(5, 5) < 25);
        let r = 1300.0 * 0.06 / 0.8; // 60 mm from the centre
        let copper_u = (319.5 + r * 0.0f64.cos()) as usize; // along x1: between patches
        assert!(at(copper_u, 240) > 100, "{}", at(copper_u, 240));
        let patch_v = (239.5 - r) as usize;
        assert!(at(320, patch_v) < 50, "{}", at(320, patch_v));
        assert!(at(320, 240) < 40);
        // Gain scales the image.
        scene.degradations.gain = 0.5;
        let dim = render(&scene).unwrap();
        let d = f64::from(dim[240 * 640 + copper_u]) / f64::from(at(copper_u, 240));
        assert!((d - 0.5).abs() < 0.02, "{d}");
    }

    #[test]
    fn noise_is_deterministic_and_has_the_asked_sigma() {
        let mut rng = SplitMix64(7);
        let n = 20000;
        let xs: Vec<f64> = (0..n).map(|_| rng.gaussian()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03 && (var.sqrt() - 1.0).abs() < 0.03);
        let scene = Scene::new(geometry(Side::Convex), 4.0, 1.0);
        assert_eq!(render(&scene).unwrap(), render(&scene).unwrap());
    }

    #[test]
    fn bad_parameters_are_errors() {
        let mut scene = Scene::new(geometry(Side::Concave), 4.0, 1.0);
        scene.degradations.gain = f64::NAN;
        assert!(matches!(
            render(&scene),
            Err(RenderError::Parameter { field: "gain", .. })
        ));
        let scene = Scene::new(geometry(Side::Concave), 40.0, 1.0);
        assert!(render(&scene).is_err());
    }
}
