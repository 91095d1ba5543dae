use std::path::PathBuf;

use sans_config::ConfigError;
use sans_engine::ScenarioError;

use crate::plan::OverrideError;
use crate::row::RowError;

/// Why a sweep could not run or finish its outputs.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A sweep file problem with its location.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An override (`set`, `[sweep.vary]`, `--set`) does not fit a base scenario.
    #[error(
        "{}{}: {source} (base {})",
        sweep.display(),
        at.map(|(line, column)| format!(":{line}:{column}")).unwrap_or_default(),
        base.display()
    )]
    Override {
        /// The sweep file.
        sweep: PathBuf,
        /// The line and column of the key in the sweep file, where it is written there
        /// (not for `--set`).
        at: Option<(usize, usize)>,
        /// The base scenario it does not fit.
        base: PathBuf,
        /// What does not fit.
        source: Box<OverrideError>,
    },
    /// A run's scenario (its base under the run's overrides) is not valid; the
    /// scenario's own error (file, line, key) is the source.
    #[error("{source} (base of run {run} in {})", sweep.display())]
    Run {
        /// The run's id.
        run: String,
        /// The sweep file.
        sweep: PathBuf,
        /// Why the scenario is not valid.
        source: Box<ScenarioError>,
    },
    /// No run of the sweep is valid: nothing ran.
    #[error("{first} (and every other run of the {runs} is not valid either)")]
    NoValidRun {
        /// The first run's error.
        first: Box<SweepError>,
        /// Runs in the sweep (or shard).
        runs: usize,
    },
    /// `--jobs` asks for a thread count SANS refuses, or the threads cannot start.
    #[error("--jobs: {0}")]
    Jobs(String),
    /// Another sweep holds the output folder's lock.
    #[error(
        "{} is in use by another sweep (it holds {}): wait for it to finish, or give this one another --out",
        out.display(),
        crate::execute::LOCK
    )]
    InUse {
        /// The output folder.
        out: PathBuf,
    },
    /// `--resume` on a folder that holds another sweep, shard or version of the files.
    #[error(
        "{} holds another sweep (or another shard, or the files changed): cannot resume it with {}",
        out.display(),
        sweep.display()
    )]
    NotThisSweep {
        /// The output folder.
        out: PathBuf,
        /// The sweep file.
        sweep: PathBuf,
    },
    /// A folder given to `sans merge` is not a sweep's output, or does not fit the others.
    #[error("{}: {problem}", folder.display())]
    Merge {
        /// The folder (or the file in it) at fault.
        folder: PathBuf,
        /// What is wrong.
        problem: MergeProblem,
    },
    /// A runs.csv or journal row that SANS did not write.
    #[error("{}: line {line}: {source}", path.display())]
    Row {
        /// The file.
        path: PathBuf,
        /// Its 1-based line.
        line: u64,
        /// What is wrong with the row.
        source: RowError,
    },
    /// The sweep was asked to stop (Ctrl-C); the finished rows are in the journal,
    /// so `--resume` carries on from them.
    #[error("interrupted after {done} of {runs} runs")]
    Interrupted {
        /// Runs finished (journalled).
        done: usize,
        /// Runs in the sweep (or shard).
        runs: usize,
    },
    /// Outputs could not be written (a full disk) partway through: the runs whose rows
    /// are in the journal are kept, the others are redone by `--resume`.
    #[error("{error}: {done} of {runs} runs are done; make room and run it again with --resume to do the rest")]
    Unwritten {
        /// The first write that failed.
        error: Box<SweepError>,
        /// Runs whose rows are in the journal.
        done: usize,
        /// Runs in the sweep (or shard).
        runs: usize,
    },
    /// An output folder or file could not be written.
    #[error("{}: {message}", path.display())]
    Output {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// What is wrong with a folder given to `sans merge`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MergeProblem {
    /// It has no readable manifest.
    #[error("not a sweep folder ({0})")]
    NoManifest(String),
    /// Its manifest does not parse.
    #[error("not a sweep manifest ({0})")]
    BadManifest(String),
    /// It comes from another sweep than the first folder.
    #[error("comes from another sweep than {}", first.display())]
    OtherSweep {
        /// The first folder.
        first: PathBuf,
    },
    /// A run's row differs from another folder's row for the same run.
    #[error("run {0} differs between shards")]
    RunDiffers(String),
    /// The folders do not hold every run.
    #[error("the shards hold {found} of the sweep's {total} runs: merge them all")]
    Incomplete {
        /// Runs found.
        found: usize,
        /// Runs in the sweep.
        total: usize,
    },
    /// No folder was given.
    #[error("nothing to merge")]
    Nothing,
}

impl SweepError {
    pub(crate) fn output(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        SweepError::Output { path: path.to_path_buf(), message: e.to_string() }
    }

    /// Whether the error is about writing outputs (a full disk) rather than the input.
    #[must_use]
    pub fn is_output(&self) -> bool {
        matches!(self, SweepError::Output { .. } | SweepError::Unwritten { .. })
    }

    /// The scenario error at the root of this one, if any: a run's base scenario
    /// under its overrides is not valid (so Python gets its path, line and key).
    #[must_use]
    pub fn scenario_error(&self) -> Option<&ScenarioError> {
        match self {
            SweepError::Run { source, .. } => Some(source),
            SweepError::NoValidRun { first, .. } => first.scenario_error(),
            _ => None,
        }
    }
}
