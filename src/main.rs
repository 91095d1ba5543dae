//! The `sans` command: run, validate and inspect SANS scenarios and fields.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    default_sigpipe();
    cli::main()
}

/// A closed pipe ends the command quietly, as it does any Unix tool (`sans field info
/// FIELD | head`): Rust's runtime ignores SIGPIPE, so each `println!` after the reader
/// left would panic instead.
#[cfg(unix)]
#[allow(unsafe_code, reason = "one libc call, before any other thread starts")]
fn default_sigpipe() {
    // SAFETY: `signal` with `SIG_DFL` is always valid, and nothing else runs yet.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn default_sigpipe() {}
