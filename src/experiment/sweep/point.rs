//! One sweep point: config → backend → loop with its MCAP log → result file.

use std::path::Path;
use std::time::Instant;

use crate::backend::factory::HardwareOptions;
use crate::config::Config;
use crate::log::{LogOptions, LogWriter};
use crate::runtime::control_loop::{LoopExit, StopSignal};

use super::compare::compare_theta;
use super::probe::{ClockKind, build_backend, drive};
use super::store::{mcap_rel, result_path, write_json_atomic};
use super::{RunResult, SweepError, SweepPoint, SweepProgress, fidelity_name};

/// One run: config → backend → loop with the MCAP log → result file.
#[allow(clippy::too_many_arguments)]
pub(super) fn run_point(
    dir: &Path,
    cfg: &Config,
    point: &SweepPoint,
    clock: ClockKind,
    stop: &StopSignal,
    progress: &dyn SweepProgress,
    compare_with: Option<&RunResult>,
    hardware: &HardwareOptions,
) -> Result<RunResult, SweepError> {
    let config_json = cfg.to_json()?;
    let mcap_rel = mcap_rel(&point.name);
    let mcap_path = dir.join(&mcap_rel);
    let backend = build_backend(cfg, hardware)?;
    let mut options = LogOptions::default().with_config(cfg.to_toml_string()?, config_json.clone());
    if clock == ClockKind::Virtual {
        options.compression_threads = 2;
    }
    let (writer, sender) = LogWriter::create(&mcap_path, options)?;
    let ticks = cfg.actuator()?.envelope.end_tick() + 1;
    let run_progress = progress.run(&point.name, ticks);
    let started = Instant::now();
    let driven = drive(
        cfg,
        backend,
        clock,
        Some(&sender),
        stop,
        true,
        Some(run_progress.as_ref()),
    );
    drop(sender);
    drop(run_progress);
    let stats = writer.finish();
    let driven = driven?;
    let stats = stats?;
    let wall_s = started.elapsed().as_secs_f64();
    match driven.exit {
        LoopExit::Completed => {}
        // (`run_loop` runs no servo: a sweep point never stops for lost feedback.)
        LoopExit::Stopped { .. } | LoopExit::FeedbackLost { .. } => {
            return Err(SweepError::Interrupted { done: 0, total: 0 });
        }
        LoopExit::Fault {
            error,
            safe_state_ok,
        } => {
            return Err(SweepError::Fault {
                name: point.name.clone(),
                error,
                safe_state_ok,
            });
        }
    }
    let dynamic_vs_quasi_static = match compare_with {
        Some(qs) => Some(compare_theta(
            &dir.join(&qs.mcap),
            &mcap_path,
            &qs.name,
            cfg,
            driven.plateau,
        )?),
        None => None,
    };
    let snaps_plateau = driven.snaps.iter().filter(|s| s.plateau).count() as u64;
    let result = RunResult {
        name: point.name.clone(),
        rate_rad_per_s: point.rate_rad_per_s,
        amplitude_v: point.amplitude_v,
        fidelity: fidelity_name(point.fidelity).to_owned(),
        total_rotation_rad: driven.total_rotation_rad,
        run_rotation_rad: driven.run_rotation_rad,
        snaps: driven.snaps.len() as u64,
        snaps_plateau,
        snap_events: driven.snaps,
        ticks: driven.ticks,
        plateau_ticks: driven.plateau,
        rate_hz: cfg.r#loop.rate_hz,
        realtime: clock == ClockKind::Real,
        backend: driven.backend.to_owned(),
        wall_s,
        mcap: mcap_rel,
        log_records: stats.records_written,
        log_dropped: stats.records_dropped,
        dynamic_vs_quasi_static,
        trace: driven.trace,
        config_json,
    };
    write_json_atomic(&result_path(dir, &point.name), &result)?;
    progress.line(&format!(
        "done {}: rotation {:+.4} rad ({:+.3} turns of θ), {} snap(s), {} ticks in {:.2} s wall ({:.0} ticks/s)",
        result.name,
        result.total_rotation_rad,
        result.total_rotation_rad / std::f64::consts::TAU,
        result.snaps,
        result.ticks,
        wall_s,
        result.ticks as f64 / wall_s.max(1e-9)
    ));
    Ok(result)
}
