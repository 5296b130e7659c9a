//! `precess uc ...` and `precess bench model`.

use clap::{Args, Subcommand};
use serde::Serialize;

use precess::model::{self, Equilibria, Material};

use super::{CliError, CliResult};

/// `precess uc` subcommands.
#[derive(Subcommand, Debug)]
pub enum UcCommand {
    /// Every equilibrium of a target (inelastic) curvature k̄ for a material.
    ///
    /// Prints θ ∈ [0, 2π) on the cone, κm, the curvature magnitude k and axis φ of the
    /// cylinder, the energy U = ½‖κ − κ̄‖² and stability; or `neutral` when U(θ) is constant.
    Equilibria(EquilibriaArgs),
}

/// `precess bench` subcommands.
#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Speed against error of the model's solvers (work–precision table) and the tick-rate
    /// table (hold error and trajectory error).
    Model(BenchModelArgs),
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
}

/// Runs a `uc` command.
pub fn run(cmd: UcCommand) -> CliResult {
    match cmd {
        UcCommand::Equilibria(a) => equilibria(a),
    }
}

fn equilibria(a: EquilibriaArgs) -> CliResult {
    let material =
        Material::new(a.nu, a.beta, a.alpha).map_err(|e| CliError::bad_input(e.to_string()))?;
    let eq = model::equilibria(material, a.kbar).map_err(|e| CliError::bad_input(e.to_string()))?;
    if a.json {
        let j = EquilibriaJson {
            neutral: eq.is_neutral(),
            equilibria: eq.as_slice(),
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
            println!(
                "{:>10} {:>12} {:>12} {:>10} {:>13} {:>8}",
                "theta", "kappa_m", "k [1/m]", "phi", "energy", "stable"
            );
            for e in eq.as_slice() {
                println!(
                    "{:>10.6} {:>12.6} {:>12.6} {:>10.6} {:>13.6e} {:>8}",
                    e.theta, e.kappa_m, e.k, e.phi, e.energy, e.stable
                );
            }
        }
    }
    Ok(())
}

/// Runs a `bench` command.
pub fn run_bench(cmd: BenchCommand) -> CliResult {
    match cmd {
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
                    "{:<32} {:>10} {:>12} {:>14}",
                    "method", "tolerance", "ns/call", "max error rad"
                );
                for row in &r.table {
                    println!(
                        "{:<32} {:>10.0e} {:>12.0} {:>14.2e}",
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
