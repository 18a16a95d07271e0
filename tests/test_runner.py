"""The experiment runner: registered experiments end to end, identical results across backends
and worker counts, resume after a kill, failing runs recorded, reports beside the thesis."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments import experiment_command, runner, sweep_backends
from experiments.catalog import all_experiments, get_experiment
from experiments.experiment_command import command
from experiments.registry import Experiment, Metric, Part, Scale
from experiments.runner import run_sweep
from experiments.studies.common import robots_mean
from experiments.sweep_errors import SweepError
from mjswarm.cli import build_parser
from mjswarm.run_records import RunResult
from mjswarm.sim import Simulation

REPO = Path(__file__).resolve().parent.parent


def _rows(path: Path) -> list[dict[str, str]]:
    with (path / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def _without_wall(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def _cli(*args: str) -> int:
    return command(build_parser().parse_args(["experiment", *args]))


def _flatten(tree: dict, prefix: str = "") -> set[str]:
    keys = set()
    for k, v in tree.items():
        keys |= _flatten(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k}
    return keys


@pytest.mark.parametrize("name", sorted(all_experiments()))
def test_every_registered_experiment_runs_end_to_end_at_tiny_scale(name, tmp_path):
    exp = get_experiment(name)
    outcome = run_sweep(exp, tmp_path, scale="tiny", workers=1)
    rows = _rows(tmp_path)
    runs = exp.scale("tiny").runs
    assert len(rows) == len({(r["point"], r["seed"]) for r in rows}) == outcome.done
    assert outcome.done == len(exp.points("tiny")) * runs
    assert {r["dynamics"] for r in rows} == set(exp.dynamics)
    assert [r["status"] for r in rows] == ["ok"] * len(rows), [r["reason"] for r in rows]
    report = json.loads((tmp_path / "report.json").read_text())
    keys = _flatten({k: v for k, v in report.items() if k not in ("thesis", "kinematic", "meta")})
    assert keys == _flatten(report["thesis"]) and keys >= {k.key for k in exp.report}
    if "kinematic" in report["meta"]["dynamics"]:
        assert _flatten(report["kinematic"]) == keys
    md = (tmp_path / "report.md").read_text()
    assert f"# {name}:" in md and "## Per grid point" in md


def test_list_shows_each_experiment_with_its_section_and_backends(capsys):
    assert _cli("--list") == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(all_experiments())
    by_name = {line.split()[0]: line for line in out}
    for name, exp in all_experiments().items():
        assert exp.section in by_name[name] and "mujoco+kinematic" in by_name[name]


def test_thesis_reference_values_are_registered():
    report = {k.key: k.thesis for e in all_experiments().values() for k in e.report}
    assert report["fairness_all_six"] == 0.0217 and report["fairness_distance_only"] == 0.0439
    assert report["fairness_coverage_only"] == 0.0293 and report["fairness_trf_only"] == 0.0847
    assert report["heuristic_mean_s"] == 704.3 and report["adaptive_mean_s"] == 500.6
    assert report["heuristic_std_s"] == 242.1 and report["adaptive_std_s"] == 114.3
    assert report["coverage_pct.100"] == 27.55 and report["coverage_pct.900"] == 100.0
    for shape in ("rectangular", "partially_concave", "concave", "strongly_concave"):
        assert report[f"reached.{shape}"] is True and report[f"contacts.{shape}"] == 0.0
    for study in ("target_lock", "obstacle_avoidance", "motor_degradation"):
        assert report[f"{study}.faulty_allocations_while_excluded"] == 0.0
        assert report[f"{study}.excluded_intervals"] == 1.0
    assert report["target_lock.recovery_s"] == -40.0
    assert report["obstacle_avoidance.recovery_s"] == 168.0
    assert report["motor_degradation.recovery_s"] == 910.0


def test_every_grid_point_of_every_scale_is_a_valid_scenario():
    from experiments.single_run import build_scenario

    for exp in all_experiments().values():
        for scale in exp.scales:
            for point in exp.points(scale):
                scenario = build_scenario(exp, point, 7, scale)
                assert scenario.run.seed == 7 and scenario.run.dynamics == point.params["dynamics"]


def test_local_pool_and_inline_runs_give_identical_rows(tmp_path):
    exp = get_experiment("smoke")
    run_sweep(exp, tmp_path / "one", scale="tiny", runs=2, workers=1)
    run_sweep(exp, tmp_path / "two", scale="tiny", runs=2, workers=2)
    one, two = _rows(tmp_path / "one"), _rows(tmp_path / "two")
    assert len(one) == 2 * len(exp.points("tiny"))
    assert _without_wall(one) == _without_wall(two)
    # the rows differ by seed and point, so the comparison is a real one
    assert len({r["distance_m"] for r in one}) > 1


def test_ray_backend_gives_identical_rows_to_local(tmp_path):
    pytest.importorskip("ray")
    exp = get_experiment("smoke")
    overrides = ("swarm.max_speed=2.0",)
    run_sweep(exp, tmp_path / "local", scale="tiny", runs=1, workers=1, extra=overrides)
    run_sweep(
        exp, tmp_path / "ray", scale="tiny", runs=1, workers=2, backend="ray", extra=overrides
    )
    assert _without_wall(_rows(tmp_path / "local")) == _without_wall(_rows(tmp_path / "ray"))
    assert os.environ.get("RAY_USAGE_STATS_ENABLED") == "0"


def test_killed_sweep_resumes_with_no_run_lost_or_duplicated(tmp_path):
    out = tmp_path / "sweep"
    cmd = [
        sys.executable,
        "-m",
        "mjswarm.cli",
        "experiment",
        "smoke",
        "--scale",
        "tiny",
        "--runs",
        "4",
        "--workers",
        "2",
        "--set",
        "run.duration=2.0",
        "--out",
        str(out),
        "--quiet",
    ]
    proc = subprocess.Popen(
        cmd, cwd=REPO, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    before: list[dict[str, str]] = []
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "results.csv").exists():
                before = _rows(out)
                if len(before) >= 2:
                    break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the whole sweep: driver and workers
        proc.wait()
    before = _rows(out)
    total = 4 * len(get_experiment("smoke").points("tiny"))
    assert 2 <= len(before) < total, "the sweep was not killed midway"
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    after = _rows(out)
    keys = [(r["point"], r["seed"]) for r in after]
    assert len(after) == total and len(set(keys)) == total
    assert keys == sorted(keys, key=lambda k: (int(k[0]), int(k[1])))
    kept = {(r["point"], r["seed"]): r for r in after}
    for r in before:  # what finished before the kill is kept as it was
        assert kept[(r["point"], r["seed"])] == r
    assert (out / "report.json").exists()


def test_run_interrupted_in_a_worker_leaves_the_sweep_incomplete_and_resumable(
    tmp_path, monkeypatch
):
    exp = get_experiment("smoke")

    def pool(exp, jobs, scale, extra, workers):  # a worker whose second run was interrupted
        for k, (job, row) in enumerate(sweep_backends.run_inline(exp, jobs, scale, extra)):
            yield job, (dict(row, status="interrupted") if k == 1 else row)

    monkeypatch.setattr(runner, "run_pool", pool)
    cut = run_sweep(exp, tmp_path, scale="tiny", runs=1, workers=2)
    total = len(exp.points("tiny"))
    assert cut.interrupted and cut.done == total - 1
    assert len(_rows(tmp_path)) == total - 1 and not (tmp_path / "report.json").exists()
    monkeypatch.undo()
    rest = run_sweep(exp, tmp_path, scale="tiny", runs=1, workers=1)
    assert not rest.interrupted and rest.done == 1 and rest.skipped == total - 1
    assert len(_rows(tmp_path)) == total and (tmp_path / "report.json").exists()


def explode_on_odd_seed(summary, sim):
    if summary["seed"] % 2:
        raise RuntimeError("synthetic failure")
    return 1.0


FLAKY = Experiment(
    name="flaky",
    description="one metric fails on odd seeds",
    section="test",
    overrides=("world.size=20.0", "tasks.specs=[]", "run.duration=0.2"),
    parts=(Part("p"),),
    metrics=(
        Metric("ok_metric", explode_on_odd_seed),
        Metric("energy_j", robots_mean("energy_j"), "J"),
    ),
    scales={"tiny": Scale(4)},
    dynamics=("mujoco",),
)


def test_failing_run_is_recorded_with_its_reason_and_the_sweep_continues(tmp_path):
    outcome = run_sweep(FLAKY, tmp_path, scale="tiny", workers=1)
    rows = _rows(tmp_path)
    assert [r["status"] for r in rows] == ["ok", "error", "ok", "error"]
    assert all("synthetic failure" in r["reason"] for r in rows if r["status"] == "error")
    assert all(r["energy_j"] == "nan" for r in rows if r["status"] == "error")
    assert all(float(r["energy_j"]) > 0 for r in rows if r["status"] == "ok")
    assert outcome.counts == {"ok": 2, "unstable": 0, "error": 2}
    assert "synthetic failure" in (tmp_path / "report.md").read_text()
    # a rerun keeps failed runs as results: nothing is run again
    again = run_sweep(FLAKY, tmp_path, scale="tiny", workers=1)
    assert again.done == 0 and again.skipped == 4


def test_command_exits_1_when_a_run_failed_but_finishes_the_sweep(tmp_path, monkeypatch):
    monkeypatch.setattr(experiment_command, "get_experiment", lambda name: FLAKY)
    assert (
        _cli("flaky", "--scale", "tiny", "--workers", "1", "--out", str(tmp_path), "--quiet") == 1
    )
    assert len(_rows(tmp_path)) == 4 and (tmp_path / "report.json").exists()


def test_unstable_run_is_a_row_with_its_reason_and_the_sweep_goes_on(tmp_path, monkeypatch):
    real_run = Simulation.run

    def run(self, *args, **kwargs):
        result = real_run(self, *args, **kwargs)
        if self.scenario.run.seed == 2:
            return RunResult(
                "unstable", "MuJoCo warning mjWARN_BADQACC at t=0.1 s", result.sim_time, 0.0
            )
        return result

    monkeypatch.setattr(Simulation, "run", run)
    outcome = run_sweep(
        dataclasses.replace(FLAKY, metrics=FLAKY.metrics[1:]),
        tmp_path,
        scale="tiny",
        workers=1,
    )
    rows = _rows(tmp_path)
    assert [r["status"] for r in rows] == ["ok", "ok", "unstable", "ok"]
    assert "BADQACC" in rows[2]["reason"] and rows[2]["energy_j"] == "nan"
    assert outcome.counts["unstable"] == 1
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["meta"]["status"]["mujoco"] == {"ok": 3, "unstable": 1, "error": 0}


def sim_time(summary, sim):
    return summary["sim_time_s"]


def _drive(stop_when=None) -> Experiment:
    return Experiment(
        name="drive",
        description="one robot drives to a waypoint",
        section="test",
        overrides=(
            "world.size=20.0",
            'controller.name="waypoint"',
            "controller.waypoints=[[15.0, 15.0]]",
            "tasks.specs=[]",
            "swarm.count=1",
        ),
        parts=(Part("p"),),
        metrics=(Metric("sim_time_s", sim_time, "s"), Metric("energy_j", robots_mean("energy_j"))),
        scales={"tiny": Scale(1, ("run.duration=2.0",))},
        dynamics=("mujoco",),
        stop_when=stop_when,
        stop_check_s=0.5,
    )


def test_stop_rule_ends_a_run_early_with_the_same_result_as_a_shorter_run(tmp_path):
    stopped = run_sweep(_drive(lambda sim: sim.time >= 1.4), tmp_path / "a", scale="tiny")
    short = run_sweep(_drive(), tmp_path / "b", scale="tiny", extra=("run.duration=1.5",))
    full = run_sweep(_drive(), tmp_path / "c", scale="tiny")
    (a,), (b,), (c,) = stopped.rows, short.rows, full.rows
    assert a["sim_time_s"] == pytest.approx(1.5) and c["sim_time_s"] == pytest.approx(2.0)
    assert a["energy_j"] == b["energy_j"] < c["energy_j"]


def test_a_part_limited_to_some_scales_is_left_out_of_the_others():
    exp = get_experiment("fairness")
    small = {p.part for p in exp.points("small")}
    assert {p.part for p in exp.points("tiny")} == small | {"ten_tasks"}
    assert "all_six" in small and "ten_tasks" not in small
    assert [p.id for p in exp.points("small")] == list(range(len(exp.points("small"))))


def test_more_runs_only_adds_new_seeds(tmp_path):
    exp = get_experiment("smoke")
    first = run_sweep(exp, tmp_path, scale="tiny", runs=1, workers=1, report=False)
    second = run_sweep(exp, tmp_path, scale="tiny", runs=2, workers=1, report=False)
    assert second.skipped == first.done and second.done == first.done
    assert sorted({r["seed"] for r in _rows(tmp_path)}) == ["0", "1"]


def test_folder_of_another_sweep_or_swept_override_is_refused(tmp_path):
    exp = get_experiment("smoke")
    run_sweep(exp, tmp_path, scale="tiny", runs=1, workers=1, report=False)
    with pytest.raises(SweepError, match="scale"):
        run_sweep(exp, tmp_path, scale="small", runs=1, workers=1)
    longer = dataclasses.replace(exp, overrides=(*exp.overrides, "run.duration=0.7"))
    with pytest.raises(SweepError, match="definition changed"):
        run_sweep(longer, tmp_path, scale="tiny", runs=1, workers=1)
    with pytest.raises(SweepError, match="swarm.count"):
        run_sweep(exp, tmp_path / "other", scale="tiny", extra=("swarm.count=4",))
