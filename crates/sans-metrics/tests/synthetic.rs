//! Metrics from hand-made sample streams, where the right answer is known.

use std::path::Path;

use sans_behavior::{Neighbors, Registry, SwarmView};
use sans_engine::{Observer, Sample, Scenario};
use sans_metrics::Accumulator;

fn scenario(behavior: &str, count: usize, duration_s: f64) -> Scenario {
    let text = format!(
        "duration_s = {duration_s}\n[field]\npath = \"../../fields/single_source.toml\"\n[swarm]\ncount = {count}\nspeed_mps = 1.0\n{behavior}\n"
    );
    Scenario::from_text(Path::new("test.toml"), &text, &Registry::builtin()).unwrap()
}

/// Feeds the accumulator samples whose positions `path(k)` gives.
fn feed(s: &Scenario, path: impl Fn(usize) -> Vec<[f64; 2]>) -> sans_metrics::Metrics {
    feed_with(s, &Neighbors::new(s.swarm.count), path)
}

/// [`feed`] with `neighbors` the lists of every sample.
fn feed_with(s: &Scenario, neighbors: &Neighbors, path: impl Fn(usize) -> Vec<[f64; 2]>) -> sans_metrics::Metrics {
    let mut acc = Accumulator::new(s);
    let last = s.steps();
    let mut previous: Option<Vec<[f64; 2]>> = None;
    for k in 0..=last {
        let positions = path(k);
        let values: Vec<f64> = positions.iter().map(|p| s.field.value(*p)).collect();
        let zeros = vec![0.0; positions.len()];
        let east = vec![[1.0, 0.0]; positions.len()];
        let alive = vec![true; positions.len()];
        let view = SwarmView { headings: &zeros, bearings: &east, ..SwarmView::new(&positions, &values, neighbors) };
        acc.observe(&Sample {
            k,
            last,
            time_s: k as f64 * s.dt_s,
            positions: &positions,
            previous_positions: previous.as_deref(),
            headings: &zeros,
            values: &values,
            gradients: None,
            directions: &east,
            bearings: None,
            alive: &alive,
            robots: &[],
            slots: &[],
            moved_from: None,
            closest_pair_m: None,
            contact_onsets: 0,
            obstacle_stops: 0,
            space: s.space,
            phase: None,
            change: None,
            states: None,
            view,
        })
        .unwrap();
        previous = Some(positions);
    }
    acc.finish()
}

#[test]
fn one_and_a_half_laps_of_a_circular_contour() {
    // The 40 contour of the single source is the circle of radius 50 around (215, 150).
    let s = scenario("[[behavior]]\nkind = \"contour\"\nvalue = 40.0\nbuffer = 1.0", 1, 10.0);
    let m = feed(&s, |k| {
        let a = 1.5 * std::f64::consts::TAU * k as f64 / 1000.0;
        vec![[215.0 + 50.0 * a.cos(), 150.0 + 50.0 * a.sin()]]
    });
    assert_eq!(m.time_to_contour_s, Some(0.0));
    assert_eq!(m.percent_time_in_buffer, Some(100.0));
    let laps = m.distance_along_contour.unwrap();
    assert!((laps - 1.5).abs() < 0.01, "{laps}");
    assert_eq!(m.success, Some(true));
    // Backwards counts the same (the absolute value of the net progress).
    let back = feed(&s, |k| {
        let a = -0.75 * std::f64::consts::TAU * k as f64 / 1000.0;
        vec![[215.0 + 50.0 * a.cos(), 150.0 + 50.0 * a.sin()]]
    });
    assert!((back.distance_along_contour.unwrap() - 0.75).abs() < 0.01);
}

#[test]
fn an_open_contour_does_not_wrap() {
    // The 25 contour (radius 100 around (215, 150)) runs off the domain's right edge
    // at x = 300: what lies inside is one open arc, about 0.85 of the circle.
    let s = scenario("[[behavior]]\nkind = \"contour\"\nvalue = 25.0\nbuffer = 1.0", 1, 10.0);
    let lines = s.field.contours(25.0);
    assert_eq!(lines.components.len(), 1);
    assert!(!lines.components[0].closed);
    let arc = lines.components[0].length / (std::f64::consts::TAU * 100.0);
    assert!(arc > 0.8 && arc < 0.9, "{arc}");
}

#[test]
fn entering_late_and_leaving_the_buffer() {
    // Robot 0 sits on the contour; robot 1 starts at the peak (value 50) and reaches the
    // contour at t = 5 s, then stays there: 100% and 50%... of their samples after entry.
    let s = scenario("[[behavior]]\nkind = \"contour\"\nvalue = 25.0\nbuffer = 1.0", 2, 10.0);
    let m = feed(&s, |k| {
        let r1 = if k < 500 { 0.0 } else { 100.0 };
        let r0 = if k % 2 == 0 { 100.0 } else { 0.0 };
        vec![[215.0 + r0, 150.0], [215.0 + r1, 150.0]]
    });
    assert_eq!(m.time_to_contour_s, Some(5.0));
    let pct = m.percent_time_in_buffer.unwrap();
    // Robot 0: 501 of 1001 samples; robot 1: all 501 samples from its entry on.
    let want = f64::midpoint(100.0 * 501.0 / 1001.0, 100.0);
    assert!((pct - want).abs() < 1e-9, "{pct} vs {want}");
}

#[test]
fn rise_time_and_steady_state_error_of_a_straight_climb() {
    let s = scenario("[[behavior]]\nkind = \"find_max\"", 1, 10.0);
    // From (15, 150) straight to the peak at (215, 150) over 5 s, then stay.
    let m = feed(&s, |k| vec![[15.0 + 200.0 * (k.min(500) as f64 / 500.0), 150.0]]);
    let m0 = 50.0 / (1e-4 * 200.0f64.powi(2) + 1.0);
    let threshold = m0 + 0.9 * (50.0 - m0);
    // F along the path: first sample at or above the threshold.
    let first = (0..=1000usize)
        .find(|&k| {
            let x = 15.0 + 200.0 * (k.min(500) as f64 / 500.0);
            50.0 / (1e-4 * (x - 215.0f64).powi(2) + 1.0) >= threshold
        })
        .unwrap();
    assert_eq!(m.rise_time_s, Some(first as f64 * 0.01));
    assert!(m.steady_state_error.unwrap() < 1e-12);
    assert_eq!(m.success, Some(true));
    assert!((m.path_length_m.expect("robots work at the end") - 200.0).abs() < 1e-9);
}

#[test]
fn collisions_count_contact_onsets() {
    // Two robots (radius 0.5) beyond the communication range of each other's contacts
    // (R_s = 0.5 < 2 r, so the metrics test every pair): touching for samples 0-9,
    // apart for 10-19, touching again from 20 on: two onsets, not 80 touching samples.
    let text = "duration_s = 0.5\n[field]\npath = \"../../fields/single_source.toml\"\n[swarm]\ncount = 2\nspeed_mps = 1.0\ncomm_range_m = 0.5\n";
    let s = Scenario::from_text(Path::new("test.toml"), text, &Registry::builtin()).unwrap();
    let m = feed(&s, |k| {
        let gap = if (10..20).contains(&k) { 3.0 } else { 0.6 };
        vec![[0.0, 0.0], [gap, 0.0]]
    });
    assert_eq!(m.collisions, 2);
    assert_eq!(m.min_pairwise_distance_m, Some(0.6));
}

/// `connected_at_end` from the last sample's lists, where the graph is known: a pair
/// joined only through a robot one of them lists (the lists need not be symmetric)
/// counts, and two groups with no list between them do not.
#[test]
fn connected_at_end_follows_the_lists_either_way() {
    let s = scenario("[[behavior]]\nkind = \"find_max\"", 5, 1.0);
    let connected = |lists: &[Vec<u32>]| {
        feed_with(&s, &Neighbors::from_lists(lists), |_| vec![[0.0, 0.0]; 5]).connected_at_end == Some(true)
    };
    // 0-1-2 and 3-4, each edge listed by one end only (the higher robot listing the lower).
    let apart = [vec![], vec![0], vec![1], vec![], vec![3]];
    assert!(!connected(&apart));
    // Robot 2 hears robot 4: one graph.
    let joined = [vec![], vec![0], vec![1, 4], vec![], vec![3]];
    assert!(connected(&joined));
    // Robot 0 hears 4 and 2 hears 3 (the lower listing the higher): one graph again.
    assert!(connected(&[vec![4], vec![0], vec![1, 3], vec![], vec![]]));
    assert!(!connected(&[vec![1], vec![], vec![3], vec![4], vec![]]));
}
