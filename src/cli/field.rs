use std::path::Path;

use sans::Field;
use sans::field::{CriticalKind, FieldKind};

use super::Failure;

/// `sans field info`: the domain, the extrema and where they are, at time `at` (a field
/// that changes in time is reported as it is then).
pub fn info(path: &Path, at: f64) -> Result<(), Failure> {
    if !at.is_finite() {
        return Err(Failure::Input(format!("--at: expected a finite time in seconds, found {at}")));
    }
    let loaded = Field::load(path).map_err(|e| Failure::Input(e.to_string()))?;
    let changes = loaded.changes_in_time();
    let (frames, frame_dt_s) = loaded.frames();
    let mut frames = (frames.len() > 1).then(|| format!(", {} frames {frame_dt_s} s apart", frames.len()));
    if let Some(p) = loaded.plume() {
        let s = p.spec();
        let (per_frame, _) = p.substeps();
        frames = Some(format!(
            ": a plume from ({}, {}), {} a second, {} m^2/s, decaying {} a second, released {} s before t = 0, solved in {per_frame} substeps a frame of {} s",
            s.source[0], s.source[1], s.rate, s.diffusivity_m2ps, s.decay_per_s, s.start_s, s.frame_dt_s
        ));
    }
    // A field that does not change is itself at every time (no copy of it is made).
    let field = if changes { loaded.at(at) } else { loaded };
    let d = field.domain();
    let kind = match field.kind() {
        FieldKind::Terms(t) => format!("{} analytic terms", t.len()),
        FieldKind::Grid(g) => {
            format!("grid of {} by {} nodes, bilinear{}", g.nx(), g.ny(), frames.as_deref().unwrap_or_default())
        }
    };
    println!("field           {} ({})", field.name(), path.display());
    println!("made of         {kind}");
    println!("domain          x in [{}, {}] m, y in [{}, {}] m", d.xmin, d.xmax, d.ymin, d.ymax);
    if changes {
        println!("changes in time yes: as it is at t = {at} s (docs/fields-in-time.md)");
    }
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
    // The lines the feature primitives seek (docs/primitives.md).
    let lines = [("ridge", field.crests(1.0)), ("trench", field.crests(-1.0)), ("front", field.fronts())];
    if lines.iter().any(|(_, l)| !l.is_empty()) {
        println!("feature lines (docs/primitives.md):");
    }
    for (what, lines) in lines {
        for l in lines.iter() {
            let (a, b) = (l.points[0], l.points[l.points.len() - 1]);
            let shape = if l.closed { "closed" } else { "open" };
            println!(
                "  {what:<8} {shape} line, {:.1} m, from ({:.2}, {:.2}) to ({:.2}, {:.2})",
                l.length, a[0], a[1], b[0], b[1]
            );
        }
    }
    Ok(())
}
