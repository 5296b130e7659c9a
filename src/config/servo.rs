//! The second-stage tables of closed-loop axis control (SPEC §11): `[servo]` (the servo
//! mode of `precess run`), `[sensor]` (what the sim backend lets the controller measure),
//! `[plant]` (how the simulated shell differs from the controller's model), and
//! `[waveform] shape`. All optional: without them a config behaves as in the first stage.
//!
//! Defaults of `[servo]` (see `docs/servo.md` for the design behind them): `reference =
//! "hold"`, `phi_rad = 0`, `turns = 1`, `feedback = true`, `feedforward = "model"`,
//! `feedback_timeout_ms = 200`, `feedback_abort_ms = 1000`, `integral_time_s = 0.1`,
//! `max_correction_rad = 0.35`, `sensor_latency_ms = 0`, `outlier_gate_rad = 0.06`,
//! `quasi_static_tolerance_rad = 0.0175` (1°), `band_margin_rad = 0.02`; the plateau lasts
//! `duration_s`, by default 10 s (hold), the last step + 5 s (steps), `turns·π/|rate|`
//! (rate) or the last sample's time (trajectory).
//! `[sensor]`: `rate_hz` = the loop rate, `latency_ms = 0`, `noise_rad = 0`,
//! `quantisation_rad = 0`, `seed = 1`. `[plant]`: every key defaults to the model's value.

use std::path::Path;

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

use super::validate::{Checker, within};
use super::{Config, ConfigError, Fidelity, Provenance};
use crate::actuation::Shape;
use crate::control::{FeedforwardKind, Reference, ServoError, ServoPlan, ServoSettings};
use crate::model::{ActuatorParams, Material, ModelError, ShellParams, SimFidelity};
use crate::sense::SensorSpec;

/// `[waveform] shape`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WaveShape {
    /// eq:cardioids, every channel in `[0, V̄]` (default).
    #[default]
    Cardioid,
    /// The same law centred in the `[limits]` window, V̄ up to `max_v − min_v`.
    Window,
}

impl WaveShape {
    /// Whether this is the default (the key is then not written back).
    pub fn is_cardioid(&self) -> bool {
        *self == WaveShape::Cardioid
    }
}

/// `[servo] reference`: what the axis is told to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// Hold `phi_rad`.
    #[default]
    Hold,
    /// Piecewise constant: `steps = [[t_s, φ], ...]`.
    Steps,
    /// Turn at `rate_rad_per_s` for `turns` half-turns of the axis (π each), from `phi_rad`.
    Rate,
    /// Linear interpolation of `trajectory_csv` (`t_s,phi_rad`).
    Trajectory,
}

/// `[servo]`: closed-loop axis control in `precess run`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoConfig {
    /// What the axis is told to do.
    pub reference: ReferenceKind,
    /// Hold target, and the start of a `rate` reference: the axis angle φ, rad, unwrapped.
    pub phi_rad: f64,
    /// `[t_s, φ]` pairs, times from the end of the ramp in, strictly increasing.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub steps: Vec<[f64; 2]>,
    /// Axis rate of a `rate` reference, rad/s (any sign, not 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_rad_per_s: Option<f64>,
    /// Half-turns (π of the axis each) of a `rate` reference.
    pub turns: f64,
    /// CSV `t_s,phi_rad` of a `trajectory` reference, relative to the config file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trajectory_csv: Option<String>,
    /// Plateau length, s (default per reference, see the module doc).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Use the measured axis (false: feedforward only).
    pub feedback: bool,
    /// The feedforward law.
    pub feedforward: FeedforwardKind,
    /// No new sample for this long: hold the phase open loop (`feedback_lost` event), ms.
    pub feedback_timeout_ms: f64,
    /// No new sample for this long: soft stop, exit 1 (`fault` event), ms.
    pub feedback_abort_ms: f64,
    /// Time constant of the integral action on the model mismatch, s.
    pub integral_time_s: f64,
    /// Anti-windup: the integrator's bound, rad of axis.
    pub max_correction_rad: f64,
    /// The controller's knowledge of the sensor's delay (sample to arrival), ms.
    pub sensor_latency_ms: f64,
    /// A sample this far (rad of axis) from the prediction is an outlier unless the next
    /// one confirms it (then it is a snap).
    pub outlier_gate_rad: f64,
    /// ε of the rate limit: the axis may lag its quasi-static equilibrium by this much, rad.
    pub quasi_static_tolerance_rad: f64,
    /// Distance kept from the edge of an unreachable band, rad of axis.
    pub band_margin_rad: f64,
    /// The trajectory's samples (read from `trajectory_csv` at load time).
    #[serde(skip)]
    pub trajectory: Vec<[f64; 2]>,
}

impl Default for ServoConfig {
    fn default() -> Self {
        Self {
            reference: ReferenceKind::Hold,
            phi_rad: 0.0,
            steps: Vec::new(),
            rate_rad_per_s: None,
            turns: 1.0,
            trajectory_csv: None,
            duration_s: None,
            feedback: true,
            feedforward: FeedforwardKind::Model,
            feedback_timeout_ms: 200.0,
            feedback_abort_ms: 1000.0,
            integral_time_s: 0.1,
            max_correction_rad: 0.35,
            sensor_latency_ms: 0.0,
            outlier_gate_rad: 0.06,
            quasi_static_tolerance_rad: 0.0175,
            band_margin_rad: 0.02,
            trajectory: Vec::new(),
        }
    }
}

impl ServoConfig {
    /// The plateau (the reference's time line), s.
    pub fn plateau_s(&self) -> f64 {
        if let Some(d) = self.duration_s {
            return d;
        }
        match self.reference {
            ReferenceKind::Hold => 10.0,
            ReferenceKind::Steps => self.steps.last().map_or(0.0, |s| s[0]) + 5.0,
            ReferenceKind::Rate => {
                let r = self.rate_rad_per_s.unwrap_or(1.0).abs();
                self.turns * std::f64::consts::PI / r
            }
            ReferenceKind::Trajectory => self.trajectory.last().map_or(0.0, |s| s[0]),
        }
    }
}

/// `[sensor]` (sim backend): what the controller measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Sample rate, Hz (default: the loop rate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// Delay from sample to delivery, ms.
    pub latency_ms: f64,
    /// Standard deviation of the Gaussian noise on θ, rad.
    pub noise_rad: f64,
    /// Quantisation step of θ, rad (0: none).
    pub quantisation_rad: f64,
    /// Seed of the noise (deterministic in virtual time).
    pub seed: u64,
    /// Fault injection: the sensor delivers nothing after this run time, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_after_s: Option<f64>,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            rate_hz: None,
            latency_ms: 0.0,
            noise_rad: 0.0,
            quantisation_rad: 0.0,
            seed: 1,
            stop_after_s: None,
        }
    }
}

/// `[plant]` (sim backend and `hil-sim` only): the simulated shell differs from the model.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// α of the simulated shell.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    /// k̄P of the simulated shell, 1/m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plastic_curvature_per_m: Option<f64>,
    /// Multiplies χ₁ and χ₂.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chi_scale: Option<f64>,
    /// Damping ratio of the simulated shell (dynamic fidelity).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_ratio: Option<f64>,
    /// Fidelity of the simulated shell (default `[model] fidelity`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fidelity: Option<Fidelity>,
}

impl ServoConfig {
    /// The reference of `[servo]`, the axis starting at `start_rad`.
    pub fn reference(&self, start_rad: f64) -> Reference {
        let s = self;
        match s.reference {
            ReferenceKind::Hold => Reference::Hold { phi_rad: s.phi_rad },
            ReferenceKind::Steps => Reference::Steps {
                start_rad,
                steps: s.steps.clone(),
            },
            ReferenceKind::Rate => {
                let rate = s.rate_rad_per_s.unwrap_or(0.0);
                Reference::Rate {
                    start_rad: s.phi_rad,
                    rate_rad_per_s: rate,
                    end_s: if rate != 0.0 {
                        s.turns * std::f64::consts::PI / rate.abs()
                    } else {
                        0.0
                    },
                }
            }
            ReferenceKind::Trajectory => Reference::Trajectory {
                samples: s.trajectory.clone(),
            },
        }
    }
}

impl Config {
    /// What the servo is built from: `[servo]` with the model (`[shell]`, `[actuators]`),
    /// the voltage law, the loop and the safety chain of this config.
    ///
    /// # Errors
    /// [`ServoError::NoServo`] without a `[servo]` table; a model parameter the model refuses.
    pub fn servo_plan(&self) -> Result<ServoPlan, ServoError> {
        let s = self.servo.as_ref().ok_or(ServoError::NoServo)?;
        Ok(ServoPlan {
            shell: self.shell_params()?,
            actuators: self.actuator_params()?,
            shape: self.shape(),
            amplitude_v: self.waveform.amplitude_v,
            reference: s.reference(0.0),
            settings: ServoSettings {
                feedback: s.feedback,
                feedforward: s.feedforward,
                feedback_timeout_ms: s.feedback_timeout_ms,
                feedback_abort_ms: s.feedback_abort_ms,
                integral_time_s: s.integral_time_s,
                max_correction_rad: s.max_correction_rad,
                sensor_latency_ms: s.sensor_latency_ms,
                outlier_gate_rad: s.outlier_gate_rad,
                quasi_static_tolerance_rad: s.quasi_static_tolerance_rad,
                band_margin_rad: s.band_margin_rad,
            },
            tick_rate_hz: self.tick_rate_hz(),
            slew_v_per_s: self.limits.slew_v_per_s,
            damping_ratio: self.model.damping_ratio,
            envelope: self.envelope(),
            dynamic: self.model.fidelity == Fidelity::Dynamic,
        })
    }
}

impl Config {
    /// The shape of the voltage law (`[waveform] shape`; the window centred in `[limits]`).
    pub fn shape(&self) -> Shape {
        match self.waveform.shape {
            WaveShape::Cardioid => Shape::Cardioid,
            WaveShape::Window => Shape::window(self.limits.min_v, self.limits.max_v),
        }
    }

    /// The simulated shell: `[shell]` with the `[plant]` overrides.
    pub fn plant_shell_params(&self) -> Result<ShellParams, ModelError> {
        let mut s = self.shell_params()?;
        if let Some(p) = &self.plant {
            if let Some(a) = p.alpha {
                s.material = Material::new(s.material.nu, s.material.beta, a)?;
            }
            if let Some(k) = p.plastic_curvature_per_m {
                s.plastic_curvature_per_m = k;
            }
        }
        Ok(s)
    }

    /// The simulated actuators: `[actuators]` with χ₁, χ₂ scaled by `[plant] chi_scale`.
    pub fn plant_actuator_params(&self) -> Result<ActuatorParams, ModelError> {
        let a = self.actuator_params()?;
        match self.plant.as_ref().and_then(|p| p.chi_scale) {
            Some(f) => {
                ActuatorParams::new(a.chi1_per_v_m * f, a.chi2_per_v_m * f, a.directions_rad)
            }
            None => Ok(a),
        }
    }

    /// The simulated shell's fidelity: `[plant]` over `[model]`.
    pub fn plant_fidelity(&self) -> SimFidelity {
        let p = self.plant.clone().unwrap_or_default();
        let damping_ratio = p.damping_ratio.unwrap_or(self.model.damping_ratio);
        match p.fidelity.unwrap_or(self.model.fidelity) {
            Fidelity::Dynamic => SimFidelity::Dynamic { damping_ratio },
            Fidelity::QuasiStatic | Fidelity::Analysis => SimFidelity::QuasiStatic,
        }
    }

    /// The sim backend's sensor: `[sensor]`, or with `[servo]` and no `[sensor]` the ideal
    /// sensor at the loop rate; `None` without either (no `/shell/measured`).
    pub fn sensor_spec(&self) -> Option<SensorSpec> {
        let loop_hz = self.tick_rate_hz();
        match (&self.sensor, &self.servo) {
            (Some(s), _) => Some(SensorSpec {
                rate_hz: s.rate_hz.unwrap_or(loop_hz),
                latency_s: s.latency_ms * 1e-3,
                noise_rad: s.noise_rad,
                quantisation_rad: s.quantisation_rad,
                seed: s.seed,
                stop_after_s: s.stop_after_s,
            }),
            (None, Some(_)) => Some(SensorSpec::ideal(loop_hz)),
            (None, None) => None,
        }
    }
}

/// Angle strings at `[servo] phi_rad`, `rate_rad_per_s` and the φ of each `steps` pair.
pub(super) fn convert_angles(table: &mut Table, prov: &Provenance) -> Result<(), ConfigError> {
    let Some(Value::Table(servo)) = table.get_mut("servo") else {
        return Ok(());
    };
    for k in ["phi_rad", "rate_rad_per_s"] {
        if let Some(v) = servo.get_mut(k) {
            super::convert_angle(v, &format!("servo.{k}"), prov)?;
        }
    }
    if let Some(Value::Array(steps)) = servo.get_mut("steps") {
        for (i, step) in steps.iter_mut().enumerate() {
            if let Value::Array(pair) = step
                && let Some(phi) = pair.get_mut(1)
            {
                super::convert_angle(phi, &format!("servo.steps[{i}][1]"), prov)?;
            }
        }
    }
    Ok(())
}

/// The largest trajectory read from a CSV, rows.
pub const MAX_TRAJECTORY_ROWS: usize = 1_000_000;

/// Reads `servo.trajectory_csv` (relative to the file that set it) into `servo.trajectory`.
pub(super) fn load_trajectory(c: &mut Config) -> Result<(), ConfigError> {
    let Some(servo) = &c.servo else {
        return Ok(());
    };
    let Some(rel) = servo.trajectory_csv.clone() else {
        return Ok(());
    };
    let key = "servo.trajectory_csv";
    let file = c.provenance.file_of(key).to_owned();
    let path = Path::new(&file)
        .parent()
        .unwrap_or(Path::new(""))
        .join(&rel);
    let bad = |reason: String| ConfigError::Invalid {
        file: file.clone(),
        key: key.to_owned(),
        value: format!("{rel:?}"),
        reason,
    };
    let text = std::fs::read_to_string(&path)
        .map_err(|e| bad(format!("cannot read {}: {e}", path.display())))?;
    let mut rows: Vec<[f64; 2]> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if rows.is_empty() && cells.first().is_some_and(|c| c.parse::<f64>().is_err()) {
            // A header such as `t_s,phi_rad`.
            if cells != ["t_s", "phi_rad"] {
                return Err(bad(format!(
                    "line {}: the header must be `t_s,phi_rad`, not `{line}`",
                    n + 1
                )));
            }
            continue;
        }
        let row = match cells.as_slice() {
            [t, phi] => t
                .parse::<f64>()
                .ok()
                .zip(super::angle::parse_angle(phi))
                .filter(|(t, p)| t.is_finite() && p.is_finite()),
            _ => None,
        };
        let Some((t, phi)) = row else {
            return Err(bad(format!(
                "line {}: expected two finite numbers `t_s,phi_rad`, got `{line}`",
                n + 1
            )));
        };
        if let Some(prev) = rows.last()
            && (t <= prev[0] || t.is_nan())
        {
            return Err(bad(format!(
                "line {}: t_s = {t} must be above the previous {}",
                n + 1,
                prev[0]
            )));
        }
        if rows.is_empty() && t < 0.0 {
            return Err(bad(format!("line {}: t_s = {t} must be ≥ 0", n + 1)));
        }
        if rows.len() >= MAX_TRAJECTORY_ROWS {
            return Err(bad(format!("more than {MAX_TRAJECTORY_ROWS} rows")));
        }
        rows.push([t, phi]);
    }
    if rows.is_empty() {
        return Err(bad("no samples".to_owned()));
    }
    if let Some(s) = &mut c.servo {
        s.trajectory = rows;
    }
    Ok(())
}

/// Containment checks of the second-stage tables (NaN fails every one), with the checker of
/// the first-stage ones.
impl Checker<'_> {
    /// `[servo]`, `[sensor]` and `[plant]`, each if present.
    pub(super) fn second_stage(&self) -> Result<(), ConfigError> {
        let c = self.config;
        if let Some(s) = &c.servo {
            self.servo(s)?;
        }
        if let Some(s) = &c.sensor {
            self.sensor(s)?;
        }
        if let Some(p) = &c.plant {
            self.plant(p)?;
        }
        Ok(())
    }

    /// `[servo]`: the target, the reference's own keys, then the feedback's bounds.
    fn servo(&self, s: &ServoConfig) -> Result<(), ConfigError> {
        self.check(
            within(s.phi_rad, -1e6, 1e6),
            "servo.phi_rad",
            s.phi_rad,
            "must be finite and within ±1e6 rad",
        )?;
        self.reference(s)?;
        if let Some(d) = s.duration_s {
            self.check(
                within(d, 0.0, 1e7) && d > 0.0,
                "servo.duration_s",
                d,
                "must lie in (0, 1e7] s",
            )?;
        }
        self.check(
            within(s.feedback_timeout_ms, 1.0, 60_000.0),
            "servo.feedback_timeout_ms",
            s.feedback_timeout_ms,
            "must lie in [1, 60000] ms",
        )?;
        self.check(
            within(s.feedback_abort_ms, 1.0, 600_000.0)
                && s.feedback_abort_ms > s.feedback_timeout_ms,
            "servo.feedback_abort_ms",
            s.feedback_abort_ms,
            &format!(
                "must lie in (servo.feedback_timeout_ms = {}, 600000] ms",
                s.feedback_timeout_ms
            ),
        )?;
        self.check(
            within(s.integral_time_s, 1e-3, 100.0),
            "servo.integral_time_s",
            s.integral_time_s,
            "must lie in [0.001, 100] s",
        )?;
        self.check(
            within(s.max_correction_rad, 0.0, 1.5) && s.max_correction_rad > 0.0,
            "servo.max_correction_rad",
            s.max_correction_rad,
            "must lie in (0, 1.5] rad",
        )?;
        self.check(
            within(s.sensor_latency_ms, 0.0, 500.0),
            "servo.sensor_latency_ms",
            s.sensor_latency_ms,
            "must lie in [0, 500] ms",
        )?;
        self.check(
            within(s.outlier_gate_rad, 1e-4, 1.0),
            "servo.outlier_gate_rad",
            s.outlier_gate_rad,
            "must lie in [0.0001, 1] rad",
        )?;
        self.check(
            within(s.quasi_static_tolerance_rad, 1e-5, 0.5),
            "servo.quasi_static_tolerance_rad",
            s.quasi_static_tolerance_rad,
            "must lie in [0.00001, 0.5] rad",
        )?;
        self.check(
            within(s.band_margin_rad, 0.0, 0.5),
            "servo.band_margin_rad",
            s.band_margin_rad,
            "must lie in [0, 0.5] rad",
        )
    }

    /// `[servo] reference` and the keys only one reference uses: set only with their
    /// reference, and present and in range with it.
    fn reference(&self, s: &ServoConfig) -> Result<(), ConfigError> {
        let only = |present: bool, key: &str, kind: &str| {
            if present {
                Err(self.fail(
                    key,
                    "(set)",
                    format!("is only used with reference = \"{kind}\""),
                ))
            } else {
                Ok(())
            }
        };
        use ReferenceKind as R;
        only(
            !s.steps.is_empty() && s.reference != R::Steps,
            "servo.steps",
            "steps",
        )?;
        only(
            s.rate_rad_per_s.is_some() && s.reference != R::Rate,
            "servo.rate_rad_per_s",
            "rate",
        )?;
        only(
            s.trajectory_csv.is_some() && s.reference != R::Trajectory,
            "servo.trajectory_csv",
            "trajectory",
        )?;
        match s.reference {
            R::Hold => Ok(()),
            R::Steps => self.steps(&s.steps),
            R::Rate => {
                let r = s.rate_rad_per_s.unwrap_or(f64::NAN);
                self.check(
                    r.is_finite() && r != 0.0 && r.abs() <= 100.0,
                    "servo.rate_rad_per_s",
                    r,
                    "reference = \"rate\" needs a finite axis rate, not 0, |rate| ≤ 100 rad/s",
                )?;
                self.check(
                    within(s.turns, 0.0, 1e6) && s.turns > 0.0,
                    "servo.turns",
                    s.turns,
                    "must lie in (0, 1e6]",
                )
            }
            R::Trajectory if s.trajectory_csv.is_none() => Err(self.fail(
                "servo.trajectory_csv",
                "(unset)",
                "reference = \"trajectory\" needs a CSV file `t_s,phi_rad`",
            )),
            R::Trajectory => Ok(()),
        }
    }

    /// `[servo] steps` with `reference = "steps"`: at least one, times strictly increasing.
    fn steps(&self, steps: &[[f64; 2]]) -> Result<(), ConfigError> {
        if steps.is_empty() {
            return Err(self.fail(
                "servo.steps",
                "[]",
                "reference = \"steps\" needs at least one [t_s, phi_rad] pair",
            ));
        }
        for (i, [t, phi]) in steps.iter().copied().enumerate() {
            let key = format!("servo.steps[{i}]");
            self.check(
                within(t, 0.0, 1e7),
                &format!("{key}[0]"),
                t,
                "t_s must lie in [0, 1e7] s",
            )?;
            self.check(
                within(phi, -1e6, 1e6),
                &format!("{key}[1]"),
                phi,
                "phi_rad must be finite and within ±1e6 rad",
            )?;
            if i > 0 && (t <= steps[i - 1][0] || t.is_nan()) {
                return Err(self.fail(
                    &format!("{key}[0]"),
                    t,
                    "the step times must increase strictly",
                ));
            }
        }
        Ok(())
    }

    /// `[sensor]`.
    fn sensor(&self, s: &SensorConfig) -> Result<(), ConfigError> {
        let loop_hz = self.config.tick_rate_hz();
        if let Some(r) = s.rate_hz {
            self.check(
                within(r, 0.0, loop_hz) && r > 0.0,
                "sensor.rate_hz",
                r,
                &format!("must lie in (0, loop.rate_hz = {loop_hz}] Hz"),
            )?;
        }
        self.check(
            within(s.latency_ms, 0.0, 1000.0),
            "sensor.latency_ms",
            s.latency_ms,
            "must lie in [0, 1000] ms",
        )?;
        self.check(
            within(s.noise_rad, 0.0, 1.0),
            "sensor.noise_rad",
            s.noise_rad,
            "must lie in [0, 1] rad",
        )?;
        self.check(
            within(s.quantisation_rad, 0.0, 1.0),
            "sensor.quantisation_rad",
            s.quantisation_rad,
            "must lie in [0, 1] rad",
        )?;
        if let Some(t) = s.stop_after_s {
            self.check(
                within(t, 0.0, 1e7),
                "sensor.stop_after_s",
                t,
                "must lie in [0, 1e7] s",
            )?;
        }
        Ok(())
    }

    /// `[plant]`: each override, if given.
    fn plant(&self, p: &PlantConfig) -> Result<(), ConfigError> {
        if let Some(a) = p.alpha {
            self.check(
                within(a, 0.0, 100.0) && a > 0.0,
                "plant.alpha",
                a,
                "must lie in (0, 100] (paper eq:Dmatrix)",
            )?;
        }
        if let Some(k) = p.plastic_curvature_per_m {
            self.check(
                within(k, -1e6, 1e6),
                "plant.plastic_curvature_per_m",
                k,
                "must be finite (within ±1e6 1/m)",
            )?;
        }
        if let Some(f) = p.chi_scale {
            self.check(
                within(f, 0.0, 10.0) && f > 0.0,
                "plant.chi_scale",
                f,
                "must lie in (0, 10]",
            )?;
        }
        if let Some(z) = p.damping_ratio {
            self.check(
                within(z, 0.0, 100.0) && z > 0.0,
                "plant.damping_ratio",
                z,
                "must lie in (0, 100]",
            )?;
        }
        Ok(())
    }
}
