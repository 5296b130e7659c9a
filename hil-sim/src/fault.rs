//! Fault injection (`--fault ITEM`, repeatable): a schedule of far-end faults and the rates
//! of line faults, parsed into a [`FaultPlan`]; the [`Injector`] decides, from a seeded RNG
//! and the time since the session started, what happens to each frame and byte. Pure: no
//! I/O, no clock reads (times come in as arguments), so every decision is testable.
//!
//! Syntax (times `T` and durations `D`: a number with `s` or `ms`, seconds without a unit;
//! `T` counts from the start of the session, the first valid frame of a controller):
//!
//! | item | what | protocols |
//! |---|---|---|
//! | `reset@T` | the far end resets (CANopen: boot-up, every setting lost; serial: power-on, NACK "not initialised") | all |
//! | `heartbeat_stop@T` or `heartbeat_stop@T:D` | the far end's own heartbeat stops (for `D`, else for the session) | all |
//! | `emcy@T` | the module sends an EMCY (0x1000, generic error) | slcan, can |
//! | `bus_off@T:D` | the module goes bus-off for `D`: outputs at the error value, pre-operational, deaf and mute; then EMCY 0x8140 | slcan, can |
//! | `stall@T:D` | hil-sim freezes for `D` (nothing read, answered or simulated) | all |
//! | `drop=P%` | each frame from the controller is lost with probability `P` (an SLCAN adapter still acknowledges it) | all |
//! | `corrupt=P%` | each byte from the controller has one bit flipped with probability `P` | serial, slcan |
//! | `corrupt_hex=P%` | each hex digit from the controller is replaced by another with probability `P` (SLCAN's flipped digits) | slcan |
//! | `delay=D` | every frame from the controller is handled `D` late | all |
//! | `seed=N` | the RNG's seed (default 1) | all |
//!
//! A bad item is exit 2 naming it (`--fault bus_off@1: needs a duration ...`).

use std::fmt;

/// A fault at a time of the schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheduled {
    /// The far end resets.
    Reset,
    /// The far end's heartbeat stops, for this long (ns) or for the session.
    HeartbeatStop {
        /// Duration, ns; `None`: until the session ends.
        for_ns: Option<u64>,
    },
    /// The module sends an EMCY with this code.
    Emcy {
        /// CiA 301 error code.
        code: u16,
    },
    /// The module goes bus-off for this long (ns).
    BusOff {
        /// Duration, ns.
        for_ns: u64,
    },
    /// hil-sim freezes for this long (ns).
    Stall {
        /// Duration, ns.
        for_ns: u64,
    },
}

#[cfg(test)]
impl Scheduled {
    /// The item's name.
    pub fn name(&self) -> &'static str {
        match self {
            Scheduled::Reset => "reset",
            Scheduled::HeartbeatStop { .. } => "heartbeat_stop",
            Scheduled::Emcy { .. } => "emcy",
            Scheduled::BusOff { .. } => "bus_off",
            Scheduled::Stall { .. } => "stall",
        }
    }
}

/// The protocols a far end speaks (what a fault must apply to).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wire {
    /// The serial D/A bridge.
    Serial,
    /// CANopen through an SLCAN adapter.
    Slcan,
    /// CANopen on SocketCAN.
    Can,
}

impl Wire {
    fn name(self) -> &'static str {
        match self {
            Wire::Serial => "--protocol serial",
            Wire::Slcan => "--protocol slcan",
            Wire::Can => "--can",
        }
    }
}

/// Every fault of the command line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultPlan {
    /// (time since the session start ns, fault, the item as given), in time order.
    pub scheduled: Vec<(u64, Scheduled, String)>,
    /// Probability that a frame from the controller is lost, parts per million.
    pub drop_ppm: u32,
    /// Probability that a byte from the controller has a bit flipped, parts per million.
    pub corrupt_ppm: u32,
    /// Probability that a hex digit from the controller is replaced by another, ppm.
    pub corrupt_hex_ppm: u32,
    /// Delay of every frame from the controller, ns.
    pub delay_ns: u64,
    /// The RNG's seed.
    pub seed: u64,
    /// The rate items as given (for the applicability check).
    rates: Vec<(&'static str, String)>,
}

/// A `--fault` item that cannot be used (exit 2).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FaultError {
    /// The item as given.
    pub item: String,
    /// Why.
    pub reason: String,
}

impl fmt::Display for FaultError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "--fault {}: {}", self.item, self.reason)
    }
}

/// Longest schedule time accepted, s.
const MAX_AT_S: f64 = 1e6;
/// Longest duration of a stall, bus-off or heartbeat stop, and of the delay, s.
const MAX_FOR_S: f64 = 60.0;

/// `2`, `2.5s`, `300ms` → ns; `None` for anything else (negative, NaN, a bad unit).
fn parse_time_ns(text: &str, max_s: f64) -> Option<u64> {
    let (num, scale) = if let Some(n) = text.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = text.strip_suffix('s') {
        (n, 1.0)
    } else {
        (text, 1.0)
    };
    let v: f64 = num.trim().parse().ok()?;
    let s = v * scale;
    (s.is_finite() && (0.0..=max_s).contains(&s)).then(|| (s * 1e9).round() as u64)
}

/// `5%` → parts per million (0 < P ≤ 100).
fn parse_percent_ppm(text: &str) -> Option<u32> {
    let v: f64 = text.strip_suffix('%')?.trim().parse().ok()?;
    (v.is_finite() && v > 0.0 && v <= 100.0).then(|| (v * 1e4).round().max(1.0) as u32)
}

impl FaultPlan {
    /// Parses the `--fault` items.
    ///
    /// # Errors
    /// The first item that is not of the documented syntax, out of range or repeated.
    pub fn parse(items: &[String]) -> Result<Self, FaultError> {
        let mut plan = FaultPlan {
            seed: 1,
            ..FaultPlan::default()
        };
        for item in items {
            let err = |reason: &str| FaultError {
                item: item.clone(),
                reason: reason.to_owned(),
            };
            if let Some((name, value)) = item.split_once('=') {
                let rate: &'static str = match name {
                    "drop" => "drop",
                    "corrupt" => "corrupt",
                    "corrupt_hex" => "corrupt_hex",
                    "delay" => "delay",
                    "seed" => "seed",
                    _ => {
                        return Err(err("unknown rate (drop=P%, corrupt=P%, delay=D, seed=N)"));
                    }
                };
                if plan.rates.iter().any(|(n, _)| *n == rate) {
                    return Err(err("given twice"));
                }
                match rate {
                    "drop" => {
                        plan.drop_ppm = parse_percent_ppm(value)
                            .ok_or_else(|| err("give a percentage in (0, 100], e.g. drop=5%"))?;
                    }
                    "corrupt" => {
                        plan.corrupt_ppm = parse_percent_ppm(value).ok_or_else(|| {
                            err("give a percentage in (0, 100], e.g. corrupt=0.1%")
                        })?;
                    }
                    "corrupt_hex" => {
                        plan.corrupt_hex_ppm = parse_percent_ppm(value).ok_or_else(|| {
                            err("give a percentage in (0, 100], e.g. corrupt_hex=0.1%")
                        })?;
                    }
                    "delay" => {
                        plan.delay_ns = parse_time_ns(value, MAX_FOR_S)
                            .filter(|d| *d > 0)
                            .ok_or_else(|| err("give a delay in (0, 60] s, e.g. delay=20ms"))?;
                    }
                    _ => {
                        plan.seed = value
                            .parse()
                            .map_err(|_| err("give an unsigned integer, e.g. seed=7"))?;
                    }
                }
                plan.rates.push((rate, item.clone()));
                continue;
            }
            let Some((name, when)) = item.split_once('@') else {
                return Err(err(
                    "expected NAME@T[:D] (reset, heartbeat_stop, emcy, bus_off, stall) or \
                     RATE=VALUE (drop, corrupt, corrupt_hex, delay, seed)",
                ));
            };
            let (at, dur) = match when.split_once(':') {
                Some((a, d)) => (a, Some(d)),
                None => (when, None),
            };
            let at_ns = parse_time_ns(at, MAX_AT_S).ok_or_else(|| {
                err("the time must be a number of seconds in [0, 1e6], e.g. @2.5 or @1500ms")
            })?;
            let for_ns = match dur {
                Some(d) => Some(
                    parse_time_ns(d, MAX_FOR_S)
                        .filter(|d| *d > 0)
                        .ok_or_else(|| err("the duration must lie in (0, 60] s, e.g. :300ms"))?,
                ),
                None => None,
            };
            let needs = |what: &str| {
                err(&format!(
                    "needs a duration: {what}@T:D, e.g. {what}@2:300ms"
                ))
            };
            let none = |what: &str| err(&format!("takes no duration: {what}@T"));
            let fault = match name {
                "reset" => {
                    if for_ns.is_some() {
                        return Err(none("reset"));
                    }
                    Scheduled::Reset
                }
                "heartbeat_stop" => Scheduled::HeartbeatStop { for_ns },
                "emcy" => {
                    if for_ns.is_some() {
                        return Err(none("emcy"));
                    }
                    Scheduled::Emcy { code: 0x1000 }
                }
                "bus_off" => Scheduled::BusOff {
                    for_ns: for_ns.ok_or_else(|| needs("bus_off"))?,
                },
                "stall" => Scheduled::Stall {
                    for_ns: for_ns.ok_or_else(|| needs("stall"))?,
                },
                _ => {
                    return Err(err(
                        "unknown fault (reset, heartbeat_stop, emcy, bus_off, stall)",
                    ));
                }
            };
            plan.scheduled.push((at_ns, fault, item.clone()));
        }
        plan.scheduled.sort_by_key(|(t, _, _)| *t);
        Ok(plan)
    }

    /// Checks that every fault applies to `wire`.
    ///
    /// # Errors
    /// The first item that does not.
    pub fn check(&self, wire: Wire) -> Result<(), FaultError> {
        let refuse = |item: &str, why: &str| FaultError {
            item: item.to_owned(),
            reason: format!("does not apply to {}: {why}", wire.name()),
        };
        for (_, f, item) in &self.scheduled {
            let canopen_only = matches!(f, Scheduled::Emcy { .. } | Scheduled::BusOff { .. });
            if canopen_only && wire == Wire::Serial {
                return Err(refuse(item, "a CANopen fault"));
            }
        }
        for (rate, item) in &self.rates {
            if (*rate == "corrupt" || *rate == "corrupt_hex") && wire == Wire::Can {
                return Err(refuse(
                    item,
                    "CAN frames carry a CRC checked by every controller on the bus",
                ));
            }
            if *rate == "corrupt_hex" && wire == Wire::Serial {
                return Err(refuse(
                    item,
                    "the serial protocol is binary (use corrupt=P%)",
                ));
            }
        }
        Ok(())
    }

    /// Whether any fault was given.
    pub fn is_empty(&self) -> bool {
        self.scheduled.is_empty()
            && self.drop_ppm == 0
            && self.corrupt_ppm == 0
            && self.delay_ns == 0
    }
}

/// SplitMix64: a small, seedable, good-enough generator for fault decisions.
#[derive(Debug, Clone, Copy)]
pub struct Rng(u64);

impl Rng {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// True with probability `ppm` / 1e6.
    pub fn chance_ppm(&mut self, ppm: u32) -> bool {
        ppm > 0 && (self.next_u64() % 1_000_000) < u64::from(ppm)
    }
}

/// The plan at work in one session: the next scheduled fault, the RNG.
#[derive(Debug, Clone)]
pub struct Injector {
    plan: FaultPlan,
    next: usize,
    rng: Rng,
    /// Counts of what was done, for the `faults` line.
    pub dropped: u64,
    /// Bytes corrupted.
    pub corrupted: u64,
}

impl Injector {
    /// An injector for `plan`, its schedule at the start.
    pub fn new(plan: FaultPlan) -> Self {
        let rng = Rng::new(plan.seed);
        Self {
            plan,
            next: 0,
            rng,
            dropped: 0,
            corrupted: 0,
        }
    }

    /// Restarts the schedule (a new session).
    pub fn restart(&mut self) {
        self.next = 0;
    }

    /// The delay of every frame from the controller, ns.
    pub fn delay_ns(&self) -> u64 {
        self.plan.delay_ns
    }

    /// The next scheduled fault due at `since_start_ns` into the session, with its item.
    pub fn due(&mut self, since_start_ns: u64) -> Option<(Scheduled, &str)> {
        let (at, f, item) = self.plan.scheduled.get(self.next)?;
        if *at > since_start_ns {
            return None;
        }
        self.next += 1;
        Some((*f, item.as_str()))
    }

    /// Whether the next frame from the controller is lost.
    pub fn lose(&mut self) -> bool {
        let lost = self.rng.chance_ppm(self.plan.drop_ppm);
        self.dropped += u64::from(lost);
        lost
    }

    /// Flips one bit in each byte of `bytes` chosen with the corruption probability, and
    /// replaces each hex digit chosen with the hex-digit probability by another.
    pub fn corrupt(&mut self, bytes: &mut [u8]) {
        if self.plan.corrupt_ppm == 0 && self.plan.corrupt_hex_ppm == 0 {
            return;
        }
        const HEX: &[u8; 16] = b"0123456789ABCDEF";
        for b in bytes {
            if self.rng.chance_ppm(self.plan.corrupt_ppm) {
                *b ^= 1 << (self.rng.next_u64() % 8);
                self.corrupted += 1;
            }
            if b.is_ascii_hexdigit() && self.rng.chance_ppm(self.plan.corrupt_hex_ppm) {
                let was = b.to_ascii_uppercase();
                let i = HEX.iter().position(|h| *h == was).unwrap_or(0);
                // Another digit: 1..=15 steps on.
                let step = 1 + (self.rng.next_u64() % 15) as usize;
                *b = HEX[(i + step) % 16];
                self.corrupted += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(items: &[&str]) -> Result<FaultPlan, FaultError> {
        FaultPlan::parse(&items.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn parses_the_documented_syntax() {
        let p = plan(&[
            "heartbeat_stop@3.0",
            "reset@2",
            "emcy@1500ms",
            "bus_off@4:0.5",
            "stall@2.0:300ms",
            "drop=5%",
            "corrupt=0.1%",
            "corrupt_hex=2%",
            "delay=20ms",
            "seed=7",
        ])
        .unwrap();
        let times: Vec<(u64, &str)> = p
            .scheduled
            .iter()
            .map(|(t, f, _)| (*t / MS, f.name()))
            .collect();
        assert_eq!(
            times,
            [
                (1500, "emcy"),
                (2000, "reset"),
                (2000, "stall"),
                (3000, "heartbeat_stop"),
                (4000, "bus_off")
            ]
        );
        assert_eq!(p.scheduled[2].1, Scheduled::Stall { for_ns: 300 * MS });
        assert_eq!(p.scheduled[3].1, Scheduled::HeartbeatStop { for_ns: None });
        assert_eq!(p.scheduled[4].1, Scheduled::BusOff { for_ns: 500 * MS });
        assert_eq!(
            (p.drop_ppm, p.corrupt_ppm, p.corrupt_hex_ppm),
            (50_000, 1_000, 20_000)
        );
        assert_eq!((p.delay_ns, p.seed), (20 * MS, 7));
        assert!(plan(&[]).unwrap().is_empty());
    }

    #[test]
    fn rejects_bad_items_naming_them() {
        let cases = [
            ("boom@1", "unknown fault"),
            ("reset", "expected NAME@T[:D]"),
            ("reset@-1", "the time must be"),
            ("reset@1:2s", "takes no duration"),
            ("stall@1", "needs a duration"),
            ("stall@1:0ms", "the duration must lie in (0, 60] s"),
            ("stall@1:61s", "the duration must lie"),
            ("bus_off@x:1s", "the time must be"),
            ("drop=5", "give a percentage"),
            ("drop=150%", "give a percentage"),
            ("corrupt=NaN%", "give a percentage"),
            ("delay=0", "give a delay"),
            ("seed=-3", "unsigned integer"),
            ("jitter=3ms", "unknown rate"),
        ];
        for (item, why) in cases {
            let e = plan(&[item]).unwrap_err();
            assert_eq!(e.item, item);
            assert!(
                e.to_string().starts_with(&format!("--fault {item}: ")),
                "{e}"
            );
            assert!(e.reason.contains(why), "{item}: {e}");
        }
        let e = plan(&["drop=1%", "drop=2%"]).unwrap_err();
        assert_eq!(e.to_string(), "--fault drop=2%: given twice");
    }

    #[test]
    fn applicability_per_wire() {
        let p = plan(&["emcy@1", "corrupt=1%"]).unwrap();
        assert!(p.check(Wire::Slcan).is_ok());
        let e = p.check(Wire::Serial).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--fault emcy@1: does not apply to --protocol serial: a CANopen fault"
        );
        let e = p.check(Wire::Can).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("--fault corrupt=1%: does not apply to --can")
        );
    }

    #[test]
    fn schedule_fires_in_order_once_per_session() {
        let mut inj = Injector::new(plan(&["reset@1", "stall@2:10ms"]).unwrap());
        assert_eq!(inj.due(999 * MS), None);
        assert_eq!(inj.due(1000 * MS).map(|(f, _)| f), Some(Scheduled::Reset));
        assert_eq!(inj.due(1500 * MS), None);
        let (f, item) = inj.due(5000 * MS).unwrap();
        assert_eq!(
            (f, item),
            (Scheduled::Stall { for_ns: 10 * MS }, "stall@2:10ms")
        );
        assert_eq!(inj.due(9000 * MS), None);
        inj.restart();
        assert!(inj.due(1000 * MS).is_some());
    }

    #[test]
    fn hex_corruption_keeps_hex_digits() {
        let mut inj = Injector::new(plan(&["corrupt_hex=100%"]).unwrap());
        let line = b"t30160A00FF7F1234\r".to_vec();
        let mut got = line.clone();
        inj.corrupt(&mut got);
        for (a, b) in line.iter().zip(&got) {
            if a.is_ascii_hexdigit() {
                assert!(
                    b.is_ascii_hexdigit() && !a.eq_ignore_ascii_case(b),
                    "{a} -> {b}"
                );
            } else {
                assert_eq!(a, b, "only hex digits change");
            }
        }
    }

    #[test]
    fn rates_follow_the_seeded_rng() {
        let run = |seed: &str| {
            let mut inj = Injector::new(plan(&["drop=10%", "corrupt=1%", seed]).unwrap());
            let lost = (0..100_000).filter(|_| inj.lose()).count();
            let mut bytes = vec![0u8; 100_000];
            inj.corrupt(&mut bytes);
            let flipped = bytes.iter().filter(|b| **b != 0).count();
            // Exactly one bit per corrupted byte.
            assert!(bytes.iter().all(|b| b.count_ones() <= 1));
            (lost, flipped)
        };
        let (lost, flipped) = run("seed=1");
        assert!((9_000..11_000).contains(&lost), "{lost}");
        assert!((800..1_200).contains(&flipped), "{flipped}");
        assert_eq!(run("seed=1"), (lost, flipped), "same seed, same decisions");
        assert_ne!(run("seed=2"), (lost, flipped));
        // No rate, no decision.
        let mut quiet = Injector::new(plan(&[]).unwrap());
        assert!((0..10_000).all(|_| !quiet.lose()));
    }
}
