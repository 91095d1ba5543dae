"""SANS, the Swarm Adaptive Navigation Simulator, from Python.

Robots that each know only their neighbours' positions and field readings find a
field's extrema and follow its contours by stacking simple behaviours (Metzger 2019,
"Swarm-Based Techniques for Adaptive Navigation Primitives"). The engine is SANS's Rust
engine: a run here gives bit-identical samples and metrics to ``sans run``.

Examples
--------
>>> import sans
>>> run = sans.run("scenarios/find_max_source.toml")
>>> run.positions.shape
(3001, 5, 2)
>>> run.metrics["success"]
True
"""

from __future__ import annotations

from ._sans import (
    BehaviorError,
    Commands,
    ConfigError,
    Controller,
    Field,
    FieldError,
    OutputError,
    Player,
    RunError,
    SansError,
    Scenario,
    Sweep,
    SweepError,
    View,
    __version__,
    behavior_kinds,
    register_behavior,
    registered_behaviors,
)
from ._api import Run, run, sweep

__all__ = [
    "BehaviorError",
    "Commands",
    "ConfigError",
    "Controller",
    "Field",
    "FieldError",
    "OutputError",
    "Player",
    "Run",
    "RunError",
    "SansError",
    "Scenario",
    "Sweep",
    "SweepError",
    "View",
    "__version__",
    "behavior_kinds",
    "register_behavior",
    "registered_behaviors",
    "run",
    "sweep",
]
