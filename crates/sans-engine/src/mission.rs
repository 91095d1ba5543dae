//! Missions (docs/missions.md): a scenario's `[[phase]]`s, each with its behaviours and
//! an exit condition, run one after another so that "find a maximum, mark it, leave,
//! find the next" is a scenario, not code.
//!
//! The phase is the swarm's, not a robot's: a supervisor (the simulator, or `sans
//! drive`'s loop) checks the current phase's exit at every step, from the step's
//! sensed state, before the robots decide. When it holds, the phase ends there: its
//! mark (if it makes one) is the working robots' centroid, and the next phase's
//! behaviours decide this very step. A sample's phase is the one its bearings came from.

use std::sync::Arc;

use crate::measures::{self, distance as dist};
use crate::state::Clock;
use sans_behavior::{Configured, Feature, Goal, Registry, Space};
use sans_config::{ConfigError, TableReader, suggest};
use sans_field::{Contours, CriticalKind, Field, Polyline};

/// The most phases one mission may have.
pub const MAX_PHASES: usize = 1000;

/// The longest phase name, bytes.
pub const MAX_PHASE_NAME: usize = 256;

/// One phase of a mission (`[[phase]]`).
#[derive(Debug)]
pub struct Phase {
    /// `name` (default `phase<i>`), unique within the mission.
    pub name: String,
    /// `[[phase.behavior]]`: summed after the scenario's own `[[behavior]]`s, which
    /// apply in every phase.
    pub behaviors: Vec<Configured>,
    /// `[phase.exit]` or `[[phase.exit]]`: the ways the phase ends, in file order (the
    /// first that holds is taken); none for a phase that lasts to the end of the run.
    pub exits: Vec<Exit>,
    /// What `on_feature_s` and `distance_to_feature_m` measure: the first goal of the
    /// phase's behaviours, else of the scenario's.
    pub goal: Goal,
}

/// One way out of a phase: its conditions (any one is enough), where it leads, and
/// whether it marks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exit {
    /// The conditions.
    pub when: Conditions,
    /// The phase it leads to (`next = "name"`, default the next one in the file).
    pub next: usize,
    /// `mark = true`: taking this exit marks the working robots' centroid.
    pub mark: bool,
}

/// An exit's conditions, any of which takes it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Conditions {
    /// `after_s`: the phase has lasted this long, seconds.
    pub after_s: Option<f64>,
    /// `on_feature_s`: the swarm has been on its goal's feature this long without a
    /// break, seconds (0: the first step it is on it).
    pub on_feature_s: Option<f64>,
    /// `reading_above`: the working robots' mean reading is at least this.
    pub reading_above: Option<f64>,
    /// `reading_below`: the working robots' mean reading is at most this.
    pub reading_below: Option<f64>,
    /// `metric = { name, above | below }`: a swarm measure crosses a bound.
    pub metric: Option<MetricExit>,
}

/// A bound on one of the swarm's live measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricExit {
    /// Which measure.
    pub measure: Measure,
    /// `true`: the phase ends once the measure is at least `bound`; `false`: at most.
    pub above: bool,
    /// The bound.
    pub bound: f64,
    /// `for_s`: the bound must hold this long without a break, seconds (default 0).
    pub for_s: f64,
}

/// The swarm measures a phase can end on (docs/missions.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// `distance_to_feature_m`: from the centroid to the nearest unmarked extremum, the
    /// goto point or the nearest saddle; for a contour, ridge, trench or front, the
    /// working robots' mean distance to its nearest line.
    DistanceToFeature,
    /// `spread_m`: the working robots' mean distance from their centroid.
    Spread,
    /// `centroid_speed_mps`: how fast the centroid moved over the last step.
    CentroidSpeed,
    /// `distance_to_mark_m`: from the centroid to the nearest mark (undefined before
    /// the first).
    DistanceToMark,
}

impl Measure {
    /// The names `metric = { name = ... }` takes.
    pub const NAMES: [&'static str; 4] =
        ["distance_to_feature_m", "spread_m", "centroid_speed_mps", "distance_to_mark_m"];

    /// The measure a scenario names (one of [`Measure::NAMES`]).
    fn from_name(name: &str) -> Option<Measure> {
        match name {
            "distance_to_feature_m" => Some(Measure::DistanceToFeature),
            "spread_m" => Some(Measure::Spread),
            "centroid_speed_mps" => Some(Measure::CentroidSpeed),
            "distance_to_mark_m" => Some(Measure::DistanceToMark),
            _ => None,
        }
    }
}

/// A change of phase, as the run made it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Change {
    /// The step at which the new phase's behaviours first decided.
    pub k: usize,
    /// `t_k`, seconds.
    pub time_s: f64,
    /// The phase left.
    pub from: usize,
    /// The phase entered.
    pub to: usize,
    /// The mark the phase left made, if it made one.
    pub mark: Option<[f64; 2]>,
}

/// A scenario's phases, read and checked.
#[derive(Debug, Default)]
pub struct Mission {
    /// The phases, in file order; the first is where the run starts.
    pub phases: Vec<Phase>,
}

impl Mission {
    /// Whether the scenario has phases at all.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.phases.is_empty()
    }

    /// The behaviours of every phase, in file order.
    pub fn behaviors(&self) -> impl Iterator<Item = &Configured> {
        self.phases.iter().flat_map(|p| p.behaviors.iter())
    }
}

/// The goal of the first of `behaviors` that has one.
pub(crate) fn first_goal(behaviors: &[Configured]) -> Option<Goal> {
    behaviors.iter().map(|b| b.behavior.goal()).find(|g| *g != Goal::None)
}

/// Reads `[[phase]]` (none: an empty mission). `base` is the goal of the scenario's own
/// behaviours, what a phase whose behaviours seek nothing measures.
pub(crate) fn read(
    r: &mut TableReader<'_>,
    registry: &Registry,
    base: Goal,
    max_duration_s: f64,
) -> Result<Mission, ConfigError> {
    let tables = r.tables("phase")?;
    if tables.len() > MAX_PHASES {
        return Err(r.error("phase", format!("expected at most {MAX_PHASES} phases, found {}", tables.len())));
    }
    let count = tables.len();
    // First every phase's own keys; `next` names are resolved once all names are known.
    let mut phases = Vec::with_capacity(count);
    let mut nexts = Vec::with_capacity(count);
    for (i, mut t) in tables.into_iter().enumerate() {
        let name = t.string("name")?.map_or_else(|| format!("phase{i}"), str::to_string);
        // A name is printed in mission.csv, the recording and the pictures: one that
        // prints as another, or as nothing, is refused.
        let invisible = |c: char| matches!(c, '\u{00AD}' | '\u{200B}'..='\u{200F}' | '\u{202A}'..='\u{202E}' | '\u{2060}'..='\u{2069}' | '\u{FEFF}');
        if name.trim().is_empty()
            || name.trim() != name
            || name.chars().any(|c| c.is_control() || invisible(c) || c == ',' || c == '"')
        {
            return Err(t.error(
                "name",
                format!(
                    "expected a name without commas, quotes, control or invisible characters, and no space at either end, found {name:?}"
                ),
            ));
        }
        if name.len() > MAX_PHASE_NAME {
            return Err(t.error("name", format!("expected at most {MAX_PHASE_NAME} bytes, found {}", name.len())));
        }
        if phases.iter().any(|p: &Phase| p.name == name) {
            return Err(t.error("name", format!("`{name}` names two phases")));
        }
        let behaviors = t.tables("behavior")?.into_iter().map(|b| registry.build(b)).collect::<Result<Vec<_>, _>>()?;
        let goal = first_goal(&behaviors).unwrap_or(base);
        let exit_tables = match t.raw_value("exit") {
            Some(toml::Value::Table(_)) => t.table("exit")?.into_iter().collect(),
            _ => t.tables("exit")?,
        };
        let last = i + 1 == count;
        let mut exits = Vec::with_capacity(exit_tables.len());
        for mut e in exit_tables {
            let when = read_conditions(&mut e, goal, max_duration_s)?;
            let mark = e.bool_or("mark", false)?;
            let next = e.string("next")?.map(str::to_string);
            if next.is_none() && last {
                return Err(e.table_error(format!(
                    "the last phase has nowhere to go when [{}] holds: add `next = \"NAME\"`",
                    e.prefix()
                )));
            }
            if let Some(next) = next {
                nexts.push((phases.len(), exits.len(), next, e.error("next", "")));
            }
            e.finish()?;
            exits.push(Exit { when, next: i + 1, mark });
        }
        t.finish()?;
        phases.push(Phase { name, behaviors, exits, goal });
    }
    for (i, x, next, err) in nexts {
        let Some(j) = phases.iter().position(|p| p.name == next) else {
            let names = phases.iter().map(|p| format!("`{}`", p.name)).collect::<Vec<_>>().join(", ");
            let hint = suggest(&next, phases.iter().map(|p| p.name.as_str()))
                .map(|s| format!("; did you mean `{s}`?"))
                .unwrap_or_default();
            return Err(ConfigError {
                message: format!("no phase is named `{next}`: expected one of {names}{hint}"),
                ..err
            });
        };
        phases[i].exits[x].next = j;
    }
    Ok(Mission { phases })
}

fn read_conditions(e: &mut TableReader<'_>, goal: Goal, max_duration_s: f64) -> Result<Conditions, ConfigError> {
    let after_s = e.f64("after_s")?;
    if let Some(v) = after_s
        && !(v > 0.0 && v <= max_duration_s)
    {
        return Err(e.error(
            "after_s",
            format!("expected seconds in (0, duration_s = {max_duration_s}], found {}", sans_config::shown(v)),
        ));
    }
    let on_feature_s = e.f64("on_feature_s")?;
    if let Some(v) = on_feature_s {
        if !(0.0..=max_duration_s).contains(&v) {
            return Err(e.error(
                "on_feature_s",
                format!("expected seconds in [0, duration_s = {max_duration_s}], found {}", sans_config::shown(v)),
            ));
        }
        if goal == Goal::None {
            return Err(e.error(
                "on_feature_s",
                "this phase's behaviours seek no feature (no find_max, find_min, contour, goto, ridge, trench, \
                 saddle or front): end it on after_s, a reading or a metric",
            ));
        }
    }
    let reading_above = e.f64("reading_above")?;
    let reading_below = e.f64("reading_below")?;
    let metric = match e.table("metric")? {
        Some(mut m) => {
            // The reader's choice names the options and the nearest; `name` is required.
            let name = m.choice("name", &Measure::NAMES, "")?;
            let Some(measure) = Measure::from_name(name) else {
                return Err(m.req_string("name").err().unwrap_or_else(|| m.error("name", "expected a measure")));
            };
            if measure == Measure::DistanceToFeature && goal == Goal::None {
                return Err(m.error("name", "this phase's behaviours seek no feature to measure the distance to"));
            }
            let (above, below) = (m.f64("above")?, m.f64("below")?);
            let (above, bound) = match (above, below) {
                (Some(b), None) => (true, b),
                (None, Some(b)) => (false, b),
                _ => {
                    return Err(
                        m.table_error(format!("expected exactly one of `{0}.above` or `{0}.below`", m.prefix()))
                    );
                }
            };
            // Every measure is a distance or a speed: never below 0.
            if bound < 0.0 {
                let key = if above { "above" } else { "below" };
                return Err(m.error(
                    key,
                    format!(
                        "expected 0 or more ({name} is never negative, so this exit would {}), found {}",
                        if above { "hold at once" } else { "never hold" },
                        sans_config::shown(bound)
                    ),
                ));
            }
            let for_s = m.non_negative("for_s", 0.0)?;
            if for_s > max_duration_s {
                return Err(m.error(
                    "for_s",
                    format!(
                        "expected seconds in [0, duration_s = {max_duration_s}], found {}",
                        sans_config::shown(for_s)
                    ),
                ));
            }
            m.finish()?;
            Some(MetricExit { measure, above, bound, for_s })
        }
        None => None,
    };
    let exit = Conditions { after_s, on_feature_s, reading_above, reading_below, metric };
    if exit == Conditions::default() {
        return Err(e.table_error(format!(
            "[{}] has no condition: expected after_s, on_feature_s, reading_above, reading_below or metric",
            e.prefix()
        )));
    }
    Ok(exit)
}

/// The field's maxima or minima inside its domain: its critical points of that kind
/// (not the domain's corners and edges, where the sampled extrema may also lie), or
/// for a field without them (a grid) its sampled local extrema.
fn extrema(field: &Field, kind: CriticalKind) -> Vec<[f64; 2]> {
    let inside: Vec<[f64; 2]> = field.critical_points().into_iter().filter(|c| c.kind == kind).map(|c| c.at).collect();
    if !inside.is_empty() {
        return inside;
    }
    let sign = if kind == CriticalKind::Maximum { 1.0 } else { -1.0 };
    field.local_extrema(sign).into_iter().map(|e| e.at).collect()
}

/// Where a goal's feature lies, for the exits.
enum Target {
    None,
    /// Extrema of one kind (the marked ones do not count); a goto point.
    Points(Vec<[f64; 2]>, bool),
    Contour(f64, f64, Arc<Contours>),
    Lines(Arc<Vec<Polyline>>, f64),
    Saddles(Arc<Vec<[f64; 2]>>, f64),
}

impl Target {
    fn of(goal: Goal, field: &Field) -> Target {
        match goal {
            Goal::None => Target::None,
            Goal::Maximum => Target::Points(extrema(field, CriticalKind::Maximum), true),
            Goal::Minimum => Target::Points(extrema(field, CriticalKind::Minimum), true),
            Goal::Point(p) => Target::Points(vec![p], false),
            Goal::Contour { value, buffer } => Target::Contour(value, buffer, field.contours(value)),
            Goal::Feature { feature: Feature::Ridge, buffer } => Target::Lines(field.crests(1.0), buffer),
            Goal::Feature { feature: Feature::Trench, buffer } => Target::Lines(field.crests(-1.0), buffer),
            Goal::Feature { feature: Feature::Front, buffer } => Target::Lines(field.fronts(), buffer),
            Goal::Feature { feature: Feature::Saddle, buffer } => Target::Saddles(field.saddles(), buffer),
        }
    }
}

/// What the supervisor sees of the swarm at one step (slot order; only working robots
/// count).
pub(crate) struct Seen<'a> {
    pub positions: &'a [[f64; 2]],
    pub values: &'a [f64],
    pub readings: &'a [f64],
    pub working: &'a [bool],
    pub space: Space,
}

impl Seen<'_> {
    /// The working robots' centroid ([`crate::measures::centroid`]).
    fn centroid(&self) -> Option<[f64; 2]> {
        measures::centroid(self.positions, self.working, self.space)
    }

    fn mean(&self, of: impl Fn(usize) -> f64) -> Option<f64> {
        measures::mean_over(self.working, of)
    }

    fn all(&self, test: impl Fn(usize) -> bool) -> bool {
        self.working.iter().any(|w| *w) && (0..self.working.len()).filter(|&i| self.working[i]).all(test)
    }
}

/// The mission's state during a run.
pub struct MissionState {
    targets: Vec<Target>,
    phase: usize,
    entered_s: f64,
    /// Per exit of the current phase: since when its `on_feature_s` and its metric
    /// have held without a break.
    holds: Vec<[Option<f64>; 2]>,
    last_centroid: Option<[f64; 2]>,
    success_radius_m: f64,
    dt_s: f64,
    /// The marks so far, in the order made.
    pub marks: Vec<[f64; 2]>,
    /// Every change of phase so far.
    pub changes: Vec<Change>,
}

impl std::fmt::Debug for MissionState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MissionState").field("phase", &self.phase).field("marks", &self.marks).finish_non_exhaustive()
    }
}

impl MissionState {
    /// The state at the start of a run of `mission` on `field`.
    pub(crate) fn new(mission: &Mission, field: &Field, success_radius_m: f64, dt_s: f64) -> Self {
        MissionState {
            targets: mission.phases.iter().map(|p| Target::of(p.goal, field)).collect(),
            phase: 0,
            entered_s: 0.0,
            holds: Vec::new(),
            last_centroid: None,
            success_radius_m,
            dt_s,
            marks: Vec::new(),
            changes: Vec::new(),
        }
    }

    /// The current phase.
    #[must_use]
    pub fn phase(&self) -> usize {
        self.phase
    }

    /// Whether the swarm is on the feature of `target` now.
    fn on_feature(&self, target: &Target, seen: &Seen<'_>) -> bool {
        let space = seen.space;
        match target {
            Target::None => false,
            Target::Points(..) | Target::Saddles(..) => {
                self.distance(target, seen).is_some_and(|d| d <= self.radius_of(target))
            }
            Target::Contour(value, buffer, _) => seen.all(|i| (seen.values[i] - value).abs() <= *buffer),
            Target::Lines(lines, buffer) => seen.all(|i| {
                let p = space.wrap(seen.positions[i]);
                lines.iter().any(|l| l.project(p).0 <= *buffer)
            }),
        }
    }

    fn radius_of(&self, target: &Target) -> f64 {
        match target {
            Target::Saddles(_, buffer) => *buffer,
            _ => self.success_radius_m,
        }
    }

    /// `distance_to_feature_m` (see [`Measure::DistanceToFeature`]).
    fn distance(&self, target: &Target, seen: &Seen<'_>) -> Option<f64> {
        let space = seen.space;
        let nearest = |points: &[[f64; 2]], skip_marked: bool, at: [f64; 2]| {
            points
                .iter()
                .filter(|q| !skip_marked || !self.marks.iter().any(|m| dist(*m, **q, space) <= self.success_radius_m))
                .map(|q| dist(at, *q, space))
                .reduce(f64::min)
        };
        let to_lines = |lines: &[Polyline]| {
            if lines.is_empty() {
                return None;
            }
            seen.mean(|i| lines.iter().map(|l| l.project(seen.positions[i]).0).fold(f64::INFINITY, f64::min))
        };
        match target {
            Target::None => None,
            Target::Points(points, skip) => nearest(points, *skip, seen.centroid()?),
            Target::Saddles(points, _) => nearest(points, false, seen.centroid()?),
            Target::Contour(_, _, c) => to_lines(&c.components),
            Target::Lines(lines, _) => to_lines(lines),
        }
    }

    /// Checks the current phase's exit at step `k` and moves on when it holds; returns
    /// whether the phase changed.
    pub(crate) fn update(&mut self, mission: &Mission, clock: Clock, seen: &Seen<'_>) -> bool {
        let (k, time_s) = (clock.k, clock.time_s);
        let centroid = seen.centroid();
        let speed = measures::speed(self.last_centroid, centroid, seen.space, self.dt_s);
        self.last_centroid = centroid;
        let phase = &mission.phases[self.phase];
        if phase.exits.is_empty() {
            return false;
        }
        let mut holds = std::mem::take(&mut self.holds);
        let target = &self.targets[self.phase];
        let on_feature = phase.exits.iter().any(|e| e.when.on_feature_s.is_some()) && self.on_feature(target, seen);
        let reads = phase.exits.iter().any(|e| e.when.reading_above.is_some() || e.when.reading_below.is_some());
        let reading = if reads { seen.mean(|i| seen.readings[i]) } else { None };
        let measure = |m: Measure| match m {
            Measure::DistanceToFeature => self.distance(target, seen),
            Measure::Spread => centroid.and_then(|c| measures::spread(seen.positions, seen.working, seen.space, c)),
            Measure::CentroidSpeed => speed,
            Measure::DistanceToMark => centroid.and_then(|c| measures::nearest(&self.marks, c, seen.space)),
        };
        // Whole steps: a time bound is met within half a step of rounding.
        let reached = |since: f64, bound: f64| time_s - since >= bound - 0.5 * self.dt_s;
        holds.resize(phase.exits.len(), [None; 2]);
        let mut taken = None;
        for (exit, hold) in phase.exits.iter().zip(&mut holds) {
            let when = &exit.when;
            let mut done = when.after_s.is_some_and(|b| reached(self.entered_s, b));
            if let Some(bound) = when.on_feature_s {
                hold[0] = if on_feature { Some(hold[0].unwrap_or(time_s)) } else { None };
                done |= hold[0].is_some_and(|since| reached(since, bound));
            }
            done |= when.reading_above.is_some_and(|b| reading.is_some_and(|r| r >= b));
            done |= when.reading_below.is_some_and(|b| reading.is_some_and(|r| r <= b));
            if let Some(m) = when.metric {
                let holds = measure(m.measure).is_some_and(|v| if m.above { v >= m.bound } else { v <= m.bound });
                hold[1] = if holds { Some(hold[1].unwrap_or(time_s)) } else { None };
                done |= hold[1].is_some_and(|since| reached(since, m.for_s));
            }
            if done && taken.is_none() {
                taken = Some(*exit);
            }
        }
        self.holds = holds;
        let Some(exit) = taken else { return false };
        let mark = if exit.mark { centroid } else { None };
        if let Some(m) = mark {
            self.marks.push(m);
        }
        self.changes.push(Change { k, time_s, from: self.phase, to: exit.next, mark });
        self.phase = exit.next;
        self.entered_s = time_s;
        self.holds.clear();
        true
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use sans_behavior::Registry;

    use crate::{Scenario, Simulation};

    const SOURCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fields/single_source.toml");

    fn load(body: &str) -> Result<Scenario, String> {
        load_at("[[-60.0, 0.0], [-60.0, 4.0], [-56.0, 0.0]]", body)
    }

    /// Three point robots at `positions`, 2 m/s, on the single source (peak at (215, 150)).
    fn load_at(positions: &str, body: &str) -> Result<Scenario, String> {
        let text = format!(
            "name = \"unit\"\nduration_s = 20.0\ndt_s = 0.1\n[field]\npath = \"{SOURCE}\"\n[robot]\nmodel = \"point\"\n\
             [swarm]\ncount = 3\nspeed_mps = 2.0\n[initial]\nkind = \"manual\"\npositions = {positions}\n{body}"
        );
        Scenario::from_text(Path::new("unit.toml"), &text, &Registry::builtin()).map_err(|e| e.to_string())
    }

    /// The run's changes as `(step, from, to, marked)`.
    fn changes(body: &str) -> Vec<(usize, usize, usize, bool)> {
        let s = load(body).unwrap();
        let mut sim = Simulation::new(&s);
        sim.run(&mut ()).unwrap();
        sim.mission().unwrap().changes.iter().map(|c| (c.k, c.from, c.to, c.mark.is_some())).collect()
    }

    const GO: &str = "[[phase.behavior]]\nkind = \"goto\"\ngoal = [200.0, 0.0]\n";

    #[test]
    fn a_time_exit_ends_its_phase_on_the_step_it_is_due_and_phases_may_loop() {
        let body = format!(
            "[[phase]]\nname = \"a\"\n{GO}[phase.exit]\nafter_s = 0.5\n\
             [[phase]]\nname = \"b\"\n{GO}[phase.exit]\nafter_s = 1.0\nnext = \"a\"\n"
        );
        let c = changes(&body);
        // a lasts 5 steps, b 10, then a again: steps 5, 15, 20, 30, ...
        assert_eq!(&c[..4], &[(5, 0, 1, false), (15, 1, 0, false), (20, 0, 1, false), (30, 1, 0, false)]);
        assert_eq!(c.len(), 2 * 200 / 15 + 1);
    }

    #[test]
    fn the_first_exit_that_holds_is_taken_and_marks_where_it_says() {
        // The swarm walks east from -60 toward the source's peak: the reading rises.
        let s = load("").unwrap();
        let reading = |x: f64| s.field.value([x, 0.0]);
        let body = format!(
            "[[phase]]\nname = \"walk\"\n{GO}\
             [[phase.exit]]\nreading_above = {}\nmark = true\nnext = \"rest\"\n\
             [[phase.exit]]\nafter_s = 1.0\nnext = \"rest\"\n\
             [[phase]]\nname = \"rest\"\n",
            reading(-40.0)
        );
        // 1 s comes first: the time exit, no mark.
        assert_eq!(changes(&body), [(10, 0, 1, false)]);
        let late = body.replace("after_s = 1.0", "after_s = 19.0");
        let c = changes(&late);
        assert_eq!(c.len(), 1);
        let (k, _, _, marked) = c[0];
        assert!(marked);
        // The mean reading passes the bound once the centroid (x - 60 + 4/3) is about -40.
        assert!((85..=100).contains(&k), "{k}");
    }

    #[test]
    fn on_the_feature_needs_the_whole_hold_and_skips_marked_extrema() {
        // find_max climbs to the source's peak and sits there: marked after 1 s on it,
        // then the same peak no longer counts, so the second climb never ends.
        let body = "[[behavior]]\nkind = \"attract\"\n\
                    [[phase]]\nname = \"climb\"\n[[phase.behavior]]\nkind = \"find_max\"\nnormalize = true\n\
                    [phase.exit]\non_feature_s = 1.0\nmark = true\nnext = \"again\"\n\
                    [[phase]]\nname = \"again\"\n[[phase.behavior]]\nkind = \"find_max\"\nnormalize = true\n\
                    [phase.exit]\non_feature_s = 0.0\nnext = \"climb\"\n";
        let s = load_at("[[185.0, 130.0], [185.0, 134.0], [189.0, 130.0]]", body).unwrap();
        let mut sim = Simulation::new(&s);
        sim.run(&mut ()).unwrap();
        let m = sim.mission().unwrap();
        assert_eq!(m.changes.len(), 1, "{:?}", m.changes);
        // Arrived within the 20 m success radius (32 m to go at 2 m/s), then 1 s more.
        assert!((60..=160).contains(&m.changes[0].k), "{:?}", m.changes);
        let peak = s.field.global_max().at;
        let mark = m.marks[0];
        assert!((mark[0] - peak[0]).hypot(mark[1] - peak[1]) <= s.metrics.success_radius_m);
        assert_eq!(m.phase(), 1);
    }

    #[test]
    fn a_metric_exit_holds_for_its_time_and_distance_to_mark_needs_a_mark() {
        let body = format!(
            "[[phase]]\nname = \"walk\"\n{GO}[phase.exit]\n\
             metric = {{ name = \"spread_m\", below = 100.0, for_s = 2.0 }}\nnext = \"far\"\n\
             [[phase]]\nname = \"far\"\n{GO}[phase.exit]\n\
             metric = {{ name = \"distance_to_mark_m\", above = 0.0 }}\nnext = \"walk\"\n"
        );
        // The spread is always below 100 m: 2 s held, then `far` waits for a mark forever.
        assert_eq!(changes(&body), [(20, 0, 1, false)]);
        let speed = body.replace("spread_m\", below = 100.0", "centroid_speed_mps\", above = 1.9");
        // The centroid moves at 2 m/s from the first step on (sample 0 has no speed).
        assert_eq!(changes(&speed), [(21, 0, 1, false)]);
    }

    #[test]
    fn bad_missions_are_refused_naming_the_key() {
        let cases = [
            ("[[phase]]\nname = \"a\"\n[phase.exit]\nafter_s = 1.0\n", "phase[0].exit", "nowhere to go"),
            (
                "[[phase]]\n[phase.exit]\nafter_s = 1.0\nnext = \"clmb\"\n[[phase]]\nname = \"climb\"\n",
                "next",
                "did you mean `climb`",
            ),
            ("[[phase]]\nname = \"a\"\n[[phase]]\nname = \"a\"\n", "phase[1].name", "names two phases"),
            ("[[phase]]\n[phase.exit]\nnext = \"phase0\"\n", "phase[0].exit", "has no condition"),
            ("[[phase]]\n[phase.exit]\non_feature_s = 1.0\nnext = \"phase0\"\n", "on_feature_s", "seek no feature"),
            ("[[phase]]\n[phase.exit]\nafter_s = -1.0\nnext = \"phase0\"\n", "after_s", "expected seconds"),
            ("[[phase]]\n[phase.exit]\nafter_s = 99.0\nnext = \"phase0\"\n", "after_s", "duration_s = 20"),
            (
                "[[phase]]\n[phase.exit]\nmetric = { name = \"sprad_m\", below = 1.0 }\nnext = \"phase0\"\n",
                "metric.name",
                "did you mean `spread_m`",
            ),
            (
                "[[phase]]\n[phase.exit]\nmetric = { name = \"spread_m\", below = 1.0, above = 2.0 }\nnext = \"phase0\"\n",
                "metric",
                "exactly one of",
            ),
            ("[[phase]]\n[phase.exit]\nafter_s = 1.0\nnext = \"phase0\"\nmrak = true\n", "mrak", "did you mean `mark`"),
            ("[[phase]]\n[[phase.behavior]]\nkind = \"find_maxx\"\n", "kind", "did you mean `find_max`"),
        ];
        for (body, key, message) in cases {
            let err = load(body).expect_err(body);
            assert!(err.contains(key) && err.contains(message), "{body}\n=> {err}");
            assert!(err.contains("unit.toml"), "{err}");
        }
    }
}
