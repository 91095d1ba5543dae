//! Results do not depend on the thread count or on the neighbour search.

use crate::common;

use sans::engine::NeighborSearch;

/// Enough robots (600 > `PARALLEL_MIN_ROBOTS`) that every stage runs across threads,
/// and the grid search is used.
const SWARM: &str = r#"
    name = "determinism"
    duration_s = 0.5
    seed = 11
    [field]
    path = "../fields/complex.toml"
    [swarm]
    count = 600
    speed_mps = 5.0
    comm_range_m = 12.0
    avoid_range_m = 3.0
    avoid_gain = 100.0
    [robot]
    model = "omnibot"
    [initial]
    kind = "random"
    box = [-100.0, 100.0, -100.0, 100.0]
    [[behavior]]
    kind = "find_max"
    gain = 8.0
    normalize = true
    [[behavior]]
    kind = "attract"
    normalize = true
"#;

fn on_threads(n: usize, scenario: &sans::Scenario, search: NeighborSearch) -> common::Trace {
    rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(|| common::trace(scenario, search))
}

#[test]
fn one_two_and_eight_threads_give_identical_samples() {
    let s = common::scenario(SWARM);
    let one = on_threads(1, &s, NeighborSearch::Auto);
    assert_eq!(one.positions.len(), s.steps() + 1);
    for n in [2, 8] {
        let other = on_threads(n, &s, NeighborSearch::Auto);
        if let Some(d) = common::first_difference(&one, &other) {
            panic!("1 and {n} threads diverged at {d}");
        }
        assert_eq!(one.neighbors, other.neighbors);
    }
}

#[test]
fn grid_and_all_pairs_agree_over_one_second() {
    let text = SWARM.replace("duration_s = 0.5", "duration_s = 1.0");
    let s = common::scenario(&text);
    let grid = on_threads(2, &s, NeighborSearch::Grid);
    let pairs = on_threads(2, &s, NeighborSearch::AllPairs);
    // The grid lists its neighbours in its own fixed order (cells row by row), all
    // pairs in ascending index order: the same sets.
    let as_sets = |t: &common::Trace| -> Vec<Vec<Vec<u32>>> {
        let mut n = t.neighbors.clone();
        n.iter_mut().flatten().for_each(|l| l.sort_unstable());
        n
    };
    assert!(pairs.neighbors.iter().flatten().all(|l| l.is_sorted()), "all pairs lists ascending");
    assert_eq!(as_sets(&grid), as_sets(&pairs), "the two searches found different neighbour sets");
    let mut worst = 0.0f64;
    for (a, b) in grid.positions.iter().zip(&pairs.positions) {
        for (p, q) in a.iter().zip(b) {
            worst = worst.max((p[0] - q[0]).abs()).max((p[1] - q[1]).abs());
        }
    }
    assert!(worst <= 1e-9, "positions differ by {worst} m");
    // The swarm is dense enough that the neighbour lists are not trivial.
    let mean_neighbors = grid.neighbors[0].iter().map(Vec::len).sum::<usize>() as f64 / 600.0;
    assert!(mean_neighbors > 1.0, "{mean_neighbors}");
}

#[test]
fn the_same_seed_gives_the_same_run_and_another_seed_another() {
    let s = common::scenario(&SWARM.replace("count = 600", "count = 20"));
    let a = common::trace(&s, NeighborSearch::Auto);
    let b = common::trace(&s, NeighborSearch::Auto);
    assert!(common::first_difference(&a, &b).is_none());
    let other = common::scenario(&SWARM.replace("count = 600", "count = 20").replace("seed = 11", "seed = 12"));
    let c = common::trace(&other, NeighborSearch::Auto);
    assert_ne!(a.positions[0], c.positions[0]);
}

#[test]
fn metrics_are_the_same_on_one_and_many_threads() {
    // Dense enough that the grid scans 5 by 5 cells and robots touch (collisions and the
    // least distance come from the search's chunks, merged in chunk order).
    let text = SWARM
        .replace("box = [-100.0, 100.0, -100.0, 100.0]", "box = [-30.0, 30.0, -30.0, 30.0]")
        .replace("count = 600", "count = 1500");
    let s = common::scenario(&text);
    let on = |n: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(|| sans::run::metrics_only(&s).unwrap())
    };
    let one = on(1);
    assert!(one.collisions > 0, "robots touch");
    for n in [2, 8] {
        assert_eq!(on(n), one, "{n} threads");
    }
}

#[test]
fn a_large_mission_with_velocity_commands_is_the_same_on_one_and_many_threads() {
    // 600 robots: the parallel stages and the grid's reordered slots carry the mission's
    // phase, its marks and the robots' commanded speeds.
    let text = SWARM
        .replace("count = 600", "count = 600\ncommand = \"velocity\"")
        .replace("duration_s = 0.5", "duration_s = 1.0")
        .replace(
            "[[behavior]]\n    kind = \"find_max\"\n    gain = 8.0\n    normalize = true\n",
            "[[phase]]\n    name = \"climb\"\n    [[phase.behavior]]\n    kind = \"find_max\"\n    gain = 4.0\n    \
             [[phase.exit]]\n    after_s = 0.3\n    mark = true\n    next = \"away\"\n    \
             [[phase]]\n    name = \"away\"\n    [[phase.behavior]]\n    kind = \"avoid_marks\"\n    range_m = 80.0\n    \
             gain = 3.0\n    [[phase.exit]]\n    metric = { name = \"spread_m\", above = 0.0, for_s = 0.4 }\n    \
             next = \"climb\"\n",
        );
    let s = common::scenario(&text);
    assert_eq!(s.mission.phases.len(), 2);
    let run = |n: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(|| {
            let mut t = common::Trace::default();
            let mut sim = sans::Simulation::new(&s);
            sim.run(&mut t).unwrap();
            let m = sim.mission().unwrap();
            (t, m.changes.clone(), m.marks.clone(), sim.speeds())
        })
    };
    let one = run(1);
    // climb 0.3 s, away 0.4 s, climb again: two changes, one mark.
    assert_eq!(one.1.len(), 2, "{:?}", one.1);
    assert_eq!(one.2.len(), 1);
    assert!(one.3.iter().any(|v| *v > 0.0 && *v < 5.0), "some robots move below M_v");
    for n in [2, 8] {
        let other = run(n);
        if let Some(d) = common::first_difference(&one.0, &other.0) {
            panic!("1 and {n} threads diverged at {d}");
        }
        assert_eq!(one.0.phases, other.0.phases);
        assert_eq!((&one.1, &one.2, &one.3), (&other.1, &other.2, &other.3), "{n} threads");
    }
}

#[test]
fn the_start_a_resource_check_drew_is_the_one_the_simulation_would_draw() {
    use sans::engine::{Schedule, Simulation, Source, resources};
    // boids.toml: a random start on a torus (the drawn start is wrapped as a drawn one is).
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/boids.toml");
    let s = sans::Scenario::load(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap().replace("seed = 1", "seed = 2");
    let other = sans::Scenario::from_text(&path, &text, &sans::behavior::Registry::builtin()).unwrap();
    let checked = resources::check_keeping_start(&s).unwrap();
    let drawn = Simulation::new(&s).positions();
    let from_check = Simulation::checked(&s, Schedule::standard(), Source::Simulated, checked.clone()).positions();
    assert_eq!(from_check, drawn);
    // Another scenario's check is not taken for its start.
    let mixed = Simulation::checked(&other, Schedule::standard(), Source::Simulated, checked).positions();
    assert_eq!(mixed, Simulation::new(&other).positions());
    assert_ne!(mixed, drawn);
}
