//! The field: terms or a grid, over a domain, with cached extrema and contours.

use std::sync::{Arc, Mutex, OnceLock};

use crate::contour::{self, Contours, Polyline};
use crate::extrema::{self, Extremum};
use crate::grid::Grid;
use crate::plume::Plume;
use crate::terms::{Change, Term};

/// The rectangle a field is defined on: it bounds the extrema search, random placement
/// and plots (analytic fields are defined everywhere).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    /// Left edge, metres.
    pub xmin: f64,
    /// Right edge, metres.
    pub xmax: f64,
    /// Bottom edge, metres.
    pub ymin: f64,
    /// Top edge, metres.
    pub ymax: f64,
}

impl Domain {
    /// Width along x.
    #[must_use]
    pub fn width(&self) -> f64 {
        self.xmax - self.xmin
    }

    /// Height along y.
    #[must_use]
    pub fn height(&self) -> f64 {
        self.ymax - self.ymin
    }

    /// The point clamped onto the domain.
    #[must_use]
    pub fn clamp(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0].clamp(self.xmin, self.xmax), p[1].clamp(self.ymin, self.ymax)]
    }

    /// Whether the point lies in the domain (edges included).
    #[must_use]
    pub fn contains(&self, p: [f64; 2]) -> bool {
        (self.xmin..=self.xmax).contains(&p[0]) && (self.ymin..=self.ymax).contains(&p[1])
    }
}

/// What a field is made of.
#[derive(Debug, Clone)]
pub enum FieldKind {
    /// A sum of analytic terms, in file order.
    Terms(Vec<Term>),
    /// Values on a grid.
    Grid(Grid),
}

/// A scalar field `F(x, y)`.
#[derive(Debug)]
pub struct Field {
    name: String,
    domain: Domain,
    offset: f64,
    kind: FieldKind,
    global_max: OnceLock<Extremum>,
    global_min: OnceLock<Extremum>,
    contours: Mutex<Vec<(u64, Arc<Contours>)>>,
    /// Ridge and trench crest lines, fronts, saddle points: computed once, on first use.
    ridges: OnceLock<Arc<Vec<Polyline>>>,
    trenches: OnceLock<Arc<Vec<Polyline>>>,
    fronts: OnceLock<Arc<Vec<Polyline>>>,
    saddles: OnceLock<Arc<Vec<[f64; 2]>>>,
    /// Every critical point inside the domain: computed once, on first use.
    critical: OnceLock<Vec<extrema::Critical>>,
    /// How each term changes in time, one per term; empty when the field is the same
    /// at every time.
    changes: Vec<Change>,
    /// A grid given in frames: every frame (the first is the kind's grid) and the time
    /// between two, seconds; empty when the grid does not change.
    frames: Vec<Grid>,
    frame_dt_s: f64,
    /// A plume solved as the runs go (its kind's grid is its first frame).
    plume: Option<Arc<Plume>>,
    /// The feature lines of a field that changes in time at the times asked for, shared
    /// by every run of the field.
    moments: Mutex<Moments>,
    /// [`Field::value`] at every node of the extrema search's coarse grid, row by row,
    /// where loading the field found them (its check of every term and of the whole);
    /// the search then reads them instead of finding them again.
    coarse: Option<Arc<Vec<f64>>>,
}

/// The most moments a field keeps (the oldest asked for goes first).
pub const MAX_MOMENTS: usize = 4096;

/// A field's moments by time (its bits), and the order they came in.
#[derive(Debug, Default)]
struct Moments {
    by_time: std::collections::HashMap<u64, Arc<Moment>>,
    order: std::collections::VecDeque<u64>,
}

/// The feature lines of a field as it is at one time, each found on first use: the
/// metrics of every run of a sweep measure against the same moment, found once.
#[derive(Debug, Default)]
pub struct Moment {
    ridges: OnceLock<Arc<Vec<Polyline>>>,
    trenches: OnceLock<Arc<Vec<Polyline>>>,
    fronts: OnceLock<Arc<Vec<Polyline>>>,
    saddles: OnceLock<Arc<Vec<[f64; 2]>>>,
    contours: Mutex<Vec<(u64, Arc<Contours>)>>,
}

impl Moment {
    /// [`Field::crests`] of `now`, the field as it is at this moment.
    pub fn crests(&self, now: &Field, sign: f64) -> Arc<Vec<Polyline>> {
        let cell = if sign > 0.0 { &self.ridges } else { &self.trenches };
        Arc::clone(cell.get_or_init(|| now.crests(sign)))
    }

    /// [`Field::fronts`] of `now`.
    pub fn fronts(&self, now: &Field) -> Arc<Vec<Polyline>> {
        Arc::clone(self.fronts.get_or_init(|| now.fronts()))
    }

    /// [`Field::saddles`] of `now`.
    pub fn saddles(&self, now: &Field) -> Arc<Vec<[f64; 2]>> {
        Arc::clone(self.saddles.get_or_init(|| now.saddles()))
    }

    /// [`Field::contours`] of `now` at `level`.
    pub fn contours(&self, now: &Field, level: f64) -> Arc<Contours> {
        let key = level.to_bits();
        let mut cache = self.contours.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some((_, c)) = cache.iter().find(|(k, _)| *k == key) {
            return Arc::clone(c);
        }
        let c = now.contours(level);
        cache.push((key, Arc::clone(&c)));
        c
    }
}

impl Field {
    /// A field from its parts; extrema given here are used as they are, otherwise
    /// they are searched for on first use.
    #[must_use]
    pub fn new(name: impl Into<String>, domain: Domain, offset: f64, kind: FieldKind) -> Self {
        Self {
            name: name.into(),
            domain,
            offset,
            kind,
            global_max: OnceLock::new(),
            global_min: OnceLock::new(),
            contours: Mutex::new(Vec::new()),
            ridges: OnceLock::new(),
            trenches: OnceLock::new(),
            fronts: OnceLock::new(),
            saddles: OnceLock::new(),
            critical: OnceLock::new(),
            changes: Vec::new(),
            frames: Vec::new(),
            frame_dt_s: 0.0,
            plume: None,
            moments: Mutex::new(Moments::default()),
            coarse: None,
        }
    }

    /// The moment `t` of a field that changes in time: its feature lines as the field is
    /// then, shared by every run that asks (at most [`MAX_MOMENTS`] kept).
    pub fn moment(&self, t: f64) -> Arc<Moment> {
        let key = t.to_bits();
        let mut m = self.moments.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(found) = m.by_time.get(&key) {
            return Arc::clone(found);
        }
        if m.order.len() >= MAX_MOMENTS
            && let Some(oldest) = m.order.pop_front()
        {
            m.by_time.remove(&oldest);
        }
        let moment = Arc::new(Moment::default());
        m.by_time.insert(key, Arc::clone(&moment));
        m.order.push_back(key);
        moment
    }

    /// A plume over the field's domain (docs/fields-in-time.md): the field is the
    /// offset plus the plume's concentration, as the plume is at each time.
    #[must_use]
    pub fn with_plume(mut self, plume: Plume) -> Self {
        self.coarse = None;
        self.kind = FieldKind::Grid((*plume.frame(0)).clone());
        self.plume = Some(Arc::new(plume));
        self
    }

    /// The plume the field is made of, if it is one.
    #[must_use]
    pub fn plume(&self) -> Option<&Plume> {
        self.plume.as_deref()
    }

    /// A gridded field given in frames in time, `frame_dt_s` apart (the first at
    /// `t = 0`; docs/fields-in-time.md): bilinear in space, linear in time between two
    /// frames, the first before `t = 0` and the last after the last frame's time. The
    /// frames have the same nodes; a single frame is a grid that does not change.
    #[must_use]
    pub fn with_frames(mut self, frames: Vec<Grid>, frame_dt_s: f64) -> Self {
        self.coarse = None;
        if frames.len() > 1 {
            self.kind = FieldKind::Grid(frames[0].clone());
            (self.frames, self.frame_dt_s) = (frames, frame_dt_s);
        }
        self
    }

    /// A grid's frames in time and the time between two (none when it does not change).
    #[must_use]
    pub fn frames(&self) -> (&[Grid], f64) {
        (&self.frames, self.frame_dt_s)
    }

    /// The grid at time `t`: the frame then, exactly at a frame's time `k * dt`, and
    /// linear between the two around it.
    fn frame_at(&self, t: f64) -> Grid {
        let frames = &self.frames;
        match crate::grid::frame_time(t, self.frame_dt_s, Some(frames.len() - 1)) {
            (k, 0.0) => frames[k].clone(),
            (k, s) => Grid::between(&frames[k], &frames[k + 1], s),
        }
    }

    /// The field with each term changing in time as `changes` says (one per term, in
    /// order): kept only when some term moves or changes strength, or an `expr` term
    /// uses `t`.
    #[must_use]
    pub fn with_changes(mut self, changes: Vec<Change>) -> Self {
        let FieldKind::Terms(terms) = &self.kind else { return self };
        let uses_time = terms.iter().any(|t| matches!(t, Term::Expr(e) if e.uses_time()));
        if changes.len() == terms.len() && (uses_time || changes.iter().any(|c| !c.is_steady())) {
            self.changes = changes;
        }
        self
    }

    /// `values`, [`Field::value`] at each node of the extrema search's coarse grid row by
    /// row, kept for that search (a field of terms only: a grid's extrema lie on its nodes).
    pub(crate) fn with_coarse_values(mut self, values: Vec<f64>) -> Self {
        self.coarse = matches!(self.kind, FieldKind::Terms(_)).then(|| Arc::new(values));
        self
    }

    /// What [`Field::with_coarse_values`] kept, if anything.
    pub(crate) fn coarse_values(&self) -> Option<&[f64]> {
        self.coarse.as_deref().map(Vec::as_slice)
    }

    /// Whether the field changes in time (docs/fields-in-time.md).
    #[must_use]
    pub fn changes_in_time(&self) -> bool {
        !self.changes.is_empty() || !self.frames.is_empty() || self.plume.is_some()
    }

    /// How each term changes in time (empty when the field does not).
    #[must_use]
    pub fn changes(&self) -> &[Change] {
        &self.changes
    }

    /// The field as it is at time `t`, a field that does not change: its terms moved and
    /// scaled ([`Term::at`]). Its value at `p` is `F(p, t)`; its extrema, contours and
    /// features are those of that moment. A field that does not change is itself (its
    /// known extrema kept).
    #[must_use]
    pub fn at(&self, t: f64) -> Field {
        let kind = match &self.kind {
            FieldKind::Terms(terms) if !self.changes.is_empty() => {
                FieldKind::Terms(terms.iter().zip(&self.changes).map(|(term, c)| term.at(c, t)).collect())
            }
            FieldKind::Grid(_) if !self.frames.is_empty() => FieldKind::Grid(self.frame_at(t)),
            other => match &self.plume {
                Some(plume) => FieldKind::Grid(plume.grid_at(t)),
                None => other.clone(),
            },
        };
        let field = Field::new(self.name.clone(), self.domain, self.offset, kind);
        if self.changes_in_time() {
            return field;
        }
        let field = match self.global_max.get() {
            Some(m) => field.with_global_max(*m),
            None => field,
        };
        match self.global_min.get() {
            Some(m) => field.with_global_min(*m),
            None => field,
        }
    }

    /// Sets the global maximum as a file gives it.
    #[must_use]
    pub fn with_global_max(self, max: Extremum) -> Self {
        let _ = self.global_max.set(max);
        self
    }

    /// Sets the global minimum as a file gives it.
    #[must_use]
    pub fn with_global_min(self, min: Extremum) -> Self {
        let _ = self.global_min.set(min);
        self
    }

    /// What the field is made of, taken out.
    pub(crate) fn into_kind(self) -> FieldKind {
        self.kind
    }

    /// The field's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The field's domain.
    #[must_use]
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// What the field is made of.
    #[must_use]
    pub fn kind(&self) -> &FieldKind {
        &self.kind
    }

    /// `F(p)`: the offset plus the terms in file order, or the grid's bilinear value.
    #[must_use]
    pub fn value(&self, p: [f64; 2]) -> f64 {
        match &self.kind {
            FieldKind::Terms(terms) => {
                let mut sum = self.offset;
                for t in terms {
                    sum += t.value(p);
                }
                sum
            }
            FieldKind::Grid(g) => self.offset + g.value(&self.domain, p),
        }
    }

    /// `F(x, y)` at every `x` of `xs` and `y` of `ys`, row by row (`y` the outer loop):
    /// bit for bit what [`Field::value`] gives at each point. A grid finds each column's
    /// and each row's cell once.
    #[must_use]
    pub fn values_on(&self, xs: &[f64], ys: &[f64]) -> Vec<f64> {
        match &self.kind {
            FieldKind::Grid(g) => g.values_on(&self.domain, self.offset, xs, ys),
            FieldKind::Terms(_) => ys.iter().flat_map(|&y| xs.iter().map(move |&x| self.value([x, y]))).collect(),
        }
    }

    /// [`Field::values_on`] the lattice of `n` nodes a side over the domain, its edges on
    /// the first and last nodes (`xmin + i * width / (n - 1)`, row by row from `ymin`).
    #[must_use]
    pub fn values_on_lattice(&self, n: usize) -> Vec<f64> {
        let d = self.domain;
        let (hx, hy) = (d.width() / (n - 1) as f64, d.height() / (n - 1) as f64);
        let xs: Vec<f64> = (0..n).map(|i| d.xmin + hx * i as f64).collect();
        let ys: Vec<f64> = (0..n).map(|j| d.ymin + hy * j as f64).collect();
        self.values_on(&xs, &ys)
    }

    /// `(F(p), grad F(p))`, bit for bit what [`Field::value`] and [`Field::gradient`]
    /// give, in one pass over the terms.
    #[must_use]
    pub fn value_and_gradient(&self, p: [f64; 2]) -> (f64, [f64; 2]) {
        match &self.kind {
            FieldKind::Terms(terms) => {
                let mut sum = self.offset;
                let mut g = [0.0, 0.0];
                for t in terms {
                    let (v, d) = t.value_and_gradient(p);
                    sum += v;
                    g[0] += d[0];
                    g[1] += d[1];
                }
                (sum, g)
            }
            FieldKind::Grid(_) => (self.value(p), self.gradient(p)),
        }
    }

    /// `grad F(p)`.
    #[must_use]
    pub fn gradient(&self, p: [f64; 2]) -> [f64; 2] {
        match &self.kind {
            FieldKind::Terms(terms) => {
                let mut g = [0.0, 0.0];
                for t in terms {
                    let d = t.gradient(p);
                    g[0] += d[0];
                    g[1] += d[1];
                }
                g
            }
            FieldKind::Grid(grid) => grid.gradient(&self.domain, p),
        }
    }

    /// The global maximum over the domain (from the file, or searched once and cached).
    pub fn global_max(&self) -> Extremum {
        *self.global_max.get_or_init(|| extrema::search(self, 1.0))
    }

    /// The global minimum over the domain (from the file, or searched once and cached).
    pub fn global_min(&self) -> Extremum {
        *self.global_min.get_or_init(|| extrema::search(self, -1.0))
    }

    /// Local maxima (`sign = 1`) or minima (`sign = -1`) over the domain, best first.
    #[must_use]
    pub fn local_extrema(&self, sign: f64) -> Vec<Extremum> {
        extrema::local(self, sign)
    }

    /// Every critical point (maxima, minima, saddles) inside the domain, computed once.
    #[must_use]
    pub fn critical_points(&self) -> Vec<extrema::Critical> {
        self.critical.get_or_init(|| extrema::critical_points(self)).clone()
    }

    /// The contour lines at `level` traced on one grid of `nodes` a side (for plots:
    /// no refinement, no cache).
    #[must_use]
    pub fn contours_on_grid(&self, level: f64, nodes: usize) -> Contours {
        contour::trace(self, level, nodes.max(3))
    }

    /// The contour lines at `level`, computed once per level and cached.
    pub fn contours(&self, level: f64) -> Arc<Contours> {
        let key = level.to_bits();
        let mut cache = self.contours.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some((_, c)) = cache.iter().find(|(k, _)| *k == key) {
            return Arc::clone(c);
        }
        let c = Arc::new(contour::extract(self, level));
        cache.push((key, Arc::clone(&c)));
        c
    }

    /// The crest lines of the field's ridges (`sign = 1`) or trenches (`sign = -1`),
    /// computed once ([`crate::features::crest_lines`]).
    pub fn crests(&self, sign: f64) -> Arc<Vec<Polyline>> {
        let cell = if sign > 0.0 { &self.ridges } else { &self.trenches };
        Arc::clone(cell.get_or_init(|| Arc::new(crate::features::crest_lines(self, sign))))
    }

    /// The field's fronts, computed once ([`crate::features::front_lines`]).
    pub fn fronts(&self) -> Arc<Vec<Polyline>> {
        Arc::clone(self.fronts.get_or_init(|| Arc::new(crate::features::front_lines(self))))
    }

    /// The field's saddle points, computed once.
    pub fn saddles(&self) -> Arc<Vec<[f64; 2]>> {
        Arc::clone(self.saddles.get_or_init(|| {
            Arc::new(
                self.critical_points()
                    .into_iter()
                    .filter(|c| c.kind == extrema::CriticalKind::Saddle)
                    .map(|c| c.at)
                    .collect(),
            )
        }))
    }
}
