//! Builds a hardware backend from a validated configuration (the trait only does I/O).

use super::BackendError;
use super::link::can::{self, CanOpenParams, CanSettings};
use super::link::pacing::Pacing;
use super::link::serial::{self, SerialSettings};
use super::link::slcan::{self, SlcanSettings};
use crate::config::{BackendKind, Config};
use crate::wire::canopen::NodeId;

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

fn bad(msg: String) -> FactoryError {
    FactoryError::BadInput(msg)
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
        sensor: Option<crate::config::SensorSpec>,
    },
    /// The serial D/A bridge.
    Serial(SerialSettings),
    /// CANopen through an SLCAN adapter.
    Slcan(SlcanSettings),
    /// CANopen on SocketCAN.
    Can(CanSettings),
}

/// Checks the config and the command line for the backend the config selects and returns
/// what [`BackendPlan::open`] will open. No I/O.
///
/// # Errors
/// [`FactoryError::BadInput`] for a missing port, a bad calibration or parameters the model
/// refuses.
pub fn plan_backend(cfg: &Config, opts: &HardwareOptions) -> Result<BackendPlan, FactoryError> {
    let b = &cfg.backend;
    let calibration = || {
        cfg.windowed_calibration()
            .ok_or_else(|| {
                bad("backend.kind: a hardware backend needs [backend.calibration]".to_owned())
            })?
            .map_err(|e| bad(format!("backend.calibration: {e}")))
    };
    let heartbeat = |key: &str, ms: u32| {
        u16::try_from(ms)
            .ok()
            .filter(|m| *m > 0)
            .ok_or_else(|| bad(format!("{key} = {ms}: must lie in [1, 65535] ms")))
    };
    let node = |key: &str, id: u8| NodeId::new(id).map_err(|e| bad(format!("{key} = {id}: {e}")));
    let pacing = Pacing::new(cfg.limits.slew_v_per_s, cfg.tick_rate_hz());
    Ok(match b.kind {
        BackendKind::Sim => BackendPlan::Sim {
            shell: cfg.plant_shell_params().map_err(|e| bad(e.to_string()))?,
            actuators: cfg
                .plant_actuator_params()
                .map_err(|e| bad(e.to_string()))?,
            fidelity: cfg.plant_fidelity(),
            tick_rate_hz: cfg.tick_rate_hz(),
            sensor: cfg.sensor_spec(),
        },
        BackendKind::Serial => {
            let s = b.serial.clone().unwrap_or_default();
            let port = opts.port.clone().or(s.port).ok_or_else(|| {
                bad("backend.serial.port is not set: give it in the config or with --port".into())
            })?;
            BackendPlan::Serial(SerialSettings {
                port,
                baud: s.baud,
                heartbeat_ms: s.heartbeat_ms,
                calibration: calibration()?,
                armed: opts.arm,
                pacing,
            })
        }
        BackendKind::Slcan => {
            let s = b.slcan.clone().unwrap_or_default();
            let port = opts.port.clone().or(s.port.clone()).ok_or_else(|| {
                bad("backend.slcan.port is not set: give it in the config or with --port".into())
            })?;
            BackendPlan::Slcan(SlcanSettings {
                port,
                baud: s.baud,
                bitrate: s.bitrate,
                params: CanOpenParams {
                    node: node("backend.slcan.node_id", s.node_id)?,
                    heartbeat_ms: heartbeat("backend.slcan.heartbeat_ms", s.heartbeat_ms)?,
                    sync: false,
                    readback: s.readback,
                    calibration: calibration()?,
                    armed: opts.arm,
                    pacing,
                },
            })
        }
        BackendKind::Can => {
            let s = b.can.clone().unwrap_or_default();
            BackendPlan::Can(CanSettings {
                interface: opts.port.clone().unwrap_or(s.interface),
                params: CanOpenParams {
                    node: node("backend.can.node_id", s.node_id)?,
                    heartbeat_ms: heartbeat("backend.can.heartbeat_ms", s.heartbeat_ms)?,
                    sync: s.sync,
                    readback: s.readback,
                    calibration: calibration()?,
                    armed: opts.arm,
                    pacing,
                },
            })
        }
    })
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
                    let axis = crate::control::AxisMap::of_shell(&shell);
                    sim = sim.with_sensor(super::sensor::SimSensor::new(spec, axis));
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

/// The backend of a validated config, whatever its kind: the in-process `sim` (starting in
/// configuration (a), φ = 0) or a hardware backend. [`plan_backend`] then
/// [`BackendPlan::open`]; `precess sweep --realtime` builds its backend here.
///
/// # Errors
/// [`FactoryError::BadInput`] for parameters the model or the hardware refuses;
/// [`FactoryError::Open`] if a device fails to open or start.
pub fn open_backend(
    cfg: &Config,
    opts: &HardwareOptions,
) -> Result<Box<dyn super::DacBackend + Send>, FactoryError> {
    plan_backend(cfg, opts)?.open()
}
