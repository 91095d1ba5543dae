use std::path::Path;

use sans::Scenario;
use sans::record::plot::plot_run;

use super::Failure;

/// `sans plot RUN_DIR [--out DIR]`.
pub fn plot(run_dir: &Path, out: Option<&Path>) -> Result<(), Failure> {
    let scenario_path = run_dir.join("scenario.toml");
    if !scenario_path.exists() {
        return Err(Failure::Input(format!("{} is not a run folder: it has no scenario.toml", run_dir.display())));
    }
    let scenario = Scenario::load(&scenario_path).map_err(|e| Failure::Input(e.to_string()))?;
    let out = out.unwrap_or(run_dir);
    std::fs::create_dir_all(out).map_err(|e| Failure::Input(format!("cannot create {}: {e}", out.display())))?;
    let files = plot_run(&scenario, run_dir, out).map_err(|e| Failure::Input(e.to_string()))?;
    println!("wrote");
    for f in files {
        println!("  {}", f.display());
    }
    Ok(())
}
