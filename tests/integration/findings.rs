//! What trying every README command as a new user would, and fuzzing the new input
//! surface, found (issue 20, part 5): each finding checked as it was found, so that it
//! stays mended.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn sans(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sans")).args(args).current_dir(ROOT).output().unwrap()
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sans-findings-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `sans args`, killing it after `limit`; `None` if it was still running then.
fn limited(args: &[&str], limit: Duration) -> Option<Output> {
    common::output_within(Command::new(env!("CARGO_BIN_EXE_sans")).args(args).current_dir(ROOT), limit)
}

#[test]
fn replicas_from_the_command_line_are_held_to_the_sweeps_limit() {
    // It used to run on past 10^7 runs, and to abort on an allocation (exit 134) at 2^32.
    let out = temp("replicas");
    for n in ["10000001", "4294967296", "18446744073709551615"] {
        let o = sans(&["sweep", "scenarios/avoid.toml", "--replicas", n, "--out", out.join(n).to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{n}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains("--replicas: ") && e.contains("more than the 10000000 one sweep may have"), "{e}");
        assert!(!out.join(n).exists(), "nothing written");
    }
    let o = sans(&["sweep", "scenarios/avoid.toml", "--replicas", "0", "--out", out.join("0").to_str().unwrap()]);
    assert!(o.status.code() == Some(2) && stderr(&o).contains("at least 1"), "{}", stderr(&o));
}

/// A scenario of `count` point robots with `[comm] delay_steps = delay`.
fn delayed(dir: &Path, count: usize, delay: usize) -> PathBuf {
    let path = dir.join("delay.toml");
    std::fs::write(
        &path,
        format!(
            "duration_s = 1.0\ndt_s = 0.1\n[field]\npath = \"{ROOT}/fields/flat.toml\"\n[swarm]\ncount = {count}\nspeed_mps = 1.0\n\
             comm_range_m = 10.0\n[robot]\nmodel = \"point\"\n[initial]\nkind = \"random\"\n[[behavior]]\nkind = \"goto\"\ngoal = [50.0, 50.0]\n\
             [comm]\ndelay_steps = {delay}\n"
        ),
    )
    .unwrap();
    path
}

#[test]
fn a_message_delay_that_cannot_be_allocated_is_refused_never_aborts() {
    // 150 robots and 100,000 steps of messages need about 615 MB. Under address-space
    // limits around that need, the run either is refused (exit 2, with the figures) or
    // runs (exit 0); before the estimate counted each step's arrays and left room for
    // the rest of the run, limits just above it passed the check and then aborted on
    // an allocation (exit 134).
    let dir = temp("delay");
    let scenario = delayed(&dir, 150, 100_000);
    let sans = env!("CARGO_BIN_EXE_sans");
    let mut refused = 0;
    for mb in (600..=760).step_by(20) {
        let out = dir.join(format!("out-{mb}"));
        let o = Command::new("bash")
            .arg("-c")
            // One thread and one malloc arena: the address space a run takes does not
            // then depend on the machine's cores.
            .arg(format!(
                "ulimit -v {}; MALLOC_ARENA_MAX=1 exec \"$0\" run \"$1\" --out \"$2\" --record none --threads 1",
                mb * 1000
            ))
            .args([sans, scenario.to_str().unwrap(), out.to_str().unwrap()])
            .output()
            .unwrap();
        match o.status.code() {
            Some(0) => {}
            Some(2) => {
                refused += 1;
                assert!(stderr(&o).contains("robots need at least"), "{mb} MB: {}", stderr(&o));
            }
            other => panic!("{mb} MB: exit {other:?}: {}", stderr(&o)),
        }
    }
    assert!(refused > 0, "the tightest limits are refused");
}

#[test]
fn validate_answers_long_lists_at_once() {
    // `sans validate` grew as n^2 on a polygon's points, `[testbed] robots` and
    // `failures.scheduled` (10^5 entries: 13-20 s; the 3 x 10^5 here, minutes; a polygon
    // of 10^5 points, never).
    let dir = temp("lists");
    let n = 300_000;
    let head = |count: usize| {
        format!(
            "duration_s = 0.1\ndt_s = 0.1\n[field]\npath = \"{ROOT}/fields/flat.toml\"\n[swarm]\ncount = {count}\nspeed_mps = 1.0\ncomm_range_m = 1.0\n\
             [initial]\nkind = \"random\"\n[[behavior]]\nkind = \"wander\"\n"
        )
    };
    let list = |item: &dyn Fn(usize) -> String| (0..n).map(item).collect::<Vec<String>>().join(",");
    let scheduled = list(&|r| format!("{{ robot = {r}, at_s = 0.05 }}")) + ",";
    let robots = list(&|r| format!("\"r{r}\""));
    let polygon = list(&|i| {
        let a = i as f64 / n as f64 * std::f64::consts::TAU;
        format!("[{}, {}]", 50.0 + 10.0 * a.cos(), 50.0 + 10.0 * a.sin())
    });
    let cases = [
        ("scheduled", format!("{}[failures]\nscheduled = [{scheduled}]\n", head(n)), None),
        ("robots", format!("{}[testbed]\nrobots = [{robots}]\n", head(n)), None),
        (
            "polygon",
            format!("{}[[obstacle]]\nkind = \"polygon\"\npoints = [{polygon}]\n", head(3)),
            Some("expected at most 10000 points, found 300000"),
        ),
        (
            "twice",
            format!("{}[failures]\nscheduled = [{scheduled}{{ robot = 7, at_s = 0.0 }}]\n", head(n)),
            Some("robot 7 is scheduled to fail twice"),
        ),
    ];
    for (name, text, refusal) in cases {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let o = limited(&["validate", path.to_str().unwrap()], Duration::from_secs(30))
            .unwrap_or_else(|| panic!("{name}: validate still had no answer after 30 s"));
        match refusal {
            None => assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o)),
            Some(want) => assert!(o.status.code() == Some(2) && stderr(&o).contains(want), "{name}: {}", stderr(&o)),
        }
    }
    // A simple polygon of many points is simple, and a bow tie among them is found.
    let mut points: Vec<[f64; 2]> = (0..5000)
        .map(|i| {
            let a = f64::from(i) / 5000.0 * std::f64::consts::TAU;
            [50.0 + 10.0 * a.cos(), 50.0 + 10.0 * a.sin()]
        })
        .collect();
    assert_eq!(sans::engine::obstacles::polygon_problem(&points), None);
    points.swap(100, 2600);
    assert!(sans::engine::obstacles::polygon_problem(&points).unwrap().contains("cross or touch"));
}

#[test]
fn durations_too_long_for_the_clock_never_panic() {
    // `sans drive --wait 1e19` panicked on a duration overflow: it now waits for ever (for
    // a router, until Ctrl-C), and `sans run --live --live-speed 1e-300` is refused.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let out = temp("wait");
    let args = ["drive", "scenarios/testbed_min.toml", "--endpoint", &endpoint, "--wait", "1e19"];
    let o = limited(&[&args[..], &["--out", out.join("d").to_str().unwrap()]].concat(), Duration::from_secs(3));
    assert!(o.is_none(), "it waits for a router: {:?}", o.map(|o| stderr(&o)));
    let o = sans(&[
        "run",
        "scenarios/goto.toml",
        "--live",
        "--live-speed",
        "1e-300",
        "--out",
        out.join("r").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--live-speed must be a number from 1e-6 to 1e6"), "{}", stderr(&o));
}

#[test]
fn what_a_user_wrote_never_splits_an_error_line() {
    // A newline, a carriage return or a terminal escape in a `kind`, a phase's `next`, a
    // robot name or a key was echoed raw: the one-line error split, or drove the terminal.
    let dir = temp("echo");
    let base = std::fs::read_to_string(Path::new(ROOT).join("scenarios/goto.toml")).unwrap();
    let testbed = std::fs::read_to_string(Path::new(ROOT).join("scenarios/testbed_min.toml")).unwrap();
    let mission = std::fs::read_to_string(Path::new(ROOT).join("scenarios/contour_to_goal.toml")).unwrap();
    let cases = [
        ("kind", base.replacen("kind = \"goto\"", "kind = \"go\\nerror: forged\"", 1)),
        ("key", base.replacen("[swarm]\n", "[swarm]\n\"bad\\r\\u001b[2Jkey\" = 1\n", 1)),
        ("robot", testbed.replacen("\"r3\"", "\"r\\u001b[31m3\"", 1)),
        ("next", mission.replacen("next = \"travel\"", "next = \"trav\\nel\"", 1)),
    ];
    for (name, text) in cases {
        assert!(text.contains('\\'), "{name}: the case was made");
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, text.replace("../fields/", &format!("{ROOT}/fields/"))).unwrap();
        let o = sans(&["validate", path.to_str().unwrap()]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{name}: {e:?}");
        assert!(!e.trim_end().chars().any(char::is_control), "{name}: {e:?}");
        assert!(e.contains("\\n") || e.contains("\\r") || e.contains("\\u{1b}"), "{name}: the escape shows: {e:?}");
    }
}

#[test]
fn drive_refuses_what_it_cannot_drive_before_it_waits() {
    let out = temp("drive");
    let o = |args: &[&str]| {
        let dir = out.join(format!("o{}", args.len()));
        let mut all = vec!["drive"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--wait", "0", "--out", dir.to_str().unwrap()]);
        sans(&all)
    };
    for (args, want) in [
        (&["scenarios/goto.toml"][..], "no [testbed] table"),
        (
            &["scenarios/testbed_min.toml", "--endpoint", "127.0.0.1:7447"][..],
            "--endpoint `127.0.0.1:7447`: expected PROTOCOL/ADDRESS",
        ),
        (&["scenarios/testbed_min.toml", "--endpoint", "tcp/127.0.0.1"][..], "expected HOST:PORT"),
        (&["scenarios/testbed_min.toml", "--duration=-1"][..], "--duration must be a number greater than 0"),
        (&["scenarios/testbed_min.toml", "--rate", "0"][..], "--rate must be a number greater than 0"),
    ] {
        let r = o(args);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {}", stderr(&r));
        assert!(stderr(&r).contains(want), "{args:?}: {}", stderr(&r));
    }
    // No router: the message names the endpoint and no path of the build machine's.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let r = o(&["scenarios/testbed_min.toml", "--endpoint", &endpoint]);
    let e = stderr(&r);
    assert!(r.status.code() == Some(2) && e.contains(&format!("no Zenoh router answered at {endpoint}")), "{e}");
    assert!(!e.contains(".cargo") && !e.contains(".rs:"), "{e}");
}
