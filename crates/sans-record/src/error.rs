use std::path::PathBuf;

/// A file could not be written (or, for plots of a finished run, read).
#[derive(Debug, thiserror::Error)]
#[error("cannot {} {}: {message}", if *reading { "read" } else { "write" }, path.display())]
pub struct RecordError {
    /// The file.
    pub path: PathBuf,
    /// Whether it was being read rather than written.
    pub reading: bool,
    /// What went wrong.
    pub message: String,
}

impl RecordError {
    pub(crate) fn new(path: &std::path::Path, err: impl std::fmt::Display) -> Self {
        Self::writing(path, err)
    }

    /// A file that could not be written.
    pub fn writing(path: &std::path::Path, err: impl std::fmt::Display) -> Self {
        Self { path: path.to_path_buf(), reading: false, message: err.to_string() }
    }

    /// A file that could not be read.
    pub(crate) fn reading(path: &std::path::Path, err: impl std::fmt::Display) -> Self {
        Self { reading: true, ..Self::new(path, err) }
    }
}
