//! Regression tests for the red-team findings of issue 10 on the controller's own side:
//! bad files and absurd parameters are refused before anything is opened (exit 2), the log
//! is created (and locked) before the backend, a log failure stops the run, every
//! terminating signal ramps down and finishes the log, and a hung tick cannot make SIGTERM
//! useless. Safety is checked from the far end (`hil-sim`'s log) where a device is involved.

use crate::common;

use std::io::Read as _;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::hil::{HilSim, controller, serial_guard};
use common::logs::read_mcap;
use common::process::{precess, wait_or_fail};
use common::{repo, scratch};

fn run_out(args: &[&str]) -> Output {
    precess().args(args).output().expect("run precess")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `precess run` of `config` (absolute path) must exit 2 with every `needles` in stderr.
fn refused(config: &Path, needles: &[&str]) {
    let out = run_out(&[
        "run",
        config.to_str().unwrap(),
        "--virtual-time",
        "--no-log",
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in: {err}");
    }
}

/// A config that includes the repository's paper.toml, plus `extra` (TOML).
fn config_with(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let p = dir.join(name);
    let paper = repo("config/paper.toml");
    let text = format!(
        "include = {paper:?}\n[waveform]\namplitude_v = 1500.0\nrate_rad_per_s = \"pi/30\"\n\
         cycles = 1.0\n{extra}\n"
    );
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_fifo_as_config_is_refused_without_blocking() {
    let d = scratch("fifo");
    let p = d.join("config.toml");
    nix::unistd::mkfifo(&p, nix::sys::stat::Mode::from_bits_truncate(0o600)).unwrap();
    let t0 = Instant::now();
    refused(&p, &["cannot read", "not a regular file (a FIFO)"]);
    assert!(t0.elapsed() < Duration::from_secs(10));
}

#[test]
fn an_oversized_config_is_refused() {
    let d = scratch("big");
    let p = d.join("big.toml");
    let mut text = String::from("# padding\n");
    while text.len() <= 1024 * 1024 {
        text.push_str(
            "# xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx\n",
        );
    }
    std::fs::write(&p, text).unwrap();
    refused(&p, &["larger than the 1048576-byte limit"]);
}

#[test]
fn a_15000_deep_include_chain_is_refused_not_a_stack_overflow() {
    let d = scratch("deep");
    for i in 0..15_000 {
        std::fs::write(
            d.join(format!("c{i}.toml")),
            format!("include = \"c{}.toml\"\n", i + 1),
        )
        .unwrap();
    }
    std::fs::write(d.join("c15000.toml"), "").unwrap();
    refused(&d.join("c0.toml"), &["more than 16 nested includes"]);
}

#[test]
fn absurd_parameters_are_refused_naming_the_key() {
    let d = scratch("absurd");
    let cases: &[(&str, &str, &str)] = &[
        (
            "rate.toml",
            "[loop]\nrate_hz = 1000\n",
            "waveform.rate_rad_per_s = 1000000000000000",
        ),
        (
            "chi_big.toml",
            "[actuators]\nchi1_per_v_m = 1e10\n",
            "actuators.chi1_per_v_m = 10000000000",
        ),
        (
            "chi_huge.toml",
            "[actuators]\nchi2_per_v_m = -1e200\n",
            "actuators.chi2_per_v_m = -1",
        ),
        (
            "kbar.toml",
            "[shell]\nplastic_curvature_per_m = 1e6\n",
            "shell.plastic_curvature_per_m = 1000000",
        ),
    ];
    for (name, extra, needle) in cases {
        let p = config_with(&d, name, extra);
        if *name == "rate.toml" {
            let text = std::fs::read_to_string(&p)
                .unwrap()
                .replace("\"pi/30\"", "1e15");
            std::fs::write(&p, text).unwrap();
        }
        refused(&p, &[needle, "must be"]);
    }
}

#[test]
fn hil_sim_refuses_the_hanging_chi_too() {
    let d = scratch("hil-chi");
    let p = config_with(
        &d,
        "hil.toml",
        "[actuators]\nchi1_per_v_m = 1e200\n[backend]\nkind = \"serial\"\n\
         [backend.calibration]\ngain_v_per_v = [200.0, 200.0, 200.0]\noffset_v = [0.0, 0.0, 0.0]\n\
         dac_bits = 16\ndac_min_v = -10.0\ndac_max_v = 10.0\n",
    );
    let t0 = Instant::now();
    let out = Command::new(common::hil::hil_sim_bin())
        .args(["--pty", "--protocol", "serial"])
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("actuators.chi1_per_v_m"));
    assert!(t0.elapsed() < Duration::from_secs(10));
}

/// `[backend.calibration]` for the serial backend with these figures.
fn serial_config(dir: &Path, name: &str, calibration: &str, limits: &str) -> PathBuf {
    config_with(
        dir,
        name,
        &format!(
            "ramp_in_s = 0.3\nramp_out_s = 0.3\n[limits]\n{limits}\n[backend]\nkind = \"serial\"\n\
             [backend.serial]\nbaud = 115200\nheartbeat_ms = 400\n[backend.calibration]\n{calibration}\n"
        ),
    )
}

#[test]
fn a_calibration_whose_0_v_code_is_not_0_v_is_refused() {
    let d = scratch("cal-zero");
    // A 0…10 V DAC behind an amplifier offset of 500 V: the lowest code stands for 500 V.
    let p = serial_config(
        &d,
        "zero.toml",
        "gain_v_per_v = [100.0, 100.0, 100.0]\noffset_v = [500.0, 0.0, 0.0]\ndac_bits = 16\n\
         dac_min_v = 0.0\ndac_max_v = 10.0\n",
        "",
    );
    refused(
        &p,
        &[
            "backend.calibration.offset_v[0] = 500",
            "channel 1: the code nearest 0 V",
            "stands for 500 V",
        ],
    );
}

/// Runs the serial controller against `hil-sim` for `seconds` and returns the high voltages
/// hil-sim applied (its `/dac/write` volts, per frame) and the controller's exit code.
fn far_end_volts(config: &Path, seconds: f64, name: &str) -> (Vec<[f64; 3]>, Option<i32>) {
    let d = scratch(name);
    let (sim_log, ctl_log) = (d.join("sim.mcap"), d.join("ctl.mcap"));
    let mut sim = HilSim::start("serial", config.to_str().unwrap(), Some(&sim_log));
    let t0 = Instant::now();
    let mut ctl = controller(config.to_str().unwrap(), &sim.port, seconds, &ctl_log)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    sim.wait_for_session(t0);
    let status = wait_or_fail(&mut ctl, Duration::from_secs_f64(seconds + 30.0));
    sim.stop();
    let topics = read_mcap(&sim_log);
    let volts = topics
        .get("/dac/write")
        .map(|w| {
            w.iter()
                .map(|m| {
                    let v = m["volts"].as_array().unwrap();
                    [0, 1, 2].map(|i| v[i].as_f64().unwrap())
                })
                .collect()
        })
        .unwrap_or_default();
    (volts, status.code())
}

#[test]
fn a_coarse_dac_never_stands_for_more_than_the_window() {
    let _g = serial_guard();
    let d = scratch("cal-4bit");
    // A 4-bit ±10 V DAC, 200 V/V, offset 100 V: steps of 250 V; the code nearest 1500 V
    // stands for 1600 V. Rounded toward the inside it is 1350 V.
    let p = serial_config(
        &d,
        "coarse.toml",
        "gain_v_per_v = [200.0, 200.0, 200.0]\noffset_v = [100.0, 100.0, 100.0]\ndac_bits = 4\n\
         dac_min_v = -10.0\ndac_max_v = 10.0\n",
        "",
    );
    let (volts, code) = far_end_volts(&p, 4.0, "cal-4bit-run");
    assert_eq!(code, Some(0));
    assert!(volts.len() > 100, "{} frames", volts.len());
    let max = volts.iter().flatten().copied().fold(f64::MIN, f64::max);
    let min = volts.iter().flatten().copied().fold(f64::MAX, f64::min);
    assert!(max <= 1500.0, "far end applied {max} V");
    assert!(min >= -500.0, "far end applied {min} V");
    assert!(max >= 1350.0 - 1e-9, "the top code inside is used: {max}");
}

#[test]
fn a_limit_between_two_codes_is_never_exceeded() {
    let _g = serial_guard();
    let d = scratch("cal-12bit");
    // 12 bits over ±10 V at 200 V/V: 0.977 V steps; [limits] max 1000.2 V used to round to
    // 1000.49 V.
    let p = serial_config(
        &d,
        "limit.toml",
        "gain_v_per_v = [200.0, 200.0, 200.0]\noffset_v = [0.0, 0.0, 0.0]\ndac_bits = 12\n\
         dac_min_v = -10.0\ndac_max_v = 10.0\n",
        "min_v = -500.0\nmax_v = 1000.2\n",
    );
    let (volts, code) = far_end_volts(&p, 4.0, "cal-12bit-run");
    assert_eq!(code, Some(0));
    let max = volts.iter().flatten().copied().fold(f64::MIN, f64::max);
    assert!(max <= 1000.2, "far end applied {max} V");
    assert!(max > 1000.2 - 200.0 * 20.0 / 4096.0, "{max}");
}

#[test]
fn the_log_is_refused_before_the_backend_is_opened() {
    let d = scratch("log-first");
    let p = serial_config(
        &d,
        "hw.toml",
        "gain_v_per_v = [200.0, 200.0, 200.0]\noffset_v = [0.0, 0.0, 0.0]\ndac_bits = 16\n\
         dac_min_v = -10.0\ndac_max_v = 10.0\n",
        "",
    );
    // A pseudo-terminal of our own: nothing may arrive on it.
    let pty = nix::pty::openpty(None, None).unwrap();
    let name = nix::unistd::ttyname(&pty.slave).unwrap();
    let out = run_out(&[
        "run",
        p.to_str().unwrap(),
        "--port",
        name.to_str().unwrap(),
        "--arm",
        "--no-realtime",
        "--log",
        "/proc/x.mcap",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("cannot create log file /proc/x.mcap"));
    let mut master = std::fs::File::from(pty.master);
    nix::fcntl::fcntl(
        &master,
        nix::fcntl::FcntlArg::F_SETFL(nix::fcntl::OFlag::O_NONBLOCK),
    )
    .unwrap();
    let mut buf = [0u8; 64];
    let n = master.read(&mut buf).unwrap_or(0);
    assert_eq!(n, 0, "the controller talked to the device: {:?}", &buf[..n]);
}

#[test]
fn the_log_may_not_be_a_config_file() {
    let d = scratch("log-config");
    let p = config_with(&d, "run.toml", "");
    let before = std::fs::read(&p).unwrap();
    for target in [p.clone(), repo("config/paper.toml")] {
        let out = run_out(&[
            "run",
            p.to_str().unwrap(),
            "--virtual-time",
            "--log",
            target.to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(stderr(&out).contains("refusing to overwrite it"));
    }
    assert_eq!(std::fs::read(&p).unwrap(), before);
    assert!(
        std::fs::read_to_string(repo("config/paper.toml"))
            .unwrap()
            .contains("[shell]")
    );
}

#[test]
fn two_runs_on_one_log_the_second_is_refused() {
    let _g = serial_guard();
    let d = scratch("log-lock");
    let log = d.join("run.mcap");
    let mut first = precess()
        .args(["run", "config/sim.toml", "--no-realtime", "--duration", "3"])
        .arg("--log")
        .arg(&log)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let second = run_out(&[
        "run",
        "config/sim.toml",
        "--virtual-time",
        "--log",
        log.to_str().unwrap(),
    ]);
    assert_eq!(second.status.code(), Some(2), "{}", stderr(&second));
    assert!(stderr(&second).contains("is being written by another run"));
    assert!(wait_or_fail(&mut first, Duration::from_secs(30)).success());
    let s = precess::log::summarize(&log).unwrap();
    assert!(!s.truncated, "the first run's file is intact");
    assert_eq!(s.last_out_v, Some([0.0; 3]));
}

#[test]
fn no_log_writes_no_file() {
    let d = scratch("nolog");
    let out = precess()
        .args([
            "run",
            "config/sim.toml",
            "--virtual-time",
            "--no-log",
            "--duration",
            "1",
        ])
        .env("TMPDIR", &d)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
}

/// A real-time sim run of `seconds`, signalled with each of `signals` (delays in s).
fn signalled_run(name: &str, seconds: f64, signals: &[(f64, i32)]) -> (Option<i32>, PathBuf, f64) {
    let d = scratch(name);
    let log = d.join("run.mcap");
    let mut child = precess()
        .args(["run", "config/sim.toml", "--no-realtime", "--duration"])
        .arg(seconds.to_string())
        .arg("--log")
        .arg(&log)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    for (at, sig) in signals {
        let wait = Duration::from_secs_f64(*at).saturating_sub(t0.elapsed());
        std::thread::sleep(wait);
        // SAFETY: signalling our own child.
        unsafe { libc::kill(child.id() as i32, *sig) };
    }
    let status = wait_or_fail(&mut child, Duration::from_secs_f64(seconds + 30.0));
    (status.code(), log, t0.elapsed().as_secs_f64())
}

#[test]
fn sighup_and_sigquit_ramp_down_and_finish_the_log() {
    let _g = serial_guard();
    for (sig, name) in [(libc::SIGHUP, "hup"), (libc::SIGQUIT, "quit")] {
        let (code, log, wall) = signalled_run(name, 20.0, &[(3.0, sig)]);
        assert_eq!(code, Some(0), "{name}");
        assert!(wall < 10.0, "{name}: stopped after {wall} s");
        let s = precess::log::summarize(&log).unwrap();
        assert!(!s.truncated, "{name}: log finished");
        assert_eq!(s.last_out_v, Some([0.0; 3]), "{name}");
        assert_eq!(s.events.get("ramp_out_start"), Some(&1), "{name}");
        // A soft stop, not a step: the ramp out lasts ramp_out_s = 2 s of run time.
        let cmds = &read_mcap(&log)["/actuation/command"];
        let start = cmds
            .iter()
            .position(|c| c["envelope"].as_f64().unwrap() < 1.0 && c["t_s"].as_f64().unwrap() > 2.5)
            .unwrap();
        let end_t = cmds.last().unwrap()["t_s"].as_f64().unwrap();
        let ramp_s = end_t - cmds[start]["t_s"].as_f64().unwrap();
        assert!(ramp_s > 1.9, "{name}: ramp out {ramp_s} s");
    }
}

#[test]
fn a_second_sighup_means_0_v_at_once() {
    let _g = serial_guard();
    let (code, log, _) = signalled_run("hup2", 20.0, &[(3.0, libc::SIGHUP), (3.3, libc::SIGHUP)]);
    assert_eq!(code, Some(0));
    let s = precess::log::summarize(&log).unwrap();
    assert_eq!(s.last_out_v, Some([0.0; 3]));
    let t_last = s.last_command_t_s.unwrap();
    assert!(
        t_last < 4.5,
        "0 V at once, not after the 2 s ramp: {t_last}"
    );
}

#[test]
fn sigusr_and_sigtstp_are_ignored() {
    let _g = serial_guard();
    let (code, log, wall) = signalled_run(
        "usr",
        3.0,
        &[
            (1.0, libc::SIGUSR1),
            (1.2, libc::SIGUSR2),
            (1.4, libc::SIGTSTP),
            (1.6, libc::SIGTTOU),
        ],
    );
    assert_eq!(code, Some(0));
    assert!(wall < 20.0);
    let s = precess::log::summarize(&log).unwrap();
    assert!(!s.truncated);
    assert!(
        s.events.contains_key("ramp_out_start"),
        "the --duration stop ran"
    );
    assert!(s.duration_s > 2.9, "ran to its end: {} s", s.duration_s);
}

#[test]
fn a_hung_tick_cannot_make_sigterm_useless() {
    let _g = serial_guard();
    let d = scratch("hang");
    let log = d.join("run.mcap");
    let mut child = precess()
        .args(["run", "config/sim.toml", "--no-realtime", "--log"])
        .arg(&log)
        .env("PRECESS_TEST_HANG_AT_TICK", "500")
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2500));
    let t0 = Instant::now();
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = wait_or_fail(&mut child, Duration::from_secs(15));
    assert_eq!(status.code(), Some(1));
    assert!(t0.elapsed() < Duration::from_secs(6), "{:?}", t0.elapsed());
    let s = precess::log::summarize(&log).unwrap();
    assert!(!s.truncated, "the log was finished by the watchdog");
    assert!(
        s.faults.iter().any(|f| f.detail == "reason=tick_hung"),
        "{:?}",
        s.faults
    );
}

/// A 2 MB tmpfs mounted at `dir` (needs root, as on CI); `None` where mounting is refused.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Option<Self> {
        std::fs::create_dir_all(dir).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .status()
            .is_ok_and(|s| s.success());
        ok.then(|| Self(dir.to_owned()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

fn tmpfs_or_explain(dir: &Path) -> Tmpfs {
    Tmpfs::mount(dir, "2m").unwrap_or_else(|| {
        panic!(
            "cannot mount a tmpfs at {} (needs root, as CI has): this test checks a full disk \
             and cannot run without one",
            dir.display()
        )
    })
}

#[test]
fn a_full_disk_stops_the_run_and_the_file_says_what_was_lost() {
    let d = scratch("diskfull");
    let fs = tmpfs_or_explain(&d.join("fs"));
    let log = fs.0.join("run.mcap");
    let out = run_out(&[
        "run",
        "config/sim.toml",
        "--virtual-time",
        "--log",
        log.to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no space left"), "{err}");
    assert!(err.contains("STOPPED (the log failed)"), "{err}");
    let s = precess::log::summarize(&log).unwrap();
    assert!(!s.truncated, "finished inside the released reserve");
    let lf = s.log_failure.as_ref().expect("a log failure event");
    assert_eq!(lf.detail, "reason=log_disk_full");
    assert!(s.records_lost > 0);
    assert!(s.duration_s < 60.0, "stopped early");
    drop(fs);
}

#[test]
fn a_full_disk_brings_the_far_end_to_0_v_long_before_the_scheduled_end() {
    let _g = serial_guard();
    let d = scratch("diskfull-hil");
    let fs = tmpfs_or_explain(&d.join("fs"));
    let cfg = serial_config(
        &d,
        "hil.toml",
        "gain_v_per_v = [200.0, 200.0, 200.0]\noffset_v = [0.0, 0.0, 0.0]\ndac_bits = 16\n\
         dac_min_v = -10.0\ndac_max_v = 10.0\n",
        "",
    );
    let sim_log = d.join("sim.mcap");
    let sim = HilSim::start("serial", cfg.to_str().unwrap(), Some(&sim_log));
    let t0 = Instant::now();
    let ctl_log = fs.0.join("ctl.mcap");
    let out = controller(cfg.to_str().unwrap(), &sim.port, 40.0, &ctl_log)
        .stdout(Stdio::null())
        .output()
        .unwrap();
    let wall = t0.elapsed().as_secs_f64();
    sim.stop();
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(wall < 30.0, "the run went on for {wall} s");
    let s = precess::log::summarize(&ctl_log).unwrap();
    let failed_at = s.log_failure.as_ref().expect("log failure").t_s;
    // The far end: at 0 V within the ramp out (0.3 s) and a margin after the failure. Its
    // clock starts before the controller's, so compare how long it held a voltage.
    let frames = &read_mcap(&sim_log)["/dac/write"];
    let t = |m: &serde_json::Value| m["t_s"].as_f64().unwrap();
    let live = |m: &serde_json::Value| {
        m["volts"]
            .as_array()
            .unwrap()
            .iter()
            .any(|x| x.as_f64().unwrap().abs() >= 1.0)
    };
    let last = frames.last().unwrap();
    assert!(!live(last), "the far end ended at {last}");
    let first_live = frames
        .iter()
        .position(live)
        .expect("the far end was driven");
    let last_live = frames.iter().rposition(live).unwrap();
    let held_s = t(&frames[last_live]) - t(&frames[first_live]);
    assert!(
        held_s < failed_at + 3.0,
        "the far end held a voltage for {held_s} s; the log failed at {failed_at} s"
    );
    drop(fs);
}

#[test]
fn a_file_size_limit_fails_the_log_not_the_process() {
    let d = scratch("fsize");
    let log = d.join("run.mcap");
    let out = precess()
        .args(["run", "config/sim.toml", "--virtual-time", "--log"])
        .arg(&log)
        .pre_exec_fsize(600 * 1024)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let s = precess::log::summarize(&log).unwrap();
    assert!(
        s.ticks > 100,
        "readable up to the failure: {} ticks",
        s.ticks
    );
}

trait FsizeLimit {
    fn pre_exec_fsize(&mut self, bytes: u64) -> &mut Self;
}

impl FsizeLimit for Command {
    fn pre_exec_fsize(&mut self, bytes: u64) -> &mut Self {
        // SAFETY: setrlimit is async-signal-safe.
        unsafe {
            self.pre_exec(move || {
                let lim = libc::rlimit {
                    rlim_cur: bytes,
                    rlim_max: bytes,
                };
                if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            })
        }
    }
}
