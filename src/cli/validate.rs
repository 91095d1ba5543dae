use std::path::Path;

use sans::Scenario;

use super::Failure;

/// `sans validate`: loads and checks everything a run would, runs nothing.
pub fn validate(path: &Path) -> Result<(), Failure> {
    let s = Scenario::load(path).map_err(|e| Failure::Input(e.to_string()))?;
    let kinds: Vec<&str> = s.behaviors.iter().map(|b| b.kind.as_str()).collect();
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
