//! The dynamic fidelity's kinetic energy and equation of motion: I(θ) against a brute-force
//! 2-D quadrature of |∂r/∂θ|² of the isometric embedding (positions from
//! `geometry::embed_point_m`, differentiated numerically in θ), I'(θ) against a difference of
//! I, and the undamped energy balance over 100 oscillations.

use std::f64::consts::{PI, TAU};

use precess::model::dynamic::DynamicShell;
use precess::model::geometry::embed_point_m;
use precess::model::threshold::CardioidActuation;
use precess::model::{ActuatorParams, Cone, Material, Potential, ShellParams};

/// ρh ∫ |∂r/∂θ|² dA by the midpoint rule in polar coordinates, ∂r/∂θ by a central
/// difference of the embedded positions.
fn brute_force_inertia(shell: &ShellParams, cone: &Cone, pot: &Potential, theta: f64) -> f64 {
    let l = shell.radius_m;
    let h = 1e-5;
    let shape = |th: f64| cone.cylinder(pot.kappa_m(th), th);
    let (kp, pp) = shape(theta + h);
    let (km, pm) = shape(theta - h);
    let (nr, np) = (300, 300);
    let mut sum = 0.0;
    for i in 0..nr {
        let r = l * (i as f64 + 0.5) / nr as f64;
        for j in 0..np {
            let psi = TAU * (j as f64 + 0.5) / np as f64;
            let (x, y) = (r * psi.cos(), r * psi.sin());
            let a = embed_point_m(kp, pp, x, y);
            let b = embed_point_m(km, pm, x, y);
            let v2: f64 = (0..3).map(|c| ((a[c] - b[c]) / (2.0 * h)).powi(2)).sum();
            sum += v2 * r;
        }
    }
    sum * (l / nr as f64) * (TAU / np as f64) * shell.density_kg_per_m3 * shell.thickness_m
}

fn shells() -> Vec<ShellParams> {
    let mut general = ShellParams::paper();
    general.material = Material::with_coupling(0.3, 0.8, 1.2, 0.05, -0.03).unwrap();
    let mut beta = ShellParams::paper();
    beta.material = Material::new(0.25, 0.6, 1.1).unwrap();
    vec![ShellParams::paper(), general, beta]
}

#[test]
fn inertia_matches_brute_force_kinetic_energy() {
    for shell in shells() {
        let act = CardioidActuation::new(&shell, &ActuatorParams::paper());
        let dynm = DynamicShell::new(shell, act.kbar(1500.0, 0.0), 0.05);
        for (v, t, theta) in [(0.0, 0.0, 0.3), (1500.0, 1.0, 2.0), (1500.0, 2.5, 4.4)] {
            let pot = act.potential(v, t);
            let (i, di) = dynm.inertia_and_slope(theta, &pot);
            let bf = brute_force_inertia(&shell, &act.cone, &pot, theta);
            assert!(
                (i - bf).abs() < 2e-5 * bf,
                "{:?} θ={theta}: I {i} vs {bf}",
                shell.material
            );
            let h = 1e-4;
            let fd = (dynm.inertia(theta + h, &pot) - dynm.inertia(theta - h, &pot)) / (2.0 * h);
            assert!((di - fd).abs() < 1e-6 * i, "I' {di} vs {fd}");
        }
    }
}

/// I varies along the precession at 1500 V (through k and, for β ≠ 1, dφ/dθ): the ½ I' θ̇²
/// term is kept. For the paper's shell the variation is reported here (and in docs/model.md).
#[test]
fn inertia_varies_around_the_cycle() {
    let shell = ShellParams::paper();
    let act = CardioidActuation::new(&shell, &ActuatorParams::paper());
    let dynm = DynamicShell::new(shell, act.kbar(1500.0, 0.0), 0.05);
    let mut tr = precess::model::tracker::QuasiStaticTracker::at_global_minimum(
        act.cone,
        act.kbar(1500.0, 0.0),
    );
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..=720 {
        let t = TAU * i as f64 / 720.0;
        let th = tr.step(act.kbar(1500.0, t)).theta_unwrapped;
        let inertia = dynm.inertia(th, &act.potential(1500.0, t));
        lo = lo.min(inertia);
        hi = hi.max(inertia);
    }
    let variation = hi / lo - 1.0;
    eprintln!(
        "I over the cycle at 1500 V: {lo:.4e} .. {hi:.4e} kg m² (+{:.1} %)",
        100.0 * variation
    );
    assert!(variation > 0.02 && variation < 0.3, "{variation}");
}

/// ζ = 0, fixed k̄: ½Iθ̇² + 2DU conserved to 1e−6 of the oscillation energy E − E_min over
/// 100 oscillations, with the integrator and sub-step rule the fidelity uses at 1 kHz —
/// for the paper's shell (0.3 rad about configuration (a)), a non-orthotropic one and a
/// large swing (1.2 rad) where I and U'' vary strongly.
#[test]
fn undamped_energy_is_conserved() {
    for (shell, amp) in [
        (ShellParams::paper(), 0.3),
        (shells()[1], 0.3),
        (ShellParams::paper(), 1.2),
    ] {
        let act = CardioidActuation::new(&shell, &ActuatorParams::paper());
        let kb = act.kbar(300.0, 0.7);
        let pot = act.potential(300.0, 0.7);
        let start = DynamicShell::new(shell, kb, 0.0);
        let (th_min, _) = start.state();
        let e_min = 2.0 * shell.bending_stiffness_nm3 * pot.energy(th_min);
        let mut d = DynamicShell::with_state(shell, kb, 0.0, th_min + amp, 0.0);
        assert_eq!(d.damping(), 0.0);
        let e0 = d.mechanical_energy_j();
        let osc = e0 - e_min;
        assert!(osc > 0.0);
        let dt = 1e-3;
        let (mut crossings, mut prev, mut ticks) = (0, d.state().0 - th_min, 0u64);
        let mut worst: f64 = 0.0;
        while crossings < 200 {
            d.step(kb, dt);
            ticks += 1;
            let x = d.state().0 - th_min;
            if (x < 0.0) != (prev < 0.0) {
                crossings += 1;
            }
            prev = x;
            if ticks % 50 == 0 {
                worst = worst.max(((d.mechanical_energy_j() - e0) / osc).abs());
            }
            assert!(ticks < 10_000_000);
        }
        worst = worst.max(((d.mechanical_energy_j() - e0) / osc).abs());
        eprintln!(
            "{:?}, amplitude {amp} rad: 100 periods in {:.2} s, max |ΔE|/(E − E_min) = {worst:.2e}",
            shell.material,
            ticks as f64 * dt
        );
        assert!(worst < 1e-6, "energy drift {worst}");
        // Bounded: θ stays within the initial swing.
        assert!((d.state().0 - th_min).abs() <= amp * (1.0 + 1e-6) + 1e-9);
    }
    let _ = PI;
}
