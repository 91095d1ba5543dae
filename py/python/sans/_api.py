"""Runs and sweeps: the public functions over the compiled core."""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
import pandas as pd

from . import _sans
from ._sans import Scenario, Sweep

PathLike = str | os.PathLike[str]

#: samples.csv's columns, in order (``Run.to_pandas`` gives the same).
SAMPLE_COLUMNS = ["t_s", "robot", "x_m", "y_m", "heading_rad", "value", "bearing_rad", "reading", "working"]


@dataclass(frozen=True, eq=False)
class Run:
    """One finished run: every kept sample as numpy arrays, and its metrics.

    Attributes
    ----------
    scenario : Scenario
        What was run.
    t : numpy.ndarray
        Sample times, shape (S,); ``S = K + 1`` when every sample is kept.
    positions : numpy.ndarray
        Robot positions, shape (S, N, 2), metres.
    heading : numpy.ndarray
        Headings, shape (S, N), radians.
    values : numpy.ndarray
        True field values at the robots, shape (S, N).
    bearing : numpy.ndarray
        Bearing commands, shape (S, N), radians.
    readings : numpy.ndarray
        The readings the robots' behaviours used, shape (S, N): the true values
        through the scenario's ``[sensor]`` model (the true values without one), held
        once a robot failed.
    working : numpy.ndarray
        Whether each robot works, shape (S, N), bool.
    phase : numpy.ndarray or None
        A mission's phase at each sample, shape (S,), the index into
        ``scenario.phases`` (docs/missions.md); ``None`` outside a mission.
    changes : list of dict
        A mission's changes of phase, every one whatever ``every`` keeps: ``t_s``,
        ``from`` and ``to`` (phase names) and ``mark`` (``(x, y)`` or ``None``).
    metrics : dict
        The run's metrics by the names runs.csv uses (``None`` where undefined).
    every : int
        Every how many samples were kept.
    """

    scenario: Scenario
    t: np.ndarray
    positions: np.ndarray
    heading: np.ndarray
    values: np.ndarray
    bearing: np.ndarray
    readings: np.ndarray
    working: np.ndarray
    metrics: dict[str, Any] = field(default_factory=dict)
    every: int = 1
    phase: np.ndarray | None = None
    changes: list[dict[str, Any]] = field(default_factory=list)

    @property
    def marks(self) -> np.ndarray:
        """The places a mission marked, in order, shape (M, 2), metres."""
        marks = [c["mark"] for c in self.changes if c["mark"] is not None]
        return np.asarray(marks, dtype=float).reshape(len(marks), 2)

    def to_pandas(self) -> pd.DataFrame:
        """The samples in samples.csv's long layout: one row per robot per sample.

        Examples
        --------
        >>> run = sans.run("scenarios/goto.toml")
        >>> df = run.to_pandas()
        >>> list(df.columns)
        ['t_s', 'robot', 'x_m', 'y_m', 'heading_rad', 'value', 'bearing_rad', 'reading', 'working']
        >>> len(df) == run.positions.shape[0] * run.positions.shape[1]
        True
        """
        s, n = self.values.shape
        columns = {
                "t_s": np.repeat(self.t, n),
                "robot": np.tile(np.arange(n, dtype=np.int64), s),
                "x_m": self.positions[:, :, 0].ravel(),
                "y_m": self.positions[:, :, 1].ravel(),
                "heading_rad": self.heading.ravel(),
                "value": self.values.ravel(),
                "bearing_rad": self.bearing.ravel(),
                "reading": self.readings.ravel(),
                "working": self.working.ravel().astype(np.int64),
        }
        if self.phase is None:
            return pd.DataFrame(columns, columns=SAMPLE_COLUMNS)
        # A mission's samples.csv has a last column, its phase.
        columns["phase"] = np.repeat(self.phase.astype(np.int64), n)
        return pd.DataFrame(columns, columns=[*SAMPLE_COLUMNS, "phase"])

    def write_mcap(self, path: PathLike, every: int | None = None) -> Path:
        """Writes the run as MCAP (what ``sans run`` writes as run.mcap), for Foxglove.

        The run is repeated to write it: runs are deterministic, so it is this run.
        ``every`` keeps every how many samples (default: this Run's).

        Examples
        --------
        >>> import tempfile, os
        >>> run = sans.run("scenarios/goto.toml")
        >>> p = run.write_mcap(os.path.join(tempfile.mkdtemp(), "goto.mcap"))
        >>> p.stat().st_size > 0
        True
        """
        path = Path(path)
        metrics = _sans.write_mcap(self.scenario, str(path), every or self.every)
        if metrics != self.metrics:
            raise _sans.SansError(f"the repeated run gave other metrics: {metrics} != {self.metrics}")
        return path

    def plot(self, out: PathLike | None = None, *, animate: bool = True) -> dict[str, Any]:
        """The three pictures of ``sans plot``, drawn with matplotlib.

        Returns ``{"trajectories": Figure, "values": Figure, "animation": FuncAnimation}``
        (no animation when ``animate`` is false). With ``out``, also saves
        trajectories.png, values.png and run.gif there. Needs matplotlib
        (``pip install "./py[plot]"``).
        """
        from . import plotting

        return plotting.plot_run(self, out, animate=animate)


def run(scenario: Scenario | PathLike, *, every: int = 1) -> Run:
    """Runs a scenario (a ``Scenario`` or a file's path) to its end.

    The GIL is released while it runs, and Ctrl-C stops it (``KeyboardInterrupt``).
    The samples are bit-identical to those ``sans run`` writes to samples.csv.

    Parameters
    ----------
    scenario : Scenario or path
        What to run.
    every : int
        Keep every this-many-th sample (as ``sans run --record every=K``).

    Raises
    ------
    ConfigError, FieldError
        The scenario file is malformed or its field is missing.
    RunError
        A robot's state became non-finite.
    BehaviorError
        A Python behaviour failed (its exception is the ``__cause__``).

    Examples
    --------
    >>> run = sans.run("scenarios/goto.toml", every=100)
    >>> run.t[:3]
    array([0., 1., 2.])
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(os.fspath(scenario))
    arrays = _sans.run_arrays(scenario, every)
    return Run(
        scenario=scenario,
        t=arrays["t"],
        positions=arrays["positions"],
        heading=arrays["heading"],
        values=arrays["values"],
        bearing=arrays["bearing"],
        readings=arrays["readings"],
        working=arrays["working"],
        metrics=arrays["metrics"],
        every=every,
        phase=arrays.get("phase"),
        changes=arrays.get("changes", []),
    )


class Future(Protocol):
    """What ``Executor.submit`` returns (``concurrent.futures.Future`` and alikes)."""

    def result(self, timeout: float | None = None) -> Any: ...

    def cancel(self) -> bool: ...


class Executor(Protocol):
    """Anything with ``submit(fn, *args) -> Future``: ``concurrent.futures`` pools,
    ``dask.distributed.Client(...).get_executor()``, Ray's executors."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future: ...


def _sweep_task(behaviors: Mapping[str, Any], path: str, scenario_toml: str) -> list[str]:
    """One run of a distributed sweep, on a worker: its runs.csv cells."""
    known = _sans.registered_behaviors()
    for name, cls in behaviors.items():
        if known.get(name) is not cls:
            _sans.register_behavior(name, cls)
    return _sans.run_task(path, scenario_toml)


def _frame(csv_text: str) -> pd.DataFrame:
    """runs.csv's text as a DataFrame (floats read back to the same bits)."""
    # pandas 3 reads floats back exactly by default (and deprecates asking for it).
    precision: Literal["round_trip"] | None = "round_trip" if int(pd.__version__.split(".")[0]) < 3 else None
    frame: pd.DataFrame = pd.read_csv(
        io.StringIO(csv_text),
        float_precision=precision,
        dtype={"run_id": str, "base": str, "status": str, "error": str},
        keep_default_na=False,
        na_values=[""],
    )
    return frame


def sweep(
    sweep: Sweep | PathLike,
    *,
    executor: Executor | None = None,
    out: PathLike | None = None,
    jobs: int | None = None,
    set: Mapping[str, Any] | None = None,
    replicas: int | None = None,
    resume: bool = False,
) -> pd.DataFrame:
    """Runs a sweep and returns its runs as a DataFrame (runs.csv's columns).

    Without ``executor`` the runs share this machine's cores (``jobs`` threads) with
    the GIL released, exactly as ``sans sweep`` runs them; Ctrl-C stops the sweep, and
    with ``out`` and ``resume=True`` a later call finishes it. With ``executor`` (any
    object with ``submit``, such as ``dask.distributed.Client(...).get_executor()``),
    every run is one task; the rows equal a local sweep's exactly. Registered Python
    behaviours travel with the tasks (they must pickle; dask's cloudpickle takes
    classes defined in ``__main__`` or inside functions). An executor sweep writes no
    per-run recordings.

    Parameters
    ----------
    sweep : Sweep or path
        The sweep file (or one loaded with ``Sweep.load``).
    executor : Executor, optional
        Where the runs go.
    out : path, optional
        Also write runs.csv, summary.csv and the plots there.
    jobs : int, optional
        Threads for a local sweep (default: all cores).
    set : mapping, optional
        Keys to override in every base (as ``--set``), when ``sweep`` is a path.
    replicas : int, optional
        Runs per grid point (as ``--replicas``), when ``sweep`` is a path.
    resume : bool
        Keep the finished rows already in ``out`` (local sweeps).

    Examples
    --------
    >>> df = sans.sweep("scenarios/avoid.toml", replicas=1, set={"duration_s": 2.0})
    >>> len(df), df["status"].unique().tolist()
    (15, ['ok'])
    """
    if not isinstance(sweep, Sweep):
        sweep = Sweep.load(os.fspath(sweep), set=dict(set) if set else None, replicas=replicas)
    elif set is not None or replicas is not None:
        raise TypeError("set= and replicas= apply when sweep is a path; pass them to Sweep.load instead")
    out_dir = None if out is None else os.fspath(out)
    if executor is None:
        return _frame(sweep.run(out_dir, jobs, resume))
    # Each task carries the Python behaviours its run uses (they must pickle).
    registered = _sans.registered_behaviors()
    # A run whose overrides make it invalid has no scenario: finish writes its failed row.
    futures = [
        None
        if text is None
        else executor.submit(_sweep_task, {k: registered[k] for k in kinds if k in registered}, path, text)
        for _, path, text, kinds in sweep.tasks()
    ]
    try:
        results = [None if f is None else f.result() for f in futures]
    except BaseException:
        for f in futures:
            if f is not None:
                f.cancel()
        raise
    return _frame(sweep.finish(results, out_dir))
