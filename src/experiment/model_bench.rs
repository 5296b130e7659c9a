//! `precess bench model`: speed against error of the model's solvers (SPEC §10).
//!
//! Inputs: target curvatures of the paper's shell under the cardioid law at amplitudes in
//! [0, 1500] V and phases in [0, 2π), plus random perturbations (a fixed-seed xorshift, so
//! runs are comparable). Reference: for each input, a dense scan of G (20 000 points) and
//! bisection to the last bit on the sign of G — independent of the solvers measured.
//!
//! The general-D rows (a non-orthotropic stiffness, d13 = 0.02, d23 = −0.01, solved on the
//! rotated cone of `model::frame`) are checked against a brute-force 1-D minimisation that
//! knows nothing of the cone: on the cylinder k n(φ), n = (cos²φ, sin²φ, sin 2φ), the optimal
//! k is nᵀHk̄/nᵀHn and U(φ) = ½k̄ᵀHk̄ − (nᵀHk̄)²/(2nᵀHn), H = D̂/2; its stationary points
//! are found by a dense scan of dU/dφ (20 000 points on [0, π)) and bisection to the last
//! bit; the error is in the axis φ (mod π).

use std::f64::consts::TAU;
use std::hint::black_box;
use std::time::Instant;

use crate::model::energy::Potential;
use crate::model::threshold::CardioidActuation;
use crate::model::tracker::QuasiStaticTracker;
use crate::model::{ActuatorParams, Cone, Material, ShellParams, equilibria_of, wrap_tau};

/// One row of the work–precision table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WorkPrecisionRow {
    /// Method name.
    pub method: String,
    /// Its tolerance or resolution parameter.
    pub tolerance: f64,
    /// Mean time per call, ns.
    pub ns_per_call: f64,
    /// Largest angle error against the reference, rad (missed roots count as π).
    pub max_error_rad: f64,
}

/// One row of the loop-rate table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LoopRateRow {
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Largest deviation of the zero-order-held waveform from the continuous one, V.
    pub waveform_hold_error_v: f64,
    /// Largest |θ − θ_ref| of the tracked branch against a 100 kHz reference, rad.
    pub trajectory_error_rad: f64,
}

/// The JSON of `precess bench model --json` (SPEC §9, with added fields).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelBenchReport {
    /// ns for all equilibria of one k̄ (the production solver).
    pub equilibria_ns: f64,
    /// ns per quasi-static tracker step at 1 kHz, ω = π/30.
    pub tracker_step_ns: f64,
    /// Largest error of the production solver, rad.
    pub max_error_rad: f64,
    /// Work–precision table.
    pub table: Vec<WorkPrecisionRow>,
    /// Tick rate vs waveform hold error vs trajectory error (ω = π/30, V̄ = 1500 V).
    pub loop_rate: Vec<LoopRateRow>,
    /// Number of inputs.
    pub inputs: usize,
    /// ns for all equilibria of one k̄ with a non-orthotropic D (d13 = 0.02, d23 = −0.01).
    pub general_equilibria_ns: f64,
    /// ns per tracker step with that D (1 kHz, ω = π/30, 1500 V).
    pub general_tracker_step_ns: f64,
    /// Largest φ error of the general-D solver and tracker against the brute-force
    /// minimisation in φ, rad.
    pub general_max_error_rad: f64,
}

/// The non-orthotropic couplings of the general-D rows.
pub const GENERAL_D13: f64 = 0.02;
/// See [`GENERAL_D13`].
pub const GENERAL_D23: f64 = -0.01;

/// The brute-force reference of the general-D rows: stationary axes φ ∈ [0, π) of the
/// φ-parametrised energy (see the module doc), N = 0 points (the flat shell) excluded.
pub fn reference_axes(material: &Material, kbar: [f64; 3], samples: usize) -> Vec<f64> {
    let d = material.stiffness_matrix();
    let h = |x: [f64; 3], y: [f64; 3]| -> f64 {
        let mut s = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                s += 0.5 * x[i] * d[i][j] * y[j];
            }
        }
        s
    };
    let kmax = kbar
        .iter()
        .fold(0.0f64, |a, b| a.max(b.abs()))
        .max(f64::MIN_POSITIVE);
    let kb = kbar.map(|x| x / kmax);
    let f = |phi: f64| -> f64 {
        let (s, c) = phi.sin_cos();
        let n = [c * c, s * s, 2.0 * s * c];
        let dn = [-2.0 * s * c, 2.0 * s * c, 2.0 * (c * c - s * s)];
        2.0 * h(dn, kb) * h(n, n) - h(n, kb) * 2.0 * h(dn, n)
    };
    let off = 0.123_456_789;
    let mut out = Vec::new();
    let (mut ta, mut fa) = (0.0, f(off));
    for i in 1..=samples {
        let tb = std::f64::consts::PI * i as f64 / samples as f64;
        let fb = f(tb + off);
        if (fa < 0.0) != (fb < 0.0) {
            let (mut lo, mut hi) = (ta, tb);
            loop {
                let m = 0.5 * (lo + hi);
                if m <= lo || m >= hi {
                    break;
                }
                if (f(m + off) < 0.0) == (fa < 0.0) {
                    lo = m
                } else {
                    hi = m
                }
            }
            let p = (0.5 * (lo + hi) + off).rem_euclid(std::f64::consts::PI);
            let (s, c) = p.sin_cos();
            if h([c * c, s * s, 2.0 * s * c], kb).abs() > 1e-9 {
                out.push(p);
            }
        }
        ta = tb;
        fa = fb;
    }
    out
}

fn axis_dist(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::PI);
    d.min(std::f64::consts::PI - d)
}

/// Max axis error of found against reference (a missed or spurious one counts as π/2).
fn axis_set_error(found: &[f64], reference: &[f64]) -> f64 {
    let half = std::f64::consts::FRAC_PI_2;
    let mut err: f64 = 0.0;
    for &r in reference {
        err = err.max(found.iter().map(|&f| axis_dist(f, r)).fold(half, f64::min));
    }
    for &f in found {
        err = err.max(
            reference
                .iter()
                .map(|&r| axis_dist(f, r))
                .fold(half, f64::min),
        );
    }
    err
}

struct XorShift(u64);
impl XorShift {
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Reference roots of G: dense scan + bisection to the last bit.
pub fn reference_roots(pot: &Potential, n: usize) -> Vec<f64> {
    let mut out = Vec::new();
    scan_bisect(pot, n, 0.0, &mut out);
    out
}

fn angle_dist(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d)
}

/// Max error of found roots against reference (a missed or spurious root counts as π).
fn set_error(found: &[f64], reference: &[f64]) -> f64 {
    let mut err: f64 = 0.0;
    for &r in reference {
        err = err.max(
            found
                .iter()
                .map(|&f| angle_dist(f, r))
                .fold(std::f64::consts::PI, f64::min),
        );
    }
    for &f in found {
        err = err.max(
            reference
                .iter()
                .map(|&r| angle_dist(f, r))
                .fold(std::f64::consts::PI, f64::min),
        );
    }
    err
}

/// The scan + bisection method (what the SciPy peer does): `n` samples, bisection of each
/// sign change down to `tol` rad (0: to the last bit). Also the bench's reference.
fn scan_bisect(pot: &Potential, n: usize, tol: f64, out: &mut Vec<f64>) {
    out.clear();
    let g = |t: f64| pot.g_dg(t).0;
    let mut ta = 0.0;
    let mut ga = g(0.0);
    for i in 1..=n {
        let tb = TAU * i as f64 / n as f64;
        let gb = g(tb);
        if ga == 0.0 {
            out.push(ta);
        } else if (ga < 0.0) != (gb < 0.0) && gb != 0.0 {
            let (mut lo, mut hi, glo) = (ta, tb, ga);
            while hi - lo > tol {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if (g(mid) < 0.0) == (glo < 0.0) {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            out.push(0.5 * (lo + hi));
        }
        ta = tb;
        ga = gb;
    }
}

fn inputs(count: usize) -> (Cone, Vec<Potential>) {
    let shell = ShellParams::paper();
    let act = CardioidActuation::new(&shell, &ActuatorParams::paper());
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let pots = (0..count)
        .map(|i| {
            let v = 1500.0 * rng.next_f64();
            let t = TAU * rng.next_f64();
            let mut k = act.kbar(v, t);
            if i % 2 == 1 {
                for x in k.iter_mut() {
                    *x += 0.5 * (rng.next_f64() - 0.5);
                }
            }
            Potential::from_voigt(&act.cone, k)
        })
        .collect();
    (act.cone, pots)
}

/// The bench's tracker path: one minute of k̄ at 1 kHz, ω = π/30, V̄ = 1500 V.
fn tracker_path(act: &CardioidActuation) -> Vec<[f64; 3]> {
    let rate = std::f64::consts::PI / 30.0;
    (0..=60_000usize)
        .map(|i| act.kbar(1500.0, rate * i as f64 / 1000.0))
        .collect()
}

/// Time per tracker step along `ks` (restarted at `ks[0]` after the last), ns.
fn tracker_step_ns(cone: Cone, ks: &[[f64; 3]]) -> f64 {
    let ticks = ks.len() - 1;
    let mut tr = QuasiStaticTracker::at_global_minimum(cone, ks[0]);
    let mut i = 0usize;
    time_per_call(ticks, |_| {
        i = i % ticks + 1;
        if i == 1 {
            tr = QuasiStaticTracker::at_global_minimum(cone, ks[0]);
        }
        black_box(tr.step(black_box(ks[i])));
    })
}

fn time_per_call(calls: usize, mut f: impl FnMut(usize)) -> f64 {
    // Warm up, then take the best of three passes (least disturbed by the other core).
    for i in 0..calls.min(1000) {
        f(i);
    }
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t0 = Instant::now();
        for i in 0..calls {
            f(i);
        }
        best = best.min(t0.elapsed().as_nanos() as f64 / calls as f64);
    }
    best
}

/// Runs the benchmark with `count` inputs (the CLI uses 2000).
pub fn run(count: usize) -> ModelBenchReport {
    let (cone, pots) = inputs(count.max(10));
    let refs: Vec<Vec<f64>> = pots.iter().map(|p| reference_roots(p, 20_000)).collect();
    // Production solver.
    let mut max_err: f64 = 0.0;
    for (p, r) in pots.iter().zip(&refs) {
        let found: Vec<f64> = equilibria_of(&cone, p)
            .as_slice()
            .iter()
            .map(|e| e.theta)
            .collect();
        max_err = max_err.max(set_error(&found, r));
    }
    let n = pots.len();
    let eq_ns = time_per_call(20 * n, |i| {
        black_box(equilibria_of(&cone, black_box(&pots[i % n])));
    });
    let mut table = vec![WorkPrecisionRow {
        method: "quartic+newton (production)".into(),
        tolerance: 0.0,
        ns_per_call: eq_ns,
        max_error_rad: max_err,
    }];
    let roots_only_ns = time_per_call(20 * n, |i| {
        black_box(crate::model::equilibria::roots_of_g(black_box(
            &pots[i % n],
        )));
    });
    let mut roots_err: f64 = 0.0;
    for (p, r) in pots.iter().zip(&refs) {
        let (th, k) = crate::model::equilibria::roots_of_g(p).unwrap_or(([0.0; 4], 0));
        roots_err = roots_err.max(set_error(&th[..k], r));
    }
    table.push(WorkPrecisionRow {
        method: "quartic+newton roots only".into(),
        tolerance: 0.0,
        ns_per_call: roots_only_ns,
        max_error_rad: roots_err,
    });
    let mut buf = Vec::with_capacity(8);
    for grid in [64usize, 256, 1024] {
        for tol in [1e-6, 1e-10, 1e-14] {
            let mut err: f64 = 0.0;
            for (p, r) in pots.iter().zip(&refs) {
                scan_bisect(p, grid, tol, &mut buf);
                err = err.max(set_error(&buf, r));
            }
            let m = (n / 4).max(10);
            let ns = time_per_call(m, |i| {
                scan_bisect(black_box(&pots[i % n]), grid, tol, &mut buf);
                black_box(&buf);
            });
            table.push(WorkPrecisionRow {
                method: format!("scan{grid}+bisection"),
                tolerance: tol,
                ns_per_call: ns,
                max_error_rad: err,
            });
        }
    }
    // Tracker step at 1 kHz, ω = π/30, V̄ = 1500 V; error against a reference polished root.
    let shell = ShellParams::paper();
    let act = CardioidActuation::new(&shell, &ActuatorParams::paper());
    let kbars = tracker_path(&act);
    let mut tr = QuasiStaticTracker::at_global_minimum(cone, kbars[0]);
    let mut track_err: f64 = 0.0;
    for (i, k) in kbars.iter().enumerate().skip(1) {
        let th = tr.step(*k).theta_unwrapped;
        if i % 97 == 0 {
            let p = Potential::from_voigt(&cone, *k);
            let r = reference_roots(&p, 20_000);
            let e = r
                .iter()
                .map(|&x| angle_dist(x, wrap_tau(th)))
                .fold(std::f64::consts::PI, f64::min);
            track_err = track_err.max(e);
        }
    }
    let step_ns = tracker_step_ns(cone, &kbars);
    table.push(WorkPrecisionRow {
        method: "tracker step (1 kHz, pi/30)".into(),
        tolerance: crate::model::tracker::FOLD_RESOLUTION,
        ns_per_call: step_ns,
        max_error_rad: track_err,
    });
    let general = general_rows(count.max(10), &mut table);
    ModelBenchReport {
        equilibria_ns: eq_ns,
        tracker_step_ns: step_ns,
        max_error_rad: max_err.max(track_err),
        table,
        loop_rate: loop_rate_table(&act),
        inputs: n,
        general_equilibria_ns: general.0,
        general_tracker_step_ns: general.1,
        general_max_error_rad: general.2,
    }
}

/// The general-D rows: (equilibria ns, tracker step ns, max φ error).
fn general_rows(count: usize, table: &mut Vec<WorkPrecisionRow>) -> (f64, f64, f64) {
    let mut shell = ShellParams::paper();
    let m = shell.material;
    shell.material = Material::with_coupling(m.nu, m.beta, m.alpha, GENERAL_D13, GENERAL_D23)
        .expect("positive definite");
    let material = shell.material;
    let act = CardioidActuation::new(&shell, &ActuatorParams::paper());
    let cone = act.cone;
    let mut rng = XorShift(0x2545_F491_4F6C_DD1D);
    let kbars: Vec<[f64; 3]> = (0..count)
        .map(|i| {
            let v = 1500.0 * rng.next_f64();
            let t = TAU * rng.next_f64();
            let mut k = act.kbar(v, t);
            if i % 2 == 1 {
                for x in k.iter_mut() {
                    *x += 0.5 * (rng.next_f64() - 0.5);
                }
            }
            k
        })
        .collect();
    let pots: Vec<Potential> = kbars
        .iter()
        .map(|k| Potential::from_voigt(&cone, *k))
        .collect();
    let mut err: f64 = 0.0;
    for (k, p) in kbars.iter().zip(&pots) {
        let found: Vec<f64> = equilibria_of(&cone, p)
            .as_slice()
            .iter()
            .map(|e| e.phi)
            .collect();
        err = err.max(axis_set_error(
            &found,
            &reference_axes(&material, *k, 20_000),
        ));
    }
    let n = pots.len();
    let eq_ns = time_per_call(20 * n, |i| {
        black_box(equilibria_of(&cone, black_box(&pots[i % n])));
    });
    table.push(WorkPrecisionRow {
        method: format!("general-D quartic+newton (d13={GENERAL_D13}, d23={GENERAL_D23})"),
        tolerance: 0.0,
        ns_per_call: eq_ns,
        max_error_rad: err,
    });
    let ks = tracker_path(&act);
    let mut tr = QuasiStaticTracker::at_global_minimum(cone, ks[0]);
    let mut track_err: f64 = 0.0;
    for (i, k) in ks.iter().enumerate().skip(1) {
        let th = tr.step(*k).theta_unwrapped;
        if i % 97 == 0 {
            let p = Potential::from_voigt(&cone, *k);
            let (_, phi) = cone.cylinder(p.kappa_m(th), th);
            let r = reference_axes(&material, *k, 20_000);
            let e = r
                .iter()
                .map(|&x| axis_dist(x, phi))
                .fold(std::f64::consts::FRAC_PI_2, f64::min);
            track_err = track_err.max(e);
        }
    }
    let step_ns = tracker_step_ns(cone, &ks);
    table.push(WorkPrecisionRow {
        method: "general-D tracker step (1 kHz, pi/30)".into(),
        tolerance: crate::model::tracker::FOLD_RESOLUTION,
        ns_per_call: step_ns,
        max_error_rad: track_err,
    });
    (eq_ns, step_ns, err.max(track_err))
}

/// Tick rate vs waveform hold error vs trajectory error at ω = π/30, V̄ = 1500 V.
fn loop_rate_table(act: &CardioidActuation) -> Vec<LoopRateRow> {
    let rate = std::f64::consts::PI / 30.0;
    let amp = 1500.0;
    let duration = TAU / rate;
    let track = |hz: f64| -> Vec<f64> {
        let n = (duration * hz).round() as usize;
        let mut tr = QuasiStaticTracker::at_global_minimum(act.cone, act.kbar(amp, 0.0));
        let mut v = Vec::with_capacity(n + 1);
        v.push(tr.theta_unwrapped());
        for i in 1..=n {
            v.push(tr.step(act.kbar(amp, rate * i as f64 / hz)).theta_unwrapped);
        }
        v
    };
    let ref_hz = 100_000.0;
    let reference = track(ref_hz);
    [100.0, 250.0, 1000.0, 5000.0]
        .into_iter()
        .map(|hz| {
            let th = track(hz);
            // The held waveform lags the continuous one by up to one tick: V̄/2·ω/f.
            let hold = (0..2000)
                .map(|j| {
                    let t = rate * (j as f64 + 0.5) / hz;
                    let held = crate::model::piezo::cardioid_volts(amp, rate * j as f64 / hz);
                    let cont = crate::model::piezo::cardioid_volts(amp, t + rate * 0.5 / hz);
                    (0..3)
                        .map(|c| (held[c] - cont[c]).abs())
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
            // θ held between ticks against the fine reference.
            let stride = (ref_hz / hz).round() as usize;
            let mut err: f64 = 0.0;
            for (j, r) in reference.iter().enumerate() {
                let k = (j / stride).min(th.len() - 1);
                err = err.max((th[k] - r).abs());
            }
            LoopRateRow {
                rate_hz: hz,
                waveform_hold_error_v: hold,
                trajectory_error_rad: err,
            }
        })
        .collect()
}
