//! The backend a config selects, as a [`BackendPlan`]: every device setting checked, nothing
//! opened (`[backend]`, `[backend.<kind>]`, the calibration, `[plant]`, `[sensor]`).

use super::{CanOpenSettings, Config};
use crate::backend::link::can::{CanOpenParams, CanSettings};
use crate::backend::link::pacing::Pacing;
use crate::backend::link::serial::SerialSettings;
use crate::backend::link::slcan::SlcanSettings;
use crate::backend::{BackendKind, BackendPlan, FactoryError, HardwareOptions};
use crate::wire::canopen::NodeId;

fn bad(msg: String) -> FactoryError {
    FactoryError::BadInput(msg)
}

impl Config {
    /// Checks the config and the command line for the backend the config selects and returns
    /// what [`BackendPlan::open`] will open. No I/O (the run's log may not exist yet, and
    /// bad input must be found before any device is touched).
    ///
    /// # Errors
    /// [`FactoryError::BadInput`] for a missing port, a bad calibration or parameters the model
    /// refuses.
    pub fn backend_plan(&self, opts: &HardwareOptions) -> Result<BackendPlan, FactoryError> {
        let cfg = self;
        let b = &cfg.backend;
        let calibration = || {
            cfg.windowed_calibration()
                .ok_or_else(|| {
                    bad("backend.kind: a hardware backend needs [backend.calibration]".to_owned())
                })?
                .map_err(|e| bad(format!("backend.calibration: {e}")))
        };
        let pacing = Pacing::new(cfg.limits.slew_v_per_s, cfg.tick_rate_hz());
        // The CANopen parameters of `[backend.can]` or `[backend.slcan]` (`table`).
        let canopen = |table: &str,
                       co: CanOpenSettings,
                       sync: bool,
                       readback: bool|
         -> Result<CanOpenParams, FactoryError> {
            let node = NodeId::new(co.node_id)
                .map_err(|e| bad(format!("{table}.node_id = {}: {e}", co.node_id)))?;
            let heartbeat_ms = u16::try_from(co.heartbeat_ms)
                .ok()
                .filter(|m| *m > 0)
                .ok_or_else(|| {
                    bad(format!(
                        "{table}.heartbeat_ms = {}: must lie in [1, 65535] ms",
                        co.heartbeat_ms
                    ))
                })?;
            Ok(CanOpenParams {
                node,
                heartbeat_ms,
                sync,
                readback,
                calibration: calibration()?,
                armed: opts.arm,
                pacing,
            })
        };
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
                    bad(
                        "backend.serial.port is not set: give it in the config or with --port"
                            .into(),
                    )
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
                    bad(
                        "backend.slcan.port is not set: give it in the config or with --port"
                            .into(),
                    )
                })?;
                BackendPlan::Slcan(SlcanSettings {
                    port,
                    baud: s.baud,
                    bitrate: s.bitrate,
                    params: canopen("backend.slcan", s.canopen(), false, s.readback)?,
                })
            }
            BackendKind::Can => {
                let s = b.can.clone().unwrap_or_default();
                let params = canopen("backend.can", s.canopen(), s.sync, s.readback)?;
                BackendPlan::Can(CanSettings {
                    interface: opts.port.clone().unwrap_or(s.interface),
                    params,
                })
            }
        })
    }
}
