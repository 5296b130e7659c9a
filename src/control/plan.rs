//! What the servo is built from: plain, validated data (SPEC §11 `[servo]` with the shell,
//! the voltage law and the loop it serves). The config builds a [`ServoPlan`]
//! (`Config::servo_plan`); the servo itself never reads the config.

use serde::{Deserialize, Serialize};

use crate::actuation::{Envelope, Shape};
use crate::control::Reference;
use crate::model::{ActuatorParams, ShellParams};

/// `[servo] feedforward`: how the phase is computed from the wanted axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeedforwardKind {
    /// The inverse of the model's stable branch (default).
    #[default]
    Model,
    /// The paper's open loop: the phase is twice the axis angle (exact for an isotropic
    /// shell; the cardioid law at ω = 2·axis rate).
    Paper,
}

/// The servo's own settings (`[servo]`'s numbers, validated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoSettings {
    /// Use the measured axis (false: feedforward only).
    pub feedback: bool,
    /// The feedforward law.
    pub feedforward: FeedforwardKind,
    /// No new sample for this long: hold the phase open loop, ms.
    pub feedback_timeout_ms: f64,
    /// No new sample for this long: soft stop, exit 1, ms.
    pub feedback_abort_ms: f64,
    /// Time constant of the integral action on the model mismatch, s.
    pub integral_time_s: f64,
    /// Anti-windup: the integrator's bound, rad of axis.
    pub max_correction_rad: f64,
    /// The controller's knowledge of the sensor's delay (sample to arrival), ms.
    pub sensor_latency_ms: f64,
    /// A sample this far (rad of axis) from the prediction is an outlier unless the next one
    /// confirms it.
    pub outlier_gate_rad: f64,
    /// The quasi-static tolerance of the rate limit's derivation, rad.
    pub quasi_static_tolerance_rad: f64,
    /// Margin kept from a learned band's edges, rad.
    pub band_margin_rad: f64,
}

/// Everything a [`Servo`](crate::control::Servo) is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoPlan {
    /// The servo's model of the shell (never the plant's truth).
    pub shell: ShellParams,
    /// The model's actuators.
    pub actuators: ActuatorParams,
    /// The shape of the voltage law.
    pub shape: Shape,
    /// The working amplitude (`[waveform] amplitude_v`), volts.
    pub amplitude_v: f64,
    /// What the axis should do.
    pub reference: Reference,
    /// The servo's settings.
    pub settings: ServoSettings,
    /// The loop's tick rate, Hz.
    pub tick_rate_hz: f64,
    /// The safety chain's slew limit, V/s.
    pub slew_v_per_s: f64,
    /// The model's damping ratio (`[model] damping_ratio`).
    pub damping_ratio: f64,
    /// The run's ramp envelope.
    pub envelope: Envelope,
    /// The plant is run (and modelled) with the dynamic fidelity.
    pub dynamic: bool,
}
