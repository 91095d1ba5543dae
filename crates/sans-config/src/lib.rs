//! Configuration files for SANS: reading TOML with errors a person can act on.
//!
//! Every SANS file (field, scenario, sweep) is read through [`Source`], so every bad
//! input is reported the same way: the file, the line and column, the dotted key, what
//! was expected, and a suggestion for a near-miss name (`atract` -> `attract`).

mod error;
mod locate;
mod reader;
mod suggest;

pub use error::ConfigError;
pub use reader::TableReader;
pub use suggest::suggest;

use std::path::{Path, PathBuf};

/// The text of one configuration file and where it came from.
#[derive(Debug, Clone)]
pub struct Source {
    path: PathBuf,
    text: String,
}

impl Source {
    /// Reads a file; a missing or unreadable file is an error that names the path.
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        match std::fs::read_to_string(path) {
            Ok(text) => Ok(Self { path: path.to_path_buf(), text }),
            Err(err) => Err(ConfigError::new(path, format!("cannot read file: {err}"))),
        }
    }

    /// A source from text already in memory (generated scenarios, Python dictionaries).
    pub fn from_text(path: impl Into<PathBuf>, text: impl Into<String>) -> Self {
        Self { path: path.into(), text: text.into() }
    }

    /// The path the text came from.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The text itself.
    #[must_use]
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The folder that relative paths in this file are resolved against.
    #[must_use]
    pub fn dir(&self) -> &Path {
        self.path.parent().unwrap_or_else(|| Path::new(""))
    }

    /// Resolves a path written in this file relative to the file's folder.
    #[must_use]
    pub fn resolve(&self, written: &Path) -> PathBuf {
        if written.is_absolute() { written.to_path_buf() } else { self.dir().join(written) }
    }

    /// Parses the text as a TOML table; a syntax error names the line and column.
    pub fn table(&self) -> Result<toml::Table, ConfigError> {
        self.text.parse::<toml::Table>().map_err(|err| {
            let mut out = ConfigError::new(&self.path, err.message().trim().to_string());
            if let Some(span) = err.span() {
                let (line, column) = locate::line_column(&self.text, span.start);
                out = out.at(line, column);
            }
            out
        })
    }

    /// A reader of the whole file as a table.
    pub fn reader<'a>(&'a self, table: &'a toml::Table) -> TableReader<'a> {
        TableReader::new(self, "", table)
    }

    /// An error about the value of a dotted key (`swarm.count`, `behavior[1].gain`),
    /// located at that key's line when the key is written in the file.
    #[must_use]
    pub fn error(&self, key: &str, message: impl Into<String>) -> ConfigError {
        let mut out = ConfigError::new(&self.path, message).with_key(key);
        if let Some(offset) = locate::key_offset(&self.text, key) {
            let (line, column) = locate::line_column(&self.text, offset);
            out = out.at(line, column);
        }
        out
    }
}
