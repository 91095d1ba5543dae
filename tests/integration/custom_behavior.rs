//! A behaviour added from outside the behaviour crate, through the registry path the
//! README describes.

use crate::common;

use std::path::Path;

use sans::Scenario;
use sans::behavior::{Behavior, Decide, Describe, Registry, SwarmView, Weighting};
use sans::config::{ConfigError, TableReader};

/// Circles a centre counter-clockwise: the example of the README.
struct Orbit {
    center: [f64; 2],
}

impl Decide for Orbit {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let p = view.positions[i];
        [-(p[1] - self.center[1]), p[0] - self.center[0]]
    }
}

impl Describe for Orbit {}

fn build_orbit(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Orbit { center: r.req_array("center")? }))
}

const TEXT: &str = r#"
    duration_s = 2.0
    [field]
    path = "../fields/single_source.toml"
    [swarm]
    count = 1
    speed_mps = 3.0
    [robot]
    model = "point"
    [initial]
    kind = "manual"
    positions = [[10.0, 0.0]]
    [[behavior]]
    kind = "orbit"
    center = [0.0, 0.0]
    gain = 2.0
"#;

#[test]
fn a_registered_behaviour_runs_from_a_scenario() {
    let mut registry = Registry::builtin();
    registry.register("orbit", build_orbit);
    let s = Scenario::from_text(Path::new("scenarios/orbit.toml"), TEXT, &registry).unwrap();
    assert_eq!(s.behaviors[0].kind, "orbit");
    assert_eq!(s.behaviors[0].weighting, Weighting { gain: 2.0, normalize: false });
    let t = common::trace(&s, sans::engine::NeighborSearch::Auto);
    // Moving counter-clockwise from (10, 0): y grows, the angle advances, the radius
    // stays near 10 (explicit Euler drifts outward slowly).
    let last = t.positions.last().unwrap()[0];
    assert!(last[1] > 5.0, "{last:?}");
    let angle = last[1].atan2(last[0]);
    assert!((angle - 6.0 / 10.0).abs() < 0.01, "{angle}");
    assert!((last[0].hypot(last[1]) - 10.0).abs() < 0.1);
    assert!((t.bearings[0][0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn an_unregistered_kind_is_refused_with_the_known_ones() {
    let err =
        Scenario::from_text(Path::new("scenarios/orbit.toml"), TEXT, &Registry::builtin()).unwrap_err().to_string();
    assert!(err.contains("unknown behaviour `orbit`") && err.contains("`find_max`"), "{err}");
    let mut registry = Registry::builtin();
    registry.register("orbit", build_orbit);
    let typo = TEXT.replace("center = [0.0, 0.0]", "centre = [0.0, 0.0]");
    let err = Scenario::from_text(Path::new("scenarios/orbit.toml"), &typo, &registry).unwrap_err().to_string();
    assert!(err.contains("did you mean `center`?"), "{err}");
}

/// Fails for robot 1 from step `from` on, through the view: a failure as a value.
struct Flaky {
    from: usize,
}

impl Decide for Flaky {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        if view.robot(i) == 1 && view.step >= self.from {
            let cause = std::sync::Arc::new(std::io::Error::other(format!("no reading at step {}", view.step)));
            let failure = sans::behavior::Failure {
                kind: "flaky".into(),
                robot: 1,
                message: "no reading".into(),
                cause: Some(sans::behavior::Cause(cause)),
            };
            assert!(view.fail(failure), "a run's view has somewhere to report");
        }
        [1.0, 0.0]
    }
}

impl Describe for Flaky {}

#[test]
fn a_behaviour_that_fails_ends_its_run_with_the_failure_as_a_value() {
    let mut registry = Registry::builtin();
    registry.register("flaky", |r: &mut TableReader<'_>, _: Weighting| {
        Ok(Box::new(Flaky { from: r.count("from", 0, Some(0))? as usize }) as Box<dyn Behavior>)
    });
    let text = |from: usize| {
        TEXT.replace("count = 1", "count = 3")
            .replace("positions = [[10.0, 0.0]]", "positions = [[10.0, 0.0], [0.0, 10.0], [-10.0, 0.0]]")
            .replace("kind = \"orbit\"\n    center = [0.0, 0.0]", &format!("kind = \"flaky\"\n    from = {from}"))
    };
    let (early, late) = (
        Scenario::from_text(Path::new("scenarios/a.toml"), &text(3), &registry).unwrap(),
        Scenario::from_text(Path::new("scenarios/b.toml"), &text(150), &registry).unwrap(),
    );
    // Two runs at once, each with its own failure.
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(|| sans::run::metrics_only(&early));
        let b = s.spawn(|| sans::run::metrics_only(&late));
        (a.join().unwrap(), b.join().unwrap())
    });
    for (result, step) in [(a, 3), (b, 150)] {
        let Err(sans::run::RunError::Engine(sans::engine::EngineError::Behavior { step: at, failure, .. })) = &result
        else {
            panic!("expected a behaviour failure, got {result:?}")
        };
        assert_eq!((*at, failure.kind.as_str(), failure.robot), (step, "flaky", 1));
        let cause = failure.cause.as_ref().unwrap().0.to_string();
        assert_eq!(cause, format!("no reading at step {step}"));
        let message = result.as_ref().unwrap_err().to_string();
        assert!(
            message.starts_with(&format!("run failed: behaviour `flaky` failed at robot 1, step {step}")),
            "{message}"
        );
    }
}

/// Toward the neighbours' centroid direction, written with the public block helpers as
/// the built-in behaviours are, with a state (whether it has neighbours).
struct Gather {
    fast: bool,
}

impl Decide for Gather {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        sans::behavior::blocks::unit_sum(i, view)
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        if !self.fast {
            // The per-robot default, by hand.
            for (sum, i) in sums.iter_mut().zip(view.block()) {
                weighting.add_to(sum, self.vector(i, view));
            }
            return;
        }
        let r = sans::behavior::blocks::block_records(view);
        sans::behavior::blocks::add_block_sums(r, sums, weighting, |_, row| sans::behavior::blocks::unit_term(r, row));
    }

    fn decision(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> ([f64; 2], Option<i32>) {
        (self.weighted(i, view, weighting), Some(i32::from(view.neighbors_of(i).len() > 0)))
    }
}

impl Describe for Gather {
    fn needs(&self) -> sans::behavior::Needs {
        sans::behavior::Needs::UNIT_VECTORS | sans::behavior::Needs::STATES
    }
}

/// Every sample's states, robot by robot.
struct States(Vec<i32>);
impl sans::engine::Observer for States {
    fn observe(&mut self, s: &sans::engine::Sample<'_>) -> Result<(), sans::engine::OutputError> {
        assert!(s.states.is_some(), "a behaviour with states, an observer that reads samples");
        self.0.extend((0..s.len()).map(|i| s.state(i)));
        Ok(())
    }
}

#[test]
fn a_behaviour_outside_sans_uses_the_block_helpers_and_its_states_reach_the_samples() {
    let mut registry = Registry::builtin();
    registry.register("gather_fast", |_, _| Ok(Box::new(Gather { fast: true })));
    registry.register("gather_slow", |_, _| Ok(Box::new(Gather { fast: false })));
    let text = |kind: &str| {
        std::fs::read_to_string("scenarios/boids.toml").unwrap().replace("duration_s = 200.0", "duration_s = 5.0")
            + &format!("\n[[behavior]]\nkind = \"{kind}\"\ngain = 0.5\n")
    };
    let load = |kind: &str| Scenario::from_text(Path::new("scenarios/gather.toml"), &text(kind), &registry).unwrap();
    let (fast, slow) = (load("gather_fast"), load("gather_slow"));
    assert!(fast.swarm.count > 64, "large enough for blocks of records");
    let (a, b) = (
        common::trace(&fast, sans::engine::NeighborSearch::Auto),
        common::trace(&slow, sans::engine::NeighborSearch::Auto),
    );
    assert_eq!(a.positions, b.positions, "the block path's sums are the per-robot loop's, bit for bit");
    // The states, written as the robots decided, are what a recorder reads.
    let mut states = States(Vec::new());
    sans::Simulation::new(&fast).run(&mut states).unwrap();
    assert!(states.0.iter().all(|s| *s == 0 || *s == 1));
    assert!(states.0.contains(&1), "robots with neighbours are in state 1");
}
