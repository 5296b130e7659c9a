//! The `sim` backend: the uniform-curvature shell in-process ([`SimulatedShell`]), driven
//! by the voltages the safety chain outputs (quasi-static tracker by default, the 1-DOF
//! `dynamic` model when configured). Cannot fail; needs no arming. With a sensor
//! ([`SimBackend::with_sensor`], `[sensor]`) it also delivers measured samples: the truth
//! goes to `/shell/state`, the samples to the servo and `/shell/measured`.

use super::{BackendError, DacBackend, Telemetry};
use crate::backend::BackendKind;
use crate::model::simulated::{ShellSample, SimulatedShell};
use crate::model::{ActuatorParams, ShellParams};
use crate::sense::{MeasuredSample, SimSensor};

pub use crate::model::simulated::SimFidelity;

/// The simulated amplifier output + shell.
pub struct SimBackend {
    shell: SimulatedShell,
    tick_rate_hz: f64,
    sensor: Option<SimSensor>,
    measured: Option<MeasuredSample>,
}

impl SimBackend {
    /// Starts at 0 V in the stable equilibrium whose axis φ is closest to `initial_phi_rad`
    /// (see [`SimulatedShell::new`]).
    pub fn new(
        shell: ShellParams,
        actuators: &ActuatorParams,
        fidelity: SimFidelity,
        tick_rate_hz: f64,
        initial_phi_rad: f64,
    ) -> Self {
        Self {
            shell: SimulatedShell::new(shell, actuators, fidelity, tick_rate_hz, initial_phi_rad),
            tick_rate_hz,
            sensor: None,
            measured: None,
        }
    }

    /// The same backend measuring the shell with `sensor` after every write.
    pub fn with_sensor(mut self, sensor: SimSensor) -> Self {
        self.sensor = Some(sensor);
        self
    }

    /// The voltages last applied.
    pub fn volts(&self) -> [f64; 3] {
        self.shell.volts()
    }

    /// The latest shell state.
    pub fn sample(&self) -> ShellSample {
        self.shell.sample()
    }
}

impl DacBackend for SimBackend {
    fn kind(&self) -> BackendKind {
        BackendKind::Sim
    }

    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        self.shell.apply(tick, volts);
        if self.shell.budget_exceeded() {
            return Err(BackendError::new(
                crate::backend::ErrorKind::Other,
                BackendKind::Sim,
                format!(
                    "the shell model ran out of its iteration budget at tick {tick}: the \
                     target curvature cannot be followed (parameters outside the model's range)"
                ),
            ));
        }
        if let Some(sensor) = &mut self.sensor {
            let time_s = tick as f64 / self.tick_rate_hz;
            self.measured = sensor.observe(time_s, &self.shell.sample());
        }
        Ok(())
    }

    fn safe_state(&mut self) -> Result<(), BackendError> {
        let tick = self.shell.last_tick().map_or(0, |t| t + 1);
        self.shell.apply(tick, [0.0; 3]);
        Ok(())
    }

    fn telemetry(&mut self) -> Telemetry {
        Telemetry {
            simulated: Some(self.shell.sample()),
            measured: self.measured.take(),
        }
    }
}
