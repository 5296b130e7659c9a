//! JSON encoding of the per-tick messages without serde's machinery: the same bytes as
//! `serde_json::to_writer` (a test compares them for every message type), written straight
//! into the chunk buffer.
//!
//! `serde_json` escapes every key at run time and goes through its `Serializer` state per
//! field; for the fixed-shape messages of every tick the keys are constants here
//! (`{"t_s":`, `,"theta_rad":`, ...) and a value is one call: floats by `zmij` (serde_json's
//! own float formatter, so the digits are the same), integers by `itoa`, non-finite floats
//! and `None` as `null`, as serde_json writes them.
//!
//! [`log_message!`](crate::log_message) defines a message struct and its encoder from one
//! field list.

/// A message type with a fast JSON encoder equal, byte for byte, to `serde_json::to_writer`.
pub trait JsonMessage {
    /// Appends the JSON object to `out`.
    fn write_json(&self, out: &mut Vec<u8>);
}

/// A field value the fast encoder can write.
pub trait JsonValue {
    /// Appends the JSON value to `out`.
    fn write_json(&self, out: &mut Vec<u8>);
}

impl JsonValue for f64 {
    #[inline]
    fn write_json(&self, out: &mut Vec<u8>) {
        if self.is_finite() {
            let mut buf = zmij::Buffer::new();
            out.extend_from_slice(buf.format_finite(*self).as_bytes());
        } else {
            out.extend_from_slice(b"null");
        }
    }
}

impl JsonValue for bool {
    #[inline]
    fn write_json(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(if *self { b"true" } else { b"false" });
    }
}

macro_rules! json_integer {
    ($($t:ty),*) => {$(
        impl JsonValue for $t {
            #[inline]
            fn write_json(&self, out: &mut Vec<u8>) {
                let mut buf = itoa::Buffer::new();
                out.extend_from_slice(buf.format(*self).as_bytes());
            }
        }
    )*};
}
json_integer!(u8, u16, u32, u64, i8, i16, i32, i64);

impl<T: JsonValue> JsonValue for Option<T> {
    #[inline]
    fn write_json(&self, out: &mut Vec<u8>) {
        match self {
            Some(v) => v.write_json(out),
            None => out.extend_from_slice(b"null"),
        }
    }
}

impl<T: JsonValue, const N: usize> JsonValue for [T; N] {
    #[inline]
    fn write_json(&self, out: &mut Vec<u8>) {
        out.push(b'[');
        for (i, v) in self.iter().enumerate() {
            if i > 0 {
                out.push(b',');
            }
            v.write_json(out);
        }
        out.push(b']');
    }
}

/// A field whose JSON is a plain string (a unit enum with serde's snake_case names).
#[macro_export]
#[doc(hidden)]
macro_rules! json_str_value {
    ($ty:ty, $as_str:expr) => {
        impl $crate::log::json::JsonValue for $ty {
            #[inline]
            fn write_json(&self, out: &mut Vec<u8>) {
                out.push(b'"');
                let f: fn(&$ty) -> &'static str = $as_str;
                out.extend_from_slice(f(self).as_bytes());
                out.push(b'"');
            }
        }
    };
}

/// Defines a log message struct (with its attributes and field docs, as written) and its
/// [`JsonMessage`] encoder from the one field list. Fields must carry no serde attributes
/// that change their JSON (the encoder writes every field, named as declared); the test of
/// `log::json` checks each message against serde_json.
///
/// The `from` form builds a message from a domain type's field list (see
/// [`crate::fields`]): `log_message! { #[attrs] pub struct Msg from Domain { lead } { list }
/// { trail } }` defines `Msg` with the lead fields, the list and the trail fields, and
/// `Msg::from_parts(lead.., &domain, trail..)`, which copies the list's fields.
#[macro_export]
#[doc(hidden)]
macro_rules! log_message {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident from $domain:ty {
            $( $(#[$lmeta:meta])* $lvis:vis $lead:ident : $lty:ty ),* $(,)?
        } {
            $( $(#[$fmeta:meta])* $fvis:vis $field:ident : $fty:ty ),* $(,)?
        } {
            $( $(#[$tmeta:meta])* $tvis:vis $trail:ident : $tty:ty ),* $(,)?
        }
    ) => {
        $crate::log_message! {
            $(#[$meta])*
            $vis struct $name {
                $( $(#[$lmeta])* $lvis $lead: $lty, )*
                $( $(#[$fmeta])* $fvis $field: $fty, )*
                $( $(#[$tmeta])* $tvis $trail: $tty, )*
            }
        }

        impl $name {
            /// The message of `domain` (its shared fields), with the fields it does not have.
            #[inline]
            pub fn from_parts($($lead: $lty,)* domain: &$domain, $($trail: $tty),*) -> Self {
                Self {
                    $($lead,)*
                    $($field: domain.$field,)*
                    $($trail,)*
                }
            }
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(#[$f0meta:meta])* $f0vis:vis $f0:ident : $t0:ty
            $(, $(#[$fmeta:meta])* $fvis:vis $field:ident : $ty:ty)* $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $(#[$f0meta])* $f0vis $f0: $t0,
            $($(#[$fmeta])* $fvis $field: $ty,)*
        }

        impl $crate::log::json::JsonMessage for $name {
            #[inline]
            fn write_json(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(concat!("{\"", stringify!($f0), "\":").as_bytes());
                $crate::log::json::JsonValue::write_json(&self.$f0, out);
                $(
                    out.extend_from_slice(concat!(",\"", stringify!($field), "\":").as_bytes());
                    $crate::log::json::JsonValue::write_json(&self.$field, out);
                )*
                out.push(b'}');
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_match_serde_json() {
        let floats = [
            0.0,
            -0.0,
            1.0,
            1500.0,
            -2.5e-7,
            1e300,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
            std::f64::consts::PI,
            1124.9999999999998,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for x in floats {
            let mut out = Vec::new();
            x.write_json(&mut out);
            assert_eq!(out, serde_json::to_vec(&x).unwrap(), "{x}");
            let mut out = Vec::new();
            Some(x).write_json(&mut out);
            assert_eq!(out, serde_json::to_vec(&Some(x)).unwrap(), "{x}");
        }
        let mut out = Vec::new();
        (None::<f64>).write_json(&mut out);
        assert_eq!(out, b"null");
        for v in [i64::MIN, -1, 0, 7, i64::MAX] {
            let mut out = Vec::new();
            v.write_json(&mut out);
            assert_eq!(out, serde_json::to_vec(&v).unwrap());
        }
        let mut out = Vec::new();
        [true, false, true].write_json(&mut out);
        assert_eq!(out, serde_json::to_vec(&[true, false, true]).unwrap());
        let mut out = Vec::new();
        [u64::MAX, 0, 3].write_json(&mut out);
        assert_eq!(out, serde_json::to_vec(&[u64::MAX, 0, 3]).unwrap());
    }

    fn same<T: JsonMessage + serde::Serialize>(m: &T) {
        let mut out = Vec::new();
        m.write_json(&mut out);
        assert_eq!(
            String::from_utf8(out).unwrap(),
            serde_json::to_string(m).unwrap()
        );
    }

    #[test]
    fn every_per_tick_message_matches_serde_json() {
        use crate::log::messages::*;
        let xs = [
            0.0,
            -0.0,
            1.0 / 3.0,
            1500.0,
            -2.5e-300,
            f64::NAN,
            f64::INFINITY,
            4.1e-6,
        ];
        for (i, &x) in xs.iter().enumerate() {
            let y = xs[(i + 3) % xs.len()];
            let b = i % 2 == 0;
            same(&ActuationCommand {
                t_s: x,
                phase_rad: y,
                amplitude_v: 1500.0,
                envelope: x,
                raw_v: [x, y, 1.0],
                out_v: [y, x, -0.5],
                clamped: [b, !b, b],
                slew_limited: [!b, b, false],
            });
            same(&DacWrite {
                t_s: x,
                backend: crate::backend::BackendKind::Slcan,
                sequence: u64::MAX - i as u64,
                codes: [i32::MIN, 0, i as i32],
                volts: [x, y, x],
                result: [WriteResult::Ok, WriteResult::BusOff, WriteResult::Tripped][i % 3],
            });
            same(&ShellState {
                t_s: x,
                theta_rad: y,
                theta_unwrapped_rad: -y,
                phi_rad: x,
                k_per_m: y,
                kappa_m: x,
                kbar_voigt: [x, y, x],
                energy: y,
                w_a_m: x,
                snap: b,
            });
            same(&ShellMeasured {
                t_s: x,
                theta_rad: y,
                phi_rad: x,
                w_a_m: y,
            });
            same(&LoopTiming {
                tick: i as u64 * 1_000_003,
                lateness_ns: -(i as i64) * 977,
                work_ns: 511,
                overruns: i as u64,
            });
            same(&ServoState {
                t_s: x,
                reference_phi_rad: y,
                measured_phi_rad: b.then_some(x),
                measurement_age_s: (!b).then_some(y),
                error_rad: None,
                phase_rad: x,
                feedforward_phase_rad: y,
                feedback_phase_rad: x,
                integrator_rad: y,
                amplitude_v: 1500.0,
                feedback: b,
                new_sample: !b,
                feedback_lost: b,
                rate_limited: !b,
                band_hold: b,
                snap: !b,
                outlier: b,
                crossing: !b,
            });
        }
    }
}
