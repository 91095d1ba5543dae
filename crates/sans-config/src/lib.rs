//! Configuration files for SANS: reading TOML with errors a person can act on.
//!
//! Every SANS file (field, scenario, sweep) is read through [`Source`], so every bad
//! input is reported the same way: the file, the line and column, the dotted key, what
//! was expected, and a suggestion for a near-miss name (`atract` -> `attract`).

mod error;
mod locate;
mod reader;
mod set;
mod suggest;

pub use error::{ConfigError, UnknownKey, one_line, shown};
pub use locate::{KeyError, Segment, key_offset, line_column, segments};
pub use reader::TableReader;
pub use set::{SetError, set_key};
pub use suggest::suggest;

use std::path::{Path, PathBuf};

/// The largest configuration file SANS reads: 64 MiB (a scenario that lists a million
/// starting positions is some 40 MB).
pub const MAX_FILE_BYTES: u64 = 64 << 20;

/// The text of one configuration file and where it came from.
#[derive(Debug, Clone)]
pub struct Source {
    path: PathBuf,
    text: String,
}

impl Source {
    /// Reads a file; a missing or unreadable file, a folder or device, or one over
    /// [`MAX_FILE_BYTES`] is an error that names the path.
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        match std::fs::metadata(path) {
            Ok(meta) if !meta.is_file() => {
                return Err(ConfigError::new(path, "expected a TOML file, found a folder, a device or a pipe"));
            }
            Ok(meta) if meta.len() > MAX_FILE_BYTES => {
                return Err(ConfigError::new(
                    path,
                    format!("the file is {} bytes, more than the {MAX_FILE_BYTES} a SANS file may have", meta.len()),
                ));
            }
            _ => {}
        }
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

    /// Parses the text as a TOML table; a syntax error names the line and column, and
    /// the key where the line has one, in SANS's words where the parser's are obscure.
    pub fn table(&self) -> Result<toml::Table, ConfigError> {
        self.text.parse::<toml::Table>().map_err(|err| {
            let message = err.message().trim();
            let Some(span) = err.span() else { return ConfigError::new(&self.path, message.to_string()) };
            let written = self.text.get(span.clone()).unwrap_or("").trim();
            let (line, column) = locate::line_column(&self.text, span.start);
            // A table header that does not parse (`[swarm`, `[swa rm]`, `[swarm]]`) has no
            // key to name, and the nearest key above it is another table's: name the
            // header. A line opening with `[` is a header when the text before it is
            // whole (not a line of an array written over several lines).
            let start = span.start.min(self.text.len());
            let line_start = self.text[..start].rfind('\n').map_or(0, |i| i + 1);
            let here = self.text[line_start..].lines().next().unwrap_or("").trim();
            if here.starts_with('[')
                && !message.starts_with("duplicate key")
                && self.text[..line_start].parse::<toml::Table>().is_ok()
            {
                return ConfigError::new(
                    &self.path,
                    format!(
                        "table header `{here}`: {message}; a header is `[name]` or `[[name]]` alone on its line, \
                         the name of letters, digits, `_` and `-` (or quoted), dotted for a subtable"
                    ),
                )
                .at(line, column);
            }
            let key = locate::key_at(&self.text, span.start);
            let is_table = self.text[span.start.min(self.text.len())..].trim_start().starts_with('[')
                || self.text[..span.start.min(self.text.len())].trim_end().ends_with('[');
            let message = if message.starts_with("duplicate key") {
                if is_table {
                    "this table is written twice: write each table once, with all its keys".to_string()
                } else {
                    "this key is written twice in its table: write each key once".to_string()
                }
            } else if message.contains("u64 value was too large")
                || message.contains("as i128")
                || message.contains("integer number overflowed")
            {
                format!("expected an integer from {} to {}, found `{written}`", i64::MIN, i64::MAX)
            } else if message.contains("floating-point number overflowed") {
                format!("expected a finite number (at most {:e} in size), found `{written}`", f64::MAX)
            } else {
                message.to_string()
            };
            let out = ConfigError::new(&self.path, message).at(line, column);
            match key {
                Some(key) => out.with_key(key),
                None => out,
            }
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
