//! Opens a backend from its plan (the trait only does I/O). The plan is plain, checked data:
//! the config builds it (`Config::backend_plan`), so this module never reads the config.

use super::BackendError;
use super::link::can::{self, CanSettings};
use super::link::serial::{self, SerialSettings};
use super::link::slcan::{self, SlcanSettings};
use crate::backend::BackendKind;

/// Command-line overrides for a hardware backend.
#[derive(Debug, Clone, Default)]
pub struct HardwareOptions {
    /// `--port`: serial device or CAN interface, overriding the config.
    pub port: Option<String>,
    /// `--arm`: allow anything but 0 V.
    pub arm: bool,
}

/// Why no backend was built.
#[derive(Debug, thiserror::Error)]
pub enum FactoryError {
    /// The configuration or command line cannot work (exit code 2).
    #[error("{0}")]
    BadInput(String),
    /// The device could not be opened or did not start (exit code 1).
    #[error(transparent)]
    Open(#[from] BackendError),
}

/// A backend ready to open: every setting checked, nothing opened yet. Built by
/// [`plan_backend`] before the run's log exists, so that bad input (exit code 2) is found
/// before any device is touched; [`open`](Self::open) then does the I/O.
#[derive(Debug, Clone)]
pub enum BackendPlan {
    /// The in-process simulated shell: `[shell]`/`[actuators]` with the `[plant]` overrides.
    Sim {
        /// Shell parameters (of the plant).
        shell: crate::model::ShellParams,
        /// Actuator parameters (of the plant).
        actuators: crate::model::ActuatorParams,
        /// Fidelity (of the plant).
        fidelity: super::sim::SimFidelity,
        /// Tick rate, Hz.
        tick_rate_hz: f64,
        /// What the controller measures of it (`[sensor]`, or the servo's default).
        sensor: Option<crate::sense::SensorSpec>,
    },
    /// The serial D/A bridge.
    Serial(SerialSettings),
    /// CANopen through an SLCAN adapter.
    Slcan(SlcanSettings),
    /// CANopen on SocketCAN.
    Can(CanSettings),
}

impl BackendPlan {
    /// The kind of backend this opens.
    pub fn kind(&self) -> BackendKind {
        match self {
            BackendPlan::Sim { .. } => BackendKind::Sim,
            BackendPlan::Serial(_) => BackendKind::Serial,
            BackendPlan::Slcan(_) => BackendKind::Slcan,
            BackendPlan::Can(_) => BackendKind::Can,
        }
    }

    /// Opens the backend (for hardware: the port and the start-up handshake). A hardware
    /// backend not armed says so on stderr.
    ///
    /// # Errors
    /// [`FactoryError::Open`] if the device fails to open or start.
    pub fn open(self) -> Result<Box<dyn super::DacBackend + Send>, FactoryError> {
        use super::sim::SimBackend;
        let (kind, armed) = match &self {
            BackendPlan::Sim { .. } => (BackendKind::Sim, true),
            BackendPlan::Serial(s) => (BackendKind::Serial, s.armed),
            BackendPlan::Slcan(s) => (BackendKind::Slcan, s.params.armed),
            BackendPlan::Can(s) => (BackendKind::Can, s.params.armed),
        };
        let backend: Box<dyn super::DacBackend + Send> = match self {
            BackendPlan::Sim {
                shell,
                actuators,
                fidelity,
                tick_rate_hz,
                sensor,
            } => {
                let mut sim = SimBackend::new(shell, &actuators, fidelity, tick_rate_hz, 0.0);
                if let Some(spec) = sensor {
                    let axis = crate::model::AxisMap::of_shell(&shell);
                    sim = sim.with_sensor(crate::sense::SimSensor::new(spec, axis));
                }
                Box::new(sim)
            }
            BackendPlan::Serial(s) => Box::new(serial::open(&s)?),
            BackendPlan::Slcan(s) => Box::new(slcan::open(&s)?),
            BackendPlan::Can(s) => Box::new(can::open(&s)?),
        };
        if !armed {
            eprintln!(
                "note: backend {} is not armed: only the 0 V codes are sent (pass --arm to drive \
                 the amplifier)",
                kind.as_str()
            );
        }
        Ok(backend)
    }
}
