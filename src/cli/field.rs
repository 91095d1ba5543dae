use std::path::Path;

use sans::Field;
use sans::field::{CriticalKind, FieldKind};

use super::Failure;

/// `sans field info`: the domain, the extrema and where they are.
pub fn info(path: &Path) -> Result<(), Failure> {
    let field = Field::load(path).map_err(|e| Failure::Input(e.to_string()))?;
    let d = field.domain();
    let kind = match field.kind() {
        FieldKind::Terms(t) => format!("{} analytic terms", t.len()),
        FieldKind::Grid(g) => format!("grid of {} by {} nodes, bilinear", g.nx(), g.ny()),
    };
    println!("field           {} ({})", field.name(), path.display());
    println!("made of         {kind}");
    println!("domain          x in [{}, {}] m, y in [{}, {}] m", d.xmin, d.xmax, d.ymin, d.ymax);
    let max = field.global_max();
    let min = field.global_min();
    println!("global maximum  F = {:.6} at ({:.6}, {:.6})", max.value, max.at[0], max.at[1]);
    println!("global minimum  F = {:.6} at ({:.6}, {:.6})", min.value, min.at[0], min.at[1]);
    let critical = field.critical_points();
    if !critical.is_empty() {
        println!("critical points inside the domain (grad F = 0):");
        for c in critical {
            let kind = match c.kind {
                CriticalKind::Maximum => "maximum",
                CriticalKind::Minimum => "minimum",
                CriticalKind::Saddle => "saddle",
            };
            println!("  {kind:<8} F = {:>12.6} at ({:.6}, {:.6})", c.value, c.at[0], c.at[1]);
        }
    }
    Ok(())
}
