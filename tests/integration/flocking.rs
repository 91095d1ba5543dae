//! model.md's "More behaviours" (align, cohere, wander, momentum) and "A wrapped world",
//! pinned by hand-computed cases and by runs.

use crate::common;

use sans::behavior::{Align, Cohere, Decide, Momentum, Neighbors, Space, SwarmView, Wander};
use sans::engine::NeighborSearch;

/// Lists with every other robot in range, in ascending order.
fn everyone(n: usize) -> Neighbors {
    Neighbors::all_pairs(n)
}

#[test]
fn align_is_the_mean_of_the_neighbours_bearings() {
    let positions = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
    let bearings = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]];
    let n = everyone(3);
    let view = SwarmView { bearings: &bearings, ..SwarmView::new(&positions, &[0.0; 3], &n) };
    // Robot 0 averages robots 1 and 2: ((0, 1) + (-1, 0)) / 2.
    assert_eq!(Align.vector(0, &view), [-0.5, 0.5]);
    // Its own bearing is not in it; an empty neighbourhood gives zero.
    let alone = Neighbors::new(3);
    let view = SwarmView { bearings: &bearings, ..SwarmView::new(&positions, &[0.0; 3], &alone) };
    assert_eq!(Align.vector(0, &view), [0.0, 0.0]);
}

#[test]
fn cohere_is_the_mean_offset_to_the_neighbours() {
    let positions = [[0.0, 0.0], [4.0, 0.0], [0.0, 2.0]];
    let n = everyone(3);
    let view = SwarmView::new(&positions, &[0.0; 3], &n);
    assert_eq!(Cohere.vector(0, &view), [2.0, 1.0], "offsets (4, 0) and (0, 2), not unit vectors");
    // On a torus the offsets are minimum images: (9, 0) from (1, 0) is (-2, 0) away.
    let wrapped = [[1.0, 0.0], [9.0, 0.0]];
    let n = everyone(2);
    let torus = Space::Torus { x0: 0.0, y0: 0.0, width: 10.0, height: 10.0 };
    let view = SwarmView { space: torus, ..SwarmView::new(&wrapped, &[0.0; 2], &n) };
    assert_eq!(Cohere.vector(0, &view), [-2.0, 0.0]);
}

#[test]
fn momentum_is_the_robots_own_last_bearing() {
    let positions = [[0.0, 0.0], [1.0, 0.0]];
    let bearings = [[0.6, 0.8], [0.0, -1.0]];
    let n = everyone(2);
    let view = SwarmView { bearings: &bearings, ..SwarmView::new(&positions, &[0.0; 2], &n) };
    assert_eq!(Momentum.vector(0, &view), [0.6, 0.8]);
    assert_eq!(Momentum.vector(1, &view), [0.0, -1.0]);
}

#[test]
fn wander_is_a_unit_vector_at_a_uniform_angle_keyed_by_robot_and_step() {
    let positions = vec![[0.0, 0.0]; 2000];
    let n = Neighbors::new(2000);
    let mut sectors = [0usize; 8];
    let mut first_step = Vec::new();
    for step in 0..2 {
        let view = SwarmView { step, seed: 5, ..SwarmView::new(&positions, &[0.0; 2000], &n) };
        for i in 0..2000 {
            let v = Wander.vector(i, &view);
            assert!((v[0].hypot(v[1]) - 1.0).abs() < 1e-15, "{v:?}");
            let a = v[1].atan2(v[0]).rem_euclid(std::f64::consts::TAU);
            sectors[(a / std::f64::consts::TAU * 8.0) as usize % 8] += 1;
            if step == 0 {
                first_step.push(v);
            } else {
                assert_ne!(v, first_step[i], "a new draw each step");
            }
        }
    }
    // 4,000 draws in 8 sectors: 500 each, give or take a few standard deviations (~21).
    assert!(sectors.iter().all(|&c| (400..600).contains(&c)), "{sectors:?}");
    // The draw follows the robot number, not the slot the engine keeps it in.
    let robots: Vec<u32> = (0..2000).rev().collect();
    let view = SwarmView { robots: &robots, seed: 5, ..SwarmView::new(&positions, &[0.0; 2000], &n) };
    assert_eq!(Wander.vector(1999, &view), first_step[0]);
}

/// The boids scenario at a size where the grid keeps its robots in cell order and
/// re-sorts them each step, on a torus, with every behaviour of model.md's "More
/// behaviours".
const BOIDS: &str = r#"
    duration_s = 20.0
    dt_s = 1.0
    seed = 3
    [field]
    path = "../fields/flat.toml"
    [world]
    wrap = true
    [swarm]
    count = 700
    speed_mps = 0.7
    comm_range_m = 6.0
    avoid_range_m = 2.0
    avoid_gain = 0.5
    robot_radius_m = 0.3
    [robot]
    model = "point"
    [initial]
    kind = "random"
    [[behavior]]
    kind = "cohere"
    gain = 0.08
    [[behavior]]
    kind = "align"
    gain = 0.3
    [[behavior]]
    kind = "wander"
    gain = 0.055
    [[behavior]]
    kind = "momentum"
    gain = 0.7
"#;

#[test]
fn a_torus_keeps_every_robot_in_the_domain_and_finds_neighbours_across_its_edges() {
    let s = common::scenario(BOIDS);
    let t = common::trace(&s, NeighborSearch::Auto);
    let mut across = 0;
    for (k, ps) in t.positions.iter().enumerate() {
        for (i, p) in ps.iter().enumerate() {
            assert!((0.0..100.0).contains(&p[0]) && (0.0..100.0).contains(&p[1]), "sample {k} robot {i}: {p:?}");
            for &j in &t.neighbors[k][i] {
                let q = ps[j as usize];
                let d = s.space.offset(*p, q);
                assert!(d[0].hypot(d[1]) < 6.0 + 1e-9);
                across += usize::from((p[0] - q[0]).abs() > 50.0 || (p[1] - q[1]).abs() > 50.0);
            }
        }
    }
    assert!(across > 0, "some neighbours are across an edge");
    // A centroid means nothing on a torus: no success, nothing along a contour.
    let m = sans::run::metrics_only(&s).unwrap();
    assert_eq!(m.success, None);
    assert!(m.path_length_m.is_some_and(|p| (p - 0.7 * 20.0).abs() < 1e-9), "{:?}", m.path_length_m);
}

/// Counts the samples whose slots changed since the previous one.
#[derive(Default)]
struct Reorders(usize);

impl sans::engine::Observer for Reorders {
    fn observe(&mut self, s: &sans::engine::Sample<'_>) -> Result<(), sans::engine::OutputError> {
        self.0 += usize::from(s.moved_from.is_some());
        Ok(())
    }
}

#[test]
fn the_grid_and_all_pairs_agree_on_a_torus_with_the_robots_re_sorted_every_step() {
    let s = common::scenario(&BOIDS.replace("duration_s = 20.0", "duration_s = 6.0"));
    let mut reorders = Reorders::default();
    sans::Simulation::with_search(&s, NeighborSearch::Grid).run(&mut reorders).unwrap();
    assert_eq!(reorders.0, 7, "the grid is rebuilt (and the robots re-sorted) before every sample");
    let grid = common::trace(&s, NeighborSearch::Grid);
    let pairs = common::trace(&s, NeighborSearch::AllPairs);
    for (k, (a, b)) in grid.neighbors.iter().zip(&pairs.neighbors).enumerate() {
        for (i, (la, lb)) in a.iter().zip(b).enumerate() {
            let mut la = la.clone();
            la.sort_unstable();
            assert_eq!(&la, lb, "sample {k} robot {i}");
        }
    }
    let worst = grid
        .positions
        .iter()
        .zip(&pairs.positions)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p[0] - q[0]).abs().max((p[1] - q[1]).abs())))
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst}");
}

#[test]
fn boids_are_the_same_on_one_two_and_eight_threads() {
    let s = common::scenario(BOIDS);
    let on = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| common::trace(&s, NeighborSearch::Auto))
    };
    let one = on(1);
    for n in [2, 8] {
        assert!(common::first_difference(&one, &on(n)).is_none(), "{n} threads");
    }
}

#[test]
fn skipping_unused_unit_vectors_changes_no_bit() {
    // With no behaviour that reads distances or unit vectors, the records skip them and
    // avoidance computes its own; a zero-gain attract makes the engine compute them all.
    // Adding `0 * attract` to a sum changes no bit, so the runs must be identical.
    let lean = common::scenario(BOIDS);
    let full = common::scenario(&format!("{BOIDS}\n    [[behavior]]\n    kind = \"attract\"\n    gain = 0.0\n"));
    let a = common::trace(&lean, NeighborSearch::Auto);
    let b = common::trace(&full, NeighborSearch::Auto);
    assert!(common::first_difference(&a, &b).is_none());
    // Robots do come within R_a of each other, so avoidance had work to do.
    let within = a.positions.iter().any(|ps| {
        (0..ps.len()).any(|i| {
            (i + 1..ps.len()).any(|j| {
                let d = lean.space.offset(ps[i], ps[j]);
                d[0].hypot(d[1]) < 2.0
            })
        })
    });
    assert!(within);
}

#[test]
fn goto_on_a_torus_takes_the_short_way_round() {
    let text = r#"
        duration_s = 3.0
        dt_s = 0.1
        [field]
        path = "../fields/flat.toml"
        [world]
        wrap = true
        [swarm]
        count = 1
        speed_mps = 1.0
        [robot]
        model = "point"
        [initial]
        kind = "manual"
        positions = [[2.0, 50.0]]
        [[behavior]]
        kind = "goto"
        goal = [98.0, 50.0]
    "#;
    let t = common::trace(&common::scenario(text), NeighborSearch::Auto);
    // The goal is 4 m away through the edge at x = 0, 96 m the other way: after 3 s at
    // 1 m/s the robot is at x = -1, wrapped to 99.
    let last = t.positions.last().unwrap()[0];
    assert!((last[0] - 99.0).abs() < 1e-9 && (last[1] - 50.0).abs() < 1e-12, "{last:?}");
}

#[test]
fn collisions_count_contact_onsets_in_the_engine() {
    // Two robots cross each other's path head on: each passes within 2 r of the other
    // once, so one onset, though they touch over several samples.
    let text = r#"
        duration_s = 4.0
        dt_s = 0.01
        [field]
        path = "../fields/flat.toml"
        [swarm]
        count = 2
        speed_mps = 2.0
        avoid_gain = 0.0
        robot_radius_m = 0.5
        [robot]
        model = "point"
        [initial]
        kind = "manual"
        positions = [[46.0, 50.0], [54.0, 50.3]]
        headings_rad = [0.0, 3.141592653589793]
        [[behavior]]
        kind = "momentum"
    "#;
    let s = common::scenario(text);
    let m = sans::run::metrics_only(&s).unwrap();
    assert_eq!(m.collisions, 1, "{m:?}");
    assert!(m.min_pairwise_distance_m.unwrap() < 0.31);
}

/// Every sample of a run, and its metrics, with an observer that reads the neighbour
/// lists or one that does not (where none does, and the behaviours read only their
/// neighbours' sums, the search finds the sums without lists).
struct Seen {
    run: sans::record::Trace,
    metrics: sans::metrics::Accumulator,
    lists: bool,
}

impl sans::engine::Observer for Seen {
    fn observe(&mut self, s: &sans::engine::Sample<'_>) -> Result<(), sans::engine::OutputError> {
        self.run.push(s);
        self.metrics.observe(s)
    }

    fn reads_neighbor_lists(&self) -> bool {
        self.lists
    }
}

/// Steps `sim` to its end with `observer`, counting the steps whose search wrote no
/// list (found the sums instead).
fn steps_without_lists(sim: &mut sans::Simulation<'_>, observer: &mut dyn sans::engine::Observer) -> usize {
    let mut without = 0;
    while !sim.is_done() {
        sim.step(observer).unwrap();
        without += usize::from(sim.state().neighbors().is_none());
    }
    without
}

#[test]
fn the_neighbours_sums_found_in_the_scan_give_every_bit_the_lists_give() {
    // scenarios/boids.toml (1,000 birds on a torus, the cells along its seams wrapped),
    // the same on the plane, R_a beyond R_s (every neighbour pushes), and on the plane
    // with a goal and a region (behaviours that read no neighbour): each run's every
    // sample, and its metrics, the same bit for bit whether an observer reads the lists
    // (then the search writes them, and the behaviours read their records) or none does
    // (the sums, at every step but the last, on one thread and on two).
    let boids =
        std::fs::read_to_string("scenarios/boids.toml").unwrap().replace("duration_s = 200.0", "duration_s = 30.0");
    let beyond = boids.replace("avoid_range_m = 2.0", "avoid_range_m = 12.0").replace("count = 1000", "count = 600");
    let going = boids.replace("wrap = true", "wrap = false").replace("count = 1000", "count = 600")
        + "[[behavior]]\nkind = \"goto\"\ngoal = [20.0, 70.0]\ngain = 0.3\n"
        + "[[behavior]]\nkind = \"stay_within\"\nregion = [10.0, 90.0, 10.0, 90.0]\n";
    for text in [boids.clone(), boids.replace("wrap = true", "wrap = false"), beyond, going] {
        let s = common::scenario(&text);
        let on = |lists: bool, threads: usize| {
            let mut seen =
                Seen { run: sans::record::Trace::default(), metrics: sans::metrics::Accumulator::new(&s), lists };
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let without = pool.install(|| steps_without_lists(&mut sans::Simulation::new(&s), &mut seen));
            (common::Trace { run: seen.run, neighbors: Vec::new() }, seen.metrics.finish(), without)
        };
        let (lists, by_lists, without) = on(true, 1);
        assert_eq!((lists.positions.len(), without), (31, 0));
        for threads in [1, 2] {
            let (sums, by_sums, without) = on(false, threads);
            assert_eq!(without, 30, "the sums at every step but the last");
            assert_eq!(common::first_difference(&lists, &sums), None, "{threads} threads");
            assert_eq!(format!("{by_sums:?}"), format!("{by_lists:?}"), "{threads} threads");
        }
        // The birds moved, and came within R_a of each other.
        assert!(by_lists.min_pairwise_distance_m.is_some_and(|d| d < 2.0), "{by_lists:?}");
    }
}

/// A stage of one's own that reads the step's neighbour lists.
struct ReadsLists;

impl sans::engine::Stage for ReadsLists {
    fn name(&self) -> &'static str {
        "reads_lists"
    }

    fn run(&mut self, step: &mut sans::engine::Step<'_>) -> Result<(), sans::engine::EngineError> {
        assert!(step.state().neighbors().is_some(), "a stage that reads the lists has them");
        Ok(())
    }
}

#[test]
fn the_sums_stand_in_for_the_lists_only_where_nothing_reads_them() {
    // boids.toml's birds take the sums; each of these keeps the lists at every step: a
    // behaviour that reads them, robots with a size (contacts), messages (`[comm]`),
    // failures, a mission, a stage of one's own, and an observer that reads them (for
    // the steps it is handed to).
    let boids =
        std::fs::read_to_string("scenarios/boids.toml").unwrap().replace("duration_s = 200.0", "duration_s = 6.0");
    let without = |text: &str| steps_without_lists(&mut sans::Simulation::new(&common::scenario(text)), &mut ());
    assert_eq!(without(&boids), 6);
    let mission = boids.replace(
        "[[behavior]]\nkind = \"cohere\"",
        "[[phase]]\nname = \"flock\"\n[[phase.behavior]]\nkind = \"cohere\"",
    );
    for keeps in [
        format!("{boids}[[behavior]]\nkind = \"attract\"\n"),
        boids.replace("robot_radius_m = 0.0", "robot_radius_m = 0.2"),
        format!("{boids}[comm]\ndelay_steps = 1\n"),
        format!("{boids}[failures]\nrate_per_s = 0.01\n"),
        mission,
    ] {
        assert_eq!(without(&keeps), 0, "{keeps}");
    }
    let s = common::scenario(&boids);
    let mut schedule = sans::engine::Schedule::standard();
    schedule.insert_after("hear", Box::new(ReadsLists)).unwrap();
    let mut own = sans::Simulation::with_schedule(&s, schedule, sans::engine::Source::Simulated);
    assert_eq!(steps_without_lists(&mut own, &mut ()), 0);
    // An observer that reads the lists from step 3 on: the lists from then.
    let mut sim = sans::Simulation::new(&s);
    let mut seen =
        Seen { run: sans::record::Trace::default(), metrics: sans::metrics::Accumulator::new(&s), lists: false };
    let mut found = Vec::new();
    while !sim.is_done() {
        seen.lists = sim.state().clock().k >= 3;
        sim.step(&mut seen).unwrap();
        found.push(sim.state().neighbors().is_some());
    }
    assert_eq!(found, [false, false, false, true, true, true, true]);
}
