//! `precess sweep`: rate and amplitude sweeps through the real control chain, resumable, in
//! parallel, with the actuation thresholds V̄*, V̄** located by simulation.
//!
//! # Runs
//!
//! Every point (ω, V̄) of `[sweep]` is one run of [`run_loop`](crate::runtime::control_loop::run_loop) with the actuator and backend
//! built from the config at that point, exactly as `precess run` builds them, logged to
//! `DIR/runs/<name>.mcap`. Runs go in parallel on a rayon pool (virtual time: bit-identical,
//! as fast as the CPU allows). A finished run writes `DIR/runs/<name>.json` atomically
//! (`<name>.json.tmp`, then a rename), holding its result and the validated config it ran;
//! a rerun skips every run whose result file exists with the same config. A run interrupted
//! (Ctrl-C, kill) has no result file and is run again.
//!
//! # Phase alignment
//!
//! The loop advances the phase from tick 0, so the ramp in covers `ω·ramp_in_s` of phase
//! (0.21 rad at π/30, 1.3 rad at π/5 with a 2 s ramp). A sweep run therefore starts the phase
//! at `t0 − ω·ramp_in` (`t0` = `[waveform] phase0_rad`, the ramp in rounded to ticks): the ramp
//! in ends exactly at `t = t0`, the plateau covers `t ∈ [t0, t0 + 2π·cycles]` at every rate,
//! and θ(t) of different rates overlays. Total rotation is θ at the end of the plateau minus
//! θ at its start.
//!
//! # Thresholds by simulation
//!
//! With `thresholds = true`, V̄* and V̄** are located by bisection on the amplitude in
//! [0, 1500 V] (the amplifier window) to a stated tolerance, each probe a full virtual-time
//! run (sim backend, quasi-static, no log) at the fastest rate of the sweep:
//! V̄* = the smallest amplitude whose plateau turns θ by more than π (the branch starting at
//! t = 0 completes the precession), V̄** = the smallest amplitude that precesses with no snap
//! event during the whole run (ramps included).
//!
//! # Layout
//!
//! `plan` (points and their configs), `probe` (one run of the loop through the recording
//! backend), `point` (one sweep point with its MCAP and result file), `store` (the resumable
//! result store), `compare` (dynamic against quasi-static), `thresholds` (bisection),
//! `run` (the whole sweep), `progress` (how a sweep reports progress; the CLI draws it).

mod compare;
mod error;
mod plan;
mod point;
mod probe;
mod progress;
mod result;
mod run;
mod store;
mod thresholds;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::backend::factory::HardwareOptions;

pub use compare::read_theta;
pub use error::SweepError;
use error::io_err;
pub use plan::{SweepPoint, fidelity_name, plan, point_config, rate_label, rate_text};
pub use probe::build_backend;
pub use progress::{NoProgress, RunProgress, SweepProgress};
pub use result::{DynamicComparison, RunResult, SnapEvent, Trace};
pub use run::run_sweep;
pub use store::write_json_atomic;
pub use thresholds::{ProbeRun, SimThresholds, thresholds_by_simulation};

/// Default bisection tolerance of the thresholds by simulation, volts.
pub const DEFAULT_THRESHOLD_TOLERANCE_V: f64 = 0.5;
/// Largest amplitude a threshold search probes with the cardioid: the amplifier's top (the
/// config cannot ask for more); the window probes up to `limits.max_v − limits.min_v`.
pub const THRESHOLD_MAX_V: f64 = 1500.0;
/// Points kept per run for figures (θ, voltages, curvatures), evenly spaced in ticks.
pub const TRACE_POINTS: u64 = 2000;

/// Options of a sweep (the command line's).
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output directory.
    pub out_dir: PathBuf,
    /// Parallel runs (virtual time); 0 = the available cores.
    pub jobs: usize,
    /// Run the sweep points on the real clock through the config's backend, one at a time.
    pub realtime: bool,
    /// Run every point also with `[model] fidelity = "dynamic"` (virtual time, sim).
    pub dynamic: bool,
    /// Bisection tolerance of the thresholds by simulation, volts.
    pub threshold_tolerance_v: f64,
    /// `--port` / `--arm` for a hardware backend in `--realtime` mode (not armed: 0 V only).
    pub hardware: HardwareOptions,
}

impl SweepOptions {
    /// Defaults for `out_dir`: all cores, virtual time, dynamic extras on, 0.5 V.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            jobs: 0,
            realtime: false,
            dynamic: true,
            threshold_tolerance_v: DEFAULT_THRESHOLD_TOLERANCE_V,
            hardware: HardwareOptions::default(),
        }
    }
}

/// Wall time of each part of a sweep, seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SweepTimes {
    /// The sweep points.
    pub runs_s: f64,
    /// Ticks of the runs done now (not skipped).
    pub runs_ticks: u64,
    /// The dynamic-fidelity runs and their comparison.
    pub dynamic_s: f64,
    /// The thresholds by simulation.
    pub thresholds_s: f64,
}

/// Everything a sweep produced (the report's input).
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    /// The sweep points' results, in plan order.
    pub runs: Vec<RunResult>,
    /// The dynamic-fidelity runs (if asked).
    pub dynamic: Vec<RunResult>,
    /// Thresholds by simulation (if `thresholds = true`).
    pub thresholds: Option<SimThresholds>,
    /// Runs done now / skipped (already finished).
    pub ran: usize,
    /// Runs skipped because a previous invocation finished them.
    pub skipped: usize,
    /// Timings.
    pub times: SweepTimes,
}
