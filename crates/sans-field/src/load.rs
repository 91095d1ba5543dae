//! Reading `fields/*.toml`.

use std::path::Path;

use sans_config::{Source, TableReader};

use crate::FieldError;
use crate::expr::Expr;
use crate::extrema::Extremum;
use crate::field::{Domain, Field, FieldKind};
use crate::grid::Grid;
use crate::plume::{Current, MAX_PLUME_NODES, MAX_PLUME_SUBSTEPS, Plume, PlumeSpec};
use crate::terms::{Change, Crest, Envelope, Motion, Ridge, Strength, Term};

/// The term kinds a field file may use.
pub const TERM_KINDS: [&str; 6] = ["gaussian", "mound", "paraboloid", "plane", "ridge", "expr"];

impl Field {
    /// Loads a field file; every problem names the file, the line and the key.
    pub fn load(path: &Path) -> Result<Self, FieldError> {
        let source = Source::read(path)?;
        Self::from_source(&source)
    }

    /// Loads a field file with some of its keys set otherwise (a scenario's `[field]
    /// set`: dotted keys of the field file, such as `term[0].velocity_mps`, and their
    /// values), as though the file said so; `set_by` names where they were set.
    pub fn load_with(path: &Path, set: &[(String, toml::Value)], set_by: &str) -> Result<Self, FieldError> {
        let source = Source::read(path)?;
        Self::from_source_with(&source, set, set_by)
    }

    /// Reads a field from a source already in memory.
    pub fn from_source(source: &Source) -> Result<Self, FieldError> {
        Self::from_source_with(source, &[], "")
    }

    /// [`Field::from_source`] with keys set otherwise ([`Field::load_with`]).
    pub fn from_source_with(source: &Source, set: &[(String, toml::Value)], set_by: &str) -> Result<Self, FieldError> {
        let mut table = source.table()?;
        for (key, value) in set {
            sans_config::set_key(&mut table, key, value.clone())
                .map_err(|e| source.error(key, format!("{e} (set by {set_by})")))?;
        }
        Self::from_table(source, &table).map_err(|e| match e {
            // A key the scenario set is named as set there.
            FieldError::Config(mut c) if c.key.as_ref().is_some_and(|k| set.iter().any(|(s, _)| s == k)) => {
                c.message = format!("{} (set by {set_by})", c.message);
                FieldError::Config(c)
            }
            e => e,
        })
    }

    fn from_table(source: &Source, table: &toml::Table) -> Result<Self, FieldError> {
        let mut r = source.reader(table);
        let name = r.string("name")?.unwrap_or("field").to_string();
        let [xmin, xmax, ymin, ymax] = r.req_array::<4>("domain")?;
        if xmax <= xmin || ymax <= ymin {
            return Err(r.error("domain", format!("expected [xmin, xmax, ymin, ymax] with xmin < xmax and ymin < ymax, found [{xmin}, {xmax}, {ymin}, {ymax}]")).into());
        }
        if [xmin, xmax, ymin, ymax].iter().any(|b| !within(*b, MAX_COORDINATE_M)) {
            return Err(r
                .error("domain", format!("expected bounds within +-{MAX_COORDINATE_M:e} m (distances in it must stay finite), found [{xmin:?}, {xmax:?}, {ymin:?}, {ymax:?}]"))
                .into());
        }
        let domain = Domain { xmin, xmax, ymin, ymax };
        let offset = r.f64_or("offset", 0.0)?;
        if !within(offset, MAX_ABS_VALUE) {
            return Err(r
                .error("offset", format!("expected a value within +-{MAX_ABS_VALUE:e}, found {offset:?}"))
                .into());
        }
        let terms = r.tables("term")?;
        let grid = r.table("grid")?;
        let plume_table = r.table("plume")?;
        let mut changes = Vec::new();
        let (mut frames, mut frame_dt_s) = (Vec::new(), 0.0);
        let mut plume = None;
        let mut whole_nodes = None;
        let kind = match (terms.is_empty(), grid, plume_table) {
            (false, Some(_), _) => {
                return Err(r.error("grid", "a field has either [[term]] tables or a [grid] table, not both").into());
            }
            (_, Some(_), Some(_)) | (false, None, Some(_)) => {
                return Err(r
                    .error("plume", "a field is one of [[term]] tables, a [grid] table or a [plume] table")
                    .into());
            }
            (true, None, None) => {
                return Err(r
                    .table_error("expected at least one [[term]] table, a [grid] table or a [plume] table")
                    .into());
            }
            (true, None, Some(p)) => {
                let solved = Plume::new(read_plume(p, &domain)?, domain);
                let first = solved.frame(0);
                plume = Some(solved);
                FieldKind::Grid((*first).clone())
            }
            (true, Some(g), None) => {
                let (grids, dt) = read_grid(g)?;
                frame_dt_s = dt;
                frames = grids;
                FieldKind::Grid(frames[0].clone())
            }
            (false, None, None) => {
                // The whole field's value and gradient at each node, summed from its
                // terms' as `Field::value_and_gradient` sums them (from the offset, term
                // by term), so with its bits; each term's nodes dropped once added.
                let mut sums = vec![(offset, [0.0, 0.0]); crate::extrema::COARSE * crate::extrema::COARSE];
                let mut read = Vec::with_capacity(terms.len());
                for t in terms {
                    let (term, change, nodes) = read_term(t, &domain)?;
                    for ((v, g), (tv, tg)) in sums.iter_mut().zip(&nodes) {
                        *v += tv;
                        g[0] += tg[0];
                        g[1] += tg[1];
                    }
                    read.push((term, change));
                }
                whole_nodes = Some(sums);
                changes = read.iter().map(|(_, c)| c.clone()).collect();
                FieldKind::Terms(read.into_iter().map(|(t, _)| t).collect())
            }
        };
        // The whole field too: terms that are each finite can still overflow together.
        let whole = Field::new("", domain, offset, kind);
        let nodes = whole_nodes.unwrap_or_else(|| on_coarse_nodes(&domain, |p| whole.value_and_gradient(p)));
        if let Some(bad) = first_bad_node(&domain, &nodes) {
            return Err(r.table_error(format!("the field {bad}")).into());
        }
        let kind = whole.into_kind();
        let global_max = r.table("global_max")?.map(read_extremum).transpose()?;
        let global_min = r.table("global_min")?.map(read_extremum).transpose()?;
        r.finish()?;
        let mut field = Field::new(name, domain, offset, kind)
            .with_changes(changes)
            .with_frames(frames, frame_dt_s)
            .with_coarse_values(nodes.into_iter().map(|(v, _)| v).collect());
        if let Some(plume) = plume {
            field = field.with_plume(plume);
        }
        if field.changes_in_time() && (global_max.is_some() || global_min.is_some()) {
            let key = if global_max.is_some() { "global_max" } else { "global_min" };
            return Err(source
                .reader(table)
                .error(key, "a field that changes in time has no fixed extremum: leave it out (SANS finds the extrema at each time)")
                .into());
        }
        if let Some(m) = global_max {
            field = field.with_global_max(m);
        }
        if let Some(m) = global_min {
            field = field.with_global_min(m);
        }
        Ok(field)
    }
}

fn read_extremum(mut r: TableReader<'_>) -> Result<Extremum, FieldError> {
    let value = r.req_f64("value")?;
    let at = r.req_array::<2>("at")?;
    r.finish()?;
    Ok(Extremum { value, at })
}

/// The most frames a grid in time may have.
pub const MAX_FRAMES: usize = 10_000;

/// A `[grid]` table: one grid (`path`), or frames in time (`frames`, `frame_dt_s`), with
/// the time between frames (0 for one grid).
fn read_grid(mut r: TableReader<'_>) -> Result<(Vec<Grid>, f64), FieldError> {
    let frames = r.strings("frames", "a grid file")?;
    if let Some(written) = r.string("netcdf")? {
        if frames.is_some() || r.raw_value("path").is_some() {
            let key = if frames.is_some() { "frames" } else { "path" };
            return Err(r.error(key, "a grid is one of `path`, `frames` or `netcdf`").into());
        }
        let variable = r.req_string("variable")?;
        let path = r.source().resolve(Path::new(written));
        if !path.exists() {
            return Err(r.error("netcdf", format!("NetCDF file {} does not exist", path.display())).into());
        }
        let grids = Grid::read_netcdf(&path, variable).map_err(|e| named_at(&r, "netcdf", e))?;
        let frame_dt_s = if grids.len() > 1 { r.positive("frame_dt_s", None)? } else { 0.0 };
        if grids.len() > MAX_FRAMES {
            return Err(r
                .error("netcdf", format!("expected at most {MAX_FRAMES} frames, found {}", grids.len()))
                .into());
        }
        r.finish()?;
        return Ok((grids, frame_dt_s));
    }
    let written = match (&frames, r.string("path")?) {
        (Some(_), Some(_)) => {
            return Err(r.error("frames", "a grid is one file (`path`) or frames in time (`frames`), not both").into());
        }
        (None, None) => {
            return Err(r.table_error(format!("missing key `{}`: expected a grid file", r.path_of("path"))).into());
        }
        (None, Some(p)) => vec![p],
        (Some(paths), None) => {
            if paths.is_empty() || paths.len() > MAX_FRAMES {
                return Err(r
                    .error("frames", format!("expected 1 to {MAX_FRAMES} frames, found {}", paths.len()))
                    .into());
            }
            paths.clone()
        }
    };
    let frame_dt_s = if frames.is_some() { r.positive("frame_dt_s", None)? } else { 0.0 };
    let is_png = |p: &Path| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let paths: Vec<std::path::PathBuf> = written.iter().map(|w| r.source().resolve(Path::new(w))).collect();
    let bounds = if paths.iter().any(|p| is_png(p)) {
        let min = r.req_f64("min")?;
        let max = r.req_f64("max")?;
        for (key, v) in [("min", min), ("max", max)] {
            if !within(v, MAX_ABS_VALUE) {
                return Err(r.error(key, format!("expected a value within +-{MAX_ABS_VALUE:e}, found {v:?}")).into());
            }
        }
        Some((min, max))
    } else {
        // A CSV holds the values themselves: `min` and `max` (black and white) are a PNG's.
        if let Some(key) = ["min", "max"].into_iter().find(|k| r.raw_value(k).is_some()) {
            return Err(r
                .error(
                    key,
                    "`min` and `max` are for PNG grids only (black and white): a CSV grid holds the values themselves",
                )
                .into());
        }
        None
    };
    let key = if frames.is_some() { "frames" } else { "path" };
    let mut grids: Vec<Grid> = Vec::with_capacity(paths.len());
    for (i, path) in paths.iter().enumerate() {
        if !path.exists() {
            return Err(r.error(key, format!("grid file {} does not exist", path.display())).into());
        }
        let grid = match bounds {
            Some((min, max)) if is_png(path) => Grid::read_png(path, min, max),
            _ => Grid::read_csv(path),
        };
        let named_by = if frames.is_some() { format!("frames[{i}]") } else { key.to_string() };
        let grid = grid.map_err(|e| named_at(&r, &named_by, e))?;
        if let Some(first) = grids.first()
            && (grid.nx(), grid.ny()) != (first.nx(), first.ny())
        {
            return Err(r
                .error(
                    &format!("frames[{i}]"),
                    format!(
                        "frame {i} ({}) is {} by {} nodes, the first {} by {}: expected every frame on the same nodes",
                        path.display(),
                        grid.nx(),
                        grid.ny(),
                        first.nx(),
                        first.ny()
                    ),
                )
                .into());
        }
        grids.push(grid);
    }
    r.finish()?;
    Ok((grids, frame_dt_s))
}

/// The longest a plume may have been released at `t = 0`, s (a day).
pub const MAX_PLUME_START_S: f64 = 86_400.0;

/// A `[plume]` table (docs/fields-in-time.md).
fn read_plume(mut r: TableReader<'_>, domain: &Domain) -> Result<PlumeSpec, FieldError> {
    let source = r.req_array::<2>("source")?;
    if !domain.contains(source) {
        return Err(r
            .error("source", format!("expected a point inside the domain, found [{}, {}]", source[0], source[1]))
            .into());
    }
    let rate = r.positive("rate", None)?;
    if !within(rate, MAX_ABS_VALUE) {
        return Err(r.error("rate", format!("expected a rate within {MAX_ABS_VALUE:e}, found {rate:?}")).into());
    }
    let uniform = r.array::<2>("current_mps")?;
    let gridded = (r.string("current_u")?, r.string("current_v")?);
    let current = match (uniform, gridded) {
        (Some(_), (Some(_), _) | (_, Some(_))) => {
            return Err(r
                .error("current_mps", "a current is `current_mps` or the grids `current_u` and `current_v`, not both")
                .into());
        }
        (Some(u), (None, None)) => Current::Uniform(u),
        (None, (None, None)) => Current::Uniform([0.0, 0.0]),
        (None, (Some(u), Some(v))) => {
            let read = |key: &str, written: &str| -> Result<Grid, FieldError> {
                let path = r.source().resolve(Path::new(written));
                if !path.exists() {
                    return Err(r.error(key, format!("grid file {} does not exist", path.display())).into());
                }
                Grid::read_csv(&path).map_err(|e| named_at(&r, key, e))
            };
            Current::Gridded { u: read("current_u", u)?, v: read("current_v", v)? }
        }
        (None, (Some(_), None)) => {
            return Err(r
                .table_error(format!(
                    "missing key `{}`: a gridded current needs both `current_u` and `current_v`",
                    r.path_of("current_v")
                ))
                .into());
        }
        (None, (None, Some(_))) => {
            return Err(r
                .table_error(format!(
                    "missing key `{}`: a gridded current needs both `current_u` and `current_v`",
                    r.path_of("current_u")
                ))
                .into());
        }
    };
    let speed_bound = 1e6;
    let fastest = match &current {
        Current::Uniform(u) => u[0].abs().max(u[1].abs()),
        Current::Gridded { u, v } => u.max_abs().max(v.max_abs()),
    };
    if fastest > speed_bound {
        let key = if matches!(current, Current::Uniform(_)) { "current_mps" } else { "current_u" };
        return Err(r
            .error(key, format!("expected a current of at most {speed_bound:e} m/s, found {fastest:e}"))
            .into());
    }
    let diffusivity_m2ps = r.non_negative("diffusivity_m2ps", 0.0)?;
    let decay_per_s = r.non_negative("decay_per_s", 0.0)?;
    let nodes = r.req_array::<2>("nodes")?;
    if nodes.iter().any(|n| n.fract() != 0.0 || *n < 3.0) || nodes[0] * nodes[1] > MAX_PLUME_NODES as f64 {
        return Err(r
            .error("nodes", format!("expected two whole numbers of nodes, each at least 3, at most {MAX_PLUME_NODES} in all, found [{}, {}]", nodes[0], nodes[1]))
            .into());
    }
    let frame_dt_s = r.positive("frame_dt_s", Some(1.0))?;
    let start_s = r.non_negative("start_s", 0.0)?;
    if start_s > MAX_PLUME_START_S {
        return Err(r.error("start_s", format!("expected at most {MAX_PLUME_START_S} s, found {start_s}")).into());
    }
    let spec = PlumeSpec {
        source,
        rate,
        current,
        diffusivity_m2ps,
        decay_per_s,
        nodes: [nodes[0] as usize, nodes[1] as usize],
        frame_dt_s,
        start_s,
    };
    let (per_frame, start, longest) = crate::plume::substeps_for(&spec, domain);
    for (key, n) in [("frame_dt_s", per_frame), ("start_s", start)] {
        if n > MAX_PLUME_SUBSTEPS {
            return Err(r
                .error(key, format!("the plume would take {n} substeps of at most {longest:.3e} s here, more than {MAX_PLUME_SUBSTEPS}: use fewer nodes, a shorter time or a slower current"))
                .into());
        }
    }
    r.finish()?;
    Ok(spec)
}

/// The largest magnitude a field may take in its domain: a mean over up to 10^8 robots
/// then stays finite.
pub const MAX_ABS_VALUE: f64 = 1e300;
/// The largest magnitude of a coordinate SANS accepts (a domain's bounds, a start):
/// squared distances between such points stay finite.
pub const MAX_COORDINATE_M: f64 = 1e150;

/// Whether `v` is finite and at most `bound` in size.
pub fn within(v: f64, bound: f64) -> bool {
    v.is_finite() && v.abs() <= bound
}

/// A field's (or a term's) value and gradient at each node of the extrema search's 241
/// by 241 grid over the domain (its edges and centre lines among them), row by row.
type CoarseNodes = Vec<(f64, [f64; 2])>;

/// The [`CoarseNodes`] of `at`.
fn on_coarse_nodes(domain: &Domain, at: impl Fn([f64; 2]) -> (f64, [f64; 2])) -> CoarseNodes {
    let n = crate::extrema::COARSE;
    (0..n * n).map(|k| at(crate::extrema::coarse_node(domain, k % n, k / n))).collect()
}

/// Where a field (or a term) is not usable, if anywhere: the first of its
/// [`CoarseNodes`] where the value is not finite or beyond [`MAX_ABS_VALUE`], or the
/// gradient is not finite.
fn first_bad_node(domain: &Domain, nodes: &[(f64, [f64; 2])]) -> Option<String> {
    let n = crate::extrema::COARSE;
    for (k, &(v, g)) in nodes.iter().enumerate() {
        let at = || crate::extrema::coarse_node(domain, k % n, k / n);
        if !within(v, MAX_ABS_VALUE) {
            let p = at();
            return Some(format!(
                "is {v} at ({}, {}), inside the domain: expected finite values within +-{MAX_ABS_VALUE:e} everywhere in it",
                p[0], p[1]
            ));
        }
        if !(g[0].is_finite() && g[1].is_finite()) {
            let p = at();
            return Some(format!(
                "has the gradient ({}, {}) at ({}, {}), inside the domain: expected a finite gradient everywhere in it",
                g[0], g[1], p[0], p[1]
            ));
        }
    }
    None
}

/// A grid file's error as an error of the field file at the key that names the grid
/// file (the grid file, its row or what is wrong stay in the message).
fn named_at(r: &TableReader<'_>, key: &str, e: FieldError) -> FieldError {
    match e {
        FieldError::Grid { .. } => r.error(key, e.to_string()).into(),
        other @ FieldError::Config(_) => other,
    }
}

/// The most points a term's `path` may have.
pub const MAX_PATH_POINTS: usize = 100_000;

/// A term's keys of change in time (docs/fields-in-time.md).
fn read_change(r: &mut TableReader<'_>) -> Result<Change, FieldError> {
    let velocity = r.array::<2>("velocity_mps")?;
    let path = r.rows::<3>("path", "[t, x, y]")?;
    let motion = match (velocity, path) {
        (Some(_), Some(_)) => {
            return Err(r.error("path", "a term moves by `velocity_mps` or along `path`, not both").into());
        }
        (Some(v), None) => {
            if !v.iter().all(|c| within(*c, MAX_COORDINATE_M)) {
                return Err(r
                    .error("velocity_mps", format!("expected speeds within +-{MAX_COORDINATE_M:e} m/s"))
                    .into());
            }
            Motion::Velocity(v)
        }
        (None, Some(path)) => {
            if path.is_empty() || path.len() > MAX_PATH_POINTS {
                return Err(r
                    .error("path", format!("expected 1 to {MAX_PATH_POINTS} points [t, x, y], found {}", path.len()))
                    .into());
            }
            if let Some(i) = (1..path.len()).find(|&i| path[i][0] <= path[i - 1][0]) {
                return Err(r
                    .error(
                        "path",
                        format!(
                            "expected times strictly increasing, found {} after {} at point {i}",
                            path[i][0],
                            path[i - 1][0]
                        ),
                    )
                    .into());
            }
            if let Some(q) = path.iter().find(|q| !q.iter().all(|c| within(*c, MAX_COORDINATE_M))) {
                return Err(r
                    .error("path", format!("expected times and coordinates within +-{MAX_COORDINATE_M:e}, found {q:?}"))
                    .into());
            }
            Motion::Path(path)
        }
        (None, None) => Motion::Still,
    };
    let growth = r.f64("growth_per_s")?;
    let half_life = r.f64("half_life_s")?;
    let strength = match (growth, half_life) {
        (Some(_), Some(_)) => {
            return Err(r
                .error("half_life_s", "a term's strength changes by `growth_per_s` or `half_life_s`, not both")
                .into());
        }
        (Some(g), None) => Strength::Growth(g),
        (None, Some(h)) if h > 0.0 => Strength::HalfLife(h),
        (None, Some(h)) => {
            return Err(r.error("half_life_s", format!("expected a half-life greater than 0 s, found {h}")).into());
        }
        (None, None) => Strength::Steady,
    };
    Ok(Change { motion, strength })
}

/// A term, how it changes in time, and its value and gradient on the coarse nodes
/// ([`on_coarse_nodes`], where it was checked).
fn read_term(mut r: TableReader<'_>, domain: &Domain) -> Result<(Term, Change, CoarseNodes), FieldError> {
    let kind = r.choice("kind", &TERM_KINDS, "")?;
    let term = match kind {
        "gaussian" => {
            let sigma_m = r.req_array::<2>("sigma_m")?;
            if sigma_m.iter().any(|s| *s <= 0.0) {
                return Err(r.error("sigma_m", "expected two standard deviations greater than 0").into());
            }
            Term::Gaussian { amplitude: r.req_f64("amplitude")?, center: r.req_array("center")?, sigma_m }
        }
        "mound" => Term::Mound {
            amplitude: r.req_f64("amplitude")?,
            rolloff: r.non_negative("rolloff", 1e-4)?,
            center: r.req_array("center")?,
        },
        "paraboloid" => Term::Paraboloid { a: r.req_f64("a")?, center: r.array("center")?.unwrap_or([0.0, 0.0]) },
        "plane" => Term::Plane { gradient: r.req_array("gradient")?, origin: [0.0, 0.0] },
        "ridge" => Term::Ridge(read_ridge(&mut r)?),
        "expr" => {
            let text = r.req_string("expr")?;
            Term::Expr(Box::new(Expr::parse(text).map_err(|m| r.error("expr", m))?))
        }
        _ => {
            return Err(r
                .table_error(format!("missing key `{}`: expected one of {}", r.path_of("kind"), TERM_KINDS.join(", ")))
                .into());
        }
    };
    let nodes = on_coarse_nodes(domain, |p| term.value_and_gradient(p));
    if let Some(bad) = first_bad_node(domain, &nodes) {
        return Err(r.error("kind", format!("this `{kind}` term {bad}")).into());
    }
    let change = read_change(&mut r)?;
    r.finish()?;
    Ok((term, change, nodes))
}

fn read_ridge(r: &mut TableReader<'_>) -> Result<Ridge, FieldError> {
    let amplitude = r.req_f64("amplitude")?;
    let width_rolloff = r.non_negative("width_rolloff", 0.0)?;
    let mut crest_t = r.table("crest")?.ok_or_else(|| {
        r.table_error(format!(
            "missing key `{}`: expected {{ line = {{ point, normal }} }} or {{ circle = {{ center, radius_m }} }}",
            r.path_of("crest")
        ))
    })?;
    let crest = if let Some(mut line) = crest_t.table("line")? {
        let point = line.req_array::<2>("point")?;
        let n = line.req_array::<2>("normal")?;
        let len = (n[0] * n[0] + n[1] * n[1]).sqrt();
        if len == 0.0 {
            return Err(line.error("normal", "expected a non-zero normal vector").into());
        }
        line.finish()?;
        Crest::Line { point, normal: [n[0] / len, n[1] / len] }
    } else if let Some(mut circle) = crest_t.table("circle")? {
        let c = Crest::Circle { center: circle.req_array("center")?, radius_m: circle.non_negative("radius_m", 0.0)? };
        circle.finish()?;
        c
    } else {
        return Err(crest_t
            .table_error("expected `line = { point, normal }` or `circle = { center, radius_m }`")
            .into());
    };
    crest_t.finish()?;
    let mut env = r.table("envelope")?.ok_or_else(|| {
        r.table_error(format!("missing key `{}`: expected {{ axis, center, rolloff }}", r.path_of("envelope")))
    })?;
    let axis = env.choice("axis", &["x", "y", "radial"], "radial")?;
    let rolloff = env.non_negative("rolloff", 0.0)?;
    let envelope = match axis {
        "x" => Envelope::X { center: env.f64_or("center", 0.0)?, rolloff },
        "y" => Envelope::Y { center: env.f64_or("center", 0.0)?, rolloff },
        _ => Envelope::Radial { center: env.array("center")?.unwrap_or([0.0, 0.0]), rolloff },
    };
    env.finish()?;
    Ok(Ridge { amplitude, crest, width_rolloff, envelope })
}
