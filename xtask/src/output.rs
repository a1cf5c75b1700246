//! Writing outputs safely: every file goes to a temporary name in the same
//! directory and is renamed into place, so an interrupted run never leaves a
//! truncated table, CSV or figure; and an output directory that holds files
//! this task did not write is refused rather than overwritten.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// The marker that says "this directory is a reproduce output directory".
const MARKER: &str = ".beenav-reproduce";

/// An output directory claimed by this task.
pub struct OutDir {
    root: PathBuf,
}

impl OutDir {
    /// Claim `root`: create it if missing; accept it if empty or if it holds
    /// the marker of an earlier run; refuse it otherwise.
    pub fn claim(root: &Path) -> Result<Self, String> {
        if root.exists() {
            if !root.is_dir() {
                return Err(format!(
                    "--out {} exists and is not a directory",
                    root.display()
                ));
            }
            let marker = root.join(MARKER);
            let empty = fs::read_dir(root)
                .map_err(|e| format!("cannot read --out {}: {e}", root.display()))?
                .next()
                .is_none();
            if !empty && !marker.exists() {
                return Err(format!(
                    "--out {} holds files that reproduce did not write; refusing to overwrite them (choose an empty or new directory)",
                    root.display()
                ));
            }
        } else {
            fs::create_dir_all(root)
                .map_err(|e| format!("cannot create --out {}: {e}", root.display()))?;
        }
        let out = Self {
            root: root.to_path_buf(),
        };
        out.write(MARKER, b"written by `cargo xtask reproduce`\n")?;
        Ok(out)
    }

    /// The directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Write `bytes` to `name` inside the directory, atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, String> {
        let path = self.root.join(name);
        write_atomic(&path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        Ok(path)
    }
}

/// Write to `path.tmp-<pid>` then rename over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let file_name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no file name"))?
        .to_string_lossy()
        .into_owned();
    let tmp = path.with_file_name(format!(".{file_name}.tmp-{}", std::process::id()));
    let result = fs::write(&tmp, bytes).and_then(|()| fs::rename(&tmp, path));
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}
