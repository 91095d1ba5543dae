//! krABMaga's Flockers model (github krABMaga/examples, `flockers/src/model/`), written
//! here against the `krabmaga` 0.5.3 crate, rule for rule and parameter for parameter
//! as the example has it: birds on a torus at 0.1 per square unit, each step every bird
//! reads the birds in the 3 by 3 cells (of 10 / 1.5) around its own
//! (`get_neighbors_within_relax_distance(loc, 10)`: no distance test), and moves 0.7 along
//!
//! `0.8 cohesion + 1.0 avoidance + 0.7 consistency + 1.1 randomness + 1.0 momentum`,
//!
//! with, over those birds `j` (`count` of them, `d_ij = p_i - p_j` the toroidal offset):
//! cohesion `-sum d_ij / count / 10`, avoidance `400 sum d_ij / (|d_ij|^4 + 1) / count`,
//! consistency `sum last_j / count / count` (the example divides by the count twice),
//! randomness `0.05` times a random direction (a uniform point of the square
//! `[-1, 1]^2`, normalised), momentum the bird's own last move.
//!
//! `krabmaga_flockers AGENTS STEPS` runs `STEPS` steps of `AGENTS` birds on a square of
//! side `sqrt(AGENTS / 0.1)` (100 for the example's 1,000) and prints the birds' mean
//! position, so that no step can be skipped.

use std::any::Any;
use std::fmt;
use std::hash::{Hash, Hasher};

use krabmaga::engine::agent::Agent;
use krabmaga::engine::fields::field::Field;
use krabmaga::engine::fields::field_2d::{toroidal_distance, toroidal_transform, Field2D, Location2D};
use krabmaga::engine::location::Real2D;
use krabmaga::engine::schedule::Schedule;
use krabmaga::engine::state::State;
use krabmaga::rand::Rng;

const COHESION: f32 = 0.8;
const AVOIDANCE: f32 = 1.0;
const RANDOMNESS: f32 = 1.1;
const CONSISTENCY: f32 = 0.7;
const MOMENTUM: f32 = 1.0;
const JUMP: f32 = 0.7;
const DISCRETIZATION: f32 = 10.0 / 1.5;
const TOROIDAL: bool = true;
const NEIGHBOURHOOD: f32 = 10.0;
/// Birds per square unit: 1,000 on the example's 100 by 100.
const DENSITY: f32 = 0.1;

#[derive(Clone, Copy)]
struct Bird {
    id: u32,
    loc: Real2D,
    last_d: Real2D,
}

impl Agent for Bird {
    fn step(&mut self, state: &mut dyn State) {
        let flock = state.as_any().downcast_ref::<Flock>().expect("the state is a Flock");
        let nearby = flock.field.get_neighbors_within_relax_distance(self.loc, NEIGHBOURHOOD);
        let (w, h) = flock.dim;
        let zero = Real2D { x: 0.0, y: 0.0 };
        let (mut avoid, mut cohere, mut random, mut consist) = (zero, zero, zero, zero);
        if !nearby.is_empty() {
            let (mut ax, mut ay, mut cx, mut cy, mut sx, mut sy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            let mut count = 0;
            for other in &nearby {
                if other.id == self.id {
                    continue;
                }
                let dx = toroidal_distance(self.loc.x, other.loc.x, w);
                let dy = toroidal_distance(self.loc.y, other.loc.y, h);
                count += 1;
                let square = dx * dx + dy * dy;
                ax += dx / (square * square + 1.0);
                ay += dy / (square * square + 1.0);
                cx += dx;
                cy += dy;
                sx += other.last_d.x;
                sy += other.last_d.y;
            }
            if count > 0 {
                let n = count as f32;
                (ax, ay, cx, cy, sx, sy) = (ax / n, ay / n, cx / n, cy / n, sx / n, sy / n);
                consist = Real2D { x: sx / n, y: sy / n };
            } else {
                consist = Real2D { x: sx, y: sy };
            }
            avoid = Real2D { x: 400.0 * ax, y: 400.0 * ay };
            cohere = Real2D { x: -cx / 10.0, y: -cy / 10.0 };
            let mut rng = krabmaga::rand::rng();
            let rx = rng.random::<f32>() * 2.0 - 1.0;
            let ry = rng.random::<f32>() * 2.0 - 1.0;
            let norm = (rx * rx + ry * ry).sqrt();
            random = Real2D { x: 0.05 * rx / norm, y: 0.05 * ry / norm };
        }
        let mom = self.last_d;
        let mut dx = COHESION * cohere.x
            + AVOIDANCE * avoid.x
            + CONSISTENCY * consist.x
            + RANDOMNESS * random.x
            + MOMENTUM * mom.x;
        let mut dy = COHESION * cohere.y
            + AVOIDANCE * avoid.y
            + CONSISTENCY * consist.y
            + RANDOMNESS * random.y
            + MOMENTUM * mom.y;
        let dis = (dx * dx + dy * dy).sqrt();
        if dis > 0.0 {
            dx = dx / dis * JUMP;
            dy = dy / dis * JUMP;
        }
        self.last_d = Real2D { x: dx, y: dy };
        self.loc = Real2D { x: toroidal_transform(self.loc.x + dx, w), y: toroidal_transform(self.loc.y + dy, h) };
        drop(nearby);
        flock.field.set_object_location(*self, self.loc);
    }
}

impl Hash for Bird {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.id.hash(state);
    }
}

impl Eq for Bird {}

impl PartialEq for Bird {
    fn eq(&self, other: &Bird) -> bool {
        self.id == other.id
    }
}

impl Location2D<Real2D> for Bird {
    fn get_location(self) -> Real2D {
        self.loc
    }

    fn set_location(&mut self, loc: Real2D) {
        self.loc = loc;
    }
}

impl fmt::Display for Bird {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} loc {}", self.id, self.loc)
    }
}

struct Flock {
    field: Field2D<Bird>,
    birds: u32,
    dim: (f32, f32),
}

impl Flock {
    fn new(dim: (f32, f32), birds: u32) -> Self {
        Flock { field: Field2D::new(dim.0, dim.1, DISCRETIZATION, TOROIDAL), birds, dim }
    }
}

impl State for Flock {
    fn init(&mut self, schedule: &mut Schedule) {
        let mut rng = krabmaga::rand::rng();
        for id in 0..self.birds {
            let loc = Real2D { x: self.dim.0 * rng.random::<f32>(), y: self.dim.1 * rng.random::<f32>() };
            let bird = Bird { id, loc, last_d: Real2D { x: 0.0, y: 0.0 } };
            self.field.set_object_location(bird, loc);
            schedule.schedule_repeating(Box::new(bird), 0.0, 0);
        }
    }

    fn update(&mut self, _step: u64) {
        self.field.lazy_update();
    }

    fn reset(&mut self) {
        self.field = Field2D::new(self.dim.0, self.dim.1, DISCRETIZATION, TOROIDAL);
    }

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }

    fn as_state_mut(&mut self) -> &mut dyn State {
        self
    }

    fn as_state(&self) -> &dyn State {
        self
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: krabmaga_flockers AGENTS STEPS";
    let agents: u32 = args.get(1).and_then(|a| a.parse().ok()).expect(usage);
    let steps: u64 = args.get(2).and_then(|a| a.parse().ok()).expect(usage);
    let side = (agents as f32 / DENSITY).sqrt();
    let mut flock = Flock::new((side, side), agents);
    let mut schedule = Schedule::new();
    flock.init(&mut schedule);
    for _ in 0..steps {
        schedule.step(&mut flock);
    }
    // The birds' mean position: every step's result is used.
    let sum = std::cell::Cell::new((0.0f64, 0.0f64));
    flock.field.iter_objects(|_, b| {
        let (x, y) = sum.get();
        sum.set((x + f64::from(b.loc.x), y + f64::from(b.loc.y)));
    });
    let (x, y) = sum.get();
    println!("{agents} birds, {steps} steps, side {side}: mean position ({}, {})", x / f64::from(agents), y / f64::from(agents));
}
