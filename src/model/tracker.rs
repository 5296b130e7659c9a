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
use super::equilibria::{Equilibria, equilibria_of, rem_tau, wrap_tau};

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
///
/// Accepted only if every iterate has U'' > 0 and |U'| at least halves per iterate. One
/// `sin_cos` per call (the iterates' sines and cosines follow by the angle-addition formulas
/// over the small Newton steps, [`rotate_sc`], within an ulp or two) and one division per
/// iterate ([`Potential::newton_unit_sc`]).
pub fn continue_branch(pot: &Potential, theta0: f64) -> Option<f64> {
    let mut th = theta0;
    let (mut s, mut c) = th.sin_cos();
    // |U'| of the previous iterate as |NG|/Q² (kept as the pair, compared by products).
    let (mut prev_ng, mut prev_q2) = (f64::INFINITY, 1.0);
    for _ in 0..16 {
        let e = pot.newton_unit_sc(s, c);
        if e.ng == 0.0 {
            return Some(th);
        }
        if e.d2u_times_2q3.is_nan() || e.d2u_times_2q3 <= 0.0 {
            return None;
        }
        let step = e.step;
        if !step.is_finite() {
            return None;
        }
        if step.abs() <= 1e-13 * (1.0 + th.abs()) {
            return Some(th + step);
        }
        // |U'| > ½|U'_prev|, i.e. |NG|/Q² > ½|NG_prev|/Q²_prev.
        if e.ng.abs() * prev_q2 > 0.5 * prev_ng * e.q2 {
            return None;
        }
        (prev_ng, prev_q2) = (e.ng.abs(), e.q2);
        let next = th + step;
        if (next - theta0).abs() > MAX_CONTINUATION_RAD {
            return None;
        }
        // The step actually taken (exact: the difference of two close doubles).
        (s, c) = rotate_sc(s, c, next - th, next);
        th = next;
    }
    None
}

/// sin and cos of θ + d from those of θ, for a Newton step d: by the angle-addition formulas
/// with sin d and cos d − 1 from their Taylor series where |d| ≤ 1/8 (the next terms are
/// below 2⁻⁵⁶ of the result: within an ulp or two of `sin_cos`, at a fraction of the cost),
/// else `sin_cos(theta_next)` itself.
#[inline]
pub fn rotate_sc(s: f64, c: f64, d: f64, theta_next: f64) -> (f64, f64) {
    if d.abs() > 0.125 {
        return theta_next.sin_cos();
    }
    // Taylor coefficients 1/n! (rounded once, at compile time).
    const S: [f64; 5] = [
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
    ];
    const C: [f64; 6] = [
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
    ];
    let d2 = d * d;
    let sin_d = d + d * d2 * (S[0] + d2 * (S[1] + d2 * (S[2] + d2 * (S[3] + d2 * S[4]))));
    let cos_m1 = d2 * (C[0] + d2 * (C[1] + d2 * (C[2] + d2 * (C[3] + d2 * (C[4] + d2 * C[5])))));
    (s + (s * cos_m1 + c * sin_d), c + (c * cos_m1 - s * sin_d))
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
        let mut d = rem_tau((e.theta - start) * dir);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotate_sc_matches_sin_cos() {
        let mut worst: f64 = 0.0;
        for i in 0..2000 {
            let th = -20.0 + i as f64 * 0.0213;
            let (s, c) = th.sin_cos();
            for d in [
                1e-300, -1e-16, 3e-9, -2.5e-5, 1e-3, -0.04, 0.1, -0.125, 0.125,
            ] {
                let next = th + d;
                let (rs, rc) = rotate_sc(s, c, next - th, next);
                let (es, ec) = next.sin_cos();
                worst = worst.max((rs - es).abs()).max((rc - ec).abs());
            }
            // Past 1/8 it is sin_cos itself.
            let next = th + 0.3;
            assert_eq!(rotate_sc(s, c, next - th, next), next.sin_cos());
        }
        assert!(worst <= 4.0 * f64::EPSILON, "worst {worst:e}");
    }
}
