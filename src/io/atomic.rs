//! Files appear complete or not at all: written under a hidden temporary name, then renamed.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static SERIAL: AtomicU64 = AtomicU64::new(0);

/// The hidden temporary name a file is written under before its rename into `dest`:
/// `.NAME.tmp-PID-N` plus `suffix` (e.g. `.png`, so encoders that go by the extension
/// work); N counts the writers of this process, so two threads never share a temporary.
/// Temporaries left by processes that no longer exist (SIGKILL) are removed first.
pub fn temp_path(dest: &Path, suffix: &str) -> PathBuf {
    let fname = dest
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    clean_stale_temps(dest);
    let n = SERIAL.fetch_add(1, Ordering::Relaxed);
    dest.with_file_name(format!(".{fname}.tmp-{}-{n}{suffix}", std::process::id()))
}

/// Remove `.NAME.tmp-PID…` files beside `dest` whose process is gone (Linux: no
/// `/proc/PID`); returns how many were removed. Others' live temporaries are left alone.
pub fn clean_stale_temps(dest: &Path) -> usize {
    let Some(fname) = dest.file_name().map(|s| s.to_string_lossy().into_owned()) else {
        return 0;
    };
    if !Path::new("/proc/self").exists() {
        return 0;
    }
    let dir = match dest.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let prefix = format!(".{fname}.tmp-");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix(&prefix) else {
            continue;
        };
        let pid: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
        if pid.is_empty() || pid == std::process::id().to_string() {
            continue;
        }
        if !Path::new("/proc").join(&pid).exists() && std::fs::remove_file(e.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Write `text` to `path` through a temporary file (synced) and a rename.
pub fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let tmp = temp_path(path, "");
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: a SIGKILLed writer's hidden temporary must not stay for good: the next writer
    /// of the same name removes temporaries whose process is gone, and only those.
    #[test]
    fn stale_temporaries_of_dead_processes_are_removed() {
        let dir = tempfile::tempdir().expect("tmp");
        let dest = dir.path().join("run.h5");
        // PID 4194304 is above Linux's pid_max: never alive.
        let dead = dir.path().join(".run.h5.tmp-4194304-0");
        let alive = dir
            .path()
            .join(format!(".run.h5.tmp-{}-99", std::process::id()));
        std::fs::write(&dead, b"partial").expect("write");
        std::fs::write(&alive, b"mine").expect("write");
        assert_eq!(clean_stale_temps(&dest), 1);
        assert!(!dead.exists() && alive.exists());
    }

    /// Why: summaries must appear whole under their name and leave no temporary behind.
    #[test]
    fn write_atomic_leaves_only_the_complete_file() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("summary.csv");
        write_atomic(&p, "a,b\n1,2\n").expect("write");
        assert_eq!(std::fs::read_to_string(&p).expect("read"), "a,b\n1,2\n");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .expect("dir")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
        assert!(temp_path(&p, ".png").to_string_lossy().ends_with(".png"));
    }
}
