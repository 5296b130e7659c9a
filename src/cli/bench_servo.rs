//! `precess bench servo [CONFIG] --out DIR [--json]`: the servo's speed against error over
//! the matrix of issue 11 (docs/servo.md).

use std::path::PathBuf;

use clap::Args;
use precess::config::Config;
use precess::experiment::servo_bench::{BenchOptions, run_bench, write_report};

use super::{CliError, CliResult};

/// Arguments of `bench servo`.
#[derive(Args, Debug)]
pub struct BenchServoArgs {
    /// Config with the shell and actuators (default: the embedded config/sim.toml); its
    /// `[limits]`, `[loop]`, `[model]` and `[servo]` design keys are used too.
    pub config: Option<PathBuf>,
    /// Output directory: report.md, summary.json, figures/.
    #[arg(long)]
    pub out: PathBuf,
    /// Print summary.json on stdout.
    #[arg(long)]
    pub json: bool,
    /// Parallel runs (0: the available cores).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
}

/// Runs `bench servo`.
pub fn run(a: BenchServoArgs) -> CliResult {
    let cfg = match &a.config {
        Some(p) => Config::load(p),
        None => Config::load_embedded_default(),
    }
    .map_err(|e| CliError::bad_input(e.to_string()))?;
    let opts = BenchOptions {
        out_dir: a.out.clone(),
        jobs: a.jobs,
    };
    std::fs::create_dir_all(&a.out)
        .map_err(|e| CliError::bad_input(format!("--out {}: {e}", a.out.display())))?;
    let started = std::time::Instant::now();
    let out = run_bench(&cfg, &opts).map_err(|e| CliError::failure(e.to_string()))?;
    let command = format!(
        "precess bench servo{} --out {}",
        a.config
            .as_ref()
            .map_or(String::new(), |p| format!(" {}", p.display())),
        a.out.display()
    );
    let summary =
        write_report(&a.out, &cfg, &out, &command).map_err(|e| CliError::failure(e.to_string()))?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).expect("serialisable")
        );
    }
    let met = summary.targets.iter().filter(|t| t.met).count();
    eprintln!(
        "bench servo: {} runs, {} ticks in {:.2} s (runs {:.2} s); targets met {met} of {}; {}",
        summary.runs,
        summary.ticks,
        started.elapsed().as_secs_f64(),
        summary.runs_wall_s,
        summary.targets.len(),
        a.out.join("report.md").display()
    );
    Ok(())
}
