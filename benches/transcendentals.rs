//! The transcendental functions a step can call, from the platform's C library (the
//! standard library's `f64` methods) and from the pure-Rust `libm` crate that SANS uses
//! (model.md's "Rounding freedom": measure both, choose one).
//!
//! `cargo bench --bench transcendentals`; figures in BENCHMARKS.md.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};

/// Arguments spread over a few periods, so no branch of a function is favoured.
fn arguments() -> Vec<f64> {
    (0..4096).map(|k| f64::from(k) * 0.003_1 - 6.3).collect()
}

fn transcendentals(c: &mut Criterion) {
    let xs = arguments();
    let mut g = c.benchmark_group("transcendentals");
    g.throughput(Throughput::Elements(xs.len() as u64));
    let xs = xs.as_slice();
    let run = |f: fn(f64) -> f64| move || xs.iter().map(|&x| f(black_box(x))).sum::<f64>();
    g.bench_function("atan2_c_library", |b| b.iter(run(|x| x.atan2(1.3 - x))));
    g.bench_function("atan2_libm", |b| b.iter(run(|x| libm::atan2(x, 1.3 - x))));
    g.bench_function("sincos_c_library", |b| {
        b.iter(run(|x| {
            let (s, c) = x.sin_cos();
            s + c
        }));
    });
    g.bench_function("sincos_libm", |b| {
        b.iter(run(|x| {
            let (s, c) = libm::sincos(x);
            s + c
        }));
    });
    g.bench_function("exp_c_library", |b| b.iter(run(f64::exp)));
    g.bench_function("exp_libm", |b| b.iter(run(libm::exp)));
    g.finish();
}

criterion_group!(benches, transcendentals);
criterion_main!(benches);
