//! The cluster-space baseline (docs/swarm-vs-cluster.md): the three-robot cluster finds
//! the maximum and follows the contour from every start of the comparison, holds its
//! shape, and stops when a member falls silent; `swarm.command = "velocity"` moves a
//! robot at the commanded speed, at most `M_v`.

use crate::common;

use std::path::Path;

use common::shipped as scenario;
use sans::behavior::Registry;
use sans::behavior::cluster::{Cluster, variables};
use sans::{Scenario, Simulation};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The metrics of `base`'s twelve starts in `scenarios/swarm_vs_cluster.toml` (the runs
/// docs/swarm-vs-cluster.md's tables come from) with failure `failure` of the sweep's
/// three: 0 none, 1 robot 1 silent at 5 s, 2 robot 1 static at 5 s.
fn comparison(base: &str, failure: usize) -> Vec<sans::Metrics> {
    common::sweep_metrics("swarm_vs_cluster.toml", base, |run| failure_of(run) == failure)
}

/// Which of the sweep's failures a run has.
fn failure_of(run: &common::SweepRun) -> usize {
    match run.grid["failures.scheduled"].as_array().and_then(|a| a.first()).map(|f| f["mode"].as_str()) {
        None => 0,
        Some(Some("silent")) => 1,
        _ => 2,
    }
}

#[test]
fn the_cluster_finds_the_maximum_from_every_start_and_holds_its_shape() {
    // docs/swarm-vs-cluster.md: 12 of 12, at 8.56 s, a steady-state error of 1.10.
    let ms = comparison("cluster_max", 0);
    assert_eq!((ms.len(), common::successes(&ms)), (12, 12), "{ms:?}");
    common::assert_printed(common::mean_of(&ms, |m| m.rise_time_s).0, "8.56", "mean rise time");
    common::assert_printed(common::mean_of(&ms, |m| m.steady_state_error).0, "1.10", "mean steady-state error");
    assert!(ms.iter().all(|m| m.collisions == 0));
    // At the end the triangle is the set shape, within a metre and a few degrees.
    for run in common::sweep_runs("swarm_vs_cluster.toml") {
        if run.base != "cluster_max" || failure_of(&run) != 0 {
            continue;
        }
        let mut sim = Simulation::new(&run.scenario);
        sim.run(&mut ()).unwrap();
        let p = sim.positions();
        let c = variables([p[0], p[1], p[2]]);
        assert!((c[3] - 20.0).abs() < 1.0 && (c[4] - 20.0).abs() < 1.0, "{}: {c:?}", run.plan.id);
        assert!((c[5].abs().to_degrees() - 60.0).abs() < 5.0, "{}: {c:?}", run.plan.id);
    }
}

#[test]
fn the_cluster_follows_the_contour_from_every_start() {
    // docs/swarm-vs-cluster.md: on the contour from every start in 3.69 s, 47.7% in the
    // buffer, 2.79 laps (the swarm: 1.18).
    let ms = comparison("cluster_contour", 0);
    let (arrival, arrived) = common::mean_of(&ms, |m| m.time_to_contour_s);
    assert_eq!(arrived, 12);
    common::assert_printed(arrival, "3.69", "mean time to the contour");
    common::assert_printed(common::mean_of(&ms, |m| m.percent_time_in_buffer).0, "47.7", "mean % in buffer");
    common::assert_printed(common::mean_of(&ms, |m| m.distance_along_contour).0, "2.79", "mean laps");
    let swarm = comparison("contour_complex", 0);
    common::assert_printed(common::mean_of(&swarm, |m| m.distance_along_contour).0, "1.18", "the swarm's laps");
}

#[test]
fn a_silent_member_stops_the_cluster_but_not_the_swarm() {
    let silent = (
        "failures.scheduled",
        toml::Value::try_from(vec![toml::toml! { robot = 1
        at_s = 5.0
        mode = "silent" }])
        .unwrap(),
    );
    let cluster = scenario("cluster_max", std::slice::from_ref(&silent));
    let mut sim = Simulation::new(&cluster);
    sim.run(&mut ()).unwrap();
    // Robot 0 and 2 no longer hear robot 1: no plane, no command, no motion.
    let speeds = sim.speeds();
    assert!(speeds[0] == 0.0 && speeds[2] == 0.0, "{speeds:?}");
    // Over the comparison's starts (docs/swarm-vs-cluster.md): the cluster never arrives;
    // the thesis's swarm, losing one robot of five the same way, still does from 7 of 12.
    assert_eq!(common::successes(&comparison("cluster_max", 1)), 0);
    assert_eq!(common::successes(&comparison("max_complex", 1)), 7);
    assert_eq!(common::successes(&comparison("max_complex", 0)), 9);
}

#[test]
fn the_cluster_estimate_equals_the_plane_fit_of_its_three_readings_in_a_run() {
    struct Check<'a>(&'a Scenario, usize);
    impl sans::engine::Observer for Check<'_> {
        fn observe(&mut self, sample: &sans::engine::Sample<'_>) -> Result<(), sans::engine::OutputError> {
            let Some(b) = self.0.behaviors.first() else { return Ok(()) };
            assert_eq!(b.kind, "cluster");
            let cluster = Cluster {
                task: sans::behavior::cluster::Task::Maximum,
                members: [0, 1, 2],
                speed_mps: 40.0,
                shape: [20.0, 20.0, 60f64.to_radians()],
                shape_gain: 1.0,
            };
            let Some(seen) = cluster.seen(0, &sample.view) else { return Ok(()) };
            let positions = [0, 1, 2].map(|r| sample.positions[sample.slot(r)]);
            let readings = [0, 1, 2].map(|r| sample.values[sample.slot(r)]);
            // Its own reading and position exact, the others' as heard: each one's
            // reading, and its position rebuilt from the neighbour's distance and bearing.
            assert_eq!((seen.me, seen.readings, seen.positions[0]), (0, readings, positions[0]));
            for (a, b) in seen.positions.iter().zip(positions) {
                assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
            }
            // The plane through the three points, solved by hand (Cramer's rule).
            let (d1, d2) = (
                [positions[1][0] - positions[0][0], positions[1][1] - positions[0][1]],
                [positions[2][0] - positions[0][0], positions[2][1] - positions[0][1]],
            );
            let (s1, s2) = (readings[1] - readings[0], readings[2] - readings[0]);
            let det = d1[0] * d2[1] - d1[1] * d2[0];
            let want = [(s1 * d2[1] - s2 * d1[1]) / det, (d1[0] * s2 - d2[0] * s1) / det];
            let got = Cluster::gradient(&seen).unwrap();
            let scale = want[0].hypot(want[1]).max(1e-6);
            assert!((got[0] - want[0]).abs() < 1e-6 * scale && (got[1] - want[1]).abs() < 1e-6 * scale);
            self.1 += 1;
            Ok(())
        }
    }
    let s = scenario("cluster_max", &[]);
    let mut sim = Simulation::new(&s);
    let mut check = Check(&s, 0);
    sim.run(&mut check).unwrap();
    assert_eq!(check.1, s.steps() + 1);
}

#[test]
fn a_velocity_command_moves_a_robot_at_its_length_capped_at_the_speed() {
    let text = |goal: [f64; 2], command: &str| {
        format!(
            "duration_s = 0.1\ndt_s = 0.1\n[field]\npath = \"{ROOT}/fields/flat.toml\"\n[robot]\nmodel = \"point\"\n\
             [swarm]\ncount = 1\nspeed_mps = 5.0\ncommand = \"{command}\"\n[initial]\nkind = \"manual\"\n\
             positions = [[0.0, 0.0]]\n[[behavior]]\nkind = \"goto\"\ngoal = [{}, {}]\n",
            goal[0], goal[1]
        )
    };
    let moved = |goal: [f64; 2], command: &str| {
        let s = Scenario::from_text(Path::new("unit.toml"), &text(goal, command), &Registry::builtin()).unwrap();
        let mut sim = Simulation::new(&s);
        sim.run(&mut ()).unwrap();
        sim.positions()[0]
    };
    // goto's vector is goal - p: 3 m/s east is under the 5 m/s limit, 30 is over it.
    let near = moved([3.0, 0.0], "velocity");
    assert!((near[0] - 0.3).abs() < 1e-12 && near[1] == 0.0, "{near:?}");
    let far = moved([30.0, 0.0], "velocity");
    assert!((far[0] - 0.5).abs() < 1e-12, "{far:?}");
    // The default, model.md's bearing command: always M_v.
    assert!((moved([3.0, 0.0], "bearing")[0] - 0.5).abs() < 1e-12);
    let bad = Scenario::from_text(Path::new("unit.toml"), &text([1.0, 0.0], "velocty"), &Registry::builtin());
    let err = bad.unwrap_err().to_string();
    assert!(err.contains("swarm.command") && err.contains("did you mean `velocity`"), "{err}");
}

#[test]
fn a_cluster_the_swarm_cannot_run_is_refused_naming_its_key() {
    let text = std::fs::read_to_string(Path::new(ROOT).join("scenarios/cluster_max.toml")).unwrap();
    let path = Path::new(ROOT).join("scenarios/bad_cluster.toml");
    let load = |text: &str| Scenario::from_text(&path, text, &Registry::builtin()).unwrap_err().to_string();
    let bearing = load(&text.replace("command = \"velocity\"", "command = \"bearing\""));
    assert!(bearing.contains("behavior[0].kind") && bearing.contains("command = \"velocity\""), "{bearing}");
    let two = load(&text.replace("count = 3 ", "count = 2 "));
    assert!(two.contains("behavior[0].members") && two.contains("robot 2 is not in the swarm"), "{two}");
}
