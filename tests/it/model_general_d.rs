//! Non-orthotropic stiffness (d13, d23 ≠ 0): every equilibrium of the rotated-cone solver
//! against an independent brute-force computation written here from the φ-parametrisation of
//! the paper's eq:minrhouc, without the cone, the frame or `precess::model`'s coordinates:
//! for the cylinder k = k n(φ), n = (cos²φ, sin²φ, 2 sin φ cos φ), the optimal k is
//! nᵀHk̄/nᵀHn (H = D̂/2) and U(φ) = ½k̄ᵀHk̄ − (nᵀHk̄)²/(2nᵀHn). Its stationary points (other
//! than the flat shell nᵀHk̄ = 0) are the zeros of F = 2N'Q − NQ', found by a dense scan of
//! φ ∈ [0, π) and bisection to the last bit; the global minimum by brute-force minimisation
//! of U on a fine grid; stability from U itself (second difference).

use crate::common;

use std::f64::consts::PI;

use precess::model::{Cone, Equilibria, Material, Potential, equilibria, equilibria_of};
use proptest::prelude::*;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000)
}

/// D̂/2 written out (eq:Dmatrix with the D13, D23 entries).
fn h_matrix(nu: f64, beta: f64, alpha: f64, d13: f64, d23: f64) -> [[f64; 3]; 3] {
    let g = alpha * (1.0 - nu) / 2.0;
    [
        [0.5, 0.5 * nu, 0.5 * d13],
        [0.5 * nu, 0.5 * beta, 0.5 * d23],
        [0.5 * d13, 0.5 * d23, 0.5 * g],
    ]
}

fn bilinear(h: &[[f64; 3]; 3], x: [f64; 3], y: [f64; 3]) -> f64 {
    let mut s = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            s += x[i] * h[i][j] * y[j];
        }
    }
    s
}

fn n_of(phi: f64) -> [f64; 3] {
    let (s, c) = phi.sin_cos();
    [c * c, s * s, 2.0 * s * c]
}

fn dn_of(phi: f64) -> [f64; 3] {
    let (s, c) = phi.sin_cos();
    [-2.0 * s * c, 2.0 * s * c, 2.0 * (c * c - s * s)]
}

struct Reference {
    h: [[f64; 3]; 3],
    kbar: [f64; 3],
}

impl Reference {
    /// U(φ) per unit 2D.
    fn energy(&self, phi: f64) -> f64 {
        let n = n_of(phi);
        let big_n = bilinear(&self.h, n, self.kbar);
        let q = bilinear(&self.h, n, n);
        // ½(k n − k̄)ᵀH(k n − k̄) at the optimal k, written without cancellation.
        let k = big_n / q;
        let d = [0, 1, 2].map(|i| k * n[i] - self.kbar[i]);
        0.5 * bilinear(&self.h, d, d)
    }
    fn k(&self, phi: f64) -> f64 {
        let n = n_of(phi);
        bilinear(&self.h, n, self.kbar) / bilinear(&self.h, n, n)
    }
    /// F(φ) = 2N'Q − NQ' (U' = −N F/(2Q²)).
    fn f(&self, phi: f64) -> f64 {
        let (n, dn) = (n_of(phi), dn_of(phi));
        let big_n = bilinear(&self.h, n, self.kbar);
        let dbig_n = bilinear(&self.h, dn, self.kbar);
        let q = bilinear(&self.h, n, n);
        let dq = 2.0 * bilinear(&self.h, dn, n);
        2.0 * dbig_n * q - big_n * dq
    }
    /// Zeros of F on [off, off + π): dense scan + bisection to the last bit.
    fn roots(&self, samples: usize) -> Vec<f64> {
        let off = 0.123_456_789;
        common::uc_reference::scan_bisect(|t| self.f(t + off), PI, samples)
            .into_iter()
            .map(|t| (t + off).rem_euclid(PI))
            .collect()
    }
    /// Global minimum of U by brute force on `n` grid points, refined by golden section.
    fn global_min(&self, n: usize) -> (f64, f64) {
        let (mut best, mut bu) = (0.0, f64::INFINITY);
        for i in 0..n {
            let p = PI * i as f64 / n as f64;
            let u = self.energy(p);
            if u < bu {
                best = p;
                bu = u;
            }
        }
        let h = PI / n as f64;
        let (mut lo, mut hi) = (best - h, best + h);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..100 {
            let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if self.energy(x1) < self.energy(x2) {
                hi = x2
            } else {
                lo = x1
            }
        }
        let p = 0.5 * (lo + hi);
        (p.rem_euclid(PI), self.energy(p))
    }
}

fn axis_dist(x: f64, y: f64) -> f64 {
    let d = (x - y).rem_euclid(PI);
    d.min(PI - d)
}

/// Checks every equilibrium against the reference; returns the largest φ error.
fn check(nu: f64, beta: f64, alpha: f64, d13: f64, d23: f64, kbar: [f64; 3]) -> f64 {
    check_tol(nu, beta, alpha, d13, d23, kbar, 1.0)
}

/// [`check`] with the k and energy tolerances (1e−11 and 1e−12 relative) multiplied by
/// `tol` (for an ill-conditioned D̂, where the rotated frame loses ~ε·cond(D̂)).
fn check_tol(nu: f64, beta: f64, alpha: f64, d13: f64, d23: f64, kbar: [f64; 3], tol: f64) -> f64 {
    let m = Material::with_coupling(nu, beta, alpha, d13, d23).unwrap();
    let e = equilibria(m, kbar).unwrap();
    let kmax = kbar.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    // The reference works on k̄/kmax (normalised here, so it never overflows) and scales its
    // k by kmax and its energies by kmax².
    let unit = if kmax > 0.0 { kmax } else { 1.0 };
    let rf = Reference {
        h: h_matrix(nu, beta, alpha, d13, d23),
        kbar: kbar.map(|x| x / unit),
    };
    let roots = rf.roots(20_000);
    let mut max_err: f64 = 0.0;
    if let Equilibria::Neutral { energy, .. } = e {
        for i in 0..64 {
            let u = rf.energy(i as f64 * 0.05) * unit * unit;
            assert!(
                (u - energy).abs() < 1e-10 * (1.0 + kmax * kmax),
                "not neutral"
            );
        }
        return 0.0;
    }
    // Skip the flat shell (N = 0) roots of F, which are maxima and not listed.
    let roots: Vec<f64> = roots
        .into_iter()
        .filter(|&p| {
            let n = n_of(p);
            bilinear(&rf.h, n, rf.kbar).abs() > 1e-9
        })
        .collect();
    assert_eq!(
        e.as_slice().len(),
        roots.len(),
        "count: {:?} vs reference {roots:?}",
        e.as_slice().iter().map(|q| q.phi).collect::<Vec<_>>()
    );
    for &p in &roots {
        let q = e
            .as_slice()
            .iter()
            .min_by(|a, b| axis_dist(a.phi, p).total_cmp(&axis_dist(b.phi, p)))
            .unwrap();
        let err = axis_dist(q.phi, p);
        max_err = max_err.max(err);
        let k = rf.k(p) * unit;
        assert!((q.k - k).abs() <= 1e-11 * tol * kmax, "k {} vs {k}", q.k);
        let u = rf.energy(p) * unit * unit;
        assert!(!q.energy.is_nan());
        if u.is_finite() {
            assert!(
                (q.energy - u).abs() <= 1e-12 * tol * kmax * kmax,
                "U {} vs {u}",
                q.energy
            );
        } else {
            assert!(q.energy.is_infinite());
        }
        // k_voigt is the rank-one cylinder k n(φ).
        let n = n_of(q.phi);
        for (kv, ni) in q.k_voigt.iter().zip(n) {
            assert!((kv - q.k * ni).abs() <= 1e-11 * tol * kmax);
        }
        // Stability from U itself: a strict local minimum where the curvature is resolvable.
        let hh = 1e-4;
        let d2 = (rf.energy(p + hh) - 2.0 * rf.energy(p) + rf.energy(p - hh)) / (hh * hh);
        if d2.abs() > 1e-6 {
            assert_eq!(q.stable, d2 > 0.0, "stability at φ = {p}: U'' ≈ {d2}");
        }
    }
    // The global minimum by brute force.
    let (pmin, umin) = rf.global_min(200_000);
    let g = e.global_minimum().expect("a stable equilibrium");
    let g_unit = rf.energy(g.phi);
    assert!(
        (g_unit - umin).abs() <= 1e-12 * tol + 1e-15,
        "global min U {g_unit} vs brute force {umin}"
    );
    // Where the two lowest minima are not (nearly) degenerate, they are the same point.
    let second = e
        .as_slice()
        .iter()
        .filter(|q| q.stable && axis_dist(q.phi, g.phi) > 1e-6)
        .map(|q| rf.energy(q.phi))
        .fold(f64::INFINITY, f64::min);
    if second - g_unit > 1e-9 {
        assert!(axis_dist(g.phi, pmin) < 1e-5, "{} vs {pmin}", g.phi);
    }
    max_err
}

#[test]
fn general_d_against_brute_force() {
    let kbars = [
        [3.28, 3.28, 0.0],
        [3.1, 3.4, -0.2],
        [3.0, 2.5, 0.4],
        [-1.0, 2.0, 0.7],
        [0.0, 0.0, 1.0],
        [2.0, -0.3, 5.0],
    ];
    let mats = [
        (0.329, 1.0, 1.08, 0.02, -0.01),
        (0.329, 1.0, 1.08, 0.1, 0.1),
        (0.3, 0.8, 1.2, -0.15, 0.05),
        (0.2, 0.5, 2.0, 0.3, -0.2),
        (0.25, 0.6, 0.7, 0.0, 0.12),
        (0.1, 1.0, 1.0, 0.05, 0.0),
    ];
    let mut worst: f64 = 0.0;
    for (nu, beta, alpha, d13, d23) in mats {
        for kb in kbars {
            worst = worst.max(check(nu, beta, alpha, d13, d23, kb));
        }
    }
    assert!(worst < 1e-12, "worst φ error {worst}");
}

/// Hard cases: d13, d23 at the edge of positive definiteness (1e−9 from singular: cond(D̂)
/// ≈ 1e9, where the plain Cholesky route would lose ~7 digits and the compensated refinement
/// recovers them), tiny (1e−300: the general
/// path with a frame equal to the paper's), ν → √β with d23 = √β d13 (the only direction in
/// which finite couplings survive there), scale extremes and k̄ on the cone.
#[test]
fn general_d_hard_cases() {
    let kb = [3.1, 3.4, -0.2];
    // Near the boundary: coupling/(β−ν²) = (1 − 1e−6) α(1−ν)/2.
    let (nu, beta, alpha): (f64, f64, f64) = (0.3, 0.8, 1.2);
    let shear = alpha * (1.0 - nu) / 2.0;
    let d13 = (shear * (beta - nu * nu) / beta).sqrt() * (1.0 - 1e-9);
    assert!(check_tol(nu, beta, alpha, d13, 0.0, kb, 1.0) < 1e-12);
    assert!(
        check_tol(
            nu,
            beta,
            alpha,
            0.0,
            -0.999 * (shear * (beta - nu * nu)).sqrt(),
            kb,
            1.0
        ) < 1e-12
    );
    // Tiny couplings: the results are the orthotropic ones.
    check(0.329, 1.0, 1.08, 1e-300, -1e-300, kb);
    let tiny = equilibria(
        Material::with_coupling(0.329, 1.0, 1.08, 1e-300, 0.0).unwrap(),
        kb,
    )
    .unwrap();
    let ortho = equilibria(Material::new(0.329, 1.0, 1.08).unwrap(), kb).unwrap();
    for (x, y) in tiny.as_slice().iter().zip(ortho.as_slice()) {
        assert!((x.theta - y.theta).abs() < 1e-13 && (x.phi - y.phi).abs() < 1e-13);
    }
    // ν → √β.
    let beta: f64 = 0.64;
    let nu = beta.sqrt() * (1.0 - 1e-9);
    assert!(check(nu, beta, 1.1, 0.05, 0.05 * beta.sqrt(), kb) < 1e-12);
    // Scales.
    for s in [1e-300, 1e-150, 1e150, 1e300] {
        check(0.329, 1.0, 1.08, 0.05, -0.02, kb.map(|x| x * s));
    }
    check(0.329, 1.0, 1.08, 0.05, -0.02, [1e-300, 1.0, 0.2]);
    // k̄ on the (rotated) cone: an equilibrium there with U = 0.
    let m = Material::with_coupling(0.3, 0.8, 1.2, 0.1, -0.05).unwrap();
    let cone = Cone::new(m);
    assert!(!cone.is_orthotropic());
    for th in [0.0, 1.0, 2.5, 4.0] {
        let k_on = cone.voigt_at(2.0, th);
        assert!((k_on[0] * k_on[1] - 0.25 * k_on[2] * k_on[2]).abs() < 1e-13);
        let e = equilibria(m, k_on).unwrap();
        assert!(
            e.as_slice()
                .iter()
                .any(|q| q.stable && q.energy < 1e-26 && (q.theta - th).abs() < 1e-9)
        );
    }
    // k̄ = 0.
    assert!(equilibria(m, [0.0; 3]).unwrap().is_neutral());
}

/// The orthotropic path is the paper's closed form (dispatch on d13 = d23 = 0, so today's
/// results bit for bit); the general route applied to the same orthotropic D agrees with it
/// to 1e−14.
#[test]
fn orthotropic_closed_form_equals_general_route() {
    let zero = Material::with_coupling(0.329, 1.0, 1.08, 0.0, 0.0).unwrap();
    assert!(Cone::new(zero).is_orthotropic());
    assert_eq!(
        Cone::new(zero),
        Cone::new(Material::new(0.329, 1.0, 1.08).unwrap())
    );
    for (nu, beta, alpha) in [
        (0.329, 1.0, 1.08),
        (0.3, 0.8, 1.2),
        (0.2, 0.5, 0.6),
        (0.1, 0.9, 1.0 + 1e-6),
    ] {
        let m = Material::new(nu, beta, alpha).unwrap();
        let (c0, c1) = (Cone::new(m), Cone::general(m));
        assert!(c1.frame().is_some());
        assert!((c0.a - c1.a).abs() < 1e-14 && (c0.b - c1.b).abs() < 1e-14);
        for kb in [
            [3.28, 3.28, 0.0],
            [3.1, 3.4, -0.2],
            [-1.0, 2.0, 0.7],
            [0.0, 1.0, 0.0],
        ] {
            let e0 = equilibria_of(&c0, &Potential::from_voigt(&c0, kb));
            let e1 = equilibria_of(&c1, &Potential::from_voigt(&c1, kb));
            assert_eq!(e0.is_neutral(), e1.is_neutral());
            assert_eq!(e0.as_slice().len(), e1.as_slice().len(), "{m:?} {kb:?}");
            let scale = kb.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            for (x, y) in e0.as_slice().iter().zip(e1.as_slice()) {
                assert!(
                    (x.theta - y.theta).abs() < 1e-14,
                    "θ {} vs {}",
                    x.theta,
                    y.theta
                );
                assert!((x.phi - y.phi).abs() < 1e-14);
                assert!((x.k - y.k).abs() < 1e-14 * scale);
                assert!((x.kappa_m - y.kappa_m).abs() < 1e-14 * scale);
                assert!((x.energy - y.energy).abs() < 1e-14 * scale * scale);
                assert_eq!(x.stable, y.stable);
            }
        }
    }
}

/// Validation: positive definiteness names the key.
#[test]
fn coupling_validation_names_the_key() {
    let e = Material::with_coupling(0.329, 1.0, 1.08, 0.6, 0.0).unwrap_err();
    assert!(
        e.to_string().starts_with("model parameter d13 = 0.6"),
        "{e}"
    );
    let e = Material::with_coupling(0.329, 1.0, 1.08, 0.1, 0.6).unwrap_err();
    assert!(
        e.to_string().starts_with("model parameter d23 = 0.6"),
        "{e}"
    );
    assert!(Material::with_coupling(0.329, 1.0, 1.08, f64::NAN, 0.0).is_err());
    assert!(Material::with_coupling(0.329, 1.0, 1.08, 1e200, 1e200).is_err());
}

fn general_material() -> impl Strategy<Value = (f64, f64, f64, f64, f64)> {
    (
        0.05f64..=1.0,
        -0.95f64..0.95,
        prop_oneof![0.2f64..5.0, 0.9f64..1.1],
        0.0f64..0.999,
        0.0f64..std::f64::consts::TAU,
    )
        .prop_map(|(beta, nu_frac, alpha, radius, ang)| {
            let nu = nu_frac * beta.sqrt();
            // (d13, d23) inside the ellipse (β d13² − 2ν d13 d23 + d23²) < (β − ν²) α(1−ν)/2.
            let shear = alpha * (1.0 - nu) / 2.0;
            let bound = (beta - nu * nu) * shear;
            let (s, c) = ang.sin_cos();
            let form = beta * c * c - 2.0 * nu * c * s + s * s;
            let r = radius * (bound / form).sqrt();
            (nu, beta, alpha, r * c, r * s)
        })
}

fn kbar() -> impl Strategy<Value = [f64; 3]> {
    prop_oneof![
        prop::array::uniform3(-10.0f64..10.0),
        (1.0f64..6.0, prop::array::uniform3(-0.5f64..0.5)).prop_map(|(k, d)| [
            k + d[0],
            k + d[1],
            d[2]
        ]),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases() / 10, ..ProptestConfig::default() })]

    /// Random positive-definite D̂ (orthotropic block and couplings anywhere inside the
    /// positive-definite region) and k̄: complete, exact to 1e−10 rad in φ (folds, where the
    /// root position is ill-conditioned, excluded), right stability, right global minimum.
    #[test]
    fn general_d_complete_and_exact((nu, beta, alpha, d13, d23) in general_material(), kb in kbar()) {
        let m = Material::with_coupling(nu, beta, alpha, d13, d23).unwrap();
        let cone = Cone::new(m);
        let pot = Potential::from_voigt(&cone, kb);
        prop_assume!(pot.root_discriminant().abs() > 1e-6);
        let err = check(nu, beta, alpha, d13, d23, kb);
        prop_assert!(err < 1e-10, "φ error {err}");
    }
}

/// The tracker, the thresholds and the piezo map pick the general D up through the
/// material: one cardioid cycle at 1500 V with d13 = 0.03, d23 = −0.02 (which raise V̄**
/// above 1500 V: the cycle snaps) is a full precession whose every tracked state is a stable
/// stationary point of the brute-force U(φ) (reference above) at that phase.
#[test]
fn tracker_follows_general_d() {
    use precess::model::threshold::CardioidActuation;
    use precess::model::tracker::QuasiStaticTracker;
    use precess::model::{ActuatorParams, ShellParams};
    let (nu, beta, alpha, d13, d23) = (0.329, 1.0, 1.08, 0.03, -0.02);
    let mut shell = ShellParams::paper();
    shell.material = Material::with_coupling(nu, beta, alpha, d13, d23).unwrap();
    let act = CardioidActuation::new(&shell, &ActuatorParams::paper());
    assert!(!act.cone.is_orthotropic());
    let steps = 3600;
    let mut tr = QuasiStaticTracker::at_global_minimum(act.cone, act.kbar(1500.0, 0.0));
    let start = tr.theta_unwrapped();
    for i in 1..=steps {
        let t = std::f64::consts::TAU * i as f64 / steps as f64;
        let kb = act.kbar(1500.0, t);
        let out = tr.step(kb);
        if i % 60 == 0 || out.snap.is_some() {
            let pot = Potential::from_voigt(&act.cone, kb);
            let (k, phi) = act
                .cone
                .cylinder(pot.kappa_m(out.theta_unwrapped), out.theta_unwrapped);
            let kmax = kb.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            let rf = Reference {
                h: h_matrix(nu, beta, alpha, d13, d23),
                kbar: kb.map(|x| x / kmax),
            };
            let roots = rf.roots(20_000);
            let near = roots
                .iter()
                .copied()
                .min_by(|a, b| axis_dist(*a, phi).total_cmp(&axis_dist(*b, phi)))
                .unwrap();
            assert!(axis_dist(near, phi) < 1e-9, "t = {t}: φ {phi} vs {near}");
            assert!((rf.k(near) * kmax - k).abs() < 1e-9 * k.abs());
            let h = 1e-4;
            let d2 = rf.energy(near + h) - 2.0 * rf.energy(near) + rf.energy(near - h);
            assert!(d2 > 0.0, "t = {t}: tracked state not a minimum");
        }
    }
    assert!(
        (tr.theta_unwrapped() - start).abs() > 6.0,
        "full precession"
    );
}

/// The sim backend (and so `precess run` and `hil-sim`, which build it from the same config)
/// picks d13, d23 and the density up through `Config::shell_params`: after a ramp to the
/// cardioid voltages at 1200 V, t = 1, the simulated state is the stable equilibrium of the
/// brute-force reference nearest the tracked axis, for both fidelities.
#[test]
fn sim_backend_uses_the_general_d_from_the_config() {
    use precess::backend::factory::HardwareOptions;
    use precess::config::{Config, FsResolver};
    use precess::model::piezo::cardioid_volts;
    for fidelity in ["quasi_static", "dynamic"] {
        let text = format!(
            "include = \"paper.toml\"\n[shell]\nd13 = -0.01\nd23 = 0.005\n\
             density_kg_per_m3 = 8960.0\n[waveform]\namplitude_v = 1200.0\n\
             rate_rad_per_s = 0.1\n[model]\nfidelity = \"{fidelity}\"\n"
        );
        let cfg =
            Config::from_str_with_name(&text, "tests/fixtures/config/inline.toml", &FsResolver)
                .unwrap();
        assert_eq!(cfg.shell_params().unwrap().density_kg_per_m3, 8960.0);
        let mut b = cfg
            .backend_plan(&HardwareOptions {
                port: None,
                arm: false,
            })
            .unwrap()
            .open()
            .unwrap();
        // Ramp the amplitude in over 2 s at 1 kHz, then hold t = 1 for 3 s (settles).
        let mut tick = 0u64;
        for i in 0..2000 {
            let v = 1200.0 * i as f64 / 2000.0;
            b.write_volts(tick, cardioid_volts(v, 1.0)).unwrap();
            tick += 1;
        }
        for _ in 0..3000 {
            b.write_volts(tick, cardioid_volts(1200.0, 1.0)).unwrap();
            tick += 1;
        }
        let Some(s) = b.telemetry().simulated else {
            panic!("sim telemetry");
        };
        let kmax = s.kbar_voigt.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let rf = Reference {
            h: h_matrix(0.329, 1.0, 1.08, -0.01, 0.005),
            kbar: s.kbar_voigt.map(|x| x / kmax),
        };
        let near = rf
            .roots(20_000)
            .into_iter()
            .min_by(|a, b| axis_dist(*a, s.phi_rad).total_cmp(&axis_dist(*b, s.phi_rad)))
            .unwrap();
        let tol = if fidelity == "dynamic" { 1e-4 } else { 1e-9 };
        assert!(
            axis_dist(near, s.phi_rad) < tol,
            "{fidelity}: φ {} vs {near}",
            s.phi_rad
        );
        assert!((rf.k(near) * kmax - s.k_per_m).abs() < 1e3 * tol * s.k_per_m);
        let h = 1e-4;
        assert!(rf.energy(near + h) - 2.0 * rf.energy(near) + rf.energy(near - h) > 0.0);
    }
}
