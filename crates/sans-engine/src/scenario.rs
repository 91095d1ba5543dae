//! Scenario files (`scenarios/*.toml`, spec/files.md): one run, read and checked.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use sans_behavior::{Configured, Goal, Registry, Space};
use sans_config::{ConfigError, Source, TableReader};
use sans_field::{Field, MAX_COORDINATE_M};
use sans_robot::{Omnibot, RobotModel};

use crate::error::ScenarioError;
use crate::initial::Initial;
use crate::mission::{self, Mission};
use crate::real_world::{self, RealWorld};

/// The most samples one run may have (`K + 1`): a typo like `dt_s = 1e-9` is an error,
/// not a run that never ends.
pub const MAX_SAMPLES: f64 = 1e9;
/// The most robots one scenario may have.
pub const MAX_ROBOTS: i64 = 100_000_000;

/// The swarm's design parameters (`[swarm]`).
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmParams {
    /// `N`.
    pub count: usize,
    /// `M_v`, the constant robot speed, m/s.
    pub speed_mps: f64,
    /// `R_s`, the communication ("sensor") range; default 150 m, the thesis GUI's.
    pub comm_range_m: f64,
    /// `R_a`, the obstacle avoidance range; default 10 m (thesis Table 4).
    pub avoid_range_m: f64,
    /// `K_o`; default 1 (the thesis's equations). The thesis's simulator used 100.
    pub avoid_gain: f64,
    /// For the collision metric only; default 0.5 m.
    pub robot_radius_m: f64,
    /// `command = "velocity"` (docs/swarm-vs-cluster.md): the behaviours' sum `V_i` is a
    /// velocity in m/s, and the robot moves along it at `min(|V_i|, M_v)`, stopping where
    /// it vanishes. The default, `"bearing"`, is model.md's: `V_i` gives the bearing only,
    /// and the speed is always `M_v`.
    pub velocity_command: bool,
}

/// What the metrics need from the scenario (`[metrics]`).
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsParams {
    /// The tail fraction of samples the steady-state error averages; default 0.1.
    pub steady_state_fraction: f64,
    /// Success radius around the extremum; default `2 * R_a`.
    pub success_radius_m: f64,
}

/// One run, fully described and checked.
#[derive(Debug)]
pub struct Scenario {
    /// `name`.
    pub name: String,
    /// `T_sim`, seconds.
    pub duration_s: f64,
    /// `dt`, seconds; default 0.01.
    pub dt_s: f64,
    /// Drives random initial conditions (and any future noise).
    pub seed: u64,
    /// The field file, as resolved.
    pub field_path: PathBuf,
    /// The field.
    pub field: Arc<Field>,
    /// `[field] record_every_s`: how often run.mcap records a field that changes in
    /// time, seconds (default 1).
    pub field_record_every_s: f64,
    /// `[swarm]`.
    pub swarm: SwarmParams,
    /// `[robot]`.
    pub robot: RobotModel,
    /// `[initial]`.
    pub initial: Initial,
    /// `[[behavior]]`, in file order (the order they are summed in); in a mission,
    /// these apply in every phase, before the phase's own.
    pub behaviors: Vec<Configured>,
    /// `[[phase]]` (docs/missions.md): empty unless the scenario is a mission.
    pub mission: Mission,
    /// `[metrics]`.
    pub metrics: MetricsParams,
    /// `[world]`: the plane, or (`wrap = true`) the field's domain as a torus.
    pub space: Space,
    /// `[sensor]`, `[actuation]`, `[comm]`, `[failures]` and `[[obstacle]]` (model.md's
    /// real world), every model off where its table is absent.
    pub world: RealWorld,
    /// `[testbed]`: the real robots `sans drive` controls, when the scenario names them.
    pub testbed: Option<Testbed>,
    /// The file it came from.
    pub source: Source,
    /// The table it was read from (overrides applied).
    pub table: toml::Table,
}

impl Scenario {
    /// Loads and checks a scenario with the built-in behaviours.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        Self::load_with(path, &Registry::builtin())
    }

    /// Loads and checks a scenario, building behaviours from `registry`.
    pub fn load_with(path: &Path, registry: &Registry) -> Result<Self, ScenarioError> {
        let source = Source::read(path)?;
        let table = source.table()?;
        Self::from_table(source, &table, registry)
    }

    /// Reads a scenario from text; `path` names it in errors and anchors its relative paths.
    pub fn from_text(path: &Path, text: &str, registry: &Registry) -> Result<Self, ScenarioError> {
        let source = Source::from_text(path, text);
        let table = source.table()?;
        Self::from_table(source, &table, registry)
    }

    /// Checks a scenario from an already parsed table (a sweep's overrides applied);
    /// errors point at `source`'s lines.
    pub fn from_table(source: Source, table: &toml::Table, registry: &Registry) -> Result<Self, ScenarioError> {
        Self::from_table_cached(source, table, registry, &FieldCache::default())
    }

    /// The scenario as testbed mode runs it, the one place the control rate becomes the
    /// step: `dt_s = 1 / rate` and `testbed.rate_hz = rate`, the rate `rate_hz` or else
    /// the `[testbed]` table's; `duration_s` replaced when given. A scenario without a
    /// `[testbed]` table keeps its `dt_s` unless a rate is given. `sans drive` and
    /// Python's ROS 2 node (`Scenario.at_control_rate`) both run what it returns.
    pub fn at_control_rate(
        &self,
        rate_hz: Option<f64>,
        duration_s: Option<f64>,
        registry: &Registry,
    ) -> Result<Scenario, ScenarioError> {
        let mut table = self.table.clone();
        if let Some(rate) = rate_hz.or(self.testbed.as_ref().map(|t| t.rate_hz)) {
            table.insert("dt_s".to_string(), toml::Value::Float(1.0 / rate));
            if let Some(toml::Value::Table(t)) = table.get_mut("testbed") {
                t.insert("rate_hz".to_string(), toml::Value::Float(rate));
            }
        }
        if let Some(d) = duration_s {
            table.insert("duration_s".to_string(), toml::Value::Float(d));
        }
        Self::from_table(self.source.clone(), &table, registry)
    }

    /// Like [`Scenario::from_table`], taking fields from `fields` so the runs of a
    /// sweep share one loaded field (and its cached extrema and contours).
    pub fn from_table_cached(
        source: Source,
        table: &toml::Table,
        registry: &Registry,
        fields: &FieldCache,
    ) -> Result<Self, ScenarioError> {
        let parsed = parse(&source, table, registry, fields)?;
        Ok(Scenario { source, table: table.clone(), ..parsed })
    }

    /// `K = round(T_sim / dt)`, halves rounded up: the number of steps.
    #[must_use]
    pub fn steps(&self) -> usize {
        steps(self.duration_s, self.dt_s)
    }

    /// The scenario as a file that stands alone: the table it was read from with the
    /// field's path made absolute, so `sans run` on it from anywhere repeats this run.
    pub fn to_standalone_toml(&self) -> String {
        let mut table = self.table.clone();
        let path = std::fs::canonicalize(&self.field_path).unwrap_or_else(|_| self.field_path.clone());
        if let Some(toml::Value::Table(field)) = table.get_mut("field") {
            field.insert("path".to_string(), toml::Value::String(path.display().to_string()));
        }
        toml::to_string(&table).unwrap_or_default()
    }

    /// The contour the first `contour` behaviour seeks: `(value, buffer)`.
    pub fn contour_goal(&self) -> Option<(f64, f64)> {
        self.goals().find_map(|g| match g {
            Goal::Contour { value, buffer } => Some((value, buffer)),
            _ => None,
        })
    }

    /// The goals of the behaviours, in scenario order: the scenario's own, then each
    /// phase's.
    pub fn goals(&self) -> impl Iterator<Item = Goal> + '_ {
        self.all_behaviors().map(|b| b.behavior.goal())
    }

    /// The behaviours that decide in `phase` (`None` outside a mission): the
    /// scenario's own, then that phase's.
    pub fn deciding(&self, phase: Option<usize>) -> impl Iterator<Item = &Configured> {
        let own = phase.and_then(|p| self.mission.phases.get(p)).map_or(&[][..], |p| &p.behaviors[..]);
        self.behaviors.iter().chain(own)
    }

    /// Every configured behaviour: the scenario's own, then each phase's.
    pub fn all_behaviors(&self) -> impl Iterator<Item = &Configured> {
        self.behaviors.iter().chain(self.mission.behaviors())
    }
}

/// A scenario as a simulation or a recorder holds it: borrowed, or shared (a controller
/// or a writer that outlives its caller's borrow, such as Python's).
#[derive(Debug, Clone)]
pub enum Held<'s> {
    /// Borrowed for the holder's life.
    Borrowed(&'s Scenario),
    /// Shared, owned with others.
    Shared(Arc<Scenario>),
}

impl std::ops::Deref for Held<'_> {
    type Target = Scenario;

    fn deref(&self) -> &Scenario {
        match self {
            Held::Borrowed(s) => s,
            Held::Shared(s) => s,
        }
    }
}

impl<'s> From<&'s Scenario> for Held<'s> {
    fn from(s: &'s Scenario) -> Self {
        Held::Borrowed(s)
    }
}

impl From<Arc<Scenario>> for Held<'static> {
    fn from(s: Arc<Scenario>) -> Self {
        Held::Shared(s)
    }
}

/// Fields loaded once and shared, keyed by their path and the keys a scenario set.
#[derive(Debug, Default)]
pub struct FieldCache(std::sync::Mutex<Vec<(FieldKey, Arc<Field>)>>);

/// A cached field's key: its file (canonical) and the keys a scenario set, written out.
type FieldKey = (PathBuf, String);

impl FieldCache {
    /// The field at `path`, loaded on first use.
    pub fn get(&self, path: &Path) -> Result<Arc<Field>, sans_field::FieldError> {
        self.get_with(path, &[], "")
    }

    /// The field at `path` with the keys `set` set otherwise ([`Field::load_with`]),
    /// loaded on first use: one field per path and set of keys.
    pub fn get_with(
        &self,
        path: &Path,
        set: &[(String, toml::Value)],
        set_by: &str,
    ) -> Result<Arc<Field>, sans_field::FieldError> {
        let file = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        let keys = set.iter().fold(String::new(), |mut out, (k, v)| {
            use std::fmt::Write as _;
            let _ = writeln!(out, "{k}={v}");
            out
        });
        let key = (file, keys);
        let mut cache = self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some((_, f)) = cache.iter().find(|(k, _)| *k == key) {
            return Ok(Arc::clone(f));
        }
        let field = Arc::new(Field::load_with(path, set, set_by)?);
        cache.push((key, Arc::clone(&field)));
        Ok(field)
    }
}

fn steps(duration_s: f64, dt_s: f64) -> usize {
    // f64::round rounds halves away from zero, i.e. up for these positive ratios.
    (duration_s / dt_s).round() as usize
}

/// `duration_s` and `dt_s`: at least one step, at most [`MAX_SAMPLES`] samples.
fn read_times(r: &mut TableReader<'_>) -> Result<(f64, f64), ScenarioError> {
    let duration_s = r.positive("duration_s", None)?;
    let dt_s = r.positive("dt_s", Some(0.01))?;
    if dt_s > duration_s {
        return Err(r
            .error(
                "dt_s",
                format!(
                    "expected a step no longer than duration_s = {}, found {}",
                    sans_config::shown(duration_s),
                    sans_config::shown(dt_s)
                ),
            )
            .into());
    }
    if duration_s / dt_s + 1.0 > MAX_SAMPLES {
        return Err(r
            .error(
                "dt_s",
                format!(
                    "duration_s / dt_s = {} steps is more than the {MAX_SAMPLES} a run may have",
                    duration_s / dt_s
                ),
            )
            .into());
    }
    Ok((duration_s, dt_s))
}

/// The top-level keys of a scenario, checked one by one.
fn parse(
    source: &Source,
    table: &toml::Table,
    registry: &Registry,
    fields: &FieldCache,
) -> Result<Scenario, ScenarioError> {
    let mut r = source.reader(table);
    if table.contains_key("sweep") {
        return Err(r.error("sweep", "this is a sweep file (it has a [sweep] table): run it with `sans sweep`").into());
    }
    let name = r.string("name")?.unwrap_or("scenario").to_string();
    let (duration_s, dt_s) = read_times(&mut r)?;
    let seed = r.count("seed", 0, Some(0))? as u64;

    let mut field_t = r
        .table("field")?
        .ok_or_else(|| r.table_error("missing table [field]: expected `path = \"../fields/NAME.toml\"`"))?;
    let written = field_t.req_string("path")?;
    let field_path = source.resolve(Path::new(written));
    if !field_path.exists() {
        return Err(field_t.error("path", format!("field file {} does not exist", field_path.display())).into());
    }
    if !field_path.is_file() {
        return Err(field_t
            .error(
                "path",
                format!("expected a field file (TOML), found a folder or a device: {}", field_path.display()),
            )
            .into());
    }
    let field_record_every_s = field_t.positive("record_every_s", Some(1.0))?;
    // `set`: keys of the field file set otherwise (docs/files.md), as a sweep varies them.
    let set: Vec<(String, toml::Value)> = match field_t.raw("set") {
        None => Vec::new(),
        Some(toml::Value::Table(t)) => t.iter().map(|(k, v)| (k.clone(), v.clone())).collect(),
        Some(other) => {
            return Err(field_t
                .error("set", format!("expected a table of the field file's keys and values (`set = {{ \"term[0].velocity_mps\" = [1.0, 0.0] }}`), found {}", other.type_str()))
                .into());
        }
    };
    field_t.finish()?;
    let set_by = format!("{} [field] set", source.path().display());
    let field = fields.get_with(&field_path, &set, &set_by)?;

    let mut swarm_t = r
        .table("swarm")?
        .ok_or_else(|| r.table_error("missing table [swarm]: expected at least `count` and `speed_mps`"))?;
    let swarm = read_swarm(&mut swarm_t)?;
    swarm_t.finish()?;

    let robot = match r.table("robot")? {
        Some(mut t) => {
            let m = read_robot(&mut t, source)?;
            t.finish()?;
            m
        }
        None => RobotModel::Omnibot(Omnibot::new(0.03, 0.1, 1.0, None, false).expect("the default omnibot is regular")),
    };

    let initial = match r.table("initial")? {
        Some(mut t) => {
            let i = read_initial(&mut t, swarm.count)?;
            t.finish()?;
            i
        }
        None => Initial::default(),
    };

    let (behaviors, mission) = read_behaviors(&mut r, registry, &swarm, duration_s)?;

    let metrics = match r.table("metrics")? {
        Some(mut t) => {
            let m = read_metrics(&mut t, &swarm)?;
            t.finish()?;
            m
        }
        None => MetricsParams { steady_state_fraction: 0.1, success_radius_m: 2.0 * swarm.avoid_range_m },
    };
    let space = read_space(&mut r, field.domain())?;
    let world = real_world::read(&mut r, swarm.count)?;
    let testbed = read_testbed_table(&mut r, swarm.count, dt_s, duration_s)?;
    if !world.obstacles.is_empty() {
        check_starts(&r, &initial, &world, swarm.count, seed, field.domain())?;
    }
    r.finish()?;
    Ok(Scenario {
        name,
        duration_s,
        dt_s,
        seed,
        field_path,
        field,
        field_record_every_s,
        swarm,
        robot,
        initial,
        behaviors,
        mission,
        metrics,
        space,
        world,
        testbed,
        source: source.clone(),
        table: toml::Table::new(),
    })
}

/// `[[behavior]]` and a mission's `[[phase]]`s, each behaviour then checked that it can
/// run on this swarm ([`sans_behavior::Describe::check_swarm`]), its error naming its
/// table's key.
fn read_behaviors(
    r: &mut TableReader<'_>,
    registry: &Registry,
    swarm: &SwarmParams,
    duration_s: f64,
) -> Result<(Vec<Configured>, Mission), ConfigError> {
    let behaviors = r.tables("behavior")?.into_iter().map(|t| registry.build(t)).collect::<Result<Vec<_>, _>>()?;
    let base = mission::first_goal(&behaviors).unwrap_or(Goal::None);
    let mission = mission::read(r, registry, base, duration_s)?;
    let tables = (0..behaviors.len()).map(|i| format!("behavior[{i}]"));
    let phase_tables = mission
        .phases
        .iter()
        .enumerate()
        .flat_map(|(p, phase)| (0..phase.behaviors.len()).map(move |i| format!("phase[{p}].behavior[{i}]")));
    for (table, b) in tables.chain(phase_tables).zip(behaviors.iter().chain(mission.behaviors())) {
        let facts = sans_behavior::SwarmFacts {
            robots: swarm.count,
            velocity_command: swarm.velocity_command,
            comm_range_m: swarm.comm_range_m,
            speed_mps: swarm.speed_mps,
        };
        if let Err((key, message)) = b.behavior.check_swarm(&facts) {
            return Err(r.error(&format!("{table}.{key}"), message));
        }
    }
    Ok((behaviors, mission))
}

/// `[testbed]` (files.md): the robots `sans drive` reaches through ROS 2, and the loop's
/// timing and safety limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Testbed {
    /// Each robot's name, in robot order (`{robot}` in the topics).
    pub robots: Vec<String>,
    /// The topic of each robot's pose (`geometry_msgs/msg/PoseStamped`).
    pub pose_topic: String,
    /// The topic of each robot's reading (`std_msgs/msg/Float64`).
    pub reading_topic: String,
    /// The topic of each robot's command (`geometry_msgs/msg/Twist`, body frame).
    pub command_topic: String,
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// The control rate, Hz (default `1 / dt_s`).
    pub rate_hz: f64,
    /// Data older than this (by when it was received) is not fresh, seconds.
    pub timeout_s: f64,
    /// Each command's speed is at most this, m/s (default the swarm's speed).
    pub max_speed_mps: Option<f64>,
}

/// A ROS 2 name: letters, digits and underscores, not starting with a digit.
fn ros_name_problem(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("is empty")
    } else if name.starts_with(|c: char| c.is_ascii_digit()) {
        Some("starts with a digit")
    } else if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        Some("has a character other than a letter, a digit or `_`")
    } else {
        None
    }
}

fn read_testbed_table(
    r: &mut TableReader<'_>,
    count: usize,
    dt_s: f64,
    duration_s: f64,
) -> Result<Option<Testbed>, ConfigError> {
    let Some(mut t) = r.table("testbed")? else { return Ok(None) };
    let tb = read_testbed(&mut t, count, dt_s, duration_s)?;
    t.finish()?;
    Ok(Some(tb))
}

/// The longest topic name ROS 2 takes (rmw's `RMW_TOPIC_MAX_NAME_LENGTH`).
pub const ROS_TOPIC_MAX_LENGTH: usize = 247;

/// The shortest and the longest `[testbed] timeout_s`, seconds.
pub const MIN_TIMEOUT_S: f64 = 0.01;
/// See [`MIN_TIMEOUT_S`].
pub const MAX_TIMEOUT_S: f64 = 3600.0;

/// The `[testbed]` topic templates, `pose_topic`, `reading_topic` and `command_topic`:
/// each absolute, with `{robot}` one whole segment, no topic longer than ROS 2 takes,
/// and no two robots' topics alike.
fn read_topics(t: &mut TableReader<'_>, robots: &[String]) -> Result<[String; 3], ConfigError> {
    let longest = robots.iter().map(String::len).max().unwrap_or(0);
    let mut topic = |key: &str, default: &str| -> Result<String, ConfigError> {
        let topic = t.string(key)?.unwrap_or(default).to_string();
        // `{robot}` is one whole segment, once: the drive subscribes with `*` in its
        // place, which Zenoh takes only as a whole segment.
        let parts: Vec<&str> = topic.strip_prefix('/').map_or(Vec::new(), |rest| rest.split('/').collect());
        let ok = !parts.is_empty()
            && parts.iter().filter(|p| **p == "{robot}").count() == 1
            && parts.iter().all(|p| *p == "{robot}" || ros_name_problem(p).is_none());
        if !ok {
            return Err(t.error(
                key,
                format!(
                    "expected an absolute ROS 2 topic with `{{robot}}` as one whole segment, such as `{default}`, found `{topic}`"
                ),
            ));
        }
        let length = topic.len() - "{robot}".len() + longest;
        if length > ROS_TOPIC_MAX_LENGTH {
            return Err(t.error(
                key,
                format!("expected topics of at most {ROS_TOPIC_MAX_LENGTH} characters (ROS 2's limit), and the longest robot name makes one of {length}"),
            ));
        }
        Ok(topic)
    };
    let pose_topic = topic("pose_topic", "/{robot}/pose")?;
    let reading_topic = topic("reading_topic", "/{robot}/reading")?;
    let command_topic = topic("command_topic", "/{robot}/cmd_vel")?;
    // Every robot's three topics are topics of their own: one topic with two types, or
    // two robots on one topic, would cross their messages.
    let mut topics = std::collections::HashMap::new();
    for (key, template) in
        [("pose_topic", &pose_topic), ("reading_topic", &reading_topic), ("command_topic", &command_topic)]
    {
        for name in robots {
            let expanded = template.replace("{robot}", name);
            if let Some((other_key, other)) = topics.insert(expanded.clone(), (key, name.clone())) {
                return Err(t.error(
                    key,
                    format!("gives robot `{name}` the topic `{expanded}`, which {other_key} gives robot `{other}`: every robot's three topics must differ from all others"),
                ));
            }
        }
    }
    Ok([pose_topic, reading_topic, command_topic])
}

fn read_testbed(t: &mut TableReader<'_>, count: usize, dt_s: f64, duration_s: f64) -> Result<Testbed, ConfigError> {
    let robots: Vec<String> = match t.raw("robots") {
        Some(toml::Value::Array(items)) => items
            .iter()
            .map(|v| v.as_str().map(str::to_string).ok_or_else(|| t.error("robots", "expected a list of robot names")))
            .collect::<Result<_, _>>()?,
        Some(_) => return Err(t.error("robots", "expected a list of robot names")),
        None => {
            return Err(t.table_error(format!("missing key `{}`: expected one name per robot", t.path_of("robots"))));
        }
    };
    if robots.len() != count {
        return Err(t.error("robots", format!("expected swarm.count = {count} names, found {}", robots.len())));
    }
    let mut seen = std::collections::HashSet::new();
    for (i, name) in robots.iter().enumerate() {
        if let Some(problem) = ros_name_problem(name) {
            return Err(t.error(
                "robots",
                format!("robot {i}'s name `{name}` {problem} (a ROS 2 name is letters, digits and `_`)"),
            ));
        }
        if !seen.insert(name) {
            return Err(t.error("robots", format!("`{name}` names two robots")));
        }
    }
    let [pose_topic, reading_topic, command_topic] = read_topics(t, &robots)?;
    let domain_id = t.count("domain_id", 0, Some(0))?;
    if domain_id > 232 {
        return Err(t.error("domain_id", format!("expected a ROS domain id from 0 to 232, found {domain_id}")));
    }
    let rate_hz = t.positive("rate_hz", Some(1.0 / dt_s))?;
    if rate_hz > 1000.0 {
        return Err(t.error("rate_hz", format!("expected at most 1000 Hz, found {}", sans_config::shown(rate_hz))));
    }
    // The control period becomes the run's dt_s: at least one step in the run.
    if rate_hz * duration_s < 1.0 {
        return Err(t.error(
            "rate_hz",
            format!(
                "expected at least one control step in duration_s = {duration_s} s, that is at least {} Hz, found {}",
                sans_config::shown(1.0 / duration_s),
                sans_config::shown(rate_hz)
            ),
        ));
    }
    let timeout_s = t.positive("timeout_s", Some(0.5))?;
    // Data must be able to be fresh (no motion capture or sensor publishes faster than
    // every 10 ms), and stale within the hour.
    if !(MIN_TIMEOUT_S..=MAX_TIMEOUT_S).contains(&timeout_s) {
        return Err(t.error(
            "timeout_s",
            format!(
                "expected seconds from {MIN_TIMEOUT_S} to {MAX_TIMEOUT_S}, found {}",
                sans_config::shown(timeout_s)
            ),
        ));
    }
    let max_speed_mps = match t.f64("max_speed_mps")? {
        Some(v) if v <= 0.0 => {
            return Err(t.error("max_speed_mps", format!("expected a number greater than 0, found {v}")));
        }
        v => v,
    };
    Ok(Testbed {
        robots,
        pose_topic,
        reading_topic,
        command_topic,
        domain_id: domain_id as u32,
        rate_hz,
        timeout_s,
        max_speed_mps,
    })
}

/// `[world]`: the plane, or the field's domain as a torus.
fn read_space(r: &mut TableReader<'_>, domain: &sans_field::Domain) -> Result<Space, ConfigError> {
    match r.table("world")? {
        Some(mut t) => {
            let wrap = t.bool_or("wrap", false)?;
            t.finish()?;
            Ok(if wrap { torus(domain) } else { Space::Plane })
        }
        None => Ok(Space::Plane),
    }
}

/// The field's domain with opposite edges joined.
fn torus(domain: &sans_field::Domain) -> Space {
    Space::Torus { x0: domain.xmin, y0: domain.ymin, width: domain.width(), height: domain.height() }
}

fn read_swarm(t: &mut TableReader<'_>) -> Result<SwarmParams, ConfigError> {
    let count = t.count("count", 1, None)?;
    if count > MAX_ROBOTS {
        return Err(t.error("count", format!("expected at most {MAX_ROBOTS} robots, found {count}")));
    }
    Ok(SwarmParams {
        count: count as usize,
        speed_mps: t.positive("speed_mps", None)?,
        comm_range_m: t.positive("comm_range_m", Some(150.0))?,
        avoid_range_m: t.positive("avoid_range_m", Some(10.0))?,
        avoid_gain: t.non_negative("avoid_gain", 1.0)?,
        robot_radius_m: t.non_negative("robot_radius_m", 0.5)?,
        velocity_command: t.choice("command", &["bearing", "velocity"], "bearing")? == "velocity",
    })
}

/// The `[robot]` keys of the omnibot's wheels, which a point robot refuses.
const WHEEL_KEYS: [&str; 4] = ["wheel_radius_m", "wheel_base_m", "wheel_tau_s", "wheel_max_radps"];

fn read_robot(t: &mut TableReader<'_>, source: &Source) -> Result<RobotModel, ScenarioError> {
    let model = t.choice("model", &["point", "omnibot"], "omnibot")?;
    if model == "point"
        && let Some(key) = WHEEL_KEYS.iter().find(|k| t.raw_value(k).is_some())
    {
        return Err(t.error(key, "a point robot has no wheels: drop the key, or set model = \"omnibot\"").into());
    }
    let r = t.positive("wheel_radius_m", Some(0.03))?;
    let l = t.positive("wheel_base_m", Some(0.1))?;
    let tau = t.positive("wheel_tau_s", Some(1.0))?;
    let w_max = match t.f64("wheel_max_radps")? {
        Some(w) if w <= 0.0 => {
            return Err(t.error("wheel_max_radps", format!("expected a number greater than 0, found {w}")).into());
        }
        w => w,
    };
    let start_at_speed = t.bool_or("start_at_speed", false)?;
    if model == "point" {
        return Ok(RobotModel::Point);
    }
    Omnibot::new(r, l, tau, w_max, start_at_speed)
        .map(RobotModel::Omnibot)
        .map_err(|e| ScenarioError::Robot { path: source.path().display().to_string(), source: e })
}

/// An error unless every coordinate is within [`MAX_COORDINATE_M`] (squared distances
/// between such starts stay finite).
pub(crate) fn within_world(t: &TableReader<'_>, key: &str, coordinates: &[f64]) -> Result<(), ConfigError> {
    match coordinates.iter().find(|c| !sans_field::within(**c, MAX_COORDINATE_M)) {
        Some(c) => Err(t.error(
            key,
            format!("expected starts within +-{MAX_COORDINATE_M:e} m of the origin (distances must stay finite), found a coordinate of {c:?}"),
        )),
        None => Ok(()),
    }
}

fn read_initial(t: &mut TableReader<'_>, count: usize) -> Result<Initial, ConfigError> {
    match t.choice("kind", &["circle", "manual", "random"], "circle")? {
        "circle" => {
            let radius_m = t.non_negative("radius_m", 5.0)?;
            let center = t.array("center")?.unwrap_or([5.0, 5.0]);
            within_world(t, "center", &center)?;
            let reach = [center[0].abs() + radius_m, center[1].abs() + radius_m];
            within_world(t, if t.raw_value("radius_m").is_some() { "radius_m" } else { "center" }, &reach)?;
            Ok(Initial::Circle { radius_m, center, rotation_rad: t.f64_or("rotation_rad", 0.0)? })
        }
        "manual" => {
            let positions = t.points("positions")?.ok_or_else(|| {
                t.table_error(format!("missing key `{}`: expected {count} [x, y] pairs", t.path_of("positions")))
            })?;
            if positions.len() != count {
                return Err(t.error(
                    "positions",
                    format!("expected exactly swarm.count = {count} positions, found {}", positions.len()),
                ));
            }
            within_world(t, "positions", &positions.concat())?;
            let headings_rad = t.list("headings_rad")?;
            if let Some(h) = &headings_rad
                && h.len() != count
            {
                {
                    return Err(t.error(
                        "headings_rad",
                        format!("expected exactly swarm.count = {count} headings, found {}", h.len()),
                    ));
                }
            }
            Ok(Initial::Manual { positions, headings_rad })
        }
        _ => {
            let area = t.array::<4>("box")?;
            if let Some(b) = &area {
                within_world(t, "box", b)?;
            }
            if let Some([xmin, xmax, ymin, ymax]) = area
                && (xmax < xmin || ymax < ymin)
            {
                {
                    return Err(t.error("box", "expected [xmin, xmax, ymin, ymax] with xmin <= xmax and ymin <= ymax"));
                }
            }
            Ok(Initial::Random { area })
        }
    }
}

/// A circle or manual start inside an obstacle is an error (a random start redraws);
/// a random start that cannot get out of them in its stream's draws is one too.
fn check_starts(
    r: &TableReader<'_>,
    initial: &Initial,
    world: &RealWorld,
    count: usize,
    seed: u64,
    domain: &sans_field::Domain,
) -> Result<(), ConfigError> {
    if world.obstacles.is_empty() {
        return Ok(()); // nothing to land in (and a large swarm is not placed twice)
    }
    let placed = initial.place_outside(count, seed, domain, &world.obstacles);
    let inside = |p: [f64; 2]| world.obstacles.iter().position(|o| o.contains(p));
    let (key, what) = match initial {
        Initial::Circle { .. } => ("initial", "the circle start"),
        Initial::Manual { .. } => ("initial.positions", "the manual start"),
        Initial::Random { .. } => ("initial", "the random start"),
    };
    match placed {
        Ok((positions, _)) => match positions.iter().enumerate().find_map(|(i, p)| inside(*p).map(|o| (i, o))) {
            Some((i, o)) => Err(r.error(key, format!("{what} puts robot {i} inside obstacle[{o}]"))),
            None => Ok(()),
        },
        Err(i) => Err(r.error(
            key,
            format!("robot {i} of the random start could not be placed outside the obstacles in its stream's draws: they cover most of its box"),
        )),
    }
}

fn read_metrics(t: &mut TableReader<'_>, swarm: &SwarmParams) -> Result<MetricsParams, ConfigError> {
    let fraction = t.positive("steady_state_fraction", Some(0.1))?;
    if fraction > 1.0 {
        return Err(t.error("steady_state_fraction", format!("expected a fraction in (0, 1], found {fraction}")));
    }
    Ok(MetricsParams {
        steady_state_fraction: fraction,
        success_radius_m: t.positive("success_radius_m", Some(2.0 * swarm.avoid_range_m))?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_round_halves_up() {
        assert_eq!(steps(30.0, 0.01), 3000);
        assert_eq!(steps(2.5, 1.0), 3);
        assert_eq!(steps(1.0, 0.3), 3);
    }
}
