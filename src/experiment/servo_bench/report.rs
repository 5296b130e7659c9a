//! The servo bench's outputs: `summary.json`, `report.md` (the tables, the targets met or
//! not, the plants whose branch folds), and the SVG figures (step responses, error against
//! the axis rate).

use std::fmt::Write as _;
use std::fs;
use std::path::Path;

use serde::Serialize;

use super::case::{CaseResult, Mode, PlantKind, SensorKind, ShapeKind, Test};
use super::{BenchError, BenchOutcome, HOLD_DEG, LOOPS, STEP_DEG, TRACK_DIVISORS};
use crate::actuation::Shape;
use crate::config::Config;
use crate::control::{InverseTable, Law, ShapeThresholds, shape_thresholds};
use crate::experiment::svg::{self, Panel, Series};

/// One target of the issue, checked.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    /// What is asked.
    pub what: String,
    /// Met?
    pub met: bool,
    /// The figure behind the verdict.
    pub detail: String,
}

/// A plant's branch at one shape's working amplitude.
#[derive(Debug, Clone, Serialize)]
pub struct PlantBranch {
    /// The plant.
    pub plant: PlantKind,
    /// The shape.
    pub shape: ShapeKind,
    /// Working amplitude, V.
    pub amplitude_v: f64,
    /// V̄*, V̄** of this plant for this shape (up to the shape's largest amplitude).
    pub thresholds: ShapeThresholds,
    /// The cardioid's V̄** by root count without the amplifier's cap (what the plant would
    /// need), volts.
    pub v_double_star_uncapped: Option<f64>,
    /// Unreachable bands of the plant's branch at the working amplitude (lo, hi), rad
    /// (repeated every π); empty: continuous.
    pub bands_rad: Vec<(f64, f64)>,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct BenchSummary {
    /// Every case.
    pub cases: Vec<CaseResult>,
    /// The plants' branches.
    pub plants: Vec<PlantBranch>,
    /// The targets.
    pub targets: Vec<Target>,
    /// Wall time of the runs, s.
    pub runs_wall_s: f64,
    /// Ticks run in all.
    pub ticks: u64,
    /// Cases.
    pub runs: usize,
}

fn find(
    r: &[CaseResult],
    shape: ShapeKind,
    plant: PlantKind,
    mode: Mode,
    sensor: SensorKind,
    test: impl Fn(&Test) -> bool,
) -> impl Iterator<Item = &CaseResult> {
    r.iter().filter(move |c| {
        c.case.shape == shape
            && c.case.plant == plant
            && c.case.mode == mode
            && c.case.sensor == sensor
            && test(&c.case.test)
    })
}

/// RMS over the holds of one configuration, degrees.
fn hold_rms(
    r: &[CaseResult],
    shape: ShapeKind,
    plant: PlantKind,
    mode: Mode,
    s: SensorKind,
) -> f64 {
    let v: Vec<f64> = find(r, shape, plant, mode, s, |t| matches!(t, Test::Hold { .. }))
        .filter_map(|c| c.rms_deg)
        .collect();
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn one(
    r: &[CaseResult],
    shape: ShapeKind,
    plant: PlantKind,
    mode: Mode,
    s: SensorKind,
    test: Test,
) -> Option<&CaseResult> {
    find(r, shape, plant, mode, s, |t| *t == test).next()
}

fn plants_side(base: &Config) -> Result<Vec<PlantBranch>, BenchError> {
    let kp = base.shell.plastic_curvature_per_m;
    let limits = (base.limits.min_v, base.limits.max_v);
    let mut jobs = Vec::new();
    for shape in [ShapeKind::Cardioid, ShapeKind::Window] {
        for plant in PlantKind::ALL {
            jobs.push((shape, plant));
        }
    }
    use rayon::prelude::*;
    jobs.par_iter()
        .map(|&(shape, plant)| {
            let mut c = base.clone();
            c.plant = plant.table(kp);
            let shell = c
                .plant_shell_params()
                .map_err(|e| BenchError::BadOption(e.to_string()))?;
            let act = c
                .plant_actuator_params()
                .map_err(|e| BenchError::BadOption(e.to_string()))?;
            let (law_shape, amplitude_v) = match shape {
                ShapeKind::Cardioid => (Shape::Cardioid, 1500.0),
                ShapeKind::Window => (Shape::window(limits.0, limits.1), limits.1 - limits.0),
            };
            let law = Law::new(&shell, &act, law_shape, amplitude_v);
            let table = InverseTable::build(&law, 0.0, 0.0);
            let uncapped = (shape == ShapeKind::Cardioid).then(|| {
                let act_c = crate::model::threshold::CardioidActuation::new(&shell, &act);
                let opts = crate::model::threshold::ThresholdOptions {
                    tolerance_v: 0.1,
                    ..Default::default()
                };
                let lin = crate::model::threshold::v_double_star_linear(&shell, &act);
                crate::model::threshold::v_double_star(&act_c, &opts, lin.max(100.0))
            });
            Ok(PlantBranch {
                plant,
                shape,
                amplitude_v,
                v_double_star_uncapped: uncapped.flatten(),
                thresholds: shape_thresholds(&shell, &act, law_shape, limits, 0.1, 4096),
                bands_rad: table.bands().map(|b| (b.lo_rad, b.hi_rad)).collect(),
            })
        })
        .collect()
}

fn fmt(x: Option<f64>, digits: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.digits$}"),
        _ => "—".to_owned(),
    }
}

/// The targets, checked on the results.
fn targets(r: &[CaseResult], plants: &[PlantBranch]) -> Vec<Target> {
    let mut out = Vec::new();
    let mismatched = &PlantKind::ALL[1..];
    for shape in [ShapeKind::Window, ShapeKind::Cardioid] {
        for &plant in mismatched {
            mismatched_plant_targets(r, plants, shape, plant, &mut out);
        }
        // Folded plants: never a limit cycle, at most one snap per band the reference's
        // path meets (from the start at 0°).
        for p in plants
            .iter()
            .filter(|p| p.shape == shape && !p.bands_rad.is_empty())
        {
            out.push(fold_target(r, shape, p));
        }
        let ideal = find(
            r,
            shape,
            PlantKind::Matched,
            Mode::Feedback,
            SensorKind::Ideal,
            |t| matches!(t, Test::Hold { .. }),
        )
        .filter_map(|c| c.max_deg)
        .fold(0.0f64, f64::max)
        .to_radians();
        out.push(Target {
            what: format!(
                "{}, ideal sensor, matched plant: hold error ≤ 1e−4 rad",
                shape_name(shape)
            ),
            met: ideal <= 1e-4,
            detail: format!("largest |error| {ideal:.2e} rad over the holds"),
        });
    }
    out
}

/// The shape as the targets name it.
fn shape_name(shape: ShapeKind) -> &'static str {
    match shape {
        ShapeKind::Window => "window",
        ShapeKind::Cardioid => "cardioid",
    }
}

/// The targets of a plant that is not the model, with the camera: a continuous branch, then
/// (if it is) the hold, the 90° step, tracking at π/30 and the gain of feedback over
/// feedforward alone.
fn mismatched_plant_targets(
    r: &[CaseResult],
    plants: &[PlantBranch],
    shape: ShapeKind,
    plant: PlantKind,
    out: &mut Vec<Target>,
) {
    let folds = plants
        .iter()
        .find(|p| p.plant == plant && p.shape == shape)
        .is_some_and(|p| !p.bands_rad.is_empty());
    let tag = format!("{}, camera, {}", shape_name(shape), plant.label());
    if folds {
        out.push(Target {
            what: format!("{tag}: branch continuous at the working amplitude"),
            met: false,
            detail: "the plant's branch folds: unreachable bands (see the plants table); \
                     the targets below do not apply"
                .into(),
        });
        return;
    }
    let (cam, fb, ff) = (SensorKind::Camera, Mode::Feedback, Mode::Feedforward);
    let hold = hold_rms(r, shape, plant, fb, cam);
    out.push(Target {
        what: format!("{tag}: hold error ≤ 0.5° RMS"),
        met: hold <= 0.5,
        detail: format!("{hold:.3}° RMS over the holds at {HOLD_DEG:?}°"),
    });
    if let Some(s) = one(r, shape, plant, fb, cam, Test::Step { deg: 90.0 }) {
        let ok = s.settle_s.is_some_and(|t| t <= 1.5)
            && s.overshoot_deg.is_some_and(|o| o <= 2.0)
            && s.snaps == 0;
        out.push(Target {
            what: format!("{tag}: 90° step settles to 0.5° in ≤ 1.5 s, ≤ 2° overshoot, no snap"),
            met: ok,
            detail: format!(
                "settle {} s, overshoot {}°, {} snaps",
                fmt(s.settle_s, 3),
                fmt(s.overshoot_deg, 2),
                s.snaps
            ),
        });
    }
    let track = |mode| {
        one(
            r,
            shape,
            plant,
            mode,
            if mode == fb { cam } else { SensorKind::None },
            Test::Track { divisor: 30.0 },
        )
    };
    if let (Some(t), Some(f)) = (track(fb), track(ff)) {
        let rms = t.rms_deg.unwrap_or(f64::NAN);
        out.push(Target {
            what: format!("{tag}: tracking at π/30 rad/s ≤ 1° RMS"),
            met: rms <= 1.0,
            detail: format!("{rms:.3}° RMS (max {}°)", fmt(t.max_deg, 3)),
        });
        let hold_ff = hold_rms(r, shape, plant, ff, SensorKind::None);
        let ratio_hold = hold_ff / hold;
        let ratio_track = f.rms_deg.unwrap_or(f64::NAN) / rms;
        out.push(Target {
            what: format!("{tag}: feedback reduces the feedforward-only error ≥ 5×"),
            met: ratio_hold >= 5.0 && ratio_track >= 5.0,
            detail: format!(
                "hold {hold_ff:.3}° → {hold:.3}° ({ratio_hold:.1}×), tracking π/30 {}° → {rms:.3}° ({ratio_track:.1}×)",
                fmt(f.rms_deg, 3)
            ),
        });
    }
}

/// A plant whose branch folds: no feedback run (camera or ideal sensor) snaps more than
/// once per band its reference's path meets.
fn fold_target(r: &[CaseResult], shape: ShapeKind, p: &PlantBranch) -> Target {
    let (mut runs, mut excess, mut most) = (0, 0u64, (String::new(), 0u64, 0u64));
    let feedback = |sensor| find(r, shape, p.plant, Mode::Feedback, sensor, |_| true);
    for c in feedback(SensorKind::Camera).chain(feedback(SensorKind::Ideal)) {
        let end = match c.case.test {
            Test::Step { deg } => (super::STEP_START_DEG + deg).to_radians(),
            Test::Hold { deg } => deg.to_radians(),
            Test::Track { .. } => std::f64::consts::PI,
        };
        let allowed: u64 = p
            .bands_rad
            .iter()
            .map(|&(lo, hi)| crossings(lo, hi, 0.0, end))
            .sum();
        runs += 1;
        excess = excess.max(c.snaps.saturating_sub(allowed));
        if c.snaps > most.1 {
            most = (c.name.clone(), c.snaps, allowed);
        }
    }
    Target {
        what: format!(
            "{}, {}: no limit cycle across a fold (≤ 1 snap per band the reference meets)",
            shape_name(shape),
            p.plant.label()
        ),
        met: excess == 0,
        detail: format!(
            "{runs} feedback runs, largest excess {excess}; most snaps: {} ({} snaps, {} band(s) met)",
            most.0, most.1, most.2
        ),
    }
}

/// How many copies (every π) of the band (lo, hi) the path from `a` to `b` meets.
fn crossings(lo: f64, hi: f64, a: f64, b: f64) -> u64 {
    let (a, b) = (a.min(b), a.max(b));
    let pi = std::f64::consts::PI;
    let k0 = ((a - hi) / pi).floor() as i64;
    let k1 = ((b - lo) / pi).ceil() as i64;
    (k0..=k1)
        .filter(|&k| {
            let s = k as f64 * pi;
            lo + s < b && a < hi + s
        })
        .count() as u64
}

fn step_panels(r: &[CaseResult]) -> Vec<Panel> {
    let mut panels = Vec::new();
    for shape in [ShapeKind::Window, ShapeKind::Cardioid] {
        for (mode, sensor) in [
            (Mode::Feedback, SensorKind::Camera),
            (Mode::Feedforward, SensorKind::None),
        ] {
            let series = PlantKind::ALL
                .iter()
                .filter_map(|&p| one(r, shape, p, mode, sensor, Test::Step { deg: 90.0 }))
                .map(|c| Series {
                    name: c.case.plant.label().to_owned(),
                    points: c.trace.clone(),
                    color: None,
                })
                .collect();
            panels.push(Panel {
                title: format!(
                    "90° step, {shape:?} shape, {}{}",
                    mode.label(),
                    if sensor == SensorKind::Camera {
                        ", camera sensor"
                    } else {
                        ""
                    }
                ),
                x_label: "time since the step (s)".into(),
                y_label: "axis − start (°)".into(),
                series,
            });
        }
    }
    panels
}

fn rate_panels(r: &[CaseResult], plant: PlantKind) -> Vec<Panel> {
    let mut panels = Vec::new();
    for shape in [ShapeKind::Window, ShapeKind::Cardioid] {
        let series = [
            (Mode::OpenLoop, SensorKind::None, "open loop (phase = 2φ)"),
            (Mode::Feedforward, SensorKind::None, "feedforward"),
            (Mode::Feedback, SensorKind::Camera, "ff + feedback, camera"),
            (
                Mode::Feedback,
                SensorKind::Ideal,
                "ff + feedback, ideal sensor",
            ),
        ]
        .iter()
        .map(|&(mode, sensor, name)| Series {
            name: name.to_owned(),
            points: find(r, shape, plant, mode, sensor, |t| {
                matches!(t, Test::Track { .. })
            })
            .filter_map(|c| Some((c.rate_rad_per_s?.log10(), c.rms_deg?.max(1e-9).log10())))
            .collect(),
            color: None,
        })
        .collect();
        panels.push(Panel {
            title: format!(
                "tracking error against the axis rate, {shape:?} shape, plant {}",
                plant.label()
            ),
            x_label: "log10 axis rate (rad/s)".into(),
            y_label: "log10 RMS error (°)".into(),
            series,
        });
    }
    panels
}

fn write_file(path: &Path, text: &str) -> Result<(), BenchError> {
    fs::write(path, text).map_err(|e| BenchError::Output {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Writes `summary.json`, `figures/*.svg` and `report.md` into `dir`; returns the summary.
pub fn write_report(
    dir: &Path,
    base: &Config,
    out: &BenchOutcome,
    command: &str,
) -> Result<BenchSummary, BenchError> {
    let fig_dir = dir.join("figures");
    fs::create_dir_all(&fig_dir).map_err(|e| BenchError::Output {
        path: fig_dir.clone(),
        message: e.to_string(),
    })?;
    let r = &out.results;
    let plants = plants_side(base)?;
    let targets = targets(r, &plants);
    let summary = BenchSummary {
        cases: r.clone(),
        plants: plants.clone(),
        targets: targets.clone(),
        runs_wall_s: out.runs_wall_s,
        ticks: out.ticks,
        runs: r.len(),
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| BenchError::Output {
        path: dir.join("summary.json"),
        message: e.to_string(),
    })?;
    write_file(&dir.join("summary.json"), &json)?;
    write_figures(&fig_dir, r)?;

    let mut md = String::new();
    let w = &mut md;
    let _ = writeln!(w, "# Servo bench\n");
    let _ = writeln!(
        w,
        "`{command}` — {} runs, {} ticks of the control loop in virtual time, {:.2} s wall for the \
         runs. Model: the config's shell (`{}`); every run is `precess run` with `[servo]` on the \
         sim backend (quasi-static plant). Errors are the simulator's truth against the \
         reference, in degrees of the axis φ.\n",
        r.len(),
        out.ticks,
        out.runs_wall_s,
        base.provenance.root()
    );
    let _ = writeln!(w, "## Targets\n\n| target | met | figure |\n|---|---|---|");
    for t in &targets {
        let _ = writeln!(
            w,
            "| {} | {} | {} |",
            t.what,
            if t.met { "yes" } else { "**no**" },
            t.detail
        );
    }
    md_plants(w, &plants);
    for shape in [ShapeKind::Window, ShapeKind::Cardioid] {
        let _ = writeln!(w, "\n## {shape:?} shape\n");
        md_steps(w, r, shape);
        md_holds(w, r, shape);
        md_tracking(w, r, shape);
    }
    let _ = writeln!(
        w,
        "\nSteps of {STEP_DEG:?}° start at {}° (away from the shell's symmetry axes 0° and 90°, \
         where every plant agrees with the model). Snaps are the simulated shell's (the truth); \
         in brackets those the servo detected from its measurements.\n",
        super::STEP_START_DEG
    );
    let _ = writeln!(w, "## Figures\n");
    for (f, caption) in FIGURES {
        let _ = writeln!(w, "### {caption}\n\n![{caption}](figures/{f})\n");
    }
    write_file(&dir.join("report.md"), &md)?;
    Ok(summary)
}

/// The figures, file and caption, in report order.
const FIGURES: [(&str, &str); 3] = [
    ("step_responses.svg", "90° step responses"),
    (
        "error_vs_rate.svg",
        "tracking error against the axis rate (plant α 1.10)",
    ),
    (
        "error_vs_rate_matched.svg",
        "tracking error against the axis rate (matched plant)",
    ),
];

/// Draws the [`FIGURES`] into `fig_dir`.
fn write_figures(fig_dir: &Path, r: &[CaseResult]) -> Result<(), BenchError> {
    let plot = |name: &str, panels: Vec<Panel>| -> Result<(), BenchError> {
        let text = svg::render(&panels).map_err(|message| BenchError::Output {
            path: fig_dir.join(name),
            message,
        })?;
        write_file(&fig_dir.join(name), &text)
    };
    plot(FIGURES[0].0, step_panels(r))?;
    plot(FIGURES[1].0, rate_panels(r, PlantKind::Alpha110))?;
    plot(FIGURES[2].0, rate_panels(r, PlantKind::Matched))
}

/// `report.md`: each plant's thresholds and its branch at the working amplitude.
fn md_plants(w: &mut String, plants: &[PlantBranch]) {
    let _ = writeln!(
        w,
        "\n## Plants: thresholds and branch at the working amplitude\n\n| shape | plant | V̄ (V) | V̄* | V̄** (uncapped) | unreachable bands at V̄ (rad, every π) |\n|---|---|---|---|---|---|"
    );
    for p in plants {
        let bands = if p.bands_rad.is_empty() {
            "none: continuous".to_owned()
        } else {
            p.bands_rad
                .iter()
                .map(|(a, b)| {
                    format!(
                        "({a:.3}, {b:.3}) = ({:.1}°, {:.1}°)",
                        a.to_degrees(),
                        b.to_degrees()
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            w,
            "| {:?} | {} | {:.0} | {} | {} | {} |",
            p.shape,
            p.plant.label(),
            p.amplitude_v,
            fmt(p.thresholds.v_star, 1),
            match p.v_double_star_uncapped {
                Some(u) => format!("{} ({u:.1})", fmt(p.thresholds.v_double_star, 1)),
                None => fmt(p.thresholds.v_double_star, 1),
            },
            bands
        );
    }
}

/// `report.md`: the step responses of one shape.
fn md_steps(w: &mut String, r: &[CaseResult], shape: ShapeKind) {
    let _ = writeln!(
        w,
        "### Step responses (from {}°)\n\n| plant | mode | sensor | step | settle to 0.5° (s) | overshoot (°) | peak V | snaps (detected) |\n|---|---|---|---|---|---|---|---|",
        super::STEP_START_DEG
    );
    for c in r.iter().filter(|c| c.case.shape == shape) {
        if let Test::Step { deg } = c.case.test {
            let _ = writeln!(
                w,
                "| {} | {} | {:?} | {deg:.0}° | {} | {} | {} | {} ({}) |",
                c.case.plant.label(),
                c.case.mode.label(),
                c.case.sensor,
                c.settle_s.map_or("> 3".to_owned(), |s| format!("{s:.3}")),
                fmt(c.overshoot_deg, 2),
                fmt(c.peak_v, 0),
                c.snaps,
                c.snaps_detected
            );
        }
    }
}

/// `report.md`: the hold errors of one shape, per plant and mode.
fn md_holds(w: &mut String, r: &[CaseResult], shape: ShapeKind) {
    let _ = writeln!(
        w,
        "\n### Hold error (RMS over {HOLD_DEG:?}°, after {} s)\n\n| plant | open loop | feedforward | ff + fb, ideal | ff + fb, camera |\n|---|---|---|---|---|",
        super::case::HOLD_SETTLE_S
    );
    for plant in PlantKind::ALL {
        let cells = LOOPS.map(|(m, s)| format!("{:.4}°", hold_rms(r, shape, plant, m, s)));
        let _ = writeln!(w, "| {} | {} |", plant.label(), cells.join(" | "));
    }
}

/// `report.md`: the tracking errors of one shape against the axis rate.
fn md_tracking(w: &mut String, r: &[CaseResult], shape: ShapeKind) {
    let _ = writeln!(
        w,
        "\n### Tracking one half-turn: RMS / max error (°) against the axis rate\n\n| plant | mode | sensor | {} |\n|---|---|---|{}",
        TRACK_DIVISORS.map(|d| format!("π/{d:.0}")).join(" | "),
        "---|".repeat(TRACK_DIVISORS.len())
    );
    for plant in PlantKind::ALL {
        for (mode, sensor) in LOOPS {
            let cells: Vec<String> = TRACK_DIVISORS
                .iter()
                .map(|&d| {
                    one(r, shape, plant, mode, sensor, Test::Track { divisor: d })
                        .map_or("—".to_owned(), |c| {
                            format!("{} / {}", fmt(c.rms_deg, 3), fmt(c.max_deg, 2))
                        })
                })
                .collect();
            let _ = writeln!(
                w,
                "| {} | {} | {:?} | {} |",
                plant.label(),
                mode.label(),
                sensor,
                cells.join(" | ")
            );
        }
    }
}
