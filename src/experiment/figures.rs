//! The sweep report's SVG figures (plotters, SVG backend, no font files: text stays `<text>`).
//!
//! - [`theta_vs_phase`]: θ(t) of every rate, snap-throughs marked (paper Fig. 9c);
//! - [`voltages`]: V1..V3 of one run against the phase, ramps included;
//! - [`curvature_loci`]: loci of the inelastic curvature k̄(t) and of the equilibrium
//!   curvature k(t) in (k11, k22, k12) space with the cone det k = 0 (Fig. 9a), as a 3-D
//!   projection and a view along the cone's axis (1, 1, 0);
//! - [`rotation_vs_amplitude`]: total rotation against V̄ with the thresholds: the three
//!   regimes of Fig. 6;
//! - [`regimes`]: θ(t) by the tracker at one amplitude per regime (Fig. 6, bottom row);
//! - [`dynamic_vs_quasi_static`]: θ_dynamic − θ_quasi-static against the phase.

use std::f64::consts::{PI, TAU};
use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::svg::{draw_legend, line_key};
use super::sweep::{RunResult, SweepError, rate_text};

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

const FONT: &str = "sans-serif";
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];
const GREY: RGBColor = RGBColor(150, 150, 150);

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn plot_err<E: std::fmt::Display>(path: &Path) -> impl FnOnce(E) -> SweepError + '_ {
    move |e| SweepError::Plot {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

fn finite_range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 1.0, hi + 1.0);
    }
    let p = pad * (hi - lo);
    (lo - p, hi + p)
}

fn with_root(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> Result<(), String>,
) -> Result<(), SweepError> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err(path))?;
    draw(&root).map_err(plot_err(path))?;
    root.present().map_err(plot_err(path))
}

/// A plotters error as the text of a [`SweepError::Plot`].
fn error_text<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The frame of a 2-D line figure: its caption, margin and label areas, and the axes'
/// descriptions (with units).
struct Frame<'t> {
    caption: &'t str,
    caption_px: u32,
    margin_px: u32,
    x_label_px: u32,
    y_label_px: u32,
    x_desc: &'t str,
    y_desc: &'t str,
}

impl Frame<'_> {
    /// The frame of most figures: an 18 px caption, a 12 px margin, 45 px under the x axis
    /// and 60 px left of the y axis (caption and descriptions to be given).
    const STANDARD: Frame<'static> = Frame {
        caption: "",
        caption_px: 18,
        margin_px: 12,
        x_label_px: 45,
        y_label_px: 60,
        x_desc: "",
        y_desc: "",
    };

    /// The chart of `x` × `y` on `area`, caption and mesh drawn.
    fn chart<'a, 'b>(
        &self,
        area: &'a Area<'b>,
        x: std::ops::Range<f64>,
        y: std::ops::Range<f64>,
    ) -> Result<Chart<'a, 'b>, String> {
        let mut chart = ChartBuilder::on(area)
            .caption(self.caption, (FONT, self.caption_px))
            .margin(self.margin_px)
            .x_label_area_size(self.x_label_px)
            .y_label_area_size(self.y_label_px)
            .build_cartesian_2d(x, y)
            .map_err(error_text)?;
        chart
            .configure_mesh()
            .x_desc(self.x_desc)
            .y_desc(self.y_desc)
            .draw()
            .map_err(error_text)?;
        Ok(chart)
    }
}

/// θ(t) of every run (x = actuation phase, so rates overlay), snap-throughs marked.
pub fn theta_vs_phase(path: &Path, runs: &[&RunResult], title: &str) -> Result<(), SweepError> {
    with_root(path, (960, 540), |root| {
        let xs = runs.iter().flat_map(|r| r.trace.phase_rad.iter().copied());
        let ys = runs.iter().flat_map(|r| r.trace.theta_rad.iter().copied());
        let (x0, x1) = finite_range(xs, 0.01);
        let (y0, y1) = finite_range(ys, 0.05);
        let mut chart = Frame {
            caption: title,
            caption_px: 20,
            x_desc: "actuation phase t (rad)",
            y_desc: "θ unwrapped (rad)",
            ..Frame::STANDARD
        }
        .chart(root, x0..x1, y0..y1)?;
        for (i, r) in runs.iter().enumerate() {
            let c = color(i);
            let pts: Vec<(f64, f64)> = r
                .trace
                .phase_rad
                .iter()
                .zip(&r.trace.theta_rad)
                .map(|(&x, &y)| (x, y))
                .filter(|(_, y)| y.is_finite())
                .collect();
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(error_text)?
                .label(format!(
                    "{} {:.0} V {}: rotation {:+.3} rad, {} snap(s)",
                    rate_text(r.rate_rad_per_s),
                    r.amplitude_v,
                    r.fidelity,
                    r.total_rotation_rad,
                    r.snaps
                ))
                .legend(line_key(c.stroke_width(2)));
            // Snap-throughs: a cross at the fold, on θ just after it.
            let marks: Vec<(f64, f64)> = r
                .snap_events
                .iter()
                .filter_map(|e| {
                    let k = r.trace.tick.iter().position(|&t| t >= e.tick)?;
                    Some((e.phase_rad, r.trace.theta_rad[k]))
                })
                .collect();
            chart
                .draw_series(
                    marks
                        .into_iter()
                        .map(|p| Cross::new(p, 7, BLACK.stroke_width(2))),
                )
                .map_err(error_text)?;
        }
        for (x, label) in [(0.0, "t = 0"), (TAU, "t = 2π")] {
            if x0 <= x && x <= x1 {
                chart
                    .draw_series(LineSeries::new(vec![(x, y0), (x, y1)], GREY))
                    .map_err(error_text)?;
                chart
                    .draw_series(std::iter::once(Text::new(label, (x, y1), (FONT, 13))))
                    .map_err(error_text)?;
            }
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 0.85, 13).map_err(error_text)
    })
}

/// V1..V3 of one run against the phase (ramps included).
pub fn voltages(path: &Path, run: &RunResult) -> Result<(), SweepError> {
    with_root(path, (960, 420), |root| {
        let t = &run.trace;
        let (x0, x1) = finite_range(t.phase_rad.iter().copied(), 0.01);
        let caption = format!(
            "Cardioid voltages (eq:cardioids) of {}: {} , V̄ = {:.0} V, ramps included",
            run.name,
            rate_text(run.rate_rad_per_s),
            run.amplitude_v
        );
        let mut chart = Frame {
            caption: &caption,
            x_desc: "actuation phase t (rad)",
            y_desc: "output voltage (V)",
            ..Frame::STANDARD
        }
        .chart(root, x0..x1, -50.0..(run.amplitude_v * 1.08).max(100.0))?;
        for ch in 0..3 {
            let c = color(ch);
            let pts: Vec<(f64, f64)> = t
                .phase_rad
                .iter()
                .zip(&t.volts)
                .map(|(&x, v)| (x, v[ch]))
                .collect();
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(error_text)?
                .label(format!("V{}", ch + 1))
                .legend(line_key(c.stroke_width(2)));
        }
        draw_legend(&mut chart, SeriesLabelPosition::MiddleRight, 0.85, 13).map_err(error_text)
    })
}

/// Voigt (k11, k22, 2k12) → plot coordinates (k11, k12, k22): y is plotters' vertical axis.
fn xyz(k: &[f64; 3]) -> (f64, f64, f64) {
    (k[0], 0.5 * k[2], k[1])
}

/// Loci of k̄(t) and k(t) in (k11, k22, k12) with the cone of inextensible curvatures:
/// a 3-D projection (left) and the view along the cone's axis (1, 1, 0) (right).
pub fn curvature_loci(path: &Path, runs: &[&RunResult]) -> Result<(), SweepError> {
    with_root(path, (1100, 560), |root| {
        let (left, right) = root.split_horizontally(600);
        // Extent: the equilibrium curvature magnitude.
        let kmax = runs
            .iter()
            .flat_map(|r| r.trace.k_voigt.iter())
            .map(|k| (k[0] + k[1]).abs())
            .filter(|v| v.is_finite())
            .fold(1.0f64, f64::max)
            * 1.15;
        let mut chart = ChartBuilder::on(&left)
            .caption("k̄(t) (inner) and k(t) on the cone det k = 0", (FONT, 17))
            .margin(10)
            .build_cartesian_3d(0.0..kmax, -0.5 * kmax..0.5 * kmax, 0.0..kmax)
            .map_err(error_text)?;
        chart.with_projection(|mut p| {
            p.pitch = 0.35;
            p.yaw = 0.75;
            p.scale = 0.85;
            p.into_matrix()
        });
        chart
            .configure_axes()
            .light_grid_style(GREY.mix(0.2))
            .max_light_lines(3)
            .label_style((FONT, 11))
            .draw()
            .map_err(error_text)?;
        // Cone: rulings k (cos²φ, sin²φ, sinφ cosφ) and circles at two radii.
        for i in 0..12 {
            let phi = PI * i as f64 / 12.0;
            let (sn, cs) = phi.sin_cos();
            let dir = [cs * cs, sn * sn, 2.0 * sn * cs];
            let pts: Vec<_> = [0.0, kmax]
                .iter()
                .map(|&r| xyz(&[r * dir[0], r * dir[1], r * dir[2]]))
                .collect();
            chart
                .draw_series(LineSeries::new(pts, GREY.mix(0.6)))
                .map_err(error_text)?;
        }
        for r in [0.5 * kmax, kmax] {
            let pts: Vec<_> = (0..=96)
                .map(|i| {
                    let phi = PI * i as f64 / 96.0;
                    let (sn, cs) = phi.sin_cos();
                    xyz(&[r * cs * cs, r * sn * sn, 2.0 * r * sn * cs])
                })
                .collect();
            chart
                .draw_series(LineSeries::new(pts, GREY.mix(0.6)))
                .map_err(error_text)?;
        }
        for (i, r) in runs.iter().enumerate() {
            let c = color(i);
            let k: Vec<_> = finite_points(&r.trace.k_voigt, xyz);
            chart
                .draw_series(LineSeries::new(k, c.stroke_width(2)))
                .map_err(error_text)?;
            let kb: Vec<_> = finite_points(&r.trace.kbar_voigt, xyz);
            chart
                .draw_series(LineSeries::new(kb, BLACK.stroke_width(1)))
                .map_err(error_text)?;
        }
        for (label, p) in [
            ("k11", (kmax, 0.0, 0.0)),
            ("k22", (0.0, 0.0, kmax)),
            ("k12", (0.0, 0.5 * kmax, 0.0)),
        ] {
            chart
                .draw_series(std::iter::once(Text::new(label, p, (FONT, 14))))
                .map_err(error_text)?;
        }

        // View along (1, 1, 0): deviatoric coordinates ((k11 − k22)/2, k12).
        let dev = |k: &[f64; 3]| (0.5 * (k[0] - k[1]), 0.5 * k[2]);
        let half = 0.5 * kmax;
        let mut chart = Frame {
            caption: "view along the cone axis (1, 1, 0)",
            caption_px: 17,
            margin_px: 10,
            x_label_px: 40,
            y_label_px: 50,
            x_desc: "(k11 − k22)/2 (1/m)",
            y_desc: "k12 (1/m)",
        }
        .chart(&right, -half..half, -half..half)?;
        for (i, r) in runs.iter().enumerate() {
            let c = color(i);
            let k: Vec<_> = finite_points(&r.trace.k_voigt, dev);
            chart
                .draw_series(LineSeries::new(k, c.stroke_width(2)))
                .map_err(error_text)?
                .label(format!("k(t), {}", rate_text(r.rate_rad_per_s)))
                .legend(line_key(c.stroke_width(2)));
            let kb: Vec<_> = finite_points(&r.trace.kbar_voigt, dev);
            let series = chart
                .draw_series(LineSeries::new(kb, BLACK.stroke_width(1)))
                .map_err(error_text)?;
            if i == 0 {
                series.label("k̄(t) (inelastic)").legend(line_key(BLACK));
            }
        }
        draw_legend(&mut chart, SeriesLabelPosition::MiddleRight, 0.85, 12).map_err(error_text)
    })
}

/// One point of an amplitude scan.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ScanPoint {
    /// V̄, volts.
    pub amplitude_v: f64,
    /// θ(2π) − θ(0), rad.
    pub rotation_rad: f64,
    /// Snap-throughs in the cycle.
    pub snaps: usize,
}

/// Vertical marker lines of a figure: (x, label, colour index).
pub type Marker<'a> = (f64, &'a str, usize);

/// |total rotation|/2π against V̄: tracker scan (line), runs (squares), thresholds (lines).
pub fn rotation_vs_amplitude(
    path: &Path,
    scan: &[ScanPoint],
    runs: &[(f64, f64, u64)],
    markers: &[Marker<'_>],
) -> Result<(), SweepError> {
    with_root(path, (960, 540), |root| {
        let mut chart = Frame {
            caption: "Total rotation of θ over one cycle against the amplitude: the three regimes",
            x_desc: "amplitude V̄ (V)",
            y_desc: "|θ(2π) − θ(0)| / 2π",
            ..Frame::STANDARD
        }
        .chart(root, 0.0..1550.0, -0.05..1.25)?;
        let turns = |r: f64| r.abs() / TAU;
        chart
            .draw_series(LineSeries::new(
                scan.iter().map(|p| (p.amplitude_v, turns(p.rotation_rad))),
                BLACK.stroke_width(1),
            ))
            .map_err(error_text)?
            .label("quasi-static tracker (uc track), one cycle from the global minimum")
            .legend(line_key(BLACK));
        chart
            .draw_series(scan.iter().map(|p| {
                let c = if p.snaps > 0 { color(1) } else { BLACK };
                Circle::new((p.amplitude_v, turns(p.rotation_rad)), 4, c.filled())
            }))
            .map_err(error_text)?
            .label("tracker point (red: with snap-through)")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, color(1).filled()));
        if !runs.is_empty() {
            chart
                .draw_series(runs.iter().map(|&(a, r, snaps)| {
                    let c = if snaps > 0 { color(1) } else { color(0) };
                    Rectangle::new(
                        [(a - 8.0, turns(r) - 0.012), (a + 8.0, turns(r) + 0.012)],
                        c.stroke_width(2),
                    )
                }))
                .map_err(error_text)?
                .label("runs through the control loop (threshold probes, sweep points)")
                .legend(|(x, y)| {
                    Rectangle::new([(x + 5, y - 4), (x + 15, y + 4)], color(0).stroke_width(2))
                });
        }
        for (i, &(x, label, c)) in markers.iter().enumerate() {
            let col = color(c);
            chart
                .draw_series(LineSeries::new(
                    vec![(x, -0.05), (x, 1.25)],
                    col.stroke_width(1),
                ))
                .map_err(error_text)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label.to_owned(),
                    (x + 6.0, 1.2 - 0.06 * i as f64),
                    (FONT, 12).into_font().color(&col),
                )))
                .map_err(error_text)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight, 0.85, 12).map_err(error_text)
    })
}

/// A tracked cycle with its θ(t) samples, for [`regimes`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedTrace {
    /// V̄, volts.
    pub amplitude_v: f64,
    /// (t, θ unwrapped) samples.
    pub points: Vec<(f64, f64)>,
    /// Snaps (t, θ after).
    pub snaps: Vec<(f64, f64)>,
    /// Which regime (text).
    pub label: String,
}

/// θ(t) by the tracker at one amplitude per regime.
pub fn regimes(path: &Path, traces: &[TrackedTrace]) -> Result<(), SweepError> {
    with_root(path, (960, 540), |root| {
        let ys = traces.iter().flat_map(|t| t.points.iter().map(|p| p.1));
        let (y0, y1) = finite_range(ys, 0.05);
        let mut chart = Frame {
            caption: "θ(t) over one cycle from the global minimum at t = 0 (quasi-static tracker)",
            x_desc: "actuation phase t (rad)",
            y_desc: "θ unwrapped (rad)",
            ..Frame::STANDARD
        }
        .chart(root, 0.0..TAU, y0..y1)?;
        for (i, t) in traces.iter().enumerate() {
            let c = color(i);
            chart
                .draw_series(LineSeries::new(t.points.clone(), c.stroke_width(2)))
                .map_err(error_text)?
                .label(t.label.clone())
                .legend(line_key(c.stroke_width(2)));
            chart
                .draw_series(
                    t.snaps
                        .iter()
                        .map(|&p| Cross::new(p, 7, BLACK.stroke_width(2))),
                )
                .map_err(error_text)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerLeft, 0.85, 13).map_err(error_text)
    })
}

/// θ_dynamic − θ_quasi-static against the phase, per rate.
pub fn dynamic_vs_quasi_static(path: &Path, runs: &[&RunResult]) -> Result<(), SweepError> {
    with_root(path, (960, 480), |root| {
        let series: Vec<(&RunResult, &[[f64; 2]])> = runs
            .iter()
            .filter_map(|r| {
                Some((
                    *r,
                    r.dynamic_vs_quasi_static.as_ref()?.diff_trace.as_slice(),
                ))
            })
            .collect();
        let xs = series.iter().flat_map(|(_, d)| d.iter().map(|p| p[0]));
        let ys = series.iter().flat_map(|(_, d)| d.iter().map(|p| p[1]));
        let (x0, x1) = finite_range(xs, 0.01);
        let (y0, y1) = finite_range(ys, 0.1);
        let mut chart = Frame {
            caption: "θ_dynamic − θ_quasi-static (same run, same ticks)",
            y_label_px: 80,
            x_desc: "actuation phase t (rad)",
            y_desc: "Δθ (rad)",
            ..Frame::STANDARD
        }
        .chart(root, x0..x1, y0..y1)?;
        for (i, (r, d)) in series.iter().enumerate() {
            let c = color(i);
            chart
                .draw_series(LineSeries::new(
                    d.iter().map(|p| (p[0], p[1])),
                    c.stroke_width(2),
                ))
                .map_err(error_text)?
                .label(format!(
                    "{} {:.0} V",
                    rate_text(r.rate_rad_per_s),
                    r.amplitude_v
                ))
                .legend(line_key(c.stroke_width(2)));
        }
        draw_legend(&mut chart, SeriesLabelPosition::MiddleRight, 0.85, 13).map_err(error_text)
    })
}

/// The finite curvature samples of a trace, projected for a 2-D or 3-D chart (samples the
/// model could not provide, e.g. measured runs, are NaN and skipped).
fn finite_points<P>(samples: &[[f64; 3]], project: impl Fn(&[f64; 3]) -> P) -> Vec<P> {
    samples
        .iter()
        .filter(|k| k.iter().all(|v| v.is_finite()))
        .map(project)
        .collect()
}
