//! `precess identify curvature|alpha|precession`: model parameters from bench measurements
//! (paper section 5a–b, Table 1, Appendix; `precession` lives in [`super::identify_precession`]). The inversions live in `precess::model::identify`; this
//! module reads flags or a config, maps errors to the flag or key that caused them (exit 2)
//! and optionally writes the identified values into a config the other commands accept.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use serde::Serialize;

use precess::config::Config;
use precess::model::ModelError;
use precess::model::identify::{
    self, Configuration, IdentifyError, MassTestShell, alpha_from_critical_mass,
    alpha_with_uncertainty,
};

use super::{CliError, CliResult};

/// `precess identify` subcommands.
#[derive(Subcommand, Debug)]
pub enum IdentifyCommand {
    /// Curvatures of the two stable configurations from the measured peripheral displacements
    /// (eq:wkrel inverted exactly, physical branch kL < 2.33) and k̄P = mean(k)/(1+ν)
    /// (square-symmetric shell, section 3c).
    Curvature(CurvatureArgs),
    /// The shear-stiffness ratio α from the critical mass of the hanging-mass test (each of
    /// the two masses pulls with m·g; eq:stabmarginforf's f_c1 inverted exactly).
    Alpha(AlphaArgs),
    /// α, d13, d23, a χ scale and a phase offset by least squares from a measured axis
    /// angle series φ(t) under the cardioid law (CSV `t_phase_rad,phi_rad`, φ mod π), with
    /// uncertainties from the Jacobian, residuals and a figure.
    Precession(super::identify_precession::PrecessionArgs),
    /// The camera's `phi_offset_rad`, `mirror` and `principal_point_px` from a clip of the
    /// shell at rest in configuration (a) (φ = 0) and, for the mirror, a clip of a turn in a
    /// known sense (--motion, --motion-sign); written into a config that includes CONFIG.
    Camera(super::identify_camera::CameraArgs),
}

/// Options shared by both subcommands.
#[derive(Args, Debug)]
pub struct CommonArgs {
    /// Take the shell parameters from this config's [shell] (flags given as well override it).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Write the identified values into FILE: a config that includes --config and overrides
    /// the identified [shell] keys (and any given on the command line). Needs --config.
    #[arg(long, value_name = "FILE")]
    write: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Arguments of `identify curvature`.
#[derive(Args, Debug)]
pub struct CurvatureArgs {
    /// Peripheral displacement w⁽ᵃ⁾ of configuration (a) (φ = 0), m.
    #[arg(long, allow_hyphen_values = true)]
    w_a: f64,
    /// Peripheral displacement w⁽ᵇ⁾ of configuration (b) (φ = π/2), m.
    #[arg(long, allow_hyphen_values = true)]
    w_b: f64,
    /// Disk radius L, m (or shell.radius_m of --config).
    #[arg(long, allow_hyphen_values = true)]
    radius_m: Option<f64>,
    /// Poisson ratio ν (or shell.nu of --config).
    #[arg(long, allow_hyphen_values = true)]
    nu: Option<f64>,
    #[command(flatten)]
    common: CommonArgs,
}

/// Arguments of `identify alpha`.
#[derive(Args, Debug)]
pub struct AlphaArgs {
    /// Critical mass m_c of each of the two hanging masses, kg (≥ 0).
    #[arg(long, allow_hyphen_values = true)]
    critical_mass_kg: f64,
    /// Uncertainty ±δm of the critical mass, kg: adds alpha_min and alpha_max.
    #[arg(long, allow_hyphen_values = true)]
    mass_uncertainty_kg: Option<f64>,
    /// Bending stiffness D, N·m³ (includes the disk area; or shell.bending_stiffness_nm3).
    #[arg(long, allow_hyphen_values = true)]
    bending_stiffness_nm3: Option<f64>,
    /// Poisson ratio ν (or shell.nu).
    #[arg(long, allow_hyphen_values = true)]
    nu: Option<f64>,
    /// Plastic curvature k̄P, 1/m (or shell.plastic_curvature_per_m).
    #[arg(long, allow_hyphen_values = true)]
    plastic_curvature_per_m: Option<f64>,
    /// Disk radius L, m (or shell.radius_m).
    #[arg(long, allow_hyphen_values = true)]
    radius_m: Option<f64>,
    /// Young-moduli ratio β (or shell.beta; default 1).
    #[arg(long, allow_hyphen_values = true)]
    beta: Option<f64>,
    #[command(flatten)]
    common: CommonArgs,
}

/// Runs an `identify` command.
pub fn run(cmd: IdentifyCommand) -> CliResult {
    match cmd {
        IdentifyCommand::Curvature(a) => curvature(a),
        IdentifyCommand::Alpha(a) => alpha(a),
        IdentifyCommand::Precession(a) => super::identify_precession::run(a),
        IdentifyCommand::Camera(a) => super::identify_camera::run(a),
    }
}

/// A shell parameter and where it came from (for error messages and `--write`).
#[derive(Debug, Clone, Copy)]
struct Param {
    value: f64,
    /// Given as a flag (so `--write` writes it too).
    from_flag: bool,
}

/// The [shell] keys of an optional config.
struct Source {
    config: Option<(PathBuf, Config)>,
}

impl Source {
    fn load(path: Option<&Path>) -> Result<Self, CliError> {
        let config = match path {
            Some(p) => Some((
                p.to_owned(),
                Config::load_for_model(p).map_err(|e| CliError::bad_input(e.to_string()))?,
            )),
            None => None,
        };
        Ok(Self { config })
    }

    /// The flag's value, else the config's `shell.<key>`, else `default`, else an error
    /// naming the flag.
    fn param(
        &self,
        flag_value: Option<f64>,
        key: &'static str,
        default: Option<f64>,
    ) -> Result<Param, CliError> {
        if let Some(value) = flag_value {
            return Ok(Param {
                value,
                from_flag: true,
            });
        }
        if let Some((_, cfg)) = &self.config {
            let s = &cfg.shell;
            let value = match key {
                "radius_m" => s.radius_m,
                "nu" => s.nu,
                "beta" => s.beta,
                "bending_stiffness_nm3" => s.bending_stiffness_nm3,
                "plastic_curvature_per_m" => s.plastic_curvature_per_m,
                _ => unreachable!("unknown shell key {key}"),
            };
            return Ok(Param {
                value,
                from_flag: false,
            });
        }
        match default {
            Some(value) => Ok(Param {
                value,
                from_flag: false,
            }),
            None => Err(CliError::bad_input(format!(
                "missing {}: give it or --config FILE",
                flag_of(key)
            ))),
        }
    }

    /// Names a shell parameter in a message: the flag, or `FILE: shell.key` if it came from
    /// the config.
    fn origin(&self, key: &str, p: Option<Param>) -> String {
        match (&self.config, p) {
            (
                Some((path, _)),
                Some(Param {
                    from_flag: false, ..
                }),
            ) => {
                format!("{}: shell.{key}", path.display())
            }
            _ => flag_of(key),
        }
    }
}

fn flag_of(key: &str) -> String {
    format!("--{}", key.replace('_', "-"))
}

fn json_line<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("serialisable")
}

#[derive(Serialize)]
struct CurvatureJson {
    k_a_per_m: f64,
    k_b_per_m: f64,
    plastic_curvature_per_m: f64,
}

fn curvature(a: CurvatureArgs) -> CliResult {
    let src = Source::load(a.common.config.as_deref())?;
    let radius = src.param(a.radius_m, "radius_m", None)?;
    let nu = src.param(a.nu, "nu", None)?;
    let id = identify::identify_curvature(a.w_a, a.w_b, radius.value, nu.value).map_err(
        |(which, e)| {
            let name = match (which, &e) {
                (Some(Configuration::A), _) => "--w-a".to_owned(),
                (Some(Configuration::B), _) => "--w-b".to_owned(),
                (None, IdentifyError::Parameter(ModelError::InvalidParameter { name, .. })) => {
                    let p = if *name == "nu" { nu } else { radius };
                    src.origin(name, Some(p))
                }
                (None, _) => "input".to_owned(),
            };
            CliError::bad_input(format!("{name}: {e}"))
        },
    )?;
    if let Some(out) = &a.common.write {
        let mut keys = vec![("plastic_curvature_per_m", id.plastic_curvature_per_m)];
        for (k, p) in [("radius_m", radius), ("nu", nu)] {
            if p.from_flag {
                keys.push((k, p.value));
            }
        }
        write_config(&src, out, &keys, "identify curvature")?;
    }
    if a.common.json {
        println!(
            "{}",
            json_line(&CurvatureJson {
                k_a_per_m: id.k_a_per_m,
                k_b_per_m: id.k_b_per_m,
                plastic_curvature_per_m: id.plastic_curvature_per_m,
            })
        );
    } else {
        println!(
            "k(a) = {:.4} 1/m (w = {} m), k(b) = {:.4} 1/m (w = {} m); plastic curvature \
             k̄P = mean(k)/(1+ν) = {:.4} 1/m",
            id.k_a_per_m, a.w_a, id.k_b_per_m, a.w_b, id.plastic_curvature_per_m
        );
    }
    Ok(())
}

#[derive(Serialize)]
struct AlphaJson {
    alpha: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    alpha_min: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    alpha_max: Option<f64>,
}

fn alpha(a: AlphaArgs) -> CliResult {
    let src = Source::load(a.common.config.as_deref())?;
    let d = src.param(a.bending_stiffness_nm3, "bending_stiffness_nm3", None)?;
    let nu = src.param(a.nu, "nu", None)?;
    let kp = src.param(a.plastic_curvature_per_m, "plastic_curvature_per_m", None)?;
    let radius = src.param(a.radius_m, "radius_m", None)?;
    let beta = src.param(a.beta, "beta", Some(1.0))?;
    let shell = MassTestShell {
        bending_stiffness_nm3: d.value,
        nu: nu.value,
        beta: beta.value,
        plastic_curvature_per_m: kp.value,
        radius_m: radius.value,
    };
    let params = [
        ("bending_stiffness_nm3", d),
        ("nu", nu),
        ("plastic_curvature_per_m", kp),
        ("radius_m", radius),
        ("beta", beta),
    ];
    let map_err = |e: IdentifyError, mass_flag: &str| -> CliError {
        let name = match &e {
            IdentifyError::Parameter(ModelError::InvalidParameter { name, .. }) => {
                let p = params.iter().find(|(k, _)| k == name).map(|(_, p)| *p);
                src.origin(name, p)
            }
            IdentifyError::InvalidMass { .. } | IdentifyError::MassTooLarge { .. } => {
                mass_flag.to_owned()
            }
            _ => "input".to_owned(),
        };
        CliError::bad_input(format!("{name}: {e}"))
    };
    let alpha = alpha_from_critical_mass(&shell, a.critical_mass_kg)
        .map_err(|e| map_err(e, "--critical-mass-kg"))?;
    let out = match a.mass_uncertainty_kg {
        Some(dm) => {
            let u = alpha_with_uncertainty(&shell, a.critical_mass_kg, dm).map_err(|e| {
                // The nominal mass passed: a mass error here is the uncertainty's.
                map_err(e, "--mass-uncertainty-kg")
            })?;
            AlphaJson {
                alpha,
                alpha_min: Some(u.alpha_min),
                alpha_max: Some(u.alpha_max),
            }
        }
        None => AlphaJson {
            alpha,
            alpha_min: None,
            alpha_max: None,
        },
    };
    if let Some(path) = &a.common.write {
        let mut keys = vec![("alpha", alpha)];
        for (k, p) in params {
            if p.from_flag {
                keys.push((k, p.value));
            }
        }
        write_config(&src, path, &keys, "identify alpha")?;
    }
    if a.common.json {
        println!("{}", json_line(&out));
    } else {
        let f = shell.flattening_force_n();
        print!(
            "alpha = {:.4} (critical mass {} kg per mass, weight {:.4} N; f_c2 = {:.4} N)",
            alpha,
            a.critical_mass_kg,
            a.critical_mass_kg * identify::STANDARD_GRAVITY_M_PER_S2,
            f
        );
        if let (Some(lo), Some(hi)) = (out.alpha_min, out.alpha_max) {
            print!("; alpha in [{lo:.4}, {hi:.4}]");
        }
        println!();
    }
    Ok(())
}

/// Writes `out`: `include` of the --config file (absolute path) and a [shell] table with
/// `keys`; then loads it back as the model commands do, so a file that would not be accepted
/// is reported at once.
fn write_config(
    src: &Source,
    out: &Path,
    keys: &[(&'static str, f64)],
    command: &str,
) -> Result<(), CliError> {
    let base = src.config.as_ref().map(|(p, _)| p.as_path());
    write_config_with(base, out, keys, &[], command)
}

/// [`write_config`] from the base config's path, with [actuators] keys too.
pub(super) fn write_config_with(
    base: Option<&Path>,
    out: &Path,
    shell_keys: &[(&'static str, f64)],
    actuator_keys: &[(&'static str, f64)],
    command: &str,
) -> Result<(), CliError> {
    let Some(base) = base else {
        return Err(CliError::bad_input(
            "--write needs --config: the written file includes that config for [actuators] \
             and the other [shell] keys",
        ));
    };
    let base_abs = std::fs::canonicalize(base)
        .map_err(|e| CliError::bad_input(format!("--config {}: {e}", base.display())))?;
    if std::fs::canonicalize(out).is_ok_and(|o| o == base_abs) {
        return Err(CliError::bad_input(format!(
            "--write {}: is the --config file itself (it would include itself)",
            out.display()
        )));
    }
    let table = |keys: &[(&'static str, f64)]| {
        let mut t = toml::Table::new();
        for (k, v) in keys {
            t.insert((*k).to_owned(), toml::Value::Float(*v));
        }
        t
    };
    let mut top = toml::Table::new();
    top.insert(
        "include".into(),
        toml::Value::String(base_abs.display().to_string()),
    );
    if !shell_keys.is_empty() {
        top.insert("shell".into(), toml::Value::Table(table(shell_keys)));
    }
    if !actuator_keys.is_empty() {
        top.insert("actuators".into(), toml::Value::Table(table(actuator_keys)));
    }
    let text = format!(
        "# Written by `precess {command}`: the identified values over the included config.\n{}",
        toml::to_string(&top).map_err(|e| CliError::failure(e.to_string()))?
    );
    std::fs::write(out, text)
        .map_err(|e| CliError::failure(format!("--write {}: {e}", out.display())))?;
    let cfg = Config::load_for_model(out).map_err(|e| {
        CliError::bad_input(format!(
            "--write {}: not a valid config: {e}",
            out.display()
        ))
    })?;
    cfg.shell_params().map_err(|e| {
        CliError::bad_input(format!("--write {}: not a valid shell: {e}", out.display()))
    })?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
