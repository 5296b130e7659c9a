//! A `dynamic` run against its quasi-static twin, θ tick by tick, read back from both MCAPs.

use std::path::Path;

use crate::config::Config;
use crate::log::read::Entry;
use crate::log::{LogError, ShellState, TopicMessage};

use super::{DynamicComparison, SweepError, TRACE_POINTS};

/// θ_unwrapped of every `/shell/state` message of a finished MCAP, in log order.
///
/// Only that field is parsed (serde skips the others without converting their numbers):
/// the comparison reads a million messages per sweep.
pub fn read_theta(path: &Path) -> Result<Vec<f64>, SweepError> {
    #[derive(serde::Deserialize)]
    struct Theta {
        theta_unwrapped_rad: f64,
    }
    let mut reader = crate::log::read::open(path)?;
    let mut theta = Vec::new();
    while let Some(entry) = reader.next_entry() {
        if let Entry::Message(m) = entry?
            && m.channel.topic == ShellState::TOPIC
        {
            let t: Theta = m.decode().map_err(|source| LogError::Decode {
                path: path.to_owned(),
                topic: ShellState::TOPIC,
                source,
            })?;
            theta.push(t.theta_unwrapped_rad);
        }
    }
    reader.require_complete()?;
    Ok(theta)
}

pub(super) fn compare_theta(
    qs_mcap: &Path,
    dyn_mcap: &Path,
    qs_name: &str,
    cfg: &Config,
    plateau: [u64; 2],
) -> Result<DynamicComparison, SweepError> {
    let (a, b) = rayon::join(|| read_theta(qs_mcap), || read_theta(dyn_mcap));
    let (a, b) = (a?, b?);
    let n = a.len().min(b.len());
    let stride = (n as u64 / TRACE_POINTS).max(1) as usize;
    let phase = |tick: usize| {
        cfg.waveform.phase0_rad + cfg.waveform.rate_rad_per_s * (tick as f64 / cfg.tick_rate_hz())
    };
    let (mut max, mut at, mut max_plateau) = (0.0f64, 0usize, 0.0f64);
    let mut diff_trace = Vec::new();
    for i in 0..n {
        let d = b[i] - a[i];
        if d.abs() > max {
            max = d.abs();
            at = i;
        }
        if (plateau[0] as usize..=plateau[1] as usize).contains(&i) {
            max_plateau = max_plateau.max(d.abs());
        }
        if i % stride == 0 {
            diff_trace.push([phase(i), d]);
        }
    }
    Ok(DynamicComparison {
        quasi_static_run: qs_name.to_owned(),
        max_abs_diff_rad: max,
        phase_at_max_rad: phase(at),
        max_abs_diff_plateau_rad: max_plateau,
        ticks: n as u64,
        diff_trace,
    })
}
