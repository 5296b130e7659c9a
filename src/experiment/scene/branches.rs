//! The Fig. 6-style figure: every equilibrium branch, stable and unstable, in the (t, θ)
//! plane over one cardioid cycle, at three amplitudes — one per regime of eq:rhostar
//! (above V̄**, between V̄* and V̄**, below V̄*) — with the path the quasi-static shell
//! follows from the global minimum at t = 0.
//!
//! Angles are drawn in the paper's convention: θ_paper = π − θ (mod 2π), under which the
//! tracked branch runs 0 → 2π as in Figs. 6 and 9b (this crate's θ runs π → −π); for
//! β = 1 it equals 2φ. For a non-orthotropic D, where θ is not the paper's cone coordinate,
//! the figure uses 2φ (mod 2π), which is the same picture for β = 1.

use std::f64::consts::{PI, TAU};

use serde::Serialize;

use crate::experiment::svg::Panel;
use crate::model::equilibria::equilibria_of;
use crate::model::threshold::{CardioidActuation, ThresholdOptions, thresholds};
use crate::model::tracker::QuasiStaticTracker;
use crate::model::{Potential, wrap_tau};

use super::{SceneError, SceneOutput, SceneSetup, colored, unwrap_axis};

/// How the plotted angle relates to this crate's θ.
pub const THETA_PAPER_DESCRIPTION: &str = "theta_paper = pi - theta (mod 2 pi): the paper's \
    Figs. 6 and 9b run 0 -> 2 pi where this crate's theta runs pi -> -pi (the cardioid law \
    with the paper's directions has kappa_bar_d ~ -cos t, eq:actuationlaw +cos t, and G(pi - \
    theta) with kappa_bar_d -> -kappa_bar_d is -G(theta)); for beta = 1 it is 2 phi";

/// Options of [`branches`].
#[derive(Debug, Clone, PartialEq)]
pub struct BranchesOptions {
    /// Phase samples over the cycle.
    pub steps: usize,
    /// The amplitudes, V; None: the config's amplitude (if above V̄**, else 1500 V),
    /// (V̄* + V̄**)/2 and V̄*/2.
    pub amplitudes_v: Option<Vec<f64>>,
    /// Threshold search for the default amplitudes.
    pub thresholds: ThresholdOptions,
}

impl Default for BranchesOptions {
    fn default() -> Self {
        Self {
            steps: 720,
            amplitudes_v: None,
            thresholds: ThresholdOptions {
                steps_per_cycle: 1 << 12,
                tolerance_v: 1e-2,
                ..ThresholdOptions::default()
            },
        }
    }
}

/// One equilibrium at one phase.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BranchPoint {
    /// Index of the amplitude.
    pub amplitude_index: usize,
    /// Phase t, rad.
    pub t_rad: f64,
    /// Branch id within its amplitude (−1: the tracked path).
    pub branch: i64,
    /// θ ∈ [0, 2π) (tracked: unwrapped), rad.
    pub theta_rad: f64,
    /// The plotted angle (see [`THETA_PAPER_DESCRIPTION`]), rad.
    pub theta_paper_rad: f64,
    /// Axis φ, rad.
    pub phi_rad: f64,
    /// U'' > 0.
    pub stable: bool,
    /// U'' (per unit 2D).
    pub d2u: f64,
}

/// Per-amplitude summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BranchesAmplitude {
    /// V̄, V.
    pub amplitude_v: f64,
    /// `above_v_double_star`, `between_thresholds` or `below_v_star` (or `given`).
    pub regime: &'static str,
    /// Largest number of equilibria at one phase.
    pub max_equilibria: usize,
    /// Fraction of the phases with four equilibria.
    pub four_root_fraction: f64,
    /// Number of distinct branches drawn.
    pub branches: usize,
    /// Snap-throughs of the tracked path: (t, Δθ).
    pub snaps: Vec<(f64, f64)>,
    /// Rotation of the tracked path in the plotted angle over the cycle, rad.
    pub rotation_rad: f64,
}

/// Summary of the branches scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BranchesSummary {
    /// `branches`.
    pub scene: &'static str,
    /// What the plotted angle is.
    pub theta_paper: &'static str,
    /// Whether D is orthotropic (else the plotted angle is 2φ).
    pub orthotropic: bool,
    /// V̄* (tracking), V, when searched.
    pub v_star_v: Option<f64>,
    /// V̄** (root count), V, when searched.
    pub v_double_star_v: Option<f64>,
    /// Phase samples.
    pub steps: usize,
    /// One entry per amplitude.
    pub amplitudes: Vec<BranchesAmplitude>,
}

/// Every equilibrium branch of one cycle at each amplitude, and the tracked path.
#[derive(Debug, Clone, PartialEq)]
pub struct Branches {
    /// All points (branches and tracked paths).
    pub points: Vec<BranchPoint>,
    /// Summary.
    pub summary: BranchesSummary,
}

fn plotted(orthotropic: bool, theta: f64, phi: f64) -> f64 {
    if orthotropic {
        wrap_tau(PI - theta)
    } else {
        wrap_tau(2.0 * phi)
    }
}

fn circle_dist(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d)
}

/// The scene.
pub fn branches(setup: &SceneSetup, opts: &BranchesOptions) -> Result<Branches, SceneError> {
    let steps = opts.steps.max(8);
    let act = CardioidActuation::new(&setup.shell, &setup.actuators);
    let orthotropic = act.cone.is_orthotropic();
    let Amplitudes {
        list: amps,
        v_star,
        v_double_star,
    } = amplitudes(setup, opts)?;
    let mut points = Vec::new();
    let mut summaries = Vec::new();
    for (ai, &(v, regime)) in amps.iter().enumerate() {
        let cycle = Cycle {
            act: &act,
            amplitude_v: v,
            amplitude_index: ai,
            steps,
            orthotropic,
        };
        let (branches, max_eq, four) = cycle.branches(&mut points);
        let (snaps, rotation_rad) = cycle.tracked_path(&mut points);
        summaries.push(BranchesAmplitude {
            amplitude_v: v,
            regime,
            max_equilibria: max_eq,
            four_root_fraction: four as f64 / (steps + 1) as f64,
            branches,
            snaps,
            rotation_rad,
        });
    }
    Ok(Branches {
        points,
        summary: BranchesSummary {
            scene: "branches",
            theta_paper: THETA_PAPER_DESCRIPTION,
            orthotropic,
            v_star_v: v_star,
            v_double_star_v: v_double_star,
            steps,
            amplitudes: summaries,
        },
    })
}

/// The amplitudes of the scene.
struct Amplitudes {
    /// Each amplitude, V, with its regime.
    list: Vec<(f64, &'static str)>,
    /// V̄* (tracking), V, when searched.
    v_star: Option<f64>,
    /// V̄** (root count), V, when searched.
    v_double_star: Option<f64>,
}

/// The amplitudes of the scene with their regimes: those given, or one per regime placed
/// from the thresholds (then V̄* and V̄** too).
fn amplitudes(setup: &SceneSetup, opts: &BranchesOptions) -> Result<Amplitudes, SceneError> {
    if let Some(list) = &opts.amplitudes_v {
        for &v in list {
            if !(v.is_finite() && v > 0.0) {
                return Err(SceneError::InvalidOption {
                    name: "amplitudes_v",
                    value: v,
                    reason: "must be > 0",
                });
            }
        }
        return Ok(Amplitudes {
            list: list.iter().map(|&v| (v, "given")).collect(),
            v_star: None,
            v_double_star: None,
        });
    }
    let th = thresholds(&setup.shell, &setup.actuators, &opts.thresholds);
    let vs = th.v_star.ok_or(SceneError::NoThreshold("V*"))?;
    let vss = th.v_double_star.ok_or(SceneError::NoThreshold("V**"))?;
    let high = if setup.amplitude_v > vss {
        setup.amplitude_v
    } else {
        vss.max(1500.0) * 1.2
    };
    Ok(Amplitudes {
        list: vec![
            (high, "above_v_double_star"),
            (0.5 * (vs + vss), "between_thresholds"),
            (0.5 * vs, "below_v_star"),
        ],
        v_star: Some(vs),
        v_double_star: Some(vss),
    })
}

/// One cycle of the scene at one amplitude, sampled at `steps + 1` phases.
struct Cycle<'a> {
    act: &'a CardioidActuation,
    amplitude_v: f64,
    amplitude_index: usize,
    steps: usize,
    orthotropic: bool,
}

impl Cycle<'_> {
    /// Every equilibrium branch, by continuation of the sampled roots: each root joins the
    /// open branch nearest in θ (within 0.3 rad), else opens a new one. Pushes the points;
    /// returns the branches, the most equilibria at one phase and the phases with four.
    fn branches(&self, points: &mut Vec<BranchPoint>) -> (usize, usize, usize) {
        let (act, v, steps) = (self.act, self.amplitude_v, self.steps);
        let mut open: Vec<(i64, f64)> = Vec::new();
        let mut next_id = 0i64;
        let (mut max_eq, mut four) = (0usize, 0usize);
        for i in 0..=steps {
            let t = TAU * i as f64 / steps as f64;
            let pot = act.potential(v, t);
            let eqs = equilibria_of(&act.cone, &pot);
            let roots = eqs.as_slice();
            max_eq = max_eq.max(roots.len());
            if roots.len() == 4 {
                four += 1;
            }
            let mut taken = vec![false; open.len()];
            let mut now = Vec::with_capacity(roots.len());
            for e in roots {
                let best = open
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| !taken[*j])
                    .map(|(j, &(id, th))| (j, id, circle_dist(th, e.theta)))
                    .min_by(|a, b| a.2.total_cmp(&b.2))
                    .filter(|x| x.2 < 0.3);
                let id = match best {
                    Some((j, id, _)) => {
                        taken[j] = true;
                        id
                    }
                    None => {
                        next_id += 1;
                        next_id - 1
                    }
                };
                now.push((id, e.theta));
                points.push(BranchPoint {
                    amplitude_index: self.amplitude_index,
                    t_rad: t,
                    branch: id,
                    theta_rad: e.theta,
                    theta_paper_rad: plotted(self.orthotropic, e.theta, e.phi),
                    phi_rad: e.phi,
                    stable: e.stable,
                    d2u: e.d2u,
                });
            }
            open = now;
        }
        (next_id as usize, max_eq, four)
    }

    /// The tracked path from the global minimum at t = 0 (branch −1). Pushes the points;
    /// returns the snaps (t, Δθ) and the rotation of the plotted angle.
    fn tracked_path(&self, points: &mut Vec<BranchPoint>) -> (Vec<(f64, f64)>, f64) {
        let (act, v, steps) = (self.act, self.amplitude_v, self.steps);
        let mut tr = QuasiStaticTracker::at_global_minimum(act.cone, act.kbar(v, 0.0));
        let mut snaps = Vec::new();
        let mut prev_phi: Option<f64> = None;
        let dt = TAU / steps as f64;
        let (mut first, mut last) = (0.0, 0.0);
        for i in 0..=steps {
            let t = TAU * i as f64 / steps as f64;
            let theta = if i == 0 {
                tr.theta_unwrapped()
            } else {
                let s = tr.step(act.kbar(v, t));
                if let Some(sn) = s.snap {
                    snaps.push((t - dt + sn.fraction * dt, sn.dtheta()));
                }
                s.theta_unwrapped
            };
            let pot = Potential::from_voigt(&act.cone, act.kbar(v, t));
            let e = pot.eval(theta);
            let (_, phi) = act.cone.cylinder(pot.kappa_m(theta), theta);
            let phi = unwrap_axis(prev_phi, phi);
            prev_phi = Some(phi);
            // Unwrapped plotted angle: π − θ (orthotropic) or 2φ (unwrapped φ).
            let p = if self.orthotropic {
                PI - theta
            } else {
                2.0 * phi
            };
            if i == 0 {
                first = p;
            }
            last = p;
            points.push(BranchPoint {
                amplitude_index: self.amplitude_index,
                t_rad: t,
                branch: -1,
                theta_rad: theta,
                theta_paper_rad: p,
                phi_rad: phi,
                stable: e.d2u > 0.0,
                d2u: e.d2u,
            });
        }
        (snaps, last - first)
    }
}

impl SceneOutput for Branches {
    fn name(&self) -> &'static str {
        "branches"
    }
    fn columns(&self) -> &'static [&'static str] {
        &[
            "amplitude_v",
            "t_rad",
            "branch",
            "theta_rad",
            "theta_paper_rad",
            "phi_rad",
            "stable",
            "d2u",
        ]
    }
    fn rows(&self) -> Vec<Vec<f64>> {
        self.points
            .iter()
            .map(|p| {
                vec![
                    self.summary.amplitudes[p.amplitude_index].amplitude_v,
                    p.t_rad,
                    p.branch as f64,
                    p.theta_rad,
                    p.theta_paper_rad,
                    p.phi_rad,
                    if p.stable { 1.0 } else { 0.0 },
                    p.d2u,
                ]
            })
            .collect()
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::to_value(&self.summary).expect("serialisable")
    }
    fn panels(&self) -> Vec<Panel> {
        let y_label = if self.summary.orthotropic {
            "theta_paper = pi - theta [rad]"
        } else {
            "2 phi [rad]"
        };
        self.summary
            .amplitudes
            .iter()
            .enumerate()
            .map(|(ai, a)| {
                // One polyline per branch and stability, separated by breaks (NaN), also
                // where the plotted angle wraps at 0/2π.
                let mut stable = Vec::new();
                let mut unstable = Vec::new();
                let mut ids: Vec<i64> = self
                    .points
                    .iter()
                    .filter(|p| p.amplitude_index == ai && p.branch >= 0)
                    .map(|p| p.branch)
                    .collect();
                ids.sort_unstable();
                ids.dedup();
                for id in ids {
                    let mut prev: Option<&BranchPoint> = None;
                    for p in self
                        .points
                        .iter()
                        .filter(|p| p.amplitude_index == ai && p.branch == id)
                    {
                        if let Some(q) = prev {
                            let wrap = (p.theta_paper_rad - q.theta_paper_rad).abs() > PI;
                            if !wrap && q.stable == p.stable {
                                let target = if p.stable { &mut stable } else { &mut unstable };
                                target.push((q.t_rad, q.theta_paper_rad));
                                target.push((p.t_rad, p.theta_paper_rad));
                                target.push((f64::NAN, f64::NAN));
                            }
                        }
                        prev = Some(p);
                    }
                }
                let tracked: Vec<(f64, f64)> = self
                    .points
                    .iter()
                    .filter(|p| p.amplitude_index == ai && p.branch < 0)
                    .map(|p| (p.t_rad, p.theta_paper_rad))
                    .collect();
                Panel {
                    title: format!(
                        "Equilibria at {:.1} V ({}): {} snap(s)",
                        a.amplitude_v,
                        a.regime.replace('_', " "),
                        a.snaps.len()
                    ),
                    x_label: "phase t [rad]".into(),
                    y_label: y_label.into(),
                    series: vec![
                        colored("stable", stable, (0, 0, 0)),
                        colored("unstable", unstable, (180, 180, 180)),
                        colored("quasi-static path from t = 0", tracked, (200, 30, 30)),
                    ],
                }
            })
            .collect()
    }
}
