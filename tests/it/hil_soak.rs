//! Soak: random far-end faults in real time, `on_trip = "recover"`, half the time on slcan
//! and half on serial over pseudo-terminals, every run checked from both ends' logs like the
//! fault matrix ([`scenario::check_safety`]: nothing outside the window, no step beyond the
//! slew limit at the far end, 0 V at the end, exit codes as documented).
//!
//! - `soak_60s` runs with `cargo test --workspace` (CI): one minute, seed 1;
//! - `soak_10min` is run on demand: `cargo test --test it hil_soak:: -- --ignored` (10 minutes;
//!   `PRECESS_SOAK_S` sets the length, `PRECESS_SOAK_SEED` the seed).
//!
//! A run that ends with a fault (exit 1: a far-end stall the link timed out on, the VM's own
//! stalls) is followed by a fresh one for the rest of the time; every fault of the schedule
//! restarts with each session (hil-sim's schedule counts from a session's first frame).

use crate::common;

use std::time::{Duration, Instant};

use common::hil::serial_guard;
use common::scenario;
use common::scratch;

/// SplitMix64, for a reproducible schedule.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo).max(1)
    }
}

/// A random fault every 2.5–5 s from 1.5 s on, for `length_s`, plus a light frame loss:
/// faults a run can recover from (no long stalls: a link timeout is not a trip).
fn schedule(rng: &mut Rng, protocol: &str, length_s: f64) -> Vec<String> {
    let mut out = vec![
        "drop=0.2%".to_owned(),
        format!("seed={}", rng.next() % 1000),
    ];
    let mut t_ms = 1500;
    while (t_ms as f64) < length_s * 1e3 - 2000.0 {
        let at = format!("{:.3}", t_ms as f64 * 1e-3);
        let kinds: &[&str] = if protocol == "slcan" {
            &["reset", "heartbeat_stop", "emcy", "bus_off", "stall"]
        } else {
            &["reset", "heartbeat_stop", "stall"]
        };
        let f = match kinds[rng.range(0, kinds.len() as u64) as usize] {
            "reset" => format!("reset@{at}"),
            "emcy" => format!("emcy@{at}"),
            "heartbeat_stop" => format!("heartbeat_stop@{at}:{}ms", rng.range(300, 900)),
            "bus_off" => format!("bus_off@{at}:{}ms", rng.range(200, 600)),
            _ => format!("stall@{at}:{}ms", rng.range(30, 250)),
        };
        out.push(f);
        t_ms += rng.range(2500, 5000);
    }
    out
}

/// What a soak did.
#[derive(Debug, Default)]
struct Tally {
    runs: usize,
    faults_injected: usize,
    trips: usize,
    recoveries: usize,
    fault_exits: usize,
    worst_ratio: f64,
    worst_step_v: f64,
}

fn soak(total: Duration, seed: u64) -> Tally {
    let _g = serial_guard();
    let mut rng = Rng(seed);
    let mut tally = Tally::default();
    for (i, protocol) in ["slcan", "serial"].into_iter().enumerate() {
        let config = format!("tests/fixtures/hil/soak-{protocol}.toml");
        let end = Instant::now() + total / 2;
        let mut n = 0;
        while end.saturating_duration_since(Instant::now()) > Duration::from_secs(4) {
            n += 1;
            let length_s = end.saturating_duration_since(Instant::now()).as_secs_f64();
            let faults = schedule(&mut rng, protocol, length_s);
            let fault_refs: Vec<&str> = faults.iter().map(String::as_str).collect();
            let dir = scratch(&format!("soak-{i}-{n}"));
            let run = scenario::run(&dir, (protocol, &config), &fault_refs, length_s, |_, _| {});
            let c = scenario::check_safety(&run, false);
            let injected = run
                .sim_lines
                .iter()
                .filter(|l| l.starts_with("fault "))
                .count();
            let trips = c.faults.iter().filter(|f| f.starts_with("trip_")).count();
            eprintln!(
                "soak {protocol} run {n} ({length_s:.0} s): exit {}, {injected} faults injected, \
                 {trips} trips, {} recoveries, faults {:?}; far end worst step {:.1} V ({:.2} \
                 of the allowance)",
                c.code, c.recoveries, c.faults, c.far_end.worst_step_v, c.far_end.worst_ratio
            );
            tally.runs += 1;
            tally.faults_injected += injected;
            tally.trips += trips;
            tally.recoveries += c.recoveries;
            tally.fault_exits += usize::from(c.code == 1);
            tally.worst_ratio = tally.worst_ratio.max(c.far_end.worst_ratio);
            tally.worst_step_v = tally.worst_step_v.max(c.far_end.worst_step_v);
        }
    }
    eprintln!("soak of {total:?}, seed {seed}: {tally:?}");
    assert!(
        tally.faults_injected > 0,
        "no fault was injected: {tally:?}"
    );
    assert!(tally.recoveries > 0, "nothing was recovered: {tally:?}");
    tally
}

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok()?.parse().ok()
}

#[test]
fn soak_60s() {
    soak(Duration::from_secs(60), 1);
}

#[test]
#[ignore = "10 minutes in real time: cargo test --test it hil_soak:: -- --ignored"]
fn soak_10min() {
    let s = env_u64("PRECESS_SOAK_S").unwrap_or(600);
    soak(
        Duration::from_secs(s),
        env_u64("PRECESS_SOAK_SEED").unwrap_or(7),
    );
}
