//! Shared helpers of the integration tests, loaded the same way by every test file that
//! needs them (`mod common;`):
//!
//! - this module: scratch directories, repository paths;
//! - [`process`]: the `precess` binary, waiting for a child with a timeout;
//! - [`logs`]: reading a run's MCAP through `precess::log::read`;
//! - [`mock`]: a backend that records every write;
//! - [`hil`]: the `hil-sim` binary and a running `hil-sim --pty`;
//! - [`far_end`]: safety checked from what hil-sim applied (window, steps);
//! - [`scenario`]: one fault scenario over a pseudo-terminal and the checks that always hold;
//! - [`log_fixtures`]: deterministic records of every topic;
//! - [`uc_reference`]: the model's equations written out independently.
#![allow(dead_code)]

pub mod far_end;
pub mod hil;
pub mod log_fixtures;
pub mod logs;
pub mod mock;
pub mod process;
pub mod scenario;
pub mod uc_reference;

use std::path::{Path, PathBuf};

/// A fresh, empty scratch directory for one test, under the target directory:
/// `<target tmp>/<test file>/<name>-<pid>`.
pub fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(env!("CARGO_CRATE_NAME"))
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A path in the repository (`config/sim.toml`), absolute.
pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}
