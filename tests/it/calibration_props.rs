//! Property tests of the calibration window (issue 10): for any calibration the window check
//! accepts, every request — ordinary, at the edges, outside, or not finite — gives a code
//! standing for a voltage inside the window, within one quantisation step of the request
//! clamped into the window; the 0 V code stands for (about) 0 V; and a calibration whose
//! 0 V code is not 0 V is refused. Checked against the code → volts map, independently of
//! how the code was chosen.
//!
//! Cases: `PROPTEST_CASES` if set, else 20 000 per property.

use precess::wire::calibration::{
    Calibration, CalibrationError, Channel, ChannelCalibration, DacEncoding,
};
use proptest::prelude::*;

fn config() -> ProptestConfig {
    let mut c = ProptestConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = 20_000;
    }
    c
}

/// A channel: gain ±(10…1000) V/V, offset within ±300 V, a DAC of 1…16 bits over a range
/// that may or may not contain the input for 0 V.
fn channel() -> impl Strategy<Value = ChannelCalibration> {
    (
        prop_oneof![10.0..1000.0f64, -1000.0..-10.0f64],
        prop_oneof![Just(0.0), -300.0..300.0f64],
        prop_oneof![
            Just((-10.0, 10.0)),
            Just((0.0, 10.0)),
            Just((-5.0, 5.0)),
            (-12.0..0.0f64, 0.5..12.0f64)
        ],
        1u8..=16,
        prop_oneof![
            Just(DacEncoding::TwosComplement),
            Just(DacEncoding::OffsetBinary)
        ],
    )
        .prop_map(
            |(gain, offset, (lo, hi), bits, encoding)| ChannelCalibration {
                amp_gain_v_per_v: gain,
                amp_offset_v: offset,
                dac_min_v: lo,
                dac_max_v: hi,
                dac_bits: bits,
                encoding,
            },
        )
}

fn window() -> impl Strategy<Value = (f64, f64)> {
    (
        prop_oneof![Just(-500.0), Just(0.0), -500.0..0.0f64],
        prop_oneof![Just(1500.0), Just(1000.2), 1.0..1500.0f64],
    )
}

fn request() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -600.0..1600.0f64,
        1 => prop_oneof![Just(-500.0), Just(1500.0), Just(0.0), Just(1000.2)],
        1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(-1e300)],
    ]
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn accepted_calibrations_keep_every_code_inside_the_window(
        ch in channel(), (lo, hi) in window(), v in request()
    ) {
        let Ok(cal) = Calibration::new([ch; 3]).and_then(|c| c.with_window(lo, hi)) else {
            return Ok(());
        };
        let c = Channel::C2;
        let step = cal.quantisation_step_hv_volts(c);
        let r = cal.volts_to_code(c, v);
        let hv = cal.code_to_volts(c, r.code);
        prop_assert!(cal.code_in_range(c, r.code));
        prop_assert!((lo..=hi).contains(&hv), "code {} stands for {hv} V outside [{lo}, {hi}]", r.code);
        prop_assert_eq!(hv, r.quantised_hv_volts);
        let (sat_lo, sat_hi) = cal.saturation_hv_range(c);
        if v.is_finite() {
            let target = v.clamp(lo, hi).clamp(sat_lo, sat_hi);
            // Inside the window and the DAC's range: within one step of the request.
            if (lo..=hi).contains(&target) && step <= hi - lo {
                prop_assert!((hv - target).abs() <= step * (1.0 + 1e-9), "{hv} vs {target}, step {step}");
            }
        } else {
            prop_assert_eq!(r.code, cal.zero_code(c), "a non-finite request gives the 0 V code");
        }
        let zero_hv = cal.code_to_volts(c, cal.zero_code(c));
        prop_assert!(zero_hv.abs() <= step / 2.0 * (1.0 + 1e-9));
    }

    #[test]
    fn a_0_v_code_that_is_not_0_v_is_refused(ch in channel(), (lo, hi) in window()) {
        let Ok(cal) = Calibration::new([ch; 3]) else { return Ok(()); };
        let c = Channel::C1;
        // Independently: the voltage of every code, the one nearest 0 V.
        let (code_lo, code_hi) = ch.code_range();
        let nearest = (code_lo..=code_hi)
            .map(|k| cal.code_to_volts(c, k))
            .min_by(|a, b| a.abs().total_cmp(&b.abs()))
            .unwrap();
        let half_step = cal.quantisation_step_hv_volts(c) / 2.0;
        let ok = nearest.abs() <= half_step * (1.0 + 1e-9) && (lo..=hi).contains(&nearest);
        match cal.with_window(lo, hi) {
            Ok(_) => prop_assert!(ok, "accepted with a nearest-to-0 code at {nearest} V"),
            Err(CalibrationError::ZeroUnreachable { .. }) | Err(CalibrationError::ZeroOutsideWindow { .. }) => {
                // Allow the boundary hair both ways.
                let strict = nearest.abs() <= half_step * (1.0 - 1e-9) && (lo..=hi).contains(&nearest);
                prop_assert!(!strict, "refused although the code nearest 0 V is at {nearest} V");
            }
            Err(e) => prop_assert!(false, "unexpected {e}"),
        }
    }
}
