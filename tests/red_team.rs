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
