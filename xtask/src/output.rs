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
            // Empty, or holding only another process's marker on its way in
            // (shards of one sweep may claim one directory at once).
            let empty = fs::read_dir(root)
                .map_err(|e| format!("cannot read --out {}: {e}", root.display()))?
                .filter_map(Result::ok)
                .all(|e| {
                    e.file_name()
                        .to_string_lossy()
                        .starts_with(&format!(".{MARKER}.tmp-"))
                });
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
        let marker = out.root.join(MARKER);
        if !marker.exists() {
            // another shard may write it at the same moment: fine if it is there
            if let Err(e) = out.write(MARKER, b"written by `cargo xtask reproduce`\n")
                && !marker.exists()
            {
                return Err(e);
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("xtask-output-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn claim_creates_a_new_directory_and_accepts_its_own_output_again() {
        let base = temp_dir("own");
        let root = base.join("nested/out");
        let out = OutDir::claim(&root).unwrap();
        out.write("table1.md", b"| a |\n").unwrap();
        drop(out);
        // a second run over its own earlier output is fine and overwrites it
        let again = OutDir::claim(&root).unwrap();
        again.write("table1.md", b"| b |\n").unwrap();
        assert_eq!(
            fs::read_to_string(root.join("table1.md")).unwrap(),
            "| b |\n"
        );
        assert_eq!(names(&root), [MARKER, "table1.md"]);
        fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn claim_accepts_an_empty_directory() {
        let root = temp_dir("empty");
        fs::create_dir_all(&root).unwrap();
        OutDir::claim(&root).unwrap();
        assert_eq!(names(&root), [MARKER]);
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn claim_refuses_unrelated_files_and_touches_nothing() {
        let root = temp_dir("foreign");
        fs::create_dir_all(&root).unwrap();
        fs::write(root.join("thesis.tex"), "precious").unwrap();
        let error = OutDir::claim(&root).err().unwrap();
        assert!(error.contains("did not write"), "{error}");
        assert!(error.contains(&root.display().to_string()), "{error}");
        assert_eq!(names(&root), ["thesis.tex"]);
        assert_eq!(
            fs::read_to_string(root.join("thesis.tex")).unwrap(),
            "precious"
        );
        // a file where the directory should be
        let file = root.join("thesis.tex");
        let error = OutDir::claim(&file).err().unwrap();
        assert!(error.contains("not a directory"), "{error}");
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_failed_atomic_write_leaves_no_partial_file() {
        let root = temp_dir("atomic");
        fs::create_dir_all(&root).unwrap();
        let path = root.join("figure.svg");
        fs::write(&path, "old figure").unwrap();
        // a directory where the temporary file should go makes the write fail
        let blocker = root.join(format!(".figure.svg.tmp-{}", std::process::id()));
        fs::create_dir(&blocker).unwrap();
        assert!(write_atomic(&path, b"new figure").is_err());
        assert_eq!(fs::read_to_string(&path).unwrap(), "old figure");
        fs::remove_dir(&blocker).unwrap();
        // the target in a vanished directory: an error and nothing written
        let gone = root.join("gone/figure.svg");
        assert!(write_atomic(&gone, b"x").is_err());
        assert!(!root.join("gone").exists());
        // a rename onto a directory fails and removes the temporary
        let occupied = root.join("occupied");
        fs::create_dir(&occupied).unwrap();
        fs::write(occupied.join("inside"), "x").unwrap();
        assert!(write_atomic(&occupied, b"data").is_err());
        assert_eq!(names(&root), ["figure.svg", "occupied"]);
        // and a successful write replaces the file whole
        write_atomic(&path, b"new figure").unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "new figure");
        assert_eq!(names(&root), ["figure.svg", "occupied"]);
        fs::remove_dir_all(&root).unwrap();
    }
}
