//! `precess bench servo`: speed against error of the servo, in virtual time, over the whole
//! matrix of issue 11 — step responses (10°, 45°, 90°: settling to 0.5°, overshoot, peak
//! voltage, snaps), hold error, tracking RMS / max error against the axis rate (π/300 …
//! π/3 rad/s), each for the open loop (the paper's law, phase = 2φ), the feedforward alone and
//! feedforward + feedback; under an ideal sensor (1 kHz, no latency, no noise) and a
//! camera-like one (30 Hz, 33 ms, 0.2° on θ); with the plant matched and mismatched (α 1.065
//! and 1.10 against the model's 1.08, χ −20 %, k̄P +10 %); for both shapes (cardioid at
//! 1500 V, window at its largest amplitude). The open loop and the feedforward do not use the
//! sensor, so they run once per plant and shape.
//!
//! Every run is the real control loop ([`run_servo_loop`]) on the sim backend with no log;
//! a recording wrapper keeps the simulator's truth (never shown to the servo) for the
//! metrics. Runs go in parallel on a rayon pool, as the sweep does.
//!
//! [`run_servo_loop`]: crate::runtime::control_loop::run_servo_loop

mod case;
mod report;

use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::config::Config;
use crate::control::Servo;

pub use case::{Case, CaseResult, Mode, PlantKind, SensorKind, ShapeKind, Test};
pub use report::{BenchSummary, Target, write_report};

/// Steps of the axis, degrees (from a start of [`STEP_START_DEG`]).
pub const STEP_DEG: [f64; 3] = [10.0, 45.0, 90.0];
/// Where the steps start, degrees (not a symmetry axis of the shell, where every plant and
/// the model agree).
pub const STEP_START_DEG: f64 = 20.0;
/// Hold targets, degrees.
pub const HOLD_DEG: [f64; 3] = [30.0, 45.0, 60.0];
/// Tracking rates: π divided by these, rad/s (π/300 … π/3).
pub const TRACK_DIVISORS: [f64; 5] = [300.0, 100.0, 30.0, 10.0, 3.0];

/// Options of the bench.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Output directory.
    pub out_dir: PathBuf,
    /// Parallel runs; 0 = the available cores.
    pub jobs: usize,
}

/// Why the bench failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The base config or a case config is invalid.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The servo refused a case.
    #[error("{case}: {source}")]
    Servo {
        /// The case.
        case: String,
        /// Why.
        #[source]
        source: crate::control::ServoError,
    },
    /// The control loop failed.
    #[error("{case}: {source}")]
    Runtime {
        /// The case.
        case: String,
        /// Why.
        #[source]
        source: crate::runtime::RuntimeError,
    },
    /// Writing the report failed.
    #[error("{path}: {message}")]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// A bad option.
    #[error("{0}")]
    BadOption(String),
}

/// The loops the bench compares, in the order of its tables: open loop, feedforward,
/// feedback with the ideal sensor, feedback with the camera.
pub const LOOPS: [(Mode, SensorKind); 4] = [
    (Mode::OpenLoop, SensorKind::None),
    (Mode::Feedforward, SensorKind::None),
    (Mode::Feedback, SensorKind::Ideal),
    (Mode::Feedback, SensorKind::Camera),
];

/// Every case of the matrix.
pub fn matrix() -> Vec<Case> {
    let mut tests: Vec<Test> = STEP_DEG.iter().map(|&d| Test::Step { deg: d }).collect();
    tests.extend(HOLD_DEG.iter().map(|&d| Test::Hold { deg: d }));
    tests.extend(TRACK_DIVISORS.iter().map(|&d| Test::Track { divisor: d }));
    let mut cases = Vec::new();
    for shape in [ShapeKind::Cardioid, ShapeKind::Window] {
        for plant in PlantKind::ALL {
            for (mode, sensor) in LOOPS {
                for &test in &tests {
                    cases.push(Case {
                        shape,
                        plant,
                        mode,
                        sensor,
                        test,
                    });
                }
            }
        }
    }
    cases
}

/// What the bench produced.
#[derive(Debug, Clone)]
pub struct BenchOutcome {
    /// Every case with its metrics.
    pub results: Vec<CaseResult>,
    /// Wall time of the runs, s.
    pub runs_wall_s: f64,
    /// Ticks run in all.
    pub ticks: u64,
}

/// Runs the whole matrix on the shell of `base` (its `[shell]`, `[actuators]`, `[limits]`,
/// `[loop]`, `[model]` and any `[servo]` design keys).
pub fn run_bench(base: &Config, opts: &BenchOptions) -> Result<BenchOutcome, BenchError> {
    let n = if opts.jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        opts.jobs
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("bench-servo-{i}"))
        .build()
        .map_err(|e| BenchError::BadOption(format!("--jobs {n}: {e}")))?;
    let cases = matrix();
    // One inverse table per shape: the model is the same in every case.
    let tables = [ShapeKind::Cardioid, ShapeKind::Window].map(|shape| {
        let probe = Case {
            shape,
            plant: PlantKind::Matched,
            mode: Mode::Feedback,
            sensor: SensorKind::Ideal,
            test: Test::Hold { deg: 30.0 },
        };
        let cfg = probe.config(base)?;
        let plan = cfg.servo_plan().map_err(|source| BenchError::Servo {
            case: probe.name(),
            source,
        })?;
        Ok::<_, BenchError>(Servo::model_table(&plan))
    });
    let [t_card, t_win] = tables;
    let (t_card, t_win) = (t_card?, t_win?);
    let started = Instant::now();
    let results: Result<Vec<CaseResult>, BenchError> = pool.install(|| {
        cases
            .par_iter()
            .map(|c| {
                let table = match c.shape {
                    ShapeKind::Cardioid => &t_card,
                    ShapeKind::Window => &t_win,
                };
                c.run(base, table.clone())
            })
            .collect()
    });
    let results = results?;
    Ok(BenchOutcome {
        ticks: results.iter().map(|r| r.ticks).sum(),
        results,
        runs_wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Degrees → radians.
pub(crate) fn rad(deg: f64) -> f64 {
    deg.to_radians()
}

/// The JSON of a number that may be absent or not finite.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Num(pub Option<f64>);
