"""The command line: summary.json, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import mujoco


def _mjswarm(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "mjswarm.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


def test_run_writes_valid_summary_json(tmp_path):
    out = tmp_path / "run"
    mjcf_file = tmp_path / "world.xml"
    proc = _mjswarm(
        "run",
        "--set",
        "run.duration=3",
        "--out",
        str(out),
        "--quiet",
        "--dump-mjcf",
        str(mjcf_file),
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert summary["sim_time_s"] == 3.0
    assert summary["dynamics"] == "mujoco" and summary["seed"] == 0
    assert summary["wall_time_s"] > 0 and summary["real_time_factor"] > 0
    assert len(summary["robots"]) == 5
    for r in summary["robots"]:
        assert set(r) >= {
            "id",
            "distance_m",
            "energy_j",
            "collisions",
            "tasks_completed",
            "final_pose",
        }
        assert len(r["final_pose"]) == 4
    assert "completed_tasks" in summary["tasks"]
    assert (out / "trajectory.npz").is_file()
    ran = json.loads(
        (out / "scenario.json").read_text()
    )  # the resolved scenario, overrides applied
    assert ran["run"]["duration"] == 3.0 and ran["run"]["seed"] == 0 and ran["swarm"]["count"] == 5
    assert mujoco.MjModel.from_xml_string(mjcf_file.read_text()).nu == 10


def test_bad_scenario_file_exits_2_with_key_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[swarm]\ncount = 'many'\n")
    proc = _mjswarm("run", str(bad), "--quiet", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith("error:") and "swarm.count" in line and str(bad) in line


def test_bad_override_exits_2_naming_key(tmp_path):
    proc = _mjswarm("run", "--set", "run.control_hz=-5", "--quiet", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "run.control_hz" in proc.stderr and "Traceback" not in proc.stderr


def test_missing_scenario_file_exits_2(tmp_path):
    proc = _mjswarm("run", str(tmp_path / "nope.toml"), "--quiet")
    assert proc.returncode == 2 and "nope.toml" in proc.stderr


def test_help_documents_every_option():
    proc = _mjswarm("run", "--help")
    assert proc.returncode == 0
    for opt in ("--set", "--out", "--quiet", "--dump-mjcf"):
        assert opt in proc.stdout


def test_version_names_mjswarm_and_mujoco():
    proc = _mjswarm("--version")
    assert proc.returncode == 0
    assert proc.stdout.startswith("mjswarm 0.") and f"mujoco {mujoco.__version__}" in proc.stdout


def test_final_line_names_every_file_the_run_wrote(tmp_path):
    from argparse import Namespace

    from mjswarm.cli import final_line
    from mjswarm.run_records import RunResult

    out = tmp_path / "run"
    out.mkdir()
    names = ["summary.json", "scenario.json", "trajectory.npz", "timeseries.npz"]
    for name in names:
        (out / name).write_text("x")
    video, rrd = tmp_path / "v.mp4", tmp_path / "r.rrd"
    video.write_text("x")
    rrd.write_text("x")
    args = Namespace(video=str(video), video_speed=10.0, video_fps=30.0, rerun=str(rrd))
    line = final_line(RunResult("ok", None, 60.0, 6.0), out, args)
    assert all(name in line for name in names) and "timeseries.json" not in line
    assert str(video) in line and "10× speed-up" in line and str(rrd) in line
    assert "10.0× real time" in line
    assert "9× speed-up" in final_line(RunResult("ok", None, 60.0, 6.0), out, args, 9.0)
    bare = final_line(RunResult("ok", None, 60.0, 6.0), out, Namespace(video=None, rerun=None))
    assert "video" not in bare and "Rerun" not in bare
