use std::fmt;
use std::path::{Path, PathBuf};

/// A problem with a configuration file: where it is and what was expected.
///
/// Displays as `path:line:column: key `k`: message`, the form editors and terminals
/// turn into a link.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct ConfigError {
    /// The file that holds the problem.
    pub path: PathBuf,
    /// 1-based line, when the problem can be pinned to one.
    pub line: Option<usize>,
    /// 1-based column, with `line`.
    pub column: Option<usize>,
    /// The dotted key (`swarm.count`, `behavior[0].kind`), when one is at fault.
    pub key: Option<String>,
    /// What is wrong and what was expected.
    pub message: String,
    /// Set when the key is one the table does not know (a typo, or a key of another
    /// table).
    pub unknown_key: Option<Box<UnknownKey>>,
}

/// A key its table does not know.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownKey {
    /// The nearest known key, if any is near.
    pub nearest: Option<String>,
}

impl ConfigError {
    /// An error about a file as a whole.
    pub fn new(path: &Path, message: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            line: None,
            column: None,
            key: None,
            message: message.into(),
            unknown_key: None,
        }
    }

    /// Pins the error to a line and column.
    #[must_use]
    pub fn at(mut self, line: usize, column: usize) -> Self {
        self.line = Some(line);
        self.column = Some(column);
        self
    }

    /// Marks the key as unknown, with the nearest known one.
    #[must_use]
    pub fn unknown(mut self, nearest: Option<String>) -> Self {
        self.unknown_key = Some(Box::new(UnknownKey { nearest }));
        self
    }

    /// Names the key at fault.
    #[must_use]
    pub fn with_key(mut self, key: impl Into<String>) -> Self {
        self.key = Some(key.into());
        self
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", one_line(&self.path.display().to_string()))?;
        if let (Some(line), Some(column)) = (self.line, self.column) {
            write!(f, ":{line}:{column}")?;
        }
        write!(f, ": ")?;
        if let Some(key) = &self.key {
            write!(f, "key `{}`: ", one_line(key))?;
        }
        write!(f, "{}", one_line(&self.message))
    }
}

/// A number as an error message shows it: as written for everyday magnitudes, in
/// scientific notation past 1e15 or below 1e-5 (`1e300`, not three hundred digits).
#[must_use]
pub fn shown(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-5..1e15).contains(&x.abs()) { format!("{x:e}") } else { format!("{x}") }
}

/// `text` on one line, safe for a terminal: every control character (a newline, a
/// carriage return, a terminal escape) written as its escape (`\n`, `\r`, `\u{1b}`), so
/// what a user wrote can neither split an error nor drive the terminal.
#[must_use]
pub fn one_line(text: &str) -> std::borrow::Cow<'_, str> {
    if !text.chars().any(char::is_control) {
        return std::borrow::Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    std::borrow::Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped_and_nothing_else() {
        assert_eq!(one_line("a\nb\rc\u{1b}[31md\te"), "a\\nb\\rc\\u{1b}[31md\\te");
        assert_eq!(one_line("plain, même ümlauts"), "plain, même ümlauts");
        let e = ConfigError::new(Path::new("x.toml"), "unknown kind `a\nerror: forged`");
        assert_eq!(e.to_string(), "x.toml: unknown kind `a\\nerror: forged`");
    }

    #[test]
    fn numbers_are_shown_short() {
        assert_eq!(shown(1e300), "1e300");
        assert_eq!(shown(-2.5e-300), "-2.5e-300");
        assert_eq!(
            (shown(0.25), shown(0.0), shown(1000.0), shown(-3.0)),
            ("0.25".into(), "0".into(), "1000".into(), "-3".into())
        );
    }
}
