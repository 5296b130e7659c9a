//! A measured axis-angle series for `precess identify precession`: the CSV the paper's
//! ImageJ tracking gives (`t_phase_rad,phi_rad`, φ an axis known mod π), read with errors
//! that name the line, and the figure of the data against the fitted model.
//!
//! The CSV: a header line naming the two columns `t_phase_rad` and `phi_rad` (either order),
//! then one sample per line; blank lines and lines starting with `#` are skipped. Every value
//! must be a finite number and the phase must increase strictly from line to line.

use std::f64::consts::PI;

use super::svg::{self, Panel, Series};

/// A bad CSV: the line (1-based, as an editor shows it) and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AxisCsvError {
    /// No header (an empty file, or only blank and comment lines).
    #[error("empty: expected a header line `t_phase_rad,phi_rad`")]
    Empty,
    /// The header does not name exactly the two columns.
    #[error("line {line}: header `{found}`: expected the two columns t_phase_rad and phi_rad")]
    WrongColumns {
        /// Line number.
        line: usize,
        /// The header as found.
        found: String,
    },
    /// A header and no samples.
    #[error("line {line}: a header but no samples after it")]
    NoSamples {
        /// The header's line.
        line: usize,
    },
    /// A line with the wrong number of fields.
    #[error("line {line}: {fields} field(s), expected 2 (t_phase_rad,phi_rad)")]
    FieldCount {
        /// Line number.
        line: usize,
        /// Fields found.
        fields: usize,
    },
    /// A field that is not a number, or not finite.
    #[error("line {line}: {column} = `{text}` is not a finite number")]
    NotANumber {
        /// Line number.
        line: usize,
        /// Column name.
        column: &'static str,
        /// The text found.
        text: String,
    },
    /// The phase does not increase.
    #[error(
        "line {line}: t_phase_rad = {value} does not increase (previous sample {previous} on line {previous_line}); the phase must increase strictly"
    )]
    NotIncreasing {
        /// Line number.
        line: usize,
        /// The phase found.
        value: f64,
        /// The previous phase.
        previous: f64,
        /// Its line.
        previous_line: usize,
    },
}

impl AxisCsvError {
    /// The line the error is on (None for an empty file).
    pub fn line(&self) -> Option<usize> {
        match self {
            AxisCsvError::Empty => None,
            AxisCsvError::WrongColumns { line, .. }
            | AxisCsvError::NoSamples { line }
            | AxisCsvError::FieldCount { line, .. }
            | AxisCsvError::NotANumber { line, .. }
            | AxisCsvError::NotIncreasing { line, .. } => Some(*line),
        }
    }
}

/// A validated series: phases strictly increasing, every value finite.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSeries {
    /// Phase t of each sample, rad.
    pub t_phase_rad: Vec<f64>,
    /// Measured axis φ, rad (mod π).
    pub phi_rad: Vec<f64>,
}

/// Parses the CSV text.
pub fn parse_axis_csv(text: &str) -> Result<AxisSeries, AxisCsvError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hline, header) = lines.next().ok_or(AxisCsvError::Empty)?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let (it, ip) = match cols.as_slice() {
        ["t_phase_rad", "phi_rad"] => (0, 1),
        ["phi_rad", "t_phase_rad"] => (1, 0),
        _ => {
            return Err(AxisCsvError::WrongColumns {
                line: hline,
                found: header.to_owned(),
            });
        }
    };
    let mut out = AxisSeries {
        t_phase_rad: Vec::new(),
        phi_rad: Vec::new(),
    };
    let mut prev: Option<(f64, usize)> = None;
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != 2 {
            return Err(AxisCsvError::FieldCount {
                line,
                fields: fields.len(),
            });
        }
        let num = |i: usize, column: &'static str| -> Result<f64, AxisCsvError> {
            fields[i]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| AxisCsvError::NotANumber {
                    line,
                    column,
                    text: fields[i].to_owned(),
                })
        };
        let t = num(it, "t_phase_rad")?;
        let phi = num(ip, "phi_rad")?;
        if let Some((p, pl)) = prev
            && t <= p
        {
            return Err(AxisCsvError::NotIncreasing {
                line,
                value: t,
                previous: p,
                previous_line: pl,
            });
        }
        prev = Some((t, line));
        out.t_phase_rad.push(t);
        out.phi_rad.push(phi);
    }
    if out.t_phase_rad.is_empty() {
        return Err(AxisCsvError::NoSamples { line: hline });
    }
    Ok(out)
}

/// `x` wrapped to [0, π).
fn mod_pi(x: f64) -> f64 {
    let w = x.rem_euclid(PI);
    if w >= PI { 0.0 } else { w }
}

/// Points (t, φ mod π) with a break wherever φ wraps.
fn wrapped_line(t: &[f64], phi: &[f64]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(t.len() + 8);
    let mut prev: Option<f64> = None;
    for (&x, &y) in t.iter().zip(phi) {
        let y = mod_pi(y);
        if prev.is_some_and(|p| (y - p).abs() > 0.5 * PI) {
            out.push((f64::NAN, f64::NAN));
        }
        out.push((x, y));
        prev = Some(y);
    }
    out
}

/// The figure: measured φ (mod π) and the fitted model against the phase, and the residuals.
pub fn fit_figure(
    series: &AxisSeries,
    model_phi_rad: &[f64],
    residuals_rad: &[f64],
    title: &str,
) -> Result<String, String> {
    let t = &series.t_phase_rad;
    let panels = vec![
        Panel {
            title: title.to_owned(),
            x_label: "phase t [rad]".into(),
            y_label: "axis phi mod pi [rad]".into(),
            series: vec![
                Series {
                    name: "measured".into(),
                    points: wrapped_line(t, &series.phi_rad),
                    color: Some((120, 120, 120)),
                },
                Series {
                    name: "fitted model".into(),
                    points: wrapped_line(t, model_phi_rad),
                    color: Some((200, 30, 30)),
                },
            ],
        },
        Panel {
            title: "Residuals phi_model - phi (wrapped to (-pi/2, pi/2])".into(),
            x_label: "phase t [rad]".into(),
            y_label: "residual [mrad]".into(),
            series: vec![Series {
                name: "residual".into(),
                points: t
                    .iter()
                    .zip(residuals_rad)
                    .map(|(&x, &r)| (x, r * 1e3))
                    .collect(),
                color: Some((30, 80, 200)),
            }],
        },
    ];
    svg::render(&panels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_names_the_line_of_each_error() {
        let ok = parse_axis_csv("# tracked\nt_phase_rad,phi_rad\n0.0,1.5\n\n0.1,1.4\r\n").unwrap();
        assert_eq!(ok.t_phase_rad, vec![0.0, 0.1]);
        let swapped = parse_axis_csv("phi_rad, t_phase_rad\n1.5,0.0\n1.4,0.2\n").unwrap();
        assert_eq!(swapped.t_phase_rad, vec![0.0, 0.2]);
        let cases: [(&str, &str); 8] = [
            ("", "empty: expected a header line `t_phase_rad,phi_rad`"),
            (
                "# only a comment\n\n",
                "empty: expected a header line `t_phase_rad,phi_rad`",
            ),
            (
                "t,phi\n0,1\n",
                "line 1: header `t,phi`: expected the two columns t_phase_rad and phi_rad",
            ),
            (
                "t_phase_rad,phi_rad\n",
                "line 1: a header but no samples after it",
            ),
            (
                "t_phase_rad,phi_rad\n0,1\n0.1,NaN\n",
                "line 3: phi_rad = `NaN` is not a finite number",
            ),
            (
                "t_phase_rad,phi_rad\n0,1\n0.2,1\n0.1,1\n",
                "line 4: t_phase_rad = 0.1 does not increase (previous sample 0.2 on line 3); the phase must increase strictly",
            ),
            (
                "t_phase_rad,phi_rad\n0,1,2\n",
                "line 2: 3 field(s), expected 2 (t_phase_rad,phi_rad)",
            ),
            (
                "t_phase_rad,phi_rad,k\n0,1,2\n",
                "line 1: header `t_phase_rad,phi_rad,k`: expected the two columns t_phase_rad and phi_rad",
            ),
        ];
        for (text, want) in cases {
            assert_eq!(
                parse_axis_csv(text).unwrap_err().to_string(),
                want,
                "{text:?}"
            );
        }
        assert_eq!(
            parse_axis_csv("t_phase_rad,phi_rad\n0,1\n0,2\n")
                .unwrap_err()
                .line(),
            Some(3)
        );
    }
}
