use std::path::Path;

use sans::Scenario;
use sans::behavior::Registry;
use sans::engine::FieldCache;
use sans::sweep::SweepSpec;
use sans::sweep::plan::{plan, scenario_of};

use super::Failure;

/// `sans validate`: loads and checks everything a run (or, for a sweep file, a sweep)
/// would, runs nothing.
pub fn validate(path: &Path) -> Result<(), Failure> {
    if sans::sweep::is_sweep_file(path) {
        return validate_sweep(path);
    }
    let s = Scenario::load(path).map_err(|e| Failure::Input(e.to_string()))?;
    // What `sans run` refuses before it starts: a swarm too large for the memory, or too
    // dense for the neighbour lists.
    sans::engine::resources::check(&s).map_err(|e| Failure::Input(format!("{}: {e}", path.display())))?;
    let kinds: Vec<&str> = s.all_behaviors().map(|b| b.kind.as_str()).collect();
    println!(
        "{}: ok: scenario `{}`, {} robots ({}), field `{}`, {} steps of {} s, behaviours: avoid (always on){}{}",
        path.display(),
        s.name,
        s.swarm.count,
        s.robot.name(),
        s.field.name(),
        s.steps(),
        s.dt_s,
        if kinds.is_empty() { "" } else { ", " },
        kinds.join(", "),
    );
    Ok(())
}

/// A sweep file: its table and bases, as `sans sweep` reads them.
fn validate_sweep(path: &Path) -> Result<(), Failure> {
    let spec = SweepSpec::load(path).map_err(|e| Failure::Input(e.to_string()))?;
    // Every run's scenario, as the sweep makes it (overrides, grid values, draws).
    let (registry, fields) = (Registry::builtin(), FieldCache::default());
    let runs = plan(&spec);
    let mut bad = runs.iter().filter_map(|run| scenario_of(&spec, run, &registry, &fields).err());
    if let Some(first) = bad.next() {
        let more = bad.count();
        let others = if more == 0 {
            String::new()
        } else {
            format!(" ({more} more of its {} runs are not valid either)", runs.len())
        };
        return Err(Failure::Input(format!("{first}{others}")));
    }
    let points = spec.points();
    println!(
        "{}: ok: sweep `{}`, {} base(s) x {points} grid point(s) x {} replica(s) = {} runs{}",
        path.display(),
        spec.name,
        spec.bases.len(),
        spec.replicas,
        spec.bases.len() * points * spec.replicas,
        if spec.grid.is_empty() { String::new() } else { format!(", varying {}", spec.varied_keys().join(", ")) },
    );
    Ok(())
}
