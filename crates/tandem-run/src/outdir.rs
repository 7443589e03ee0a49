//! Output directories written atomically.
//!
//! [`OutputDir::begin`] takes an exclusive lock on the target's parent directory and creates a
//! fresh staging directory beside the target (`.NAME.staging-PID`); everything is written
//! there, and [`OutputDir::commit`] swaps it into place with one `renameat2(RENAME_EXCHANGE)`
//! (Linux), so at every instant the target holds either the complete old run or the complete
//! new one. Where the exchange is not supported, the old directory is first renamed aside
//! (`.NAME.old-PID`), leaving a moment with no target but never a mixed one.
//!
//! A staging directory left by an interrupted run is removed by the next run into the same
//! target (under the lock). An existing target is only replaced when it is empty or carries
//! the marker file [`MARKER`] that every committed run writes, so `--out ~` cannot delete a
//! home directory.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

use thiserror::Error;

/// Name of the marker file in every directory this module commits.
pub const MARKER: &str = ".tandem-output";

/// Why an output directory could not be prepared or committed.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The target exists and is not a directory.
    #[error("{} exists and is not a directory", path.display())]
    NotADirectory {
        /// The target.
        path: PathBuf,
    },
    /// The target is a non-empty directory that no tandem run wrote.
    #[error(
        "{} is a non-empty directory that tandem did not write (no {MARKER} file): refusing to \
         replace it; choose a new or empty directory",
        path.display()
    )]
    Foreign {
        /// The target.
        path: PathBuf,
    },
    /// A file-system operation failed.
    #[error("{what} {}: {source}", path.display())]
    Io {
        /// What was being done.
        what: &'static str,
        /// On which path.
        path: PathBuf,
        /// The system's error.
        source: io::Error,
    },
}

fn io_err<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(io::Error) -> OutputError + 'a {
    move |source| OutputError::Io {
        what,
        path: path.to_path_buf(),
        source,
    }
}

/// A staging directory that becomes the target on [`OutputDir::commit`], and is removed if
/// dropped uncommitted.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    staging: PathBuf,
    /// Held for the life of the run: the lock on the parent directory.
    _lock: File,
    committed: bool,
}

impl OutputDir {
    /// Lock the target's parent, check that the target may be replaced, clear stale staging
    /// directories of earlier interrupted runs, and create a fresh staging directory. Blocks
    /// while another run into the same parent directory holds the lock.
    pub fn begin(target: &Path) -> Result<Self, OutputError> {
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .filter(|n| n != "." && n != "..")
            .ok_or_else(|| OutputError::Io {
                what: "the output must name a directory, not",
                path: target.to_path_buf(),
                source: io::Error::from(io::ErrorKind::InvalidInput),
            })?;
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(io_err("cannot create directory", &parent))?;
        let lock = File::open(&parent).map_err(io_err("cannot open directory", &parent))?;
        lock.lock()
            .map_err(io_err("cannot lock directory", &parent))?;
        check_replaceable(target)?;
        let prefix = format!(".{name}.staging-");
        if let Ok(entries) = std::fs::read_dir(&parent) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    // Left by an interrupted run; we hold the lock, so no live run owns it.
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        let staging = parent.join(format!("{prefix}{}", std::process::id()));
        std::fs::create_dir(&staging).map_err(io_err("cannot create directory", &staging))?;
        Ok(Self {
            target: target.to_path_buf(),
            staging,
            _lock: lock,
            committed: false,
        })
    }

    /// Where to write the run's files.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The directory the files will be in after [`OutputDir::commit`].
    #[must_use]
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Put the staged files in place of the target, atomically where the system allows.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        let marker = self.staging.join(MARKER);
        std::fs::write(
            &marker,
            format!("written by tandem {}\n", env!("CARGO_PKG_VERSION")),
        )
        .map_err(io_err("cannot write", &marker))?;
        check_replaceable(&self.target)?;
        if self.target.exists() {
            if exchange(&self.staging, &self.target).is_ok() {
                // The staging path now holds the old run.
                let _ = std::fs::remove_dir_all(&self.staging);
            } else {
                let old = self.staging.with_file_name(
                    self.staging
                        .file_name()
                        .map(|n| n.to_string_lossy().replace(".staging-", ".old-"))
                        .unwrap_or_default(),
                );
                std::fs::rename(&self.target, &old)
                    .map_err(io_err("cannot move aside", &self.target))?;
                std::fs::rename(&self.staging, &self.target)
                    .map_err(io_err("cannot rename into place", &self.target))?;
                let _ = std::fs::remove_dir_all(&old);
            }
        } else {
            std::fs::rename(&self.staging, &self.target)
                .map_err(io_err("cannot rename into place", &self.target))?;
        }
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// The target is absent, or a directory that tandem wrote: it carries the marker, or holds
/// nothing but directories that carry it (`tandem-out/` after `tandem simulate` wrote
/// `tandem-out/formation/`), or is empty.
fn check_replaceable(target: &Path) -> Result<(), OutputError> {
    let Ok(meta) = std::fs::symlink_metadata(target) else {
        return Ok(());
    };
    if !meta.is_dir() {
        return Err(OutputError::NotADirectory {
            path: target.to_path_buf(),
        });
    }
    if target.join(MARKER).is_file() {
        return Ok(());
    }
    let ours = std::fs::read_dir(target)
        .map_err(io_err("cannot read directory", target))?
        .all(|e| e.is_ok_and(|e| e.path().is_dir() && e.path().join(MARKER).is_file()));
    if ours {
        Ok(())
    } else {
        Err(OutputError::Foreign {
            path: target.to_path_buf(),
        })
    }
}

#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> io::Result<()> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE).map_err(io::Error::from)
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> io::Result<()> {
    Err(io::Error::from(io::ErrorKind::Unsupported))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) {
        std::fs::write(dir.join(name), text).unwrap();
    }

    #[test]
    fn commit_replaces_the_whole_directory() {
        let tmp = tempfile::tempdir().unwrap();
        let target = tmp.path().join("out");
        let a = OutputDir::begin(&target).unwrap();
        write(a.path(), "one.txt", "first");
        write(a.path(), "only_in_first.txt", "x");
        a.commit().unwrap();
        let b = OutputDir::begin(&target).unwrap();
        // Until the commit the old run is complete and untouched.
        assert_eq!(
            std::fs::read_to_string(target.join("one.txt")).unwrap(),
            "first"
        );
        write(b.path(), "one.txt", "second");
        b.commit().unwrap();
        assert_eq!(
            std::fs::read_to_string(target.join("one.txt")).unwrap(),
            "second"
        );
        assert!(!target.join("only_in_first.txt").exists());
        let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(leftovers, vec![std::ffi::OsString::from("out")]);
    }

    #[test]
    fn regression_issue7_dropped_run_leaves_the_old_one() {
        let tmp = tempfile::tempdir().unwrap();
        let target = tmp.path().join("out");
        let a = OutputDir::begin(&target).unwrap();
        write(a.path(), "f.txt", "old");
        a.commit().unwrap();
        let b = OutputDir::begin(&target).unwrap();
        write(b.path(), "f.txt", "half");
        drop(b);
        assert_eq!(
            std::fs::read_to_string(target.join("f.txt")).unwrap(),
            "old"
        );
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
    }

    #[test]
    fn regression_issue7_foreign_directories_and_files_are_not_replaced() {
        let tmp = tempfile::tempdir().unwrap();
        let home = tmp.path().join("home");
        std::fs::create_dir(&home).unwrap();
        write(&home, "precious.txt", "keep");
        let e = OutputDir::begin(&home).unwrap_err();
        assert!(matches!(e, OutputError::Foreign { .. }), "{e}");
        assert!(home.join("precious.txt").exists());
        let file = tmp.path().join("report.html");
        std::fs::write(&file, "x").unwrap();
        let e = OutputDir::begin(&file).unwrap_err();
        assert!(matches!(e, OutputError::NotADirectory { .. }), "{e}");
        // An empty directory is fine.
        let empty = tmp.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        OutputDir::begin(&empty).unwrap().commit().unwrap();
        assert!(empty.join(MARKER).is_file());
    }

    #[test]
    fn stale_staging_of_an_interrupted_run_is_cleared() {
        let tmp = tempfile::tempdir().unwrap();
        let stale = tmp.path().join(".out.staging-999999");
        std::fs::create_dir(&stale).unwrap();
        OutputDir::begin(&tmp.path().join("out"))
            .unwrap()
            .commit()
            .unwrap();
        assert!(!stale.exists());
    }
}
