use sans_config::ConfigError;
use sans_field::FieldError;
use sans_robot::RobotError;

/// Why a scenario could not be used (nothing was run).
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The scenario file is malformed or a value is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The field it names could not be loaded.
    #[error(transparent)]
    Field(#[from] FieldError),
    /// The robot model is unusable.
    #[error("{path}: {source}")]
    Robot {
        /// The scenario file.
        path: String,
        /// What is wrong.
        source: RobotError,
    },
}

/// What kind of failure an error is, whichever crate raised it: the CLI's exit status,
/// a sweep's split between a failed row and an unwritten output, and Python's exception
/// classes all read it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// Unusable input (a file, a key, a value, a run too large): nothing was run.
    Input,
    /// The run started and failed (a non-finite state, a behaviour's error).
    Run,
    /// An output could not be written (a full disk).
    Output,
    /// The run was asked to stop (Ctrl-C).
    Interrupted,
}

impl ScenarioError {
    /// Always [`ErrorKind::Input`].
    #[must_use]
    pub fn kind(&self) -> ErrorKind {
        ErrorKind::Input
    }
}

/// Why a run stopped before its end.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// A robot's state or reading became NaN or infinite.
    #[error("non-finite {what} of robot {robot} at step {step} (t = {time_s} s)")]
    NonFinite {
        /// The step, `0..K`.
        step: usize,
        /// The robot.
        robot: usize,
        /// The time of the step.
        time_s: f64,
        /// Which quantity (`position`, `reading`, `bearing command`).
        what: &'static str,
    },
    /// A metric came out infinite or NaN (a quantity overflowed over the run).
    #[error("the metric `{metric}` came out {value} (a quantity overflowed over the run)")]
    NonFiniteMetric {
        /// The metric's name, as metrics.json spells it.
        metric: &'static str,
        /// What it came out as.
        value: f64,
    },
    /// The neighbour lists of one step would hold more entries than SANS allows.
    #[error(
        "at step {step} (t = {time_s} s) the neighbour lists would hold more than {limit} entries (each pair twice): the swarm is too dense for its communication range"
    )]
    TooManyNeighbors {
        /// The step.
        step: usize,
        /// Its time.
        time_s: f64,
        /// The entries allowed (`MAX_NEIGHBOR_ENTRIES`).
        limit: usize,
    },
    /// The run would not fit (memory, neighbour lists): refused before it started.
    #[error("{0}")]
    TooLarge(String),
    /// A behaviour could not decide for a robot (a Python behaviour raised).
    #[error("behaviour `{}` failed at robot {}, step {step} (t = {time_s} s): {}", failure.kind, failure.robot, failure.message)]
    Behavior {
        /// The step.
        step: usize,
        /// Its time.
        time_s: f64,
        /// What failed, with its cause.
        failure: sans_behavior::Failure,
    },
    /// An observer could not take a sample (a write failed): the run stops there.
    #[error("could not write the run's output at step {step}: {message}")]
    Output {
        /// The step whose sample was not taken.
        step: usize,
        /// What failed.
        message: String,
    },
    /// A run was asked to stop (Ctrl-C).
    #[error("interrupted at step {step}")]
    Interrupted {
        /// The step reached.
        step: usize,
    },
}

impl EngineError {
    /// What kind of failure this is.
    #[must_use]
    pub fn kind(&self) -> ErrorKind {
        match self {
            EngineError::TooLarge(_) => ErrorKind::Input,
            EngineError::Output { .. } => ErrorKind::Output,
            EngineError::Interrupted { .. } => ErrorKind::Interrupted,
            EngineError::NonFinite { .. }
            | EngineError::NonFiniteMetric { .. }
            | EngineError::TooManyNeighbors { .. }
            | EngineError::Behavior { .. } => ErrorKind::Run,
        }
    }
}
