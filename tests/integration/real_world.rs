//! The real world (model.md): each model checked over many samples, as the spec words it.

use crate::common;

use std::fmt::Write as _;
use std::path::PathBuf;

use common::scenario;
use sans::Simulation;
use sans::engine::{Observer, Sample};
use sans::record::TraceRecorder;

/// A plane field `x + 0.5 y` on [0, 1000]^2, written once per test binary (the tests run
/// on several threads: the first writes it whole before any other may read it).
fn plane_field() -> PathBuf {
    static PATH: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PATH.get_or_init(|| {
        let path = std::env::temp_dir().join(format!("sans-real-world-plane-{}.toml", std::process::id()));
        std::fs::write(
            &path,
            "name = \"plane\"\ndomain = [0.0, 1000.0, 0.0, 1000.0]\n[[term]]\nkind = \"plane\"\ngradient = [1.0, 0.5]\n",
        )
        .unwrap();
        path
    })
    .clone()
}

/// Point robots on the plane field, `count` of them in a random start over a box, with
/// `extra` tables appended.
fn run_text(count: usize, duration_s: f64, extra: &str) -> String {
    format!(
        "name = \"rw\"\nduration_s = {duration_s}\ndt_s = 0.1\nseed = 11\n[field]\npath = \"{}\"\n\
         [swarm]\ncount = {count}\nspeed_mps = 1.0\ncomm_range_m = 30.0\navoid_range_m = 2.0\nrobot_radius_m = 0.1\n\
         [robot]\nmodel = \"point\"\n[initial]\nkind = \"random\"\nbox = [400.0, 600.0, 400.0, 600.0]\n\
         [[behavior]]\nkind = \"goto\"\ngoal = [900.0, 500.0]\n{extra}",
        plane_field().display()
    )
}

fn trace(text: &str) -> sans::record::Trace {
    let s = scenario(text);
    let mut t = TraceRecorder::new(1);
    Simulation::new(&s).run(&mut t).unwrap_or_else(|e| panic!("{e}"));
    t.trace
}

fn mean_sd(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    (m, (xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt())
}

#[test]
fn with_every_table_at_its_defaults_a_run_is_the_plain_one_bit_for_bit() {
    let plain = trace(&run_text(40, 5.0, ""));
    let tables = "[sensor]\nnoise_sd = 0.0\n[actuation]\nspeed_sd = 0.0\n[comm]\ndrop_probability = 0.0\n\
                  [failures]\nrate_per_s = 0.0\n";
    assert_eq!(trace(&run_text(40, 5.0, tables)), plain);
    assert_eq!(plain.readings, plain.values, "readings are the true values");
}

#[test]
fn sensor_noise_has_the_asked_mean_and_spread() {
    let t = trace(&run_text(200, 10.0, "[sensor]\nnoise_sd = 0.5\n"));
    let errors: Vec<f64> =
        t.readings.iter().zip(&t.values).flat_map(|(r, v)| r.iter().zip(v).map(|(a, b)| a - b)).collect();
    assert_eq!(errors.len(), 200 * 101);
    let (m, sd) = mean_sd(&errors);
    // 20,200 draws: the mean within 4 standard errors, the spread within 3%.
    assert!(m.abs() < 4.0 * 0.5 / (errors.len() as f64).sqrt(), "mean {m}");
    assert!((sd / 0.5 - 1.0).abs() < 0.03, "sd {sd}");
}

/// Two metric accumulators over one run: one sees each sample as the run made it (the
/// robots' noisy readings in its view), the other the same sample with the readings
/// replaced by the true values.
struct AsRunAndTrue {
    as_run: sans::metrics::Accumulator,
    truth: sans::metrics::Accumulator,
    readings_differ: bool,
}

impl Observer for AsRunAndTrue {
    fn wants_gradients(&self) -> bool {
        self.as_run.wants_gradients()
    }

    fn observe(&mut self, s: &Sample<'_>) -> Result<(), sans::engine::OutputError> {
        self.as_run.observe(s)?;
        let mut truth = *s;
        truth.view.readings = s.values;
        truth.view.heard_readings = &[];
        self.readings_differ |= s.view.readings != s.values;
        self.truth.observe(&truth)?;
        Ok(())
    }
}

#[test]
fn a_noisy_runs_metrics_are_computed_from_its_true_values() {
    // The thesis's extremum and contour runs with a poor, lagging, quantised sensor:
    // the metrics of the run equal those computed from its true values alone, and the
    // sensor did change the run (its metrics are not the noiseless run's).
    let sensor = "\n[sensor]\nnoise_sd = 3.0\ntau_s = 0.05\nquantum = 0.5\ngain_sd = 0.1\noffset_sd = 1.0\n";
    for name in ["max_complex", "contour_complex"] {
        let text = std::fs::read_to_string(format!("scenarios/{name}.toml")).unwrap();
        let noisy = scenario(&(text.clone() + sensor));
        let mut both = AsRunAndTrue {
            as_run: sans::metrics::Accumulator::new(&noisy),
            truth: sans::metrics::Accumulator::new(&noisy),
            readings_differ: false,
        };
        Simulation::new(&noisy).run(&mut both).unwrap();
        assert!(both.readings_differ, "{name}: the sensor changed the readings");
        let (as_run, truth) = (both.as_run.finish(), both.truth.finish());
        assert_eq!(as_run, truth, "{name}: metrics from the readings, not the true values");
        assert_eq!(sans::run::metrics_only(&noisy).unwrap(), as_run, "{name}: the run's own metrics");
        assert_ne!(sans::run::metrics_only(&scenario(&text)).unwrap(), as_run, "{name}: the sensor changed nothing");
    }
}

#[test]
fn a_sensor_delay_shifts_the_readings_by_exactly_d_steps() {
    let t = trace(&run_text(5, 3.0, "[sensor]\ndelay_steps = 4\n"));
    for k in 0..t.samples() {
        for r in 0..5 {
            let expected = if k < 4 { t.values[0][r] } else { t.values[k - 4][r] };
            assert_eq!(t.readings[k][r].to_bits(), expected.to_bits(), "sample {k} robot {r}");
        }
    }
}

#[test]
fn the_lag_is_a_first_order_filter_of_the_raw_reading() {
    let (tau, dt): (f64, f64) = (0.5, 0.1);
    let t = trace(&run_text(5, 3.0, &format!("[sensor]\ntau_s = {tau}\n")));
    let a = 1.0 - (-dt / tau).exp();
    for r in 0..5 {
        let mut y = t.values[0][r];
        for k in 0..t.samples() {
            if k > 0 {
                y += a * (t.values[k][r] - y);
            }
            assert!((t.readings[k][r] - y).abs() <= 1e-12 * y.abs(), "sample {k} robot {r}");
        }
        // A ramp through a lag trails it by tau once settled: the robots climb the plane
        // at about 1 unit/s, so the reading trails the value by about tau units.
        let last = t.samples() - 1;
        let trail = t.values[last][r] - t.readings[last][r];
        assert!(trail > 0.3 && trail < 0.6, "robot {r} trails by {trail}");
    }
}

/// A flat field of value `value` on [0, 1000]^2, written once per test binary and value.
fn flat_field(value: f64) -> PathBuf {
    let path = std::env::temp_dir().join(format!("sans-real-world-flat-{value}-{}.toml", std::process::id()));
    let text = format!(
        "name = \"flat\"\ndomain = [0.0, 1000.0, 0.0, 1000.0]\noffset = {value:?}\n[[term]]\nkind = \"plane\"\ngradient = [0.0, 0.0]\n"
    );
    // Written under a name of its own, then renamed: a reader never sees it half-written.
    let part = path.with_extension(format!("part{:?}", std::thread::current().id()).replace(['(', ')'], ""));
    std::fs::write(&part, text).unwrap();
    std::fs::rename(&part, &path).unwrap();
    path
}

#[test]
fn quantised_readings_are_the_nearest_multiple_halves_away_from_zero() {
    // model.md: to the nearest multiple of `quantum`, halves away from zero.
    let t = trace(&run_text(300, 2.0, "[sensor]\nquantum = 0.25\n"));
    let mut changed = 0;
    for (readings, values) in t.readings.iter().zip(&t.values) {
        for (r, v) in readings.iter().zip(values) {
            assert_eq!(r.to_bits(), ((v / 0.25).round() * 0.25).to_bits(), "{v} quantised to {r}");
            changed += usize::from(r != v);
        }
    }
    assert!(changed > 300 * 20, "the readings were rounded ({changed} of them)");
    // Exact halves, on flat fields: 0.125 is half a quantum of 0.25 (away from zero:
    // 0.25, not 0 as halves to even would give), 0.625 two and a half (0.75, not 0.5).
    for (value, want) in [(0.125, 0.25), (-0.125, -0.25), (0.625, 0.75), (-0.625, -0.75), (0.1, 0.0)] {
        let text = run_text(3, 0.2, "[sensor]\nquantum = 0.25\n")
            .replace(&plane_field().display().to_string(), &flat_field(value).display().to_string());
        let t = trace(&text);
        assert!(t.values.iter().flatten().all(|v| *v == value));
        assert!(t.readings.iter().flatten().all(|r| *r == want), "{value}: {:?}", t.readings[0]);
    }
}

#[test]
fn each_robot_has_its_own_calibration_gain_and_offset_drawn_once() {
    // `g_i ~ N(1, gain_sd)`, `o_i ~ N(0, offset_sd)`, per robot, once per run: every
    // reading is `g_i s + o_i` for that robot's one pair, and over 1,000 robots the pairs
    // have the asked means and spreads and are uncorrelated.
    let (n, gain_sd, offset_sd) = (1000, 0.1, 2.0);
    let t = trace(&run_text(n, 3.0, &format!("[sensor]\ngain_sd = {gain_sd}\noffset_sd = {offset_sd}\n")));
    let last = t.samples() - 1;
    let (mut gains, mut offsets) = (Vec::new(), Vec::new());
    for r in 0..n {
        // The robot climbs the plane, so its first and last values differ by about 3:
        // two equations for its two unknowns.
        let (v0, v1, r0, r1) = (t.values[0][r], t.values[last][r], t.readings[0][r], t.readings[last][r]);
        assert!((v1 - v0).abs() > 1.0, "robot {r} moved");
        let g = (r1 - r0) / (v1 - v0);
        let o = r0 - g * v0;
        for k in 0..t.samples() {
            let want = g * t.values[k][r] + o;
            assert!((t.readings[k][r] - want).abs() < 1e-9 * want.abs(), "robot {r} sample {k}");
        }
        gains.push(g);
        offsets.push(o);
    }
    let (gm, gs) = mean_sd(&gains);
    let (om, os) = mean_sd(&offsets);
    let se = |sd: f64| 4.0 * sd / (n as f64).sqrt();
    assert!((gm - 1.0).abs() < se(gain_sd), "mean gain {gm}");
    assert!(om.abs() < se(offset_sd), "mean offset {om}");
    // The standard error of a standard deviation is sd / sqrt(2 n): 2.2% at 1,000.
    assert!((gs / gain_sd - 1.0).abs() < 0.09, "gain sd {gs}");
    assert!((os / offset_sd - 1.0).abs() < 0.09, "offset sd {os}");
    let cov = gains.iter().zip(&offsets).map(|(g, o)| (g - gm) * (o - om)).sum::<f64>() / (n as f64 - 1.0);
    assert!((cov / (gs * os)).abs() < 4.0 / (n as f64).sqrt(), "gain and offset correlate: {}", cov / (gs * os));
    // The same robot, the same draws, whatever else is on: with actuation noise and
    // lost messages too (streams of their own), sample 0 (which no move has touched yet)
    // reads the same calibrated values, bit for bit.
    let others = format!(
        "[sensor]\ngain_sd = {gain_sd}\noffset_sd = {offset_sd}\n[actuation]\nspeed_sd = 0.2\n[comm]\ndrop_probability = 0.5\n"
    );
    let with_others = trace(&run_text(n, 0.2, &others));
    assert_eq!(with_others.values[0], t.values[0]);
    assert_eq!(with_others.readings[0], t.readings[0]);
    assert_ne!(with_others.positions[1], trace(&run_text(n, 0.2, "")).positions[1], "the others are on");
}

#[test]
fn actuation_noise_turns_and_scales_each_move() {
    let t = trace(&run_text(200, 5.0, "[actuation]\nbearing_sd_rad = 0.1\nspeed_sd = 0.05\n"));
    let (mut turns, mut speeds) = (Vec::new(), Vec::new());
    for k in 1..t.samples() {
        for r in 0..200 {
            let (a, b) = (t.positions[k - 1][r], t.positions[k][r]);
            let step = [b[0] - a[0], b[1] - a[1]];
            let phi = t.bearings[k - 1][r];
            turns.push(step[1].atan2(step[0]) - phi);
            speeds.push((step[0] * step[0] + step[1] * step[1]).sqrt() / 0.1);
        }
    }
    let (tm, tsd) = mean_sd(&turns);
    let (sm, ssd) = mean_sd(&speeds);
    assert!(tm.abs() < 0.003 && (tsd / 0.1 - 1.0).abs() < 0.03, "turns {tm} {tsd}");
    assert!((sm - 1.0).abs() < 0.002 && (ssd / 0.05 - 1.0).abs() < 0.03, "speeds {sm} {ssd}");
}

/// Every sample's neighbour lists (robot numbers) and what each robot heard of the others.
#[derive(Default)]
struct Messages {
    lists: Vec<Vec<Vec<usize>>>,
    positions: Vec<Vec<[f64; 2]>>,
    broadcast: Vec<Vec<[f64; 2]>>,
    working: Vec<Vec<bool>>,
}

impl Observer for Messages {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), sans::engine::OutputError> {
        let n = s.len();
        self.lists.push(
            (0..n).map(|r| s.view.neighbor_indices(s.slot(r)).iter().map(|&j| s.robot(j as usize)).collect()).collect(),
        );
        self.positions.push((0..n).map(|r| s.positions[s.slot(r)]).collect());
        self.broadcast.push((0..n).map(|r| s.view.heard_positions()[s.slot(r)]).collect());
        self.working.push((0..n).map(|r| s.alive[s.slot(r)]).collect());
        Ok(())
    }
}

fn heard(text: &str) -> Messages {
    let s = scenario(text);
    let mut h = Messages::default();
    Simulation::new(&s).run(&mut h).unwrap_or_else(|e| panic!("{e}"));
    h
}

#[test]
fn messages_are_lost_at_the_asked_rate() {
    // Thirty robots within 30 m of each other: every other robot is in range.
    let text = run_text(30, 10.0, "[comm]\ndrop_probability = 0.3\n")
        .replace("box = [400.0, 600.0, 400.0, 600.0]", "box = [490.0, 500.0, 490.0, 500.0]");
    let h = heard(&text);
    let heard: usize = h.lists.iter().flatten().map(Vec::len).sum();
    let possible = h.lists.len() * 30 * 29;
    let rate = 1.0 - heard as f64 / possible as f64;
    // 87,870 messages: the rate within 4 standard errors of 0.3.
    let se = (0.3 * 0.7 / possible as f64).sqrt();
    assert!((rate - 0.3).abs() < 4.0 * se, "lost {rate}");
}

#[test]
fn messages_arrive_d_steps_late_with_the_asked_localisation_error() {
    let h = heard(&run_text(20, 4.0, "[comm]\ndelay_steps = 3\n"));
    for k in 0..h.positions.len() {
        for r in 0..20 {
            let sent = h.positions[k.saturating_sub(3)][r];
            assert_eq!(h.broadcast[k][r], sent, "sample {k} robot {r}: heard as it was 3 steps before");
        }
    }
    let h = heard(&run_text(100, 5.0, "[comm]\nposition_sd_m = 0.2\n"));
    let errors: Vec<f64> = h
        .broadcast
        .iter()
        .zip(&h.positions)
        .flat_map(|(a, b)| a.iter().zip(b).flat_map(|(p, q)| [p[0] - q[0], p[1] - q[1]]))
        .collect();
    let (m, sd) = mean_sd(&errors);
    assert!(m.abs() < 0.006 && (sd / 0.2 - 1.0).abs() < 0.03, "{m} {sd}");
}

#[test]
fn failed_robots_stop_at_their_time_and_silent_ones_leave_every_list() {
    let extra = "[failures]\nscheduled = [{ robot = 0, at_s = 1.0 }, { robot = 1, at_s = 1.0, mode = \"static\" }, \
                 { robot = 2, at_s = 1.0, mode = \"stuck\" }]\n[comm]\ndelay_steps = 2\n";
    let text =
        run_text(6, 3.0, extra).replace("box = [400.0, 600.0, 400.0, 600.0]", "box = [490.0, 500.0, 490.0, 500.0]");
    let h = heard(&text);
    let t = trace(&text);
    let kf = 10; // round(1.0 / 0.1)
    for k in 0..t.samples() {
        for r in 0..6 {
            assert_eq!(t.working[k][r], !(r < 3 && k >= kf), "sample {k} robot {r}");
        }
    }
    for k in kf..t.samples() {
        // Silent and static robots stay where they failed; the stuck one moves on its
        // last bearing.
        assert_eq!(t.positions[k][0], t.positions[kf][0]);
        assert_eq!(t.positions[k][1], t.positions[kf][1]);
        assert_eq!(t.bearings[k][2], t.bearings[kf - 1][2], "the stuck robot's bearing is held");
        assert_eq!(t.readings[k][0], t.readings[kf - 1][0], "its reading is held");
        for r in 3..6 {
            // A silent robot leaves N_j once its last message has arrived.
            assert_eq!(h.lists[k][r].contains(&0), k < kf + 2, "sample {k}: robot {r} hears robot 0");
            assert!(h.lists[k][r].contains(&1) && h.lists[k][r].contains(&2), "static and stuck are heard");
        }
    }
    let stuck_moved = t.positions[t.samples() - 1][2][0] - t.positions[kf][2][0];
    assert!(stuck_moved > 1.5, "the stuck robot kept moving: {stuck_moved}");
    let m = sans::run::metrics_only(&scenario(&text)).unwrap();
    assert_eq!(m.failed, 3);
}

#[test]
fn random_failures_happen_at_the_asked_rate() {
    // 0.05 failures per robot-second over 10 s: 1 - exp(-0.5) = 39% of the robots.
    let s = scenario(&run_text(1000, 10.0, "[failures]\nrate_per_s = 0.05\nmode = \"static\"\n"));
    let m = sans::run::metrics_only(&s).unwrap();
    let share = m.failed as f64 / 1000.0;
    let p = 1.0 - (-0.05_f64 * 10.0).exp();
    assert!((share - p).abs() < 4.0 * (p * (1.0 - p) / 1000.0).sqrt(), "{share} against {p}");
    let counted = scenario(&run_text(20, 2.0, "[failures]\ncount = 7\nat_s = 0.5\n"));
    assert_eq!(sans::run::metrics_only(&counted).unwrap().failed, 7);
}

#[test]
fn where_no_robot_works_at_the_end_the_swarm_metrics_built_on_them_are_null() {
    // model.md: the swarm metrics use working robots only, and where none works they
    // are null; the physical ones count every robot. A go-to run and an extremum run
    // (find_max on the plane), every robot failed at 0.5 s, and one robot left working.
    for extra in ["", "[[behavior]]\nkind = \"find_max\"\n"] {
        let failing = |count: usize| {
            let failures = format!("{extra}[failures]\ncount = {count}\nat_s = 0.5\n");
            sans::run::metrics_only(&scenario(&run_text(20, 2.0, &failures))).unwrap()
        };
        let none = failing(20);
        assert_eq!(none.failed, 20);
        assert_eq!((none.success, none.connected_at_end, none.path_length_m), (None, None, None), "{extra:?}");
        assert_eq!(none.steady_state_error, None, "{extra:?}");
        assert!(none.min_pairwise_distance_m.is_some(), "a physical metric counts every robot");
        let one = failing(19);
        assert!(one.success.is_some() && one.connected_at_end == Some(true), "{extra:?}: {one:?}");
        assert!(one.path_length_m.is_some_and(|p| p > 1.0), "{extra:?}: {one:?}");
    }
}

#[test]
fn metrics_read_before_the_last_sample_are_of_the_latest_one() {
    // A player's metrics so far (as a testbed's run stopped early): the success of a
    // go-to run from the latest sample's centroid, the graph undefined until the end.
    let s = std::sync::Arc::new(scenario(&run_text(6, 20.0, "")));
    let mut player = sans::run::Player::new(s.clone()).unwrap();
    for _ in 0..10 {
        assert!(player.step().unwrap());
    }
    let so_far = player.metrics();
    assert_eq!(so_far.success, Some(false), "{so_far:?}");
    assert_eq!(so_far.connected_at_end, None, "{so_far:?}");
    assert!(so_far.path_length_m.is_some_and(|p| p > 0.5), "{so_far:?}");
    let whole = sans::run::metrics_only(&s).unwrap();
    assert!(whole.success.is_some() && whole.connected_at_end.is_some(), "{whole:?}");
}

#[test]
fn no_robot_is_ever_inside_an_obstacle() {
    let mut obstacles = String::new();
    for (i, x) in [450.0, 520.0, 590.0, 660.0, 730.0, 800.0].iter().enumerate() {
        let y = 440.0 + 25.0 * i as f64;
        let _ = write!(obstacles, "[[obstacle]]\nkind = \"circle\"\ncenter = [{x}, {y}]\nradius_m = 12.0\n");
        let _ = write!(
            obstacles,
            "[[obstacle]]\nkind = \"polygon\"\npoints = [[{a}, 560.0], [{b}, 560.0], [{b}, 600.0], [{c}, 585.0]]\n",
            a = x - 10.0,
            b = x + 10.0,
            c = x
        );
    }
    // Avoidance that reaches 5 cm only: the robots run into the obstacles.
    let text = run_text(300, 60.0, &format!("[actuation]\nbearing_sd_rad = 0.3\n{obstacles}"))
        .replace("avoid_range_m = 2.0", "avoid_range_m = 0.05");
    let s = scenario(&text);
    let t = trace(&text);
    for (k, sample) in t.positions.iter().enumerate() {
        for (r, p) in sample.iter().enumerate() {
            assert!(!s.world.obstacles.iter().any(|o| o.contains(*p)), "sample {k}: robot {r} at {p:?} is inside");
        }
    }
    let m = sans::run::metrics_only(&s).unwrap();
    assert!(m.obstacle_contacts > 0, "the robots met the obstacles");
}

#[test]
fn starts_inside_obstacles_are_refused_or_redrawn() {
    let base = "name = \"x\"\nduration_s = 1.0\n[field]\npath = \"../fields/flat.toml\"\n[swarm]\ncount = 3\nspeed_mps = 1.0\n";
    let circle = format!("{base}[[obstacle]]\ncenter = [5.0, 5.0]\nradius_m = 8.0\n");
    let err = sans::Scenario::from_text("scenarios/s.toml".as_ref(), &circle, &sans::behavior::Registry::builtin())
        .unwrap_err();
    assert!(err.to_string().contains("inside obstacle[0]"), "{err}");
    let random = format!("{base}[initial]\nkind = \"random\"\n[[obstacle]]\ncenter = [50.0, 50.0]\nradius_m = 40.0\n");
    let s = scenario(&random);
    let t = trace(&random);
    assert!(t.positions[0].iter().all(|p| !s.world.obstacles[0].contains(*p)));
}

#[test]
fn everything_on_gives_the_same_bits_on_one_thread_or_three() {
    let extra = "[sensor]\nnoise_sd = 0.3\ndelay_steps = 2\ntau_s = 0.3\nquantum = 0.01\ngain_sd = 0.05\noffset_sd = 0.1\n\
                 [actuation]\nbearing_sd_rad = 0.05\nspeed_sd = 0.02\n[comm]\ndrop_probability = 0.2\ndelay_steps = 1\n\
                 position_sd_m = 0.1\n[failures]\nrate_per_s = 0.02\ncount = 30\nat_s = 1.0\nmode = \"stuck\"\n\
                 [[obstacle]]\ncenter = [620.0, 500.0]\nradius_m = 20.0\n";
    let text = run_text(700, 5.0, extra);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let s = scenario(&text);
            (trace(&text), sans::run::metrics_only(&s).unwrap())
        })
    };
    let (one, three) = (run(1), run(3));
    assert!(one.0 == three.0, "the traces differ");
    assert_eq!(format!("{:?}", one.1), format!("{:?}", three.1));
    assert!(one.1.failed >= 30);
}

#[test]
fn every_bad_real_world_value_is_a_clear_error_naming_its_key() {
    let base = "name = \"x\"\nduration_s = 1.0\n[field]\npath = \"../fields/flat.toml\"\n[swarm]\ncount = 4\nspeed_mps = 1.0\n";
    let cases = [
        ("[sensor]\nnoise_sd = -1.0\n", "key `sensor.noise_sd`", "0 or more"),
        ("[sensor]\ndelay_steps = 1.5\n", "key `sensor.delay_steps`", "whole number"),
        ("[sensor]\ndelay_steps = 1000000\n", "key `sensor.delay_steps`", "at most 100000"),
        ("[sensor]\nnoies_sd = 1.0\n", "key `sensor.noies_sd`", "did you mean `noise_sd`?"),
        ("[actuation]\nbearing_sd_rad = nan\n", "key `actuation.bearing_sd_rad`", "finite"),
        ("[comm]\ndrop_probability = 1.5\n", "key `comm.drop_probability`", "probability in [0, 1]"),
        ("[comm]\nposition_sd_m = \"big\"\n", "key `comm.position_sd_m`", "a number"),
        ("[failures]\nmode = \"broken\"\n", "key `failures.mode`", "expected one of `silent`, `static`, `stuck`"),
        ("[failures]\ncount = 9\n", "key `failures.count`", "at most 4 robots"),
        (
            "[failures]\nscheduled = [{ robot = 4, at_s = 1.0 }]\n",
            "key `failures.scheduled[0].robot`",
            "below swarm.count = 4",
        ),
        (
            "[failures]\nscheduled = [{ robot = 1, at_s = 1.0 }, { robot = 1, at_s = 2.0 }]\n",
            "key `failures.scheduled[1].robot`",
            "scheduled to fail twice",
        ),
        ("[failures]\nat_s = -2.0\n", "key `failures.at_s`", "0 or more"),
        ("[[obstacle]]\nkind = \"square\"\n", "key `obstacle[0].kind`", "`circle`, `polygon`"),
        ("[[obstacle]]\ncenter = [1.0, 2.0]\nradius_m = 0.0\n", "key `obstacle[0].radius_m`", "greater than 0"),
        ("[[obstacle]]\nradius_m = 1.0\n", "obstacle[0].center", "missing key"),
        (
            "[[obstacle]]\nkind = \"polygon\"\npoints = [[0.0, 0.0], [4.0, 4.0], [4.0, 0.0], [0.0, 2.0]]\n",
            "key `obstacle[0].points`",
            "cross or touch",
        ),
        (
            "[[obstacle]]\nkind = \"polygon\"\npoints = [[0.0, 0.0], [1.0, 1.0]]\n",
            "key `obstacle[0].points`",
            "at least 3",
        ),
        ("[[obstacle]]\ncenter = [1e200, 0.0]\nradius_m = 1.0\n", "key `obstacle[0].center`", "within +-1e150"),
    ];
    let dir = std::env::temp_dir().join(format!("sans-real-world-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (table, key, want) in cases {
        let path = dir.join("s.toml");
        let field = format!("{}/fields/flat.toml", env!("CARGO_MANIFEST_DIR"));
        std::fs::write(&path, format!("{}{table}", base.replace("../fields/flat.toml", &field))).unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_sans"))
            .args(["validate", path.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{table}: {err}");
        assert!(err.contains("s.toml:") && err.contains(key) && err.contains(want), "{table}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    }
}
