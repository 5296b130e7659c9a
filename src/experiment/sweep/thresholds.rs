//! The thresholds V̄* and V̄** by simulation: bisection on the amplitude, each probe a full
//! virtual-time run.

use std::f64::consts::PI;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::backend::factory::HardwareOptions;
use crate::config::{Config, Fidelity};
use crate::runtime::control_loop::{LoopExit, StopSignal};

use super::probe::{ClockKind, build_backend, drive};
use super::{SweepError, SweepPoint, point_config};

/// One threshold probe: amplitude, rotation over the plateau, snaps in the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProbeRun {
    /// V̄, volts.
    pub amplitude_v: f64,
    /// θ(end of plateau) − θ(start), rad.
    pub total_rotation_rad: f64,
    /// Snap events in the run (ramps included).
    pub snaps: u64,
    /// Snap events during the plateau.
    pub snaps_plateau: u64,
}

impl ProbeRun {
    /// The branch from t = 0 completed the precession.
    pub fn precesses(&self) -> bool {
        self.total_rotation_rad.abs() > PI
    }
}

/// The thresholds located by simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimThresholds {
    /// V̄* by simulation (None: not found up to the shape's largest amplitude), volts.
    pub v_star: Option<f64>,
    /// V̄** by simulation, volts.
    pub v_double_star: Option<f64>,
    /// Bisection tolerance, volts.
    pub tolerance_v: f64,
    /// Rate of the probes, rad/s.
    pub probe_rate_rad_per_s: f64,
    /// Loop rate of the probes, Hz.
    pub probe_loop_rate_hz: u32,
    /// Every probe run.
    pub probes: Vec<ProbeRun>,
    /// Ticks run by all probes.
    pub probe_ticks: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Probe config JSON at amplitude 1500 V (a rerun with another config recomputes).
    pub config_json: String,
}

fn probe(cfg: &Config, amplitude_v: f64, stop: &StopSignal) -> Result<(ProbeRun, u64), SweepError> {
    let point = SweepPoint::new(
        cfg.waveform.rate_rad_per_s,
        amplitude_v,
        Fidelity::QuasiStatic,
    );
    let mut c = cfg.clone();
    c.waveform.amplitude_v = point.amplitude_v;
    c.validate()?;
    let backend = build_backend(&c, &HardwareOptions::default())?;
    let d = drive(&c, backend, ClockKind::Virtual, None, stop, false, None)?;
    if !matches!(d.exit, LoopExit::Completed) {
        return Err(SweepError::Interrupted { done: 0, total: 0 });
    }
    Ok((
        ProbeRun {
            amplitude_v,
            total_rotation_rad: d.total_rotation_rad,
            snaps: d.snaps.len() as u64,
            snaps_plateau: d.snaps.iter().filter(|s| s.plateau).count() as u64,
        },
        d.ticks,
    ))
}

/// The largest amplitude the config's shape allows: [`THRESHOLD_MAX_V`](super::THRESHOLD_MAX_V)
/// for the cardioid, `limits.max_v − limits.min_v` for the window.
fn max_amplitude_v(cfg: &Config) -> f64 {
    cfg.shape()
        .max_amplitude_v(cfg.limits.min_v, cfg.limits.max_v)
}

/// The probes' rate (the sweep's fastest) and their config at the shape's largest
/// amplitude (quasi-static, phase aligned as a sweep point).
pub(super) fn probe_config(base: &Config) -> Result<(f64, Config), SweepError> {
    let rate = base
        .sweep
        .as_ref()
        .and_then(|s| s.rates_rad_per_s.iter().copied().max_by(f64::total_cmp))
        .unwrap_or(base.waveform.rate_rad_per_s);
    let point = SweepPoint::new(rate, max_amplitude_v(base), Fidelity::QuasiStatic);
    Ok((rate, point_config(base, &point)?))
}

/// Bisection on [0, max] for the smallest amplitude where `pred` holds (assumed false at 0).
fn bisect_sim(
    cfg: &Config,
    tol: f64,
    stop: &StopSignal,
    pred: impl Fn(&ProbeRun) -> bool,
) -> Result<(Option<f64>, Vec<ProbeRun>, u64), SweepError> {
    let mut probes = Vec::new();
    let mut ticks = 0;
    let max = max_amplitude_v(cfg);
    let (top, n) = probe(cfg, max, stop)?;
    ticks += n;
    probes.push(top);
    if !pred(&top) {
        return Ok((None, probes, ticks));
    }
    let (mut lo, mut hi) = (0.0, max);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        let (p, n) = probe(cfg, mid, stop)?;
        ticks += n;
        probes.push(p);
        if pred(&p) { hi = mid } else { lo = mid }
    }
    Ok((Some(hi), probes, ticks))
}

/// Locates V̄* and V̄** by simulation (the two bisections run in parallel).
pub fn thresholds_by_simulation(
    base: &Config,
    tolerance_v: f64,
    stop: &StopSignal,
) -> Result<SimThresholds, SweepError> {
    let (rate, cfg) = probe_config(base)?;
    let started = Instant::now();
    let (star, dstar) = rayon::join(
        || bisect_sim(&cfg, tolerance_v, stop, |p| p.precesses()),
        || bisect_sim(&cfg, tolerance_v, stop, |p| p.precesses() && p.snaps == 0),
    );
    let (v_star, mut probes, t1) = star?;
    let (v_double_star, p2, t2) = dstar?;
    probes.extend(p2);
    probes.sort_by(|a, b| a.amplitude_v.total_cmp(&b.amplitude_v));
    probes.dedup_by(|a, b| a.amplitude_v == b.amplitude_v);
    Ok(SimThresholds {
        v_star,
        v_double_star,
        tolerance_v,
        probe_rate_rad_per_s: rate,
        probe_loop_rate_hz: cfg.r#loop.rate_hz,
        probes,
        probe_ticks: t1 + t2,
        wall_s: started.elapsed().as_secs_f64(),
        config_json: cfg.to_json()?,
    })
}
