"""Figures of a finished run, in the thesis's plot kinds (``mjswarm plot RUN_DIR``).

Reads ``summary.json``, ``trajectory.npz`` and ``timeseries.npz``/``.json`` (the run log) and
writes PNGs into ``RUN_DIR/figures/``:

- ``paths.png``: robot paths over the top view with obstacles, banned regions and task sources
  (Figs 47-59);
- ``coverage_map.png``: the team coverage map as a height map, cell height = visits, at half
  time and at the end (Figs 22-23, 60);
- ``fitness.png``: each fitness term per robot over time, faulty robots in red (Figs 82, 91);
- ``tasks.png``: tasks completed per robot and in total, each robot's percentage of them, and
  each robot's sum of fitness excluding distance, over time (Fig 83).

Every figure is titled with the scenario that ran (``scenario.json``: its name and the file it
came from, or the keys changed from the embedded default). Robot ``i`` has the same colour in
every figure (:mod:`mjswarm.record.colors`); a robot that was faulty is red.

A figure whose data the run lacks (no fitness, no tasks) is skipped with a one-line note.
Figures are drawn with matplotlib's object API (no pyplot state, no display needed). The run
is read back by :mod:`mjswarm.record.run_data`.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from mjswarm.record.colors import FAULTY_COLOR, robot_color
from mjswarm.record.run_data import RunData, load_run, scenario_title

_DPI = 120
# gist_earth without its black bottom and white top: no terrain height reads as a hole
_TERRAIN_CMAP = ListedColormap(colormaps["gist_earth"](np.linspace(0.18, 0.82, 256)))
# Fitness terms of the run log (controllers/planner): title (the thesis's name) and y label.
# Fitness values are dimensionless scores (§4.2.2.7).
FITNESS_LABELS = {
    "trf": ("target reaching frequency", r"$F_{trf}$"),
    "oas": ("obstacle avoidance success", r"$F_{oas}$"),
    "coverage": ("coverage", r"$F_{c}$"),
    "cff": ("communication failure frequency", r"$F_{cff}$"),
    "oaf": ("obstacle avoidance failure", r"$F_{oaf}$"),
    "success": (r"success $F_{trf} + F_{oas} + F_{c}$", r"$F_{success}$"),
    "failure": (r"failure $F_{cff} + F_{oaf}$", r"$F_{failure}$"),
    "net": (r"sum excluding distance $F_{success} - F_{failure}$", r"$F_{success} - F_{failure}$"),
    "distance": ("distance to the locked task (while locked)", r"$F_{d}$"),
    "total": (r"total $F_{success} - F_{failure} - F_{d}$ (while locked)", r"$F_{total}$"),
}
# Fitness terms whose sum excludes distance (§4.2.2.7.4: F_success − F_failure).
_SUCCESS_TERMS = ("trf", "oas", "coverage")
_FAILURE_TERMS = ("cff", "oaf")


@dataclass
class PlotReport:
    """What ``make_figures`` wrote and what it skipped (one line each)."""

    written: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _robot_colors(data: RunData) -> list:
    faulty = data.faulty()
    return [FAULTY_COLOR if faulty[i] else robot_color(i) for i in range(data.n)]


def _titled(what: str, data: RunData, width: int = 100) -> str:
    """A figure's title: what it shows, then the scenario that ran (wrapped to ``width``)."""
    return what + "\n" + "\n".join(textwrap.wrap(scenario_title(data), width))


def _save(fig: Figure, path: Path, report: PlotReport) -> None:
    fig.savefig(path, dpi=_DPI, metadata={"Software": None})
    report.written.append(path)


# -- paths (Figs 47-59) ------------------------------------------------------------------------
def _draw_scenery(ax, data: RunData) -> None:
    log = data.log
    x0, y0, x1, y1 = log["region"]
    heights = log["terrain_heights"]
    if np.ptp(heights) > 1e-9:  # every cell coloured (contourf leaves the minimum level blank)
        tx0, ty0, tx1, ty1 = log["terrain_region"]
        im = ax.imshow(
            heights,
            extent=(tx0, tx1, ty0, ty1),
            origin="lower",
            cmap=_TERRAIN_CMAP,
            alpha=0.5,
            interpolation="bilinear",
        )
        xs, ys = np.linspace(tx0, tx1, heights.shape[1]), np.linspace(ty0, ty1, heights.shape[0])
        ax.contour(xs, ys, heights, levels=10, colors="0.3", linewidths=0.4, alpha=0.6)
        ax.figure.colorbar(im, ax=ax, shrink=0.8, label="terrain height (m)")
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.0, ec="k"))
    for kind, cx, cy, hx, hy, yaw, _h in log["obstacles"]:
        if int(kind) == 1:
            ax.add_patch(Circle((cx, cy), hx, fc="0.35", ec="0.1", lw=0.5))
            continue
        c, s = math.cos(yaw), math.sin(yaw)
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array(
            [[c, s], [-s, c]]
        ) + (cx, cy)
        ax.add_patch(Polygon(corners, closed=True, fc="0.35", ec="0.1", lw=0.5))
    for bx0, by0, bx1, by1, start, stop in log["banned"]:
        label = (
            f"banned {start:g}–{stop:g} s" if math.isfinite(stop) else f"banned from {start:g} s"
        )
        ax.add_patch(
            Rectangle(
                (bx0, by0), bx1 - bx0, by1 - by0, fill=False, hatch="//", ec=FAULTY_COLOR, lw=0.8
            )
        )
        ax.annotate(label, (bx0, by1), fontsize=7, color=FAULTY_COLOR, va="bottom")
    tasks = log["task_samples"]
    if len(tasks):
        _ids, first = np.unique(tasks[:, 1], return_index=True)
        ax.scatter(
            tasks[first, 3],
            tasks[first, 4],
            marker="*",
            s=90,
            c="gold",
            ec="k",
            lw=0.5,
            zorder=4,
            label="task sources",
        )


def plot_paths(data: RunData) -> Figure:
    """Robot paths over the top view (Figs 47-59)."""
    fig = Figure(figsize=(8.2, 6.5), layout="constrained")
    ax = fig.add_subplot()
    if data.log is not None:
        _draw_scenery(ax, data)
        x0, y0, x1, y1 = data.log["region"]
    else:
        xy = data.poses[..., :2].reshape(-1, 2)
        (x0, y0), (x1, y1) = xy.min(axis=0), xy.max(axis=0)
    colors = _robot_colors(data)
    for i in range(data.n):
        p = data.poses[:, i, :2]
        ax.plot(p[:, 0], p[:, 1], lw=1.0, color=colors[i], label=f"robot {i}")
        ax.plot(*p[0], "o", mfc="none", mec=colors[i], ms=6)
        ax.plot(*p[-1], "s", color=colors[i], ms=5)
    pad = 0.02 * max(x1 - x0, y1 - y0, 1.0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    t_end = data.time[-1] if len(data.time) else 0.0
    title = f"robot paths, 0–{t_end:g} s (o start, ■ end)"
    if data.log is not None and len(data.log["coverage"]):
        title += f", coverage {100 * data.log['coverage'][-1]:.0f}%"
    ax.set_title(_titled(title, data), fontsize=9)
    if data.n <= 12:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


# -- coverage map (Figs 22-23, 60) -------------------------------------------------------------
def plot_coverage_map(data: RunData) -> Figure:
    """Team coverage map as a height map at half time and at the end (Figs 22-23, 60)."""
    log = data.log
    snaps, snap_t, cell = (
        log["coverage_snapshots"],
        log["coverage_snapshot_time"],
        float(log["coverage_cell"]),
    )
    picks = sorted({int(np.searchsorted(snap_t, snap_t[-1] / 2.0)), len(snap_t) - 1})
    fig = Figure(figsize=(6 * len(picks), 5.4))
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.04, top=0.84, wspace=0.1)
    zmax = max(1, int(snaps[picks[-1]].max()))
    for k, s in enumerate(picks):
        counts = snaps[s]
        m = counts.shape[0]
        ax = fig.add_subplot(1, len(picks), k + 1, projection="3d")
        gi, gj = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
        x, y, dz = gi.ravel() * cell, gj.ravel() * cell, counts.ravel().astype(float)
        if m <= 40:
            ax.bar3d(
                x,
                y,
                np.zeros_like(dz),
                0.9 * cell,
                0.9 * cell,
                dz,
                color=np.where(dz[:, None] > 0, (0.17, 0.63, 0.17, 0.9), (0.8, 0.8, 0.8, 0.6)),
                shade=True,
            )
        else:
            ax.plot_surface(gi * cell, gj * cell, counts.astype(float), cmap="viridis")
        covered = np.count_nonzero(counts)
        ax.set_title(
            f"t = {snap_t[s]:g} s: C = {covered}/{counts.size} = {100 * covered / counts.size:.0f}%",
            fontsize=9,
        )
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("visits (entries)")
        ax.set_zlim(0, zmax)
    m = snaps.shape[1]
    fig.suptitle(
        _titled(
            f"team coverage map, {m} × {m} cells of {cell:.3g} m "
            "(height = entries, one per robot per map update)",
            data,
        ),
        fontsize=10,
    )
    return fig


# -- fitness (Figs 82, 91) ---------------------------------------------------------------------
def _draw_series(ax, t: np.ndarray, y: np.ndarray, **style) -> None:
    """A line where ``y`` is defined throughout; dots where it is only defined at times (NaN
    elsewhere), so no broken line fragments or lone invisible samples."""
    ok = np.isfinite(y)
    if ok.all():
        ax.plot(t, y, lw=0.9, **style)
    elif ok.any():
        ax.plot(t[ok], y[ok], ls="none", marker=".", ms=2.5, **style)


def plot_fitness(data: RunData) -> Figure:
    """Each fitness term per robot over time; faulty robots in red (Figs 82, 91)."""
    names = data.meta["fitness_terms"]
    t, fit = data.log["time"], data.log["fitness"]
    cols = 2 if len(names) > 1 else 1
    rows = math.ceil(len(names) / cols)
    fig = Figure(figsize=(6.5 * cols, 2.5 * rows + 0.9), layout="constrained")
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False).ravel()
    colors = _robot_colors(data)
    for k, name in enumerate(names):
        ax = axes[k]
        title, symbol = FITNESS_LABELS.get(name, (name, name))
        for i in range(data.n):
            _draw_series(ax, t, fit[:, i, k], color=colors[i], label=f"robot {i}")
        values = fit[:, :, k][np.isfinite(fit[:, :, k])]
        if not values.size or np.max(np.abs(values)) < 1e-9:
            ax.set_ylim(-0.05, 1.0)
            ax.text(0.5, 0.5, "not activated (0)", transform=ax.transAxes, ha="center",
                    va="center", fontsize=8, color="0.4")  # fmt: skip
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(symbol, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.25)
    for ax in axes[len(names) :]:
        ax.set_visible(False)
    for ax in axes[max(0, len(names) - cols) : len(names)]:
        ax.set_xlabel("time (s)", fontsize=8)
        ax.xaxis.set_tick_params(labelbottom=True)
    if t.size:
        axes[0].set_xlim(min(0.0, float(t[0])), float(t[-1]))
    handles = [ax.get_legend_handles_labels() for ax in axes[: len(names)]]
    best = max(handles, key=lambda h: len(h[1]))
    fig.legend(*best, loc="outside lower center", ncol=min(data.n, 6), fontsize=7)
    fig.suptitle(
        _titled(
            "fitness functions per robot (dimensionless)"
            + (", faulty robot in red" if data.faulty().any() else ""),
            data,
        ),
        fontsize=10,
    )
    return fig


def fitness_sum_excluding_distance(data: RunData) -> np.ndarray | None:
    """(T, n) F_success − F_failure (§4.2.2.7.4, Fig 83), or None when the terms are missing."""
    names = data.meta["fitness_terms"] if data.meta else []
    fit = data.log["fitness"] if data.log is not None else None
    if "net" in names:
        return fit[:, :, names.index("net")]
    if all(n in names for n in _SUCCESS_TERMS + _FAILURE_TERMS):
        s = sum(fit[:, :, names.index(n)] for n in _SUCCESS_TERMS)
        return s - sum(fit[:, :, names.index(n)] for n in _FAILURE_TERMS)
    return None


# -- tasks (Fig 83) ----------------------------------------------------------------------------
def plot_tasks(data: RunData) -> Figure:
    """Tasks per robot and in total, percentage per robot, sum of fitness w/o distance (Fig 83),
    on one shared time axis."""
    t, done = data.log["time"], data.log["tasks_completed"].astype(float)
    fsum = fitness_sum_excluding_distance(data)
    panels = 3 if fsum is not None else 2
    fig = Figure(figsize=(7.5, 2.6 * panels + 0.6), layout="constrained")
    axes = fig.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]
    colors = _robot_colors(data)
    ax = axes[0]
    total = done.sum(axis=1)
    for i in range(data.n):
        ax.plot(t, done[:, i], color=colors[i], lw=1.0, label=f"robot {i}")
    ax.plot(t, total, "k--", lw=1.0, label="total")
    ax.set_ylabel("tasks reached")
    ax.set_title("tasks reached per robot and in total", fontsize=9)
    ax = axes[1]
    with np.errstate(invalid="ignore", divide="ignore"):
        pct = np.where(total[:, None] > 0, 100.0 * done / total[:, None], np.nan)
    for i in range(data.n):
        ax.plot(t, pct[:, i], color=colors[i], lw=1.0)
    ax.axhline(100.0 / data.n, color="0.5", lw=0.8, ls=":", label=f"fair share {100 / data.n:.0f}%")
    ax.set_ylabel("share of tasks (%)")
    ax.set_ylim(0, 100)
    ax.set_title("each robot's share of the tasks reached so far", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    if fsum is not None:
        ax = axes[2]
        for i in range(data.n):
            _draw_series(ax, t, fsum[:, i], color=colors[i])
        ax.set_ylabel(r"$F_{success} - F_{failure}$")
        ax.set_title("sum of fitness functions excluding distance (dimensionless)", fontsize=9)
    for ax in axes:
        ax.grid(alpha=0.25)
    if t.size:
        axes[0].set_xlim(min(0.0, float(t[0])), float(t[-1]))
    axes[-1].set_xlabel("time (s)")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=min(data.n + 1, 6), fontsize=7)  # fmt: skip
    fig.suptitle(_titled("task allocation over time", data), fontsize=10)
    return fig


# -- all ---------------------------------------------------------------------------------------
def make_figures(run_dir: Path | str, out_dir: Path | str | None = None) -> PlotReport:
    """Draw every figure the run's data allows into ``out_dir`` (default ``RUN_DIR/figures``)."""
    data = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else Path(run_dir) / "figures"
    out.mkdir(parents=True, exist_ok=True)
    report = PlotReport()
    _save(plot_paths(data), out / "paths.png", report)
    if data.log is None:
        report.notes.append(
            "no timeseries.npz (run log): no obstacles drawn; coverage, fitness, tasks skipped"
        )
        return report
    _save(plot_coverage_map(data), out / "coverage_map.png", report)
    if data.meta["fitness_terms"] and len(data.log["time"]):
        _save(plot_fitness(data), out / "fitness.png", report)
    else:
        report.notes.append("fitness.png skipped: the run logged no fitness terms")
    if "tasks_completed" in data.log and len(data.log["time"]):
        if fitness_sum_excluding_distance(data) is None:
            report.notes.append("tasks.png: no fitness terms, so no sum-of-fitness panel")
        _save(plot_tasks(data), out / "tasks.png", report)
    else:
        report.notes.append("tasks.png skipped: the run has no tasks")
    return report
