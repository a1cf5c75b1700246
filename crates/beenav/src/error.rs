//! The program's one error type: lower errors wrapped with the file or
//! parameter they concern.

use std::path::PathBuf;

/// Everything that can make a subcommand fail.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CliError {
    /// An input file that cannot be opened.
    #[error("cannot open {path}: {source}")]
    Open {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An input file that is not a readable image.
    #[error("cannot read image {path}: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// Why.
        source: image::ImageError,
    },
    /// An output path whose extension names no supported format.
    #[error("unsupported output format for {path}: use .png or .npy")]
    UnknownExtension {
        /// The path.
        path: PathBuf,
    },
    /// An output file that cannot be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An image that cannot be encoded.
    #[error("cannot encode {path}: {source}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// Why.
        source: image::ImageError,
    },
    /// An entropy-image failure on a given input (including invalid
    /// parameters for that image).
    #[error("{kind} of {path}: {source}")]
    Entropy {
        /// The transform (`"cei"`, `"iei"`, `"identity"`).
        kind: &'static str,
        /// The input file.
        path: PathBuf,
        /// Why.
        source: entropy_image::EntropyError,
    },
    /// The thread pool could not be built.
    #[error("cannot start {threads} threads: {source}")]
    ThreadPool {
        /// Threads requested.
        threads: usize,
        /// Why.
        source: rayon::ThreadPoolBuildError,
    },
}
