//! Clocks: the real monotonic clock and a virtual clock for simulated runs.

use nix::errno::Errno;
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

use super::RuntimeError;

const NS_PER_S: u64 = 1_000_000_000;

/// A monotonic timeline in nanoseconds that the tick loop reads and sleeps on.
///
/// Times are on the clock's own timeline (for [`MonotonicClock`], `CLOCK_MONOTONIC`; for
/// [`VirtualClock`], nanoseconds since the start of the simulation), never wall-clock time.
pub trait Clock {
    /// The current time in nanoseconds. Never decreases.
    fn now_ns(&mut self) -> u64;

    /// Returns once `now_ns() >= deadline_ns`. A deadline in the past returns at once (and
    /// never moves time backwards).
    fn sleep_until_ns(&mut self, deadline_ns: u64);

    /// `true` for a simulated clock whose time moves only when slept on or advanced.
    fn is_virtual(&self) -> bool;

    /// What to add to a [`now_ns`](Self::now_ns) value to stamp a log with Unix-epoch
    /// nanoseconds; `None` (the default) for a clock with no place on the wall clock, whose
    /// logs count time from the run's start (a virtual clock).
    fn log_epoch_offset_ns(&self) -> Option<u64> {
        None
    }
}

impl<C: Clock + ?Sized> Clock for &mut C {
    fn now_ns(&mut self) -> u64 {
        (**self).now_ns()
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        (**self).sleep_until_ns(deadline_ns)
    }

    fn is_virtual(&self) -> bool {
        (**self).is_virtual()
    }

    fn log_epoch_offset_ns(&self) -> Option<u64> {
        (**self).log_epoch_offset_ns()
    }
}

impl<C: Clock + ?Sized> Clock for Box<C> {
    fn now_ns(&mut self) -> u64 {
        (**self).now_ns()
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        (**self).sleep_until_ns(deadline_ns)
    }

    fn is_virtual(&self) -> bool {
        (**self).is_virtual()
    }

    fn log_epoch_offset_ns(&self) -> Option<u64> {
        (**self).log_epoch_offset_ns()
    }
}

fn timespec_to_ns(ts: TimeSpec) -> u64 {
    // CLOCK_MONOTONIC and CLOCK_REALTIME after 1970 are never negative.
    (ts.tv_sec() as u64) * NS_PER_S + ts.tv_nsec() as u64
}

fn ns_to_timespec(ns: u64) -> TimeSpec {
    // Through Duration: no libc::time_t (deprecated on musl).
    TimeSpec::from(std::time::Duration::from_nanos(ns))
}

fn read_clock(clock: ClockId, name: &'static str) -> Result<u64, RuntimeError> {
    clock_gettime(clock)
        .map(timespec_to_ns)
        .map_err(|errno| RuntimeError::Clock { clock: name, errno })
}

/// The real clock: `CLOCK_MONOTONIC`, sleeping with
/// `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`.
///
/// Deadlines are absolute, so sleeping never accumulates error: a late wake-up delays that
/// tick only, not the ones after it. With `spin_ns > 0` the clock sleeps until
/// `deadline − spin_ns` and busy-waits the rest, trading one core for lower wake-up
/// lateness (useful under `SCHED_FIFO` only; without it the spinning thread can be
/// preempted anyway).
#[derive(Debug, Clone)]
pub struct MonotonicClock {
    spin_ns: u64,
    unix_epoch_offset_ns: u64,
    last_ns: u64,
}

impl MonotonicClock {
    /// A clock that sleeps all the way to the deadline (`spin_ns = 0`).
    ///
    /// Measures `CLOCK_REALTIME − CLOCK_MONOTONIC` once, for
    /// [`unix_epoch_offset_ns`](Self::unix_epoch_offset_ns).
    pub fn new() -> Result<Self, RuntimeError> {
        Self::with_spin_ns(0)
    }

    /// A clock that busy-spins the last `spin_ns` nanoseconds before each deadline.
    pub fn with_spin_ns(spin_ns: u64) -> Result<Self, RuntimeError> {
        // Bracket the realtime read by two monotonic reads and take their midpoint.
        let mono_before_ns = read_clock(ClockId::CLOCK_MONOTONIC, "CLOCK_MONOTONIC")?;
        let real_ns = read_clock(ClockId::CLOCK_REALTIME, "CLOCK_REALTIME")?;
        let mono_after_ns = read_clock(ClockId::CLOCK_MONOTONIC, "CLOCK_MONOTONIC")?;
        let mono_mid_ns = mono_before_ns + (mono_after_ns - mono_before_ns) / 2;
        Ok(Self {
            spin_ns,
            unix_epoch_offset_ns: real_ns.saturating_sub(mono_mid_ns),
            last_ns: mono_after_ns,
        })
    }

    /// How many nanoseconds before each deadline the clock stops sleeping and spins.
    pub fn spin_ns(&self) -> u64 {
        self.spin_ns
    }

    /// `CLOCK_REALTIME − CLOCK_MONOTONIC` in ns, measured once at construction: add it to a
    /// [`now_ns`](Clock::now_ns) value to stamp logs with Unix-epoch nanoseconds.
    ///
    /// Later wall-clock steps (NTP, `date -s`) are deliberately not followed, so stamps of
    /// one run stay monotonic.
    pub fn unix_epoch_offset_ns(&self) -> u64 {
        self.unix_epoch_offset_ns
    }

    /// A `now_ns` value of this clock as Unix-epoch nanoseconds.
    pub fn to_unix_epoch_ns(&self, monotonic_ns: u64) -> u64 {
        monotonic_ns.saturating_add(self.unix_epoch_offset_ns)
    }

    fn sleep_abs(deadline_ns: u64) {
        let request = ns_to_timespec(deadline_ns);
        loop {
            match clock_nanosleep(
                ClockId::CLOCK_MONOTONIC,
                ClockNanosleepFlags::TIMER_ABSTIME,
                &request,
            ) {
                // Absolute deadline: retrying after a signal sleeps to the same instant.
                Err(Errno::EINTR) => continue,
                // Any other error (EINVAL cannot happen with a valid timespec) ends the
                // sleep early; callers measure lateness from `now_ns`, so nothing is hidden.
                Ok(_) | Err(_) => return,
            }
        }
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&mut self) -> u64 {
        // `new` has read CLOCK_MONOTONIC successfully, so it cannot fail afterwards; if it
        // ever did, repeat the last reading rather than go backwards or panic mid-tick.
        if let Ok(ts) = clock_gettime(ClockId::CLOCK_MONOTONIC) {
            self.last_ns = timespec_to_ns(ts);
        }
        self.last_ns
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        if self.spin_ns == 0 {
            Self::sleep_abs(deadline_ns);
            return;
        }
        let wake_ns = deadline_ns.saturating_sub(self.spin_ns);
        if self.now_ns() < wake_ns {
            Self::sleep_abs(wake_ns);
        }
        while self.now_ns() < deadline_ns {
            std::hint::spin_loop();
        }
    }

    fn is_virtual(&self) -> bool {
        false
    }

    /// [`unix_epoch_offset_ns`](Self::unix_epoch_offset_ns): real-time logs carry
    /// Unix-epoch stamps.
    fn log_epoch_offset_ns(&self) -> Option<u64> {
        Some(self.unix_epoch_offset_ns)
    }
}

/// A simulated clock: time moves only when slept on or advanced, as fast as the CPU allows.
///
/// [`now_ns`](Clock::now_ns) is the latest deadline slept to (or time advanced to), starting
/// at 0 (or the value given to [`starting_at`](Self::starting_at)). Everything is integer
/// arithmetic, so two runs with the same calls are bit-identical.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct VirtualClock {
    now_ns: u64,
}

impl VirtualClock {
    /// A virtual clock at time 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// A virtual clock at time `now_ns`.
    pub fn starting_at(now_ns: u64) -> Self {
        Self { now_ns }
    }

    /// Moves time forward by `delta_ns` without sleeping: simulates work or a stall
    /// (e.g. the VM stealing the CPU for 300 ms in the middle of a tick).
    pub fn advance_ns(&mut self, delta_ns: u64) {
        self.now_ns = self.now_ns.saturating_add(delta_ns);
    }
}

impl Clock for VirtualClock {
    fn now_ns(&mut self) -> u64 {
        self.now_ns
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        self.now_ns = self.now_ns.max(deadline_ns);
    }

    fn is_virtual(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn virtual_clock_jumps_to_deadlines_and_never_goes_back() {
        let mut clock = VirtualClock::new();
        assert!(clock.is_virtual());
        assert_eq!(clock.log_epoch_offset_ns(), None);
        assert_eq!(clock.now_ns(), 0);
        clock.sleep_until_ns(1_000);
        assert_eq!(clock.now_ns(), 1_000);
        clock.sleep_until_ns(500);
        assert_eq!(clock.now_ns(), 1_000);
        clock.advance_ns(250);
        assert_eq!(clock.now_ns(), 1_250);
        let mut clock = VirtualClock::starting_at(7);
        // The blanket impl lets generic code take a borrow.
        fn read<C: Clock>(mut clock: C) -> u64 {
            clock.now_ns()
        }
        assert_eq!(read(&mut clock), 7);
        assert_eq!(read(Box::new(clock)), 7);
    }

    #[test]
    fn monotonic_clock_sleeps_to_absolute_deadline() {
        let mut clock = MonotonicClock::new().unwrap();
        assert!(!clock.is_virtual());
        let start_ns = clock.now_ns();
        let deadline_ns = start_ns + 2_000_000;
        clock.sleep_until_ns(deadline_ns);
        assert!(clock.now_ns() >= deadline_ns);
        // A past deadline returns at once (no sleep of a period).
        clock.sleep_until_ns(start_ns);
    }

    #[test]
    fn monotonic_clock_spin_reaches_deadline() {
        let mut clock = MonotonicClock::with_spin_ns(50_000).unwrap();
        assert_eq!(clock.spin_ns(), 50_000);
        let deadline_ns = clock.now_ns() + 1_000_000;
        clock.sleep_until_ns(deadline_ns);
        assert!(clock.now_ns() >= deadline_ns);
    }

    #[test]
    fn unix_epoch_offset_matches_system_time() {
        let mut clock = MonotonicClock::new().unwrap();
        let now_ns = clock.now_ns();
        let epoch_ns = clock.to_unix_epoch_ns(now_ns);
        let system_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos() as u64;
        // Loose: only checks the offset is the right quantity (within 1 s).
        assert!(
            epoch_ns.abs_diff(system_ns) < NS_PER_S,
            "{epoch_ns} vs {system_ns}"
        );
        assert!(clock.unix_epoch_offset_ns() > 1_600_000_000 * NS_PER_S);
        assert_eq!(
            clock.log_epoch_offset_ns(),
            Some(clock.unix_epoch_offset_ns())
        );
        // Through the blanket impls too.
        fn offset<C: Clock>(clock: C) -> Option<u64> {
            clock.log_epoch_offset_ns()
        }
        assert_eq!(offset(&mut clock), Some(clock.unix_epoch_offset_ns()));
        assert_eq!(
            offset(Box::new(clock.clone())),
            Some(clock.unix_epoch_offset_ns())
        );
    }

    #[test]
    fn timespec_round_trip() {
        let ns = 12 * NS_PER_S + 345_678_901;
        assert_eq!(timespec_to_ns(ns_to_timespec(ns)), ns);
    }
}
