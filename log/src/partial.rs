//! A file written whole or not at all at its name: it is written as `NAME.partial-PID`
//! beside its target (`NAME.partial-PID-N` when that is taken) and renamed to `NAME` once
//! it is whole, so that a run that fails, or another run writing the same name at the
//! same time, never leaves a half or mixed file there (four concurrent sims on one path
//! used to leave one log and three lost, exit 0). Rename within one directory is atomic:
//! a reader finds the earlier file or the new one, whole.
//!
//! A `.partial-PID` file left behind is a log whose writer was killed before it finished
//! (or stopped at an error, which names the file): `draisine review` reads it as a log cut
//! short, and [`crate::LogReader::open`] names it when the log itself is missing.
//!
//! A target that exists and is not a regular file (a device such as `/dev/null`, a pipe)
//! is written in place: there is nothing to rename over.

use std::fs::{File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};

/// Where a file is written until it is whole, and the name it then takes.
#[derive(Debug, Clone)]
pub struct Partial {
    /// The file being written.
    pub temp: PathBuf,
    /// The name it takes once whole.
    pub target: PathBuf,
}

/// The partial-file prefix of `target`'s name: `NAME.partial-`.
fn prefix(target: &Path) -> Option<String> {
    Some(format!(
        "{}.partial-",
        target.file_name()?.to_string_lossy()
    ))
}

/// Open `target` for writing: a new `.partial-PID` file beside it ([`Partial`]), or the
/// target itself when it exists and is not a regular file (then no [`Partial`]). Nothing
/// is done to a file already at `target`.
pub fn create(target: &Path) -> io::Result<(File, Option<Partial>)> {
    if let Ok(meta) = std::fs::metadata(target)
        && !meta.is_file()
    {
        let file = OpenOptions::new().write(true).open(target)?;
        return Ok((file, None));
    }
    // A symbolic link to a regular file: the file it points to is replaced, the link kept.
    let target = match std::fs::symlink_metadata(target) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(target)?,
        _ => target.to_path_buf(),
    };
    let prefix = prefix(&target)
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "not a file name"))?;
    let pid = std::process::id();
    for n in 0u32.. {
        let name = if n == 0 {
            format!("{prefix}{pid}")
        } else {
            format!("{prefix}{pid}-{n}")
        };
        let temp = target.with_file_name(name);
        match OpenOptions::new().write(true).create_new(true).open(&temp) {
            Ok(file) => return Ok((file, Some(Partial { temp, target }))),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists && n < 1000 => continue,
            Err(e) => return Err(e),
        }
    }
    unreachable!("the loop returns")
}

impl Partial {
    /// Rename the whole file to its target, replacing what is there. Returns the name the
    /// replaced file still has (a second link, `.NAME.replaced-PID`), for the caller to
    /// delete when it is off the run's path: freeing an 80 MB log's blocks takes a quarter
    /// of a 150 s dry run's time (`docs/measurements.md`), which the rename would
    /// otherwise make the run wait for.
    pub fn commit(&self) -> io::Result<Option<PathBuf>> {
        let aside = self.target.file_name().map(|name| {
            self.target.with_file_name(format!(
                ".{}.replaced-{}",
                name.to_string_lossy(),
                std::process::id()
            ))
        });
        let aside = aside.filter(|aside| {
            std::fs::symlink_metadata(&self.target).is_ok_and(|m| m.is_file()) && {
                let _ = std::fs::remove_file(aside);
                std::fs::hard_link(&self.target, aside).is_ok()
            }
        });
        match std::fs::rename(&self.temp, &self.target) {
            Ok(()) => Ok(aside),
            Err(e) => {
                if let Some(aside) = aside {
                    let _ = std::fs::remove_file(aside);
                }
                Err(e)
            }
        }
    }

    /// Delete the file (nothing worth keeping was written).
    pub fn discard(&self) {
        let _ = std::fs::remove_file(&self.temp);
    }
}

/// The partial files beside `target` (`NAME.partial-*`), sorted.
pub fn partials_of(target: &Path) -> Vec<PathBuf> {
    let Some(prefix) = prefix(target) else {
        return Vec::new();
    };
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| target.with_file_name(e.file_name()))
        .collect();
    found.sort();
    found
}
