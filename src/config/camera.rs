//! `[camera]` (SPEC §12): the top-view camera — `precess track`, `precess identify camera`
//! (and the online camera source and `hil-sim`'s rendered frames).
//!
//! Required: `width_px`, `height_px`, `focal_px`, `distance_m`. Defaults: `side = "concave"`,
//! `principal_point_px` = the image centre `((w − 1)/2, (h − 1)/2)`, `phi_offset_rad = 0`
//! (a number or an angle string such as `"pi/6"`), `mirror = false`. The checks are those of
//! [`CameraGeometry::validate`] with the shell's radius, reported with the key and its file.
//!
//! [`CameraSetup::load`] reads a config for the commands that need only `[shell]` and
//! `[camera]`: an `include` of `paper.toml` plus a `[camera]` table is enough.

use std::path::Path;

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

use super::{Config, ConfigError, FsResolver, Provenance, ShellConfig, source};
use crate::sense::camera::{CameraGeometry, Side};

/// `[camera]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Pinhole focal length, pixels.
    pub focal_px: f64,
    /// Camera centre to the shell's clamped centre, on the optical axis, m.
    pub distance_m: f64,
    /// The face the camera sees (default concave).
    #[serde(default)]
    pub side: Side,
    /// Where the clamped centre appears, pixels (default: the image centre).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub principal_point_px: Option<[f64; 2]>,
    /// The material angle of image +u, rad (default 0; `identify camera` finds it).
    #[serde(default)]
    pub phi_offset_rad: f64,
    /// The image shows the material frame mirrored (default false).
    #[serde(default)]
    pub mirror: bool,
}

impl CameraConfig {
    /// The geometry the estimator and the renderer use, with the shell's radius.
    pub fn geometry(&self, radius_m: f64) -> CameraGeometry {
        CameraGeometry {
            width_px: self.width_px,
            height_px: self.height_px,
            focal_px: self.focal_px,
            distance_m: self.distance_m,
            side: self.side,
            principal_point_px: self
                .principal_point_px
                .unwrap_or_else(|| CameraGeometry::image_centre_px(self.width_px, self.height_px)),
            phi_offset_rad: self.phi_offset_rad,
            mirror: self.mirror,
            radius_m,
        }
    }
}

/// Angle strings at `camera.phi_offset_rad`.
pub(super) fn convert_angles(table: &mut Table, prov: &Provenance) -> Result<(), ConfigError> {
    if let Some(Value::Table(camera)) = table.get_mut("camera")
        && let Some(v) = camera.get_mut("phi_offset_rad")
    {
        super::convert_angle(v, "camera.phi_offset_rad", prov)?;
    }
    Ok(())
}

/// Checks `[camera]` against the shell's radius (after `[shell]` was checked).
pub(super) fn validate(c: &Config) -> Result<(), ConfigError> {
    let Some(cam) = &c.camera else {
        return Ok(());
    };
    validate_camera(cam, c.shell.radius_m, &c.provenance)
}

fn validate_camera(
    cam: &CameraConfig,
    radius_m: f64,
    prov: &Provenance,
) -> Result<(), ConfigError> {
    cam.geometry(radius_m).validate().map_err(|e| {
        let key = if e.field == "radius_m" {
            "shell.radius_m".to_owned()
        } else {
            format!("camera.{}", e.field)
        };
        let reason = if e.field == "distance_m" {
            format!("{} (shell.radius_m = {radius_m})", e.reason)
        } else {
            e.reason.to_owned()
        };
        ConfigError::Invalid {
            file: prov.file_of(&key).to_owned(),
            key,
            value: e.value,
            reason,
        }
    })
}

/// What `precess track` and `precess identify camera` read: `[shell]` and `[camera]`,
/// validated. Other tables may be present (a full run config) and are validated too.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSetup {
    /// `[shell]`.
    pub shell: ShellConfig,
    /// `[camera]`.
    pub camera: CameraConfig,
    /// Where each key came from.
    pub provenance: Provenance,
}

impl CameraSetup {
    /// Loads the file at `path` (includes relative to it). `[shell]` and `[camera]` are
    /// required; a missing `[actuators]` or `[waveform]` is not an error here (placeholders
    /// that never leave this function stand in for the validation of the rest).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let name = path.display().to_string();
        let text = source::read_config_file(path).map_err(|source| ConfigError::Read {
            file: name.clone(),
            source,
        })?;
        Self::from_str_with_name(&text, &name)
    }

    /// Parses `text` as the file called `name` (includes from the file system).
    pub fn from_str_with_name(text: &str, name: &str) -> Result<Self, ConfigError> {
        let (mut table, prov) = source::load_merged(text, name, &FsResolver)?;
        for required in ["shell", "camera"] {
            if !table.contains_key(required) {
                return Err(ConfigError::MissingTable {
                    file: prov.root().to_owned(),
                    table: required.to_owned(),
                });
            }
        }
        if !table.contains_key("actuators") {
            let mut a = Table::new();
            a.insert("chi1_per_v_m".into(), Value::Float(0.0));
            a.insert("chi2_per_v_m".into(), Value::Float(0.0));
            a.insert(
                "directions_rad".into(),
                Value::Array(vec![Value::Float(0.0); 3]),
            );
            table.insert("actuators".into(), Value::Table(a));
        }
        let config = Config::from_merged(table, prov, true)?;
        let camera = config
            .camera
            .clone()
            .expect("[camera] was checked to be present");
        Ok(Self {
            shell: config.shell,
            camera,
            provenance: config.provenance,
        })
    }

    /// The camera geometry with the shell's radius.
    pub fn geometry(&self) -> CameraGeometry {
        self.camera.geometry(self.shell.radius_m)
    }
}
