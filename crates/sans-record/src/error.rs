use std::path::PathBuf;

/// A file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {message}", path.display())]
pub struct RecordError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

impl RecordError {
    pub(crate) fn new(path: &std::path::Path, err: impl std::fmt::Display) -> Self {
        Self { path: path.to_path_buf(), message: err.to_string() }
    }
}
