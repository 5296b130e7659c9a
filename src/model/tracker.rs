//! The quasi-static tracker: follows a stable equilibrium θ(t) as the target curvature k̄
//! changes (overdamped physics), detects folds as snap-throughs and keeps θ unwrapped.
//!
//! One step from k̄₀ to k̄₁ interpolates k̄ linearly (the voltages are linear between ticks):
//! 1. *continuation*: Newton on U' from the previous θ at k̄(s), accepted only if every
//!    iterate has U'' > 0, |U'| at least halves per iterate, and the motion stays below
//!    [`MAX_CONTINUATION_RAD`]; on failure the step s is halved;
//! 2. a failure at a sub-step smaller than [`FOLD_RESOLUTION`] of the step is a *fold*: the
//!    tracked minimum has merged with a maximum. The shell then slides downhill: it lands
//!    in the first stable equilibrium met in the downhill direction (computed exactly with
//!    [`equilibria_of`]). The snap is reported with its position in the step and its Δθ.
//!
//! In the common case a step costs one potential and two or three Newton iterations.

use std::f64::consts::TAU;

use super::cone::Cone;
use super::energy::Potential;
use super::equilibria::{Equilibria, equilibria_of, wrap_tau};

/// Largest θ motion accepted as continuation in one (sub-)step, rad: a larger motion is
/// subdivided, so a short excursion of the path into the four-root region inside one step
/// (near V̄**) is still resolved.
pub const MAX_CONTINUATION_RAD: f64 = 0.05;
/// Fold localisation: the smallest sub-step, as a fraction of one step.
pub const FOLD_RESOLUTION: f64 = 1e-9;
/// A descent that lands closer than this to where it started has found the tracked minimum
/// itself: continuation can give up a hair before the fold (within [`FOLD_RESOLUTION`] of a
/// step), where the minimum still exists ~√(FOLD_RESOLUTION·step) from its partner maximum.
/// That is continuation, not a snap-through. Real snaps are far larger (1.8 rad at 700 V for
/// the paper's shell; still 0.06 rad 0.8 V below V̄**, shrinking like √(V̄** − V̄)).
pub const MIN_SNAP_RAD: f64 = 1e-4;
/// Hard budget of continuation attempts in one [`QuasiStaticTracker::step`] (an ordinary step
/// takes one to three, a fold about a hundred): past it the step gives up, flags
/// [`StepOutcome::budget_exceeded`] and keeps the last state reached, so no input can make
/// a tick run forever.
pub const MAX_STEP_ITERATIONS: u32 = 10_000;

/// A snap-through found during a step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Snap {
    /// Position of the fold in the step, in [0, 1] (0: at the previous k̄, 1: at the new).
    pub fraction: f64,
    /// θ (unwrapped) just before the fold.
    pub theta_before: f64,
    /// θ (unwrapped) of the minimum the descent reached.
    pub theta_after: f64,
}

impl Snap {
    /// The jump θ_after − θ_before.
    pub fn dtheta(&self) -> f64 {
        self.theta_after - self.theta_before
    }
}

/// Result of one tracker step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// θ after the step, unwrapped.
    pub theta_unwrapped: f64,
    /// The largest snap of the step, if any.
    pub snap: Option<Snap>,
    /// Number of snaps in the step (more than one only for very coarse steps).
    pub snap_count: u32,
    /// The step ran out of its iteration budget ([`MAX_STEP_ITERATIONS`]) before reaching
    /// the new target: θ is the last state reached. A fault for the caller, not a result.
    pub budget_exceeded: bool,
}

/// Follows one stable branch.
#[derive(Debug, Clone)]
pub struct QuasiStaticTracker {
    cone: Cone,
    theta: f64,
    kbar: [f64; 3],
}

/// Newton continuation from `theta0` on `pot`; None when the branch cannot be followed.
pub fn continue_branch(pot: &Potential, theta0: f64) -> Option<f64> {
    let mut th = theta0;
    let mut prev_abs = f64::INFINITY;
    for _ in 0..16 {
        let e = pot.eval_unit(th);
        if e.du == 0.0 {
            return Some(th);
        }
        if e.d2u.is_nan() || e.d2u <= 0.0 {
            return None;
        }
        let step = -e.du / e.d2u;
        if !step.is_finite() {
            return None;
        }
        if step.abs() <= 1e-13 * (1.0 + th.abs()) {
            return Some(th + step);
        }
        if e.du.abs() > 0.5 * prev_abs {
            return None;
        }
        prev_abs = e.du.abs();
        th += step;
        if (th - theta0).abs() > MAX_CONTINUATION_RAD {
            return None;
        }
    }
    None
}

/// Where an overdamped shell starting at `theta_from` (unwrapped) comes to rest on `pot`:
/// the first stable equilibrium in the downhill direction. Returns `theta_from` when U is
/// constant.
pub fn descend(cone: &Cone, pot: &Potential, theta_from: f64) -> f64 {
    let eqs = equilibria_of(cone, pot);
    let Equilibria::Isolated(roots) = eqs else {
        return theta_from;
    };
    let du = pot.du_unit(theta_from);
    let dir = if du > 0.0 { -1.0 } else { 1.0 };
    let start = wrap_tau(theta_from);
    let mut best: Option<f64> = None;
    for e in roots.as_slice().iter().filter(|e| e.stable) {
        let mut d = ((e.theta - start) * dir).rem_euclid(TAU);
        if d == 0.0 && du != 0.0 {
            d = TAU;
        }
        if best.is_none_or(|b| d < b) {
            best = Some(d);
        }
    }
    match best {
        Some(d) => theta_from + dir * d,
        None => theta_from,
    }
}

impl QuasiStaticTracker {
    /// Starts at `theta_unwrapped` for target `kbar_voigt` (polished onto the nearest minimum).
    pub fn new(cone: Cone, kbar_voigt: [f64; 3], theta_unwrapped: f64) -> Self {
        let pot = Potential::from_voigt(&cone, kbar_voigt);
        let theta = continue_branch(&pot, theta_unwrapped)
            .unwrap_or_else(|| descend(&cone, &pot, theta_unwrapped));
        Self {
            cone,
            theta,
            kbar: kbar_voigt,
        }
    }

    /// Starts in the global minimum of `kbar_voigt` (θ = 0 when U is constant).
    pub fn at_global_minimum(cone: Cone, kbar_voigt: [f64; 3]) -> Self {
        let pot = Potential::from_voigt(&cone, kbar_voigt);
        let theta = equilibria_of(&cone, &pot)
            .global_minimum()
            .map(|e| e.theta)
            .unwrap_or(0.0);
        Self {
            cone,
            theta,
            kbar: kbar_voigt,
        }
    }

    /// Current θ, unwrapped.
    pub fn theta_unwrapped(&self) -> f64 {
        self.theta
    }

    /// Current target curvature.
    pub fn kbar_voigt(&self) -> [f64; 3] {
        self.kbar
    }

    /// The cone.
    pub fn cone(&self) -> &Cone {
        &self.cone
    }

    /// Advances to the new target `kbar_voigt`.
    pub fn step(&mut self, kbar_voigt: [f64; 3]) -> StepOutcome {
        let k0 = self.kbar;
        let lerp = |s: f64| -> [f64; 3] {
            if s >= 1.0 {
                kbar_voigt
            } else {
                [0, 1, 2].map(|i| k0[i] + s * (kbar_voigt[i] - k0[i]))
            }
        };
        let mut done = 0.0f64;
        let mut ds = 1.0f64;
        let mut first: Option<Snap> = None;
        let mut count = 0u32;
        let mut theta = self.theta;
        let mut iterations = 0u32;
        while done < 1.0 {
            iterations += 1;
            if iterations > MAX_STEP_ITERATIONS {
                // Keep the state actually reached, on the target it corresponds to.
                self.theta = theta;
                self.kbar = lerp(done);
                return StepOutcome {
                    theta_unwrapped: theta,
                    snap: first,
                    snap_count: count,
                    budget_exceeded: true,
                };
            }
            let s = (done + ds).min(1.0);
            let pot = Potential::from_voigt(&self.cone, lerp(s));
            if let Some(th) = continue_branch(&pot, theta) {
                theta = th;
                done = s;
                ds *= 2.0;
                continue;
            }
            if ds > FOLD_RESOLUTION {
                ds *= 0.5;
                continue;
            }
            // Fold between `done` and `s`: slide downhill at `s`.
            let landed = descend(&self.cone, &pot, theta);
            if (landed - theta).abs() >= MIN_SNAP_RAD {
                let snap = Snap {
                    fraction: done,
                    theta_before: theta,
                    theta_after: landed,
                };
                count += 1;
                if first.is_none_or(|f| snap.dtheta().abs() > f.dtheta().abs()) {
                    first = Some(snap);
                }
            }
            theta = landed;
            done = s;
            ds = 1.0;
        }
        self.theta = theta;
        self.kbar = kbar_voigt;
        StepOutcome {
            theta_unwrapped: theta,
            snap: first,
            snap_count: count,
            budget_exceeded: false,
        }
    }
}
