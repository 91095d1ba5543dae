//! Running a sweep: in parallel, journalled, resumable, sharded.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use rayon::prelude::*;
use sans_behavior::Registry;
use sans_engine::FieldCache;
use sans_engine::{ErrorKind, Scenario};
use sans_metrics::Metrics;
use sans_run::{Record, RunError, RunOptions};

use crate::output;
use crate::plan::{RunPlan, plan, scenario_of};
use crate::row::{Columns, Outcome, RunRow};
use crate::spec::{RecordPolicy, SweepSpec};
use crate::{SweepError, plot};

/// The journal of finished rows, appended as runs finish; runs.csv is made from it.
pub const JOURNAL: &str = "runs.journal.csv";
/// The manifest that ties an output folder to its sweep (for resume and merge).
pub const MANIFEST: &str = "sweep.json";

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// The output folder (created; must be empty unless `resume`).
    pub out: PathBuf,
    /// Worker threads (default: rayon's, all cores).
    pub jobs: Option<usize>,
    /// Keep the rows already in the folder's journal and run only the rest.
    pub resume: bool,
    /// Run only shard `K` of `N` (1-based): the runs whose plan index is `K - 1` mod `N`.
    pub shard: Option<(usize, usize)>,
    /// Once set (by a Ctrl-C handler), runs not yet started are skipped, runs under way
    /// stop at their next step, and the sweep ends with [`SweepError::Interrupted`];
    /// the journal keeps every finished row.
    pub stop: Option<Arc<AtomicBool>>,
}

/// How a sweep ended.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    /// Runs in this sweep (or shard).
    pub runs: usize,
    /// Runs done now (not taken from a journal).
    pub ran: usize,
    /// Runs that failed.
    pub failed: usize,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Reports progress; the CLI draws a bar on a terminal and plain lines otherwise.
pub trait Progress: Sync {
    /// `done` of `total` runs finished.
    fn update(&self, done: usize, total: usize);
}

impl Progress for () {
    fn update(&self, _: usize, _: usize) {}
}

/// The runs this sweep (or shard) owns, out of the whole plan.
pub fn owned_runs(all: Vec<RunPlan>, shard: Option<(usize, usize)>) -> Vec<RunPlan> {
    match shard {
        Some((k, n)) => all.into_iter().filter(|r| r.index % n == k - 1).collect(),
        None => all,
    }
}

/// Complete rows of a journal, by run id; a line cut short by a kill (or a full disk)
/// is ignored, as is any line that does not read as a row. A journal that is not a
/// regular file (a device) is not read.
fn read_journal(path: &Path, columns: &Columns) -> BTreeMap<String, RunRow> {
    if !path.is_file() {
        return BTreeMap::new();
    }
    let Ok(text) = std::fs::read_to_string(path) else { return BTreeMap::new() };
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let mut rows = BTreeMap::new();
    let mut reader = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(complete.as_bytes());
    for rec in reader.records().flatten() {
        let cells: Vec<&str> = rec.iter().collect();
        if let Ok(row) = RunRow::parse(columns, &cells) {
            rows.insert(row.run_id.clone(), row);
        }
    }
    rows
}

/// `sweep.json`: what ties an output folder to its sweep, for `--resume` and `sans merge`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    /// The sweep's name.
    pub name: String,
    /// The sweep file.
    pub sweep: String,
    /// [`SweepSpec::fingerprint`]: the sweep's and its bases' texts and overrides.
    pub fingerprint: String,
    /// Runs in this folder's sweep or shard.
    pub runs: usize,
    /// Runs in the whole sweep.
    pub total_runs: usize,
    /// `K/N` for a shard.
    pub shard: Option<String>,
    /// The grid keys: runs.csv's varied keys begin with them.
    pub grid_keys: Vec<String>,
    /// The draw keys: runs.csv's varied keys end with them.
    #[serde(default)]
    pub draw_keys: Vec<String>,
}

impl Manifest {
    /// The manifest of a sweep (or one shard of it).
    #[must_use]
    pub fn of(spec: &SweepSpec, shard: Option<(usize, usize)>, runs: usize, total_runs: usize) -> Self {
        Self {
            name: spec.name.clone(),
            sweep: spec.source.path().display().to_string(),
            fingerprint: spec.fingerprint(),
            runs,
            total_runs,
            shard: shard.map(|(k, n)| format!("{k}/{n}")),
            grid_keys: spec.grid.iter().map(|(k, _)| k.clone()).collect(),
            draw_keys: spec.draws.iter().map(|(k, _)| k.clone()).collect(),
        }
    }

    /// runs.csv's columns in the folder.
    #[must_use]
    pub fn columns(&self) -> Columns {
        Columns { varied: self.grid_keys.iter().chain(&self.draw_keys).cloned().collect(), grid: self.grid_keys.len() }
    }

    /// Reads a folder's manifest; the error says why it is not one.
    pub fn read(folder: &Path) -> Result<Self, crate::error::MergeProblem> {
        use crate::error::MergeProblem;
        let text =
            std::fs::read_to_string(folder.join(MANIFEST)).map_err(|e| MergeProblem::NoManifest(e.to_string()))?;
        serde_json::from_str(&text).map_err(|e| MergeProblem::BadManifest(e.to_string()))
    }

    /// As written: one line of JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        let mut text = serde_json::to_string(self).unwrap_or_default();
        text.push('\n');
        text
    }
}

/// Whether a run keeps a recording under the policy.
fn recorded(policy: RecordPolicy, run: &RunPlan, failed: bool) -> bool {
    match policy {
        RecordPolicy::None => false,
        RecordPolicy::Failures => failed,
        RecordPolicy::FirstReplica => failed || run.replica == 0,
        RecordPolicy::All => true,
    }
}

/// A run that keeps only its metrics (`Ok(None)` when `stop` ended it early: no row).
pub fn run_metrics(scenario: &Scenario, stop: Option<&AtomicBool>) -> Result<Option<Metrics>, RunError> {
    match sans_run::run(scenario, RunOptions::new().stop(stop)) {
        Ok(o) => Ok(Some(o.metrics)),
        Err(e) if e.kind() == ErrorKind::Interrupted => Ok(None),
        Err(e) => Err(e),
    }
}

/// A failed run's row outcome (`run failed: ...`).
#[must_use]
pub fn run_failed(e: &RunError) -> Outcome {
    Outcome::failed(e.to_string())
}

/// Turns a panic's payload into a row's message.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    let what =
        payload.downcast_ref::<String>().cloned().or_else(|| payload.downcast_ref::<&str>().map(|s| (*s).to_string()));
    format!("panic: {}", what.unwrap_or_else(|| "unknown".to_string()))
}

/// How one run of a sweep ended.
enum RunEnd {
    /// It finished, or failed (bad input under an override, a non-finite state, a
    /// panic): its row's outcome.
    Row(Outcome),
    /// `stop` ended it early: no row (a resume redoes it).
    Stopped,
    /// An output could not be written (a full disk): no row, so a resume redoes it, and
    /// the sweep starts no more runs.
    Unwritten(SweepError),
}

/// One run, every failure turned into a [`RunEnd`].
fn run_one(
    spec: &SweepSpec,
    run: &RunPlan,
    registry: &Registry,
    fields: &FieldCache,
    out: &Path,
    stop: Option<&AtomicBool>,
) -> RunEnd {
    let dir = out.join("runs").join(&run.id);
    // The exact scenario of a failed run, to rerun it alone (files.md: every failed run
    // has one, whatever the sweep records). A recorded run wrote its own, whose first
    // line says how to rerun its recording: that one is kept.
    let keep_scenario = |text: &str| -> Result<(), SweepError> {
        let path = dir.join("scenario.toml");
        if path.exists() {
            return Ok(());
        }
        std::fs::create_dir_all(&dir)
            .and_then(|()| std::fs::write(&path, text))
            .map_err(|e| SweepError::output(&path, e))
    };
    // The same for a run that failed before it had a scenario (invalid under its values,
    // or a panic): its table as the overrides made it, which fails alone the same way.
    let keep_table = || crate::plan::standalone_of(spec, run).map_or(Ok(()), |text| keep_scenario(&text));
    let go = || -> RunEnd {
        let scenario = match scenario_of(spec, run, registry, fields) {
            Ok(s) => s,
            Err(e) => {
                return match keep_table() {
                    Ok(()) => RunEnd::Row(Outcome::failed(e)),
                    Err(unwritten) => RunEnd::Unwritten(unwritten),
                };
            }
        };
        let mut options = RunOptions::new().stop(stop);
        if recorded(spec.record, run, false) {
            if let Err(e) = std::fs::create_dir_all(&dir) {
                return RunEnd::Unwritten(SweepError::output(&dir, e));
            }
            options = options.out(&dir).record(Record::Every(spec.record_every));
        }
        let end = match sans_run::run(&scenario, options) {
            Ok(o) => RunEnd::Row(Outcome::done(&o.metrics)),
            Err(e) => match e.kind() {
                ErrorKind::Interrupted => RunEnd::Stopped,
                ErrorKind::Output => RunEnd::Unwritten(match &e {
                    RunError::Record(r) => SweepError::output(&r.path, &r.message),
                    _ => SweepError::output(&dir, e),
                }),
                ErrorKind::Input | ErrorKind::Run => RunEnd::Row(run_failed(&e)),
            },
        };
        if matches!(&end, RunEnd::Row(o) if o.is_failed())
            && let Err(e) = keep_scenario(&scenario.to_standalone_toml())
        {
            return RunEnd::Unwritten(e);
        }
        end
    };
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(go)) {
        Ok(end) => end,
        Err(payload) => match keep_table() {
            Ok(()) => RunEnd::Row(Outcome::failed(panic_message(payload.as_ref()))),
            Err(unwritten) => RunEnd::Unwritten(unwritten),
        },
    }
}

/// The runs of `shard` of the plan `all`, once nothing stops them from running. A key
/// that a base does not have is an error before anything runs (files.md), in every
/// shard alike: each base's first run of the whole plan is checked for it (whether a
/// key fits depends on the base). Then every run of the shard: one whose overrides do
/// not fit its base's tables stops the sweep too; one whose values make it invalid (a
/// negative count at one grid point) is a failed row, but a sweep where no run is valid
/// runs nothing.
fn check_before_running(
    spec: &SweepSpec,
    all: Vec<RunPlan>,
    shard: Option<(usize, usize)>,
    registry: &Registry,
    fields: &FieldCache,
) -> Result<Vec<RunPlan>, SweepError> {
    for b in 0..spec.bases.len() {
        if let Some(Err(e @ SweepError::Override { .. })) =
            all.iter().find(|r| r.base == b).map(|run| scenario_of(spec, run, registry, fields))
        {
            return Err(e);
        }
    }
    let runs = owned_runs(all, shard);
    let (mut first, mut bad) = (None, 0);
    for e in runs.iter().filter_map(|run| scenario_of(spec, run, registry, fields).err()) {
        if matches!(e, SweepError::Override { .. }) {
            return Err(e);
        }
        bad += 1;
        first.get_or_insert(e);
    }
    match first.filter(|_| bad == runs.len()) {
        Some(first) => Err(SweepError::NoValidRun { first: Box::new(first), runs: bad }),
        None => Ok(runs),
    }
}

/// The lock file that keeps two sweeps out of one folder.
pub const LOCK: &str = "sweep.lock";

/// Locks `out` for this sweep (an advisory lock on `out/sweep.lock`, released when the
/// returned file is dropped or the process ends, a kill included): a second sweep on the
/// same folder is refused while the first runs.
pub fn lock_folder(out: &Path) -> Result<std::fs::File, SweepError> {
    let path = out.join(LOCK);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| SweepError::output(&path, e))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(SweepError::InUse { out: out.to_path_buf() }),
        Err(std::fs::TryLockError::Error(e)) => Err(SweepError::output(&path, e)),
    }
}

/// Whether `out` is locked by a sweep that is running now.
#[must_use]
pub fn folder_in_use(out: &Path) -> bool {
    std::fs::File::open(out.join(LOCK)).is_ok_and(|f| matches!(f.try_lock(), Err(std::fs::TryLockError::WouldBlock)))
}

/// Runs a sweep (or one shard of it) into `options.out`.
pub fn run_sweep(
    spec: &SweepSpec,
    registry: &Registry,
    options: &SweepOptions,
    progress: &dyn Progress,
) -> Result<SweepOutcome, SweepError> {
    if let Some(n) = options.jobs {
        sans_engine::check_thread_count(n).map_err(SweepError::Jobs)?;
    }
    let all = plan(spec);
    let total_runs = all.len();
    let fields = FieldCache::default();
    let runs = check_before_running(spec, all, options.shard, registry, &fields)?;
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(|e| SweepError::output(out, e))?;
    let _lock = lock_folder(out)?;
    let manifest = Manifest::of(spec, options.shard, runs.len(), total_runs);
    let manifest_path = out.join(MANIFEST);
    if options.resume && manifest_path.exists() && Manifest::read(out).ok().as_ref() != Some(&manifest) {
        return Err(SweepError::NotThisSweep { out: out.clone(), sweep: spec.source.path().to_path_buf() });
    }
    std::fs::write(&manifest_path, manifest.to_json()).map_err(|e| SweepError::output(&manifest_path, e))?;
    let columns = manifest.columns();
    let journal_path = out.join(JOURNAL);
    let done = if options.resume { read_journal(&journal_path, &columns) } else { BTreeMap::new() };
    // Rewrite the journal with its complete rows only, so appends start on a fresh line.
    let mut kept = Vec::new();
    for r in done.values() {
        kept.extend(r.line());
    }
    std::fs::write(&journal_path, kept).map_err(|e| SweepError::output(&journal_path, e))?;
    let journal = Mutex::new(
        std::fs::OpenOptions::new()
            .append(true)
            .open(&journal_path)
            .map_err(|e| SweepError::output(&journal_path, e))?,
    );
    let todo: Vec<&RunPlan> = runs.iter().filter(|r| !done.contains_key(&r.id)).collect();
    let finished = AtomicUsize::new(done.len());
    let write_error: Mutex<Option<SweepError>> = Mutex::new(None);
    progress.update(done.len(), runs.len());
    // Set at the first output that cannot be written: no more runs start.
    let unwritable = AtomicBool::new(false);
    let fail_writing = |e: SweepError| {
        unwritable.store(true, Ordering::Relaxed);
        write_error.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get_or_insert(e);
    };
    let work = || {
        todo.par_iter().with_max_len(1).for_each(|run| {
            let stop = options.stop.as_deref();
            if stop.is_some_and(|f| f.load(Ordering::Relaxed)) || unwritable.load(Ordering::Relaxed) {
                return;
            }
            let outcome = match run_one(spec, run, registry, &fields, out, stop) {
                RunEnd::Row(o) => o,
                RunEnd::Stopped => return,
                RunEnd::Unwritten(e) => return fail_writing(e),
            };
            let bytes = RunRow::new(spec, run, outcome).line();
            let mut file = journal.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            // One write per whole line, flushed, so a kill never leaves half a row that
            // looks complete (a cut line has no newline or too few cells, and is redone).
            let written = file.write_all(&bytes).and_then(|()| file.flush());
            drop(file);
            match written {
                Ok(()) => progress.update(finished.fetch_add(1, Ordering::SeqCst) + 1, runs.len()),
                Err(e) => fail_writing(SweepError::output(&journal_path, e)),
            }
        });
    };
    // The runs, and then the pictures, on `--jobs` threads.
    let pool = match options.jobs {
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| SweepError::Jobs(format!("cannot start {n} threads: {e}")))?,
        ),
        None => None,
    };
    match &pool {
        Some(pool) => pool.install(work),
        None => work(),
    }
    if let Some(e) = write_error.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner) {
        let done = finished.load(Ordering::SeqCst);
        return Err(SweepError::Unwritten { error: Box::new(e), done, runs: runs.len() });
    }
    let mut rows: Vec<RunRow> = read_journal(&journal_path, &columns).into_values().collect();
    if options.stop.as_deref().is_some_and(|f| f.load(Ordering::Relaxed)) && rows.len() < runs.len() {
        return Err(SweepError::Interrupted { done: rows.len(), runs: runs.len() });
    }
    let failed = rows.iter().filter(|r| r.outcome.is_failed()).count();
    let files = match &pool {
        Some(pool) => pool.install(|| finish_outputs(out, &columns, &mut rows))?,
        None => finish_outputs(out, &columns, &mut rows)?,
    };
    Ok(SweepOutcome { runs: runs.len(), ran: todo.len(), failed, files })
}

/// runs.csv, summary.csv and the plots from a full set of rows.
pub fn finish_outputs(out: &Path, columns: &Columns, rows: &mut [RunRow]) -> Result<Vec<PathBuf>, SweepError> {
    let runs_path = out.join("runs.csv");
    output::write_runs(&runs_path, columns, rows)?;
    let summary_path = out.join("summary.csv");
    let points = output::write_summary(&summary_path, columns, rows)?;
    let mut files = vec![runs_path, summary_path];
    let mut plots = plot::metric_plots(columns, &points);
    plots.extend(plot::draw_plots(columns, rows));
    files.extend(plot::draw_all(out, plots)?);
    Ok(files)
}

/// A `--shard` that is not `K/N` with `1 <= K <= N`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("expected --shard K/N with 1 <= K <= N, found `{0}`")]
pub struct ShardError(String);

/// `--shard K/N`, 1-based.
pub fn parse_shard(s: &str) -> Result<(usize, usize), ShardError> {
    let bad = || ShardError(s.to_string());
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n) = (k.trim().parse::<usize>().map_err(|_| bad())?, n.trim().parse::<usize>().map_err(|_| bad())?);
    if k == 0 || n == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_locked_folder_is_refused_until_its_lock_is_dropped() {
        let dir = std::env::temp_dir().join(format!("sans-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert!(!folder_in_use(&dir));
        let lock = lock_folder(&dir).unwrap();
        assert!(folder_in_use(&dir));
        let err = lock_folder(&dir).unwrap_err().to_string();
        assert!(err.contains("is in use by another sweep"), "{err}");
        drop(lock);
        assert!(!folder_in_use(&dir));
        assert!(lock_folder(&dir).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn shard_specs_are_checked() {
        assert_eq!(parse_shard("2/3"), Ok((2, 3)));
        for bad in ["0/3", "4/3", "1/0", "x/2", "3"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }
}
