//! Best-effort real-time setup of the tick thread: SCHED_FIFO, mlockall, timer slack, CPU
//! pinning, a CPU wake-up latency (PM QoS) request. Each is tried and its outcome recorded;
//! none of them can fail the run.

use std::fmt;
use std::fs::File;
use std::io::Write;
use std::sync::Mutex;

use nix::errno::Errno;
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::sys::prctl::set_timerslack;
use serde::{Deserialize, Serialize};

/// Which real-time settings to ask for. `Default` is [`none`](Self::none).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RealtimeOptions {
    /// `SCHED_FIFO` with this priority (1..=99 on Linux) for the calling thread.
    pub sched_fifo_priority: Option<i32>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` for the whole process: no page faults to disk.
    pub lock_memory: bool,
    /// `prctl(PR_SET_TIMERSLACK)` for the calling thread, in ns. The kernel reads 0 as
    /// "reset to the default (50 µs)", so ask for 1 ns for the tightest wake-ups.
    /// (The kernel ignores slack for `SCHED_FIFO` threads.)
    pub timer_slack_ns: Option<u64>,
    /// Pin the calling thread to this CPU (`sched_setaffinity`).
    pub cpu: Option<usize>,
    /// Ask the kernel (PM QoS, `/dev/cpu_dma_latency`) to keep every CPU's wake-up latency
    /// at most this many µs, i.e. to avoid deep idle states; 0 is the strictest. Process
    /// wide; held until [`release_cpu_dma_latency`] or process exit. `cyclictest` does the
    /// same by default: on this VM it halves p50 lateness and cuts p99 several-fold.
    pub cpu_dma_latency_us: Option<u32>,
}

impl RealtimeOptions {
    /// Ask for nothing: a plain thread.
    pub fn none() -> Self {
        Self::default()
    }

    /// What the tick thread asks for by default: `SCHED_FIFO` 80, `mlockall`, 1 ns timer
    /// slack, no pinning, CPU wake-up latency 0 µs (as `cyclictest -m -p 80` does).
    pub fn best_effort() -> Self {
        Self {
            sched_fifo_priority: Some(80),
            lock_memory: true,
            timer_slack_ns: Some(1),
            cpu: None,
            cpu_dma_latency_us: Some(0),
        }
    }
}

/// The outcome of one real-time setting.
///
/// Serialised as `"not_requested"`, `"obtained"` or `{"failed": "EPERM: Operation not
/// permitted"}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RtOutcome {
    /// The option was not asked for.
    NotRequested,
    /// The system call succeeded.
    Obtained,
    /// The system call failed; the errno name and text (or why it was not attempted).
    Failed(String),
}

impl RtOutcome {
    fn from_result(result: Result<(), Errno>) -> Self {
        match result {
            Ok(()) => Self::Obtained,
            Err(errno) => Self::Failed(errno.to_string()),
        }
    }

    /// `true` if the setting was asked for and obtained.
    pub fn is_obtained(&self) -> bool {
        matches!(self, Self::Obtained)
    }
}

impl fmt::Display for RtOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotRequested => f.write_str("not requested"),
            Self::Obtained => f.write_str("obtained"),
            Self::Failed(why) => write!(f, "failed ({why})"),
        }
    }
}

/// What [`apply`] obtained, one outcome per option. The loop logs it as an event.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RealtimeReport {
    /// What was asked for.
    pub requested: RealtimeOptions,
    /// `SCHED_FIFO` at `requested.sched_fifo_priority`.
    pub sched_fifo: RtOutcome,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub lock_memory: RtOutcome,
    /// `PR_SET_TIMERSLACK` to `requested.timer_slack_ns`.
    pub timer_slack: RtOutcome,
    /// `sched_setaffinity` to `requested.cpu`.
    pub cpu_affinity: RtOutcome,
    /// The PM QoS request `requested.cpu_dma_latency_us` on `/dev/cpu_dma_latency`.
    pub cpu_dma_latency: RtOutcome,
}

impl RealtimeReport {
    /// `true` if everything that was asked for was obtained.
    pub fn all_obtained(&self) -> bool {
        [
            &self.sched_fifo,
            &self.lock_memory,
            &self.timer_slack,
            &self.cpu_affinity,
            &self.cpu_dma_latency,
        ]
        .iter()
        .all(|outcome| !matches!(outcome, RtOutcome::Failed(_)))
    }
}

impl fmt::Display for RealtimeReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.requested.sched_fifo_priority {
            Some(priority) => write!(f, "SCHED_FIFO {priority}: {}", self.sched_fifo)?,
            None => write!(f, "SCHED_FIFO: {}", self.sched_fifo)?,
        }
        write!(f, "; mlockall: {}", self.lock_memory)?;
        match self.requested.timer_slack_ns {
            Some(slack_ns) => write!(f, "; timer slack {slack_ns} ns: {}", self.timer_slack)?,
            None => write!(f, "; timer slack: {}", self.timer_slack)?,
        }
        match self.requested.cpu {
            Some(cpu) => write!(f, "; pinned to CPU {cpu}: {}", self.cpu_affinity)?,
            None => write!(f, "; CPU pinning: {}", self.cpu_affinity)?,
        }
        match self.requested.cpu_dma_latency_us {
            Some(us) => write!(f, "; CPU DMA latency {us} µs: {}", self.cpu_dma_latency),
            None => write!(f, "; CPU DMA latency: {}", self.cpu_dma_latency),
        }
    }
}

/// Tries every requested setting and reports each outcome; never fails.
///
/// Scheduling policy, timer slack and affinity apply to the *calling thread*: call this on
/// the tick thread itself, before allocating what the loop uses. `mlockall` and the CPU DMA
/// latency request apply to the whole process and stay in force after the thread ends.
pub fn apply(opts: &RealtimeOptions) -> RealtimeReport {
    RealtimeReport {
        requested: *opts,
        sched_fifo: opts
            .sched_fifo_priority
            .map_or(RtOutcome::NotRequested, set_sched_fifo),
        lock_memory: if opts.lock_memory {
            RtOutcome::from_result(mlockall(
                MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE,
            ))
        } else {
            RtOutcome::NotRequested
        },
        timer_slack: opts
            .timer_slack_ns
            .map_or(RtOutcome::NotRequested, set_slack),
        cpu_affinity: opts.cpu.map_or(RtOutcome::NotRequested, pin_to_cpu),
        cpu_dma_latency: opts
            .cpu_dma_latency_us
            .map_or(RtOutcome::NotRequested, request_cpu_dma_latency),
    }
}

/// The open `/dev/cpu_dma_latency`: the kernel honours the request while it stays open.
static CPU_DMA_LATENCY: Mutex<Option<File>> = Mutex::new(None);

const CPU_DMA_LATENCY_PATH: &str = "/dev/cpu_dma_latency";

fn request_cpu_dma_latency(latency_us: u32) -> RtOutcome {
    let Ok(value) = i32::try_from(latency_us) else {
        return RtOutcome::Failed(format!("CPU DMA latency {latency_us} µs out of range"));
    };
    let result = File::options()
        .write(true)
        .open(CPU_DMA_LATENCY_PATH)
        .and_then(|mut file| {
            // The device takes a native-endian 32-bit value in µs.
            file.write_all(&value.to_ne_bytes())?;
            Ok(file)
        });
    match result {
        Ok(file) => {
            // Replacing an earlier request closes it: the newest request wins.
            let mut held = CPU_DMA_LATENCY.lock().unwrap_or_else(|e| e.into_inner());
            *held = Some(file);
            RtOutcome::Obtained
        }
        Err(e) => RtOutcome::Failed(format!("{CPU_DMA_LATENCY_PATH}: {e}")),
    }
}

/// Drops the CPU DMA latency request made by [`apply`], if any (closes the device).
pub fn release_cpu_dma_latency() {
    let mut held = CPU_DMA_LATENCY.lock().unwrap_or_else(|e| e.into_inner());
    *held = None;
}

/// `SCHED_FIFO` at `priority` for the calling thread.
pub(crate) fn set_sched_fifo(priority: i32) -> RtOutcome {
    // Zeroed then set: musl's sched_param has more fields than glibc's.
    // SAFETY: sched_param is plain old data; all-zero is a valid value.
    let mut param: libc::sched_param = unsafe { std::mem::zeroed() };
    param.sched_priority = priority;
    // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
    let ret = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    RtOutcome::from_result(Errno::result(ret).map(drop))
}

fn set_slack(slack_ns: u64) -> RtOutcome {
    match libc::c_ulong::try_from(slack_ns) {
        Ok(slack) => RtOutcome::from_result(set_timerslack(slack)),
        Err(_) => RtOutcome::Failed(format!("timer slack {slack_ns} ns out of range")),
    }
}

fn pin_to_cpu(cpu: usize) -> RtOutcome {
    let setsize = libc::CPU_SETSIZE as usize;
    if cpu >= setsize {
        return RtOutcome::Failed(format!("CPU {cpu} out of range (CPU_SETSIZE {setsize})"));
    }
    // SAFETY: an all-zero cpu_set_t is the empty set; `cpu` is in range (checked above);
    // pid 0 is the calling thread and the size is that of the set passed.
    let ret = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    RtOutcome::from_result(Errno::result(ret).map(drop))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn none_requests_nothing() {
        let report = apply(&RealtimeOptions::none());
        assert_eq!(report.sched_fifo, RtOutcome::NotRequested);
        assert_eq!(report.lock_memory, RtOutcome::NotRequested);
        assert_eq!(report.timer_slack, RtOutcome::NotRequested);
        assert_eq!(report.cpu_affinity, RtOutcome::NotRequested);
        assert_eq!(report.cpu_dma_latency, RtOutcome::NotRequested);
        assert!(report.all_obtained());
        assert_eq!(
            report.to_string(),
            "SCHED_FIFO: not requested; mlockall: not requested; timer slack: not requested; \
             CPU pinning: not requested; CPU DMA latency: not requested"
        );
    }

    #[test]
    fn failures_are_recorded_not_raised() {
        // Run on a throwaway thread: these settings are per thread.
        let report = std::thread::spawn(|| {
            apply(&RealtimeOptions {
                sched_fifo_priority: Some(1_000),
                lock_memory: false,
                timer_slack_ns: Some(1),
                cpu: Some(100_000),
                cpu_dma_latency_us: Some(u32::MAX),
            })
        })
        .join()
        .unwrap();
        assert_eq!(
            report.sched_fifo,
            RtOutcome::Failed("EINVAL: Invalid argument".into())
        );
        assert!(report.timer_slack.is_obtained());
        assert!(matches!(&report.cpu_affinity, RtOutcome::Failed(why) if why.contains("100000")));
        assert!(matches!(&report.cpu_dma_latency, RtOutcome::Failed(why) if why.contains("range")));
        assert!(!report.all_obtained());
        let text = report.to_string();
        assert!(
            text.starts_with("SCHED_FIFO 1000: failed (EINVAL: Invalid argument);"),
            "{text}"
        );
        let json = serde_json::to_value(&report).unwrap();
        assert_eq!(json["sched_fifo"]["failed"], "EINVAL: Invalid argument");
        assert_eq!(json["timer_slack"], "obtained");
        assert_eq!(json["requested"]["sched_fifo_priority"], 1000);
    }

    #[test]
    fn best_effort_outcomes_are_obtained_or_explained() {
        let opts = RealtimeOptions {
            cpu: Some(0),
            ..RealtimeOptions::best_effort()
        };
        let report = std::thread::spawn(move || apply(&opts)).join().unwrap();
        for outcome in [
            &report.sched_fifo,
            &report.lock_memory,
            &report.timer_slack,
            &report.cpu_affinity,
            &report.cpu_dma_latency,
        ] {
            match outcome {
                RtOutcome::Obtained => {}
                RtOutcome::Failed(why) => assert!(!why.is_empty()),
                RtOutcome::NotRequested => panic!("requested but reported not requested"),
            }
        }
        println!("best effort here: {report}");
        release_cpu_dma_latency();
    }

    #[test]
    fn options_deserialise_strictly() {
        let opts: RealtimeOptions =
            serde_json::from_str(r#"{"sched_fifo_priority": 80, "lock_memory": true}"#).unwrap();
        assert_eq!(opts.sched_fifo_priority, Some(80));
        assert_eq!(opts.timer_slack_ns, None);
        assert!(serde_json::from_str::<RealtimeOptions>(r#"{"priority": 80}"#).is_err());
        assert_eq!(RealtimeOptions::default(), RealtimeOptions::none());
    }
}
