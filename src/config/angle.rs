//! Angles and angular rates written as numbers or as simple multiples of π.

use std::f64::consts::PI;

/// Parses `"0.5"`, `"pi"`, `"-pi/6"`, `"pi/150"`, `"2*pi/3"`, `"3pi/4"`, `"1.5*pi"` (also `π`;
/// spaces are ignored). Returns `None` for anything else, including non-finite numbers and
/// a zero divisor.
///
/// `k*pi/d` is evaluated as `(k·π)/d`, so `"pi/30"` is exactly `PI / 30.0` and `"2*pi/3"` is
/// exactly `2.0 * PI / 3.0`.
pub fn parse_angle(text: &str) -> Option<f64> {
    let s: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    let (sign, rest) = match s.as_bytes().first()? {
        b'-' => (-1.0, &s[1..]),
        b'+' => (1.0, &s[1..]),
        _ => (1.0, &s[..]),
    };
    let pi_at = rest
        .find("pi")
        .map(|i| (i, 2))
        .or(rest.find('π').map(|i| (i, 'π'.len_utf8())));
    let value = match pi_at {
        None => number(rest)?,
        Some((i, len)) => {
            let before = &rest[..i];
            let after = &rest[i + len..];
            let coef = match before.strip_suffix('*').unwrap_or(before) {
                "" if before.is_empty() => 1.0,
                "" => return None, // a lone "*pi"
                c => number(c)?,
            };
            let divisor = match after {
                "" => 1.0,
                d => number(d.strip_prefix('/')?)?,
            };
            if divisor == 0.0 {
                return None;
            }
            coef * PI / divisor
        }
    };
    let v = sign * value;
    v.is_finite().then_some(v)
}

/// An unsigned finite decimal number (`f64` syntax, but no `inf`/`nan` and no sign).
fn number(s: &str) -> Option<f64> {
    let first = *s.as_bytes().first()?;
    if !(first.is_ascii_digit() || first == b'.') {
        return None;
    }
    let v: f64 = s.parse().ok()?;
    v.is_finite().then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepted_forms() {
        assert_eq!(parse_angle("pi/150"), Some(PI / 150.0));
        assert_eq!(parse_angle("pi/30"), Some(PI / 30.0));
        assert_eq!(parse_angle("2*pi/3"), Some(2.0 * PI / 3.0));
        assert_eq!(parse_angle("pi"), Some(PI));
        assert_eq!(parse_angle("-pi/6"), Some(-PI / 6.0));
        assert_eq!(parse_angle("0.5"), Some(0.5));
        assert_eq!(parse_angle("3pi/4"), Some(3.0 * PI / 4.0));
        assert_eq!(parse_angle(" 2 * pi / 3 "), Some(2.0 * PI / 3.0));
        assert_eq!(parse_angle("π/2"), Some(PI / 2.0));
        assert_eq!(parse_angle("1e-3"), Some(1e-3));
        assert_eq!(parse_angle("+pi"), Some(PI));
    }

    #[test]
    fn rejected_forms() {
        for s in [
            "",
            "-",
            "pi/",
            "pi/0",
            "pi/x",
            "*pi",
            "pi*2",
            "2pi3",
            "nan",
            "inf",
            "-inf",
            "1/0",
            "--1",
            "-+1",
            "pipi",
            "x",
            "2**pi",
            "pi/-3",
            "1e999",
            "pi/1e-320",
        ] {
            assert_eq!(parse_angle(s), None, "{s:?}");
        }
    }
}
