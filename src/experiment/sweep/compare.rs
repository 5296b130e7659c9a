//! A `dynamic` run against its quasi-static twin, θ tick by tick, read back from both MCAPs.

use std::path::Path;

use crate::config::Config;
use crate::log::ShellState;

use super::{DynamicComparison, SweepError, TRACE_POINTS};

/// θ_unwrapped of every `/shell/state` message of a finished MCAP, in log order.
pub fn read_theta(path: &Path) -> Result<Vec<f64>, SweepError> {
    let mut states = crate::log::read::topic::<ShellState>(path)?;
    let theta = states
        .by_ref()
        .map(|s| s.map(|s| s.message.theta_unwrapped_rad))
        .collect::<Result<_, _>>()?;
    states.require_complete()?;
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
