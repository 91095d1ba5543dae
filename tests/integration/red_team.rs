//! The new input surface, red-teamed (issue 20, part 4): every key of the missions, the
//! real world, the testbed, the cluster and the adaptive behaviours out of its domain is
//! refused by `sans validate` with exit 2 and one line naming the key. Each case is a
//! shipped scenario with one value changed; each was accepted before it was refused.

use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// `scenarios/<base>.toml` with `from` replaced by `to` (which must occur; an empty
/// `from` appends `to`), validated.
fn refused(base: &str, from: &str, to: &str, key: &str, want: &str) {
    refused_with(base, &[(from, to)], key, want);
}

/// `scenarios/<base>.toml` with each `(from, to)` of `changes` made, validated.
fn refused_with(base: &str, changes: &[(&str, &str)], key: &str, want: &str) {
    let mut text = std::fs::read_to_string(Path::new(ROOT).join("scenarios").join(format!("{base}.toml"))).unwrap();
    for (from, to) in changes {
        if from.is_empty() {
            text.push_str(to);
        } else {
            assert!(text.contains(from), "{base}.toml has no `{from}`");
            text = text.replacen(from, to, 1);
        }
    }
    let to = changes.iter().map(|(_, to)| *to).collect::<Vec<_>>().join("; ");
    let dir = std::env::temp_dir().join(format!("sans-red-team-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{base}-{}.toml", text.len() ^ to.len() ^ want.len()));
    let text = text.replace("\"../fields/", &format!("\"{ROOT}/fields/"));
    std::fs::write(&path, text).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_sans")).args(["validate", path.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{base}: `{to}` was accepted: {}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(&format!("key `{key}`")) && err.contains(want), "{base}: `{to}`: {err}");
}

#[test]
fn real_world_spreads_are_bounded_where_their_arithmetic_would_overflow() {
    let sensor = |body: &str| format!("\n[sensor]\n{body}\n");
    for (body, key, want) in [
        ("noise_sd = 1e308", "sensor.noise_sd", "expected a number from 0 to 1e100, found 1e308"),
        ("offset_sd = 1e200", "sensor.offset_sd", "from 0 to 1e100"),
        ("gain_sd = 2.0", "sensor.gain_sd", "from 0 to 1, found 2"),
        ("quantum = 1e-320", "sensor.quantum", "expected 0 (none) or at least 1e-300"),
        ("tau_s = 1e308", "sensor.tau_s", "from 0 to 1e100"),
    ] {
        refused("max_complex", "", &sensor(body), key, want);
    }
    for (body, key, want) in [
        ("[actuation]\nbearing_sd_rad = 1e308", "actuation.bearing_sd_rad", "from 0 to 6.28"),
        ("[actuation]\nspeed_sd = 1e200", "actuation.speed_sd", "from 0 to 1, found 1e200"),
        ("[comm]\nposition_sd_m = 1e308", "comm.position_sd_m", "from 0 to 1e150"),
        ("[failures]\nscheduled = [{ robot = 1 }]", "failures.scheduled[0].at_s", "missing"),
    ] {
        refused("max_complex", "", &format!("\n{body}\n"), key, want);
    }
}

#[test]
fn testbed_keys_that_sans_drive_could_not_drive_are_refused_before_it_tries() {
    for (from, to, key, want) in [
        ("timeout_s = 0.5", "timeout_s = 1e20", "testbed.timeout_s", "expected seconds from 0.01 to 3600, found 1e20"),
        ("timeout_s = 0.5", "timeout_s = 0.001", "testbed.timeout_s", "from 0.01 to 3600"),
        ("rate_hz = 10.0", "rate_hz = 0.01", "testbed.rate_hz", "at least one control step in duration_s = 30"),
        ("rate_hz = 10.0", "rate_hz = 1e-300", "testbed.rate_hz", "found 1e-300"),
        // `{robot}` a whole segment, once: Zenoh takes its wildcard so only.
        ("\"/{robot}/pose\"", "\"/robot_{robot}/pose\"", "testbed.pose_topic", "`{robot}` as one whole segment"),
        ("\"/{robot}/reading\"", "\"/{robot}_reading\"", "testbed.reading_topic", "one whole segment"),
        ("\"/{robot}/pose\"", "\"/{robot}/{robot}\"", "testbed.pose_topic", "one whole segment"),
        // One topic for two kinds, or for two robots.
        ("\"/{robot}/reading\"", "\"/{robot}/pose\"", "testbed.reading_topic", "which pose_topic gives robot `r0`"),
        // ROS 2's limit on a topic's length.
        ("\"r3\"", &format!("\"r{}\"", "x".repeat(300)), "testbed.pose_topic", "at most 247 characters"),
    ] {
        refused("testbed_min", from, to, key, want);
    }
    // Two robots' topics that meet: robot `pose`'s pose is `/lab/pose`, and so is robot
    // `lab`'s reading.
    refused_with(
        "testbed_min",
        &[
            ("robots = [\"r0\", \"r1\", \"r2\", \"r3\"]", "robots = [\"r0\", \"r1\", \"pose\", \"lab\"]"),
            ("\"/{robot}/pose\"", "\"/lab/{robot}\""),
            ("\"/{robot}/reading\"", "\"/{robot}/pose\""),
        ],
        "testbed.reading_topic",
        "gives robot `lab` the topic `/lab/pose`, which pose_topic gives robot `pose`",
    );
}

#[test]
fn a_cluster_whose_arithmetic_would_overflow_is_refused() {
    // Past 1e6 m or m/s the cluster stood still without a word; a triangle wider than the
    // communication range stays allowed (its members stop, as when one falls silent).
    for (from, to, key, want) in [
        (
            "shape = [20.0, 20.0, 60.0]",
            "shape = [1e200, 20.0, 60.0]",
            "behavior[0].shape",
            "at most 1e6 m, found [1e200, 20, 60]",
        ),
        ("speed_mps = 40.0", "speed_mps = 1e308", "behavior[0].speed_mps", "at most 1e6 m/s, found 1e308"),
        ("shape_gain = 1.0", "shape_gain = 1e308", "behavior[0].shape_gain", "at most 1e6"),
    ] {
        refused("cluster_max", from, to, key, want);
    }
}

#[test]
fn contours_and_missions_refuse_what_could_never_hold() {
    refused("contour_complex", "buffer = 1.0", "buffer = 0.0", "behavior[0].buffer", "greater than 0");
    refused(
        "contour_adaptive",
        "band_m = 2.5",
        "band_m = 2.5\nbuffer_max = 0.1",
        "behavior[0].buffer_max",
        "its default",
    );
    for (to, key, want) in [
        ("below = -1.0", "phase[0].exit[1].metric.below", "never hold"),
        ("below = 75.0, for_s = 1e300", "phase[0].exit[1].metric.for_s", "found 1e300"),
    ] {
        refused("map_maxima", "below = 75.0", to, key, want);
    }
    for (name, want) in
        [("\" \"", "no space at either end"), ("\"climb \"", "no space"), ("\"cl\\u200bimb\"", "invisible")]
    {
        refused("map_maxima", "name = \"climb\"", &format!("name = {name}"), "phase[0].name", want);
    }
}

#[test]
fn validate_refuses_what_run_would_before_it_starts() {
    // A swarm too large for the memory, or too dense for its neighbour lists: `sans
    // validate` said ok, and `sans run` then refused it.
    let dir = std::env::temp_dir().join(format!("sans-red-team-{}-large", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (count, extra, want) in [
        (1_000_000, "[sensor]\ndelay_steps = 100000\n", "robots need at least"),
        (10_000_000, "", "neighbours at the start"),
    ] {
        let path = dir.join(format!("large-{count}.toml"));
        let body = format!(
            "duration_s = 1.0\ndt_s = 0.1\n[field]\npath = \"{ROOT}/fields/flat.toml\"\n[swarm]\ncount = {count}\n\
             speed_mps = 1.0\ncomm_range_m = 10.0\n[initial]\nkind = \"random\"\nbox = [0.0, 1.0, 0.0, 1.0]\n\
             [[behavior]]\nkind = \"wander\"\n{extra}"
        );
        std::fs::write(&path, body).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_sans")).args(["validate", path.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.code() == Some(2) && err.contains(want), "{count}: {err}");
    }
}

#[test]
fn the_issues_list_of_bad_values_is_refused_naming_each_key() {
    // The new tables' keys the issue names, each out of its domain in a shipped file.
    let cases: &[(&str, &str, &str, &str, &str)] = &[
        // Negative or NaN times, rates, widths and sigmas.
        ("map_maxima", "after_s = 30.0", "after_s = -1.0", "phase[0].exit[2].after_s", "expected seconds in (0"),
        ("map_maxima", "on_feature_s = 2.0", "on_feature_s = nan", "phase[0].exit[0].on_feature_s", "finite"),
        ("map_maxima", "range_m = 60.0", "range_m = -60.0", "phase[0].behavior[1].range_m", "greater than 0"),
        ("contour_adaptive", "band_m = 2.5", "band_m = nan", "behavior[0].band_m", "finite"),
        ("max_complex", "", "\n[sensor]\nnoise_sd = -0.5\n", "sensor.noise_sd", "0 or more"),
        ("max_complex", "", "\n[failures]\nrate_per_s = nan\n", "failures.rate_per_s", "finite"),
        ("max_complex", "", "\n[comm]\nposition_sd_m = -1.0\n", "comm.position_sd_m", "0 or more"),
        // Probabilities past 1; counts past the swarm; a robot that does not exist.
        ("max_complex", "", "\n[comm]\ndrop_probability = 1.5\n", "comm.drop_probability", "in [0, 1]"),
        ("max_complex", "", "\n[failures]\ncount = 6\n", "failures.count", "expected at most 5 robots"),
        (
            "max_complex",
            "",
            "\n[failures]\nscheduled = [{ robot = 5, at_s = 1.0 }]\n",
            "failures.scheduled[0].robot",
            "below swarm.count = 5",
        ),
        // A polygon of fewer than three points.
        (
            "max_complex",
            "",
            "\n[[obstacle]]\nkind = \"polygon\"\npoints = [[0.0, 0.0], [1.0, 1.0]]\n",
            "obstacle[0].points",
            "at least 3 points",
        ),
        // Two phases of one name; two robots of one name; a name ROS 2 would refuse.
        ("map_maxima", "name = \"leave\"", "name = \"climb\"", "phase[1].name", "`climb` names two phases"),
        ("testbed_min", "\"r3\"", "\"r0\"", "testbed.robots", "`r0` names two robots"),
        ("testbed_min", "\"r3\"", "\"3r\"", "testbed.robots", "starts with a digit"),
        ("testbed_min", "\"r3\"", "\"r-3\"", "testbed.robots", "a character other than"),
        // A delay that cannot be allocated is refused at run time with the figures
        // (`tests/integration/findings.rs`); one past the limit is refused here.
        ("max_complex", "", "\n[comm]\ndelay_steps = 100001\n", "comm.delay_steps", "at most 100000 steps"),
        // A degenerate cluster shape.
        ("cluster_max", "shape = [20.0, 20.0, 60.0]", "shape = [20.0, 20.0, 180.0]", "behavior[0].shape", "a triangle"),
        ("cluster_max", "shape = [20.0, 20.0, 60.0]", "shape = [0.0, 20.0, 60.0]", "behavior[0].shape", "p, q > 0"),
        (
            "cluster_max",
            "shape = [20.0, 20.0, 60.0]",
            "shape = [20.0, 20.0, 60.0]\nmembers = [0, 1, 1]",
            "behavior[0].members",
            "three different",
        ),
    ];
    for (base, from, to, key, want) in cases {
        refused(base, from, to, key, want);
    }
}
