//! Testbed mode's controller: fed a simulation's own states, it gives the simulation's
//! commands, bit for bit; robots without fresh data are left out and get no command.

use crate::common;

use sans::Controller;
use sans::engine::{Observer, Sample};
use sans::{Scenario, Simulation};

/// Each sample's poses, true values, unit bearings and `phi`, by robot.
#[derive(Default)]
struct States {
    poses: Vec<Vec<[f64; 3]>>,
    values: Vec<Vec<f64>>,
    directions: Vec<Vec<[f64; 2]>>,
    phis: Vec<Vec<f64>>,
}

impl Observer for States {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), sans::engine::OutputError> {
        let by = |f: &dyn Fn(usize) -> [f64; 3]| (0..s.len()).map(|r| f(s.slot(r))).collect::<Vec<_>>();
        self.poses.push(by(&|i| [s.positions[i][0], s.positions[i][1], s.headings[i]]));
        self.values.push((0..s.len()).map(|r| s.values[s.slot(r)]).collect());
        self.directions.push((0..s.len()).map(|r| s.directions[s.slot(r)]).collect());
        self.phis.push((0..s.len()).map(|r| s.bearing(s.slot(r))).collect());
        Ok(())
    }
}

fn replay(s: &Scenario) {
    let (mut states, mut speeds, mut phases) = (States::default(), Vec::new(), Vec::new());
    let mut sim = Simulation::new(s);
    while !sim.is_done() {
        sim.step(&mut states).unwrap();
        speeds.push(sim.speeds());
        phases.push(sim.mission().map(|m| (m.phase(), m.marks.clone())));
    }
    let mut c = Controller::new(s);
    for k in 0..states.poses.len() {
        let cmd = c.command(k as f64 * s.dt_s, &states.poses[k], &states.values[k]).unwrap();
        let mission = c.simulation().mission().map(|m| (m.phase(), m.marks.clone()));
        assert_eq!(mission, phases[k], "{}: step {k}: the mission's phase and marks", s.name);
        assert_eq!(speeds[k].len(), s.swarm.count);
        for (r, &speed) in speeds[k].iter().enumerate() {
            let d = states.directions[k][r];
            let want = [speed * d[0], speed * d[1]];
            assert_eq!(cmd.bearing_rad[r].to_bits(), states.phis[k][r].to_bits(), "{}: step {k} robot {r}", s.name);
            assert_eq!(cmd.velocity[r], want, "{}: step {k} robot {r}", s.name);
            assert!(cmd.valid[r]);
            let th = states.poses[k][r][2];
            let b = cmd.body_velocity[r];
            let back = [th.cos() * b[0] - th.sin() * b[1], th.sin() * b[0] + th.cos() * b[1]];
            assert!((back[0] - want[0]).abs() < 1e-9 && (back[1] - want[1]).abs() < 1e-9 && b[2] == 0.0);
        }
    }
}

#[test]
fn fed_the_simulations_states_it_gives_the_simulations_commands() {
    for f in ["scenarios/max_complex.toml", "scenarios/contour_complex.toml", "scenarios/goto.toml"] {
        replay(&Scenario::load(f.as_ref()).unwrap());
    }
    // Large swarms (the grid, its skin and its re-sorted slots) and the real world's
    // sensor and message models.
    let boids =
        std::fs::read_to_string("scenarios/boids.toml").unwrap().replace("duration_s = 200.0", "duration_s = 20.0");
    replay(&common::scenario(&boids));
    let noisy = std::fs::read_to_string("scenarios/max_complex.toml").unwrap()
        + "\n[sensor]\nnoise_sd = 1.0\ndelay_steps = 3\ntau_s = 0.05\n[comm]\ndrop_probability = 0.2\ndelay_steps = 2\nposition_sd_m = 0.5\n";
    replay(&common::scenario(&noisy));
    // A mission (its supervisor's phases and marks), velocity commands (cluster control)
    // and a wrapped world under velocity commands.
    let mission = Scenario::load("scenarios/map_maxima.toml".as_ref()).unwrap();
    assert!(mission.mission.phases.len() > 1);
    replay(&mission);
    let cluster = Scenario::load("scenarios/cluster_max.toml".as_ref()).unwrap();
    assert!(cluster.swarm.velocity_command);
    replay(&cluster);
    let wrapped = std::fs::read_to_string("scenarios/boids.toml")
        .unwrap()
        .replace("duration_s = 200.0", "duration_s = 10.0")
        .replace("[swarm]\n", "[swarm]\ncommand = \"velocity\"\n");
    let wrapped = common::scenario(&wrapped);
    assert!(wrapped.space.is_torus() && wrapped.swarm.velocity_command);
    replay(&wrapped);
}

/// A stage of one's own, counting the steps it ran in and checking it runs after
/// `decide` (the bearings of the step are there).
struct Counting(std::sync::Arc<std::sync::atomic::AtomicUsize>);

impl sans::engine::Stage for Counting {
    fn name(&self) -> &'static str {
        "counting"
    }

    fn run(&mut self, step: &mut sans::engine::Step<'_>) -> Result<(), sans::engine::EngineError> {
        assert!(step.state().directions().iter().all(|d| (d[0].hypot(d[1]) - 1.0).abs() < 1e-12));
        self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }
}

#[test]
fn a_stage_added_to_the_schedule_runs_in_the_simulation_and_the_controller() {
    use sans::engine::{Schedule, Source};
    let s = Scenario::load("scenarios/goto.toml".as_ref()).unwrap();
    let count = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let schedule = || {
        let mut schedule = Schedule::standard();
        schedule.insert_after("decide", Box::new(Counting(std::sync::Arc::clone(&count)))).unwrap();
        schedule
    };
    let mut states = States::default();
    let mut sim = Simulation::with_schedule(&s, schedule(), Source::Simulated);
    sim.run(&mut states).unwrap();
    let samples = states.poses.len();
    assert_eq!(count.load(std::sync::atomic::Ordering::Relaxed), samples, "once a step in the simulation");
    let mut c = Controller::with_schedule(&s, schedule());
    for k in 0..samples {
        c.command(k as f64 * s.dt_s, &states.poses[k], &states.values[k]).unwrap();
    }
    assert_eq!(count.load(std::sync::atomic::Ordering::Relaxed), 2 * samples, "and once a control step");
    let (sim, control) = (sim.stages(), c.stages());
    assert_eq!(
        sim,
        [
            "reorder",
            "fail",
            "sense",
            "read",
            "supervise",
            "hear",
            "decide",
            "counting",
            "contacts",
            "observe",
            "actuate"
        ]
    );
    assert_eq!(
        control,
        ["measure", "reorder", "read", "supervise", "hear", "decide", "counting", "contacts", "observe"]
    );
    // A stage placed after one that does not exist is refused, naming the stages.
    let err = Schedule::standard().insert_after("decde", Box::new(Counting(count))).unwrap_err();
    assert!(err.contains("`decde`") && err.contains("decide"), "{err}");
}

#[test]
fn a_robot_without_fresh_data_is_left_out_and_stopped() {
    let s = Scenario::load("scenarios/goto.toml".as_ref()).unwrap();
    let mut c = Controller::new(&s);
    let poses = [[-3.0, -3.0, 0.0], [-3.5, 2.0, 0.0], [f64::NAN, -3.5, 0.0]];
    let cmd = c.command(0.0, &poses, &[0.0, 0.0, 0.0]).unwrap();
    assert_eq!(cmd.valid, [true, true, false]);
    assert_eq!(cmd.velocity[2], [0.0, 0.0]);
    assert_eq!(cmd.body_velocity[2], [0.0, 0.0, 0.0]);
    assert_ne!(cmd.velocity[0], [0.0, 0.0]);
    // Time must go forward; arrays must have one entry per robot.
    assert!(c.command(0.0, &poses, &[0.0; 3]).unwrap_err().to_string().contains("finite time after"));
    assert!(c.command(1.0, &poses[..2], &[0.0; 2]).unwrap_err().to_string().contains("expected 3 poses"));
    assert!(c.command(f64::NAN, &poses, &[0.0; 3]).is_err());
}

/// The robots that appear in any neighbour list of a control step's sample.
#[derive(Default)]
struct Heard(Vec<bool>);

impl Observer for Heard {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), sans::engine::OutputError> {
        self.0 = vec![false; s.len()];
        for i in 0..s.len() {
            for &j in s.view.neighbor_indices(i) {
                self.0[s.robot(j as usize)] = true;
            }
        }
        Ok(())
    }
}

#[test]
fn what_a_real_loop_sees_a_nan_reading_data_gone_stale_and_stamps_out_of_order() {
    // The simulation's own states, fed back, except that robot 2's reading is NaN at
    // steps 10-19 (its sensor gave nothing, or the data went stale: the loop passes NaN).
    let s = Scenario::load("scenarios/max_complex.toml".as_ref()).unwrap();
    let mut states = States::default();
    Simulation::new(&s).run(&mut states).unwrap();
    let mut c = Controller::new(&s);
    let mut last_bearing = 0.0;
    for k in 0..40 {
        let mut readings = states.values[k].clone();
        let stale = (10..20).contains(&k);
        if stale {
            readings[2] = f64::NAN;
        }
        let mut heard = Heard::default();
        let cmd = c.command_observed(k as f64 * s.dt_s, &states.poses[k], &readings, &mut heard).unwrap();
        if k < 10 {
            // Until then, the simulation's commands bit for bit.
            assert_eq!(cmd.bearing_rad[2].to_bits(), states.phis[k][2].to_bits(), "step {k}");
        }
        assert_eq!(cmd.valid[2], !stale, "step {k}");
        if stale {
            // Left out of every other robot's neighbours, a zero command, and its last
            // bearing kept (the one it broadcast before it went stale).
            assert!(!heard.0[2], "step {k}: robot 2 is still someone's neighbour");
            assert_eq!((cmd.velocity[2], cmd.body_velocity[2]), ([0.0; 2], [0.0; 3]), "step {k}");
            assert_eq!(cmd.bearing_rad[2].to_bits(), f64::to_bits(last_bearing), "step {k}");
            // The others still decide: they heard one another.
            assert!(heard.0[0] && heard.0[1], "step {k}");
            assert!((0..5).filter(|&r| r != 2).all(|r| cmd.valid[r] && cmd.velocity[r] != [0.0; 2]));
        } else {
            assert!(heard.0[2] && cmd.velocity[2] != [0.0; 2], "step {k}: back with fresh data");
        }
        last_bearing = cmd.bearing_rad[2];
    }
    // A pose with a NaN heading is no fresh data either; an infinite reading neither.
    let (mut poses, mut readings) = (states.poses[40].clone(), states.values[40].clone());
    poses[0][2] = f64::NAN;
    readings[4] = f64::INFINITY;
    let cmd = c.command(40.0 * s.dt_s, &poses, &readings).unwrap();
    assert_eq!(cmd.valid, [false, true, true, true, false]);

    // Stamps out of order: a time before the last one, or equal to it, is refused and
    // changes nothing: the next good step gives what it would have given without it.
    let mut a = Controller::new(&s);
    let mut b = Controller::new(&s);
    for k in 0..5 {
        let t = k as f64 * s.dt_s;
        let want = a.command(t, &states.poses[k], &states.values[k]).unwrap();
        if k == 3 {
            for late in [t - 2.0 * s.dt_s, (k - 1) as f64 * s.dt_s] {
                let err = b.command(late, &states.poses[k], &states.values[k]).unwrap_err();
                assert!(err.to_string().contains("finite time after"), "{err}");
            }
        }
        assert_eq!(b.command(t, &states.poses[k], &states.values[k]).unwrap(), want, "step {k}");
    }
}

#[test]
fn the_control_rate_becomes_the_step_in_one_place() {
    let s = Scenario::load("scenarios/testbed_min.toml".as_ref()).unwrap();
    let registry = sans::behavior::Registry::builtin();
    let rate = s.testbed.as_ref().unwrap().rate_hz;
    let at = s.at_control_rate(None, None, &registry).unwrap();
    assert_eq!(at.dt_s, 1.0 / rate, "the [testbed] rate's period");
    let fast = s.at_control_rate(Some(40.0), Some(3.0), &registry).unwrap();
    assert_eq!((fast.dt_s, fast.duration_s, fast.testbed.as_ref().unwrap().rate_hz), (1.0 / 40.0, 3.0, 40.0));
    assert_eq!(fast.steps(), 120);
    // A rate past the testbed's bound is refused naming its key.
    let err = s.at_control_rate(Some(5000.0), None, &registry).unwrap_err().to_string();
    assert!(err.contains("rate_hz") && err.contains("1000"), "{err}");
}

/// A stage that says it does nothing in a scenario.
struct Idle(std::sync::Arc<std::sync::atomic::AtomicUsize>);

impl sans::engine::Stage for Idle {
    fn name(&self) -> &'static str {
        "idle"
    }

    fn run(&mut self, _: &mut sans::engine::Step<'_>) -> Result<(), sans::engine::EngineError> {
        self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }

    fn is_active(&self, scenario: &Scenario) -> bool {
        scenario.world.failures.is_some()
    }
}

#[test]
fn a_stage_inactive_in_a_scenario_is_left_out_of_its_steps_and_the_profile() {
    use sans::engine::{Schedule, Source};
    let count = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let plain = Scenario::load("scenarios/goto.toml".as_ref()).unwrap();
    let failing = common::scenario(
        &(std::fs::read_to_string("scenarios/goto.toml").unwrap() + "\n[failures]\nrate_per_s = 0.01\n"),
    );
    for (s, runs) in [(&plain, false), (&failing, true)] {
        count.store(0, std::sync::atomic::Ordering::Relaxed);
        let mut schedule = Schedule::standard();
        schedule.insert_after("decide", Box::new(Idle(std::sync::Arc::clone(&count)))).unwrap();
        let mut sim = Simulation::with_schedule(s, schedule, Source::Simulated).with_profile();
        let mut states = States::default();
        sim.run(&mut states).unwrap();
        let profiled: Vec<&str> = sim.profile().unwrap().stages.iter().map(|st| st.0).collect();
        assert_eq!(count.load(std::sync::atomic::Ordering::Relaxed) > 0, runs, "{}", s.name);
        assert_eq!(profiled.contains(&"idle"), runs);
        // The built-in stages whose tables are absent are left out too.
        assert_eq!(profiled.contains(&"fail"), runs, "{profiled:?}");
        assert!(profiled.contains(&"decide"));
    }
}
