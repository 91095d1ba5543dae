//! Finding where a key sits in a TOML text, for error messages.

use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// 1-based line and column (in characters) of a byte offset.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

/// One part of a dotted key: `behavior[1].gain` is `Key("behavior")`, `Index(1)`,
/// `Key("gain")`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Segment<'a> {
    /// A table's key.
    Key(&'a str),
    /// A list's item.
    Index(usize),
}

/// A dotted key that does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    /// `a..b`, `.a`, `a.`.
    #[error("`{key}`: an empty part")]
    EmptyPart {
        /// The key.
        key: String,
    },
    /// `a[x]`, `a[1`.
    #[error("`{key}`: `[{index}` is not an index")]
    NotAnIndex {
        /// The key.
        key: String,
        /// What follows the `[`.
        index: String,
    },
}

/// Splits a dotted key (`swarm.count`, `behavior[1].gain`) into its segments: the one
/// parser of the keys scenarios, sweeps and error messages name.
pub fn segments(key: &str) -> Result<Vec<Segment<'_>>, KeyError> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, rest) = part.find('[').map_or((part, ""), |i| (&part[..i], &part[i..]));
        if name.is_empty() && rest.is_empty() {
            return Err(KeyError::EmptyPart { key: key.to_string() });
        }
        if !name.is_empty() {
            out.push(Segment::Key(name));
        }
        for index in rest.split('[').filter(|s| !s.is_empty()) {
            let i = index
                .strip_suffix(']')
                .and_then(|i| i.parse().ok())
                .ok_or_else(|| KeyError::NotAnIndex { key: key.to_string(), index: index.to_string() })?;
            out.push(Segment::Index(i));
        }
    }
    Ok(out)
}

/// Byte offset of the key named by a dotted path, or of the deepest part of it that exists.
/// A key whose rest of the path is written as one quoted key (a sweep's `[sweep.vary]
/// "swarm.count" = [...]` for `sweep.vary.swarm.count`) is found there.
pub fn key_offset(text: &str, key: &str) -> Option<usize> {
    let root = DeTable::parse(text).ok()?;
    let segs = segments(key).ok()?;
    let mut table: &DeTable<'_> = root.get_ref();
    let mut found: Option<usize> = None;
    let mut value: Option<&Spanned<DeValue<'_>>> = None;
    for (n, &seg) in segs.iter().enumerate() {
        match seg {
            Segment::Key(name) => {
                if let Some(v) = value {
                    match v.get_ref() {
                        DeValue::Table(t) => table = t,
                        _ => return found,
                    }
                }
                let Some((k, v)) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name) else {
                    let rest = written(&segs[n..]);
                    let (k, _) = table.iter().find(|(k, _)| k.get_ref().as_ref() == rest)?;
                    return Some(k.span().start);
                };
                found = Some(k.span().start);
                value = Some(v);
            }
            Segment::Index(i) => {
                let v = value?;
                let DeValue::Array(items) = v.get_ref() else { return found };
                let item = items.get(i)?;
                found = Some(item.span().start);
                value = Some(item);
            }
        }
    }
    found
}

/// Segments written back as one dotted key: `behavior`, `1`, `buffer` as `behavior[1].buffer`.
fn written(segs: &[Segment<'_>]) -> String {
    let mut out = String::new();
    for seg in segs {
        match seg {
            Segment::Key(name) => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(name);
            }
            Segment::Index(i) => {
                out.push('[');
                out.push_str(&i.to_string());
                out.push(']');
            }
        }
    }
    out
}

/// A table header line (`[swarm]`, `[[behavior]]`, after a comment is cut): its dotted
/// name, and whether it is an array of tables.
fn header(line: &str) -> Option<(String, bool)> {
    let line = line.trim_start();
    let array = line.starts_with("[[");
    let inner = line.strip_prefix(if array { "[[" } else { "[" })?;
    let end = inner.find(']')?;
    // Nothing but a comment after it (a line of a multi-line array, `[1.0, 2.0],`, is
    // not a header), and a name of key characters.
    let rest = inner[end..].trim_start_matches(']').trim();
    let key_chars = |c: char| c.is_alphanumeric() || "_-.\"' ".contains(c);
    if !(rest.is_empty() || rest.starts_with('#'))
        || !inner[..end].chars().all(key_chars)
        || inner[..end].trim().is_empty()
    {
        return None;
    }
    let name: String =
        inner[..end].split('.').map(|p| p.trim().trim_matches(['"', '\''])).collect::<Vec<_>>().join(".");
    Some((name, array))
}

/// The key written at `key = ...` on a line, quotes dropped (`"swarm.count" = [..]` is
/// the key `swarm.count`).
fn assigned(line: &str) -> Option<String> {
    let line = line.trim_start();
    if line.starts_with('#') || line.starts_with('[') {
        return None;
    }
    let eq = line.find('=')?;
    let key: Vec<&str> = line[..eq].split('.').map(|p| p.trim().trim_matches(['"', '\''])).collect();
    (!key.iter().any(|p| p.is_empty())).then(|| key.join("."))
}

/// The dotted key (`swarm.count`, `behavior[1].gain`) whose line holds byte `offset`:
/// for a table header, the table; otherwise the key assigned on that line or, inside a
/// value written over several lines, on the nearest line above. Found from the text
/// alone, for errors in files that do not parse.
pub fn key_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let line_of = text[..offset].matches('\n').count();
    let lines: Vec<&str> = text.lines().collect();
    let here = lines.get(line_of).copied().unwrap_or("");
    // The table the line is in, with the index of an array of tables.
    let table_at = |upto: usize| -> Option<String> {
        let (at, (name, array)) =
            lines[..upto].iter().enumerate().rev().find_map(|(i, l)| header(l).map(|h| (i, h)))?;
        if !array {
            return Some(name);
        }
        let index = lines[..at].iter().filter(|l| header(l).is_some_and(|(n, a)| a && n == name)).count();
        Some(format!("{name}[{index}]"))
    };
    if header(here).is_some() {
        return table_at(line_of + 1);
    }
    let (at, key) = lines[..=line_of.min(lines.len().saturating_sub(1))]
        .iter()
        .enumerate()
        .rev()
        .take_while(|(_, l)| header(l).is_none())
        .find_map(|(i, l)| assigned(l).map(|k| (i, k)))?;
    Some(match table_at(at) {
        Some(table) => format!("{table}.{key}"),
        None => key,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_key_of_a_line_is_found_from_the_text() {
        let text = "name = 'a'\n[swarm]\ncount = 5\n[[behavior]]\nkind = 'goto'\n[[behavior]]\nkind = 'x'\npositions = [\n  [1.0, 2.0],\n]\n[sweep.vary]\n\"swarm.count\" = [1]\n";
        let at = |needle: &str| key_at(text, text.find(needle).unwrap());
        assert_eq!(at("name").as_deref(), Some("name"));
        assert_eq!(at("count = 5").as_deref(), Some("swarm.count"));
        assert_eq!(at("5").as_deref(), Some("swarm.count"));
        assert_eq!(at("'goto'").as_deref(), Some("behavior[0].kind"));
        assert_eq!(at("'x'").as_deref(), Some("behavior[1].kind"));
        assert_eq!(at("[1.0").as_deref(), Some("behavior[1].positions"));
        assert_eq!(at("[[behavior]]\nkind = 'x'").as_deref(), Some("behavior[1]"));
        assert_eq!(at("[sweep").as_deref(), Some("sweep.vary"));
        assert_eq!(at("[1]").as_deref(), Some("sweep.vary.swarm.count"));
    }

    const DOC: &str =
        "name = 'a'\n[swarm]\ncount = 5\n\n[[behavior]]\nkind = 'goto'\n\n[[behavior]]\nkind = 'attract'\ngain = 2.0\n";

    #[test]
    fn dotted_keys_split_into_keys_and_indices() {
        use Segment::{Index, Key};
        assert_eq!(segments("swarm.count"), Ok(vec![Key("swarm"), Key("count")]));
        assert_eq!(segments("behavior[1].gain"), Ok(vec![Key("behavior"), Index(1), Key("gain")]));
        assert_eq!(segments("a[0][2]"), Ok(vec![Key("a"), Index(0), Index(2)]));
        for bad in ["a..b", "a[x]", "a[1", ""] {
            assert!(segments(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn finds_nested_and_array_keys() {
        let off = key_offset(DOC, "swarm.count").unwrap();
        assert_eq!(line_column(DOC, off), (3, 1));
        let off = key_offset(DOC, "behavior[1].gain").unwrap();
        assert_eq!(line_column(DOC, off), (10, 1));
        assert!(key_offset(DOC, "swarm.nope").is_none());
    }
}
