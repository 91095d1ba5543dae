use std::path::PathBuf;

use sans_config::ConfigError;

/// Why a field could not be loaded or evaluated.
#[derive(Debug, thiserror::Error)]
pub enum FieldError {
    /// The field file itself is malformed (syntax, keys, values).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A grid file named by the field is missing, unreadable or corrupt.
    #[error("{}: {message}", path.display())]
    Grid {
        /// The grid file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
}
