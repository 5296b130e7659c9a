//! The model seen from the servo: the three-phase voltage law of one shape at one amplitude,
//! and where its equilibria are, solved the other way round — for a given cone angle θ,
//! the phases t at which θ is an equilibrium.
//!
//! Every law of the family `V_i = centre + (V̄/2) cos(t − s_i)` makes k̄ affine in
//! (cos t, sin t), whatever the actuator directions, and κ̄ is linear in k̄; so the
//! equilibrium function of the model (the second of eq:kmtheta, `G = P cos θ − R sin θ +
//! S sin θ cos θ`, see [`Potential`]) is, at a fixed θ,
//!
//! ```text
//! G(θ; t) = g₀(θ) + g_c(θ) cos t + g_s(θ) sin t
//! ```
//!
//! with g₀, g_c, g_s read off G at t = 0, π/2, π. `G = 0` is then
//! `ρ cos(t − ψ) = −g₀` (ρ = hypot(g_c, g_s), ψ = atan2(g_s, g_c)): at most two phases
//! `t = ψ ± acos(−g₀/ρ)`, in closed form. A root is a stable equilibrium iff `N·∂G/∂θ < 0`
//! (U'' = −N G'/(2Q²), [`crate::model::energy`]); its sensitivity is the implicit derivative
//! `dθ/dt = −(∂G/∂t)/(∂G/∂θ)`, and its natural frequency `ω_n = √(2D·U''/I)` with the inertia
//! of the `dynamic` fidelity ([`crate::model::dynamic`]).
//!
//! The thresholds V̄*, V̄** of a shape are computed here as the model computes the cardioid's
//! ([`crate::model::threshold`]), for any centre of the swing.

use std::f64::consts::{PI, TAU};

use serde::Serialize;

use crate::actuation::Shape;
use crate::model::dynamic::{j_k, j_phi};
use crate::model::piezo::PiezoMap;
use crate::model::tracker::QuasiStaticTracker;
use crate::model::{ActuatorParams, Cone, Potential, ShellParams};

/// One equilibrium phase of a given θ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseRoot {
    /// The phase t, rad (in (−2π, 2π)).
    pub t: f64,
    /// θ is a stable equilibrium at t.
    pub stable: bool,
    /// dθ/dt along the branch through (θ, t).
    pub dtheta_dt: f64,
    /// U''(θ) at t (per unit 2D).
    pub d2u: f64,
}

/// The voltage law of one shape at one amplitude, driving one model shell.
#[derive(Debug, Clone, Copy)]
pub struct Law {
    shell: ShellParams,
    cone: Cone,
    piezo: PiezoMap,
    shape: Shape,
    amplitude_v: f64,
    /// Potentials at t = 0, π/2, π (for g₀, g_c, g_s).
    basis: [Potential; 3],
}

impl Law {
    /// The law of `shape` at `amplitude_v` on the model shell.
    pub fn new(
        shell: &ShellParams,
        actuators: &ActuatorParams,
        shape: Shape,
        amplitude_v: f64,
    ) -> Self {
        let cone = Cone::new(shell.material);
        let piezo = PiezoMap::new(actuators, &shell.material, shell.plastic_curvature_per_m);
        let pot = |t: f64| {
            Potential::from_voigt(
                &cone,
                piezo.kbar_voigt(shape.volts_at_phase(amplitude_v, t)),
            )
        };
        Self {
            shell: *shell,
            cone,
            piezo,
            shape,
            amplitude_v,
            basis: [pot(0.0), pot(0.5 * PI), pot(PI)],
        }
    }

    /// The model shell.
    pub fn shell(&self) -> &ShellParams {
        &self.shell
    }

    /// The cone.
    pub fn cone(&self) -> &Cone {
        &self.cone
    }

    /// The amplitude V̄, volts.
    pub fn amplitude_v(&self) -> f64 {
        self.amplitude_v
    }

    /// The shape.
    pub fn shape(&self) -> Shape {
        self.shape
    }

    /// k̄ (Voigt) at phase t.
    #[inline]
    pub fn kbar(&self, t: f64) -> [f64; 3] {
        self.piezo
            .kbar_voigt(self.shape.volts_at_phase(self.amplitude_v, t))
    }

    /// The potential at phase t.
    #[inline]
    pub fn potential(&self, t: f64) -> Potential {
        Potential::from_voigt(&self.cone, self.kbar(t))
    }

    /// (g₀, g_c, g_s) of G(θ; t) at θ.
    fn g_coefficients(&self, theta: f64) -> (f64, f64, f64) {
        let [p0, ph, pp] = &self.basis;
        let (g0t, _) = p0.g_dg(theta);
        let (ght, _) = ph.g_dg(theta);
        let (gpt, _) = pp.g_dg(theta);
        let g0 = 0.5 * (g0t + gpt);
        (g0, 0.5 * (g0t - gpt), ght - g0)
    }

    /// The phases at which θ is an equilibrium (0, 1 or 2 of them).
    pub fn phases_of(&self, theta: f64) -> ([Option<PhaseRoot>; 2], usize) {
        let (g0, gc, gs) = self.g_coefficients(theta);
        let rho = gc.hypot(gs);
        let mut out = [None, None];
        if rho <= 0.0 || rho.is_nan() || g0.abs() > rho || g0.is_nan() {
            return (out, 0);
        }
        let psi = gs.atan2(gc);
        let half = (-g0 / rho).clamp(-1.0, 1.0).acos();
        let mut n = 0;
        for t in [psi - half, psi + half] {
            let pot = self.potential(t);
            let e = pot.eval(theta);
            let (_, dg_dtheta) = pot.g_dg(theta);
            let dg_dt = -gc * t.sin() + gs * t.cos();
            let d2u = -e.n * dg_dtheta / (2.0 * e.q * e.q);
            let dtheta_dt = if dg_dtheta != 0.0 {
                -dg_dt / dg_dtheta
            } else {
                f64::INFINITY
            };
            out[n] = Some(PhaseRoot {
                t,
                stable: d2u > 0.0 && dtheta_dt.is_finite(),
                dtheta_dt,
                d2u,
            });
            n += 1;
            if half == 0.0 {
                break;
            }
        }
        (out, n)
    }

    /// The stable phase of θ nearest `near` (mod 2π), if θ is a stable equilibrium at all.
    pub fn stable_phase_of(&self, theta: f64, near: f64) -> Option<PhaseRoot> {
        let (roots, n) = self.phases_of(theta);
        roots[..n]
            .iter()
            .flatten()
            .filter(|r| r.stable)
            .map(|r| {
                let t = near + (r.t - near + PI).rem_euclid(TAU) - PI;
                PhaseRoot { t, ..*r }
            })
            .min_by(|a, b| (a.t - near).abs().total_cmp(&(b.t - near).abs()))
    }

    /// The effective inertia I(θ) of the shell at phase t, kg·m² (the `dynamic` fidelity's
    /// kinetic energy: ρh[(dφ/dθ)² J_φ(k) + (dk/dθ)² J_k(k)]).
    pub fn inertia(&self, theta: f64, t: f64) -> f64 {
        let pot = self.potential(t);
        let l = self.shell.radius_m;
        let curv = |th: f64| self.cone.cylinder(pot.kappa_m(th), th);
        let h = 1e-6;
        let (k, _) = curv(theta);
        let ((kp, php), (km, phm)) = (curv(theta + h), curv(theta - h));
        let mut dphi = php - phm;
        dphi -= PI * (dphi / PI).round();
        let (dphi, dk) = (dphi / (2.0 * h), (kp - km) / (2.0 * h));
        self.shell.density_kg_per_m3
            * self.shell.thickness_m
            * (dphi * dphi * j_phi(k, l) + dk * dk * j_k(k, l))
    }

    /// Natural frequency ω_n = √(2D·U''/I) of the equilibrium (θ, t), rad/s.
    pub fn natural_frequency_rad_per_s(&self, theta: f64, t: f64, d2u: f64) -> f64 {
        let i = self.inertia(theta, t).max(1e-30);
        (2.0 * self.shell.bending_stiffness_nm3 * d2u.max(0.0) / i).sqrt()
    }
}

/// V̄* and V̄** of one shape, computed numerically (root count and tracking).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShapeThresholds {
    /// `cardioid` or `window`.
    pub shape: &'static str,
    /// Centre of the swing, volts (`null`: V̄/2, the cardioid).
    pub centre_v: Option<f64>,
    /// Largest amplitude of the shape in the window, volts.
    pub max_amplitude_v: f64,
    /// V̄*: the branch from t = 0 completes the precession (None: not up to the max).
    pub v_star: Option<f64>,
    /// V̄**: two equilibria at every phase, no snap-through (None: not up to the max).
    pub v_double_star: Option<f64>,
}

/// Smallest amplitude in (0, hi] where `pred` holds (bisection; `pred(hi)` must hold).
fn bisect(hi: f64, tol: f64, pred: impl Fn(f64) -> bool) -> f64 {
    let (mut lo, mut hi) = (0.0, hi);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if pred(mid) { hi = mid } else { lo = mid }
    }
    hi
}

/// min over one cycle of the root-count discriminant (negative: four roots at some phase).
pub fn min_discriminant(law: &Law) -> f64 {
    const M: usize = 1024;
    let d = |t: f64| law.potential(t).root_discriminant();
    let vals: Vec<f64> = (0..M).map(|i| d(TAU * i as f64 / M as f64)).collect();
    let mut best = f64::INFINITY;
    for i in 0..M {
        let (l, c, r) = (vals[(i + M - 1) % M], vals[i], vals[(i + 1) % M]);
        best = best.min(c);
        if c <= l && c <= r {
            // Golden-section refinement around the sampled minimum.
            let h = TAU / M as f64;
            let (mut a, mut b) = (TAU * i as f64 / M as f64 - h, TAU * i as f64 / M as f64 + h);
            let g = 0.5 * (5f64.sqrt() - 1.0);
            for _ in 0..60 {
                let (x1, x2) = (b - g * (b - a), a + g * (b - a));
                if d(x1) < d(x2) { b = x2 } else { a = x1 }
            }
            best = best.min(d(0.5 * (a + b)));
        }
    }
    best
}

/// Whether the branch from the global minimum at t = 0 turns θ by more than π in one cycle
/// of `steps` phase steps.
pub fn precesses(law: &Law, steps: usize) -> bool {
    let mut tr = QuasiStaticTracker::at_global_minimum(*law.cone(), law.kbar(0.0));
    let start = tr.theta_unwrapped();
    for i in 1..=steps.max(1) {
        tr.step(law.kbar(TAU * i as f64 / steps.max(1) as f64));
    }
    (tr.theta_unwrapped() - start).abs() > PI
}

/// V̄* and V̄** of `shape` for a shell, up to the shape's largest amplitude in `[min_v,
/// max_v]`, to `tolerance_v`, tracking with `steps` phase steps per cycle.
pub fn shape_thresholds(
    shell: &ShellParams,
    actuators: &ActuatorParams,
    shape: Shape,
    (min_v, max_v): (f64, f64),
    tolerance_v: f64,
    steps: usize,
) -> ShapeThresholds {
    let max = shape.max_amplitude_v(min_v, max_v);
    let law = |v: f64| Law::new(shell, actuators, shape, v);
    let tol = tolerance_v.max(1e-9);
    let star = |v: f64| precesses(&law(v), steps);
    let double = |v: f64| min_discriminant(&law(v)) >= 0.0 && star(v);
    ShapeThresholds {
        shape: shape.name(),
        centre_v: match shape {
            Shape::Cardioid => None,
            Shape::Window { centre_v } => Some(centre_v),
        },
        max_amplitude_v: max,
        v_star: star(max).then(|| bisect(max, tol, star)),
        v_double_star: double(max).then(|| bisect(max, tol, double)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::equilibria_of;

    fn paper_law(shape: Shape, v: f64) -> Law {
        Law::new(&ShellParams::paper(), &ActuatorParams::paper(), shape, v)
    }

    /// Independent check: at each phase found, θ is an equilibrium of the model's own
    /// solver, with the stability it reports.
    #[test]
    fn phases_of_theta_are_equilibria_of_the_model() {
        for (shape, v) in [
            (Shape::Cardioid, 1500.0),
            (Shape::Cardioid, 900.0),
            (Shape::window(-500.0, 1500.0), 2000.0),
        ] {
            let law = paper_law(shape, v);
            for i in 0..97 {
                let theta = TAU * (i as f64 + 0.31) / 97.0;
                let (roots, n) = law.phases_of(theta);
                for r in roots[..n].iter().flatten() {
                    let pot = law.potential(r.t);
                    let eq = equilibria_of(law.cone(), &pot);
                    let hit = eq.as_slice().iter().find(|e| {
                        let d = (e.theta - theta + PI).rem_euclid(TAU) - PI;
                        d.abs() < 1e-9
                    });
                    let hit = hit.unwrap_or_else(|| panic!("θ {theta} not a root at t {}", r.t));
                    assert_eq!(hit.stable, r.stable, "θ {theta} t {}", r.t);
                }
            }
        }
    }

    #[test]
    fn sensitivity_matches_a_finite_difference_of_the_tracker() {
        let law = paper_law(Shape::Cardioid, 1500.0);
        let theta = 2.0;
        let r = law.stable_phase_of(theta, 1.0).unwrap();
        let h = 1e-5;
        let mut tr = QuasiStaticTracker::new(*law.cone(), law.kbar(r.t), theta);
        let th0 = tr.theta_unwrapped();
        let th1 = tr.step(law.kbar(r.t + h)).theta_unwrapped;
        let fd = (th1 - th0) / h;
        assert!(
            (fd - r.dtheta_dt).abs() < 1e-4 * r.dtheta_dt.abs(),
            "{fd} {}",
            r.dtheta_dt
        );
    }

    #[test]
    fn cardioid_thresholds_match_the_model() {
        let (shell, act) = (ShellParams::paper(), ActuatorParams::paper());
        let th = shape_thresholds(&shell, &act, Shape::Cardioid, (-500.0, 1500.0), 1e-3, 8192);
        // docs/model.md: V̄* = 636.728 V, V̄** = 1264.274 V for the paper's shell.
        assert!((th.v_star.unwrap() - 636.73).abs() < 0.05, "{th:?}");
        assert!((th.v_double_star.unwrap() - 1264.27).abs() < 0.05, "{th:?}");
    }
}
