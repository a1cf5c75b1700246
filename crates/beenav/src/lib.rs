//! `beenav`: the command-line program of the beenav workspace, as a
//! library (the binary is `main.rs`, one line calling [`run`]).
//!
//! Subcommands live in `cmd_*.rs` modules, each with an `Args` struct and a
//! `run` function; add a variant to `Command` and a line to `dispatch`.
//! Every error becomes one line on stderr (`beenav: <message>`) and exit
//! code 1; usage errors are clap's, also reduced to one line, with exit
//! code 2. [`decode_and_transform`] is the decode-then-transform path of
//! `beenav entropy` on bytes in memory, for the fuzzer (`cargo xtask fuzz`).
//!
//! # Examples
//!
//! ```
//! use beenav::{Kind, decode_and_transform};
//!
//! let mut png = Vec::new();
//! image::GrayImage::from_fn(32, 32, |x, y| image::Luma([((x * 37 + y * 91) % 256) as u8]))
//!     .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
//! let plane = decode_and_transform(&png, Kind::Cei)?;
//! assert_eq!(plane.dimensions(), (20, 20)); // 32 − 4 − 8
//! // Garbage is an error, never a panic.
//! assert!(decode_and_transform(&png[..40], Kind::Cei).is_err());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod cmd_align;
mod cmd_entropy;
mod cmd_flow;
mod cmd_navigate;
pub mod error;
mod flags;
pub mod io;

use clap::{Parser, Subcommand};
pub use error::CliError;

/// Exit code of an estimate printed with status `unreliable`.
pub const UNRELIABLE_EXIT_CODE: u8 = 3;
pub use flags::Kind;
use std::ffi::OsString;
use std::process::ExitCode;

/// Bee-inspired visual navigation: entropy images, entropy flow, alignment.
#[derive(Debug, Parser)]
#[command(name = "beenav", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {
    /// Compute an image's intensity or contrast entropy image (or its luma
    /// plane) and write it as .png or .npy.
    Entropy(cmd_entropy::EntropyArgs),
    /// Compute the Lucas–Kanade flow field from a reference to a live image
    /// (on their CEI, IEI or luma planes) and write it as .csv or as a .png of
    /// arrows.
    Flow(cmd_flow::FlowArgs),
    /// Estimate the global affine motion from a reference to a live image and
    /// the live camera's pose offset; print it as text or one JSON object.
    Align(cmd_align::AlignArgs),
    /// Fly a navigation scenario (the paper preset or a TOML file) over a
    /// procedural or image map and report the final distance from the plan.
    Navigate(cmd_navigate::NavigateArgs),
}

/// Run one subcommand.
fn dispatch(command: &Command) -> Result<(), CliError> {
    match command {
        Command::Entropy(args) => cmd_entropy::run(args),
        Command::Flow(args) => cmd_flow::run(args),
        Command::Align(args) => cmd_align::run(args),
        Command::Navigate(args) => cmd_navigate::run(args),
    }
}

/// The parallelism for a `--threads` option: `None` → all cores, 1 →
/// sequential (`Par::Seq`), N → a global rayon pool of N threads.
pub(crate) fn parallelism(threads: Option<u16>) -> Result<entropy_image::Par, CliError> {
    let threads = match threads {
        Some(n) => usize::from(n),
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    if threads <= 1 {
        return Ok(entropy_image::Par::Seq);
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .map_err(|source| CliError::ThreadPool { threads, source })?;
    Ok(entropy_image::Par::Rayon(threads))
}

/// Decode `bytes` (any format the image crate reads, as [`io::load_luma`]
/// does for a file, within [`io::FUZZ_LIMITS`]) and apply the `kind`
/// transform with the default entropy parameters of `beenav entropy`,
/// sequentially: the path the fuzzer drives.
///
/// # Errors
/// [`CliError::Decode`] for bytes that are not a (complete) image,
/// [`CliError::Entropy`] when the transform rejects the decoded image
/// (never [`CliError::Spec`]: the defaults are valid).
pub fn decode_and_transform(bytes: &[u8], kind: Kind) -> Result<entropy_image::Plane, CliError> {
    let name = std::path::Path::new("<memory>");
    let plane = io::decode_luma(bytes, name, io::FUZZ_LIMITS)?;
    let spec = motion_model::AlignerSpec {
        transform: kind.into(),
        ..motion_model::AlignerSpec::default()
    };
    let transform = spec.transform().map_err(flags::spec_error)?;
    let mapped =
        cmd_flow::transform_image(transform.as_ref(), &plane, name, entropy_image::Par::Seq)?;
    Ok(mapped.plane)
}

/// A clap error as one line: its message without the `error: ` prefix, the
/// usage and the help hint, whitespace collapsed.
fn one_line(error: &clap::Error) -> String {
    let text = error.render().to_string();
    let message = text
        .split("\n\nUsage:")
        .next()
        .unwrap_or_default()
        .split("\n\nFor more information")
        .next()
        .unwrap_or_default();
    let message = message.strip_prefix("error: ").unwrap_or(message);
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The whole program: parse `args` (the first is the program name), run the
/// subcommand, print one line on stderr for any error. Exit code 0 on
/// success, 1 for a failed command, 2 for a usage error, 3 for an estimate
/// that was printed but is unreliable (`align`).
pub fn run<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    // A bug must still end in one line, not a backtrace.
    std::panic::set_hook(Box::new(|info| {
        let message = info.to_string().replace(['\n', '\r'], " ");
        eprintln!("beenav: internal error: {message}");
    }));
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(error) => {
            use clap::error::ErrorKind;
            if matches!(
                error.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                // Help and version go to stdout as clap formats them.
                let _ = error.print();
                return if error.use_stderr() {
                    ExitCode::from(2)
                } else {
                    ExitCode::SUCCESS
                };
            }
            eprintln!("beenav: {} (see --help)", one_line(&error));
            return ExitCode::from(2);
        }
    };
    match dispatch(&cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            let message = error.to_string().replace(['\n', '\r'], " ");
            eprintln!("beenav: {message}");
            if matches!(error, CliError::Unreliable { .. }) {
                ExitCode::from(UNRELIABLE_EXIT_CODE)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
