//! What recording costs: the thesis-size run (`max_complex.toml`: complex field, N = 5,
//! omnibot, 30 s at dt 0.01) with recording off, at every=10 and at every=1.
//!
//! `cargo bench --bench recording`; figures in BENCHMARKS.md.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sans::Scenario;
use sans::run::{Record, RunOptions, metrics_only, run};

fn recording(c: &mut Criterion) {
    let scenario = Scenario::load("scenarios/max_complex.toml".as_ref()).expect("the shipped scenario loads");
    let dir = std::env::temp_dir().join(format!("sans-bench-recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let mut group = c.benchmark_group("thesis_run_recording");
    group.sample_size(20);
    group.bench_function("off", |b| b.iter(|| black_box(metrics_only(&scenario).expect("the run finishes"))));
    group.bench_function("every_10", |b| {
        b.iter(|| {
            black_box(run(&scenario, RunOptions::new().out(&dir).record(Record::Every(10))).expect("the run finishes"))
        });
    });
    group.bench_function("every_1", |b| {
        b.iter(|| {
            black_box(run(&scenario, RunOptions::new().out(&dir).record(Record::Every(1))).expect("the run finishes"))
        });
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, recording);
criterion_main!(benches);
