//! Every shipped scenario and field loads and runs; the thesis's primitives work.

use crate::common;

use std::path::{Path, PathBuf};

use sans::{Field, Scenario};

fn toml_files(dir: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

/// A scenario file, not a sweep file (those carry a `[sweep]` table).
fn is_scenario(path: &Path) -> bool {
    let text = std::fs::read_to_string(path).unwrap();
    !text.lines().any(|l| l.trim_start().starts_with("[sweep"))
}

#[test]
fn every_shipped_field_loads_and_has_extrema_inside_its_domain() {
    let files = toml_files("fields");
    assert!(files.len() >= 5, "{files:?}");
    for f in files {
        let field = Field::load(&f).unwrap_or_else(|e| panic!("{e}"));
        let (max, min) = (field.global_max(), field.global_min());
        assert!(field.domain().contains(max.at) && field.domain().contains(min.at), "{}", f.display());
        // Every shipped field but the flat one has something to find.
        let flat = f.ends_with("flat.toml");
        assert!(if flat { max.value == min.value } else { max.value > min.value }, "{}", f.display());
        let mid = [
            f64::midpoint(field.domain().xmin, field.domain().xmax),
            f64::midpoint(field.domain().ymin, field.domain().ymax),
        ];
        assert!(field.value(mid) <= max.value && field.value(mid) >= min.value);
    }
}

#[test]
fn a_swarm_runs_on_every_shipped_field() {
    for f in toml_files("fields") {
        let field = Field::load(&f).unwrap();
        let d = *field.domain();
        let text = format!(
            "duration_s = 1.0\n[field]\npath = \"{}\"\n[swarm]\ncount = 4\nspeed_mps = {}\navoid_range_m = {}\n[initial]\nkind = \"random\"\n[[behavior]]\nkind = \"find_max\"\nnormalize = true\n[[behavior]]\nkind = \"attract\"\n",
            std::fs::canonicalize(&f).unwrap().display(),
            d.width() / 50.0,
            d.width() / 100.0,
        );
        let s =
            Scenario::from_text(Path::new("scenarios/t.toml"), &text, &sans::behavior::Registry::builtin()).unwrap();
        let m = sans::run::metrics_only(&s).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(m.rise_time_s.is_some() || m.steady_state_error.is_some(), "{}", f.display());
    }
}

#[test]
fn every_shipped_scenario_runs_to_its_end() {
    let files: Vec<PathBuf> = toml_files("scenarios").into_iter().filter(|p| is_scenario(p)).collect();
    assert!(files.len() >= 10, "{files:?}");
    for f in files {
        let s = Scenario::load(&f).unwrap_or_else(|e| panic!("{e}"));
        let m = sans::run::metrics_only(&s).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(m.path_length_m.is_some_and(|p| p > 0.0), "{}: nobody moved", f.display());
        assert_eq!(m.collisions, 0, "{}: robots collided", f.display());
    }
}

#[test]
fn extrema_finding_on_the_single_source_reaches_the_maximum() {
    let s = Scenario::load("scenarios/find_max_source.toml".as_ref()).unwrap();
    assert_eq!(s.initial, sans::engine::Initial::Circle { radius_m: 5.0, center: [5.0, 5.0], rotation_rad: 0.0 });
    let max = s.field.global_max();
    let mut positions = Vec::new();
    let mut last = LastPositions(&mut positions);
    sans::Simulation::new(&s).run(&mut last).unwrap();
    let n = positions.len() as f64;
    let c = [positions.iter().map(|p| p[0]).sum::<f64>() / n, positions.iter().map(|p| p[1]).sum::<f64>() / n];
    let miss = (c[0] - max.at[0]).hypot(c[1] - max.at[1]);
    assert!(miss <= 2.0 * s.swarm.avoid_range_m, "centroid {c:?} is {miss} m from the maximum");
    let m = sans::run::metrics_only(&s).unwrap();
    assert_eq!(m.success, Some(true));
    assert!(m.rise_time_s.is_some());
}

struct LastPositions<'a>(&'a mut Vec<[f64; 2]>);

impl sans::engine::Observer for LastPositions<'_> {
    fn observe(&mut self, s: &sans::engine::Sample<'_>) -> Result<(), sans::engine::OutputError> {
        if s.k == s.last {
            *self.0 = s.positions.to_vec();
        }
        Ok(())
    }
}

#[test]
fn contour_following_on_the_complex_field_stays_in_the_buffer() {
    let s = Scenario::load("scenarios/contour_complex.toml".as_ref()).unwrap();
    let m = sans::run::metrics_only(&s).unwrap();
    assert!(m.time_to_contour_s.is_some(), "{m:?}");
    // The README's figures: 58% of the time in the buffer, 1.21 laps.
    common::assert_printed(m.percent_time_in_buffer.unwrap(), "58", "% in buffer");
    common::assert_printed(m.distance_along_contour.unwrap(), "1.21", "laps");
    assert_eq!(m.success, Some(true));
}

#[test]
fn minima_finding_on_the_complex_field_gets_near_the_pit() {
    let s = Scenario::load("scenarios/min_complex.toml".as_ref()).unwrap();
    let m = sans::run::metrics_only(&s).unwrap();
    assert_eq!(m.success, Some(true), "{m:?}");
    assert!(m.steady_state_error.unwrap() < 2.0, "{m:?}");
}
