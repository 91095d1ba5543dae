//! The `sans` command: run, validate and inspect SANS scenarios and fields.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    cli::main()
}
