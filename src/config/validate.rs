//! Range and consistency checks, all written as containment so that NaN fails.

use std::fmt::Display;

use super::{BackendKind, CAN_BITRATES, Config, ConfigError, MAX_RECOVERIES_LIMIT};
use crate::actuation::{HARD_MAX_V, Limits};

/// `x` is finite and in `[lo, hi]`.
fn within(x: f64, lo: f64, hi: f64) -> bool {
    x.is_finite() && lo <= x && x <= hi
}

/// `x` is finite and in `(lo, hi]`.
fn above_upto(x: f64, lo: f64, hi: f64) -> bool {
    x.is_finite() && lo < x && x <= hi
}

/// Largest tick count whose `u64 → f64` conversion is exact.
const MAX_TICKS: f64 = 9_007_199_254_740_992.0; // 2^53

struct Checker<'a> {
    config: &'a Config,
}

impl Checker<'_> {
    fn fail(&self, key: &str, value: impl Display, reason: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            file: self.config.provenance.file_of(key).to_owned(),
            key: key.to_owned(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn check(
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

pub(super) fn validate(c: &Config) -> Result<(), ConfigError> {
    let k = Checker { config: c };

    // [shell], paper eq:Dmatrix: D > 0, 0 < β ≤ 1, ν² < β, α > 0.
    let s = &c.shell;
    k.positive(
        "shell.bending_stiffness_nm3",
        s.bending_stiffness_nm3,
        " N·m",
    )?;
    k.check(
        above_upto(s.beta, 0.0, 1.0),
        "shell.beta",
        s.beta,
        "must lie in (0, 1]",
    )?;
    k.finite("shell.nu", s.nu)?;
    k.check(
        within(s.nu * s.nu, 0.0, s.beta) && s.nu * s.nu < s.beta,
        "shell.nu",
        s.nu,
        &format!(
            "nu² = {} must be below shell.beta = {} (paper eq:Dmatrix)",
            s.nu * s.nu,
            s.beta
        ),
    )?;
    k.positive("shell.alpha", s.alpha, "")?;
    k.positive("shell.radius_m", s.radius_m, " m")?;
    k.positive("shell.thickness_m", s.thickness_m, " m")?;
    k.finite("shell.plastic_curvature_per_m", s.plastic_curvature_per_m)?;

    // [actuators]
    let a = &c.actuators;
    k.finite("actuators.chi1_per_v_m", a.chi1_per_v_m)?;
    k.finite("actuators.chi2_per_v_m", a.chi2_per_v_m)?;
    for (i, d) in a.directions_rad.iter().enumerate() {
        k.finite(&format!("actuators.directions_rad[{i}]"), *d)?;
    }

    // [waveform]
    let w = &c.waveform;
    k.check(
        above_upto(w.amplitude_v, 0.0, HARD_MAX_V),
        "waveform.amplitude_v",
        w.amplitude_v,
        "must lie in (0, 1500] V",
    )?;
    k.positive("waveform.rate_rad_per_s", w.rate_rad_per_s, " rad/s")?;
    k.finite("waveform.phase0_rad", w.phase0_rad)?;
    if let (Some(_), Some(d)) = (w.cycles, w.duration_s) {
        return Err(k.fail(
            "waveform.duration_s",
            d,
            "give waveform.cycles or waveform.duration_s, not both",
        ));
    }
    if let Some(n) = w.cycles {
        k.positive("waveform.cycles", n, "")?;
    }
    if let Some(d) = w.duration_s {
        k.positive("waveform.duration_s", d, " s")?;
    }
    k.check(
        within(w.ramp_in_s, 0.0, f64::MAX),
        "waveform.ramp_in_s",
        w.ramp_in_s,
        "must be finite and ≥ 0 s",
    )?;
    k.check(
        within(w.ramp_out_s, 0.0, f64::MAX),
        "waveform.ramp_out_s",
        w.ramp_out_s,
        "must be finite and ≥ 0 s",
    )?;

    // [loop]
    let rate = c.r#loop.rate_hz;
    k.check(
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
    k.check(
        within(ticks, 0.0, MAX_TICKS),
        length_key,
        w.duration_s.or(w.cycles).unwrap_or(1.0),
        &format!(
            "the run would last {} s = {ticks} ticks, more than 2^53 ticks",
            c.duration_s()
        ),
    )?;

    // [limits]: inside the hard window, containing 0 V.
    let l = &c.limits;
    Limits::new(l.min_v, l.max_v, l.slew_v_per_s).map_err(|e| c.invalid_limits(e))?;

    // [model]
    k.check(
        above_upto(c.model.damping_ratio, 0.0, 100.0),
        "model.damping_ratio",
        c.model.damping_ratio,
        "must lie in (0, 100]",
    )?;

    // [backend]
    let b = &c.backend;
    let node = |key: &str, id: u8| k.check((1..=127).contains(&id), key, id, "must lie in 1..=127");
    let heartbeat = |key: &str, ms: u32| {
        k.check(
            (1..=65_535).contains(&ms),
            key,
            ms,
            "must lie in [1, 65535] ms",
        )
    };
    let bitrate = |key: &str, r: u32| {
        k.check(
            CAN_BITRATES.contains(&r),
            key,
            r,
            "must be one of 10000, 20000, 50000, 100000, 125000, 250000, 500000, 800000, 1000000 bit/s",
        )
    };
    let baud = |key: &str, r: u32| {
        k.check(
            (300..=4_000_000).contains(&r),
            key,
            r,
            "must lie in [300, 4000000] baud",
        )
    };
    k.check(
        b.max_recoveries <= MAX_RECOVERIES_LIMIT,
        "backend.max_recoveries",
        b.max_recoveries,
        &format!("must lie in 0..={MAX_RECOVERIES_LIMIT}"),
    )?;
    if let Some(can) = &b.can {
        k.check(
            !can.interface.is_empty(),
            "backend.can.interface",
            format!("{:?}", can.interface),
            "must not be empty",
        )?;
        node("backend.can.node_id", can.node_id)?;
        heartbeat("backend.can.heartbeat_ms", can.heartbeat_ms)?;
        bitrate("backend.can.bitrate", can.bitrate)?;
    }
    if let Some(sl) = &b.slcan {
        baud("backend.slcan.baud", sl.baud)?;
        bitrate("backend.slcan.bitrate", sl.bitrate)?;
        node("backend.slcan.node_id", sl.node_id)?;
        heartbeat("backend.slcan.heartbeat_ms", sl.heartbeat_ms)?;
    }
    if let Some(se) = &b.serial {
        baud("backend.serial.baud", se.baud)?;
        heartbeat("backend.serial.heartbeat_ms", se.heartbeat_ms)?;
    }
    if let Some(cal) = &b.calibration {
        for (i, g) in cal.gain_v_per_v.iter().enumerate() {
            k.check(
                g.is_finite() && *g != 0.0,
                &format!("backend.calibration.gain_v_per_v[{i}]"),
                g,
                "must be finite and non-zero V/V",
            )?;
        }
        for (i, o) in cal.offset_v.iter().enumerate() {
            k.finite(&format!("backend.calibration.offset_v[{i}]"), *o)?;
        }
        k.check(
            (1..=24).contains(&cal.dac_bits),
            "backend.calibration.dac_bits",
            cal.dac_bits,
            "must lie in 1..=24",
        )?;
        k.finite("backend.calibration.dac_min_v", cal.dac_min_v)?;
        k.check(
            cal.dac_max_v.is_finite() && cal.dac_max_v > cal.dac_min_v,
            "backend.calibration.dac_max_v",
            cal.dac_max_v,
            "must be finite and above backend.calibration.dac_min_v",
        )?;
    } else if b.kind != BackendKind::Sim {
        return Err(k.fail(
            "backend.kind",
            format!("{:?}", b.kind.as_str()),
            "a hardware backend needs [backend.calibration] (gain and offset from the \
             amplifier's manual, DAC range and bits)",
        ));
    }

    // [log]
    k.check(
        !c.log.path.is_empty(),
        "log.path",
        format!("{:?}", c.log.path),
        "must not be empty",
    )?;
    k.check(
        within(c.log.scene_hz, 0.0, f64::from(rate)),
        "log.scene_hz",
        c.log.scene_hz,
        "must lie in [0, loop.rate_hz] Hz",
    )?;

    // [sweep]
    if let Some(sw) = &c.sweep {
        k.check(
            !sw.rates_rad_per_s.is_empty(),
            "sweep.rates_rad_per_s",
            "[]",
            "must not be empty",
        )?;
        for (i, r) in sw.rates_rad_per_s.iter().enumerate() {
            k.positive(&format!("sweep.rates_rad_per_s[{i}]"), *r, " rad/s")?;
        }
        k.check(
            !sw.amplitudes_v.is_empty(),
            "sweep.amplitudes_v",
            "[]",
            "must not be empty",
        )?;
        for (i, v) in sw.amplitudes_v.iter().enumerate() {
            k.check(
                above_upto(*v, 0.0, HARD_MAX_V),
                &format!("sweep.amplitudes_v[{i}]"),
                v,
                "must lie in (0, 1500] V",
            )?;
        }
        k.positive("sweep.cycles", sw.cycles, "")?;
    }
    Ok(())
}
