//! Invariants over random swarms (proptest): the state stays finite and each robot
//! moves exactly at its speed.

mod common;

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
