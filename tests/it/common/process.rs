//! Processes: the `precess` binary of the package under test, and waiting for a child with a
//! timeout.

use std::process::{Child, Command, ExitStatus, Output};
use std::time::{Duration, Instant};

/// `precess` (the binary under test), run from the repository root.
pub fn precess() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_precess"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Waits for `child` at most `timeout`; on timeout kills and reaps it and returns `None`.
pub fn wait_with_timeout(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let end = Instant::now() + timeout;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        if Instant::now() > end {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// [`wait_with_timeout`], failing the test on timeout.
pub fn wait_or_fail(child: &mut Child, timeout: Duration) -> ExitStatus {
    wait_with_timeout(child, timeout)
        .unwrap_or_else(|| panic!("process did not exit within {timeout:?}"))
}

/// Fails the test unless `out` is a success, showing its stderr.
pub fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "exit {}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}
