"""Reports of a sweep: ``report.json`` (plain named numbers) and ``report.md`` (tables and
figures), each result beside the thesis's value.

report.json: the MuJoCo backend's report keys at the top level (dotted keys become nested
objects), ``thesis`` with the same keys, ``kinematic`` repeating the keys for the kinematic
backend when it ran, and ``meta`` (experiment, scale, runs, status counts). A value that
cannot be computed (no finished run) is null.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from experiments.registry import Experiment, ReportKey
from mjswarm.outputs import write_json_atomic

STATS = ("mean", "std", "min", "max", "median", "count", "all")


def _clean(x: Any) -> float | bool | None:
    if x is None or isinstance(x, bool):
        return x
    x = float(x)
    return x if math.isfinite(x) else None


def select(
    rows: Iterable[dict[str, Any]], where: dict[str, Any] | None = None, status: str = "ok"
) -> list[dict[str, Any]]:
    """Rows with ``status`` whose columns equal every ``where`` value."""
    where = where or {}
    return [
        r for r in rows if r["status"] == status and all(r.get(k) == v for k, v in where.items())
    ]


def aggregate(values: Sequence[float], stat: str) -> float | bool | None:
    """``stat`` of the finite ``values`` (None when there are none; std is the sample σ, n−1;
    ``all``: whether every value is non-zero)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if stat == "count":
        return float(len(v))
    if stat == "all":
        return bool(np.all(v != 0.0)) if len(v) else None
    if len(v) == 0 or (stat == "std" and len(v) < 2):
        return None
    fn = {
        "mean": np.mean,
        "min": np.min,
        "max": np.max,
        "median": np.median,
        "std": lambda a: np.std(a, ddof=1),
    }[stat]
    return float(fn(v))


def _put(tree: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    for p in parts[:-1]:
        tree = tree.setdefault(p, {})
    tree[parts[-1]] = value


def key_value(key: ReportKey, rows: Sequence[dict[str, Any]]) -> float | bool | None:
    """One report key over one backend's rows."""
    return aggregate([r[key.metric] for r in select(rows, dict(key.where))], key.stat)


def numbers(
    exp: Experiment, rows: Sequence[dict[str, Any]]
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """(values, thesis values, flat {dotted key: (value, thesis)}) of one backend's rows."""
    values: dict[str, Any] = {}
    thesis: dict[str, Any] = {}
    flat: dict[str, tuple[Any, Any]] = {}
    for key in exp.report:
        v = key_value(key, rows)
        flat[key.key] = (v, key.thesis)
    if exp.derived is not None:
        for k, (v, t) in exp.derived(select(rows)).items():
            flat[k] = (_clean(v), _clean(t))
    for k, (v, t) in flat.items():
        _put(values, k, _clean(v))
        _put(thesis, k, _clean(t))
    return values, thesis, flat


def status_counts(rows: Sequence[dict[str, Any]]) -> dict[str, int]:
    counts = {"ok": 0, "unstable": 0, "error": 0}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return counts


def build_report(
    exp: Experiment, rows: Sequence[dict[str, Any]], scale: str, dynamics: Sequence[str], runs: int
) -> dict[str, Any]:
    """The report.json object."""
    by_dyn = {d: [r for r in rows if r["dynamics"] == d] for d in dynamics}
    values, thesis, _ = numbers(exp, by_dyn.get("mujoco", []))
    out: dict[str, Any] = dict(values)
    out["thesis"] = thesis
    if "kinematic" in by_dyn:
        out["kinematic"] = numbers(exp, by_dyn["kinematic"])[0]
    out["meta"] = {
        "experiment": exp.name,
        "section": exp.section,
        "description": exp.description,
        "scale": scale,
        "runs_per_point": runs,
        "dynamics": list(dynamics),
        "status": {d: status_counts(r) for d, r in by_dyn.items()},
    }
    return out


# -- report.md ----------------------------------------------------------------------------------


def _num(x: float | bool | None, digits: int = 4) -> str:
    if isinstance(x, bool):
        return "yes" if x else "no"
    if x is None or not math.isfinite(x):
        return "–"
    return f"{x:.{digits}g}"


def _results_table(exp: Experiment, by_dyn: dict[str, list[dict[str, Any]]]) -> list[str]:
    flats = {d: numbers(exp, r)[2] for d, r in by_dyn.items()}
    units = {k.key: k.unit for k in exp.report}
    notes = {k.key: k.note for k in exp.report}
    dyns = list(by_dyn)
    head = ["key", "unit", "thesis", *dyns, "MuJoCo − thesis", "note"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, (v, t) in flats.get("mujoco", {}).items():
        numeric = not isinstance(v, bool) and not isinstance(t, bool)
        diff = v - t if numeric and v is not None and t is not None else None
        cells = [
            f"`{k}`",
            units.get(k, ""),
            _num(t),
            *(_num(flats[d].get(k, (None, None))[0]) for d in dyns),
            _num(diff),
            notes.get(k, ""),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _points_table(exp: Experiment, rows: Sequence[dict[str, Any]]) -> list[str]:
    axes = exp.axis_names()
    metrics = exp.metrics
    head = [
        "point",
        "part",
        *axes,
        "dynamics",
        "ok / runs",
        *(f"{m.name} ({m.unit})" if m.unit else m.name for m in metrics),
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by_point: dict[int, list[dict[str, Any]]] = {}
    for r in rows:
        by_point.setdefault(r["point"], []).append(r)
    for pid in sorted(by_point):
        group = by_point[pid]
        first = group[0]
        ok = select(group)
        cells = [
            str(pid),
            first["part"],
            *(str(first.get(a, "")) for a in axes),
            first["dynamics"],
            f"{len(ok)} / {len(group)}",
        ]
        for m in metrics:
            mean, std = (
                aggregate([r[m.name] for r in ok], "mean"),
                aggregate([r[m.name] for r in ok], "std"),
            )
            cells.append(_num(mean) + (f" ± {_num(std, 3)}" if std is not None else ""))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _failures(rows: Sequence[dict[str, Any]], limit: int = 20) -> list[str]:
    bad = [r for r in rows if r["status"] != "ok"]
    if not bad:
        return []
    lines = [
        "",
        f"## Runs that did not finish ({len(bad)})",
        "",
        "| point | seed | dynamics | status | reason |",
        "|---|---|---|---|---|",
    ]
    for r in bad[:limit]:
        reason = str(r["reason"]).replace("|", "\\|")
        lines.append(f"| {r['point']} | {r['seed']} | {r['dynamics']} | {r['status']} | {reason} |")
    if len(bad) > limit:
        lines.append(f"| … | | | | {len(bad) - limit} more in results.csv |")
    return lines


def metric_figures(
    exp: Experiment, by_dyn: dict[str, list[dict[str, Any]]], fig_dir: Path
) -> list[tuple[str, str]]:
    """Per part and metric: mean ± σ against the part's first axis (one line per value of the
    other axes and per backend). Returns (file name, caption) pairs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []
    for part in exp.parts:
        if not part.axes:
            continue
        x_axis, others = part.axes[0], part.axes[1:]
        for m in exp.metrics:
            fig, ax = plt.subplots(figsize=(6, 3.6))
            drew = False
            for dyn, rows in by_dyn.items():
                rows = [r for r in rows if r["part"] == part.name]
                combos = sorted({tuple(r.get(a.name) for a in others) for r in rows}, key=str)
                for combo in combos:
                    sub = [r for r in rows if tuple(r.get(a.name) for a in others) == combo]
                    xs = list(dict.fromkeys(r[x_axis.name] for r in sub))
                    means, stds = [], []
                    for x in xs:
                        vals = [r[m.name] for r in select(sub, {x_axis.name: x})]
                        means.append(aggregate(vals, "mean"))
                        stds.append(aggregate(vals, "std") or 0.0)
                    pts = [
                        (i, x, mu, s)
                        for i, (x, mu, s) in enumerate(zip(xs, means, stds, strict=True))
                        if mu is not None
                    ]
                    if not pts:
                        continue
                    numeric = all(
                        isinstance(x, int | float) and not isinstance(x, bool) for x in xs
                    )
                    xv = [p[1] if numeric else p[0] for p in pts]
                    label = ", ".join(
                        [dyn] + [f"{a.name}={v}" for a, v in zip(others, combo, strict=True)]
                    )
                    ax.errorbar(
                        xv,
                        [p[2] for p in pts],
                        yerr=[p[3] for p in pts],
                        marker="o",
                        capsize=3,
                        linestyle="-" if dyn == "mujoco" else "--",
                        label=label,
                    )
                    if not numeric:
                        ax.set_xticks(range(len(xs)), [str(x) for x in xs], rotation=20)
                    drew = True
            if drew:
                ax.set_xlabel(x_axis.name)
                ax.set_ylabel(f"{m.name} ({m.unit})" if m.unit else m.name)
                ax.set_title(f"{exp.name}: {part.name}")
                ax.grid(alpha=0.3)
                ax.legend(fontsize=7)
                fig.tight_layout()
                name = f"{part.name}-{m.name}.png"
                fig.savefig(fig_dir / name, dpi=100)
                made.append(
                    (
                        name,
                        f"{m.description or m.name} against {x_axis.name} ({part.name}); mean ± σ over runs",
                    )
                )
            plt.close(fig)
    return made


def markdown(
    exp: Experiment,
    rows: Sequence[dict[str, Any]],
    scale: str,
    dynamics: Sequence[str],
    runs: int,
    figures: Sequence[tuple[str, str]],
) -> str:
    by_dyn = {d: [r for r in rows if r["dynamics"] == d] for d in dynamics}
    counts = {d: status_counts(r) for d, r in by_dyn.items()}
    lines = [
        f"# {exp.name}: {exp.description}",
        "",
        f"Thesis {exp.section}. Scale `{scale}`, {runs} runs per grid point, backends: {', '.join(dynamics)}.",
        "",
    ]
    for d, c in counts.items():
        lines.append(f"- {d}: {c['ok']} ok, {c['unstable']} unstable, {c['error']} error")
    if exp.report or exp.derived:
        lines += ["", "## Results beside the thesis", "", *_results_table(exp, by_dyn)]
    lines += ["", "## Per grid point (mean ± σ over finished runs)", "", *_points_table(exp, rows)]
    if figures:
        lines += ["", "## Figures", ""]
        for name, caption in figures:
            lines += [f"![{caption}](figures/{name})", "", f"*{caption}*", ""]
    lines += _failures(rows)
    return "\n".join(lines) + "\n"


def write_report(
    out: Path,
    exp: Experiment,
    rows: Sequence[dict[str, Any]],
    scale: str,
    dynamics: Sequence[str],
    runs: int,
) -> dict[str, Any]:
    """Write ``out/report.json``, ``out/report.md`` and ``out/figures/*.png``; returns the JSON object."""
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    by_dyn = {d: [r for r in rows if r["dynamics"] == d] for d in dynamics}
    figures = metric_figures(exp, by_dyn, fig_dir)
    if exp.figures is not None:
        figures += exp.figures(exp, by_dyn, fig_dir)
    report = build_report(exp, rows, scale, dynamics, runs)
    write_json_atomic(out / "report.json", report)
    tmp = out / ".report.md.tmp"
    tmp.write_text(markdown(exp, rows, scale, dynamics, runs, figures))
    tmp.replace(out / "report.md")
    return report
