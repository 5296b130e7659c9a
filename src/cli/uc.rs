//! `precess uc ...` and `precess bench model`.

use clap::{Args, Subcommand};
use serde::Serialize;

use std::f64::consts::{PI, TAU};

use precess::config::Config;
use precess::model::threshold::{CardioidActuation, ThresholdOptions};
use precess::model::tracker::QuasiStaticTracker;
use precess::model::{self, ActuatorParams, Equilibria, Material, Potential, ShellParams};

use super::{CliError, CliResult};

/// `precess uc` subcommands.
#[derive(Subcommand, Debug)]
pub enum UcCommand {
    /// Every equilibrium of a target (inelastic) curvature k̄ for a material.
    ///
    /// Prints θ ∈ [0, 2π) on the cone, κm, the curvature magnitude k and axis φ of the
    /// cylinder, the energy U = ½‖κ − κ̄‖² and stability; or `neutral` when U(θ) is constant.
    Equilibria(EquilibriaArgs),
    /// Quasi-static tracking over one cardioid cycle t ∈ [0, 2π] from the global minimum at
    /// t = 0: θ (unwrapped), φ and the snap-throughs, for the shell of CONFIG.
    Track(TrackArgs),
    /// The actuation thresholds V̄* and V̄** of CONFIG's shell under the cardioid law,
    /// computed numerically, beside the paper's linearised eq:thresholdUC.
    Threshold(ThresholdArgs),
}

/// Arguments of `uc track`.
#[derive(Args, Debug)]
pub struct TrackArgs {
    /// TOML config holding [shell] and [actuators] (directly or by `include`).
    config: std::path::PathBuf,
    /// Cardioid amplitude V̄, volts (> 0).
    #[arg(long)]
    amplitude: f64,
    /// Phase steps over the cycle.
    #[arg(long, default_value_t = 3600, value_parser = clap::value_parser!(u32).range(1..=100_000_000))]
    steps: u32,
    /// Print JSON (SPEC §9 shape).
    #[arg(long)]
    json: bool,
}

/// Arguments of `uc threshold`.
#[derive(Args, Debug)]
pub struct ThresholdArgs {
    /// TOML config holding [shell] and [actuators].
    config: std::path::PathBuf,
    /// Phase steps per cycle for the tracked threshold V̄*.
    #[arg(long, default_value_t = 32768, value_parser = clap::value_parser!(u32).range(64..=10_000_000))]
    steps: u32,
    /// Bisection tolerance, volts.
    #[arg(long, default_value_t = 1e-6)]
    tolerance_v: f64,
    /// Print JSON (SPEC §9 shape, with added fields).
    #[arg(long)]
    json: bool,
}

/// `precess bench` subcommands.
#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Speed against error of the model's solvers (work–precision table) and the tick-rate
    /// table (hold error and trajectory error).
    Model(BenchModelArgs),
    /// Timing of an empty fixed-rate loop on this machine (real clock, best-effort real-time
    /// settings): lateness percentiles and overruns.
    Loop(BenchLoopArgs),
    /// The servo's speed against error in virtual time: steps, hold, tracking against the
    /// axis rate; open loop, feedforward, feedback; two sensors, five plants, both shapes.
    Servo(super::bench_servo::BenchServoArgs),
    /// The run log's cost: a virtual-time run with and without its log, ns per record by
    /// topic (the log's encoder against serde_json), bytes per tick, and the zstd level
    /// against size and speed.
    Log(BenchLogArgs),
    /// The camera estimator's accuracy against its speed on rendered frames: both sides,
    /// 0.5–2 m, the disk filling 40–90 % of the image, gains ±30 %, noise, blur; a table per
    /// setting, per case and per light position (SVG and JSON with --out).
    Vision(super::bench_vision::BenchVisionArgs),
}

/// Arguments of `bench log`.
#[derive(Args, Debug)]
pub struct BenchLogArgs {
    /// A virtual-time run config on the sim backend (default: the embedded `config/sim.toml`).
    config: Option<std::path::PathBuf>,
    /// Passes per timing (the best is reported).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    repeats: u32,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

fn run_bench_log(a: BenchLogArgs) -> CliResult {
    let cfg = match &a.config {
        Some(p) => precess::config::Config::load(p),
        None => precess::config::Config::load_embedded_default(),
    }
    .map_err(|e| CliError::bad_input(e.to_string()))?;
    let dir = std::env::temp_dir().join(format!("precess-bench-log-{}", std::process::id()));
    std::fs::create_dir_all(&dir)
        .map_err(|e| CliError::failure(format!("{}: {e}", dir.display())))?;
    let result = precess::experiment::log_bench::run(&cfg, &dir, a.repeats as usize);
    let _ = std::fs::remove_dir_all(&dir);
    let r = result.map_err(|e| match e {
        precess::experiment::log_bench::LogBenchError::BadInput(m) => CliError::bad_input(m),
        other => CliError::failure(other.to_string()),
    })?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).expect("serialisable")
        );
        return Ok(());
    }
    println!(
        "run: {} ticks, {} records: {:.3} s with the log, {:.3} s without (best of {}); {} bytes, {:.1} bytes/tick (zstd level {})",
        r.ticks,
        r.records,
        r.run_with_log_s,
        r.run_without_log_s,
        r.repeats,
        r.bytes,
        r.bytes_per_tick,
        r.zstd_level
    );
    println!(
        "{:<20} {:>8} {:>12} {:>12} {:>14}",
        "topic", "records", "JSON bytes", "encode ns", "serde_json ns"
    );
    for t in &r.topics {
        println!(
            "{:<20} {:>8} {:>12.1} {:>12.1} {:>14.1}",
            t.topic, t.records, t.json_bytes_per_record, t.encode_ns, t.serde_json_ns
        );
    }
    println!(
        "zstd level ({} plateau ticks through the log's MCAP writer, in memory)",
        precess::experiment::log_bench::LEVEL_TICKS
    );
    println!(
        "{:>6} {:>14} {:>16} {:>10} {:>12}",
        "level", "bytes/tick", "index bytes/tick", "MB/s", "ns/record"
    );
    for l in &r.levels {
        println!(
            "{:>6} {:>14.1} {:>16.1} {:>10.0} {:>12.0}",
            l.level, l.bytes_per_tick, l.index_bytes_per_tick, l.mb_per_s, l.ns_per_record
        );
    }
    Ok(())
}

/// Arguments of `bench loop`.
#[derive(Args, Debug)]
pub struct BenchLoopArgs {
    /// Tick rate, Hz.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    rate_hz: u32,
    /// Duration, seconds.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Do not request SCHED_FIFO, mlockall, timer slack or CPU DMA latency.
    #[arg(long)]
    no_realtime: bool,
    /// Print JSON (SPEC §9 shape).
    #[arg(long)]
    json: bool,
}

/// Arguments of `uc equilibria`.
#[derive(Args, Debug)]
pub struct EquilibriaArgs {
    /// Poisson ratio ν (ν² < β).
    #[arg(long)]
    nu: f64,
    /// Young-moduli ratio β = E₂/E₁, 0 < β ≤ 1.
    #[arg(long, default_value_t = 1.0)]
    beta: f64,
    /// Shear-stiffness ratio α > 0 (1: isotropic).
    #[arg(long)]
    alpha: f64,
    /// Non-orthotropic stiffness entry D13/D (default 0); D must stay positive definite.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    d13: f64,
    /// Non-orthotropic stiffness entry D23/D (default 0).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    d23: f64,
    /// Target curvature in Voigt form K11,K22,G12 (G12 = 2 k̄12), 1/m.
    #[arg(long, value_parser = parse_voigt, allow_hyphen_values = true)]
    kbar: [f64; 3],
    /// Print JSON (SPEC §9 shape).
    #[arg(long)]
    json: bool,
}

/// Arguments of `bench model`.
#[derive(Args, Debug)]
pub struct BenchModelArgs {
    /// Number of target curvatures measured.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u32).range(10..=1_000_000))]
    inputs: u32,
    /// Print JSON (SPEC §9 shape).
    #[arg(long)]
    json: bool,
}

fn parse_voigt(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!(
            "expected three comma-separated numbers K11,K22,G12, got `{s}`"
        ));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p.parse().map_err(|_| format!("`{p}` is not a number"))?;
        if !v.is_finite() {
            return Err(format!("`{p}` is not finite"));
        }
        *o = v;
    }
    Ok(out)
}

#[derive(Serialize)]
struct EquilibriaJson<'a> {
    neutral: bool,
    equilibria: &'a [model::Equilibrium],
    /// d13 = d23 = 0: θ is the paper's cone coordinate of eq:konC.
    orthotropic: bool,
    /// Present when D is not orthotropic: what θ means then.
    #[serde(skip_serializing_if = "Option::is_none")]
    theta_coordinate: Option<&'static str>,
}

/// The note `uc equilibria --json` adds for a non-orthotropic D.
pub const THETA_NOT_CONE_COORDINATE: &str = "D is not orthotropic (d13 or d23 != 0): theta \
    is the angle on the rotated cone that diagonalises the energy and det k = 0 together, not \
    the paper's cone coordinate of eq:konC; phi, k and k_voigt are the physical cylinder";

/// Runs a `uc` command.
pub fn run(cmd: UcCommand) -> CliResult {
    match cmd {
        UcCommand::Equilibria(a) => equilibria(a),
        UcCommand::Track(a) => track(a),
        UcCommand::Threshold(a) => threshold(a),
    }
}

fn load_shell(path: &std::path::Path) -> Result<(ShellParams, ActuatorParams), CliError> {
    let cfg = Config::load_for_model(path).map_err(|e| CliError::bad_input(e.to_string()))?;
    let shell = cfg
        .shell_params()
        .map_err(|e| CliError::bad_input(format!("{}: {e}", path.display())))?;
    let act = cfg
        .actuator_params()
        .map_err(|e| CliError::bad_input(format!("{}: {e}", path.display())))?;
    if let Some(w) = shell.validity_warning() {
        eprintln!("warning: {w}");
    }
    Ok((shell, act))
}

#[derive(Serialize)]
struct SnapJson {
    t: f64,
    dtheta: f64,
}

#[derive(Serialize)]
struct TrackJson {
    t: Vec<f64>,
    theta: Vec<f64>,
    phi: Vec<f64>,
    snaps: Vec<SnapJson>,
    /// d13 = d23 = 0: θ is the paper's cone coordinate.
    orthotropic: bool,
    /// Present when D is not orthotropic: what θ means then.
    #[serde(skip_serializing_if = "Option::is_none")]
    theta_coordinate: Option<&'static str>,
}

fn track(a: TrackArgs) -> CliResult {
    if !(a.amplitude.is_finite() && a.amplitude > 0.0) {
        return Err(CliError::bad_input(format!(
            "--amplitude {}: must be a finite voltage > 0",
            a.amplitude
        )));
    }
    let (shell, act) = load_shell(&a.config)?;
    let ca = CardioidActuation::new(&shell, &act);
    let steps = a.steps as usize;
    let mut tr = QuasiStaticTracker::at_global_minimum(ca.cone, ca.kbar(a.amplitude, 0.0));
    let mut out = TrackJson {
        t: Vec::with_capacity(steps + 1),
        theta: Vec::with_capacity(steps + 1),
        phi: Vec::with_capacity(steps + 1),
        snaps: Vec::new(),
        orthotropic: ca.cone.is_orthotropic(),
        theta_coordinate: (!ca.cone.is_orthotropic()).then_some(THETA_NOT_CONE_COORDINATE),
    };
    let push = |out: &mut TrackJson, t: f64, theta: f64, pot: &Potential| {
        let (_, phi) = ca.cone.cylinder(pot.kappa_m(theta), theta);
        // φ is an axis (mod π): unwrap it for a continuous curve.
        let phi = match out.phi.last() {
            Some(&prev) => phi + PI * ((prev - phi) / PI).round(),
            None => phi,
        };
        out.t.push(t);
        out.theta.push(theta);
        out.phi.push(phi);
    };
    push(
        &mut out,
        0.0,
        tr.theta_unwrapped(),
        &ca.potential(a.amplitude, 0.0),
    );
    let dt = TAU / steps as f64;
    for i in 1..=steps {
        let t = TAU * i as f64 / steps as f64;
        let step = tr.step(ca.kbar(a.amplitude, t));
        if let Some(s) = step.snap {
            out.snaps.push(SnapJson {
                t: t - dt + s.fraction * dt,
                dtheta: s.dtheta(),
            });
        }
        push(
            &mut out,
            t,
            step.theta_unwrapped,
            &ca.potential(a.amplitude, t),
        );
    }
    if a.json {
        println!("{}", serde_json::to_string(&out).expect("serialisable"));
    } else {
        let rot = out.theta.last().unwrap() - out.theta[0];
        println!(
            "amplitude {} V, {} steps: θ {:.6} → {:.6} rad (rotation {:.6} rad), {} snap-through(s)",
            a.amplitude,
            steps,
            out.theta[0],
            out.theta.last().unwrap(),
            rot,
            out.snaps.len()
        );
        for s in &out.snaps {
            println!("  snap at t = {:.9} rad: Δθ = {:.6} rad", s.t, s.dtheta);
        }
    }
    Ok(())
}

fn threshold(a: ThresholdArgs) -> CliResult {
    if !(a.tolerance_v.is_finite() && a.tolerance_v > 0.0) {
        return Err(CliError::bad_input(format!(
            "--tolerance-v {}: must be > 0",
            a.tolerance_v
        )));
    }
    let (shell, act) = load_shell(&a.config)?;
    let opts = ThresholdOptions {
        steps_per_cycle: a.steps as usize,
        tolerance_v: a.tolerance_v,
        ..ThresholdOptions::default()
    };
    let th = precess::model::threshold::thresholds(&shell, &act, &opts);
    // Both shapes of [waveform] shape, the window centred in the config's [limits].
    let limits = Config::load_for_model(&a.config)
        .map(|c| (c.limits.min_v, c.limits.max_v))
        .map_err(|e| CliError::bad_input(e.to_string()))?;
    let shapes: Vec<precess::control::ShapeThresholds> = [
        precess::actuation::Shape::Cardioid,
        precess::actuation::Shape::window(limits.0, limits.1),
    ]
    .into_iter()
    .map(|shape| {
        precess::control::shape_thresholds(
            &shell,
            &act,
            shape,
            limits,
            a.tolerance_v,
            a.steps as usize,
        )
    })
    .collect();
    if a.json {
        let mut v = serde_json::to_value(th).expect("serialisable");
        v["shapes"] = serde_json::to_value(&shapes).expect("serialisable");
        println!("{}", serde_json::to_string(&v).expect("serialisable"));
    } else {
        let f = |v: Option<f64>| {
            v.map(|x| format!("{x:.6} V"))
                .unwrap_or_else(|| "not found".into())
        };
        println!(
            "V* (tracking: branch from t = 0 completes the precession): {}",
            f(th.v_star)
        );
        println!(
            "V** (root count: two equilibria at every phase):         {}",
            f(th.v_double_star)
        );
        println!(
            "V** (tracking: no snap-through in the cycle):            {}",
            f(th.v_double_star_tracked)
        );
        println!(
            "V** linearised, eq:thresholdUC:                            {:.6} V (V* ≈ V**/2 = {:.6} V)",
            th.v_double_star_linear, th.v_star_linear
        );
        println!(
            "rho* = {:.6e}, rho** = {:.6e} (eq:rhostar); bisection tolerance {} V, {} steps/cycle",
            th.rho_star, th.rho_double_star, th.tolerance_v, th.steps_per_cycle
        );
        for s in &shapes {
            println!(
                "shape {:<8} (centre {}, V̄ up to {} V): V* {}, V** {}",
                s.shape,
                s.centre_v.map_or("V̄/2".to_owned(), |c| format!("{c} V")),
                s.max_amplitude_v,
                f(s.v_star),
                f(s.v_double_star)
            );
        }
    }
    Ok(())
}

fn equilibria(a: EquilibriaArgs) -> CliResult {
    let material = Material::with_coupling(a.nu, a.beta, a.alpha, a.d13, a.d23).map_err(|e| {
        let flag = match &e {
            model::ModelError::InvalidParameter { name, .. }
            | model::ModelError::NotPositiveDefinite { name, .. } => format!("--{name}: "),
            _ => String::new(),
        };
        CliError::bad_input(format!("{flag}{e}"))
    })?;
    let eq = model::equilibria(material, a.kbar).map_err(|e| CliError::bad_input(e.to_string()))?;
    let orthotropic = material.is_orthotropic();
    if a.json {
        let j = EquilibriaJson {
            neutral: eq.is_neutral(),
            equilibria: eq.as_slice(),
            orthotropic,
            theta_coordinate: (!orthotropic).then_some(THETA_NOT_CONE_COORDINATE),
        };
        println!("{}", serde_json::to_string(&j).expect("serialisable"));
        return Ok(());
    }
    match &eq {
        Equilibria::Neutral { energy, kappa_m } => {
            println!(
                "neutral: U(θ) is constant (U = {energy:.6e}, κm = {kappa_m:.6}); every θ is an equilibrium"
            );
        }
        Equilibria::Isolated(_) => {
            if !orthotropic {
                println!("note: {THETA_NOT_CONE_COORDINATE}");
            }
            println!(
                "{:>10} {:>12} {:>12} {:>10} {:>13} {:>8}",
                "theta", "kappa_m", "k [1/m]", "phi", "energy", "stable"
            );
            for e in eq.as_slice() {
                println!(
                    "{:>10.6} {:>12} {:>12} {:>10.6} {:>13.6e} {:>8}",
                    e.theta,
                    fixed_or_sci(e.kappa_m),
                    fixed_or_sci(e.k),
                    e.phi,
                    e.energy,
                    e.stable
                );
            }
        }
    }
    Ok(())
}

/// Six decimals, or scientific notation outside [1e−3, 1e6) so that tiny and huge curvatures
/// stay readable.
fn fixed_or_sci(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:.6e}")
    }
}

/// Runs a `bench` command.
pub fn run_bench(cmd: BenchCommand) -> CliResult {
    match cmd {
        BenchCommand::Servo(a) => super::bench_servo::run(a),
        BenchCommand::Log(a) => run_bench_log(a),
        BenchCommand::Vision(a) => super::bench_vision::run(a),
        BenchCommand::Loop(a) => {
            if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 86_400.0) {
                return Err(CliError::bad_input(format!(
                    "--seconds {}: must lie in (0, 86400]",
                    a.seconds
                )));
            }
            let opts = if a.no_realtime {
                precess::runtime::RealtimeOptions::none()
            } else {
                precess::runtime::RealtimeOptions::best_effort()
            };
            if !a.json {
                eprintln!("measuring {} s at {} Hz ...", a.seconds, a.rate_hz);
            }
            let r = precess::runtime::bench_loop(a.rate_hz, a.seconds, &opts)
                .map_err(|e| CliError::failure(e.to_string()))?;
            if a.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&r).expect("serialisable")
                );
            } else {
                println!(
                    "{} Hz, {} ticks: lateness p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; {} overruns",
                    r.rate_hz,
                    r.ticks,
                    r.lateness_us.p50,
                    r.lateness_us.p99,
                    r.lateness_us.p999,
                    r.lateness_us.max,
                    r.overruns
                );
            }
            Ok(())
        }
        BenchCommand::Model(a) => {
            let r = precess::experiment::model_bench::run(a.inputs as usize);
            if a.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&r).expect("serialisable")
                );
            } else {
                println!(
                    "all equilibria of one k̄: {:.0} ns; tracker step: {:.0} ns; max error {:.2e} rad ({} inputs)",
                    r.equilibria_ns, r.tracker_step_ns, r.max_error_rad, r.inputs
                );
                println!(
                    "general D (d13, d23 != 0): all equilibria {:.0} ns; tracker step {:.0} ns; max error {:.2e} rad against a brute-force minimisation in phi",
                    r.general_equilibria_ns, r.general_tracker_step_ns, r.general_max_error_rad
                );
                println!(
                    "{:<48} {:>10} {:>12} {:>14}",
                    "method", "tolerance", "ns/call", "max error rad"
                );
                for row in &r.table {
                    println!(
                        "{:<48} {:>10.0e} {:>12.0} {:>14.2e}",
                        row.method, row.tolerance, row.ns_per_call, row.max_error_rad
                    );
                }
                println!(
                    "{:<10} {:>22} {:>22}",
                    "rate Hz", "waveform hold err V", "trajectory err rad"
                );
                for row in &r.loop_rate {
                    println!(
                        "{:<10} {:>22.4} {:>22.3e}",
                        row.rate_hz, row.waveform_hold_error_v, row.trajectory_error_rad
                    );
                }
            }
            Ok(())
        }
    }
}
