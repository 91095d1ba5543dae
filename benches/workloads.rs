//! The speed workloads: the thesis run (W1), large swarms (W2), the peer model (W3:
//! krABMaga's Flockers as `scenarios/boids.toml`; `benches/peers/run.py` times it beside
//! krABMaga itself), thread scaling, and the bare neighbour loop beside the full step.
//!
//! `cargo bench --bench workloads`; figures in BENCHMARKS.md.

use std::hint::black_box;
use std::path::Path;

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;
use sans::behavior::Registry;
use sans::behavior::random::{LANES, lane_keys, purpose, uniform_lanes};
use sans::metrics::Accumulator;
use sans::run::metrics_only;
use sans::{Scenario, Simulation};

fn scenario(text: &str) -> Scenario {
    Scenario::from_text(
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/bench.toml")),
        text,
        &Registry::builtin(),
    )
    .expect("the bench scenario is valid")
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool")
}

/// W2: `n` point robots uniform in a square sized for ~10 neighbours within 5 m.
fn w2(n: usize, steps: usize) -> Scenario {
    let side = (n as f64 * std::f64::consts::PI * 25.0 / 10.0).sqrt();
    scenario(&format!(
        "duration_s = {steps}.0\ndt_s = 1.0\n[field]\npath = \"../fields/single_source.toml\"\n[swarm]\ncount = {n}\nspeed_mps = 1.0\ncomm_range_m = 5.0\navoid_range_m = 1.0\n[robot]\nmodel = \"point\"\n[initial]\nkind = \"random\"\nbox = [{lo}, {hi}, {lo}, {hi}]\n[[behavior]]\nkind = \"find_max\"\n[[behavior]]\nkind = \"attract\"\n",
        lo = -side / 2.0,
        hi = side / 2.0
    ))
}

/// W3: the peer model, `scenarios/boids.toml` with `n` birds for `steps` steps on a flat
/// torus of the same density (0.1 per square metre), as benches/peers/run.py scales it.
fn w3(n: usize, steps: usize) -> Scenario {
    let side = (n as f64 / 0.1).sqrt();
    let dir = std::env::temp_dir().join(format!("sans-bench-w3-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let field = dir.join(format!("flat_{n}.toml"));
    std::fs::write(
        &field,
        format!("domain = [0.0, {side}, 0.0, {side}]\n[[term]]\nkind = \"plane\"\ngradient = [0.0, 0.0]\n"),
    )
    .expect("writes the field");
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/boids.toml"));
    let text = std::fs::read_to_string(path)
        .expect("the shipped boids")
        .replace("count = 1000", &format!("count = {n}"))
        .replace("duration_s = 200.0", &format!("duration_s = {steps}.0"))
        .replace("\"../fields/flat.toml\"", &format!("{:?}", field.display().to_string()));
    Scenario::from_text(path, &text, &Registry::builtin()).expect("the scaled boids is valid")
}

fn w1(c: &mut Criterion) {
    let s =
        Scenario::load(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/max_complex.toml").as_ref()).expect("shipped");
    let mut g = c.benchmark_group("w1_thesis_run");
    g.sample_size(30);
    g.bench_function("one_run_1_thread", |b| b.iter(|| pool(1).install(|| black_box(metrics_only(&s).expect("runs")))));
    // A sweep of 16 runs (different seeds and starts), on 1 and 2 threads.
    let runs: Vec<Scenario> = (0..16)
        .map(|k| {
            let text =
                s.source.text().replace("rotation_rad = 0.0", &format!("rotation_rad = {}", 0.39 * f64::from(k)));
            Scenario::from_text(s.source.path(), &text, &Registry::builtin()).expect("valid")
        })
        .collect();
    g.throughput(Throughput::Elements(runs.len() as u64));
    for threads in [1, 2] {
        let p = pool(threads);
        g.bench_with_input(BenchmarkId::new("sweep_16_runs", threads), &threads, |b, _| {
            b.iter(|| {
                p.install(|| {
                    runs.par_iter()
                        .with_max_len(1)
                        .map(|r| metrics_only(r).expect("runs").path_length_m.unwrap_or(0.0))
                        .sum::<f64>()
                })
            });
        });
    }
    g.finish();
}

fn w2_scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("w2_large_swarms");
    g.sample_size(10);
    for (n, steps) in [(1_000, 100), (10_000, 100), (100_000, 10), (1_000_000, 2)] {
        let s = w2(n, steps);
        g.throughput(Throughput::Elements((n * steps) as u64));
        let p = pool(1);
        g.bench_with_input(BenchmarkId::new("robot_steps_1_thread", n), &n, |b, _| {
            b.iter(|| p.install(|| black_box(metrics_only(&s).expect("runs"))));
        });
        if n == 100_000 {
            let p2 = pool(2);
            g.bench_with_input(BenchmarkId::new("robot_steps_2_threads", n), &n, |b, _| {
                b.iter(|| p2.install(|| black_box(metrics_only(&s).expect("runs"))));
            });
        }
    }
    g.finish();
}

fn w3_flocking(c: &mut Criterion) {
    let mut g = c.benchmark_group("w3_boids");
    g.sample_size(10);
    for (n, steps) in [(1_000, 200), (128_000, 10)] {
        let s = w3(n, steps);
        g.throughput(Throughput::Elements((n * steps) as u64));
        let p = pool(1);
        g.bench_with_input(BenchmarkId::new("agent_steps_1_thread", n), &n, |b, _| {
            b.iter(|| p.install(|| black_box(metrics_only(&s).expect("runs"))));
        });
    }
    g.finish();
}

/// The bare neighbour loop (every pair within range of every robot, summed) on the
/// positions W2 starts from, beside one full step of the same swarm.
fn neighbour_loop(c: &mut Criterion) {
    let n = 10_000;
    let s = w2(n, 1);
    let (positions, _) = s.initial.place(n, s.seed, s.field.domain());
    let mut g = c.benchmark_group("w2_10000_step_vs_neighbour_loop");
    g.sample_size(20);
    g.throughput(Throughput::Elements(n as u64));
    // The tightest loop for these sums: cells of R_s / 2 (the 5 by 5 around a robot
    // hold its neighbours), positions copied in cell order so a row of cells is read
    // in sequence, the range test on squared distances.
    let (range, cell) = (5.0_f64, 2.5_f64);
    g.bench_function("bare_neighbour_sums", |b| {
        b.iter(|| {
            // Counting-sort binning, then the 5 by 5 cell scan, sums only.
            let (x0, y0) = positions.iter().fold((f64::INFINITY, f64::INFINITY), |a, p| (a.0.min(p[0]), a.1.min(p[1])));
            let nx = 1 + positions.iter().map(|p| ((p[0] - x0) / cell) as usize).max().unwrap_or(0);
            let ny = 1 + positions.iter().map(|p| ((p[1] - y0) / cell) as usize).max().unwrap_or(0);
            let cell_of: Vec<usize> =
                positions.iter().map(|p| ((p[1] - y0) / cell) as usize * nx + ((p[0] - x0) / cell) as usize).collect();
            let mut start = vec![0usize; nx * ny + 1];
            for &c in &cell_of {
                start[c + 1] += 1;
            }
            for k in 0..nx * ny {
                start[k + 1] += start[k];
            }
            let mut fill = start.clone();
            let mut sorted = vec![[0.0f64; 2]; n];
            for (i, &c) in cell_of.iter().enumerate() {
                sorted[fill[c]] = positions[i];
                fill[c] += 1;
            }
            let mut total = [0.0f64; 2];
            for (i, pi) in positions.iter().enumerate() {
                let (cx, cy) = (cell_of[i] % nx, cell_of[i] / nx);
                let (xa, xb) = (cx.saturating_sub(2), (cx + 2).min(nx - 1));
                for yy in cy.saturating_sub(2)..=(cy + 2).min(ny - 1) {
                    for pj in &sorted[start[yy * nx + xa]..start[yy * nx + xb + 1]] {
                        let dx = pj[0] - pi[0];
                        let dy = pj[1] - pi[1];
                        let d2 = dx * dx + dy * dy;
                        if d2 < range * range && d2 > 0.0 {
                            let d = d2.sqrt();
                            total[0] += dx / d;
                            total[1] += dy / d;
                        }
                    }
                }
            }
            black_box(total)
        });
    });
    // One step of the same swarm from the same positions, its setup (placement, the
    // metrics' field maximum) outside the timing: sense, search, decide, the metrics'
    // sample, move.
    let p = pool(1);
    g.bench_function("full_step_with_metrics", |b| {
        b.iter_batched(
            || (Simulation::new(&s), Accumulator::new(&s)),
            |(sim, acc)| p.install(|| one_step(sim, acc)),
            BatchSize::PerIteration,
        );
    });
    g.finish();
}

/// Steps `sim` once, the metrics observing (what one step of a W2 run costs).
fn one_step(mut sim: Simulation<'_>, mut acc: Accumulator) -> (Simulation<'_>, Accumulator) {
    sim.step(&mut acc).expect("steps");
    (sim, acc)
}

/// W2's first step alone at each size, setup outside the timing: the cost per robot-step
/// as the swarm grows, at the same density and neighbour count (a run's later steps
/// have more neighbours as the swarm gathers, and a short run pays its setup).
fn w2_one_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("w2_one_step");
    g.sample_size(10);
    let p = pool(1);
    for n in [1_000, 10_000, 100_000, 1_000_000] {
        let s = w2(n, 1);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::new("robot_steps_1_thread", n), &n, |b, _| {
            b.iter_batched(
                || (Simulation::new(&s), Accumulator::new(&s)),
                |(sim, acc)| p.install(|| one_step(sim, acc)),
                BatchSize::PerIteration,
            );
        });
    }
    g.finish();
}

/// Every real-world model on (model.md): sensor noise, delay, lag, quantisation and
/// calibration, actuation noise, lost, late and noisy messages, random and counted
/// failures, and two obstacles.
const EVERY_MODEL: &str = "\n[sensor]\nnoise_sd = 0.5\ndelay_steps = 3\ntau_s = 0.2\nquantum = 0.01\ngain_sd = 0.05\noffset_sd = 0.1\n\
[actuation]\nbearing_sd_rad = 0.05\nspeed_sd = 0.02\n[comm]\ndrop_probability = 0.1\ndelay_steps = 2\nposition_sd_m = 0.1\n\
[failures]\nrate_per_s = 0.001\ncount = 1\nat_s = 1.0\nmode = \"static\"\n\
[[obstacle]]\ncenter = [200.0, 200.0]\nradius_m = 1.0\n[[obstacle]]\nkind = \"polygon\"\npoints = [[250.0, 250.0], [251.0, 250.0], [251.0, 251.0]]\n";

/// Every real-world table present, every value at its default: the run is the plain
/// model's, and should cost what it does.
const EVERY_TABLE_OFF: &str = "\n[sensor]\nnoise_sd = 0.0\ndelay_steps = 0\n[actuation]\nbearing_sd_rad = 0.0\n\
[comm]\ndrop_probability = 0.0\ndelay_steps = 0\nposition_sd_m = 0.0\n[failures]\nrate_per_s = 0.0\n";

/// The cost of the real world: the thesis run and W2 at 10^4 robots, plain, with every
/// table present but off, and with every model on.
fn real_world(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/max_complex.toml");
    let plain = Scenario::load(path.as_ref()).expect("shipped");
    let text = format!("{}{EVERY_MODEL}", plain.source.text());
    let on = Scenario::from_text(path.as_ref(), &text, &Registry::builtin()).expect("valid");
    let mut g = c.benchmark_group("real_world");
    g.sample_size(20);
    for (name, s) in [("w1_plain", &plain), ("w1_every_model", &on)] {
        g.bench_function(name, |b| b.iter(|| pool(1).install(|| black_box(metrics_only(s).expect("runs")))));
    }
    let n = 10_000;
    let w2_plain = w2(n, 20);
    let w2_on = scenario(&format!("{}{EVERY_MODEL}", w2_plain.source.text()));
    let w2_off = scenario(&format!("{}{EVERY_TABLE_OFF}", w2_plain.source.text()));
    assert!(w2_off.world.is_off(), "every table present, each off");
    g.throughput(Throughput::Elements((n * 21) as u64));
    for (name, s) in
        [("w2_10000_plain", &w2_plain), ("w2_10000_every_table_off", &w2_off), ("w2_10000_every_model", &w2_on)]
    {
        g.bench_function(name, |b| b.iter(|| pool(1).install(|| black_box(metrics_only(s).expect("runs")))));
    }
    // The random draws alone that the every-model run makes in its steps (model.md's keyed
    // draws, by the engine's own batched functions; not the set-up's calibration), without
    // the steps around them: the floor of what the models cost. Each of the 20 steps: a
    // failure chance, a sensor noise, two localisation errors and the actuation's two draws
    // a robot, and one loss draw a message within range: as many as each robot heard at
    // that step of the same run with no message lost.
    let world = &w2_on.world;
    let (sensor, comm, actuation) =
        (world.sensor.as_ref().expect("on"), world.comm.as_ref().expect("on"), world.actuation.as_ref().expect("on"));
    let seed = w2_on.seed;
    let positions = vec![[1.0, 2.0]; n];
    let lossless = scenario(&w2_on.source.text().replace("drop_probability = 0.1", "drop_probability = 0.0"));
    let in_range: Vec<Vec<usize>> = {
        let (mut sim, mut metrics) = (Simulation::new(&lossless), Accumulator::new(&lossless));
        (0..20)
            .map(|_| {
                sim.step(&mut metrics).expect("steps");
                let chunks = &sim.state().neighbors().expect("a message model keeps the lists").chunks;
                chunks.iter().flat_map(|c| c.offsets.windows(2).map(|w| (w[1] - w[0]) as usize)).collect()
            })
            .collect()
    };
    let messages: usize = in_range.iter().flatten().sum();
    eprintln!("messages within range: {:.2} a robot-step", messages as f64 / (20 * n) as f64);
    g.bench_function("w2_10000_draws_alone", |b| {
        let (mut noises, mut broadcast, mut draws) = (vec![0.0; n], vec![[0.0; 2]; n], vec![(0.0, 1.0); n]);
        let mut heard: Vec<u32> = Vec::with_capacity(16);
        b.iter(|| {
            let mut kept = 0;
            for (k, in_range) in in_range.iter().enumerate() {
                for start in (0..n).step_by(LANES) {
                    let keys = lane_keys(LANES.min(n - start), |l| (start + l) as u32);
                    let chances = uniform_lanes(seed, purpose::FAILURE, k, keys, [0; LANES]);
                    kept += usize::from(chances[0][0] < 0.5);
                }
                sensor.noises(|r| r, k, seed, &mut noises);
                comm.broadcast_positions(&positions, |r| r, k, seed, &mut broadcast);
                for (to, &count) in in_range.iter().enumerate() {
                    heard.clear();
                    heard.extend((1..=count).map(|j| ((to + j) % n) as u32));
                    kept += comm.keep_heard(to, &mut heard, |j| j, k, seed);
                }
                actuation.draws_into(|r| r, k, seed, &mut draws);
            }
            black_box((&noises, &broadcast, &draws));
            kept
        });
    });
    g.finish();
}

/// The run against its steps (issue 22): a whole `sans run FILE --record none --threads 1`
/// (the process: the scenario and field read, the set-up, every step, `metrics.json`)
/// beside the same scenario's steps alone (its set-up outside the timing), for W2 at 10^4
/// robots (20 steps) and 10^6 (2 steps), the shipped `benches/scenarios/w2_*.toml`.
fn run_vs_steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("run_vs_steps");
    g.sample_size(10);
    let out = std::env::temp_dir().join(format!("sans-bench-run-{}", std::process::id()));
    let p = pool(1);
    for n in [10_000_usize, 1_000_000] {
        let file = format!("{}/benches/scenarios/w2_{n}.toml", env!("CARGO_MANIFEST_DIR"));
        let s = Scenario::load(file.as_ref()).expect("the shipped bench scenario");
        g.throughput(Throughput::Elements((n * s.steps()) as u64));
        g.bench_with_input(BenchmarkId::new("steps_alone", n), &n, |b, _| {
            b.iter_batched(
                || (Simulation::new(&s), Accumulator::new(&s)),
                |(mut sim, mut acc)| {
                    p.install(|| sim.run(&mut acc).expect("runs"));
                    (sim, acc)
                },
                BatchSize::PerIteration,
            );
        });
        g.bench_with_input(BenchmarkId::new("sans_run", n), &n, |b, _| {
            b.iter(|| {
                let status = std::process::Command::new(env!("CARGO_BIN_EXE_sans"))
                    .args(["run", &file, "--record", "none", "--threads", "1", "--force", "--out"])
                    .arg(&out)
                    .stdout(std::process::Stdio::null())
                    .status()
                    .expect("sans runs");
                assert!(status.success());
            });
        });
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&out);
}

criterion_group!(benches, w1, w2_scaling, w2_one_step, w3_flocking, neighbour_loop, real_world, run_vs_steps);
criterion_main!(benches);
