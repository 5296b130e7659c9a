//! The loop's settings: from the validated config and the run's options, in one place for
//! `precess run` and the sweep.

use crate::actuation::seconds_to_ticks;
use crate::config::{Config, Overrun};

use super::TripPolicy;
use crate::runtime::OverrunPolicy;

/// Loop settings (from the validated config and the command line): see
/// [`from_config`](Self::from_config).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Tick rate, Hz.
    pub rate_hz: u32,
    /// Overrun policy.
    pub overrun: OverrunPolicy,
    /// Start the soft stop at this tick at the latest (`--duration`).
    pub stop_at_tick: Option<u64>,
    /// Amplitude V̄ (for the command log).
    pub amplitude_v: f64,
    /// Wait for room in the log queue instead of dropping (virtual time only).
    pub blocking_log: bool,
    /// Publish `/shell/scene` every this many ticks (None: the channel is off and nothing
    /// is computed for it).
    pub scene_every_ticks: Option<u64>,
    /// Disk radius for the scene mesh, m.
    pub radius_m: f64,
    /// What a trip of the far end does (`[backend] on_trip`, `max_recoveries`).
    pub trip: TripPolicy,
}

/// How a run uses its config: the options of `precess run` (and the sweep's choices).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopOptions {
    /// `--duration`: run this many seconds, the configured ramp out included (the soft stop
    /// starts `ramp_out_s` before). `None`: the config's whole envelope.
    pub duration_s: Option<f64>,
    /// The run is on a virtual clock: the log queue is waited on, nothing is dropped.
    pub virtual_time: bool,
    /// Publish `/shell/scene` at the config's `[log] scene_hz` (when it is above 0).
    pub scene: bool,
}

impl LoopSettings {
    /// Settings with the defaults of a config without `[log] scene_hz`: skip, no scene, no
    /// forced stop, a log that drops rather than waits, `on_trip = "stop"`.
    pub fn new(rate_hz: u32, amplitude_v: f64) -> Self {
        Self {
            rate_hz,
            overrun: OverrunPolicy::Skip,
            stop_at_tick: None,
            amplitude_v,
            blocking_log: false,
            scene_every_ticks: None,
            radius_m: 0.0,
            trip: TripPolicy::default(),
        }
    }

    /// The settings of a run of the validated `cfg` with `options`.
    pub fn from_config(cfg: &Config, options: &LoopOptions) -> Self {
        let rate_hz = cfg.r#loop.rate_hz;
        let ticks = |seconds: f64| (seconds * f64::from(rate_hz)).round() as u64;
        let scene_hz = cfg.log.scene_hz;
        Self {
            rate_hz,
            overrun: cfg.r#loop.overrun.into(),
            stop_at_tick: options
                .duration_s
                .map(|d| ticks(d).saturating_sub(ticks(cfg.waveform.ramp_out_s))),
            amplitude_v: cfg.waveform.amplitude_v,
            blocking_log: options.virtual_time,
            scene_every_ticks: (options.scene && scene_hz > 0.0)
                .then(|| ((f64::from(rate_hz) / scene_hz).round() as u64).max(1)),
            radius_m: cfg.shell.radius_m,
            trip: TripPolicy {
                on_trip: cfg.backend.on_trip,
                max_recoveries: cfg.backend.max_recoveries,
                resume_ramp_ticks: seconds_to_ticks(cfg.waveform.ramp_in_s, f64::from(rate_hz)),
            },
        }
    }
}

impl From<Overrun> for OverrunPolicy {
    fn from(o: Overrun) -> Self {
        match o {
            Overrun::Skip => OverrunPolicy::Skip,
            Overrun::CatchUp => OverrunPolicy::CatchUp,
        }
    }
}
