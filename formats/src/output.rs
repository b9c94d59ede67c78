//! The one way our tools write a file: checked before any work, staged in an exclusive
//! temporary beside the destination, published by rename.
//!
//! A destination is refused when it is a symbolic link, exists and is not a regular file
//! (a device node, a directory, a pipe), or is one of the command's inputs; its directory
//! is created if missing and must take a new file. [`check_outputs`] says so before a bake or render starts,
//! and [`Staged::commit`] checks again just before the rename. Temporaries are created with
//! `O_EXCL` and an unpredictable name by `tempfile` (a planted file or symlink of the same
//! name cannot be followed or reused), named `.NAME.clothtmp-PID-RANDOM` so that those of a
//! killed run are recognised and removed by the next write into the same directory.

use std::ffi::OsString;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::quote::quote_path;

/// Marks our temporaries: `.NAME.clothtmp-PID-RANDOM`.
const MARK: &str = ".clothtmp-";

/// A temporary whose process is gone, or this old, is left over from a killed write.
const STALE_AFTER: std::time::Duration = std::time::Duration::from_secs(7 * 24 * 3600);

/// Why an output cannot be written. Every variant is the user's to fix (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The destination is a symbolic link: writing would replace or follow it.
    #[error(
        "{}: output is a symbolic link; give the file it points to, or another name",
        quote_path(path)
    )]
    Symlink { path: PathBuf },
    /// The destination exists and is not a regular file (a device, a directory, a pipe).
    #[error(
        "{}: output exists and is not a regular file; choose another output path",
        quote_path(path)
    )]
    NotRegular { path: PathBuf },
    /// The destination is one of the command's own inputs.
    #[error(
        "{}: output is also an input of this command ({}); choose another output path",
        quote_path(path),
        quote_path(input)
    )]
    IsInput { path: PathBuf, input: PathBuf },
    /// Two outputs of one command name the same file.
    #[error(
        "{}: the command would write this output twice; give each output its own path",
        quote_path(path)
    )]
    Twice { path: PathBuf },
    /// What should be the destination's directory is a file.
    #[error(
        "{}: the output's directory is not a directory; choose another output path",
        quote_path(path)
    )]
    NoDirectory { path: PathBuf },
    /// The destination has no file name (`/`, `..`).
    #[error("{}: output must name a file", quote_path(path))]
    NoFileName { path: PathBuf },
    /// Creating, writing or renaming the file failed (a read-only directory, a full disk).
    #[error("{}: cannot {action}: {source}", quote_path(path))]
    Io {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },
}

impl OutputError {
    fn io(path: &Path, action: &'static str, source: std::io::Error) -> OutputError {
        OutputError::Io {
            path: path.to_path_buf(),
            action,
            source,
        }
    }
}

/// The directory a destination lives in (`.` for a bare name).
fn dir_of(path: &Path) -> &Path {
    path.parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// Whether `a` and `b` name the same file: the same device and inode where both exist, else
/// the same canonical directory and file name.
fn same_file(a: &Path, b: &Path) -> bool {
    match (fs::metadata(a), fs::metadata(b)) {
        (Ok(x), Ok(y)) => same_inode(&x, &y),
        (Err(_), Err(_)) => {
            let canon = |p: &Path| {
                let dir = fs::canonicalize(dir_of(p)).ok()?;
                Some(dir.join(p.file_name()?))
            };
            canon(a).is_some_and(|x| Some(x) == canon(b))
        }
        _ => false,
    }
}

#[cfg(unix)]
fn same_inode(x: &fs::Metadata, y: &fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    x.dev() == y.dev() && x.ino() == y.ino()
}

#[cfg(not(unix))]
fn same_inode(_: &fs::Metadata, _: &fs::Metadata) -> bool {
    false
}

/// Refuses `path` as a destination if it is a symlink, exists and is not a regular file, or
/// is one of `inputs` (which need not exist yet: a table a render will bake is an input).
fn check_destination(path: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    if path.file_name().is_none() {
        return Err(OutputError::NoFileName {
            path: path.to_path_buf(),
        });
    }
    match fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => {
            return Err(OutputError::Symlink {
                path: path.to_path_buf(),
            });
        }
        Ok(m) if !m.is_file() => {
            return Err(OutputError::NotRegular {
                path: path.to_path_buf(),
            });
        }
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => {
            return Err(OutputError::NoDirectory {
                path: path.to_path_buf(),
            });
        }
        Err(e) => return Err(OutputError::io(path, "inspect", e)),
    }
    if let Some(input) = inputs.iter().find(|i| same_file(path, i)) {
        return Err(OutputError::IsInput {
            path: path.to_path_buf(),
            input: input.to_path_buf(),
        });
    }
    Ok(())
}

/// Checks every output of a command before its work starts: each destination as
/// [`Staged::create`] would (its directory, created if missing, takes a new file, which is
/// created and removed), none of them an input nor another output.
pub fn check_outputs(outputs: &[&Path], inputs: &[&Path]) -> Result<(), OutputError> {
    for (i, out) in outputs.iter().enumerate() {
        check_destination(out, inputs)?;
        if outputs[..i].iter().any(|o| same_file(o, out)) {
            return Err(OutputError::Twice {
                path: out.to_path_buf(),
            });
        }
        // Creating the temporary proves the directory exists and is writable; dropping it
        // removes it.
        drop(temporary(out)?);
    }
    Ok(())
}

/// An exclusive temporary beside `path`, after removing stale ones of earlier runs.
fn temporary(path: &Path) -> Result<tempfile::NamedTempFile, OutputError> {
    let dir = dir_of(path);
    match fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(OutputError::NoDirectory {
                path: path.to_path_buf(),
            });
        }
        Err(_) => {
            fs::create_dir_all(dir).map_err(|e| OutputError::io(path, "create its directory", e))?
        }
    }
    let name = path.file_name().ok_or_else(|| OutputError::NoFileName {
        path: path.to_path_buf(),
    })?;
    let mut prefix = OsString::from(".");
    prefix.push(name);
    prefix.push(format!("{MARK}{}-", std::process::id()));
    remove_stale(dir, name);
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).rand_bytes(8);
    // The mode a plain `File::create` would give (the umask applies), not tempfile's 0600.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(fs::Permissions::from_mode(0o666));
    }
    builder
        .tempfile_in(dir)
        .map_err(|e| OutputError::io(path, "create a file in its directory", e))
}

/// Removes our temporaries for `name` in `dir` whose writing process is gone (or that are
/// older than [`STALE_AFTER`] where processes cannot be looked up). Best effort: a
/// temporary that cannot be removed is left.
fn remove_stale(dir: &Path, name: &std::ffi::OsStr) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    let mut start = OsString::from(".");
    start.push(name);
    start.push(MARK);
    let start = start.to_string_lossy().into_owned();
    for entry in entries.flatten() {
        let file = entry.file_name();
        let file = file.to_string_lossy();
        let Some(rest) = file.strip_prefix(start.as_str()) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        let old = entry
            .metadata()
            .ok()
            .and_then(|m| m.modified().ok())
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > STALE_AFTER);
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_file && (old || !process_alive(pid)) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// Whether a process of this id runs (Linux: `/proc/PID`); elsewhere assumed so, leaving
/// age alone to decide.
fn process_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let proc = Path::new("/proc");
    if proc.join("self").exists() {
        proc.join(pid.to_string()).exists()
    } else {
        true
    }
}

/// One output being written: a temporary beside its destination that becomes the
/// destination on [`commit`](Staged::commit) and vanishes if dropped first.
#[derive(Debug)]
pub struct Staged {
    path: PathBuf,
    temp: tempfile::NamedTempFile,
}

impl Staged {
    /// Checks `path` (not a symlink, nor an existing non-regular file, nor one of `inputs`)
    /// and creates its temporary.
    pub fn create(path: &Path, inputs: &[&Path]) -> Result<Staged, OutputError> {
        check_destination(path, inputs)?;
        Ok(Staged {
            path: path.to_path_buf(),
            temp: temporary(path)?,
        })
    }

    /// The destination.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes through `fill` into the temporary (buffered), then flushes it.
    pub fn write_with(
        &mut self,
        fill: impl FnOnce(&mut BufWriter<&mut File>) -> std::io::Result<()>,
    ) -> Result<(), OutputError> {
        let mut w = BufWriter::new(self.temp.as_file_mut());
        let done = fill(&mut w).and_then(|()| w.flush());
        done.map_err(|e| OutputError::io(&self.path, "write", e))
    }

    /// Writes `bytes` into the temporary.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<(), OutputError> {
        self.temp
            .as_file_mut()
            .write_all(bytes)
            .map_err(|e| OutputError::io(&self.path, "write", e))
    }

    /// Syncs the temporary; after this only the rename is left.
    fn sync(&mut self) -> Result<(), OutputError> {
        self.temp
            .as_file_mut()
            .sync_all()
            .map_err(|e| OutputError::io(&self.path, "write", e))
    }

    /// Renames the synced temporary over the destination, checking the destination once
    /// more (something may have been planted there since it was staged).
    fn publish(self) -> Result<(), OutputError> {
        check_destination(&self.path, &[])?;
        let Staged { path, temp } = self;
        temp.persist(&path)
            .map_err(|e| OutputError::io(&path, "rename into place", e.error))?;
        // Make the rename itself durable where the platform allows syncing a directory.
        if let Ok(d) = File::open(dir_of(&path)) {
            let _ = d.sync_all();
        }
        Ok(())
    }

    /// Syncs and publishes: the destination now holds everything written, or (on error) is
    /// as it was and the temporary is gone.
    pub fn commit(mut self) -> Result<(), OutputError> {
        self.sync()?;
        self.publish()
    }
}

/// Publishes several staged outputs together: all are synced before any is renamed, so a
/// failed write (a full disk) publishes none. Only a rename failing between two renames, on
/// a directory that took the temporaries, could leave part of the set.
pub fn commit_all(staged: Vec<Staged>) -> Result<(), OutputError> {
    let mut staged = staged;
    for s in &mut staged {
        s.sync()?;
    }
    for s in &staged {
        check_destination(&s.path, &[])?;
    }
    staged.into_iter().try_for_each(Staged::publish)
}

/// Writes `bytes` to `path` atomically (see the module doc).
pub fn write_file(path: &Path, bytes: &[u8], inputs: &[&Path]) -> Result<(), OutputError> {
    let mut s = Staged::create(path, inputs)?;
    s.write_all(bytes)?;
    s.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_temporaries_of_dead_processes_are_removed_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        // No process has an id this high on Linux (pid_max is at most 2^22).
        let dead = dir.path().join(format!(".a.png{MARK}4000000000-xyz"));
        let live = dir
            .path()
            .join(format!(".a.png{MARK}{}-abc", std::process::id()));
        let other = dir.path().join(format!(".b.png{MARK}4000000000-xyz"));
        for p in [&dead, &live, &other] {
            fs::write(p, b"x").unwrap();
        }
        write_file(&dir.path().join("a.png"), b"png", &[]).unwrap();
        assert!(!dead.exists() || !Path::new("/proc/self").exists());
        assert!(live.exists());
        assert!(
            other.exists(),
            "another file's temporaries are not ours to judge"
        );
        assert_eq!(fs::read(dir.path().join("a.png")).unwrap(), b"png");
    }
}
