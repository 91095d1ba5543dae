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
    fn observe(&mut self, s: &Sample<'_>) {
        self.run.push(s);
        // Neighbour lists as robot numbers, in the search's order.
        self.neighbors.push(
            (0..s.len())
                .map(|r| s.view.neighbor_indices(s.slot(r)).iter().map(|&j| s.robot(j as usize) as u32).collect())
                .collect(),
        );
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
