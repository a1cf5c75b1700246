//! Developer tasks, run as `cargo xtask <task>` (see `.cargo/config.toml`).

mod output;
mod plot;
mod stats;

use std::process::ExitCode;

fn usage() -> &'static str {
    "usage: cargo xtask reproduce [--quick] [--runs N] [--threads N] [--out DIR]"
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("reproduce") => {
            println!("beenav reproduce: the navigation pipeline is not built yet.");
            println!("Available so far: the workspace skeleton.");
            ExitCode::SUCCESS
        }
        Some("-h" | "--help") | None => {
            println!("{}", usage());
            ExitCode::SUCCESS
        }
        Some(other) => {
            eprintln!("xtask: unknown task `{other}`; {}", usage());
            ExitCode::from(2)
        }
    }
}
