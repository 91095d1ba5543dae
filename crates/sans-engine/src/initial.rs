//! Initial conditions (thesis 2.4): circle, manual, random.

use rayon::prelude::*;
use sans_field::Domain;

use crate::rng::{STREAM_INITIAL, UnitStream};

/// Where the robots start.
#[derive(Debug, Clone, PartialEq)]
pub enum Initial {
    /// Robot `i` at angle `rotation + 2 pi i / N` on the circle; heading 0. The thesis
    /// writes `(R, x, y)`, e.g. `(5, 5, 5)`.
    Circle {
        /// `R`, metres.
        radius_m: f64,
        /// The centre.
        center: [f64; 2],
        /// Turns the whole circle, radians.
        rotation_rad: f64,
    },
    /// Exactly `N` positions, with optional headings (default 0).
    Manual {
        /// The positions.
        positions: Vec<[f64; 2]>,
        /// The headings, radians.
        headings_rad: Option<Vec<f64>>,
    },
    /// Uniform over a box (default: the field's domain), from the run's seed.
    Random {
        /// `[xmin, xmax, ymin, ymax]`.
        area: Option<[f64; 4]>,
    },
}

impl Default for Initial {
    /// The thesis's default `(5, 5, 5)`: radius 5 around (5, 5).
    fn default() -> Self {
        Initial::Circle { radius_m: 5.0, center: [5.0, 5.0], rotation_rad: 0.0 }
    }
}

/// Draws of a random start a robot may make to land outside the obstacles: its
/// stream's window holds 64 words, two per uniform, two uniforms per position.
pub const START_DRAWS: usize = 16;

impl Initial {
    /// Like [`Initial::place`], a random start redrawing each robot that lands inside an
    /// obstacle from its stream's next words (model.md): `Err(robot)` when a robot's
    /// 16 draws (its stream's window) all land inside. Circle and manual starts are placed as written.
    pub fn place_outside(
        &self,
        count: usize,
        seed: u64,
        domain: &Domain,
        obstacles: &[crate::obstacles::Obstacle],
    ) -> Result<(Vec<[f64; 2]>, Vec<f64>), usize> {
        let Initial::Random { area } = self else { return Ok(self.place(count, seed, domain)) };
        if obstacles.is_empty() {
            return Ok(self.place(count, seed, domain));
        }
        let [xmin, xmax, ymin, ymax] = area.unwrap_or([domain.xmin, domain.xmax, domain.ymin, domain.ymax]);
        let positions = (0..count)
            .map(|i| {
                let mut s = UnitStream::new(seed, STREAM_INITIAL, i);
                (0..START_DRAWS)
                    .map(|_| {
                        let ux = s.next_unit();
                        let uy = s.next_unit();
                        [xmin + (xmax - xmin) * ux, ymin + (ymax - ymin) * uy]
                    })
                    .find(|p| !obstacles.iter().any(|o| o.contains(*p)))
                    .ok_or(i)
            })
            .collect::<Result<Vec<_>, usize>>()?;
        Ok((positions, vec![0.0; count]))
    }

    /// Positions and headings of `count` robots.
    #[must_use]
    pub fn place(&self, count: usize, seed: u64, domain: &Domain) -> (Vec<[f64; 2]>, Vec<f64>) {
        match self {
            Initial::Circle { radius_m, center, rotation_rad } => {
                let positions = (0..count)
                    .map(|i| {
                        let a = rotation_rad + 2.0 * std::f64::consts::PI * i as f64 / count as f64;
                        let (sin, cos) = libm::sincos(a);
                        [center[0] + radius_m * cos, center[1] + radius_m * sin]
                    })
                    .collect();
                (positions, vec![0.0; count])
            }
            Initial::Manual { positions, headings_rad } => {
                (positions.clone(), headings_rad.clone().unwrap_or_else(|| vec![0.0; count]))
            }
            Initial::Random { area } => {
                let [xmin, xmax, ymin, ymax] = area.unwrap_or([domain.xmin, domain.xmax, domain.ymin, domain.ymax]);
                // Each robot's draws come from its own stream, so the robots are placed
                // side by side on the threads there are, in order, to the same bits.
                let positions = (0..count)
                    .into_par_iter()
                    .with_min_len(4096)
                    .map(|i| {
                        let mut s = UnitStream::new(seed, STREAM_INITIAL, i);
                        let ux = s.next_unit();
                        let uy = s.next_unit();
                        [xmin + (xmax - xmin) * ux, ymin + (ymax - ymin) * uy]
                    })
                    .collect();
                (positions, vec![0.0; count])
            }
        }
    }
}
