//! Writing output files so that a reader sees the old file or the new one,
//! never a partial one: the bytes go to a synced temporary file beside the
//! destination (`.NAME.tmp`), which a rename puts in place. One helper for
//! every writer (runs, merges, designs, pictures).

use std::io::Write;
use std::path::{Path, PathBuf};

use super::RecordError;

/// The temporary file beside `path` that its writer renames onto it:
/// `.NAME.tmp`.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp"))
}

/// Writes `bytes` to `.NAME.tmp` beside `path`, synced to disk; returns
/// the temporary file's path for [`std::fs::rename`] onto `path` (several
/// files can be written first and renamed together). On failure the
/// temporary file is removed and its path returned with the error.
pub fn write_temp(path: &Path, bytes: &[u8]) -> Result<PathBuf, (PathBuf, std::io::Error)> {
    let tmp = temp_path(path);
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    };
    match write() {
        Ok(()) => Ok(tmp),
        Err(e) => {
            // nothing partial stays behind
            let _ = std::fs::remove_file(&tmp);
            Err((tmp, e))
        }
    }
}

/// [`write_temp`] and the rename: `path` holds the old bytes or `bytes`.
/// The error names the file it concerns.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), (PathBuf, std::io::Error)> {
    let tmp = write_temp(path, bytes)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        (path.to_path_buf(), e)
    })
}

/// Creates `dir` and any missing parents, returning those it created
/// (innermost first); on failure removes them, so that a refused run leaves
/// no empty folder behind.
pub fn create_dir_clean(dir: &Path) -> Result<Vec<PathBuf>, RecordError> {
    let mut missing = Vec::new();
    let mut p = Some(dir);
    while let Some(d) = p {
        if d.as_os_str().is_empty() || d.exists() {
            break;
        }
        missing.push(d.to_path_buf());
        p = d.parent();
    }
    match std::fs::create_dir_all(dir) {
        Ok(()) => Ok(missing),
        Err(source) => {
            remove_created(&missing);
            Err(RecordError::Io {
                path: dir.display().to_string(),
                source,
            })
        }
    }
}

/// Removes the (empty) directories [`create_dir_clean`] created.
pub fn remove_created(created: &[PathBuf]) {
    for d in created {
        let _ = std::fs::remove_dir(d);
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_file_is_replaced_whole_and_no_temporary_stays() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.txt");
        std::fs::write(&p, "old").unwrap();
        super::atomic_write(&p, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        assert!(!d.path().join(".a.txt.tmp").exists());
        let (where_, _) = super::atomic_write(&d.path().join("no/such/dir/b"), b"x").unwrap_err();
        assert!(where_.ends_with(".b.tmp"));
        // a rename that fails (onto a directory that is not empty): the
        // destination is untouched and the temporary file removed
        let busy = d.path().join("c");
        std::fs::create_dir(&busy).unwrap();
        std::fs::write(busy.join("inside"), "x").unwrap();
        let (where_, _) = super::atomic_write(&busy, b"new").unwrap_err();
        assert_eq!(where_, busy);
        assert!(busy.join("inside").exists());
        assert!(!d.path().join(".c.tmp").exists());
    }
}
