//! Identification from a measured precession (`precess identify precession`): the axis
//! angle φ(t) the camera sees (the paper's ImageJ output, an axis: known mod π) fitted by
//! least squares with the quasi-static model of the cardioid cycle.
//!
//! The model of one sample: the shell of the config with α, d13, d23 replaced by the
//! parameters, both MFC couplings χ₁, χ₂ multiplied by `chi_scale`, driven by eq:cardioids
//! at amplitude V̄ and phase `t + phase_offset`; the quasi-static tracker starts in the global
//! minimum at the first sample's phase and follows the branch through every sample (the
//! tracker subdivides as it needs, so the samples may be sparse). The residual of sample i is
//! `φ_model(tᵢ) − φᵢ` wrapped to (−π/2, π/2] (both are axes). Levenberg–Marquardt
//! ([`super::fit`]) with a central-difference Jacobian; σ from the Jacobian at the solution.
//!
//! The couplings enter through the piezo map, so d13, d23 also rotate the actuation
//! (χ̄ → D̂⁻¹D̂₀χ̄, see [`super::piezo::PiezoMap::new`]); they are what the paper invokes for
//! "θ > π at t = π" in its Fig. 9b.

use std::f64::consts::PI;

use super::Potential;
use super::fit::{FitError, LmOptions, levenberg_marquardt};
use super::params::{ActuatorParams, Material, ModelError, ShellParams};
use super::threshold::CardioidActuation;
use super::tracker::QuasiStaticTracker;

/// A parameter the fit may adjust.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FitParameter {
    /// α (`[shell] alpha`).
    Alpha,
    /// D13/D (`[shell] d13`).
    D13,
    /// D23/D (`[shell] d23`).
    D23,
    /// Multiplier of χ₁ and χ₂ (`[actuators]`).
    ChiScale,
    /// Offset added to the measured phase, rad.
    PhaseOffset,
}

impl FitParameter {
    /// All, in the order of `--fit`'s default.
    pub const ALL: [FitParameter; 5] = [
        FitParameter::Alpha,
        FitParameter::D13,
        FitParameter::D23,
        FitParameter::ChiScale,
        FitParameter::PhaseOffset,
    ];

    /// The name used by `--fit` and in the output.
    pub fn name(self) -> &'static str {
        match self {
            FitParameter::Alpha => "alpha",
            FitParameter::D13 => "d13",
            FitParameter::D23 => "d23",
            FitParameter::ChiScale => "chi_scale",
            FitParameter::PhaseOffset => "phase_offset",
        }
    }

    /// Parses a name.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Central-difference step of the Jacobian.
    fn step(self) -> f64 {
        1e-6
    }
}

/// Values of every parameter of the precession model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrecessionParameters {
    /// α.
    pub alpha: f64,
    /// d13.
    pub d13: f64,
    /// d23.
    pub d23: f64,
    /// χ multiplier.
    pub chi_scale: f64,
    /// Phase offset, rad.
    pub phase_offset_rad: f64,
}

impl PrecessionParameters {
    /// The value of one parameter.
    pub fn get(&self, p: FitParameter) -> f64 {
        match p {
            FitParameter::Alpha => self.alpha,
            FitParameter::D13 => self.d13,
            FitParameter::D23 => self.d23,
            FitParameter::ChiScale => self.chi_scale,
            FitParameter::PhaseOffset => self.phase_offset_rad,
        }
    }

    /// Sets one parameter.
    pub fn set(&mut self, p: FitParameter, v: f64) {
        match p {
            FitParameter::Alpha => self.alpha = v,
            FitParameter::D13 => self.d13 = v,
            FitParameter::D23 => self.d23 = v,
            FitParameter::ChiScale => self.chi_scale = v,
            FitParameter::PhaseOffset => self.phase_offset_rad = v,
        }
    }
}

/// The shell, actuators and amplitude the parameters act on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrecessionModel {
    /// The shell (its α, d13, d23 are the starting values).
    pub shell: ShellParams,
    /// The actuators (χ at chi_scale = 1).
    pub actuators: ActuatorParams,
    /// V̄, V.
    pub amplitude_v: f64,
}

/// An axis difference wrapped to (−π/2, π/2].
#[inline]
pub fn wrap_axis(d: f64) -> f64 {
    let w = d - PI * (d / PI).round();
    if w <= -PI / 2.0 { w + PI } else { w }
}

impl PrecessionModel {
    /// The starting values: the config's α, d13, d23, chi_scale = 1, no phase offset.
    pub fn start(&self) -> PrecessionParameters {
        let m = self.shell.material;
        PrecessionParameters {
            alpha: m.alpha,
            d13: m.d13,
            d23: m.d23,
            chi_scale: 1.0,
            phase_offset_rad: 0.0,
        }
    }

    /// The cardioid actuation at these parameters (errors name the parameter out of range).
    pub fn actuation(&self, p: &PrecessionParameters) -> Result<CardioidActuation, ModelError> {
        let m = self.shell.material;
        let material = Material::with_coupling(m.nu, m.beta, p.alpha, p.d13, p.d23)?;
        if !(p.chi_scale.is_finite() && p.chi_scale > 0.0) {
            return Err(ModelError::InvalidParameter {
                name: "chi_scale",
                value: p.chi_scale,
                condition: "must be > 0",
            });
        }
        if !p.phase_offset_rad.is_finite() {
            return Err(ModelError::InvalidParameter {
                name: "phase_offset",
                value: p.phase_offset_rad,
                condition: "must be finite",
            });
        }
        let a = &self.actuators;
        let act = ActuatorParams::new(
            a.chi1_per_v_m * p.chi_scale,
            a.chi2_per_v_m * p.chi_scale,
            a.directions_rad,
        )?;
        let shell = ShellParams {
            material,
            ..self.shell
        };
        Ok(CardioidActuation::new(&shell, &act))
    }

    /// φ of the quasi-static shell at each phase `t_rad` (increasing), rad, in (−π/2, π/2].
    pub fn predict(
        &self,
        p: &PrecessionParameters,
        t_rad: &[f64],
        phi_out: &mut [f64],
    ) -> Result<(), ModelError> {
        let act = self.actuation(p)?;
        let v = self.amplitude_v;
        let Some(&t0) = t_rad.first() else {
            return Ok(());
        };
        let mut tr =
            QuasiStaticTracker::at_global_minimum(act.cone, act.kbar(v, t0 + p.phase_offset_rad));
        for (i, (&t, out)) in t_rad.iter().zip(phi_out.iter_mut()).enumerate() {
            let kb = act.kbar(v, t + p.phase_offset_rad);
            let theta = if i == 0 {
                tr.theta_unwrapped()
            } else {
                tr.step(kb).theta_unwrapped
            };
            let pot = Potential::from_voigt(&act.cone, kb);
            let (_, phi) = act.cone.cylinder(pot.kappa_m(theta), theta);
            *out = wrap_axis(phi);
        }
        Ok(())
    }
}

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FittedParameter {
    /// Its name.
    pub name: &'static str,
    /// The value at the minimum.
    pub value: f64,
    /// 1-σ uncertainty (from the Jacobian).
    pub sigma: f64,
    /// The starting value.
    pub start: f64,
}

/// The result of [`fit_precession`].
#[derive(Debug, Clone, PartialEq)]
pub struct PrecessionFit {
    /// The fitted parameters, in the order asked.
    pub fitted: Vec<FittedParameter>,
    /// All parameter values at the minimum (fixed ones as given).
    pub values: PrecessionParameters,
    /// The correlation matrix of the fitted parameters.
    pub correlation: Vec<Vec<f64>>,
    /// Residuals φ_model − φ (wrapped), rad.
    pub residuals_rad: Vec<f64>,
    /// φ of the fitted model, rad (mod π, in (−π/2, π/2]).
    pub model_phi_rad: Vec<f64>,
    /// RMS residual, rad.
    pub rms_rad: f64,
    /// Largest |residual|, rad.
    pub max_abs_residual_rad: f64,
    /// LM iterations.
    pub iterations: usize,
    /// Whether LM met its tolerance.
    pub converged: bool,
}

/// Fits `which` (distinct) to the measured series (t increasing, φ any real: used mod π),
/// starting from `start`.
pub fn fit_precession(
    model: &PrecessionModel,
    start: &PrecessionParameters,
    which: &[FitParameter],
    t_rad: &[f64],
    phi_rad: &[f64],
) -> Result<PrecessionFit, FitError> {
    let m = t_rad.len().min(phi_rad.len());
    let x0: Vec<f64> = which.iter().map(|&p| start.get(p)).collect();
    let h: Vec<f64> = which.iter().map(|p| p.step()).collect();
    let names: Vec<&str> = which.iter().map(|p| p.name()).collect();
    let mut pred = vec![0.0; m];
    let residuals = |x: &[f64], r: &mut [f64]| -> Result<(), ModelError> {
        let mut p = *start;
        for (&w, &v) in which.iter().zip(x) {
            p.set(w, v);
        }
        model.predict(&p, &t_rad[..m], &mut pred)?;
        for i in 0..m {
            r[i] = wrap_axis(pred[i] - phi_rad[i]);
        }
        Ok(())
    };
    let res = levenberg_marquardt(residuals, &x0, &h, m, &names, &LmOptions::default())?;
    let mut values = *start;
    for (&w, &v) in which.iter().zip(&res.x) {
        values.set(w, v);
    }
    let mut model_phi = vec![0.0; m];
    model
        .predict(&values, &t_rad[..m], &mut model_phi)
        .map_err(|e| FitError::BadStart(e.to_string()))?;
    let rms = (res.cost / m as f64).sqrt();
    let max_abs = res.residuals.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    Ok(PrecessionFit {
        fitted: which
            .iter()
            .zip(res.x.iter().zip(&res.sigma))
            .map(|(&p, (&value, &sigma))| FittedParameter {
                name: p.name(),
                value,
                sigma,
                start: start.get(p),
            })
            .collect(),
        values,
        correlation: res.correlation,
        residuals_rad: res.residuals,
        model_phi_rad: model_phi,
        rms_rad: rms,
        max_abs_residual_rad: max_abs,
        iterations: res.iterations,
        converged: res.converged,
    })
}
