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

/// Splits `behavior[1].gain` into `["behavior", "[1]", "gain"]`-like segments.
enum Segment<'a> {
    Key(&'a str),
    Index(usize),
}

fn segments(key: &str) -> Option<Vec<Segment<'_>>> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !name.is_empty() {
            out.push(Segment::Key(name));
        }
        for index in rest.split('[').filter(|s| !s.is_empty()) {
            out.push(Segment::Index(index.trim_end_matches(']').parse().ok()?));
        }
    }
    Some(out)
}

/// Byte offset of the key named by a dotted path, or of the deepest part of it that exists.
pub fn key_offset(text: &str, key: &str) -> Option<usize> {
    let root = DeTable::parse(text).ok()?;
    let segs = segments(key)?;
    let mut table: &DeTable<'_> = root.get_ref();
    let mut found: Option<usize> = None;
    let mut value: Option<&Spanned<DeValue<'_>>> = None;
    for seg in segs {
        match seg {
            Segment::Key(name) => {
                if let Some(v) = value {
                    match v.get_ref() {
                        DeValue::Table(t) => table = t,
                        _ => return found,
                    }
                }
                let (k, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str =
        "name = 'a'\n[swarm]\ncount = 5\n\n[[behavior]]\nkind = 'goto'\n\n[[behavior]]\nkind = 'attract'\ngain = 2.0\n";

    #[test]
    fn finds_nested_and_array_keys() {
        let off = key_offset(DOC, "swarm.count").unwrap();
        assert_eq!(line_column(DOC, off), (3, 1));
        let off = key_offset(DOC, "behavior[1].gain").unwrap();
        assert_eq!(line_column(DOC, off), (10, 1));
        assert!(key_offset(DOC, "swarm.nope").is_none());
    }
}
