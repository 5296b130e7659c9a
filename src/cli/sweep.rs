//! `precess sweep CONFIG --out DIR`: rate and amplitude sweeps, report with figures.

use std::path::PathBuf;

use clap::Args;
use precess::config::Config;
use precess::experiment::report;
use precess::experiment::sweep::{
    DEFAULT_THRESHOLD_TOLERANCE_V, SweepError, SweepOptions, run_sweep,
};
use precess::runtime::control_loop::StopSignal;

use super::progress::{self, SweepBars};
use super::{CliError, CliResult, watch_signals};

/// Arguments of `precess sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// TOML config with a `[sweep]` table (e.g. config/sweep-rates.toml).
    pub config: PathBuf,
    /// Output directory: report.md, summary.json, figures/*.svg, runs/<name>.mcap|json.
    #[arg(long)]
    pub out: PathBuf,
    /// Run the sweep points on the real clock through the config's backend, one at a time
    /// (the dynamic extras and the threshold probes stay virtual-time simulations).
    #[arg(long)]
    pub realtime: bool,
    /// With --realtime: override the hardware backend's device (serial path or CAN interface).
    #[arg(long, requires = "realtime")]
    pub port: Option<String>,
    /// With --realtime: allow a hardware backend to output anything but 0 V.
    #[arg(long, requires = "realtime")]
    pub arm: bool,
    /// Parallel runs in virtual time (default: the available cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub jobs: Option<u32>,
    /// Skip the `dynamic`-fidelity companion runs.
    #[arg(long)]
    pub no_dynamic: bool,
    /// Bisection tolerance of the thresholds by simulation, volts.
    #[arg(long, default_value_t = DEFAULT_THRESHOLD_TOLERANCE_V)]
    pub threshold_tolerance_v: f64,
}

fn to_cli(e: SweepError) -> CliError {
    if e.is_bad_input() {
        CliError::bad_input(e.to_string())
    } else {
        CliError::failure(e.to_string())
    }
}

/// Runs `precess sweep`.
pub fn run(a: SweepArgs) -> CliResult {
    let cfg = Config::load(&a.config).map_err(|e| CliError::bad_input(e.to_string()))?;
    if cfg.sweep.is_none() {
        return Err(to_cli(SweepError::NoSweep {
            file: a.config.display().to_string(),
        }));
    }
    if let Ok(shell) = cfg.shell_params()
        && let Some(w) = shell.validity_warning()
    {
        eprintln!("warning: {w}");
    }
    let mut opts = SweepOptions::new(&a.out);
    opts.jobs = a.jobs.map_or(0, |j| j as usize);
    opts.realtime = a.realtime;
    opts.hardware = precess::backend::factory::HardwareOptions {
        port: a.port.clone(),
        arm: a.arm,
    };
    opts.dynamic = !a.no_dynamic;
    opts.threshold_tolerance_v = a.threshold_tolerance_v;
    let stop = StopSignal::new();
    // Runs in progress ramp down to 0 V and finish their MCAP; no new run starts.
    watch_signals(
        &stop,
        "signal received: runs in progress ramp down to 0 V; finished runs are kept (again: 0 V at once)",
    )?;
    let started = std::time::Instant::now();
    let bars = SweepBars::new(progress::stderr_is_terminal());
    let outcome = run_sweep(&cfg, &opts, &stop, &bars).map_err(to_cli)?;
    let written = report::write_report(&a.out, &cfg, &outcome).map_err(to_cli)?;
    eprintln!(
        "sweep: {} runs ({} done now, {} already finished) in {:.2} s wall; report {}",
        outcome.runs.len() + outcome.dynamic.len(),
        outcome.ran,
        outcome.skipped,
        started.elapsed().as_secs_f64(),
        written.display()
    );
    Ok(())
}
