//! The CSV of `precess track` (`t_s,phi_rad,k_per_m,quality`, SPEC §12) read as an axis
//! series for `identify precession --csv`: the run's law turns time into the phase,
//! t = phase0 + ω·t_s; frames without φ (quality 0, empty fields) are skipped.
//!
//! The header names the four columns in any order; blank lines and lines starting with `#`
//! are skipped; every present value must be a finite number and t_s must increase strictly.

use super::axis_series::AxisSeries;

/// A bad track CSV: the line (1-based) and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackCsvError {
    /// No header.
    #[error("empty: expected a header line `t_s,phi_rad,k_per_m,quality`")]
    Empty,
    /// The header does not name the four columns.
    #[error("line {line}: header `{found}`: expected the columns t_s, phi_rad, k_per_m, quality")]
    WrongColumns {
        /// Line number.
        line: usize,
        /// The header as found.
        found: String,
    },
    /// A line with the wrong number of fields.
    #[error("line {line}: {fields} field(s), expected 4 (t_s,phi_rad,k_per_m,quality)")]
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
    /// Time does not increase.
    #[error(
        "line {line}: t_s = {value} does not increase (previous {previous} on line {previous_line})"
    )]
    NotIncreasing {
        /// Line number.
        line: usize,
        /// The time found.
        value: f64,
        /// The previous time.
        previous: f64,
        /// Its line.
        previous_line: usize,
    },
    /// No frame with φ.
    #[error("no frame with a φ (every line has quality 0 or an empty phi_rad): nothing to fit")]
    NoReadable,
    /// The law's rate or phase is not usable.
    #[error("{0}")]
    Law(String),
}

/// Whether the first header line of `text` is a track CSV's (it names `t_s`).
pub fn is_track_csv(text: &str) -> bool {
    text.lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .is_some_and(|h| h.split(',').any(|c| c.trim() == "t_s"))
}

/// Parses a track CSV into phases t = `phase0_rad` + `rate_rad_per_s`·t_s and φ.
pub fn parse_track_csv(
    text: &str,
    rate_rad_per_s: f64,
    phase0_rad: f64,
) -> Result<AxisSeries, TrackCsvError> {
    if !(rate_rad_per_s.is_finite() && rate_rad_per_s > 0.0) {
        return Err(TrackCsvError::Law(format!(
            "--rate-rad-per-s {rate_rad_per_s}: must be finite and > 0 (the phase must increase)"
        )));
    }
    if !phase0_rad.is_finite() {
        return Err(TrackCsvError::Law(format!(
            "--phase0-rad {phase0_rad}: must be finite"
        )));
    }
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hline, header) = lines.next().ok_or(TrackCsvError::Empty)?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |name: &str| cols.iter().position(|c| *c == name);
    let (Some(it), Some(ip), Some(ik), Some(iq), 4) = (
        find("t_s"),
        find("phi_rad"),
        find("k_per_m"),
        find("quality"),
        cols.len(),
    ) else {
        return Err(TrackCsvError::WrongColumns {
            line: hline,
            found: header.to_owned(),
        });
    };
    let mut out = AxisSeries {
        t_phase_rad: Vec::new(),
        phi_rad: Vec::new(),
    };
    let mut prev: Option<(f64, usize)> = None;
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != 4 {
            return Err(TrackCsvError::FieldCount {
                line,
                fields: fields.len(),
            });
        }
        let num = |i: usize, column: &'static str| -> Result<Option<f64>, TrackCsvError> {
            if fields[i].is_empty() {
                return Ok(None);
            }
            fields[i]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .map(Some)
                .ok_or_else(|| TrackCsvError::NotANumber {
                    line,
                    column,
                    text: fields[i].to_owned(),
                })
        };
        let t = num(it, "t_s")?.ok_or_else(|| TrackCsvError::NotANumber {
            line,
            column: "t_s",
            text: String::new(),
        })?;
        let phi = num(ip, "phi_rad")?;
        num(ik, "k_per_m")?;
        let q = num(iq, "quality")?.unwrap_or(0.0);
        if let Some((p, pl)) = prev
            && t <= p
        {
            return Err(TrackCsvError::NotIncreasing {
                line,
                value: t,
                previous: p,
                previous_line: pl,
            });
        }
        prev = Some((t, line));
        if let Some(phi) = phi
            && q > 0.0
        {
            out.t_phase_rad.push(phase0_rad + rate_rad_per_s * t);
            out.phi_rad.push(phi);
        }
    }
    if out.t_phase_rad.is_empty() {
        return Err(TrackCsvError::NoReadable);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_track_csv_and_skips_unreadable_frames() {
        let text = "t_s,phi_rad,k_per_m,quality\n0.0,0.1,4.3,0.9\n0.5,,,0\n1.0,0.2,4.31,0.8\n";
        assert!(is_track_csv(text));
        assert!(!is_track_csv("t_phase_rad,phi_rad\n0,0\n"));
        let s = parse_track_csv(text, 0.5, 1.0).unwrap();
        assert_eq!(s.t_phase_rad, vec![1.0, 1.5]);
        assert_eq!(s.phi_rad, vec![0.1, 0.2]);
        // Columns in another order.
        let s = parse_track_csv("quality,k_per_m,phi_rad,t_s\n1,4,0.3,2\n", 1.0, 0.0).unwrap();
        assert_eq!((s.t_phase_rad[0], s.phi_rad[0]), (2.0, 0.3));
    }

    #[test]
    fn bad_lines_name_the_line() {
        let e = parse_track_csv("t_s,phi_rad,k_per_m,quality\n0,x,1,1\n", 1.0, 0.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "line 2: phi_rad = `x` is not a finite number"
        );
        let e = parse_track_csv("t_s,phi_rad,k_per_m,quality\n1,0,1,1\n1,0,1,1\n", 1.0, 0.0)
            .unwrap_err();
        assert!(matches!(e, TrackCsvError::NotIncreasing { line: 3, .. }));
        let e = parse_track_csv("t_s,phi_rad\n", 1.0, 0.0).unwrap_err();
        assert!(matches!(e, TrackCsvError::WrongColumns { line: 1, .. }));
        let e = parse_track_csv("t_s,phi_rad,k_per_m,quality\n0,,,0\n", 1.0, 0.0).unwrap_err();
        assert_eq!(e, TrackCsvError::NoReadable);
        assert!(parse_track_csv("t_s,phi_rad,k_per_m,quality\n", -1.0, 0.0).is_err());
    }
}
