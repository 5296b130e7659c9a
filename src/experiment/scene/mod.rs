//! Lab scenes (`precess scene NAME CONFIG --out DIR`): each computes only what it shows and
//! writes an SVG figure, a CSV table and a JSON summary.
//!
//! - [`bending_test`] (paper Fig. 7c): V1 = 0, V2 = V3 = V̄ swept over [0, 1500] V from
//!   configuration (a), quasi-static; the displacement of point A against V̄. Point A is the
//!   peripheral point on the x₁ axis (ψ = 0, [`POINT_A_PSI_RAD`](crate::model::geometry::POINT_A_PSI_RAD)): in configuration (a)
//!   (φ = 0) it is where the maximal displacement w⁽ᵃ⁾ of Table 1 is measured. With the
//!   paper's parameters (config/paper.toml) the tracked configuration (a) folds near 925 V
//!   (V2 = V3 flatten the x₁ direction, χ₁ < 0) and the shell switches to (b), where A lies
//!   on the straight generator (w_A = 0); the summary reports the snap's voltage and the
//!   bending range before it (≈ −2 mm, the paper's order of magnitude). It also runs the
//!   Appendix's reading (start from θ = 0, φ = π/2), follows configuration (a)'s θ = π branch
//!   past the fold with its stability, and tabulates both against the paper's ~2 mm.
//! - [`precession`] (Fig. 9b, the conclusions' 3.2 cm): one cardioid cycle at the config's
//!   amplitude, quasi-static from the global minimum at t = 0: θ (unwrapped) and φ
//!   (unwrapped mod π) against the phase t, and the travel max − min of w at point A.
//! - [`snap_through`]: the `dynamic` fidelity at V̄ = (V̄* + V̄**)/2, at the config's rate ω
//!   and loop rate: the first fold of the quasi-static branch resolved in time, θ(τ) from
//!   1 s before to 3 s after it, and the snap's duration.
//! - [`branches`] (Fig. 6): every equilibrium branch, stable and unstable, in the
//!   (t, θ_paper) plane at one amplitude per regime, with the quasi-static path.

mod bending;
mod branches;
mod precession;
mod snap;

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::config::Config;
use crate::model::{ActuatorParams, ModelError, ShellParams};

use super::svg::{self, Panel, Series};

pub use bending::{
    BendingTableRow, BendingTest, BendingTestOptions, BendingTestSummary, PAPER_BENDING_DW_M,
    bending_test,
};
pub use branches::{
    BranchPoint, Branches, BranchesAmplitude, BranchesOptions, BranchesSummary,
    THETA_PAPER_DESCRIPTION, branches,
};
pub use precession::{Precession, PrecessionOptions, PrecessionSummary, SnapSummary, precession};
pub use snap::{SnapThrough, SnapThroughOptions, SnapThroughSummary, snap_through};

/// Description of point A written into the summaries.
pub const POINT_A_DESCRIPTION: &str = "peripheral point on the x1 axis (psi = 0); in \
    configuration (a), phi = 0, its displacement is the w(a) of Table 1";

/// A scene that could not be computed or written.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A model parameter of the config is out of range.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A scene option out of range (names it).
    #[error("{name} = {value}: {reason}")]
    InvalidOption {
        /// The option or config key.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
    /// The shell has no stable configuration with φ = 0 to start the bending test from.
    #[error("no stable configuration (a) (phi = 0) at zero voltage: {0}")]
    NoConfigurationA(&'static str),
    /// V̄* or V̄** not found.
    #[error("threshold {0} not found below the search limit: no snap-through scene")]
    NoThreshold(&'static str),
    /// The cycle at the chosen amplitude has no fold.
    #[error("no fold during one cycle at {amplitude_v} V")]
    NoFold {
        /// The amplitude, V.
        amplitude_v: f64,
    },
    /// Drawing the figure failed.
    #[error("figure: {0}")]
    Plot(String),
    /// Writing an output file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// What the scenes take from a config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneSetup {
    /// `[shell]`.
    pub shell: ShellParams,
    /// `[actuators]`.
    pub actuators: ActuatorParams,
    /// `[waveform] amplitude_v` (1500 V when the config has no `[waveform]`).
    pub amplitude_v: f64,
    /// `[waveform] rate_rad_per_s`.
    pub rate_rad_per_s: f64,
    /// `[loop] rate_hz`.
    pub loop_rate_hz: f64,
    /// `[model] damping_ratio`.
    pub damping_ratio: f64,
}

impl SceneSetup {
    /// From a config loaded with [`Config::load_for_model`].
    pub fn from_config(cfg: &Config) -> Result<Self, ModelError> {
        Ok(Self {
            shell: cfg.shell_params()?,
            actuators: cfg.actuator_params()?,
            amplitude_v: cfg.waveform.amplitude_v,
            rate_rad_per_s: cfg.waveform.rate_rad_per_s,
            loop_rate_hz: cfg.tick_rate_hz(),
            damping_ratio: cfg.model.damping_ratio,
        })
    }
}

/// The outputs every scene provides.
pub trait SceneOutput {
    /// File stem: `bending-test`, `precession`, `snap-through`.
    fn name(&self) -> &'static str;
    /// The CSV column names.
    fn columns(&self) -> &'static [&'static str];
    /// The CSV rows (one value per column).
    fn rows(&self) -> Vec<Vec<f64>>;
    /// The JSON summary.
    fn summary(&self) -> serde_json::Value;
    /// The figure's panels.
    fn panels(&self) -> Vec<Panel>;

    /// The CSV text: header and one line per row.
    fn csv(&self) -> String {
        let mut s = self.columns().join(",");
        s.push('\n');
        for row in self.rows() {
            let line: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
            s.push_str(&line.join(","));
            s.push('\n');
        }
        s
    }

    /// The SVG figure.
    fn svg(&self) -> Result<String, SceneError> {
        svg::render(&self.panels()).map_err(SceneError::Plot)
    }
}

/// Paths of the files a scene wrote.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ScenePaths {
    /// `DIR/NAME.svg`.
    pub svg: PathBuf,
    /// `DIR/NAME.csv`.
    pub csv: PathBuf,
    /// `DIR/NAME.json`.
    pub json: PathBuf,
}

/// Writes `DIR/NAME.{svg,csv,json}` (creates DIR).
pub fn write_scene(dir: &Path, scene: &dyn SceneOutput) -> Result<ScenePaths, SceneError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| SceneError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let paths = ScenePaths {
        svg: dir.join(format!("{}.svg", scene.name())),
        csv: dir.join(format!("{}.csv", scene.name())),
        json: dir.join(format!("{}.json", scene.name())),
    };
    std::fs::write(&paths.svg, scene.svg()?).map_err(io(&paths.svg))?;
    std::fs::write(&paths.csv, scene.csv()).map_err(io(&paths.csv))?;
    let json = serde_json::to_string_pretty(&scene.summary()).expect("serialisable");
    std::fs::write(&paths.json, json + "\n").map_err(io(&paths.json))?;
    Ok(paths)
}

/// Continuous φ: φ is an axis (mod π), shifted by multiples of π towards `prev`.
pub(crate) fn unwrap_axis(prev: Option<f64>, phi: f64) -> f64 {
    match prev {
        Some(p) => phi + PI * ((p - phi) / PI).round(),
        None => phi,
    }
}

pub(crate) fn series(name: &str, x: &[f64], y: &[f64]) -> Series {
    Series {
        name: name.to_owned(),
        points: x.iter().copied().zip(y.iter().copied()).collect(),
        color: None,
    }
}

/// A series with a fixed colour (non-finite points break the line).
pub(crate) fn colored(name: &str, points: Vec<(f64, f64)>, rgb: (u8, u8, u8)) -> Series {
    Series {
        name: name.to_owned(),
        points,
        color: Some(rgb),
    }
}
