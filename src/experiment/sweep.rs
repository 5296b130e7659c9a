//! `precess sweep`: rate and amplitude sweeps through the real control chain, resumable, in
//! parallel, with the actuation thresholds V̄*, V̄** located by simulation.
//!
//! # Runs
//!
//! Every point (ω, V̄) of `[sweep]` is one run of [`run_loop`] with the actuator and backend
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

use std::f64::consts::PI;
use std::fs;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::actuation::seconds_to_ticks;
use crate::backend::factory::{FactoryError, HardwareOptions, open_backend};
use crate::backend::{BackendError, DacBackend, Telemetry};
use crate::config::{BackendKind, Config, ConfigError, Fidelity, Overrun};
use crate::log::{LogError, LogOptions, LogWriter, topics};
use crate::model::{Cone, ModelError};
use crate::runtime::control_loop::{LoopExit, LoopSettings, Progress, StopSignal, run_loop};
use crate::runtime::{MonotonicClock, OverrunPolicy, RealtimeOptions, RuntimeError, VirtualClock};

/// Default bisection tolerance of the thresholds by simulation, volts.
pub const DEFAULT_THRESHOLD_TOLERANCE_V: f64 = 0.5;
/// Largest amplitude a threshold search probes: the amplifier's top (the config cannot ask
/// for more).
pub const THRESHOLD_MAX_V: f64 = 1500.0;
/// Points kept per run for figures (θ, voltages, curvatures), evenly spaced in ticks.
pub const TRACE_POINTS: u64 = 2000;

/// A sweep failure. [`is_bad_input`](Self::is_bad_input) tells exit 2 from exit 1.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// The config is invalid (at load or at a sweep point).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The config has no `[sweep]` table.
    #[error(
        "{file}: no [sweep] table: `precess sweep` needs `[sweep] rates_rad_per_s` and \
         `amplitudes_v` (see config/sweep-rates.toml)"
    )]
    NoSweep {
        /// The config file.
        file: String,
    },
    /// The shell or actuator parameters are out of the model's range.
    #[error("{file}: {source}")]
    Model {
        /// The config file.
        file: String,
        /// The model's error.
        source: ModelError,
    },
    /// A bad option (e.g. a tolerance).
    #[error("{0}")]
    BadOption(String),
    /// The configured backend could not be opened or started.
    #[error("backend: {error}; nothing was written beyond the start-up")]
    Backend {
        /// The backend's error.
        error: crate::backend::BackendError,
    },
    /// Logging failed.
    #[error(transparent)]
    Log(#[from] LogError),
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A result file could not be encoded.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// The loop could not run.
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    /// A run ended on a backend fault.
    #[error("run {name}: backend fault: {error}; safe state {}", if *safe_state_ok { "reached (0 V)" } else { "NOT confirmed" })]
    Fault {
        /// The run.
        name: String,
        /// The backend's error.
        error: BackendError,
        /// Whether 0 V was confirmed.
        safe_state_ok: bool,
    },
    /// A figure could not be drawn.
    #[error("figure {path}: {message}")]
    Plot {
        /// The figure file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Stopped by a signal: finished runs are kept, the rest is done by a rerun.
    #[error(
        "interrupted: {done} of {total} runs finished (their MCAP and result files are kept); \
         run the same command again to resume"
    )]
    Interrupted {
        /// Runs with a result file.
        done: usize,
        /// Runs in the sweep.
        total: usize,
    },
}

impl SweepError {
    /// Whether this is bad input (exit 2) rather than a runtime failure (exit 1).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            SweepError::Config(_)
                | SweepError::NoSweep { .. }
                | SweepError::Model { .. }
                | SweepError::BadOption(_)
        )
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.to_owned(),
        source,
    }
}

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
    /// Draw progress bars (otherwise one line per finished run on stderr).
    pub progress_bars: bool,
    /// `--port` / `--arm` for a hardware backend in `--realtime` mode (not armed: 0 V only).
    pub hardware: HardwareOptions,
}

impl SweepOptions {
    /// Defaults for `out_dir`: all cores, virtual time, dynamic extras on, 0.5 V, bars if
    /// stderr is a terminal.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            jobs: 0,
            realtime: false,
            dynamic: true,
            threshold_tolerance_v: DEFAULT_THRESHOLD_TOLERANCE_V,
            progress_bars: std::io::stderr().is_terminal(),
            hardware: HardwareOptions::default(),
        }
    }
}

/// One point of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// File stem of the run (`qs_pi-30_1500V`).
    pub name: String,
    /// ω, rad/s.
    pub rate_rad_per_s: f64,
    /// V̄, volts.
    pub amplitude_v: f64,
    /// Model fidelity of the sim backend.
    pub fidelity: Fidelity,
}

/// `pi-30` for π/30, else the rate in rad/s with 6 significant digits (`0.0209440`).
pub fn rate_label(rate_rad_per_s: f64) -> String {
    let n = PI / rate_rad_per_s;
    let rounded = n.round();
    if rounded >= 1.0 && (n - rounded).abs() < 1e-9 * n {
        format!("pi-{}", rounded as u64)
    } else {
        format!("{rate_rad_per_s:.6e}").replace('.', "p")
    }
}

/// `π/30 rad/s` for the report, or the number.
pub fn rate_text(rate_rad_per_s: f64) -> String {
    let label = rate_label(rate_rad_per_s);
    match label.strip_prefix("pi-") {
        Some(n) => format!("π/{n} rad/s"),
        None => format!("{rate_rad_per_s:.6} rad/s"),
    }
}

fn fidelity_tag(f: Fidelity) -> &'static str {
    match f {
        Fidelity::QuasiStatic => "qs",
        Fidelity::Dynamic => "dyn",
        Fidelity::Analysis => "an",
    }
}

/// The config's name for a fidelity.
pub fn fidelity_name(f: Fidelity) -> &'static str {
    match f {
        Fidelity::QuasiStatic => "quasi_static",
        Fidelity::Dynamic => "dynamic",
        Fidelity::Analysis => "analysis",
    }
}

impl SweepPoint {
    /// The point (ω, V̄) at `fidelity`, named after them.
    pub fn new(rate_rad_per_s: f64, amplitude_v: f64, fidelity: Fidelity) -> Self {
        let amp = if amplitude_v.fract() == 0.0 {
            format!("{amplitude_v:.0}V")
        } else {
            format!("{amplitude_v}V").replace('.', "p")
        };
        Self {
            name: format!(
                "{}_{}_{amp}",
                fidelity_tag(fidelity),
                rate_label(rate_rad_per_s)
            ),
            rate_rad_per_s,
            amplitude_v,
            fidelity,
        }
    }
}

/// The sweep's points: every rate × amplitude at the config's fidelity (the `analysis`
/// fidelity runs the quasi-static tracker), longest runs first (load balance).
pub fn plan(cfg: &Config) -> Vec<SweepPoint> {
    let Some(sw) = &cfg.sweep else {
        return Vec::new();
    };
    let fidelity = match cfg.model.fidelity {
        Fidelity::Dynamic => Fidelity::Dynamic,
        _ => Fidelity::QuasiStatic,
    };
    let mut rates = sw.rates_rad_per_s.clone();
    rates.sort_by(f64::total_cmp);
    let mut points = Vec::new();
    for &r in &rates {
        for &a in &sw.amplitudes_v {
            points.push(SweepPoint::new(r, a, fidelity));
        }
    }
    points
}

/// The config of one run: `[waveform]` at the point (rate, amplitude, the sweep's cycles,
/// phase aligned so the plateau starts at `t0`), the point's fidelity, no `[sweep]`;
/// validated again.
pub fn point_config(base: &Config, point: &SweepPoint) -> Result<Config, ConfigError> {
    let mut c = base.clone();
    let cycles = base.sweep.as_ref().map_or(1.0, |s| s.cycles);
    c.waveform.rate_rad_per_s = point.rate_rad_per_s;
    c.waveform.amplitude_v = point.amplitude_v;
    c.waveform.cycles = Some(cycles);
    c.waveform.duration_s = None;
    let ramp_in_ticks = seconds_to_ticks(base.waveform.ramp_in_s, base.tick_rate_hz());
    c.waveform.phase0_rad = base.waveform.phase0_rad
        - point.rate_rad_per_s * (ramp_in_ticks as f64 / base.tick_rate_hz());
    c.model.fidelity = point.fidelity;
    c.sweep = None;
    c.validate()?;
    Ok(c)
}

/// Builds the D/A backend of a validated config through the same factory as
/// `precess run` (sim, or hardware for `--realtime`; hardware runs stay disarmed unless
/// the sweep is armed).
pub fn build_backend(
    cfg: &Config,
    opts: &HardwareOptions,
) -> Result<Box<dyn DacBackend + Send>, SweepError> {
    open_backend(cfg, opts).map_err(|e| match e {
        FactoryError::BadInput(m) => {
            SweepError::BadOption(format!("{}: {m}", cfg.provenance.root()))
        }
        FactoryError::Open(error) => SweepError::Backend { error },
    })
}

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

/// The backend wrapper that records what the loop drove (θ at the plateau ends, snaps, a
/// decimated trace) and feeds progress bars. The loop itself is unchanged.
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
    bar: Option<&'a ProgressBar>,
    overall: Option<&'a ProgressBar>,
    since_bar: u64,
}

const BAR_EVERY: u64 = 4096;

impl Probe<'_> {
    fn phase(&self, tick: u64) -> f64 {
        self.phase0_rad + self.rate_rad_per_s * (tick as f64 / self.tick_rate_hz)
    }

    fn record(&mut self, tick: u64, volts: [f64; 3]) {
        let phase = self.phase(tick);
        let (theta, kbar, k, snap) = match self.last {
            Telemetry::Simulated(s) => (
                s.theta_unwrapped_rad,
                s.kbar_voigt,
                Some((s.kappa_m, s.theta_unwrapped_rad)),
                s.snap,
            ),
            Telemetry::Measured(m) => (m.theta_rad, [f64::NAN; 3], None, None),
            Telemetry::None => (f64::NAN, [f64::NAN; 3], None, None),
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
        self.since_bar += 1;
        if self.since_bar >= BAR_EVERY {
            if let Some(b) = self.bar {
                b.set_position(tick);
            }
            if let Some(b) = self.overall {
                b.inc(self.since_bar);
            }
            self.since_bar = 0;
        }
    }
}

impl DacBackend for Probe<'_> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        self.inner.write_volts(tick, volts)?;
        self.last = self.inner.telemetry();
        self.record(tick, volts);
        Ok(())
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        self.inner.safe_state()?;
        if let Telemetry::Simulated(s) = self.inner.telemetry() {
            self.theta_last = s.theta_unwrapped_rad;
        }
        Ok(())
    }
    fn telemetry(&mut self) -> Telemetry {
        self.last
    }
}

/// What one loop run through a [`Probe`] gave.
struct Driven {
    exit: LoopExit,
    ticks: u64,
    total_rotation_rad: f64,
    run_rotation_rad: f64,
    snaps: Vec<SnapEvent>,
    plateau: [u64; 2],
    trace: Trace,
    backend: &'static str,
}

/// The clock of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ClockKind {
    Virtual,
    Real,
}

/// Runs the loop for `cfg` (a point config) through a probe.
fn drive(
    cfg: &Config,
    backend: Box<dyn DacBackend + Send>,
    clock: ClockKind,
    log: Option<&crate::log::LogSender>,
    stop: &StopSignal,
    trace: bool,
    (bar, overall): (Option<&ProgressBar>, Option<&ProgressBar>),
) -> Result<Driven, SweepError> {
    let shell = cfg.shell_params().map_err(|source| SweepError::Model {
        file: cfg.provenance.root().to_owned(),
        source,
    })?;
    let mut actuator = cfg.actuator()?;
    let env = actuator.envelope;
    let plateau = [env.ramp_in_ticks(), env.stop_tick()];
    let total_ticks = env.end_tick() + 1;
    let backend_name = backend.name();
    let mut probe = Probe {
        inner: backend,
        cone: Cone::new(shell.material),
        last: Telemetry::None,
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
        bar,
        overall,
        since_bar: 0,
    };
    if let Telemetry::Simulated(s) = probe.inner.telemetry() {
        probe.theta_first = Some(s.theta_unwrapped_rad);
    }
    let mut settings = LoopSettings {
        rate_hz: cfg.r#loop.rate_hz,
        overrun: match cfg.r#loop.overrun {
            Overrun::Skip => OverrunPolicy::Skip,
            Overrun::CatchUp => OverrunPolicy::CatchUp,
        },
        stop_at_tick: None,
        amplitude_v: cfg.waveform.amplitude_v,
        epoch_offset_ns: None,
        blocking_log: clock == ClockKind::Virtual,
        scene_every_ticks: None,
        radius_m: cfg.shell.radius_m,
    };
    let progress = Progress::new();
    let report = match clock {
        ClockKind::Virtual => run_loop(
            &mut VirtualClock::new(),
            &mut probe,
            &mut actuator,
            log,
            &settings,
            stop,
            &progress,
        )?,
        ClockKind::Real => {
            let mut c = MonotonicClock::new()?;
            settings.epoch_offset_ns = Some(c.unix_epoch_offset_ns());
            run_loop(
                &mut c,
                &mut probe,
                &mut actuator,
                log,
                &settings,
                stop,
                &progress,
            )?
        }
    };
    if let Some(b) = overall {
        b.inc(probe.since_bar);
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

/// Progress display: a sweep bar and one bar per running run (drawn only on a terminal;
/// otherwise one line per finished run on stderr).
pub struct SweepProgress {
    multi: Option<MultiProgress>,
    overall: ProgressBar,
}

impl SweepProgress {
    fn new(bars: bool, total_ticks: u64) -> Self {
        let multi = bars.then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr()));
        let overall = match &multi {
            Some(m) => {
                let b = m.add(ProgressBar::new(total_ticks));
                b.set_style(
                    ProgressStyle::with_template(
                        "sweep {elapsed_precise} [{bar:30}] {percent:>3}% {pos}/{len} ticks ({per_sec}) eta {eta}",
                    )
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
                );
                b
            }
            None => ProgressBar::hidden(),
        };
        Self { multi, overall }
    }

    fn run_bar(&self, name: &str, ticks: u64) -> ProgressBar {
        match &self.multi {
            Some(m) => {
                let b = m.add(ProgressBar::new(ticks));
                b.set_style(
                    ProgressStyle::with_template("  {prefix:24} [{bar:30}] {percent:>3}%")
                        .unwrap_or_else(|_| ProgressStyle::default_bar())
                        .progress_chars("=> "),
                );
                b.set_prefix(name.to_owned());
                b
            }
            None => ProgressBar::hidden(),
        }
    }

    fn line(&self, text: &str) {
        match &self.multi {
            Some(m) => {
                let _ = m.println(text);
            }
            None => eprintln!("{text}"),
        }
    }

    fn finish(&self) {
        self.overall.finish_and_clear();
        if let Some(m) = &self.multi {
            let _ = m.clear();
        }
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    {
        use std::io::Write;
        let mut f = fs::File::create(&tmp).map_err(io_err(&tmp))?;
        f.write_all(bytes).map_err(io_err(&tmp))?;
        f.sync_all().map_err(io_err(&tmp))?;
    }
    fs::rename(&tmp, path).map_err(io_err(path))
}

/// Writes `value` as pretty JSON to `path` atomically (`path.tmp`, fsync, rename).
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> Result<(), SweepError> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|source| SweepError::Json {
        path: path.to_owned(),
        source,
    })?;
    write_atomic(path, &bytes)
}

/// The result file of a finished run whose config is `config_json` and whose MCAP exists.
fn finished_result(dir: &Path, name: &str, config_json: &str) -> Option<RunResult> {
    let path = dir.join("runs").join(format!("{name}.json"));
    let text = fs::read_to_string(path).ok()?;
    let r: RunResult = serde_json::from_str(&text).ok()?;
    (r.config_json == config_json && dir.join(&r.mcap).is_file()).then_some(r)
}

/// One run: config → backend → loop with the MCAP log → result file.
#[allow(clippy::too_many_arguments)]
fn run_point(
    dir: &Path,
    cfg: &Config,
    point: &SweepPoint,
    clock: ClockKind,
    stop: &StopSignal,
    ui: &SweepProgress,
    compare_with: Option<&RunResult>,
    hardware: &HardwareOptions,
) -> Result<RunResult, SweepError> {
    let config_json = cfg.to_json()?;
    let mcap_rel = format!("runs/{}.mcap", point.name);
    let mcap_path = dir.join(&mcap_rel);
    let backend = build_backend(cfg, hardware)?;
    let options = LogOptions::default().with_config(cfg.to_toml_string()?, config_json.clone());
    let (writer, sender) = LogWriter::create(&mcap_path, options)?;
    let ticks = cfg.actuator()?.envelope.end_tick() + 1;
    let bar = ui.run_bar(&point.name, ticks);
    let started = Instant::now();
    let driven = drive(
        cfg,
        backend,
        clock,
        Some(&sender),
        stop,
        true,
        (Some(&bar), Some(&ui.overall)),
    );
    drop(sender);
    bar.finish_and_clear();
    let stats = writer.finish();
    let driven = driven?;
    let stats = stats?;
    let wall_s = started.elapsed().as_secs_f64();
    match driven.exit {
        LoopExit::Completed => {}
        LoopExit::Stopped { .. } => {
            return Err(SweepError::Interrupted { done: 0, total: 0 });
        }
        LoopExit::Fault {
            error,
            safe_state_ok,
        } => {
            return Err(SweepError::Fault {
                name: point.name.clone(),
                error,
                safe_state_ok,
            });
        }
    }
    let dynamic_vs_quasi_static = match compare_with {
        Some(qs) => Some(compare_theta(
            &dir.join(&qs.mcap),
            &mcap_path,
            &qs.name,
            cfg,
            driven.plateau,
        )?),
        None => None,
    };
    let snaps_plateau = driven.snaps.iter().filter(|s| s.plateau).count() as u64;
    let result = RunResult {
        name: point.name.clone(),
        rate_rad_per_s: point.rate_rad_per_s,
        amplitude_v: point.amplitude_v,
        fidelity: fidelity_name(point.fidelity).to_owned(),
        total_rotation_rad: driven.total_rotation_rad,
        run_rotation_rad: driven.run_rotation_rad,
        snaps: driven.snaps.len() as u64,
        snaps_plateau,
        snap_events: driven.snaps,
        ticks: driven.ticks,
        plateau_ticks: driven.plateau,
        rate_hz: cfg.r#loop.rate_hz,
        realtime: clock == ClockKind::Real,
        backend: driven.backend.to_owned(),
        wall_s,
        mcap: mcap_rel,
        log_records: stats.records_written,
        log_dropped: stats.records_dropped,
        dynamic_vs_quasi_static,
        trace: driven.trace,
        config_json,
    };
    write_json_atomic(
        &dir.join("runs").join(format!("{}.json", point.name)),
        &result,
    )?;
    ui.line(&format!(
        "done {}: rotation {:+.4} rad ({:+.3} turns of θ), {} snap(s), {} ticks in {:.2} s wall ({:.0} ticks/s)",
        result.name,
        result.total_rotation_rad,
        result.total_rotation_rad / std::f64::consts::TAU,
        result.snaps,
        result.ticks,
        wall_s,
        result.ticks as f64 / wall_s.max(1e-9)
    ));
    Ok(result)
}

/// θ_unwrapped of every `/shell/state` message of a finished MCAP, in log order.
pub fn read_theta(path: &Path) -> Result<Vec<f64>, SweepError> {
    #[derive(Deserialize)]
    struct View {
        theta_unwrapped_rad: f64,
    }
    let bytes = fs::read(path).map_err(io_err(path))?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| {
        SweepError::Log(LogError::NotMcap {
            path: path.to_owned(),
            source: e,
        })
    })?;
    let mut out = Vec::new();
    for m in stream {
        let m = m.map_err(|e| {
            SweepError::Log(LogError::NotMcap {
                path: path.to_owned(),
                source: e,
            })
        })?;
        if m.channel.topic == topics::SHELL_STATE {
            let v: View = serde_json::from_slice(&m.data).map_err(|source| SweepError::Json {
                path: path.to_owned(),
                source,
            })?;
            out.push(v.theta_unwrapped_rad);
        }
    }
    Ok(out)
}

fn compare_theta(
    qs_mcap: &Path,
    dyn_mcap: &Path,
    qs_name: &str,
    cfg: &Config,
    plateau: [u64; 2],
) -> Result<DynamicComparison, SweepError> {
    let (a, b) = rayon::join(|| read_theta(qs_mcap), || read_theta(dyn_mcap));
    let (a, b) = (a?, b?);
    let n = a.len().min(b.len());
    let stride = (n as u64 / TRACE_POINTS).max(1) as usize;
    let phase = |tick: usize| {
        cfg.waveform.phase0_rad + cfg.waveform.rate_rad_per_s * (tick as f64 / cfg.tick_rate_hz())
    };
    let (mut max, mut at, mut max_plateau) = (0.0f64, 0usize, 0.0f64);
    let mut diff_trace = Vec::new();
    for i in 0..n {
        let d = b[i] - a[i];
        if d.abs() > max {
            max = d.abs();
            at = i;
        }
        if (plateau[0] as usize..=plateau[1] as usize).contains(&i) {
            max_plateau = max_plateau.max(d.abs());
        }
        if i % stride == 0 {
            diff_trace.push([phase(i), d]);
        }
    }
    Ok(DynamicComparison {
        quasi_static_run: qs_name.to_owned(),
        max_abs_diff_rad: max,
        phase_at_max_rad: phase(at),
        max_abs_diff_plateau_rad: max_plateau,
        ticks: n as u64,
        diff_trace,
    })
}

/// One threshold probe: amplitude, rotation over the plateau, snaps in the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProbeRun {
    /// V̄, volts.
    pub amplitude_v: f64,
    /// θ(end of plateau) − θ(start), rad.
    pub total_rotation_rad: f64,
    /// Snap events in the run (ramps included).
    pub snaps: u64,
    /// Snap events during the plateau.
    pub snaps_plateau: u64,
}

impl ProbeRun {
    /// The branch from t = 0 completed the precession.
    pub fn precesses(&self) -> bool {
        self.total_rotation_rad.abs() > PI
    }
}

/// The thresholds located by simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimThresholds {
    /// V̄* by simulation (None: not found up to 1500 V), volts.
    pub v_star: Option<f64>,
    /// V̄** by simulation, volts.
    pub v_double_star: Option<f64>,
    /// Bisection tolerance, volts.
    pub tolerance_v: f64,
    /// Rate of the probes, rad/s.
    pub probe_rate_rad_per_s: f64,
    /// Loop rate of the probes, Hz.
    pub probe_loop_rate_hz: u32,
    /// Every probe run.
    pub probes: Vec<ProbeRun>,
    /// Ticks run by all probes.
    pub probe_ticks: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Probe config JSON at amplitude 1500 V (a rerun with another config recomputes).
    pub config_json: String,
}

fn probe(cfg: &Config, amplitude_v: f64, stop: &StopSignal) -> Result<(ProbeRun, u64), SweepError> {
    let point = SweepPoint::new(
        cfg.waveform.rate_rad_per_s,
        amplitude_v,
        Fidelity::QuasiStatic,
    );
    let mut c = cfg.clone();
    c.waveform.amplitude_v = point.amplitude_v;
    c.validate()?;
    let backend = build_backend(&c, &HardwareOptions::default())?;
    let d = drive(
        &c,
        backend,
        ClockKind::Virtual,
        None,
        stop,
        false,
        (None, None),
    )?;
    if !matches!(d.exit, LoopExit::Completed) {
        return Err(SweepError::Interrupted { done: 0, total: 0 });
    }
    Ok((
        ProbeRun {
            amplitude_v,
            total_rotation_rad: d.total_rotation_rad,
            snaps: d.snaps.len() as u64,
            snaps_plateau: d.snaps.iter().filter(|s| s.plateau).count() as u64,
        },
        d.ticks,
    ))
}

/// Bisection on [0, max] for the smallest amplitude where `pred` holds (assumed false at 0).
fn bisect_sim(
    cfg: &Config,
    tol: f64,
    stop: &StopSignal,
    pred: impl Fn(&ProbeRun) -> bool,
) -> Result<(Option<f64>, Vec<ProbeRun>, u64), SweepError> {
    let mut probes = Vec::new();
    let mut ticks = 0;
    let (top, n) = probe(cfg, THRESHOLD_MAX_V, stop)?;
    ticks += n;
    probes.push(top);
    if !pred(&top) {
        return Ok((None, probes, ticks));
    }
    let (mut lo, mut hi) = (0.0, THRESHOLD_MAX_V);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        let (p, n) = probe(cfg, mid, stop)?;
        ticks += n;
        probes.push(p);
        if pred(&p) { hi = mid } else { lo = mid }
    }
    Ok((Some(hi), probes, ticks))
}

/// Locates V̄* and V̄** by simulation (the two bisections run in parallel).
pub fn thresholds_by_simulation(
    base: &Config,
    tolerance_v: f64,
    stop: &StopSignal,
) -> Result<SimThresholds, SweepError> {
    let rate = base
        .sweep
        .as_ref()
        .and_then(|s| s.rates_rad_per_s.iter().copied().max_by(f64::total_cmp))
        .unwrap_or(base.waveform.rate_rad_per_s);
    let cfg = point_config(
        base,
        &SweepPoint::new(rate, THRESHOLD_MAX_V, Fidelity::QuasiStatic),
    )?;
    let started = Instant::now();
    let (star, dstar) = rayon::join(
        || bisect_sim(&cfg, tolerance_v, stop, |p| p.precesses()),
        || bisect_sim(&cfg, tolerance_v, stop, |p| p.precesses() && p.snaps == 0),
    );
    let (v_star, mut probes, t1) = star?;
    let (v_double_star, p2, t2) = dstar?;
    probes.extend(p2);
    probes.sort_by(|a, b| a.amplitude_v.total_cmp(&b.amplitude_v));
    probes.dedup_by(|a, b| a.amplitude_v == b.amplitude_v);
    Ok(SimThresholds {
        v_star,
        v_double_star,
        tolerance_v,
        probe_rate_rad_per_s: rate,
        probe_loop_rate_hz: cfg.r#loop.rate_hz,
        probes,
        probe_ticks: t1 + t2,
        wall_s: started.elapsed().as_secs_f64(),
        config_json: cfg.to_json()?,
    })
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

fn pool(jobs: usize) -> Result<rayon::ThreadPool, SweepError> {
    let n = if jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        jobs
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("sweep-{i}"))
        .build()
        .map_err(|e| SweepError::BadOption(format!("--jobs {n}: {e}")))
}

/// Runs (or resumes) the sweep of `cfg` into `opts.out_dir`.
pub fn run_sweep(
    cfg: &Config,
    opts: &SweepOptions,
    stop: &StopSignal,
) -> Result<SweepOutcome, SweepError> {
    let Some(sw) = &cfg.sweep else {
        return Err(SweepError::NoSweep {
            file: cfg.provenance.root().to_owned(),
        });
    };
    if !(opts.threshold_tolerance_v.is_finite() && opts.threshold_tolerance_v > 0.0) {
        return Err(SweepError::BadOption(format!(
            "--threshold-tolerance-v {}: must be a finite number of volts > 0",
            opts.threshold_tolerance_v
        )));
    }
    let dir = &opts.out_dir;
    fs::create_dir_all(dir.join("runs")).map_err(io_err(dir))?;
    let pool = pool(if opts.realtime { 1 } else { opts.jobs })?;

    // Which runs are still to do.
    let points = plan(cfg);
    let mut dyn_points = Vec::new();
    if opts.dynamic {
        for p in points
            .iter()
            .filter(|p| p.fidelity == Fidelity::QuasiStatic)
        {
            dyn_points.push(SweepPoint::new(
                p.rate_rad_per_s,
                p.amplitude_v,
                Fidelity::Dynamic,
            ));
        }
    }
    let configs: Vec<Config> = points
        .iter()
        .chain(&dyn_points)
        .map(|p| {
            let mut c = point_config(cfg, p)?;
            if !opts.realtime {
                // Virtual time is a simulation: the sim backend, whatever the config drives
                // on the real clock.
                c.backend.kind = BackendKind::Sim;
            }
            Ok::<_, SweepError>(c)
        })
        .collect::<Result<_, _>>()?;
    if opts.realtime {
        // Build the backend once up front so a missing one is reported before anything runs.
        drop(build_backend(&configs[0], &opts.hardware)?);
    }
    let mut todo = Vec::new();
    let mut done: Vec<Option<RunResult>> = Vec::new();
    let mut total_ticks = 0;
    for (i, c) in configs.iter().enumerate() {
        let name = if i < points.len() {
            &points[i].name
        } else {
            &dyn_points[i - points.len()].name
        };
        let prev = finished_result(dir, name, &c.to_json()?);
        if prev.is_none() {
            todo.push(i);
            total_ticks += c.actuator()?.envelope.end_tick() + 1;
        }
        done.push(prev);
    }
    let skipped = configs.len() - todo.len();
    let ui = SweepProgress::new(opts.progress_bars, total_ticks);
    if skipped > 0 {
        ui.line(&format!(
            "resuming: {skipped} of {} runs already finished in {}",
            configs.len(),
            dir.display()
        ));
    }
    let mut times = SweepTimes::default();
    let n_points = points.len();
    let first_error = |results: Vec<(usize, Result<RunResult, SweepError>)>,
                       done: &mut Vec<Option<RunResult>>|
     -> Option<SweepError> {
        let mut err = None;
        for (i, r) in results {
            match r {
                Ok(r) => done[i] = Some(r),
                Err(e) => {
                    if err.is_none() || matches!(err, Some(SweepError::Interrupted { .. })) {
                        err = Some(e);
                    }
                }
            }
        }
        err
    };

    // 1. The sweep points (through the config's backend; real clock with --realtime).
    let started = Instant::now();
    let clock = if opts.realtime {
        ClockKind::Real
    } else {
        ClockKind::Virtual
    };
    let todo_points: Vec<usize> = todo.iter().copied().filter(|&i| i < n_points).collect();
    let rt_guard = opts
        .realtime
        .then(|| crate::runtime::apply(&RealtimeOptions::best_effort()));
    let results: Vec<(usize, Result<RunResult, SweepError>)> = pool.install(|| {
        todo_points
            .par_iter()
            .map(|&i| {
                if stop.count() > 0 {
                    return (i, Err(SweepError::Interrupted { done: 0, total: 0 }));
                }
                (
                    i,
                    run_point(
                        dir,
                        &configs[i],
                        &points[i],
                        clock,
                        stop,
                        &ui,
                        None,
                        &opts.hardware,
                    ),
                )
            })
            .collect()
    });
    if rt_guard.is_some() {
        crate::runtime::release_cpu_dma_latency();
    }
    times.runs_ticks = todo_points
        .iter()
        .filter_map(|&i| results.iter().find(|(j, _)| *j == i))
        .filter_map(|(_, r)| r.as_ref().ok().map(|r| r.ticks))
        .sum();
    times.runs_s = started.elapsed().as_secs_f64();
    let mut error = first_error(results, &mut done);

    // 2. The dynamic extras (virtual time, sim), each compared with its quasi-static run.
    let started = Instant::now();
    if error.is_none() {
        let todo_dyn: Vec<usize> = todo.iter().copied().filter(|&i| i >= n_points).collect();
        let snapshot = done.clone();
        let results: Vec<(usize, Result<RunResult, SweepError>)> = pool.install(|| {
            todo_dyn
                .par_iter()
                .map(|&i| {
                    if stop.count() > 0 {
                        return (i, Err(SweepError::Interrupted { done: 0, total: 0 }));
                    }
                    let qs = snapshot[i - n_points].as_ref();
                    let mut c = configs[i].clone();
                    c.backend.kind = BackendKind::Sim;
                    (
                        i,
                        run_point(
                            dir,
                            &c,
                            &dyn_points[i - n_points],
                            ClockKind::Virtual,
                            stop,
                            &ui,
                            qs.filter(|r| !r.realtime),
                            &HardwareOptions::default(),
                        ),
                    )
                })
                .collect()
        });
        error = first_error(results, &mut done);
    }
    times.dynamic_s = started.elapsed().as_secs_f64();

    // 3. Thresholds by simulation (cached in DIR/thresholds.json).
    let started = Instant::now();
    let mut thresholds = None;
    if error.is_none() && sw.thresholds && stop.count() == 0 {
        let path = dir.join("thresholds.json");
        let probe_cfg = point_config(
            cfg,
            &SweepPoint::new(
                sw.rates_rad_per_s
                    .iter()
                    .copied()
                    .max_by(f64::total_cmp)
                    .unwrap_or(cfg.waveform.rate_rad_per_s),
                THRESHOLD_MAX_V,
                Fidelity::QuasiStatic,
            ),
        )?
        .to_json()?;
        let cached = fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<SimThresholds>(&t).ok())
            .filter(|t| t.config_json == probe_cfg && t.tolerance_v == opts.threshold_tolerance_v);
        let t = match cached {
            Some(t) => t,
            None => {
                ui.line("locating V̄* and V̄** by simulation (bisection on the amplitude)...");
                match pool
                    .install(|| thresholds_by_simulation(cfg, opts.threshold_tolerance_v, stop))
                {
                    Ok(t) => {
                        write_json_atomic(&path, &t)?;
                        ui.line(&format!(
                            "thresholds by simulation: V̄* = {} V, V̄** = {} V (±{} V; {} probes, {} ticks in {:.2} s)",
                            t.v_star.map_or("n/a".into(), |v| format!("{v:.2}")),
                            t.v_double_star.map_or("n/a".into(), |v| format!("{v:.2}")),
                            t.tolerance_v,
                            t.probes.len(),
                            t.probe_ticks,
                            t.wall_s
                        ));
                        t
                    }
                    Err(e) => {
                        ui.finish();
                        return Err(e);
                    }
                }
            }
        };
        thresholds = Some(t);
    }
    times.thresholds_s = started.elapsed().as_secs_f64();
    ui.finish();
    if error.is_none() && stop.count() > 0 {
        error = Some(SweepError::Interrupted { done: 0, total: 0 });
    }
    if let Some(e) = error {
        return Err(match e {
            SweepError::Interrupted { .. } => SweepError::Interrupted {
                done: done.iter().filter(|d| d.is_some()).count(),
                total: done.len(),
            },
            e => e,
        });
    }
    let mut all: Vec<RunResult> = done.into_iter().flatten().collect();
    let dynamic = all.split_off(n_points.min(all.len()));
    Ok(SweepOutcome {
        runs: all,
        dynamic,
        thresholds,
        ran: todo.len(),
        skipped,
        times,
    })
}
