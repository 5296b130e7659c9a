//! Range and consistency checks, all written as containment so that NaN fails.

use std::fmt::Display;

use super::{CAN_BITRATES, Config, ConfigError, MAX_RECOVERIES_LIMIT, WaveShape};
use crate::actuation::{HARD_MAX_V, Limits};
use crate::backend::BackendKind;

/// `x` is finite and in `[lo, hi]`.
pub(super) fn within(x: f64, lo: f64, hi: f64) -> bool {
    x.is_finite() && lo <= x && x <= hi
}

/// `x` is finite and in `(lo, hi]`.
fn above_upto(x: f64, lo: f64, hi: f64) -> bool {
    x.is_finite() && lo < x && x <= hi
}

/// Physical bounds that keep the model finite and meaningful (docs/running.md, "Bounds").
pub mod bounds {
    /// Largest dimensionless curvature |k|·L the parameters may ask for: the uniform-curvature
    /// model of a disk ends long before its edge curls past the vertical (kL ≈ 2.33, where
    /// the peripheral displacement peaks).
    pub const MAX_CURVATURE_TIMES_RADIUS: f64 = 2.0;
    /// Largest waveform rate, rad/s: one cycle per second, 30× the paper's fastest (π/30);
    /// beyond it the shell cannot follow quasi-statically (the dynamic lag at π/5 is already
    /// 0.12 rad).
    pub const MAX_RATE_RAD_PER_S: f64 = 2.0 * std::f64::consts::PI;
    /// Largest |initial phase|, rad (a larger one loses the phase's precision).
    pub const MAX_PHASE0_RAD: f64 = 1.0e4;
    /// Range of the shear-stiffness ratio α.
    pub const ALPHA_RANGE: (f64, f64) = (1.0e-6, 1.0e6);
    /// Largest bending stiffness D, N·m (the paper's disk: 0.0183).
    pub const MAX_BENDING_STIFFNESS_NM3: f64 = 1.0e3;
    /// Largest disk radius, m.
    pub const MAX_RADIUS_M: f64 = 10.0;
}

/// Largest tick count whose `u64 → f64` conversion is exact.
const MAX_TICKS: f64 = 9_007_199_254_740_992.0; // 2^53

const RATE_RULE: &str = "must be finite and > 0 rad/s, at most 2π rad/s (one cycle per second; \
     the paper's rates are π/150 to π/30)";

/// Checks a config's values, naming the file, key and value of the first one out of range.
pub(super) struct Checker<'a> {
    /// The config checked.
    pub(super) config: &'a Config,
}

impl Checker<'_> {
    pub(super) fn fail(
        &self,
        key: &str,
        value: impl Display,
        reason: impl Into<String>,
    ) -> ConfigError {
        ConfigError::Invalid {
            file: self.config.provenance.file_of(key).to_owned(),
            key: key.to_owned(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    pub(super) fn check(
        &self,
        ok: bool,
        key: &str,
        value: impl Display,
        reason: &str,
    ) -> Result<(), ConfigError> {
        if ok {
            Ok(())
        } else {
            Err(self.fail(key, value, reason))
        }
    }

    fn positive(&self, key: &str, x: f64, unit: &str) -> Result<(), ConfigError> {
        self.check(
            above_upto(x, 0.0, f64::MAX),
            key,
            x,
            &format!("must be finite and > 0{unit}"),
        )
    }

    fn finite(&self, key: &str, x: f64) -> Result<(), ConfigError> {
        self.check(x.is_finite(), key, x, "must be finite")
    }
}

/// The key a calibration error is about, and its value as written.
fn calibration_error_key(
    e: &crate::wire::calibration::CalibrationError,
    cal: &super::CalibrationConfig,
) -> (String, String) {
    use crate::wire::calibration::CalibrationError as E;
    match *e {
        E::Gain { channel, .. } => {
            let i = usize::from(channel.saturating_sub(1)).min(2);
            (
                format!("backend.calibration.gain_v_per_v[{i}]"),
                cal.gain_v_per_v[i].to_string(),
            )
        }
        E::Offset { channel, .. }
        | E::ZeroUnreachable { channel, .. }
        | E::ZeroOutsideWindow { channel, .. } => {
            let i = usize::from(channel.saturating_sub(1)).min(2);
            (
                format!("backend.calibration.offset_v[{i}]"),
                cal.offset_v[i].to_string(),
            )
        }
        E::Bits { bits, .. } => ("backend.calibration.dac_bits".to_owned(), bits.to_string()),
        E::DacRange { .. } | E::Window { .. } => (
            "backend.calibration.dac_min_v".to_owned(),
            cal.dac_min_v.to_string(),
        ),
    }
}

pub(super) fn validate(c: &Config) -> Result<(), ConfigError> {
    let k = Checker { config: c };
    // Table by table; the first error found is the one reported.
    k.shell()?;
    k.actuators()?;
    k.waveform()?;
    k.run_length()?;
    // [limits]: inside the hard window, containing 0 V.
    let l = &c.limits;
    Limits::new(l.min_v, l.max_v, l.slew_v_per_s).map_err(|e| c.invalid_limits(e))?;
    k.model()?;
    k.backend()?;
    k.log()?;
    k.live()?;
    k.sweep()?;
    k.second_stage()
}

impl Checker<'_> {
    /// `[shell]`, paper eq:Dmatrix: D > 0, 0 < β ≤ 1, ν² < β, α > 0.
    fn shell(&self) -> Result<(), ConfigError> {
        let s = &self.config.shell;
        self.check(
            above_upto(
                s.bending_stiffness_nm3,
                0.0,
                bounds::MAX_BENDING_STIFFNESS_NM3,
            ),
            "shell.bending_stiffness_nm3",
            s.bending_stiffness_nm3,
            "must lie in (0, 1000] N·m (physical bound; the paper's disk has 0.0183)",
        )?;
        self.check(
            above_upto(s.beta, 0.0, 1.0),
            "shell.beta",
            s.beta,
            "must lie in (0, 1]",
        )?;
        self.finite("shell.nu", s.nu)?;
        self.check(
            within(s.nu * s.nu, 0.0, s.beta) && s.nu * s.nu < s.beta,
            "shell.nu",
            s.nu,
            &format!(
                "nu² = {} must be below shell.beta = {} (paper eq:Dmatrix)",
                s.nu * s.nu,
                s.beta
            ),
        )?;
        let (alpha_lo, alpha_hi) = bounds::ALPHA_RANGE;
        self.check(
            within(s.alpha, alpha_lo, alpha_hi),
            "shell.alpha",
            s.alpha,
            "must lie in [1e-6, 1e6] (physical bound; the paper's shell has 1.08)",
        )?;
        self.check(
            above_upto(s.radius_m, 0.0, bounds::MAX_RADIUS_M),
            "shell.radius_m",
            s.radius_m,
            "must lie in (0, 10] m",
        )?;
        self.check(
            above_upto(s.thickness_m, 0.0, s.radius_m),
            "shell.thickness_m",
            s.thickness_m,
            "must be finite, > 0 and at most shell.radius_m (a thin shell)",
        )?;
        let max_kbar = bounds::MAX_CURVATURE_TIMES_RADIUS / s.radius_m;
        self.check(
            within(s.plastic_curvature_per_m.abs(), 0.0, max_kbar),
            "shell.plastic_curvature_per_m",
            s.plastic_curvature_per_m,
            &format!(
                "|k̄P| must be at most 2/shell.radius_m = {max_kbar} 1/m (|k̄P|·L ≤ 2: beyond it the \
                 uniform-curvature model of the disk does not hold; the paper's shell has 3.28)"
            ),
        )?;
        self.finite("shell.d13", s.d13)?;
        self.finite("shell.d23", s.d23)?;
        if let Err(crate::model::ModelError::NotPositiveDefinite {
            name,
            value,
            coupling,
            shear,
        }) = crate::model::Material::with_coupling(s.nu, s.beta, s.alpha, s.d13, s.d23)
        {
            let key = format!("shell.{name}");
            return Err(self.fail(
                &key,
                value,
                format!(
                    "the bending stiffness must stay positive definite: with shell.d13 = {}, \
                     shell.d23 = {}, (beta d13² - 2 nu d13 d23 + d23²)/(beta - nu²) = {coupling:.6} \
                     must be below alpha (1 - nu)/2 = {shear:.6}",
                    s.d13, s.d23
                ),
            ));
        }
        self.check(
            above_upto(s.density_kg_per_m3, 0.0, 100_000.0),
            "shell.density_kg_per_m3",
            s.density_kg_per_m3,
            "must lie in (0, 100000] kg/m³",
        )
    }

    /// `[actuators]`: the curvature the actuators alone can ask for at the amplifier's full
    /// swing stays within the model's range, |χ|·1500 V·L ≤ 2.
    fn actuators(&self) -> Result<(), ConfigError> {
        let a = &self.config.actuators;
        let max_chi =
            bounds::MAX_CURVATURE_TIMES_RADIUS / (HARD_MAX_V * self.config.shell.radius_m);
        for (key, chi) in [
            ("actuators.chi1_per_v_m", a.chi1_per_v_m),
            ("actuators.chi2_per_v_m", a.chi2_per_v_m),
        ] {
            self.check(
                within(chi.abs(), 0.0, max_chi),
                key,
                chi,
                &format!(
                    "|χ| must be at most 2/(1500 V · shell.radius_m) = {max_chi:.4e} 1/(V·m) (the \
                     actuators alone would bend the disk beyond the model's range, |k|·L > 2; the \
                     paper's MFCs have 2.46e-4 and 1.07e-4)"
                ),
            )?;
        }
        for (i, d) in a.directions_rad.iter().enumerate() {
            self.finite(&format!("actuators.directions_rad[{i}]"), *d)?;
        }
        Ok(())
    }

    /// The largest amplitude the waveform's shape allows within `[limits]`, V, and the rule
    /// an amplitude breaks above it (for `waveform.amplitude_v` and `sweep.amplitudes_v`).
    fn amplitude_rule(&self) -> (f64, String) {
        let c = self.config;
        let max_amplitude = c.shape().max_amplitude_v(c.limits.min_v, c.limits.max_v);
        let rule = match c.waveform.shape {
            WaveShape::Cardioid => "must lie in (0, 1500] V".to_owned(),
            WaveShape::Window => format!(
                "must lie in (0, limits.max_v − limits.min_v = {max_amplitude}] V for shape = \"window\""
            ),
        };
        (max_amplitude, rule)
    }

    /// `[waveform]`: amplitude, rate, phase, length (cycles or duration) and ramps.
    fn waveform(&self) -> Result<(), ConfigError> {
        let w = &self.config.waveform;
        let (max_amplitude, amplitude_rule) = self.amplitude_rule();
        self.check(
            above_upto(w.amplitude_v, 0.0, max_amplitude),
            "waveform.amplitude_v",
            w.amplitude_v,
            &amplitude_rule,
        )?;
        self.check(
            above_upto(w.rate_rad_per_s, 0.0, bounds::MAX_RATE_RAD_PER_S),
            "waveform.rate_rad_per_s",
            w.rate_rad_per_s,
            RATE_RULE,
        )?;
        self.check(
            within(w.phase0_rad.abs(), 0.0, bounds::MAX_PHASE0_RAD),
            "waveform.phase0_rad",
            w.phase0_rad,
            "must be finite with |phase0| ≤ 1e4 rad",
        )?;
        if let (Some(_), Some(d)) = (w.cycles, w.duration_s) {
            return Err(self.fail(
                "waveform.duration_s",
                d,
                "give waveform.cycles or waveform.duration_s, not both",
            ));
        }
        if let Some(n) = w.cycles {
            self.positive("waveform.cycles", n, "")?;
        }
        if let Some(d) = w.duration_s {
            self.positive("waveform.duration_s", d, " s")?;
        }
        self.check(
            within(w.ramp_in_s, 0.0, f64::MAX),
            "waveform.ramp_in_s",
            w.ramp_in_s,
            "must be finite and ≥ 0 s",
        )?;
        self.check(
            within(w.ramp_out_s, 0.0, f64::MAX),
            "waveform.ramp_out_s",
            w.ramp_out_s,
            "must be finite and ≥ 0 s",
        )
    }

    /// `[loop]`: the rate, and the run's length in ticks at that rate.
    fn run_length(&self) -> Result<(), ConfigError> {
        let c = self.config;
        let w = &c.waveform;
        let rate = c.r#loop.rate_hz;
        self.check(
            (1..=100_000).contains(&rate),
            "loop.rate_hz",
            rate,
            "must lie in [1, 100000] Hz",
        )?;
        let ticks = c.duration_s() * f64::from(rate);
        let length_key = if w.duration_s.is_some() {
            "waveform.duration_s"
        } else {
            "waveform.cycles"
        };
        self.check(
            within(ticks, 0.0, MAX_TICKS),
            length_key,
            w.duration_s.or(w.cycles).unwrap_or(1.0),
            &format!(
                "the run would last {} s = {ticks} ticks, more than 2^53 ticks",
                c.duration_s()
            ),
        )
    }

    /// `[model]`.
    fn model(&self) -> Result<(), ConfigError> {
        self.check(
            above_upto(self.config.model.damping_ratio, 0.0, 100.0),
            "model.damping_ratio",
            self.config.model.damping_ratio,
            "must lie in (0, 100]",
        )
    }

    fn node_id(&self, key: &str, id: u8) -> Result<(), ConfigError> {
        self.check((1..=127).contains(&id), key, id, "must lie in 1..=127")
    }

    fn heartbeat_ms(&self, key: &str, ms: u32) -> Result<(), ConfigError> {
        self.check(
            (1..=65_535).contains(&ms),
            key,
            ms,
            "must lie in [1, 65535] ms",
        )
    }

    fn bitrate(&self, key: &str, bits_per_s: u32) -> Result<(), ConfigError> {
        self.check(
            CAN_BITRATES.contains(&bits_per_s),
            key,
            bits_per_s,
            "must be one of 10000, 20000, 50000, 100000, 125000, 250000, 500000, 800000, 1000000 bit/s",
        )
    }

    fn baud(&self, key: &str, baud: u32) -> Result<(), ConfigError> {
        self.check(
            (300..=4_000_000).contains(&baud),
            key,
            baud,
            "must lie in [300, 4000000] baud",
        )
    }

    /// `[backend]` and its device tables; a hardware kind needs `[backend.calibration]`.
    fn backend(&self) -> Result<(), ConfigError> {
        let b = &self.config.backend;
        self.check(
            b.max_recoveries <= MAX_RECOVERIES_LIMIT,
            "backend.max_recoveries",
            b.max_recoveries,
            &format!("must lie in 0..={MAX_RECOVERIES_LIMIT}"),
        )?;
        if let Some(can) = &b.can {
            self.check(
                !can.interface.is_empty(),
                "backend.can.interface",
                format!("{:?}", can.interface),
                "must not be empty",
            )?;
            self.node_id("backend.can.node_id", can.node_id)?;
            self.heartbeat_ms("backend.can.heartbeat_ms", can.heartbeat_ms)?;
            self.bitrate("backend.can.bitrate", can.bitrate)?;
        }
        if let Some(sl) = &b.slcan {
            self.baud("backend.slcan.baud", sl.baud)?;
            self.bitrate("backend.slcan.bitrate", sl.bitrate)?;
            self.node_id("backend.slcan.node_id", sl.node_id)?;
            self.heartbeat_ms("backend.slcan.heartbeat_ms", sl.heartbeat_ms)?;
        }
        if let Some(se) = &b.serial {
            self.baud("backend.serial.baud", se.baud)?;
            self.heartbeat_ms("backend.serial.heartbeat_ms", se.heartbeat_ms)?;
        }
        if let Some(cal) = &b.calibration {
            self.calibration(cal)
        } else if b.kind != BackendKind::Sim {
            Err(self.fail(
                "backend.kind",
                format!("{:?}", b.kind.as_str()),
                "a hardware backend needs [backend.calibration] (gain and offset from the \
                 amplifier's manual, DAC range and bits)",
            ))
        } else {
            Ok(())
        }
    }

    /// `[backend.calibration]`, its own ranges and then against the window (`[limits]` was
    /// checked before).
    fn calibration(&self, cal: &super::CalibrationConfig) -> Result<(), ConfigError> {
        for (i, g) in cal.gain_v_per_v.iter().enumerate() {
            self.check(
                g.is_finite() && *g != 0.0,
                &format!("backend.calibration.gain_v_per_v[{i}]"),
                g,
                "must be finite and non-zero V/V",
            )?;
        }
        for (i, o) in cal.offset_v.iter().enumerate() {
            self.finite(&format!("backend.calibration.offset_v[{i}]"), *o)?;
        }
        self.check(
            (1..=24).contains(&cal.dac_bits),
            "backend.calibration.dac_bits",
            cal.dac_bits,
            "must lie in 1..=24",
        )?;
        self.finite("backend.calibration.dac_min_v", cal.dac_min_v)?;
        self.check(
            cal.dac_max_v.is_finite() && cal.dac_max_v > cal.dac_min_v,
            "backend.calibration.dac_max_v",
            cal.dac_max_v,
            "must be finite and above backend.calibration.dac_min_v",
        )?;
        if let Some(Err(e)) = self.config.windowed_calibration() {
            let (key, value) = calibration_error_key(&e, cal);
            return Err(self.fail(&key, value, e.to_string()));
        }
        Ok(())
    }

    /// `[log]`.
    fn log(&self) -> Result<(), ConfigError> {
        let c = self.config;
        self.check(
            !c.log.path.is_empty(),
            "log.path",
            format!("{:?}", c.log.path),
            "must not be empty",
        )?;
        self.check(
            within(c.log.scene_hz, 0.0, f64::from(c.r#loop.rate_hz)),
            "log.scene_hz",
            c.log.scene_hz,
            "must lie in [0, loop.rate_hz] Hz",
        )
    }

    /// `[live]`.
    fn live(&self) -> Result<(), ConfigError> {
        let live = &self.config.live;
        if let Err(e) = super::live::parse_bind(&live.bind) {
            return Err(self.fail(
                "live.bind",
                format!("{:?}", live.bind),
                match e {
                    super::live::BindError::BadAddress { reason, .. } => reason,
                    other => other.to_string(),
                },
            ));
        }
        self.check(
            above_upto(live.hz, 0.0, crate::log::live::MAX_HZ),
            "live.hz",
            live.hz,
            "must lie in (0, 1000] Hz",
        )
    }

    /// `[sweep]`, if any: rates and amplitudes under the waveform's rules.
    fn sweep(&self) -> Result<(), ConfigError> {
        let Some(sw) = &self.config.sweep else {
            return Ok(());
        };
        self.check(
            !sw.rates_rad_per_s.is_empty(),
            "sweep.rates_rad_per_s",
            "[]",
            "must not be empty",
        )?;
        for (i, r) in sw.rates_rad_per_s.iter().enumerate() {
            self.check(
                above_upto(*r, 0.0, bounds::MAX_RATE_RAD_PER_S),
                &format!("sweep.rates_rad_per_s[{i}]"),
                r,
                RATE_RULE,
            )?;
        }
        self.check(
            !sw.amplitudes_v.is_empty(),
            "sweep.amplitudes_v",
            "[]",
            "must not be empty",
        )?;
        let (max_amplitude, amplitude_rule) = self.amplitude_rule();
        for (i, v) in sw.amplitudes_v.iter().enumerate() {
            self.check(
                above_upto(*v, 0.0, max_amplitude),
                &format!("sweep.amplitudes_v[{i}]"),
                v,
                &amplitude_rule,
            )?;
        }
        self.positive("sweep.cycles", sw.cycles, "")
    }
}
