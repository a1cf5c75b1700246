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
    /// A directory where an input file is expected.
    #[error("{path} is a directory, not a file")]
    NotAFile {
        /// The path.
        path: PathBuf,
    },
    /// An input file of zero bytes.
    #[error("{path} is empty (0 bytes)")]
    EmptyFile {
        /// The file.
        path: PathBuf,
    },
    /// A `.npy` input that is malformed or not a 2-D float array.
    #[error("cannot read array {path}: {why}")]
    Npy {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// A NaN or infinite value in a `.npy` input.
    #[error("{path}: value {value} at pixel ({x}, {y}) (column, row) is not a finite float32")]
    NonFiniteInput {
        /// The file.
        path: PathBuf,
        /// Column.
        x: u32,
        /// Row.
        y: u32,
        /// The value (or the float64 value that does not fit a float32).
        value: f64,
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
    #[error("unsupported output format for {path}: use {expected}")]
    UnknownExtension {
        /// The path.
        path: PathBuf,
        /// The extensions this command writes.
        expected: &'static str,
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
    /// Reference and live images of different sizes.
    #[error(
        "images differ in size: {reference} is {reference_w}x{reference_h}, {live} is {live_w}x{live_h}"
    )]
    SizeMismatch {
        /// The reference file.
        reference: PathBuf,
        /// Its width.
        reference_w: u32,
        /// Its height.
        reference_h: u32,
        /// The live file.
        live: PathBuf,
        /// Its width.
        live_w: u32,
        /// Its height.
        live_h: u32,
    },
    /// An image with one value everywhere: no motion can be measured.
    #[error("{path} is a constant image (every sample {value}): no texture to measure motion from")]
    ConstantImage {
        /// The file.
        path: PathBuf,
        /// Its one value, in [0, 1] for 8- and 16-bit images.
        value: f32,
    },
    /// A method parameter outside its domain that no flag of this command
    /// sets (a flag's is [`CliError::InvalidArgument`]).
    #[error("{source}")]
    Spec {
        /// Which field of the aligner spec, and what is allowed.
        source: Box<motion_model::MotionError>,
    },
    /// The flow estimator failed on a pair.
    #[error("flow from {reference} to {live}: {source}")]
    Flow {
        /// The reference file.
        reference: PathBuf,
        /// The live file.
        live: PathBuf,
        /// Why.
        source: Box<entropy_flow::FlowError>,
    },
    /// The alignment failed on a pair.
    #[error("aligning {reference} to {live}: {source}")]
    Align {
        /// The reference file.
        reference: PathBuf,
        /// The live file.
        live: PathBuf,
        /// Why.
        source: Box<motion_model::MotionError>,
    },
    /// The pose offset could not be derived from the affine.
    #[error("pose offset of {live} against {reference}: {source}")]
    Pose {
        /// The reference file.
        reference: PathBuf,
        /// The live file.
        live: PathBuf,
        /// Why.
        source: Box<motion_model::MotionError>,
    },
    /// A computed value that is NaN or infinite (never printed).
    #[error("non-finite result {what} = {value} for {reference} and {live}")]
    NonFinite {
        /// Which value.
        what: &'static str,
        /// The value.
        value: f64,
        /// The reference file.
        reference: PathBuf,
        /// The live file.
        live: PathBuf,
    },
    /// The estimate was computed and printed but did not pass the
    /// assessment (status `unreliable`): exit code 3.
    #[error("unreliable estimate: {reason}")]
    Unreliable {
        /// Why, in a few words (`low correlation: zncc 0.120, …`).
        reason: String,
    },
    /// Options that cannot be combined.
    #[error("{what}")]
    Incompatible {
        /// What cannot be combined, and what to do instead.
        what: &'static str,
    },
    /// A flag value outside its domain.
    #[error("invalid {flag} {value}: {why}")]
    InvalidArgument {
        /// The flag.
        flag: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        why: String,
    },
    /// A scenario file that does not parse or validate.
    #[error("scenario {path}: {source}")]
    Scenario {
        /// The file.
        path: PathBuf,
        /// Why.
        source: Box<nav_sim::NavError>,
    },
    /// A scenario file that does not parse or validate, at a known line.
    #[error("scenario {path} line {line}: {message} (at `{source_line}`)")]
    ScenarioAt {
        /// The file.
        path: PathBuf,
        /// Line number, from 1.
        line: usize,
        /// The text of that line, trimmed.
        source_line: String,
        /// What is wrong (names the key).
        message: String,
    },
    /// A navigation failure outside any one file.
    #[error("{what}: {source}")]
    Nav {
        /// What was being done.
        what: &'static str,
        /// Why.
        source: Box<nav_sim::NavError>,
    },
    /// A map or world raster that cannot be read (GeoTIFF decoding, a bad
    /// GeoTIFF tag, a band out of range, no ground sampling).
    #[error("cannot read image {path}: {reason}")]
    Raster {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// An image that cannot be a map.
    #[error("map {path}: {source}")]
    Map {
        /// The file.
        path: PathBuf,
        /// Why.
        source: Box<nav_scene::SceneError>,
    },
    /// A navigation result that is not a finite number (never printed).
    #[error("non-finite navigation result: {what} = {value}")]
    NonFiniteNavigation {
        /// Which value.
        what: &'static str,
        /// The value.
        value: f64,
    },
}
