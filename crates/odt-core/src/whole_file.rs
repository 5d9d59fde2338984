//! Files that appear whole or not at all, even across a power loss: written beside their place
//! under a name of their own, flushed to the disk, renamed there, and the rename flushed too. A
//! reader (or a crash) never sees half of one, and two writers of one path never mix their bytes:
//! the file is the one or the other, whole.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// A file being written for `path`: [`WholeFile::commit`] puts it there; dropped without it, the
/// file is removed and `path` is left as it was.
pub struct WholeFile {
    temporary: tempfile::NamedTempFile,
    path: PathBuf,
}

impl WholeFile {
    /// Starts a file for `path`, in its directory (a rename does not cross file systems) under a
    /// unique hidden name (`.NAME.` and a random part).
    pub fn create(path: &Path) -> io::Result<Self> {
        let name = path
            .file_name()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path names no file"))?;
        let mut prefix = std::ffi::OsString::from(".");
        prefix.push(name);
        prefix.push(".");
        let temporary = tempfile::Builder::new()
            .prefix(&prefix)
            .suffix(".partial")
            .tempfile_in(directory(path))?;
        Ok(Self {
            temporary,
            path: path.to_path_buf(),
        })
    }

    /// Where the bytes go.
    pub fn file(&mut self) -> &mut File {
        self.temporary.as_file_mut()
    }

    /// The file in its place: its bytes on the disk, renamed over `path`, and the directory's
    /// entry on the disk too.
    pub fn commit(mut self) -> io::Result<()> {
        self.temporary.as_file_mut().flush()?;
        self.temporary.as_file().sync_all()?;
        self.temporary.persist(&self.path).map_err(|e| e.error)?;
        // A rename is in the directory: until the directory is on the disk, a power loss can
        // undo it.
        File::open(directory(&self.path))?.sync_all()
    }
}

/// The directory `path` is in (the current one for a bare name).
fn directory(path: &Path) -> &Path {
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    }
}

/// Writes `bytes` to `path` whole or not at all.
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut file = WholeFile::create(path)?;
    file.file().write_all(bytes)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_file_is_replaced_whole_and_an_abandoned_one_leaves_no_trace() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("map.bt");
        write(&path, b"first").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"first");

        let mut abandoned = WholeFile::create(&path).unwrap();
        abandoned.file().write_all(b"half").unwrap();
        // While it is written, the old file is intact beside a hidden one.
        assert_eq!(entries(dir.path()).len(), 2);
        assert_eq!(std::fs::read(&path).unwrap(), b"first");
        drop(abandoned);
        assert_eq!(entries(dir.path()), vec!["map.bt"]);
        assert_eq!(std::fs::read(&path).unwrap(), b"first");

        write(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert_eq!(entries(dir.path()), vec!["map.bt"]);
    }

    #[test]
    fn writers_of_one_path_never_mix_their_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.csv");
        let contents: Vec<Vec<u8>> = (0..8u8).map(|k| vec![b'a' + k; 200_000]).collect();
        std::thread::scope(|scope| {
            for bytes in &contents {
                let path = &path;
                scope.spawn(move || write(path, bytes).unwrap());
            }
        });
        let got = std::fs::read(&path).unwrap();
        assert!(contents.contains(&got), "the file mixes writers' bytes");
        assert_eq!(entries(dir.path()), vec!["out.csv"]);
    }

    #[test]
    fn a_file_cannot_be_written_where_no_directory_is() {
        let dir = tempfile::tempdir().unwrap();
        let error = write(&dir.path().join("no/such/map.bt"), b"x").unwrap_err();
        assert_eq!(error.kind(), io::ErrorKind::NotFound);
        // A directory in the way is not replaced.
        std::fs::create_dir(dir.path().join("taken.bt")).unwrap();
        assert!(write(&dir.path().join("taken.bt"), b"x").is_err());
        assert!(dir.path().join("taken.bt").is_dir());
        assert_eq!(entries(dir.path()), vec!["taken.bt"]);
    }
}
