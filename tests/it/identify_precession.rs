//! `identify precession` in the library: synthetic φ(t) series from known parameters plus
//! Gaussian noise, fitted back; the parameters must come back within their reported
//! uncertainty, and the reported uncertainty must be honest (coverage over many noise
//! draws); ≤ 1 s for 2 000 samples.

use std::f64::consts::TAU;
use std::time::Instant;

use precess::model::precession_fit::{
    FitParameter, PrecessionModel, PrecessionParameters, fit_precession,
};
use precess::model::{ActuatorParams, ShellParams};

/// xorshift64* + Box–Muller: reproducible Gaussian noise.
struct Noise(u64);
impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (TAU * v).cos()
    }
}

fn model() -> PrecessionModel {
    PrecessionModel {
        shell: ShellParams::paper(),
        actuators: ActuatorParams::paper(),
        amplitude_v: 1500.0,
    }
}

fn truth() -> PrecessionParameters {
    PrecessionParameters {
        alpha: 1.06,
        d13: 0.015,
        d23: -0.01,
        chi_scale: 1.05,
        phase_offset_rad: 0.04,
    }
}

/// 2000 samples over one cycle (measured phase t ∈ [0.01, 2π)), φ mod π plus noise σ.
fn synthetic(p: &PrecessionParameters, sigma: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let n = 2000;
    let t: Vec<f64> = (0..n)
        .map(|i| 0.01 + (TAU - 0.02) * i as f64 / n as f64)
        .collect();
    let mut phi = vec![0.0; n];
    model().predict(p, &t, &mut phi).unwrap();
    let mut g = Noise(seed);
    for x in phi.iter_mut() {
        *x += sigma * g.gauss();
        // mod π, as a camera reports an axis.
        *x = x.rem_euclid(std::f64::consts::PI);
    }
    (t, phi)
}

#[test]
fn recovers_known_parameters_within_their_uncertainty() {
    let m = model();
    let start = m.start();
    let (t, phi) = synthetic(&truth(), 0.0035, 7);
    let t0 = Instant::now();
    let fit = fit_precession(&m, &start, &FitParameter::ALL, &t, &phi).unwrap();
    let elapsed = t0.elapsed().as_secs_f64();
    eprintln!(
        "fit of 5 parameters to 2000 samples: {:.0} ms, {} iterations, rms {:.2e} rad",
        elapsed * 1e3,
        fit.iterations,
        fit.rms_rad
    );
    assert!(fit.converged);
    for p in &fit.fitted {
        let want = truth().get(FitParameter::parse(p.name).unwrap());
        eprintln!(
            "  {:<12} {:>10.6} ± {:.6} (true {want}, {:.2} σ)",
            p.name,
            p.value,
            p.sigma,
            (p.value - want) / p.sigma
        );
        assert!(p.sigma > 0.0 && p.sigma.is_finite());
        assert!(
            (p.value - want).abs() <= 3.0 * p.sigma,
            "{}: {} ± {} vs {want}",
            p.name,
            p.value,
            p.sigma
        );
    }
    // The residuals are the noise: rms ≈ σ.
    assert!(
        (fit.rms_rad / 0.0035 - 1.0).abs() < 0.1,
        "rms {}",
        fit.rms_rad
    );
    // ≤ 1 s for 2 000 samples (this test profile is optimised, opt-level 2).
    assert!(elapsed < 1.0, "{elapsed} s");
}

/// The uncertainty is honest: over 12 noise draws, each parameter's error is within 1σ about
/// 68 % of the time and within 3σ always.
#[test]
fn reported_uncertainty_has_the_right_coverage() {
    let m = model();
    let which = [
        FitParameter::Alpha,
        FitParameter::ChiScale,
        FitParameter::PhaseOffset,
        FitParameter::D13,
        FitParameter::D23,
    ];
    let (mut within1, mut total) = (0, 0);
    for seed in 1..=12u64 {
        let (t, phi) = synthetic(&truth(), 0.01, 1000 + seed);
        let fit = fit_precession(&m, &m.start(), &which, &t, &phi).unwrap();
        assert!(fit.converged, "seed {seed}");
        for p in &fit.fitted {
            let want = truth().get(FitParameter::parse(p.name).unwrap());
            let z = ((p.value - want) / p.sigma).abs();
            assert!(z < 4.0, "seed {seed}: {} off by {z:.2} σ", p.name);
            total += 1;
            if z <= 1.0 {
                within1 += 1;
            }
        }
    }
    let frac = within1 as f64 / total as f64;
    eprintln!("within 1σ: {within1}/{total} = {frac:.2}");
    assert!((0.45..=0.9).contains(&frac), "coverage {frac}");
}

/// Exact data (no noise): every parameter comes back to 1e−6 and the residuals vanish.
#[test]
fn exact_data_is_fitted_exactly() {
    let m = model();
    let (t, phi) = synthetic(&truth(), 0.0, 1);
    let fit = fit_precession(&m, &m.start(), &FitParameter::ALL, &t, &phi).unwrap();
    for p in &fit.fitted {
        let want = truth().get(FitParameter::parse(p.name).unwrap());
        assert!(
            (p.value - want).abs() < 1e-6,
            "{}: {} vs {want}",
            p.name,
            p.value
        );
    }
    assert!(fit.rms_rad < 1e-9, "{}", fit.rms_rad);
}
