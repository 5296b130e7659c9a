//! Build script: records the git revision the binary is built from as
//! `PRECESS_GIT_REVISION` (read by the `run` metadata record). Tolerates no git and no
//! repository (a source tarball, a vendored crate): the variable is then empty.

use std::path::PathBuf;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8(out.stdout).ok()?.trim().to_owned();
    (!s.is_empty()).then_some(s)
}

/// Watches `path` if it exists (a missing path would rerun the script on every build).
fn watch(path: PathBuf) {
    if path.exists() {
        println!("cargo:rerun-if-changed={}", path.display());
    }
}

fn main() {
    // Without these lines cargo would rerun the script on any change in the package.
    println!("cargo:rerun-if-changed=build.rs");
    let revision = git(&["rev-parse", "HEAD"]).unwrap_or_default();
    // Rerun when HEAD moves: HEAD itself (checkout) and the branch it points to (commit).
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        watch(PathBuf::from(&dir).join("HEAD"));
    }
    if let Some(reference) = git(&["symbolic-ref", "-q", "HEAD"])
        && let Some(common) = git(&["rev-parse", "--git-common-dir"])
    {
        let common = PathBuf::from(common);
        watch(common.join(&reference));
        watch(common.join("packed-refs"));
    }
    println!("cargo:rustc-env=PRECESS_GIT_REVISION={revision}");
}
