//! What a sweep run did: the content of `runs/<name>.json`, read by the report and figures.

use serde::{Deserialize, Serialize};

/// A snap-through seen in a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SnapEvent {
    /// Tick of the snap.
    pub tick: u64,
    /// Phase of the fold, rad (interpolated within the tick).
    pub phase_rad: f64,
    /// Jump of θ, rad.
    pub dtheta_rad: f64,
    /// During the plateau (not a ramp).
    pub plateau: bool,
}

/// Decimated signals of a run, for figures.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Tick of each point.
    pub tick: Vec<u64>,
    /// Phase t, rad.
    pub phase_rad: Vec<f64>,
    /// Envelope-free view: output voltages V1..V3, volts.
    pub volts: Vec<[f64; 3]>,
    /// θ unwrapped, rad (NaN without telemetry).
    pub theta_rad: Vec<f64>,
    /// Inelastic curvature k̄ (Voigt k11, k22, 2k12), 1/m.
    pub kbar_voigt: Vec<[f64; 3]>,
    /// Equilibrium curvature k (Voigt), 1/m.
    pub k_voigt: Vec<[f64; 3]>,
}

/// What one run did (the content of `runs/<name>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// File stem.
    pub name: String,
    /// ω, rad/s.
    pub rate_rad_per_s: f64,
    /// V̄, volts.
    pub amplitude_v: f64,
    /// `quasi_static` or `dynamic`.
    pub fidelity: String,
    /// θ(end of plateau) − θ(start of plateau), rad.
    pub total_rotation_rad: f64,
    /// θ(last tick) − θ(before the first), rad (ramps included).
    pub run_rotation_rad: f64,
    /// Snap-through events in the whole run.
    pub snaps: u64,
    /// Snap-throughs during the plateau.
    pub snaps_plateau: u64,
    /// Every snap.
    pub snap_events: Vec<SnapEvent>,
    /// Ticks run.
    pub ticks: u64,
    /// First and last tick of the plateau.
    pub plateau_ticks: [u64; 2],
    /// Loop rate, Hz.
    pub rate_hz: u32,
    /// Real clock and the config's backend (`--realtime`) rather than virtual time.
    pub realtime: bool,
    /// Backend name.
    pub backend: String,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// MCAP of the run, relative to the sweep directory.
    pub mcap: String,
    /// MCAP messages written.
    pub log_records: u64,
    /// MCAP records dropped (always 0 in virtual time).
    pub log_dropped: u64,
    /// Dynamic runs: largest |θ_dynamic − θ_quasi-static| over the run, from both MCAPs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dynamic_vs_quasi_static: Option<DynamicComparison>,
    /// Decimated signals.
    pub trace: Trace,
    /// The validated config of the run, JSON (a rerun with another config redoes the run).
    pub config_json: String,
}

/// θ of a `dynamic` run against the quasi-static run of the same point, tick by tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DynamicComparison {
    /// The quasi-static run compared with.
    pub quasi_static_run: String,
    /// max |θ_dyn − θ_qs| over every tick, rad.
    pub max_abs_diff_rad: f64,
    /// Phase at that maximum, rad.
    pub phase_at_max_rad: f64,
    /// max over the plateau only, rad.
    pub max_abs_diff_plateau_rad: f64,
    /// Ticks compared.
    pub ticks: u64,
    /// Decimated (phase, θ_dyn − θ_qs) for a figure.
    pub diff_trace: Vec<[f64; 2]>,
}
