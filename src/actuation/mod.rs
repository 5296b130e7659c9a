//! Actuation (SPEC §4): the cardioid waveform, the ramp envelope and the safety chain.
//!
//! Everything here is pure: no I/O, no clocks, and no allocation in the per-tick functions
//! ([`Cardioid::phase_rad`], [`Cardioid::volts_at_phase`], [`Envelope::value`],
//! [`SafetyChain::process`], [`Actuator::command`]). Time is the integer tick count.

pub mod chain;
pub mod ramp;
pub mod shape;
pub mod waveform;

pub use chain::{
    ChainOutput, DEFAULT_SLEW_V_PER_S, HARD_MAX_V, HARD_MIN_V, Limits, LimitsError, LimitsField,
    SAFE_V, SafetyChain,
};
pub use ramp::{Envelope, seconds_to_ticks};
pub use shape::Shape;
pub use waveform::Cardioid;

/// One tick's command: what was asked and what the chain let through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Phase `t` of eq:cardioids, rad (not wrapped).
    pub phase_rad: f64,
    /// Envelope value in `[0, 1]`.
    pub envelope: f64,
    /// Envelope × cardioid voltages before the safety chain, volts.
    pub raw_v: [f64; 3],
    /// The safety chain's output and flags.
    pub out: ChainOutput,
}

/// Waveform + envelope + safety chain: the whole actuation path of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuator {
    /// The voltage law.
    pub waveform: Cardioid,
    /// The ramp envelope.
    pub envelope: Envelope,
    chain: SafetyChain,
    tick_rate_hz: f64,
    shape: Shape,
    /// After a recovery: the first tick of the ramp in from 0 V and its envelope.
    resume: Option<(u64, Envelope)>,
}

impl Actuator {
    /// Combines the parts; the chain's tick rate is the actuator's.
    pub fn new(waveform: Cardioid, envelope: Envelope, chain: SafetyChain) -> Self {
        let tick_rate_hz = chain.tick_rate_hz();
        Self {
            waveform,
            envelope,
            chain,
            tick_rate_hz,
            shape: Shape::Cardioid,
            resume: None,
        }
    }

    /// The same actuator with the voltage law of `shape` (default: the cardioid).
    pub fn with_shape(mut self, shape: Shape) -> Self {
        self.shape = shape;
        self
    }

    /// The shape of the voltage law.
    pub fn shape(&self) -> Shape {
        self.shape
    }

    /// The tick rate, Hz.
    pub fn tick_rate_hz(&self) -> f64 {
        self.tick_rate_hz
    }

    /// The safety chain (for its limits and last output).
    pub fn chain(&self) -> &SafetyChain {
        &self.chain
    }

    /// Computes tick `tick`: phase → cardioid × envelope → safety chain. Call once per tick,
    /// in order (the chain remembers the previous output for the slew limit).
    #[inline]
    pub fn command(&mut self, tick: u64) -> Command {
        let phase_rad = self.waveform.phase_rad(tick, self.tick_rate_hz);
        self.command_at_phase(tick, phase_rad)
    }

    /// Computes tick `tick` at the phase `phase_rad` given by the caller (the servo) instead
    /// of the waveform's schedule: law × envelope → the same safety chain. Same contract as
    /// [`command`](Self::command).
    #[inline]
    pub fn command_at_phase(&mut self, tick: u64, phase_rad: f64) -> Command {
        let envelope = self.envelope.value(tick) * self.resume_factor(tick);
        let v = match self.shape {
            Shape::Cardioid => self.waveform.volts_at_phase(phase_rad),
            shape => shape.volts_at_phase(self.waveform.amplitude_v, phase_rad),
        };
        let raw_v = [v[0] * envelope, v[1] * envelope, v[2] * envelope];
        let out = self.chain.process(raw_v);
        Command {
            phase_rad,
            envelope,
            raw_v,
            out,
        }
    }

    /// The ramp in after a recovery at `tick`: 0 before its first tick, a raised cosine
    /// from 0 to 1 over its length, 1 after (and without a recovery).
    #[inline]
    fn resume_factor(&self, tick: u64) -> f64 {
        match self.resume {
            Some((from, ramp)) => tick.checked_sub(from).map_or(0.0, |k| ramp.value(k)),
            None => 1.0,
        }
    }

    /// After a trip and a recovery: output restarts from 0 V at `tick` — the slew limiter
    /// from 0 V ([`SafetyChain::force_zero`]) and the envelope multiplied by a raised-cosine
    /// ramp in from 0 over `ramp_ticks` ticks — so the first value written is 0 V and none
    /// steps by more than the slew limit allows.
    pub fn restart_from_zero(&mut self, tick: u64, ramp_ticks: u64) {
        self.chain.force_zero();
        self.resume = Some((tick, Envelope::new(ramp_ticks, u64::MAX, 0)));
    }

    /// Starts the soft stop at `tick` (first signal).
    pub fn request_stop(&mut self, tick: u64) {
        self.envelope.request_stop(tick);
    }

    /// 0 V at once, ignoring the slew limit (second signal). See [`SafetyChain::force_zero`].
    pub fn force_zero(&mut self) -> ChainOutput {
        self.chain.force_zero()
    }

    /// Whether the envelope has reached 0 for good at `tick`.
    ///
    /// The output may still be slewing down for a few ticks after that if the slew limit is
    /// slower than the ramp; check [`SafetyChain::last_out_v`] before closing the backend.
    pub fn is_finished(&self, tick: u64) -> bool {
        self.envelope.is_finished(tick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actuator_ramps_and_stops_at_zero() {
        let w = Cardioid {
            amplitude_v: 1500.0,
            rate_rad_per_s: std::f64::consts::PI,
            phase0_rad: 0.0,
        };
        let env = Envelope::new(100, 1000, 100);
        let chain = SafetyChain::new(Limits::default(), 1000.0).unwrap();
        let mut a = Actuator::new(w, env, chain);
        let first = a.command(0);
        assert_eq!(first.envelope, 0.0);
        assert_eq!(first.out.out_v, [0.0; 3]);
        let mut tick = 1;
        while !a.is_finished(tick) {
            a.command(tick);
            tick += 1;
        }
        assert_eq!(tick, 1200);
        let last = a.command(tick);
        assert_eq!(last.out.out_v, [0.0; 3]);
    }
}
