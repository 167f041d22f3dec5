//! Files appear complete or not at all: written under a hidden temporary name, then renamed.

use std::path::{Path, PathBuf};

/// The hidden temporary name a file is written under before its rename into `dest`:
/// `.NAME.tmp-PID` plus `suffix` (e.g. `.png`, so encoders that go by the extension work).
pub fn temp_path(dest: &Path, suffix: &str) -> PathBuf {
    let fname = dest
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    dest.with_file_name(format!(".{fname}.tmp-{}{suffix}", std::process::id()))
}

/// Write `text` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    let tmp = temp_path(path, "");
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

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
