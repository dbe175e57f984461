//! Atomic file output: write to a temporary file beside the target, then
//! rename, so a failed run never leaves a half-written file behind.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Writes `path` through `fill`, atomically.
///
/// The bytes go to `.NAME.tmp-PID-N` in the target folder (N counts the
/// calls of this process, so threads never share one); only when `fill`
/// succeeds and the data is flushed is it renamed onto `path`. On any error
/// the temporary file is removed, and [`remove_temporaries`] removes it when
/// the process is interrupted.
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    let (tmp, file) = Temporary::create_file(temp_path(path)?).map_err(|e| Error::io(path, e))?;
    let mut w = BufWriter::new(file);
    fill(&mut w)?;
    let file = w
        .into_inner()
        .map_err(|e| Error::io(path, e.into_error()))?;
    file.sync_all().map_err(|e| Error::io(path, e))?;
    tmp.commit(path)
}

/// Writes `path` as [`write_atomic`] does, its `len` bytes (zeros at first)
/// filled in place by `fill` through a writable map of the temporary, so
/// that threads can fill a large file together. The file's space is allocated first: a full
/// disk is then an error here, not a fault when a page of the map is
/// written.
pub fn write_atomic_mapped<F>(path: &Path, len: usize, fill: F) -> Result<()>
where
    F: FnOnce(&mut [u8]),
{
    let (tmp, file) = Temporary::create_file(temp_path(path)?).map_err(|e| Error::io(path, e))?;
    if len == 0 {
        // A map cannot be empty.
        fill(&mut []);
    } else {
        allocate(&file, len).map_err(|e| Error::io(path, e))?;
        // SAFETY: the temporary is this process's own, just created, and
        // nothing else writes or truncates it while it is mapped.
        let mut map =
            unsafe { memmap2::MmapMut::map_mut(&file) }.map_err(|e| Error::io(path, e))?;
        fill(&mut map);
    }
    // This writes the map's pages back too.
    file.sync_all().map_err(|e| Error::io(path, e))?;
    tmp.commit(path)
}

/// Gives `file` `len` bytes of space on disk (zeros).
fn allocate(file: &File, len: usize) -> std::io::Result<()> {
    let too_long = || std::io::Error::other("the file is too long for this system");
    #[cfg(unix)]
    {
        use std::os::fd::AsRawFd;
        let len = libc::off_t::try_from(len).map_err(|_| too_long())?;
        // SAFETY: a plain call on an open descriptor; it returns the error.
        match unsafe { libc::posix_fallocate(file.as_raw_fd(), 0, len) } {
            0 => Ok(()),
            e => Err(std::io::Error::from_raw_os_error(e)),
        }
    }
    #[cfg(not(unix))]
    {
        file.set_len(u64::try_from(len).map_err(|_| too_long())?)
    }
}

/// The temporaries this process is writing, for [`remove_temporaries`].
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// A temporary file or folder being written: removed when dropped unless
/// committed, and listed so that an interrupted run removes it too.
pub struct Temporary {
    path: PathBuf,
}

impl Temporary {
    pub fn new(path: PathBuf) -> Temporary {
        LIVE.lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(path.clone());
        Temporary { path }
    }

    /// A new temporary file, created while no interrupt can remove the list
    /// (so none is created after an interrupted run cleaned up).
    pub fn create_file(path: PathBuf) -> std::io::Result<(Temporary, File)> {
        let mut live = LIVE.lock().unwrap_or_else(|e| e.into_inner());
        // Readable too, so that it can be mapped for writing.
        let file = File::options()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&path)?;
        live.push(path.clone());
        Ok((Temporary { path }, file))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Renames it onto `to` (replacing a file there).
    pub fn commit(self, to: &Path) -> Result<()> {
        let _live = LIVE.lock().unwrap_or_else(|e| e.into_inner());
        std::fs::rename(&self.path, to).map_err(|e| Error::io(to, e))
        // Dropping `self` afterwards finds nothing left to remove.
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        remove_path(&self.path);
        let mut live = LIVE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = live.iter().position(|p| *p == self.path) {
            live.swap_remove(i);
        }
    }
}

fn remove_path(p: &Path) {
    if p.is_dir() {
        let _ = std::fs::remove_dir_all(p);
    } else {
        let _ = std::fs::remove_file(p);
    }
}

/// Removes every temporary this process is writing (a signal handler calls
/// this before the process exits). Until the returned guard is dropped no
/// temporary can be created or committed, so the caller can exit with
/// nothing half-written left behind.
pub fn remove_temporaries() -> RemovedTemporaries {
    let live = LIVE.lock().unwrap_or_else(|e| e.into_inner());
    for p in live.iter() {
        // A folder another thread is still filling may need a second pass.
        for _ in 0..3 {
            remove_path(p);
            if !p.exists() {
                break;
            }
        }
    }
    RemovedTemporaries { live }
}

/// What [`remove_temporaries`] removed; holds every writer back while alive.
pub struct RemovedTemporaries {
    live: std::sync::MutexGuard<'static, Vec<PathBuf>>,
}

impl RemovedTemporaries {
    pub fn count(&self) -> usize {
        self.live.len()
    }
}

/// Removes the temporaries (`.NAME.tmp-PID-N`) that processes no longer
/// running left in `dir` when they were killed outright. Returns how many.
pub fn remove_stale_temporaries(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            temporary_owner(&name).is_some_and(|pid| !process_alive(pid))
        })
        .map(|e| remove_path(&e.path()))
        .count()
}

/// The process id in a temporary's name `.NAME.tmp-PID-N`.
fn temporary_owner(name: &str) -> Option<u32> {
    let (_, tail) = name.strip_prefix('.')?.rsplit_once(".tmp-")?;
    let (pid, n) = tail.split_once('-')?;
    n.parse::<u64>().ok()?;
    pid.parse().ok()
}

fn process_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    #[cfg(unix)]
    {
        // Signal 0 checks for existence; EPERM means alive but not ours.
        // SAFETY: kill with signal 0 sends nothing; it only reads the process table.
        let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        true
    }
}

/// Files written together: each goes to a temporary as it is added, and
/// only [`Outputs::commit`] renames them all into place, so a run that fails
/// half-way (an unwritable report folder, a full disk) leaves none of them.
#[derive(Default)]
pub struct Outputs {
    files: Vec<(Temporary, PathBuf)>,
}

impl Outputs {
    pub fn new() -> Outputs {
        Outputs::default()
    }

    /// Writes `bytes` to a temporary beside `path`.
    pub fn add(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        let (tmp, mut file) =
            Temporary::create_file(temp_path(path)?).map_err(|e| Error::io(path, e))?;
        file.write_all(bytes).map_err(|e| Error::io(path, e))?;
        file.sync_all().map_err(|e| Error::io(path, e))?;
        self.files.push((tmp, path.to_path_buf()));
        Ok(())
    }

    /// Renames every file into place.
    pub fn commit(self) -> Result<()> {
        for (tmp, path) in self.files {
            tmp.commit(&path)?;
        }
        Ok(())
    }
}

/// Writes a byte buffer atomically.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes).map_err(|e| Error::io(path, e)))
}

pub(crate) fn temp_path(path: &Path) -> Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::invalid(format!("{}: not a file path", path.display())))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(Error::invalid(format!(
            "{}: the folder {} does not exist",
            path.display(),
            dir.display()
        )));
    }
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    tmp_name.push(format!(".tmp-{}-{n}", std::process::id()));
    Ok(dir.join(tmp_name))
}

/// Checks that `path` can be written as the file of `setting` (`out`,
/// `report`): its folder exists and it is not a folder itself.
pub fn check_writable(setting: &'static str, path: &Path) -> Result<()> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(d) = dir.filter(|d| !d.is_dir()) {
        return Err(Error::setting(
            setting,
            format!(
                "{}: the folder {} does not exist",
                path.display(),
                d.display()
            ),
        ));
    }
    if path.is_dir() {
        return Err(Error::setting(
            setting,
            format!("{}: is a folder", path.display()),
        ));
    }
    Ok(())
}

/// The file a path names, however spelled (`a.csv`, `./a.csv`, `sub/../a.csv`),
/// once its folder exists.
pub fn file_identity(path: &Path) -> PathBuf {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match (dir.canonicalize(), path.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => path.to_path_buf(),
    }
}

#[cfg(test)]
mod tests {
    use super::{temporary_owner, write_atomic_mapped};

    #[test]
    fn a_mapped_write_fills_zeros_in_place_and_an_empty_file_needs_no_map() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.bin");
        write_atomic_mapped(&path, 5, |b| {
            assert_eq!(b, [0; 5]);
            b[1..].copy_from_slice(b"ello");
        })
        .unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"\0ello");
        let mut filled = None;
        write_atomic_mapped(&path, 0, |b| filled = Some(b.len())).unwrap();
        assert_eq!(filled, Some(0));
        assert_eq!(std::fs::read(&path).unwrap(), b"");
        let names = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(names, 1, "no temporary left behind");
    }

    #[test]
    fn temporaries_name_their_process() {
        assert_eq!(temporary_owner(".a.c3d.tmp-123-4"), Some(123));
        assert_eq!(temporary_owner(".corpus-v3-seed1.tmp-77-0"), Some(77));
        for not in [
            "a.c3d",
            ".a.tmp-x-1",
            ".a.tmp-12",
            "a.tmp-12-1",
            ".a.tmp-12-z",
        ] {
            assert_eq!(temporary_owner(not), None, "{not}");
        }
    }
}
