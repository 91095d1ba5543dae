//! The feature primitives (docs/primitives.md): each reaches and stays on its known
//! feature from many seeded random starts, a success rate and not one lucky run; the
//! features themselves are where the fields put them.

use crate::common;

use std::path::Path;

use sans::Metrics;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The metrics of `base`'s runs in the shipped sweep `file` at grid point `point`: the
/// seeded starts docs/primitives.md's tables come from.
fn sweep(file: &str, base: &str, point: usize) -> Vec<Metrics> {
    common::sweep_metrics(file, base, |run| run.plan.point == point)
}

/// `scenarios/primitives.toml`'s runs of `base` with the law `hessian` (point 0) or
/// `test` (point 1).
fn law(base: &str, point: usize) -> Vec<Metrics> {
    sweep("primitives.toml", base, point)
}

#[test]
fn ridges_and_trenches_are_found_and_followed_from_every_start() {
    // docs/primitives.md: 20 of 20 for the Hessian law on each base, 3, 3, 4 and 0 of
    // 20 for SCUSANS's test.
    for (name, test_successes) in [("ridge", 3), ("ridge_complex", 3), ("trench", 4), ("trench_complex", 0)] {
        let ms = law(name, 0);
        assert_eq!((ms.len(), common::successes(&ms)), (20, 20), "{name}: {ms:?}");
        for m in &ms {
            // Reached within the run, stayed near, and moved along the line.
            assert!(m.time_to_feature_s.unwrap() < 60.0, "{name}: {m:?}");
            assert!(m.mean_distance_to_feature_m.unwrap() < 5.0, "{name}: {m:?}");
            assert!(m.percent_time_on_feature.unwrap() >= 70.0, "{name}: {m:?}");
            assert!(m.distance_along_feature.unwrap() > 50.0, "{name}: {m:?}");
        }
        assert_eq!(common::successes(&law(name, 1)), test_successes, "{name}, law test");
    }
}

#[test]
fn the_scusans_test_law_finds_the_ridge_but_straddles_it() {
    // SCUSANS's test wants robots on both sides of the crest, so the swarm reaches it
    // and follows it, but each robot is farther from the crest than the Hessian law's
    // (docs/primitives.md: 7.18 m against 1.70 m), and in only 7 of the 20 starts does
    // every robot come within the band (`time_to_feature_s`, each robot by its own first
    // entry; 49.7 s on average).
    let (test, hessian) = (law("ridge", 1), law("ridge", 0));
    let (arrival, everyone) = common::mean_of(&test, |m| m.time_to_feature_s);
    assert_eq!(everyone, 7, "starts where every robot reached the band: {test:?}");
    common::assert_printed(arrival, "49.7", "the test law's time to the feature");
    assert!(hessian.iter().all(|m| m.time_to_feature_s.is_some()), "{hessian:?}");
    let near = |m: &Metrics| m.mean_distance_to_feature_m;
    common::assert_printed(common::mean_of(&test, near).0, "7.18", "the test law's mean distance");
    common::assert_printed(common::mean_of(&hessian, near).0, "1.70", "the Hessian law's mean distance");
    common::assert_printed(common::mean_of(&test, |m| m.distance_along_feature).0, "71", "the test law's progress");
}

#[test]
fn a_swarm_north_of_a_pass_finds_the_saddle_and_keeps_station_on_it() {
    for name in ["saddle", "saddle_complex"] {
        let ms = sweep("primitives_points.toml", name, 0);
        assert_eq!((ms.len(), common::successes(&ms)), (20, 20), "{name}: {ms:?}");
        for m in &ms {
            assert!(m.time_to_feature_s.unwrap() < 45.0 && m.percent_time_on_feature.unwrap() > 90.0, "{name}: {m:?}");
            assert_eq!(m.distance_along_feature, None, "a point has no length");
        }
    }
}

#[test]
fn a_swarm_inside_a_plume_reaches_its_front_and_runs_along_it() {
    // From every start the swarm reaches the front, stays near it and goes a long way
    // around it; with the fits weighted around each robot (docs/primitives.md) 9 of the
    // 20 starts also stay on it.
    let ms = sweep("primitives_points.toml", "front", 0);
    let count = |f: &dyn Fn(&Metrics) -> bool| ms.iter().filter(|m| f(m)).count();
    let reached = count(&|m| m.time_to_feature_s.is_some_and(|t| t < 70.0));
    let within = count(&|m| m.mean_distance_to_feature_m.is_some_and(|d| d < 20.0));
    let around = count(&|m| m.distance_along_feature.is_some_and(|d| d > 90.0));
    assert_eq!([reached, within, around], FRONT_STARTS, "reached within 70 s, within 20 m, 90 m along: {ms:?}");
    assert_eq!((ms.len(), common::successes(&ms)), (20, 9), "{ms:?}");
    // scenarios/front_sigma.toml, docs/primitives.md's table of `fit_sigma_m`: 0
    // (unweighted) 2 of 20, 12 m (the default) 9 of 20.
    let by_sigma: Vec<usize> = (0..5).map(|p| common::successes(&sweep("front_sigma.toml", "front", p))).collect();
    assert_eq!(by_sigma, FRONT_SIGMA_SUCCESSES, "successes at fit_sigma_m = 0, 8, 12, 15, 20");
}

/// Of `scenarios/primitives_points.toml`'s 20 front starts (docs/primitives.md): those
/// where every robot reached the front within 70 s, those whose robots kept within 20 m
/// of it on average, and those that went 90 m along it.
const FRONT_STARTS: [usize; 3] = [20, 19, 20];

/// docs/primitives.md's successes of `scenarios/front_sigma.toml`, out of 20.
const FRONT_SIGMA_SUCCESSES: [usize; 5] = [2, 6, 9, 10, 6];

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
