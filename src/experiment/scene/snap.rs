//! The snap-through scene: the dynamic fidelity through the first fold (see [`super`]).

use std::collections::VecDeque;
use std::f64::consts::TAU;

use serde::Serialize;

use crate::model::dynamic::DynamicShell;
use crate::model::threshold::{CardioidActuation, ThresholdOptions, thresholds};

use super::{SceneError, SceneOutput, SceneSetup, series};
use crate::experiment::svg::Panel;
/// Options of [`snap_through`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnapThroughOptions {
    /// Threshold search (V̄*, V̄**).
    pub thresholds: ThresholdOptions,
    /// Window before the fold, s.
    pub before_s: f64,
    /// Window after the fold, s.
    pub after_s: f64,
    /// Settling band, as a fraction of |Δθ| of the jump.
    pub settle_fraction: f64,
    /// The band must hold this long to count as settled, s.
    pub settle_hold_s: f64,
    /// Give up settling after this long past the fold, s.
    pub max_after_s: f64,
}

impl Default for SnapThroughOptions {
    fn default() -> Self {
        Self {
            thresholds: ThresholdOptions {
                steps_per_cycle: 1 << 13,
                tolerance_v: 1e-3,
                ..ThresholdOptions::default()
            },
            before_s: 1.0,
            after_s: 3.0,
            settle_fraction: 0.01,
            settle_hold_s: 1.0,
            max_after_s: 60.0,
        }
    }
}

/// Summary of the snap-through scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SnapThroughSummary {
    /// `snap-through`.
    pub scene: &'static str,
    /// V̄* (tracking), V.
    pub v_star_v: f64,
    /// V̄** (root count), V.
    pub v_double_star_v: f64,
    /// The amplitude used, (V̄* + V̄**)/2, V.
    pub amplitude_v: f64,
    /// ω, rad/s.
    pub rate_rad_per_s: f64,
    /// Loop rate, Hz.
    pub loop_rate_hz: f64,
    /// Modal damping ratio ζ.
    pub damping_ratio: f64,
    /// Time of the first fold from the start of the cycle, s.
    pub fold_time_s: f64,
    /// Phase of the fold, rad.
    pub fold_phase_rad: f64,
    /// Quasi-static jump Δθ at the fold, rad.
    pub jump_rad: f64,
    /// From the fold until |θ − θ_qs| < settle_fraction·|Δθ| for good (held settle_hold_s);
    /// None if not settled within max_after_s.
    pub duration_s: Option<f64>,
    /// From the fold until |θ − θ_qs| first falls below the band (first arrival), s.
    pub first_arrival_s: Option<f64>,
    /// Largest |θ − θ_qs| after the first arrival (overshoot), rad.
    pub overshoot_rad: f64,
    /// The settling band, fraction of |Δθ|.
    pub settle_fraction: f64,
}

/// The first snap-through resolved in time.
#[derive(Debug, Clone, PartialEq)]
pub struct SnapThrough {
    /// τ − τ_fold, s.
    pub tau_s: Vec<f64>,
    /// θ (unwrapped, dynamic), rad.
    pub theta_rad: Vec<f64>,
    /// θ of the quasi-static branch, rad.
    pub theta_qs_rad: Vec<f64>,
    /// θ̇, rad/s.
    pub theta_dot_rad_per_s: Vec<f64>,
    /// Summary.
    pub summary: SnapThroughSummary,
}

/// The `dynamic` fidelity at V̄ = (V̄* + V̄**)/2 up to and through the first fold.
pub fn snap_through(
    setup: &SceneSetup,
    opts: &SnapThroughOptions,
) -> Result<SnapThrough, SceneError> {
    for (name, value) in [
        ("waveform.rate_rad_per_s", setup.rate_rad_per_s),
        ("loop.rate_hz", setup.loop_rate_hz),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(SceneError::InvalidOption {
                name,
                value,
                reason: "must be > 0",
            });
        }
    }
    // ζ = 0 is allowed here (the library): an undamped snap never settles, which the summary
    // reports as duration None; the config still asks for ζ > 0.
    if !(setup.damping_ratio.is_finite() && setup.damping_ratio >= 0.0) {
        return Err(SceneError::InvalidOption {
            name: "model.damping_ratio",
            value: setup.damping_ratio,
            reason: "must be >= 0",
        });
    }
    let th = thresholds(&setup.shell, &setup.actuators, &opts.thresholds);
    let v_star = th.v_star.ok_or(SceneError::NoThreshold("V*"))?;
    let v_double_star = th.v_double_star.ok_or(SceneError::NoThreshold("V**"))?;
    let v = 0.5 * (v_star + v_double_star);
    let act = CardioidActuation::new(&setup.shell, &setup.actuators);
    let dt = 1.0 / setup.loop_rate_hz;
    let omega_dt = setup.rate_rad_per_s * dt;
    let cycle_ticks = (TAU / omega_dt).ceil() as u64;
    let before_ticks = (opts.before_s / dt).round() as usize;
    let mut shell = DynamicShell::new(setup.shell, act.kbar(v, 0.0), setup.damping_ratio);
    // (τ, θ, θ_qs, θ̇) of the last `before_s`.
    let mut history: VecDeque<[f64; 4]> = VecDeque::with_capacity(before_ticks + 2);
    let (th0, om0) = shell.state();
    history.push_back([0.0, th0, shell.quasi_static_theta(), om0]);
    let mut fold = None;
    let mut n: u64 = 0;
    while n < cycle_ticks {
        n += 1;
        let tau = n as f64 * dt;
        let step = shell.step(act.kbar(v, omega_dt * n as f64), dt);
        if history.len() > before_ticks {
            history.pop_front();
        }
        history.push_back([
            tau,
            step.theta_unwrapped,
            shell.quasi_static_theta(),
            step.theta_dot,
        ]);
        if let Some(snap) = step.fold {
            fold = Some((((n - 1) as f64 + snap.fraction) * dt, snap.dtheta()));
            break;
        }
    }
    let Some((fold_tau, jump)) = fold else {
        return Err(SceneError::NoFold { amplitude_v: v });
    };
    let band = opts.settle_fraction * jump.abs();
    let mut rows: Vec<[f64; 4]> = history.into_iter().collect();
    let mut first_arrival = None;
    let mut last_outside = fold_tau;
    let mut overshoot: f64 = 0.0;
    loop {
        n += 1;
        let tau = n as f64 * dt;
        let step = shell.step(act.kbar(v, omega_dt * n as f64), dt);
        let qs = shell.quasi_static_theta();
        let err = (step.theta_unwrapped - qs).abs();
        if tau - fold_tau <= opts.after_s {
            rows.push([tau, step.theta_unwrapped, qs, step.theta_dot]);
        }
        if err >= band {
            last_outside = tau;
            if first_arrival.is_some() {
                overshoot = overshoot.max(err);
            }
        } else if first_arrival.is_none() {
            first_arrival = Some(tau - fold_tau);
        }
        let settled = first_arrival.is_some() && tau - last_outside >= opts.settle_hold_s;
        if (settled && tau - fold_tau >= opts.after_s) || tau - fold_tau >= opts.max_after_s {
            break;
        }
    }
    let duration = (tau_settled(last_outside, fold_tau, n as f64 * dt, opts))
        .filter(|_| first_arrival.is_some());
    let summary = SnapThroughSummary {
        scene: "snap-through",
        v_star_v: v_star,
        v_double_star_v: v_double_star,
        amplitude_v: v,
        rate_rad_per_s: setup.rate_rad_per_s,
        loop_rate_hz: setup.loop_rate_hz,
        damping_ratio: setup.damping_ratio,
        fold_time_s: fold_tau,
        fold_phase_rad: setup.rate_rad_per_s * fold_tau,
        jump_rad: jump,
        duration_s: duration,
        first_arrival_s: first_arrival,
        overshoot_rad: overshoot,
        settle_fraction: opts.settle_fraction,
    };
    Ok(SnapThrough {
        tau_s: rows.iter().map(|r| r[0] - fold_tau).collect(),
        theta_rad: rows.iter().map(|r| r[1]).collect(),
        theta_qs_rad: rows.iter().map(|r| r[2]).collect(),
        theta_dot_rad_per_s: rows.iter().map(|r| r[3]).collect(),
        summary,
    })
}

/// The settling time (from the fold to the last sample outside the band), if the band held
/// for `settle_hold_s` before the run ended.
fn tau_settled(
    last_outside: f64,
    fold_tau: f64,
    end_tau: f64,
    opts: &SnapThroughOptions,
) -> Option<f64> {
    (end_tau - last_outside >= opts.settle_hold_s).then_some(last_outside - fold_tau)
}

impl SceneOutput for SnapThrough {
    fn name(&self) -> &'static str {
        "snap-through"
    }
    fn columns(&self) -> &'static [&'static str] {
        &["tau_s", "theta_rad", "theta_qs_rad", "theta_dot_rad_per_s"]
    }
    fn rows(&self) -> Vec<Vec<f64>> {
        (0..self.tau_s.len())
            .map(|i| {
                vec![
                    self.tau_s[i],
                    self.theta_rad[i],
                    self.theta_qs_rad[i],
                    self.theta_dot_rad_per_s[i],
                ]
            })
            .collect()
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::to_value(&self.summary).expect("serialisable")
    }
    fn panels(&self) -> Vec<Panel> {
        let s = &self.summary;
        let dur = s
            .duration_s
            .map(|d| format!("{d:.3} s"))
            .unwrap_or_else(|| "not settled".into());
        vec![Panel {
            title: format!(
                "Snap-through at {:.1} V (dynamic, zeta = {}): jump {:.3} rad, duration {dur}",
                s.amplitude_v, s.damping_ratio, s.jump_rad
            ),
            x_label: "time from the fold [s]".into(),
            y_label: "theta [rad]".into(),
            series: vec![
                series("theta (dynamic)", &self.tau_s, &self.theta_rad),
                series("theta (quasi-static)", &self.tau_s, &self.theta_qs_rad),
            ],
        }]
    }
}
