//! The resumable result store of a sweep directory: result files written atomically, a
//! finished run recognised by its result file (same config, MCAP present), the cached
//! thresholds.

use std::fs;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{RunResult, SimThresholds, SweepError, io_err};

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    {
        use std::io::Write;
        let mut f = fs::File::create(&tmp).map_err(io_err(&tmp))?;
        f.write_all(bytes).map_err(io_err(&tmp))?;
        f.sync_all().map_err(io_err(&tmp))?;
    }
    fs::rename(&tmp, path).map_err(io_err(path))
}

/// Writes `value` as pretty JSON to `path` atomically (`path.tmp`, fsync, rename).
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> Result<(), SweepError> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|source| SweepError::Json {
        path: path.to_owned(),
        source,
    })?;
    write_atomic(path, &bytes)
}

/// `runs/<name>.mcap`: the MCAP of run `name`, relative to the sweep directory.
pub(super) fn mcap_rel(name: &str) -> String {
    format!("runs/{name}.mcap")
}

/// `DIR/runs/<name>.json`: the result file of run `name`.
pub(super) fn result_path(dir: &Path, name: &str) -> PathBuf {
    dir.join("runs").join(format!("{name}.json"))
}

/// `DIR/thresholds.json`: the thresholds by simulation.
pub(super) fn thresholds_path(dir: &Path) -> PathBuf {
    dir.join("thresholds.json")
}

/// The result file of a finished run whose config is `config_json` and whose MCAP exists.
pub(super) fn finished_result(dir: &Path, name: &str, config_json: &str) -> Option<RunResult> {
    let text = fs::read_to_string(result_path(dir, name)).ok()?;
    let r: RunResult = serde_json::from_str(&text).ok()?;
    (r.config_json == config_json && dir.join(&r.mcap).is_file()).then_some(r)
}

/// The cached thresholds of `DIR`, if they were found with the probe config `config_json`
/// and the bisection tolerance `tolerance_v`.
pub(super) fn cached_thresholds(
    dir: &Path,
    config_json: &str,
    tolerance_v: f64,
) -> Option<SimThresholds> {
    fs::read_to_string(thresholds_path(dir))
        .ok()
        .and_then(|t| serde_json::from_str::<SimThresholds>(&t).ok())
        .filter(|t| t.config_json == config_json && t.tolerance_v == tolerance_v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::sweep::Trace;

    fn result(name: &str, config_json: &str) -> RunResult {
        RunResult {
            name: name.to_owned(),
            rate_rad_per_s: 0.1,
            amplitude_v: 1500.0,
            fidelity: "quasi_static".to_owned(),
            total_rotation_rad: 6.0,
            run_rotation_rad: 6.5,
            snaps: 0,
            snaps_plateau: 0,
            snap_events: Vec::new(),
            ticks: 10,
            plateau_ticks: [2, 8],
            rate_hz: 200,
            realtime: false,
            backend: "sim".to_owned(),
            wall_s: 0.01,
            mcap: mcap_rel(name),
            log_records: 40,
            log_dropped: 0,
            dynamic_vs_quasi_static: None,
            trace: Trace::default(),
            config_json: config_json.to_owned(),
        }
    }

    #[test]
    fn a_run_is_finished_with_its_result_file_same_config_and_mcap() {
        let dir = std::env::temp_dir().join(format!("precess-store-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("runs")).unwrap();
        let r = result("qs_pi-5_1500V", "{\"c\":1}");
        assert_eq!(finished_result(&dir, &r.name, "{\"c\":1}"), None, "no file");
        write_json_atomic(&result_path(&dir, &r.name), &r).unwrap();
        assert!(!dir.join("runs/qs_pi-5_1500V.json.tmp").exists());
        assert_eq!(finished_result(&dir, &r.name, "{\"c\":1}"), None, "no MCAP");
        fs::write(dir.join(&r.mcap), b"").unwrap();
        assert_eq!(finished_result(&dir, &r.name, "{\"c\":1}"), Some(r.clone()));
        assert_eq!(
            finished_result(&dir, &r.name, "{\"c\":2}"),
            None,
            "another config"
        );
        // A half-written result (an interrupted rename never happened) is not a result.
        fs::write(result_path(&dir, &r.name), "{").unwrap();
        assert_eq!(finished_result(&dir, &r.name, "{\"c\":1}"), None);
        let _ = fs::remove_dir_all(&dir);
    }
}
