//! Actuation thresholds of the cardioid law: V̄* and V̄** computed numerically from the
//! voltage law with the SPEC's definitions, beside the paper's linearised eq:thresholdUC and
//! the ρ̄*, ρ̄** of eq:rhostar.
//!
//! - **V̄\*\*** (no snap-through in a cycle ⇔ only two equilibria at every phase): the
//!   smallest V̄ with `min_t D(t; V̄) ≥ 0`, D the exact root-count discriminant of G
//!   ([`Potential::root_discriminant`]); the minimum over the phase is found by a dense scan
//!   plus golden-section refinement, V̄ by bisection. Cross-checked by tracking
//!   ([`v_double_star_tracked`]).
//! - **V̄\*** (the branch starting at t = 0 completes the precession at all): bisection on V̄
//!   of "the quasi-static tracker, started in the global minimum at t = 0 and run over one
//!   cycle, turns θ by more than π", with `steps_per_cycle` phase steps (folds are located
//!   to 1e−9 of a step by the tracker itself).

use std::f64::consts::{PI, TAU};

use super::cone::Cone;
use super::energy::Potential;
use super::params::{ActuatorParams, ShellParams};
use super::piezo::{PiezoMap, cardioid_volts};
use super::tracker::QuasiStaticTracker;

/// Options of the numerical threshold search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThresholdOptions {
    /// Phase steps per cycle for the tracked quantities.
    pub steps_per_cycle: usize,
    /// Bisection tolerance on the amplitude, V.
    pub tolerance_v: f64,
    /// Largest amplitude searched, V (the model knows no amplifier limit).
    pub max_amplitude_v: f64,
}

impl Default for ThresholdOptions {
    fn default() -> Self {
        Self {
            steps_per_cycle: 1 << 15,
            tolerance_v: 1e-6,
            max_amplitude_v: 20_000.0,
        }
    }
}

/// The thresholds, in volts (None: not found below `max_amplitude_v`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Thresholds {
    /// V̄*, numerical (tracking).
    pub v_star: Option<f64>,
    /// V̄**, numerical (root count).
    pub v_double_star: Option<f64>,
    /// eq:thresholdUC: 4(α−1)(1+ν)k̄P / (3(χ₂−χ₁)).
    pub v_double_star_linear: f64,
    /// Half of the linearised V̄** (eq:thresholdUC: V̄** ≃ 2V̄*).
    pub v_star_linear: f64,
    /// V̄** by tracking (no snap in a cycle), a cross-check of `v_double_star`.
    pub v_double_star_tracked: Option<f64>,
    /// ρ̄* of eq:rhostar for κ̄m of the plastic curvature.
    pub rho_star: f64,
    /// ρ̄** of eq:rhostar.
    pub rho_double_star: f64,
    /// Bisection tolerance, V.
    pub tolerance_v: f64,
    /// Phase steps per cycle used for tracking.
    pub steps_per_cycle: usize,
}

/// The cardioid actuation of one shell: k̄(V̄, t).
#[derive(Debug, Clone, Copy)]
pub struct CardioidActuation {
    /// Cone of the shell.
    pub cone: Cone,
    /// Piezo map.
    pub piezo: PiezoMap,
}

impl CardioidActuation {
    /// For a shell and its actuators.
    pub fn new(shell: &ShellParams, actuators: &ActuatorParams) -> Self {
        Self {
            cone: Cone::new(shell.material),
            piezo: PiezoMap::new(actuators, &shell.material, shell.plastic_curvature_per_m),
        }
    }
    /// k̄ (Voigt) at amplitude V̄ and phase t.
    pub fn kbar(&self, amplitude_v: f64, t: f64) -> [f64; 3] {
        self.piezo.kbar_voigt(cardioid_volts(amplitude_v, t))
    }
    /// Potential at amplitude V̄ and phase t.
    pub fn potential(&self, amplitude_v: f64, t: f64) -> Potential {
        Potential::from_voigt(&self.cone, self.kbar(amplitude_v, t))
    }
}

/// One tracked cycle t ∈ [0, 2π].
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedCycle {
    /// θ at t = 0 (unwrapped start).
    pub theta_start: f64,
    /// θ at t = 2π.
    pub theta_end: f64,
    /// Snaps: (phase t, Δθ).
    pub snaps: Vec<(f64, f64)>,
}

/// Tracks one cycle from the global minimum at t = 0 with `steps` phase steps.
pub fn track_cycle(act: &CardioidActuation, amplitude_v: f64, steps: usize) -> TrackedCycle {
    let steps = steps.max(1);
    let mut tr = QuasiStaticTracker::at_global_minimum(act.cone, act.kbar(amplitude_v, 0.0));
    let theta_start = tr.theta_unwrapped();
    let mut snaps = Vec::new();
    let dt = TAU / steps as f64;
    for i in 1..=steps {
        let t = TAU * i as f64 / steps as f64;
        let out = tr.step(act.kbar(amplitude_v, t));
        if let Some(s) = out.snap {
            snaps.push((t - dt + s.fraction * dt, s.dtheta()));
        }
    }
    TrackedCycle {
        theta_start,
        theta_end: tr.theta_unwrapped(),
        snaps,
    }
}

/// min over the phase of the root-count discriminant at amplitude V̄.
pub fn min_discriminant(act: &CardioidActuation, amplitude_v: f64) -> f64 {
    const M: usize = 1024;
    let d = |t: f64| act.potential(amplitude_v, t).root_discriminant();
    let mut vals = [0.0f64; M];
    for (i, v) in vals.iter_mut().enumerate() {
        *v = d(TAU * i as f64 / M as f64);
    }
    let mut best = f64::INFINITY;
    for i in 0..M {
        let (l, c, r) = (vals[(i + M - 1) % M], vals[i], vals[(i + 1) % M]);
        if c <= l && c <= r {
            // Golden-section refinement in [t_{i-1}, t_{i+1}].
            let h = TAU / M as f64;
            let (mut a, mut b) = (TAU * i as f64 / M as f64 - h, TAU * i as f64 / M as f64 + h);
            let g = 0.5 * (5f64.sqrt() - 1.0);
            let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
            let (mut f1, mut f2) = (d(x1), d(x2));
            for _ in 0..80 {
                if f1 < f2 {
                    b = x2;
                    x2 = x1;
                    f2 = f1;
                    x1 = b - g * (b - a);
                    f1 = d(x1);
                } else {
                    a = x1;
                    x1 = x2;
                    f1 = f2;
                    x2 = a + g * (b - a);
                    f2 = d(x2);
                }
            }
            best = best.min(c).min(f1).min(f2);
        }
    }
    best
}

/// Bisection for the smallest amplitude where `pred` becomes true (pred false at `lo`,
/// true at `hi`).
fn bisect(mut lo: f64, mut hi: f64, tol: f64, pred: impl Fn(f64) -> bool) -> f64 {
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if pred(mid) { hi = mid } else { lo = mid }
    }
    hi
}

/// Finds an amplitude in (0, max] where `pred` holds, by doubling from `start`.
fn find_upper(start: f64, max: f64, pred: &impl Fn(f64) -> bool) -> Option<f64> {
    let mut v = start.clamp(1e-6, max);
    loop {
        if pred(v) {
            return Some(v);
        }
        if v >= max {
            return None;
        }
        v = (2.0 * v).min(max);
    }
}

/// The linearised V̄** of eq:thresholdUC.
pub fn v_double_star_linear(shell: &ShellParams, act: &ActuatorParams) -> f64 {
    let m = shell.material;
    4.0 * (m.alpha - 1.0) * (1.0 + m.nu) * shell.plastic_curvature_per_m
        / (3.0 * (act.chi2_per_v_m - act.chi1_per_v_m))
}

/// ρ̄* and ρ̄** of eq:rhostar for κ̄m of k̄P (1, 1, 0).
pub fn rho_thresholds(shell: &ShellParams) -> (f64, f64) {
    let cone = Cone::new(shell.material);
    let kp = shell.plastic_curvature_per_m;
    let km = cone.voigt_to_kappa([kp, kp, 0.0])[0];
    let (a2, b2) = (cone.a * cone.a, cone.b * cone.b);
    (
        km * (b2 - a2) / (a2 + b2 + 2.0 * a2 * b2),
        km * (b2 - a2) / (b2 + a2 * b2),
    )
}

/// V̄** by root count (None if four roots persist up to `max`).
pub fn v_double_star(act: &CardioidActuation, opts: &ThresholdOptions, start: f64) -> Option<f64> {
    let pred = |v: f64| min_discriminant(act, v) >= 0.0;
    let hi = find_upper(start, opts.max_amplitude_v, &pred)?;
    Some(bisect(0.0, hi, opts.tolerance_v, pred))
}

/// Whether the branch from t = 0 turns θ by more than π in one cycle.
pub fn precesses(act: &CardioidActuation, amplitude_v: f64, steps: usize) -> bool {
    let c = track_cycle(act, amplitude_v, steps);
    (c.theta_end - c.theta_start).abs() > PI
}

/// V̄* by tracking.
pub fn v_star(act: &CardioidActuation, opts: &ThresholdOptions, start: f64) -> Option<f64> {
    let steps = opts.steps_per_cycle;
    let pred = |v: f64| precesses(act, v, steps);
    let hi = find_upper(start, opts.max_amplitude_v, &pred)?;
    Some(bisect(0.0, hi, opts.tolerance_v, pred))
}

/// V̄** by tracking: the smallest amplitude whose cycle precesses without any snap.
pub fn v_double_star_tracked(
    act: &CardioidActuation,
    opts: &ThresholdOptions,
    start: f64,
) -> Option<f64> {
    let steps = opts.steps_per_cycle;
    let pred = |v: f64| {
        let c = track_cycle(act, v, steps);
        c.snaps.is_empty() && (c.theta_end - c.theta_start).abs() > PI
    };
    let hi = find_upper(start, opts.max_amplitude_v, &pred)?;
    // Below V̄* there is no snap either (no precession): search above V̄*.
    let lo = v_star(act, opts, start * 0.5).unwrap_or(0.0);
    Some(bisect(lo, hi.max(lo), opts.tolerance_v, pred))
}

/// All thresholds of a shell under the cardioid law.
pub fn thresholds(
    shell: &ShellParams,
    actuators: &ActuatorParams,
    opts: &ThresholdOptions,
) -> Thresholds {
    let act = CardioidActuation::new(shell, actuators);
    let lin = v_double_star_linear(shell, actuators);
    let start = if lin.is_finite() && lin > 0.0 {
        lin
    } else {
        100.0
    };
    let (rho_star, rho_double_star) = rho_thresholds(shell);
    Thresholds {
        v_star: v_star(&act, opts, 0.5 * start),
        v_double_star: v_double_star(&act, opts, start),
        v_double_star_linear: lin,
        v_star_linear: 0.5 * lin,
        v_double_star_tracked: v_double_star_tracked(&act, opts, start),
        rho_star,
        rho_double_star,
        tolerance_v: opts.tolerance_v,
        steps_per_cycle: opts.steps_per_cycle,
    }
}
