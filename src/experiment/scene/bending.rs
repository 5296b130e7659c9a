//! The bending test of Fig. 7c as the paper measured it: V1 = 0, V2 = V3 = V̄ over
//! [0, v_max], quasi-static, from **both** stable configurations, because the paper
//! contradicts itself on which one is (a):
//!
//! - reading (a) of §5a: configuration (a) has φ = 0 (θ = π for β = 1), point A on the x₁
//!   axis at its curved end. V2 = V3 flatten x₁ (χ₁ < 0): the tracked shell loses (a) at a
//!   fold and snaps to (b), where A lies on the straight generator. The θ = π branch is
//!   followed past the fold as an equilibrium of the paper's equation (G = 0) with its
//!   stability marked (the sign of U''); the fold voltage is where U'' = 0 on it;
//! - reading (b) of the Appendix: eq:Utot's load term puts the loaded configuration at θ = 0,
//!   i.e. φ = π/2; tracked from there, w is read at that configuration's curved end
//!   (ψ = φ = π/2).
//!
//! The summary has a table of Δw against the paper's ~2 mm; `docs/identify-and-scenes.md`
//! says which reading reproduces Fig. 7c and why.

use std::f64::consts::{FRAC_PI_2, PI};

use serde::Serialize;

use crate::experiment::svg::Panel;
use crate::model::equilibria::{Equilibria, Equilibrium, equilibria_of};
use crate::model::geometry::{POINT_A_PSI_RAD, peripheral_displacement_m};
use crate::model::threshold::CardioidActuation;
use crate::model::tracker::QuasiStaticTracker;
use crate::model::{Potential, wrap_tau};

use super::{
    POINT_A_DESCRIPTION, SceneError, SceneOutput, SceneSetup, colored, series, unwrap_axis,
};

/// The paper's measured and UC bending range at 1500 V (Fig. 7c; "of the order of 2 mm" in
/// the conclusions), m.
pub const PAPER_BENDING_DW_M: f64 = 2e-3;

/// Description of the point read in reading (b).
pub const POINT_B_END_DESCRIPTION: &str = "peripheral point at the curved end of the \
    configuration started from (psi = its phi at 0 V, pi/2 for the paper's shell): where the \
    Appendix's loaded configuration theta = 0 has its largest displacement";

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

/// One row of the comparison table (Δw from the 0 V value), m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BendingTableRow {
    /// V̄, V.
    pub v_bar_v: f64,
    /// Reading (a), tracked (after the fold: the shell is in (b), A on the generator).
    pub dw_a_tracked_m: f64,
    /// Reading (a), the θ = π branch followed through the fold.
    pub dw_a_branch_m: f64,
    /// Whether that branch is stable (U'' > 0) at this voltage.
    pub branch_stable: bool,
    /// Reading (b), tracked, at its curved end.
    pub dw_b_end_m: f64,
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
    /// w_A at V̄ = 0, m (reading (a)).
    pub w_a_start_m: f64,
    /// w_A at V̄ = v_max, m (reading (a), tracked).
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
    /// Snap-throughs during the sweep (reading (a)).
    pub snaps: usize,
    /// V̄ of the first snap-through (the tracked configuration (a) folds and the shell
    /// switches), V; None if it bends all the way.
    pub first_snap_v: Option<f64>,
    /// w_A − w_A(0) just before the first snap (the bending range of the test), m.
    pub dw_a_before_snap_m: Option<f64>,
    /// V̄ where U'' = 0 on configuration (a)'s branch (bisection to 1e−6 V): the fold.
    pub fold_v: Option<f64>,
    /// Δw_A on the branch at the fold, m.
    pub fold_dw_a_m: Option<f64>,
    /// Δw_A on the branch at v_max (an unstable equilibrium past the fold), m.
    pub branch_dw_a_end_m: f64,
    /// Whether the branch is stable at v_max.
    pub branch_stable_end: bool,
    /// Reading (b): φ of the starting configuration at 0 V, rad.
    pub b_phi_start_rad: f64,
    /// Reading (b): which point is read.
    pub point_b_end: &'static str,
    /// Reading (b): w at its curved end at 0 V, m.
    pub b_w_end_start_m: f64,
    /// Reading (b): Δw at its curved end at v_max, m.
    pub b_dw_end_m: f64,
    /// Reading (b): snap-throughs.
    pub b_snaps: usize,
    /// The paper's bending range at 1500 V (Fig. 7c), m.
    pub paper_dw_m: f64,
    /// Δw against V̄ for the three curves, every 250 V and at the fold.
    pub table: Vec<BendingTableRow>,
}

/// The bending test of Fig. 7c, both readings.
#[derive(Debug, Clone, PartialEq)]
pub struct BendingTest {
    /// V̄, V.
    pub v_bar_v: Vec<f64>,
    /// Reading (a), tracked: θ (unwrapped), rad.
    pub theta_rad: Vec<f64>,
    /// Reading (a), tracked: curvature magnitude k, 1/m.
    pub k_per_m: Vec<f64>,
    /// Reading (a), tracked: axis φ, rad.
    pub phi_rad: Vec<f64>,
    /// Reading (a), tracked: displacement of point A, m.
    pub w_a_m: Vec<f64>,
    /// Reading (b), tracked: θ (unwrapped), rad.
    pub theta_b_rad: Vec<f64>,
    /// Reading (b): k, 1/m.
    pub k_b_per_m: Vec<f64>,
    /// Reading (b): φ, rad.
    pub phi_b_rad: Vec<f64>,
    /// Reading (b): w at its curved end, m.
    pub w_b_end_m: Vec<f64>,
    /// Configuration (a)'s branch through the fold: θ, rad.
    pub theta_branch_rad: Vec<f64>,
    /// The branch: w at point A, m.
    pub w_a_branch_m: Vec<f64>,
    /// The branch: U'' (per unit 2D).
    pub branch_d2u: Vec<f64>,
    /// The branch: U'' > 0.
    pub branch_stable: Vec<bool>,
    /// Summary.
    pub summary: BendingTestSummary,
}

fn axis_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(PI);
    d.min(PI - d)
}

/// The stable equilibrium whose axis is closest to `phi_rad` (configuration (a): φ = 0;
/// (b): φ = π/2).
fn configuration_with_axis(
    act: &CardioidActuation,
    kbar: [f64; 3],
    phi_rad: f64,
) -> Result<Equilibrium, SceneError> {
    let pot = Potential::from_voigt(&act.cone, kbar);
    match equilibria_of(&act.cone, &pot) {
        Equilibria::Neutral { .. } => Err(SceneError::NoConfigurationA(
            "the shell is neutral (alpha = 1, beta = 1): every axis is an equilibrium",
        )),
        Equilibria::Isolated(roots) => roots
            .as_slice()
            .iter()
            .filter(|e| e.stable)
            .min_by(|a, b| axis_distance(a.phi, phi_rad).total_cmp(&axis_distance(b.phi, phi_rad)))
            .copied()
            .ok_or(SceneError::NoConfigurationA("no stable equilibrium")),
    }
}

/// The equilibrium (stable or not) nearest `theta` on `kbar`: one step of following a
/// branch of G = 0 through a change of stability.
fn nearest_equilibrium(act: &CardioidActuation, kbar: [f64; 3], theta: f64) -> Option<Equilibrium> {
    let pot = Potential::from_voigt(&act.cone, kbar);
    let eqs = equilibria_of(&act.cone, &pot);
    let dist = |e: &Equilibrium| {
        let d = (e.theta - wrap_tau(theta)).rem_euclid(std::f64::consts::TAU);
        d.min(std::f64::consts::TAU - d)
    };
    eqs.as_slice()
        .iter()
        .min_by(|a, b| dist(a).total_cmp(&dist(b)))
        .filter(|e| dist(e) < 0.5)
        .copied()
}

/// V1 = 0, V2 = V3 = V̄ from both configurations, quasi-static tracking, and configuration
/// (a)'s branch through its fold.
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
    let eq_a = configuration_with_axis(&act, kbar(0.0), 0.0)?;
    let eq_b = configuration_with_axis(&act, kbar(0.0), FRAC_PI_2)?;
    let mut tr = QuasiStaticTracker::new(act.cone, kbar(0.0), eq_a.theta);
    let mut tr_b = QuasiStaticTracker::new(act.cone, kbar(0.0), eq_b.theta);
    let psi_b = eq_b.phi;
    let l = setup.shell.radius_m;
    let n = steps + 1;
    let dv = opts.v_max_v / steps as f64;
    let mut out = BendingTest::with_capacity(n, BendingTestSummary::new(opts, steps, psi_b));
    let mut branch = eq_a;
    let mut fold_bracket = None;
    for i in 0..n {
        let v = opts.v_max_v * i as f64 / steps as f64;
        let kb = kbar(v);
        let (theta, theta_b) = if i == 0 {
            (tr.theta_unwrapped(), tr_b.theta_unwrapped())
        } else {
            let s = tr.step(kb);
            out.summary.snaps += s.snap_count as usize;
            if let (Some(snap), None) = (s.snap, out.summary.first_snap_v) {
                out.summary.first_snap_v = Some(v - dv + snap.fraction * dv);
                out.summary.dw_a_before_snap_m = out.w_a_m.last().map(|w| w - out.w_a_m[0]);
            }
            let sb = tr_b.step(kb);
            out.summary.b_snaps += sb.snap_count as usize;
            (s.theta_unwrapped, sb.theta_unwrapped)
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
        let (kb_k, kb_phi) = act.cone.cylinder(pot.kappa_m(theta_b), theta_b);
        let kb_phi = unwrap_axis(out.phi_b_rad.last().copied(), kb_phi);
        out.theta_b_rad.push(theta_b);
        out.k_b_per_m.push(kb_k);
        out.phi_b_rad.push(kb_phi);
        out.w_b_end_m
            .push(peripheral_displacement_m(kb_k, kb_phi, l, psi_b));
        if i > 0
            && let Some(e) = nearest_equilibrium(&act, kb, branch.theta)
        {
            if branch.stable && !e.stable && fold_bracket.is_none() {
                fold_bracket = Some((v - dv, v, branch.theta));
            }
            branch = e;
        }
        out.theta_branch_rad.push(branch.theta);
        out.w_a_branch_m.push(peripheral_displacement_m(
            branch.k,
            branch.phi,
            l,
            POINT_A_PSI_RAD,
        ));
        out.branch_d2u.push(branch.d2u);
        out.branch_stable.push(branch.stable);
    }
    if let Some(bracket) = fold_bracket {
        let (fold_v, fold_w_a_m) = fold(&act, kbar, bracket, l);
        out.summary.fold_v = Some(fold_v);
        out.summary.fold_dw_a_m = fold_w_a_m.map(|w| w - out.w_a_m[0]);
    }
    out.summarize();
    out.summary.table = out.table(|fold_v| {
        let kb = kbar(fold_v);
        let mut trb = QuasiStaticTracker::new(act.cone, kbar(0.0), eq_b.theta);
        let th_b = trb.step(kb).theta_unwrapped;
        let pot = Potential::from_voigt(&act.cone, kb);
        let (k, phi) = act.cone.cylinder(pot.kappa_m(th_b), th_b);
        peripheral_displacement_m(k, phi, l, psi_b)
    });
    Ok(out)
}

/// The fold of configuration (a)'s branch, bracketed by `(lo, hi, θ at lo)` in V̄: where
/// U'' = 0 on it, by bisection to 1e−6 V; and w at point A on the branch just before it.
fn fold(
    act: &CardioidActuation,
    kbar: impl Fn(f64) -> [f64; 3],
    (mut lo, mut hi, theta_lo): (f64, f64, f64),
    radius_m: f64,
) -> (f64, Option<f64>) {
    let mut theta = theta_lo;
    while hi - lo > 1e-6 {
        let mid = 0.5 * (lo + hi);
        match nearest_equilibrium(act, kbar(mid), theta) {
            Some(e) if e.stable => {
                lo = mid;
                theta = e.theta;
            }
            _ => hi = mid,
        }
    }
    let w_a = nearest_equilibrium(act, kbar(lo), theta)
        .map(|e| peripheral_displacement_m(e.k, e.phi, radius_m, POINT_A_PSI_RAD));
    (0.5 * (lo + hi), w_a)
}

impl BendingTestSummary {
    /// The summary before the sweep: its set-up, every result zero or unknown.
    fn new(opts: &BendingTestOptions, steps: usize, b_phi_start_rad: f64) -> Self {
        Self {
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
            fold_v: None,
            fold_dw_a_m: None,
            branch_dw_a_end_m: 0.0,
            branch_stable_end: true,
            b_phi_start_rad,
            point_b_end: POINT_B_END_DESCRIPTION,
            b_w_end_start_m: 0.0,
            b_dw_end_m: 0.0,
            b_snaps: 0,
            paper_dw_m: PAPER_BENDING_DW_M,
            table: Vec::new(),
        }
    }
}

impl BendingTest {
    /// No samples yet, room for `n`.
    fn with_capacity(n: usize, summary: BendingTestSummary) -> Self {
        Self {
            v_bar_v: Vec::with_capacity(n),
            theta_rad: Vec::with_capacity(n),
            k_per_m: Vec::with_capacity(n),
            phi_rad: Vec::with_capacity(n),
            w_a_m: Vec::with_capacity(n),
            theta_b_rad: Vec::with_capacity(n),
            k_b_per_m: Vec::with_capacity(n),
            phi_b_rad: Vec::with_capacity(n),
            w_b_end_m: Vec::with_capacity(n),
            theta_branch_rad: Vec::with_capacity(n),
            w_a_branch_m: Vec::with_capacity(n),
            branch_d2u: Vec::with_capacity(n),
            branch_stable: Vec::with_capacity(n),
            summary,
        }
    }

    /// The summary's start and end values, from the samples (at least one).
    fn summarize(&mut self) {
        let n = self.v_bar_v.len();
        let w0 = self.w_a_m[0];
        let wb0 = self.w_b_end_m[0];
        let wbr0 = self.w_a_branch_m[0];
        let s = &mut self.summary;
        s.w_a_start_m = w0;
        s.w_a_end_m = *self.w_a_m.last().expect("non-empty");
        s.dw_a_m = s.w_a_end_m - w0;
        s.max_abs_dw_a_m = self
            .w_a_m
            .iter()
            .map(|w| (w - w0).abs())
            .fold(0.0, f64::max);
        s.k_start_per_m = self.k_per_m[0];
        s.k_end_per_m = *self.k_per_m.last().expect("non-empty");
        s.phi_end_rad = *self.phi_rad.last().expect("non-empty");
        s.branch_dw_a_end_m = self.w_a_branch_m[n - 1] - wbr0;
        s.branch_stable_end = self.branch_stable[n - 1];
        s.b_w_end_start_m = wb0;
        s.b_dw_end_m = self.w_b_end_m[n - 1] - wb0;
    }

    /// The comparison table: every 250 V of the grid, the last voltage, and the fold (with
    /// reading (b)'s w at the fold from `w_b_end_at`).
    fn table(&self, w_b_end_at: impl Fn(f64) -> f64) -> Vec<BendingTableRow> {
        let n = self.v_bar_v.len();
        let w0 = self.w_a_m[0];
        let wb0 = self.w_b_end_m[0];
        let wbr0 = self.w_a_branch_m[0];
        let mut table: Vec<BendingTableRow> = (0..n)
            .filter(|&i| {
                let v = self.v_bar_v[i];
                i == n - 1 || (v > 0.0 && (v / 250.0 - (v / 250.0).round()).abs() < 1e-9)
            })
            .map(|i| BendingTableRow {
                v_bar_v: self.v_bar_v[i],
                dw_a_tracked_m: self.w_a_m[i] - w0,
                dw_a_branch_m: self.w_a_branch_m[i] - wbr0,
                branch_stable: self.branch_stable[i],
                dw_b_end_m: self.w_b_end_m[i] - wb0,
            })
            .collect();
        table.dedup_by(|a, b| a.v_bar_v == b.v_bar_v);
        if let (Some(fv), Some(fdw)) = (self.summary.fold_v, self.summary.fold_dw_a_m) {
            table.push(BendingTableRow {
                v_bar_v: fv,
                dw_a_tracked_m: fdw,
                dw_a_branch_m: fdw,
                branch_stable: true,
                dw_b_end_m: w_b_end_at(fv) - wb0,
            });
            table.sort_by(|a, b| a.v_bar_v.total_cmp(&b.v_bar_v));
        }
        table
    }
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
            "theta_b_rad",
            "k_b_per_m",
            "phi_b_rad",
            "w_b_end_m",
            "dw_b_end_m",
            "theta_branch_rad",
            "w_a_branch_m",
            "dw_a_branch_m",
            "branch_d2u",
            "branch_stable",
        ]
    }
    fn rows(&self) -> Vec<Vec<f64>> {
        let w0 = self.summary.w_a_start_m;
        let wb0 = self.summary.b_w_end_start_m;
        let wbr0 = self.w_a_branch_m[0];
        (0..self.v_bar_v.len())
            .map(|i| {
                vec![
                    self.v_bar_v[i],
                    self.theta_rad[i],
                    self.k_per_m[i],
                    self.phi_rad[i],
                    self.w_a_m[i],
                    self.w_a_m[i] - w0,
                    self.theta_b_rad[i],
                    self.k_b_per_m[i],
                    self.phi_b_rad[i],
                    self.w_b_end_m[i],
                    self.w_b_end_m[i] - wb0,
                    self.theta_branch_rad[i],
                    self.w_a_branch_m[i],
                    self.w_a_branch_m[i] - wbr0,
                    self.branch_d2u[i],
                    if self.branch_stable[i] { 1.0 } else { 0.0 },
                ]
            })
            .collect()
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::to_value(&self.summary).expect("serialisable")
    }
    fn panels(&self) -> Vec<Panel> {
        let s = &self.summary;
        let mm = |w: f64, w0: f64| (w - w0).abs() * 1e3;
        let w0 = s.w_a_start_m;
        let wbr0 = self.w_a_branch_m[0];
        let wb0 = s.b_w_end_start_m;
        let n = self.v_bar_v.len();
        // The tracked (a) curve up to its snap (after it A lies on a generator: |Δw| = w(0)).
        let tracked: Vec<(f64, f64)> = (0..n)
            .map(|i| (self.v_bar_v[i], mm(self.w_a_m[i], w0)))
            .take_while(|p| p.1 < 10.0)
            .collect();
        let branch = |want: bool| -> Vec<(f64, f64)> {
            (0..n)
                .map(|i| {
                    // Each part includes its end point, so the two parts join at the fold.
                    let keep = self.branch_stable[i] == want
                        || (i > 0 && self.branch_stable[i - 1] == want);
                    if keep {
                        (self.v_bar_v[i], mm(self.w_a_branch_m[i], wbr0))
                    } else {
                        (f64::NAN, f64::NAN)
                    }
                })
                .collect()
        };
        let b: Vec<(f64, f64)> = (0..n)
            .map(|i| (self.v_bar_v[i], mm(self.w_b_end_m[i], wb0)))
            .collect();
        let paper = vec![(0.0, 0.0), (s.v_max_v, s.paper_dw_m * 1e3)];
        let fold = s
            .fold_v
            .map(|v| format!("; (a) folds at {v:.0} V"))
            .unwrap_or_default();
        let d2u: Vec<(f64, f64)> = (0..n)
            .map(|i| (self.v_bar_v[i], self.branch_d2u[i]))
            .collect();
        vec![
            Panel {
                title: format!(
                    "Bending test, V1 = 0, V2 = V3 = V: |w - w(0V)| of both readings{fold}"
                ),
                x_label: "V [V]".into(),
                y_label: "|dw| [mm]".into(),
                series: vec![
                    colored("(a) phi = 0, point A, tracked", tracked, (200, 30, 30)),
                    colored("(a) theta = pi branch, stable", branch(true), (0, 0, 0)),
                    colored(
                        "(a) theta = pi branch, unstable",
                        branch(false),
                        (170, 170, 170),
                    ),
                    colored("(b) phi = pi/2, curved end, tracked", b, (30, 80, 200)),
                    colored(
                        "paper Fig. 7c: ~2 mm at 1500 V (line to it)",
                        paper,
                        (30, 160, 60),
                    ),
                ],
            },
            Panel {
                title: "Stability of configuration (a)'s branch: U'' (> 0 stable)".into(),
                x_label: "V [V]".into(),
                y_label: "U'' [1/m^2]".into(),
                series: vec![series(
                    "U''(theta = pi branch)",
                    &d2u.iter().map(|p| p.0).collect::<Vec<_>>(),
                    &d2u.iter().map(|p| p.1).collect::<Vec<_>>(),
                )],
            },
        ]
    }
}
