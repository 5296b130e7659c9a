//! The file under the MCAP writer: locked against a second run on the same log, and backed
//! by a reserve of disk space released when the disk fills, so that the writer can still
//! record the failure and finish the file.
//!
//! The reserve is an anonymous file (created and unlinked at once, so nothing is left behind
//! even if the process is killed) on the same file system, with its blocks allocated. A write
//! that fails with `ENOSPC`/`EDQUOT` closes it — the kernel frees its blocks at once — and is
//! retried; the sink then reports [`disk_full`](LogFile::disk_full) and the writer stops
//! taking records, writes a fault event and finishes the file inside the freed space.

use std::fs::{File, OpenOptions};
use std::io::{self, Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use super::error::LogError;

/// Sizes tried for the reserve, largest first: enough for the open chunk (≤ 1 MiB
/// uncompressed, much less compressed), the failure events and the summary section.
pub const RESERVE_BYTES: [u64; 3] = [1024 * 1024, 512 * 1024, 128 * 1024];

/// The log file, its lock (held while this value lives) and its disk-space reserve.
#[derive(Debug)]
pub(crate) struct LogFile {
    file: File,
    reserve: Option<File>,
    disk_full: Arc<AtomicBool>,
}

fn is_disk_full(e: &io::Error) -> bool {
    matches!(e.raw_os_error(), Some(libc::ENOSPC) | Some(libc::EDQUOT))
}

impl LogFile {
    /// Creates (or opens) `path` without truncating, takes an exclusive lock (refused if
    /// another process holds one: another run writing this log), checks it is a regular
    /// file, truncates it and sets up the reserve. The parent directories are created.
    pub(crate) fn create(path: &Path) -> Result<Self, LogError> {
        let create_err = |source| LogError::Create {
            path: path.to_owned(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(create_err)?;
        }
        let file = {
            use std::os::unix::fs::OpenOptionsExt as _;
            // O_NONBLOCK: a FIFO without a reader fails (ENXIO) instead of blocking.
            OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(false)
                .custom_flags(libc::O_NONBLOCK)
                .open(path)
                .map_err(create_err)?
        };
        if !file.metadata().map_err(create_err)?.is_file() {
            return Err(create_err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "not a regular file",
            )));
        }
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(LogError::Locked {
                    path: path.to_owned(),
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(create_err(e)),
        }
        file.set_len(0).map_err(create_err)?;
        let reserve = path
            .parent()
            .map(|d| {
                if d.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    d
                }
            })
            .and_then(make_reserve);
        Ok(Self {
            file,
            reserve,
            disk_full: Arc::new(AtomicBool::new(false)),
        })
    }

    /// Set once the disk was found full (the reserve has been released).
    pub(crate) fn disk_full_flag(&self) -> Arc<AtomicBool> {
        self.disk_full.clone()
    }

    /// Whether a reserve is held (none could be allocated on a nearly full file system).
    pub(crate) fn has_reserve(&self) -> bool {
        self.reserve.is_some()
    }

    /// The file, for `sync_all` and `metadata` at the end.
    pub(crate) fn file(&self) -> &File {
        &self.file
    }

    fn release_reserve(&mut self) -> bool {
        match self.reserve.take() {
            Some(r) => {
                drop(r);
                self.disk_full.store(true, Ordering::Release);
                true
            }
            None => {
                self.disk_full.store(true, Ordering::Release);
                false
            }
        }
    }
}

/// An anonymous file of `RESERVE_BYTES` allocated blocks in `dir` (`O_TMPFILE`, or created
/// and unlinked), or `None` if none fits.
fn make_reserve(dir: &Path) -> Option<File> {
    use std::os::fd::AsRawFd as _;
    use std::os::unix::fs::OpenOptionsExt as _;
    let anon = OpenOptions::new()
        .write(true)
        .custom_flags(libc::O_TMPFILE)
        .open(dir)
        .ok()
        .or_else(|| {
            let p = dir.join(format!(".precess-reserve-{}", std::process::id()));
            let f = OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&p)
                .ok()?;
            std::fs::remove_file(&p).ok()?;
            Some(f)
        })?;
    let allocated = RESERVE_BYTES.iter().any(|&bytes| {
        libc::off_t::try_from(bytes).is_ok_and(|len| {
            // SAFETY: a valid open descriptor; posix_fallocate touches no memory of ours.
            unsafe { libc::posix_fallocate(anon.as_raw_fd(), 0, len) == 0 }
        })
    });
    allocated.then_some(anon)
}

impl Write for LogFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self.file.write(buf) {
            Err(e) if is_disk_full(&e) => {
                if self.release_reserve() {
                    self.file.write(buf)
                } else {
                    Err(e)
                }
            }
            r => r,
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

impl Seek for LogFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.file.seek(pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("precess-sink-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_second_open_of_the_same_log_is_refused() {
        let d = scratch("lock");
        let p = d.join("run.mcap");
        let first = LogFile::create(&p).unwrap();
        assert!(matches!(LogFile::create(&p), Err(LogError::Locked { .. })));
        drop(first);
        assert!(LogFile::create(&p).is_ok(), "the lock goes with the file");
    }

    #[test]
    fn no_file_is_left_beside_the_log() {
        let d = scratch("reserve");
        let p = d.join("run.mcap");
        let f = LogFile::create(&p).unwrap();
        assert!(f.has_reserve());
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, [std::ffi::OsString::from("run.mcap")]);
    }

    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let d = scratch("fifo");
        let p = d.join("fifo.mcap");
        nix::unistd::mkfifo(&p, nix::sys::stat::Mode::from_bits_truncate(0o600)).unwrap();
        assert!(matches!(LogFile::create(&p), Err(LogError::Create { .. })));
    }

    #[test]
    fn the_existing_content_is_kept_when_the_lock_is_refused() {
        let d = scratch("keep");
        let p = d.join("run.mcap");
        let mut first = LogFile::create(&p).unwrap();
        first.write_all(b"precious").unwrap();
        assert!(LogFile::create(&p).is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"precious");
    }
}
