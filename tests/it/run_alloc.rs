//! The tick path allocates nothing: a counting global allocator (counting only on the
//! thread running the loop) shows the number of allocations of a run does not depend on its
//! length — including ticks with snap-throughs, clamps and log records, and servo runs with
//! a noisy late sensor, a plant that folds, servo snaps, bands and `/servo/state` — so every
//! allocation is set-up or tear-down.

use crate::common;

use common::alloc::thread_allocations;
use precess::actuation::{Actuator, Cardioid, Envelope, Limits, SafetyChain};
use precess::backend::sim::{SimBackend, SimFidelity};
use precess::log::{LogOptions, LogWriter};
use precess::model::{ActuatorParams, ShellParams};
use precess::runtime::OverrunPolicy;
use precess::runtime::VirtualClock;
use precess::runtime::control_loop::{
    LoopOptions, LoopSettings, Progress, StopSignal, run_loop, run_servo_loop,
};

/// Allocations made by `run_loop` for a run of `plateau_s` seconds at 1 kHz, with the
/// amplitude between V̄* and V̄** (snaps) and limits that clamp channel peaks.
fn allocations_for(plateau_s: f64, fidelity: SimFidelity) -> (u64, u64) {
    let rate_hz = 1000.0;
    let cardioid = Cardioid {
        amplitude_v: 1000.0,
        rate_rad_per_s: std::f64::consts::PI / 5.0,
        phase0_rad: 0.0,
    };
    let envelope = Envelope::from_seconds(0.5, plateau_s, 0.5, rate_hz);
    let chain = SafetyChain::new(Limits::new(-500.0, 950.0, 20_000.0).unwrap(), rate_hz).unwrap();
    let mut actuator = Actuator::new(cardioid, envelope, chain);
    let mut backend = SimBackend::new(
        ShellParams::paper(),
        &ActuatorParams::paper(),
        fidelity,
        rate_hz,
        0.0,
    );
    let dir = common::scratch(&format!("alloc-{plateau_s}"));
    let (writer, sender) = LogWriter::create(&dir.join("run.mcap"), LogOptions::default()).unwrap();
    let settings = LoopSettings {
        rate_hz: 1000,
        overrun: OverrunPolicy::Skip,
        stop_at_tick: None,
        amplitude_v: 1000.0,
        blocking_log: false,
        scene_every_ticks: None,
        radius_m: 0.1225,
        ..LoopSettings::new(1000, 1000.0)
    };
    let (stop, progress) = (StopSignal::new(), Progress::new());
    let mut clock = VirtualClock::new();
    let before = thread_allocations();
    let report = run_loop(
        &mut clock,
        &mut backend,
        &mut actuator,
        Some(&sender),
        &settings,
        &stop,
        &progress,
    )
    .unwrap();
    let n = thread_allocations() - before;
    writer.finish().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        report.clamped_ticks.iter().any(|&c| c > 0),
        "the run should clamp"
    );
    (n, report.snaps)
}

#[test]
fn tick_path_allocates_nothing() {
    for fidelity in [
        SimFidelity::QuasiStatic,
        SimFidelity::Dynamic {
            damping_ratio: 0.05,
        },
    ] {
        let (short, _) = allocations_for(0.2, fidelity);
        let (long, snaps) = allocations_for(12.0, fidelity);
        assert!(snaps >= 2, "the long run must cross folds ({snaps} snaps)");
        assert_eq!(
            short, long,
            "{fidelity:?}: allocations grow with the run length ({short} vs {long})"
        );
    }
}

/// Allocations made by `run_servo_loop` for a servo run turning the axis for `turns`
/// half-turns: cardioid at 1500 V on a plant (α = 1.10) whose branch folds twice per
/// half-turn, a camera-like sensor, full logging with `/servo/state`.
fn servo_allocations_for(turns: f64) -> (u64, u64) {
    let text = format!(
        "include = \"paper.toml\"\n[waveform]\namplitude_v = 1500.0\nrate_rad_per_s = 1.0\n\
         ramp_in_s = 0.5\nramp_out_s = 0.5\n[servo]\nreference = \"rate\"\nrate_rad_per_s = \"pi/3\"\n\
         turns = {turns}\nsensor_latency_ms = 33.0\n[sensor]\nrate_hz = 30.0\nlatency_ms = 33.0\n\
         noise_rad = 0.0035\n[plant]\nalpha = 1.10\n"
    );
    let cfg = precess::config::Config::from_str_with_name(
        &text,
        "<embedded>/alloc.toml",
        &precess::config::EmbeddedResolver,
    )
    .unwrap();
    let mut servo = precess::control::Servo::new(&cfg.servo_plan().unwrap()).unwrap();
    let mut actuator = cfg.actuator().unwrap();
    let mut backend = cfg
        .backend_plan(&precess::backend::factory::HardwareOptions::default())
        .unwrap()
        .open()
        .unwrap();
    let dir = common::scratch(&format!("alloc-servo-{turns}"));
    let options = LogOptions {
        servo: true,
        ..LogOptions::default()
    };
    let (writer, sender) = LogWriter::create(&dir.join("run.mcap"), options).unwrap();
    let settings = LoopSettings::from_config(
        &cfg,
        &LoopOptions {
            duration_s: None,
            virtual_time: false,
            scene: false,
        },
    );
    let (stop, progress) = (StopSignal::new(), Progress::new());
    let mut clock = VirtualClock::new();
    let before = thread_allocations();
    let report = run_servo_loop(
        &mut clock,
        backend.as_mut(),
        &mut actuator,
        &mut servo,
        Some(&sender),
        &settings,
        &stop,
        &progress,
    );
    let n = thread_allocations() - before;
    let report = report.unwrap();
    writer.finish().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    (n, report.servo.map_or(0, |s| s.snaps))
}

#[test]
fn servo_tick_path_allocates_nothing() {
    let (short, _) = servo_allocations_for(0.5);
    let (long, snaps) = servo_allocations_for(4.0);
    assert!(
        snaps >= 4,
        "the long run must snap across the plant's folds ({snaps})"
    );
    // The report's band lists are built after the loop, outside the count.
    assert_eq!(
        short, long,
        "allocations grow with the servo run's length ({short} vs {long})"
    );
}
