//! The plume solver against the analytic steady solution of a continuous point source in
//! a uniform current (docs/fields-in-time.md).

use sans_field::{Current, Domain, Plume, PlumeSpec};

/// The steady concentration of a source of rate `q` at the origin in a current `u`
/// along x, diffusivity `d` and decay `lambda`, at `(x, y)`:
/// `q / (2 pi d) exp(u x / (2 d)) K0(r sqrt(u^2 / (4 d^2) + lambda / d))`.
fn steady(q: f64, u: f64, d: f64, lambda: f64, x: f64, y: f64) -> f64 {
    let r = (x * x + y * y).sqrt();
    let k = (u * u / (4.0 * d * d) + lambda / d).sqrt();
    q / (2.0 * std::f64::consts::PI * d) * (u * x / (2.0 * d)).exp() * pxfm::f_k0(k * r)
}

fn worst_error(lambda: f64, cell_m: f64) -> f64 {
    let domain = Domain { xmin: 0.0, xmax: 200.0, ymin: -60.0, ymax: 60.0 };
    let (q, u, d) = (100.0, 1.0, 2.0);
    let nodes = [(200.0 / cell_m) as usize + 1, (120.0 / cell_m) as usize + 1];
    let spec = PlumeSpec {
        source: [40.0, 0.0],
        rate: q,
        current: Current::Uniform([u, 0.0]),
        diffusivity_m2ps: d,
        decay_per_s: lambda,
        nodes,
        frame_dt_s: 50.0,
        start_s: 400.0,
    };
    let plume = Plume::new(spec, domain);
    let grid = plume.frame(0);
    let mut worst: f64 = 0.0;
    for x in [50.0, 60.0, 80.0, 100.0, 120.0, 140.0, 160.0] {
        for y in [0.0, 4.0, -8.0] {
            let exact = steady(q, u, d, lambda, x - 40.0, y);
            let solved = grid.value(&domain, [x, y]);
            let err = (solved - exact).abs() / exact;
            eprintln!(
                "lambda {lambda} cell {cell_m} at ({x}, {y}): {solved:.5} against {exact:.5}: {:.2}%",
                100.0 * err
            );
            worst = worst.max(err);
        }
    }
    eprintln!("decay {lambda} /s, {cell_m} m cells: worst relative error {:.2}%", 100.0 * worst);
    worst
}

/// docs/fields-in-time.md states these: at 1 m cells (a cell Peclet number
/// `u h / D` of 0.5) the solved plume 400 s after release is within 0.5% of the steady
/// solution from 10 m to 120 m downstream of the source, at 2 m cells within 2%, with or
/// without decay; halving the cell cuts the error more than twofold.
#[test]
fn matches_the_bessel_k0_steady_solution() {
    for lambda in [0.0, 0.02] {
        let fine = worst_error(lambda, 1.0);
        let coarse = worst_error(lambda, 2.0);
        assert!(fine < 0.005, "decay {lambda}: worst relative error {fine} at 1 m cells");
        assert!(coarse < 0.02, "decay {lambda}: worst relative error {coarse} at 2 m cells");
        assert!(fine < 0.5 * coarse, "decay {lambda}: {fine} at 1 m against {coarse} at 2 m");
    }
}
