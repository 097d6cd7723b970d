//! Advisory OS file locks that keep programs apart: a take's lock
//! (`<take>.mcap.lock`), held by its recorder for the whole take and by
//! `recover` while it rewrites it, and the session's manifest lock
//! (`.session.json.lock`), held for each read-modify-write of `session.json`.
//!
//! Both are `flock` locks (std's `File::lock`): the kernel drops them when
//! the process dies, SIGKILL included, so a dead recorder never leaves a take
//! that looks live. They conflict between two opens of the file in one
//! process too, so a recorder and `recover` in one program exclude each other
//! as two programs do.

use std::fs::{self, File, TryLockError};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::AcqError;
use crate::manifest::{MANIFEST_FILE, Manifest};

/// The lock file of a take's log: beside it, never renamed, so that it
/// stays put while `recover` renames the log itself.
pub fn take_lock_path(take_file: &Path) -> PathBuf {
    let mut name = take_file.as_os_str().to_owned();
    name.push(".lock");
    PathBuf::from(name)
}

/// A take's lock, held until dropped. Dropping it removes the lock file
/// first: a take left with a lock file is one whose holder died.
#[derive(Debug)]
pub struct TakeLock {
    path: PathBuf,
    // Closed after the file is removed (fields drop after `drop`), which is
    // what releases the lock.
    _file: File,
}

impl TakeLock {
    /// Takes the lock of `take_file` without waiting. `holder` (e.g.
    /// `recorder (pid 12)`) is written into the lock file, so that whoever is
    /// refused can say who holds it.
    pub fn try_acquire(take: &str, take_file: &Path, holder: &str) -> Result<TakeLock, AcqError> {
        let path = take_lock_path(take_file);
        let mut file = File::options()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| AcqError::io(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let holder = fs::read_to_string(&path)
                    .ok()
                    .map(|s| s.trim().to_string())
                    .filter(|s| !s.is_empty());
                return Err(AcqError::TakeLocked {
                    take: take.to_string(),
                    lock: path,
                    holder,
                });
            }
            // A file system without locks cannot keep a live take safe: the
            // take does not start rather than run unprotected.
            Err(TryLockError::Error(e)) => return Err(AcqError::io(&path, e)),
        }
        let text = format!("{holder}\n");
        let written = file
            .set_len(0)
            .and_then(|()| file.write_all(text.as_bytes()));
        // The holder's name is for messages only; the lock is what counts.
        if let Err(e) = written {
            tracing::debug!("{}: cannot write the holder: {e}", path.display());
        }
        Ok(TakeLock { path, _file: file })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for TakeLock {
    fn drop(&mut self) {
        // Removed while still held, so that nobody locks a file that is
        // about to go; whoever opened it before keeps an unlinked file, and
        // every holder reads the manifest again once it has the lock.
        let _ = fs::remove_file(&self.path);
    }
}

/// What a process writes in a lock it holds.
pub fn holder(role: &str) -> String {
    format!("{role} (pid {})", std::process::id())
}

/// The session's manifest lock file.
pub fn manifest_lock_path(dir: &Path) -> PathBuf {
    dir.join(format!(".{MANIFEST_FILE}.lock"))
}

/// Reads `session.json` (or `new()` where there is none yet), lets `change`
/// edit it and saves it, all under the session's manifest lock, so that a
/// recorder and `recover` working on different takes of one session never
/// write back each other's stale copy. Returns the manifest as saved.
///
/// The lock is held only for this read-modify-write (milliseconds), never
/// across a recording or a recovery.
pub fn update_manifest<T>(
    dir: &Path,
    new: impl FnOnce() -> Manifest,
    change: impl FnOnce(&mut Manifest) -> Result<T, AcqError>,
) -> Result<(Manifest, T), AcqError> {
    let lock = manifest_lock(dir)?;
    let mut manifest = if Manifest::path(dir).exists() {
        Manifest::load(dir)?
    } else {
        new()
    };
    let out = change(&mut manifest)?;
    manifest.save(dir)?;
    drop(lock);
    Ok((manifest, out))
}

/// Reads `session.json` under the manifest lock (never half a write).
pub fn read_manifest(dir: &Path) -> Result<Manifest, AcqError> {
    let _lock = manifest_lock(dir)?;
    Manifest::load(dir)
}

/// The session's manifest lock, held until the file is dropped.
fn manifest_lock(dir: &Path) -> Result<File, AcqError> {
    let path = manifest_lock_path(dir);
    let lock = File::options()
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| AcqError::io(&path, e))?;
    lock.lock().map_err(|e| AcqError::io(&path, e))?;
    Ok(lock)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_take_lock_excludes_a_second_holder_and_goes_with_its_file() {
        let dir = tempfile::tempdir().unwrap();
        let take = dir.path().join("t1.mcap");
        let held = TakeLock::try_acquire("t1", &take, "recorder (pid 1)").unwrap();
        assert_eq!(held.path(), dir.path().join("t1.mcap.lock"));
        match TakeLock::try_acquire("t1", &take, "recover (pid 2)") {
            Err(AcqError::TakeLocked { take, lock, holder }) => {
                assert_eq!(take, "t1");
                assert_eq!(lock, dir.path().join("t1.mcap.lock"));
                assert_eq!(holder.as_deref(), Some("recorder (pid 1)"));
            }
            other => panic!("expected TakeLocked, got {other:?}"),
        }
        drop(held);
        assert!(!dir.path().join("t1.mcap.lock").exists());
        TakeLock::try_acquire("t1", &take, "recover (pid 2)").unwrap();
    }

    #[test]
    fn a_manifest_update_reads_what_is_on_disk() {
        let dir = tempfile::tempdir().unwrap();
        let new = || Manifest::new(serde_json::Value::Null, String::new());
        update_manifest(dir.path(), new, |m| {
            m.notes.push("a".into());
            Ok(())
        })
        .unwrap();
        let (m, ()) = update_manifest(dir.path(), new, |m| {
            m.notes.push("b".into());
            Ok(())
        })
        .unwrap();
        assert_eq!(m.notes, ["a", "b"]);
        assert_eq!(read_manifest(dir.path()).unwrap().notes, ["a", "b"]);
    }
}
