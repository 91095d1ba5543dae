"""The pictures of ``sans plot`` drawn with matplotlib: trajectories over the field,
readings over time, and an animation."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ._api import Run

#: Frames the animation keeps at most (samples are thinned evenly to fit).
MAX_FRAMES = 120


def _pyplot() -> Any:
    try:
        import matplotlib

        if os.environ.get("MPLBACKEND") is None and not os.environ.get("DISPLAY"):
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError('Run.plot needs matplotlib: pip install "./py[plot]" (or pip install matplotlib)') from e
    return plt


def _robot_colors(n: int) -> list[Any]:
    plt = _pyplot()
    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def draw_field(ax: Axes, run: Run, levels: int = 30) -> None:
    """The field as filled contours, with the sought contour or extremum marked."""
    f = run.scenario.field
    X, Y, Z = f.grid(200, 200)
    filled = ax.contourf(X, Y, Z, levels=levels, cmap="viridis", alpha=0.85)
    ax.figure.colorbar(filled, ax=ax, label="F(x, y)")
    goal = run.scenario.contour_goal
    kinds = run.scenario.all_behaviors
    if goal is not None:
        value, buffer = goal
        ax.contour(X, Y, Z, levels=[value], colors="white", linewidths=1.5)
        ax.contour(X, Y, Z, levels=[value - buffer, value + buffer], colors="white", linewidths=0.6, linestyles="--")
    elif "find_max" in kinds:
        x, y, _ = f.global_max
        ax.plot([x], [y], marker="*", color="white", markersize=14, markeredgecolor="black", label="global maximum")
    elif "find_min" in kinds:
        x, y, _ = f.global_min
        ax.plot([x], [y], marker="*", color="white", markersize=14, markeredgecolor="black", label="global minimum")
    xmin, xmax, ymin, ymax = f.domain
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def trajectories(run: Run) -> Any:
    """Every robot's path over the field, start as a cross (x) and end as a circle (o),
    as ``sans plot`` marks them."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 7))
    draw_field(ax, run)
    for i, c in enumerate(_robot_colors(run.positions.shape[1])):
        p = run.positions[:, i, :]
        ax.plot(p[:, 0], p[:, 1], color=c, linewidth=1.2)
        ax.plot(p[0, 0], p[0, 1], "X", color=c, markeredgecolor="black", markersize=9)
        ax.plot(p[-1, 0], p[-1, 1], "o", color=c, markeredgecolor="black")
    if run.changes:
        # A mission's phases: where each began (the swarm's centroid) and its marks.
        for c in run.changes:
            k = min(int(np.searchsorted(run.t, c["t_s"])), len(run.t) - 1)
            x, y = run.positions[k][run.working[k]].mean(axis=0)
            ax.plot([x], [y], "D", color="yellow", markeredgecolor="black", markersize=7)
            ax.annotate(c["to"], (x, y), fontsize=8, xytext=(4, 4), textcoords="offset points")
        marks = run.marks
        if len(marks):
            ax.plot(marks[:, 0], marks[:, 1], "P", color="red", markeredgecolor="black", markersize=12, label="marked")
            ax.legend(loc="upper left")
    ax.set_title(f"{run.scenario.name}: trajectories ({run.positions.shape[1]} robots, {run.t[-1]:g} s)")
    fig.tight_layout()
    return fig


def values(run: Run) -> Any:
    """Each robot's reading and the swarm's mean over time, with the target value."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, c in enumerate(_robot_colors(run.values.shape[1])):
        ax.plot(run.t, run.values[:, i], color=c, linewidth=0.8, alpha=0.7)
    ax.plot(run.t, run.values.mean(axis=1), color="black", linewidth=2.0, label="mean")
    goal = run.scenario.contour_goal
    kinds = run.scenario.all_behaviors
    if goal is not None:
        value, buffer = goal
        ax.axhspan(value - buffer, value + buffer, color="grey", alpha=0.2, label="buffer")
        ax.axhline(value, color="grey", linestyle="--", label="contour")
    elif "find_max" in kinds:
        ax.axhline(run.scenario.field.global_max[2], color="grey", linestyle="--", label="global maximum")
    elif "find_min" in kinds:
        ax.axhline(run.scenario.field.global_min[2], color="grey", linestyle="--", label="global minimum")
    for c in run.changes:
        ax.axvline(c["t_s"], color="grey", linewidth=0.8)
        ax.annotate(c["to"], (c["t_s"], 1.0), xycoords=("data", "axes fraction"), fontsize=8, va="top")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("F at the robot")
    ax.set_title(f"{run.scenario.name}: readings")
    ax.legend(loc="best")
    fig.tight_layout()
    return fig


def animation(run: Run) -> Any:
    """The swarm moving over the field (thinned to at most ``MAX_FRAMES`` frames)."""
    from matplotlib.animation import FuncAnimation

    fig, update, frames = _animation_parts(run)
    return FuncAnimation(fig, update, frames=frames, interval=50, blit=False)


def _animation_parts(run: Run) -> tuple[Any, Any, Any]:
    """The animation's figure, the function that moves it to sample ``k`` (returning
    the artists it changed) and the samples it shows."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 5.5))
    draw_field(ax, run)
    frames = np.unique(np.linspace(0, len(run.t) - 1, min(MAX_FRAMES, len(run.t))).astype(int))
    dots = ax.scatter(run.positions[0, :, 0], run.positions[0, :, 1], c=_robot_colors(run.positions.shape[1]),
                      edgecolors="black", zorder=3)
    title = ax.set_title("")

    def update(k: int) -> tuple[Any, ...]:
        dots.set_offsets(run.positions[k])
        title.set_text(f"{run.scenario.name}: t = {run.t[k]:.2f} s")
        return dots, title

    return fig, update, frames


def save_gif(fig: Any, update: Any, frames: Any, path: Path, fps: int = 20) -> None:
    """The animation's frames into a GIF, the field drawn once: each frame is that
    picture with only the artists ``update`` changed drawn again (what matplotlib's
    blitting does on screen). Its ``Animation.save`` draws the whole figure, filled
    contours and colour bar included, at every frame, a dozen times slower. A canvas
    that cannot copy its pixels (not Agg's) is saved that way."""
    from PIL import Image

    canvas = fig.canvas
    if not (hasattr(canvas, "copy_from_bbox") and hasattr(canvas, "buffer_rgba")):
        from matplotlib.animation import FuncAnimation, PillowWriter

        FuncAnimation(fig, update, frames=frames, blit=False).save(path, writer=PillowWriter(fps=fps))
        return
    from matplotlib.text import Text

    # The background without what moves. A text is emptied, not hidden: a hidden
    # title is placed off the axes when the figure is drawn.
    hidden: list[Any] = []
    for artist in update(frames[0]):
        if isinstance(artist, Text):
            artist.set_text("")
        else:
            artist.set_visible(False)
            hidden.append(artist)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    for artist in hidden:
        artist.set_visible(True)
    images: list[Any] = []
    for k in frames:
        canvas.restore_region(background)
        for artist in update(k):
            fig.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())
        # An opaque frame as RGB, as matplotlib's PillowWriter keeps it: Pillow picks
        # a GIF's palette better from RGB.
        opaque = bool(rgba[..., 3].min() == 255)
        images.append(Image.fromarray(rgba[..., :3].copy(), "RGB") if opaque else Image.fromarray(rgba.copy(), "RGBA"))
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def plot_run(run: Run, out: str | os.PathLike[str] | None = None, *, animate: bool = True) -> dict[str, Any]:
    """``Run.plot``: the figures, saved under ``out`` when given."""
    figures: dict[str, Any] = {"trajectories": trajectories(run), "values": values(run)}
    parts = _animation_parts(run) if animate else None
    if out is not None:
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        figures["trajectories"].savefig(folder / "trajectories.png", dpi=100)
        figures["values"].savefig(folder / "values.png", dpi=100)
        if parts is not None:
            save_gif(*parts, folder / "run.gif", fps=20)
    if parts is not None:
        # Made after the GIF: the GIF's drawing would start an animation made before it.
        from matplotlib.animation import FuncAnimation

        fig, update, frames = parts
        anim = FuncAnimation(fig, update, frames=frames, interval=50, blit=False)
        if out is not None:
            # Saved, so not "deleted without rendering anything" if it is never shown
            # (what matplotlib's own `Animation.save` marks).
            setattr(anim, "_draw_was_started", True)
        figures["animation"] = anim
    return figures
