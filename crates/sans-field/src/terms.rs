//! The analytic terms a field is summed from, each with its exact gradient.

use crate::expr::Expr;

/// One additive term of an analytic field (`[[term]]` in a field file).
#[derive(Debug, Clone)]
pub enum Term {
    /// `amplitude * exp(-((x-cx)^2/(2 sx^2) + (y-cy)^2/(2 sy^2)))`.
    Gaussian {
        /// Peak value.
        amplitude: f64,
        /// Peak location.
        center: [f64; 2],
        /// Standard deviations along x and y, metres.
        sigma_m: [f64; 2],
    },
    /// `amplitude / (rolloff * |p - c|^2 + 1)`: the mounds `M1..M3` of the thesis's field.
    Mound {
        /// Peak value (negative for a pit).
        amplitude: f64,
        /// How fast the mound falls off, per square metre.
        rolloff: f64,
        /// Peak location.
        center: [f64; 2],
    },
    /// `a * |p - c|^2`: the testbed's sink (thesis 4.3).
    Paraboloid {
        /// Curvature.
        a: f64,
        /// Vertex.
        center: [f64; 2],
    },
    /// `gx * (x - ox) + gy * (y - oy)`: `gx * x + gy * y` at rest.
    Plane {
        /// The constant gradient.
        gradient: [f64; 2],
        /// The origin `(ox, oy)`, `[0, 0]` in a file: where a moving plane's motion
        /// takes it.
        origin: [f64; 2],
    },
    /// A crest or trench along a line or circle (the thesis's `R1`, `R2`, `T`).
    Ridge(Ridge),
    /// Any formula in `x` and `y`.
    Expr(Box<Expr>),
}

/// `amplitude / (((e * u)^4 + 1) * ((w * d)^2 + 1))`, `d` the distance to the crest and
/// `u` the envelope coordinate.
#[derive(Debug, Clone)]
pub struct Ridge {
    /// Crest height (negative: a trench).
    pub amplitude: f64,
    /// Where the crest runs.
    pub crest: Crest,
    /// `w`: the profile halves at `d = 1 / w`.
    pub width_rolloff: f64,
    /// How the ridge fades along its length.
    pub envelope: Envelope,
}

/// The line or circle a ridge runs along.
#[derive(Debug, Clone)]
pub enum Crest {
    /// A straight crest through `point` with unit `normal`.
    Line {
        /// A point on the crest.
        point: [f64; 2],
        /// The crest's unit normal (normalised when loaded).
        normal: [f64; 2],
    },
    /// A circular crest.
    Circle {
        /// Centre of the circle.
        center: [f64; 2],
        /// Radius, metres.
        radius_m: f64,
    },
}

/// The coordinate `u` a ridge's quartic envelope fades along.
#[derive(Debug, Clone)]
pub enum Envelope {
    /// `u = x - center`.
    X {
        /// Where the envelope peaks.
        center: f64,
        /// `e`.
        rolloff: f64,
    },
    /// `u = y - center`.
    Y {
        /// Where the envelope peaks.
        center: f64,
        /// `e`.
        rolloff: f64,
    },
    /// `u = |p - center|`.
    Radial {
        /// Where the envelope peaks.
        center: [f64; 2],
        /// `e`.
        rolloff: f64,
    },
}

/// How a term changes in time (docs/fields-in-time.md): where its reference point is at
/// time `t` (a gaussian's, mound's or paraboloid's centre, a ridge's crest point or
/// circle centre, a plane's or an `expr`'s origin), and what its strength is multiplied
/// by. Nothing else of the term changes (files.md): a ridge's envelope stays where the
/// file puts it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Change {
    /// Where the reference point goes.
    pub motion: Motion,
    /// How the strength changes.
    pub strength: Strength,
}

/// A term's reference point in time.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum Motion {
    /// It stays where the file puts it.
    #[default]
    Still,
    /// `velocity_mps = [vx, vy]`: at `c + t v`.
    Velocity([f64; 2]),
    /// `path = [[t, x, y], ...]`: at the path's point for `t`, linear between its points
    /// (times strictly increasing), held before the first and after the last.
    Path(Vec<[f64; 3]>),
}

/// A term's strength (its amplitude; a paraboloid's `a`, a plane's gradient, an `expr`'s
/// value) in time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub enum Strength {
    /// Unchanged.
    #[default]
    Steady,
    /// `growth_per_s = r`: times `exp(r t)` (a negative rate fades).
    Growth(f64),
    /// `half_life_s = h`: times `2^(-t / h)`.
    HalfLife(f64),
}

impl Change {
    /// Whether the term is the same at every time.
    #[must_use]
    pub fn is_steady(&self) -> bool {
        self.motion == Motion::Still && self.strength == Strength::Steady
    }

    /// Where a reference point at `c` (as the file puts it) is at time `t`.
    #[must_use]
    pub fn point_at(&self, c: [f64; 2], t: f64) -> [f64; 2] {
        match &self.motion {
            Motion::Still => c,
            Motion::Velocity(v) => [c[0] + t * v[0], c[1] + t * v[1]],
            Motion::Path(path) => {
                let (first, last) = (path[0], path[path.len() - 1]);
                if t <= first[0] {
                    return [first[1], first[2]];
                }
                if t >= last[0] {
                    return [last[1], last[2]];
                }
                let k = path.partition_point(|q| q[0] <= t);
                let (a, b) = (path[k - 1], path[k]);
                let s = (t - a[0]) / (b[0] - a[0]);
                [a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2])]
            }
        }
    }

    /// What the strength is multiplied by at time `t`.
    #[must_use]
    pub fn factor_at(&self, t: f64) -> f64 {
        match self.strength {
            Strength::Steady => 1.0,
            Strength::Growth(r) => libm::exp(r * t),
            Strength::HalfLife(h) => libm::exp2(-t / h),
        }
    }
}

/// Distance and its gradient; the gradient at the singular point (a circle's centre)
/// is taken as zero.
fn radial(p: [f64; 2], c: [f64; 2]) -> (f64, [f64; 2]) {
    let dx = p[0] - c[0];
    let dy = p[1] - c[1];
    let r = (dx * dx + dy * dy).sqrt();
    if r > 0.0 { (r, [dx / r, dy / r]) } else { (0.0, [0.0, 0.0]) }
}

impl Envelope {
    fn eval(&self, p: [f64; 2]) -> (f64, f64, [f64; 2]) {
        match *self {
            Envelope::X { center, rolloff } => (rolloff, p[0] - center, [1.0, 0.0]),
            Envelope::Y { center, rolloff } => (rolloff, p[1] - center, [0.0, 1.0]),
            Envelope::Radial { center, rolloff } => {
                let (u, g) = radial(p, center);
                (rolloff, u, g)
            }
        }
    }
}

impl Crest {
    /// Signed distance to the crest and its gradient.
    fn distance(&self, p: [f64; 2]) -> (f64, [f64; 2]) {
        match *self {
            Crest::Line { point, normal } => {
                let d = (p[0] - point[0]) * normal[0] + (p[1] - point[1]) * normal[1];
                (d, normal)
            }
            Crest::Circle { center, radius_m } => {
                let (r, g) = radial(p, center);
                (r - radius_m, g)
            }
        }
    }
}

impl Ridge {
    fn value_and_gradient(&self, p: [f64; 2]) -> (f64, [f64; 2]) {
        let (e, u, du) = self.envelope.eval(p);
        let (d, dd) = self.crest.distance(p);
        let eu = e * u;
        let eu2 = eu * eu;
        let env = eu2 * eu2 + 1.0;
        let wd = self.width_rolloff * d;
        let prof = wd * wd + 1.0;
        let value = self.amplitude / (env * prof);
        // d/dp [A / (E W)] = -A (W dE + E dW) / (E W)^2
        let de = 4.0 * eu2 * eu * e;
        let dw = 2.0 * wd * self.width_rolloff;
        let k = -self.amplitude / ((env * prof) * (env * prof));
        let g = [k * (prof * de * du[0] + env * dw * dd[0]), k * (prof * de * du[1] + env * dw * dd[1])];
        (value, g)
    }
}

impl Term {
    /// The term as it is at time `t` under `change`: its reference point moved (a
    /// ridge's envelope stays) and its strength scaled; `self` itself at rest.
    #[must_use]
    pub fn at(&self, change: &Change, t: f64) -> Term {
        let k = change.factor_at(t);
        let moved = |c: [f64; 2]| change.point_at(c, t);
        match self {
            Term::Gaussian { amplitude, center, sigma_m } => {
                Term::Gaussian { amplitude: k * amplitude, center: moved(*center), sigma_m: *sigma_m }
            }
            Term::Mound { amplitude, rolloff, center } => {
                Term::Mound { amplitude: k * amplitude, rolloff: *rolloff, center: moved(*center) }
            }
            Term::Paraboloid { a, center } => Term::Paraboloid { a: k * a, center: moved(*center) },
            Term::Plane { gradient, origin } => {
                Term::Plane { gradient: [k * gradient[0], k * gradient[1]], origin: moved(*origin) }
            }
            Term::Ridge(r) => {
                // The crest's point (or its circle's centre) moves; the envelope stays.
                let crest = match r.crest {
                    Crest::Line { point, normal } => Crest::Line { point: moved(point), normal },
                    Crest::Circle { center, radius_m } => Crest::Circle { center: moved(center), radius_m },
                };
                let (width_rolloff, envelope) = (r.width_rolloff, r.envelope.clone());
                Term::Ridge(Ridge { amplitude: k * r.amplitude, crest, width_rolloff, envelope })
            }
            Term::Expr(e) => Term::Expr(Box::new(e.at(t, moved([0.0, 0.0]), k))),
        }
    }

    /// The term's value at `p`.
    #[must_use]
    pub fn value(&self, p: [f64; 2]) -> f64 {
        match self {
            Term::Gaussian { amplitude, center, sigma_m } => {
                amplitude * libm::exp(gaussian(*center, *sigma_m, p).of_value)
            }
            Term::Mound { amplitude, rolloff, center } => amplitude / mound(*rolloff, *center, p).1,
            Term::Paraboloid { a, center } => {
                let dx = p[0] - center[0];
                let dy = p[1] - center[1];
                a * (dx * dx + dy * dy)
            }
            // `p - 0` is `p` bit for bit: a plane at rest is `gx * x + gy * y`.
            Term::Plane { gradient, origin } => gradient[0] * (p[0] - origin[0]) + gradient[1] * (p[1] - origin[1]),
            Term::Ridge(r) => r.value_and_gradient(p).0,
            Term::Expr(e) => e.value(p),
        }
    }

    /// `(value, gradient)` at `p`, each bit for bit what [`Term::value`] and
    /// [`Term::gradient`] give (a ridge computes both at once).
    #[must_use]
    pub fn value_and_gradient(&self, p: [f64; 2]) -> (f64, [f64; 2]) {
        match self {
            Term::Ridge(r) => r.value_and_gradient(p),
            // The shared parts once (the same operations as `value` and `gradient`).
            Term::Gaussian { amplitude, center, sigma_m } => {
                let g = gaussian(*center, *sigma_m, p);
                // One `exp` where the two exponents have the same bits.
                let e = libm::exp(g.of_value);
                let same = g.of_gradient.to_bits() == g.of_value.to_bits();
                (amplitude * e, g.gradient(*amplitude, if same { e } else { libm::exp(g.of_gradient) }))
            }
            Term::Mound { amplitude, rolloff, center } => {
                let (d, q) = mound(*rolloff, *center, p);
                (amplitude / q, mound_gradient(*amplitude, *rolloff, d, q))
            }
            other => (other.value(p), other.gradient(p)),
        }
    }

    /// The term's gradient at `p` (analytic, except `expr`: central differences).
    #[must_use]
    pub fn gradient(&self, p: [f64; 2]) -> [f64; 2] {
        match self {
            Term::Gaussian { amplitude, center, sigma_m } => {
                let g = gaussian(*center, *sigma_m, p);
                g.gradient(*amplitude, libm::exp(g.of_gradient))
            }
            Term::Mound { amplitude, rolloff, center } => {
                let (d, q) = mound(*rolloff, *center, p);
                mound_gradient(*amplitude, *rolloff, d, q)
            }
            Term::Paraboloid { a, center } => [2.0 * a * (p[0] - center[0]), 2.0 * a * (p[1] - center[1])],
            Term::Plane { gradient, .. } => *gradient,
            Term::Ridge(r) => r.value_and_gradient(p).1,
            Term::Expr(e) => e.gradient(p),
        }
    }
}

/// A gaussian's parts at `p`: the offset `d = p - c`, the squared sigmas, and the
/// exponents of its value and of its gradient. `2 s^2` is written `(2 s) s` in one and
/// `2 (s s)` in the other: they round alike but where `2 s^2` is subnormal.
struct GaussianParts {
    d: [f64; 2],
    s2: [f64; 2],
    of_value: f64,
    of_gradient: f64,
}

#[inline]
fn gaussian(center: [f64; 2], sigma_m: [f64; 2], p: [f64; 2]) -> GaussianParts {
    let d = [p[0] - center[0], p[1] - center[1]];
    let s2 = [sigma_m[0] * sigma_m[0], sigma_m[1] * sigma_m[1]];
    let of_value = -(d[0] * d[0] / (2.0 * sigma_m[0] * sigma_m[0]) + d[1] * d[1] / (2.0 * sigma_m[1] * sigma_m[1]));
    let of_gradient = -(d[0] * d[0] / (2.0 * s2[0]) + d[1] * d[1] / (2.0 * s2[1]));
    GaussianParts { d, s2, of_value, of_gradient }
}

impl GaussianParts {
    /// The gradient, `e` being `exp` of the gradient's exponent.
    #[inline]
    fn gradient(&self, amplitude: f64, e: f64) -> [f64; 2] {
        let k = amplitude * e;
        [-k * self.d[0] / self.s2[0], -k * self.d[1] / self.s2[1]]
    }
}

/// A mound's gradient from its offset `d` and its `q = rolloff |d|^2 + 1`.
#[inline]
fn mound_gradient(amplitude: f64, rolloff: f64, d: [f64; 2], q: f64) -> [f64; 2] {
    let k = -amplitude * rolloff * 2.0 / (q * q);
    [k * d[0], k * d[1]]
}

/// A mound's offset `p - c` and its `rolloff |p - c|^2 + 1`.
#[inline]
fn mound(rolloff: f64, center: [f64; 2], p: [f64; 2]) -> ([f64; 2], f64) {
    let d = [p[0] - center[0], p[1] - center[1]];
    (d, rolloff * (d[0] * d[0] + d[1] * d[1]) + 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn numeric(t: &Term, p: [f64; 2]) -> [f64; 2] {
        let h = 1e-5;
        [
            (t.value([p[0] + h, p[1]]) - t.value([p[0] - h, p[1]])) / (2.0 * h),
            (t.value([p[0], p[1] + h]) - t.value([p[0], p[1] - h])) / (2.0 * h),
        ]
    }

    #[test]
    fn one_pass_is_value_and_gradient_bit_for_bit() {
        // Gaussians of every scale (their squares near the overflow and underflow too)
        // and every other term; the one below whose `2 s^2` rounds apart from `(2 s) s`
        // takes the second `exp`.
        let mut terms = vec![
            Term::Mound { amplitude: -25.0, rolloff: 1e-4, center: [-100.0, -150.0] },
            Term::Paraboloid { a: 0.3, center: [1.0, 1.0] },
            Term::Plane { gradient: [0.5, -0.25], origin: [3.0, -1.0] },
        ];
        for s in [0.7, 15.0, 3e-160, 1.2e154, 1e-162, 2e-155] {
            terms.push(Term::Gaussian { amplitude: 3.0, center: [1.0, -2.0], sigma_m: [s, 2.0 * s] });
        }
        // `(2 s) s` is not `2 (s s)` here (subnormal squares), and the points' offsets
        // are of its order, so the two exponents are finite and apart.
        let s = 2.485_12e-162;
        assert_ne!((2.0 * s) * s, 2.0 * (s * s));
        terms.push(Term::Gaussian { amplitude: 3.0, center: [0.0, 0.0], sigma_m: [s, s] });
        let points = (0..400).map(|k| {
            let t = f64::from(k);
            [300.0 * (0.37 * t).sin() * (1e-3f64).powf((t % 7.0) - 3.0), 200.0 * (0.11 * t).cos()]
        });
        let tiny = (1..40).map(|k| [f64::from(k) * 1e-163, f64::from(k % 3) * 2e-163]);
        for p in points.chain(tiny) {
            for t in &terms {
                let (v, g) = t.value_and_gradient(p);
                let (v2, g2) = (t.value(p), t.gradient(p));
                assert_eq!(v.to_bits(), v2.to_bits(), "{t:?} at {p:?}");
                assert_eq!(g.map(f64::to_bits), g2.map(f64::to_bits), "{t:?} at {p:?}");
            }
        }
    }

    #[test]
    fn analytic_gradients_match_differences() {
        let terms = [
            Term::Gaussian { amplitude: 3.0, center: [1.0, -2.0], sigma_m: [2.0, 3.0] },
            Term::Mound { amplitude: 50.0, rolloff: 1e-2, center: [2.0, 1.0] },
            Term::Paraboloid { a: 0.3, center: [1.0, 1.0] },
            Term::Plane { gradient: [0.5, -0.25], origin: [0.0, 0.0] },
            Term::Plane { gradient: [0.5, -0.25], origin: [3.0, -1.0] },
            Term::Ridge(Ridge {
                amplitude: 40.0,
                crest: Crest::Line { point: [1.0, -1.0], normal: [-0.948_683_298_050_513_8, 0.316_227_766_016_837_94] },
                width_rolloff: 0.2,
                envelope: Envelope::Y { center: -1.0, rolloff: 0.05 },
            }),
            Term::Ridge(Ridge {
                amplitude: 25.0,
                crest: Crest::Circle { center: [-2.0, 2.5], radius_m: 2.0 },
                width_rolloff: 0.3,
                envelope: Envelope::Radial { center: [-0.5, -0.75], rolloff: 0.07 },
            }),
        ];
        for t in &terms {
            for p in [[0.3, 0.7], [-1.2, 2.2], [2.5, -0.4]] {
                let a = t.gradient(p);
                let n = numeric(t, p);
                for k in 0..2 {
                    assert!((a[k] - n[k]).abs() < 1e-6 * (1.0 + n[k].abs()), "{t:?} at {p:?}: {a:?} vs {n:?}");
                }
            }
        }
    }
}
