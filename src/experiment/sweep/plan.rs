//! Planning a sweep: its points (rate × amplitude × fidelity), their names, and the config
//! of each run.

use std::f64::consts::PI;

use crate::actuation::seconds_to_ticks;
use crate::config::{Config, ConfigError, Fidelity};

/// One point of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// File stem of the run (`qs_pi-30_1500V`).
    pub name: String,
    /// ω, rad/s.
    pub rate_rad_per_s: f64,
    /// V̄, volts.
    pub amplitude_v: f64,
    /// Model fidelity of the sim backend.
    pub fidelity: Fidelity,
}

/// `pi-30` for π/30, else the rate in rad/s with 6 significant digits (`0.0209440`).
pub fn rate_label(rate_rad_per_s: f64) -> String {
    let n = PI / rate_rad_per_s;
    let rounded = n.round();
    if rounded >= 1.0 && (n - rounded).abs() < 1e-9 * n {
        format!("pi-{}", rounded as u64)
    } else {
        format!("{rate_rad_per_s:.6e}").replace('.', "p")
    }
}

/// `π/30 rad/s` for the report, or the number.
pub fn rate_text(rate_rad_per_s: f64) -> String {
    let label = rate_label(rate_rad_per_s);
    match label.strip_prefix("pi-") {
        Some(n) => format!("π/{n} rad/s"),
        None => format!("{rate_rad_per_s:.6} rad/s"),
    }
}

fn fidelity_tag(f: Fidelity) -> &'static str {
    match f {
        Fidelity::QuasiStatic => "qs",
        Fidelity::Dynamic => "dyn",
        Fidelity::Analysis => "an",
    }
}

/// The config's name for a fidelity.
pub fn fidelity_name(f: Fidelity) -> &'static str {
    match f {
        Fidelity::QuasiStatic => "quasi_static",
        Fidelity::Dynamic => "dynamic",
        Fidelity::Analysis => "analysis",
    }
}

impl SweepPoint {
    /// The point (ω, V̄) at `fidelity`, named after them.
    pub fn new(rate_rad_per_s: f64, amplitude_v: f64, fidelity: Fidelity) -> Self {
        let amp = if amplitude_v.fract() == 0.0 {
            format!("{amplitude_v:.0}V")
        } else {
            format!("{amplitude_v}V").replace('.', "p")
        };
        Self {
            name: format!(
                "{}_{}_{amp}",
                fidelity_tag(fidelity),
                rate_label(rate_rad_per_s)
            ),
            rate_rad_per_s,
            amplitude_v,
            fidelity,
        }
    }
}

/// The sweep's points: every rate × amplitude at the config's fidelity (the `analysis`
/// fidelity runs the quasi-static tracker), longest runs first (load balance).
pub fn plan(cfg: &Config) -> Vec<SweepPoint> {
    let Some(sw) = &cfg.sweep else {
        return Vec::new();
    };
    let fidelity = match cfg.model.fidelity {
        Fidelity::Dynamic => Fidelity::Dynamic,
        _ => Fidelity::QuasiStatic,
    };
    let mut rates = sw.rates_rad_per_s.clone();
    rates.sort_by(f64::total_cmp);
    let mut points = Vec::new();
    for &r in &rates {
        for &a in &sw.amplitudes_v {
            points.push(SweepPoint::new(r, a, fidelity));
        }
    }
    points
}

/// The config of one run: `[waveform]` at the point (rate, amplitude, the sweep's cycles,
/// phase aligned so the plateau starts at `t0`), the point's fidelity, no `[sweep]`;
/// validated again.
pub fn point_config(base: &Config, point: &SweepPoint) -> Result<Config, ConfigError> {
    let mut c = base.clone();
    let cycles = base.sweep.as_ref().map_or(1.0, |s| s.cycles);
    c.waveform.rate_rad_per_s = point.rate_rad_per_s;
    c.waveform.amplitude_v = point.amplitude_v;
    c.waveform.cycles = Some(cycles);
    c.waveform.duration_s = None;
    let ramp_in_ticks = seconds_to_ticks(base.waveform.ramp_in_s, base.tick_rate_hz());
    c.waveform.phase0_rad = base.waveform.phase0_rad
        - point.rate_rad_per_s * (ramp_in_ticks as f64 / base.tick_rate_hz());
    c.model.fidelity = point.fidelity;
    c.sweep = None;
    c.validate()?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_labels() {
        assert_eq!(rate_label(PI / 30.0), "pi-30");
        assert_eq!(rate_text(PI / 150.0), "π/150 rad/s");
        assert_eq!(rate_label(0.3), "3p000000e-1");
        assert_eq!(
            SweepPoint::new(PI / 5.0, 1500.0, Fidelity::QuasiStatic).name,
            "qs_pi-5_1500V"
        );
        assert_eq!(
            SweepPoint::new(PI / 10.0, 812.5, Fidelity::Dynamic).name,
            "dyn_pi-10_812p5V"
        );
        assert_eq!(fidelity_name(Fidelity::QuasiStatic), "quasi_static");
    }
}
