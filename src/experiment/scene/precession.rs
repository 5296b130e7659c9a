//! The precession scene of Fig. 9b (see the module doc of [`super`]).

use std::f64::consts::TAU;

use serde::Serialize;

use crate::model::Potential;
use crate::model::geometry::{POINT_A_PSI_RAD, peripheral_displacement_m};
use crate::model::threshold::CardioidActuation;
use crate::model::tracker::QuasiStaticTracker;

use super::{POINT_A_DESCRIPTION, SceneError, SceneOutput, SceneSetup, series, unwrap_axis};
use crate::experiment::svg::Panel;
/// Options of [`precession`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrecessionOptions {
    /// Phase steps over the cycle.
    pub steps: usize,
}

impl Default for PrecessionOptions {
    fn default() -> Self {
        Self { steps: 3600 }
    }
}

/// A snap-through of the tracked cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SnapSummary {
    /// Phase of the fold, rad.
    pub t_rad: f64,
    /// Δθ, rad.
    pub dtheta_rad: f64,
}

/// Summary of the precession scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrecessionSummary {
    /// `precession`.
    pub scene: &'static str,
    /// Which point A is.
    pub point_a: &'static str,
    /// V̄, V.
    pub amplitude_v: f64,
    /// Phase steps.
    pub steps: usize,
    /// θ(2π) − θ(0), rad.
    pub rotation_theta_rad: f64,
    /// φ(2π) − φ(0) (unwrapped), rad.
    pub rotation_phi_rad: f64,
    /// Snap-throughs.
    pub snaps: Vec<SnapSummary>,
    /// min w_A over the cycle, m.
    pub w_a_min_m: f64,
    /// max w_A over the cycle, m.
    pub w_a_max_m: f64,
    /// max − min of w_A: the travel of the peripheral point (paper: 3.2 cm), m.
    pub travel_m: f64,
    /// Whether D is orthotropic: the CSV's `theta_paper_rad` is then π − θ, else 2φ.
    pub orthotropic: bool,
}

/// One tracked cardioid cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Precession {
    /// Phase t, rad.
    pub t_rad: Vec<f64>,
    /// θ (unwrapped), rad.
    pub theta_rad: Vec<f64>,
    /// φ (unwrapped mod π), rad.
    pub phi_rad: Vec<f64>,
    /// k, 1/m.
    pub k_per_m: Vec<f64>,
    /// Displacement of point A, m.
    pub w_a_m: Vec<f64>,
    /// Summary.
    pub summary: PrecessionSummary,
}

/// One cycle of eq:cardioids at `setup.amplitude_v`, from the global minimum at t = 0.
pub fn precession(setup: &SceneSetup, opts: &PrecessionOptions) -> Result<Precession, SceneError> {
    let v = setup.amplitude_v;
    if !(v.is_finite() && v > 0.0) {
        return Err(SceneError::InvalidOption {
            name: "waveform.amplitude_v",
            value: v,
            reason: "must be > 0",
        });
    }
    let steps = opts.steps.max(1);
    let act = CardioidActuation::new(&setup.shell, &setup.actuators);
    let mut tr = QuasiStaticTracker::at_global_minimum(act.cone, act.kbar(v, 0.0));
    let l = setup.shell.radius_m;
    let n = steps + 1;
    let mut out = Precession {
        t_rad: Vec::with_capacity(n),
        theta_rad: Vec::with_capacity(n),
        phi_rad: Vec::with_capacity(n),
        k_per_m: Vec::with_capacity(n),
        w_a_m: Vec::with_capacity(n),
        summary: PrecessionSummary {
            scene: "precession",
            point_a: POINT_A_DESCRIPTION,
            amplitude_v: v,
            steps,
            rotation_theta_rad: 0.0,
            rotation_phi_rad: 0.0,
            snaps: Vec::new(),
            w_a_min_m: 0.0,
            w_a_max_m: 0.0,
            travel_m: 0.0,
            orthotropic: act.cone.is_orthotropic(),
        },
    };
    let dt = TAU / steps as f64;
    for i in 0..n {
        let t = TAU * i as f64 / steps as f64;
        let kb = act.kbar(v, t);
        let theta = if i == 0 {
            tr.theta_unwrapped()
        } else {
            let s = tr.step(kb);
            if let Some(snap) = s.snap {
                out.summary.snaps.push(SnapSummary {
                    t_rad: t - dt + snap.fraction * dt,
                    dtheta_rad: snap.dtheta(),
                });
            }
            s.theta_unwrapped
        };
        let pot = Potential::from_voigt(&act.cone, kb);
        let (k, phi) = act.cone.cylinder(pot.kappa_m(theta), theta);
        let phi = unwrap_axis(out.phi_rad.last().copied(), phi);
        out.t_rad.push(t);
        out.theta_rad.push(theta);
        out.phi_rad.push(phi);
        out.k_per_m.push(k);
        out.w_a_m
            .push(peripheral_displacement_m(k, phi, l, POINT_A_PSI_RAD));
    }
    let s = &mut out.summary;
    s.rotation_theta_rad = out.theta_rad[n - 1] - out.theta_rad[0];
    s.rotation_phi_rad = out.phi_rad[n - 1] - out.phi_rad[0];
    s.w_a_min_m = out.w_a_m.iter().copied().fold(f64::INFINITY, f64::min);
    s.w_a_max_m = out.w_a_m.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    s.travel_m = s.w_a_max_m - s.w_a_min_m;
    Ok(out)
}

impl SceneOutput for Precession {
    fn name(&self) -> &'static str {
        "precession"
    }
    fn columns(&self) -> &'static [&'static str] {
        &[
            "t_rad",
            "theta_rad",
            "phi_rad",
            "k_per_m",
            "w_a_m",
            "theta_paper_rad",
        ]
    }
    fn rows(&self) -> Vec<Vec<f64>> {
        (0..self.t_rad.len())
            .map(|i| {
                vec![
                    self.t_rad[i],
                    self.theta_rad[i],
                    self.phi_rad[i],
                    self.k_per_m[i],
                    self.w_a_m[i],
                    // The paper's plotted angle (0 → 2π): π − θ, or 2φ for a non-orthotropic D
                    // (see scene::branches).
                    if self.summary.orthotropic {
                        std::f64::consts::PI - self.theta_rad[i]
                    } else {
                        2.0 * self.phi_rad[i]
                    },
                ]
            })
            .collect()
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::to_value(&self.summary).expect("serialisable")
    }
    fn panels(&self) -> Vec<Panel> {
        let w_cm: Vec<f64> = self.w_a_m.iter().map(|w| w * 1e2).collect();
        vec![
            Panel {
                title: format!(
                    "Precession over one cycle at {} V (quasi-static)",
                    self.summary.amplitude_v
                ),
                x_label: "phase t [rad]".into(),
                y_label: "angle [rad]".into(),
                series: vec![
                    series("theta", &self.t_rad, &self.theta_rad),
                    series("phi", &self.t_rad, &self.phi_rad),
                ],
            },
            Panel {
                title: format!(
                    "Displacement of point A: travel {:.2} cm",
                    self.summary.travel_m * 1e2
                ),
                x_label: "phase t [rad]".into(),
                y_label: "w_A [cm]".into(),
                series: vec![series("w_A", &self.t_rad, &w_cm)],
            },
        ]
    }
}
