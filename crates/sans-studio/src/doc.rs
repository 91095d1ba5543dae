//! The scenario being set up: its text (edited key by key with `toml_edit`, so comments
//! and layout survive a save), the controls made from its keys, and the check `sans
//! validate` makes, whose message the page shows beside a bad value.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use sans_behavior::Registry;
use sans_config::Segment;
use sans_engine::{FieldCache, Scenario};
use toml_edit::{DocumentMut, Item, Value};

/// What `sans validate` checks of a scenario: the file (keys, values, the field it
/// names) and what a run needs (memory, neighbour lists); its message names the file,
/// the line and the key.
/// Fields come from `fields`, so an edit that keeps the field keeps its loaded grid and
/// cached extrema.
pub fn validate(path: &Path, text: &str, registry: &Registry, fields: &FieldCache) -> Result<Scenario, String> {
    let source = sans_config::Source::from_text(path, text);
    let table = source.table().map_err(|e| e.to_string())?;
    let s = Scenario::from_table_cached(source, &table, registry, fields).map_err(|e| e.to_string())?;
    sans_engine::resources::check(&s).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(s)
}

/// A scenario file open in the studio.
#[derive(Clone)]
pub struct Doc {
    /// Where it is (and is saved by default); its relative paths are read from there.
    pub path: PathBuf,
    /// Its text, edits applied.
    pub text: String,
    /// The scenario, when the text is valid.
    pub scenario: Option<Arc<Scenario>>,
    /// Why it is not, when it is not.
    pub error: Option<String>,
}

/// One control of the page: a key of the scenario with what it may hold.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Control {
    /// The dotted key, as sweeps write it (`swarm.count`, `behavior[0].gain`).
    pub key: String,
    /// The table it is in (`swarm`, `behavior[0]`; empty at the top).
    pub group: String,
    /// `number`, `integer`, `bool`, `choice`, `text` or `list` (a TOML array).
    pub kind: &'static str,
    /// Its value as the input shows it (a list as TOML).
    pub value: String,
    /// Its unit, from the key's name (spec: units are in the key names).
    pub unit: Option<&'static str>,
    /// The least value it may take.
    pub min: Option<f64>,
    /// The greatest.
    pub max: Option<f64>,
    /// A choice's options.
    pub choices: Vec<String>,
    /// Whether the file leaves the key out (the value shown is the spec's default).
    pub is_default: bool,
}

impl Doc {
    /// Reads and checks a scenario file.
    pub fn open(path: &Path, registry: &Registry, fields: &FieldCache) -> Result<Doc, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Doc::with_text(path, text, registry, fields))
    }

    /// A scenario from its text, checked.
    #[must_use]
    pub fn with_text(path: &Path, text: String, registry: &Registry, fields: &FieldCache) -> Doc {
        if sans_sweep::is_sweep_text(&text) {
            // A sweep file is checked as `sans sweep` reads it, from the file.
            let error = sans_sweep::SweepSpec::load(path).err().map(|e| e.to_string());
            return Doc { path: path.to_path_buf(), text, scenario: None, error };
        }
        let (scenario, error) = match validate(path, &text, registry, fields) {
            Ok(s) => (Some(Arc::new(s)), None),
            Err(e) => (None, Some(e)),
        };
        Doc { path: path.to_path_buf(), text, scenario, error }
    }

    /// The text with `key` set to `value` (as the input holds it), or why not.
    pub fn set(&self, key: &str, value: &str, kind: &str) -> Result<String, String> {
        let mut doc: DocumentMut = self.text.parse().map_err(|e| format!("{}: {e}", self.path.display()))?;
        let new = parse_value(value, kind);
        set_in(&mut doc, key, new)?;
        Ok(doc.to_string())
    }

    /// The controls of every key the text has, in file order.
    #[must_use]
    pub fn controls(&self, registry: &Registry) -> Vec<Control> {
        let Ok(doc) = self.text.parse::<DocumentMut>() else { return Vec::new() };
        let mut out = Vec::new();
        let kinds: Vec<String> = registry.kinds().map(str::to_string).collect();
        walk_table(doc.as_table(), "", &kinds, &mut out);
        add_defaults(&doc, &kinds, &mut out);
        out
    }
}

/// A value from the page: text for a text or a choice, TOML for anything else; what is
/// not TOML is set as text, so the check's own message says what was expected.
fn parse_value(value: &str, kind: &str) -> Value {
    if kind == "text" || kind == "choice" {
        return Value::from(value);
    }
    value.trim().parse().unwrap_or_else(|_| Value::from(value))
}

/// Sets `key` in `doc`, keeping the old value's comments; a missing last key is added
/// to its table.
fn set_in(doc: &mut DocumentMut, key: &str, mut new: Value) -> Result<(), String> {
    let segments = sans_config::segments(key).map_err(|e| e.to_string())?;
    let Some((Segment::Key(last), head)) = segments.split_last() else {
        return Err(format!("`{key}` must end in a key"));
    };
    let mut item: &mut Item = doc.as_item_mut();
    for (n, seg) in head.iter().enumerate() {
        let shown = || key_prefix(&segments[..=n]);
        item = match seg {
            Segment::Key(k) => item.get_mut(*k).ok_or_else(|| format!("`{}` is not in the scenario", shown()))?,
            Segment::Index(i) => item.get_mut(*i).ok_or_else(|| format!("`{}` is not in the scenario", shown()))?,
        };
    }
    if let Some(Item::Value(old)) = item.get_mut(*last) {
        *new.decor_mut() = old.decor().clone();
        *old = new;
        return Ok(());
    }
    let table = item.as_table_like_mut().ok_or_else(|| format!("`{key}`: its parent is not a table"))?;
    table.insert(last, Item::Value(new));
    Ok(())
}

fn key_prefix(segments: &[Segment<'_>]) -> String {
    let mut out = String::new();
    for s in segments {
        match s {
            Segment::Key(k) if out.is_empty() => out.push_str(k),
            Segment::Key(k) => {
                out.push('.');
                out.push_str(k);
            }
            Segment::Index(i) => {
                let _ = write!(out, "[{i}]");
            }
        }
    }
    out
}

/// Keys the spec gives a default, as controls where the file leaves them out: the top's,
/// `[swarm]`'s, and every behaviour's `gain` and `normalize`.
const DEFAULTS: [(&str, &str); 8] = [
    ("dt_s", "0.01"),
    ("seed", "0"),
    ("swarm.comm_range_m", "150.0"),
    ("swarm.avoid_range_m", "10.0"),
    ("swarm.avoid_gain", "1.0"),
    ("swarm.robot_radius_m", "0.5"),
    ("gain", "1.0"),
    ("normalize", "false"),
];

fn add_defaults(doc: &DocumentMut, kinds: &[String], out: &mut Vec<Control>) {
    if doc.get("sweep").is_some() {
        return;
    }
    let has = |out: &[Control], key: &str| out.iter().any(|c| c.key == key);
    let insert_after = |out: &mut Vec<Control>, group: &str, c: Control| {
        let at = out.iter().rposition(|o| o.group == group).map_or(out.len(), |i| i + 1);
        out.insert(at, c);
    };
    for (key, value) in &DEFAULTS[..6] {
        let (group, _) = key.rsplit_once('.').unwrap_or(("", key));
        if group == "swarm" && doc.get("swarm").is_none() || has(out, key) {
            continue;
        }
        let v: Value = value.parse().unwrap_or_else(|_| Value::from(*value));
        insert_after(out, group, Control { is_default: true, ..control(&v, key, group, kinds) });
    }
    let behaviors: Vec<String> =
        out.iter().filter(|c| leaf(&c.key) == "kind" && c.key.contains("behavior[")).map(|c| c.group.clone()).collect();
    for group in behaviors {
        for (name, value) in &DEFAULTS[6..] {
            let key = format!("{group}.{name}");
            if !has(out, &key) {
                let v: Value = value.parse().unwrap_or_else(|_| Value::from(*value));
                insert_after(out, &group, Control { is_default: true, ..control(&v, &key, &group, kinds) });
            }
        }
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() { key.to_string() } else { format!("{prefix}.{key}") }
}

fn walk_table(table: &dyn toml_edit::TableLike, prefix: &str, kinds: &[String], out: &mut Vec<Control>) {
    for (k, item) in table.iter() {
        let key = join(prefix, k);
        match item {
            Item::Table(t) => walk_table(t, &key, kinds, out),
            Item::ArrayOfTables(a) => {
                for (i, t) in a.iter().enumerate() {
                    walk_table(t, &format!("{key}[{i}]"), kinds, out);
                }
            }
            Item::Value(v) => walk_value(v, &key, prefix, kinds, out),
            Item::None => {}
        }
    }
}

fn walk_value(v: &Value, key: &str, group: &str, kinds: &[String], out: &mut Vec<Control>) {
    match v {
        Value::InlineTable(t) => walk_table(t, key, kinds, out),
        Value::Array(a) if !a.is_empty() && a.iter().all(Value::is_inline_table) => {
            for (i, t) in a.iter().enumerate() {
                if let Value::InlineTable(t) = t {
                    walk_table(t, &format!("{key}[{i}]"), kinds, out);
                }
            }
        }
        _ => out.push(control(v, key, group, kinds)),
    }
}

/// The last part of a key (`gain` of `behavior[0].gain`).
fn leaf(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

fn control(v: &Value, key: &str, group: &str, kinds: &[String]) -> Control {
    let name = leaf(key);
    let choices = choices(key, name, kinds);
    let (kind, value) = match v {
        Value::Integer(i) => ("integer", i.value().to_string()),
        Value::Float(f) => ("number", shown_float(*f.value())),
        Value::Boolean(b) => ("bool", b.value().to_string()),
        Value::String(s) if !choices.is_empty() => ("choice", s.value().clone()),
        Value::String(s) => ("text", s.value().clone()),
        other => {
            let mut bare = other.clone();
            bare.decor_mut().clear();
            ("list", bare.to_string().trim().to_string())
        }
    };
    let (min, max) = limits(key, name, kind);
    Control {
        key: key.to_string(),
        group: group.to_string(),
        kind,
        value,
        unit: unit(name),
        min,
        max,
        choices,
        is_default: false,
    }
}

/// A float as TOML writes it (always with a point or an exponent).
fn shown_float(f: f64) -> String {
    let s = format!("{f}");
    if s.contains(['.', 'e', 'E', 'n', 'i']) { s } else { format!("{s}.0") }
}

/// The unit a key's name carries.
fn unit(name: &str) -> Option<&'static str> {
    [("_radps", "rad/s"), ("_mps", "m/s"), ("_per_s", "1/s"), ("_rad", "rad"), ("_hz", "Hz"), ("_m", "m"), ("_s", "s")]
        .iter()
        .find(|(suffix, _)| name.ends_with(suffix))
        .map(|&(_, u)| u)
}

/// The options of a key that names one of a few things.
fn choices(key: &str, name: &str, kinds: &[String]) -> Vec<String> {
    let list = |xs: &[&str]| xs.iter().map(|x| (*x).to_string()).collect();
    let in_behavior = key.contains("behavior[");
    match name {
        "kind" if in_behavior => kinds.to_vec(),
        "kind" if key.starts_with("initial.") => list(&["circle", "manual", "random"]),
        "kind" if key.starts_with("obstacle[") => list(&["circle", "polygon"]),
        "model" if key.starts_with("robot.") => list(&["omnibot", "point"]),
        "mode" if key.starts_with("failures.") => list(&["silent", "static", "stuck"]),
        "turn" => list(&["left", "right"]),
        "record" if key.starts_with("sweep.") => list(&["none", "failures", "first-replica", "all"]),
        _ => Vec::new(),
    }
}

/// The range a key's value must lie in, where the spec fixes one.
fn limits(key: &str, name: &str, kind: &str) -> (Option<f64>, Option<f64>) {
    if kind != "number" && kind != "integer" {
        return (None, None);
    }
    if key == "swarm.count" || name == "replicas" {
        return (Some(1.0), None);
    }
    if name.ends_with("probability") || name == "steady_state_fraction" {
        return (Some(0.0), Some(1.0));
    }
    let non_negative =
        ["_m", "_s", "_mps", "_sd", "_radps", "_hz", "_steps", "_per_s"].iter().any(|s| name.ends_with(s))
            || ["count", "quantum", "speed_sd", "noise_sd"].contains(&name);
    if non_negative { (Some(0.0), None) } else { (None, None) }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "name = \"t\" # the name\nduration_s = 2.0\n\n[field]\npath = \"../../fields/complex.toml\"\n\n\
                        [swarm]\ncount = 5 # N\nspeed_mps = 45.0\n\n[[behavior]]\nkind = \"find_max\"\ngain = 1.0\n";

    fn doc() -> Doc {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("t.toml");
        Doc::with_text(&path, TEXT.to_string(), &Registry::builtin(), &FieldCache::default())
    }

    #[test]
    fn controls_follow_the_file_with_units_limits_and_choices() {
        let d = doc();
        assert!(d.error.is_none(), "{:?}", d.error);
        let controls = d.controls(&Registry::builtin());
        let keys: Vec<&str> = controls.iter().map(|c| c.key.as_str()).collect();
        let expected = [
            "name",
            "duration_s",
            "dt_s",
            "seed",
            "field.path",
            "swarm.count",
            "swarm.speed_mps",
            "swarm.comm_range_m",
            "swarm.avoid_range_m",
            "swarm.avoid_gain",
            "swarm.robot_radius_m",
            "behavior[0].kind",
            "behavior[0].gain",
            "behavior[0].normalize",
        ];
        assert_eq!(keys, expected, "the file's keys in its order, the spec's defaults of the others beside them");
        assert!(controls[2].is_default && !controls[1].is_default);
        assert_eq!((controls[2].value.as_str(), controls[13].value.as_str()), ("0.01", "false"));
        let count = &controls[5];
        assert_eq!(
            (count.kind, count.value.as_str(), count.min, count.group.as_str()),
            ("integer", "5", Some(1.0), "swarm")
        );
        assert_eq!(controls[6].unit, Some("m/s"));
        assert_eq!(controls[11].kind, "choice");
        assert!(controls[11].choices.iter().any(|c| c == "contour"));
    }

    #[test]
    fn a_set_keeps_comments_and_a_bad_value_gets_validates_message() {
        let d = doc();
        let text = d.set("swarm.count", "12", "integer").unwrap();
        assert!(text.contains("count = 12 # N"), "{text}");
        assert!(text.contains("# the name"));
        let twelve = Doc::with_text(&d.path, text, &Registry::builtin(), &FieldCache::default());
        assert_eq!(twelve.scenario.unwrap().swarm.count, 12);
        let bad = Doc::with_text(
            &d.path,
            d.set("swarm.count", "-3", "integer").unwrap(),
            &Registry::builtin(),
            &FieldCache::default(),
        );
        let message = bad.error.unwrap();
        assert!(message.contains("t.toml") && message.contains("count"), "{message}");
        let abc = Doc::with_text(
            &d.path,
            d.set("swarm.count", "abc", "integer").unwrap(),
            &Registry::builtin(),
            &FieldCache::default(),
        );
        assert!(abc.error.unwrap().contains("swarm.count"), "validate's message for a value that is not a number");
        assert!(d.set("behavior[3].gain", "1.0", "number").is_err(), "no such behaviour");
        let added = d.set("swarm.avoid_range_m", "4.0", "number").unwrap();
        assert!(added.contains("avoid_range_m = 4.0"));
        let dt = Doc::with_text(
            &d.path,
            d.set("dt_s", "0.02", "number").unwrap(),
            &Registry::builtin(),
            &FieldCache::default(),
        );
        assert_eq!(dt.scenario.unwrap().dt_s, 0.02, "a default key set is added to the file");
    }
}
