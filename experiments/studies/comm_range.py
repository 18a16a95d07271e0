"""``comm-range``: the effect of communication range on target reaching (thesis §6.4, Table 10,
Figs 74-81) and the §6.4.1 neural-network model.

Protocol (§6.4): robots (4 and 8, and 6 to test the network) start at the centre of an
obstacle-free 100 × 100 m region, half of them with primary type 0 and half type 1; N
correlated tasks of two independent subtasks (types 0 and 1, Λ = 1 s), deployed at random at
least PSR = 10 m apart and not replaced; communication range 0 (none) to 150 m (everyone);
the run lasts until no task is left (capped by ``run.duration``). TAR is the time at which the
last task was completed; a run that ends with tasks left has TAR NaN and is counted.

The network (``experiments.nnmodel``) maps (robots, tasks, range) → mean TAR per grid point.
It is fitted on the 4- and 8-robot means and tested on the 6-robot means (§6.4.1, Fig 77).
The thesis reports a training MSE of 0.0005 (scaled units) and no test error number ("the
shapes of the curves are similar ... the neural network does not give correct results").

Summary keys: ``tasks.active`` (tasks left), ``tasks.completed_tasks``, and the completion
log (``tasks.completion_log`` or the run's ``sim.tasks.completion_log``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from experiments.registry import Axis, Experiment, Metric, Part, ReportKey, Scale
from experiments.studies.common import BEHAVIOR, NO_OBSTACLES, all_tasks_done_time, no_task_left
from experiments.studies.target_reaching import fraction_reached

ROBOTS = (4, 6, 8)
TRAIN_ROBOTS, TEST_ROBOTS = (4, 8), 6
TASKS = (5, 10, 15, 25, 30, 35)
RANGES = (0.0, 25.0, 50.0, 75.0, 100.0, 125.0, 150.0)
# Weight decay of the §6.4.1 fit: with run-to-run noise of a few % it keeps the 6-robot
# interpolation stable, and the training MSE stays near the thesis's 0.0005 (thesis-notes.md).
WEIGHT_DECAY = 1e-2
CORRELATED = (
    'tasks.specs=[{kind="correlated", count={v}, subtasks=['
    '{kind="uncorrelated", sensor_type=0, execution_time=1.0}, '
    '{kind="uncorrelated", sensor_type=1, execution_time=1.0}]}]'
)


def point_means(rows: list[dict[str, Any]]) -> dict[tuple[int, int, float], float]:
    """Mean TAR (s) per (robots, tasks, range) over the finished runs with a finite TAR."""
    groups: dict[tuple[int, int, float], list[float]] = {}
    for r in rows:
        if np.isfinite(r["tar_s"]):
            groups.setdefault((r["robots"], r["tasks"], r["range_m"]), []).append(r["tar_s"])
    return {k: float(np.mean(v)) for k, v in sorted(groups.items())}


def fit_model(rows: list[dict[str, Any]], seed: int = 0):
    """(network, train keys, test keys, means) from finished rows; network None when there are
    fewer than 4 training points."""
    from experiments.nnmodel import fit_network  # lazy: scipy.optimize, only when fitting

    means = point_means(rows)
    train = [k for k in means if k[0] in TRAIN_ROBOTS]
    test = [k for k in means if k[0] == TEST_ROBOTS]
    if len(train) < 4:
        return None, train, test, means
    net = fit_network(
        np.array(train, dtype=float),
        np.array([means[k] for k in train]),
        np.random.default_rng(seed),
        weight_decay=WEIGHT_DECAY,
    )
    return net, train, test, means


def nn_report(rows: list[dict[str, Any]]) -> dict[str, tuple[float | None, float | None]]:
    """The §6.4.1 keys: training MSE (scaled), training and 6-robot test RMSE (s), and the test's
    mean absolute error in % of the measured TAR."""
    net, train, test, means = fit_model(rows)
    out: dict[str, tuple[float | None, float | None]] = {
        "nn.train_mse_scaled": (None, 0.0005),
        "nn.train_rmse_s": (None, None),
        "nn.test_rmse_s": (None, None),
        "nn.test_mean_abs_pct": (None, None),
        "nn.train_points": (float(len(train)), None),
        "nn.test_points": (float(len(test)), None),
    }
    if net is None:
        return out
    y_train = np.array([means[k] for k in train])
    out["nn.train_mse_scaled"] = (net.train_mse, 0.0005)
    out["nn.train_rmse_s"] = (
        float(np.sqrt(np.mean((net.predict(np.array(train, float)) - y_train) ** 2))),
        None,
    )
    if test:
        y = np.array([means[k] for k in test])
        err = net.predict(np.array(test, float)) - y
        out["nn.test_rmse_s"] = (float(np.sqrt(np.mean(err**2))), None)
        out["nn.test_mean_abs_pct"] = (
            float(100.0 * np.mean(np.abs(err) / np.maximum(y, 1e-9))),
            None,
        )
    return out


def figures(
    exp: Experiment, by_dyn: dict[str, list[dict[str, Any]]], fig_dir: Path
) -> list[tuple[str, str]]:
    """Figs 74, 75, 77: TAR against range, one line per task count, measured and the network's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []
    for dyn, rows in by_dyn.items():
        ok = [r for r in rows if r["status"] == "ok"]
        net, _, _, means = fit_model(ok)
        robots = sorted({k[0] for k in means})
        if not robots:
            continue
        fig, axes = plt.subplots(1, len(robots), figsize=(4.5 * len(robots), 3.6), squeeze=False)
        fine = np.linspace(min(RANGES), max(RANGES), 61)
        for ax, n in zip(axes[0], robots, strict=True):
            for tasks in sorted({k[1] for k in means if k[0] == n}):
                ks = [k for k in means if k[0] == n and k[1] == tasks]
                line = ax.plot(
                    [k[2] for k in ks], [means[k] for k in ks], "o-", label=f"{tasks} tasks"
                )[0]
                if net is not None:
                    x = np.column_stack([np.full_like(fine, n), np.full_like(fine, tasks), fine])
                    ax.plot(fine, net.predict(x), "--", color=line.get_color(), linewidth=1)
            role = "test" if n == TEST_ROBOTS else "training"
            ax.set_title(f"{n} robots ({role}); dashed: network")
            ax.set_xlabel("communication range (m)")
            ax.set_ylabel("TAR (s)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.tight_layout()
        name = f"tar-vs-range-{dyn}.png"
        fig.savefig(fig_dir / name, dpi=100)
        plt.close(fig)
        made.append(
            (
                name,
                f"TAR against communication range ({dyn}); the §6.4.1 network dashed (Figs 74, 75, 77)",
            )
        )
    return made


COMM_RANGE = Experiment(
    name="comm-range",
    description="total target reaching time against communication range, robots and tasks; NN model",
    section="§6.4 Figs 74-81",
    overrides=BEHAVIOR
    + NO_OBSTACLES
    + (
        "swarm.primary_types=[0, 1]",
        'tasks.deployment="random"',
        "tasks.min_separation=10.0",
        "tasks.respawn=false",
    ),
    parts=(
        Part(
            "tar",
            axes=(
                Axis("robots", ROBOTS, key="swarm.count", scaled={"tiny": (4,)}),
                Axis("tasks", TASKS, template=CORRELATED, scaled={"small": (5, 15), "tiny": (5,)}),
                Axis(
                    "range_m",
                    RANGES,
                    key="comms.range",
                    # small: none, the thesis's optimum (50-75 m, Fig 74) and everyone
                    scaled={"small": (0.0, 50.0, 75.0, 150.0), "tiny": (50.0,)},
                ),
            ),
        ),
    ),
    metrics=(
        Metric(
            "tar_s", all_tasks_done_time, "s", "time until every task was executed (NaN: some left)"
        ),
        Metric("reached_fraction", fraction_reached, "", "tasks completed / deployed"),
    ),
    report=tuple(
        ReportKey(
            f"tar_s.robots{n}.tasks{t}.range{c:g}",
            "tar_s",
            where={"robots": n, "tasks": t, "range_m": c},
            unit="s",
            note=f"Fig {({4: 74, 8: 75, 6: 77})[n]} (values not in the text)",
        )
        for n in ROBOTS
        for t in TASKS
        for c in RANGES
    ),
    derived=nn_report,
    figures=figures,
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(1, ("run.duration=1800.0",)),
        "full": Scale(100, ("run.duration=3600.0",)),
    },
    stop_when=no_task_left,
)
