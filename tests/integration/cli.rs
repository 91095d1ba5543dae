//! The `sans` command as a person uses it: outputs, exit statuses, error messages.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sans(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sans")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap()
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sans-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes a scenario beside a copy-free reference to the shipped fields.
fn scenario_file(dir: &Path, body: &str) -> PathBuf {
    let fields = Path::new(env!("CARGO_MANIFEST_DIR")).join("fields");
    let path = dir.join("s.toml");
    std::fs::write(&path, body.replace("FIELDS", &fields.display().to_string())).unwrap();
    path
}

const GOOD: &str = r#"name = "cli"
duration_s = 1.0
[field]
path = "FIELDS/single_source.toml"
[swarm]
count = 3
speed_mps = 10.0
[[behavior]]
kind = "find_max"
"#;

#[test]
fn run_writes_samples_and_metrics_and_refuses_a_used_folder() {
    let dir = temp("run");
    let s = scenario_file(&dir, GOOD);
    let out = dir.join("out");
    let o = sans(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("rise_time_s") && stdout.contains(&format!("wrote {}", out.display())), "{stdout}");
    let samples = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    let mut lines = samples.lines();
    assert_eq!(lines.next(), Some("t_s,robot,x_m,y_m,heading_rad,value,bearing_rad,reading,working"));
    assert_eq!(samples.lines().count(), 1 + 3 * 101);
    let first: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(first[..3], ["0", "0", "10"]);
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["scenario"], "cli");
    assert_eq!(metrics["seed"], 0);
    assert_eq!(metrics["sans_version"], sans::VERSION);
    for key in [
        "rise_time_s",
        "steady_state_error",
        "time_to_contour_s",
        "percent_time_in_buffer",
        "distance_along_contour",
        "success",
        "min_pairwise_distance_m",
        "collisions",
        "connected_at_end",
    ] {
        assert!(metrics["metrics"].get(key).is_some(), "metrics.json lacks {key}");
    }
    assert!(metrics["metrics"]["time_to_contour_s"].is_null());

    // A used folder is refused with exit 2, then replaced with --force.
    let again = sans(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(2));
    assert!(text(&again).1.contains("--force"));
    let forced = sans(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--force", "--threads", "1"]);
    assert!(forced.status.success());
    assert_eq!(std::fs::read_to_string(out.join("samples.csv")).unwrap(), samples, "a rerun must give identical bytes");
}

#[test]
fn the_default_output_folder_never_collides() {
    let dir = temp("default");
    let s = scenario_file(&dir, GOOD);
    let run = |_| {
        let o = Command::new(env!("CARGO_BIN_EXE_sans"))
            .args(["run", s.to_str().unwrap()])
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(o.status.success());
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        stdout.lines().find_map(|l| l.strip_prefix("wrote ")).unwrap().to_string()
    };
    let (a, b) = (run(0), run(1));
    assert_ne!(a, b);
    assert!(a.starts_with("out/cli-"), "{a}");
    assert!(dir.join(&b).join("metrics.json").exists());
}

/// Each bad input: exit 2, one message naming the place, never a panic.
#[test]
fn bad_input_gets_a_clear_message() {
    let dir = temp("bad");
    let cases: &[(&str, &str, &[&str])] = &[
        ("malformed", "name = \"x\nduration_s = 1.0\n", &["s.toml:1:", "string"]),
        (
            "unknown behaviour",
            &GOOD.replace("find_max", "atract"),
            &["s.toml:9:", "unknown behaviour `atract`", "did you mean `attract`?"],
        ),
        (
            "unknown key",
            &GOOD.replace("speed_mps", "sped_mps"),
            &["s.toml:7:", "swarm.sped_mps", "did you mean `speed_mps`?"],
        ),
        (
            "negative count",
            &GOOD.replace("count = 3", "count = -4"),
            &["s.toml:6:", "swarm.count", "at least 1, found -4"],
        ),
        ("nan", &GOOD.replace("duration_s = 1.0", "duration_s = nan"), &["s.toml:2:", "duration_s", "finite"]),
        (
            "zero dt",
            &GOOD.replace("duration_s = 1.0", "duration_s = 1.0\ndt_s = 0.0"),
            &["s.toml:3:", "dt_s", "greater than 0"],
        ),
        (
            "missing field",
            &GOOD.replace("single_source", "nowhere"),
            &["s.toml:4:", "field.path", "nowhere.toml does not exist"],
        ),
        ("missing count", &GOOD.replace("count = 3\n", ""), &["swarm.count", "missing"]),
        (
            "wrong type",
            &GOOD.replace("speed_mps = 10.0", "speed_mps = \"fast\""),
            &["s.toml:7:", "expected a number, found the string \"fast\""],
        ),
    ];
    for (what, body, wants) in cases {
        let s = scenario_file(&dir, body);
        for cmd in ["run", "validate"] {
            let o = sans(
                &[cmd, s.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]
                    [..if cmd == "run" { 4 } else { 2 }],
            );
            let (_, stderr) = text(&o);
            assert_eq!(o.status.code(), Some(2), "{what} ({cmd}): {stderr}");
            for want in *wants {
                assert!(stderr.contains(want), "{what} ({cmd}): expected `{want}` in: {stderr}");
            }
            assert!(!stderr.contains("panicked") && !stderr.contains("backtrace"), "{stderr}");
            assert_eq!(stderr.trim().lines().count(), 1, "one message: {stderr}");
        }
    }
}

#[test]
fn a_corrupt_grid_names_its_file() {
    let dir = temp("grid");
    std::fs::write(dir.join("bad.csv"), "1,2,3\n4,five,6\n7,8,9\n").unwrap();
    std::fs::write(dir.join("g.toml"), "domain = [0.0, 1.0, 0.0, 1.0]\n[grid]\npath = \"bad.csv\"\n").unwrap();
    let o = sans(&["field", "info", dir.join("g.toml").to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr.contains("bad.csv") && stderr.contains("row 2, column 2") && stderr.contains("`five`"), "{stderr}");
    std::fs::write(dir.join("bad.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    std::fs::write(
        dir.join("p.toml"),
        "domain = [0.0, 1.0, 0.0, 1.0]\n[grid]\npath = \"bad.png\"\nmin = 0.0\nmax = 1.0\n",
    )
    .unwrap();
    let o = sans(&["field", "info", dir.join("p.toml").to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr.contains("bad.png") && stderr.contains("PNG"), "{stderr}");
}

#[test]
fn a_run_that_goes_non_finite_exits_one_naming_step_and_robot() {
    let dir = temp("nonfinite");
    std::fs::write(
        dir.join("f.toml"),
        // Finite in its domain (so it loads), not finite left of x = -10.5.
        "domain = [-10.0, 10.0, -10.0, 10.0]\n[[term]]\nkind = \"expr\"\nexpr = \"ln(x + 10.5)\"\n",
    )
    .unwrap();
    let body = format!(
        "duration_s = 2.0\n[field]\npath = \"{}\"\n[swarm]\ncount = 2\nspeed_mps = 1.0\n[initial]\nkind = \"manual\"\npositions = [[-9.0, 0.0], [-9.5, 0.0]]\n[[behavior]]\nkind = \"goto\"\ngoal = [-30.0, 0.0]\n",
        dir.join("f.toml").display()
    );
    std::fs::write(dir.join("s.toml"), body).unwrap();
    let o = sans(&["run", dir.join("s.toml").to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("non-finite reading of robot 1 at step"), "{stderr}");
}

#[test]
fn validate_and_field_info_report_what_they_read() {
    let o = sans(&["validate", "scenarios/max_complex.toml"]);
    let (stdout, _) = text(&o);
    assert!(o.status.success());
    assert!(
        stdout.contains("ok")
            && stdout.contains("5 robots (omnibot)")
            && stdout.contains("3000 steps")
            && stdout.contains("find_max, attract"),
        "{stdout}"
    );
    let o = sans(&["field", "info", "fields/complex.toml"]);
    let (stdout, _) = text(&o);
    assert!(o.status.success());
    assert!(stdout.contains("global maximum  F = 69.213") && stdout.contains("(215.716"), "{stdout}");
    assert!(stdout.contains("saddle"), "{stdout}");
}

#[test]
fn a_sweep_file_given_to_run_says_what_it_is() {
    let o = sans(&["run", "scenarios/avoid.toml"]);
    assert_eq!(o.status.code(), Some(2));
    let (_, stderr) = text(&o);
    assert!(stderr.contains("this is a sweep file") && stderr.contains("sans sweep"), "{stderr}");
    // `validate` checks it as the sweep it is (tests/integration/bad_input.rs).
    let o = sans(&["validate", "scenarios/avoid.toml"]);
    assert_eq!(o.status.code(), Some(0));
}

#[test]
fn every_command_has_help() {
    for args in [&["--help"][..], &["run", "--help"], &["validate", "--help"], &["field", "info", "--help"]] {
        let o = sans(args);
        assert!(o.status.success(), "{args:?}");
        assert!(text(&o).0.contains("Usage"), "{args:?}");
    }
}

#[cfg(unix)]
#[test]
fn a_reader_that_leaves_early_ends_the_command_quietly() {
    use std::process::{Command, Stdio};
    // `sans field info fields/complex.toml | true`: the reader is gone before the first
    // line (the command loads the field first), so every write meets a closed pipe.
    let mut child = Command::new(env!("CARGO_BIN_EXE_sans"))
        .args(["field", "info", "fields/complex.toml"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "no panic on the closed pipe: {stderr}");
    assert!(!out.status.success(), "ended by the closed pipe, not as if it had printed");
}
