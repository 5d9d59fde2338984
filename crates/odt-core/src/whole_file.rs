//! Files that appear whole or not at all: written beside their place (`NAME.partial`) and renamed
//! there, so that a reader (or a crash) never sees half of one.

use std::path::{Path, PathBuf};

/// Where `path` is written before it is renamed into place.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    PathBuf::from(partial)
}

/// Moves the finished partial file of `path` into place; removes it if that fails.
pub fn finish(path: &Path) -> std::io::Result<()> {
    let partial = partial_path(path);
    std::fs::rename(&partial, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&partial);
    })
}

/// Writes `bytes` to `path` whole or not at all.
pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    std::fs::write(partial_path(path), bytes)?;
    finish(path)
}
