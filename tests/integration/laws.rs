//! The laws of spec/model.md pinned by hand-computed cases.

use crate::common;

use sans::behavior::{Avoid, Contour, Decide, FindMax, FindMin, Neighbors, SwarmView, Turn, Weighting};

/// A view with every pair in range (the view computes distances and unit vectors).
fn view<'a>(
    positions: &'a [[f64; 2]],
    readings: &'a [f64],
    neighbors: &'a mut Neighbors,
    avoid_range_m: f64,
) -> SwarmView<'a> {
    let n = positions.len();
    for chunk in &mut neighbors.chunks {
        chunk.items.clear();
        for local in 0..chunk.offsets.len() - 1 {
            chunk.offsets[local] = chunk.items.len() as u32;
            let i = chunk.start + local;
            chunk.items.extend((0..n).filter(|&j| j != i).map(|j| j as u32));
        }
        let last = chunk.offsets.len() - 1;
        chunk.offsets[last] = chunk.items.len() as u32;
    }
    SwarmView { avoid_range_m, comm_range_m: 1e9, ..SwarmView::new(positions, readings, neighbors) }
}

fn close(a: [f64; 2], b: [f64; 2]) -> bool {
    (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12
}

/// Thesis Fig. 33: robots reading 1 (bottom left), 2 (bottom right), 3 (top centre).
#[test]
fn three_robots_reading_one_two_three() {
    let h = 3f64.sqrt();
    let positions = [[0.0, 0.0], [2.0, 0.0], [1.0, h]];
    let readings = [1.0, 2.0, 3.0];
    let mut n = Neighbors::new(3);
    let v = view(&positions, &readings, &mut n, 0.1);
    // Robot 1: (2-1) * (1, 0) + (3-1) * (1/2, sqrt3/2) = (2, sqrt3).
    assert!(close(FindMax.vector(0, &v), [2.0, h]), "{:?}", FindMax.vector(0, &v));
    // Robot 2: (1-2) * (-1, 0) + (3-2) * (-1/2, sqrt3/2) = (1/2, sqrt3/2).
    assert!(close(FindMax.vector(1, &v), [0.5, h / 2.0]));
    // Robot 3: (1-3) * (-1/2, -sqrt3/2) + (2-3) * (1/2, -sqrt3/2) = (1/2, 3 sqrt3/2).
    assert!(close(FindMax.vector(2, &v), [0.5, 1.5 * h]));
    // Every robot ascends: its vector has a positive component up the true gradient,
    // which here points along (1, sqrt3) (readings rise toward robot 3 and robot 2).
    for i in 0..3 {
        let f = FindMax.vector(i, &v);
        assert!(f[1] > 0.0);
        assert!(close(FindMin.vector(i, &v), [-f[0], -f[1]]));
    }
}

/// Thesis Eq. 3 at half the avoid range: (`R_a` / d)^4 = 2^4 = 16, away from the other.
#[test]
fn avoid_pair_at_half_range_has_magnitude_sixteen() {
    let positions = [[0.0, 0.0], [5.0, 0.0]];
    let readings = [0.0, 0.0];
    let mut n = Neighbors::new(2);
    let v = view(&positions, &readings, &mut n, 10.0);
    assert_eq!(Avoid.vector(0, &v), [-16.0, 0.0]);
    assert_eq!(Avoid.vector(1, &v), [16.0, 0.0]);
    // Beyond the range: nothing.
    let far = [[0.0, 0.0], [10.5, 0.0]];
    let mut n = Neighbors::new(2);
    let v = view(&far, &readings, &mut n, 10.0);
    assert_eq!(Avoid.vector(0, &v), [0.0, 0.0]);
}

/// On the contour, `left` turns the ascent by +pi/2: higher values on the robot's right.
#[test]
fn contour_left_keeps_higher_values_on_the_right() {
    // Readings rise with y: the swarm's gradient estimate points up (+y).
    let positions = [[0.0, 0.0], [-1.0, 1.0], [1.0, 1.0]];
    let readings = [10.0, 11.0, 11.0];
    let mut n = Neighbors::new(3);
    let v = view(&positions, &readings, &mut n, 0.1);
    let c = Contour { value: 10.0, buffer: 0.5, turn: Turn::Left, seek: None };
    let g = FindMax.vector(0, &v);
    assert!(g[1] > 0.0 && g[0].abs() < 1e-12);
    let along = c.vector(0, &v);
    // Heading -x with +y (higher) values: the right-hand side of a robot facing -x is +y.
    assert!(along[0] < 0.0 && along[1].abs() < 1e-12, "{along:?}");
    let right_of_heading = [along[1], -along[0]];
    assert!(right_of_heading[1] > 0.0);
    let c_right = Contour { turn: Turn::Right, ..c };
    assert!(close(c_right.vector(0, &v), [-along[0], -along[1]]));
    // Above the buffer it descends, below it ascends, each with the seek weighting.
    let above = Contour { value: 5.0, seek: Some(Weighting { gain: 8.0, normalize: true }), ..c };
    let w = above.weighted(0, &v, Weighting::default());
    assert!(close(w, [0.0, -8.0]), "{w:?}");
    let below = Contour { value: 20.0, ..above };
    assert!(close(below.weighted(0, &v, Weighting::default()), [0.0, 8.0]));
}

/// The omnibot with a vanishing wheel lag follows the point model.
#[test]
fn omnibot_with_tiny_tau_follows_the_point_model() {
    let text = |robot: &str| {
        format!(
            r#"
            duration_s = 3.0
            [field]
            path = "../fields/single_source.toml"
            [swarm]
            count = 4
            speed_mps = 10.0
            avoid_range_m = 5.0
            [robot]
            {robot}
            [[behavior]]
            kind = "find_max"
            [[behavior]]
            kind = "attract"
            normalize = true
            "#
        )
    };
    let point = common::scenario(&text("model = \"point\""));
    let bot = common::scenario(&text("model = \"omnibot\"\nwheel_tau_s = 1e-9"));
    let a = common::trace(&point, sans::engine::NeighborSearch::Auto);
    let b = common::trace(&bot, sans::engine::NeighborSearch::Auto);
    for (pa, pb) in a.positions.iter().zip(&b.positions) {
        for (x, y) in pa.iter().zip(pb) {
            assert!((x[0] - y[0]).abs() < 1e-6 && (x[1] - y[1]).abs() < 1e-6, "{x:?} vs {y:?}");
        }
    }
}

/// `J * J^-1 = I` for the default omnibot and a skewed one.
#[test]
fn jacobian_inverts_the_inverse_jacobian() {
    for (r, l) in [(0.03, 0.1), (0.05, 0.37)] {
        let bot = sans::robot::Omnibot::new(r, l, 1.0, None, false).unwrap();
        let p = bot.jacobian() * bot.inverse_jacobian();
        assert!((p - nalgebra_identity()).norm() < 1e-12, "{p}");
    }
}

fn nalgebra_identity() -> sans::robot::Matrix3<f64> {
    sans::robot::Matrix3::identity()
}

/// The complex field against the formulas of spec/files.md, at hand-picked points and on a grid.
#[test]
fn complex_field_matches_the_formulas() {
    let field = sans::Field::load("fields/complex.toml".as_ref()).unwrap();
    let f = |x: f64, y: f64| {
        let m = |h: f64, cx: f64, cy: f64| h / (1e-4 * ((x - cx).powi(2) + (y - cy).powi(2)) + 1.0);
        let r1 =
            40.0 / (((0.005 * (y + 75.0)).powi(4) + 1.0) * (4e-5 * (-3.0 * (x - 150.0) + (y + 75.0)).powi(2) + 1.0));
        let d1 = ((x + 50.0).powi(2) + (y + 75.0).powi(2)).sqrt();
        let d2 = ((x + 200.0).powi(2) + (y - 250.0).powi(2)).sqrt();
        let r2 = 25.0 / (((0.007 * d1).powi(4) + 1.0) * (0.001 * (d2 - 200.0).powi(2) + 1.0));
        let dl = (300.0 * x - 175.0 * y + 3750.0).abs() / (175.0f64.powi(2) + 300.0f64.powi(2)).sqrt();
        let t = -15.0 / (((0.01 * x).powi(4) + 1.0) * ((0.03 * dl).powi(2) + 1.0));
        m(50.0, 215.0, 150.0) + m(20.0, 0.0, 150.0) + m(-25.0, -100.0, -150.0) + r1 + r2 + t
    };
    // At the origin, by hand: M1 = 50/(1e-4 * 68725 + 1) = 50/7.8725, M2 = 20/3.25,
    // M3 = -25/4.25, R1 = 40/((0.375^4 + 1)(4e-5 * 525^2 + 1)), ...
    let by_hand_origin = 50.0 / 7.8725 + 20.0 / 3.25 - 25.0 / 4.25
        + 40.0 / ((0.375f64.powi(4) + 1.0) * (4e-5 * 525.0f64.powi(2) + 1.0))
        + 25.0
            / (((0.007 * 90.138_781_886_599_73_f64).powi(4) + 1.0)
                * (0.001 * (320.156_211_871_642_4_f64 - 200.0).powi(2) + 1.0))
        - 15.0 / ((0.0 + 1.0) * ((0.03 * 3750.0 / 347.311_099_736_245_1_f64).powi(2) + 1.0));
    assert!((field.value([0.0, 0.0]) - by_hand_origin).abs() < 1e-9, "{} vs {by_hand_origin}", field.value([0.0, 0.0]));
    for (x, y) in [(215.0, 150.0), (-100.0, -150.0), (150.0, -75.0), (-12.5, 0.0), (0.0, 150.0), (-200.0, 50.0)] {
        let want = f(x, y);
        assert!(
            (field.value([x, y]) - want).abs() <= 1e-12 * want.abs().max(1.0),
            "at ({x}, {y}): {} vs {want}",
            field.value([x, y])
        );
    }
    for j in 0..41 {
        for i in 0..41 {
            let (x, y) = (-300.0 + 15.0 * f64::from(i), -300.0 + 15.0 * f64::from(j));
            let want = f(x, y);
            assert!((field.value([x, y]) - want).abs() <= 1e-12 * want.abs().max(1.0), "at ({x}, {y})");
            // The analytic gradient against central differences of the formulas.
            let h = 1e-5;
            let g = field.gradient([x, y]);
            let gx = (f(x + h, y) - f(x - h, y)) / (2.0 * h);
            let gy = (f(x, y + h) - f(x, y - h)) / (2.0 * h);
            assert!((g[0] - gx).abs() < 1e-6 && (g[1] - gy).abs() < 1e-6, "gradient at ({x}, {y})");
        }
    }
}

/// The extrema search finds the mounds' peaks where the formula puts them, to 1e-9 m.
#[test]
fn extrema_are_found_to_a_nanometre() {
    let source = sans::Field::load("fields/single_source.toml".as_ref()).unwrap();
    let max = source.global_max();
    assert!((max.at[0] - 215.0).abs() < 1e-9 && (max.at[1] - 150.0).abs() < 1e-9, "{max:?}");
    assert_eq!(max.value, 50.0);
    let sink = sans::Field::load("fields/single_sink.toml".as_ref()).unwrap();
    let min = sink.global_min();
    assert!((min.at[0] + 100.0).abs() < 1e-9 && (min.at[1] + 150.0).abs() < 1e-9, "{min:?}");
    let complex = sans::Field::load("fields/complex.toml".as_ref()).unwrap();
    let max = complex.global_max();
    // At the maximum the gradient vanishes, and every nearby point is lower.
    let g = complex.gradient(max.at);
    assert!(g[0].abs() < 1e-9 && g[1].abs() < 1e-9, "{g:?}");
    for (dx, dy) in [(1e-3, 0.0), (-1e-3, 0.0), (0.0, 1e-3), (0.0, -1e-3)] {
        assert!(complex.value([max.at[0] + dx, max.at[1] + dy]) < max.value);
    }
    assert!(
        (max.value - 69.2132).abs() < 1e-4 && (max.at[0] - 215.716).abs() < 1e-3 && (max.at[1] - 128.104).abs() < 1e-3
    );
}
