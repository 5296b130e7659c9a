//! The sweep report: `DIR/summary.json`, `DIR/report.md` and `DIR/figures/*.svg`.
//!
//! Besides the runs, the report computes the model's side (cheap, pure): the thresholds of
//! `uc threshold` ([`model::threshold::thresholds`](crate::model::threshold::thresholds)),
//! an amplitude scan of one tracked cycle per amplitude
//! ([`track_cycle`](crate::model::threshold::track_cycle)) and θ(t) at one amplitude per
//! regime.

use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::figures::{self, Marker, ScanPoint, TrackedTrace};
use super::sweep::{
    RunResult, SimThresholds, SweepError, SweepOutcome, rate_text, write_json_atomic,
};
use crate::config::Config;
use crate::model::threshold::{
    CardioidActuation, ThresholdOptions, Thresholds, thresholds, track_cycle,
};
use crate::model::tracker::QuasiStaticTracker;

/// The experimental threshold range of the paper (section 5c), volts.
pub const EXPERIMENT_THRESHOLD_V: [f64; 2] = [1200.0, 1400.0];
/// Amplitudes of the tracker scan: 0, 25, ..., 1500 V.
pub const SCAN_POINTS: usize = 61;
/// Phase steps per tracked cycle of the scan.
pub const SCAN_STEPS: usize = 4096;

/// One run as listed in `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryRun {
    /// ω, rad/s.
    pub rate_rad_per_s: f64,
    /// V̄, volts.
    pub amplitude_v: f64,
    /// θ(end of plateau) − θ(start of plateau), rad.
    pub total_rotation_rad: f64,
    /// Snap-through events in the run.
    pub snaps: u64,
    /// Snap-throughs during the plateau.
    pub snaps_plateau: u64,
    /// `quasi_static` or `dynamic`.
    pub fidelity: String,
    /// Run name.
    pub name: String,
    /// MCAP, relative to the sweep directory.
    pub mcap: String,
    /// Ticks.
    pub ticks: u64,
    /// Dynamic runs: max |θ_dyn − θ_qs|, rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_diff_from_quasi_static_rad: Option<f64>,
}

/// `summary.json`'s thresholds.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryThresholds {
    /// V̄*, volts: by simulation if `thresholds = true`, else the model's (see `source`).
    pub v_star: Option<f64>,
    /// V̄**, volts (same source).
    pub v_double_star: Option<f64>,
    /// eq:thresholdUC, volts.
    pub v_double_star_linear: f64,
    /// `simulation` or `model`.
    pub source: &'static str,
    /// Bisection tolerance of the simulation, volts.
    pub tolerance_v: Option<f64>,
    /// Rate of the probe runs, rad/s.
    pub probe_rate_rad_per_s: Option<f64>,
    /// `uc threshold`: V̄* by tracking, volts.
    pub model_v_star: Option<f64>,
    /// `uc threshold`: V̄** by root count, volts.
    pub model_v_double_star: Option<f64>,
    /// `uc threshold`: V̄** by tracking, volts.
    pub model_v_double_star_tracked: Option<f64>,
    /// The paper's experimental minimum for the precession, volts.
    pub experiment_v: [f64; 2],
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The sweep points.
    pub runs: Vec<SummaryRun>,
    /// The thresholds (of the config's shape when by simulation).
    pub thresholds: SummaryThresholds,
    /// The config's `[waveform] shape`.
    pub shape: &'static str,
    /// V̄*, V̄** of the model for both shapes (the window centred in `[limits]`).
    pub shapes: Vec<crate::control::ShapeThresholds>,
    /// The dynamic-fidelity companion runs.
    pub dynamic_runs: Vec<SummaryRun>,
    /// The tracker's amplitude scan.
    pub amplitude_scan: Vec<ScanPoint>,
    /// Wall times of this invocation.
    pub times: super::sweep::SweepTimes,
}

fn summary_run(r: &RunResult) -> SummaryRun {
    SummaryRun {
        rate_rad_per_s: r.rate_rad_per_s,
        amplitude_v: r.amplitude_v,
        total_rotation_rad: r.total_rotation_rad,
        snaps: r.snaps,
        snaps_plateau: r.snaps_plateau,
        fidelity: r.fidelity.clone(),
        name: r.name.clone(),
        mcap: r.mcap.clone(),
        ticks: r.ticks,
        max_abs_diff_from_quasi_static_rad: r
            .dynamic_vs_quasi_static
            .as_ref()
            .map(|d| d.max_abs_diff_rad),
    }
}

/// The model's side of the report.
struct ModelSide {
    thresholds: Thresholds,
    shapes: Vec<crate::control::ShapeThresholds>,
    scan: Vec<ScanPoint>,
    regimes: Vec<TrackedTrace>,
}

fn tracked_trace(act: &CardioidActuation, amplitude_v: f64, label: String) -> TrackedTrace {
    let steps = 2048;
    let mut tr = QuasiStaticTracker::at_global_minimum(act.cone, act.kbar(amplitude_v, 0.0));
    let mut points = vec![(0.0, tr.theta_unwrapped())];
    let mut snaps = Vec::new();
    for i in 1..=steps {
        let t = TAU * i as f64 / steps as f64;
        let out = tr.step(act.kbar(amplitude_v, t));
        if out.snap.is_some() {
            snaps.push((t, out.theta_unwrapped));
        }
        points.push((t, out.theta_unwrapped));
    }
    TrackedTrace {
        amplitude_v,
        points,
        snaps,
        label,
    }
}

fn model_side(cfg: &Config) -> Result<ModelSide, SweepError> {
    let file = cfg.provenance.root().to_owned();
    let shell = cfg.shell_params().map_err(|source| SweepError::Model {
        file: file.clone(),
        source,
    })?;
    let act_p = cfg
        .actuator_params()
        .map_err(|source| SweepError::Model { file, source })?;
    let opts = ThresholdOptions {
        steps_per_cycle: 8192,
        tolerance_v: 1e-3,
        ..ThresholdOptions::default()
    };
    let act = CardioidActuation::new(&shell, &act_p);
    let limits = (cfg.limits.min_v, cfg.limits.max_v);
    let shapes = [
        crate::actuation::Shape::Cardioid,
        crate::actuation::Shape::window(limits.0, limits.1),
    ];
    let (((th, scan), regimes), shapes) = rayon::join(
        || {
            rayon::join(
                || {
                    rayon::join(
                        || thresholds(&shell, &act_p, &opts),
                        || {
                            (0..SCAN_POINTS)
                                .map(|i| {
                                    let a = 1500.0 * i as f64 / (SCAN_POINTS - 1) as f64;
                                    let c = track_cycle(&act, a, SCAN_STEPS);
                                    ScanPoint {
                                        amplitude_v: a,
                                        rotation_rad: c.theta_end - c.theta_start,
                                        snaps: c.snaps.len(),
                                    }
                                })
                                .collect::<Vec<_>>()
                        },
                    )
                },
                || {
                    // One amplitude per regime, placed from the linearised thresholds (the model's
                    // own are only known after `thresholds`): 0.6 V̄*, midway, 1.15 V̄**.
                    let lin = crate::model::threshold::v_double_star_linear(&shell, &act_p);
                    [
                        (0.3 * lin, "below V̄*: no precession"),
                        (
                            0.75 * lin,
                            "between V̄* and V̄**: precession with snap-through",
                        ),
                        ((1.15 * lin).min(1500.0), "above V̄**: smooth precession"),
                    ]
                    .into_iter()
                    .map(|(a, l)| tracked_trace(&act, a, format!("V̄ = {a:.0} V, {l}")))
                    .collect::<Vec<_>>()
                },
            )
        },
        || {
            shapes
                .map(|s| crate::control::shape_thresholds(&shell, &act_p, s, limits, 1e-3, 8192))
                .to_vec()
        },
    );
    Ok(ModelSide {
        thresholds: th,
        shapes,
        scan,
        regimes,
    })
}

fn fmt_v(v: Option<f64>) -> String {
    v.map_or("not found ≤ 1500 V".to_owned(), |v| format!("{v:.1} V"))
}

/// Writes `summary.json`, the figures and `report.md`; returns the report's path.
pub fn write_report(dir: &Path, cfg: &Config, out: &SweepOutcome) -> Result<PathBuf, SweepError> {
    let fig_dir = dir.join("figures");
    fs::create_dir_all(&fig_dir).map_err(|source| SweepError::Io {
        path: fig_dir.clone(),
        source,
    })?;
    let model = model_side(cfg)?;
    let summary = Summary {
        runs: out.runs.iter().map(summary_run).collect(),
        thresholds: summary_thresholds(&model.thresholds, out.thresholds.as_ref()),
        shape: cfg.shape().name(),
        shapes: model.shapes.clone(),
        dynamic_runs: out.dynamic.iter().map(summary_run).collect(),
        amplitude_scan: model.scan.clone(),
        times: out.times,
    };
    write_json_atomic(&dir.join("summary.json"), &summary)?;
    let figs = write_figures(&fig_dir, out, &model)?;

    let mut md = String::new();
    let w = &mut md;
    md_header(w, cfg);
    md_runs(w, out);
    md_thresholds(w, cfg, &model, out.thresholds.as_ref());
    md_dynamic(w, out);
    let _ = writeln!(w, "\n## Figures\n");
    for (f, caption) in &figs {
        let _ = writeln!(w, "### {caption}\n\n![{caption}](figures/{f})\n");
    }
    let _ = writeln!(
        w,
        "## Timing (this invocation)\n\nruns {:.2} s ({} ticks), dynamic extras {:.2} s, thresholds {:.2} s; {} runs done now, {} skipped (already finished).",
        out.times.runs_s,
        out.times.runs_ticks,
        out.times.dynamic_s,
        out.times.thresholds_s,
        out.ran,
        out.skipped
    );
    let path = dir.join("report.md");
    fs::write(&path, md).map_err(|source| SweepError::Io {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

/// `summary.json`'s thresholds: by simulation where the sweep located them, else the model's.
fn summary_thresholds(mt: &Thresholds, sim: Option<&SimThresholds>) -> SummaryThresholds {
    SummaryThresholds {
        v_star: sim.map_or(mt.v_star, |t| t.v_star),
        v_double_star: sim.map_or(mt.v_double_star, |t| t.v_double_star),
        v_double_star_linear: mt.v_double_star_linear,
        source: if sim.is_some() { "simulation" } else { "model" },
        tolerance_v: sim.map(|t| t.tolerance_v),
        probe_rate_rad_per_s: sim.map(|t| t.probe_rate_rad_per_s),
        model_v_star: mt.v_star,
        model_v_double_star: mt.v_double_star,
        model_v_double_star_tracked: mt.v_double_star_tracked,
        experiment_v: EXPERIMENT_THRESHOLD_V,
    }
}

/// Draws the figures into `fig_dir`; returns each file with its caption, in report order.
fn write_figures(
    fig_dir: &Path,
    out: &SweepOutcome,
    model: &ModelSide,
) -> Result<Vec<(&'static str, String)>, SweepError> {
    let mut figs: Vec<(&str, String)> = Vec::new();
    let top_amp = out
        .runs
        .iter()
        .map(|r| r.amplitude_v)
        .fold(f64::NEG_INFINITY, f64::max);
    let overlay: Vec<&RunResult> = out
        .runs
        .iter()
        .filter(|r| r.amplitude_v == top_amp)
        .collect();
    if !overlay.is_empty() {
        figures::theta_vs_phase(
            &fig_dir.join("theta_vs_phase.svg"),
            &overlay,
            &format!("θ(t) for every rate at V̄ = {top_amp:.0} V (paper Fig. 9c), snap-throughs ×"),
        )?;
        figs.push((
            "theta_vs_phase.svg",
            "θ(t) of every rate against the actuation phase (Fig. 9c)".into(),
        ));
        figures::voltages(&fig_dir.join("voltages.svg"), overlay[0])?;
        figs.push((
            "voltages.svg",
            "V1..V3(t) of one run, ramps included".into(),
        ));
        figures::curvature_loci(&fig_dir.join("curvature_loci.svg"), &overlay)?;
        figs.push((
            "curvature_loci.svg",
            "loci of k̄(t) and k(t) with the cone det k = 0 (Fig. 9a)".into(),
        ));
    }
    let sim = out.thresholds.as_ref();
    let mut run_points: Vec<(f64, f64, u64)> = out
        .runs
        .iter()
        .map(|r| (r.amplitude_v, r.total_rotation_rad, r.snaps))
        .collect();
    if let Some(t) = sim {
        run_points.extend(
            t.probes
                .iter()
                .map(|p| (p.amplitude_v, p.total_rotation_rad, p.snaps)),
        );
    }
    figures::rotation_vs_amplitude(
        &fig_dir.join("rotation_vs_amplitude.svg"),
        &model.scan,
        &run_points,
        &threshold_markers(&model.thresholds, sim),
    )?;
    figs.push((
        "rotation_vs_amplitude.svg",
        "total rotation against V̄: the three regimes (Fig. 6)".into(),
    ));
    figures::regimes(&fig_dir.join("regimes.svg"), &model.regimes)?;
    figs.push((
        "regimes.svg",
        "θ(t) at one amplitude per regime (Fig. 6, bottom row)".into(),
    ));
    let dynamic: Vec<&RunResult> = out
        .dynamic
        .iter()
        .filter(|r| r.dynamic_vs_quasi_static.is_some())
        .collect();
    if !dynamic.is_empty() {
        figures::dynamic_vs_quasi_static(&fig_dir.join("dynamic_vs_quasi_static.svg"), &dynamic)?;
        figs.push((
            "dynamic_vs_quasi_static.svg",
            "θ_dynamic − θ_quasi-static per rate".into(),
        ));
    }
    Ok(figs)
}

/// The vertical lines of the rotation figure: the thresholds by simulation, the model's, the
/// linearised V̄** and the paper's experimental range.
fn threshold_markers(mt: &Thresholds, sim: Option<&SimThresholds>) -> Vec<Marker<'static>> {
    let mut markers: Vec<Marker<'_>> = Vec::new();
    if let Some(v) = sim.and_then(|t| t.v_star) {
        markers.push((v, "V̄* (simulation)", 0));
    }
    if let Some(v) = sim.and_then(|t| t.v_double_star) {
        markers.push((v, "V̄** (simulation)", 0));
    }
    if let Some(v) = mt.v_star {
        markers.push((v, "V̄* (uc threshold)", 2));
    }
    if let Some(v) = mt.v_double_star {
        markers.push((v, "V̄** (uc threshold)", 2));
    }
    markers.push((mt.v_double_star_linear, "V̄** linearised", 3));
    markers.push((EXPERIMENT_THRESHOLD_V[0], "experiment 1200–1400 V", 4));
    markers.push((EXPERIMENT_THRESHOLD_V[1], "", 4));
    markers
}

/// `report.md`: the title and the sweep's set-up.
fn md_header(w: &mut String, cfg: &Config) {
    let _ = writeln!(w, "# Sweep report\n");
    let _ = writeln!(
        w,
        "Config `{}`; loop {} Hz; backend `{}`; ramps {} s in, {} s out; phase aligned so that \
         every run's plateau covers t ∈ [t0, t0 + 2π·cycles] (t0 = {} rad).\n",
        cfg.provenance.root(),
        cfg.r#loop.rate_hz,
        cfg.backend.kind.as_str(),
        cfg.waveform.ramp_in_s,
        cfg.waveform.ramp_out_s,
        cfg.waveform.phase0_rad
    );
}

/// `report.md`: the table of runs, quasi-static then dynamic.
fn md_runs(w: &mut String, out: &SweepOutcome) {
    let _ = writeln!(w, "## Runs\n");
    let _ = writeln!(
        w,
        "| run | ω | V̄ (V) | fidelity | total rotation (rad) | turns of θ | snaps (plateau) | ticks | wall (s) | MCAP |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in out.runs.iter().chain(&out.dynamic) {
        let _ = writeln!(
            w,
            "| {} | {} | {:.0} | {} | {:+.6} | {:+.4} | {} ({}) | {} | {:.2} | `{}` |",
            r.name,
            rate_text(r.rate_rad_per_s),
            r.amplitude_v,
            r.fidelity,
            r.total_rotation_rad,
            r.total_rotation_rad / TAU,
            r.snaps,
            r.snaps_plateau,
            r.ticks,
            r.wall_s,
            r.mcap
        );
    }
    let _ = writeln!(
        w,
        "\nθ turning by 2π is one full precession of the shape (the axis φ = (π − θ)/2 turns by π, \
         a cylinder's axis being defined mod π).\n"
    );
}

/// `report.md`: the thresholds by simulation, model and paper, by shape, and the probe runs.
fn md_thresholds(w: &mut String, cfg: &Config, model: &ModelSide, sim: Option<&SimThresholds>) {
    let mt = &model.thresholds;
    let _ = writeln!(w, "## Thresholds\n");
    let _ = writeln!(w, "| | V̄* | V̄** |\n|---|---|---|");
    if let Some(t) = sim {
        let _ = writeln!(
            w,
            "| simulation: runs through the control loop (bisection ±{} V, {} at {} Hz, {} probes) | {} | {} |",
            t.tolerance_v,
            rate_text(t.probe_rate_rad_per_s),
            t.probe_loop_rate_hz,
            t.probes.len(),
            fmt_v(t.v_star),
            fmt_v(t.v_double_star)
        );
    }
    let _ = writeln!(
        w,
        "| model, `uc threshold` (tracking / root count) | {} | {} (tracked: {}) |",
        fmt_v(mt.v_star),
        fmt_v(mt.v_double_star),
        fmt_v(mt.v_double_star_tracked)
    );
    let _ = writeln!(
        w,
        "| paper, linearised eq:thresholdUC | {:.1} V (V̄**/2) | {:.1} V |",
        mt.v_star_linear, mt.v_double_star_linear
    );
    let _ = writeln!(
        w,
        "| paper, experiment (minimum for the quasi-static precession) | | {:.0}–{:.0} V |",
        EXPERIMENT_THRESHOLD_V[0], EXPERIMENT_THRESHOLD_V[1]
    );
    let _ = writeln!(
        w,
        "\nBy shape of the voltage law (model: tracking / root count; this sweep's shape is \
         `{}`):\n\n| shape | centre of the swing | largest V̄ | V̄* | V̄** |\n|---|---|---|---|---|",
        cfg.shape().name()
    );
    for s in &model.shapes {
        let _ = writeln!(
            w,
            "| {} | {} | {:.0} V | {} | {} |",
            s.shape,
            s.centre_v.map_or("V̄/2".to_owned(), |c| format!("{c:.0} V")),
            s.max_amplitude_v,
            fmt_v(s.v_star),
            fmt_v(s.v_double_star)
        );
    }
    let _ = writeln!(
        w,
        "\nThe window swings each channel around the middle of `[limits]` (down to −500 V): a third \
         more deviatoric authority than the cardioid at 1500 V, at the price of driving the MFCs \
         negative, where their response is weaker and hysteretic (why the paper kept them positive)."
    );
    if let Some(t) = sim {
        md_probes(w, t, mt);
    }
}

/// `report.md`: simulation against model, and the probe runs of the bisection.
fn md_probes(w: &mut String, t: &SimThresholds, mt: &Thresholds) {
    let d = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => format!("{:+.2} V", a - b),
        _ => "n/a".to_owned(),
    };
    let _ = writeln!(
        w,
        "\nSimulation − model: V̄* {}, V̄** {} (bisection tolerance {} V). Definitions: V̄* = the \
         smallest amplitude whose plateau turns θ by more than π; V̄** = the smallest amplitude \
         that precesses with no snap event in the whole run (ramps included).\n",
        d(t.v_star, mt.v_star),
        d(t.v_double_star, mt.v_double_star),
        t.tolerance_v
    );
    let _ = writeln!(w, "Probe runs (amplitude, rotation, snaps):\n");
    let _ = writeln!(
        w,
        "| V̄ (V) | rotation (rad) | snaps (plateau) |\n|---|---|---|"
    );
    for p in &t.probes {
        let _ = writeln!(
            w,
            "| {:.3} | {:+.4} | {} ({}) |",
            p.amplitude_v, p.total_rotation_rad, p.snaps, p.snaps_plateau
        );
    }
}

/// `report.md`: the dynamic runs against their quasi-static twins, if any.
fn md_dynamic(w: &mut String, out: &SweepOutcome) {
    if out.dynamic.is_empty() {
        return;
    }
    let _ = writeln!(w, "\n## Dynamic fidelity against quasi-static\n");
    let _ = writeln!(
        w,
        "| ω | V̄ (V) | max \\|θ_dyn − θ_qs\\| (rad) | at phase (rad) | plateau only (rad) | rotation dyn (rad) |\n|---|---|---|---|---|---|"
    );
    for r in &out.dynamic {
        if let Some(d) = &r.dynamic_vs_quasi_static {
            let _ = writeln!(
                w,
                "| {} | {:.0} | {:.3e} | {:.3} | {:.3e} | {:+.6} |",
                rate_text(r.rate_rad_per_s),
                r.amplitude_v,
                d.max_abs_diff_rad,
                d.phase_at_max_rad,
                d.max_abs_diff_plateau_rad,
                r.total_rotation_rad
            );
        }
    }
    let worst = out
        .dynamic
        .iter()
        .filter_map(|r| r.dynamic_vs_quasi_static.as_ref())
        .map(|d| d.max_abs_diff_rad)
        .fold(0.0f64, f64::max);
    let _ = writeln!(
        w,
        "\nLargest difference over all rates: {worst:.3e} rad ({:.3}°). {}",
        worst.to_degrees(),
        if worst < 0.05 {
            "Every rate turns θ by the same total rotation in both fidelities, and the \
             difference is a small lag of the dynamic θ where θ moves fastest (see the phase \
             of the maximum), growing with ω: the model is rate-independent over these rates, \
             as the paper observed experimentally between π/30 and π/150 rad/s."
        } else {
            "The dynamic model departs from the quasi-static one at these rates: it does not \
             reproduce the paper's observed rate independence here."
        }
    );
}
