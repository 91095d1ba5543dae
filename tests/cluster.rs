//! The cluster-space baseline (docs/swarm-vs-cluster.md): the three-robot cluster finds
//! the maximum and follows the contour from every start of the comparison, holds its
//! shape, and stops when a member falls silent; `swarm.command = "velocity"` moves a
//! robot at the commanded speed, at most `M_v`.

mod common;

use std::path::Path;

use common::shipped as scenario;
use sans::behavior::Registry;
use sans::behavior::cluster::{Cluster, Seen, variables};
use sans::run::metrics_only;
use sans::{Scenario, Simulation};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The comparison's twelve starts (`scenarios/swarm_vs_cluster.toml`).
fn starts() -> Vec<[(&'static str, toml::Value); 2]> {
    let mut out = Vec::new();
    for c in [[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]] {
        for t in [0.0, 0.7, 1.4] {
            out.push([
                ("initial.center", toml::Value::Array(vec![c[0].into(), c[1].into()])),
                ("initial.rotation_rad", t.into()),
            ]);
        }
    }
    out
}

#[test]
fn the_cluster_finds_the_maximum_from_every_start_and_holds_its_shape() {
    for set in starts() {
        let s = scenario("cluster_max", &set);
        let m = metrics_only(&s).unwrap();
        assert_eq!(m.success, Some(true), "{set:?}: {m:?}");
        assert!(m.rise_time_s.unwrap() < 12.0 && m.steady_state_error.unwrap() < 2.0, "{m:?}");
        assert_eq!(m.collisions, 0);
        // At the end the triangle is the set shape, within a metre and a few degrees.
        let mut sim = Simulation::new(&s);
        sim.run(&mut ()).unwrap();
        let p = sim.positions();
        let c = variables([p[0], p[1], p[2]]);
        assert!((c[3] - 20.0).abs() < 1.0 && (c[4] - 20.0).abs() < 1.0, "{c:?}");
        assert!((c[5].abs().to_degrees() - 60.0).abs() < 5.0, "{c:?}");
    }
}

#[test]
fn the_cluster_follows_the_contour_from_every_start() {
    for set in starts() {
        let m = metrics_only(&scenario("cluster_contour", &set)).unwrap();
        assert!(m.time_to_contour_s.unwrap() < 5.0, "{set:?}: {m:?}");
        // Faster around than the swarm, which makes about 1.2 laps (docs/swarm-vs-cluster.md).
        assert!(m.distance_along_contour.unwrap() > 2.0, "{m:?}");
        assert!(m.percent_time_in_buffer.unwrap() > 40.0, "{m:?}");
    }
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
    // Over the comparison's starts: the cluster never arrives; the thesis's swarm, losing
    // one robot of five the same way, still does from most (7 of 12 measured).
    let arrived = |name: &str| {
        starts()
            .into_iter()
            .filter(|[a, b]| {
                let set = [a.clone(), b.clone(), silent.clone()];
                metrics_only(&scenario(name, &set)).unwrap().success == Some(true)
            })
            .count()
    };
    assert_eq!(arrived("cluster_max"), 0);
    assert!(arrived("max_complex") >= 6, "{}", arrived("max_complex"));
}

#[test]
fn the_cluster_estimate_equals_the_plane_fit_of_its_three_readings_in_a_run() {
    struct Check<'a>(&'a Scenario, usize);
    impl sans::engine::Observer for Check<'_> {
        fn observe(&mut self, sample: &sans::engine::Sample<'_>) {
            let Some(b) = self.0.behaviors.first() else { return };
            assert_eq!(b.kind, "cluster");
            let cluster = Cluster {
                task: sans::behavior::cluster::Task::Maximum,
                members: [0, 1, 2],
                speed_mps: 40.0,
                shape: [20.0, 20.0, 60f64.to_radians()],
                shape_gain: 1.0,
            };
            let Some(seen) = cluster.seen(0, &sample.view) else { return };
            let positions = [0, 1, 2].map(|r| sample.positions[sample.slot(r)]);
            let readings = [0, 1, 2].map(|r| sample.values[sample.slot(r)]);
            assert_eq!(seen, Seen { me: 0, positions: seen.positions, readings });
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
