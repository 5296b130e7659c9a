//! Configuration (SPEC §8): TOML → typed structs (`deny_unknown_fields`) → validation, before
//! any device is opened.
//!
//! Loading: the file is parsed into a TOML table; a top-level `include = "other.toml"` (relative
//! to the including file; includes may nest; cycles are errors) is loaded first and the
//! including file's values override it key by key. Angle strings (`"pi/30"`, see
//! [`angle::parse_angle`]) are converted at the known angle keys, unknown keys are rejected with
//! their table, and the merged table is deserialized and validated with containment checks
//! (`x.is_finite() && lo <= x && x <= hi`, so NaN fails). Every [`ConfigError`] names the
//! file that set the key, the key path and the bad value.
//!
//! Defaults (when a key is absent): `waveform.phase0_rad = 0`, `waveform.cycles = 1` (if
//! neither `cycles` nor `duration_s`), ramps 2 s, limits = the hard window with 20 000 V/s,
//! `loop.rate_hz = 1000`, `loop.overrun = "skip"`, `model.fidelity = "quasi_static"`,
//! `model.damping_ratio = 0.05`, `backend.kind = "sim"`, `log.path = "runs/{timestamp}.mcap"`,
//! `log.scene_hz = 0`. `[shell]` and `[actuators]` are required (in the file or an include);
//! `[waveform]` too, except that a config with `[sweep]` may omit it (its amplitude, rate and
//! cycles then default to the sweep's first ones).

pub mod angle;
mod backend;
mod backend_plan;
mod camera;
pub mod embedded;
mod error;
pub mod live;
mod model_params;
mod servo;
mod source;
mod validate;

use std::f64::consts::PI;
use std::path::Path;

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

use crate::actuation::{
    Actuator, Cardioid, DEFAULT_SLEW_V_PER_S, Envelope, HARD_MAX_V, HARD_MIN_V, Limits, SafetyChain,
};
use crate::backend::BackendKind;

pub use backend::{
    BackendConfig, CAN_BITRATES, CalibrationConfig, CanConfig, CanOpenSettings,
    DEFAULT_MAX_RECOVERIES, MAX_RECOVERIES_LIMIT, OnTrip, SerialConfig, SlcanConfig,
    calibration_from,
};
pub use camera::{CameraConfig, CameraSetup};
pub use error::ConfigError;
pub use live::LiveConfig;
pub use servo::{
    MAX_TRAJECTORY_ROWS, PlantConfig, ReferenceKind, SensorConfig, ServoConfig, WaveShape,
};
pub use source::{EmbeddedResolver, FsResolver, IncludeResolver, Provenance, read_config_file};

/// A validated configuration: the merged result of a file and its includes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// `[shell]`: the UC shell model.
    pub shell: ShellConfig,
    /// `[actuators]`: the MFC couplings.
    pub actuators: ActuatorsConfig,
    /// `[waveform]`: eq:cardioids and the ramps.
    pub waveform: WaveformConfig,
    /// `[limits]`: narrower voltage window and slew rate.
    #[serde(default)]
    pub limits: LimitsConfig,
    /// `[loop]`: the fixed-rate loop.
    #[serde(default)]
    pub r#loop: LoopConfig,
    /// `[model]`: simulation fidelity.
    #[serde(default)]
    pub model: ModelConfig,
    /// `[backend]`: the D/A backend and its device settings.
    #[serde(default)]
    pub backend: BackendConfig,
    /// `[log]`: MCAP logging.
    #[serde(default)]
    pub log: LogConfig,
    /// `[live]`: the Foxglove live view (`precess run --live`).
    #[serde(default, skip_serializing_if = "LiveConfig::is_default")]
    pub live: LiveConfig,
    /// `[sweep]`: rate and amplitude sweeps (`precess sweep`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepConfig>,
    /// `[servo]`: closed-loop axis control (SPEC §11).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub servo: Option<ServoConfig>,
    /// `[sensor]`: what the sim backend lets the controller measure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorConfig>,
    /// `[plant]`: how the simulated shell differs from the model (sim backend, `hil-sim`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PlantConfig>,
    /// `[camera]`: the top-view camera (SPEC §12).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraConfig>,
    /// Where each key came from (not part of the TOML).
    #[serde(skip)]
    pub provenance: Provenance,
}

/// `[shell]` (paper eq:Dmatrix, section 5). The first seven keys are required; `d13`,
/// `d23` (default 0) and `density_kg_per_m3` (default 8960) are optional (SPEC §11).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShellConfig {
    /// D, N·m (includes the disk area); > 0.
    pub bending_stiffness_nm3: f64,
    /// ν; ν² < β.
    pub nu: f64,
    /// β, in (0, 1].
    pub beta: f64,
    /// α, > 0.
    pub alpha: f64,
    /// Disk radius L, m; > 0.
    pub radius_m: f64,
    /// Thickness h, m; > 0.
    pub thickness_m: f64,
    /// Plastic curvature k̄P, 1/m (may be negative).
    pub plastic_curvature_per_m: f64,
    /// D13/D: non-orthotropic bending–twist entry of the Voigt stiffness (default 0); with
    /// `d23`, D must stay positive definite.
    #[serde(default)]
    pub d13: f64,
    /// D23/D (default 0).
    #[serde(default)]
    pub d23: f64,
    /// Mass density ρ, kg/m³, for the `dynamic` fidelity (default 8960, copper; the paper
    /// prints 9690), in (0, 100000].
    #[serde(default = "default_density")]
    pub density_kg_per_m3: f64,
}

fn default_density() -> f64 {
    crate::model::params::DEFAULT_DENSITY_KG_PER_M3
}

/// `[actuators]` (eq:barkv). All keys required.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorsConfig {
    /// χ1, 1/(V·m).
    pub chi1_per_v_m: f64,
    /// χ2, 1/(V·m).
    pub chi2_per_v_m: f64,
    /// MFC directions φ1..φ3, rad (numbers or angle strings).
    pub directions_rad: [f64; 3],
}

/// `[waveform]` (eq:cardioids) and the ramp envelope.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveformConfig {
    /// V̄, volts: each channel's peak-to-peak swing; in (0, 1500] for the cardioid, in
    /// (0, max_v − min_v] for the window.
    pub amplitude_v: f64,
    /// The shape of the law: `cardioid` (default) or `window`.
    #[serde(default, skip_serializing_if = "WaveShape::is_cardioid")]
    pub shape: WaveShape,
    /// ω, rad/s, > 0 (number or angle string such as `"pi/150"`).
    pub rate_rad_per_s: f64,
    /// t0, rad (default 0).
    #[serde(default)]
    pub phase0_rad: f64,
    /// Full cycles of the phase between ramp-in end and ramp-out start; exclusive with
    /// `duration_s`. After validation exactly one of the two is `Some`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycles: Option<f64>,
    /// Seconds between ramp-in end and ramp-out start (the plateau); exclusive with `cycles`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Soft start, seconds (default 2; 0 = step).
    #[serde(default = "default_ramp_s")]
    pub ramp_in_s: f64,
    /// Soft stop, seconds (default 2; 0 = step); also the ramp down after a signal.
    #[serde(default = "default_ramp_s")]
    pub ramp_out_s: f64,
}

fn default_ramp_s() -> f64 {
    2.0
}

/// `[limits]`: may narrow, never widen, the hard window; must contain 0 V.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// Lowest output, volts (default −500).
    pub min_v: f64,
    /// Highest output, volts (default 1500).
    pub max_v: f64,
    /// Slew-rate limit, V/s (default 20 000).
    pub slew_v_per_s: f64,
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            min_v: HARD_MIN_V,
            max_v: HARD_MAX_V,
            slew_v_per_s: DEFAULT_SLEW_V_PER_S,
        }
    }
}

/// What the loop does about a missed deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Overrun {
    /// Skip the missed ticks and count them (default).
    #[default]
    Skip,
    /// Run the missed ticks back to back.
    CatchUp,
}

/// `[loop]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopConfig {
    /// Tick rate, Hz, in [1, 100 000] (default 1000).
    pub rate_hz: u32,
    /// Missed-deadline policy (default skip).
    pub overrun: Overrun,
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self {
            rate_hz: 1000,
            overrun: Overrun::Skip,
        }
    }
}

/// Model fidelity per scene (SPEC §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fidelity {
    /// One tracker step per tick (default).
    #[default]
    QuasiStatic,
    /// 1-DOF θ dynamics with inertia and damping.
    Dynamic,
    /// Every equilibrium, for plots.
    Analysis,
}

/// `[model]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Fidelity (default quasi_static).
    pub fidelity: Fidelity,
    /// Damping ratio of the `dynamic` θ model, in (0, 100] (default 0.05).
    pub damping_ratio: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            fidelity: Fidelity::QuasiStatic,
            damping_ratio: 0.05,
        }
    }
}

/// `[log]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// MCAP path; `{timestamp}` is replaced at run time (default `runs/{timestamp}.mcap`).
    pub path: String,
    /// Rate of `/shell/scene`, Hz; 0 = no scene channel (default 0).
    pub scene_hz: f64,
}

impl Default for LogConfig {
    fn default() -> Self {
        Self {
            path: "runs/{timestamp}.mcap".to_owned(),
            scene_hz: 0.0,
        }
    }
}

/// `[sweep]` (SPEC §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// Rates ω, rad/s (numbers or angle strings); non-empty.
    pub rates_rad_per_s: Vec<f64>,
    /// Amplitudes V̄, volts; non-empty.
    pub amplitudes_v: Vec<f64>,
    /// Cycles per run (default 1).
    #[serde(default = "default_cycles")]
    pub cycles: f64,
    /// Locate V̄*, V̄** by simulation (default false).
    #[serde(default)]
    pub thresholds: bool,
}

fn default_cycles() -> f64 {
    1.0
}

/// Keys that hold angles or rates (arrays included); strings there are parsed as angles.
const ANGLE_KEYS: [(&str, &str); 4] = [
    ("waveform", "rate_rad_per_s"),
    ("waveform", "phase0_rad"),
    ("actuators", "directions_rad"),
    ("sweep", "rates_rad_per_s"),
];

impl Config {
    /// Loads, merges and validates the file at `path` (includes relative to it).
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let name = path.display().to_string();
        let text = source::read_config_file(path).map_err(|source| ConfigError::Read {
            file: name.clone(),
            source,
        })?;
        Self::from_str_with_name(&text, &name, &FsResolver)
    }

    /// Parses `text` as the file called `name` (used in messages and to locate includes through
    /// `resolver`), merges its includes and validates.
    pub fn from_str_with_name(
        text: &str,
        name: &str,
        resolver: &dyn IncludeResolver,
    ) -> Result<Config, ConfigError> {
        Self::parse(text, name, resolver, false)
    }

    /// Loads a file for the model commands (`uc`, `identify`, `scene`), which need only
    /// `[shell]` and `[actuators]`: a missing `[waveform]` is filled with the embedded
    /// default's amplitude and rate (1500 V, π/30 rad/s). `uc` and `identify` ignore it; the
    /// `precession` and `snap-through` scenes take it as their default amplitude and rate.
    /// Never used to drive a backend.
    pub fn load_for_model(path: &Path) -> Result<Config, ConfigError> {
        let name = path.display().to_string();
        let text = source::read_config_file(path).map_err(|source| ConfigError::Read {
            file: name.clone(),
            source,
        })?;
        Self::parse(&text, &name, &FsResolver, true)
    }

    fn parse(
        text: &str,
        name: &str,
        resolver: &dyn IncludeResolver,
        model_only: bool,
    ) -> Result<Config, ConfigError> {
        let (table, prov) = source::load_merged(text, name, resolver)?;
        Self::from_merged(table, prov, model_only)
    }

    /// The steps after merging: defaults for the model commands, angle strings, unknown
    /// keys, deserialisation, validation.
    fn from_merged(
        mut table: Table,
        mut prov: Provenance,
        model_only: bool,
    ) -> Result<Config, ConfigError> {
        if model_only && !table.contains_key("waveform") {
            let mut w = Table::new();
            w.insert("amplitude_v".into(), Value::Float(1500.0));
            w.insert(
                "rate_rad_per_s".into(),
                Value::Float(std::f64::consts::PI / 30.0),
            );
            table.insert("waveform".into(), Value::Table(w));
        }
        convert_angles(&mut table, &prov)?;
        servo::convert_angles(&mut table, &prov)?;
        camera::convert_angles(&mut table, &prov)?;
        source_defaults_from_sweep(&mut table, &mut prov);
        check_unknown_keys(&table, "", &prov)?;
        for required in ["shell", "actuators", "waveform"] {
            if !table.contains_key(required) {
                return Err(ConfigError::MissingTable {
                    file: prov.root().to_owned(),
                    table: required.to_owned(),
                });
            }
        }
        let mut config: Config = Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| {
                let key = error_key_path(&e);
                ConfigError::Type {
                    file: prov.file_of(&key).to_owned(),
                    key,
                    message: e.message().trim_end().to_owned(),
                }
            })?;
        config.provenance = prov;
        servo::load_trajectory(&mut config)?;
        config.validate()?;
        config.fill_defaults();
        Ok(config)
    }

    /// The embedded default (`config/sim.toml` with its `paper.toml`), so the binary runs
    /// without any file.
    pub fn load_embedded_default() -> Result<Config, ConfigError> {
        Self::from_str_with_name(
            embedded::SIM_TOML,
            &format!("{}sim.toml", embedded::PREFIX),
            &EmbeddedResolver,
        )
    }

    /// Checks every range and consistency rule (containment, so NaN fails). Run by the loaders;
    /// call it again after changing a loaded config (e.g. a sweep point).
    pub fn validate(&self) -> Result<(), ConfigError> {
        validate::validate(self)?;
        camera::validate(self)
    }

    /// The validated, merged config as TOML (no `include`; defaults written out). Loading
    /// this text again gives an equal config.
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Serialize(e.to_string()))
    }

    /// The validated, merged config as pretty JSON.
    pub fn to_json(&self) -> Result<String, ConfigError> {
        serde_json::to_string_pretty(self).map_err(|e| ConfigError::Serialize(e.to_string()))
    }

    /// Seconds of full-amplitude waveform between ramp-in end and ramp-out start:
    /// `cycles · 2π/ω`, or `duration_s`; with `[servo]`, the reference's plateau.
    pub fn plateau_s(&self) -> f64 {
        if let Some(s) = &self.servo {
            return s.plateau_s();
        }
        match (self.waveform.cycles, self.waveform.duration_s) {
            (_, Some(d)) => d,
            (c, None) => c.unwrap_or(1.0) * 2.0 * PI / self.waveform.rate_rad_per_s,
        }
    }

    /// Total run length, seconds: `ramp_in_s + plateau_s() + ramp_out_s`.
    ///
    /// The phase runs from tick 0 (the ramp in already advances it), so `cycles` counts the
    /// cycles at full amplitude and the run covers `cycles + (ramp_in_s + ramp_out_s)·ω/2π`
    /// cycles of phase in all.
    pub fn duration_s(&self) -> f64 {
        self.waveform.ramp_in_s + self.plateau_s() + self.waveform.ramp_out_s
    }

    /// Tick rate, Hz, as `f64`.
    pub fn tick_rate_hz(&self) -> f64 {
        f64::from(self.r#loop.rate_hz)
    }

    /// The waveform of `[waveform]`.
    pub fn cardioid(&self) -> Cardioid {
        Cardioid {
            amplitude_v: self.waveform.amplitude_v,
            rate_rad_per_s: self.waveform.rate_rad_per_s,
            phase0_rad: self.waveform.phase0_rad,
        }
    }

    /// The envelope of `[waveform]` at the loop rate (ramps and plateau rounded to ticks).
    pub fn envelope(&self) -> Envelope {
        Envelope::from_seconds(
            self.waveform.ramp_in_s,
            self.plateau_s(),
            self.waveform.ramp_out_s,
            self.tick_rate_hz(),
        )
    }

    /// The limits of `[limits]`.
    pub fn limits(&self) -> Result<Limits, ConfigError> {
        let l = &self.limits;
        Limits::new(l.min_v, l.max_v, l.slew_v_per_s).map_err(|e| self.invalid_limits(e))
    }

    /// Waveform + envelope + safety chain of this config.
    pub fn actuator(&self) -> Result<Actuator, ConfigError> {
        let chain = SafetyChain::new(self.limits()?, self.tick_rate_hz())
            .map_err(|e| self.invalid_limits(e))?;
        Ok(Actuator::new(self.cardioid(), self.envelope(), chain).with_shape(self.shape()))
    }

    fn invalid_limits(&self, e: crate::actuation::LimitsError) -> ConfigError {
        let key = match e.field {
            crate::actuation::LimitsField::TickRateHz => "loop.rate_hz".to_owned(),
            f => format!("limits.{}", f.as_str()),
        };
        ConfigError::Invalid {
            file: self.provenance.file_of(&key).to_owned(),
            key,
            value: e.value.to_string(),
            reason: e.reason.to_owned(),
        }
    }

    /// After validation: `cycles = 1` if neither cycles nor duration; the selected hardware
    /// backend's subtable with its defaults.
    fn fill_defaults(&mut self) {
        if self.waveform.cycles.is_none() && self.waveform.duration_s.is_none() {
            self.waveform.cycles = Some(1.0);
        }
        let b = &mut self.backend;
        match b.kind {
            BackendKind::Sim => {}
            BackendKind::Can => {
                b.can.get_or_insert_with(CanConfig::default);
            }
            BackendKind::Slcan => {
                b.slcan.get_or_insert_with(SlcanConfig::default);
            }
            BackendKind::Serial => {
                b.serial.get_or_insert_with(SerialConfig::default);
            }
        }
    }
}

/// The key path toml puts on the last line of a value-deserialization error
/// (``in `waveform.amplitude_v` ``), or empty.
fn error_key_path(e: &toml::de::Error) -> String {
    let text = e.to_string();
    text.lines()
        .rev()
        .find_map(|l| l.strip_prefix("in `").and_then(|r| r.strip_suffix('`')))
        .unwrap_or("")
        .to_owned()
}

/// Replaces angle strings at [`ANGLE_KEYS`] by their values.
fn convert_angles(table: &mut Table, prov: &Provenance) -> Result<(), ConfigError> {
    for (t, k) in ANGLE_KEYS {
        let Some(Value::Table(sub)) = table.get_mut(t) else {
            continue;
        };
        let key = format!("{t}.{k}");
        match sub.get_mut(k) {
            Some(Value::Array(items)) => {
                for (i, item) in items.iter_mut().enumerate() {
                    convert_angle(item, &format!("{key}[{i}]"), prov)?;
                }
            }
            Some(v) => convert_angle(v, &key, prov)?,
            None => {}
        }
    }
    Ok(())
}

fn convert_angle(v: &mut Value, key: &str, prov: &Provenance) -> Result<(), ConfigError> {
    if let Value::String(s) = v {
        let parsed = angle::parse_angle(s).ok_or_else(|| ConfigError::Invalid {
            file: prov.file_of(key).to_owned(),
            key: key.to_owned(),
            value: format!("{s:?}"),
            reason: "not an angle: give a number or a multiple of pi such as \"pi/150\", \
                     \"2*pi/3\", \"3pi/4\", \"-pi/6\""
                .to_owned(),
        })?;
        *v = Value::Float(parsed);
    }
    Ok(())
}

/// With `[sweep]`, a missing `[waveform]` amplitude, rate or cycles defaults to the sweep's
/// first amplitude, first rate and cycles.
fn source_defaults_from_sweep(table: &mut Table, prov: &mut Provenance) {
    let Some(Value::Table(sweep)) = table.get("sweep") else {
        return;
    };
    let first = |k: &str| match sweep.get(k) {
        Some(Value::Array(a)) => a.first().cloned(),
        _ => None,
    };
    let fills = [
        ("amplitude_v", first("amplitudes_v")),
        ("rate_rad_per_s", first("rates_rad_per_s")),
        ("cycles", sweep.get("cycles").cloned()),
    ];
    let sweep_file = prov.file_of("sweep").to_owned();
    let waveform = table
        .entry("waveform")
        .or_insert_with(|| Value::Table(Table::new()));
    let Value::Table(w) = waveform else {
        return;
    };
    for (k, v) in fills {
        if k == "cycles" && w.contains_key("duration_s") {
            continue;
        }
        if let (false, Some(v)) = (w.contains_key(k), v) {
            w.insert(k.to_owned(), v);
            prov.set(&format!("waveform.{k}"), sweep_file.clone());
        }
    }
}

/// The accepted keys of the table at `path`, or `None` for a table this check does not know.
fn known_keys(path: &str) -> Option<&'static [&'static str]> {
    use source::fields_of;
    Some(match path {
        "" => fields_of::<Config>(),
        "shell" => fields_of::<ShellConfig>(),
        "actuators" => fields_of::<ActuatorsConfig>(),
        "waveform" => fields_of::<WaveformConfig>(),
        "limits" => fields_of::<LimitsConfig>(),
        "loop" => fields_of::<LoopConfig>(),
        "model" => fields_of::<ModelConfig>(),
        "backend" => fields_of::<BackendConfig>(),
        "backend.can" => fields_of::<CanConfig>(),
        "backend.slcan" => fields_of::<SlcanConfig>(),
        "backend.serial" => fields_of::<SerialConfig>(),
        "backend.calibration" => fields_of::<CalibrationConfig>(),
        "log" => fields_of::<LogConfig>(),
        "live" => fields_of::<LiveConfig>(),
        "sweep" => fields_of::<SweepConfig>(),
        "servo" => fields_of::<ServoConfig>(),
        "sensor" => fields_of::<SensorConfig>(),
        "plant" => fields_of::<PlantConfig>(),
        "camera" => fields_of::<CameraConfig>(),
        _ => return None,
    })
}

fn check_unknown_keys(table: &Table, path: &str, prov: &Provenance) -> Result<(), ConfigError> {
    let Some(known) = known_keys(path) else {
        return Ok(());
    };
    for (k, v) in table {
        let key_path = source::join(path, k);
        if !known.contains(&k.as_str()) {
            return Err(ConfigError::UnknownKey {
                file: prov.file_of(&key_path).to_owned(),
                table: path.to_owned(),
                key: k.clone(),
            });
        }
        if let Value::Table(t) = v {
            check_unknown_keys(t, &key_path, prov)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_loads_and_round_trips() {
        let c = Config::load_embedded_default().unwrap();
        assert_eq!(c.waveform.rate_rad_per_s, PI / 30.0);
        assert_eq!(c.shell.alpha, 1.08);
        assert_eq!(c.provenance.file_of("shell.nu"), "<embedded>/paper.toml");
        assert_eq!(
            c.provenance.file_of("waveform.amplitude_v"),
            "<embedded>/sim.toml"
        );
        let text = c.to_toml_string().unwrap();
        let again = Config::from_str_with_name(&text, "again.toml", &EmbeddedResolver).unwrap();
        assert_eq!(again.shell, c.shell);
        assert_eq!(again.waveform, c.waveform);
        assert_eq!(again.to_toml_string().unwrap(), text);
        assert!(c.to_json().unwrap().contains("\"rate_hz\": 1000"));
        // 2 s + 60 s + 2 s at ω = π/30.
        assert!((c.duration_s() - 64.0).abs() < 1e-12);
        let mut a = c.actuator().unwrap();
        assert_eq!(a.command(0).out.out_v, [0.0; 3]);
    }

    #[test]
    fn fields_are_introspected() {
        assert!(known_keys("").unwrap().contains(&"loop"));
        assert!(known_keys("waveform").unwrap().contains(&"ramp_in_s"));
        assert!(known_keys("backend").unwrap().contains(&"calibration"));
    }
}
