//! The one place that writes output files.
//!
//! The files a command writes into one folder form a set that replaces the folder's earlier
//! files of the same names all at once: under a lock on the folder, a staging folder beside it
//! receives hard links to every file of the folder that the set does not replace and the set's
//! own files (written and synced), and is then exchanged with the folder in one atomic rename
//! (`renameat2` with `RENAME_EXCHANGE` on Linux). At every instant the folder holds either the
//! earlier files or the complete new set, never a mix, whatever kills the process; two runs into
//! one folder take turns on the lock, and their sets replace each other whole. Staging folders
//! and temporary files that a killed run left behind are removed by the next writer.
//!
//! Files streamed while a run computes ([`StreamFile`]) go to a temporary file beside the target
//! and are renamed over it when complete.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Prefix of the temporary files of [`write_atomic`] and [`StreamFile`]; the process id follows,
/// so a writer can tell a killed run's files from those of a live one.
const TMP_PREFIX: &str = ".flapstack-";

/// Write `bytes` to `path` atomically, creating the parent folder if needed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut f = StreamFile::create(path)?;
    f.write_all(bytes)?;
    f.finish()
}

/// Write several files, all rendered before the first is written: the files of each folder as
/// one set (see the module documentation).
pub fn write_all_atomic(files: &[(PathBuf, Vec<u8>)]) -> std::io::Result<()> {
    write_sets(files, &|_| {})
}

/// [`write_all_atomic`], calling `on_wait` with the lock file's path when another writer holds a
/// folder's lock (then waiting for it).
pub fn write_sets(files: &[(PathBuf, Vec<u8>)], on_wait: &dyn Fn(&Path)) -> std::io::Result<()> {
    let mut folders: Vec<(PathBuf, Set)> = Vec::new();
    for (p, b) in files {
        let (dir, name) = split(p)?;
        match folders.iter_mut().find(|(d, _)| *d == dir) {
            Some((_, set)) => set.push((name, b)),
            None => folders.push((dir, vec![(name, b)])),
        }
    }
    for (dir, set) in &folders {
        commit_set(dir, set, on_wait)?;
    }
    Ok(())
}

/// The files of one folder: (name, bytes).
type Set<'a> = Vec<(&'a str, &'a [u8])>;

/// The folder and file name of `path`.
fn split(path: &Path) -> std::io::Result<(PathBuf, &str)> {
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| invalid(format!("{}: not a file name", path.display())))?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    Ok((dir.to_path_buf(), name))
}

fn invalid(msg: String) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidInput, msg)
}

/// Checks before any work that `dir` can receive an output set: creates its parent, refuses a
/// path that exists and is not a folder, and creates and removes a probe file where the set will
/// be staged. The error names the path.
pub fn check_output_dir(dir: &Path) -> std::io::Result<()> {
    let named = |p: &Path, e: std::io::Error| {
        std::io::Error::new(e.kind(), format!("output folder {}: {e}", p.display()))
    };
    let dir = resolve(dir);
    let (parent, _) = parent_and_name(&dir)?;
    std::fs::create_dir_all(&parent).map_err(|e| named(&parent, e))?;
    if let Ok(m) = std::fs::metadata(&dir)
        && !m.is_dir()
    {
        return Err(invalid(format!(
            "output folder {}: exists and is not a folder",
            dir.display()
        )));
    }
    tempfile::Builder::new()
        .prefix(&tmp_prefix())
        .suffix(".tmp")
        .tempfile_in(&parent)
        .map(drop)
        .map_err(|e| named(&parent, e))?;
    if dir.is_dir() {
        tempfile::Builder::new()
            .prefix(&tmp_prefix())
            .suffix(".tmp")
            .tempfile_in(&dir)
            .map(drop)
            .map_err(|e| named(&dir, e))?;
    }
    Ok(())
}

/// A folder given through a symbolic link is written where the link points (the link stays).
fn resolve(dir: &Path) -> PathBuf {
    match std::fs::symlink_metadata(dir) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(dir).unwrap_or(dir.into()),
        _ => dir.to_path_buf(),
    }
}

/// The parent folder and the name of `dir`.
fn parent_and_name(dir: &Path) -> std::io::Result<(PathBuf, String)> {
    let abs;
    let dir = if dir.file_name().is_none() {
        abs = std::path::absolute(dir)?;
        abs.as_path()
    } else {
        dir
    };
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| invalid(format!("{}: not a folder name", dir.display())))?
        .to_string();
    let parent = dir
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    Ok((parent, name))
}

/// The lock file of output folder `dir` (beside it, so the exchange does not move it).
pub fn lock_path(dir: &Path) -> std::io::Result<PathBuf> {
    let (parent, name) = parent_and_name(&resolve(dir))?;
    Ok(parent.join(format!(".{name}.lock")))
}

/// Replaces the files `set` (name, bytes) of folder `dir` as one set, keeping its other files;
/// calls `on_wait` with the lock file's path if another writer holds the folder's lock (then
/// waits for it).
pub fn commit_set(
    dir: &Path,
    set: &[(&str, &[u8])],
    on_wait: &dyn Fn(&Path),
) -> std::io::Result<()> {
    commit_set_with(dir, set, on_wait, &fault_point)
}

/// A staging folder that is removed when dropped armed: whatever error leaves
/// [`commit_set_with`] early (a full disk, a failed link or exchange), it takes its staging
/// folder with it, so a failed run frees the space it took.
struct Staging {
    path: PathBuf,
    armed: bool,
}

impl Drop for Staging {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// [`commit_set`] with the fault hook `fault`, called at each commit point.
fn commit_set_with(
    dir: &Path,
    set: &[(&str, &[u8])],
    on_wait: &dyn Fn(&Path),
    fault: &dyn Fn(u32) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = resolve(dir);
    let (parent, name) = parent_and_name(&dir)?;
    std::fs::create_dir_all(&parent)?;
    for (n, _) in set {
        if n.is_empty() || n.contains('/') || *n == "." || *n == ".." {
            return Err(invalid(format!("{n:?}: not a file name")));
        }
    }
    let lock_file = parent.join(format!(".{name}.lock"));
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_file)?;
    match lock.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            on_wait(&lock_file);
            lock.lock()?;
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(e),
    }
    remove_stale(&parent, &name, &dir)?;
    let staging = parent.join(format!(
        ".{name}.new-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0)
    ));
    std::fs::create_dir(&staging)?;
    let mut guard = Staging {
        path: staging.clone(),
        armed: true,
    };
    let exists = dir.is_dir();
    if exists {
        link_tree(&dir, &staging, set)?;
    }
    fault(1)?;
    for (i, (n, bytes)) in set.iter().enumerate() {
        let p = staging.join(n);
        let mut f = std::fs::File::create(&p)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fault(2 + i as u32)?;
    }
    sync_dir(&staging);
    if exists {
        exchange(&staging, &dir)?;
        // `staging` now holds the earlier folder: the guard removes it on any error below.
        fault(2 + set.len() as u32)?;
        std::fs::remove_dir_all(&staging)?;
    } else {
        std::fs::rename(&staging, &dir)?;
    }
    guard.armed = false;
    sync_dir(&parent);
    drop(lock);
    Ok(())
}

/// Number of fault points of [`commit_set`] for a set of `files` files (for the fault tests).
pub fn fault_points(files: usize) -> u32 {
    2 + files as u32
}

/// Aborts the process at commit point `n` when `FLAPSTACK_FAULT_POINT` is `n`: the fault tests'
/// stand-in for a `kill -9` between two writes (no destructor runs, nothing is cleaned up).
/// With `FLAPSTACK_FAULT_POINT=full:n` the commit fails there instead with the error of a full
/// disk, as a write would (the fault tests' stand-in for one).
fn fault_point(n: u32) -> std::io::Result<()> {
    let Ok(v) = std::env::var("FLAPSTACK_FAULT_POINT") else {
        return Ok(());
    };
    let v = v.trim();
    if v == n.to_string() {
        std::process::abort();
    }
    if v.strip_prefix("full:") == Some(n.to_string().as_str()) {
        return Err(disk_full());
    }
    Ok(())
}

/// The error a write to a full disk gives (ENOSPC).
fn disk_full() -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::StorageFull,
        "No space left on device (os error 28)",
    )
}

/// Removes, under the folder's lock, the staging folders of killed writers beside `dir` and the
/// temporary files of dead processes in `dir` and its parent.
fn remove_stale(parent: &Path, name: &str, dir: &Path) -> std::io::Result<()> {
    let staging = format!(".{name}.new-");
    for e in std::fs::read_dir(parent)? {
        let e = e?;
        let n = e.file_name();
        let Some(n) = n.to_str() else { continue };
        // Only the lock holder stages, so every staging folder found here is a killed run's.
        if n.starts_with(&staging) && e.file_type()?.is_dir() {
            std::fs::remove_dir_all(e.path())?;
        }
    }
    remove_dead_temporaries(parent);
    if dir.is_dir() {
        remove_dead_temporaries(dir);
    }
    Ok(())
}

/// Removes the `.flapstack-PID-*.tmp` files in `dir` whose process is gone (best effort).
pub fn remove_dead_temporaries(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let n = e.file_name();
        let Some(n) = n.to_str() else { continue };
        let Some(rest) = n.strip_prefix(TMP_PREFIX) else {
            continue;
        };
        if !n.ends_with(".tmp") {
            continue;
        }
        let pid = rest.split('-').next().and_then(|p| p.parse::<u32>().ok());
        let dead = match pid {
            Some(p) => p != std::process::id() && !process_alive(p),
            // A temporary file without a process id (an older writer's): dead when old.
            None => e
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age.as_secs() > 24 * 3600),
        };
        if dead {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Whether process `pid` exists (Linux: `/proc/PID`; elsewhere assumed alive).
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

/// Hard-links (or copies, where links fail) every entry of `from` but the files of `set` and
/// temporary files into `to`, recursively.
fn link_tree(from: &Path, to: &Path, set: &[(&str, &[u8])]) -> std::io::Result<()> {
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let n = e.file_name();
        let name = n.to_string_lossy();
        if set.iter().any(|(s, _)| *s == name)
            || (name.starts_with(TMP_PREFIX) && name.ends_with(".tmp"))
        {
            continue;
        }
        let (src, dst) = (e.path(), to.join(&n));
        let t = e.file_type()?;
        if t.is_dir() {
            std::fs::create_dir(&dst)?;
            link_tree(&src, &dst, &[])?;
        } else if std::fs::hard_link(&src, &dst).is_err() {
            if t.is_symlink() {
                let target = std::fs::read_link(&src)?;
                symlink(&target, &dst)?;
            } else {
                std::fs::copy(&src, &dst)?;
            }
        }
    }
    Ok(())
}

#[cfg(unix)]
fn symlink(target: &Path, link: &Path) -> std::io::Result<()> {
    std::os::unix::fs::symlink(target, link)
}

#[cfg(not(unix))]
fn symlink(target: &Path, link: &Path) -> std::io::Result<()> {
    std::fs::copy(target, link).map(drop)
}

/// Flushes a folder's entries to disk (best effort: not every platform can open a folder).
fn sync_dir(dir: &Path) {
    if let Ok(f) = std::fs::File::open(dir) {
        let _ = f.sync_all();
    }
}

/// Swaps two folders in one atomic step.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let c = |p: &Path| {
        CString::new(p.as_os_str().as_bytes()).map_err(|_| invalid(format!("{p:?}: NUL in path")))
    };
    let (ca, cb) = (c(a)?, c(b)?);
    // SAFETY: both pointers are NUL-terminated strings that live across the call; the
    // descriptors are AT_FDCWD, so the paths resolve as std's own calls would.
    let r = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Swaps two folders: two renames (not atomic where the platform has no exchange).
#[cfg(not(target_os = "linux"))]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    let tmp = a.with_extension("swap");
    std::fs::rename(b, &tmp)?;
    std::fs::rename(a, b)?;
    std::fs::rename(&tmp, a)
}

fn tmp_prefix() -> String {
    format!("{TMP_PREFIX}{}-", std::process::id())
}

/// A file written while a run computes: the bytes go to a temporary file beside `path`
/// (`.flapstack-PID-*.tmp`), which [`finish`](Self::finish) syncs and renames over `path`.
/// Dropped unfinished, the temporary file is removed; left by a killed process, the next writer
/// in that folder removes it.
pub struct StreamFile {
    path: PathBuf,
    tmp: std::io::BufWriter<tempfile::NamedTempFile>,
}

impl StreamFile {
    /// Starts the file (creates its folder and the temporary file now, so a folder that cannot
    /// be written fails before any work).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let (dir, _) = split(path)?;
        std::fs::create_dir_all(&dir)?;
        remove_dead_temporaries(&dir);
        let tmp = tempfile::Builder::new()
            .prefix(&tmp_prefix())
            .suffix(".tmp")
            .tempfile_in(&dir)?;
        Ok(Self {
            path: path.to_path_buf(),
            tmp: std::io::BufWriter::with_capacity(1 << 16, tmp),
        })
    }

    /// Syncs the bytes and renames the file into place.
    pub fn finish(self) -> std::io::Result<()> {
        let tmp = self.tmp.into_inner().map_err(|e| e.into_error())?;
        tmp.as_file().sync_all()?;
        // Temporary files are created private (0600); an output is an ordinary file.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644))?;
        }
        tmp.persist(&self.path).map_err(|e| e.error)?;
        Ok(())
    }
}

impl Write for StreamFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.tmp.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.tmp.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn replaces_whole_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/out.txt");
        write_atomic(&p, b"first version, long").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        assert_eq!(names(p.parent().unwrap()), ["out.txt"]);
    }

    #[test]
    fn a_set_replaces_its_files_and_keeps_the_others() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("r");
        commit_set(&dir, &[("a", b"1"), ("b", b"1")], &|_| {}).unwrap();
        std::fs::create_dir(dir.join("sub")).unwrap();
        std::fs::write(dir.join("sub/keep"), b"k").unwrap();
        commit_set(&dir, &[("c", b"2")], &|_| {}).unwrap();
        commit_set(&dir, &[("a", b"3"), ("b", b"3")], &|_| {}).unwrap();
        assert_eq!(names(&dir), ["a", "b", "c", "sub"]);
        assert_eq!(std::fs::read(dir.join("a")).unwrap(), b"3");
        assert_eq!(std::fs::read(dir.join("c")).unwrap(), b"2");
        assert_eq!(std::fs::read(dir.join("sub/keep")).unwrap(), b"k");
        // Beside the folder: only its lock file.
        assert_eq!(names(root.path()), [".r.lock", "r"]);
    }

    #[test]
    fn stale_staging_folders_and_dead_temporaries_are_removed() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("r");
        commit_set(&dir, &[("a", b"1")], &|_| {}).unwrap();
        // What a killed run leaves: a staging folder and a temporary file of a dead process
        // (pid 0 is never a user process), and one of a live process (this one).
        std::fs::create_dir(root.path().join(".r.new-1-2")).unwrap();
        std::fs::write(dir.join(".flapstack-0-abc.tmp"), b"x").unwrap();
        let live = format!(".flapstack-{}-abc.tmp", std::process::id());
        std::fs::write(dir.join(&live), b"x").unwrap();
        commit_set(&dir, &[("a", b"2")], &|_| {}).unwrap();
        assert_eq!(names(root.path()), [".r.lock", "r"]);
        // The live process's temporary stays beside, but is not carried into the set.
        assert_eq!(names(&dir), ["a"]);
    }

    #[test]
    fn a_failed_commit_removes_its_staging_folder_at_every_point() {
        // A new folder and an existing one (with a file kept from the earlier set), failing at
        // each commit point in turn: the folder beside holds only the lock (and the folder as
        // it was), never a staging folder.
        let set: &[(&str, &[u8])] = &[("a", b"new"), ("b", b"new")];
        for existing in [false, true] {
            // The last point comes after the exchange, which only an existing folder has.
            let last = fault_points(set.len()) - u32::from(!existing);
            for k in 1..=last {
                let root = tempfile::tempdir().unwrap();
                let dir = root.path().join("r");
                if existing {
                    commit_set(&dir, &[("a", b"old"), ("keep", b"k")], &|_| {}).unwrap();
                }
                let fail = |n: u32| if n == k { Err(disk_full()) } else { Ok(()) };
                let err = commit_set_with(&dir, set, &|_| {}, &fail).unwrap_err();
                assert_eq!(err.kind(), std::io::ErrorKind::StorageFull);
                let beside = names(root.path());
                assert!(
                    beside.iter().all(|n| !n.contains(".new-")),
                    "point {k}, existing {existing}: {beside:?}"
                );
                if existing {
                    // Failing before the exchange keeps the earlier set, after it the new one.
                    let a = std::fs::read(dir.join("a")).unwrap();
                    assert_eq!(a, if k == last { &b"new"[..] } else { &b"old"[..] });
                    assert_eq!(std::fs::read(dir.join("keep")).unwrap(), b"k");
                } else {
                    assert!(!dir.exists(), "point {k}: {:?}", names(&dir));
                }
            }
        }
    }

    #[test]
    fn a_held_lock_makes_the_writer_wait() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("r");
        commit_set(&dir, &[("a", b"1")], &|_| {}).unwrap();
        let held = std::fs::File::open(lock_path(&dir).unwrap()).unwrap();
        held.lock().unwrap();
        let waited = std::sync::atomic::AtomicBool::new(false);
        std::thread::scope(|s| {
            let w = s.spawn(|| {
                commit_set(&dir, &[("a", b"2")], &|_| {
                    waited.store(true, std::sync::atomic::Ordering::SeqCst)
                })
            });
            while !waited.load(std::sync::atomic::Ordering::SeqCst) {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            assert_eq!(std::fs::read(dir.join("a")).unwrap(), b"1");
            held.unlock().unwrap();
            w.join().unwrap().unwrap();
        });
        assert_eq!(std::fs::read(dir.join("a")).unwrap(), b"2");
    }

    #[test]
    fn the_output_folder_is_checked_and_named() {
        let root = tempfile::tempdir().unwrap();
        let file = root.path().join("f");
        std::fs::write(&file, b"").unwrap();
        let err = check_output_dir(&file).unwrap_err().to_string();
        assert!(err.contains("exists and is not a folder"), "{err}");
        assert!(err.contains(&file.display().to_string()), "{err}");
        let err = check_output_dir(&file.join("r")).unwrap_err().to_string();
        assert!(err.contains(&file.display().to_string()), "{err}");
        check_output_dir(&root.path().join("new/r")).unwrap();
        assert_eq!(names(&root.path().join("new")), Vec::<String>::new());
    }
}
