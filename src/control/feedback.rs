//! The feedback: integral action on the model mismatch, in internal-model form.
//!
//! The plant's axis at a phase differs from the model's by a mismatch δ(φ) that varies
//! along the branch (α, χ, k̄P of the real shell). The servo commands `t = T(φ_s − δ̂(φ_s))`
//! (T: the inverse table, φ_s: the wanted axis), so the model predicts the axis
//! `φ_model = φ_s − δ̂` for the phase it applied. For every measured sample, taken `L` (the
//! sensor's known latency) before it arrived, the mismatch is measured against the model's
//! prediction *for the phase applied at that time* (a delay line of predictions, a Smith
//! predictor): `δ_meas = φ_measured − φ_model(τ − L)`, and the innovation
//! `ν = δ_meas − δ̂(φ_measured)` is integrated into the level: `a ← a + k·ν`,
//! `k = 1 − exp(−T_s/T_i)` per sample of period T_s. Linearised with the plant/model
//! sensitivity ratio g = (dφ/dt)_plant/(dφ/dt)_model, the error obeys
//! `e[n+1] = (1 − k)e[n] + k(1 − g)e[n − d]` for a delay of d samples: stable for every
//! delay when 0 < g < 2, converging as (1 − k)ⁿ for g = 1. The gain is scheduled by the
//! model's sensitivity through T (its slope is 1/(dφ/dt)), so the loop gain is g, not the
//! raw dφ/dt, everywhere on the branch. This is PI-or-better for a static, delayed plant:
//! the proportional part of a PI would only add noise.
//!
//! **Slope**: moving fast, a level alone lags the mismatch by T_i·(dδ/dφ)·φ̇ — degrees near
//! the shell's soft spots, where a stiffer or softer real shell differs most. The observer
//! therefore also estimates the local slope from consecutive samples and carries the level
//! along as the wanted axis moves: `δ̂(φ) = a + s·(φ − φ_anchor)`. The regressor is the
//! model's (commanded) motion between the samples, noise-free — the measured motion would
//! share the sensor's noise with Δδ and bias the slope towards 1: normalised LMS on
//! `Δδ_meas = r·Δφ_model`, `r ← r + μ(Δδ_meas − rΔφ_model)Δφ_model/(Δφ_model² + h₀²)`, and
//! s = r/(1 + r) (dδ per plant axis), |s| ≤ 0.9, each time the command has moved by h₀
//! since the last update (so the rate of learning per distance does not depend on the
//! sensor's rate). Holding still, s is inert.
//!
//! **A dynamic shell** (`[model] fidelity = "dynamic"`): a lightly damped shell rings at ω_n
//! with a resonance peak Q = 1/(2ζ); the integral loop's gain at ω_n, about Q/(T_i ω_n),
//! can exceed 1. The innovation then goes through a critically damped low-pass at
//! ω_f = ω_n,min/3 before it is integrated (`|H(jω_n)| ≈ 1/10`), which keeps the loop's gain
//! at the resonance below 1 for ζ down to ≈ 0.02.
//!
//! **Anti-windup**: δ̂ estimates the mismatch of the plant with the model driven by the
//! phase that was *applied*, so a held or rate-limited phase cannot wind it up; it is also
//! clamped to ±`max_correction_rad` and integrates only at full amplitude, with feedback
//! present, outside a snap.
//!
//! **Measurements**: φ is measured mod π; each sample is unwrapped to the copy nearest the
//! prediction `φ_model(τ − L) + δ̂`. A sample further than the gate from its prediction is
//! an outlier and rejected — unless it persists for 50 ms (and at least two samples), the
//! samples agreeing within the gate, or three in a row are out: then the shell really is
//! elsewhere. A jump of at least three gates is a **snap-through** seen from the
//! measurements: δ̂ is re-anchored to it and the angles it jumped over are an unreachable
//! band of the plant (learned, kept, reported). A smaller one is a drift past the gate: it
//! is integrated as usual.

use std::f64::consts::PI;

use super::feedforward::{Band, MAX_BANDS};

/// Rejections in a row after which a jump is accepted (if it lasted [`CONFIRM_S`]).
pub const CONFIRM_AFTER_REJECTS: u32 = 3;
/// An out-of-gate measurement must persist this long to be a jump, s (a ringing shell or a
/// fast sensor's consecutive samples are no confirmation).
pub const CONFIRM_S: f64 = 0.05;
/// Step size μ of the slope's normalised LMS.
pub const SLOPE_STEP: f64 = 0.5;
/// Regulariser h₀ of the slope's normalised LMS, rad of axis.
pub const SLOPE_MOTION_RAD: f64 = 0.03;
/// Largest |dδ/dφ| estimated (plant/model sensitivity ratio in (0.1, 1.9)).
pub const MAX_SLOPE: f64 = 0.9;

/// What the observer made of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SampleOutcome {
    /// Accepted (and integrated when integration is enabled).
    Accepted,
    /// Rejected as an outlier (pending confirmation).
    Outlier,
    /// A confirmed jump: a snap-through from `before` to `after` (unwrapped axis).
    Snap {
        /// Last accepted axis before the jump, rad.
        before: f64,
        /// Axis after it, rad.
        after: f64,
    },
    /// A confirmed jump smaller than a snap: δ̂ re-anchored, no band.
    Resync,
}

/// A confirmed jump is a snap when it spans at least this many gates.
pub const SNAP_GATES: f64 = 3.0;

/// A run of out-of-gate samples (a possible jump).
#[derive(Debug, Clone, Copy, PartialEq)]
struct PendingRun {
    /// The sample after the run's largest step (from the last accepted one on).
    landing: f64,
    largest_step: f64,
    last: f64,
    waited_s: f64,
}

/// Settings of the observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverSettings {
    /// Integral time constant T_i, s.
    pub integral_time_s: f64,
    /// |δ̂| bound, rad.
    pub max_correction_rad: f64,
    /// Outlier gate, rad.
    pub gate_rad: f64,
    /// Added to the gate: the deviation a dynamic shell may have from its quasi-static
    /// equilibrium while it moves (0 for a quasi-static model), rad.
    pub dynamic_allowance_rad: f64,
}

/// The mismatch observer with its unwrapping, outlier rejection and snap detection.
#[derive(Debug, Clone)]
pub struct Observer {
    settings: ObserverSettings,
    /// Level a: δ̂ at the anchor.
    delta: f64,
    slope: f64,
    /// dδ/dφ_model (the slope in model coordinates).
    ratio: f64,
    anchor: f64,
    last_model: Option<f64>,
    /// (model axis, measured mismatch) of the sample the slope was last updated at.
    slope_ref: Option<(f64, f64)>,
    /// Low-pass of the innovation (dynamic shells): ω_f, output, its rate.
    lowpass: Option<(f64, f64, f64)>,
    last_accepted: Option<f64>,
    last_sample_tick: Option<u64>,
    /// First out-of-gate measurement and how long it has persisted, s.
    pending: Option<PendingRun>,
    rejects: u32,
    bands: [Option<Band>; MAX_BANDS],
    band_count: usize,
    snaps: u64,
    outliers: u64,
}

/// `phi` mod π, moved to the copy nearest `near`.
#[inline]
pub fn unwrap_near(phi: f64, near: f64) -> f64 {
    phi + PI * ((near - phi) / PI).round()
}

impl Observer {
    /// No mismatch known, no sample yet.
    pub fn new(settings: ObserverSettings) -> Self {
        Self {
            settings,
            delta: 0.0,
            slope: 0.0,
            ratio: 0.0,
            anchor: 0.0,
            last_model: None,
            slope_ref: None,
            lowpass: None,
            last_accepted: None,
            last_sample_tick: None,
            pending: None,
            rejects: 0,
            bands: [None; MAX_BANDS],
            band_count: 0,
            snaps: 0,
            outliers: 0,
        }
    }

    /// Filters the innovation through a critically damped low-pass at `omega_f_rad_per_s`
    /// before integrating it (for a dynamic, resonant shell).
    pub fn with_lowpass(mut self, omega_f_rad_per_s: f64) -> Self {
        if omega_f_rad_per_s.is_finite() && omega_f_rad_per_s > 0.0 {
            self.lowpass = Some((omega_f_rad_per_s, 0.0, 0.0));
        }
        self
    }

    /// One step of the innovation's low-pass over `gap_s` (identity without one).
    fn filtered(&mut self, nu: f64, gap_s: f64) -> f64 {
        let Some((w, mut y, mut yd)) = self.lowpass else {
            return nu;
        };
        let n = ((w * gap_s / 0.2).ceil() as usize).clamp(1, 1000);
        let h = gap_s / n as f64;
        for _ in 0..n {
            yd += h * (w * w * (nu - y) - 2.0 * w * yd);
            y += h * yd;
        }
        self.lowpass = Some((w, y, yd));
        y
    }

    fn reset_lowpass(&mut self) {
        if let Some((w, _, _)) = self.lowpass {
            self.lowpass = Some((w, 0.0, 0.0));
        }
    }

    /// The mismatch estimate δ̂ at the anchor (the wanted axis), rad.
    pub fn delta(&self) -> f64 {
        self.delta
    }

    /// The estimated slope dδ/dφ.
    pub fn slope(&self) -> f64 {
        self.slope
    }

    /// δ̂ at the axis `phi`: `a + s·(φ − φ_anchor)`.
    #[inline]
    pub fn delta_at(&self, phi: f64) -> f64 {
        self.delta + self.slope * (phi - self.anchor)
    }

    /// Moves the anchor to the wanted axis `phi`, carrying the level along the slope.
    #[inline]
    pub fn move_anchor(&mut self, phi: f64) {
        let m = self.settings.max_correction_rad;
        self.delta = self.delta_at(phi).clamp(-m, m);
        self.anchor = phi;
    }

    /// The last accepted axis (unwrapped), rad.
    pub fn last_accepted(&self) -> Option<f64> {
        self.last_accepted
    }

    /// The tick of the last sample (accepted or not).
    pub fn last_sample_tick(&self) -> Option<u64> {
        self.last_sample_tick
    }

    /// Snaps detected so far.
    pub fn snaps(&self) -> u64 {
        self.snaps
    }

    /// Outliers rejected so far.
    pub fn outliers(&self) -> u64 {
        self.outliers
    }

    /// The plant's bands learned from snaps.
    pub fn bands(&self) -> impl Iterator<Item = Band> + '_ {
        self.bands[..self.band_count].iter().flatten().copied()
    }

    /// Takes a sample that cannot be judged against the model (ramps: the amplitude is not
    /// the model's): unwrapped near the last one and kept as the shell's position.
    pub fn follow(&mut self, tick: u64, phi_measured: f64) {
        self.last_sample_tick = Some(tick);
        let near = self.last_accepted.unwrap_or(0.0);
        let phi = unwrap_near(phi_measured, near);
        if phi.is_finite() {
            self.last_accepted = Some(phi);
            self.pending = None;
            self.rejects = 0;
            self.last_model = None;
            self.slope_ref = None;
            self.reset_lowpass();
        }
    }

    /// Takes one sample of the axis (mod π) that arrived at `tick`, with the model's
    /// prediction of the axis for the phase applied when it was taken. With `integrate`,
    /// δ̂ moves by `gain` (k of the module doc) towards the measured mismatch.
    pub fn sample(
        &mut self,
        tick: u64,
        phi_measured: f64,
        model_phi: f64,
        integrate: bool,
        gain: f64,
        gap_s: f64,
    ) -> SampleOutcome {
        self.last_sample_tick = Some(tick);
        let guess = model_phi + self.delta_at(model_phi + self.delta);
        let phi = unwrap_near(phi_measured, guess);
        if !phi.is_finite() {
            self.outliers += 1;
            return SampleOutcome::Outlier;
        }
        // The gate widens with the commanded motion since the last sample (a fast move is
        // predicted less well); a snap is a jump the command does not explain.
        let commanded = self.last_model.map(|l| model_phi - l);
        self.last_model = Some(model_phi);
        let gate = self.settings.gate_rad
            + self.settings.dynamic_allowance_rad
            + commanded.map_or(0.0, f64::abs);
        let innovation = phi - (model_phi + self.delta_at(phi));
        if innovation.abs() <= gate {
            self.accept(phi, model_phi, innovation, integrate, gain, gap_s);
            return SampleOutcome::Accepted;
        }
        // Out of the gate: an outlier until it persists for CONFIRM_S (and two samples)
        // with consistent measurements, or for CONFIRM_AFTER_REJECTS samples.
        // The run of rejections: the sample after its largest step (where a snap landed),
        // the last one (each must agree with the one before within the gate), its duration.
        let prev = self
            .pending
            .map_or(self.last_accepted.unwrap_or(guess), |p| p.last);
        let step = (phi - prev).abs();
        let mut run = self.pending.unwrap_or(PendingRun {
            landing: phi,
            largest_step: step,
            last: phi,
            waited_s: 0.0,
        });
        let consistent = self.pending.is_some() && step <= gate;
        if self.pending.is_some() {
            run.waited_s += gap_s;
            if step > run.largest_step {
                run.largest_step = step;
                run.landing = phi;
            }
        }
        run.last = phi;
        let landing = run.landing;
        self.rejects = if self.pending.is_some() {
            self.rejects + 1
        } else {
            1
        };
        let confirmed = run.waited_s >= CONFIRM_S
            && (self.rejects >= 2 && consistent || self.rejects >= CONFIRM_AFTER_REJECTS);
        if !confirmed {
            self.pending = Some(run);
            self.outliers += 1;
            return SampleOutcome::Outlier;
        }
        self.pending = None;
        self.rejects = 0;
        let before = self.last_accepted.unwrap_or(guess);
        if (phi - before).abs() < SNAP_GATES * self.settings.gate_rad {
            // Not a snap: the shell drifted past the gate; integrate it as usual.
            self.accept(phi, model_phi, innovation, integrate, gain, gap_s);
            return SampleOutcome::Resync;
        }
        // A snap: the shell is elsewhere for good; the level is re-anchored there.
        self.last_accepted = Some(phi);
        let m = self.settings.max_correction_rad;
        self.delta = (phi - model_phi).clamp(-m, m);
        self.slope = 0.0;
        self.ratio = 0.0;
        self.reset_lowpass();
        self.anchor = phi;
        self.slope_ref = None;
        self.snaps += 1;
        // The band is what the jump went over: to where it landed, not to where the shell
        // has got by the time the jump is confirmed.
        self.learn_band(before, landing);
        SampleOutcome::Snap { before, after: phi }
    }

    /// An accepted sample: the level integrates the (filtered) innovation, the slope learns
    /// from the commanded motion since its last update.
    fn accept(
        &mut self,
        phi: f64,
        model_phi: f64,
        innovation: f64,
        integrate: bool,
        gain: f64,
        gap_s: f64,
    ) {
        self.pending = None;
        self.rejects = 0;
        self.last_accepted = Some(phi);
        if !integrate {
            return;
        }
        let delta_meas = phi - model_phi;
        let nu = self.filtered(innovation.clamp(-1.0, 1.0), gap_s);
        let m = self.settings.max_correction_rad;
        self.delta = (self.delta + gain * nu).clamp(-m, m);
        let h0 = SLOPE_MOTION_RAD;
        let (ref_model, ref_delta) = *self.slope_ref.get_or_insert((model_phi, delta_meas));
        let d_model = model_phi - ref_model;
        if d_model.abs() >= h0 {
            self.slope_ref = Some((model_phi, delta_meas));
            let e = (delta_meas - ref_delta) - self.ratio * d_model;
            // r within the range that gives |s| ≤ MAX_SLOPE.
            let r_max = MAX_SLOPE / (1.0 - MAX_SLOPE);
            let r_min = -MAX_SLOPE / (1.0 + MAX_SLOPE);
            self.ratio = (self.ratio + SLOPE_STEP * e * d_model / (d_model * d_model + h0 * h0))
                .clamp(r_min, r_max);
            self.slope = (self.ratio / (1.0 + self.ratio)).clamp(-MAX_SLOPE, MAX_SLOPE);
        }
    }

    fn learn_band(&mut self, a: f64, b: f64) {
        let (lo, hi) = (a.min(b), a.max(b));
        if hi - lo >= PI || (hi - lo).is_nan() {
            return;
        }
        // Merge with a band it overlaps (any turn), else keep it.
        for slot in self.bands[..self.band_count].iter_mut().flatten() {
            let near = slot.near(0.5 * (lo + hi));
            if near.lo_rad <= hi && lo <= near.hi_rad {
                let shift = near.lo_rad - slot.lo_rad;
                slot.lo_rad = near.lo_rad.min(lo) - shift;
                slot.hi_rad = near.hi_rad.max(hi) - shift;
                return;
            }
        }
        if self.band_count < MAX_BANDS {
            self.bands[self.band_count] = Some(Band {
                lo_rad: lo,
                hi_rad: hi,
            });
            self.band_count += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs() -> Observer {
        Observer::new(ObserverSettings {
            integral_time_s: 0.1,
            max_correction_rad: 0.35,
            gate_rad: 0.06,
            dynamic_allowance_rad: 0.0,
        })
    }

    #[test]
    fn unwrap_picks_the_copy_nearest_the_prediction() {
        for k in -5..5 {
            let truth = 0.3 + k as f64 * PI + 0.01;
            let wrapped = truth.rem_euclid(PI)
                - if truth.rem_euclid(PI) > PI / 2.0 {
                    PI
                } else {
                    0.0
                };
            assert!((unwrap_near(wrapped, truth - 0.4) - truth).abs() < 1e-12);
            assert!((unwrap_near(wrapped, truth + 1.5) - truth).abs() < 1e-12);
        }
    }

    #[test]
    fn converges_to_a_constant_mismatch_geometrically() {
        let mut o = obs();
        let k = 0.2;
        // The plant is the model shifted by 0.05 rad; the servo commands 1 − δ̂.
        for n in 0..60u64 {
            let out = o.sample(n, 1.05 - o.delta(), 1.0 - o.delta(), true, k, 0.033);
            assert_eq!(out, SampleOutcome::Accepted);
            let expect = 0.05 * (1.0 - (1.0f64 - k).powi(n as i32 + 1));
            assert!((o.delta() - expect).abs() < 1e-12);
        }
    }

    #[test]
    fn an_isolated_outlier_is_rejected_and_a_jump_is_confirmed() {
        let mut o = obs();
        assert_eq!(
            o.sample(0, 0.5, 0.5, true, 0.2, 0.033),
            SampleOutcome::Accepted
        );
        assert_eq!(
            o.sample(1, 0.9, 0.5, true, 0.2, 0.033),
            SampleOutcome::Outlier
        );
        assert_eq!(
            o.sample(2, 0.5, 0.5, true, 0.2, 0.033),
            SampleOutcome::Accepted
        );
        assert_eq!(o.delta(), 0.0);
        // A drift of 0.16 rad (< 3 gates) that persists 66 ms: integrated, no band.
        assert_eq!(
            o.sample(3, 0.65, 0.5, true, 0.2, 0.033),
            SampleOutcome::Outlier
        );
        assert_eq!(
            o.sample(4, 0.66, 0.5, true, 0.2, 0.033),
            SampleOutcome::Outlier
        );
        assert_eq!(
            o.sample(5, 0.66, 0.5, true, 0.2, 0.033),
            SampleOutcome::Resync
        );
        assert!((o.delta() - 0.2 * 0.16).abs() < 1e-12, "{}", o.delta());
        assert_eq!(o.bands().count(), 0, "a small jump is no snap");
        // A jump of 0.6 rad (from 0.66) that persists: a snap, the level re-anchored, a band.
        let d = o.delta();
        assert_eq!(
            o.sample(6, 1.26, 0.5, true, 0.2, 0.033),
            SampleOutcome::Outlier
        );
        assert_eq!(
            o.sample(7, 1.26, 0.5, true, 0.2, 0.033),
            SampleOutcome::Outlier
        );
        assert!(o.delta() == d, "outliers do not integrate");
        match o.sample(8, 1.26, 0.5, true, 0.2, 0.033) {
            SampleOutcome::Snap { before, after } => {
                assert!((before - 0.66).abs() < 1e-12);
                assert!((after - 1.26).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        assert!((o.delta() - 0.35).abs() < 1e-12, "clamped to the bound");
        let b: Vec<Band> = o.bands().collect();
        assert_eq!(b.len(), 1);
        assert!(b[0].contains(1.0) && b[0].contains(1.0 + PI) && !b[0].contains(1.3));
        // A fast sensor's consecutive samples are no confirmation: 40 ms of 1 ms samples.
        let mut f = obs();
        assert_eq!(
            f.sample(0, 0.5, 0.5, true, 0.2, 0.001),
            SampleOutcome::Accepted
        );
        for n in 1..40 {
            assert_eq!(
                f.sample(n, 0.9, 0.5, true, 0.2, 0.001),
                SampleOutcome::Outlier
            );
        }
    }

    /// The slope of a mismatch that grows along the axis is learnt from a move, and δ̂ then
    /// follows the move without the level's lag.
    #[test]
    fn the_slope_is_learnt_from_motion() {
        let mut o = obs();
        let delta_true = |phi: f64| 0.02 + 0.5 * (phi - 1.0);
        let mut phi = 0.6;
        o.move_anchor(phi);
        for n in 0..60u64 {
            phi += 0.01;
            o.move_anchor(phi);
            let model = phi - o.delta_at(phi);
            o.sample(
                n,
                model + delta_true(model + o.delta_at(phi)),
                model,
                true,
                0.2,
                0.033,
            );
        }
        assert!((o.slope() - 0.5).abs() < 0.05, "slope {}", o.slope());
        let phi = phi + 0.01;
        o.move_anchor(phi);
        let model = phi - o.delta();
        // The plant lands near the wanted axis: the residual is second order.
        let plant = model + delta_true(phi);
        assert!((plant - phi).abs() < 0.02, "{plant} vs {phi}");
    }

    /// Anti-windup: a mismatch that cannot be corrected (the phase held) leaves δ̂ bounded
    /// by the clamp, whatever the duration.
    #[test]
    fn the_integrator_is_bounded() {
        let mut o = obs();
        // The measured axis drifts away slowly (within the gate each time).
        let mut phi = 0.0;
        for n in 0..100_000u64 {
            phi += 0.001;
            o.sample(n, phi, 0.0, true, 0.5, 0.033);
            assert!(o.delta().abs() <= 0.35);
        }
        assert_eq!(o.delta().abs(), 0.35);
    }
}
