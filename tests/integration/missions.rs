//! Missions (docs/missions.md): the shipped "map all maxima" visits every maximum of
//! complex.toml from most starts, "contour while going to a goal" follows the contour to
//! its goal, and a mission's phases are in its samples, mission.csv, MCAP and pictures.

use crate::common;

use std::path::PathBuf;

use common::shipped as scenario;
use sans::engine::mission::Change;
use sans::{Scenario, Simulation};

/// Runs `scenario` keeping nothing; its marks and changes of phase.
fn mission_of(scenario: &Scenario) -> (Vec<[f64; 2]>, Vec<Change>) {
    let mut sim = Simulation::new(scenario);
    sim.run(&mut ()).unwrap();
    let m = sim.mission().expect("a mission");
    (m.marks.clone(), m.changes.clone())
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sans-missions-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn mapping_all_maxima_marks_every_maximum_of_complex_from_most_starts() {
    let shipped = scenario("map_maxima", &[]);
    let maxima: Vec<[f64; 2]> = shipped
        .field
        .critical_points()
        .iter()
        .filter(|c| c.kind == sans::field::CriticalKind::Maximum)
        .map(|c| c.at)
        .collect();
    assert_eq!(maxima.len(), 2, "complex.toml has two maxima: {maxima:?}");
    let radius = shipped.metrics.success_radius_m;
    let mapped = |marks: &[[f64; 2]]| maxima.iter().all(|q| marks.iter().any(|m| dist(*m, *q) <= radius));
    let (marks, changes) = mission_of(&shipped);
    assert!(mapped(&marks), "the thesis's start maps both maxima: {marks:?}");
    // Every mark is on a maximum: the climb marks only on its feature.
    for m in &marks {
        assert!(maxima.iter().any(|q| dist(*m, *q) <= radius), "mark {m:?} is on no maximum");
    }
    assert!(changes.iter().all(|c| c.mark.is_none() || c.from == 0), "only the climb marks");
    // docs/missions.md and the README: M1 marked at 17.8 s, M2 at 105.4 s.
    let marked: Vec<String> = changes.iter().filter(|c| c.mark.is_some()).map(|c| format!("{:.1}", c.time_s)).collect();
    assert_eq!(marked, ["17.8", "105.4"]);
    assert!(dist(marks[0], maxima[0]) <= radius && dist(marks[1], maxima[1]) <= radius, "M1, then M2");

    // Twenty starts across the domain (scenarios/map_maxima_starts.toml: ten centres,
    // each at two rotations, with the sweep's seeds): docs/missions.md's table.
    let runs = common::sweep_runs("map_maxima_starts.toml");
    assert_eq!(runs.len(), 20);
    let counts = {
        use rayon::prelude::*;
        runs.par_iter()
            .map(|run| {
                let (marks, _) = mission_of(&run.scenario);
                let on = |q: &[f64; 2]| marks.iter().any(|m| dist(*m, *q) <= radius);
                (on(&maxima[0]), on(&maxima[1]))
            })
            .collect::<Vec<_>>()
    };
    let count = |want: (bool, bool)| counts.iter().filter(|c| **c == want).count();
    assert_eq!(
        [count((true, true)), count((true, false)), count((false, true)), count((false, false))],
        MAP_MAXIMA_TABLE,
        "both, M1 only, M2 only, none (M1 = {:?}, M2 = {:?})",
        maxima[0],
        maxima[1]
    );
}

/// docs/missions.md's table: of `scenarios/map_maxima_starts.toml`'s 20 starts, those that
/// map both maxima, M1 only, M2 only, and neither.
const MAP_MAXIMA_TABLE: [usize; 4] = [20, 0, 0, 0];

#[test]
fn contour_to_goal_follows_the_contour_to_its_goal() {
    let s = scenario("contour_to_goal", &[]);
    let (marks, changes) = mission_of(&s);
    assert!(marks.is_empty());
    let names: Vec<(&str, &str)> = changes
        .iter()
        .map(|c| (s.mission.phases[c.from].name.as_str(), s.mission.phases[c.to].name.as_str()))
        .collect();
    assert_eq!(names, [("find", "travel"), ("travel", "hold")]);

    // Through `travel`, the robots stay near the contour and the swarm ends on the goal.
    let mut trace = sans::record::TraceRecorder::new(1);
    Simulation::new(&s).run(&mut trace).unwrap();
    let t = &trace.trace;
    let (start, end) = (changes[0].k, changes[1].k);
    let near =
        (start..=end).filter(|&k| t.values[k].iter().map(|v| (v + 15.0).abs()).sum::<f64>() / 5.0 <= 2.0).count();
    assert!(near as f64 >= 0.8 * (end - start + 1) as f64, "{near} of {} samples near the contour", end - start + 1);
    let centroid = |k: usize| {
        let p = &t.positions[k];
        [p.iter().map(|q| q[0]).sum::<f64>() / 5.0, p.iter().map(|q| q[1]).sum::<f64>() / 5.0]
    };
    assert!(dist(centroid(end), [-138.0, -211.0]) <= s.metrics.success_radius_m, "{:?}", centroid(end));
    // The goal is across the pit: the swarm went around it, not through it.
    let least = (start..=end).map(|k| t.values[k].iter().copied().fold(f64::INFINITY, f64::min)).fold(0.0, f64::min);
    assert!(least > -19.0, "the swarm cut across the pit (a value of {least})");
    assert_eq!(t.phases[start - 1], 0);
    assert_eq!((t.phases[start], t.phases[end], t.phases[t.phases.len() - 1]), (1, 2, 2));
}

#[test]
fn a_missions_phases_are_in_its_samples_mission_csv_recording_and_pictures() {
    let s = scenario("map_maxima", &[("duration_s", 30.0.into())]);
    let dir = folder("outputs");
    let out = sans::run::run(&s, sans::run::RunOptions::new().out(&dir).record(sans::run::Record::Every(10))).unwrap();
    let (marks, changes) = mission_of(&s);
    assert!(!marks.is_empty() && !changes.is_empty());

    // samples.csv: a last `phase` column, the phase of each kept sample.
    let trace = sans::record::Trace::read_csv(&dir.join("samples.csv")).unwrap();
    let header = std::fs::read_to_string(dir.join("samples.csv")).unwrap();
    assert!(header.lines().next().unwrap().ends_with(",working,phase"));
    let at = |k: usize| {
        let mut phase = 0;
        for c in changes.iter().filter(|c| c.k <= k) {
            phase = c.to;
        }
        phase
    };
    assert_eq!(trace.phases, (0..trace.samples()).map(|j| at(10 * j)).collect::<Vec<_>>());

    // mission.csv: the start, then every change, with its mark.
    let mut csv = csv::Reader::from_path(dir.join("mission.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = csv.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), changes.len() + 1);
    assert_eq!((&rows[0][2], &rows[0][3]), ("", "climb"));
    for (row, c) in rows[1..].iter().zip(&changes) {
        assert_eq!(row[1].parse::<usize>().unwrap(), c.k);
        assert_eq!(&row[3], s.mission.phases[c.to].name.as_str());
        let mark = row[4].parse::<f64>().ok().map(|x| [x, row[5].parse().unwrap()]);
        assert_eq!(mark, c.mark);
    }
    assert!(out.metrics.success.is_some());

    // run.mcap: a log line per change and the start, the marks with each mark.
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let mut logs = 0;
    let mut scenes = 0;
    let mut phases_seen = std::collections::BTreeSet::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/mission" => logs += 1,
            "/marks" => scenes += 1,
            "/robot/0" => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                phases_seen.insert(v["phase"].as_u64().unwrap());
            }
            _ => {}
        }
    }
    assert_eq!(logs, changes.len() + 1);
    assert_eq!(scenes, marks.len());
    assert!(phases_seen.contains(&0) && phases_seen.contains(&1), "{phases_seen:?}");

    // The pictures draw from the run folder, mission.csv included.
    let mut with = trace.clone();
    with.read_mission_csv(&dir.join("mission.csv"), &s).unwrap();
    assert_eq!(with.changes.len(), changes.len());
    assert_eq!(with.changes.iter().filter_map(|c| c.mark).collect::<Vec<_>>(), marks);
    let files = sans::record::plot::plot_run(&s, &dir, &dir).unwrap();
    let plain = folder("outputs-plain");
    sans::record::plot::plot_trajectories(&s, &trace, &plain.join("trajectories.png")).unwrap();
    let (a, b) = (std::fs::read(&files[0]).unwrap(), std::fs::read(plain.join("trajectories.png")).unwrap());
    assert_ne!(a, b, "the mission's markers are drawn");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&plain);
}

#[test]
fn a_plain_scenario_has_no_phase_column_and_no_mission_file() {
    let s = scenario("max_complex", &[("duration_s", 1.0.into())]);
    let dir = folder("plain");
    sans::run::run(&s, sans::run::RunOptions::new().out(&dir).record(sans::run::Record::Every(10))).unwrap();
    let text = std::fs::read_to_string(dir.join("samples.csv")).unwrap();
    assert!(text.lines().next().unwrap().ends_with(",working"));
    assert!(!dir.join("mission.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
