//! Line figures as SVG text (plotters' SVG backend, no font library: labels stay `<text>`
//! elements whose layout plotters only estimates).

use plotters::coord::CoordTranslate;
use plotters::prelude::*;

/// One curve of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// (x, y) points, drawn as a polyline in order; a non-finite point breaks the line (so
    /// one series can hold several branches or the stable parts of one).
    pub points: Vec<(f64, f64)>,
    /// Line colour (RGB); None: the palette colour of the series' position.
    pub color: Option<(u8, u8, u8)>,
}

/// One chart; panels are stacked vertically.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Caption.
    pub title: String,
    /// x-axis label (with unit).
    pub x_label: String,
    /// y-axis label (with unit).
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
}

/// The key of a line series in a legend: a 20 px line in the series' style.
pub(crate) fn line_key(
    style: impl Into<ShapeStyle>,
) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    let style = style.into();
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style)
}

/// Draws the legend of `chart` (the keys and labels of its labelled series) in a
/// black-bordered box filled with white at `opacity`, at `position`, the labels in
/// sans-serif at `font_px`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    opacity: f64,
    font_px: u32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK)
        .label_font(("sans-serif", font_px))
        .draw()
}

/// Width of a figure, px.
pub const WIDTH_PX: u32 = 800;
/// Height of one panel, px.
pub const PANEL_HEIGHT_PX: u32 = 360;

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1e-9)
    };
    (lo - pad, hi + pad)
}

/// Renders the panels into one SVG document. Errors are plotters' drawing errors as text.
pub fn render(panels: &[Panel]) -> Result<String, String> {
    let n = panels.len().max(1) as u32;
    let mut buf = String::new();
    {
        let root =
            SVGBackend::with_string(&mut buf, (WIDTH_PX, PANEL_HEIGHT_PX * n)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((n as usize, 1));
        for (area, panel) in areas.iter().zip(panels) {
            let pts = || panel.series.iter().flat_map(|s| s.points.iter());
            let (x0, x1) = range(pts().map(|p| p.0));
            let (y0, y1) = range(pts().map(|p| p.1));
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc(panel.x_label.as_str())
                .y_desc(panel.y_label.as_str())
                .draw()
                .map_err(|e| e.to_string())?;
            for (i, s) in panel.series.iter().enumerate() {
                let color = match s.color {
                    Some((r, g, b)) => RGBColor(r, g, b).to_rgba(),
                    None => Palette99::pick(i).to_rgba(),
                };
                let runs = s
                    .points
                    .split(|p| !(p.0.is_finite() && p.1.is_finite()))
                    .filter(|r| !r.is_empty());
                let mut labelled = false;
                for run in runs {
                    let drawn = chart
                        .draw_series(LineSeries::new(run.iter().copied(), color.stroke_width(2)))
                        .map_err(|e| e.to_string())?;
                    if !labelled {
                        drawn.label(s.name.as_str()).legend(line_key(color));
                        labelled = true;
                    }
                }
            }
            if panel.series.len() > 1 {
                // plotters' defaults: middle right, 12 px labels.
                draw_legend(&mut chart, SeriesLabelPosition::MiddleRight, 0.8, 12)
                    .map_err(|e| e.to_string())?;
            }
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(buf)
}
