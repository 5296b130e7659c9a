//! Builds a hardware backend from a validated configuration (the trait only does I/O).

use super::BackendError;
use super::link::can::{self, CanOpenParams, CanSettings};
use super::link::io_thread::HwBackend;
use super::link::pacing::Pacing;
use super::link::serial::{self, SerialSettings};
use super::link::slcan::{self, SlcanSettings};
use crate::config::{BackendKind, Config, calibration_from};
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

/// Opens the hardware backend the config selects (`can`, `slcan` or `serial`).
///
/// # Errors
/// [`FactoryError::BadInput`] for `sim` (not a hardware backend), a missing port or a bad
/// calibration; [`FactoryError::Open`] if the device fails to open or start.
pub fn open_hardware(cfg: &Config, opts: &HardwareOptions) -> Result<HwBackend, FactoryError> {
    let b = &cfg.backend;
    let cal_cfg = b.calibration.as_ref().ok_or_else(|| {
        bad("backend.kind: a hardware backend needs [backend.calibration]".to_owned())
    })?;
    let calibration =
        calibration_from(cal_cfg).map_err(|e| bad(format!("backend.calibration: {e}")))?;
    let heartbeat = |key: &str, ms: u32| {
        u16::try_from(ms)
            .ok()
            .filter(|m| *m > 0)
            .ok_or_else(|| bad(format!("{key} = {ms}: must lie in [1, 65535] ms")))
    };
    let node = |key: &str, id: u8| NodeId::new(id).map_err(|e| bad(format!("{key} = {id}: {e}")));
    let pacing = Pacing::new(cfg.limits.slew_v_per_s, cfg.tick_rate_hz());
    let backend = match b.kind {
        BackendKind::Sim => {
            return Err(bad(
                "backend.kind = \"sim\" is not a hardware backend".to_owned()
            ));
        }
        BackendKind::Serial => {
            let s = b.serial.clone().unwrap_or_default();
            let port = opts.port.clone().or(s.port).ok_or_else(|| {
                bad("backend.serial.port is not set: give it in the config or with --port".into())
            })?;
            serial::open(&SerialSettings {
                port,
                baud: s.baud,
                heartbeat_ms: s.heartbeat_ms,
                calibration,
                armed: opts.arm,
                pacing,
            })?
        }
        BackendKind::Slcan => {
            let s = b.slcan.clone().unwrap_or_default();
            let port = opts.port.clone().or(s.port.clone()).ok_or_else(|| {
                bad("backend.slcan.port is not set: give it in the config or with --port".into())
            })?;
            slcan::open(&SlcanSettings {
                port,
                baud: s.baud,
                bitrate: s.bitrate,
                params: CanOpenParams {
                    node: node("backend.slcan.node_id", s.node_id)?,
                    heartbeat_ms: heartbeat("backend.slcan.heartbeat_ms", s.heartbeat_ms)?,
                    sync: false,
                    readback: s.readback,
                    calibration,
                    armed: opts.arm,
                    pacing,
                },
            })?
        }
        BackendKind::Can => {
            let s = b.can.clone().unwrap_or_default();
            can::open(&CanSettings {
                interface: opts.port.clone().unwrap_or(s.interface),
                params: CanOpenParams {
                    node: node("backend.can.node_id", s.node_id)?,
                    heartbeat_ms: heartbeat("backend.can.heartbeat_ms", s.heartbeat_ms)?,
                    sync: s.sync,
                    readback: s.readback,
                    calibration,
                    armed: opts.arm,
                    pacing,
                },
            })?
        }
    };
    if !opts.arm {
        eprintln!(
            "note: backend {} is not armed: only the 0 V codes are sent (pass --arm to drive \
             the amplifier)",
            b.kind.as_str()
        );
    }
    Ok(backend)
}

/// The backend of a validated config, whatever its kind: the in-process `sim` (starting in
/// configuration (a), φ = 0) or a hardware backend through [`open_hardware`]. `precess run`
/// and `precess sweep --realtime` both build their backend here.
///
/// # Errors
/// [`FactoryError::BadInput`] for parameters the model or the hardware refuses;
/// [`FactoryError::Open`] if a device fails to open or start.
pub fn open_backend(
    cfg: &Config,
    opts: &HardwareOptions,
) -> Result<Box<dyn super::DacBackend + Send>, FactoryError> {
    use super::sim::SimBackend;
    match cfg.backend.kind {
        BackendKind::Sim => {
            let shell = cfg.shell_params().map_err(|e| bad(e.to_string()))?;
            let act = cfg.actuator_params().map_err(|e| bad(e.to_string()))?;
            Ok(Box::new(SimBackend::new(
                shell,
                &act,
                cfg.sim_fidelity(),
                cfg.tick_rate_hz(),
                0.0,
            )))
        }
        _ => Ok(Box::new(open_hardware(cfg, opts)?)),
    }
}
