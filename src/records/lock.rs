//! One process per run directory: an advisory lock on `DIR/.qsweep.lock`
//! (`flock`, through `std::fs::File::try_lock`), which the operating
//! system releases when the process ends, however it ends (kill -9
//! included). The file holds the holder's process id, so that a refused
//! run can name it.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::RecordError;

/// The lock file's name inside a run directory.
pub const LOCK_FILE: &str = ".qsweep.lock";

/// Holds a run directory for the lifetime of the value. Dropping it
/// removes the lock file (while still holding the lock) and releases it.
#[derive(Debug)]
pub struct RunDirLock {
    file: File,
    path: PathBuf,
}

impl RunDirLock {
    /// Takes the lock of `dir` (which must exist) without waiting.
    ///
    /// Refused with [`RecordError::Busy`] when another process holds it. A
    /// lock file removed by its previous holder between our open and our
    /// lock is detected (the path no longer names the locked file) and the
    /// lock is taken again on the new file.
    pub fn acquire(dir: &Path) -> Result<Self, RecordError> {
        let path = dir.join(LOCK_FILE);
        let io = |source| RecordError::Io {
            path: path.display().to_string(),
            source,
        };
        for _ in 0..16 {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    let mut holder = String::new();
                    let _ = file.read_to_string(&mut holder);
                    let holder = holder.trim();
                    let who = if holder.is_empty() {
                        "another qsweep process".to_string()
                    } else {
                        format!("qsweep process {holder}")
                    };
                    return Err(RecordError::Busy(format!(
                        "{} is in use by {who} (lock {}): wait for it to finish or stop it",
                        dir.display(),
                        path.display()
                    )));
                }
                Err(TryLockError::Error(e)) => return Err(io(e)),
            }
            if !same_file(&file, &path) {
                continue; // its holder removed it before we locked it
            }
            file.set_len(0).map_err(io)?;
            file.seek(SeekFrom::Start(0)).map_err(io)?;
            writeln!(file, "{}", std::process::id()).map_err(io)?;
            file.flush().map_err(io)?;
            return Ok(Self { file, path });
        }
        Err(RecordError::Busy(format!(
            "{}: its lock file keeps changing: another process is using the directory",
            dir.display()
        )))
    }
}

#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &File, path: &Path) -> bool {
    path.exists()
}

impl Drop for RunDirLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_the_same_directory_is_refused_until_the_first_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let first = RunDirLock::acquire(dir.path()).unwrap();
        let second = RunDirLock::acquire(dir.path());
        match second {
            Err(RecordError::Busy(m)) => {
                assert!(m.contains(&std::process::id().to_string()), "{m}");
                assert!(m.contains(&dir.path().display().to_string()), "{m}");
            }
            other => panic!("expected Busy, got {other:?}"),
        }
        drop(first);
        assert!(!dir.path().join(LOCK_FILE).exists());
        let third = RunDirLock::acquire(dir.path()).unwrap();
        drop(third);
    }
}
