//! `beenav`: the command-line program of the beenav workspace (the work is
//! in the library, `beenav::run`, so that tests and the fuzzer reach it).

fn main() -> std::process::ExitCode {
    beenav::run(std::env::args_os())
}
