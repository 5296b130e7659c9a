//! The sim backend's sensor (`[sensor]`): what a camera-tracking rig would report of the
//! simulated shell, and all the servo ever sees of it.
//!
//! Samples are taken at `k / rate_hz` of run time (k = 0, 1, ...; at the first tick at or
//! after that time), get Gaussian noise on θ (standard deviation `noise_rad`, from a seeded
//! generator: deterministic in virtual time), are quantised (`quantisation_rad`), wrapped
//! into [0, 2π), turned into the axis φ by the shell's cone relation (eq:phitheta), and
//! delivered `latency_s` later, once each. `stop_after_s` cuts the sensor (fault injection).
//! Allocation-free after construction: the delay line is a ring of fixed capacity.

use std::f64::consts::TAU;

use crate::model::{AxisMap, ShellSample};
use crate::sense::MeasuredSample;

/// The sensor of the sim backend, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSpec {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Delay from sample to delivery, s.
    pub latency_s: f64,
    /// Gaussian noise on θ, rad (standard deviation).
    pub noise_rad: f64,
    /// Quantisation of θ, rad (0: none).
    pub quantisation_rad: f64,
    /// Noise seed.
    pub seed: u64,
    /// Nothing is delivered after this run time, s.
    pub stop_after_s: Option<f64>,
}

impl SensorSpec {
    /// The ideal sensor: every tick at `rate_hz`, exact, no delay.
    pub fn ideal(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            latency_s: 0.0,
            noise_rad: 0.0,
            quantisation_rad: 0.0,
            seed: 1,
            stop_after_s: None,
        }
    }
}

/// Slack on time comparisons, s (tick times are rounded).
const TIME_SLACK_S: f64 = 1e-9;

/// A small deterministic generator (SplitMix64) with Box–Muller normals.
#[derive(Debug, Clone)]
pub struct NoiseSource {
    state: u64,
    spare: Option<f64>,
}

impl NoiseSource {
    /// Seeded; the same seed gives the same sequence.
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed ^ 0x9E37_79B9_7F4A_7C15,
            spare: None,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1].
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal deviate.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// The sensor: sampling, noise, quantisation, delay.
#[derive(Debug, Clone)]
pub struct SimSensor {
    spec: SensorSpec,
    axis: AxisMap,
    noise: NoiseSource,
    next_index: u64,
    /// Delay line: (delivery time, sample), oldest first, at most `ring.len()` pending.
    ring: Vec<(f64, MeasuredSample)>,
    head: usize,
    len: usize,
}

impl SimSensor {
    /// A sensor of `spec` on a shell whose cone relation θ → φ is `axis`.
    pub fn new(spec: SensorSpec, axis: AxisMap) -> Self {
        let pending = (spec.latency_s * spec.rate_hz).ceil() as usize + 2;
        Self {
            spec,
            axis,
            noise: NoiseSource::new(spec.seed),
            next_index: 0,
            ring: vec![(0.0, MeasuredSample::default()); pending.min(1 << 20)],
            head: 0,
            len: 0,
        }
    }

    /// The sensor's specification.
    pub fn spec(&self) -> &SensorSpec {
        &self.spec
    }

    /// At run time `time_s` with the shell in `truth`: takes a sample if one is due and
    /// returns the newest sample whose delay has elapsed (each sample once).
    pub fn observe(&mut self, time_s: f64, truth: &ShellSample) -> Option<MeasuredSample> {
        if self.spec.stop_after_s.is_some_and(|s| time_s > s) {
            return None;
        }
        let due = self.next_index as f64 / self.spec.rate_hz;
        if time_s + TIME_SLACK_S >= due {
            // Skip samples the ticks could not take (rate above the tick rate).
            while (self.next_index as f64) / self.spec.rate_hz <= time_s + TIME_SLACK_S {
                self.next_index += 1;
            }
            let m = self.measure(truth);
            self.push(time_s + self.spec.latency_s, m);
        }
        let mut out = None;
        while self.len > 0 && self.ring[self.head].0 <= time_s + TIME_SLACK_S {
            out = Some(self.ring[self.head].1);
            self.head = (self.head + 1) % self.ring.len();
            self.len -= 1;
        }
        out
    }

    fn measure(&mut self, truth: &ShellSample) -> MeasuredSample {
        let mut theta = truth.theta_unwrapped_rad;
        if self.spec.noise_rad > 0.0 {
            theta += self.spec.noise_rad * self.noise.normal();
        }
        let q = self.spec.quantisation_rad;
        if q > 0.0 {
            theta = (theta / q).round() * q;
        }
        let theta_rad = theta.rem_euclid(TAU);
        MeasuredSample {
            theta_rad,
            phi_rad: self.axis.phi_of_theta(theta_rad),
            w_a_m: truth.w_a_m,
        }
    }

    fn push(&mut self, at_s: f64, m: MeasuredSample) {
        let cap = self.ring.len();
        if self.len == cap {
            // Cannot happen with the capacity of `new`; drop the oldest rather than allocate.
            self.head = (self.head + 1) % cap;
            self.len -= 1;
        }
        let i = (self.head + self.len) % cap;
        self.ring[i] = (at_s, m);
        self.len += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Cone, ShellParams};

    fn truth(theta: f64) -> ShellSample {
        ShellSample {
            theta_rad: theta.rem_euclid(TAU),
            theta_unwrapped_rad: theta,
            ..ShellSample::default()
        }
    }

    fn axis() -> AxisMap {
        AxisMap::new(Cone::new(ShellParams::paper().material), 3.28)
    }

    #[test]
    fn normals_have_unit_variance_and_are_reproducible() {
        let mut a = NoiseSource::new(7);
        let n = 200_000;
        let (mut m, mut v) = (0.0, 0.0);
        for _ in 0..n {
            let z = a.normal();
            m += z;
            v += z * z;
        }
        let (m, v) = (m / n as f64, v / n as f64);
        assert!(m.abs() < 0.01 && (v - 1.0).abs() < 0.01, "mean {m} var {v}");
        let (mut b, mut c) = (NoiseSource::new(7), NoiseSource::new(7));
        assert!((0..100).all(|_| b.normal() == c.normal()));
    }

    #[test]
    fn rate_latency_and_cut() {
        let spec = SensorSpec {
            rate_hz: 30.0,
            latency_s: 0.033,
            noise_rad: 0.0,
            quantisation_rad: 0.0,
            seed: 1,
            stop_after_s: Some(2.0),
        };
        let mut s = SimSensor::new(spec, axis());
        let mut got = Vec::new();
        for tick in 0..3000u64 {
            let t = tick as f64 / 1000.0;
            if let Some(m) = s.observe(t, &truth(3.0 - 0.1 * t)) {
                got.push((t, m));
            }
        }
        // 30 Hz for 2 s, each 33 ms late; the first at 33 ms.
        assert!((got[0].0 - 0.033).abs() < 1e-9, "{:?}", got[0]);
        assert!((59..=61).contains(&got.len()), "{}", got.len());
        for w in got.windows(2) {
            assert!((w[1].0 - w[0].0 - 1.0 / 30.0).abs() < 1.5e-3);
        }
        // θ is that of the sample time, φ = (π − θ)/2 for β = 1.
        let (t, m) = got[10];
        let theta = 3.0 - 0.1 * (t - 0.033);
        assert!((m.theta_rad - theta).abs() < 0.1 * 1.1e-3);
        let phi = (std::f64::consts::PI - theta) / 2.0;
        assert!((m.phi_rad - phi).abs() < 1e-3, "{} {phi}", m.phi_rad);
        assert!(got.last().unwrap().0 <= 2.0);
    }

    #[test]
    fn noise_and_quantisation() {
        let spec = SensorSpec {
            rate_hz: 1000.0,
            latency_s: 0.0,
            noise_rad: 0.01,
            quantisation_rad: 0.005,
            seed: 3,
            stop_after_s: None,
        };
        let mut s = SimSensor::new(spec, axis());
        let (mut sum, mut sq, mut n) = (0.0, 0.0, 0);
        for tick in 0..20_000u64 {
            let m = s.observe(tick as f64 / 1000.0, &truth(2.0)).unwrap();
            let k = m.theta_rad / 0.005;
            assert!((k - k.round()).abs() < 1e-6, "quantised");
            sum += m.theta_rad - 2.0;
            sq += (m.theta_rad - 2.0).powi(2);
            n += 1;
        }
        let sd = (sq / n as f64 - (sum / n as f64).powi(2)).sqrt();
        assert!((sd - 0.0103).abs() < 0.001, "sd {sd}");
    }

    #[test]
    fn ideal_sensor_is_exact_every_tick() {
        let mut s = SimSensor::new(SensorSpec::ideal(1000.0), axis());
        for tick in 0..100u64 {
            let th = 3.0 + 0.001 * tick as f64;
            let m = s.observe(tick as f64 / 1000.0, &truth(th)).unwrap();
            assert!((m.theta_rad - th).abs() < 1e-15);
        }
    }
}
