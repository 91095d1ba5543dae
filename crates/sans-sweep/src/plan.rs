//! Every run of a sweep: its id, its derived seed, its overrides.

use sans_behavior::Registry;
use sans_config::{SetError, Source};
use sans_engine::{FieldCache, STREAM_SWEEP_DRAWS, Scenario, UnitStream};
use toml::Value;

use crate::SweepError;
use crate::spec::{Draw, SweepSpec};

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    /// Position in the full plan (shards take `index % N == K - 1`).
    pub index: usize,
    /// `<base>-p<point>-r<replica>`, zero-padded so ids sort in plan order per base.
    pub id: String,
    /// Which base.
    pub base: usize,
    /// Which grid point (0-based, the last grid key varying fastest).
    pub point: usize,
    /// Which replica.
    pub replica: usize,
    /// The run's scenario seed.
    pub seed: u64,
    /// The grid keys' values at this point.
    pub grid: Vec<Value>,
    /// The draw keys' values for this run.
    pub draws: Vec<Value>,
}

/// FNV-1a, 64-bit: a stable hash of bytes (part of SANS's seed contract).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// `SplitMix64`'s finaliser: spreads every input bit over the output.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A run's seed: `mix(mix(mix(mix(sweep seed) ^ fnv1a(base name)) ^ point) ^ replica)`,
/// kept to 63 bits so it is a TOML integer. This is part of SANS's contract: a change
/// to it changes every sweep's runs.
pub fn derive_seed(sweep_seed: u64, base: &str, point: usize, replica: usize) -> u64 {
    let h = mix(mix(mix(mix(sweep_seed) ^ fnv1a(base.as_bytes())) ^ point as u64) ^ replica as u64);
    h >> 1
}

/// Every run of the sweep, in plan order (base, then point, then replica).
pub fn plan(spec: &SweepSpec) -> Vec<RunPlan> {
    let points = spec.points();
    let mut runs = Vec::with_capacity(spec.bases.len() * points * spec.replicas);
    for (b, base) in spec.bases.iter().enumerate() {
        for point in 0..points {
            let grid = grid_values(spec, point);
            for replica in 0..spec.replicas {
                let seed = derive_seed(spec.seed, &base.name, point, replica);
                let draws = spec.draws.iter().enumerate().map(|(k, (_, d))| draw(d, seed, k)).collect();
                runs.push(RunPlan {
                    index: runs.len(),
                    id: format!("{}-p{point:04}-r{replica:03}", base.name),
                    base: b,
                    point,
                    replica,
                    seed,
                    grid: grid.clone(),
                    draws,
                });
            }
        }
    }
    runs
}

/// The grid values of point `p`, the last key varying fastest.
fn grid_values(spec: &SweepSpec, mut p: usize) -> Vec<Value> {
    let mut out = vec![Value::Boolean(false); spec.grid.len()];
    for (k, (_, values)) in spec.grid.iter().enumerate().rev() {
        out[k] = values[p % values.len()].clone();
        p /= values.len();
    }
    out
}

/// A draw from the run's seed: stream [`STREAM_SWEEP_DRAWS`], slot `key` (the key's
/// position among the draw keys). Normal draws use Box-Muller on two uniforms.
fn draw(d: &Draw, seed: u64, key: usize) -> Value {
    let mut s = UnitStream::new(seed, STREAM_SWEEP_DRAWS, key);
    match d {
        Draw::Uniform(bounds) if bounds.len() == 1 => {
            Value::Float(bounds[0].0 + (bounds[0].1 - bounds[0].0) * s.next_unit())
        }
        Draw::Uniform(bounds) => {
            Value::Array(bounds.iter().map(|(lo, hi)| Value::Float(lo + (hi - lo) * s.next_unit())).collect())
        }
        Draw::Normal(mean, sd) => {
            let u1 = 1.0 - s.next_unit();
            let u2 = s.next_unit();
            Value::Float(mean + sd * (-2.0 * libm::log(u1)).sqrt() * libm::cos(std::f64::consts::TAU * u2))
        }
    }
}

/// An override that does not fit the base scenario it is applied to.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OverrideError {
    /// The key does not fit the scenario's table.
    #[error(transparent)]
    Set(#[from] SetError),
    /// The key is not one a scenario has (an override may add an optional key or
    /// table the base leaves out, such as `sensor.noise_sd`, but not an unknown one).
    #[error("the base scenario has no key `{key}`{hint}")]
    NoKey {
        /// The whole key.
        key: String,
        /// `; did you mean ...?`, or nothing.
        hint: String,
    },
    /// `seed`, which a sweep derives per run.
    #[error("seed: {}", crate::spec::SEED_IS_DERIVED)]
    Seed,
}

/// Where a scenario's keys for its field file begin: `field.set.term[0].velocity_mps`
/// is the field file's `term[0].velocity_mps`, kept whole in `[field] set`.
pub const FIELD_SET: &str = "field.set.";

/// Sets a dotted key (`swarm.count`, `behavior[1].buffer`, `sensor.noise_sd`), adding
/// the key, and the tables on its way, where the table leaves them out; returns whether
/// it added any. A key under [`FIELD_SET`] goes whole into `[field] set` (the field
/// file's own key). Whether an added key is one a scenario knows is for the scenario to
/// say ([`unknown_override`] turns its error into the override's).
pub fn set_key(table: &mut toml::Table, key: &str, value: Value) -> Result<bool, OverrideError> {
    if let Some(field_key) = key.strip_prefix(FIELD_SET) {
        sans_config::segments(field_key).map_err(SetError::from)?;
        let field = table.entry("field").or_insert_with(|| Value::Table(toml::Table::new()));
        let Value::Table(field) = field else {
            return Err(SetError::NotATable { name: "field".to_string(), key: key.to_string() }.into());
        };
        let set = field.entry("set").or_insert_with(|| Value::Table(toml::Table::new()));
        let Value::Table(set) = set else {
            return Err(SetError::NotATable { name: "set".to_string(), key: key.to_string() }.into());
        };
        return Ok(set.insert(field_key.to_string(), value).is_none());
    }
    Ok(sans_config::set_key(table, key, value)?)
}

/// The override error for a scenario error about a key an override added: the
/// scenario does not know it (a typo), so the base "has no key" of that name.
#[must_use]
pub fn unknown_override(error: &sans_engine::ScenarioError, added: &[&str]) -> Option<OverrideError> {
    let sans_engine::ScenarioError::Config(c) = error else { return None };
    let (at, nearest) = (c.key.as_deref()?, c.unknown_key.as_ref()?);
    let key = added.iter().find(|k| **k == at || k.strip_prefix(at).is_some_and(|rest| rest.starts_with('.')))?;
    let hint = nearest.nearest.as_ref().map(|s| format!("; did you mean `{s}`?")).unwrap_or_default();
    Some(OverrideError::NoKey { key: (*key).to_string(), hint })
}

/// The run's scenario: its base with the fixed overrides, the grid values, the draws and
/// the derived seed applied, checked as any scenario is.
pub fn scenario_of(
    spec: &SweepSpec,
    run: &RunPlan,
    registry: &Registry,
    fields: &FieldCache,
) -> Result<Scenario, SweepError> {
    let (table, added) = table_of(spec, run)?;
    let base = &spec.bases[run.base];
    let source = Source::from_text(base.path.clone(), base.source.text());
    let added: Vec<&str> = added.iter().map(String::as_str).collect();
    Scenario::from_table_cached(source, &table, registry, fields).map_err(|e| match unknown_override(&e, &added) {
        Some(source) => {
            let key = if let OverrideError::NoKey { key, .. } = &source { key.clone() } else { String::new() };
            misfit(spec, run.base, &key, source)
        }
        None => SweepError::Run { run: run.id.clone(), sweep: spec.source.path().to_path_buf(), source: Box::new(e) },
    })
}

/// The run's scenario as a file that stands alone, its field's path made absolute (as
/// [`Scenario::to_standalone_toml`] writes it), also where the scenario is not valid: the
/// exact scenario of a failed run, which fails alone as it failed in the sweep. `None`
/// where the overrides themselves do not fit the base (nothing ran then).
#[must_use]
pub fn standalone_of(spec: &SweepSpec, run: &RunPlan) -> Option<String> {
    let (mut table, _) = table_of(spec, run).ok()?;
    let base = &spec.bases[run.base];
    if let Some(Value::Table(field)) = table.get_mut("field")
        && let Some(Value::String(path)) = field.get("path")
    {
        let resolved = base.source.resolve(std::path::Path::new(path));
        let path = std::fs::canonicalize(&resolved).unwrap_or(resolved);
        field.insert("path".to_string(), Value::String(path.display().to_string()));
    }
    toml::to_string(&table).ok()
}

/// The error for the override `key` that does not fit base `base`: where the sweep file
/// writes the key, and the base.
fn misfit(spec: &SweepSpec, base: usize, key: &str, source: OverrideError) -> SweepError {
    let base = &spec.bases[base];
    SweepError::Override {
        sweep: spec.source.path().to_path_buf(),
        at: spec.key_location(key, &base.name),
        base: base.path.clone(),
        source: Box::new(source),
    }
}

/// The run's scenario table (its base with every override and the derived seed
/// applied), and the keys the overrides added to it.
fn table_of(spec: &SweepSpec, run: &RunPlan) -> Result<(toml::Table, Vec<String>), SweepError> {
    let base = &spec.bases[run.base];
    let mut table = base.table.clone();
    let overrides = spec
        .set
        .iter()
        .map(|(k, v)| (k.as_str(), v.clone()))
        .chain(spec.base_set.iter().filter(|(b, _, _)| *b == run.base).map(|(_, k, v)| (k.as_str(), v.clone())))
        .chain(spec.cli_set.iter().map(|(k, v)| (k.as_str(), v.clone())))
        .chain(spec.grid.iter().map(|(k, _)| k.as_str()).zip(run.grid.iter().cloned()))
        .chain(spec.draws.iter().map(|(k, _)| k.as_str()).zip(run.draws.iter().cloned()));
    let mut added = Vec::new();
    for (key, value) in overrides {
        if set_key(&mut table, key, value).map_err(|source| misfit(spec, run.base, key, source))? {
            added.push(key.to_string());
        }
    }
    table.insert("seed".to_string(), Value::Integer(run.seed as i64));
    Ok((table, added))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_stable_and_distinct() {
        assert_eq!(derive_seed(2019, "max_complex", 3, 7), derive_seed(2019, "max_complex", 3, 7));
        let all: std::collections::BTreeSet<u64> =
            (0..10).flat_map(|p| (0..10).map(move |r| derive_seed(2019, "max_complex", p, r))).collect();
        assert_eq!(all.len(), 100);
        assert_ne!(derive_seed(2019, "max_complex", 0, 0), derive_seed(2019, "min_complex", 0, 0));
        assert!(i64::try_from(derive_seed(u64::MAX, "x", usize::MAX, usize::MAX)).is_ok());
    }

    #[test]
    fn keys_are_set_in_place_and_missing_ones_refused() {
        let mut t: toml::Table =
            "[swarm]\ncount = 5\nspeed_mps = 45.0\n[[behavior]]\nkind = 'a'\n[[behavior]]\nkind = 'b'\nbuffer = 1.0\n"
                .parse()
                .unwrap();
        set_key(&mut t, "swarm.speed_mps", Value::Integer(30)).unwrap();
        assert_eq!(t["swarm"]["speed_mps"], Value::Float(30.0));
        set_key(&mut t, "behavior[1].buffer", Value::Float(2.0)).unwrap();
        assert_eq!(t["behavior"][1]["buffer"], Value::Float(2.0));
        assert_eq!(set_key(&mut t, "swarm.avoid_range_m", Value::Float(2.0)), Ok(true), "added");
        assert_eq!(t["swarm"]["avoid_range_m"], Value::Float(2.0));
        assert_eq!(set_key(&mut t, "sensor.noise_sd", Value::Integer(1)), Ok(true), "a table added");
        assert_eq!(t["sensor"]["noise_sd"], Value::Integer(1));
        assert_eq!(set_key(&mut t, "swarm.count", Value::Integer(9)), Ok(false));
        assert!(
            set_key(&mut t, "behavior[4].buffer", Value::Float(2.0))
                .unwrap_err()
                .to_string()
                .contains("does not exist")
        );
    }
}
