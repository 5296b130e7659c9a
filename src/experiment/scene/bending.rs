//! The bending test of Fig. 7c (see the module doc of [`super`] and `docs/identify-and-scenes.md`).

use serde::Serialize;

use crate::model::Potential;
use crate::model::equilibria::{Equilibria, equilibria_of};
use crate::model::geometry::{POINT_A_PSI_RAD, peripheral_displacement_m};
use crate::model::threshold::CardioidActuation;
use crate::model::tracker::QuasiStaticTracker;

use super::{POINT_A_DESCRIPTION, SceneError, SceneOutput, SceneSetup, series, unwrap_axis};
use crate::experiment::svg::Panel;
/// Options of [`bending_test`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BendingTestOptions {
    /// Largest V̄, V (the paper: 1500).
    pub v_max_v: f64,
    /// Voltage steps from 0 to `v_max_v`.
    pub steps: usize,
}

impl Default for BendingTestOptions {
    fn default() -> Self {
        Self {
            v_max_v: 1500.0,
            steps: 150,
        }
    }
}

/// Summary of the bending test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BendingTestSummary {
    /// `bending-test`.
    pub scene: &'static str,
    /// Which point A is.
    pub point_a: &'static str,
    /// V̄ range end, V.
    pub v_max_v: f64,
    /// Voltage steps.
    pub steps: usize,
    /// w_A at V̄ = 0, m.
    pub w_a_start_m: f64,
    /// w_A at V̄ = v_max, m.
    pub w_a_end_m: f64,
    /// w_A(v_max) − w_A(0), m.
    pub dw_a_m: f64,
    /// max |w_A − w_A(0)| over the sweep, m.
    pub max_abs_dw_a_m: f64,
    /// k at V̄ = 0 and at v_max, 1/m.
    pub k_start_per_m: f64,
    /// k at v_max, 1/m.
    pub k_end_per_m: f64,
    /// φ at v_max, rad.
    pub phi_end_rad: f64,
    /// Snap-throughs during the sweep.
    pub snaps: usize,
    /// V̄ of the first snap-through (the tracked configuration (a) folds and the shell
    /// switches), V; None if it bends all the way.
    pub first_snap_v: Option<f64>,
    /// w_A − w_A(0) just before the first snap (the bending range of the test), m.
    pub dw_a_before_snap_m: Option<f64>,
}

/// The bending test of Fig. 7c.
#[derive(Debug, Clone, PartialEq)]
pub struct BendingTest {
    /// V̄, V.
    pub v_bar_v: Vec<f64>,
    /// θ (unwrapped), rad.
    pub theta_rad: Vec<f64>,
    /// Curvature magnitude k, 1/m.
    pub k_per_m: Vec<f64>,
    /// Axis φ, rad.
    pub phi_rad: Vec<f64>,
    /// Displacement of point A, m.
    pub w_a_m: Vec<f64>,
    /// Summary.
    pub summary: BendingTestSummary,
}

/// θ of configuration (a): the stable equilibrium with φ = 0 (θ = π for β = 1), the one
/// whose axis is closest to x₁.
fn configuration_a_theta(act: &CardioidActuation, kbar: [f64; 3]) -> Result<f64, SceneError> {
    let pot = Potential::from_voigt(&act.cone, kbar);
    match equilibria_of(&act.cone, &pot) {
        Equilibria::Neutral { .. } => Err(SceneError::NoConfigurationA(
            "the shell is neutral (alpha = 1, beta = 1): every axis is an equilibrium",
        )),
        Equilibria::Isolated(roots) => roots
            .as_slice()
            .iter()
            .filter(|e| e.stable)
            .min_by(|a, b| a.phi.abs().total_cmp(&b.phi.abs()))
            .map(|e| e.theta)
            .ok_or(SceneError::NoConfigurationA("no stable equilibrium")),
    }
}

/// V1 = 0, V2 = V3 = V̄ from configuration (a), quasi-static tracking.
pub fn bending_test(
    setup: &SceneSetup,
    opts: &BendingTestOptions,
) -> Result<BendingTest, SceneError> {
    if !(opts.v_max_v.is_finite() && opts.v_max_v > 0.0) {
        return Err(SceneError::InvalidOption {
            name: "v_max_v",
            value: opts.v_max_v,
            reason: "must be > 0",
        });
    }
    let steps = opts.steps.max(1);
    let act = CardioidActuation::new(&setup.shell, &setup.actuators);
    let kbar = |v: f64| act.piezo.kbar_voigt([0.0, v, v]);
    let theta0 = configuration_a_theta(&act, kbar(0.0))?;
    let mut tr = QuasiStaticTracker::new(act.cone, kbar(0.0), theta0);
    let l = setup.shell.radius_m;
    let n = steps + 1;
    let mut out = BendingTest {
        v_bar_v: Vec::with_capacity(n),
        theta_rad: Vec::with_capacity(n),
        k_per_m: Vec::with_capacity(n),
        phi_rad: Vec::with_capacity(n),
        w_a_m: Vec::with_capacity(n),
        summary: BendingTestSummary {
            scene: "bending-test",
            point_a: POINT_A_DESCRIPTION,
            v_max_v: opts.v_max_v,
            steps,
            w_a_start_m: 0.0,
            w_a_end_m: 0.0,
            dw_a_m: 0.0,
            max_abs_dw_a_m: 0.0,
            k_start_per_m: 0.0,
            k_end_per_m: 0.0,
            phi_end_rad: 0.0,
            snaps: 0,
            first_snap_v: None,
            dw_a_before_snap_m: None,
        },
    };
    for i in 0..n {
        let v = opts.v_max_v * i as f64 / steps as f64;
        let kb = kbar(v);
        let theta = if i == 0 {
            tr.theta_unwrapped()
        } else {
            let s = tr.step(kb);
            out.summary.snaps += s.snap_count as usize;
            if let (Some(snap), None) = (s.snap, out.summary.first_snap_v) {
                let dv = opts.v_max_v / steps as f64;
                out.summary.first_snap_v = Some(v - dv + snap.fraction * dv);
                out.summary.dw_a_before_snap_m = out.w_a_m.last().map(|w| w - out.w_a_m[0]);
            }
            s.theta_unwrapped
        };
        let pot = Potential::from_voigt(&act.cone, kb);
        let (k, phi) = act.cone.cylinder(pot.kappa_m(theta), theta);
        let phi = unwrap_axis(out.phi_rad.last().copied(), phi);
        out.v_bar_v.push(v);
        out.theta_rad.push(theta);
        out.k_per_m.push(k);
        out.phi_rad.push(phi);
        out.w_a_m
            .push(peripheral_displacement_m(k, phi, l, POINT_A_PSI_RAD));
    }
    let w0 = out.w_a_m[0];
    let s = &mut out.summary;
    s.w_a_start_m = w0;
    s.w_a_end_m = *out.w_a_m.last().expect("non-empty");
    s.dw_a_m = s.w_a_end_m - w0;
    s.max_abs_dw_a_m = out.w_a_m.iter().map(|w| (w - w0).abs()).fold(0.0, f64::max);
    s.k_start_per_m = out.k_per_m[0];
    s.k_end_per_m = *out.k_per_m.last().expect("non-empty");
    s.phi_end_rad = *out.phi_rad.last().expect("non-empty");
    Ok(out)
}

impl SceneOutput for BendingTest {
    fn name(&self) -> &'static str {
        "bending-test"
    }
    fn columns(&self) -> &'static [&'static str] {
        &[
            "v_bar_v",
            "theta_rad",
            "k_per_m",
            "phi_rad",
            "w_a_m",
            "dw_a_m",
        ]
    }
    fn rows(&self) -> Vec<Vec<f64>> {
        let w0 = self.summary.w_a_start_m;
        (0..self.v_bar_v.len())
            .map(|i| {
                vec![
                    self.v_bar_v[i],
                    self.theta_rad[i],
                    self.k_per_m[i],
                    self.phi_rad[i],
                    self.w_a_m[i],
                    self.w_a_m[i] - w0,
                ]
            })
            .collect()
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::to_value(&self.summary).expect("serialisable")
    }
    fn panels(&self) -> Vec<Panel> {
        let w0 = self.summary.w_a_start_m;
        let dw_mm: Vec<f64> = self.w_a_m.iter().map(|w| (w - w0) * 1e3).collect();
        let snap = self
            .summary
            .first_snap_v
            .map(|v| format!(", snap to (b) at {v:.0} V"))
            .unwrap_or_default();
        vec![Panel {
            title: format!("Bending test: V1 = 0, V2 = V3 = V from configuration (a){snap}"),
            x_label: "V [V]".into(),
            y_label: "w_A - w_A(0) [mm]".into(),
            series: vec![series("UC model, point A", &self.v_bar_v, &dw_mm)],
        }]
    }
}
