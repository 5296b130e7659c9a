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
            let t = match theta_field(m.data) {
                Some(t) => t,
                None => {
                    let t: Theta = m.decode().map_err(|source| LogError::Decode {
                        path: path.to_owned(),
                        topic: ShellState::TOPIC,
                        source,
                    })?;
                    t.theta_unwrapped_rad
                }
            };
            theta.push(t);
        }
    }
    reader.require_complete()?;
    Ok(theta)
}

/// `theta_unwrapped_rad` read straight from a `/shell/state` message as this log writes it
/// (`..."theta_unwrapped_rad":<number>,...`; the message has no strings, so the key is found
/// only where it is a key). `str::parse` rounds correctly, like serde_json's
/// `float_roundtrip`: the same double. None for anything else (the caller decodes it).
fn theta_field(data: &[u8]) -> Option<f64> {
    const KEY: &[u8] = b"\"theta_unwrapped_rad\":";
    let at = data.windows(KEY.len()).position(|w| w == KEY)? + KEY.len();
    let rest = &data[at..];
    let end = rest.iter().position(|&b| b == b',' || b == b'}')?;
    std::str::from_utf8(&rest[..end]).ok()?.parse().ok()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theta_field_reads_the_double_serde_reads() {
        for x in [
            0.0,
            -std::f64::consts::PI,
            2.5123595286972713,
            1e-300,
            -6.283185307179586e9,
        ] {
            let msg = ShellState {
                t_s: 1.5,
                theta_rad: 0.5,
                theta_unwrapped_rad: x,
                phi_rad: 0.1,
                k_per_m: 4.2,
                kappa_m: 2.4,
                kbar_voigt: [3.2, 3.0, 0.3],
                energy: 1.9,
                w_a_m: 0.028,
                snap: false,
            };
            let data = serde_json::to_vec(&msg).unwrap();
            assert_eq!(theta_field(&data).map(f64::to_bits), Some(x.to_bits()));
        }
        assert_eq!(theta_field(br#"{"theta_unwrapped_rad":null}"#), None);
        assert_eq!(theta_field(b"{}"), None);
    }
}
