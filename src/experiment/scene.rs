//! Lab scenes (`precess scene NAME CONFIG --out DIR`): each computes only what it shows and
//! writes an SVG figure, a CSV table and a JSON summary.
//!
//! - [`bending_test`] (paper Fig. 7c): V1 = 0, V2 = V3 = V̄ swept over [0, 1500] V from
//!   configuration (a), quasi-static; the displacement of point A against V̄. Point A is the
//!   peripheral point on the x₁ axis (ψ = 0, [`POINT_A_PSI_RAD`]): in configuration (a)
//!   (φ = 0) it is where the maximal displacement w⁽ᵃ⁾ of Table 1 is measured. With the
//!   paper's parameters (config/paper.toml) the tracked configuration (a) folds near 925 V
//!   (V2 = V3 flatten the x₁ direction, χ₁ < 0) and the shell switches to (b), where A lies
//!   on the straight generator (w_A = 0); the summary reports the snap's voltage and the
//!   bending range before it (≈ −2 mm, the paper's order of magnitude).
//! - [`precession`] (Fig. 9b, the conclusions' 3.2 cm): one cardioid cycle at the config's
//!   amplitude, quasi-static from the global minimum at t = 0: θ (unwrapped) and φ
//!   (unwrapped mod π) against the phase t, and the travel max − min of w at point A.
//! - [`snap_through`]: the `dynamic` fidelity at V̄ = (V̄* + V̄**)/2, at the config's rate ω
//!   and loop rate: the first fold of the quasi-static branch resolved in time, θ(τ) from
//!   1 s before to 3 s after it, and the snap's duration.

use std::collections::VecDeque;
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::config::Config;
use crate::model::dynamic::DynamicShell;
use crate::model::equilibria::{Equilibria, equilibria_of};
use crate::model::geometry::{POINT_A_PSI_RAD, peripheral_displacement_m};
use crate::model::threshold::{CardioidActuation, ThresholdOptions, thresholds};
use crate::model::tracker::QuasiStaticTracker;
use crate::model::{ActuatorParams, ModelError, Potential, ShellParams};

use super::svg::{self, Panel, Series};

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
fn unwrap_axis(prev: Option<f64>, phi: f64) -> f64 {
    match prev {
        Some(p) => phi + PI * ((p - phi) / PI).round(),
        None => phi,
    }
}

fn series(name: &str, x: &[f64], y: &[f64]) -> Series {
    Series {
        name: name.to_owned(),
        points: x.iter().copied().zip(y.iter().copied()).collect(),
    }
}

// ---------------------------------------------------------------------------------------
// Bending test

/// Options of [`bending_test`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BendingTestOptions {
    /// Largest V̄, V (the paper: 1500).
    pub v_max_v: f64,
    /// Voltage steps from 0 to `v_max_v`.
    pub steps: usize,
}

impl Default for BendingTestOptions {
    fn default() -> Self {
        Self {
            v_max_v: 1500.0,
            steps: 150,
        }
    }
}

/// Summary of the bending test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BendingTestSummary {
    /// `bending-test`.
    pub scene: &'static str,
    /// Which point A is.
    pub point_a: &'static str,
    /// V̄ range end, V.
    pub v_max_v: f64,
    /// Voltage steps.
    pub steps: usize,
    /// w_A at V̄ = 0, m.
    pub w_a_start_m: f64,
    /// w_A at V̄ = v_max, m.
    pub w_a_end_m: f64,
    /// w_A(v_max) − w_A(0), m.
    pub dw_a_m: f64,
    /// max |w_A − w_A(0)| over the sweep, m.
    pub max_abs_dw_a_m: f64,
    /// k at V̄ = 0 and at v_max, 1/m.
    pub k_start_per_m: f64,
    /// k at v_max, 1/m.
    pub k_end_per_m: f64,
    /// φ at v_max, rad.
    pub phi_end_rad: f64,
    /// Snap-throughs during the sweep.
    pub snaps: usize,
    /// V̄ of the first snap-through (the tracked configuration (a) folds and the shell
    /// switches), V; None if it bends all the way.
    pub first_snap_v: Option<f64>,
    /// w_A − w_A(0) just before the first snap (the bending range of the test), m.
    pub dw_a_before_snap_m: Option<f64>,
}

/// The bending test of Fig. 7c.
#[derive(Debug, Clone, PartialEq)]
pub struct BendingTest {
    /// V̄, V.
    pub v_bar_v: Vec<f64>,
    /// θ (unwrapped), rad.
    pub theta_rad: Vec<f64>,
    /// Curvature magnitude k, 1/m.
    pub k_per_m: Vec<f64>,
    /// Axis φ, rad.
    pub phi_rad: Vec<f64>,
    /// Displacement of point A, m.
    pub w_a_m: Vec<f64>,
    /// Summary.
    pub summary: BendingTestSummary,
}

/// θ of configuration (a): the stable equilibrium with φ = 0 (θ = π for β = 1), the one
/// whose axis is closest to x₁.
fn configuration_a_theta(act: &CardioidActuation, kbar: [f64; 3]) -> Result<f64, SceneError> {
    let pot = Potential::from_voigt(&act.cone, kbar);
    match equilibria_of(&act.cone, &pot) {
        Equilibria::Neutral { .. } => Err(SceneError::NoConfigurationA(
            "the shell is neutral (alpha = 1, beta = 1): every axis is an equilibrium",
        )),
        Equilibria::Isolated(roots) => roots
            .as_slice()
            .iter()
            .filter(|e| e.stable)
            .min_by(|a, b| a.phi.abs().total_cmp(&b.phi.abs()))
            .map(|e| e.theta)
            .ok_or(SceneError::NoConfigurationA("no stable equilibrium")),
    }
}

/// V1 = 0, V2 = V3 = V̄ from configuration (a), quasi-static tracking.
pub fn bending_test(
    setup: &SceneSetup,
    opts: &BendingTestOptions,
) -> Result<BendingTest, SceneError> {
    if !(opts.v_max_v.is_finite() && opts.v_max_v > 0.0) {
        return Err(SceneError::InvalidOption {
            name: "v_max_v",
            value: opts.v_max_v,
            reason: "must be > 0",
        });
    }
    let steps = opts.steps.max(1);
    let act = CardioidActuation::new(&setup.shell, &setup.actuators);
    let kbar = |v: f64| act.piezo.kbar_voigt([0.0, v, v]);
    let theta0 = configuration_a_theta(&act, kbar(0.0))?;
    let mut tr = QuasiStaticTracker::new(act.cone, kbar(0.0), theta0);
    let l = setup.shell.radius_m;
    let n = steps + 1;
    let mut out = BendingTest {
        v_bar_v: Vec::with_capacity(n),
        theta_rad: Vec::with_capacity(n),
        k_per_m: Vec::with_capacity(n),
        phi_rad: Vec::with_capacity(n),
        w_a_m: Vec::with_capacity(n),
        summary: BendingTestSummary {
            scene: "bending-test",
            point_a: POINT_A_DESCRIPTION,
            v_max_v: opts.v_max_v,
            steps,
            w_a_start_m: 0.0,
            w_a_end_m: 0.0,
            dw_a_m: 0.0,
            max_abs_dw_a_m: 0.0,
            k_start_per_m: 0.0,
            k_end_per_m: 0.0,
            phi_end_rad: 0.0,
            snaps: 0,
            first_snap_v: None,
            dw_a_before_snap_m: None,
        },
    };
    for i in 0..n {
        let v = opts.v_max_v * i as f64 / steps as f64;
        let kb = kbar(v);
        let theta = if i == 0 {
            tr.theta_unwrapped()
        } else {
            let s = tr.step(kb);
            out.summary.snaps += s.snap_count as usize;
            if let (Some(snap), None) = (s.snap, out.summary.first_snap_v) {
                let dv = opts.v_max_v / steps as f64;
                out.summary.first_snap_v = Some(v - dv + snap.fraction * dv);
                out.summary.dw_a_before_snap_m = out.w_a_m.last().map(|w| w - out.w_a_m[0]);
            }
            s.theta_unwrapped
        };
        let pot = Potential::from_voigt(&act.cone, kb);
        let (k, phi) = act.cone.cylinder(pot.kappa_m(theta), theta);
        let phi = unwrap_axis(out.phi_rad.last().copied(), phi);
        out.v_bar_v.push(v);
        out.theta_rad.push(theta);
        out.k_per_m.push(k);
        out.phi_rad.push(phi);
        out.w_a_m
            .push(peripheral_displacement_m(k, phi, l, POINT_A_PSI_RAD));
    }
    let w0 = out.w_a_m[0];
    let s = &mut out.summary;
    s.w_a_start_m = w0;
    s.w_a_end_m = *out.w_a_m.last().expect("non-empty");
    s.dw_a_m = s.w_a_end_m - w0;
    s.max_abs_dw_a_m = out.w_a_m.iter().map(|w| (w - w0).abs()).fold(0.0, f64::max);
    s.k_start_per_m = out.k_per_m[0];
    s.k_end_per_m = *out.k_per_m.last().expect("non-empty");
    s.phi_end_rad = *out.phi_rad.last().expect("non-empty");
    Ok(out)
}

impl SceneOutput for BendingTest {
    fn name(&self) -> &'static str {
        "bending-test"
    }
    fn columns(&self) -> &'static [&'static str] {
        &[
            "v_bar_v",
            "theta_rad",
            "k_per_m",
            "phi_rad",
            "w_a_m",
            "dw_a_m",
        ]
    }
    fn rows(&self) -> Vec<Vec<f64>> {
        let w0 = self.summary.w_a_start_m;
        (0..self.v_bar_v.len())
            .map(|i| {
                vec![
                    self.v_bar_v[i],
                    self.theta_rad[i],
                    self.k_per_m[i],
                    self.phi_rad[i],
                    self.w_a_m[i],
                    self.w_a_m[i] - w0,
                ]
            })
            .collect()
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::to_value(&self.summary).expect("serialisable")
    }
    fn panels(&self) -> Vec<Panel> {
        let w0 = self.summary.w_a_start_m;
        let dw_mm: Vec<f64> = self.w_a_m.iter().map(|w| (w - w0) * 1e3).collect();
        let snap = self
            .summary
            .first_snap_v
            .map(|v| format!(", snap to (b) at {v:.0} V"))
            .unwrap_or_default();
        vec![Panel {
            title: format!("Bending test: V1 = 0, V2 = V3 = V from configuration (a){snap}"),
            x_label: "V [V]".into(),
            y_label: "w_A - w_A(0) [mm]".into(),
            series: vec![series("UC model, point A", &self.v_bar_v, &dw_mm)],
        }]
    }
}

// ---------------------------------------------------------------------------------------
// Precession

/// Options of [`precession`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrecessionOptions {
    /// Phase steps over the cycle.
    pub steps: usize,
}

impl Default for PrecessionOptions {
    fn default() -> Self {
        Self { steps: 3600 }
    }
}

/// A snap-through of the tracked cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SnapSummary {
    /// Phase of the fold, rad.
    pub t_rad: f64,
    /// Δθ, rad.
    pub dtheta_rad: f64,
}

/// Summary of the precession scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrecessionSummary {
    /// `precession`.
    pub scene: &'static str,
    /// Which point A is.
    pub point_a: &'static str,
    /// V̄, V.
    pub amplitude_v: f64,
    /// Phase steps.
    pub steps: usize,
    /// θ(2π) − θ(0), rad.
    pub rotation_theta_rad: f64,
    /// φ(2π) − φ(0) (unwrapped), rad.
    pub rotation_phi_rad: f64,
    /// Snap-throughs.
    pub snaps: Vec<SnapSummary>,
    /// min w_A over the cycle, m.
    pub w_a_min_m: f64,
    /// max w_A over the cycle, m.
    pub w_a_max_m: f64,
    /// max − min of w_A: the travel of the peripheral point (paper: 3.2 cm), m.
    pub travel_m: f64,
}

/// One tracked cardioid cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Precession {
    /// Phase t, rad.
    pub t_rad: Vec<f64>,
    /// θ (unwrapped), rad.
    pub theta_rad: Vec<f64>,
    /// φ (unwrapped mod π), rad.
    pub phi_rad: Vec<f64>,
    /// k, 1/m.
    pub k_per_m: Vec<f64>,
    /// Displacement of point A, m.
    pub w_a_m: Vec<f64>,
    /// Summary.
    pub summary: PrecessionSummary,
}

/// One cycle of eq:cardioids at `setup.amplitude_v`, from the global minimum at t = 0.
pub fn precession(setup: &SceneSetup, opts: &PrecessionOptions) -> Result<Precession, SceneError> {
    let v = setup.amplitude_v;
    if !(v.is_finite() && v > 0.0) {
        return Err(SceneError::InvalidOption {
            name: "waveform.amplitude_v",
            value: v,
            reason: "must be > 0",
        });
    }
    let steps = opts.steps.max(1);
    let act = CardioidActuation::new(&setup.shell, &setup.actuators);
    let mut tr = QuasiStaticTracker::at_global_minimum(act.cone, act.kbar(v, 0.0));
    let l = setup.shell.radius_m;
    let n = steps + 1;
    let mut out = Precession {
        t_rad: Vec::with_capacity(n),
        theta_rad: Vec::with_capacity(n),
        phi_rad: Vec::with_capacity(n),
        k_per_m: Vec::with_capacity(n),
        w_a_m: Vec::with_capacity(n),
        summary: PrecessionSummary {
            scene: "precession",
            point_a: POINT_A_DESCRIPTION,
            amplitude_v: v,
            steps,
            rotation_theta_rad: 0.0,
            rotation_phi_rad: 0.0,
            snaps: Vec::new(),
            w_a_min_m: 0.0,
            w_a_max_m: 0.0,
            travel_m: 0.0,
        },
    };
    let dt = TAU / steps as f64;
    for i in 0..n {
        let t = TAU * i as f64 / steps as f64;
        let kb = act.kbar(v, t);
        let theta = if i == 0 {
            tr.theta_unwrapped()
        } else {
            let s = tr.step(kb);
            if let Some(snap) = s.snap {
                out.summary.snaps.push(SnapSummary {
                    t_rad: t - dt + snap.fraction * dt,
                    dtheta_rad: snap.dtheta(),
                });
            }
            s.theta_unwrapped
        };
        let pot = Potential::from_voigt(&act.cone, kb);
        let (k, phi) = act.cone.cylinder(pot.kappa_m(theta), theta);
        let phi = unwrap_axis(out.phi_rad.last().copied(), phi);
        out.t_rad.push(t);
        out.theta_rad.push(theta);
        out.phi_rad.push(phi);
        out.k_per_m.push(k);
        out.w_a_m
            .push(peripheral_displacement_m(k, phi, l, POINT_A_PSI_RAD));
    }
    let s = &mut out.summary;
    s.rotation_theta_rad = out.theta_rad[n - 1] - out.theta_rad[0];
    s.rotation_phi_rad = out.phi_rad[n - 1] - out.phi_rad[0];
    s.w_a_min_m = out.w_a_m.iter().copied().fold(f64::INFINITY, f64::min);
    s.w_a_max_m = out.w_a_m.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    s.travel_m = s.w_a_max_m - s.w_a_min_m;
    Ok(out)
}

impl SceneOutput for Precession {
    fn name(&self) -> &'static str {
        "precession"
    }
    fn columns(&self) -> &'static [&'static str] {
        &["t_rad", "theta_rad", "phi_rad", "k_per_m", "w_a_m"]
    }
    fn rows(&self) -> Vec<Vec<f64>> {
        (0..self.t_rad.len())
            .map(|i| {
                vec![
                    self.t_rad[i],
                    self.theta_rad[i],
                    self.phi_rad[i],
                    self.k_per_m[i],
                    self.w_a_m[i],
                ]
            })
            .collect()
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::to_value(&self.summary).expect("serialisable")
    }
    fn panels(&self) -> Vec<Panel> {
        let w_cm: Vec<f64> = self.w_a_m.iter().map(|w| w * 1e2).collect();
        vec![
            Panel {
                title: format!(
                    "Precession over one cycle at {} V (quasi-static)",
                    self.summary.amplitude_v
                ),
                x_label: "phase t [rad]".into(),
                y_label: "angle [rad]".into(),
                series: vec![
                    series("theta", &self.t_rad, &self.theta_rad),
                    series("phi", &self.t_rad, &self.phi_rad),
                ],
            },
            Panel {
                title: format!(
                    "Displacement of point A: travel {:.2} cm",
                    self.summary.travel_m * 1e2
                ),
                x_label: "phase t [rad]".into(),
                y_label: "w_A [cm]".into(),
                series: vec![series("w_A", &self.t_rad, &w_cm)],
            },
        ]
    }
}

// ---------------------------------------------------------------------------------------
// Snap-through

/// Options of [`snap_through`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnapThroughOptions {
    /// Threshold search (V̄*, V̄**).
    pub thresholds: ThresholdOptions,
    /// Window before the fold, s.
    pub before_s: f64,
    /// Window after the fold, s.
    pub after_s: f64,
    /// Settling band, as a fraction of |Δθ| of the jump.
    pub settle_fraction: f64,
    /// The band must hold this long to count as settled, s.
    pub settle_hold_s: f64,
    /// Give up settling after this long past the fold, s.
    pub max_after_s: f64,
}

impl Default for SnapThroughOptions {
    fn default() -> Self {
        Self {
            thresholds: ThresholdOptions {
                steps_per_cycle: 1 << 13,
                tolerance_v: 1e-3,
                ..ThresholdOptions::default()
            },
            before_s: 1.0,
            after_s: 3.0,
            settle_fraction: 0.01,
            settle_hold_s: 1.0,
            max_after_s: 60.0,
        }
    }
}

/// Summary of the snap-through scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SnapThroughSummary {
    /// `snap-through`.
    pub scene: &'static str,
    /// V̄* (tracking), V.
    pub v_star_v: f64,
    /// V̄** (root count), V.
    pub v_double_star_v: f64,
    /// The amplitude used, (V̄* + V̄**)/2, V.
    pub amplitude_v: f64,
    /// ω, rad/s.
    pub rate_rad_per_s: f64,
    /// Loop rate, Hz.
    pub loop_rate_hz: f64,
    /// Modal damping ratio ζ.
    pub damping_ratio: f64,
    /// Time of the first fold from the start of the cycle, s.
    pub fold_time_s: f64,
    /// Phase of the fold, rad.
    pub fold_phase_rad: f64,
    /// Quasi-static jump Δθ at the fold, rad.
    pub jump_rad: f64,
    /// From the fold until |θ − θ_qs| < settle_fraction·|Δθ| for good (held settle_hold_s);
    /// None if not settled within max_after_s.
    pub duration_s: Option<f64>,
    /// From the fold until |θ − θ_qs| first falls below the band (first arrival), s.
    pub first_arrival_s: Option<f64>,
    /// Largest |θ − θ_qs| after the first arrival (overshoot), rad.
    pub overshoot_rad: f64,
    /// The settling band, fraction of |Δθ|.
    pub settle_fraction: f64,
}

/// The first snap-through resolved in time.
#[derive(Debug, Clone, PartialEq)]
pub struct SnapThrough {
    /// τ − τ_fold, s.
    pub tau_s: Vec<f64>,
    /// θ (unwrapped, dynamic), rad.
    pub theta_rad: Vec<f64>,
    /// θ of the quasi-static branch, rad.
    pub theta_qs_rad: Vec<f64>,
    /// θ̇, rad/s.
    pub theta_dot_rad_per_s: Vec<f64>,
    /// Summary.
    pub summary: SnapThroughSummary,
}

/// The `dynamic` fidelity at V̄ = (V̄* + V̄**)/2 up to and through the first fold.
pub fn snap_through(
    setup: &SceneSetup,
    opts: &SnapThroughOptions,
) -> Result<SnapThrough, SceneError> {
    for (name, value) in [
        ("waveform.rate_rad_per_s", setup.rate_rad_per_s),
        ("loop.rate_hz", setup.loop_rate_hz),
        ("model.damping_ratio", setup.damping_ratio),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(SceneError::InvalidOption {
                name,
                value,
                reason: "must be > 0",
            });
        }
    }
    let th = thresholds(&setup.shell, &setup.actuators, &opts.thresholds);
    let v_star = th.v_star.ok_or(SceneError::NoThreshold("V*"))?;
    let v_double_star = th.v_double_star.ok_or(SceneError::NoThreshold("V**"))?;
    let v = 0.5 * (v_star + v_double_star);
    let act = CardioidActuation::new(&setup.shell, &setup.actuators);
    let dt = 1.0 / setup.loop_rate_hz;
    let omega_dt = setup.rate_rad_per_s * dt;
    let cycle_ticks = (TAU / omega_dt).ceil() as u64;
    let before_ticks = (opts.before_s / dt).round() as usize;
    let mut shell = DynamicShell::new(setup.shell, act.kbar(v, 0.0), setup.damping_ratio);
    // (τ, θ, θ_qs, θ̇) of the last `before_s`.
    let mut history: VecDeque<[f64; 4]> = VecDeque::with_capacity(before_ticks + 2);
    let (th0, om0) = shell.state();
    history.push_back([0.0, th0, shell.quasi_static_theta(), om0]);
    let mut fold = None;
    let mut n: u64 = 0;
    while n < cycle_ticks {
        n += 1;
        let tau = n as f64 * dt;
        let step = shell.step(act.kbar(v, omega_dt * n as f64), dt);
        if history.len() > before_ticks {
            history.pop_front();
        }
        history.push_back([
            tau,
            step.theta_unwrapped,
            shell.quasi_static_theta(),
            step.theta_dot,
        ]);
        if let Some(snap) = step.fold {
            fold = Some((((n - 1) as f64 + snap.fraction) * dt, snap.dtheta()));
            break;
        }
    }
    let Some((fold_tau, jump)) = fold else {
        return Err(SceneError::NoFold { amplitude_v: v });
    };
    let band = opts.settle_fraction * jump.abs();
    let mut rows: Vec<[f64; 4]> = history.into_iter().collect();
    let mut first_arrival = None;
    let mut last_outside = fold_tau;
    let mut overshoot: f64 = 0.0;
    loop {
        n += 1;
        let tau = n as f64 * dt;
        let step = shell.step(act.kbar(v, omega_dt * n as f64), dt);
        let qs = shell.quasi_static_theta();
        let err = (step.theta_unwrapped - qs).abs();
        if tau - fold_tau <= opts.after_s {
            rows.push([tau, step.theta_unwrapped, qs, step.theta_dot]);
        }
        if err >= band {
            last_outside = tau;
            if first_arrival.is_some() {
                overshoot = overshoot.max(err);
            }
        } else if first_arrival.is_none() {
            first_arrival = Some(tau - fold_tau);
        }
        let settled = first_arrival.is_some() && tau - last_outside >= opts.settle_hold_s;
        if (settled && tau - fold_tau >= opts.after_s) || tau - fold_tau >= opts.max_after_s {
            break;
        }
    }
    let duration = (tau_settled(last_outside, fold_tau, n as f64 * dt, opts))
        .filter(|_| first_arrival.is_some());
    let summary = SnapThroughSummary {
        scene: "snap-through",
        v_star_v: v_star,
        v_double_star_v: v_double_star,
        amplitude_v: v,
        rate_rad_per_s: setup.rate_rad_per_s,
        loop_rate_hz: setup.loop_rate_hz,
        damping_ratio: setup.damping_ratio,
        fold_time_s: fold_tau,
        fold_phase_rad: setup.rate_rad_per_s * fold_tau,
        jump_rad: jump,
        duration_s: duration,
        first_arrival_s: first_arrival,
        overshoot_rad: overshoot,
        settle_fraction: opts.settle_fraction,
    };
    Ok(SnapThrough {
        tau_s: rows.iter().map(|r| r[0] - fold_tau).collect(),
        theta_rad: rows.iter().map(|r| r[1]).collect(),
        theta_qs_rad: rows.iter().map(|r| r[2]).collect(),
        theta_dot_rad_per_s: rows.iter().map(|r| r[3]).collect(),
        summary,
    })
}

/// The settling time (from the fold to the last sample outside the band), if the band held
/// for `settle_hold_s` before the run ended.
fn tau_settled(
    last_outside: f64,
    fold_tau: f64,
    end_tau: f64,
    opts: &SnapThroughOptions,
) -> Option<f64> {
    (end_tau - last_outside >= opts.settle_hold_s).then_some(last_outside - fold_tau)
}

impl SceneOutput for SnapThrough {
    fn name(&self) -> &'static str {
        "snap-through"
    }
    fn columns(&self) -> &'static [&'static str] {
        &["tau_s", "theta_rad", "theta_qs_rad", "theta_dot_rad_per_s"]
    }
    fn rows(&self) -> Vec<Vec<f64>> {
        (0..self.tau_s.len())
            .map(|i| {
                vec![
                    self.tau_s[i],
                    self.theta_rad[i],
                    self.theta_qs_rad[i],
                    self.theta_dot_rad_per_s[i],
                ]
            })
            .collect()
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::to_value(&self.summary).expect("serialisable")
    }
    fn panels(&self) -> Vec<Panel> {
        let s = &self.summary;
        let dur = s
            .duration_s
            .map(|d| format!("{d:.3} s"))
            .unwrap_or_else(|| "not settled".into());
        vec![Panel {
            title: format!(
                "Snap-through at {:.1} V (dynamic, zeta = {}): jump {:.3} rad, duration {dur}",
                s.amplitude_v, s.damping_ratio, s.jump_rad
            ),
            x_label: "time from the fold [s]".into(),
            y_label: "theta [rad]".into(),
            series: vec![
                series("theta (dynamic)", &self.tau_s, &self.theta_rad),
                series("theta (quasi-static)", &self.tau_s, &self.theta_qs_rad),
            ],
        }]
    }
}
