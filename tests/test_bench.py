"""The benchmark suite runs and reports its fields (no timing asserts: timings are for BENCHMARKS.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mjswarm.bench import bench_obstacles, bench_scenario, scaling_exponents
from mjswarm.bench_pairs import collected, loop_us
from mjswarm.bench_pairs import main as pairs_main
from mjswarm.world.obstacles import covered_fraction, shape_primitives

CASE_FIELDS = {
    "robots": int,
    "dynamics": str,
    "robot_seconds_per_wall_second": float,
    "raw_robot_seconds_per_wall_second": float,
    "overhead_ratio": float,
    "sense_us_per_robot_tick": float,
    "peak_rss_mb": float,
    "world_s": float,
    "compile_s": float,
    "build_peak_rss_mb": float,
}


def test_bench_json_has_every_case_field_for_both_backends():
    cmd = [
        sys.executable,
        "-m",
        "mjswarm.bench",
        "--robots",
        "3",
        "--seconds",
        "0.5",
        "--dynamics",
        "mujoco",
        "kinematic",
        "--json",
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True)
    report = json.loads(out.stdout)
    cases = report["cases"]
    assert [(c["robots"], c["dynamics"]) for c in cases] == [(3, "mujoco"), (3, "kinematic")]
    for case in cases:
        for key, kind in CASE_FIELDS.items():
            assert isinstance(case[key], kind), key
        assert case["status"] == "ok"
        assert case["robot_seconds_per_wall_second"] > 0
        assert case["overhead_ratio"] > 0
        assert case["peak_rss_mb"] > 10
    assert report["machine"]["cpu_count"] >= 1


def test_profiled_bench_bounds_each_case_by_the_time_in_its_mujoco_calls(tmp_path):
    cmd = [sys.executable, "-m", "mjswarm.bench", "--robots", "3", "--seconds", "0.5"]
    cmd += ["--dynamics", "mujoco", "kinematic", "--json", "--profile-dir", str(tmp_path)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True)
    for case in json.loads(out.stdout)["cases"]:
        calls = case["mujoco_calls_us_per_robot_tick"]
        # the sensors cast their own rays (mjswarm.ray_kernels), so the MuJoCo calls are the
        # backend's: physics steps, or the kinematic backend's frames
        assert not {"mj_multiRay", "mj_ray"} & set(calls)
        assert ("mj_step" in calls) == (case["dynamics"] == "mujoco")
        assert ("mj_kinematics" in calls) == (case["dynamics"] == "kinematic")
        # the MuJoCo calls are part of the loop's time, so the loop is slower than the bound
        assert case["mujoco_only_robot_seconds_per_second"] > case["robot_seconds_per_wall_second"]
        assert (tmp_path / f"{case['dynamics']}-3.prof").stat().st_size > 0


def test_bench_world_is_the_thesis_region_with_the_same_obstacles_for_every_robot_count():
    small, large = bench_scenario(5, 1.0), bench_scenario(50, 1.0, "kinematic")
    assert small.world.size == 100.0
    assert small.world.obstacles.items == large.world.obstacles.items
    assert large.run.dynamics == "kinematic"
    prims = [p for spec in bench_obstacles() for p in shape_primitives(spec)]
    assert covered_fraction(prims, 100.0) == pytest.approx(0.105, abs=0.002)  # thesis §6.5.1.2


def test_scaling_exponent_is_the_log_log_slope_per_backend():
    cases = [
        {"robots": n, "dynamics": d, "status": "ok", "wall_s_per_tick": 1e-4 * n**k}
        for d, k in (("mujoco", 1.0), ("kinematic", 0.5))
        for n in (5, 50, 200)
    ]
    got = scaling_exponents(cases)
    assert got["mujoco"] == pytest.approx(1.0)
    assert got["kinematic"] == pytest.approx(0.5)


def test_sweep_benchmark_times_one_and_two_workers_on_identical_rows():
    cmd = [sys.executable, "-m", "mjswarm.bench", "--sweep", "4", "--sweep-seconds", "0.5"]
    out = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=120, check=True)
    case = json.loads(out.stdout)["sweep"]
    assert case["experiment"] == "smoke"
    assert case["runs"] == 6  # 4 runs over the smoke study's 3 points: 2 seeds each
    assert case["workers"] == 2
    assert case["identical_rows"] is True
    assert case["wall_s_1"] > 0 and case["wall_s_n"] > 0
    assert case["ratio"] == pytest.approx(case["wall_s_n"] / case["wall_s_1"])


def test_sweep_benchmark_rejects_a_single_worker_with_exit_status_2():
    cmd = [sys.executable, "-m", "mjswarm.bench", "--sweep", "4", "--sweep-workers", "1"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "--sweep-workers" in out.stderr and "Traceback" not in out.stderr


def test_bench_pairs_times_two_trees_alternately_and_prints_each_ratio(capsys):
    root = Path(__file__).resolve().parents[1]
    assert (
        pairs_main([str(root), str(root), "--robots", "2", "--seconds", "0.5", "--pairs", "2"]) == 0
    )
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines[1:] if "median" not in line]
    assert len(rows) == 2 and all(r[0] == "2" for r in rows)
    for _, a, b, ratio in rows:
        assert float(a) > 0 and float(b) > 0
        assert abs(float(ratio) - float(b) / float(a)) < 0.002
    assert "median B / A" in lines[-1]


def test_bench_pairs_runs_each_trees_own_code_wherever_it_is_started(tmp_path, monkeypatch):
    # a decoy checkout in the working directory: `python -c` puts that directory first on
    # sys.path, so a child started there would import its code instead of the tree's
    decoy = tmp_path / "mjswarm"
    decoy.mkdir()
    (decoy / "__init__.py").write_text("raise ImportError('the decoy, not the tree')\n")
    monkeypatch.chdir(tmp_path)
    root = Path(__file__).resolve().parents[1]
    assert loop_us(root, 2, 0.5, "kinematic") > 0
    with pytest.raises(RuntimeError, match="not the tree"):
        loop_us(tmp_path, 2, 0.5, "kinematic")  # the decoy as a tree: its own code runs


def test_bench_pairs_refuses_a_folder_that_is_not_a_code_tree(tmp_path):
    with pytest.raises(SystemExit) as exit_:
        pairs_main([str(tmp_path), str(tmp_path)])
    assert exit_.value.code == 2


def test_bench_pairs_reads_the_instruction_count_off_callgrinds_summary():
    stderr = (
        "==12== Events    : Ir\n==12== Collected : 10482556940\n"
        "==12==\n==12== I refs: 10,482,556,940\n"
    )
    assert collected(stderr) == 10482556940
    with pytest.raises(RuntimeError):
        collected("==12== I refs: 10\n")
