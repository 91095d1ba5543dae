//! Helpers shared by the integration tests.
#![allow(dead_code)] // each test binary uses its own subset

use std::path::Path;

use sans::Scenario;
use sans::behavior::Registry;
use sans::engine::{Observer, Sample};

/// A scenario from text, as if it were a file in `scenarios/` (so `../fields/...` resolves).
pub fn scenario(text: &str) -> Scenario {
    Scenario::from_text(Path::new("scenarios/test.toml"), text, &Registry::builtin()).unwrap_or_else(|e| panic!("{e}"))
}

/// `scenarios/<name>.toml` with the dotted keys of `set` set, as a sweep sets them.
pub fn shipped(name: &str, set: &[(&str, toml::Value)]) -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let base = Scenario::load(&root.join("scenarios").join(format!("{name}.toml"))).unwrap_or_else(|e| panic!("{e}"));
    let mut table = base.source.table().unwrap();
    for (key, value) in set {
        sans::sweep::plan::set_key(&mut table, key, value.clone()).unwrap();
    }
    Scenario::from_table(base.source, &table, &Registry::builtin()).unwrap_or_else(|e| panic!("{e}"))
}

/// Every sample of a run, kept: SANS's own [`sans::record::Trace`] (positions, headings,
/// values, bearings by robot), with each sample's neighbour lists as robot numbers.
#[derive(Default, Debug, Clone, PartialEq)]
pub struct Trace {
    pub run: sans::record::Trace,
    pub neighbors: Vec<Vec<Vec<u32>>>,
}

impl std::ops::Deref for Trace {
    type Target = sans::record::Trace;

    fn deref(&self) -> &sans::record::Trace {
        &self.run
    }
}

impl Observer for Trace {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), sans::engine::OutputError> {
        self.run.push(s);
        // Neighbour lists as robot numbers, in the search's order.
        self.neighbors.push(
            (0..s.len())
                .map(|r| s.view.neighbor_indices(s.slot(r)).iter().map(|&j| s.robot(j as usize) as u32).collect())
                .collect(),
        );
        Ok(())
    }
}

/// Runs a scenario and keeps every sample.
pub fn trace(scenario: &Scenario, search: sans::engine::NeighborSearch) -> Trace {
    let mut t = Trace::default();
    sans::Simulation::with_search(scenario, search).run(&mut t).unwrap_or_else(|e| panic!("{e}"));
    t
}

/// The first sample and robot where two traces differ in any bit, if any.
pub fn first_difference(a: &Trace, b: &Trace) -> Option<String> {
    for k in 0..a.positions.len().max(b.positions.len()) {
        let (Some(pa), Some(pb)) = (a.positions.get(k), b.positions.get(k)) else {
            return Some(format!("lengths differ: {} vs {} samples", a.positions.len(), b.positions.len()));
        };
        for i in 0..pa.len() {
            let same = pa[i][0].to_bits() == pb[i][0].to_bits()
                && pa[i][1].to_bits() == pb[i][1].to_bits()
                && a.headings[k][i].to_bits() == b.headings[k][i].to_bits()
                && a.values[k][i].to_bits() == b.values[k][i].to_bits()
                && a.bearings[k][i].to_bits() == b.bearings[k][i].to_bits();
            if !same {
                return Some(format!("sample {k}, robot {i}: {:?} vs {:?}", pa[i], pb[i]));
            }
        }
    }
    None
}

/// One run of a shipped sweep, as `sans sweep` plans it.
pub struct SweepRun {
    /// Its plan: base, point, replica, derived seed.
    pub plan: sans::sweep::RunPlan,
    /// Its scenario, every override and the derived seed applied.
    pub scenario: Scenario,
    /// Its base's file stem.
    pub base: String,
    /// The grid keys' values at its point.
    pub grid: std::collections::BTreeMap<String, toml::Value>,
}

/// The runs of the shipped sweep `scenarios/<file>`, as `sans sweep` plans them. A rate a
/// doc gives from that sweep is computed over exactly these starts, so the doc and the
/// test cannot drift apart.
pub fn sweep_runs(file: &str) -> Vec<SweepRun> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let spec = sans::sweep::SweepSpec::load(&root.join("scenarios").join(file)).unwrap_or_else(|e| panic!("{e}"));
    let fields = sans::engine::FieldCache::default();
    sans::sweep::plan(&spec)
        .into_iter()
        .map(|plan| {
            let scenario = sans::sweep::plan::scenario_of(&spec, &plan, &Registry::builtin(), &fields)
                .unwrap_or_else(|e| panic!("{e}"));
            let grid = spec.grid.iter().map(|(k, _)| k.clone()).zip(plan.grid.iter().cloned()).collect();
            SweepRun { base: spec.bases[plan.base].name.clone(), plan, scenario, grid }
        })
        .collect()
}

/// The metrics of the runs of `scenarios/<file>` whose base is `scenarios/<base>.toml` and
/// that `keep` keeps, in plan order, run on every core.
pub fn sweep_metrics(file: &str, base: &str, keep: impl Fn(&SweepRun) -> bool + Sync) -> Vec<sans::Metrics> {
    use rayon::prelude::*;
    let runs: Vec<SweepRun> = sweep_runs(file).into_iter().filter(|run| run.base == base && keep(run)).collect();
    assert!(!runs.is_empty(), "{file} has no run of {base}");
    runs.par_iter().map(|run| sans::run::metrics_only(&run.scenario).unwrap_or_else(|e| panic!("{e}"))).collect()
}

/// How many of `ms` succeeded.
pub fn successes(ms: &[sans::Metrics]) -> usize {
    ms.iter().filter(|m| m.success == Some(true)).count()
}

/// The mean of a metric over the runs where it is defined, and over how many.
pub fn mean_of(ms: &[sans::Metrics], f: impl Fn(&sans::Metrics) -> Option<f64>) -> (f64, usize) {
    let xs: Vec<f64> = ms.iter().filter_map(f).collect();
    (xs.iter().sum::<f64>() / xs.len() as f64, xs.len())
}

/// `got` printed to `places` decimals is `doc`, the figure a doc prints.
#[track_caller]
pub fn assert_printed(got: f64, doc: &str, what: &str) {
    let places = doc.split_once('.').map_or(0, |(_, d)| d.len());
    assert_eq!(format!("{got:.places$}"), doc, "{what}: {got}");
}

/// `command`'s output, or `None` if it was still running after `limit` (it is then
/// killed): a hang checked as a failure, not waited on.
pub fn output_within(command: &mut std::process::Command, limit: std::time::Duration) -> Option<std::process::Output> {
    use std::process::Stdio;
    let mut child = command.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let start = std::time::Instant::now();
    while start.elapsed() < limit {
        if child.try_wait().unwrap().is_some() {
            return Some(child.wait_with_output().unwrap());
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}
