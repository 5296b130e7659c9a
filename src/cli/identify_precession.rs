//! `precess identify precession --csv FILE --amplitude V [--config C] [--fit LIST] [--json]
//! [--write OUT] [--figure SVG]`: α, d13, d23, a χ scale and a phase offset fitted to a
//! measured axis series (the model and the fit: `precess::model::precession_fit`; the CSV and
//! the figure: `precess::experiment::axis_series`). Bad input exits 2 naming the flag, or the
//! file and line.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use serde::Serialize;

use precess::config::Config;
use precess::experiment::axis_series::{AxisSeries, fit_figure, parse_axis_csv};
use precess::experiment::track_csv::{is_track_csv, parse_track_csv};
use precess::model::ActuatorParams;
use precess::model::precession_fit::{
    FitParameter, PrecessionFit, PrecessionModel, fit_precession,
};

use super::{CliError, CliResult};

/// Arguments of `identify precession`.
#[derive(Args, Debug)]
pub struct PrecessionArgs {
    /// The measured series: CSV with the columns t_phase_rad,phi_rad (φ an axis, mod π), or
    /// the CSV of `precess track` (t_s,phi_rad,k_per_m,quality) with --rate-rad-per-s.
    #[arg(long)]
    csv: PathBuf,
    /// For a `precess track` CSV: the run's rate ω, rad/s (a number or e.g. "pi/150"); the
    /// phase of each frame is t = phase0 + ω·t_s.
    #[arg(long, allow_hyphen_values = true, value_name = "OMEGA")]
    rate_rad_per_s: Option<String>,
    /// For a `precess track` CSV: the run's phase at t_s = 0, rad (default 0).
    #[arg(long, allow_hyphen_values = true, value_name = "T0")]
    phase0_rad: Option<String>,
    /// The cardioid amplitude V̄ of the measurement, volts (> 0).
    #[arg(long, allow_hyphen_values = true)]
    amplitude: f64,
    /// The shell and actuators (default: the embedded paper's prototype). Its α, d13, d23
    /// are the starting values; --write needs it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The parameters to fit, comma-separated, from alpha, d13, d23, chi_scale,
    /// phase_offset (the others stay at the config's values, chi_scale 1, offset 0).
    #[arg(long, default_value = "alpha,d13,d23,chi_scale,phase_offset")]
    fit: String,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Write the fitted values into FILE: a config that includes --config and overrides
    /// [shell] alpha, d13, d23 and [actuators] chi1/chi2 (scaled by chi_scale) as fitted.
    #[arg(long, value_name = "FILE")]
    write: Option<PathBuf>,
    /// Write an SVG of the data against the fitted model and the residuals.
    #[arg(long, value_name = "SVG")]
    figure: Option<PathBuf>,
}

#[derive(Serialize)]
struct ParamJson {
    value: f64,
    sigma: f64,
    start: f64,
}

#[derive(Serialize)]
struct PrecessionJson {
    amplitude_v: f64,
    samples: usize,
    fitted: serde_json::Map<String, serde_json::Value>,
    fixed: serde_json::Map<String, serde_json::Value>,
    rms_residual_rad: f64,
    max_abs_residual_rad: f64,
    iterations: usize,
    converged: bool,
    correlation: Vec<Vec<f64>>,
    elapsed_ms: f64,
    residuals_rad: Vec<f64>,
}

fn parse_fit_list(list: &str) -> Result<Vec<FitParameter>, CliError> {
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let p = FitParameter::parse(name).ok_or_else(|| {
            CliError::bad_input(format!(
                "--fit: unknown parameter `{name}`: expected some of alpha, d13, d23, \
                 chi_scale, phase_offset"
            ))
        })?;
        if out.contains(&p) {
            return Err(CliError::bad_input(format!("--fit: `{name}` given twice")));
        }
        out.push(p);
    }
    if out.is_empty() {
        return Err(CliError::bad_input("--fit: no parameter to fit"));
    }
    Ok(out)
}

/// Runs `identify precession`.
pub fn run(a: PrecessionArgs) -> CliResult {
    if !(a.amplitude.is_finite() && a.amplitude > 0.0) {
        return Err(CliError::bad_input(format!(
            "--amplitude {}: must be a finite voltage > 0",
            a.amplitude
        )));
    }
    let which = parse_fit_list(&a.fit)?;
    if a.write.is_some() && a.config.is_none() {
        return Err(CliError::bad_input(
            "--write needs --config: the written file includes that config for the keys not \
             fitted",
        ));
    }
    let model = load_model(&a)?;
    let csv_name = a.csv.display().to_string();
    let text = std::fs::read_to_string(&a.csv)
        .map_err(|e| CliError::bad_input(format!("--csv {csv_name}: cannot read: {e}")))?;
    let series = read_series(&a, &text, &csv_name)?;
    let start = model.start();
    let t0 = Instant::now();
    let fit = fit_precession(&model, &start, &which, &series.t_phase_rad, &series.phi_rad)
        .map_err(|e| CliError::bad_input(format!("{csv_name}: {e}")))?;
    let elapsed_ms = t0.elapsed().as_secs_f64() * 1e3;
    if let Some(path) = &a.figure {
        write_figure(path, &a, &series, &fit)?;
    }
    if let Some(out) = &a.write {
        write_fitted_config(out, &a, &which, &fit, &model.actuators)?;
    }
    if a.json {
        print_json(&a, &which, &series, &fit, elapsed_ms);
    } else {
        print_text(&a, &which, &series, &fit, elapsed_ms);
    }
    Ok(())
}

/// The model the fit starts from: `--config`'s shell and actuators (or the embedded
/// prototype's) at `--amplitude`.
/// The series of `text`: the paper's `t_phase_rad,phi_rad`, or a `precess track` CSV whose
/// t_s the run's law (--rate-rad-per-s, --phase0-rad) turns into the phase.
fn read_series(a: &PrecessionArgs, text: &str, csv_name: &str) -> Result<AxisSeries, CliError> {
    let angle = |flag: &str, v: &str| {
        precess::config::angle::parse_angle(v).ok_or_else(|| {
            CliError::bad_input(format!(
                "{flag} {v}: not an angle: give a number or a multiple of pi such as \"pi/150\""
            ))
        })
    };
    if is_track_csv(text) {
        let Some(rate) = &a.rate_rad_per_s else {
            return Err(CliError::bad_input(format!(
                "--csv {csv_name}: a `precess track` CSV (column t_s): give --rate-rad-per-s \
                 (and --phase0-rad, default 0) to turn t_s into the law's phase"
            )));
        };
        let rate = angle("--rate-rad-per-s", rate)?;
        let phase0 = match &a.phase0_rad {
            Some(p) => angle("--phase0-rad", p)?,
            None => 0.0,
        };
        return parse_track_csv(text, rate, phase0)
            .map_err(|e| CliError::bad_input(format!("{csv_name}: {e}")));
    }
    if a.rate_rad_per_s.is_some() || a.phase0_rad.is_some() {
        return Err(CliError::bad_input(format!(
            "--rate-rad-per-s and --phase0-rad apply to a `precess track` CSV (column t_s); \
             {csv_name} gives the phase itself (t_phase_rad)"
        )));
    }
    parse_axis_csv(text).map_err(|e| CliError::bad_input(format!("{csv_name}: {e}")))
}

fn load_model(a: &PrecessionArgs) -> Result<PrecessionModel, CliError> {
    let cfg = match &a.config {
        Some(p) => Config::load_for_model(p).map_err(|e| CliError::bad_input(e.to_string()))?,
        None => Config::load_embedded_default().map_err(|e| CliError::failure(e.to_string()))?,
    };
    let origin = a
        .config
        .as_ref()
        .map_or("<embedded>".to_owned(), |p| p.display().to_string());
    let shell = cfg
        .shell_params()
        .map_err(|e| CliError::bad_input(format!("{origin}: {e}")))?;
    let actuators = cfg
        .actuator_params()
        .map_err(|e| CliError::bad_input(format!("{origin}: {e}")))?;
    Ok(PrecessionModel {
        shell,
        actuators,
        amplitude_v: a.amplitude,
    })
}

/// `--figure`: the data against the fitted model, and the residuals.
fn write_figure(
    path: &Path,
    a: &PrecessionArgs,
    series: &AxisSeries,
    fit: &PrecessionFit,
) -> CliResult {
    let title = format!(
        "identify precession at {} V: rms residual {:.2} mrad",
        a.amplitude,
        fit.rms_rad * 1e3
    );
    let svg = fit_figure(series, &fit.model_phi_rad, &fit.residuals_rad, &title)
        .map_err(|e| CliError::failure(format!("--figure: {e}")))?;
    std::fs::write(path, svg)
        .map_err(|e| CliError::failure(format!("--figure {}: {e}", path.display())))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// `--write`: a config that includes `--config` and sets the fitted keys.
fn write_fitted_config(
    out: &Path,
    a: &PrecessionArgs,
    which: &[FitParameter],
    fit: &PrecessionFit,
    actuators: &ActuatorParams,
) -> CliResult {
    let mut shell_keys = Vec::new();
    let mut actuator_keys = Vec::new();
    for p in which {
        match p {
            FitParameter::Alpha => shell_keys.push(("alpha", fit.values.alpha)),
            FitParameter::D13 => shell_keys.push(("d13", fit.values.d13)),
            FitParameter::D23 => shell_keys.push(("d23", fit.values.d23)),
            FitParameter::ChiScale => {
                actuator_keys.push((
                    "chi1_per_v_m",
                    actuators.chi1_per_v_m * fit.values.chi_scale,
                ));
                actuator_keys.push((
                    "chi2_per_v_m",
                    actuators.chi2_per_v_m * fit.values.chi_scale,
                ));
            }
            FitParameter::PhaseOffset => {}
        }
    }
    super::identify::write_config_with(
        a.config.as_deref(),
        out,
        &shell_keys,
        &actuator_keys,
        "identify precession",
    )
}

/// `--json`: the fit as one object on stdout.
fn print_json(
    a: &PrecessionArgs,
    which: &[FitParameter],
    series: &AxisSeries,
    fit: &PrecessionFit,
    elapsed_ms: f64,
) {
    let mut fitted = serde_json::Map::new();
    for p in &fit.fitted {
        fitted.insert(
            p.name.to_owned(),
            serde_json::to_value(ParamJson {
                value: p.value,
                sigma: p.sigma,
                start: p.start,
            })
            .expect("serialisable"),
        );
    }
    let mut fixed = serde_json::Map::new();
    for p in FitParameter::ALL.iter().filter(|p| !which.contains(p)) {
        fixed.insert(p.name().to_owned(), fit.values.get(*p).into());
    }
    let j = PrecessionJson {
        amplitude_v: a.amplitude,
        samples: series.t_phase_rad.len(),
        fitted,
        fixed,
        rms_residual_rad: fit.rms_rad,
        max_abs_residual_rad: fit.max_abs_residual_rad,
        iterations: fit.iterations,
        converged: fit.converged,
        correlation: fit.correlation.clone(),
        elapsed_ms,
        residuals_rad: fit.residuals_rad.clone(),
    };
    println!("{}", serde_json::to_string(&j).expect("serialisable"));
}

/// The fit as text on stdout: one line for the fit, one per parameter.
fn print_text(
    a: &PrecessionArgs,
    which: &[FitParameter],
    series: &AxisSeries,
    fit: &PrecessionFit,
    elapsed_ms: f64,
) {
    println!(
        "{} samples at {} V: {} iterations ({}), rms residual {:.4e} rad, max {:.4e} rad, {:.0} ms",
        series.t_phase_rad.len(),
        a.amplitude,
        fit.iterations,
        if fit.converged {
            "converged"
        } else {
            "iteration limit"
        },
        fit.rms_rad,
        fit.max_abs_residual_rad,
        elapsed_ms
    );
    for p in &fit.fitted {
        println!(
            "  {:<13} = {:>12.6} ± {:.6}   (start {})",
            p.name, p.value, p.sigma, p.start
        );
    }
    for p in FitParameter::ALL.iter().filter(|p| !which.contains(p)) {
        println!(
            "  {:<13} = {:>12.6}   (fixed)",
            p.name(),
            fit.values.get(*p)
        );
    }
}
