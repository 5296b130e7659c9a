//! One case of the servo bench: its config, its run through the control loop, its metrics
//! from the simulator's truth.

use std::f64::consts::PI;

use serde::Serialize;

use super::{BenchError, STEP_START_DEG, rad};
use crate::backend::factory::HardwareOptions;
use crate::backend::{BackendError, BackendKind, DacBackend, Telemetry};
use crate::config::{Config, PlantConfig, ReferenceKind, SensorConfig, WaveShape};
use crate::control::{FeedforwardKind, InverseTable, Reference, Servo};
use crate::runtime::VirtualClock;
use crate::runtime::control_loop::{
    LoopOptions, LoopSettings, Progress, StopSignal, run_servo_loop,
};

/// Settling band of the step response, degrees.
pub const SETTLE_DEG: f64 = 0.5;
/// Hold: the error is measured after this long, s.
pub const HOLD_SETTLE_S: f64 = 2.0;
/// Hold: plateau length, s.
pub const HOLD_S: f64 = 5.0;
/// Step: time of the step after the ramp in, s (the axis first goes to the start).
pub const STEP_AT_S: f64 = 1.5;
/// Step: time after the step, s.
pub const STEP_WINDOW_S: f64 = 3.0;

/// The shape of the law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    /// The paper's cardioid at 1500 V.
    Cardioid,
    /// The window at its largest amplitude (`max_v − min_v`).
    Window,
}

/// How the simulated shell differs from the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// The model itself.
    Matched,
    /// α = 1.065 (the CLPT value).
    Alpha1065,
    /// α = 1.10.
    Alpha110,
    /// χ₁, χ₂ 20 % weaker.
    ChiMinus20,
    /// k̄P 10 % larger.
    KpPlus10,
}

impl PlantKind {
    /// Every plant.
    pub const ALL: [PlantKind; 5] = [
        PlantKind::Matched,
        PlantKind::Alpha1065,
        PlantKind::Alpha110,
        PlantKind::ChiMinus20,
        PlantKind::KpPlus10,
    ];

    /// Short label.
    pub fn label(self) -> &'static str {
        match self {
            PlantKind::Matched => "matched",
            PlantKind::Alpha1065 => "α 1.065",
            PlantKind::Alpha110 => "α 1.10",
            PlantKind::ChiMinus20 => "χ −20 %",
            PlantKind::KpPlus10 => "k̄P +10 %",
        }
    }

    /// The `[plant]` table of this plant for a model with k̄P = `kp`.
    pub fn table(self, kp: f64) -> Option<PlantConfig> {
        let p = PlantConfig::default();
        match self {
            PlantKind::Matched => None,
            PlantKind::Alpha1065 => Some(PlantConfig {
                alpha: Some(1.065),
                ..p
            }),
            PlantKind::Alpha110 => Some(PlantConfig {
                alpha: Some(1.10),
                ..p
            }),
            PlantKind::ChiMinus20 => Some(PlantConfig {
                chi_scale: Some(0.8),
                ..p
            }),
            PlantKind::KpPlus10 => Some(PlantConfig {
                plastic_curvature_per_m: Some(1.1 * kp),
                ..p
            }),
        }
    }
}

/// How the phase is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The paper's law: phase = 2φ, no model, no feedback.
    OpenLoop,
    /// The inverse model only.
    Feedforward,
    /// Feedforward + feedback.
    Feedback,
}

impl Mode {
    /// Short label.
    pub fn label(self) -> &'static str {
        match self {
            Mode::OpenLoop => "open loop",
            Mode::Feedforward => "feedforward",
            Mode::Feedback => "ff + feedback",
        }
    }
}

/// What the feedback measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    /// Nothing used (open loop, feedforward).
    None,
    /// Every tick, exact, no delay.
    Ideal,
    /// 30 Hz, 33 ms late, 0.2° Gaussian on θ.
    Camera,
}

/// What the axis is asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Test {
    /// A step of `deg` degrees from [`STEP_START_DEG`].
    Step {
        /// Size, degrees.
        deg: f64,
    },
    /// Hold at `deg` degrees.
    Hold {
        /// Target, degrees.
        deg: f64,
    },
    /// One half-turn of the axis (π) at π/`divisor` rad/s.
    Track {
        /// The rate's divisor.
        divisor: f64,
    },
}

/// One case of the matrix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Case {
    /// Shape of the law.
    pub shape: ShapeKind,
    /// The simulated shell.
    pub plant: PlantKind,
    /// Open loop, feedforward or feedback.
    pub mode: Mode,
    /// The sensor.
    pub sensor: SensorKind,
    /// The test.
    pub test: Test,
}

/// A case with its metrics (degrees where the name says so).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// Its name.
    pub name: String,
    /// Amplitude of the law, V.
    pub amplitude_v: f64,
    /// Step: time from the step until the axis stays within 0.5°, s (None: not in the window).
    pub settle_s: Option<f64>,
    /// Step: overshoot beyond the target, degrees (≥ 0).
    pub overshoot_deg: Option<f64>,
    /// Step: the largest |V| of any channel after the step, volts.
    pub peak_v: Option<f64>,
    /// Hold and track: RMS error, degrees.
    pub rms_deg: Option<f64>,
    /// Hold, track and step (after settling time): largest |error|, degrees.
    pub max_deg: Option<f64>,
    /// Error at the end of the run's plateau, degrees.
    pub final_error_deg: f64,
    /// Axis rate of a tracking case, rad/s.
    pub rate_rad_per_s: Option<f64>,
    /// Snap-throughs of the simulated shell after the ramp in (the truth).
    pub snaps: u64,
    /// Snaps the servo detected from its measurements.
    pub snaps_detected: u64,
    /// Bands of the plant the servo learned (lo, hi), rad.
    pub learned_bands: Vec<(f64, f64)>,
    /// Ticks run.
    pub ticks: u64,
    /// Step: (time since the step s, axis − start °), decimated, for the figures.
    #[serde(skip)]
    pub trace: Vec<(f64, f64)>,
}

impl Case {
    /// A stable name: `window_alpha110_feedback_camera_step90`.
    pub fn name(&self) -> String {
        let j = |v: &dyn erased::Name| v.name();
        format!(
            "{}_{}_{}_{}_{}",
            j(&self.shape),
            j(&self.plant),
            j(&self.mode),
            j(&self.sensor),
            match self.test {
                Test::Step { deg } => format!("step{deg:.0}"),
                Test::Hold { deg } => format!("hold{deg:.0}"),
                Test::Track { divisor } => format!("track_pi-{divisor:.0}"),
            }
        )
    }

    /// The run config of this case on the shell of `base`.
    pub fn config(&self, base: &Config) -> Result<Config, BenchError> {
        let mut c = base.clone();
        c.sweep = None;
        c.backend.kind = BackendKind::Sim;
        let (shape, amplitude) = match self.shape {
            ShapeKind::Cardioid => (WaveShape::Cardioid, 1500.0),
            ShapeKind::Window => (WaveShape::Window, c.limits.max_v - c.limits.min_v),
        };
        c.waveform.shape = shape;
        c.waveform.amplitude_v = amplitude;
        c.waveform.ramp_in_s = 1.0;
        c.waveform.ramp_out_s = 0.5;
        let mut s = base.servo.clone().unwrap_or_default();
        s.steps.clear();
        s.rate_rad_per_s = None;
        s.trajectory_csv = None;
        s.trajectory.clear();
        s.phi_rad = 0.0;
        match self.test {
            Test::Step { deg } => {
                s.reference = ReferenceKind::Steps;
                s.steps = vec![
                    [0.0, rad(STEP_START_DEG)],
                    [STEP_AT_S, rad(STEP_START_DEG + deg)],
                ];
                s.duration_s = Some(STEP_AT_S + STEP_WINDOW_S);
            }
            Test::Hold { deg } => {
                s.reference = ReferenceKind::Hold;
                s.phi_rad = rad(deg);
                s.duration_s = Some(HOLD_S);
            }
            Test::Track { divisor } => {
                s.reference = ReferenceKind::Rate;
                s.rate_rad_per_s = Some(PI / divisor);
                s.turns = 1.0;
                s.duration_s = Some(divisor);
            }
        }
        s.feedback = self.mode == Mode::Feedback;
        s.feedforward = if self.mode == Mode::OpenLoop {
            FeedforwardKind::Paper
        } else {
            FeedforwardKind::Model
        };
        c.sensor = match self.sensor {
            SensorKind::None => None,
            SensorKind::Ideal => Some(SensorConfig::default()),
            SensorKind::Camera => Some(SensorConfig {
                rate_hz: Some(30.0),
                latency_ms: 33.0,
                noise_rad: 0.0035,
                ..SensorConfig::default()
            }),
        };
        s.sensor_latency_ms = c.sensor.as_ref().map_or(0.0, |x| x.latency_ms);
        c.servo = Some(s);
        c.plant = self.plant.table(c.shell.plastic_curvature_per_m);
        c.validate()?;
        Ok(c)
    }

    /// Runs the case (the model's `table` for its shape) and measures it.
    pub fn run(&self, base: &Config, table: InverseTable) -> Result<CaseResult, BenchError> {
        let name = self.name();
        let cfg = self.config(base)?;
        let servo_error = |source| BenchError::Servo {
            case: name.clone(),
            source,
        };
        let plan = cfg.servo_plan().map_err(servo_error)?;
        let mut servo = Servo::with_table(&plan, table).map_err(servo_error)?;
        let mut actuator = cfg.actuator()?;
        let inner = cfg
            .backend_plan(&HardwareOptions::default())
            .and_then(|plan| plan.open())
            .map_err(|e| BenchError::BadOption(format!("{name}: {e}")))?;
        let env = actuator.envelope;
        let mut rec = Recorder {
            inner,
            last: Telemetry::NONE,
            phi: Vec::with_capacity(env.end_tick() as usize + 2),
            peak_v: Vec::with_capacity(env.end_tick() as usize + 2),
            snaps: Vec::new(),
            unwrapped: 0.0,
        };
        let settings = LoopSettings::from_config(
            &cfg,
            &LoopOptions {
                duration_s: None,
                virtual_time: true,
                scene: false,
            },
        );
        let report = run_servo_loop(
            &mut VirtualClock::new(),
            &mut rec,
            &mut actuator,
            &mut servo,
            None,
            &settings,
            &StopSignal::new(),
            &Progress::new(),
        )
        .map_err(|source| BenchError::Runtime {
            case: name.clone(),
            source,
        })?;
        let servo_report = report.servo.clone().unwrap_or_default();
        let rate_hz = cfg.tick_rate_hz();
        let start = env.ramp_in_ticks();
        let s = cfg.servo.as_ref().expect("a bench case has [servo]");
        let truth = Truth {
            phi: &rec.phi,
            peak_v: &rec.peak_v,
            reference: s.reference(0.0),
            start,
            stop: env.stop_tick().min(rec.phi.len() as u64),
            rate_hz,
        };
        let stop = truth.stop;
        let mut out = CaseResult {
            case: *self,
            name,
            amplitude_v: cfg.waveform.amplitude_v,
            settle_s: None,
            overshoot_deg: None,
            peak_v: None,
            rms_deg: None,
            max_deg: None,
            final_error_deg: if stop > 0 {
                truth.err_deg(stop - 1)
            } else {
                f64::NAN
            },
            rate_rad_per_s: None,
            snaps: rec.snaps.iter().filter(|&&t| t >= start).count() as u64,
            snaps_detected: servo_report.snaps,
            learned_bands: servo_report.learned_bands,
            ticks: report.last_tick + 1,
            trace: Vec::new(),
        };
        match self.test {
            Test::Step { deg } => truth.step_response(deg, &mut out),
            Test::Hold { .. } => {
                let (rms, max) = truth.stats(truth.ticks_of(HOLD_SETTLE_S), stop);
                out.rms_deg = Some(rms);
                out.max_deg = Some(max);
            }
            Test::Track { divisor } => {
                let dur = divisor;
                let skip = (0.1 * dur).min(0.5);
                let (rms, max) = truth.stats(truth.ticks_of(skip), truth.ticks_of(dur));
                out.rms_deg = Some(rms);
                out.max_deg = Some(max);
                out.rate_rad_per_s = Some(PI / divisor);
            }
        }
        Ok(out)
    }
}

/// The simulator's truth of one run against the case's reference, by tick.
struct Truth<'a> {
    /// φ of the truth per tick, unwrapped, rad.
    phi: &'a [f64],
    /// max |V| per tick.
    peak_v: &'a [f64],
    /// The reference, its time from the end of the ramp in.
    reference: Reference,
    /// The tick the ramp in ends (the reference's time 0).
    start: u64,
    /// The first tick not measured (the stop, or the end of the record).
    stop: u64,
    /// Loop rate, Hz.
    rate_hz: f64,
}

impl Truth<'_> {
    /// The error of the truth against the reference at `tick`, degrees.
    fn err_deg(&self, tick: u64) -> f64 {
        let tau = (tick as f64 - self.start as f64) / self.rate_hz;
        (self.phi[tick as usize] - self.reference.at(tau).0).to_degrees()
    }

    /// The tick `s` seconds after the ramp in.
    fn ticks_of(&self, s: f64) -> u64 {
        self.start + (s * self.rate_hz).round() as u64
    }

    /// RMS and largest |error| from tick `from` to `to` (not after the stop), degrees.
    fn stats(&self, from: u64, to: u64) -> (f64, f64) {
        let (mut sq, mut max, mut n) = (0.0, 0.0f64, 0u64);
        for k in from..to.min(self.stop) {
            let e = self.err_deg(k);
            sq += e * e;
            max = max.max(e.abs());
            n += 1;
        }
        ((sq / n.max(1) as f64).sqrt(), max)
    }

    /// A step of `deg` at [`STEP_AT_S`]: settling time, overshoot, peak voltage, the error
    /// once settled and the trace of the response.
    fn step_response(&self, deg: f64, out: &mut CaseResult) {
        let (stop, rate_hz) = (self.stop, self.rate_hz);
        let at = self.ticks_of(STEP_AT_S);
        let target = rad(STEP_START_DEG + deg);
        let (mut last_out, mut over) = (None, 0.0f64);
        let mut peak = 0.0f64;
        for k in at..stop {
            let e = (self.phi[k as usize] - target).to_degrees();
            over = over.max(e * deg.signum());
            peak = peak.max(self.peak_v[k as usize]);
            if e.abs() > SETTLE_DEG {
                last_out = Some(k);
            }
        }
        out.settle_s = match last_out {
            None => Some(0.0),
            Some(k) if k + 1 < stop => Some((k + 1 - at) as f64 / rate_hz),
            Some(_) => None,
        };
        out.overshoot_deg = Some(over.max(0.0));
        out.peak_v = Some(peak);
        let settled = out.settle_s.map_or(stop, |s| at + (s * rate_hz) as u64);
        out.max_deg = Some(self.stats(settled, stop).1);
        let stride = ((stop - at) / 600).max(1);
        let from = at.saturating_sub((0.2 * rate_hz) as u64);
        out.trace = (from..stop)
            .step_by(stride as usize)
            .map(|k| {
                let t = (k as f64 - at as f64) / rate_hz;
                (t, (self.phi[k as usize] - rad(STEP_START_DEG)).to_degrees())
            })
            .collect();
    }
}

/// Keeps the simulator's truth while the loop drives the sim backend.
struct Recorder {
    inner: Box<dyn DacBackend + Send>,
    last: Telemetry,
    /// φ of the truth per tick, unwrapped.
    phi: Vec<f64>,
    /// max |V| per tick.
    peak_v: Vec<f64>,
    snaps: Vec<u64>,
    unwrapped: f64,
}

impl DacBackend for Recorder {
    fn kind(&self) -> BackendKind {
        self.inner.kind()
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        self.inner.write_volts(tick, volts)?;
        self.last = self.inner.telemetry();
        if let Some(s) = self.last.simulated {
            self.unwrapped = crate::model::simulated::unwrap_axis(self.unwrapped, s.phi_rad);
            if s.snap.is_some() {
                self.snaps.push(tick);
            }
        }
        let t = tick as usize;
        if self.phi.len() <= t {
            self.phi.resize(t + 1, self.unwrapped);
            self.peak_v.resize(t + 1, 0.0);
        }
        self.phi[t] = self.unwrapped;
        self.peak_v[t] = volts.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        Ok(())
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        self.inner.safe_state()
    }
    fn telemetry(&mut self) -> Telemetry {
        self.last
    }
}

/// Names of the enums as in JSON.
mod erased {
    /// A serde-named value.
    pub trait Name {
        /// Its snake_case name.
        fn name(&self) -> String;
    }
    impl<T: serde::Serialize> Name for T {
        fn name(&self) -> String {
            serde_json::to_value(self)
                .ok()
                .and_then(|v| v.as_str().map(|s| s.replace('_', "")))
                .unwrap_or_default()
        }
    }
}
