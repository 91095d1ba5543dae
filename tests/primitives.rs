//! The feature primitives (docs/primitives.md): each reaches and stays on its known
//! feature from many seeded random starts, a success rate and not one lucky run; the
//! features themselves are where the fields put them.

mod common;

use std::path::Path;

use sans::Metrics;
use sans::run::metrics_only;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// `scenarios/<name>.toml` with its seed (its random start) set to `seed` and the dotted
/// keys of `set` set, as a sweep sets them.
fn scenario(name: &str, seed: u64, set: &[(&str, toml::Value)]) -> sans::Scenario {
    let mut keys = vec![("seed", toml::Value::Integer(seed as i64))];
    keys.extend(set.iter().cloned());
    common::shipped(name, &keys)
}

/// The metrics of `runs` seeded runs of `name`.
fn runs(name: &str, runs: u64, set: &[(&str, toml::Value)]) -> Vec<Metrics> {
    (1..=runs).map(|seed| metrics_only(&scenario(name, seed, set)).unwrap()).collect()
}

fn rate(ms: &[Metrics]) -> f64 {
    ms.iter().filter(|m| m.success == Some(true)).count() as f64 / ms.len() as f64
}

#[test]
fn ridges_and_trenches_are_found_and_followed_from_every_start() {
    for name in ["ridge", "ridge_complex", "trench", "trench_complex"] {
        let ms = runs(name, 12, &[]);
        assert_eq!(rate(&ms), 1.0, "{name}: {ms:?}");
        for m in &ms {
            // Reached within the run, stayed near, and moved along the line.
            assert!(m.time_to_feature_s.unwrap() < 60.0, "{name}: {m:?}");
            assert!(m.mean_distance_to_feature_m.unwrap() < 5.0, "{name}: {m:?}");
            assert!(m.percent_time_on_feature.unwrap() >= 70.0, "{name}: {m:?}");
            assert!(m.distance_along_feature.unwrap() > 50.0, "{name}: {m:?}");
        }
    }
}

#[test]
fn the_scusans_test_law_finds_the_ridge_but_straddles_it() {
    // SCUSANS's test wants robots on both sides of the crest, so the swarm reaches it
    // and follows it, but each robot is farther from the crest than the Hessian law's.
    let law = [("behavior[0].law", toml::Value::String("test".into()))];
    let test = runs("ridge", 8, &law);
    let hessian = runs("ridge", 8, &[]);
    let mean = |ms: &[Metrics], f: fn(&Metrics) -> Option<f64>| {
        ms.iter().filter_map(f).sum::<f64>() / ms.iter().filter_map(f).count() as f64
    };
    let near = |m: &Metrics| m.mean_distance_to_feature_m;
    assert!(test.iter().all(|m| m.mean_distance_to_feature_m.is_some()), "every robot reached it: {test:?}");
    assert!(mean(&test, near) < 15.0, "{test:?}");
    assert!(mean(&test, near) > mean(&hessian, near));
    assert!(test.iter().all(|m| m.distance_along_feature.unwrap() > 30.0), "{test:?}");
}

#[test]
fn a_swarm_north_of_a_pass_finds_the_saddle_and_keeps_station_on_it() {
    for name in ["saddle", "saddle_complex"] {
        let ms = runs(name, 12, &[]);
        assert_eq!(rate(&ms), 1.0, "{name}: {ms:?}");
        for m in &ms {
            assert!(m.time_to_feature_s.unwrap() < 45.0 && m.percent_time_on_feature.unwrap() > 90.0, "{name}: {m:?}");
            assert_eq!(m.distance_along_feature, None, "a point has no length");
        }
    }
}

#[test]
fn a_swarm_inside_a_plume_reaches_its_front_and_runs_along_it() {
    // From every start the swarm reaches the front, stays near it and goes a long way
    // around it; with the fits weighted around each robot (docs/primitives.md) most
    // starts also stay on it (10 of 12 measured; 2 of 12 unweighted).
    let ms = runs("front", 12, &[]);
    for m in &ms {
        assert!(m.time_to_feature_s.is_some_and(|t| t < 70.0), "{m:?}");
        assert!(m.mean_distance_to_feature_m.unwrap() < 20.0, "{m:?}");
        assert!(m.distance_along_feature.unwrap() > 90.0, "{m:?}");
    }
    assert!(rate(&ms) >= 9.0 / 12.0, "{ms:?}");
    let unweighted = runs("front", 12, &[("behavior[0].fit_sigma_m", 0.0.into())]);
    assert!(rate(&unweighted) < rate(&ms), "{unweighted:?}");
}

#[test]
fn the_shipped_features_are_where_their_fields_put_them() {
    let field = |name: &str| sans::Field::load(&Path::new(ROOT).join("fields").join(format!("{name}.toml"))).unwrap();
    let ridge = field("ridge").crests(1.0);
    assert_eq!(ridge.len(), 1);
    assert!(ridge[0].points.iter().all(|p| p[1].abs() < 1e-6), "the x axis");
    let trench = field("trench").crests(-1.0);
    assert_eq!(trench.len(), 1);
    assert!(trench[0].points.iter().all(|p| p[0].abs() < 1e-6), "the y axis");
    let saddles = field("saddle").saddles();
    assert_eq!(saddles.len(), 1);
    assert!(saddles[0][0].hypot(saddles[0][1]) < 1e-6, "the origin: {saddles:?}");
    let fronts = field("plume").fronts();
    assert_eq!(fronts.len(), 1);
    assert!(fronts[0].points.iter().all(|p| (p[0].hypot(p[1]) - 100.0).abs() < 0.5), "r = 100");
    // The composite field: its straight ridge, its trench and its saddle are found.
    let complex = field("complex");
    assert!(complex.crests(1.0).iter().any(|l| l.project([150.0, -75.0]).0 < 5.0), "R1");
    assert!(complex.crests(-1.0).iter().any(|l| l.project([-12.5, 0.0]).0 < 5.0), "T");
    assert!(complex.saddles().iter().any(|s| (s[0] - 78.888).hypot(s[1] - 191.452) < 0.01));
}
