//! Temporary names and atomic replacement of output files.
//!
//! Every output file is written under a temporary name in the same directory as its
//! target (so the final `rename` never crosses a file system) and renamed onto the target
//! when complete. A reader therefore sees either the previous file or the whole new one,
//! never a half-written one. If the process dies before the rename, the temporary file
//! stays behind, named `<file name>.tmp-<pid>` (plots: `<file name>.tmp-<pid>.<ext>`,
//! because the image encoder picks the format from the extension).

use std::ffi::OsString;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The temporary name that `path` is written under before it is renamed into place:
/// `<file name>.tmp-<pid>` in the same directory.
///
/// Fails with [`io::ErrorKind::InvalidInput`] when `path` has no file name (`/`, `..`).
pub fn temp_path(path: &Path) -> io::Result<PathBuf> {
    with_suffix(path, &format!(".tmp-{}", std::process::id()))
}

/// The sidecar JSON file of an output file: `<file name>.json` in the same directory
/// (`out.csv` → `out.csv.json`).
///
/// Fails with [`io::ErrorKind::InvalidInput`] when `path` has no file name.
pub fn sidecar_path(path: &Path) -> io::Result<PathBuf> {
    with_suffix(path, ".json")
}

/// `path` with `suffix` appended to its file name.
pub(crate) fn with_suffix(path: &Path, suffix: &str) -> io::Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("output path `{}` has no file name", path.display()),
        )
    })?;
    let mut name: OsString = name.to_os_string();
    name.push(suffix);
    Ok(path.with_file_name(name))
}

/// Flushes `file` to the disk and renames `temp` onto `target`.
pub(crate) fn commit(file: File, temp: &Path, target: &Path) -> io::Result<()> {
    file.sync_all()?;
    drop(file);
    fs::rename(temp, target)
}

/// Writes `bytes` to `target` atomically: to [`temp_path`] first, then renamed.
/// On an error the temporary file is removed (best effort) and the target is untouched.
pub fn write_atomic(target: &Path, bytes: &[u8]) -> io::Result<()> {
    let temp = temp_path(target)?;
    let result = (|| {
        let mut file = File::create(&temp)?;
        file.write_all(bytes)?;
        commit(file, &temp, target)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&temp);
    }
    result
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // a failed unwrap is a failed test
mod tests {
    use super::*;

    #[test]
    fn names() {
        let p = Path::new("/tmp/run/out.csv");
        assert_eq!(
            temp_path(p).unwrap(),
            PathBuf::from(format!("/tmp/run/out.csv.tmp-{}", std::process::id()))
        );
        assert_eq!(
            sidecar_path(p).unwrap(),
            PathBuf::from("/tmp/run/out.csv.json")
        );
        assert_eq!(
            temp_path(Path::new("/")).unwrap_err().kind(),
            io::ErrorKind::InvalidInput
        );
    }

    #[test]
    fn write_atomic_replaces_and_leaves_no_temp() {
        let dir = crate::output::test_support::unique_dir("atomic");
        let target = dir.join("a.txt");
        write_atomic(&target, b"one").unwrap();
        write_atomic(&target, b"two").unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"two");
        assert!(!temp_path(&target).unwrap().exists());
        let err = write_atomic(&dir.join("missing").join("x.txt"), b"x").unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
        fs::remove_dir_all(dir).unwrap();
    }
}
