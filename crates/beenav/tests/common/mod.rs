//! Helpers shared by the command-line tests: a fresh temp directory, running
//! the real binary, the one-line failure check, listing a directory.

#![allow(dead_code, clippy::unwrap_used)] // each test file uses a subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A fresh, unique directory under the system temp dir.
pub fn temp_dir(name: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "beenav-test-{}-{}-{name}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Run the real `beenav` with `args`.
pub fn beenav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_beenav"))
        .args(args)
        .output()
        .unwrap()
}

/// A path as `&str` for an argument list.
pub fn s(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// Exit 1 with one line on stderr starting `beenav: `, no panic; the line.
pub fn assert_clean_failure(output: &Output) -> String {
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.starts_with("beenav: "), "{stderr}");
    stderr
}

/// The sorted names in `dir`.
pub fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}
