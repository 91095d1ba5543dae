//! Bad input that used to get through as "ok" (issue 12): fields that are not finite in
//! their domain, domains, offsets and starts that overflow, runs whose metrics overflow.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn sans(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sans")).args(args).current_dir(ROOT).output().unwrap()
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sans-bad-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `sans validate` on a scenario of 3 robots on the field `field` (the text of a field
/// file); returns the exit status and stderr.
fn validate_field(dir: &Path, field: &str) -> (Option<i32>, String) {
    std::fs::write(dir.join("f.toml"), field).unwrap();
    let scenario = "duration_s = 1.0\n[field]\npath = \"f.toml\"\n[swarm]\ncount = 3\nspeed_mps = 1.0\n[[behavior]]\nkind = \"find_max\"\n";
    std::fs::write(dir.join("s.toml"), scenario).unwrap();
    let o = sans(&["validate", dir.join("s.toml").to_str().unwrap()]);
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

const DOMAIN: &str = "domain = [-300.0, 300.0, -300.0, 300.0]\n";

#[test]
fn fields_that_are_not_finite_somewhere_in_their_domain_are_refused_with_where_and_what() {
    let dir = temp("fields");
    let cases = [
        ("kind = \"expr\"\nexpr = \"1 / x\"", "is inf at (0, "),
        ("kind = \"expr\"\nexpr = \"(x - x) / (x - x)\"", "is NaN at"),
        ("kind = \"expr\"\nexpr = \"sqrt(x)\"", "is NaN at (-300, "),
        ("kind = \"expr\"\nexpr = \"ln(x * x)\"", "is -inf at (0, "),
        ("kind = \"expr\"\nexpr = \"10 ^ 400 + x\"", "is inf at"),
        ("kind = \"plane\"\ngradient = [1e306, 0.0]", "is -inf at (-300, "),
        ("kind = \"gaussian\"\namplitude = 1.0\ncenter = [0.0, 0.0]\nsigma_m = [1e-300, 1e-300]", "gradient (NaN"),
    ];
    for (term, want) in cases {
        let (code, err) = validate_field(&dir, &format!("{DOMAIN}[[term]]\n{term}\n"));
        assert_eq!(code, Some(2), "{term}: {err}");
        assert!(err.contains("f.toml:3:1: key `term[0].kind`") && err.contains(want), "{term}: {err}");
        assert!(err.contains("inside the domain"), "{err}");
    }
    // Terms each finite can overflow together: the whole field is checked too.
    let two = format!(
        "{DOMAIN}[[term]]\nkind = \"plane\"\ngradient = [3e297, 0.0]\n[[term]]\nkind = \"plane\"\ngradient = [3e297, 0.0]\n"
    );
    let (code, err) = validate_field(&dir, &two);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("the field is") && err.contains("within +-1e300"), "{err}");
    // A grid of finite values is fine; the shipped fields all load.
    let (code, err) = validate_field(&dir, &format!("{DOMAIN}[[term]]\nkind = \"expr\"\nexpr = \"sqrt(x * x + 1)\"\n"));
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn domains_and_offsets_that_overflow_are_refused_naming_the_key() {
    let dir = temp("domains");
    let term = "[[term]]\nkind = \"plane\"\ngradient = [1.0, 0.0]\n";
    let (code, err) = validate_field(&dir, &format!("domain = [-1e308, 1e308, -300.0, 300.0]\n{term}"));
    assert_eq!(code, Some(2));
    assert!(err.contains("key `domain`") && err.contains("-1e308"), "{err}");
    let (code, err) = validate_field(&dir, &format!("{DOMAIN}offset = -1e308\n{term}"));
    assert_eq!(code, Some(2));
    assert!(err.contains("key `offset`") && err.contains("within +-1e300"), "{err}");
}

#[test]
fn starts_that_overflow_are_refused_naming_the_key() {
    let dir = temp("starts");
    let cases = [
        ("kind = \"circle\"\nradius_m = 1e308", "initial.radius_m"),
        ("kind = \"circle\"\ncenter = [1e151, 0.0]", "initial.center"),
        ("kind = \"manual\"\npositions = [[1e200, 0.0], [0.0, 0.0], [1.0, 1.0]]", "initial.positions"),
        ("kind = \"random\"\nbox = [-1e300, 1e300, 0.0, 1.0]", "initial.box"),
    ];
    for (initial, key) in cases {
        let text = format!(
            "duration_s = 1.0\n[field]\npath = \"{ROOT}/fields/complex.toml\"\n[swarm]\ncount = 3\nspeed_mps = 1.0\n[initial]\n{initial}\n"
        );
        std::fs::write(dir.join("s.toml"), text).unwrap();
        let o = sans(&["validate", dir.join("s.toml").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(&format!("key `{key}`")) && err.contains("within +-1e150 m"), "{err}");
    }
}

const FAST: &str = "name = \"fast\"\nduration_s = 1.0\n[field]\npath = \"ROOT/fields/complex.toml\"\n[swarm]\ncount = 3\nspeed_mps = SPEED\n[robot]\nmodel = \"point\"\n[[behavior]]\nkind = \"attract\"\n";

#[test]
fn a_run_whose_metric_overflows_fails_and_names_it() {
    let dir = temp("overflow");
    std::fs::write(dir.join("s.toml"), FAST.replace("ROOT", ROOT).replace("SPEED", "1e300")).unwrap();
    let out = dir.join("out");
    let o = sans(&["run", dir.join("s.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--record", "none"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("the metric `path_length_m` came out inf"), "{err}");
    assert!(!out.join("metrics.json").exists(), "no metrics.json that looks complete");
}

#[test]
fn a_sweep_fails_the_run_that_overflows_and_its_summary_and_plots_stay_finite() {
    let dir = temp("sweep");
    std::fs::write(dir.join("base.toml"), FAST.replace("ROOT", ROOT).replace("SPEED", "1.0")).unwrap();
    let sweep = "name = \"overflow\"\n[sweep]\nbase = [\"base.toml\"]\nreplicas = 1\nseed = 1\nrecord = \"none\"\n[sweep.vary]\n\"swarm.speed_mps\" = [1.0, 2.0, 1e300]\n";
    std::fs::write(dir.join("sweep.toml"), sweep).unwrap();
    let out = dir.join("out");
    let o = sans(&["sweep", dir.join("sweep.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let failed: Vec<&str> = runs.lines().skip(1).filter(|l| l.contains(",failed,")).collect();
    assert_eq!(failed.len(), 1, "{runs}");
    assert!(failed[0].starts_with("base-p0002-r000,") && failed[0].contains("path_length_m"), "{}", failed[0]);
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert!(!summary.contains("NaN") && !summary.contains("inf"), "{summary}");
    assert!(out.join("plots").join("path_length_m_vs_swarm_speed_mps.png").exists());
}

// Limits (issue 12, part 2): what would take the machine down is refused up front,
// with the figures, before any output is made.

fn scenario_of(dir: &Path, count: usize, initial: &str) -> PathBuf {
    let text = format!(
        "duration_s = 1.0\n[field]\npath = \"{ROOT}/fields/flat.toml\"\n[swarm]\ncount = {count}\nspeed_mps = 1.0\n[initial]\n{initial}\n[[behavior]]\nkind = \"wander\"\n"
    );
    let path = dir.join(format!("s{count}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn thread_counts_of_zero_or_far_past_the_cores_are_refused_before_any_output() {
    let dir = temp("threads");
    let s = scenario_of(&dir, 3, "kind = \"circle\"");
    let out = dir.join("out");
    for (flag, n, want) in [
        ("--threads", "0", "--threads: expected at least 1 thread, found 0"),
        ("--threads", "1000000", "--threads: expected at most"),
    ] {
        let o = sans(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), flag, n]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(want), "{err}");
        assert!(!out.exists(), "nothing written");
    }
    for n in ["0", "1000000"] {
        let o = sans(&["sweep", "scenarios/avoid.toml", "--out", out.to_str().unwrap(), "--jobs", n]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("--jobs: expected at"), "{err}");
        assert!(!out.exists(), "nothing written");
    }
}

#[test]
fn sweeps_too_large_to_plan_are_refused_naming_the_key() {
    let dir = temp("plan");
    std::fs::write(dir.join("base.toml"), FAST.replace("ROOT", ROOT).replace("SPEED", "1.0")).unwrap();
    let cases = [
        ("replicas = 100000000\n", "", "key `sweep.replicas`", "1.000e8 runs"),
        (
            "replicas = 1\n",
            "\"swarm.speed_mps\" = { from = 1.0, to = 1e9, step = 1.0 }\n",
            "key `sweep.vary.swarm.speed_mps`",
            "1000000000 values",
        ),
        (
            "replicas = 10\n",
            "\"swarm.speed_mps\" = { from = 1.0, to = 1000.0, step = 1.0 }\n\"swarm.count\" = { from = 1, to = 2000, step = 1 }\n",
            "key `sweep.vary`",
            "2.000e7 runs",
        ),
    ];
    for (replicas, vary, key, figure) in cases {
        let sweep =
            format!("name = \"big\"\n[sweep]\nbase = [\"base.toml\"]\n{replicas}seed = 1\n[sweep.vary]\n{vary}");
        std::fs::write(dir.join("sweep.toml"), sweep).unwrap();
        let o = sans(&["validate", dir.join("sweep.toml").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("sweep.toml:") && err.contains(key) && err.contains(figure), "{err}");
    }
}

#[test]
fn grid_files_that_are_devices_folders_or_too_large_are_refused() {
    let dir = temp("grids");
    let field = |path: &str| format!("{DOMAIN}[grid]\npath = \"{path}\"\n");
    let big = dir.join("big.csv");
    let file = std::fs::File::create(&big).unwrap();
    file.set_len(300 << 20).unwrap(); // sparse: takes no disk
    let folder = dir.join("folder.csv");
    std::fs::create_dir_all(&folder).unwrap();
    for (path, want) in [
        ("/dev/zero".to_string(), "found a folder, a device or a pipe"),
        (folder.display().to_string(), "found a folder, a device or a pipe"),
        (big.display().to_string(), "the grid file is 314572800 bytes, more than the 268435456"),
    ] {
        let (code, err) = validate_field(&dir, &field(&path));
        assert_eq!(code, Some(2), "{path}: {err}");
        assert!(err.contains(&path) && err.contains(want), "{path}: {err}");
    }
}

#[test]
fn a_csv_grid_given_a_pngs_black_and_white_is_refused_at_that_key() {
    let dir = temp("csv-min-max");
    std::fs::write(dir.join("g.csv"), "0,1\n2,3\n").unwrap();
    for (keys, line, key) in [("min = 0.0\nmax = 1.0\n", 4, "grid.min"), ("max = 1.0\n", 4, "grid.max")] {
        let (code, err) = validate_field(&dir, &format!("{DOMAIN}[grid]\npath = \"g.csv\"\n{keys}"));
        assert_eq!(code, Some(2), "{err}");
        assert!(err.contains(&format!(":{line}:1:")) && err.contains(key) && err.contains("PNG grids only"), "{err}");
    }
}

#[test]
fn a_corrupt_grid_names_the_field_files_line_and_key_and_the_grids_row() {
    let dir = temp("corrupt-grid");
    std::fs::write(dir.join("g.csv"), "0,1,2\n3,4\n").unwrap();
    let (code, err) = validate_field(&dir, &format!("{DOMAIN}[grid]\npath = \"g.csv\"\n"));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("f.toml:3:1:") && err.contains("grid.path"), "{err}");
    assert!(err.contains("g.csv") && err.contains("row 2 has 2 values"), "{err}");
}

#[test]
fn swarms_too_dense_or_too_large_for_the_machine_are_refused_with_the_figures() {
    let dir = temp("large");
    // 30,000 robots within a metre of each other would list 9e8 neighbours at the start.
    let dense = scenario_of(&dir, 30_000, "kind = \"circle\"\nradius_m = 0.5");
    let out = dir.join("out");
    let o = sans(&["run", dense.to_str().unwrap(), "--out", out.to_str().unwrap(), "--record", "none"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("30000 robots this close together") && err.contains("more than the 536870912"), "{err}");
    assert!(!out.exists(), "nothing written");
    // Under a 1 GB address-space limit, 5 million robots (1280 MB at least) do not fit.
    let large = scenario_of(&dir, 5_000_000, "kind = \"random\"");
    let command = format!(
        "ulimit -v 1000000 && exec '{}' run '{}' --out '{}' --record none",
        env!("CARGO_BIN_EXE_sans"),
        large.display(),
        out.display()
    );
    let o = Command::new("bash").args(["-c", &command]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("5000000 robots need at least 1280 MB, and") && err.contains("MB are available"), "{err}");
    assert!(!out.exists(), "nothing written");
}

#[test]
fn validate_checks_sweep_files_and_every_run_they_plan() {
    let o = sans(&["validate", "scenarios/avoid.toml"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("ok: sweep `avoid-range`, 3 base(s) x 5 grid point(s) x 20 replica(s) = 300 runs"), "{out}");
    let dir = temp("validate-sweep");
    std::fs::write(dir.join("base.toml"), FAST.replace("ROOT", ROOT).replace("SPEED", "1.0")).unwrap();
    let sweep = "name = \"bad-point\"\n[sweep]\nbase = [\"base.toml\"]\nreplicas = 2\nseed = 1\n[sweep.vary]\n\"swarm.speed_mps\" = [1.0, -2.0, -3.0]\n";
    std::fs::write(dir.join("sweep.toml"), sweep).unwrap();
    let o = sans(&["validate", dir.join("sweep.toml").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("swarm.speed_mps") && err.contains("base-p0001-r000") && err.contains("3 more of its 6 runs"),
        "{err}"
    );
}

// Messages that name the key (issue 12, part 3).

#[test]
fn parse_errors_name_the_key_and_say_what_was_expected() {
    let dir = temp("parse");
    let base = FAST.replace("ROOT", ROOT).replace("SPEED", "1.0");
    let cases = [
        (format!("duration_s = 2.0\n{base}"), ":3:1: key `duration_s`: this key is written twice in its table"),
        (format!("{base}[swarm]\nradius_m = 1.0\n"), "key `swarm`: this table is written twice"),
        (
            base.replace("count = 3", "count = 18446744073709551615"),
            "key `swarm.count`: expected an integer from -9223372036854775808 to 9223372036854775807, found `18446744073709551615`",
        ),
        (base.replace("count = 3", "count = -99999999999999999999999"), "key `swarm.count`: expected an integer from"),
        (base.replace("count = 3", "count = 99999999999999999999999"), "found `99999999999999999999999`"),
        (base.replace("speed_mps = 1.0", "speed_mps = 1e400"), "key `swarm.speed_mps`: expected a finite number"),
        (
            base.replace("kind = \"attract\"", "kind = \"attract\"\ngain = [\n  1.0,\n  1e999,\n]"),
            "key `behavior[0].gain`: expected a finite number",
        ),
        (
            base.replace("fields/complex.toml", "fields"),
            "key `field.path`: expected a field file (TOML), found a folder",
        ),
        // A broken table header is named, not the key above it (`field.path`).
        (base.replace("[swarm]", "[swarm"), ":5:7: table header `[swarm`: unclosed table, expected `]`"),
        (base.replace("[swarm]", "[swa rm]"), ":5:5: table header `[swa rm]`: unclosed table"),
        (base.replace("[swarm]", "[swarm]]"), ":5:8: table header `[swarm]]`: unexpected key or value"),
        (base.replace("[[behavior]]", "[[behavior]"), ":10:12: table header `[[behavior]`: unclosed array table"),
    ];
    for (text, want) in cases {
        std::fs::write(dir.join("s.toml"), &text).unwrap();
        let o = sans(&["validate", dir.join("s.toml").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("s.toml:") && err.contains(want), "want {want}\n got {err}");
    }
    for file in ["/dev/zero", "fields"] {
        let o = sans(&["validate", file]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(&format!("{file}: expected a TOML file, found a folder, a device or a pipe")), "{err}");
    }
}

#[test]
fn sweeps_refuse_a_base_that_is_a_sweep_and_a_seed_they_would_override() {
    let dir = temp("sweep-keys");
    std::fs::write(dir.join("base.toml"), FAST.replace("ROOT", ROOT).replace("SPEED", "1.0")).unwrap();
    let head = "name = \"s\"\n[sweep]\nreplicas = 1\nseed = 1\n";
    let cases = [
        (format!("{head}base = [\"{ROOT}/scenarios/avoid.toml\"]\n"), "key `sweep.base`", "avoid.toml is a sweep file"),
        (
            format!("{head}base = [\"base.toml\"]\n[sweep.vary]\nseed = [1, 2]\n"),
            "key `sweep.vary.seed`",
            "derives each run's seed",
        ),
        (
            format!("{head}base = [\"base.toml\"]\n[sweep.set]\nseed = 3\n"),
            "key `sweep.set.seed`",
            "derives each run's seed",
        ),
        (
            format!("{head}base = [\"base.toml\"]\n[sweep.base_set.base]\nseed = 3\n"),
            "key `sweep.base_set.base.seed`",
            "derives each run's seed",
        ),
    ];
    for (text, key, want) in cases {
        std::fs::write(dir.join("sweep.toml"), &text).unwrap();
        let o = sans(&["validate", dir.join("sweep.toml").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("sweep.toml:") && err.contains(key) && err.contains(want), "{key}: {err}");
    }
    let out = dir.join("out");
    let o = sans(&["sweep", "scenarios/avoid.toml", "--set", "seed=4", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--set seed: a sweep derives each run's seed"), "{err}");
    assert!(!out.exists());
}

#[test]
fn plot_of_an_unrecorded_run_and_out_naming_a_file_say_so() {
    let dir = temp("plot-out");
    std::fs::write(dir.join("s.toml"), FAST.replace("ROOT", ROOT).replace("SPEED", "1.0")).unwrap();
    let run = dir.join("run");
    let o = sans(&["run", dir.join("s.toml").to_str().unwrap(), "--out", run.to_str().unwrap(), "--record", "none"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let o = sans(&["plot", run.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot read") && err.contains("it was run with `--record none`"), "{err}");
    let file = dir.join("a-file");
    std::fs::write(&file, "keep me").unwrap();
    let f = file.to_str().unwrap();
    let s = dir.join("s.toml");
    for args in [
        vec!["run", s.to_str().unwrap(), "--out", f],
        vec!["run", s.to_str().unwrap(), "--out", f, "--force"],
        vec!["sweep", "scenarios/avoid.toml", "--out", f],
        vec!["sweep", "scenarios/avoid.toml", "--out", f, "--resume"],
        vec!["merge", run.to_str().unwrap(), "--out", f, "--force"],
    ] {
        let o = sans(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("expected a folder, found a file"), "{args:?}: {err}");
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me", "{args:?}");
    }
}

#[test]
fn a_point_robot_refuses_wheel_keys() {
    let dir = temp("point-wheels");
    let base = FAST.replace("ROOT", ROOT).replace("SPEED", "1.0");
    for key in ["wheel_radius_m = 0.03", "wheel_base_m = 0.1", "wheel_tau_s = 2.0", "wheel_max_radps = 5.0"] {
        std::fs::write(dir.join("s.toml"), base.replace("model = \"point\"", &format!("model = \"point\"\n{key}")))
            .unwrap();
        let o = sans(&["validate", dir.join("s.toml").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        let name = key.split(' ').next().unwrap();
        assert!(err.contains(&format!("s.toml:10:1: key `robot.{name}`: a point robot has no wheels")), "{err}");
    }
    // The omnibot takes them.
    let omni = base.replace("model = \"point\"", "model = \"omnibot\"\nwheel_tau_s = 2.0");
    std::fs::write(dir.join("s.toml"), omni).unwrap();
    assert_eq!(sans(&["validate", dir.join("s.toml").to_str().unwrap()]).status.code(), Some(0));
}
