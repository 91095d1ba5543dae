//! Sweeps: thread counts, shards, resumption and failures never change a row.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn sans(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sans")).args(args).current_dir(ROOT).output().unwrap()
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sans-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A short sweep: 2 bases x 3 points x 3 replicas, runs cut to 3 s.
fn small(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "sweep",
        "scenarios/avoid.toml",
        "--out",
        out.to_str().unwrap(),
        "--replicas",
        "3",
        "--set",
        "duration_s=3.0",
    ];
    args.extend_from_slice(extra);
    sans(&args)
}

fn runs_csv(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("runs.csv")).unwrap()
}

#[test]
fn one_or_two_jobs_give_the_same_rows() {
    let (a, b) = (temp("jobs1"), temp("jobs2"));
    let oa = small(&a, &["--jobs", "1"]);
    assert!(oa.status.success(), "{}", String::from_utf8_lossy(&oa.stderr));
    assert!(small(&b, &["--jobs", "2"]).status.success());
    let text = runs_csv(&a);
    assert_eq!(text, runs_csv(&b));
    assert_eq!(text.lines().count(), 1 + 3 * 5 * 3);
    assert_eq!(std::fs::read(a.join("summary.csv")).unwrap(), std::fs::read(b.join("summary.csv")).unwrap());
    assert!(a.join("plots").join("steady_state_error_vs_swarm_avoid_range_m.png").exists());
}

#[test]
fn shards_merged_equal_the_whole_sweep() {
    let whole = temp("whole");
    assert!(small(&whole, &[]).status.success());
    let (s1, s2, merged) = (temp("shard1"), temp("shard2"), temp("merged"));
    assert!(small(&s1, &["--shard", "1/2"]).status.success());
    assert!(small(&s2, &["--shard", "2/2"]).status.success());
    let incomplete = sans(&["merge", s1.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert_eq!(incomplete.status.code(), Some(2), "one shard alone is not the sweep");
    let o = sans(&["merge", s1.to_str().unwrap(), s2.to_str().unwrap(), "--out", merged.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(runs_csv(&merged), runs_csv(&whole));
    assert_eq!(std::fs::read(merged.join("summary.csv")).unwrap(), std::fs::read(whole.join("summary.csv")).unwrap());
    // A shard stopped before runs.csv merges from its journal.
    std::fs::remove_file(s2.join("runs.csv")).unwrap();
    let o = sans(&["merge", s1.to_str().unwrap(), s2.to_str().unwrap(), "--out", merged.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(runs_csv(&merged), runs_csv(&whole));
    // A row SANS did not write is named by file and line, not merged.
    let journal = s2.join("runs.journal.csv");
    let text = std::fs::read_to_string(&journal).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[2] = lines[2].replacen(",ok,", ",maybe,", 1);
    std::fs::write(&journal, lines.join("\n") + "\n").unwrap();
    let o = sans(&["merge", s1.to_str().unwrap(), s2.to_str().unwrap(), "--out", merged.to_str().unwrap(), "--force"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("runs.journal.csv: line 3: column `status`: expected ok or failed, found `maybe`"), "{err}");
    // A folder that is not a sweep's output is named.
    let o = sans(&["merge", s1.to_str().unwrap(), ROOT, "--out", merged.to_str().unwrap(), "--force"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a sweep folder"), "{err}");
}

#[test]
fn the_slurm_script_runs_each_array_task() {
    let (whole, out) = (temp("slurm-whole"), temp("slurm"));
    assert!(small(&whole, &[]).status.success());
    for task in 1..=3 {
        let o = Command::new("bash")
            .args([
                "scripts/slurm-sweep.sh",
                "scenarios/avoid.toml",
                out.to_str().unwrap(),
                "3",
                "--replicas",
                "3",
                "--set",
                "duration_s=3.0",
            ])
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SANS_BIN", env!("CARGO_BIN_EXE_sans"))
            .current_dir(ROOT)
            .output()
            .unwrap();
        assert!(o.status.success(), "task {task}: {}", String::from_utf8_lossy(&o.stderr));
    }
    let shards: Vec<String> = (1..=3).map(|k| out.join(format!("shard-{k}")).display().to_string()).collect();
    let merged = out.join("all");
    let mut args = vec!["merge"];
    args.extend(shards.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    assert!(sans(&args).status.success());
    assert_eq!(runs_csv(&merged), runs_csv(&whole));
}

#[test]
fn a_killed_sweep_resumes_to_the_same_rows() {
    let whole = temp("uninterrupted");
    assert!(small(&whole, &[]).status.success());
    let cut = temp("killed");
    // Start the same sweep with slow runs, kill it part-way, then resume it.
    let mut child = Command::new(env!("CARGO_BIN_EXE_sans"))
        .args([
            "sweep",
            "scenarios/avoid.toml",
            "--out",
            cut.to_str().unwrap(),
            "--replicas",
            "3",
            "--set",
            "duration_s=3.0",
            "--jobs",
            "1",
        ])
        .current_dir(ROOT)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let journal = cut.join("runs.journal.csv");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while std::time::Instant::now() < deadline {
        let lines = std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count());
        if lines >= 5 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!cut.join("runs.csv").exists(), "a killed sweep leaves no runs.csv that looks complete");
    let partial = std::fs::read_to_string(&journal).unwrap().lines().count();
    assert!(partial > 0 && partial < 45, "killed after {partial} rows");
    // Run again as it was: refused, and told both ways on.
    let o = small(&cut, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("did not finish") && err.contains("--resume") && err.contains("--force"), "{err}");
    // A half-written last line (as a kill mid-write leaves) is redone, not kept.
    let mut text = std::fs::read_to_string(&journal).unwrap();
    text.push_str("max_complex-p0004-r002,max_complex,20,");
    std::fs::write(&journal, text).unwrap();
    let o = small(&cut, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(said.contains(&format!("({} run now", 45 - partial)), "{said}");
    assert_eq!(runs_csv(&cut), runs_csv(&whole));
    // Resuming with another sweep's settings is refused.
    let other = sans(&["sweep", "scenarios/avoid.toml", "--out", cut.to_str().unwrap(), "--resume", "--replicas", "4"]);
    assert_eq!(other.status.code(), Some(2));
}

#[test]
fn a_failing_run_is_a_row_and_the_others_are_intact() {
    let dir = temp("failing");
    std::fs::create_dir_all(&dir).unwrap();
    let fields = Path::new(ROOT).join("fields").display().to_string();
    // ln(x - 4) is undefined left of x = 4, outside the field's domain (so it loads):
    // robots that start there fail at once.
    std::fs::write(
        dir.join("f.toml"),
        "domain = [5.0, 20.0, -20.0, 20.0]\n[[term]]\nkind = \"expr\"\nexpr = \"ln(x - 4)\"\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("base.toml"),
        format!(
            "duration_s = 1.0\n[field]\npath = \"f.toml\"\n[swarm]\ncount = 3\nspeed_mps = 1.0\n[initial]\nkind = \"circle\"\nradius_m = 1.0\ncenter = [10.0, 0.0]\n[[behavior]]\nkind = \"find_max\"\n# {fields}\n"
        ),
    )
    .unwrap();
    std::fs::write(
        dir.join("sweep.toml"),
        "name = \"failing\"\n[sweep]\nbase = [\"base.toml\"]\nreplicas = 2\nrecord = \"failures\"\n[sweep.vary]\n\"initial.center\" = [[10.0, 0.0], [0.0, 0.0], [12.0, 3.0]]\n",
    )
    .unwrap();
    let out = dir.join("out");
    let o = sans(&["sweep", dir.join("sweep.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let text = runs_csv(&out);
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 6);
    let failed: Vec<&&str> = rows.iter().filter(|r| r.contains(",failed,")).collect();
    assert_eq!(failed.len(), 2, "{text}");
    assert!(failed.iter().all(|r| r.contains("p0001") && r.contains("non-finite reading")), "{text}");
    assert_eq!(rows.iter().filter(|r| r.contains(",ok,")).count(), 4);
    // The failed run's exact scenario reruns alone with the same failure.
    let id = failed[0].split(',').next().unwrap();
    let again = sans(&[
        "run",
        out.join("runs").join(id).join("scenario.toml").to_str().unwrap(),
        "--out",
        dir.join("rerun").to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("non-finite reading"));
}

#[test]
fn a_recorded_run_reruns_bit_for_bit() {
    let out = temp("rerun");
    assert!(small(&out, &[]).status.success());
    let id = "max_complex-p0002-r000";
    let dir = out.join("runs").join(id);
    let again = temp("rerun-again");
    assert!(
        sans(&[
            "run",
            dir.join("scenario.toml").to_str().unwrap(),
            "--out",
            again.to_str().unwrap(),
            "--record",
            "every=10"
        ])
        .status
        .success()
    );
    assert_eq!(std::fs::read(dir.join("samples.csv")).unwrap(), std::fs::read(again.join("samples.csv")).unwrap());
    // And its metrics are its row's.
    let row = runs_csv(&out).lines().find(|l| l.starts_with(id)).unwrap().to_string();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("metrics.json")).unwrap()).unwrap();
    let sse = m["metrics"]["steady_state_error"].as_f64().unwrap();
    assert!(row.contains(&format!(",{sse},")), "{row} lacks {sse}");
}

#[test]
fn every_shipped_sweep_runs_cut_down() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(Path::new(ROOT).join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| std::fs::read_to_string(p).unwrap().contains("[sweep]"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 21, "{files:?}");
    for f in files {
        let stem = f.file_stem().unwrap().to_string_lossy().to_string();
        let out = temp(&format!("shipped-{stem}"));
        // 2 s a run, or what a mission's exits need (map_maxima's climb may last 30 s).
        let duration = if stem == "map_maxima_starts" { "duration_s=40.0" } else { "duration_s=2.0" };
        let o =
            sans(&["sweep", f.to_str().unwrap(), "--out", out.to_str().unwrap(), "--replicas", "2", "--set", duration]);
        assert!(o.status.success(), "{}: {}", f.display(), String::from_utf8_lossy(&o.stderr));
        assert!(runs_csv(&out).lines().count() > 2);
    }
}

#[test]
fn bad_sweeps_are_refused_before_anything_runs() {
    let dir = temp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let base = Path::new(ROOT).join("scenarios").join("max_complex.toml").display().to_string();
    for (body, want) in [
        (
            format!("[sweep]\nbase = [\"{base}\"]\n[sweep.vary]\n\"swarm.avoid_rang_m\" = [1.0]\n"),
            "no key `swarm.avoid_rang_m`",
        ),
        (format!("[sweep]\nbase = [\"{base}\"]\n[sweep.vary]\n\"swarm.count\" = [-3]\n"), "at least 1"),
        (format!("[sweep]\nbase = [\"{base}\"]\nreplcas = 3\n"), "did you mean `replicas`?"),
        ("[sweep]\nbase = [\"nowhere.toml\"]\n".to_string(), "nowhere.toml does not exist"),
    ] {
        std::fs::write(dir.join("s.toml"), &body).unwrap();
        let out = dir.join("out");
        let o = sans(&["sweep", dir.join("s.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--force"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{body}: {err}");
        assert!(err.contains(want), "{body}: expected `{want}` in {err}");
        assert!(!out.join("runs.csv").exists());
    }
}

#[test]
fn a_key_one_base_of_several_lacks_is_refused_before_anything_runs_at_its_line() {
    // files.md: "A key that a base scenario does not have is an error before anything
    // runs": max_complex's circle start has a centre, a manual start has none.
    let dir = temp("one-base-lacks");
    std::fs::create_dir_all(&dir).unwrap();
    let manual = std::fs::read_to_string(Path::new(ROOT).join("scenarios").join("max_complex.toml"))
        .unwrap()
        .replace("../fields/", &format!("{ROOT}/fields/"))
        .replace(
            "kind = \"circle\"\nradius_m = 5.0\ncenter = [5.0, 5.0]\nrotation_rad = 0.0",
            "kind = \"manual\"\npositions = [[0.0, 0.0], [5.0, 0.0], [0.0, 5.0], [5.0, 5.0], [9.0, 9.0]]",
        );
    assert!(manual.contains("kind = \"manual\""));
    std::fs::write(dir.join("manual.toml"), manual).unwrap();
    let circle = Path::new(ROOT).join("scenarios").join("max_complex.toml").display().to_string();
    std::fs::write(
        dir.join("s.toml"),
        format!(
            "name = \"lacks\"\n[sweep]\nbase = [\"{circle}\", \"manual.toml\"]\n[sweep.vary]\n\"initial.center\" = [[5.0, 5.0], [9.0, 9.0]]\n"
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let o = sans(&["sweep", dir.join("s.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    // The sweep file's line of the key, the key, and the base that lacks it.
    assert!(
        err.contains("s.toml:5:1:") && err.contains("no key `initial.center`") && err.contains("manual.toml"),
        "{err}"
    );
    assert!(!out.join("runs.csv").exists() && !out.join("runs").exists(), "nothing ran");
    // In every shard alike: shard 1 of 2 holds only the circle's run.
    let o = sans(&["sweep", dir.join("s.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--shard", "1/2"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!out.join("runs.csv").exists(), "nothing ran");
}

#[test]
fn a_vary_value_that_is_not_one_names_its_line() {
    for (vary, want) in [
        ("\"swarm.count\" = { from = 3, to = 5, step = 0 }", "step > 0"),
        ("\"swarm.speed_mps\" = { normal = [1.0, -2.0] }", "standard deviation >= 0"),
        ("\"swarm.speed_mps\" = { uniform = [2.0, 1.0] }", "lo <= hi"),
        ("\"swarm.speed_mps\" = []", "non-empty list"),
    ] {
        let dir = sweep_dir("vary-line", &format!("replicas = 1\n[sweep.vary]\n{vary}\n"));
        let o = sans(&["sweep", dir.join("sweep.toml").to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        // sweep_dir writes the name, [sweep], base, replicas, [sweep.vary], then the key.
        assert!(err.contains("sweep.toml:6:1:") && err.contains(want), "{vary}: {err}");
    }
}

#[test]
fn every_failed_run_keeps_its_exact_scenario_whatever_the_sweep_records() {
    // files.md: runs/<run_id>/scenario.toml is "the exact scenario of a recorded or failed
    // run". With record = "none": a run invalid at its grid point, and one that fails as
    // it runs (a speed that reaches no finite position).
    let dir = sweep_dir(
        "failed-kept",
        "replicas = 1\nseed = 1\nrecord = \"none\"\n[sweep.vary]\n\"swarm.count\" = [0, 3]\n\"swarm.speed_mps\" = [1.0, 1e308]\n",
    );
    let out = dir.join("out");
    let o = sans(&["sweep", dir.join("sweep.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let text = runs_csv(&out);
    let failed: Vec<&str> = text.lines().skip(1).filter(|r| r.contains(",failed,")).collect();
    let ok: Vec<&str> = text.lines().skip(1).filter(|r| r.contains(",ok,")).collect();
    assert_eq!((failed.len(), ok.len()), (3, 1), "{text}");
    for row in failed {
        let id = row.split(',').next().unwrap();
        let file = out.join("runs").join(id).join("scenario.toml");
        assert!(file.exists(), "{id}: no scenario.toml");
        // It fails alone as it failed in the sweep.
        let again = sans(&["run", file.to_str().unwrap(), "--record", "none", "--out", dir.join(id).to_str().unwrap()]);
        let err = String::from_utf8_lossy(&again.stderr);
        let code = if row.contains("swarm.count") { 2 } else { 1 };
        assert_eq!(again.status.code(), Some(code), "{id}: {err}");
    }
    // A run that finished, unrecorded, has no folder.
    let id = ok[0].split(',').next().unwrap();
    assert!(!out.join("runs").join(id).exists(), "{id}");
}

#[test]
fn a_drawn_key_is_plotted_against_its_runs_in_bins() {
    // files.md: "PNG plots of each metric against each varied key": a drawn key's runs
    // in bins of the drawn value; a key drawn per component (a centre) has no axis.
    let dir = sweep_dir(
        "drawn-plots",
        "replicas = 12\nseed = 3\n[sweep.vary]\n\"swarm.speed_mps\" = { uniform = [0.5, 2.0] }\n\
         \"initial.center\" = { uniform = [[0.0, 10.0], [0.0, 10.0]] }\n",
    );
    let out = dir.join("out");
    let o = sans(&["sweep", dir.join("sweep.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let plots = out.join("plots");
    assert!(plots.join("path_length_m_vs_swarm_speed_mps.png").exists(), "{:?}", std::fs::read_dir(&plots));
    let centre =
        std::fs::read_dir(&plots).unwrap().filter(|e| e.as_ref().unwrap().path().to_string_lossy().contains("center"));
    assert_eq!(centre.count(), 0);
}

// Sweep promises (issue 12, part 4).

/// A sweep folder with `base.toml` (3 robots attracting on the thesis field, 1 s) and
/// `sweep.toml` of `sweep` (the text after `[sweep] base = ...`).
fn sweep_dir(name: &str, sweep: &str) -> PathBuf {
    let dir = temp(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("base.toml"),
        format!("duration_s = 1.0\n[field]\npath = \"{ROOT}/fields/complex.toml\"\n[swarm]\ncount = 3\nspeed_mps = 1.0\n[[behavior]]\nkind = \"attract\"\n"),
    )
    .unwrap();
    std::fs::write(dir.join("sweep.toml"), format!("name = \"{name}\"\n[sweep]\nbase = [\"base.toml\"]\n{sweep}"))
        .unwrap();
    dir
}

#[test]
fn a_bad_grid_point_or_draw_is_failed_rows_and_the_other_runs_go_on() {
    let dir = sweep_dir("bad-point", "replicas = 2\nseed = 1\n[sweep.vary]\n\"swarm.count\" = [0, 3]\n");
    let out = dir.join("out");
    let o = sans(&["sweep", dir.join("sweep.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let text = runs_csv(&out);
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "{text}");
    assert!(rows[..2].iter().all(|r| r.contains(",failed,") && r.contains("key `swarm.count`")), "{text}");
    assert!(rows[2..].iter().all(|r| r.contains(",ok,")), "{text}");
    // A normal draw that comes out negative fails its run only.
    let dir =
        sweep_dir("bad-draw", "replicas = 12\nseed = 1\n[sweep.vary]\n\"swarm.speed_mps\" = { normal = [0.5, 1.0] }\n");
    let o = sans(&["sweep", dir.join("sweep.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--force"]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let text = runs_csv(&out);
    let failed = text.lines().skip(1).filter(|r| r.contains(",failed,")).count();
    let ok = text.lines().skip(1).filter(|r| r.contains(",ok,")).count();
    assert!(failed > 0 && ok > 0 && failed + ok == 12, "{text}");
    assert!(text.lines().skip(1).filter(|r| r.contains(",failed,")).all(|r| r.contains("swarm.speed_mps")), "{text}");
    // Where no run is valid, nothing runs.
    let dir = sweep_dir("all-bad", "replicas = 2\nseed = 1\n[sweep.vary]\n\"swarm.count\" = [0, -1]\n");
    let o = sans(&["sweep", dir.join("sweep.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--force"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("swarm.count") && err.contains("every other run of the 4"), "{err}");
    assert!(!out.join("runs.csv").exists());
}

#[test]
fn a_second_sweep_on_a_folder_in_use_is_refused() {
    // Long enough to be running when the second starts: 400 robots for 500 s.
    let dir = sweep_dir("locked", "replicas = 4\nseed = 1\n");
    let base = std::fs::read_to_string(dir.join("base.toml")).unwrap();
    std::fs::write(
        dir.join("base.toml"),
        base.replace("count = 3", "count = 400").replace("duration_s = 1.0", "duration_s = 500.0"),
    )
    .unwrap();
    let out = dir.join("out");
    let mut first = Command::new(env!("CARGO_BIN_EXE_sans"))
        .args(["sweep", dir.join("sweep.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--jobs", "1"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while !out.join("runs.journal.csv").exists() {
        assert!(started.elapsed().as_secs() < 60, "the first sweep never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let journal = std::fs::read(out.join("runs.journal.csv")).unwrap();
    let file = dir.join("sweep.toml");
    for extra in [&["--resume"][..], &["--force"]] {
        let mut args = vec!["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = sans(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains("in use by") && err.contains("sweep"), "{extra:?}: {err}");
    }
    assert!(first.try_wait().unwrap().is_none(), "the first sweep was still running: the check meant something");
    first.kill().unwrap();
    first.wait().unwrap();
    // The first's journal was not touched by the refused ones.
    assert!(std::fs::read(out.join("runs.journal.csv")).unwrap().starts_with(&journal));
    // Once it is gone, the folder can be resumed.
    let o = sans(&[
        "sweep",
        dir.join("sweep.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--resume",
        "--set",
        "duration_s=1.0",
    ]);
    assert_eq!(o.status.code(), Some(2), "another sweep (other settings): refused as before, not as in use");
    assert!(!String::from_utf8_lossy(&o.stderr).contains("in use"));
}

/// `sans sweep FILE --out OUT --resume` with files limited to 1 KiB (`ulimit -f 1`,
/// SIGXFSZ ignored, so a write past it fails with EFBIG, as on a full disk).
fn sweep_with_a_full_disk(file: &Path, out: &Path) -> Output {
    let command = format!(
        "trap '' XFSZ && ulimit -f 1 && exec '{}' sweep '{}' --out '{}' --resume",
        env!("CARGO_BIN_EXE_sans"),
        file.display(),
        out.display()
    );
    Command::new("bash").args(["-c", &command]).output().unwrap()
}

#[test]
fn outputs_that_cannot_be_written_are_not_failed_runs_and_resume_redoes_them() {
    // The journal fills up (40 rows of some 100 bytes).
    let sweep = "replicas = 20\nseed = 1\nrecord = \"none\"\n[sweep.vary]\n\"swarm.speed_mps\" = [1.0, 2.0]\n";
    let clean_dir = sweep_dir("full-clean", sweep);
    let clean = clean_dir.join("out");
    let o = sans(&["sweep", clean_dir.join("sweep.toml").to_str().unwrap(), "--out", clean.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = sweep_dir("full", sweep);
    let (file, out) = (dir.join("sweep.toml"), dir.join("out"));
    let o = sweep_with_a_full_disk(&file, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("runs.journal.csv")
            && err.contains("of 40 runs are done")
            && err.contains("--resume to do the rest"),
        "{err}"
    );
    let journal = std::fs::read_to_string(out.join("runs.journal.csv")).unwrap();
    assert!(!journal.contains("failed"), "no spurious failed rows: {journal}");
    let o = sans(&["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(runs_csv(&out), runs_csv(&clean));
    // Recordings that cannot be written (samples.csv is some 4.5 KB).
    let sweep = "replicas = 3\nseed = 1\nrecord = \"all\"\n[sweep.vary]\n\"swarm.speed_mps\" = [1.0, 2.0]\n";
    let dir = sweep_dir("full-recordings", sweep);
    let (file, out) = (dir.join("sweep.toml"), dir.join("out"));
    let o = sweep_with_a_full_disk(&file, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("0 of 6 runs are done"), "{err}");
    let o = sans(&["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = runs_csv(&out);
    assert_eq!(text.lines().filter(|l| l.contains(",ok,")).count(), 6, "{text}");
    assert!(out.join("runs").join("base-p0001-r002").join("samples.csv").exists());
}

/// Thesis Table 10's manual and random rows: the manual starts are the positions the
/// file lists, the random ones differ run to run and lie in the field.
#[test]
fn table_10s_manual_and_random_starts_are_what_they_say() {
    let first_positions = |dir: &Path| -> Vec<(f64, f64)> {
        let mut r = csv::Reader::from_path(dir.join("samples.csv")).unwrap();
        r.records()
            .map(|x| x.unwrap())
            .take_while(|x| &x[0] == "0")
            .map(|x| (x[2].parse().unwrap(), x[3].parse().unwrap()))
            .collect()
    };
    let out = temp("table10-manual");
    let o =
        sans(&["sweep", "scenarios/initial_manual.toml", "--out", out.to_str().unwrap(), "--set", "duration_s=1.0"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let starts = first_positions(&out.join("runs").join("max_complex-p0000-r000"));
    assert_eq!(starts, [(-220.0, -180.0), (-160.0, -240.0), (-250.0, -110.0), (-120.0, -150.0), (-190.0, -60.0)]);
    let starts = first_positions(&out.join("runs").join("max_complex-p0001-r000"));
    assert!(starts.iter().all(|&(x, y)| x > 0.0 && y < 0.0), "bottom right: {starts:?}");
    let out = temp("table10-random");
    let o = sans(&[
        "sweep",
        "scenarios/initial_random.toml",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "duration_s=1.0",
        "--replicas",
        "3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // record = "first-replica": replica 0 is recorded; its start is spread over the field.
    let starts = first_positions(&out.join("runs").join("max_complex-p0000-r000"));
    assert_eq!(starts.len(), 5);
    assert!(starts.iter().all(|&(x, y)| x.abs() <= 300.0 && y.abs() <= 300.0));
    let spread = starts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max)
        - starts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    assert!(spread > 50.0, "random over the whole field, not a circle: {starts:?}");
    let text = runs_csv(&out);
    let seeds: std::collections::BTreeSet<&str> = text.lines().skip(1).map(|l| l.split(',').nth(4).unwrap()).collect();
    assert_eq!(seeds.len(), 3, "each replica another seed, so another start");
}
