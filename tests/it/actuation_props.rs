//! Property tests of the actuation path (SPEC §4): safety chain, envelope, waveform phase.
//!
//! Cases per property: `PROPTEST_CASES` if set (proptest reads it), else 100 000. These are
//! cheap; for a long run use
//! `PROPTEST_CASES=1000000 cargo test --release --test it actuation_props::` (1e6 per property).

// Explicit channel indices and containment comparisons read like the spec.
#![allow(clippy::needless_range_loop, clippy::manual_range_contains)]

use std::f64::consts::PI;

use precess::actuation::{
    Actuator, Cardioid, Envelope, HARD_MAX_V, HARD_MIN_V, Limits, LimitsField, SafetyChain,
};
use proptest::prelude::*;

/// 100 000 cases unless `PROPTEST_CASES` says otherwise.
fn config() -> ProptestConfig {
    let mut c = ProptestConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = 100_000;
    }
    c
}

/// One raw channel command: mostly ordinary volts, sometimes huge, exactly a limit, or NaN/±∞.
fn raw_volt() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -3000.0..3000.0f64,
        1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(f64::MAX), Just(f64::MIN)],
        1 => prop_oneof![Just(HARD_MIN_V), Just(HARD_MAX_V), Just(0.0), Just(-0.0)],
        1 => any::<f64>(),
    ]
}

/// Valid limits: `min ∈ [-500, 0]`, `max ∈ (0, 1500]`, slew from 1e-3 to 1e8 V/s (log-uniform).
fn valid_limits() -> impl Strategy<Value = Limits> {
    (
        prop_oneof![Just(HARD_MIN_V), Just(0.0), HARD_MIN_V..=0.0],
        prop_oneof![Just(HARD_MAX_V), 1e-6..=HARD_MAX_V],
        -3.0..8.0f64,
    )
        .prop_map(|(min, max, log_slew)| {
            Limits::new(min, max, 10f64.powf(log_slew)).expect("strategy gives valid limits")
        })
}

fn tick_rate() -> impl Strategy<Value = f64> {
    prop_oneof![Just(1000.0), Just(1.0), Just(100_000.0), 1.0..=100_000.0f64]
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn chain_stays_inside_and_respects_slew(
        limits in valid_limits(),
        rate in tick_rate(),
        raw in prop::collection::vec([raw_volt(), raw_volt(), raw_volt()], 1..40),
    ) {
        let mut chain = SafetyChain::new(limits, rate).unwrap();
        let step = limits.slew_v_per_s() / rate;
        let (lo, hi) = (limits.min_v(), limits.max_v());
        let mut prev = [0.0f64; 3];
        prop_assert_eq!(chain.last_out_v(), prev);
        for cmd in raw {
            let o = chain.process(cmd);
            for ch in 0..3 {
                let v = o.out_v[ch];
                prop_assert!(v.is_finite(), "output {} not finite", v);
                prop_assert!(HARD_MIN_V <= v && v <= HARD_MAX_V, "{} outside hard window", v);
                prop_assert!(lo <= v && v <= hi, "{} outside [{}, {}]", v, lo, hi);
                prop_assert!((v - prev[ch]).abs() <= step + 1e-9,
                    "step {} > {}", (v - prev[ch]).abs(), step);
                let finite = cmd[ch].is_finite();
                prop_assert_eq!(o.nonfinite[ch], !finite);
                // What the command should have become before the slew limit.
                let target = if finite { cmd[ch].clamp(lo, hi) } else { 0.0 };
                prop_assert_eq!(o.clamped[ch], finite && target != cmd[ch]);
                if !o.slew_limited[ch] {
                    prop_assert_eq!(v, target);
                } else {
                    prop_assert!((target - prev[ch]).abs() > step);
                    // Limited steps go toward the target and never past it.
                    prop_assert!((v - prev[ch]) * (target - prev[ch]) > 0.0);
                    prop_assert!((target - v) * (target - prev[ch]) >= 0.0);
                }
                if !finite {
                    // Not propagated; moves toward the safe 0 V.
                    prop_assert!(v.abs() <= prev[ch].abs());
                    if prev[ch] != 0.0 {
                        prop_assert!(v.abs() < prev[ch].abs());
                    }
                }
            }
            prev = o.out_v;
            prop_assert_eq!(chain.last_out_v(), prev);
        }
        chain.force_zero();
        prop_assert_eq!(chain.last_out_v(), [0.0; 3]);
    }

    #[test]
    fn limits_accept_exactly_the_narrowed_windows(
        min in prop_oneof![any::<f64>(), -600.0..100.0f64],
        max in prop_oneof![any::<f64>(), -100.0..1600.0f64],
        slew in prop_oneof![any::<f64>(), -1.0..1e6f64],
    ) {
        let ok = min.is_finite() && max.is_finite() && slew.is_finite()
            && HARD_MIN_V <= min && min <= 0.0 && 0.0 <= max && max <= HARD_MAX_V
            && min < max && slew > 0.0;
        match Limits::new(min, max, slew) {
            Ok(l) => {
                prop_assert!(ok);
                prop_assert_eq!((l.min_v(), l.max_v(), l.slew_v_per_s()), (min, max, slew));
            }
            Err(e) => {
                prop_assert!(!ok);
                let v = match e.field {
                    LimitsField::MinV => min,
                    LimitsField::MaxV => max,
                    LimitsField::SlewVPerS => slew,
                    other => panic!("unexpected field {other:?}"),
                };
                // The error names the field and carries its value.
                prop_assert!(e.value.to_bits() == v.to_bits());
                prop_assert!(e.to_string().starts_with(e.field.as_str()));
            }
        }
    }

    #[test]
    fn envelope_is_bounded_and_monotone_in_each_ramp(
        ramp_in_s in prop_oneof![Just(0.0), 0.0..3.0f64],
        plateau_s in prop_oneof![Just(0.0), 0.0..3.0f64],
        ramp_out_s in prop_oneof![Just(0.0), 0.0..3.0f64],
        rate in prop_oneof![Just(1.0), 1.0..200.0f64],
        stop_at in prop::option::of(0u64..1500),
    ) {
        let planned = Envelope::from_seconds(ramp_in_s, plateau_s, ramp_out_s, rate);
        let mut env = planned;
        if let Some(t) = stop_at {
            env.request_stop(t);
            prop_assert!(env.stop_tick() <= planned.stop_tick());
            // Stopping does not jump: at the stop tick the value is the planned one
            // (unless the ramp out is a step).
            let s = env.stop_tick();
            if env.ramp_out_ticks() > 0 {
                prop_assert_eq!(env.value(s), planned.value(s));
            } else {
                prop_assert_eq!(env.value(s), 0.0);
            }
        }
        let stop = env.stop_tick();
        let end = env.end_tick();
        let mut prev = env.value(0);
        for tick in 0..=end + 3 {
            let v = env.value(tick);
            prop_assert!((0.0..=1.0).contains(&v), "value {} at {}", v, tick);
            if tick > 0 && tick < stop {
                prop_assert!(v >= prev, "ramp in not monotone at {}: {} < {}", tick, v, prev);
            }
            if tick > stop {
                prop_assert!(v <= prev, "ramp out not monotone at {}: {} > {}", tick, v, prev);
            }
            prop_assert_eq!(env.is_finished(tick), tick >= end);
            if tick >= end {
                prop_assert_eq!(v, 0.0);
            }
            prev = v;
        }
    }

    #[test]
    fn actuator_output_is_safe_for_any_waveform(
        amplitude in prop_oneof![0.0..=1500.0f64, any::<f64>()],
        omega in prop_oneof![0.0..10.0f64, any::<f64>()],
        phase0 in prop_oneof![-10.0..10.0f64, any::<f64>()],
        limits in valid_limits(),
        rate in tick_rate(),
        start in 0u64..1_000_000_000,
    ) {
        let w = Cardioid { amplitude_v: amplitude, rate_rad_per_s: omega, phase0_rad: phase0 };
        let chain = SafetyChain::new(limits, rate).unwrap();
        let mut a = Actuator::new(w, Envelope::new(5, 10, 5), chain);
        let step = limits.slew_v_per_s() / rate;
        let mut prev = [0.0; 3];
        for tick in (start..start + 20).chain(0..25) {
            let c = a.command(tick);
            prop_assert!((0.0..=1.0).contains(&c.envelope));
            for ch in 0..3 {
                let v = c.out.out_v[ch];
                prop_assert!(v.is_finite() && limits.min_v() <= v && v <= limits.max_v());
                prop_assert!((v - prev[ch]).abs() <= step + 1e-9);
                prop_assert_eq!(c.out.nonfinite[ch], !c.raw_v[ch].is_finite());
            }
            prev = c.out.out_v;
        }
    }

    #[test]
    fn cardioid_sum_is_three_halves_amplitude(
        amplitude in 1e-3..=1500.0f64,
        t in prop_oneof![-1e4..1e4f64, -10.0..10.0f64],
    ) {
        let w = Cardioid { amplitude_v: amplitude, rate_rad_per_s: 1.0, phase0_rad: 0.0 };
        let v = w.volts_at_phase(t);
        let sum = v[0] + v[1] + v[2];
        prop_assert!((sum - 1.5 * amplitude).abs() <= 1e-12 * amplitude.max(1.0),
            "sum {} vs {}", sum, 1.5 * amplitude);
        for x in v {
            prop_assert!(x >= -1e-12 * amplitude && x <= amplitude * (1.0 + 1e-15));
        }
    }
}

/// `a·b` as an unevaluated sum `hi + lo` (exact, by FMA).
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

/// `ω·n/f` in double-double arithmetic (relative error ~1e-32): the reference phase.
fn reference_phase(omega: f64, n: u64, f: f64) -> (f64, f64) {
    let nf = n as f64; // exact for n < 2^53
    assert_eq!(nf as u64, n);
    let q0 = nf / f;
    let r = (-q0).mul_add(f, nf); // nf − q0·f, exact
    let q1 = r / f;
    let (p0, e) = two_prod(omega, q0);
    (p0, e + omega * q1)
}

#[test]
fn phase_over_ten_million_ticks_matches_exact_computation() {
    for (omega, f) in [
        (PI / 30.0, 1000.0),
        (PI / 150.0, 1000.0),
        (2.7, 3333.3),
        (1000.0, 100_000.0),
    ] {
        let w = Cardioid {
            amplitude_v: 1500.0,
            rate_rad_per_s: omega,
            phase0_rad: 0.0,
        };
        let tick_step = omega / f;
        let mut worst_rel: f64 = 0.0;
        for n in 0..10_000_000u64 {
            let got = w.phase_rad(n, f);
            let (hi, lo) = reference_phase(omega, n, f);
            let err = ((got - hi) - lo).abs();
            assert!(
                err < tick_step,
                "n = {n}: error {err} ≥ one tick {tick_step}"
            );
            // Far tighter: two roundings, no accumulation.
            let bound = 2.0 * f64::EPSILON * hi.abs();
            assert!(err <= bound, "n = {n}: error {err} > {bound}");
            if hi != 0.0 {
                worst_rel = worst_rel.max(err / hi);
            }
        }
        assert!(worst_rel <= 2.3e-16, "worst relative error {worst_rel}");
    }
}

#[test]
fn accumulated_phase_would_fail_the_bound() {
    // Shows the test above can fail: a running sum drifts beyond two roundings.
    let (omega, f) = (PI / 30.0, 1000.0);
    let mut acc = 0.0f64;
    let mut failed = false;
    for n in 0..1_000_000u64 {
        let (hi, lo) = reference_phase(omega, n, f);
        if ((acc - hi) - lo).abs() > 2.0 * f64::EPSILON * hi.abs() {
            failed = true;
            break;
        }
        acc += omega / f;
    }
    assert!(failed);
}

#[test]
fn phase_includes_phase0_and_tick_rate() {
    let w = Cardioid {
        amplitude_v: 1.0,
        rate_rad_per_s: 2.0,
        phase0_rad: 0.25,
    };
    assert_eq!(w.phase_rad(0, 1000.0), 0.25);
    assert_eq!(w.phase_rad(500, 1000.0), 1.25);
    assert_eq!(w.phase_rad(3, 2.0), 3.25);
}

#[test]
fn cardioid_values_at_known_phases() {
    let a = 1500.0;
    let w = Cardioid {
        amplitude_v: a,
        rate_rad_per_s: 1.0,
        phase0_rad: 0.0,
    };
    let s3 = 3f64.sqrt() / 2.0;
    let cases = [
        (0.0, [a, a / 4.0, a / 4.0]),
        (PI, [0.0, 0.75 * a, 0.75 * a]),
        (2.0 * PI / 3.0, [a / 4.0, a, a / 4.0]),
        (-2.0 * PI / 3.0, [a / 4.0, a / 4.0, a]),
        (
            PI / 2.0,
            [a / 2.0, a / 2.0 * (1.0 + s3), a / 2.0 * (1.0 - s3)],
        ),
        (2.0 * PI, [a, a / 4.0, a / 4.0]),
    ];
    for (t, want) in cases {
        let got = w.volts_at_phase(t);
        for ch in 0..3 {
            assert!(
                (got[ch] - want[ch]).abs() < 1e-12 * a,
                "t = {t}, channel {}: {} vs {}",
                ch + 1,
                got[ch],
                want[ch]
            );
        }
    }
    // V2 and V3 are V1 shifted by ∓2π/3.
    for i in 0..100 {
        let t = 0.37 * i as f64;
        let v = w.volts_at_phase(t);
        assert!((v[1] - w.volts_at_phase(t - 2.0 * PI / 3.0)[0]).abs() < 1e-9);
        assert!((v[2] - w.volts_at_phase(t + 2.0 * PI / 3.0)[0]).abs() < 1e-9);
    }
}
