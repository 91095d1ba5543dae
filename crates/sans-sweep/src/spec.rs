//! Sweep files (`scenarios/*.toml` with a `[sweep]` table, spec/files.md).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sans_config::{Source, TableReader};
use toml::Value;

use crate::SweepError;

/// Which runs keep a recording (`runs/<id>/`: scenario.toml, samples.csv, run.mcap).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordPolicy {
    /// None (failed runs still keep their scenario.toml).
    None,
    /// Failed runs only.
    Failures,
    /// Replica 0 of every point, and failed runs.
    FirstReplica,
    /// Every run.
    All,
}

/// A per-run random value of a key.
#[derive(Debug, Clone, PartialEq)]
pub enum Draw {
    /// Uniform in `[lo, hi)` per component (one pair: a number; several: a list).
    Uniform(Vec<(f64, f64)>),
    /// Normal with mean and standard deviation.
    Normal(f64, f64),
}

/// One base scenario of a sweep.
#[derive(Debug, Clone)]
pub struct Base {
    /// Its name in run ids and runs.csv: the file's stem.
    pub name: String,
    /// The file.
    pub path: PathBuf,
    /// Its text, for error locations.
    pub source: Source,
    /// Its table, before overrides.
    pub table: toml::Table,
}

/// A sweep, read and checked.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// `name`.
    pub name: String,
    /// The sweep file.
    pub source: Source,
    /// `[sweep] base`, in order: a grid dimension of its own.
    pub bases: Vec<Base>,
    /// Runs per grid point.
    pub replicas: usize,
    /// The sweep seed every run's seed derives from.
    pub seed: u64,
    /// Which runs are recorded.
    pub record: RecordPolicy,
    /// Keep every this-many-th sample in recordings; default 10.
    pub record_every: usize,
    /// Grid dimensions: key and its values, in key order.
    pub grid: Vec<(String, Vec<Value>)>,
    /// Per-run draws: key and distribution, in key order.
    pub draws: Vec<(String, Draw)>,
    /// Fixed overrides of every base (`[sweep.set]`, then `--set key=value`), applied
    /// before the grid.
    pub set: Vec<(String, Value)>,
    /// Fixed overrides of one base (`[sweep.base_set.<base>]`), by base index.
    pub base_set: Vec<(usize, String, Value)>,
    /// Overrides from the command line (`--set key=value`), applied after the file's.
    pub cli_set: Vec<(String, Value)>,
}

const RECORD: [&str; 4] = ["none", "failures", "first-replica", "all"];

/// The most values one varied key may take (a `{ from, to, step }` range included).
pub const MAX_VALUES_PER_KEY: usize = 1_000_000;
/// The most runs one sweep may have: its whole plan is made before any run.
pub const MAX_RUNS: usize = 10_000_000;

impl SweepSpec {
    /// Reads and checks a sweep file; bases are read relative to it.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let source = Source::read(path)?;
        let table = source.table()?;
        let mut r = source.reader(&table);
        let name = r.string("name")?.unwrap_or("sweep").to_string();
        let Some(mut s) = r.table("sweep")? else {
            return Err(r
                .table_error("missing table [sweep]: this is a scenario, not a sweep (run it with `sans run`)")
                .into());
        };
        let bases = read_bases(&mut s)?;
        let replicas = s.count("replicas", 1, Some(1))? as usize;
        let seed = s.count("seed", 0, Some(0))? as u64;
        let record = match s.choice("record", &RECORD, "first-replica")? {
            "none" => RecordPolicy::None,
            "failures" => RecordPolicy::Failures,
            "all" => RecordPolicy::All,
            _ => RecordPolicy::FirstReplica,
        };
        let record_every = s.count("record_every", 1, Some(10))? as usize;
        let (grid, draws) = match s.table("vary")? {
            Some(v) => read_vary(v)?,
            None => (Vec::new(), Vec::new()),
        };
        let set = match s.table("set")? {
            Some(t) => {
                let mut out = Vec::new();
                for k in t.keys() {
                    refuse_seed(&t, &k)?;
                    match t.raw_value(&k) {
                        Some(Value::Table(_)) => {
                            return Err(t
                                .error(&k, "expected a value; quote a dotted key: \"swarm.count\" = 5")
                                .into());
                        }
                        Some(v) => out.push((k, v.clone())),
                        None => {}
                    }
                }
                out
            }
            None => Vec::new(),
        };
        let mut base_set = Vec::new();
        if let Some(mut per) = s.table("base_set")? {
            for name in per.keys() {
                let Some(b) = bases.iter().position(|b| b.name == name) else {
                    let names: Vec<&str> = bases.iter().map(|b| b.name.as_str()).collect();
                    return Err(per
                        .error(&name, format!("`{name}` is not a base of this sweep (bases: {})", names.join(", ")))
                        .into());
                };
                if let Some(t) = per.table(&name)? {
                    for k in t.keys() {
                        refuse_seed(&t, &k)?;
                        if let Some(v) = t.raw_value(&k) {
                            base_set.push((b, k, v.clone()));
                        }
                    }
                }
            }
            per.finish()?;
        }
        // The whole plan is made before any run: refuse one that would not fit.
        let runs =
            grid.iter().try_fold(replicas.saturating_mul(bases.len()), |n, (_, values)| n.checked_mul(values.len()));
        if runs.is_none_or(|n| n > MAX_RUNS) {
            let points: f64 = grid.iter().map(|(_, v)| v.len() as f64).product();
            let total = bases.len() as f64 * replicas as f64 * points;
            return Err(s
                .error(
                    if points <= 1.0 { "replicas" } else { "vary" },
                    format!("this sweep has {total:.3e} runs, more than the {MAX_RUNS} one sweep may have (its plan is made before any run): split it into several sweeps"),
                )
                .into());
        }
        s.finish()?;
        r.finish()?;
        Ok(Self {
            name,
            source,
            bases,
            replicas,
            seed,
            record,
            record_every,
            grid,
            draws,
            set,
            base_set,
            cli_set: Vec::new(),
        })
    }

    /// The line and column where the sweep file writes the override `key` (in
    /// `[sweep.vary]`, `[sweep.set]` or, for the base named `base`, `[sweep.base_set]`,
    /// looked for in that order); `None` where the file does not write it (a `--set`).
    #[must_use]
    pub fn key_location(&self, key: &str, base: &str) -> Option<(usize, usize)> {
        let text = self.source.text();
        let quoted = |table: &str| sans_config::key_offset(text, &format!("{table}.{key}"));
        let offset = quoted("sweep.vary")
            .filter(|_| self.grid.iter().any(|(k, _)| k == key) || self.draws.iter().any(|(k, _)| k == key))
            .or_else(|| quoted("sweep.set").filter(|_| self.set.iter().any(|(k, _)| k == key)))
            .or_else(|| quoted(&format!("sweep.base_set.{base}")))?;
        Some(sans_config::line_column(text, offset))
    }

    /// Every varied key: grid keys, then draw keys.
    pub fn varied_keys(&self) -> Vec<String> {
        self.grid.iter().map(|(k, _)| k.clone()).chain(self.draws.iter().map(|(k, _)| k.clone())).collect()
    }

    /// Adds an override of every base from outside the file (`--set key=value`, Python's
    /// `set`), applied after the file's; `seed` is refused ([`SEED_IS_DERIVED`]).
    pub fn set_override(&mut self, key: &str, value: Value) -> Result<(), crate::plan::OverrideError> {
        if key == "seed" {
            return Err(crate::plan::OverrideError::Seed);
        }
        self.cli_set.push((key.to_string(), value));
        Ok(())
    }

    /// Grid points per base: the product of the grid dimensions' lengths.
    pub fn points(&self) -> usize {
        self.grid.iter().map(|(_, v)| v.len()).product()
    }

    /// Sets the replicas per point (`--replicas`, Python's `replicas=`), held to the
    /// file's own limits: at least 1, and at most [`MAX_RUNS`] runs in all.
    ///
    /// # Errors
    /// What is wrong with `replicas`, with the figures.
    pub fn set_replicas(&mut self, replicas: usize) -> Result<(), String> {
        if replicas == 0 {
            return Err("expected a whole number of at least 1, found 0".to_string());
        }
        let runs = replicas.checked_mul(self.bases.len()).and_then(|n| n.checked_mul(self.points()));
        if runs.is_none_or(|n| n > MAX_RUNS) {
            let total = replicas as f64 * self.bases.len() as f64 * self.points() as f64;
            return Err(format!(
                "{replicas} replicas make {total:.3e} runs, more than the {MAX_RUNS} one sweep may have (its plan is made before any run): split it into several sweeps"
            ));
        }
        self.replicas = replicas;
        Ok(())
    }

    /// The sweep's identity for shards and resumption: its text, its bases' texts and
    /// the overrides.
    pub fn fingerprint(&self) -> String {
        let mut text = self.source.text().to_string();
        for b in &self.bases {
            text.push_str(b.source.text());
        }
        for (k, v) in &self.set {
            let _ = writeln!(text, "{k}={v}");
        }
        for (b, k, v) in &self.base_set {
            let _ = writeln!(text, "{b}:{k}={v}");
        }
        for (k, v) in &self.cli_set {
            let _ = writeln!(text, "cli:{k}={v}");
        }
        format!("{:016x}", crate::plan::fnv1a(text.as_bytes()))
    }
}

fn read_bases(s: &mut TableReader<'_>) -> Result<Vec<Base>, SweepError> {
    let key = s.path_of("base");
    let written: Vec<String> = match s.raw("base") {
        Some(Value::String(one)) => vec![one.clone()],
        Some(Value::Array(items)) => items
            .iter()
            .map(|v| {
                v.as_str().map(str::to_string).ok_or_else(|| s.error("base", "expected a list of scenario file names"))
            })
            .collect::<Result<_, _>>()?,
        Some(_) => return Err(s.error("base", "expected a scenario file name or a list of them").into()),
        None => return Err(s.table_error(format!("missing key `{key}`: expected a list of scenario files")).into()),
    };
    if written.is_empty() {
        return Err(s.error("base", "expected at least one scenario file").into());
    }
    let mut bases = Vec::new();
    for w in written {
        let path = s.source().resolve(Path::new(&w));
        if !path.exists() {
            return Err(s.error("base", format!("scenario file {} does not exist", path.display())).into());
        }
        if !path.is_file() {
            return Err(s
                .error("base", format!("{} is a folder or a device: expected a scenario file", path.display()))
                .into());
        }
        let source = Source::read(&path)?;
        let table = source.table()?;
        if table.contains_key("sweep") {
            return Err(s
                .error(
                    "base",
                    format!("{} is a sweep file (it has a [sweep] table): expected a scenario", path.display()),
                )
                .into());
        }
        let name = path.file_stem().map_or_else(|| w.clone(), |n| n.to_string_lossy().into_owned());
        if bases.iter().any(|b: &Base| b.name == name) {
            return Err(s.error("base", format!("two bases are named `{name}`")).into());
        }
        bases.push(Base { name, path, source, table });
    }
    Ok(bases)
}

/// Whether `text` reads as TOML with a `[sweep]` table: a sweep file, not a scenario
/// (`sans validate`, the studio). Text that is not TOML is not one: the scenario loader's
/// errors name its file, line and key.
#[must_use]
pub fn is_sweep_text(text: &str) -> bool {
    text.parse::<toml::Table>().is_ok_and(|t| t.contains_key("sweep"))
}

/// Whether the file at `path` is a sweep file ([`is_sweep_text`]); one that is not a
/// readable file (a folder, a device, `/dev/zero`) is not, and is left to the scenario
/// loader's error.
#[must_use]
pub fn is_sweep_file(path: &Path) -> bool {
    Source::read(path).is_ok_and(|source| is_sweep_text(source.text()))
}

/// Why a sweep refuses to vary, draw or set `seed`.
pub const SEED_IS_DERIVED: &str = "a sweep derives each run's seed from `[sweep] seed`, its grid point and its replica: set `seed` in [sweep], or more `replicas` for more seeds";

/// Each run's seed is derived from `[sweep] seed`, its point and its replica: a `seed`
/// varied, drawn or set would be overridden (and written twice in runs.csv).
fn refuse_seed(t: &TableReader<'_>, key: &str) -> Result<(), SweepError> {
    if key == "seed" {
        return Err(t.error(key, SEED_IS_DERIVED).into());
    }
    Ok(())
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Float(x) => Some(*x),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

type Vary = (Vec<(String, Vec<Value>)>, Vec<(String, Draw)>);

fn read_vary(mut v: TableReader<'_>) -> Result<Vary, SweepError> {
    let mut grid = Vec::new();
    let mut draws = Vec::new();
    let keys: Vec<String> = v.keys().collect();
    for key in keys {
        refuse_seed(&v, &key)?;
        let value = v.raw(&key).cloned().unwrap_or(Value::Boolean(false));
        match value {
            Value::Array(items) if !items.is_empty() => grid.push((key, items)),
            Value::Table(t) => {
                if let (Some(from), Some(to)) = (t.get("from"), t.get("to")) {
                    let step = t.get("step").cloned().unwrap_or(Value::Integer(1));
                    let ints = matches!((from, to, &step), (Value::Integer(_), Value::Integer(_), Value::Integer(_)));
                    let (Some(a), Some(b), Some(h)) = (number(from), number(to), number(&step)) else {
                        return Err(v.error(&key, "expected numbers in { from, to, step }").into());
                    };
                    if h.is_nan() || h <= 0.0 || b < a || !a.is_finite() || !b.is_finite() {
                        return Err(v
                            .error(
                                &key,
                                format!("expected from <= to and step > 0, found from = {a}, to = {b}, step = {h}"),
                            )
                            .into());
                    }
                    let n = (b - a) / h + 1e-9;
                    if n.is_nan() || n >= MAX_VALUES_PER_KEY as f64 {
                        return Err(v
                            .error(
                                &key,
                                format!(
                                    "this range has {:.0} values, more than the {MAX_VALUES_PER_KEY} a key may have",
                                    n.floor() + 1.0
                                ),
                            )
                            .into());
                    }
                    let n = n.floor() as usize + 1;
                    let values = (0..n)
                        .map(|k| {
                            if ints {
                                Value::Integer((a + h * k as f64).round() as i64)
                            } else {
                                Value::Float(a + h * k as f64)
                            }
                        })
                        .collect();
                    grid.push((key, values));
                } else if let Some(u) = t.get("uniform") {
                    draws.push((key.clone(), Draw::Uniform(uniform_bounds(&v, &key, u)?)));
                } else if let Some(Value::Array(p)) = t.get("normal") {
                    match (p.first().and_then(number), p.get(1).and_then(number), p.len()) {
                        (Some(m), Some(sd), 2) if sd >= 0.0 => draws.push((key, Draw::Normal(m, sd))),
                        _ => return Err(v.error(&key, "expected normal = [mean, standard deviation >= 0]").into()),
                    }
                } else {
                    return Err(v.error(&key, "expected a list of values, { from, to, step }, { uniform = [lo, hi] } or { normal = [mean, sd] }").into());
                }
            }
            _ => return Err(v.error(&key, "expected a non-empty list of values, a range or a draw").into()),
        }
    }
    Ok((grid, draws))
}

fn uniform_bounds(v: &TableReader<'_>, key: &str, u: &Value) -> Result<Vec<(f64, f64)>, SweepError> {
    let bad = || v.error(key, "expected uniform = [lo, hi] or [[lo, hi], [lo, hi], ...] with lo <= hi");
    let Value::Array(items) = u else { return Err(bad().into()) };
    let pair = |x: &Value| -> Option<(f64, f64)> {
        let Value::Array(p) = x else { return None };
        match (p.first().and_then(number), p.get(1).and_then(number), p.len()) {
            (Some(a), Some(b), 2) if a <= b => Some((a, b)),
            _ => None,
        }
    };
    if let Some(p) = pair(u) {
        return Ok(vec![p]);
    }
    items.iter().map(|x| pair(x).ok_or_else(|| bad().into())).collect()
}
