//! One run of the loop through a [`Probe`]: the backend wrapper that records θ at the plateau
//! ends, the snaps and a decimated trace while the loop drives the config's backend.

use crate::backend::BackendKind;
use crate::backend::factory::{FactoryError, HardwareOptions};
use crate::backend::{BackendError, DacBackend, Telemetry};
use crate::config::Config;
use crate::log::LogSender;
use crate::model::Cone;
use crate::runtime::control_loop::{
    LoopExit, LoopOptions, LoopSettings, Progress, StopSignal, run_loop,
};
use crate::runtime::{Clock, MonotonicClock, VirtualClock};

use super::{RunProgress, SnapEvent, SweepError, TRACE_POINTS, Trace};

/// Builds the D/A backend of a validated config through the same factory as
/// `precess run` (sim, or hardware for `--realtime`; hardware runs stay disarmed unless
/// the sweep is armed).
pub fn build_backend(
    cfg: &Config,
    opts: &HardwareOptions,
) -> Result<Box<dyn DacBackend + Send>, SweepError> {
    cfg.backend_plan(opts)
        .and_then(|plan| plan.open())
        .map_err(|e| match e {
            FactoryError::BadInput(m) => {
                SweepError::BadOption(format!("{}: {m}", cfg.provenance.root()))
            }
            FactoryError::Open(error) => SweepError::Backend { error },
        })
}

/// The backend wrapper that records what the loop drove (θ at the plateau ends, snaps, a
/// decimated trace) and reports progress. The loop itself is unchanged.
struct Probe<'a> {
    inner: Box<dyn DacBackend + Send>,
    cone: Cone,
    last: Telemetry,
    phase0_rad: f64,
    rate_rad_per_s: f64,
    tick_rate_hz: f64,
    stride: u64,
    plateau: [u64; 2],
    theta_first: Option<f64>,
    theta_plateau: [f64; 2],
    theta_last: f64,
    prev_phase: Option<f64>,
    snaps: Vec<SnapEvent>,
    trace: Trace,
    progress: Option<&'a dyn RunProgress>,
    since_progress: u64,
}

/// Ticks between two progress reports.
const PROGRESS_EVERY: u64 = 4096;

impl Probe<'_> {
    fn phase(&self, tick: u64) -> f64 {
        self.phase0_rad + self.rate_rad_per_s * (tick as f64 / self.tick_rate_hz)
    }

    fn record(&mut self, tick: u64, volts: [f64; 3]) {
        let phase = self.phase(tick);
        let (theta, kbar, k, snap) = match self.last {
            Telemetry {
                simulated: Some(s), ..
            } => (
                s.theta_unwrapped_rad,
                s.kbar_voigt,
                Some((s.kappa_m, s.theta_unwrapped_rad)),
                s.snap,
            ),
            Telemetry {
                measured: Some(m), ..
            } => (m.theta_rad, [f64::NAN; 3], None, None),
            _ => (f64::NAN, [f64::NAN; 3], None, None),
        };
        if self.theta_first.is_none() {
            self.theta_first = Some(theta);
        }
        self.theta_last = theta;
        // Real-time runs may skip ticks: take the first tick at or after the plateau's start
        // and the last one at or before its end.
        if tick >= self.plateau[0] && self.theta_plateau[0].is_nan() {
            self.theta_plateau[0] = theta;
        }
        if tick <= self.plateau[1] {
            self.theta_plateau[1] = theta;
        }
        if let Some((fraction, dtheta)) = snap {
            let prev = self.prev_phase.unwrap_or(phase);
            self.snaps.push(SnapEvent {
                tick,
                phase_rad: prev + fraction * (phase - prev),
                dtheta_rad: dtheta,
                plateau: self.plateau[0] < tick && tick <= self.plateau[1],
            });
        }
        self.prev_phase = Some(phase);
        if tick.is_multiple_of(self.stride) || snap.is_some() {
            let t = &mut self.trace;
            t.tick.push(tick);
            t.phase_rad.push(phase);
            t.volts.push(volts);
            t.theta_rad.push(theta);
            t.kbar_voigt.push(kbar);
            t.k_voigt
                .push(k.map_or([f64::NAN; 3], |(km, th)| self.cone.voigt_at(km, th)));
        }
        self.since_progress += 1;
        if self.since_progress >= PROGRESS_EVERY {
            if let Some(p) = self.progress {
                p.advance(tick, self.since_progress);
            }
            self.since_progress = 0;
        }
    }
}

impl DacBackend for Probe<'_> {
    fn kind(&self) -> BackendKind {
        self.inner.kind()
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        self.inner.write_volts(tick, volts)?;
        self.last = self.inner.telemetry();
        self.record(tick, volts);
        Ok(())
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        self.inner.safe_state()?;
        if let Some(s) = self.inner.telemetry().simulated {
            self.theta_last = s.theta_unwrapped_rad;
        }
        Ok(())
    }
    fn telemetry(&mut self) -> Telemetry {
        self.last
    }
}

/// What one loop run through a [`Probe`] gave.
pub(super) struct Driven {
    pub(super) exit: LoopExit,
    pub(super) ticks: u64,
    pub(super) total_rotation_rad: f64,
    pub(super) run_rotation_rad: f64,
    pub(super) snaps: Vec<SnapEvent>,
    pub(super) plateau: [u64; 2],
    pub(super) trace: Trace,
    pub(super) backend: &'static str,
}

/// The clock of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum ClockKind {
    Virtual,
    Real,
}

/// Runs the loop for `cfg` (a point config) through a probe (keeping a decimated trace if
/// `trace`), reporting to `progress`.
pub(super) fn drive(
    cfg: &Config,
    backend: Box<dyn DacBackend + Send>,
    clock: ClockKind,
    log: Option<&LogSender>,
    stop: &StopSignal,
    trace: bool,
    progress: Option<&dyn RunProgress>,
) -> Result<Driven, SweepError> {
    let shell = cfg.shell_params().map_err(|source| SweepError::Model {
        file: cfg.provenance.root().to_owned(),
        source,
    })?;
    let mut actuator = cfg.actuator()?;
    let env = actuator.envelope;
    let plateau = [env.ramp_in_ticks(), env.stop_tick()];
    let total_ticks = env.end_tick() + 1;
    let backend_name = backend.kind().as_str();
    let mut probe = Probe {
        inner: backend,
        cone: Cone::new(shell.material),
        last: Telemetry::NONE,
        phase0_rad: cfg.waveform.phase0_rad,
        rate_rad_per_s: cfg.waveform.rate_rad_per_s,
        tick_rate_hz: cfg.tick_rate_hz(),
        stride: if trace {
            (total_ticks / TRACE_POINTS).max(1)
        } else {
            u64::MAX
        },
        plateau,
        theta_first: None,
        theta_plateau: [f64::NAN; 2],
        theta_last: f64::NAN,
        prev_phase: None,
        snaps: Vec::new(),
        trace: Trace::default(),
        progress,
        since_progress: 0,
    };
    if let Some(s) = probe.inner.telemetry().simulated {
        probe.theta_first = Some(s.theta_unwrapped_rad);
    }
    let options = LoopOptions {
        duration_s: None,
        virtual_time: clock == ClockKind::Virtual,
        scene: false,
    };
    let settings = LoopSettings::from_config(cfg, &options);
    let (mut virtual_clock, mut real_clock);
    let clock: &mut dyn Clock = match clock {
        ClockKind::Virtual => {
            virtual_clock = VirtualClock::new();
            &mut virtual_clock
        }
        ClockKind::Real => {
            real_clock = MonotonicClock::new()?;
            &mut real_clock
        }
    };
    let report = run_loop(
        clock,
        &mut probe,
        &mut actuator,
        log,
        &settings,
        stop,
        &Progress::new(),
    )?;
    if let Some(p) = progress {
        p.advance(report.last_tick, probe.since_progress);
    }
    Ok(Driven {
        exit: report.exit,
        ticks: report.last_tick + 1,
        total_rotation_rad: probe.theta_plateau[1] - probe.theta_plateau[0],
        run_rotation_rad: probe.theta_last - probe.theta_first.unwrap_or(f64::NAN),
        snaps: probe.snaps,
        plateau,
        trace: probe.trace,
        backend: backend_name,
    })
}
