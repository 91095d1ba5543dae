//! A plume: a point source released into a current, carried, spread and decaying as the
//! run goes (docs/fields-in-time.md).
//!
//! The concentration `c` solves, in conservative form,
//! `dc/dt + div(u c) = D lap(c) - lambda c + Q delta(p - source)`
//! on the field's domain: finite volumes around the nodes of a regular grid (a node on
//! an edge owns half a cell, a corner a quarter), van Leer's limited upwind fluxes for
//! the current, central differences for the diffusion, explicit steps short enough to
//! be stable (a frame's interval split into equal substeps). The source's rate is shared
//! among the four nodes around it by bilinear weights. On the domain's edges the current
//! carries the plume out where it leaves and brings clean water in where it enters;
//! nothing diffuses across them. The solution is a pure function of the plume's keys:
//! it is solved once, serially, frame by frame as far as a run has asked, and shared by
//! every run of the field, so it is the same on any number of threads.

use std::sync::{Arc, Mutex, PoisonError};

use crate::field::Domain;
use crate::grid::Grid;

/// The current that carries a plume.
#[derive(Debug, Clone)]
pub enum Current {
    /// The same velocity everywhere, m/s.
    Uniform([f64; 2]),
    /// Velocities on grids over the domain (bilinear), m/s: `u` along x, `v` along y.
    Gridded {
        /// The velocity along x.
        u: Grid,
        /// The velocity along y.
        v: Grid,
    },
}

impl Current {
    fn at(&self, domain: &Domain, p: [f64; 2]) -> [f64; 2] {
        match self {
            Current::Uniform(u) => *u,
            Current::Gridded { u, v } => [u.value(domain, p), v.value(domain, p)],
        }
    }
}

/// What a plume is: a field file's `[plume]` table.
#[derive(Debug, Clone)]
pub struct PlumeSpec {
    /// Where the source is, m.
    pub source: [f64; 2],
    /// How much the source releases a second (the field's unit times m^2).
    pub rate: f64,
    /// The current.
    pub current: Current,
    /// The diffusivity `D`, m^2/s.
    pub diffusivity_m2ps: f64,
    /// The decay rate `lambda`, 1/s.
    pub decay_per_s: f64,
    /// Grid nodes along x and y over the domain.
    pub nodes: [usize; 2],
    /// The time between two kept frames, s (linear in time between).
    pub frame_dt_s: f64,
    /// How long the source has been releasing at `t = 0`, s.
    pub start_s: f64,
}

/// The most grid nodes a plume may have.
pub const MAX_PLUME_NODES: usize = 4_000_000;
/// The most substeps a plume may take for one frame, or for its start.
pub const MAX_PLUME_SUBSTEPS: usize = 10_000_000;

/// A plume being solved: its frames so far.
#[derive(Debug)]
pub struct Plume {
    spec: PlumeSpec,
    solver: Solver,
    solved: Mutex<Solved>,
}

#[derive(Debug)]
struct Solved {
    /// Frame `k` is the plume at `t = k * frame_dt_s`.
    frames: Vec<Arc<Grid>>,
    /// The concentration now (at the last frame's time) and its mass balance.
    state: State,
}

/// The concentration on the nodes, and what has left the domain so far.
#[derive(Debug, Clone)]
pub struct State {
    /// Concentration per node, row-major from `y = ymin` up.
    pub c: Vec<f64>,
    /// The amount carried out across the domain's edges so far.
    pub outflow: f64,
    /// The plume's age: how long the source has released, s.
    pub age_s: f64,
}

/// The grid's geometry and the step's constants, computed once.
#[derive(Debug)]
struct Solver {
    nx: usize,
    ny: usize,
    dx: f64,
    dy: f64,
    /// Each node's cell area, m^2.
    area: Vec<f64>,
    /// Velocity along x on the face between `(i, j)` and `(i + 1, j)`: `j * (nx - 1) + i`.
    ux: Vec<f64>,
    /// Velocity along y on the face between `(i, j)` and `(i, j + 1)`: `j * nx + i`.
    vy: Vec<f64>,
    /// The outward velocity on each edge node, by edge: left and right (by `j`),
    /// bottom and top (by `i`).
    out_left: Vec<f64>,
    out_right: Vec<f64>,
    out_bottom: Vec<f64>,
    out_top: Vec<f64>,
    /// The nodes sharing the source, with their share of its rate.
    source: Vec<(usize, f64)>,
    /// The longest stable step, s.
    dt_max: f64,
    rate: f64,
    diffusivity: f64,
    decay: f64,
}

/// Van Leer's limited slope from the differences on either side of a node.
fn limited(a: f64, b: f64) -> f64 {
    if a * b > 0.0 { 2.0 * a * b / (a + b) } else { 0.0 }
}

impl Solver {
    fn new(spec: &PlumeSpec, domain: &Domain) -> Self {
        let [nx, ny] = spec.nodes;
        let dx = domain.width() / (nx - 1) as f64;
        let dy = domain.height() / (ny - 1) as f64;
        let at = |i: f64, j: f64| [domain.xmin + i * dx, domain.ymin + j * dy];
        let width = |i: usize, n: usize, h: f64| if i == 0 || i == n - 1 { 0.5 * h } else { h };
        let mut area = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                area.push(width(i, nx, dx) * width(j, ny, dy));
            }
        }
        let u = |p: [f64; 2]| spec.current.at(domain, p);
        let mut ux = Vec::with_capacity((nx - 1) * ny);
        for j in 0..ny {
            for i in 0..nx - 1 {
                ux.push(u(at(i as f64 + 0.5, j as f64))[0]);
            }
        }
        let mut vy = Vec::with_capacity(nx * (ny - 1));
        for j in 0..ny - 1 {
            for i in 0..nx {
                vy.push(u(at(i as f64, j as f64 + 0.5))[1]);
            }
        }
        let out_left = (0..ny).map(|j| -u(at(0.0, j as f64))[0]).collect();
        let out_right = (0..ny).map(|j| u(at((nx - 1) as f64, j as f64))[0]).collect();
        let out_bottom = (0..nx).map(|i| -u(at(i as f64, 0.0))[1]).collect();
        let out_top = (0..nx).map(|i| u(at(i as f64, (ny - 1) as f64))[1]).collect();
        // The source's rate, shared bilinearly among the nodes around it.
        let p = domain.clamp(spec.source);
        let gx = ((p[0] - domain.xmin) / dx).clamp(0.0, (nx - 1) as f64);
        let gy = ((p[1] - domain.ymin) / dy).clamp(0.0, (ny - 1) as f64);
        let (i, j) = ((gx.floor() as usize).min(nx - 2), (gy.floor() as usize).min(ny - 2));
        let (fx, fy) = (gx - i as f64, gy - j as f64);
        let source = [
            (j * nx + i, (1.0 - fx) * (1.0 - fy)),
            (j * nx + i + 1, fx * (1.0 - fy)),
            ((j + 1) * nx + i, (1.0 - fx) * fy),
            ((j + 1) * nx + i + 1, fx * fy),
        ]
        .into_iter()
        .filter(|(_, w)| *w > 0.0)
        .collect();
        let umax = ux.iter().chain(&out_left).chain(&out_right).fold(0.0f64, |m, v| m.max(v.abs()));
        let vmax = vy.iter().chain(&out_bottom).chain(&out_top).fold(0.0f64, |m, v| m.max(v.abs()));
        let d = spec.diffusivity_m2ps;
        // Positive and total-variation diminishing: half the explicit limit, an edge's
        // half cell counted as emptying twice as fast.
        let rate = 2.0 * (umax / dx + vmax / dy) + 2.0 * d * (1.0 / (dx * dx) + 1.0 / (dy * dy)) + spec.decay_per_s;
        let dt_max = if rate > 0.0 { 0.5 / rate } else { f64::INFINITY };
        Solver {
            nx,
            ny,
            dx,
            dy,
            area,
            ux,
            vy,
            out_left,
            out_right,
            out_bottom,
            out_top,
            source,
            dt_max,
            rate: spec.rate,
            diffusivity: d,
            decay: spec.decay_per_s,
        }
    }

    /// How many equal substeps cover `span` seconds.
    fn substeps(&self, span: f64) -> usize {
        if span <= 0.0 { 0 } else { ((span / self.dt_max).ceil() as usize).max(1) }
    }

    /// The flux from `a` to `b` (neighbours along a line of nodes `line`, `k` the
    /// index of `a` in it, `b` at `k + 1`) for face velocity `u` and spacing `h`,
    /// per unit face length.
    fn face_flux(line: impl Fn(usize) -> f64, k: usize, n: usize, u: f64, h: f64, d: f64) -> f64 {
        let (ca, cb) = (line(k), line(k + 1));
        let face = if u >= 0.0 {
            if k > 0 { ca + 0.5 * limited(ca - line(k - 1), cb - ca) } else { ca }
        } else if k + 2 < n {
            cb - 0.5 * limited(line(k + 2) - cb, cb - ca)
        } else {
            cb
        };
        u * face - d * (cb - ca) / h
    }

    /// One explicit step of `dt` seconds; `change` is scratch of the nodes' length.
    fn step(&self, state: &mut State, change: &mut [f64], dt: f64) {
        let (nx, ny, dx, dy, d) = (self.nx, self.ny, self.dx, self.dy, self.diffusivity);
        let c = &state.c;
        change.fill(0.0);
        let half = |k: usize, n: usize, h: f64| if k == 0 || k == n - 1 { 0.5 * h } else { h };
        // Faces across x, row by row: length the row's cell height.
        for j in 0..ny {
            let row = &c[j * nx..(j + 1) * nx];
            let len = half(j, ny, dy);
            for i in 0..nx - 1 {
                let flux = len * Self::face_flux(|k| row[k], i, nx, self.ux[j * (nx - 1) + i], dx, d);
                change[j * nx + i] -= flux;
                change[j * nx + i + 1] += flux;
            }
        }
        // Faces across y, column by column: length the column's cell width.
        for j in 0..ny - 1 {
            for i in 0..nx {
                let len = half(i, nx, dx);
                let flux = len * Self::face_flux(|k| c[k * nx + i], j, ny, self.vy[j * nx + i], dy, d);
                change[j * nx + i] -= flux;
                change[(j + 1) * nx + i] += flux;
            }
        }
        // The edges: carried out where the current leaves (clean water comes in).
        let mut out = 0.0;
        let mut leave = |k: usize, v: f64, len: f64, change: &mut [f64]| {
            if v > 0.0 {
                let flux = v * c[k] * len;
                change[k] -= flux;
                out += flux;
            }
        };
        for j in 0..ny {
            let len = half(j, ny, dy);
            leave(j * nx, self.out_left[j], len, change);
            leave(j * nx + nx - 1, self.out_right[j], len, change);
        }
        for i in 0..nx {
            let len = half(i, nx, dx);
            leave(i, self.out_bottom[i], len, change);
            leave((ny - 1) * nx + i, self.out_top[i], len, change);
        }
        for &(k, w) in &self.source {
            change[k] += self.rate * w;
        }
        let keep = 1.0 - dt * self.decay;
        for ((c, dm), a) in state.c.iter_mut().zip(change.iter()).zip(&self.area) {
            *c = keep * *c + dt * dm / a;
        }
        state.outflow += dt * out;
        state.age_s += dt;
    }

    /// `span` seconds in equal substeps.
    fn advance(&self, state: &mut State, span: f64) {
        let n = self.substeps(span);
        let dt = span / n.max(1) as f64;
        let mut change = vec![0.0; state.c.len()];
        for _ in 0..n {
            self.step(state, &mut change, dt);
        }
    }

    fn grid(&self, state: &State) -> Grid {
        Grid::from_nodes(self.nx, self.ny, state.c.clone())
    }
}

/// How `spec` would be solved over `domain`, before solving it: the substeps a frame
/// takes, those its start takes, and the longest stable substep, s.
#[must_use]
pub fn substeps_for(spec: &PlumeSpec, domain: &Domain) -> (usize, usize, f64) {
    let solver = Solver::new(spec, domain);
    (solver.substeps(spec.frame_dt_s), solver.substeps(spec.start_s), solver.dt_max)
}

impl Plume {
    /// A plume over `domain`, solved to its start (`start_s` of release).
    #[must_use]
    pub fn new(spec: PlumeSpec, domain: Domain) -> Self {
        let solver = Solver::new(&spec, &domain);
        let mut state = State { c: vec![0.0; spec.nodes[0] * spec.nodes[1]], outflow: 0.0, age_s: 0.0 };
        solver.advance(&mut state, spec.start_s);
        let first = Arc::new(solver.grid(&state));
        Plume { spec, solver, solved: Mutex::new(Solved { frames: vec![first], state }) }
    }

    /// What the plume is.
    #[must_use]
    pub fn spec(&self) -> &PlumeSpec {
        &self.spec
    }

    /// How many substeps a frame takes, and how many the start took.
    #[must_use]
    pub fn substeps(&self) -> (usize, usize) {
        (self.solver.substeps(self.spec.frame_dt_s), self.solver.substeps(self.spec.start_s))
    }

    /// The area of each node's cell, m^2 (row-major from `y = ymin` up): the mass is
    /// `sum c * area`.
    #[must_use]
    pub fn areas(&self) -> &[f64] {
        &self.solver.area
    }

    /// Frame `k` (the plume at `t = k * frame_dt_s`), solved on first use.
    pub fn frame(&self, k: usize) -> Arc<Grid> {
        let mut solved = self.solved.lock().unwrap_or_else(PoisonError::into_inner);
        while solved.frames.len() <= k {
            self.solver.advance(&mut solved.state, self.spec.frame_dt_s);
            let grid = Arc::new(self.solver.grid(&solved.state));
            solved.frames.push(grid);
        }
        Arc::clone(&solved.frames[k])
    }

    /// The solver's state at frame `k`'s time: the concentration, what has left the
    /// domain so far, and the plume's age.
    pub fn state_at_frame(&self, k: usize) -> State {
        drop(self.frame(k));
        let solved = self.solved.lock().unwrap_or_else(PoisonError::into_inner);
        if solved.frames.len() == k + 1 {
            return solved.state.clone();
        }
        // An earlier frame: solved again from its start (a check's path, not a run's).
        drop(solved);
        let mut state = State { c: vec![0.0; self.solver.area.len()], outflow: 0.0, age_s: 0.0 };
        self.solver.advance(&mut state, self.spec.start_s);
        for _ in 0..k {
            self.solver.advance(&mut state, self.spec.frame_dt_s);
        }
        state
    }

    /// The plume at time `t`: frame `k` exactly at `t = k * frame_dt_s`, linear in
    /// time between two, the first before `t = 0`.
    #[must_use]
    pub fn grid_at(&self, t: f64) -> Grid {
        match crate::grid::frame_time(t, self.spec.frame_dt_s, None) {
            (k, 0.0) => (*self.frame(k)).clone(),
            (k, s) => Grid::between(&self.frame(k), &self.frame(k + 1), s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(current: [f64; 2], decay: f64) -> PlumeSpec {
        PlumeSpec {
            source: [20.0, 30.0],
            rate: 10.0,
            current: Current::Uniform(current),
            diffusivity_m2ps: 1.5,
            decay_per_s: decay,
            nodes: [41, 31],
            frame_dt_s: 2.0,
            start_s: 0.0,
        }
    }

    const DOMAIN: Domain = Domain { xmin: 0.0, xmax: 80.0, ymin: 0.0, ymax: 60.0 };

    fn mass(plume: &Plume, state: &State) -> f64 {
        state.c.iter().zip(plume.areas()).map(|(c, a)| c * a).sum()
    }

    #[test]
    fn a_closed_still_box_keeps_every_release() {
        let plume = Plume::new(spec([0.0, 0.0], 0.0), DOMAIN);
        for k in [1, 5, 20] {
            let s = plume.state_at_frame(k);
            let released = 10.0 * s.age_s;
            assert_eq!(s.outflow, 0.0);
            assert!((mass(&plume, &s) - released).abs() <= 1e-10 * released, "frame {k}");
        }
    }

    #[test]
    fn what_stays_and_what_left_add_up_to_what_was_released() {
        let plume = Plume::new(spec([1.2, -0.4], 0.0), DOMAIN);
        let s = plume.state_at_frame(60);
        let released = 10.0 * s.age_s;
        assert!(s.outflow > 0.1 * released, "the current carries some out: {}", s.outflow);
        assert!((mass(&plume, &s) + s.outflow - released).abs() <= 1e-10 * released);
        assert!(s.c.iter().all(|c| *c >= 0.0), "the limited scheme keeps the plume positive");
    }

    #[test]
    fn frames_are_exact_at_their_times_and_linear_between() {
        let plume = Plume::new(spec([1.0, 0.0], 0.05), DOMAIN);
        let (a, b) = (plume.frame(3), plume.frame(4));
        assert_eq!(plume.grid_at(6.0).node(10, 15), a.node(10, 15));
        let mid = plume.grid_at(7.0).node(25, 15);
        assert_eq!(mid, 0.5 * a.node(25, 15) + 0.5 * b.node(25, 15));
        assert_eq!(plume.grid_at(-1.0).node(20, 15), 0.0);
    }

    #[test]
    fn a_started_plume_is_the_same_plume_later() {
        let late = Plume::new(PlumeSpec { start_s: 8.0, ..spec([1.0, 0.0], 0.0) }, DOMAIN);
        let fresh = Plume::new(spec([1.0, 0.0], 0.0), DOMAIN);
        let (a, b) = (late.frame(0), fresh.frame(4));
        // The same age, by substeps of other lengths: the same plume to the scheme's error.
        let nodes = (0..31).flat_map(|j| (0..41).map(move |i| (i, j)));
        let top = nodes.clone().map(|(i, j)| b.node(i, j)).fold(0.0, f64::max);
        let worst = nodes.map(|(i, j)| (a.node(i, j) - b.node(i, j)).abs()).fold(0.0, f64::max);
        assert!(top > 0.1 && worst < 1e-2 * top, "{worst} against {top}");
    }
}
