//! docs/robustness.md's conclusions, each from the points of its sweep that back it: the
//! sweeps' own runs (their seeds, every replica), cut down to those points.

use crate::common;

use common::{SweepRun, successes};
use sans::Metrics;

/// The successes, out of 20, of `base` in `scenarios/<file>` at the points `keep` keeps.
fn rate(file: &str, base: &str, keep: impl Fn(&SweepRun) -> bool + Sync) -> usize {
    let ms = common::sweep_metrics(file, base, keep);
    assert_eq!(ms.len(), 20, "{file} {base}: one point, 20 replicas");
    successes(&ms)
}

/// A grid value as a number.
fn num(run: &SweepRun, key: &str) -> f64 {
    let v = &run.grid[key];
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).unwrap_or_else(|| panic!("{key}: {v}"))
}

fn word<'a>(run: &'a SweepRun, key: &str) -> &'a str {
    run.grid[key].as_str().unwrap()
}

#[test]
fn silent_failures_are_harmless_and_talking_obstacles_are_not() {
    // robust_failures: 10 robots, `failures.count` of them failing 5 s in.
    let max = |count: f64, mode: &'static str| {
        rate("robust_failures.toml", "max_complex", move |r| {
            num(r, "failures.count") == count && word(r, "failures.mode") == mode
        })
    };
    // Half failing silently: 95-100%; one static halves it (55%), three leave 25%, five 5%.
    assert!(max(5.0, "silent") >= 19, "five silent");
    assert_eq!([max(1.0, "static"), max(3.0, "static"), max(5.0, "static")], [11, 5, 1], "static");
    // Stuck robots: 95-100% with up to 3, 60% with 5.
    assert!(max(3.0, "stuck") >= 19 && max(5.0, "stuck") == 12, "stuck");
}

#[test]
fn noise_helps_the_climb_and_breaks_the_contour_only_when_larger_than_its_buffer() {
    let at = |base: &str, noise: f64| {
        common::sweep_metrics("robust_sensor.toml", base, move |r| num(r, "sensor.noise_sd") == noise)
    };
    let sse = |ms: &[Metrics]| common::mean_of(ms, |m| m.steady_state_error).0;
    let (quiet, loud) = (at("max_complex", 0.0), at("max_complex", 4.0));
    assert_eq!((successes(&quiet), successes(&loud)), (20, 20), "maxima finding at noise 0 and 4");
    common::assert_printed(sse(&quiet), "2.4", "the steady-state error without noise");
    common::assert_printed(sse(&loud), "1.1", "the steady-state error at noise 4");
    assert_eq!(successes(&at("contour_complex", 2.0)), 20, "the contour at noise 2");
    assert_eq!(successes(&at("contour_complex", 4.0)), 6, "the contour at noise 4: 30%");
}

#[test]
fn contour_following_is_fragile_to_lag_and_delay_and_maxima_finding_is_not() {
    let at = |base: &'static str, delay: f64, tau: f64| {
        rate("robust_lag.toml", base, move |r| num(r, "sensor.delay_steps") == delay && num(r, "sensor.tau_s") == tau)
    };
    assert_eq!(at("contour_complex", 0.0, 0.1), 0, "a lag of 0.1 s ends contour success");
    assert_eq!(at("contour_complex", 5.0, 0.0), 14, "a delay of 5 steps leaves 70%");
    assert_eq!(at("contour_complex", 20.0, 0.0), 0, "a delay of 20 steps leaves none");
    for (delay, tau) in [(20.0, 0.0), (0.0, 0.1)] {
        assert!(at("max_complex", delay, tau) >= 19, "maxima finding at delay {delay}, lag {tau}");
    }
}

#[test]
fn lost_messages_cost_little() {
    let at = |base: &'static str, drop: f64, delay: f64| {
        rate("robust_comm.toml", base, move |r| {
            num(r, "comm.drop_probability") == drop && num(r, "comm.delay_steps") == delay
        })
    };
    assert_eq!((at("max_complex", 0.5, 0.0), at("contour_complex", 0.5, 0.0)), (20, 20), "half the messages lost");
    let delayed = at("contour_complex", 0.0, 10.0);
    assert!((18..=19).contains(&delayed), "a 0.1 s delay costs the contour 5-10%: {delayed} of 20");
}

#[test]
fn among_obstacles_the_small_swarm_gets_round_and_the_large_one_gets_caught() {
    let at =
        |base: &'static str, count: f64| rate("robust_obstacles.toml", base, move |r| num(r, "swarm.count") == count);
    // 5 robots reach the maximum in 90% of the runs among the obstacles (35% without);
    // 10 in only 25%.
    assert_eq!([at("max_obstacles", 5.0), at("max_complex", 5.0), at("max_obstacles", 10.0)], [18, 7, 5]);
}
