//! Invariants over random swarms (proptest): the state stays finite, each robot moves
//! exactly at its speed, and the grid search finds what all pairs finds.

use crate::common;

use proptest::prelude::*;

fn scenario(count: usize, seed: u64, model: &str, behaviors: &str) -> sans::Scenario {
    common::scenario(&format!(
        r#"
        duration_s = 0.5
        seed = {seed}
        [field]
        path = "../fields/complex.toml"
        [swarm]
        count = {count}
        speed_mps = 7.0
        comm_range_m = 40.0
        avoid_range_m = 4.0
        avoid_gain = 100.0
        [robot]
        model = "{model}"
        [initial]
        kind = "random"
        box = [-20.0, 20.0, -20.0, 20.0]
        {behaviors}
        "#
    ))
}

const STACK: &str = "[[behavior]]\nkind = \"find_max\"\nnormalize = true\n[[behavior]]\nkind = \"attract\"\n[[behavior]]\nkind = \"contour\"\nvalue = 10.0";

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn point_robots_move_at_their_speed(count in 1usize..40, seed in 0u64..1000) {
        let s = scenario(count, seed, "point", STACK);
        let t = common::trace(&s, sans::engine::NeighborSearch::Auto);
        for k in 1..t.positions.len() {
            for i in 0..count {
                let (a, b) = (t.positions[k - 1][i], t.positions[k][i]);
                let step = (b[0] - a[0]).hypot(b[1] - a[1]);
                prop_assert!((step - 7.0 * 0.01).abs() < 1e-9, "robot {} moved {} at sample {}", i, step, k);
            }
        }
    }

    #[test]
    fn omnibot_state_stays_finite_and_below_speed(count in 1usize..25, seed in 0u64..1000) {
        let s = scenario(count, seed, "omnibot", STACK);
        let t = common::trace(&s, sans::engine::NeighborSearch::Auto);
        for k in 1..t.positions.len() {
            for i in 0..count {
                let (a, b) = (t.positions[k - 1][i], t.positions[k][i]);
                prop_assert!(b[0].is_finite() && b[1].is_finite() && t.headings[k][i].is_finite());
                // A first-order lag never overshoots its command's speed.
                prop_assert!((b[0] - a[0]).hypot(b[1] - a[1]) <= 7.0 * 0.01 + 1e-9);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// The grid finds the neighbour sets all pairs finds (in its own order), and the
    /// metrics it feeds (least distance, collisions) are all pairs' exactly at sample 0.
    #[test]
    fn the_grid_finds_what_all_pairs_finds(
        count in 65usize..400,
        seed in 0u64..1000,
        side in 5.0f64..200.0,
        range in 0.5f64..30.0,
    ) {
        let text = format!(
            "duration_s = 0.01\nseed = {seed}\n[field]\npath = \"../fields/complex.toml\"\n[swarm]\ncount = {count}\nspeed_mps = 1.0\ncomm_range_m = {range}\navoid_range_m = 0.3\nrobot_radius_m = 0.4\n[robot]\nmodel = \"point\"\n[initial]\nkind = \"random\"\nbox = [0.0, {side}, 0.0, {side}]\n[[behavior]]\nkind = \"attract\"\n"
        );
        let s = common::scenario(&text);
        let sets = |search| {
            let mut t = common::trace(&s, search);
            t.neighbors[0].iter_mut().for_each(|l| l.sort_unstable());
            t.neighbors.swap_remove(0)
        };
        prop_assert_eq!(sets(sans::engine::NeighborSearch::Grid), sets(sans::engine::NeighborSearch::AllPairs));
        let metrics = |search| {
            let mut first = FirstSample(sans::metrics::Accumulator::new(&s));
            sans::Simulation::with_search(&s, search).run(&mut first).expect("runs");
            let m = first.0.finish();
            (m.min_pairwise_distance_m, m.collisions)
        };
        prop_assert_eq!(metrics(sans::engine::NeighborSearch::Grid), metrics(sans::engine::NeighborSearch::AllPairs));
    }
}

/// Hands only sample 0 on (after one step the two searches' positions differ by
/// rounding).
struct FirstSample(sans::metrics::Accumulator);

impl sans::engine::Observer for FirstSample {
    fn observe(&mut self, sample: &sans::engine::Sample<'_>) -> Result<(), sans::engine::OutputError> {
        if sample.k == 0 {
            self.0.observe(sample)?;
        }
        Ok(())
    }
}
