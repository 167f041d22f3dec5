//! Bounded reads of the text files a user names (records, scenes, specimens, manifests):
//! a device or FIFO (`--scene /dev/zero` read until memory ran out) or a file far larger
//! than any such text is refused before it is read whole.

use std::io::Read;
use std::path::Path;

/// Largest record file, bytes: 1e8 samples (the AT2 reader's limit) at ≈ 16 characters.
pub const MAX_RECORD_BYTES: u64 = 2_000_000_000;

/// Largest scene, specimen or manifest file, bytes (a 100-story specimen is ≈ 10 kB).
pub const MAX_CONFIG_BYTES: u64 = 64_000_000;

/// The bytes of the regular file `path`, refused (an `InvalidInput` error saying why) if
/// it is not a regular file or holds more than `max_bytes`.
pub fn read_bounded(path: &Path, max_bytes: u64) -> std::io::Result<Vec<u8>> {
    // Checked before opening: opening a FIFO blocks until something writes to it.
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file (a device, FIFO or socket is not read)",
        ));
    }
    if meta.len() > max_bytes {
        return Err(too_large(meta.len(), max_bytes));
    }
    let f = std::fs::File::open(path)?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // A file that grows while read stops at the bound too.
    f.take(max_bytes + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large(bytes.len() as u64, max_bytes));
    }
    Ok(bytes)
}

/// The text of `path` (UTF-8), bounded as [`read_bounded`].
pub fn read_text_bounded(path: &Path, max_bytes: u64) -> std::io::Result<String> {
    String::from_utf8(read_bounded(path, max_bytes)?).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text ({e})"),
        )
    })
}

fn too_large(len: u64, max: u64) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!("{len} bytes, more than the {max} such a file may hold"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: `--scene /dev/zero` read until memory ran out; a device is refused at once, a
    /// file over the bound is refused, and one within it is read whole.
    #[test]
    fn only_regular_files_within_the_bound_are_read() {
        let e = read_bounded(Path::new("/dev/zero"), 10).expect_err("device");
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("f.toml");
        std::fs::write(&p, b"0123456789").expect("write");
        assert_eq!(read_bounded(&p, 10).expect("within").len(), 10);
        let e = read_bounded(&p, 9).expect_err("over");
        assert!(e.to_string().contains("more than the 9"), "{e}");
        std::fs::write(&p, [0xff, 0xfe]).expect("write");
        assert!(read_text_bounded(&p, 10).is_err());
    }
}
