//! Setting a value at a dotted key (`swarm.count`, `behavior[1].buffer`) in a TOML
//! table: a sweep's overrides, a scenario's changes to its field file.

use toml::Value;

use crate::{KeyError, Segment};

/// A dotted key that does not fit the table it is set in.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SetError {
    /// The key does not parse.
    #[error(transparent)]
    Key(#[from] KeyError),
    /// The key is empty.
    #[error("empty key `{0}`")]
    Empty(String),
    /// The key ends in an index (`behavior[1]`): overrides set values, not whole tables.
    #[error("`{0}` must end in a key, not an index")]
    EndsInIndex(String),
    /// An index follows nothing (`[1].gain`).
    #[error("`{0}`: an index must follow a key")]
    LoneIndex(String),
    /// An index into something that is not a list.
    #[error("`{name}` is not a list (in `{key}`)")]
    NotAList {
        /// The value indexed.
        name: String,
        /// The whole key.
        key: String,
    },
    /// An index past the list's end.
    #[error("`{name}[{index}]` does not exist: there are {len} (in `{key}`)")]
    NoItem {
        /// The list.
        name: String,
        /// The index asked for.
        index: usize,
        /// The list's length.
        len: usize,
        /// The whole key.
        key: String,
    },
    /// A key under something that is not a table.
    #[error("`{name}` is not a table (in `{key}`)")]
    NotATable {
        /// The value.
        name: String,
        /// The whole key.
        key: String,
    },
}

/// Sets a dotted key (`swarm.count`, `behavior[1].buffer`, `sensor.noise_sd`), adding
/// the key, and the tables on its way, where the table leaves them out; returns whether
/// it added any. Whether an added key is one the file knows is for its reader to say.
pub fn set_key(table: &mut toml::Table, key: &str, value: Value) -> Result<bool, SetError> {
    let segments = crate::segments(key)?;
    let Some((Segment::Key(last), head)) = segments.split_last() else {
        return Err(if segments.is_empty() {
            SetError::Empty(key.to_string())
        } else {
            SetError::EndsInIndex(key.to_string())
        });
    };
    let mut t = table;
    let mut at = 0;
    let mut added = false;
    let named = |name: &str| (name.to_string(), key.to_string());
    while at < head.len() {
        let Segment::Key(name) = head[at] else { return Err(SetError::LoneIndex(key.to_string())) };
        if !t.contains_key(name) && !matches!(head.get(at + 1), Some(Segment::Index(_))) {
            t.insert(name.to_string(), Value::Table(toml::Table::new()));
            added = true;
        }
        let mut v = t.get_mut(name).ok_or_else(|| {
            let (name, key) = named(name);
            let index = match head.get(at + 1) {
                Some(Segment::Index(i)) => *i,
                _ => 0,
            };
            SetError::NoItem { name, index, len: 0, key }
        })?;
        at += 1;
        while let Some(&Segment::Index(index)) = head.get(at) {
            let Value::Array(items) = v else {
                let (name, key) = named(name);
                return Err(SetError::NotAList { name, key });
            };
            let len = items.len();
            v = items.get_mut(index).ok_or_else(|| {
                let (name, key) = named(name);
                SetError::NoItem { name, index, len, key }
            })?;
            at += 1;
        }
        let Value::Table(inner) = v else {
            let (name, key) = named(name);
            return Err(SetError::NotATable { name, key });
        };
        t = inner;
    }
    // A float key given a whole number stays a float.
    let value = match (t.get(*last), value) {
        (Some(Value::Float(_)), Value::Integer(i)) => Value::Float(i as f64),
        (_, v) => v,
    };
    added |= t.insert((*last).to_string(), value).is_none();
    Ok(added)
}
