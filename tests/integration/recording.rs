//! `run.mcap` read back with the Rust `mcap` reader and decoded with Foxglove's schemas.

use std::path::{Path, PathBuf};
use std::process::Command;

use foxglove::messages::{Grid, SceneUpdate};
use prost::Message as _;

fn sans(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sans")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap()
}

fn run(scenario: &str, name: &str, extra: &[&str]) -> PathBuf {
    let out = std::env::temp_dir().join(format!("sans-rec-{}-{name}", std::process::id()));
    let mut args = vec!["run", scenario, "--out", out.to_str().unwrap(), "--force"];
    args.extend_from_slice(extra);
    let o = sans(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// `(t_s, robot) -> (x, y)` from samples.csv.
fn samples(dir: &Path) -> Vec<(f64, usize, f64, f64)> {
    let mut r = csv::Reader::from_path(dir.join("samples.csv")).unwrap();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            (rec[0].parse().unwrap(), rec[1].parse().unwrap(), rec[2].parse().unwrap(), rec[3].parse().unwrap())
        })
        .collect()
}

#[test]
fn robots_in_the_recording_are_the_samples() {
    let dir = run("scenarios/contour_complex.toml", "contour", &["--record", "every=10"]);
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("an indexed file has a summary");
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary.chunk_indexes.iter().all(|c| c.compression == "lz4"), "chunks are lz4-compressed");
    let topics: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    for t in ["/scenario", "/field", "/contour", "/swarm", "/robots", "/robot/0", "/robot/4", "/metrics"] {
        assert!(topics.iter().any(|x| x == t), "missing topic {t}: {topics:?}");
    }
    let rows = samples(&dir);
    // 45 s at dt 0.01 is 4501 samples; every 10th kept: 451, times 5 robots.
    assert_eq!(rows.len(), 451 * 5);
    let mut scenes = 0;
    let mut last_time = 0;
    let mut robot0_values = Vec::new();
    let mut metrics_messages = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let m = message.unwrap();
        assert!(m.log_time >= last_time, "messages in time order");
        last_time = m.log_time;
        match m.channel.topic.as_str() {
            "/robots" => {
                let scene = SceneUpdate::decode(&m.data[..]).unwrap();
                let trails: Vec<_> = scene.entities.iter().filter(|e| e.id.ends_with("/trail")).collect();
                assert!(trails.is_empty() || trails.len() == 5);
                assert!(trails.iter().all(|t| !t.lines[0].points.is_empty()));
                let bodies: Vec<_> = scene.entities.iter().filter(|e| !e.id.ends_with("/trail")).collect();
                assert_eq!(bodies.len(), 5);
                for (i, e) in bodies.iter().enumerate() {
                    let (t, robot, x, y) = rows[scenes * 5 + i];
                    assert_eq!(robot, i);
                    assert_eq!((t * 1e9).round() as u64, m.log_time);
                    let p = e.spheres[0].pose.unwrap().position.unwrap();
                    assert_eq!((p.x, p.y), (x, y), "robot {i} at t = {t}");
                    assert_eq!(e.frame_id, "world");
                    assert_eq!(e.id, format!("robot/{i}"));
                    assert_eq!(e.arrows.len(), 2);
                }
                scenes += 1;
            }
            "/robot/0" => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                robot0_values.push(v["value"].as_f64().unwrap());
                assert!(v["state"].as_i64().unwrap().abs() <= 1);
            }
            "/field" => {
                let grid = Grid::decode(&m.data[..]).unwrap();
                let n = sans::record::scene::FIELD_GRID_CELLS;
                assert_eq!(grid.column_count as usize, n);
                assert_eq!(grid.data.len(), n * n * 4);
                // The first cell's value is the field at that cell's centre.
                let d = *sans::Field::load("fields/complex.toml".as_ref()).unwrap().domain();
                let centre = [d.xmin + 0.5 * d.width() / n as f64, d.ymin + 0.5 * d.height() / n as f64];
                let want = sans::Field::load("fields/complex.toml".as_ref()).unwrap().value(centre) as f32;
                assert_eq!(f32::from_le_bytes(grid.data[..4].try_into().unwrap()), want);
            }
            "/contour" => {
                let scene = SceneUpdate::decode(&m.data[..]).unwrap();
                assert!(!scene.entities[0].lines.is_empty());
            }
            "/metrics" => {
                // The run's metrics, every one as metrics.json has it (58% in the buffer).
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                let file: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
                assert_eq!(v, file["metrics"]);
                assert_eq!(format!("{:.0}", v["percent_time_in_buffer"].as_f64().unwrap()), "58");
                metrics_messages += 1;
            }
            _ => {}
        }
    }
    assert_eq!(scenes, 451);
    assert_eq!(metrics_messages, 1);
    let csv_values: Vec<f64> = {
        let mut r = csv::Reader::from_path(dir.join("samples.csv")).unwrap();
        r.records().map(|x| x.unwrap()).filter(|x| &x[1] == "0").map(|x| x[5].parse().unwrap()).collect()
    };
    assert_eq!(robot0_values, csv_values);
}

#[test]
fn the_same_run_gives_the_same_bytes() {
    let a = run("scenarios/max_complex.toml", "bytes-a", &["--threads", "1"]);
    let b = run("scenarios/max_complex.toml", "bytes-b", &["--threads", "2"]);
    for f in ["run.mcap", "samples.csv", "metrics.json"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} differs");
    }
}

#[test]
fn thinning_never_changes_the_metrics() {
    let every1 = run("scenarios/min_complex.toml", "every1", &[]);
    let every7 = run("scenarios/min_complex.toml", "every7", &["--record", "every=7"]);
    let none = run("scenarios/min_complex.toml", "none", &["--record", "none"]);
    let m = |d: &Path| std::fs::read_to_string(d.join("metrics.json")).unwrap();
    assert_eq!(m(&every1), m(&every7));
    assert_eq!(m(&every1), m(&none));
    assert!(!none.join("run.mcap").exists() && !none.join("samples.csv").exists());
    assert_eq!(samples(&every7).len(), 3001usize.div_ceil(7) * 5);
    let bad = sans(&["run", "scenarios/min_complex.toml", "--record", "every=0"]);
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn the_run_folder_reruns_itself() {
    let first = run("scenarios/flock.toml", "first", &[]);
    let again = run(first.join("scenario.toml").to_str().unwrap(), "again", &[]);
    assert_eq!(std::fs::read(first.join("samples.csv")).unwrap(), std::fs::read(again.join("samples.csv")).unwrap());
}

/// More robots than MCAP has channel ids (65,536): the recording holds every robot in
/// the `/swarm` point cloud, one message a recorded sample, and no per-robot channels.
#[test]
fn a_swarm_of_70000_robots_records_as_a_point_cloud() {
    use foxglove::messages::PointCloud;
    let dir = std::env::temp_dir().join(format!("sans-rec-{}-large", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("large.toml");
    std::fs::write(
        &scenario,
        format!(
            "duration_s = 0.3\ndt_s = 0.1\n[field]\npath = \"{}/fields/flat.toml\"\n[swarm]\ncount = 70000\nspeed_mps = 1.0\ncomm_range_m = 2.0\n[initial]\nkind = \"random\"\n[[behavior]]\nkind = \"wander\"\n",
            env!("CARGO_MANIFEST_DIR")
        ),
    )
    .unwrap();
    let out = run(scenario.to_str().unwrap(), "large-out", &["--record", "every=2"]);
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("indexed");
    let topics: Vec<&str> = summary.channels.values().map(|c| c.topic.as_str()).collect();
    assert!(topics.contains(&"/swarm") && topics.contains(&"/metrics"), "{topics:?}");
    assert!(!topics.iter().any(|t| t.starts_with("/robot")), "no per-robot channels: {topics:?}");
    let rows = samples(&out);
    let mut clouds = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let m = message.unwrap();
        if m.channel.topic != "/swarm" {
            continue;
        }
        assert_eq!(m.channel.schema.as_ref().unwrap().name, "foxglove.PointCloud");
        let cloud = PointCloud::decode(&m.data[..]).unwrap();
        assert_eq!(cloud.data.len(), 70_000 * 32);
        for r in [0, 1, 65_536, 69_999] {
            let at = |offset: usize| &cloud.data[r * 32 + offset..r * 32 + offset + 4];
            let (t, robot, x, y) = rows[clouds * 70_000 + r];
            assert_eq!((t * 1e9).round() as u64, m.log_time);
            assert_eq!(robot, r);
            assert_eq!(u32::from_le_bytes(at(24).try_into().unwrap()) as usize, r);
            assert_eq!(f32::from_le_bytes(at(0).try_into().unwrap()), x as f32);
            assert_eq!(f32::from_le_bytes(at(4).try_into().unwrap()), y as f32);
        }
        clouds += 1;
    }
    // 0.3 s at dt 0.1 is 4 samples; every 2nd kept: 2.
    assert_eq!(clouds, 2);
    assert_eq!(rows.len(), 2 * 70_000);
}

#[test]
fn a_sweeps_recorded_run_reruns_to_its_recording_as_its_scenario_says() {
    // A sweep keeps every 10th sample; the run's scenario.toml says so on its first line,
    // and the command it gives repeats samples.csv and run.mcap byte for byte.
    let dir = std::env::temp_dir().join(format!("sans-rec-{}-sweep", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sweep = dir.join("sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "name = \"rerun\"\n[sweep]\nbase = [\"{}/scenarios/goto.toml\"]\nreplicas = 1\nrecord = \"all\"\n",
            env!("CARGO_MANIFEST_DIR")
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let o = sans(&["sweep", sweep.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let recorded = out.join("runs").join("goto-p0000-r000");
    let text = std::fs::read_to_string(recorded.join("scenario.toml")).unwrap();
    let first = text.lines().next().unwrap();
    assert_eq!(
        first,
        "# samples.csv and run.mcap keep every 10th sample: `sans run scenario.toml --record every=10` records the same samples"
    );
    let again = run(recorded.join("scenario.toml").to_str().unwrap(), "sweep-again", &["--record", "every=10"]);
    for file in ["samples.csv", "metrics.json"] {
        assert_eq!(std::fs::read(recorded.join(file)).unwrap(), std::fs::read(again.join(file)).unwrap(), "{file}");
    }
    // The recording's every message but `/scenario`, which logs the file that was run.
    let messages = |dir: &Path| -> Vec<(String, u64, Vec<u8>)> {
        let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
        mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .filter(|m| m.channel.topic != "/scenario")
            .map(|m| (m.channel.topic.clone(), m.log_time, m.data.to_vec()))
            .collect()
    };
    let (a, b) = (messages(&recorded), messages(&again));
    assert!(a.len() > 100 && a == b, "{} and {} messages", a.len(), b.len());
    // Without --record the rerun keeps every sample: ten times the rows, the same metrics.
    let every = run(recorded.join("scenario.toml").to_str().unwrap(), "sweep-every", &[]);
    assert_eq!(
        std::fs::read(recorded.join("metrics.json")).unwrap(),
        std::fs::read(every.join("metrics.json")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
