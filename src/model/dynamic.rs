//! The `dynamic` fidelity: one degree of freedom θ with the full kinetic energy of the
//! precessing cylinder and modal damping, so that a snap-through takes finite time.
//!
//! # Equation of motion
//!
//! The shell is the inextensible cylinder of curvature k(θ) and axis φ(θ) (eq:phitheta, or the
//! rotated frame for a non-orthotropic D), κm slaved to θ by the first of eq:kmtheta (the
//! axial mode is far stiffer). Its kinetic energy is `T = ½ I(θ) θ̇²`, with I(θ) from the
//! transverse *and* in-plane velocity of the isometric embedding ([`super::inertia`]); the
//! potential is the bending energy `E_b = 2D U(θ; k̄)` (eq:mincone). Lagrange's equation
//! with a viscous modal damping c gives, with every term,
//!
//! ```text
//! I(θ) θ̈ + ½ I'(θ) θ̇² + c θ̇ + 2D U'(θ; k̄(τ)) = 0,      c = 2ζ √(I K),
//! ```
//!
//! K = 2D U'' at the initial stable minimum (floored at 1e−3·2D‖κ̄‖² so a neutral shell is
//! still damped; ζ = 0 is allowed: no damping). The ½ I' θ̇² term is the centrifugal-like
//! term of a configuration-dependent inertia (I varies by about 10 % around the cycle,
//! through k and, for β ≠ 1, through dφ/dθ). Neglected, and said so: the explicit time
//! dependence of k(θ; k̄(τ)) through the slow actuation (∂k/∂τ terms of order ω·|Δk̄|/|k̄|,
//! ω ≤ π/30 rad/s) and the axial (κm) mode's own dynamics.
//!
//! For ζ = 0 and a fixed k̄ the mechanical energy `E = ½ I θ̇² + 2D U` is conserved; the test
//! `undamped_energy_is_conserved` checks 1e−6 of the oscillation energy over 100 periods.
//!
//! # Integration
//!
//! Classical RK4 per tick, I and I' evaluated at every stage, with sub-steps only where
//! needed (near folds, where U'' → 0 and θ̇ grows): h ≤ 0.02/ω_n and |θ̇| h ≤ 0.005 rad
//! (at most 100 000 per tick).

use super::cone::Cone;
use super::energy::Potential;
use super::equilibria::equilibria_of;
use super::inertia::{ConeBasis, DiskInertia, inertia_and_slope};
use super::params::ShellParams;
use super::tracker::QuasiStaticTracker;

pub use super::inertia::{j_k, j_phi};

/// Largest ω_n·h of one RK4 sub-step.
pub const MAX_OMEGA_H: f64 = 0.02;
/// Largest θ motion of one RK4 sub-step, rad.
pub const MAX_THETA_STEP_RAD: f64 = 0.005;
/// Hard budget of RK4 sub-steps in one [`DynamicShell::step`] (an ordinary tick takes a
/// few, a snap-through a few dozen): the sub-step rules asking for more (a stiffness or a
/// speed no physical shell has) flag [`DynamicStep::budget_exceeded`].
pub const MAX_SUBSTEPS: u32 = 10_000;
/// Hard budget of inertia-integral work in one step, in quadrature points (sub-steps × 4
/// stages × the cost of one evaluation): about 0.1 s at the most, 100× an ordinary snap.
pub const MAX_STEP_WORK: u64 = 2_000_000;

/// The 1-DOF dynamic shell.
#[derive(Debug, Clone)]
pub struct DynamicShell {
    cone: Cone,
    basis: ConeBasis,
    disk: DiskInertia,
    shell: ShellParams,
    theta: f64,
    theta_dot: f64,
    kbar: [f64; 3],
    damping: f64,
    damping_ratio: f64,
    qs: QuasiStaticTracker,
    last_substeps: u32,
}

/// State of the dynamic shell after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicStep {
    /// θ (unwrapped), rad.
    pub theta_unwrapped: f64,
    /// θ̇, rad/s.
    pub theta_dot: f64,
    /// Whether the quasi-static branch folded during the step (snap-through begins).
    pub fold: Option<super::tracker::Snap>,
    /// RK4 sub-steps used.
    pub substeps: u32,
    /// The sub-step rules asked for more than [`MAX_SUBSTEPS`] (or [`MAX_STEP_WORK`]), or the
    /// quasi-static branch
    /// alongside ran out of its budget: the step was not taken (the state stays). A fault
    /// for the caller.
    pub budget_exceeded: bool,
}

impl DynamicShell {
    /// Starts at rest in the global minimum of `kbar_voigt`. `damping_ratio` ζ ≥ 0 (0: no
    /// damping); callers validate it (the config requires (0, 100]).
    pub fn new(shell: ShellParams, kbar_voigt: [f64; 3], damping_ratio: f64) -> Self {
        let cone = Cone::new(shell.material);
        let qs = QuasiStaticTracker::at_global_minimum(cone, kbar_voigt);
        let theta = qs.theta_unwrapped();
        Self::from_tracker(shell, cone, qs, kbar_voigt, damping_ratio, theta, 0.0)
    }

    /// Starts at rest in the minimum nearest `theta_unwrapped`.
    pub fn new_at(
        shell: ShellParams,
        kbar_voigt: [f64; 3],
        damping_ratio: f64,
        theta_unwrapped: f64,
    ) -> Self {
        let cone = Cone::new(shell.material);
        let qs = QuasiStaticTracker::new(cone, kbar_voigt, theta_unwrapped);
        let theta = qs.theta_unwrapped();
        Self::from_tracker(shell, cone, qs, kbar_voigt, damping_ratio, theta, 0.0)
    }

    /// Starts in the state (θ, θ̇) given, not necessarily at rest or in equilibrium (the
    /// quasi-static branch alongside starts in the minimum nearest θ).
    pub fn with_state(
        shell: ShellParams,
        kbar_voigt: [f64; 3],
        damping_ratio: f64,
        theta_unwrapped: f64,
        theta_dot: f64,
    ) -> Self {
        let cone = Cone::new(shell.material);
        let qs = QuasiStaticTracker::new(cone, kbar_voigt, theta_unwrapped);
        Self::from_tracker(
            shell,
            cone,
            qs,
            kbar_voigt,
            damping_ratio,
            theta_unwrapped,
            theta_dot,
        )
    }

    fn from_tracker(
        shell: ShellParams,
        cone: Cone,
        qs: QuasiStaticTracker,
        kbar_voigt: [f64; 3],
        damping_ratio: f64,
        theta: f64,
        theta_dot: f64,
    ) -> Self {
        let mut me = Self {
            cone,
            basis: ConeBasis::new(&cone),
            disk: DiskInertia::new(shell.radius_m),
            shell,
            theta,
            theta_dot,
            kbar: kbar_voigt,
            damping: 0.0,
            damping_ratio,
            qs,
            last_substeps: 0,
        };
        let pot = Potential::from_voigt(&cone, kbar_voigt);
        let minimum = equilibria_of(&cone, &pot).global_minimum();
        let d2 = minimum
            .map(|e| e.d2u)
            .unwrap_or(0.0)
            .max(1e-3 * pot.norm_sq * pot.scale * pot.scale);
        let stiffness = 2.0 * shell.bending_stiffness_nm3 * d2;
        let theta_ref = minimum.map_or(theta, |e| e.theta);
        me.damping = 2.0 * damping_ratio * (me.inertia(theta_ref, &pot) * stiffness).sqrt();
        me
    }

    /// Modal damping ratio ζ.
    pub fn damping_ratio(&self) -> f64 {
        self.damping_ratio
    }

    /// Viscous damping coefficient c, N·m·s.
    pub fn damping(&self) -> f64 {
        self.damping
    }

    /// θ (unwrapped) and θ̇.
    pub fn state(&self) -> (f64, f64) {
        (self.theta, self.theta_dot)
    }

    /// The quasi-static θ of the branch followed alongside (for comparison and fold events).
    pub fn quasi_static_theta(&self) -> f64 {
        self.qs.theta_unwrapped()
    }

    /// The effective inertia I(θ), kg·m².
    pub fn inertia(&self, theta: f64, pot: &Potential) -> f64 {
        self.inertia_and_slope(theta, pot).0
    }

    /// I(θ) and I'(θ) = dI/dθ, kg·m².
    pub fn inertia_and_slope(&self, theta: f64, pot: &Potential) -> (f64, f64) {
        let (s, c) = theta.sin_cos();
        let (i, di, _) = self.inertia_slope_k_sc(pot, s, c);
        (i, di)
    }

    /// I, I' and the curvature k at (sin θ, cos θ): the same arithmetic as
    /// [`inertia_and_slope`](Self::inertia_and_slope), for callers that have sin θ and cos θ.
    fn inertia_slope_k_sc(&self, pot: &Potential, s: f64, c: f64) -> (f64, f64, f64) {
        let rates = self.basis.rates_sc(pot, s, c);
        let j = self.disk.integrals(rates.k);
        let rho_h = self.shell.density_kg_per_m3 * self.shell.thickness_m;
        let (i, di) = inertia_and_slope(&rates, &j, rho_h);
        (i, di, rates.k)
    }

    /// The mechanical energy ½ I θ̇² + 2D U(θ) at the current state and target, J.
    pub fn mechanical_energy_j(&self) -> f64 {
        let pot = Potential::from_voigt(&self.cone, self.kbar);
        let i = self.inertia(self.theta, &pot);
        0.5 * i * self.theta_dot * self.theta_dot
            + 2.0 * self.shell.bending_stiffness_nm3 * pot.energy(self.theta)
    }

    /// Advances by `dt_s` while k̄ moves linearly to `kbar_voigt`.
    pub fn step(&mut self, kbar_voigt: [f64; 3], dt_s: f64) -> DynamicStep {
        let qs = self.qs.step(kbar_voigt);
        let fold = qs.snap;
        let k0 = self.kbar;
        let two_d = 2.0 * self.shell.bending_stiffness_nm3;
        let pot_end = Potential::from_voigt(&self.cone, kbar_voigt);
        let (sin0, cos0) = self.theta.sin_cos();
        let (inertia, _, k_now) = self.inertia_slope_k_sc(&pot_end, sin0, cos0);
        let inertia = inertia.max(1e-30);
        let c = self.damping;
        // Sub-step count from the local stiffness and speed.
        let e = pot_end.eval_sc(sin0, cos0);
        let omega = (two_d * e.d2u.abs() / inertia).sqrt() + c / inertia;
        let speed = self.theta_dot.abs() + (two_d * e.du.abs() / inertia).sqrt();
        let mut n = 1u32;
        if omega * dt_s > MAX_OMEGA_H {
            n = n.max((omega * dt_s / MAX_OMEGA_H).ceil() as u32);
        }
        if speed * dt_s > MAX_THETA_STEP_RAD {
            n = n.max((speed * dt_s / MAX_THETA_STEP_RAD).ceil() as u32);
        }
        let work = u64::from(n) * 4 * self.disk.evaluation_cost(k_now);
        if n > MAX_SUBSTEPS
            || work > MAX_STEP_WORK
            || !(omega.is_finite() && speed.is_finite())
            || qs.budget_exceeded
        {
            // A stiffness or a speed no physical shell has: no step at all (integrating
            // MAX_SUBSTEPS of it would take seconds and mean nothing). The state stays.
            self.last_substeps = 0;
            return DynamicStep {
                theta_unwrapped: self.theta,
                theta_dot: self.theta_dot,
                fold,
                substeps: 0,
                budget_exceeded: true,
            };
        }
        let h = dt_s / n as f64;
        let accel = |s: f64, th: f64, om: f64| -> f64 {
            let k = if s >= 1.0 {
                kbar_voigt
            } else {
                [0, 1, 2].map(|i| k0[i] + s * (kbar_voigt[i] - k0[i]))
            };
            let pot = Potential::from_voigt(&self.cone, k);
            let (sn, cs) = th.sin_cos();
            let (i, di, _) = self.inertia_slope_k_sc(&pot, sn, cs);
            let i = i.max(1e-30);
            (-two_d * pot.du_sc(sn, cs) - c * om - 0.5 * di * om * om) / i
        };
        let (mut th, mut om) = (self.theta, self.theta_dot);
        for i in 0..n {
            let s0 = i as f64 / n as f64;
            let s1 = (i + 1) as f64 / n as f64;
            let sm = 0.5 * (s0 + s1);
            let k1t = om;
            let k1o = accel(s0, th, om);
            let k2t = om + 0.5 * h * k1o;
            let k2o = accel(sm, th + 0.5 * h * k1t, k2t);
            let k3t = om + 0.5 * h * k2o;
            let k3o = accel(sm, th + 0.5 * h * k2t, k3t);
            let k4t = om + h * k3o;
            let k4o = accel(s1, th + h * k3t, k4t);
            th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
            om += h / 6.0 * (k1o + 2.0 * k2o + 2.0 * k3o + k4o);
        }
        self.theta = th;
        self.theta_dot = om;
        self.kbar = kbar_voigt;
        self.last_substeps = n;
        DynamicStep {
            theta_unwrapped: th,
            theta_dot: om,
            fold,
            substeps: n,
            budget_exceeded: false,
        }
    }
}
