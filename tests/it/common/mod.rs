//! Shared helpers of the integration tests (compiled once, in the one test binary; every
//! test module reaches them as `crate::common`):
//!
//! - this module: scratch directories, repository paths, the machine-wide test lock;
//! - [`alloc`]: the binary's counting global allocator;
//! - [`process`]: the `precess` binary, waiting for a child with a timeout;
//! - [`logs`]: reading a run's MCAP through `precess::log::read`;
//! - [`mock`]: a backend that records every write;
//! - [`hil`]: the `hil-sim` binary and a running `hil-sim --pty`;
//! - [`far_end`]: safety checked from what hil-sim applied (window, steps);
//! - [`scenario`]: one fault scenario over a pseudo-terminal and the checks that always hold;
//! - [`log_fixtures`]: deterministic records of every topic;
//! - [`uc_reference`]: the model's equations written out independently.
#![allow(dead_code)]

pub mod alloc;
pub mod far_end;
pub mod hil;
pub mod log_fixtures;
pub mod logs;
pub mod mock;
pub mod process;
pub mod scenario;
pub mod uc_reference;

use std::path::{Path, PathBuf};
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};

/// A fresh, empty scratch directory for one test, under the target directory:
/// `<target tmp>/<test file>/<name>-<pid>` (the test file is the caller's).
#[track_caller]
pub fn scratch(name: &str) -> PathBuf {
    let file = Path::new(std::panic::Location::caller().file())
        .file_stem()
        .map_or_else(|| "it".into(), |s| s.to_string_lossy().into_owned());
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(file)
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A path in the repository (`config/sim.toml`), absolute.
pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Every `.rs` file below `dir`, in no particular order (for the tests that read the source).
pub fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut dirs = vec![dir.to_owned()];
    while let Some(d) = dirs.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                files.push(path);
            }
        }
    }
    files
}

static MACHINE: RwLock<()> = RwLock::new(());

/// The machine to this test alone: for tests that run in real time (a control loop at
/// 1 kHz, `hil-sim` over a pseudo-terminal, lateness measured): no other test holding
/// [`exclusive`] or [`shared`] runs meanwhile. The tests of the one binary run two at a time
/// on this 2-core machine; a real-time loop next to a CPU-bound property test would measure
/// the neighbour, not itself.
pub fn exclusive() -> RwLockWriteGuard<'static, ()> {
    MACHINE.write().unwrap_or_else(|e| e.into_inner())
}

/// For CPU-bound tests that may share the machine with each other, but never with an
/// [`exclusive`] one (long property tests, dense scans, virtual-time runs of many seconds).
pub fn shared() -> RwLockReadGuard<'static, ()> {
    MACHINE.read().unwrap_or_else(|e| e.into_inner())
}
