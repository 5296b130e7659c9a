//! The amplifier and the shell it drives: DAC codes → high voltage (the calibration's
//! inverse), clamped into the amplifier's hard window, a first-order lag, and the
//! uniform-curvature shell stepped every millisecond of real time.

use precess::actuation::{HARD_MAX_V, HARD_MIN_V};
use precess::model::{ActuatorParams, ShellParams, ShellSample, SimFidelity, SimulatedShell};
use precess::wire::calibration::{Calibration, Channel};

/// Model step, ns (1 kHz real time).
pub const STEP_NS: u64 = 1_000_000;

/// Amplifier (calibration inverse, window clamp, first-order lag) + shell model.
pub struct Plant {
    cal: Calibration,
    shell: SimulatedShell,
    target_v: [f64; 3],
    out_v: [f64; 3],
    clamped: [bool; 3],
    lag_ms: f64,
    tick: u64,
}

impl Plant {
    /// The amplifier settled at the 0 V codes, the shell at rest in configuration (a).
    pub fn new(
        cal: Calibration,
        shell: ShellParams,
        actuators: &ActuatorParams,
        fidelity: SimFidelity,
        lag_ms: f64,
    ) -> Self {
        let mut p = Self {
            cal,
            shell: SimulatedShell::new(shell, actuators, fidelity, 1e9 / STEP_NS as f64, 0.0),
            target_v: [0.0; 3],
            out_v: [0.0; 3],
            clamped: [false; 3],
            lag_ms,
            tick: 0,
        };
        p.set_codes(Channel::ALL.map(|ch| cal.zero_code(ch)));
        p.out_v = p.target_v;
        p
    }

    /// The high voltages `codes` stand for (before the window clamp).
    pub fn volts_of(&self, codes: [i32; 3]) -> [f64; 3] {
        Channel::ALL.map(|ch| self.cal.code_to_volts(ch, codes[ch.index()]))
    }

    /// New input codes: the amplifier's target, clamped into its hard window.
    pub fn set_codes(&mut self, codes: [i32; 3]) {
        for (i, v) in self.volts_of(codes).into_iter().enumerate() {
            let c = v.clamp(HARD_MIN_V, HARD_MAX_V);
            self.clamped[i] = c != v;
            self.target_v[i] = c;
        }
    }

    /// Steps amplifier and shell until the model time passes `now_ns`; returns the time of
    /// the next step.
    pub fn step_to(&mut self, now_ns: u64) -> u64 {
        while self.tick * STEP_NS <= now_ns {
            self.step();
        }
        self.tick * STEP_NS
    }

    fn step(&mut self) {
        let a = if self.lag_ms > 0.0 {
            1.0 - (-1.0 / self.lag_ms).exp()
        } else {
            1.0
        };
        for i in 0..3 {
            self.out_v[i] += a * (self.target_v[i] - self.out_v[i]);
        }
        self.shell.apply(self.tick, self.out_v);
        self.tick += 1;
    }

    /// The shell's latest state.
    pub fn sample(&self) -> ShellSample {
        self.shell.sample()
    }

    /// The amplifier's target output, volts (after the window clamp).
    pub fn target_v(&self) -> [f64; 3] {
        self.target_v
    }

    /// The amplifier's output, volts.
    pub fn out_v(&self) -> [f64; 3] {
        self.out_v
    }

    /// Per channel: the target was clamped into the window.
    pub fn clamped(&self) -> [bool; 3] {
        self.clamped
    }
}
