use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use clap::Args;
use sans::studio::{DEFAULT_PORT, Opening, Studio};

use super::{Failure, output};

/// `sans studio [PATH] [--port P]`.
#[derive(Debug, Args)]
pub struct StudioArgs {
    /// A scenario file (set up and ready to play), a sweep file (started), a run folder
    /// (replayed) or a sweep's folder (its plots); none: the page lists the project's.
    path: Option<PathBuf>,
    /// The port on 127.0.0.1 (0: any free port).
    #[arg(long, default_value_t = DEFAULT_PORT)]
    port: u16,
}

pub fn studio(args: &StudioArgs) -> Result<(), Failure> {
    let opening = match &args.path {
        Some(p) => Opening::of(p).map_err(|e| Failure::Input(e.to_string()))?,
        None => Opening::Nothing,
    };
    let project = std::env::current_dir().map_err(|e| Failure::Input(format!("the current folder: {e}")))?;
    let studio = Studio::bind(&project, opening, args.port, Box::new(|name: &str| output::default_dir(name)))
        .map_err(|e| Failure::Input(e.to_string()))?;
    println!("SANS studio: {} (loopback only; Ctrl-C to stop)", studio.url());
    let stop = AtomicBool::new(false);
    studio.serve(&stop).map_err(|e| Failure::Run(format!("the studio stopped: {e}")))
}
