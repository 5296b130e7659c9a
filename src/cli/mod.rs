//! Command-line parsing and dispatch.

use clap::{CommandFactory, Parser, Subcommand};

mod bench_servo;
mod bench_vision;
mod identify;
mod identify_camera;
mod identify_precession;
mod logging;
mod progress;
mod run;
mod run_json;
mod run_meta;
mod scene;
mod sweep;
#[cfg(debug_assertions)]
mod test_hooks;
mod track;
mod uc;

/// Exit code for bad input (config, argument, file).
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code for a runtime failure.
pub const EXIT_FAILURE: i32 = 1;

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct CliError {
    /// 1 or 2.
    pub code: i32,
    /// The message the user reads.
    pub message: String,
}

impl CliError {
    /// Bad input (exit 2).
    pub fn bad_input(message: impl Into<String>) -> Self {
        Self {
            code: EXIT_BAD_INPUT,
            message: message.into(),
        }
    }
    /// Runtime failure (exit 1).
    pub fn failure(message: impl Into<String>) -> Self {
        Self {
            code: EXIT_FAILURE,
            message: message.into(),
        }
    }
}

/// Result of a command.
pub type CliResult = Result<(), CliError>;

/// SIGINT/SIGTERM → `stop`, saying `first` on the first signal (the soft stop) and that
/// the second one means 0 V now.
fn watch_signals(
    stop: &precess::runtime::control_loop::StopSignal,
    first: &'static str,
) -> Result<(), CliError> {
    precess::runtime::signals::watch(stop.clone(), first, "second signal: 0 V now")
        .map_err(|e| CliError::failure(format!("cannot install the signal handlers: {e}")))
}

/// Real-time actuation controller for a piezo-actuated neutrally-stable shell.
#[derive(Parser, Debug)]
#[command(name = "precess", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// More diagnostics on stderr (-v info, -vv debug, -vvv trace); `RUST_LOG` overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Fewer diagnostics on stderr (-q errors only, no progress or final report; -qq
    /// nothing); `RUST_LOG` overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true, conflicts_with = "verbose")]
    quiet: u8,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the control loop on CONFIG's backend, logging everything to MCAP.
    ///
    /// Real time by default (absolute deadlines, SCHED_FIFO/mlockall when permitted);
    /// SIGINT/SIGTERM ramps down to 0 V and finishes the log (a second signal: 0 V at once).
    Run(run::RunArgs),
    /// Rate and amplitude sweeps through the control loop (virtual time, in parallel,
    /// resumable): one MCAP per run, thresholds by simulation, report.md with SVG figures
    /// and summary.json in DIR.
    Sweep(sweep::SweepArgs),
    /// The uniform-curvature shell model: equilibria, tracking, thresholds.
    #[command(subcommand)]
    Uc(uc::UcCommand),
    /// Benchmarks: the model's speed against error, the loop's timing, the servo.
    #[command(subcommand)]
    Bench(uc::BenchCommand),
    /// Reading run logs.
    #[command(subcommand)]
    Log(LogCommand),
    /// Model parameters from bench measurements (paper section 5, Table 1, Appendix).
    #[command(subcommand)]
    Identify(identify::IdentifyCommand),
    /// One lab scene of the model: an SVG figure, a CSV and a JSON summary in --out DIR.
    Scene(scene::SceneArgs),
    /// The axis φ, the curvature k and a quality per frame of a top-view video (YUV4MPEG2
    /// file or `-`), as a CSV `t_s,phi_rad,k_per_m,quality` for `identify precession --csv`.
    Track(track::TrackArgs),
    /// Print a shell completion script for SHELL on stdout (e.g. `precess completions bash
    /// > ~/.local/share/bash-completion/completions/precess`).
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff) on stdout (e.g. `precess man > precess.1; man -l
    /// precess.1`).
    Man,
}

#[derive(Subcommand, Debug)]
enum LogCommand {
    /// What a run did: config, duration, ticks, lateness percentiles, overruns, clamps,
    /// snaps, faults, dropped log records, last output voltages. Works on files of killed
    /// runs too (every complete chunk is read).
    Summary {
        /// The MCAP file.
        file: std::path::PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// Parses the arguments, runs the command and returns the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let verbosity = logging::Verbosity {
        verbose: cli.verbose,
        quiet: cli.quiet,
    };
    if !matches!(cli.command, Command::Run(_)) {
        logging::install::<tracing_subscriber::layer::Identity>(verbosity, None);
    }
    let result = match cli.command {
        Command::Run(a) => run::run(a, verbosity),
        Command::Completions { shell } => {
            clap_complete::generate(
                shell,
                &mut Cli::command(),
                "precess",
                &mut std::io::stdout(),
            );
            Ok(())
        }
        Command::Man => clap_mangen::Man::new(Cli::command())
            .render(&mut std::io::stdout())
            .map_err(|e| CliError::failure(format!("cannot write the manual page: {e}"))),
        Command::Sweep(a) => sweep::run(a),
        Command::Uc(c) => uc::run(c),
        Command::Bench(c) => uc::run_bench(c),
        Command::Identify(c) => identify::run(c),
        Command::Scene(a) => scene::run(a),
        Command::Track(a) => track::run(a),
        Command::Log(LogCommand::Summary { file, json }) => match precess::log::summarize(&file) {
            Ok(s) => {
                if json {
                    println!(
                        "{}",
                        serde_json::to_string_pretty(&s).expect("serialisable")
                    );
                } else {
                    print!("{s}");
                }
                Ok(())
            }
            Err(e) => Err(CliError::bad_input(e.to_string())),
        },
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("precess: {}", e.message);
            e.code
        }
    }
}
