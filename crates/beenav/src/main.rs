//! `beenav`: the command-line program of the beenav workspace.
//!
//! Subcommands live in `cmd_*.rs` modules, each with an `Args` struct and a
//! `run` function; add a variant to [`Command`] and a line to [`dispatch`].
//! Every error becomes one line on stderr (`beenav: <message>`) and exit
//! code 1; usage errors are clap's, with exit code 2.

mod cmd_align;
mod cmd_entropy;
mod cmd_flow;
mod cmd_navigate;
mod error;
mod flags;
mod io;

use clap::{Parser, Subcommand};
use error::CliError;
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

fn main() -> ExitCode {
    // A bug must still end in one line, not a backtrace.
    std::panic::set_hook(Box::new(|info| {
        let message = info.to_string().replace(['\n', '\r'], " ");
        eprintln!("beenav: internal error: {message}");
    }));
    let cli = Cli::parse();
    match dispatch(&cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            let message = error.to_string().replace(['\n', '\r'], " ");
            eprintln!("beenav: {message}");
            ExitCode::FAILURE
        }
    }
}
