//! Typed reading of one TOML table, key by key, with located errors.

use std::collections::BTreeSet;

use toml::{Table, Value};

use crate::{ConfigError, Source, suggest};

/// Reads the keys of one table of a [`Source`], checking each value as it goes.
///
/// Every getter names its key, so an error points at that key's line. [`finish`]
/// then rejects any key that no getter asked for, with a suggestion among the keys
/// that were asked for: a typo never falls back to a default silently.
///
/// [`finish`]: TableReader::finish
pub struct TableReader<'a> {
    source: &'a Source,
    prefix: String,
    table: &'a Table,
    known: BTreeSet<String>,
}

impl<'a> TableReader<'a> {
    /// A reader of `table`, whose keys are written `prefix.key` in errors (`prefix`
    /// empty for the top level).
    pub fn new(source: &'a Source, prefix: impl Into<String>, table: &'a Table) -> Self {
        Self { source, prefix: prefix.into(), table, known: BTreeSet::new() }
    }

    /// The source file this table belongs to.
    #[must_use]
    pub fn source(&self) -> &'a Source {
        self.source
    }

    /// The dotted path of a key of this table.
    #[must_use]
    pub fn path_of(&self, key: &str) -> String {
        if self.prefix.is_empty() { key.to_string() } else { format!("{}.{key}", self.prefix) }
    }

    /// The dotted path of this table itself.
    #[must_use]
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// An error about one key of this table.
    #[must_use]
    pub fn error(&self, key: &str, message: impl Into<String>) -> ConfigError {
        self.source.error(&self.path_of(key), message)
    }

    /// An error about the table as a whole.
    #[must_use]
    pub fn table_error(&self, message: impl Into<String>) -> ConfigError {
        if self.prefix.is_empty() {
            ConfigError::new(self.source.path(), message)
        } else {
            self.source.error(&self.prefix, message)
        }
    }

    /// The keys written in this table, in table order.
    pub fn keys(&self) -> impl Iterator<Item = String> + use<'a> {
        self.table.keys().cloned().collect::<Vec<_>>().into_iter()
    }

    /// The raw value of a key without marking it known.
    pub fn raw_value(&self, key: &str) -> Option<&'a Value> {
        self.table.get(key)
    }

    /// Marks a key as known without reading it (read elsewhere).
    pub fn allow(&mut self, key: &str) {
        self.known.insert(key.to_string());
    }

    /// The raw value of a key, marking it known.
    pub fn raw(&mut self, key: &str) -> Option<&'a Value> {
        self.known.insert(key.to_string());
        self.table.get(key)
    }

    fn expect(&self, key: &str, what: &str, found: &Value) -> ConfigError {
        self.error(key, format!("expected {what}, found {}", describe(found)))
    }

    /// A finite number (an integer is taken as a number too).
    pub fn f64(&mut self, key: &str) -> Result<Option<f64>, ConfigError> {
        let Some(value) = self.raw(key) else { return Ok(None) };
        let x = match value {
            Value::Float(x) => *x,
            Value::Integer(i) => *i as f64,
            other => return Err(self.expect(key, "a number", other)),
        };
        if !x.is_finite() {
            return Err(self.error(key, format!("expected a finite number, found {}", crate::shown(x))));
        }
        Ok(Some(x))
    }

    /// A required finite number.
    pub fn req_f64(&mut self, key: &str) -> Result<f64, ConfigError> {
        self.f64(key)?.ok_or_else(|| self.missing(key, "a number"))
    }

    /// A finite number with a default.
    pub fn f64_or(&mut self, key: &str, default: f64) -> Result<f64, ConfigError> {
        Ok(self.f64(key)?.unwrap_or(default))
    }

    /// A number that must be greater than zero, with an optional default.
    pub fn positive(&mut self, key: &str, default: Option<f64>) -> Result<f64, ConfigError> {
        let Some(x) = self.f64(key)?.or(default) else {
            return Err(self.missing(key, "a number greater than 0"));
        };
        if x <= 0.0 {
            return Err(self.error(key, format!("expected a number greater than 0, found {}", crate::shown(x))));
        }
        Ok(x)
    }

    /// A number that must be zero or more, with a default.
    pub fn non_negative(&mut self, key: &str, default: f64) -> Result<f64, ConfigError> {
        let x = self.f64_or(key, default)?;
        if x < 0.0 {
            return Err(self.error(key, format!("expected a number of 0 or more, found {}", crate::shown(x))));
        }
        Ok(x)
    }

    /// A number from 0 to `max`, with a default (a spread, a time constant: past `max` it
    /// means nothing, and its arithmetic overflows).
    pub fn up_to(&mut self, key: &str, default: f64, max: f64) -> Result<f64, ConfigError> {
        let x = self.non_negative(key, default)?;
        if x > max {
            return Err(self
                .error(key, format!("expected a number from 0 to {}, found {}", crate::shown(max), crate::shown(x))));
        }
        Ok(x)
    }

    /// An integer of at least `min`, with an optional default.
    pub fn count(&mut self, key: &str, min: i64, default: Option<i64>) -> Result<i64, ConfigError> {
        let n = match (self.raw(key), default) {
            (Some(Value::Integer(i)), _) => *i,
            (Some(other), _) => return Err(self.expect(key, "a whole number", other)),
            (None, Some(d)) => d,
            (None, None) => return Err(self.missing(key, "a whole number")),
        };
        if n < min {
            return Err(self.error(key, format!("expected a whole number of at least {min}, found {n}")));
        }
        Ok(n)
    }

    /// A boolean with a default.
    pub fn bool_or(&mut self, key: &str, default: bool) -> Result<bool, ConfigError> {
        match self.raw(key) {
            None => Ok(default),
            Some(Value::Boolean(b)) => Ok(*b),
            Some(other) => Err(self.expect(key, "true or false", other)),
        }
    }

    /// A string.
    pub fn string(&mut self, key: &str) -> Result<Option<&'a str>, ConfigError> {
        match self.raw(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.as_str())),
            Some(other) => Err(self.expect(key, "a string", other)),
        }
    }

    /// A required string.
    pub fn req_string(&mut self, key: &str) -> Result<&'a str, ConfigError> {
        self.string(key)?.ok_or_else(|| self.missing(key, "a string"))
    }

    /// One of a fixed set of words, with a default; a near miss gets a suggestion.
    pub fn choice(
        &mut self,
        key: &str,
        options: &[&'static str],
        default: &'static str,
    ) -> Result<&'static str, ConfigError> {
        let Some(word) = self.string(key)? else { return Ok(default) };
        if let Some(found) = options.iter().find(|o| **o == word) {
            return Ok(found);
        }
        let list = options.iter().map(|o| format!("`{o}`")).collect::<Vec<_>>().join(", ");
        let hint = suggest(word, options.iter().copied()).map(|s| format!("; did you mean `{s}`?")).unwrap_or_default();
        Err(self.error(key, format!("unknown value `{word}`, expected one of {list}{hint}")))
    }

    /// A list of exactly `N` finite numbers.
    pub fn array<const N: usize>(&mut self, key: &str) -> Result<Option<[f64; N]>, ConfigError> {
        let Some(value) = self.raw(key) else { return Ok(None) };
        let items = self.numbers(key, value)?;
        let n = items.len();
        items.try_into().map(Some).map_err(|_| self.error(key, format!("expected a list of {N} numbers, found {n}")))
    }

    /// A required list of exactly `N` finite numbers.
    pub fn req_array<const N: usize>(&mut self, key: &str) -> Result<[f64; N], ConfigError> {
        self.array(key)?.ok_or_else(|| self.missing(key, &format!("a list of {N} numbers")))
    }

    /// A list of `[x, y]` pairs.
    pub fn points(&mut self, key: &str) -> Result<Option<Vec<[f64; 2]>>, ConfigError> {
        self.rows(key, "[x, y]")
    }

    /// A list of rows of exactly `N` finite numbers each, a row written as `row`
    /// (`"[t, x, y]"`) in the errors.
    pub fn rows<const N: usize>(&mut self, key: &str, row: &str) -> Result<Option<Vec<[f64; N]>>, ConfigError> {
        let Some(value) = self.raw(key) else { return Ok(None) };
        let Value::Array(items) = value else { return Err(self.expect(key, &format!("a list of {row} rows"), value)) };
        let mut out = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let key_i = format!("{key}[{i}]");
            let numbers = self.numbers(&key_i, item)?;
            let n = numbers.len();
            let numbers: [f64; N] =
                numbers.try_into().map_err(|_| self.error(&key_i, format!("expected {row}, found {n} numbers")))?;
            out.push(numbers);
        }
        Ok(Some(out))
    }

    /// A list of strings (file names, say), each written as `what` in the errors.
    pub fn strings(&mut self, key: &str, what: &str) -> Result<Option<Vec<&'a str>>, ConfigError> {
        let Some(value) = self.raw(key) else { return Ok(None) };
        let Value::Array(items) = value else { return Err(self.expect(key, &format!("a list of {what}s"), value)) };
        let mut out = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            match item {
                Value::String(s) => out.push(s.as_str()),
                other => return Err(self.expect(&format!("{key}[{i}]"), &format!("{what} (a string)"), other)),
            }
        }
        Ok(Some(out))
    }

    /// A list of finite numbers of any length.
    pub fn list(&mut self, key: &str) -> Result<Option<Vec<f64>>, ConfigError> {
        let Some(value) = self.raw(key) else { return Ok(None) };
        self.numbers(key, value).map(Some)
    }

    fn numbers(&self, key: &str, value: &Value) -> Result<Vec<f64>, ConfigError> {
        let Value::Array(items) = value else { return Err(self.expect(key, "a list of numbers", value)) };
        items
            .iter()
            .map(|item| match item {
                Value::Float(x) if x.is_finite() => Ok(*x),
                Value::Integer(i) => Ok(*i as f64),
                Value::Float(x) => Err(self.error(key, format!("expected finite numbers, found {x}"))),
                other => Err(self.expect(key, "a list of numbers", other)),
            })
            .collect()
    }

    /// A sub-table (`[swarm]`, or an inline `{ ... }`).
    pub fn table(&mut self, key: &str) -> Result<Option<TableReader<'a>>, ConfigError> {
        match self.raw(key) {
            None => Ok(None),
            Some(Value::Table(t)) => Ok(Some(TableReader::new(self.source, self.path_of(key), t))),
            Some(other) => Err(self.expect(key, "a table", other)),
        }
    }

    /// An array of tables (`[[behavior]]`), each with its own reader.
    pub fn tables(&mut self, key: &str) -> Result<Vec<TableReader<'a>>, ConfigError> {
        match self.raw(key) {
            None => Ok(Vec::new()),
            Some(Value::Array(items)) => items
                .iter()
                .enumerate()
                .map(|(i, item)| match item {
                    Value::Table(t) => Ok(TableReader::new(self.source, format!("{}[{i}]", self.path_of(key)), t)),
                    other => Err(self.expect(&format!("{key}[{i}]"), "a table", other)),
                })
                .collect(),
            Some(other) => Err(self.expect(key, "a list of tables", other)),
        }
    }

    /// A required key is absent; a near miss written instead is pointed at.
    fn missing(&self, key: &str, what: &str) -> ConfigError {
        let typo = self.table.keys().find(|k| !self.known.contains(*k) && suggest(k, [key]).is_some());
        match typo {
            Some(t) => self.error(
                t,
                format!("unknown key `{t}`; did you mean `{key}`? (`{}` is required: {what})", self.path_of(key)),
            ),
            None => self.table_error(format!("missing key `{}`: expected {what}", self.path_of(key))),
        }
    }

    /// Rejects every key that no getter asked for, suggesting the nearest known one.
    pub fn finish(self) -> Result<(), ConfigError> {
        for key in self.table.keys() {
            if !self.known.contains(key) {
                let nearest = suggest(key, self.known.iter().map(String::as_str));
                let hint = nearest.as_ref().map(|s| format!("; did you mean `{s}`?")).unwrap_or_default();
                let list = self.known.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ");
                return Err(self
                    .error(key, format!("unknown key `{key}` (known here: {list}){hint}"))
                    .unknown(nearest.map(str::to_string)));
            }
        }
        Ok(())
    }
}

fn describe(value: &Value) -> String {
    match value {
        Value::String(s) => format!("the string \"{s}\""),
        Value::Integer(i) => format!("the integer {i}"),
        Value::Float(x) => format!("the number {x}"),
        Value::Boolean(b) => format!("`{b}`"),
        Value::Datetime(d) => format!("the date {d}"),
        Value::Array(_) => "a list".to_string(),
        Value::Table(_) => "a table".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source(text: &str) -> (Source, Table) {
        let s = Source::from_text("test.toml", text);
        let t = s.table().unwrap();
        (s, t)
    }

    #[test]
    fn negative_count_names_the_line_and_key() {
        let (s, t) = source("[swarm]\ncount = -5\n");
        let mut r = TableReader::new(&s, "", &t);
        let mut swarm = r.table("swarm").unwrap().unwrap();
        let err = swarm.count("count", 1, None).unwrap_err();
        assert_eq!(err.line, Some(2));
        assert_eq!(err.key.as_deref(), Some("swarm.count"));
        assert!(err.to_string().contains("at least 1, found -5"), "{err}");
    }

    #[test]
    fn unknown_key_gets_a_suggestion() {
        let (s, t) = source("gain = 1.0\ngian = 2.0\n");
        let mut r = TableReader::new(&s, "behavior[0]", &t);
        r.f64_or("gain", 1.0).unwrap();
        let err = r.finish().unwrap_err();
        assert!(err.to_string().contains("did you mean `gain`?"), "{err}");
    }

    #[test]
    fn nan_is_refused() {
        let (s, t) = source("dt_s = nan\n");
        let mut r = TableReader::new(&s, "", &t);
        let err = r.positive("dt_s", Some(0.01)).unwrap_err();
        assert!(err.to_string().contains("finite"), "{err}");
        assert_eq!(err.line, Some(1));
    }
}
