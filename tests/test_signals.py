"""Nothing hung: every signal a user or a scheduler sends ends ``mjswarm run`` with status
"interrupted" and complete files, and ``mjswarm experiment`` leaves no process behind."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from mjswarm.interrupts import signals_held, stop_on_signals

REPO = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


class _Stderr:
    """Collects a child's stderr in a thread (the progress bar never ends a line)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.text = ""
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc: subprocess.Popen) -> None:
        while chunk := os.read(proc.stderr.fileno(), 4096):
            self.text += chunk.decode(errors="replace")

    def wait_for(self, text: str, proc: subprocess.Popen, timeout: float = 120) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.text:
            assert proc.poll() is None, f"ended before {text!r}: {self.text}"
            assert time.monotonic() < deadline, f"no {text!r} in {timeout} s"
            time.sleep(0.02)

    def join(self) -> str:
        self._thread.join(10)
        return self.text


@pytest.mark.parametrize(
    "signals",
    [(signal.SIGTERM,), (signal.SIGHUP,), (signal.SIGINT, signal.SIGINT)],
    ids=["SIGTERM", "SIGHUP", "SIGINT-twice"],
)
def test_signal_ends_the_run_interrupted_with_complete_files(tmp_path, signals):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mjswarm.cli", "run", "--out", str(out)]
        + ["--set", "run.duration=600", "--set", 'run.dynamics="kinematic"'],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        env=ENV,
    )
    err = _Stderr(proc)
    try:
        err.wait_for("RTF", proc)  # the run is under way (the bar shows its speed)
        for k, sig in enumerate(signals):
            if k:
                time.sleep(0.05)  # the second one lands while the first is being handled
            proc.send_signal(sig)
        proc.wait(120)
    finally:
        proc.kill()
    stderr = err.join()
    assert proc.returncode == 1, stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["reason"].startswith(signals[0].name)
    assert 0 < summary["sim_time_s"] < 600
    assert json.loads((out / "scenario.json").read_text())["run"]["duration"] == 600
    with np.load(out / "trajectory.npz") as tr:
        assert tr["time"][-1] == pytest.approx(summary["sim_time_s"])
        assert tr["poses"].shape == (len(tr["time"]), 5, 4)
    with np.load(out / "timeseries.npz") as ts:
        assert ts["time"][-1] == pytest.approx(summary["sim_time_s"])
        assert ts["speed"].shape == (len(ts["time"]), 5)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_a_signal_while_saving_waits_until_the_save_is_done():
    with stop_on_signals() as stop:
        with signals_held():
            # to this (the main) thread: the mask is per thread, and a signal the kernel hands
            # to another thread of the test process (a library's helper thread) would run the
            # handler at once, which then only records it
            signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
            held = bool(stop)  # not delivered inside the block
        assert not held and stop.signum == signal.SIGTERM  # delivered, and only recorded


def _sweep(out: Path) -> list[str]:
    return [sys.executable, "-m", "mjswarm.cli", "experiment", "smoke", "--scale", "tiny"] + [
        "--runs",
        "4",
        "--workers",
        "2",
        "--set",
        "run.duration=600.0",  # a run outlasts the test: a worker left alive is seen
        "--out",
        str(out),
        "--quiet",
    ]


def _rows(out: Path) -> list[dict[str, str]]:
    path = out / "results.csv"
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_signal_to_a_sweep_leaves_no_worker_or_resource_tracker(tmp_path, sig):
    out = tmp_path / "sweep"
    proc = subprocess.Popen(
        _sweep(out), env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    parent = psutil.Process(proc.pid)
    try:
        deadline = time.monotonic() + 120
        while len(parent.children(recursive=True)) < 3:  # two workers and the resource tracker
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.05)
        time.sleep(1.0)  # the workers are importing or running
        children = parent.children(recursive=True)
        proc.send_signal(sig)
        proc.wait(60)
    finally:
        proc.kill()
    _, alive = psutil.wait_procs(children, timeout=20)
    assert not alive, [p.cmdline() for p in alive]
    if sig != signal.SIGKILL:
        assert proc.returncode == 130, proc.stderr.read()
    keys = [(r["point"], r["seed"]) for r in _rows(out)]
    assert len(keys) == len(set(keys))  # whatever finished is there once
