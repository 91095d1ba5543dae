use std::path::PathBuf;

use sans_config::ConfigError;

/// Why a sweep could not run or finish its outputs.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file, or a base scenario under an override, is unusable (nothing ran).
    #[error("{0}")]
    Input(String),
    /// A sweep file problem with its location.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The sweep was asked to stop (Ctrl-C); the finished rows are in the journal,
    /// so `--resume` carries on from them.
    #[error("interrupted after {done} of {runs} runs")]
    Interrupted {
        /// Runs finished (journalled).
        done: usize,
        /// Runs in the sweep (or shard).
        runs: usize,
    },
    /// Outputs could not be written (a full disk) partway through: the runs whose rows
    /// are in the journal are kept, the others are redone by `--resume`.
    #[error("{error}: {done} of {runs} runs are done; make room and run it again with --resume to do the rest")]
    Unwritten {
        /// The first write that failed.
        error: Box<SweepError>,
        /// Runs whose rows are in the journal.
        done: usize,
        /// Runs in the sweep (or shard).
        runs: usize,
    },
    /// An output folder or file could not be written.
    #[error("{}: {message}", path.display())]
    Output {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl SweepError {
    pub(crate) fn output(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        SweepError::Output { path: path.to_path_buf(), message: e.to_string() }
    }
}
