//! The `dynamic` fidelity: one degree of freedom θ with the inertia of the disk's transverse
//! motion and modal damping, so that a snap-through takes finite time.
//!
//! # Kinetic energy
//!
//! The shell is the inextensible cylinder `w(x) = (1 − cos(k ξ))/k`, ξ = x·e(φ), η = x·e⊥(φ),
//! of curvature k(θ) and axis φ(θ) (eq:phitheta), moving with the precession; κm is slaved
//! to θ by the first of eq:kmtheta (the axial mode is far stiffer). With
//! `∂w/∂φ = η sin(kξ)` and `∂w/∂k = ξ sin(kξ)/k − (1 − cos kξ)/k²`,
//!
//! ```text
//! T = ½ ρ h ∫_Ω ẇ² dA = ½ I(θ) θ̇²,
//! I(θ) = ρ h [ (dφ/dθ)² J_φ(k) + (dk/dθ)² J_k(k) ]
//! ```
//!
//! (the cross term vanishes: ∂w/∂φ is odd in η, ∂w/∂k even). In polar coordinates, with
//! `∫₀^{2π} sin²ψ cos(z cos ψ) dψ = 2π J₁(z)/z` and `∫₀^X x² J₁(x) dx = X² J₂(X)`:
//!
//! ```text
//! J_φ(k) = ∫ η² sin²(kξ) dA = π L⁴/8 − π L² J₂(2kL)/(4k²)
//!        = (π L⁴/4) Σ_{m≥1} (−1)^{m+1} (kL)^{2m} / (m! (m+2)!)   →  π k² L⁶/24  (k → 0)
//! J_k(k) = ∫_{−L}^{L} (∂w/∂k)² 2√(L² − ξ²) dξ                      →  π L⁶/32    (k → 0)
//! ```
//!
//! For β = 1, dφ/dθ = −½ exactly, so I ≈ ρ h π k² L⁶/96 (6.1e−6 kg·m² for the paper's disk).
//! J_k is evaluated by Gauss–Chebyshev quadrature; dk/dθ by a central difference.
//!
//! # Equation of motion
//!
//! Lagrange with the potential E_b = 2D·U(θ) (eq:mincone) and a viscous modal damping:
//! `I θ̈ + c θ̇ + 2D U'(θ; k̄(τ)) = 0`, `c = 2ζ √(I K)`, K = 2D·U'' at the initial stable
//! minimum (floored at 1e−3·2D‖κ̄‖² so a neutral shell is still damped). The term ½ I'(θ) θ̇²
//! is neglected: I varies by a few per cent along a branch (through k only).
//! Integration: classical RK4 per tick, with sub-steps only where needed (near folds, where
//! U'' → 0 and θ̇ grows): h ≤ 0.1/ω_n and |θ̇| h ≤ 0.01 rad.

use std::f64::consts::PI;

use super::cone::Cone;
use super::energy::Potential;
use super::equilibria::equilibria_of;
use super::params::ShellParams;
use super::tracker::QuasiStaticTracker;

/// J₂(x) by the trapezoid rule on Bessel's integral (exponentially convergent).
fn bessel_j2(x: f64) -> f64 {
    let n = 32 + (2.0 * x.abs()) as usize;
    let mut sum = 0.0;
    for i in 0..n {
        let tau = PI * (i as f64 + 0.5) / n as f64;
        sum += (2.0 * tau - x * tau.sin()).cos();
    }
    sum / n as f64
}

/// J_φ(k) of the module doc, m⁴·(1) (area moment of η² sin²(kξ)).
pub fn j_phi(k_per_m: f64, radius_m: f64) -> f64 {
    let l = radius_m;
    let y = (k_per_m * l).powi(2);
    if y <= 25.0 {
        let mut term = 1.0 / 6.0; // m = 1: 1/(1! 3!)
        let mut sum = 0.0;
        let mut pow = y;
        for m in 1..60 {
            let t = term * pow;
            sum += if m % 2 == 1 { t } else { -t };
            if t.abs() < 1e-18 * sum.abs() {
                break;
            }
            pow *= y;
            term /= ((m + 1) * (m + 3)) as f64;
        }
        PI * l.powi(4) / 4.0 * sum
    } else {
        PI * l.powi(4) / 8.0 - PI * l * l * bessel_j2(2.0 * k_per_m * l) / (4.0 * k_per_m * k_per_m)
    }
}

/// J_k(k) of the module doc (Gauss–Chebyshev of the second kind, 48 nodes).
pub fn j_k(k_per_m: f64, radius_m: f64) -> f64 {
    const N: usize = 48;
    let l = radius_m;
    let mut sum = 0.0;
    for i in 1..=N {
        let ang = PI * i as f64 / (N + 1) as f64;
        let x = ang.cos();
        let weight = PI / (N + 1) as f64 * ang.sin().powi(2);
        let xi = l * x;
        let z = k_per_m * xi;
        // ∂w/∂k = ξ² g(z), g = sin z / z − (1 − cos z)/z²
        let g = if z.abs() < 1e-3 {
            0.5 - z * z / 8.0 + z.powi(4) / 144.0
        } else {
            z.sin() / z - 2.0 * (0.5 * z).sin().powi(2) / (z * z)
        };
        let f = xi * xi * g;
        sum += weight * f * f;
    }
    2.0 * l * l * sum
}

/// The 1-DOF dynamic shell.
#[derive(Debug, Clone)]
pub struct DynamicShell {
    cone: Cone,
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
}

impl DynamicShell {
    /// Starts at rest in the global minimum of `kbar_voigt`.
    pub fn new(shell: ShellParams, kbar_voigt: [f64; 3], damping_ratio: f64) -> Self {
        let cone = Cone::new(shell.material);
        let qs = QuasiStaticTracker::at_global_minimum(cone, kbar_voigt);
        Self::from_tracker(shell, cone, qs, kbar_voigt, damping_ratio)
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
        Self::from_tracker(shell, cone, qs, kbar_voigt, damping_ratio)
    }

    fn from_tracker(
        shell: ShellParams,
        cone: Cone,
        qs: QuasiStaticTracker,
        kbar_voigt: [f64; 3],
        damping_ratio: f64,
    ) -> Self {
        let theta = qs.theta_unwrapped();
        let mut me = Self {
            cone,
            shell,
            theta,
            theta_dot: 0.0,
            kbar: kbar_voigt,
            damping: 0.0,
            damping_ratio,
            qs,
            last_substeps: 0,
        };
        let pot = Potential::from_voigt(&cone, kbar_voigt);
        let d2 = equilibria_of(&cone, &pot)
            .global_minimum()
            .map(|e| e.d2u)
            .unwrap_or(0.0)
            .max(1e-3 * pot.norm_sq * pot.scale * pot.scale);
        let stiffness = 2.0 * shell.bending_stiffness_nm3 * d2;
        me.damping = 2.0 * damping_ratio * (me.inertia(theta, &pot) * stiffness).sqrt();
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
        let l = self.shell.radius_m;
        let curv = |th: f64| self.cone.cylinder(pot.kappa_m(th), th);
        let (k, _) = curv(theta);
        let h = 1e-6;
        let (kp, php) = curv(theta + h);
        let (km, phm) = curv(theta - h);
        let mut dphi = php - phm;
        // unwrap φ (mod π)
        dphi -= PI * (dphi / PI).round();
        let dphi = dphi / (2.0 * h);
        let dk = (kp - km) / (2.0 * h);
        self.shell.density_kg_per_m3
            * self.shell.thickness_m
            * (dphi * dphi * j_phi(k, l) + dk * dk * j_k(k, l))
    }

    /// Advances by `dt_s` while k̄ moves linearly to `kbar_voigt`.
    pub fn step(&mut self, kbar_voigt: [f64; 3], dt_s: f64) -> DynamicStep {
        let fold = self.qs.step(kbar_voigt).snap;
        let k0 = self.kbar;
        let two_d = 2.0 * self.shell.bending_stiffness_nm3;
        let pot_end = Potential::from_voigt(&self.cone, kbar_voigt);
        let inertia = self.inertia(self.theta, &pot_end).max(1e-30);
        let c = self.damping;
        // Sub-step count from the local stiffness and speed.
        let e = pot_end.eval(self.theta);
        let omega = (two_d * e.d2u.abs() / inertia).sqrt() + c / inertia;
        let speed = self.theta_dot.abs() + (two_d * e.du.abs() / inertia).sqrt();
        let mut n = 1u32;
        if omega * dt_s > 0.1 {
            n = n.max((omega * dt_s / 0.1).ceil() as u32);
        }
        if speed * dt_s > 0.01 {
            n = n.max((speed * dt_s / 0.01).ceil() as u32);
        }
        let n = n.min(100_000);
        let h = dt_s / n as f64;
        let accel = |s: f64, th: f64, om: f64| -> f64 {
            let k = [0, 1, 2].map(|i| k0[i] + s * (kbar_voigt[i] - k0[i]));
            let pot = Potential::from_voigt(&self.cone, k);
            (-two_d * pot.du(th) - c * om) / inertia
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
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn j_phi_closed_form_matches_small_curvature_limit_and_quadrature() {
        let l: f64 = 0.1225;
        let k = 1e-3;
        let lim = PI * k * k * l.powi(6) / 24.0;
        assert!((j_phi(k, l) - lim).abs() < 1e-6 * lim);
        // Independent 2-D midpoint quadrature at kL = 0.53 and at kL = 6 (Bessel branch).
        for k in [4.36, 49.0] {
            let (nr, np) = (400, 400);
            let mut q = 0.0;
            for i in 0..nr {
                let r = l * (i as f64 + 0.5) / nr as f64;
                for j in 0..np {
                    let psi = 2.0 * PI * (j as f64 + 0.5) / np as f64;
                    let (s, c) = psi.sin_cos();
                    q += (r * s).powi(2) * (k * r * c).sin().powi(2) * r;
                }
            }
            q *= (l / nr as f64) * (2.0 * PI / np as f64);
            let got = j_phi(k, l);
            assert!((got - q).abs() < 1e-4 * q, "k={k}: {got} vs {q}");
        }
    }

    #[test]
    fn j_k_small_curvature_limit() {
        let l: f64 = 0.1225;
        let lim = PI * l.powi(6) / 32.0;
        assert!((j_k(1e-4, l) - lim).abs() < 1e-6 * lim);
    }
}
